"""The surfaces a look-point search finds: roofs and crowns h above the ground (geoloc.surface_height_m)."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from xview import geometry as G
from xview.errors import ConfigError, DataError
from xview.geoloc.database import _flight_file
from xview.io import read_json

log = logging.getLogger(__name__)


class SurfaceHeight:
    """How high above the ground the surfaces lie that a look-point search finds (``geoloc.surface_height_m``; beyond the paper).

    The scene network matches a UAV image to the satellite crop that shows what the image's centre shows. At a tilt θ
    the optical axis meets a roof or a crown h above the ground h·tanθ short of the flat-ground look point
    ``g(p, ψ, θ)`` (DESIGN §2), and the crops that look nearest lie short of ``g`` along the heading by about the mean
    height of the surfaces about it times tanθ (docs/notebook/training.md, fourteenth round). A number: that height (m) everywhere;
    ``dsm``: the mean of the flight world's height map (``dsm_m``) in a square of ``window_m`` about the point; 0 or null: flat ground (the paper).
    """

    def __init__(self, height_m: float = 0.0, dsm: np.ndarray | None = None, gsd_m: float = 1.0, x0_m: float = 0.0, y0_m: float = 0.0, window_m: float = 60.0):
        if dsm is None:
            self.checked(height_m, None)
        else:
            self.checked("dsm", window_m)
        self.height_m, self.dsm, self.gsd_m, self.x0_m, self.y0_m, self.window_m = float(height_m), dsm, float(gsd_m), float(x0_m), float(y0_m), float(window_m)

    @staticmethod
    def checked(value: Any, window_m: Any) -> tuple[float | str | None, float | None]:
        """``geoloc.surface_height_m`` and ``geoloc.surface_window_m`` checked, before anything loads: (None: flat ground, a height >= 0 m,
        ``"dsm"`` or ``"dem"``; the window in metres where a raster is read, else None), or a ConfigError naming the key."""
        if value is None or (isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0):
            return None, None
        if value in ("dsm", "dem"):
            window = 60.0 if window_m is None else window_m
            if isinstance(window, bool) or not isinstance(window, (int, float)) or not (math.isfinite(window) and window > 0):
                raise ConfigError(f"geoloc.surface_window_m={window_m!r}: must be > 0 metres (the side of the square the height map is averaged over)")
            return str(value), float(window)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
            raise ConfigError(
                f"geoloc.surface_height_m={value!r}: give a height >= 0 metres, dem (a DEM as a user has one: geoloc.dem, by default the flight's "
                "dem.tif), dsm (the flight world's true height map) or null (flat ground)"
            )
        return float(value), None

    @staticmethod
    def check_use(value: Any, look_point_from: str) -> None:
        """A surface moves a search's look point (``geoloc.look_point_from=centres``), not the networks' own, which learned
        flat-ground labels: a ConfigError naming both keys otherwise (``value``: ``geoloc.surface_height_m``, None for flat ground)."""
        if value is not None and look_point_from != "centres":
            raise ConfigError(
                f"geoloc.surface_height_m={value} moves a search's look point (geoloc.look_point_from=centres), "
                f"not the networks' own (look_point_from={look_point_from}), "
                "which learned flat-ground labels: set look_point_from=centres or surface_height_m=null"
            )

    @classmethod
    def from_config(cls, value: Any, window_m: Any, flight_dir: Path, dem: str | Path | None = None) -> "SurfaceHeight | None":
        """``geoloc.surface_height_m`` (null, a number, ``dem`` or ``dsm``), ``geoloc.surface_window_m`` and ``geoloc.dem``
        (the DEM's GeoTIFF; None: the flight's own ``dem.tif``); None for flat ground."""
        value, window_m = cls.checked(value, window_m)
        if value is None:
            return None
        if value == "dem":
            from xview.sim.orthophoto import read_dem

            heights, gsd, x0, y0 = read_dem(Path(dem) if dem else flight_dir / "dem.tif")
            return cls(0.0, heights, gsd, x0, y0, window_m)
        if value == "dsm":
            from xview.sim.world import World

            meta = read_json(_flight_file(flight_dir, "flight.json", "flight metadata", "generate the flight with `python -m xview.sim.flight`"))
            if not meta.get("world"):
                raise DataError(
                    f"{flight_dir / 'flight.json'} names no world, so geoloc.surface_height_m=dsm has no height map; give a height in metres instead"
                )
            world_json = (flight_dir / meta["world"]).resolve()
            dsm, world = World.load_dsm(world_json)
            if dsm is None:
                log.warning(
                    "geoloc.surface_height_m=dsm: %s has no height map (dsm_image), so the search takes flat ground; "
                    "give the surfaces' height in metres instead (e.g. geoloc.surface_height_m=5)",
                    world_json,
                )
                return cls(0.0)
            return cls(0.0, dsm, float(world["gsd_m"]), float(world["x0_m"]), float(world["y0_m"]), window_m)
        return cls(value)

    def __call__(self, xy: np.ndarray) -> float:
        """The surfaces' height (m) about the ground point ``xy`` (2,)."""
        if self.dsm is None:
            return self.height_m
        h, w = self.dsm.shape
        half = self.window_m / 2.0 / self.gsd_m
        col, row = (float(xy[0]) - self.x0_m) / self.gsd_m, (self.y0_m - float(xy[1])) / self.gsd_m
        c0, c1 = max(0, int(math.floor(col - half))), min(w, int(math.ceil(col + half)))
        r0, r1 = max(0, int(math.floor(row - half))), min(h, int(math.ceil(row + half)))
        return float(self.dsm[r0:r1, c0:c1].mean()) if c1 > c0 and r1 > r0 else 0.0  # off the map: flat ground


def surface_shift(state: np.ndarray, height_m: float) -> np.ndarray:
    """(2,) metres: how much nearer the camera the optical axis of ``state`` (x, y, z, ψ, θ, …) meets a surface
    ``height_m`` above the ground than the ground itself: ``h·tanθ`` along the heading, so that the surface point is
    ``g(state) − shift`` (h kept below the camera)."""
    state = np.asarray(state, dtype=np.float64)
    h = max(0.0, min(float(height_m), 0.95 * float(state[2])))  # between the ground and the camera whatever the map or the prediction says
    return -G.relative_position(np.float64(h), state[3], state[4])[:2]  # the camera h lower meets the ground that much nearer
