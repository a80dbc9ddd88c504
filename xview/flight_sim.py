"""The simulated flight of Table II: VO alone, and VO fused with each geolocalization variant.

Kept importable (tests, benchmarks); ``simulate_flight.py`` is its thin Hydra entry point.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from xview import geometry as G
from xview.data.datasets import ImageLoader
from xview.errors import ConfigError, DataError, DataNotFoundError, whole_number
from xview.geoloc.database import SatelliteDatabase, SatelliteMap
from xview.geoloc.localizer import RING_M, VARIANTS, Geolocalizer, checked_search_passes
from xview.geoloc.matcher import CropMatcher, MatcherSettings
from xview.geoloc.relocalize import RelocalizeSettings, Relocalizer
from xview.geoloc.surface import SurfaceHeight
from xview.geoloc.estimate import COMPONENTS, GeolocEstimate
from xview.io import atomic_write_bytes, read_csv, read_image, read_json
from xview.kalman import DEFAULT_PROCESS_NOISE, INCREMENT_FRAMES, POSITIONS, PoseKalman, checked_vo_scale, covariance_matrix
from xview.models.base import checkpoint_dict, load_checkpoint
from xview.models.slots import SLOT_CLASSES
from xview.provenance import code_version
from xview.vo import MonocularVO, VOTrajectory, align_to_ground_truth, noise_model_vo

log = logging.getLogger(__name__)

SLOTS = {"vo_scene": ("scene_ckpt", None), "vo_matcher": ("scene_ckpt", None), "vo_regression": ("scene_ckpt", "regression_ckpt"), "vo_hybrid": ("scene_ckpt", "hybrid_ckpt")}
LABELS = {"vo": "VO", "vo_scene": "VO + scene", "vo_matcher": "VO + matcher (SIFT on the scene network's best crops)", "vo_regression": "VO + camera regression", "vo_hybrid": "VO + camera hybrid", "vo_oracle": "VO + oracle (truth + Table I noise)"}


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
        raise DataNotFoundError(f"no flight at {folder} (flight.json missing); generate one with `python -m xview.sim.flight dataset=<name> flight=<paper|demo>`")
    meta = read_json(meta_path)
    if not meta.get("complete"):
        raise DataError(f"{folder}: the flight's generation was interrupted (flight.json complete: false); run it again to finish")
    rows = read_csv(folder / "trajectory.csv")
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    return Flight(folder, meta, col("t"), np.column_stack([col("x"), col("y"), col("z")]), col("heading_deg"), col("tilt_deg"), col("roll_deg"), [folder / r["image"] for r in rows])


def visual_odometry(flight: Flight, cfg: Mapping[str, Any]) -> tuple[VOTrajectory, float | None]:
    """VO of the flight, scaled and framed on the first ``align_distance_m`` of ground truth (DESIGN §6), and the seconds
    it took when it ran (a cache keeps them; None for a cache made before it did).

    ``kind: opencv`` is the real monocular VO; ``kind: noise_model`` a noise model
    of the true increments for fast tests only. The VO is given the nominal pinhole of the flight's
    camera, its focal length off by ``intrinsics_error`` (a share), and no lens distortion. Cached beside the flight.
    """
    kind = cfg["kind"]
    params = dict(cfg.get("params") or {})
    import xview.vo

    code = hashlib.sha1(b"".join(p.read_bytes() for p in sorted(Path(xview.vo.__file__).parent.glob("*.py")))).hexdigest()  # a changed VO never reuses an old cache
    error = float(cfg.get("intrinsics_error") or 0.0)
    if not -0.5 < error < 0.5:
        raise ConfigError(f"vo.intrinsics_error={error}: the VO's focal length error as a fraction of the true one, in (-0.5, 0.5) (e.g. 0.01: 1 % long)")
    described = {"kind": kind, "params": params, "align": cfg["align_distance_m"], "seed": cfg.get("seed", 0), "code": code, **({"intrinsics_error": error} if error else {})}
    key = hashlib.sha1(json.dumps(described, sort_keys=True).encode()).hexdigest()[:12]
    cache = flight.folder / f"vo_{kind}_{key}.npz"
    if cache.exists():
        z = np.load(cache)
        return VOTrajectory(z["positions"], z["rotations"], z["lost"], z["keyframes"]), (float(z["wall_s"]) if "wall_s" in z else None)  # caches made before it was kept: unknown
    t0 = time.perf_counter()
    k = G.intrinsics(flight.meta["camera"]["hfov_deg"], flight.meta["camera"]["width_px"], flight.meta["camera"]["height_px"])
    k[0, 0] *= 1.0 + error  # the calibration the VO is given: the nominal pinhole, its focal length off by vo.intrinsics_error
    k[1, 1] *= 1.0 + error  # (and no lens distortion, whatever flight.camera.effects filmed)
    if kind == "opencv":
        raw = MonocularVO(k, **params).run(read_image(p) for p in flight.frames)
        vo = align_to_ground_truth(raw, flight.positions, flight.rotations, float(cfg["align_distance_m"]))
    elif kind == "noise_model":
        vo = noise_model_vo(flight.positions, flight.rotations, np.random.default_rng(int(cfg.get("seed", 0))), **params)
    else:
        raise ConfigError(f"vo.kind={kind!r}: use opencv (the real VO) or noise_model (fast tests only)")
    if not np.isfinite(vo.positions).all():
        raise RuntimeError(f"visual odometry of {flight.folder} produced non-finite poses")
    wall = time.perf_counter() - t0
    log.info("VO (%s): %d frames in %.1f s, %d lost", kind, len(vo.positions), wall, int(vo.lost.sum()))
    buf = io.BytesIO()
    np.savez(buf, positions=vo.positions, rotations=vo.rotations, lost=vo.lost, keyframes=vo.keyframes, wall_s=wall)
    atomic_write_bytes(cache, buf.getvalue())
    return vo, wall


def loader_from_checkpoint(path: str | Path) -> ImageLoader:
    """The image size and normalisation a checkpoint was trained with."""
    hp = checkpoint_dict(path).get("datamodule_hyper_parameters") or {}
    return ImageLoader(int(hp.get("image_size", 224)), hp.get("mean", (0.485, 0.456, 0.406)), hp.get("std", (0.229, 0.224, 0.225)), hp.get("normalize", "dataset"))


def ring_m(geoloc_cfg: Mapping[str, Any]) -> float | list[float]:
    """``geoloc.ring_m`` (one radius or a list), its default where absent or null."""
    value = geoloc_cfg.get("ring_m")
    if value is None:
        return RING_M
    return float(value) if np.ndim(value) == 0 else [float(v) for v in value]


def ring_label(radii: float | list[float]) -> str:
    """``a 15 m ring`` or ``rings of 10 and 20 m``."""
    r = [f"{float(v):g}" for v in np.atleast_1d(radii)]
    return f"a {r[0]} m ring" if len(r) == 1 else "rings of " + ", ".join(r[:-1]) + f" and {r[-1]} m"


def make_geolocalizer(variant: str, db: SatelliteDatabase, ckpts: Mapping[str, str | None], geoloc_cfg: Mapping[str, Any]) -> Geolocalizer:
    """The Geolocalizer of a Table II variant from its checkpoints (``ckpts``: slot -> path) and the ``geoloc`` config."""
    scene_slot, camera_slot = SLOTS[variant]
    scene_path = ckpts.get(scene_slot)
    if scene_path is None:
        raise ConfigError(f"variant {variant} needs {scene_slot} (a checkpoint of model=scene)")
    scene = load_checkpoint(scene_path, SLOT_CLASSES[scene_slot], scene_slot)
    camera, camera_loader = None, None
    if camera_slot is not None:
        camera_path = ckpts.get(camera_slot)
        if camera_path is None:
            raise ConfigError(f"variant {variant} needs {camera_slot}")
        camera = load_checkpoint(camera_path, SLOT_CLASSES[camera_slot], camera_slot)
        camera_loader = loader_from_checkpoint(camera_path)
    return geolocalizer_for(db, scene, loader_from_checkpoint(scene_path), camera, camera_loader, geoloc_cfg, matcher_only=variant == "vo_matcher")


def geolocalizer_for(db: SatelliteDatabase, scene, scene_loader: ImageLoader, camera, camera_loader: ImageLoader | None, geoloc_cfg: Mapping[str, Any], matcher_only: bool = False) -> Geolocalizer:
    """The Geolocalizer of given networks over a flight's database with the ``geoloc`` config (``make_geolocalizer``'s, and
    ``make bench-geoloc``'s on networks it builds itself); ``matcher_only``: the vo_matcher variant (SIFT whatever geoloc.matcher says)."""
    meta = read_json(db.folder / "flight.json") if (db.folder / "flight.json").exists() else {}
    crops = str(geoloc_cfg.get("crops", "grid"))
    sat_map = SatelliteMap.load(db.folder) if crops == "map" and camera is not None else None
    matching = MatcherSettings.from_config(geoloc_cfg)
    if matcher_only and matching.kind is None:
        matching = dataclasses.replace(matching, kind="sift")  # the matcher's own row
    matcher = None
    if matching.kind is not None and (camera is not None or matcher_only):
        if not meta.get("network_camera") or not meta.get("satellite"):
            raise DataError(f"{db.folder / 'flight.json'} says no network_camera or satellite, which geoloc.matcher needs; regenerate the flight (python -m xview.sim.flight)")
        matcher = CropMatcher(matching, meta["network_camera"], meta["satellite"])
    return Geolocalizer(
        db, scene, scene_loader, camera, camera_loader, k=int(geoloc_cfg["k"]), min_variance=geoloc_cfg.get("min_variance"), max_offset_m=geoloc_cfg.get("max_offset_m"),
        frame_camera=meta.get("camera"), network_camera=meta.get("network_camera"), crops=crops, sat_map=sat_map, ring_m=ring_m(geoloc_cfg), satellite=meta.get("satellite"),
        look_point_min_variance=geoloc_cfg.get("look_point_min_variance"), weights=_key(geoloc_cfg, "weights", "inverse"),
        softmin_tau=float(_key(geoloc_cfg, "softmin_tau", 0.3)), look_point_from=_key(geoloc_cfg, "look_point_from", "network"),
        view_interpolation=str(_key(geoloc_cfg, "view_interpolation", "area")), search_passes=geoloc_cfg.get("search_passes"),
        surface=SurfaceHeight.from_config(geoloc_cfg.get("surface_height_m"), geoloc_cfg.get("surface_window_m"), db.folder, geoloc_cfg.get("dem")) if camera is not None else None,
        matcher=matcher,
    )


