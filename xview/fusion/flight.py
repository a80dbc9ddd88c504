"""A flight as the fusion reads it: its frames, truth and camera, and its visual odometry (DESIGN §6)."""

from __future__ import annotations

import hashlib
import io
import json
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from xview import geometry as G
from xview.data.datasets import ImageLoader
from xview.errors import ConfigError, DataError, DataNotFoundError
from xview.io import atomic_write_bytes, prefetched, read_csv, read_image, read_json
from xview.models.base import checkpoint_dict
from xview.vo import MonocularVO, VOTrajectory, apply_similarity, ground_truth_similarity, noise_model_vo

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Flight:
    folder: Path
    meta: dict
    t: np.ndarray  # (N,) s
    positions: np.ndarray  # (N, 3) m, world frame
    heading: np.ndarray  # (N,) deg
    tilt: np.ndarray
    roll: np.ndarray
    frames: list[Path]

    @property
    def rotations(self) -> np.ndarray:
        return G.rotation_wc(self.heading, self.tilt, self.roll)

    @property
    def length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.positions[:, :2], axis=0), axis=1)))


def load_flight(folder: str | Path) -> Flight:
    folder = Path(folder)
    meta_path = folder / "flight.json"
    if not meta_path.exists():
        raise DataNotFoundError(
            f"no flight at {folder} (flight.json missing); generate one with `python -m xview.sim.flight dataset=<name> flight=<paper|demo>`"
        )
    meta = read_json(meta_path)
    if not meta.get("complete"):
        raise DataError(f"{folder}: the flight's generation was interrupted (flight.json complete: false); run it again to finish")
    rows = read_csv(folder / "trajectory.csv")
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    return Flight(
        folder,
        meta,
        col("t"),
        np.column_stack([col("x"), col("y"), col("z")]),
        col("heading_deg"),
        col("tilt_deg"),
        col("roll_deg"),
        [folder / r["image"] for r in rows],
    )


#: vo.output: the trajectories of a VO run (xview.vo.VOTrajectories), each with what the filter reads in it.
VO_OUTPUTS = {
    "final": "its final trajectory, refined and interpolated as the paper's",
    "online": "each frame's pose as the VO gave it at that frame, causal",
}


def vo_output(cfg: Mapping[str, Any]) -> str:
    """The ``vo.output`` a ``vo`` config node names (``final`` where it names none), refused unless it is one of :data:`VO_OUTPUTS`."""
    output = cfg.get("output", "final")
    if output not in VO_OUTPUTS:
        raise ConfigError(f"vo.output={output!r}: use " + " or ".join(f"{k} ({v})" for k, v in VO_OUTPUTS.items()))
    return output


