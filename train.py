"""Train a network: ``python train.py [experiment=<demo|cpu|paper>_<model>] [overrides]``.

compose → instantiate → fit → test on the best checkpoint → return the
optimised metric (for Hydra sweepers). See README.md and docs/TRAINING.md.
"""

import os

import hydra
from omegaconf import DictConfig

from xview.training.loop import train_in_sweep


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float:
    return train_in_sweep(cfg)


if __name__ == "__main__":
    os.environ.setdefault("XVIEW_ROOT", os.getcwd())  # absolute paths in configs and logs
    main()
