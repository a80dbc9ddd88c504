"""Centre jitter on the fly (``data.sat_jitter_m``, DESIGN §2): training crops off their look point.

The flight's satellite database is a 50 m grid, so no crop there is centred
on the UAV's look point; a camera network trained only on centred crops never
learns to say how far off the centre it looks. This moves a training pair's
crop centre by a fresh ``j``, uniform in a disc, at every access, and its
labels with it: ``r = (x − c'_x, y − c'_y, z)``.

The crop is not re-rendered from the 0.5 m world raster (5 ms a crop): each
training world is rendered once at the crops' own ground resolution, with the
generator's filter (:meth:`Renderer.satellite`), and a jittered crop is a
slice of it. Slices start on whole pixels, so ``c'`` is ``c + j`` rounded to
the raster's pixel grid (2.7 m for the cpu dataset). The rasters are cached
beside each world (``satellite_<m per px>.png`` and ``.json``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xview import geometry as G
from xview.data.format import DatasetIndex, Split
from xview.errors import ConfigError
from xview.io import read_image, read_json, write_image, write_json

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SatelliteRaster:
    """A world's map appearance at the crops' resolution: (H, W, 3) uint8, ``valid`` (H, W) bool.

    Pixel (row, col) is centred at ``(x0 + (col + 0.5)·step, y0 − (row + 0.5)·step)`` (DESIGN §1).
    """

    rgb: np.ndarray
    valid: np.ndarray
    x0: float
    y0: float
    step: float

    def crop(self, centre_xy: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The ``size`` px crop whose centre is nearest to ``centre_xy`` on the pixel grid: (image, its exact centre), or None off the data."""
        col0 = int(round((centre_xy[0] - self.x0) / self.step - size / 2))
        row0 = int(round((self.y0 - centre_xy[1]) / self.step - size / 2))
        h, w = self.valid.shape
        if row0 < 0 or col0 < 0 or row0 + size > h or col0 + size > w or not self.valid[row0 : row0 + size, col0 : col0 + size].all():
            return None
        centre = np.array([self.x0 + (col0 + size / 2) * self.step, self.y0 - (row0 + size / 2) * self.step])
        return self.rgb[row0 : row0 + size, col0 : col0 + size], centre


def satellite_raster(world_json: Path, step_m: float) -> SatelliteRaster:
    """The world rendered north-up at ``step_m`` per pixel with the generator's filter; cached beside the world."""
    from xview.sim.render import Camera, Renderer
    from xview.sim.world import World

    folder = world_json.parent
    stem = folder / f"satellite_{step_m:.4f}m"
    png, meta_path = stem.with_suffix(".png"), stem.with_suffix(".json")
    if meta_path.exists() and png.exists():
        meta = read_json(meta_path)
        rgba = read_image(png, unchanged=True)
        return SatelliteRaster(np.ascontiguousarray(rgba[..., :3]), rgba[..., 3] > 254, meta["x0_m"], meta["y0_m"], meta["step_m"])
    world = World.load(world_json)
    x_min, x_max, y_min, y_max = world.extent
    cols, rows = int((x_max - x_min) // step_m), int((y_max - y_min) // step_m)
    x0, y0 = x_min + 0.5 * ((x_max - x_min) - cols * step_m), y_max - 0.5 * ((y_max - y_min) - rows * step_m)
    renderer = Renderer(world, Camera())
    rgba = renderer.map.sample_grid(*renderer.orthophoto_axes(x0, y0, step_m, cols, rows), rounded=True)  # the filter of Renderer.satellite at this scale
    rgb, valid = np.ascontiguousarray(rgba[..., :3]), rgba[..., 3] == 255
    write_image(png, np.dstack([rgb, valid.astype(np.uint8) * 255]))
    write_json(meta_path, {"x0_m": x0, "y0_m": y0, "step_m": step_m, "world": world_json.name})
    log.info("rendered %s's satellite raster at %.3f m/px (%d x %d) for data.sat_jitter_m", world.name, step_m, cols, rows)
    return SatelliteRaster(rgb, valid, x0, y0, step_m)


class SatelliteJitter:
    """Draws jittered crops for a training split.

    Args:
        index, split: the dataset (its manifest names the worlds) and the training split.
        radius_m: the disc of ``j`` (DESIGN §2).
        fraction: the share of accesses that are jittered; the others keep the stored crop.
    """

    def __init__(self, index: DatasetIndex, split: Split, radius_m: float, fraction: float = 1.0):
        if radius_m <= 0:
            raise ConfigError(f"data.sat_jitter_m={radius_m}: must be > 0 here (0 turns the jitter off)")
        if not 0 < fraction <= 1:
            raise ConfigError(f"data.sat_jitter_fraction={fraction}: must lie in (0, 1]")
        worlds = index.manifest.get("worlds") or {}
        missing = sorted({str(c) for c in np.unique(split.cities)} - {w for w, m in worlds.items() if (index.root / m.get("world", "")).is_file()})
        if missing:
            raise ConfigError(f"data.sat_jitter_m={radius_m} re-cuts satellite crops from the dataset's worlds, but {index.root} has no world.json for {missing}; set data.sat_jitter_m=0")
        self.split, self.radius, self.fraction = split, float(radius_m), float(fraction)
        self.size = int(index.satellite["size_px"])
        step = float(index.satellite["side_m"]) / self.size
        self.rasters = {c: satellite_raster(index.root / worlds[c]["world"], step) for c in np.unique(split.cities)}

    def crop(self, i: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A jittered crop of pair ``i`` and its labels ``(r_x, r_y, z)``; None to keep the stored crop.

        Draws from numpy's global generator, which Lightning seeds per loader
        worker (as the rotation augmentation does).
        """
        if np.random.uniform() >= self.fraction:
            return None
        s = self.split
        for _ in range(8):
            r, a = self.radius * math.sqrt(np.random.uniform()), np.random.uniform(0.0, 2.0 * math.pi)
            got = self.rasters[str(s.cities[i])].crop(s.sat_xy[i] + (r * math.cos(a), r * math.sin(a)), self.size)
            if got is None:
                continue
            image, centre = got
            rel_xy = s.position[i, :2] - centre
            if np.all(np.abs(rel_xy) <= G.CELL_RANGE_M):
                return image, np.array([rel_xy[0], rel_xy[1], s.rel[i, 2]])
        return None