def _key(cfg: Mapping[str, Any], name: str, default):
    """``cfg[name]``, or ``default`` where absent or null (a config written before the key existed)."""
    value = cfg.get(name)
    return default if value is None else value


class NetworkCorrector:
    """One correction from the networks: frame ``i``'s image, the k crops around the filter's search centre (DESIGN §5);
    with ``relocalize`` settings, :meth:`relocalize` finds the frame over the whole database (:class:`~xview.geoloc.Relocalizer`)."""

    def __init__(self, geolocalizer: Geolocalizer, relocalize: RelocalizeSettings | None = None):
        self.geolocalizer = geolocalizer
        self.relocalizer = Relocalizer(geolocalizer, relocalize) if relocalize is not None and geolocalizer.camera is not None else None

    def __call__(self, flight: Flight, i: int, state: np.ndarray) -> GeolocEstimate:
        return self.geolocalizer.correct_at(read_image(flight.frames[i]), state)

    def relocalize(self, flight: Flight, i: int) -> GeolocEstimate | None:
        """A pose from frame ``i`` alone, over the whole database; None where this variant cannot (no camera network)."""
        return None if self.relocalizer is None else self.relocalizer(read_image(flight.frames[i]))


def sigma_from_mean_errors(errors: Mapping[str, float]) -> np.ndarray:
    """σ (5,) of (x, y, z, heading, tilt) for Gaussian errors with Table I's mean errors (``horizontal_m``, ``vertical_m``, ``heading_deg``, ``tilt_deg``).

    A 2-D horizontal error has the Rayleigh mean σ·√(π/2) (σ per axis); a 1-D
    one the half-normal mean σ·√(2/π).
    """
    h = float(errors["horizontal_m"]) / np.sqrt(np.pi / 2)
    return np.array([h, h] + [float(errors[k]) * np.sqrt(np.pi / 2) for k in ("vertical_m", "heading_deg", "tilt_deg")])


