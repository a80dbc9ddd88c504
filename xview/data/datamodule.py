"""LightningDataModule over any dataset in the format of docs/DATASET.md."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import lightning as L
from torch.utils.data import DataLoader

from xview.errors import ConfigError, settings_from
from xview.data.datasets import ImageLoader, PairDataset, SceneDataset
from xview.data.format import DatasetIndex, open_dataset
from xview.data.jitter import SatelliteJitter
from xview.io import read_json
from xview.sim.appearance import Appearance

log = logging.getLogger(__name__)

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True)
class PairDataSettings:
    """The keys of the ``data`` config group (conf/data/), checked as they are built.

    Keys:
        mode: ``camera`` (pairs) or ``scene`` (matching + non-matching).
        image_size: network input side, pixels (images are resized).
        batch_size: pairs per batch; for ``scene`` UAV images per batch, each
            giving one matching and one non-matching pair (paper: 64 → 128).
        num_workers, pin_memory: the DataLoaders'.
        rotations: satellite rotation augmentation for training:
            ``all4`` (paper, ×4 per epoch), ``random`` or ``none``.
        mean, std: the per-channel normalisation (``normalize=dataset``).
        min_negative_distance_m: ``scene``: a non-matching crop lies at least this far from the UAV's look point.
        seed: the draws of the non-matching pairs.
        cache: decode every image once into RAM (uint8 at ``image_size``)
            instead of at every access.
        sat_jitter_m, sat_jitter_fraction: camera training pairs only: that
            share of accesses moves the satellite crop's centre by a draw from
            a disc of this radius, labels with it (DESIGN §2; 0 = the paper's
            centred crops). Needs the dataset's worlds.
        mirror: camera training pairs only: the probability that a pair is
            mirrored left to right, both images and the labels (``r_x``, ψ);
            0 = the paper. The mirrored pair is that of the mirrored world.
        photometric: training only: the ranges of an appearance
            (:class:`~xview.sim.appearance.Appearance`, the keys of
            ``dataset.appearance``) drawn afresh for each UAV image at every
            access; None or {} = off (the paper).
        normalize: ``dataset`` (``mean`` and ``std``, the paper) or ``image``
            (each image by its own per-channel mean and std; beyond the paper).
    """

    mode: str = "camera"
    image_size: int = 224
    batch_size: int = 64
    num_workers: int = 2
    rotations: str = "all4"
    mean: Sequence[float] = IMAGENET_MEAN
    std: Sequence[float] = IMAGENET_STD
    min_negative_distance_m: float = 100.0
    pin_memory: bool = False
    seed: int = 0
    cache: bool = False
    sat_jitter_m: float = 0.0
    sat_jitter_fraction: float = 1.0
    mirror: float = 0.0
    photometric: Mapping[str, Any] | None = None
    normalize: str = "dataset"

    def __post_init__(self) -> None:
        if self.mode not in ("camera", "scene"):
            raise ConfigError(f"data mode {self.mode!r}: use camera or scene")
        if self.batch_size < 1:
            raise ConfigError(f"data.batch_size={self.batch_size}: must be >= 1")
        if self.sat_jitter_m < 0:
            raise ConfigError(f"data.sat_jitter_m={self.sat_jitter_m}: must be >= 0 metres (0 = centred crops, the paper)")


class PairDataModule(L.LightningDataModule):
    """Train / val / test pairs of a dataset in the format of docs/DATASET.md.

    Args:
        data_dir: the dataset folder.
        generate: the ``dataset`` config that makes ``data_dir`` when it is
            missing (``prepare_data`` then generates it, and says so); None to
            require an existing dataset.
        settings: the ``data`` keys (:class:`PairDataSettings`), as the config gives them.
    """

    def __init__(self, data_dir: str, generate: Mapping[str, Any] | None = None, **settings):
        super().__init__()
        s = self.settings = settings_from(PairDataSettings, settings, "data")
        self.save_hyperparameters({"data_dir": data_dir, **asdict(s)})
        self.data_dir = Path(data_dir)
        self.generate_cfg = dict(generate) if generate is not None else None
        self.loader = ImageLoader(s.image_size, s.mean, s.std, s.normalize)
        self.photometric = Appearance.from_config(s.photometric, "data.photometric")
        self.index: DatasetIndex | None = None

    def prepare_data(self) -> None:
        manifest = self.data_dir / "manifest.json"
        if manifest.exists() and read_json(manifest).get("complete", False):
            return
        if self.generate_cfg is None:
            open_dataset(self.data_dir, splits=(), check_files=False)  # raises the explanation
        from xview.sim.generate import generate

        log.warning("dataset %s is missing or incomplete: generating it now (dataset=%s)", self.data_dir, self.generate_cfg.get("name"))
        generate(self.generate_cfg, self.data_dir, root=Path.cwd(), num_workers=max(1, self.hparams.num_workers))

    def setup(self, stage: str | None = None) -> None:
        if self.index is not None:  # fit, then test: the splits (and any RAM cache) are built once
            return
        self.index = open_dataset(self.data_dir)
        h = self.hparams

        def make(split: str, train: bool):
            rot = h.rotations if train else "none"
            s = self.index.splits[split]
            photometric = self.photometric if train else None
            if h.mode == "scene":
                return SceneDataset(s, self.loader, rot, h.min_negative_distance_m, train=train, seed=h.seed, cache=h.cache, photometric=photometric)
            jitter = SatelliteJitter(self.index, s, h.sat_jitter_m, h.sat_jitter_fraction) if train and h.sat_jitter_m > 0 else None
            return PairDataset(s, self.loader, rot, h.cache, jitter, h.mirror if train else 0.0, photometric)

        self.train_set, self.val_set, self.test_set = make("train", True), make("val", False), make("test", False)

    def _loader(self, ds, shuffle: bool) -> DataLoader:
        h = self.hparams
        return DataLoader(
            ds,
            batch_size=h.batch_size,
            shuffle=shuffle,
            num_workers=h.num_workers,
            pin_memory=h.pin_memory,
            persistent_workers=h.num_workers > 0,
            drop_last=shuffle and len(ds) > h.batch_size,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set, False)

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.test_set, False)
