"""Simulate the flight of Table II: ``python simulate_flight.py scene_ckpt=... hybrid_ckpt=... regression_ckpt=...``.

VO alone and VO fused with each cross-view geolocalization variant; writes
Table II (JSON, Markdown), trajectory and error plots (PNG, TensorBoard) into
the run folder. See README.md. A mistake in the command prints one line,
``error: ...``, and exits with status 2.
"""

import os
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from xview.cli import run_task
from xview.fusion.simulate import simulate


def _simulate(cfg: DictConfig) -> float:
    summary = simulate(OmegaConf.to_container(cfg, resolve=True), Path(cfg.paths.output_dir), " ".join(["python simulate_flight.py", *sys.argv[1:]]))
    best = summary["results"].get("vo_hybrid") or next(iter(summary["results"].values()))
    return best["position_rmse_m"]


@hydra.main(version_base="1.3", config_path="conf", config_name="flight")
def main(cfg: DictConfig) -> float:
    return run_task(_simulate, cfg, cfg.paths.output_dir)


if __name__ == "__main__":
    os.environ.setdefault("XVIEW_ROOT", os.getcwd())  # absolute paths in configs and logs
    main()