class OracleCorrector:
    """Corrections drawn from the true pose plus Gaussian noise: what the fusion gives with a network as good as Table I says.

    The errors are the mean absolute errors of Table I (``oracle.*``: horizontal
    m, vertical m, heading °, tilt °); each becomes the σ of a Gaussian with
    that mean error (:func:`sigma_from_mean_errors`). The covariance ``M`` is diag(σ²).
    It needs no network, so it also tests the filter on its own.

    ``oracle.look_point_m`` (beyond the paper; absent or null: none): each
    estimate also carries a look point, the true one plus Gaussian noise of
    that mean error (Table I's ``look_point_m``), with its covariance, so that
    a ``fusion.position=look_point`` filter takes what the look-point search
    measures, and the oracle tests that update instead of the camera position's.
    """

    def __init__(self, errors: Mapping[str, float], seed: int = 0):
        for key in ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg"):
            if not float(errors.get(key, -1)) > 0:
                raise ConfigError(f"oracle.{key}={errors.get(key)}: give the mean error of Table I, > 0")
        self.sigma = sigma_from_mean_errors(errors)
        self.look_point_m = oracle_look_point_m(errors)
        self.look_sigma = None if self.look_point_m is None else self.look_point_m / np.sqrt(np.pi / 2)  # Rayleigh, as the horizontal error
        self.rng = np.random.default_rng(seed)

    def relocalize(self, flight: Flight, i: int) -> GeolocEstimate:
        """The oracle knows where it is wherever the filter thinks it is: its correction of frame ``i``."""
        return self(flight, i, np.full(6, np.nan))

    def __call__(self, flight: Flight, i: int, state: np.ndarray) -> GeolocEstimate:
        noise = self.rng.normal(0.0, self.sigma)
        truth = np.array([*flight.positions[i], flight.heading[i], flight.tilt[i]])
        z = truth + noise
        look, look_cov = None, None
        if self.look_sigma is not None:  # drawn after the pose's noise: the pose's draws stay those of an oracle without it
            look = G.ground_point(flight.positions[i], flight.heading[i], flight.tilt[i]) + self.rng.normal(0.0, self.look_sigma, 2)
            look_cov = np.eye(2) * self.look_sigma**2
        return GeolocEstimate(position=z[:3], heading_deg=float(G.wrap_deg(z[3])), tilt_deg=float(z[4]), covariance=np.diag(self.sigma**2), measured=np.ones(5, bool), look_point=look, look_point_covariance=look_cov)


def oracle_look_point_m(oracle: Mapping[str, Any]) -> float | None:
    """``oracle.look_point_m``: None where absent or null, else a mean error > 0 (m), or a ConfigError naming the key."""
    value = oracle.get("look_point_m")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ConfigError(f"oracle.look_point_m={value!r}: give the mean look-point error of Table I (m, > 0), or null (no look point)")
    return float(value)


def floor_overrides(evaluate_metrics: str | Path, row: str = "hybrid", split: str = "val_jitter") -> list[str]:
    """``geoloc.min_variance=`` from an evaluate.py ``metrics.json``: M never claims less than ``row`` erred on ``split``.

    The mean errors become σ as the oracle reads them (:func:`sigma_from_mean_errors`), the floors σ².
    """
    sigma = sigma_from_mean_errors(_mean_errors(evaluate_metrics, row, split))
    return ["geoloc.min_variance=[" + ",".join(f"{s**2:.2f}" for s in sigma) + "]"]


def _mean_errors(evaluate_metrics: str | Path, row: str, split: str) -> dict[str, float]:
    """Table I's mean errors of ``row`` on ``split`` from an evaluate.py ``metrics.json``, keyed as ``oracle.*``."""
    m = read_json(evaluate_metrics)["camera"][row][split]
    return {k: float(m[f"{k}_mean"]) for k in ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg")}


def oracle_overrides(evaluate_metrics: str | Path, row: str = "hybrid", split: str = "val", look_point: bool = False) -> list[str]:
    """``oracle.*=`` overrides of simulate_flight.py from an evaluate.py ``metrics.json``: the errors of its ``row`` on ``split``;
    with ``look_point``, ``oracle.look_point_m`` too (its ``look_point_m`` mean), for a look-point filter."""
    over = [f"oracle.{k}={v:.3f}" for k, v in _mean_errors(evaluate_metrics, row, split).items()]
    if look_point:
        over.append(f"oracle.look_point_m={float(read_json(evaluate_metrics)['camera'][row][split]['look_point_m_mean']):.3f}")
    return over


#: Columns of a fusion's correction log (:func:`fuse`): one row per correction, metres and degrees; NaN where not measured.
CORRECTION_COLUMNS = (
    "frame", "t", "applied", "mahalanobis2",
    *(f"{c}_est" for c in COMPONENTS), *(f"{c}_sigma" for c in COMPONENTS),
    *(f"{c}_true" for c in COMPONENTS), *(f"{c}_prior" for c in COMPONENTS),
    "look_x_est", "look_y_est", "look_sigma", "look_x_true", "look_y_true",
)  # fmt: skip


@dataclass(frozen=True)
class FusionSettings:
    """The ``fusion`` config, checked (:func:`fusion_settings`): what :func:`fuse` runs with, and what a summary records."""

    increments: str  # the frame of the VO's increments (INCREMENT_FRAMES)
    take: np.ndarray  # (5,) bool: the correction components the filter takes (fusion.components)
    position: str  # camera or look_point (POSITIONS)
    keep_look_offset: bool
    correction_hz: float
    process_noise: float | list  # Q per frame as configured: a scalar, 6 variances or a 6 x 6 matrix
    components: list  # fusion.components as configured (all five where null)
    vo_scale: list | None = None  # the VO scale state's [variance at the start, variance a frame]; None: not estimated (the paper)
    process_noise_per_m: float | list | None = None  # variances added per metre of VO travel beside Q; None: none (the paper)
    relocalize: RelocalizeSettings | None = None  # lost detection and wide-area re-localization; None: off (the paper)
    start_offset_m: float = 0.0  # the filter starts this far from the true position (a kidnapped start; 0: known, the paper)
    start_heading_known: bool = True  # false: the filter starts with a random heading
    start_seed: int = 0  # the direction of the start's offset and its heading


def fusion_settings(fusion: Mapping[str, Any]) -> FusionSettings:
    """Check every key of the ``fusion`` config and return it as :class:`FusionSettings`.

    :func:`simulate` calls it before the (minute-long) VO run, so that an impossible value fails
    at once with a :class:`ConfigError` naming its key; :func:`fuse` calls it again for callers
    that fuse directly.
    """
    frame = str(fusion.get("increments", "world"))
    if frame not in INCREMENT_FRAMES:
        raise ConfigError(f"fusion.increments={frame!r}: use one of {INCREMENT_FRAMES}")
    take = taken_components(fusion)
    position = str(_key(fusion, "position", "camera"))
    if position not in POSITIONS:
        raise ConfigError(f"fusion.position={position!r}: use one of {POSITIONS}")
    keep_offset = _key(fusion, "keep_look_offset", False)
    if not isinstance(keep_offset, bool):
        raise ConfigError(f"fusion.keep_look_offset={keep_offset!r}: use true or false")
    if keep_offset and position != "look_point":
        raise ConfigError("fusion.keep_look_offset=true needs fusion.position=look_point (it changes the look-point update)")
    try:
        hz = float(fusion["correction_hz"])
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"fusion.correction_hz={fusion.get('correction_hz')!r}: give the correction rate in Hz, > 0") from None
    if not hz > 0:
        raise ConfigError(f"fusion.correction_hz={hz}: give the correction rate in Hz, > 0")
    missing = [key for key in ("init_variance", "process_noise") if fusion.get(key) is None]
    if missing:
        raise ConfigError(f"fusion.{missing[0]} is missing: give a scalar, 6 variances or a 6 x 6 matrix")
    scale = checked_vo_scale(fusion.get("vo_scale"))
    per_m = fusion.get("process_noise_per_m")
    PoseKalman(np.zeros(6), fusion["init_variance"], fusion["process_noise"], fusion.get("gate_chi2"), process_noise_per_m=per_m)  # the filter checks these, each a ConfigError naming its key
    start = dict(fusion.get("start") or {})
    unknown = sorted(set(start) - {"offset_m", "heading_known", "seed"})
    if unknown:
        raise ConfigError(f"fusion.start: unknown keys {unknown}; its keys are offset_m, heading_known, seed")
    offset, heading_known = float(start.get("offset_m", 0.0)), start.get("heading_known", True)
    if not offset >= 0 or not isinstance(heading_known, bool):
        raise ConfigError(f"fusion.start={start}: offset_m must be >= 0 metres and heading_known true or false")
    return FusionSettings(frame, take, position, keep_offset, hz, np.asarray(fusion["process_noise"], float).tolist(), [str(n) for n in _key(fusion, "components", COMPONENTS)], None if scale is None else list(scale),
                          None if per_m is None else np.asarray(per_m, float).tolist(), RelocalizeSettings.from_config(fusion.get("relocalize")), offset, heading_known,
                          whole_number("fusion.start.seed", start.get("seed", 0), "any seed", minimum=0))  # fmt: skip


