"""Torch datasets of UAV–satellite pairs.

* :class:`PairDataset` (camera networks): a UAV image, its satellite image,
  and the labels (DESIGN §2), with the rotation augmentation of the satellite
  image for training.
* :class:`SceneDataset` (scene network): for each UAV image its matching
  satellite image and a non-matching one ≥ 100 m away in the same city.
"""

from __future__ import annotations

import logging
from typing import Sequence

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from xview.errors import ConfigError, DataError
from xview import geometry as G
from xview.data.format import Split
from xview.io import read_image

log = logging.getLogger(__name__)

#: ``none``: no augmentation; ``random``: one random k·90° per access;
#: ``all4``: every pair with all four rotations per epoch (paper: ~27K → ~108K).
ROTATION_MODES = ("none", "random", "all4")


#: How an image becomes a network input (``data.normalize``): ``dataset``, the fixed per-channel mean and std (the
#: paper's ImageNet statistics); ``image``, each image's own per-channel mean and std (beyond the paper): a photo's
#: white balance, brightness and contrast, which differ between a UAV and a satellite capture, no longer reach the network.
NORMALIZATIONS = ("dataset", "image")
#: ``data.normalize=image``: the smallest std an image is divided by, grey levels (a flat image is not blown up).
MIN_IMAGE_STD = 4.0


class ImageLoader:
    """Decode, resize and normalise images into (3, S, S) float tensors (``normalize``: :data:`NORMALIZATIONS`)."""

    def __init__(self, image_size: int, mean: Sequence[float], std: Sequence[float], normalize: str = "dataset"):
        if image_size < 16:
            raise ConfigError(f"data.image_size={image_size}: must be >= 16 pixels")
        if normalize not in NORMALIZATIONS:
            raise ConfigError(f"data.normalize={normalize!r}: use one of {NORMALIZATIONS}")
        self.size = int(image_size)
        self.per_image = normalize == "image"
        self.mean = np.asarray(mean, np.float32).reshape(1, 1, 3) * 255.0
        self.std = np.asarray(std, np.float32).reshape(1, 1, 3) * 255.0

    def __call__(self, path, rot90: int = 0) -> torch.Tensor:
        return self.tensor(read_image(path), rot90)

    def resized(self, img: np.ndarray) -> np.ndarray:
        """An RGB uint8 image (H, W, 3) at the network's input size (S, S, 3), uint8."""
        if img.shape[:2] == (self.size, self.size):
            return img
        interp = cv2.INTER_AREA if img.shape[0] > self.size else cv2.INTER_LINEAR
        return cv2.resize(np.ascontiguousarray(img), (self.size, self.size), interpolation=interp)

    def normalised(self, img: np.ndarray, rot90: int = 0, mirror: bool = False) -> torch.Tensor:
        """An (S, S, 3) uint8 image, mirrored left to right if ``mirror``, then rotated ``rot90``·90° counter-clockwise, as a (3, S, S) float input."""
        if mirror:
            img = img[:, ::-1]
        if rot90 % 4:
            img = np.rot90(img, rot90)
        x = img.astype(np.float32)
        if self.per_image:
            x = (x - x.mean((0, 1), keepdims=True)) / np.maximum(x.std((0, 1), keepdims=True), MIN_IMAGE_STD)
        else:
            x = (x - self.mean) / self.std
        return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))

    def tensor(self, img: np.ndarray, rot90: int = 0) -> torch.Tensor:
        """An RGB uint8 image (H, W, 3), rotated ``rot90``·90° counter-clockwise, as a network input."""
        return self.normalised(self.resized(img), rot90)


class ImageStore:
    """A split's images at the network's input size: decoded on each access, or all once into RAM (``data.cache``).

    The cache holds uint8 images (6000 pairs at 128 px: 590 MB); forked loader
    workers share it, and rotations are applied on access.
    """

    def __init__(self, paths: Sequence, loader: ImageLoader, cache: bool = False):
        self.paths, self.loader = list(paths), loader
        self.images: np.ndarray | None = None
        if cache:
            self.images = np.empty((len(self.paths), loader.size, loader.size, 3), np.uint8)
            for i, p in enumerate(self.paths):
                self.images[i] = loader.resized(read_image(p))

    def __len__(self) -> int:
        return len(self.paths)

    def rgb(self, i: int) -> np.ndarray:
        return self.images[i] if self.images is not None else self.loader.resized(read_image(self.paths[i]))

    def tensor(self, i: int, rot90: int = 0, mirror: bool = False) -> torch.Tensor:
        return self.loader.normalised(self.rgb(i), rot90, mirror)


