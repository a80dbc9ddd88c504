"""Where a sweep's best result is: a Hydra callback writing ``best.yaml`` in the sweep folder.

Every job of a multirun writes ``metrics.json`` (train.py: the optimised
metric's name, direction and value); at the end of the sweep this callback
ranks them and writes ``<sweep dir>/best.yaml`` with the best job's overrides,
value and folder, plus every job's result. A failed job (its failed.txt, scored NaN) is not ranked, even where an earlier
run left a metrics.json in its folder. A sweep whose jobs write no metric (simulate_flight.py's) still gets its list of
jobs, each marked completed or failed.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from xview.io import atomic_write_bytes

log = logging.getLogger(__name__)


class BestResult(Callback):
    def __init__(self, filename: str = "best.yaml"):
        self.filename = filename
        self.jobs: list[dict[str, Any]] = []
        self.sweep_dir: Path | None = None

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        from hydra.core.utils import JobStatus
        from hydra.types import RunMode

        if job_return.hydra_cfg.hydra.mode != RunMode.MULTIRUN:
            return
        out = Path(job_return.hydra_cfg.hydra.runtime.output_dir)
        self.sweep_dir = out.parent  # jobs run in <sweep dir>/<job number>
        entry: dict[str, Any] = {"job": out.name, "dir": str(out), "overrides": list(job_return.overrides or [])}
        # a job whose task failed is scored NaN and writes failed.txt (xview.cli.run_task): Hydra still says COMPLETED
        entry["failed"] = (out / "failed.txt").exists()
        entry["completed"] = job_return.status == JobStatus.COMPLETED and not entry["failed"]
        metrics = out / "metrics.json"
        m = json.loads(metrics.read_text()) if metrics.exists() else {}
        if "metric" in m:  # written by train.py
            entry.update(metric=m["metric"], mode=m["mode"], value=m["value"])
        else:
            entry.update(metric=None, mode=None, value=math.nan)
        self.jobs.append(entry)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if not self.jobs or self.sweep_dir is None:
            return
        done = [j for j in self.jobs if j["completed"] and j["metric"] and not math.isnan(j["value"])]
        mode = done[0]["mode"] if done else "min"
        ranked = sorted(done, key=lambda j: j["value"], reverse=mode == "max")
        sweep_dir = self.sweep_dir
        summary = {
            "metric": done[0]["metric"] if done else None,
            "mode": mode,
            "best": ranked[0] if ranked else None,
            "jobs": self.jobs,
        }
        atomic_write_bytes(sweep_dir / self.filename, OmegaConf.to_yaml(OmegaConf.create(summary)).encode())
        if ranked:
            log.info(
                "best of %d jobs: %s = %.4g (%s) in %s",
                len(self.jobs),
                summary["metric"],
                ranked[0]["value"],
                " ".join(ranked[0]["overrides"]),
                ranked[0]["dir"],
            )
        elif any(j["completed"] for j in self.jobs):  # e.g. simulate_flight.py's: each writes its table_ii.json, not a metric
            log.info(
                "%d of %d jobs completed, none with a metric to rank (train.py's metrics.json); side by side: python -m xview.results.compare_flights %s/*/",
                sum(j["completed"] for j in self.jobs),
                len(self.jobs),
                sweep_dir,
            )
        else:
            log.warning("no job of the sweep finished; see %s", sweep_dir / self.filename)
        failed = [j["job"] for j in self.jobs if j["failed"]]
        if failed:
            log.warning(
                "%d of %d jobs failed (jobs %s): each one's reason is in its failed.txt under %s", len(failed), len(self.jobs), ", ".join(failed), sweep_dir
            )