def fuse(flight: Flight, vo: VOTrajectory, corrector: Callable[[Flight, int, np.ndarray], GeolocEstimate] | None, fusion: Mapping[str, Any]) -> tuple[np.ndarray, dict[str, Any], np.ndarray]:
    """Kalman filter over the flight (DESIGN §6): predict with VO increments every frame,
    correct with ``corrector(flight, i, predicted state)`` at ``fusion.correction_hz``.

    ``fusion.increments`` says in which frame the VO's increments enter the
    filter: ``world`` (the paper, DESIGN §6: ``p += Δp_VO``, ``R ← ΔR_VO·R``, both
    in the VO's world frame, so a VO whose heading has drifted moves the
    filter in its own drifted direction whatever the corrections say), or
    ``body`` (beyond the paper: the VO's motion in its own camera frame,
    re-expressed in the filter's orientation (``p += R̂·R_VOᵀ·Δp_VO``,
    ``R̂ ← R̂·R_VOᵀ·R'_VO``: :meth:`PoseKalman.predict` with ``frame="body"``), so a corrected heading also corrects the
    direction of travel).

    Returns (N, 6) estimated states (x, y, z, ψ, θ, φ); run statistics, among
    them what the corrections themselves are worth: their mean horizontal and
    heading errors against the truth, beside the σ their covariance ``M``
    claims (a filter trusts a correction by its claim); and the correction
    log, one row per correction (:data:`CORRECTION_COLUMNS`: the estimate, the
    σ that M claims, the truth and the filter's prediction it corrected).
    """
    settings = fusion_settings(fusion)
    frame = settings.increments
    delta_p, delta_r = vo.increments(frame)
    truth0 = np.array([*flight.positions[0], flight.heading[0], flight.tilt[0], flight.roll[0]])
    kf = PoseKalman(start_state(truth0, settings), np.asarray(fusion["init_variance"], float), fusion["process_noise"], fusion.get("gate_chi2"), settings.vo_scale, settings.process_noise_per_m)
    watch = LostWatch(settings.relocalize, lost=settings.start_offset_m > 0 or not settings.start_heading_known)
    relocalize = getattr(corrector, "relocalize", None) if settings.relocalize is not None else None
    every = max(1, int(round(float(flight.meta["rate_hz"]) / settings.correction_hz)))
    states = np.empty((len(flight.t), 6))
    states[0] = kf.state
    corrections, latency, matched = 0, 0.0, 0
    log_rows: list[np.ndarray] = []
    for i in range(1, len(flight.t)):
        kf.predict(delta_p[i - 1], delta_r[i - 1], frame)
        if corrector is not None and i % every == 0:
            prior = kf.state[:5]
            t0 = time.perf_counter()
            if watch.lost and relocalize is not None:  # the whole database, then a fresh start from the pose found
                found = relocalize(flight, i)
                if found is not None:
                    kf.reset(np.r_[found.position, found.heading_deg, found.tilt_deg, 0.0], np.square(settings.relocalize.reset_sigma))
                    watch.relocalized(flight, i, kf.state)
                latency += time.perf_counter() - t0
                states[i] = kf.state
                continue
            estimate = corrector(flight, i, kf.state)
            latency += time.perf_counter() - t0
            if estimate is None:  # the matcher alone found no pose: no correction this time
                states[i] = kf.state
                continue
            matched += estimate.source == "matcher"
            applied, m2 = _correct(kf, estimate, settings)
            corrections += applied
            watch.corrected(flight, i, applied, m2, kf.covariance)
            log_rows.append(_log_row(flight, i, estimate, applied, m2, prior))
        states[i] = kf.state
    log = np.array(log_rows) if log_rows else np.empty((0, len(CORRECTION_COLUMNS)))
    n = len(range(every, len(flight.t), every)) if corrector is not None else 0
    stats = {"corrections": corrections, "rejected": kf.num_rejected, "mean_correction_s": latency / n if n else 0.0, "attempted": n, "matched": matched}
    if kf.vo_scale is not None and corrector is not None:
        stats["vo_scale_final"] = kf.vo_scale  # the VO's travel scaled by this at the end of the flight
    if settings.relocalize is not None:
        stats["events"] = watch.events
    stats |= correction_quality(log)
    return states, stats, log


