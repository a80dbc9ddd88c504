"""Flight generation: ``python -m xview.sim.flight dataset=<name> flight=<paper|demo>``.

A smooth UAV flight over an unseen test city of a generated dataset (DESIGN §6:
4000 frames at 20 Hz, ~2.5 km in ~200 s, starting with pure translation), its
rendered frames, and a satellite database of map crops every 50 m over the
flight region. Written to ``<dataset>/flights/<flight.name>/`` (docs/DATASET.md):

* ``frames/NNNNNN.png`` (``.jpg``, the encoder's own files, where the camera
  compresses: ``flight.camera.effects.jpeg_quality``) and ``trajectory.csv``
  (``frame, image, t, x, y, z, heading_deg, tilt_deg, roll_deg``; world frame
  of the city, metres, degrees);
* ``satdb/NNNNNN.png`` and ``satdb.csv`` (``sat_id, sat_x, sat_y, sat_image``);
* ``satmap.png`` and ``satmap.json``: the same map as one georeferenced
  north-up orthophoto over the database's extent, at the crops' metres per
  pixel, from which ``geoloc.crops=map`` cuts crops centred anywhere (beyond
  the paper's grid; :class:`xview.geoloc.SatelliteMap`);
* ``flight.json``: the config, camera, satellite, world and counts;
  ``preview.png``: the path over the map.

Resumable (frames, crops and the map that exist are kept), deterministic, parallel.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from xview import geometry as G
from xview.cli import run_task
from xview.errors import ConfigError, DataError, DataNotFoundError
from xview.io import atomic_write_bytes, read_json, write_csv, write_image, write_json
from xview.sim.camera_effects import CameraEffects, distortion_maps, exposure_gains, jpeg_bytes
from xview.sim.dataset_spec import spec_from_config
from xview.sim.generate import _bar, _stable_seed, config_diff, run_parallel, sampling_region, world_dir
from xview.sim.render import Camera, Renderer
from xview.sim.world import World

log = logging.getLogger(__name__)

TRAJECTORY_COLUMNS = ("frame", "image", "t", "x", "y", "z", "heading_deg", "tilt_deg", "roll_deg")
SATDB_COLUMNS = ("sat_id", "sat_x", "sat_y", "sat_image")
_CHUNK = 50


@dataclass(frozen=True)
class FlightSpec:
    name: str
    city: str
    seed: int
    frames: int
    rate_hz: float
    speed_mps: float
    straight_s: float
    max_turn_dps: float
    z_m: tuple[float, float]
    tilt_deg: tuple[float, float]
    satdb_spacing_m: float
    camera: Camera
    effects: CameraEffects = CameraEffects()  # how the flight's camera films (flight.camera.effects; none: the ideal pinhole)
    dem_cell_m: float = 30.0  # the DEM a user would have (dem.tif): cells of this side, the height map's mean in each ...
    dem_noise_m: float = 4.0  # ... plus Gaussian noise of this sigma (m)


def flight_spec(cfg: Mapping[str, Any], z_range, tilt_range, network_camera: Camera | None = None) -> FlightSpec:
    """Validate a ``flight`` config node against the dataset's altitude and tilt ranges and its camera."""

    def need(cond: bool, key: str, msg: str) -> None:
        if not cond:
            raise ConfigError(f"flight.{key}: {msg}")

    frames, rate, speed, straight = int(cfg["frames"]), float(cfg["rate_hz"]), float(cfg["speed_mps"]), float(cfg["straight_s"])
    need(frames >= 2, "frames", f"{frames} must be >= 2")
    need(rate > 0, "rate_hz", f"{rate} must be > 0")
    need(speed > 0, "speed_mps", f"{speed} must be > 0")
    need(
        straight * speed > 100.0,
        "straight_s",
        f"the first pure translation is {straight * speed:.0f} m; it must exceed 100 m (VO scale is fixed on the first 100 m)",
    )
    need(straight < frames / rate, "straight_s", f"{straight} s is longer than the flight ({frames / rate:.0f} s)")
    z = tuple(float(v) for v in (cfg.get("z_m") or z_range))
    tilt = tuple(float(v) for v in (cfg.get("tilt_deg") or tilt_range))
    need(z_range[0] <= z[0] <= z[1] <= z_range[1], "z_m", f"{list(z)} must lie within the dataset's altitudes {list(z_range)}")
    need(tilt_range[0] <= tilt[0] <= tilt[1] <= tilt_range[1], "tilt_deg", f"{list(tilt)} must lie within the dataset's tilts {list(tilt_range)}")
    spacing = float(cfg["satdb_spacing_m"])
    need(spacing > 0, "satdb_spacing_m", f"{spacing} must be > 0 metres")
    cam = cfg.get("camera") or {}
    camera = Camera(float(cam.get("hfov_deg", 60.0)), int(cam.get("width_px", 512)), int(cam.get("height_px", 512)))
    need(0 < camera.hfov_deg < 180, "camera.hfov_deg", f"{camera.hfov_deg} must lie in (0, 180)")
    need(min(camera.width_px, camera.height_px) >= 16, "camera", f"{camera.width_px}x{camera.height_px} px: both sides must be >= 16 pixels")
    half_vfov = G.vfov_deg(camera.hfov_deg, camera.width_px, camera.height_px) / 2
    need(
        tilt[1] + half_vfov < 90, "camera", f"max tilt {tilt[1]}° + half the vertical FOV ({half_vfov:.1f}°) reaches the horizon; narrow flight.camera.hfov_deg"
    )
    if network_camera is not None:
        need(
            camera.hfov_deg >= network_camera.hfov_deg - 1e-9
            and G.vfov_deg(camera.hfov_deg, camera.width_px, camera.height_px)
            >= G.vfov_deg(network_camera.hfov_deg, network_camera.width_px, network_camera.height_px) - 1e-9,
            "camera",
            f"{camera.hfov_deg}° over {camera.width_px}x{camera.height_px} px does not contain the dataset camera's field of view "
            f"({network_camera.hfov_deg}° over {network_camera.width_px}x{network_camera.height_px}), which the networks need; widen flight.camera",
        )
    effects = CameraEffects.from_config(cam.get("effects"), "flight.camera.effects")
    dem = cfg.get("dem") or {}
    cell, dem_noise = float(dem.get("cell_m", 30.0)), float(dem.get("noise_m", 4.0))
    need(cell > 0 and dem_noise >= 0, "dem", f"cell_m={cell}, noise_m={dem_noise}: the DEM's cells must be > 0 m and its noise >= 0 m")
    need(
        effects.exposure_s < 1.0 / rate,
        "camera.effects.exposure_s",
        f"{effects.exposure_s} s is longer than a frame ({1.0 / rate:.3f} s at flight.rate_hz={rate:g})",
    )
    return FlightSpec(
        str(cfg["name"]),
        str(cfg["city"]),
        int(cfg["seed"]),
        frames,
        rate,
        speed,
        straight,
        float(cfg["max_turn_dps"]),
        z,
        tilt,
        spacing,
        camera,
        effects,
        cell,
        dem_noise,
    )  # type: ignore[arg-type]


