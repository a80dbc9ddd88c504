"""The satellite side of a correction: the database of crops, the flight region's map, and what the networks see of a frame."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from xview.errors import DataError, DataNotFoundError
from xview.io import read_csv, read_image, read_json

log = logging.getLogger(__name__)


def _flight_file(flight_dir: Path, name: str, what: str, hint: str) -> Path:
    """``flight_dir / name``, or an error naming the folder, the file and what to do."""
    path = flight_dir / name
    if not path.exists():
        raise DataNotFoundError(f"{flight_dir} has no {what} ({name}); {hint}")
    return path


@dataclass(frozen=True)
class SatelliteDatabase:
    """Georeferenced satellite crops: centres (M, 2) metres in the world frame, and their image files."""

    folder: Path
    centres: np.ndarray
    paths: list[Path]

    @classmethod
    def load(cls, flight_dir: str | Path) -> "SatelliteDatabase":
        flight_dir = Path(flight_dir)
        csv_path = _flight_file(flight_dir, "satdb.csv", "satellite database", "generate the flight with `python -m xview.sim.flight`")
        rows = read_csv(csv_path)
        if not rows:
            raise DataError(f"{csv_path} lists no satellite images")
        paths = [flight_dir / r["sat_image"] for r in rows]
        missing = [p for p in paths if not p.exists()]
        if missing:
            raise DataNotFoundError(f"{csv_path}: {len(missing)} satellite image(s) missing, e.g. {missing[0]}; regenerate the flight (it resumes)")
        return cls(flight_dir, np.array([[float(r["sat_x"]), float(r["sat_y"])] for r in rows]), paths)

    def __len__(self) -> int:
        return len(self.paths)


@dataclass(frozen=True)
class SatelliteMap:
    """The flight region's map as one georeferenced north-up image (``satmap.png``, ``satmap.json``).

    Beyond the paper, whose database is a grid of crops: a user with an
    orthophoto of the region can cut a crop centred anywhere, e.g. on the
    filter's predicted look point (``geoloc.crops=map``).
    """

    path: Path
    image: np.ndarray  # (H, W, 3) uint8 RGB
    x_left: float  # world x of the left edge, metres
    y_top: float  # world y of the top edge, metres
    m_per_px: float

    @classmethod
    def load(cls, flight_dir: str | Path) -> "SatelliteMap":
        flight_dir = Path(flight_dir)
        meta_path = _flight_file(
            flight_dir,
            "satmap.json",
            "satellite map",
            "geoloc.crops=map needs it; run `python -m xview.sim.flight` with the flight's config again: it resumes and adds the map",
        )
        meta = read_json(meta_path)
        image = read_image(flight_dir / meta["image"])
        if image.shape[:2] != (int(meta["height_px"]), int(meta["width_px"])):
            raise DataError(
                f"{flight_dir / meta['image']} is {image.shape[1]}×{image.shape[0]} px but {meta_path} says {meta['width_px']}×{meta['height_px']}; "
                "regenerate the map (delete both files and rerun `python -m xview.sim.flight`)"
            )
        return cls(flight_dir / meta["image"], image, float(meta["x_left"]), float(meta["y_top"]), float(meta["m_per_px"]))

    def contains(self, centre_xy: np.ndarray, side_m: float) -> bool:
        """Whether a crop of side ``side_m`` centred on ``centre_xy`` lies inside the map."""
        h, w = self.image.shape[:2]
        x, y, half = float(centre_xy[0]), float(centre_xy[1]), side_m / 2.0 - 1e-6  # a micrometre of slack: a clamped centre is inside
        return self.x_left <= x - half and x + half <= self.x_left + w * self.m_per_px and self.y_top - h * self.m_per_px <= y - half and y + half <= self.y_top

    def clamp(self, centre_xy: np.ndarray, side_m: float) -> np.ndarray:
        """The nearest centre whose crop of side ``side_m`` lies inside the map."""
        h, w = self.image.shape[:2]
        half = side_m / 2.0
        x = min(max(float(centre_xy[0]), self.x_left + half), self.x_left + w * self.m_per_px - half)
        y = min(max(float(centre_xy[1]), self.y_top - h * self.m_per_px + half), self.y_top - half)
        return np.array([x, y])

    def crop(self, centre_xy: np.ndarray, side_m: float, size_px: int) -> np.ndarray:
        """The north-up crop (size_px, size_px, 3) uint8 of side ``side_m`` centred on ``centre_xy`` (bilinear)."""
        if not self.contains(centre_xy, side_m):
            raise DataError(f"a {side_m:g} m crop at ({centre_xy[0]:.0f}, {centre_xy[1]:.0f}) m leaves the satellite map {self.path}")
        s = side_m / size_px / self.m_per_px  # map pixels per crop pixel
        # crop pixel (j, i) has its centre at x_left' + (j + 0.5)·step; map pixel centres sit at x_left + (c + 0.5)·m_per_px
        c0 = (float(centre_xy[0]) - side_m / 2.0 - self.x_left) / self.m_per_px + 0.5 * s - 0.5
        r0 = (self.y_top - float(centre_xy[1]) - side_m / 2.0) / self.m_per_px + 0.5 * s - 0.5
        affine = np.array([[s, 0.0, c0], [0.0, s, r0]])
        return cv2.warpAffine(self.image, affine, (size_px, size_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


def ring_centres(centre_xy: np.ndarray, k: int, radius_m: float | Sequence[float]) -> np.ndarray:
    """(1 + (k − 1)·R, 2) crop centres: ``centre_xy`` first, then k − 1 evenly on each of the R circles of ``radius_m`` about it (starting north)."""
    centre_xy = np.asarray(centre_xy, dtype=np.float64)[:2]
    ang = 2.0 * math.pi * np.arange(k - 1) / max(k - 1, 1)
    unit = np.column_stack([np.sin(ang), np.cos(ang)])
    return np.vstack([centre_xy[None], *(centre_xy + float(r) * unit for r in np.atleast_1d(radius_m))])
