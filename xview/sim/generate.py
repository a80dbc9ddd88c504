"""Dataset generation: ``python -m xview.sim.generate dataset=<demo|cpu|paper>``.

Writes ``${paths.data_dir}/<dataset.name>/`` in the format of docs/DATASET.md:
worlds first (each folder complete once its ``world.json`` exists), then the
pairs in chunks (images, then the chunk's label part), then the split label
files and finally ``manifest.json`` with ``complete: true``.

* Deterministic: pair ``i`` of a split is drawn from a generator seeded by
  (seed, split, i) alone, so the result does not depend on worker count or
  order, and a resumed run produces the same files as an uninterrupted one.
* Resumable: a chunk whose label part exists is done; everything is written
  to a temporary name and renamed.
* Refuses a folder made by a different config, naming the keys that differ.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import multiprocessing as mp
import shutil
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xview import geometry as G
from xview.cli import run_task
from xview.errors import ConfigError, DataError
from xview.io import read_csv, read_json, write_csv, write_image, write_json
from xview.sim.appearance import Appearance
from xview.sim.dataset_spec import FILTER_GUARD_M, SPLITS, DatasetSpec, resolve_path, spec_from_config
from xview.sim.render import Renderer
from xview.sim.world import World

log = logging.getLogger(__name__)

FORMAT_VERSION = 1
LABEL_COLUMNS = (
    "pair_id", "city", "uav_image", "sat_image",
    "x", "y", "z", "heading_deg", "tilt_deg", "roll_deg",
    "sat_x", "sat_y", "rel_x", "rel_y", "rel_z", "water",
)  # fmt: skip
CHUNK = 32
MAX_ATTEMPTS = 2000
#: Config keys that do not change what is generated.
RUNTIME_KEYS = ("num_workers", "progress", "render_engine")


@dataclass(frozen=True)
class Chunk:
    split: str
    world: str
    indices: tuple[int, ...]

    @property
    def part_name(self) -> str:
        return f"{self.world}_{self.indices[0]:06d}.csv"


# ----------------------------------------------------------------------------
# Worlds
# ----------------------------------------------------------------------------
def world_dir(out: Path, name: str) -> Path:
    return out / "worlds" / name


def build_world(spec: DatasetSpec, name: str, root: Path) -> World:
    """Make world ``name``: a procedural city, or the orthophoto the config names."""
    if name in spec.orthophotos:
        from xview.sim.orthophoto import load_orthophoto

        o = spec.orthophotos[name]
        uav = o.get("uav_path")
        return load_orthophoto(
            resolve_path(o["path"], root), o.get("gsd_m"), uav_path=None if uav is None else resolve_path(uav, root), name=name, seed=spec.seed
        )
    from xview.sim.cities import generate_city

    size = spec.city_size_px()
    layers = generate_city(name, size, spec.gsd_m, spec.seed)
    half = 0.5 * size * spec.gsd_m
    return World(name, spec.gsd_m, -half, half, layers.map_rgb, layers.earth_rgb, layers.dsm_m, None, "procedural")


def sampling_region(spec: DatasetSpec, world: World) -> tuple[float, float, float, float]:
    """Square of UAV positions (x_min, x_max, y_min, y_max): the cuboid, or an orthophoto less its margin.

    ``spec`` is the world's own (:meth:`DatasetSpec.for_world`). A world must hold a whole view and its crop about
    some position with the full margin; an orthophoto is then sampled closer to its edges too (its data is ragged,
    with no-data wedges, and a 1.5 km tile is small), wherever a crop can still lie inside the raster, and the
    validity checks (:func:`_quick_valid`, then the renderer's) reject the views that leave the data.
    """
    x_min, x_max, y_min, y_max = world.extent
    m = spec.margin_m
    region = (x_min + m, x_max - m, y_min + m, y_max - m)
    if world.kind == "procedural":
        c = 0.5 * spec.cuboid_m
        region = (max(region[0], -c), min(region[1], c), max(region[2], -c), min(region[3], c))
    top = float(world.dsm_m.max())
    if top >= spec.z_range[0]:
        raise ConfigError(
            f"dataset.sampling.z_m: the lowest altitude {spec.z_range[0]} m is not above world {world.name!r}'s tallest structure ({top:.1f} m); raise it"
        )
    if region[0] >= region[1] or region[2] >= region[3]:
        raise ConfigError(
            f"world {world.name!r} ({x_max - x_min:.0f} x {y_max - y_min:.0f} m) is too small for its views: every UAV "
            f"position needs {m:.0f} m of imagery around it (sampling.z_m, sampling.tilt_deg, satellite.side_m); "
            "lower the altitude or tilt, or give a larger raster"
        )
    if world.kind == "orthophoto":
        m = max(0.0, 0.5 * spec.sat_side_m - spec.reach_m) + FILTER_GUARD_M
        region = (x_min + m, x_max - m, y_min + m, y_max - m)
    return region


def _generate_world_job(args: tuple[DatasetSpec, str, str, str]) -> int:
    spec, name, out, root = args
    folder = world_dir(Path(out), name)
    if not (folder / "world.json").exists():
        build_world(spec, name, Path(root)).save(folder)
    return 1


# ----------------------------------------------------------------------------
# Poses and pairs
# ----------------------------------------------------------------------------
def _stable_seed(seed: int, *parts: str | int) -> list[int]:
    return [seed] + [zlib.crc32(str(p).encode()) for p in parts]


def sample_pair(spec: DatasetSpec, renderer: Renderer, region, split: str, index: int):
    """Pose, UAV image and satellite image of pair ``index`` of ``split``; retries until the views see only valid data.

    The UAV view's appearance (``spec.appearance``) is drawn from a generator of its own, so that a dataset with
    and without it has the same poses, labels and satellite images.
    """
    rng = np.random.default_rng(_stable_seed(spec.seed, split, index))
    for _ in range(MAX_ATTEMPTS):
        pos = np.array([rng.uniform(region[0], region[1]), rng.uniform(region[2], region[3]), rng.uniform(*spec.z_range)])
        heading = float(G.wrap_deg(rng.uniform(-180.0, 180.0)))
        tilt = float(rng.uniform(*spec.tilt_range))
        g = G.ground_point(pos, heading, tilt)
        c = g + _jitter(rng, spec.sat_jitter_m, pos[:2] - g) if spec.sat_jitter_m > 0 else g
        if not _quick_valid(renderer.world, pos, c, spec, heading, tilt):
            continue
        sat, sat_ok = renderer.satellite(c, spec.sat_side_m, spec.sat_size_px)
        if not sat_ok:
            continue
        uav, uav_ok = renderer.uav(pos, heading, tilt, noise_std=spec.noise_std, rng=rng)
        if uav_ok:
            uav = spec.appearance.apply(uav, np.random.default_rng(_stable_seed(spec.seed, "appearance", split, index)))
            return pos, heading, tilt, c, uav, sat
    raise ConfigError(
        f"world {renderer.world.name!r}: no pose with valid imagery in {MAX_ATTEMPTS} tries (pair {split}/{index}); "
        "the world has too little data for these views: lower sampling.z_m / sampling.tilt_deg or satellite.side_m"
    )


def _jitter(rng: np.random.Generator, radius_m: float, rel_g: np.ndarray) -> np.ndarray:
    """A crop-centre offset ``j`` uniform in the disc of ``radius_m`` (DESIGN §2), redrawn until the label ``rel_g − j`` stays in the cell square."""
    while True:
        r, a = radius_m * math.sqrt(rng.uniform()), rng.uniform(0.0, 2.0 * math.pi)
        j = np.array([r * math.cos(a), r * math.sin(a)])
        if np.all(np.abs(rel_g - j) <= G.CELL_RANGE_M):
            return j


def _quick_valid(world: World, pos: np.ndarray, c: np.ndarray, spec: DatasetSpec, heading: float, tilt: float) -> bool:
    """Cheap rejection before rendering: the nadir point, the view's ground outline and the crop's outline must have data.

    Only a pre-filter (the outlines are sampled, not filled): the renderer's own validity decides.
    """
    if world.valid is None:
        return True
    half = 0.5 * spec.sat_side_m
    crop = c + np.array([[-half, -half], [half, -half], [half, half], [-half, half], [0.0, 0.0]])
    points = np.concatenate([pos[None, :2], crop, view_outline(spec, pos, heading, tilt)])
    uv = np.round(world.to_pixel(points)).astype(int)
    h, w = world.shape
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    return bool(inside.all() and world.valid[uv[:, 1], uv[:, 0]].all())


def view_outline(spec: DatasetSpec, pos: np.ndarray, heading: float, tilt: float, per_side: int = 4) -> np.ndarray:
    """(4·per_side, 2) ground points (m, world frame) of the UAV image's border pixels, on the ground plane."""
    cam = spec.camera
    t = np.linspace(0.0, 1.0, per_side, endpoint=False)
    w, h = cam.width_px - 1.0, cam.height_px - 1.0
    border = np.concatenate(
        [np.stack([t * w, 0 * t], -1), np.stack([w + 0 * t, t * h], -1), np.stack([w - t * w, h + 0 * t], -1), np.stack([0 * t, h - t * h], -1)]
    )
    return G.backproject_to_ground(border, pos, G.rotation_wc(heading, tilt), cam.k)[:, :2]


def water_share(world: World, spec: DatasetSpec, pos: np.ndarray, heading: float, tilt: float, grid: int = 12) -> float | None:
    """Share of the UAV image (a ``grid`` x ``grid`` lattice of its pixels, on the ground plane) over the world's open water; None where unknown."""
    if world.water is None:
        return None
    cam = spec.camera
    u, v = np.meshgrid((np.arange(grid) + 0.5) * cam.width_px / grid - 0.5, (np.arange(grid) + 0.5) * cam.height_px / grid - 0.5)
    ground = G.backproject_to_ground(np.stack([u.ravel(), v.ravel()], -1), pos, G.rotation_wc(heading, tilt), cam.k)
    uv = np.round(world.to_pixel(ground[:, :2])).astype(int)
    h, w = world.shape
    uv[:, 0], uv[:, 1] = np.clip(uv[:, 0], 0, w - 1), np.clip(uv[:, 1], 0, h - 1)
    return float(world.water[uv[:, 1], uv[:, 0]].mean())


def label_row(split: str, world: str, index: int, pos, heading: float, tilt: float, centre, water: float | None = None) -> dict[str, Any]:
    """A labels.csv row; ``centre`` is the crop centre, the look point plus any jitter (DESIGN §2); ``water`` the view's share over open water."""
    rel = (pos[0] - centre[0], pos[1] - centre[1], pos[2])
    return {
        "pair_id": f"{split}_{index:06d}",
        "city": world,
        "uav_image": f"{split}/uav/{index:06d}.png",
        "sat_image": f"{split}/sat/{index:06d}.png",
        "x": pos[0], "y": pos[1], "z": pos[2],
        "heading_deg": heading, "tilt_deg": tilt, "roll_deg": 0.0,
        "sat_x": centre[0], "sat_y": centre[1],
        "rel_x": rel[0], "rel_y": rel[1], "rel_z": rel[2],
        "water": "" if water is None else round(water, 4),
    }  # fmt: skip


# State of the world being rendered, inherited by forked workers.
_STATE: dict[str, Any] = {}


def _render_chunk(chunk: Chunk) -> int:
    spec: DatasetSpec = _STATE["spec"]
    out: Path = _STATE["out"]
    rows = []
    for i in chunk.indices:
        pos, heading, tilt, centre, uav, sat = sample_pair(spec, _STATE["renderer"], _STATE["region"], chunk.split, i)
        row = label_row(chunk.split, chunk.world, i, pos, heading, tilt, centre, water_share(_STATE["renderer"].world, spec, pos, heading, tilt))
        write_image(out / row["uav_image"], uav)
        write_image(out / row["sat_image"], sat)
        rows.append(row)
    write_csv(out / chunk.split / ".parts" / chunk.part_name, LABEL_COLUMNS, rows)
    return len(rows)


def plan_chunks(spec: DatasetSpec) -> list[Chunk]:
    """Pair ``i`` of a split goes to that split's world ``i mod n``; chunks never mix worlds."""
    chunks = []
    for split in SPLITS:
        worlds = spec.worlds_by_split[split]
        for wi, w in enumerate(worlds):
            idx = list(range(wi, spec.counts[split], len(worlds)))
            chunks += [Chunk(split, w, tuple(idx[j : j + CHUNK])) for j in range(0, len(idx), CHUNK)]
    return chunks


# ----------------------------------------------------------------------------
# The run
# ----------------------------------------------------------------------------
def generate(cfg: Mapping[str, Any], out: Path, *, root: Path, num_workers: int = 1, progress: bool = True, engine: str = "numba") -> Path:
    """Generate (or resume) the dataset of ``cfg`` (the ``dataset`` node) into ``out``."""
    spec = spec_from_config(cfg)
    out = Path(out)
    manifest = _start(out, cfg)
    if manifest.get("complete"):
        log.info("%s is complete; nothing to do", out)
        return out
    names = spec.world_names
    todo = [n for n in names if not (world_dir(out, n) / "world.json").exists()]
    if todo:
        log.info("generating %d world(s): %s", len(todo), ", ".join(todo))
        jobs = [(spec, n, str(out), str(root)) for n in todo]
        bar = _bar(len(jobs), "worlds", progress)
        run_parallel(_generate_world_job, jobs, num_workers, bar)
        bar.close()
    chunks = [c for c in plan_chunks(spec) if not (out / c.split / ".parts" / c.part_name).exists()]
    total = sum(spec.counts.values())
    bar = _bar(total, "pairs", progress, initial=total - sum(len(c.indices) for c in chunks))
    regions = {}
    for name in names:
        world = World.load(world_dir(out, name) / "world.json")
        wspec = spec.for_world(name)
        regions[name] = sampling_region(wspec, world)
        mine = [c for c in chunks if c.world == name]
        if not mine:
            continue
        _STATE.update(
            spec=wspec,
            out=out,
            region=regions[name],
            renderer=Renderer(world, spec.camera, flat=spec.flat, antialias=spec.antialias, engine=engine, supersample=spec.supersample),
        )
        try:
            run_parallel(_render_chunk, mine, num_workers, bar)
        finally:
            _STATE.clear()
    bar.close()
    counts = {}
    for split in SPLITS:
        rows = []
        for part in sorted((out / split / ".parts").glob("*.csv")):
            rows += read_csv(part)
        rows.sort(key=lambda r: r["pair_id"])
        write_csv(out / split / "labels.csv", LABEL_COLUMNS, rows)
        counts[split] = len(rows)
    for split in SPLITS:
        shutil.rmtree(out / split / ".parts", ignore_errors=True)
    manifest.update(
        complete=True,
        counts=counts,
        worlds={
            n: {"world": f"worlds/{n}/world.json", "region_m": list(regions[n]), "splits": [s for s in SPLITS if n in spec.worlds_by_split[s]]} for n in names
        },
    )
    write_json(out / "manifest.json", manifest)
    log.info("wrote %s: %s", out, counts)
    return out


def _start(out: Path, cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Create the folder, or check that an existing one was made by this config."""
    spec = spec_from_config(cfg)
    manifest_path = out / "manifest.json"
    if manifest_path.exists():
        manifest = read_json(manifest_path)
        old = with_added_defaults(manifest.get("config", {}))
        diff = config_diff(old, dict(cfg))
        if diff:
            raise DataError(
                f"{out} was made by a different config ({'; '.join(diff)}). Nothing was changed. "
                "Use another dataset.name, or delete the folder to regenerate it."
            )
        if not manifest.get("complete"):
            log.info("resuming %s", out)
        return manifest
    if out.exists() and any(out.iterdir()):
        raise DataError(f"{out} exists and is not an xview dataset (no manifest.json); nothing was changed. Choose another dataset.name or paths.data_dir.")
    manifest = {
        "format_version": FORMAT_VERSION,
        "complete": False,
        "name": spec.name,
        "config": dict(cfg),
        "counts": dict(spec.counts),
        "camera": {"hfov_deg": spec.camera.hfov_deg, "width_px": spec.camera.width_px, "height_px": spec.camera.height_px},
        "satellite": {"side_m": spec.sat_side_m, "size_px": spec.sat_size_px, "jitter_m": spec.sat_jitter_m},
        "splits": {s: list(spec.worlds_by_split[s]) for s in SPLITS},
        "worlds": {n: {"world": f"worlds/{n}/world.json"} for n in spec.world_names},
    }
    write_json(manifest_path, manifest)
    return manifest


#: Dataset keys added after format version 1 and the value every older dataset was made with.
ADDED_KEYS = {("satellite", "jitter_m"): 0.0, ("render", "supersample"): 1, ("world", "val"): None}
#: Top-level keys added since, and the value every older dataset was made with.
ADDED_TOP_KEYS = {"appearance_worlds": "all"}
#: Whole groups added since, and the values every older dataset was made with (the appearance: none).
ADDED_GROUPS = {"appearance": dataclasses.asdict(Appearance())}


def with_added_defaults(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """A stored dataset config with the keys added since it was made, at the values it was made with."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in cfg.items()}
    for (group, key), value in ADDED_KEYS.items():
        if isinstance(out.get(group), dict):
            out[group].setdefault(key, value)
    for group, value in ADDED_GROUPS.items():
        out.setdefault(group, dict(value))
    for key, value in ADDED_TOP_KEYS.items():
        out.setdefault(key, value)
    return out


def config_diff(old: Any, new: Any, prefix: str = "dataset") -> list[str]:
    """Keys whose values differ between two plain config trees, as ``key: old → new``."""
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            out += config_diff(old.get(k, "<missing>"), new.get(k, "<missing>"), f"{prefix}.{k}")
        return out
    if isinstance(old, (list, tuple)) and isinstance(new, (list, tuple)):
        old, new = list(old), list(new)
    return [] if old == new else [f"{prefix}: {old!r} -> {new!r}"]


def run_parallel(fn, jobs: list, workers: int, bar) -> None:
    """``fn`` over ``jobs`` in forked workers (they inherit ``_STATE``); ``bar`` advances by what each returns."""
    if workers > 1 and len(jobs) > 1:
        with mp.get_context("fork").Pool(min(workers, len(jobs))) as pool:
            for n in pool.imap_unordered(fn, jobs):
                bar.update(n)
    else:
        for job in jobs:
            bar.update(fn(job))


def _bar(total: int, unit: str, enabled: bool, initial: int = 0):
    from xview.io.progress import bar

    return bar(total=total, initial=initial, unit=unit, disable=not enabled, dynamic_ncols=True)


def main() -> None:
    import os

    import hydra
    from omegaconf import DictConfig, OmegaConf

    os.environ.setdefault("XVIEW_ROOT", os.getcwd())  # absolute paths in configs and logs

    @hydra.main(version_base="1.3", config_path=str(Path(__file__).resolve().parents[2] / "conf"), config_name="generate")
    def _run(cfg: DictConfig) -> None:
        def task(cfg: DictConfig) -> None:
            ds = OmegaConf.to_container(cfg.dataset, resolve=True)
            out = Path(cfg.paths.data_dir) / ds["name"]
            generate(ds, out, root=Path(cfg.paths.root_dir), num_workers=int(cfg.num_workers), progress=bool(cfg.progress), engine=str(cfg.render_engine))

        run_task(task, cfg)

    _run()


if __name__ == "__main__":
    main()
