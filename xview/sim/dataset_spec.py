"""What a dataset is made of: the validated generation config and its derived geometry.

Every impossible value stops here, before anything is written, with the
config key and what to do.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xview import geometry as G
from xview.errors import ConfigError
from xview.sim.appearance import Appearance
from xview.sim.render import Camera, checked_supersample

log = logging.getLogger(__name__)

SPLITS = ("train", "val", "test")
#: Extra ground beyond the farthest sample, metres: the mip filter's reach.
FILTER_GUARD_M = 10.0


@dataclass(frozen=True)
class DatasetSpec:
    name: str
    seed: int
    counts: Mapping[str, int]
    worlds_by_split: Mapping[str, tuple[str, ...]]
    orthophotos: Mapping[str, Mapping[str, Any]]
    gsd_m: float
    cuboid_m: float
    camera: Camera
    sat_side_m: float
    sat_size_px: int
    sat_jitter_m: float
    z_range: tuple[float, float]
    tilt_range: tuple[float, float]
    flat: bool
    antialias: bool
    noise_std: float
    supersample: int = 1
    appearance: Appearance = Appearance()
    appearance_worlds: str = "all"

    def for_world(self, name: str) -> "DatasetSpec":
        """The spec world ``name`` is sampled with: an orthophoto may set its own ``z_m`` and ``tilt_deg``; with
        ``appearance_worlds=orthophotos`` a procedural city's views keep the look its renderer gives them."""
        spec = self
        if self.appearance_worlds == "orthophotos" and name not in self.orthophotos and self.appearance.active:
            spec = dataclasses.replace(spec, appearance=Appearance())
        o = self.orthophotos.get(name, {})
        if o.get("z_m") is None and o.get("tilt_deg") is None:
            return spec
        return dataclasses.replace(spec, z_range=tuple(o.get("z_m") or self.z_range), tilt_range=tuple(o.get("tilt_deg") or self.tilt_range))

    @property
    def reach_m(self) -> float:
        """Largest horizontal offset UAV ↔ ground point, z_max·tan θ_max (metres)."""
        return G.label_reach_m(self.z_range[1], self.tilt_range[1])

    @property
    def margin_m(self) -> float:
        """Ground needed around a sampled UAV position: its view and its pair's satellite crop."""
        view = G.view_margin_m(self.camera.hfov_deg, self.camera.width_px, self.camera.height_px, self.z_range[1], self.tilt_range[1])
        sat = self.reach_m + self.sat_jitter_m + self.sat_side_m / math.sqrt(2.0)
        return max(view, sat) + FILTER_GUARD_M

    @property
    def world_names(self) -> tuple[str, ...]:
        seen: dict[str, None] = {}
        for split in SPLITS:
            seen.update(dict.fromkeys(self.worlds_by_split[split]))
        return tuple(seen)

    def city_size_px(self) -> int:
        """Side of a procedural city raster: its cuboid plus the margin on every side."""
        return int(math.ceil((self.cuboid_m + 2.0 * self.margin_m) / self.gsd_m))


def _need(cond: bool, key: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"dataset.{key}: {msg}")


def _worlds(world: Mapping[str, Any]) -> tuple[dict[str, tuple[str, ...]], dict[str, dict]]:
    """Checked ``dataset.world``: each split's worlds (val draws from the train worlds unless world.val names its own) and the orthophotos."""
    from xview.sim.cities import CITY_NAMES

    orthophotos = {str(k): dict(v) for k, v in (world.get("orthophotos") or {}).items()}
    for key, o in orthophotos.items():
        _need(o.get("path") is not None, f"world.orthophotos.{key}.path", "the raster file of this world is required")
        if o.get("gsd_m") is not None:
            _need(float(o["gsd_m"]) > 0, f"world.orthophotos.{key}.gsd_m", f"{o['gsd_m']} must be > 0 (metres per pixel)")
    val = world.get("val") or world["train"]
    worlds_by_split = {"train": tuple(world["train"]), "val": tuple(val), "test": tuple(world["test"])}
    for split, names in worlds_by_split.items():
        key = "train" if split == "val" and not world.get("val") else split
        _need(len(names) >= 1, f"world.{key}", "name at least one world")
        for w in names:
            _need(
                w in orthophotos or w in CITY_NAMES,
                f"world.{key}",
                f"unknown world {w!r}: use a procedural city ({', '.join(CITY_NAMES)}) or a key of dataset.world.orthophotos",
            )
    overlap = set(world["train"]) & set(world["test"])
    if overlap:
        log.warning("worlds %s are in both train and test: the test split is not of unseen worlds", sorted(overlap))
    return worlds_by_split, orthophotos


