"""The user's mistakes, told apart from xview's bugs.

Every check that reports something the user can fix (a config value, a
missing or corrupt file, a checkpoint of the wrong model, a dataset made by
another config, a world too small for its views) raises one of these. The
entry points print them as one line, ``error: <message>``, and exit with
status 2 (:func:`run_task`); every other exception is a bug and keeps its
traceback. ``HYDRA_FULL_ERROR=1`` shows the traceback of a user error too.

The classes subclass the built-in types they replace (ValueError,
FileNotFoundError), so callers that catch those keep working. This module
imports no other xview module at load time: every layer, geometry included,
may raise them.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import traceback
from pathlib import Path
from typing import Any, Callable

log = logging.getLogger(__name__)

#: Exit status of an entry point stopped by a user error (argparse's convention).
USER_ERROR_STATUS = 2


class UserError(Exception):
    """A mistake the user can fix; its message names the key or file and says what to do."""


class ConfigError(UserError, ValueError):
    """An impossible or unknown config value (the message names the key)."""


def whole_number(key: str, value: Any, hint: str, minimum: int = 1) -> int:
    """A config value that must be a whole number >= ``minimum`` (an int or an integral float; not a bool), or a
    :class:`ConfigError` naming ``key`` with ``hint`` (what the values mean)."""
    try:
        ok = not isinstance(value, bool) and float(value).is_integer() and int(value) >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ConfigError(f"{key}={value!r}: give a whole number >= {minimum} ({hint})")
    return int(value)


class DataError(UserError, ValueError):
    """A file or folder that exists but is wrong: corrupt, inconsistent, of another config or model."""


class DataNotFoundError(UserError, FileNotFoundError):
    """A file or folder the run needs is missing (the message names it and how to make it)."""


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
        from xview.io import atomic_write_bytes  # leaf module otherwise: only here, at the edge

        atomic_write_bytes(Path(output_dir) / "failed.txt", (message + "\n").encode())
    return math.nan