def start_state(truth: np.ndarray, settings: FusionSettings) -> np.ndarray:
    """The filter's first state: the true one (the paper), or ``fusion.start``'s kidnapped one: ``start_offset_m`` away in a
    direction drawn from ``start_seed``, and with a heading drawn from it where ``start_heading_known`` is false."""
    x0 = truth.copy()
    rng = np.random.default_rng([settings.start_seed, 3001])
    bearing, heading = rng.uniform(0.0, 2.0 * np.pi), rng.uniform(-180.0, 180.0)
    x0[:2] += settings.start_offset_m * np.array([np.sin(bearing), np.cos(bearing)])
    if not settings.start_heading_known:
        x0[3] = heading
    return x0


class LostWatch:
    """Whether the filter is lost (``fusion.relocalize``): ``lost_after`` corrections in a row rejected or with a squared
    Mahalanobis innovation past ``lost_chi2``, or a horizontal σ past ``lost_sigma_m``. ``events`` logs each change:
    ``{"t", "frame", "event": lost | relocalized, "error_m"}`` (the filter's horizontal error then)."""

    def __init__(self, settings: RelocalizeSettings | None, lost: bool = False):
        self.settings, self.strikes, self.events = settings, 0, []
        self.lost = bool(lost and settings is not None)
        if self.lost:
            self.events.append({"t": 0.0, "frame": 0, "event": "lost", "error_m": None})

    def corrected(self, flight: Flight, i: int, applied: bool, m2: float, covariance: np.ndarray) -> None:
        s = self.settings
        if s is None:
            return
        self.strikes = self.strikes + 1 if (not applied or not m2 <= s.lost_chi2) else 0
        sigma = float(np.sqrt(max(covariance[0, 0], covariance[1, 1])))
        if self.strikes >= s.lost_after or sigma > s.lost_sigma_m:
            self.lost, self.strikes = True, 0
            self.events.append({"t": float(flight.t[i]), "frame": i, "event": "lost", "error_m": None})
            log.info("lost at t = %.1f s (frame %d): %s", flight.t[i], i, f"sigma {sigma:.0f} m" if sigma > s.lost_sigma_m else f"{s.lost_after} large innovations in a row")

    def relocalized(self, flight: Flight, i: int, state: np.ndarray) -> None:
        self.lost = False
        error = float(np.hypot(*(state[:2] - flight.positions[i, :2])))
        self.events.append({"t": float(flight.t[i]), "frame": i, "event": "relocalized", "error_m": error})
        log.info("re-localized at t = %.1f s (frame %d), %.1f m from the truth", flight.t[i], i, error)


def _correct(kf: PoseKalman, estimate: GeolocEstimate, settings: FusionSettings) -> tuple[bool, float]:
    """One correction of ``kf`` with the components of ``estimate`` the filter takes (``fusion.components``): whether it was applied, and its squared Mahalanobis innovation."""
    take = settings.take
    taken = estimate if (estimate.measured <= take).all() else dataclasses.replace(estimate, measured=estimate.measured & take)
    if estimate.measured.any() and not taken.measured.any():  # fusion.components takes none of what it measured (e.g. the scene-only variant's x, y)
        return False, np.nan
    return kf.update(taken, settings.position, settings.keep_look_offset), kf.last_mahalanobis2


def _log_row(flight: Flight, i: int, estimate: GeolocEstimate, applied: bool, m2: float, prior: np.ndarray) -> np.ndarray:
    """A row of the correction log (:data:`CORRECTION_COLUMNS`): what the corrector measured, taken or not."""
    sigma = np.where(estimate.measured, np.sqrt(np.abs(np.diag(estimate.covariance))), np.nan)
    truth = np.array([*flight.positions[i], flight.heading[i], flight.tilt[i]])
    look = (*estimate.look_point, np.sqrt(0.5 * np.trace(estimate.look_point_covariance))) if estimate.look_point is not None else (np.nan,) * 3
    return np.concatenate([[i, flight.t[i], float(applied), m2], np.where(estimate.measured, estimate.vector, np.nan), sigma, truth, prior, look, G.ground_point(flight.positions[i], flight.heading[i], flight.tilt[i])])


def taken_components(fusion: Mapping[str, Any]) -> np.ndarray:
    """(5,) bool: which of a correction's components the filter takes, from ``fusion.components`` (absent or null: all five, the paper)."""
    names = fusion.get("components")
    if names is None:
        return np.ones(len(COMPONENTS), bool)
    if isinstance(names, str):
        raise ConfigError(f"fusion.components={names!r}: give a list, e.g. [x, y, z] (null: all, the paper)")
    names = [str(n) for n in names]
    unknown = [n for n in names if n not in COMPONENTS]
    if unknown or not names:
        raise ConfigError(f"fusion.components={names}: name one or more of {list(COMPONENTS)} (null: all, the paper)")
    return np.array([c in names for c in COMPONENTS])


def log_columns(log: np.ndarray) -> dict[str, np.ndarray]:
    """A correction log's columns by name (:data:`CORRECTION_COLUMNS`), with the derived ones: ``horizontal_m`` (the estimate's
    error), ``sigma_m`` (√ of the mean of M's x and y variances) and ``look_point_m`` (the look point's error)."""
    col = {c: log[:, j] for j, c in enumerate(CORRECTION_COLUMNS)}
    col["horizontal_m"] = np.hypot(col["x_est"] - col["x_true"], col["y_est"] - col["y_true"])
    col["sigma_m"] = np.sqrt(0.5 * (col["x_sigma"] ** 2 + col["y_sigma"] ** 2))
    col["look_point_m"] = np.hypot(col["look_x_est"] - col["look_x_true"], col["look_y_est"] - col["look_y_true"])
    return col


def correction_quality(log: np.ndarray) -> dict[str, float]:
    """What a correction log's corrections are worth: mean horizontal, look point and heading errors against the truth, and the mean σ that M claims (:func:`log_columns`)."""
    col = log_columns(log)
    out: dict[str, float] = {}
    horizontal = np.isfinite(col["x_est"])
    if horizontal.any():
        out["correction_horizontal_m"] = float(np.mean(col["horizontal_m"][horizontal]))
        out["correction_sigma_m"] = float(np.mean(col["sigma_m"][horizontal]))
    look = np.isfinite(col["look_x_est"])
    if look.any():
        out["correction_look_point_m"] = float(np.mean(col["look_point_m"][look]))
    heading = np.isfinite(col["heading_est"])
    if heading.any():
        out["correction_heading_deg"] = float(np.mean(np.abs(G.angle_diff_deg(col["heading_est"][heading], col["heading_true"][heading]))))
    return out


