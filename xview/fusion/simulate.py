"""The simulated flight of Table II: VO alone, and VO fused with each geolocalization variant.

Kept importable (tests, benchmarks); ``simulate_flight.py`` is its thin Hydra entry point.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from xview.errors import ConfigError
from xview.fusion.correctors import (
    CAMERA_NETWORKS,
    SLOTS,
    NetworkCorrector,
    OracleCorrector,
    make_geolocalizer,
    network_min_variance,
)
from xview.fusion.filter import (
    CORRECTION_COLUMNS,
    FusionSettings,
    fuse,
    fusion_settings,
)
from xview.fusion.flight import Flight, load_flight, visual_odometry, vo_output
from xview.fusion.table import (
    LABELS,
    correction_figure,
    error_figure,
    errors,
    relocalization,
    table_ii_markdown,
    trajectory_figure,
)
from xview.geoloc.calibration import network_bias
from xview.geoloc.database import SatelliteDatabase
from xview.geoloc.localizer import VARIANTS, check_geoloc_keys, checked_search_passes, ring_m
from xview.geoloc.localizer import config_value as _key
from xview.geoloc.matcher import MatcherSettings
from xview.geoloc.surface import SurfaceHeight
from xview.io import atomic_write_bytes
from xview.provenance import code_version

log = logging.getLogger(__name__)


def flight_summary(flight: Flight) -> dict[str, Any]:
    """What a Table II summary records of the flight itself."""
    duration = float(flight.t[-1] - flight.t[0] + 1 / flight.meta["rate_hz"])
    return {
        "flight": str(flight.folder),
        "city": flight.meta.get("city"),
        "camera": flight.meta.get("camera"),
        "frames": len(flight.t),
        "length_m": flight.length_m,
        "duration_s": duration,
    }


def check_surface(recorded: Mapping[str, Any], settings: FusionSettings, variants: Sequence[str]) -> None:
    """``geoloc.surface_height_m`` moves the camera variants' look point, which only a look-point search gives
    (``geoloc.look_point_from=centres``) and only a look-point filter takes (``fusion.position=look_point``): else a ConfigError, before anything loads."""
    if recorded.get("surface_height_m") is None or not any(v in SLOTS and SLOTS[v][1] is not None for v in variants):
        return
    if settings.position != "look_point":
        raise ConfigError(
            f"geoloc.surface_height_m={recorded['surface_height_m']} moves the search's look point, which only fusion.position=look_point takes "
            f"(fusion.position={settings.position}): set geoloc.surface_height_m=null"
        )
    SurfaceHeight.check_use(recorded["surface_height_m"], str(recorded.get("look_point_from")))  # the Geolocalizer's own rule, before any network loads


def correction_settings(geoloc: Mapping[str, Any], settings: FusionSettings) -> dict[str, Any]:
    """What a Table II summary records of the corrections' settings (``geoloc`` and the checked ``fusion``), each key with its default filled in."""
    check_geoloc_keys(geoloc)
    surface, window = SurfaceHeight.checked(geoloc.get("surface_height_m"), geoloc.get("surface_window_m"))
    return {
        "k": int(geoloc["k"]),
        "max_offset_m": geoloc.get("max_offset_m"),
        "crops": geoloc.get("crops", "grid"),
        "ring_m": ring_m(geoloc),
        "min_variance": list(geoloc.get("min_variance") or []),
        "network_min_variance": network_min_variance(geoloc),
        "network_bias": {n: b.as_config() for n, b in network_bias(geoloc, CAMERA_NETWORKS).items()},
        "weights": _key(geoloc, "weights", "inverse"),
        "look_point_from": _key(geoloc, "look_point_from", "network"),
        "scene_only": str(_key(geoloc, "scene_only", "paper")),
        "view_interpolation": str(_key(geoloc, "view_interpolation", "area")),
        "search_passes": checked_search_passes(geoloc.get("search_passes"), str(geoloc.get("crops", "grid"))),
        "surface_height_m": surface,
        "surface_window_m": window,
        "position": settings.position,
        "components": settings.components,
        "process_noise": settings.process_noise,
        "keep_look_offset": settings.keep_look_offset,
        "vo_scale": settings.vo_scale,
        "process_noise_per_m": settings.process_noise_per_m,
        "adaptive_noise": settings.adaptive_noise,
        "adaptive_bias": settings.adaptive_bias,
        "travel_jacobian": settings.travel_jacobian,
        "gate_heading_deg": settings.gate_heading_deg,
        "relocalize": None if settings.relocalize is None else dataclasses.asdict(settings.relocalize),
        "start": {"offset_m": settings.start_offset_m, "heading_known": settings.start_heading_known, "seed": settings.start_seed},
        "matcher": dataclasses.asdict(MatcherSettings.from_config(dict(geoloc))),
    }