def _smooth(rng: np.random.Generator, t: np.ndarray, period_s: tuple[float, float], n: int = 4) -> np.ndarray:
    """A smooth signal in about [−1, 1]: a few sinusoids of random periods and phases."""
    out = np.zeros_like(t)
    for _ in range(n):
        out += np.sin(2 * np.pi * t / rng.uniform(*period_s) + rng.uniform(0, 2 * np.pi))
    return out / math.sqrt(n) / 1.2


def trajectory(spec: FlightSpec, region: tuple[float, float, float, float]) -> dict[str, np.ndarray]:
    """Positions (metres, world frame), heading and tilt (degrees) at every frame.

    Travel direction = camera heading. Heading rate, speed, altitude and tilt
    follow smooth random signals, held constant for the first ``straight_s``
    seconds (pure translation), and the path is steered back toward the
    region's centre when it strays, so it stays over the imagery.
    """
    rng = np.random.default_rng(_stable_seed(spec.seed, "flight", spec.city))
    dt = 1.0 / spec.rate_hz
    t = np.arange(spec.frames) * dt
    ramp = np.clip((t - spec.straight_s) / 10.0, 0.0, 1.0)  # 10 s blend out of the straight stretch
    cx, cy = 0.5 * (region[0] + region[1]), 0.5 * (region[2] + region[3])
    radius = 0.5 * min(region[1] - region[0], region[3] - region[2])
    z_mid, z_amp = 0.5 * (spec.z_m[0] + spec.z_m[1]), 0.45 * (spec.z_m[1] - spec.z_m[0])
    tilt_mid, tilt_amp = 0.5 * (spec.tilt_deg[0] + spec.tilt_deg[1]), 0.45 * (spec.tilt_deg[1] - spec.tilt_deg[0])
    z = z_mid + z_amp * np.clip(ramp * _smooth(rng, t, (40, 120)), -1, 1)
    tilt = tilt_mid + tilt_amp * np.clip(ramp * _smooth(rng, t, (30, 90)), -1, 1)
    speed = spec.speed_mps * (1.0 + 0.12 * ramp * _smooth(rng, t, (20, 60)))
    turn = 0.5 * spec.max_turn_dps * ramp * _smooth(rng, t, (15, 45))
    # Start on one side of the region, heading across it.
    start_bearing = rng.uniform(-180, 180)
    x, y = cx - 0.6 * radius * math.sin(math.radians(start_bearing)), cy - 0.6 * radius * math.cos(math.radians(start_bearing))
    heading = start_bearing
    xs, ys, hs = np.empty(spec.frames), np.empty(spec.frames), np.empty(spec.frames)
    for i in range(spec.frames):
        xs[i], ys[i], hs[i] = x, y, heading
        dist = math.hypot(x - cx, y - cy)
        home = math.degrees(math.atan2(cx - x, cy - y))
        pull = min(1.0, max(0.0, (dist - 0.45 * radius) / (0.3 * radius))) * ramp[i]
        rate = turn[i] + pull * float(np.clip(G.angle_diff_deg(home, heading), -90, 90)) * 0.25
        heading = float(G.wrap_deg(heading + dt * float(np.clip(rate, -spec.max_turn_dps, spec.max_turn_dps))))
        step = speed[i] * dt
        x += step * math.sin(math.radians(heading))
        y += step * math.cos(math.radians(heading))
    inside = (xs >= region[0]) & (xs <= region[1]) & (ys >= region[2]) & (ys <= region[3])
    if not inside.all():
        raise ConfigError(
            f"the flight leaves city {spec.city!r}'s imagery at t = {t[~inside][0]:.1f} s; lower flight.speed_mps or "
            "flight.frames, or generate the dataset with a larger dataset.world.cuboid_m"
        )
    return {"t": t, "x": xs, "y": ys, "z": z, "heading_deg": hs, "tilt_deg": tilt, "roll_deg": np.zeros_like(t)}