def visual_odometry(flight: Flight, cfg: Mapping[str, Any]) -> tuple[VOTrajectory, float | None]:
    """VO of the flight, scaled and framed on the first ``align_distance_m`` of ground truth (DESIGN §6), and the seconds
    it took when it ran (a cache keeps them; None for a cache made before it did).

    ``kind: opencv`` is the real monocular VO; ``kind: noise_model`` a noise model
    of the true increments for fast tests only. The VO is given the nominal pinhole of the flight's
    camera, its focal length off by ``intrinsics_error`` (a share), and no lens distortion; with ``undistort``
    (beyond the paper) it also has the lens's calibrated radial distortion (the flight's ``camera.effects.distortion``)
    and undistorts each frame before tracking, as a real VO does with its calibration. Cached beside the flight; ``cache: false``
    runs it again, timed, and rewrites the cache (a real-time measurement). ``output`` picks which of the run's two
    trajectories the filter reads (:class:`~xview.vo.VOTrajectories`): ``final`` (the paper's practice: the keyframes
    as the run ended with them, the frames between interpolated) or ``online`` (each frame's pose as the VO gave it at that
    frame: causal, what a filter flying with it reads); one run gives both, and the cache keeps both.
    """
    kind = cfg["kind"]
    output = vo_output(cfg)
    params = dict(cfg.get("params") or {})
    import xview.vo

    code = hashlib.sha1(
        b"".join(p.read_bytes() for p in sorted(Path(xview.vo.__file__).parent.glob("*.py")))
    ).hexdigest()  # a changed VO never reuses an old cache
    error = float(cfg.get("intrinsics_error") or 0.0)
    if not -0.5 < error < 0.5:
        raise ConfigError(f"vo.intrinsics_error={error}: the VO's focal length error as a fraction of the true one, in (-0.5, 0.5) (e.g. 0.01: 1 % long)")
    undistort = cfg.get("undistort", False)
    if not isinstance(undistort, bool):
        raise ConfigError(f"vo.undistort={undistort!r}: use true (the VO undistorts each frame with the lens's calibration) or false")
    lens = tuple((flight.meta["camera"].get("effects") or {}).get("distortion") or (0.0, 0.0)) if undistort else (0.0, 0.0)
    described = {
        "kind": kind,
        "params": params,
        "align": cfg["align_distance_m"],
        "seed": cfg.get("seed", 0),
        "code": code,
        **({"intrinsics_error": error} if error else {}),
        **({"undistort": list(lens)} if any(lens) else {}),
    }
    key = hashlib.sha1(json.dumps(described, sort_keys=True).encode()).hexdigest()[:12]
    cache = flight.folder / f"vo_{kind}_{key}.npz"
    reuse = cfg.get("cache", True)
    if not isinstance(reuse, bool):
        raise ConfigError(f"vo.cache={reuse!r}: use true (reuse the VO cached beside the flight) or false (run it again and time it)")
    z = np.load(cache) if reuse and cache.exists() else None
    prefix = "online_" if output == "online" and kind == "opencv" else ""  # a noise model's two outputs are one
    if z is not None and prefix + "positions" in z:  # (a cache without the online poses is run again)
        return VOTrajectory(z[prefix + "positions"], z[prefix + "rotations"], z["lost"], z["keyframes"]), (
            float(z["wall_s"]) if "wall_s" in z else None
        )  # caches made before it was kept: unknown
    t0 = time.perf_counter()
    k = G.intrinsics(flight.meta["camera"]["hfov_deg"], flight.meta["camera"]["width_px"], flight.meta["camera"]["height_px"])
    k[0, 0] *= 1.0 + error  # the calibration the VO is given: the nominal pinhole, its focal length off by vo.intrinsics_error
    k[1, 1] *= 1.0 + error  # (and no lens distortion, whatever flight.camera.effects filmed)
    if kind == "opencv":
        if any(lens):  # undistorted in colour, then grey: the pixels the VO's own conversion gave
            remap = _undistorter(k, flight.meta["camera"], lens)
            read = lambda p: cv2.cvtColor(remap(read_image(p)), cv2.COLOR_RGB2GRAY)  # noqa: E731
        else:
            read = lambda p: read_image(p, grey=True)  # noqa: E731
        raw = MonocularVO(k, **params).trajectories(prefetched(read, flight.frames))  # decoded on a thread of its own, ahead of the VO
        # One similarity for both, fitted on the final trajectory's first align_distance_m: those keyframes leave the
        # window a few keyframes later and are never revised after, so a flight knows the fit then (the online poses
        # of the first frames hold the start until the VO initialises: no fit of their own).
        similarity = ground_truth_similarity(raw.final, flight.positions, flight.rotations, float(cfg["align_distance_m"]))
        vo, online = apply_similarity(raw.final, similarity), apply_similarity(raw.online, similarity)
    elif kind == "noise_model":  # a model of increments: nothing is revised, so both outputs are the one trajectory
        vo = online = noise_model_vo(flight.positions, flight.rotations, np.random.default_rng(int(cfg.get("seed", 0))), **params)
    else:
        raise ConfigError(f"vo.kind={kind!r}: use opencv (the real VO) or noise_model (fast tests only)")
    if not (np.isfinite(vo.positions).all() and np.isfinite(online.positions).all()):
        raise RuntimeError(f"visual odometry of {flight.folder} produced non-finite poses")
    wall = time.perf_counter() - t0
    log.info("VO (%s): %d frames in %.1f s, %d lost", kind, len(vo.positions), wall, int(vo.lost.sum()))
    buf = io.BytesIO()
    arrays = dict(positions=vo.positions, rotations=vo.rotations, lost=vo.lost, keyframes=vo.keyframes, wall_s=wall)
    if online is not vo:
        arrays.update(online_positions=online.positions, online_rotations=online.rotations)
    np.savez(buf, **arrays)
    atomic_write_bytes(cache, buf.getvalue())
    return (online if output == "online" else vo), wall


def _undistorter(k: np.ndarray, camera: Mapping[str, Any], distortion) -> Callable[[np.ndarray], np.ndarray]:
    """A frame as an ideal pinhole of ``k`` films it: every pixel taken from where the lens (radial ``distortion``) put it."""
    from xview.sim.camera_effects import undistortion_maps

    mx, my = undistortion_maps(k, int(camera["width_px"]), int(camera["height_px"]), distortion)
    return lambda frame: cv2.remap(frame, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def undistorted(frames, k: np.ndarray, camera: Mapping[str, Any], distortion) -> Any:
    """Each frame as an ideal pinhole of ``k`` films it (:func:`_undistorter`)."""
    remap = _undistorter(k, camera, distortion)
    for frame in frames:
        yield remap(frame)


def loader_from_checkpoint(path: str | Path) -> ImageLoader:
    """The image size and normalisation a checkpoint was trained with."""
    hp = checkpoint_dict(path).get("datamodule_hyper_parameters") or {}
    return ImageLoader(
        int(hp.get("image_size", 224)), hp.get("mean", (0.485, 0.456, 0.406)), hp.get("std", (0.229, 0.224, 0.225)), hp.get("normalize", "dataset")
    )