def errors(flight: Flight, states: np.ndarray) -> dict[str, float]:
    """Table II figures: RMSE of position (m, % of length; and its horizontal and vertical parts), heading (wrapped) and tilt (°)."""
    d = states[:, :3] - flight.positions
    pos = np.sqrt(np.mean(np.sum(d**2, axis=1)))
    heading = np.sqrt(np.mean(G.angle_diff_deg(states[:, 3], flight.heading) ** 2))
    tilt = np.sqrt(np.mean((states[:, 4] - flight.tilt) ** 2))
    horizontal, vertical = np.sqrt(np.mean(np.sum(d[:, :2] ** 2, axis=1))), np.sqrt(np.mean(d[:, 2] ** 2))
    minute = flight.t <= flight.t[0] + 60.0, flight.t >= flight.t[-1] - 60.0  # whether the error stays bounded over a long flight
    first, last = (float(np.sqrt(np.mean(np.sum(d[m, :3] ** 2, axis=1)))) for m in minute)
    return {"position_rmse_m": float(pos), "position_rmse_pct": float(100 * pos / flight.length_m), "horizontal_rmse_m": float(horizontal), "vertical_rmse_m": float(vertical),
            "heading_rmse_deg": float(heading), "tilt_rmse_deg": float(tilt), "first_minute_rmse_m": first, "last_minute_rmse_m": last}  # fmt: skip


def relocalization(flight: Flight, states: np.ndarray, events: list[dict]) -> dict[str, float | None]:
    """How a lost filter found itself: the time of its first re-localization (s; None where it never did) and the horizontal
    RMSE and largest error after it (m)."""
    found = next((e for e in events if e["event"] == "relocalized"), None)
    if found is None:
        return {"relocalized_s": None, "after_horizontal_rmse_m": None, "after_horizontal_max_m": None, "relocalizations": 0}
    after = np.hypot(*(states[found["frame"] :, :2] - flight.positions[found["frame"] :, :2]).T)
    return {"relocalized_s": float(found["t"]), "after_horizontal_rmse_m": float(np.sqrt(np.mean(after**2))), "after_horizontal_max_m": float(after.max()),
            "relocalizations": sum(e["event"] == "relocalized" for e in events)}  # fmt: skip


def rmse_cell(result: dict[str, float], unit: str = "") -> str:
    """A Table II cell from :func:`errors`' figures: ``position<unit> (horizontal / vertical)``, metres."""
    return f"{result['position_rmse_m']:.2f}{unit} ({result['horizontal_rmse_m']:.2f} / {result['vertical_rmse_m']:.2f})"


#: The paper's Table II (DESIGN §7): position RMSE m (% of length), heading and tilt RMSE °.
PAPER_TABLE_II = {"vo": (141.8, 5.5, 3.2, 10.9), "vo_scene": (97.6, 3.8, 3.2, 10.9), "vo_regression": (73.3, 2.8, 4.6, 7.5), "vo_hybrid": (36.0, 1.4, 4.0, 8.1)}


def process_noise_label(q) -> str | None:
    """``diag(0.1, 0.1, 0.01, …)`` for a ``fusion.process_noise`` (scalar, 6 variances or a 6 x 6 matrix); None where it is the paper's."""
    if q is None:
        return None
    q = covariance_matrix("fusion.process_noise", q, 6)  # what PoseKalman makes of it
    if not np.allclose(q, np.diag(np.diag(q))):
        return "a full 6 x 6 matrix"
    return None if np.allclose(np.diag(q), DEFAULT_PROCESS_NOISE) else f"diag({', '.join(f'{v:g}' for v in np.diag(q))})"


def table_ii_markdown(summary: Mapping[str, Any]) -> str:
    """Table II from a simulation summary (``table_ii.json``), with the paper's rows beside ours."""
    cam = summary.get("camera") or {}
    res = f", frames {cam['width_px']}x{cam['height_px']} px at {cam['hfov_deg']:g}°" if cam else ""
    if summary.get("max_offset_m"):
        res += f"; camera variants: the candidates within {summary['max_offset_m']:g} m"
    if summary.get("crops") == "map":
        crops = 1 + (int(summary["k"]) - 1) * int(np.size(summary["ring_m"]))
        res += f"; camera variants: crops cut from the map on the predicted look point and {ring_label(summary['ring_m'])} ({crops} crops)"
        if int(summary.get("search_passes") or 1) > 1:
            res += f", {summary['search_passes']} passes, each about the look point of the one before"
    if summary.get("weights") == "softmin":
        res += ", weighted by the softmin of the scene distances"
    if summary.get("look_point_from") == "centres":
        res += ", the look point among the crop centres"
    if summary.get("surface_height_m"):
        h = summary["surface_height_m"]
        res += f", on the surfaces {'of the true height map' if h == 'dsm' else 'of the DEM' if h == 'dem' else f'{float(h):g} m'} above the ground"
    if summary.get("position") == "look_point":
        res += "; the filter takes the camera variants' look point"
    if summary.get("components") and list(summary["components"]) != list(COMPONENTS):
        res += " and " + ", ".join(summary["components"])
    if summary.get("keep_look_offset"):
        res += ", its altitude moving the tilt (the look offset z·tanθ kept)"
    if process_noise_label(summary.get("process_noise")):
        res += f"; Q = {process_noise_label(summary['process_noise'])} a frame"
    if summary.get("vo_scale"):
        res += f"; the VO's scale a seventh state (σ {np.sqrt(summary['vo_scale'][0]) * 100:.1f} % at the start)"
    matcher = summary.get("matcher") or {}
    if matcher.get("kind"):
        res += (f"; the camera variants with the matcher ({matcher['kind']} on the {matcher['crops']} best crops, taken at ≥ {matcher['min_inliers']} inliers "
                f"within {matcher['max_error_px']:g} px)")
    if summary.get("view_interpolation", "area") != "area":
        res += f"; the networks see each frame brought down by `{summary['view_interpolation']}` interpolation"
    lines = [
        f"# Table II — simulated flight ({summary.get('city', '?')}, {summary['frames']} frames, {summary['length_m']:.0f} m{res}; k = {summary['k']})",
        "",
        f"Generated by `{summary['command']}`.",
        "",
        "| method | position RMSE | heading RMSE | tilt RMSE | paper |",
        "|---|---|---|---|---|",
    ]
    for v, r in summary["results"].items():
        p = PAPER_TABLE_II.get(v)
        paper = f"{p[0]:.1f} m ({p[1]:.1f} %), {p[2]:.1f}°, {p[3]:.1f}°" if p else "—"
        lines.append(f"| {LABELS[v]} | {r['position_rmse_m']:.1f} m ({r['position_rmse_pct']:.1f} %) | {r['heading_rmse_deg']:.1f}° | {r['tilt_rmse_deg']:.1f}° | {paper} |")
    lines += ["", f"VO lost {summary['vo_lost_frames']} of {summary['frames']} frames. Paper: Detroit, Google Earth, ORB-SLAM2."]
    found = [(v, r) for v, r in summary["results"].items() if "relocalized_s" in r]
    if found:
        said = lambda r: "never re-localized" if r["relocalized_s"] is None else f"re-localized at {r['relocalized_s']:.0f} s, then {r['after_horizontal_rmse_m']:.1f} m RMSE ({r['relocalizations']} times in all)"  # noqa: E731
        lines += ["", "Lost and found (`fusion.relocalize`): " + "; ".join(f"{LABELS[v]} {said(r)}" for v, r in found) + "."]
    shares = [(v, st["matched"], st["attempted"]) for v, st in (summary.get("stats") or {}).items() if st.get("matched") or v == "vo_matcher"]
    if shares:
        lines += ["", "Corrections from the matcher: " + ", ".join(f"{m} of {n} ({LABELS[v]})" for v, m, n in shares) + "."]
    scales = [(v, st["vo_scale_final"]) for v, st in (summary.get("stats") or {}).items() if "vo_scale_final" in st]
    if scales:
        lines += ["", "The VO's travel scaled at the end of the flight by " + ", ".join(f"{k:.3f} ({LABELS[v]})" for v, k in scales) + "."]
    quality = [(v, st) for v, st in (summary.get("stats") or {}).items() if "correction_horizontal_m" in st]
    if quality:
        look = any("correction_look_point_m" in st for _, st in quality)
        lines += ["", "The corrections themselves (the filter weighs each by the σ its covariance M claims):", ""]
        lines += ["| method | mean horizontal error | σ claimed by M | mean heading error |" + (" mean look point error |" if look else ""), "|---|---|---|---|" + ("---|" if look else "")]
        for v, st in quality:
            heading = f"{st['correction_heading_deg']:.1f}°" if "correction_heading_deg" in st else "—"
            row = f"| {LABELS[v]} | {st['correction_horizontal_m']:.1f} m | {st['correction_sigma_m']:.1f} m | {heading} |"
            if look:
                row += f" {st['correction_look_point_m']:.1f} m |" if "correction_look_point_m" in st else " — |"
            lines.append(row)
    return "\n".join(lines) + "\n"


