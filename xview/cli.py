"""What every entry point shares (:func:`run_task`).

A user's mistake (:class:`~xview.errors.UserError`) prints one line on stderr
and exits with status 2; a bug keeps its traceback; a failed job of a multirun
is logged, written to its folder and scored NaN, so that the sweep goes on.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from xview.errors import USER_ERROR_STATUS, UserError
from xview.io import atomic_write_bytes

log = logging.getLogger(__name__)


def full_error() -> bool:
    """Whether the user asked for tracebacks of user errors too (Hydra's own switch)."""
    return os.environ.get("HYDRA_FULL_ERROR") == "1"


def one_line(error: BaseException) -> str:
    """``error: <message>`` on one line."""
    return "error: " + " ".join(str(error).split())


def _multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode
    except ImportError:  # pragma: no cover - hydra is a dependency
        return False
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def run_task(task: Callable[[Any], Any], cfg: Any, output_dir: str | os.PathLike | None = None) -> Any:
    """Run a Hydra task function the way every xview entry point does.

    * A :class:`UserError` prints one line on stderr and exits with status 2
      (its traceback only with ``HYDRA_FULL_ERROR=1``).
    * In a multirun a failed job is logged (one line for a user error, the
      traceback for a bug), written to ``<output_dir>/failed.txt``, and scored
      NaN, so the sweep goes on.
    * Any other exception is a bug: it propagates with its full traceback.
    """
    multirun = _multirun()
    if multirun and output_dir is None:  # the entry points that do not name it: Hydra's job folder
        from hydra.core.hydra_config import HydraConfig

        output_dir = HydraConfig.get().runtime.output_dir
    if multirun and output_dir is not None:
        (Path(output_dir) / "failed.txt").unlink(missing_ok=True)  # a job run again into its folder: an earlier failure is not this one's
    try:
        return task(cfg)
    except UserError as e:
        if full_error():
            raise
        if multirun:
            return _job_failed(one_line(e), output_dir)
        sys.stdout.flush()
        print(one_line(e), file=sys.stderr, flush=True)
        sys.exit(USER_ERROR_STATUS)
    except Exception:
        if not multirun:
            raise
        return _job_failed("job failed (a bug, not a config mistake):\n" + traceback.format_exc(), output_dir)


def _job_failed(message: str, output_dir: str | os.PathLike | None) -> float:
    log.error("%s; the sweep goes on", message)
    if output_dir is not None:
        atomic_write_bytes(Path(output_dir) / "failed.txt", (message + "\n").encode())
    return math.nan
