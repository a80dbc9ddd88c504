"""Shared helpers and fixtures: the tiny dataset and flight configs every stage's tests use, small synthetic worlds with known content."""

from __future__ import annotations

import os

# Under pytest-xdist (`make test` runs two workers) each worker, and every process it starts, takes its share of the
# cores: torch's, OpenMP's and numba's threads would otherwise be twice the cores. Set before torch or numba loads.
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _WORKERS > 1:
    for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(_name, str(max(1, (os.cpu_count() or 1) // _WORKERS)))

from pathlib import Path

import cv2
import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf, open_dict

from xview.sim import generate as gen
from xview.sim.world import World

ROOT = Path(__file__).resolve().parents[1]

#: The tiny dataset of the generation tests (dataset=demo, shrunk): a few 32 px pairs over two small worlds.
TINY = [
    "dataset.name=tiny",
    "dataset.counts.train=6",
    "dataset.counts.val=2",
    "dataset.counts.test=3",
    "dataset.world.train=[boston,miami]",
    "dataset.world.test=[portland]",
    "dataset.world.gsd_m=1.0",
    "dataset.world.cuboid_m=60",
    "dataset.camera.width_px=32",
    "dataset.camera.height_px=32",
    "dataset.satellite.size_px=32",
    "dataset.satellite.side_m=60",
    "dataset.sampling.z_m=[90,110]",
    "dataset.sampling.tilt_deg=[0,15]",
]
#: The tiny training dataset (train.py's tests): TINY over larger worlds, 8 / 4 / 4 pairs.
TRAIN_DATA = [o for o in TINY if "counts" not in o] + ["dataset.world.cuboid_m=250", "dataset.counts.train=8", "dataset.counts.val=4", "dataset.counts.test=4"]
#: The tiny flight (dataset and flight overrides of generate_flight.yaml): 48 px frames, 80 frames at 5 Hz.
FLIGHT = [
    "flight.camera.width_px=48",
    "flight.camera.height_px=48",
    "flight.frames=80",
    "flight.rate_hz=5",
    "flight.speed_mps=10",
    "flight.straight_s=11",
    "flight.satdb_spacing_m=25",
    "flight.tilt_deg=[2,14]",
]
DATA = [*TINY, "dataset.world.cuboid_m=320", "dataset.world.test=[detroit]", "dataset.counts.train=2", "dataset.counts.val=1", "dataset.counts.test=1"]


def dataset_cfg(*overrides: str) -> dict:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("generate", overrides=["dataset=demo", *TINY, *overrides], return_hydra_config=False)
    return OmegaConf.to_container(cfg.dataset, resolve=True)


def cfgs(*overrides: str) -> tuple[dict, dict]:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("generate_flight", overrides=["dataset=demo", *DATA, *FLIGHT, *overrides])
    return OmegaConf.to_container(cfg.dataset, resolve=True), OmegaConf.to_container(cfg.flight, resolve=True)


def train_cfg(data_dir: Path, out: Path, *overrides: str):
    """The real train.yaml, shrunk: tiny dataset, 64 px, CPU, a tmp run folder."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            "train",
            return_hydra_config=True,
            overrides=[
                *overrides,
                *TRAIN_DATA,
                f"paths.data_dir={data_dir}",
                f"paths.root_dir={ROOT}",
                f"paths.output_dir={out}",
                "data.image_size=64",
                "data.batch_size=4",
                "data.num_workers=0",
                "trainer.accelerator=cpu",
                "callbacks.progress_bar=null",
            ],
        )
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg.hydra
    return cfg


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """The tiny training dataset (TRAIN_DATA), generated once for the session; tests that change it copy it first."""
    root = tmp_path_factory.mktemp("data")
    cfg = dataset_cfg(*TRAIN_DATA)
    gen.generate(cfg, root / cfg["name"], root=ROOT, progress=False)
    return root


def textured_world(size_px: int = 1600, gsd_m: float = 0.5, *, seed: int = 0, smooth: bool = False, buildings=()) -> World:
    """A square world centred on the origin with a non-repeating texture.

    ``buildings``: (x_min, x_max, y_min, y_max, height) boxes in metres.
    ``smooth`` keeps only low frequencies (so anti-aliasing barely changes it).
    """
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (size_px // 16, size_px // 16, 3), dtype=np.uint8)
    tex = cv2.resize(coarse, (size_px, size_px), interpolation=cv2.INTER_CUBIC).astype(np.float32)
    if not smooth:
        tex = 0.6 * tex + rng.uniform(0, 100, (size_px, size_px, 3))
    else:
        tex = cv2.GaussianBlur(tex, (0, 0), 8)
    half = size_px * gsd_m / 2
    world = World(
        "synthetic",
        gsd_m,
        -half,
        half,
        np.clip(tex, 0, 255).astype(np.uint8),
        np.clip(tex * 0.9 + 10, 0, 255).astype(np.uint8),
        np.zeros((size_px, size_px), np.float32),
    )
    for x0, x1, y0, y1, h in buildings:
        (u0, v0), (u1, v1) = np.round(world.to_pixel(np.array([[x0, y1], [x1, y0]])) + 0.5).astype(int)
        world.dsm_m[v0:v1, u0:u1] = h
        world.earth_rgb[v0:v1, u0:u1] = (250, 30, 30)
        world.map_rgb[v0:v1, u0:u1] = (250, 30, 30)
    return world


@pytest.fixture(scope="session")
def world() -> World:
    return textured_world()