def simulate(cfg: Mapping[str, Any], out: Path, command: str = "python simulate_flight.py") -> dict[str, Any]:
    """Run every requested variant over the flight; write Table II, plots and TensorBoard into ``out``."""
    code = code_version()  # as the run starts
    out.mkdir(parents=True, exist_ok=True)
    flight = load_flight(cfg["flight_dir"])
    variants = list(cfg["variants"])
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ConfigError(f"variants: unknown {unknown}; use any of {list(VARIANTS)}")
    settings = fusion_settings(cfg["fusion"])  # before the networks load and the VO runs: a bad fusion key fails now, not a minute later
    recorded = correction_settings(cfg["geoloc"], settings)
    check_surface(recorded, settings, variants)
    correctors = _correctors(cfg, variants, SatelliteDatabase.load(flight.folder), settings)
    vo, vo_wall = visual_odometry(flight, cfg["vo"])
    if vo.lost.all():
        raise RuntimeError(f"visual odometry lost track over the whole flight {flight.folder}")
    estimates, results, stats, logs = {}, {}, {}, {}
    for v in variants:
        t0 = time.perf_counter()
        estimates[v], stats[v], logs[v] = fuse(flight, vo, correctors.get(v), cfg["fusion"], v)
        stats[v]["wall_s"] = time.perf_counter() - t0
        results[v] = errors(flight, estimates[v])
        if "events" in stats[v]:
            results[v] |= relocalization(flight, estimates[v], stats[v]["events"])
        log.info(
            "%-24s position RMSE %.1f m (%.1f %%), heading %.1f°, tilt %.1f° (%.1f s)",
            LABELS[v],
            results[v]["position_rmse_m"],
            results[v]["position_rmse_pct"],
            results[v]["heading_rmse_deg"],
            results[v]["tilt_rmse_deg"],
            stats[v]["wall_s"],
        )
    if "vo_oracle" in variants:
        recorded["oracle_look_point_m"] = correctors["vo_oracle"].look_point_m
    summary = {
        **flight_summary(flight),
        **recorded,
        "vo_output": vo_output(cfg["vo"]),
        "vo_lost_frames": int(vo.lost.sum()),
        "vo_wall_s": vo_wall,
        "results": results,
        "stats": stats,
        "command": command,
        "code": code,
    }
    atomic_write_bytes(out / "table_ii.json", (json.dumps(summary, indent=2) + "\n").encode())
    atomic_write_bytes(out / "table_ii.md", table_ii_markdown(summary).encode())
    logged = _write_tracks(out, flight, variants, estimates, logs)
    _write_plots(out, flight, estimates, logged, results)
    return summary


def _correctors(cfg: Mapping[str, Any], variants: list[str], db: SatelliteDatabase, settings) -> dict[str, Callable]:
    """Each corrected variant's corrector; every checkpoint slot is checked here, before the (long) VO run."""
    ckpts = {s: cfg.get(s) for s in ("scene_ckpt", "hybrid_ckpt", "regression_ckpt")}
    correctors: dict[str, Callable] = {}
    for v in variants:
        if v == "vo_oracle":
            correctors[v] = OracleCorrector(cfg["oracle"], int(cfg["oracle"].get("seed", 0)))
        elif v != "vo":
            correctors[v] = NetworkCorrector(make_geolocalizer(v, db, ckpts, cfg["geoloc"]), settings.relocalize)
    return correctors


def _write_tracks(out: Path, flight, variants: list[str], estimates: dict, logs: dict) -> dict:
    """trajectories.csv (every variant's pose a frame) and corrections.csv (each correction); returns the variants' correction logs."""
    header = "frame,t," + ",".join(f"{v}_{c}" for v in variants for c in ("x", "y", "z", "heading_deg", "tilt_deg"))
    rows = [f"{i},{flight.t[i]:.3f}," + ",".join(f"{estimates[v][i, j]:.3f}" for v in variants for j in range(5)) for i in range(len(flight.t))]
    atomic_write_bytes(out / "trajectories.csv", ("\n".join([header, *rows]) + "\n").encode())
    logged = {v: rows for v, rows in logs.items() if len(rows)}  # (not `log`: the module's logger)
    lines = ["variant," + ",".join(CORRECTION_COLUMNS)] + [f"{v}," + ",".join(f"{x:.4f}" for x in row) for v, rows in logged.items() for row in rows]
    atomic_write_bytes(out / "corrections.csv", ("\n".join(lines) + "\n").encode())
    return logged


def _write_plots(out: Path, flight, estimates: dict, logged: dict, results: dict) -> None:
    """The trajectories over the map, the errors over time and the corrections, as PNG and in TensorBoard with the errors."""
    from torch.utils.tensorboard import SummaryWriter

    from xview.io.plots import save_figure
    from xview.sim.world import World

    world = World.load((flight.folder / flight.meta["world"]).resolve())
    x_min, x_max, y_min, y_max = world.extent
    step = max(1, max(world.shape) // 1500)
    figs = {
        "trajectories": trajectory_figure(flight, estimates, world.map_rgb[::step, ::step], (x_min, x_max, y_min, y_max)),
        "errors": error_figure(flight, estimates),
    }
    if logged:
        figs["corrections"] = correction_figure(logged)
    writer = SummaryWriter(str(out / "tensorboard"))
    for name, fig in figs.items():
        save_figure(fig, out / f"{name}.png", close=False)
        writer.add_figure(f"flight/{name}", fig)  # closes it
    for tag, value in scalars(results):
        writer.add_scalar(tag, value)
    writer.close()


def scalars(results: dict[str, dict[str, Any]]) -> list[tuple[str, float]]:
    """Each variant's figures as TensorBoard scalars (``flight/<variant>/<key>``), leaving out those that have no number
    (a filter that was lost and never found itself again has no ``relocalized_s``: None)."""
    return [(f"flight/{v}/{key}", float(value)) for v, r in results.items() for key, value in r.items() if isinstance(value, (int, float))]
