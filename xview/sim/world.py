"""A world: a north-up raster of one area with its height map and two appearances.

* ``map_rgb``: the *map* appearance, cut into satellite crops (Google Maps-like).
* ``earth_rgb``: the *earth* appearance of the same geometry, seen by the UAV
  (Google Earth-like).
* ``dsm_m``: heights above ground, metres (0 = ground).
* ``valid``: False where the raster has no data (masked out of every view).
* ``water``: True over open water, where a view has nothing to match (None: not known).

On disk a world is a folder with ``world.json`` and the rasters it names
(``docs/DATASET.md``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xview import geometry as G
from xview.errors import DataError
from xview.io import read_image, read_json, write_image, write_json

WORLD_FORMAT_VERSION = 1
DSM_SCALE_M = 0.01  # the DSM is stored as 16-bit PNG in centimetres (0 … 655 m)


@dataclass
class World:
    """One area's rasters and where they lie (DESIGN §1 raster convention)."""

    name: str
    gsd_m: float
    x0_m: float
    y0_m: float
    map_rgb: np.ndarray  # (H, W, 3) uint8
    earth_rgb: np.ndarray  # (H, W, 3) uint8
    dsm_m: np.ndarray  # (H, W) float32, metres above ground
    valid: np.ndarray | None = None  # (H, W) bool; None = data everywhere
    kind: str = "procedural"
    water: np.ndarray | None = None  # (H, W) bool, open water; None = not known

    def __post_init__(self) -> None:
        if not self.gsd_m > 0:
            raise DataError(f"world {self.name!r}: gsd_m={self.gsd_m} must be > 0 (metres per pixel)")
        h, w = self.map_rgb.shape[:2]
        for label, arr in (("earth_rgb", self.earth_rgb), ("dsm_m", self.dsm_m), ("valid", self.valid), ("water", self.water)):
            if arr is not None and arr.shape[:2] != (h, w):
                raise DataError(f"world {self.name!r}: {label} is {arr.shape[:2]}, the map raster is {(h, w)}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.map_rgb.shape[:2]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) metres, world frame."""
        h, w = self.shape
        return self.x0_m, self.x0_m + w * self.gsd_m, self.y0_m - h * self.gsd_m, self.y0_m

    def to_pixel(self, xy: np.ndarray) -> np.ndarray:
        return G.world_to_pixel(xy, self.gsd_m, self.x0_m, self.y0_m)

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        return G.pixel_to_world(uv, self.gsd_m, self.x0_m, self.y0_m)

    def raster_to_world(self) -> np.ndarray:
        """(3, 3) homogeneous raster → ground affine map."""
        return G.raster_to_world_matrix(self.gsd_m, self.x0_m, self.y0_m)

    def flat(self) -> "World":
        """The same world with every height set to 0 (``render.flat=true``)."""
        return dataclasses.replace(self, dsm_m=np.zeros_like(self.dsm_m))

    # -- storage -------------------------------------------------------------
    def save(self, folder: str | Path) -> Path:
        """Write the rasters, then ``world.json`` last: its presence marks a complete world."""
        folder = Path(folder)
        write_image(folder / "map.png", self.map_rgb)
        write_image(folder / "earth.png", self.earth_rgb)
        dsm_cm = np.clip(np.round(self.dsm_m / DSM_SCALE_M), 0, 65535).astype(np.uint16)
        write_image(folder / "dsm.png", dsm_cm)
        if self.valid is not None:
            write_image(folder / "valid.png", self.valid.astype(np.uint8) * 255)
        if self.water is not None:
            write_image(folder / "water.png", self.water.astype(np.uint8) * 255)
        h, w = self.shape
        meta = {
            "format_version": WORLD_FORMAT_VERSION,
            "name": self.name,
            "kind": self.kind,
            "gsd_m": self.gsd_m,
            "x0_m": self.x0_m,
            "y0_m": self.y0_m,
            "width_px": w,
            "height_px": h,
            "map_image": "map.png",
            "earth_image": "earth.png",
            "dsm_image": "dsm.png",
            "dsm_scale_m": DSM_SCALE_M,
            "valid_image": "valid.png" if self.valid is not None else None,
            "water_image": "water.png" if self.water is not None else None,
        }
        write_json(folder / "world.json", meta)
        return folder / "world.json"

    @staticmethod
    def load_dsm(world_json: str | Path) -> tuple[np.ndarray | None, dict]:
        """A world's height map alone (metres above ground; None where it has no ``dsm_image``) and its ``world.json``,
        without decoding its two appearances."""
        world_json = Path(world_json)
        meta = read_json(world_json)
        return _read_dsm(world_json.parent, meta), meta

    @classmethod
    def load(cls, world_json: str | Path) -> "World":
        """Read a world from its ``world.json``; errors name the file at fault."""
        world_json = Path(world_json)
        meta = read_json(world_json)
        for key in ("name", "gsd_m", "x0_m", "y0_m", "map_image", "earth_image"):
            if key not in meta:
                raise DataError(f"{world_json}: missing key {key!r} (see docs/DATASET.md)")
        base = world_json.parent
        map_rgb = read_image(base / meta["map_image"])
        earth_rgb = read_image(base / meta["earth_image"])
        dsm_m = _read_dsm(base, meta)
        if dsm_m is None:
            dsm_m = np.zeros(map_rgb.shape[:2], np.float32)
        valid, water = (read_image(base / meta[k], unchanged=True) > 127 if meta.get(k) else None for k in ("valid_image", "water_image"))
        try:
            return cls(
                name=meta["name"],
                gsd_m=float(meta["gsd_m"]),
                x0_m=float(meta["x0_m"]),
                y0_m=float(meta["y0_m"]),
                map_rgb=map_rgb,
                earth_rgb=earth_rgb,
                dsm_m=dsm_m,
                valid=valid,
                kind=meta.get("kind", "procedural"),
                water=water,
            )
        except ValueError as e:
            raise DataError(f"{world_json}: {e}") from e


def _read_dsm(base: Path, meta: dict) -> np.ndarray | None:
    """The height map ``meta`` names (``dsm_image`` × ``dsm_scale_m``, metres), or None where it names none."""
    if not meta.get("dsm_image"):
        return None
    dsm = read_image(base / meta["dsm_image"], unchanged=True)
    if dsm.ndim != 2:
        raise DataError(f"{base / meta['dsm_image']}: a DSM must be a single-channel image")
    return dsm.astype(np.float32) * float(meta.get("dsm_scale_m", DSM_SCALE_M))
