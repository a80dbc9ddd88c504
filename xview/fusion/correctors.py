"""What corrects the filter: the networks through a Geolocalizer, or an oracle (the truth plus Table I's errors)."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from xview import geometry as G
from xview.data.datasets import ImageLoader
from xview.errors import ConfigError, DataError
from xview.fusion.flight import Flight, loader_from_checkpoint
from xview.geoloc.calibration import NetworkBias, network_bias, per_network
from xview.geoloc.database import SatelliteDatabase, SatelliteMap
from xview.geoloc.estimate import GeolocEstimate
from xview.geoloc.localizer import FlightContext, Geolocalizer, LocalizerSettings
from xview.geoloc.matcher import CropMatcher, MatcherSettings
from xview.geoloc.relocalize import Relocalizer, RelocalizeSettings
from xview.geoloc.surface import SurfaceHeight
from xview.io import read_image, read_json
from xview.models.base import load_checkpoint
from xview.models.slots import SLOT_CLASSES

log = logging.getLogger(__name__)

SLOTS = {
    "vo_scene": ("scene_ckpt", None),
    "vo_matcher": ("scene_ckpt", None),
    "vo_regression": ("scene_ckpt", "regression_ckpt"),
    "vo_hybrid": ("scene_ckpt", "hybrid_ckpt"),
}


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
    floors = network_min_variance(geoloc_cfg)  # checked for every variant: a bad value fails whichever variant runs
    biases = network_bias(geoloc_cfg, CAMERA_NETWORKS)  # checked for every variant too
    network = camera_slot.removesuffix("_ckpt") if camera_slot is not None else None
    own = floors.get(network) if network is not None else None
    if own is not None:  # this camera network's M floored at its own errors, not the shared geoloc.min_variance
        geoloc_cfg = {**geoloc_cfg, "min_variance": own}
    return geolocalizer_for(
        db, scene, loader_from_checkpoint(scene_path), camera, camera_loader, geoloc_cfg, matcher_only=variant == "vo_matcher", bias=biases.get(network)
    )


#: The camera networks ``geoloc.network_min_variance`` may name.
CAMERA_NETWORKS = tuple(camera.removesuffix("_ckpt") for _, camera in SLOTS.values() if camera is not None)


def network_min_variance(geoloc_cfg: Mapping[str, Any]) -> dict[str, list[float]]:
    """``geoloc.network_min_variance``: camera network (hybrid, regression) -> its own five floors of M, in place of
    ``geoloc.min_variance`` for its variant (beyond the paper; absent or null: none); a ConfigError naming the key otherwise."""
    floors: dict[str, list[float]] = {}
    for name, values in per_network(geoloc_cfg, "network_min_variance", CAMERA_NETWORKS, "{regression: [...]}").items():
        try:
            vals = [] if isinstance(values, (str, Mapping)) else [float(v) for v in values]
        except (TypeError, ValueError):
            vals = []
        if len(vals) != 5 or not all(0 < v < math.inf for v in vals):
            raise ConfigError(f"geoloc.network_min_variance.{name}={values!r}: give five floors > 0 (m² for x, y, z; deg² for heading, tilt)")
        floors[name] = vals
    return floors


def geolocalizer_for(
    db: SatelliteDatabase,
    scene,
    scene_loader: ImageLoader,
    camera,
    camera_loader: ImageLoader | None,
    geoloc_cfg: Mapping[str, Any],
    matcher_only: bool = False,
    bias: NetworkBias | None = None,
) -> Geolocalizer:
    """The Geolocalizer of given networks over a flight's database with the ``geoloc`` config (``make_geolocalizer``'s, and
    ``make bench-geoloc``'s on networks it builds itself); ``matcher_only``: the vo_matcher variant (SIFT whatever geoloc.matcher says).
    It reads ``geoloc.min_variance`` as given: ``geoloc.network_min_variance`` is applied by :func:`make_geolocalizer`, which knows the network,
    and passes the camera network's ``geoloc.network_bias`` as ``bias``."""
    meta = read_json(db.folder / "flight.json") if (db.folder / "flight.json").exists() else {}
    crops = str(geoloc_cfg.get("crops", "grid"))
    settings = LocalizerSettings.from_config(geoloc_cfg)
    searches = camera is not None or settings.scene_searches(False, matcher_only)  # the variant cuts its crops about the look point
    sat_map = SatelliteMap.load(db.folder) if crops == "map" and searches else None
    matching = MatcherSettings.from_config(geoloc_cfg)
    if matcher_only and matching.kind is None:
        matching = dataclasses.replace(matching, kind="sift")  # the matcher's own row
    matcher = None
    if matching.kind is not None and (camera is not None or matcher_only):
        if not meta.get("network_camera") or not meta.get("satellite"):
            raise DataError(
                f"{db.folder / 'flight.json'} says no network_camera or satellite, which geoloc.matcher needs; "
                "regenerate the flight (python -m xview.sim.flight)"
            )
        matcher = CropMatcher(matching, meta["network_camera"], meta["satellite"])
    surface = None
    if searches:
        surface = SurfaceHeight.from_config(geoloc_cfg.get("surface_height_m"), geoloc_cfg.get("surface_window_m"), db.folder, geoloc_cfg.get("dem"))
    flight = FlightContext(meta.get("camera"), meta.get("network_camera"), sat_map, meta.get("satellite"))
    return Geolocalizer(db, scene, scene_loader, camera, camera_loader, settings, flight=flight, surface=surface, matcher=matcher, bias=bias)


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
        return GeolocEstimate(
            position=z[:3],
            heading_deg=float(G.wrap_deg(z[3])),
            tilt_deg=float(z[4]),
            covariance=np.diag(self.sigma**2),
            measured=np.ones(5, bool),
            look_point=look,
            look_point_covariance=look_cov,
        )


def oracle_look_point_m(oracle: Mapping[str, Any]) -> float | None:
    """``oracle.look_point_m``: None where absent or null, else a mean error > 0 (m), or a ConfigError naming the key."""
    value = oracle.get("look_point_m")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ConfigError(f"oracle.look_point_m={value!r}: give the mean look-point error of Table I (m, > 0), or null (no look point)")
    return float(value)


def floor_overrides(evaluate_metrics: str | Path, row: str = "hybrid", split: str = "val_jitter") -> list[str]:
    """``geoloc.min_variance=`` from an evaluate.py ``metrics.json``: M never claims less than ``row`` erred on ``split``
    (:func:`floors_list`)."""
    return [f"geoloc.min_variance={floors_list(evaluate_metrics, row, split)}"]


def floors_list(evaluate_metrics: str | Path, row: str, split: str) -> str:
    """``[σx², σy², σz², σψ², σθ²]`` (two decimals, as an override writes it) of ``row``'s mean errors on ``split``: the mean
    errors become σ as the oracle reads them (:func:`sigma_from_mean_errors`)."""
    sigma = sigma_from_mean_errors(_mean_errors(evaluate_metrics, row, split))
    return "[" + ",".join(f"{s**2:.2f}" for s in sigma) + "]"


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