def _ranges(node: Mapping[str, Any], key: str, half_vfov: float, side: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Checked (z_m, tilt_deg) of a sampling node; ``key`` is its config path."""
    z = tuple(float(v) for v in node["z_m"])
    tilt = tuple(float(v) for v in node["tilt_deg"])
    _need(len(z) == 2 and 0 < z[0] <= z[1], f"{key}.z_m", f"{list(z)}: give [min, max] altitudes above ground with 0 < min <= max (metres)")
    _need(len(tilt) == 2 and 0 <= tilt[0] <= tilt[1] < 90, f"{key}.tilt_deg", f"{list(tilt)}: give [min, max] tilts from nadir within [0, 90) degrees")
    _need(
        tilt[1] + half_vfov < 90,
        f"{key}.tilt_deg",
        f"max tilt {tilt[1]}° + half the vertical FOV ({half_vfov:.1f}°) reaches the horizon; lower the tilt or camera.hfov_deg",
    )
    reach = G.label_reach_m(z[1], tilt[1])
    _need(
        reach <= G.CELL_RANGE_M,
        key,
        f"labels reach {reach:.1f} m (z_max·tan θ_max) beyond the ±{G.CELL_RANGE_M:.0f} m cell square of DESIGN §3; lower {key}.z_m or {key}.tilt_deg",
    )
    _need(
        side >= reach,
        "satellite.side_m",
        f"{side} m cannot hold the label range: UAV positions lie up to {reach:.1f} m from the crop centre; use side_m >= {reach:.1f}",
    )
    return z, tilt


def _camera(cam_cfg: Mapping[str, Any]) -> Camera:
    hfov = float(cam_cfg["hfov_deg"])
    _need(0 < hfov < 180, "camera.hfov_deg", f"{hfov} must lie in (0, 180)")
    for k in ("width_px", "height_px"):
        _need(int(cam_cfg[k]) >= 8, f"camera.{k}", f"{cam_cfg[k]} must be >= 8 pixels")
    return Camera(hfov, int(cam_cfg["width_px"]), int(cam_cfg["height_px"]))


def spec_from_config(cfg: Mapping[str, Any]) -> DatasetSpec:
    """Validate a ``dataset`` config node (see conf/dataset/paper.yaml)."""
    name = str(cfg["name"])
    _need(bool(name) and "/" not in name and name not in (".", ".."), "name", f"{name!r} must be a plain folder name")
    counts = {s: int(cfg["counts"][s]) for s in SPLITS}
    for s, n in counts.items():
        _need(n >= 1, f"counts.{s}", f"{n} pairs; every split needs at least 1")
    world = cfg["world"]
    worlds_by_split, orthophotos = _worlds(world)
    gsd = float(world["gsd_m"])
    _need(gsd > 0, "world.gsd_m", f"{gsd} must be > 0 (metres per pixel)")
    cuboid = float(world["cuboid_m"])
    _need(cuboid > 0, "world.cuboid_m", f"{cuboid} must be > 0 metres")
    camera = _camera(cfg["camera"])
    side = float(cfg["satellite"]["side_m"])
    size = int(cfg["satellite"]["size_px"])
    _need(side > 0, "satellite.side_m", f"{side} must be > 0 metres")
    _need(size >= 8, "satellite.size_px", f"{size} must be >= 8 pixels")
    jitter = float(cfg["satellite"].get("jitter_m", 0.0))
    _need(0 <= jitter <= G.CELL_RANGE_M / 2, "satellite.jitter_m", f"{jitter} must lie in [0, {G.CELL_RANGE_M / 2:.0f}] metres")
    half_vfov = G.vfov_deg(camera.hfov_deg, camera.width_px, camera.height_px) / 2
    z, tilt = _ranges(cfg["sampling"], "sampling", half_vfov, side)
    for key, o in orthophotos.items():
        if o.get("z_m") is not None or o.get("tilt_deg") is not None:
            _ranges({"z_m": o.get("z_m") or z, "tilt_deg": o.get("tilt_deg") or tilt}, f"world.orthophotos.{key}", half_vfov, side)
    render = cfg["render"]
    noise = float(render["noise_std"])
    _need(noise >= 0, "render.noise_std", f"{noise} must be >= 0")
    return DatasetSpec(
        name=name,
        seed=int(cfg["seed"]),
        counts=counts,
        worlds_by_split=worlds_by_split,
        orthophotos=orthophotos,
        gsd_m=gsd,
        cuboid_m=cuboid,
        camera=camera,
        sat_side_m=side,
        sat_size_px=size,
        sat_jitter_m=jitter,
        z_range=z,  # type: ignore[arg-type]
        tilt_range=tilt,  # type: ignore[arg-type]
        flat=bool(render["flat"]),
        antialias=bool(render["antialias"]),
        noise_std=noise,
        supersample=checked_supersample(render.get("supersample", 1)),
        appearance=Appearance.from_config(cfg.get("appearance"), "dataset.appearance"),
        appearance_worlds=_appearance_worlds(cfg.get("appearance_worlds", "all")),
    )


#: Which worlds' UAV views ``dataset.appearance`` applies to.
APPEARANCE_WORLDS = ("all", "orthophotos")


def _appearance_worlds(value: Any) -> str:
    _need(
        value in APPEARANCE_WORLDS,
        "appearance_worlds",
        f"{value!r}: use all (every world's UAV views) or orthophotos (only the worlds built from an orthophoto, whose views and crops come "
        "from one raster; a procedural city renders its views from an appearance of its own)",
    )
    return str(value)


def resolve_path(path: str | Path, root: str | Path) -> Path:
    p = Path(path)
    return p if p.is_absolute() else Path(root) / p