def satdb_centres(traj: Mapping[str, np.ndarray], spacing: float, reach: float, limits: tuple[float, float, float, float]) -> np.ndarray:
    """(N, 2) crop centres on a ``spacing`` grid covering the flight path plus the label reach, within ``limits``."""
    pad = reach + spacing
    lo_x = max(limits[0], traj["x"].min() - pad)
    hi_x = min(limits[1], traj["x"].max() + pad)
    lo_y = max(limits[2], traj["y"].min() - pad)
    hi_y = min(limits[3], traj["y"].max() + pad)
    gx = np.arange(math.floor(lo_x / spacing), math.floor(hi_x / spacing) + 1) * spacing
    gy = np.arange(math.floor(hi_y / spacing), math.floor(lo_y / spacing) - 1, -1) * spacing
    gx, gy = gx[(gx >= lo_x) & (gx <= hi_x)], gy[(gy >= lo_y) & (gy <= hi_y)]
    xx, yy = np.meshgrid(gx, gy)
    return np.column_stack([xx.ravel(), yy.ravel()])


def write_satellite_map(out: Path, renderer: Renderer, centres: np.ndarray, side_m: float, size_px: int, limits: tuple[float, float, float, float]) -> None:
    """``satmap.png`` + ``satmap.json``: the map over the crops' extent plus one crop side, at their metres per pixel, within ``limits``.

    Each crop of the database is (up to resampling) the map's pixels around its
    centre; ``satmap.json`` holds the world coordinates of the top-left corner
    and the pixel size. Skipped when both files exist (resume).
    """
    if (out / "satmap.png").exists() and (out / "satmap.json").exists():
        return
    m_per_px = side_m / size_px
    x_left = max(limits[0], float(centres[:, 0].min()) - side_m)
    x_right = min(limits[1], float(centres[:, 0].max()) + side_m)
    y_bottom = max(limits[2], float(centres[:, 1].min()) - side_m)
    y_top = min(limits[3], float(centres[:, 1].max()) + side_m)
    width, height = int((x_right - x_left) / m_per_px), int((y_top - y_bottom) / m_per_px)
    img, _ = renderer.orthophoto(x_left, y_top, m_per_px, width, height)
    write_image(out / "satmap.png", img)
    write_json(out / "satmap.json", {"image": "satmap.png", "x_left": x_left, "y_top": y_top, "m_per_px": m_per_px, "width_px": width, "height_px": height})