def trajectory_figure(flight: Flight, estimates: Mapping[str, np.ndarray], world_map: np.ndarray | None = None, extent=None):
    """Top view of every trajectory over the map, with the ground truth."""
    from xview.viz import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 7))
    if world_map is not None:
        ax.imshow(world_map, extent=extent, alpha=0.8)
    ax.plot(flight.positions[:, 0], flight.positions[:, 1], "k-", lw=2.5, label="ground truth")
    for v, s in estimates.items():
        ax.plot(s[:, 0], s[:, 1], lw=1.3, label=LABELS[v])
    ax.plot(*flight.positions[0, :2], "go", ms=8, label="start")
    pad = 150.0
    ax.set_xlim(flight.positions[:, 0].min() - pad, flight.positions[:, 0].max() + pad)
    ax.set_ylim(flight.positions[:, 1].min() - pad, flight.positions[:, 1].max() + pad)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def error_figure(flight: Flight, estimates: Mapping[str, np.ndarray]):
    """Position and heading error against time."""
    from xview.viz import pyplot

    plt = pyplot()
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for v, s in estimates.items():
        a.plot(flight.t, np.linalg.norm(s[:, :3] - flight.positions, axis=1), label=LABELS[v])
        b.plot(flight.t, np.abs(G.angle_diff_deg(s[:, 3], flight.heading)), label=LABELS[v])
    a.set_ylabel("position error (m)")
    b.set_ylabel("heading error (°)")
    b.set_xlabel("time (s)")
    a.legend(fontsize=8)
    fig.tight_layout()
    return fig


def correction_figure(logs: Mapping[str, np.ndarray]):
    """Each variant's corrections against the truth: their east/north errors (a bias shows as an off-centre cloud), and horizontal error over time beside the σ that M claims (and the look point's, for the camera networks)."""
    from xview.viz import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(2, len(logs), figsize=(3.6 * len(logs), 6.6), squeeze=False)
    for j, (v, log) in enumerate(logs.items()):
        col = log_columns(log)
        ex, ey = col["x_est"] - col["x_true"], col["y_est"] - col["y_true"]
        top, bottom = axes[0, j], axes[1, j]
        applied = col["applied"] > 0.5
        rejected = ~applied & np.isfinite(col["mahalanobis2"])  # gated out; the rest were not taken (fusion.components)
        top.scatter(ex[applied], ey[applied], s=6, alpha=0.6, label="applied")
        if rejected.any():
            top.scatter(ex[rejected], ey[rejected], s=6, alpha=0.6, c="tab:red", label="rejected by the gate")
        if (~applied & ~rejected).any():
            top.scatter(ex[~applied & ~rejected], ey[~applied & ~rejected], s=6, alpha=0.6, c="0.5", label="not taken (fusion.components)")
        top.plot(np.nanmean(ex), np.nanmean(ey), "k+", ms=14, mew=2, label=f"mean ({np.nanmean(ex):.1f}, {np.nanmean(ey):.1f}) m")
        top.axhline(0, c="0.7", lw=0.8)
        top.axvline(0, c="0.7", lw=0.8)
        top.set_aspect("equal", adjustable="datalim")
        top.set_title(LABELS[v], fontsize=9)
        top.set_xlabel("east error (m)")
        top.set_ylabel("north error (m)")
        top.legend(fontsize=7)
        bottom.plot(col["t"], col["horizontal_m"], lw=0.9, label="horizontal error")
        bottom.plot(col["t"], col["sigma_m"], lw=0.9, label="σ claimed by M")
        if np.isfinite(col["look_x_est"]).any():  # camera networks: where they put the look point, what fusion.position=look_point takes
            bottom.plot(col["t"], col["look_point_m"], lw=0.9, label="look point error")
            bottom.plot(col["t"], col["look_sigma"], lw=0.9, ls="--", label="look point σ")
        bottom.set_xlabel("time (s)")
        bottom.set_ylabel("m")
        bottom.legend(fontsize=7)
    fig.tight_layout()
    return fig


def flight_summary(flight: Flight) -> dict[str, Any]:
    """What a Table II summary records of the flight itself."""
    duration = float(flight.t[-1] - flight.t[0] + 1 / flight.meta["rate_hz"])
    return {"flight": str(flight.folder), "city": flight.meta.get("city"), "camera": flight.meta.get("camera"), "frames": len(flight.t), "length_m": flight.length_m, "duration_s": duration}