class PairDataset(Dataset):
    """Matching pairs with labels in the satellite image's frame (DESIGN §2).

    ``jitter`` (training only): each access may move the satellite crop's
    centre off the look point (:class:`~xview.data.jitter.SatelliteJitter`),
    with its labels, before the rotation augmentation.
    ``mirror`` (training only): the probability that an access mirrors both
    images left to right, labels with them (:func:`~xview.geometry.mirror_labels`),
    before the rotation; 0 = the paper.
    ``photometric`` (training only): an :class:`~xview.sim.appearance.Appearance`
    drawn afresh for the UAV image at every access (labels unchanged); None = off.
    """

    def __init__(self, split: Split, loader: ImageLoader, rotations: str = "none", cache: bool = False, jitter=None, mirror: float = 0.0, photometric=None):
        if rotations not in ROTATION_MODES:
            raise ConfigError(f"data.rotations={rotations!r}: use one of {ROTATION_MODES}")
        if not 0.0 <= mirror <= 1.0:
            raise ConfigError(f"data.mirror={mirror}: a probability in [0, 1] (0 = no mirroring, the paper)")
        self.split, self.loader, self.rotations, self.jitter, self.mirror = split, loader, rotations, jitter, float(mirror)
        self.photometric = photometric if photometric is not None and photometric.active else None
        self.uav = ImageStore(split.uav_paths, loader, cache)
        self.sat = ImageStore(split.sat_paths, loader, cache)

    def __len__(self) -> int:
        return len(self.split) * (4 if self.rotations == "all4" else 1)

    def _rotation(self, index: int) -> tuple[int, int]:
        if self.rotations == "all4":
            return index // 4, index % 4
        if self.rotations == "random":
            return index, int(np.random.randint(4))
        return index, 0

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        i, k = self._rotation(index)
        s = self.split
        flip = self.mirror > 0 and np.random.random() < self.mirror
        moved = self.jitter.crop(i) if self.jitter is not None else None
        if moved is None:
            sat, rel = self.sat.tensor(i, k, flip), s.rel[i]
        else:
            sat, rel = self.loader.normalised(self.loader.resized(moved[0]), k, flip), moved[1]
        rel_xy, heading = rel[:2], np.float64(s.heading_deg[i])
        if flip:
            rel_xy, heading = G.mirror_labels(np.asarray(rel_xy, np.float64), heading)
        rel_xy, heading = G.rotate_labels(rel_xy, heading, k)
        return {
            "uav": self.uav_tensor(i, flip),
            "sat": sat,
            "rel": torch.tensor([rel_xy[0], rel_xy[1], rel[2]], dtype=torch.float32),
            "heading": torch.tensor(float(heading), dtype=torch.float32),
            "tilt": torch.tensor(float(s.tilt_deg[i]), dtype=torch.float32),
            "index": torch.tensor(i),
            "rot90": torch.tensor(k),
        }


    def uav_tensor(self, i: int, flip: bool = False) -> torch.Tensor:
        """UAV image ``i`` as a network input, with a fresh photometric draw where that is on (numpy's global generator, seeded per loader worker)."""
        if self.photometric is None:
            return self.uav.tensor(i, 0, flip)
        rgb = self.photometric.apply(self.uav.rgb(i), np.random.default_rng(np.random.randint(2**31)))
        return self.loader.normalised(rgb, 0, flip)


class SceneDataset(Dataset):
    """Each item: a UAV image, its satellite image, and a non-matching one.

    The non-matching satellite image comes from the same city, with its centre
    at least ``min_distance_m`` from the matching one (paper §III-A). Training
    draws a new one at every access; evaluation fixes it per item.
    """

    def __init__(self, split: Split, loader: ImageLoader, rotations: str = "none", min_distance_m: float = 100.0, train: bool = False, seed: int = 0, cache: bool = False, photometric=None):
        self.pairs = PairDataset(split, loader, rotations, cache, photometric=photometric)
        self.train, self.seed = train, seed
        self.candidates = _negatives(split, min_distance_m)

    def __len__(self) -> int:
        return len(self.pairs)

    def negative(self, index: int, pair: int) -> int:
        """The non-matching crop of item ``index`` (pair ``pair``): a fresh draw in training, fixed per item in evaluation."""
        options = self.candidates[pair]
        if self.train:
            return int(options[np.random.randint(len(options))])
        return int(options[np.random.default_rng([self.seed, index]).integers(len(options))])

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        item = self.pairs[index]
        j = self.negative(index, int(item["index"]))
        k = int(item["rot90"])
        item["sat_neg"] = self.pairs.sat.tensor(j, k)
        item["neg_index"] = torch.tensor(j)
        return item


def _negatives(split: Split, min_distance_m: float) -> list[np.ndarray]:
    """Indices of valid non-matching satellite images for each pair.

    Same city and ≥ ``min_distance_m`` away (paper); where a city has none (tiny
    datasets), other cities', else the farthest of its own, with a warning.
    """
    if len(split) < 2:
        raise DataError(f"split {split.name} has {len(split)} pair: the scene network needs non-matching pairs; generate more pairs")
    out = []
    warned = False
    for i in range(len(split)):
        d = np.hypot(*(split.sat_xy - split.sat_xy[i]).T)
        same = split.cities == split.cities[i]
        ok = np.nonzero(same & (d >= min_distance_m))[0]
        if ok.size == 0:
            ok = np.nonzero(~same)[0]
            if ok.size == 0:
                ok = np.array([int(np.argmax(np.where(same, d, -1.0)))])
            if not warned:
                log.warning("split %s: pair %s has no satellite image >= %.0f m away in its city; using other cities or the farthest image (generate more pairs)", split.name, split.pair_ids[i], min_distance_m)
                warned = True
        out.append(ok)
    return out
