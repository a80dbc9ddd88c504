"""Evaluate checkpoints: ``python evaluate.py hybrid_ckpt=... regression_ckpt=... scene_ckpt=...``.

Writes metrics.json, table_i.md (the paper's Table I layout), per-pair error
CSVs, scene distance histograms (PNG) and TensorBoard logs into the run folder.
A mistake in the command (a missing checkpoint, one of another model) prints
one line, ``error: ...``, and exits with status 2.
"""

import os
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from xview.cli import run_task
from xview.evaluation.pairs import evaluate


@hydra.main(version_base="1.3", config_path="conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    command = " ".join(["python evaluate.py", *sys.argv[1:]])
    run_task(lambda c: evaluate(OmegaConf.to_container(c, resolve=True), Path(c.paths.output_dir), command), cfg, cfg.paths.output_dir)


if __name__ == "__main__":
    os.environ.setdefault("XVIEW_ROOT", os.getcwd())  # absolute paths in configs and logs
    main()