def check_surface(recorded: Mapping[str, Any], settings: FusionSettings, variants: Sequence[str]) -> None:
    """``geoloc.surface_height_m`` moves the camera variants' look point, which only a look-point search gives
    (``geoloc.look_point_from=centres``) and only a look-point filter takes (``fusion.position=look_point``): else a ConfigError, before anything loads."""
    if recorded.get("surface_height_m") is None or not any(v in SLOTS and SLOTS[v][1] is not None for v in variants):
        return
    if settings.position != "look_point":
        raise ConfigError(f"geoloc.surface_height_m={recorded['surface_height_m']} moves the search's look point, which only fusion.position=look_point takes (fusion.position={settings.position}): set geoloc.surface_height_m=null")
    SurfaceHeight.check_use(recorded["surface_height_m"], str(recorded.get("look_point_from")))  # the Geolocalizer's own rule, before any network loads


def correction_settings(geoloc: Mapping[str, Any], settings: FusionSettings) -> dict[str, Any]:
    """What a Table II summary records of the corrections' settings (``geoloc`` and the checked ``fusion``), each key with its default filled in."""
    surface, window = SurfaceHeight.checked(geoloc.get("surface_height_m"), geoloc.get("surface_window_m"))
    return {
        "k": int(geoloc["k"]),
        "max_offset_m": geoloc.get("max_offset_m"),
        "crops": geoloc.get("crops", "grid"),
        "ring_m": ring_m(geoloc),
        "min_variance": list(geoloc.get("min_variance") or []),
        "weights": _key(geoloc, "weights", "inverse"),
        "look_point_from": _key(geoloc, "look_point_from", "network"),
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
        "relocalize": None if settings.relocalize is None else dataclasses.asdict(settings.relocalize),
        "start": {"offset_m": settings.start_offset_m, "heading_known": settings.start_heading_known, "seed": settings.start_seed},
        "matcher": dataclasses.asdict(MatcherSettings.from_config(dict(geoloc))),
    }


def simulate(cfg: Mapping[str, Any], out: Path, command: str = "python simulate_flight.py") -> dict[str, Any]:
    """Run every requested variant over the flight; write Table II, plots and TensorBoard into ``out``."""
    code = code_version()  # as the run starts
    from xview.sim.world import World
    from xview.viz import save_figure

    out.mkdir(parents=True, exist_ok=True)
    flight = load_flight(cfg["flight_dir"])
    db = SatelliteDatabase.load(flight.folder)
    ckpts = {s: cfg.get(s) for s in ("scene_ckpt", "hybrid_ckpt", "regression_ckpt")}
    variants = list(cfg["variants"])
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ConfigError(f"variants: unknown {unknown}; use any of {list(VARIANTS)}")
    settings = fusion_settings(cfg["fusion"])  # before the networks load and the VO runs: a bad fusion key fails now, not a minute later
    recorded = correction_settings(cfg["geoloc"], settings)
    check_surface(recorded, settings, variants)
    correctors: dict[str, Callable] = {}
    for v in variants:  # every checkpoint slot is checked before the (long) VO run
        if v == "vo_oracle":
            correctors[v] = OracleCorrector(cfg["oracle"], int(cfg["oracle"].get("seed", 0)))
        elif v != "vo":
            correctors[v] = NetworkCorrector(make_geolocalizer(v, db, ckpts, cfg["geoloc"]), settings.relocalize)
    vo, vo_wall = visual_odometry(flight, cfg["vo"])
    if vo.lost.all():
        raise RuntimeError(f"visual odometry lost track over the whole flight {flight.folder}")
    estimates, results, stats, logs = {}, {}, {}, {}
    for v in variants:
        t0 = time.perf_counter()
        estimates[v], stats[v], logs[v] = fuse(flight, vo, correctors.get(v), cfg["fusion"])
        stats[v]["wall_s"] = time.perf_counter() - t0
        results[v] = errors(flight, estimates[v])
        if "events" in stats[v]:
            results[v] |= relocalization(flight, estimates[v], stats[v]["events"])
        log.info("%-24s position RMSE %.1f m (%.1f %%), heading %.1f°, tilt %.1f° (%.1f s)", LABELS[v], results[v]["position_rmse_m"], results[v]["position_rmse_pct"], results[v]["heading_rmse_deg"], results[v]["tilt_rmse_deg"], stats[v]["wall_s"])
    if "vo_oracle" in variants:
        recorded["oracle_look_point_m"] = correctors["vo_oracle"].look_point_m
    summary = {**flight_summary(flight), **recorded, "vo_lost_frames": int(vo.lost.sum()), "vo_wall_s": vo_wall, "results": results, "stats": stats, "command": command, "code": code}
    atomic_write_bytes(out / "table_ii.json", (json.dumps(summary, indent=2) + "\n").encode())
    atomic_write_bytes(out / "table_ii.md", table_ii_markdown(summary).encode())
    header = "frame,t," + ",".join(f"{v}_{c}" for v in variants for c in ("x", "y", "z", "heading_deg", "tilt_deg"))
    rows = [f"{i},{flight.t[i]:.3f}," + ",".join(f"{estimates[v][i, j]:.3f}" for v in variants for j in range(5)) for i in range(len(flight.t))]
    atomic_write_bytes(out / "trajectories.csv", ("\n".join([header, *rows]) + "\n").encode())
    logged = {v: rows for v, rows in logs.items() if len(rows)}  # (not `log`: the module's logger)
    lines = ["variant," + ",".join(CORRECTION_COLUMNS)] + [f"{v}," + ",".join(f"{x:.4f}" for x in row) for v, rows in logged.items() for row in rows]
    atomic_write_bytes(out / "corrections.csv", ("\n".join(lines) + "\n").encode())
    world = World.load((flight.folder / flight.meta["world"]).resolve())
    x_min, x_max, y_min, y_max = world.extent
    step = max(1, max(world.shape) // 1500)
    figs = {"trajectories": trajectory_figure(flight, estimates, world.map_rgb[::step, ::step], (x_min, x_max, y_min, y_max)), "errors": error_figure(flight, estimates)}
    if logged:
        figs["corrections"] = correction_figure(logged)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(out / "tensorboard"))
    for name, fig in figs.items():
        save_figure(fig, out / f"{name}.png", close=False)
        writer.add_figure(f"flight/{name}", fig)  # closes it
    for v, r in results.items():
        for key, value in r.items():
            writer.add_scalar(f"flight/{v}/{key}", value)
    writer.close()
    return summary