_STATE: dict[str, Any] = {}


def pose_at(traj: Mapping[str, np.ndarray], t: float) -> tuple[np.ndarray, float, float]:
    """The camera's pose (position (3,) m, heading °, tilt °) at time ``t`` between the trajectory's frames (linear; the heading wrapped)."""
    ts = traj["t"]
    j = int(np.clip(np.searchsorted(ts, t) - 1, 0, len(ts) - 2))
    a = float(np.clip((t - ts[j]) / (ts[j + 1] - ts[j]), -1.0, 2.0))  # beyond the ends: extrapolated by up to one frame
    lerp = lambda key: float(traj[key][j] + a * (traj[key][j + 1] - traj[key][j]))  # noqa: E731
    heading = float(G.wrap_deg(traj["heading_deg"][j] + a * G.angle_diff_deg(traj["heading_deg"][j + 1], traj["heading_deg"][j])))
    return np.array([lerp("x"), lerp("y"), lerp("z")]), heading, lerp("tilt_deg")


def write_flight_dem(out: Path, world: World, cell_m: float, noise_m: float, seed: int) -> None:
    """``dem.tif``: the DEM a user of the flight would have, the world's height map averaged over ``cell_m`` cells plus
    Gaussian noise of ``noise_m`` (e.g. a 30 m DEM with metres of vertical error). Skipped when it exists (resume)."""
    from xview.sim.orthophoto import write_dem

    path = out / "dem.tif"
    if path.exists():
        return
    per = max(1, int(round(cell_m / world.gsd_m)))
    h, w = (s // per * per for s in world.shape)
    blocks = world.dsm_m[:h, :w].reshape(h // per, per, w // per, per).mean((1, 3))
    noisy = blocks + np.random.default_rng(_stable_seed(seed, "dem")).normal(0.0, noise_m, blocks.shape)
    write_dem(path, np.maximum(noisy, 0.0), per * world.gsd_m, world.x0_m, world.y0_m)


def exposure_means(renderer: Renderer, traj: Mapping[str, np.ndarray], camera: Camera, side_px: int = 64) -> np.ndarray:
    """(N,) the mean grey each frame sees, from a ``side_px`` render of it: what an auto-exposure meters."""
    small = Camera(camera.hfov_deg, side_px, max(8, int(round(side_px * camera.height_px / camera.width_px))))
    means = np.empty(len(traj["t"]))
    for i in range(len(means)):  # the renderer's own textures, sampled at the small camera's pixels
        u, v, _ = renderer.uav_coords(np.array([traj["x"][i], traj["y"][i], traj["z"][i]]), traj["heading_deg"][i], traj["tilt_deg"][i], 0.0, small)
        means[i] = float(renderer.earth.sample(u, v, renderer.antialias)[..., :3].mean())
    return means


def frame_name(i: int, effects: CameraEffects) -> str:
    """Frame ``i``'s file in the flight's folder: the encoder's JPEG where the camera compresses (``jpeg_quality``), as a
    camera delivers it (reading it costs a sixth of a PNG of the same pixels), else a lossless PNG."""
    return f"frames/{i:06d}.{'jpg' if effects.jpeg_quality else 'png'}"


def _render_frames(indices: tuple[int, ...]) -> int:
    out, traj, renderer, noise, seed = _STATE["out"], _STATE["traj"], _STATE["renderer"], _STATE["noise"], _STATE["seed"]
    effects, gains, maps = _STATE["effects"], _STATE["gains"], _STATE["maps"]
    for i in indices:
        path = out / frame_name(i, effects)
        if path.exists():
            continue
        rng = np.random.default_rng(_stable_seed(seed, "frame", i))
        pos = np.array([traj["x"][i], traj["y"][i], traj["z"][i]])
        img, ok = renderer.uav(pos, traj["heading_deg"][i], traj["tilt_deg"][i], noise_std=0.0 if effects.noisy else noise, rng=rng)
        if not ok:
            raise ConfigError(f"frame {i} sees outside the city's imagery; lower flight.speed_mps or enlarge dataset.world.cuboid_m")
        if effects.active:
            img = effects.exposed(img, renderer.camera.k, lambda t: pose_at(traj, t), float(traj["t"][i]), float(gains[i]), rng, maps)
        if effects.jpeg_quality:  # the encoder's own file: it decodes to the pixels CameraEffects.film gives
            atomic_write_bytes(path, jpeg_bytes(img, effects.jpeg_quality))
        else:
            write_image(path, img)
    return len(indices)


def _render_crops(rows: list[dict[str, Any]]) -> int:
    out, renderer, side, size = _STATE["out"], _STATE["renderer"], _STATE["side"], _STATE["size"]
    for r in rows:
        path = out / r["sat_image"]
        if not path.exists():
            img, _ = renderer.satellite(np.array([r["sat_x"], r["sat_y"]]), side, size)
            write_image(path, img)
    return len(rows)


def generate_flight(
    dataset_cfg: Mapping[str, Any], flight_cfg: Mapping[str, Any], dataset_dir: Path, *, num_workers: int = 1, progress: bool = True, engine: str = "numba"
) -> Path:
    """Generate (or resume) a flight and its satellite database inside a generated dataset."""
    ds = spec_from_config(dataset_cfg)
    spec = flight_spec(flight_cfg, ds.z_range, ds.tilt_range, ds.camera)
    world_json = world_dir(dataset_dir, spec.city) / "world.json"
    if not world_json.exists():
        raise DataNotFoundError(f"{world_json} not found: generate the dataset first (python -m xview.sim.generate dataset={ds.name})")
    if spec.city not in ds.worlds_by_split["test"]:
        log.warning("flight city %r is not a test city of %s: the flight is not over unseen imagery", spec.city, ds.name)
    out = dataset_dir / "flights" / spec.name
    meta_path = out / "flight.json"
    if meta_path.exists():
        diff = config_diff(read_json(meta_path).get("config", {}), dict(flight_cfg), "flight")
        if diff:
            raise DataError(f"{out} was made by a different flight config ({'; '.join(diff)}); use another flight.name or delete the folder")
    if spec.effects.jpeg_quality and any((out / "frames").glob("*.png")):
        raise DataError(
            f"{out / 'frames'} holds PNG frames, made before a compressing camera's frames were stored as its JPEGs; "
            "delete the folder (or use another flight.name) and run again"
        )
    world = World.load(world_json)
    region = sampling_region(ds, world)
    traj = trajectory(spec, region)
    x_min, x_max, y_min, y_max = world.extent
    half = ds.sat_side_m / math.sqrt(2.0) + 10.0
    centres = satdb_centres(traj, spec.satdb_spacing_m, ds.reach_m, (x_min + half, x_max - half, y_min + half, y_max - half))
    sat_rows = [{"sat_id": i, "sat_x": c[0], "sat_y": c[1], "sat_image": f"satdb/{i:06d}.png"} for i, c in enumerate(centres)]
    length = float(np.sum(np.hypot(np.diff(traj["x"]), np.diff(traj["y"]))))
    meta = {
        "format_version": 1,
        "config": dict(flight_cfg),
        "dataset": ds.name,
        "city": spec.city,
        "world": f"../../worlds/{spec.city}/world.json",
        "camera": {
            "hfov_deg": spec.camera.hfov_deg,
            "width_px": spec.camera.width_px,
            "height_px": spec.camera.height_px,
            **({"effects": dataclasses.asdict(spec.effects)} if spec.effects.active else {}),
        },
        "network_camera": {"hfov_deg": ds.camera.hfov_deg, "width_px": ds.camera.width_px, "height_px": ds.camera.height_px},
        "satellite": {"side_m": ds.sat_side_m, "size_px": ds.sat_size_px},
        "rate_hz": spec.rate_hz,
        "frames": spec.frames,
        "duration_s": spec.frames / spec.rate_hz,
        "length_m": length,
        "satdb_spacing_m": spec.satdb_spacing_m,
        "satdb_count": len(sat_rows),
        "complete": False,
    }
    write_json(meta_path, meta)
    renderer = Renderer(world, spec.camera, flat=ds.flat, antialias=ds.antialias, engine=engine)
    fx = spec.effects
    gains = (
        exposure_gains(exposure_means(renderer, traj, spec.camera), spec.rate_hz, fx.auto_exposure_s, fx.exposure_target)
        if fx.auto_exposure_s > 0
        else np.ones(spec.frames)
    )
    maps = distortion_maps(spec.camera.k, spec.camera.width_px, spec.camera.height_px, fx.distortion) if any(fx.distortion) else None
    _STATE.update(
        out=out, traj=traj, renderer=renderer, noise=ds.noise_std, seed=spec.seed, side=ds.sat_side_m, size=ds.sat_size_px, effects=fx, gains=gains, maps=maps
    )
    try:
        chunks = [tuple(range(i, min(i + _CHUNK, spec.frames))) for i in range(0, spec.frames, _CHUNK)]
        bar = _bar(spec.frames, "frames", progress)
        run_parallel(_render_frames, chunks, num_workers, bar)
        bar.close()
        crop_chunks = [sat_rows[i : i + _CHUNK] for i in range(0, len(sat_rows), _CHUNK)]
        bar = _bar(len(sat_rows), "crops", progress)
        run_parallel(_render_crops, crop_chunks, num_workers, bar)
        bar.close()
        write_satellite_map(out, renderer, centres, ds.sat_side_m, ds.sat_size_px, world.extent)
        write_flight_dem(out, world, spec.dem_cell_m, spec.dem_noise_m, spec.seed)
    finally:
        _STATE.clear()
    rows = [{"frame": i, "image": frame_name(i, fx), **{k: traj[k][i] for k in TRAJECTORY_COLUMNS[2:]}} for i in range(spec.frames)]
    write_csv(out / "trajectory.csv", TRAJECTORY_COLUMNS, rows)
    write_csv(out / "satdb.csv", SATDB_COLUMNS, sat_rows)
    write_image(out / "preview.png", preview(world, traj, centres))
    meta["complete"] = True
    write_json(meta_path, meta)
    log.info("wrote %s: %d frames, %.0f m in %.0f s, %d satellite crops", out, spec.frames, length, meta["duration_s"], len(sat_rows))
    return out


def preview(world: World, traj: Mapping[str, np.ndarray], centres: np.ndarray, max_px: int = 1000) -> np.ndarray:
    """The map with the flight path (red, start in green) and the satellite database centres (yellow)."""
    scale = min(1.0, max_px / max(world.shape))
    img = cv2.resize(world.map_rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    img = np.ascontiguousarray(img)
    for c in np.round(world.to_pixel(centres) * scale).astype(int):
        cv2.circle(img, tuple(int(v) for v in c), 1, (255, 220, 0), -1)
    path = np.round(world.to_pixel(np.column_stack([traj["x"], traj["y"]])) * scale).astype(np.int32)
    cv2.polylines(img, [path.reshape(-1, 1, 2)], False, (255, 0, 0), 2, cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in path[0]), 5, (0, 255, 0), -1)
    return img


def main() -> None:
    import os

    import hydra
    from omegaconf import DictConfig, OmegaConf

    os.environ.setdefault("XVIEW_ROOT", os.getcwd())  # absolute paths in configs and logs

    @hydra.main(version_base="1.3", config_path=str(Path(__file__).resolve().parents[2] / "conf"), config_name="generate_flight")
    def _run(cfg: DictConfig) -> None:
        def task(cfg: DictConfig) -> None:
            ds = OmegaConf.to_container(cfg.dataset, resolve=True)
            fl = OmegaConf.to_container(cfg.flight, resolve=True)
            generate_flight(
                ds, fl, Path(cfg.paths.data_dir) / ds["name"], num_workers=int(cfg.num_workers), progress=bool(cfg.progress), engine=str(cfg.render_engine)
            )

        run_task(task, cfg)

    _run()


if __name__ == "__main__":
    main()
