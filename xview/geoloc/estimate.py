"""Numeric core of one cross-view geolocalization correction (DESIGN §5, paper eq. 3–4).

The networks run elsewhere; this module turns their outputs for the ``k``
nearest satellite images into one global pose estimate and its covariance ``M``
for the Kalman correction (:mod:`xview.fusion.kalman`).

Frames and units (DESIGN §1): world ``x`` east, ``y`` north, ``z`` up, metres;
satellite centres are ground points (``z = 0``); relative positions are the
UAV relative to the satellite centre, so a global position is
``(centre + r_xy, r_z)``. Headings are compass degrees in ``[−180, 180)``, tilts
degrees from nadir. Variances are m² for positions and deg² for angles.

Measurement components, in order: ``(x, y, z, heading, tilt)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from xview.errors import ConfigError
from xview.geometry import angle_diff_deg, circular_mean_deg, look_point_offset

#: Names of the five measurement components, in order.
COMPONENTS = ("x", "y", "z", "heading", "tilt")

#: Default variance floors of ``M``: (x, y, z) m², heading deg², tilt deg².
DEFAULT_MIN_VARIANCE = (1.0, 1.0, 1.0, 1.0, 1.0)

#: Where an estimate's look point comes from (:func:`weighted_pose`).
LOOK_POINTS = ("network", "centres")

#: Feature distances below this count as this (weights ``1/d`` stay finite).
DISTANCE_EPS = 1e-9


@dataclass(frozen=True)
class GeolocEstimate:
    """One global pose measurement for the filter.

    Attributes:
        position: (3,) metres, world frame; NaN where not measured.
        heading_deg: compass degrees in ``[−180, 180)``; NaN if not measured.
        tilt_deg: degrees from nadir; NaN if not measured.
        covariance: (5, 5) over ``(x, y, z, heading, tilt)``, m² and deg²;
            positive definite on the measured components, NaN elsewhere.
        measured: (5,) bool, which components the filter should correct.
        look_point: (2,) metres, world frame: where the estimate puts the
            optical axis's ground point (camera networks only; None otherwise).
            A filter may take it instead of the horizontal position
            (``fusion.position=look_point``, :meth:`xview.fusion.kalman.PoseKalman.update`).
        look_point_covariance: (2, 2) m², its covariance.
        source: ``networks`` (the scene and camera networks) or ``matcher``
            (the classical pose on the best crops, ``geoloc.matcher``).
    """

    position: np.ndarray
    heading_deg: float
    tilt_deg: float
    covariance: np.ndarray
    measured: np.ndarray
    look_point: np.ndarray | None = None
    look_point_covariance: np.ndarray | None = None
    source: str = "networks"  # what made it: "networks", or "matcher" (geoloc.matcher)

    @property
    def vector(self) -> np.ndarray:
        """(5,) measurement ``(x, y, z, heading, tilt)`` (NaN where not measured)."""
        return np.array([*self.position, self.heading_deg, self.tilt_deg], dtype=np.float64)


def nearest_satellites(db_xy: np.ndarray, position_xy: np.ndarray, k: int) -> np.ndarray:
    """Indices (k,) of the ``k`` database centres nearest to ``position_xy``, nearest first.

    Args:
        db_xy: (M, 2) satellite image centres, metres, world frame.
        position_xy: (2,) horizontal position (the filter's prediction), metres.
        k: how many (config ``geoloc.k``; paper: 9).
    """
    db_xy = np.asarray(db_xy, dtype=np.float64)
    position_xy = np.asarray(position_xy, dtype=np.float64)
    if db_xy.ndim != 2 or db_xy.shape[1] != 2:
        raise ValueError(f"db_xy has shape {db_xy.shape}: expected (M, 2) satellite centres")
    if position_xy.shape != (2,):
        raise ValueError(f"position_xy has shape {position_xy.shape}: expected (2,)")
    m = db_xy.shape[0]
    if not 1 <= k <= m:
        raise ConfigError(f"geoloc.k={k}: must be in [1, {m}], the size of the satellite database")
    dist2 = np.sum((db_xy - position_xy) ** 2, axis=1)
    # Stable sort: equidistant centres keep database order (reproducible picks).
    return np.argsort(dist2, kind="stable")[:k]


def weighted_pose(
    centres: np.ndarray,
    rel: np.ndarray,
    heading_deg: np.ndarray,
    tilt_deg: np.ndarray,
    distances: np.ndarray,
    min_variance: Sequence[float] = DEFAULT_MIN_VARIANCE,
    look_point_min_variance: Sequence[float] | None = None,
    weights: np.ndarray | None = None,
    look_point_from: str = "network",
) -> GeolocEstimate:
    """Weighted global pose of ``k`` camera-network estimates (paper eq. 3 and 4).

    Args:
        centres: (k, 2) satellite centres, metres, world frame.
        rel: (k, 3) estimated UAV position relative to each centre, metres.
        heading_deg: (k,) estimated headings, compass degrees.
        tilt_deg: (k,) estimated tilts, degrees from nadir.
        distances: (k,) scene-network feature distances ``d_i ≥ 0``.
        min_variance: (5,) floors of the variances of ``(x, y, z, heading, tilt)``,
            m² and deg², so that ``M`` is never singular.
        look_point_min_variance: (2,) floors of the look point's (x, y) variances, m²; None: ``min_variance[:2]``.
        weights: (k,) weights of the estimates instead of paper eq. 3's ``1/d_i``
            (e.g. :func:`softmin_weights`; beyond the paper).
        look_point_from: ``network``: each estimate's look point is its
            centre plus the network's offset (:func:`~xview.geometry.look_point_offset`);
            ``centres``: the crop centres alone, so the look point is where
            the weights put it among the candidates (a search; beyond the paper).
    Returns:
        Position and tilt weighted by ``1/d_i`` (or ``weights``), heading by the
        weighted circular mean; covariance ``M`` is block diagonal
        (position 3×3, heading, tilt): the plain, unweighted sample covariance
        (normalised by ``k − 1``) of the ``k`` estimates, as paper eq. 4 writes
        ``cov(p̂^i)`` with no weights; heading deviations are wrapped and taken
        from the unweighted circular mean. All five components are measured.
        With k ≤ 3 the position block is always rank deficient; the floor
        makes it invertible; M stays this unweighted spread with ``weights``
        too. The look point is the weighted mean of the estimates' look
        points, its covariance their weighted covariance, floored like M.
    """
    if look_point_from not in LOOK_POINTS:
        raise ConfigError(f"geoloc.look_point_from={look_point_from!r}: use one of {LOOK_POINTS}")
    w = _candidate_weights(distances, weights)
    k = w.shape[0]
    centres = _check_shape("centres", centres, (k, 2))
    rel = _check_shape("rel", rel, (k, 3))
    heading = _check_shape("heading_deg", heading_deg, (k,))
    tilt = _check_shape("tilt_deg", tilt_deg, (k,))
    floors = _check_shape("min_variance", min_variance, (5,))

    positions = np.column_stack([centres + rel[:, :2], rel[:, 2]])
    look_points = centres + look_point_offset(rel, heading, tilt) if look_point_from == "network" else centres
    look_floors = floors[:2] if look_point_min_variance is None else _check_shape("look_point_min_variance", look_point_min_variance, (2,))
    look_point, look_cov = _weighted_look_point(look_points, w, look_floors)
    heading_dev = angle_diff_deg(heading, circular_mean_deg(heading))
    cov = np.zeros((5, 5))
    cov[:3, :3] = _floored_covariance(positions, floors[:3])
    cov[3:4, 3:4] = _floored_covariance(heading_dev[:, None], floors[3:4])
    cov[4:, 4:] = _floored_covariance(tilt[:, None], floors[4:])
    return GeolocEstimate(
        position=w @ positions / w.sum(),
        heading_deg=float(circular_mean_deg(heading, w)),
        tilt_deg=float(w @ tilt / w.sum()),
        covariance=cov,
        measured=np.ones(5, dtype=bool),
        look_point=look_point,
        look_point_covariance=look_cov,
    )


def softmin_weights(distances: np.ndarray, tau: float) -> np.ndarray:
    """(k,) weights ``exp(−(z_i − min z)/τ)`` of the standardised distances ``z = (d − mean d)/std d`` (beyond the paper).

    Paper eq. 3's ``1/d_i`` barely tells apart candidates whose distances
    differ by a few percent, as a crop centred a few metres off the look point does from
    one centred on it; standardising within the correction makes ``τ`` a
    sharpness free of the feature scale (τ → 0: the nearest candidate alone;
    τ → ∞: all equal). Equal distances give equal weights.
    """
    d = np.asarray(distances, dtype=np.float64)
    _weights(d)  # the same checks
    if not tau > 0:
        raise ConfigError(f"geoloc.softmin_tau={tau}: must be > 0")
    spread = d.std()
    if not spread > DISTANCE_EPS:
        return np.ones_like(d)
    z = (d - d.mean()) / spread
    return np.exp(-(z - z.min()) / tau)


def scene_only_pose(
    centres: np.ndarray,
    distances: np.ndarray,
    min_variance: Sequence[float] = DEFAULT_MIN_VARIANCE,
) -> GeolocEstimate:
    """Scene-network-only estimate: the satellite centres are the position estimates.

    Corrects horizontal position only (the paper's VO + scene baseline):
    ``position[:2]`` is the ``1/d_i`` weighted mean of the centres, the (x, y)
    block of the covariance their plain sample covariance floored by
    ``min_variance[:2]`` (m²); z, heading and tilt are NaN and unmeasured.

    Args:
        centres: (k, 2) satellite centres, metres, world frame.
        distances: (k,) scene-network feature distances ``d_i ≥ 0``.
        min_variance: (5,) variance floors as in :func:`weighted_pose` (only x, y used).
    """
    w = _weights(distances)
    centres = _check_shape("centres", centres, (w.shape[0], 2))
    floors = _check_shape("min_variance", min_variance, (5,))
    cov = np.full((5, 5), np.nan)
    cov[:2, :2] = _floored_covariance(centres, floors[:2])
    return GeolocEstimate(
        position=np.array([*(w @ centres / w.sum()), np.nan]),
        heading_deg=float("nan"),
        tilt_deg=float("nan"),
        covariance=cov,
        measured=np.array([True, True, False, False, False]),
    )


def scene_search_pose(
    centres: np.ndarray,
    distances: np.ndarray,
    weights: np.ndarray | None = None,
    look_point_min_variance: Sequence[float] = DEFAULT_MIN_VARIANCE[:2],
) -> GeolocEstimate:
    """Scene-network-only estimate of a look-point search (beyond the paper; ``geoloc.scene_only=search``): the crops were
    cut about the predicted look point, so their weighted centre estimates the look point, not the camera.

    ``look_point`` is the ``weights``-weighted mean of the centres (None: ``1/d_i``), its covariance their weighted
    covariance floored by ``look_point_min_variance`` (m², x and y): what a camera variant's search gives with
    ``look_point_from=centres``. Only x and y are measured; ``position[:2]`` is the look point itself until the caller
    takes the predicted look offset off it (:meth:`~xview.geoloc.Geolocalizer.correct_at`).
    """
    w = _candidate_weights(distances, weights)
    centres = _check_shape("centres", centres, (w.shape[0], 2))
    floors = _check_shape("look_point_min_variance", look_point_min_variance, (2,))
    look, look_cov = _weighted_look_point(centres, w, floors)
    cov = np.full((5, 5), np.nan)
    cov[:2, :2] = look_cov
    return GeolocEstimate(
        position=np.array([*look, np.nan]),
        heading_deg=float("nan"),
        tilt_deg=float("nan"),
        covariance=cov,
        measured=np.array([True, True, False, False, False]),
        look_point=look,
        look_point_covariance=look_cov,
    )


def _candidate_weights(distances: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """(k,) weights of the candidates: ``weights`` as given (checked against ``distances``' shape), else paper eq. 3's ``1/d_i``."""
    w = _weights(distances) if weights is None else _check_shape("weights", weights, np.shape(distances))
    if not (np.all(np.isfinite(w)) and np.all(w >= 0) and w.sum() > 0):
        raise ValueError(f"weights must be finite, >= 0 and not all 0, got {w}")
    return w


def _weighted_look_point(points: np.ndarray, w: np.ndarray, floors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``w``-weighted mean of (k, 2) look points and their weighted covariance, floored by ``floors`` (m², x and y)."""
    look = w @ points / w.sum()
    dev = points - look
    return look, _floor_eigenvalues((w[:, None] * dev).T @ dev / w.sum(), floors)


def _weights(distances: np.ndarray) -> np.ndarray:
    """(k,) weights ``1/d_i`` of paper eq. 3, with ``d_i`` floored at :data:`DISTANCE_EPS`."""
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 1 or d.shape[0] < 1:
        raise ValueError(f"distances has shape {d.shape}: expected (k,) with k >= 1")
    if not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError(f"distances must be finite and >= 0 (feature distances), got {d}")
    return 1.0 / np.maximum(d, DISTANCE_EPS)


def _floored_covariance(samples: np.ndarray, floors: np.ndarray) -> np.ndarray:
    """Sample covariance (n, n) of (k, n) samples, made ``⪰ C`` and ``⪰ diag(floors)``.

    Flooring only the diagonal would leave degenerate spreads (all estimates on
    a line) singular, so the eigenvalues are floored in coordinates scaled by
    ``1/sqrt(floors)``. For k = 1 the sample covariance is taken as 0.
    """
    k, n = samples.shape
    return _floor_eigenvalues(np.cov(samples, rowvar=False).reshape(n, n) if k > 1 else np.zeros((n, n)), floors)


def _floor_eigenvalues(cov: np.ndarray, floors: np.ndarray) -> np.ndarray:
    """``cov`` (n, n) made ``⪰ diag(floors)`` by flooring its eigenvalues in coordinates scaled by ``1/sqrt(floors)``."""
    if np.any(floors <= 0):
        raise ValueError(f"min_variance must be > 0 (m², deg²), got {floors}")
    scale = np.sqrt(floors)
    eigval, eigvec = np.linalg.eigh(cov / np.outer(scale, scale))
    whitened = (eigvec * np.maximum(eigval, 1.0)) @ eigvec.T
    return whitened * np.outer(scale, scale)


def _check_shape(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as float64, or a ValueError naming ``name`` and both shapes."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} has shape {arr.shape}: expected {shape}")
    return arr
