"""Evaluate checkpoints: ``python evaluate.py hybrid_ckpt=... regression_ckpt=... scene_ckpt=...``.

Writes metrics.json, table_i.md (the paper's Table I layout), per-pair error
CSVs, scene distance histograms (PNG) and TensorBoard logs into the run folder.
"""

import sys
from pathlib import Path

import os

import hydra
from omegaconf import DictConfig, OmegaConf

from xview.evaluation import evaluate


@hydra.main(version_base="1.3", config_path="conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    evaluate(OmegaConf.to_container(cfg, resolve=True), Path(cfg.paths.output_dir), " ".join(["python evaluate.py", *sys.argv[1:]]))


if __name__ == "__main__":
    os.environ.setdefault("XVIEW_ROOT", os.getcwd())  # absolute paths in configs and logs
    main()
