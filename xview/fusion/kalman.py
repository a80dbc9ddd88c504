"""Kalman filter fusing visual odometry with cross-view geolocalization (DESIGN §6).

State ``X = (x, y, z, ψ, θ, φ)``: position in metres (world frame: ``x`` east,
``y`` north, ``z`` up), heading ``ψ`` in compass degrees ``[−180, 180)``, tilt
``θ`` in degrees from nadir, roll ``φ`` in degrees (DESIGN §1). The prediction
applies the VO increments (``F = I`` on the covariance, ``P += Q``); the
correction takes a :class:`~xview.geoloc.estimate.GeolocEstimate` with
``H`` = the rows of ``I₆`` of its measured components and ``R = M`` (the
paper), or its look point through ``g(x)`` (an extended Kalman update,
:meth:`PoseKalman.update` with ``position="look_point"``).

Beyond the paper, ``vo_scale`` adds a seventh state ``k``, the factor by which
the VO's travel is to be scaled (``p += k·Δp``): a monocular VO's scale, fixed
once on the first 100 m, drifts by several percent over a flight, and the
corrections then measure it through the cross-covariance the prediction builds
between ``k`` and the position.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import ArrayLike

from xview.errors import ConfigError
from xview.geoloc.estimate import COMPONENTS, GeolocEstimate
from xview.geometry import ground_point, heading_tilt_roll, rotation_wc, wrap_deg

#: State index of the heading (also its index among the measured components).
HEADING = 3
#: State index of the tilt.
TILT = 4
#: State index of the roll.
ROLL = 5

#: Default process noise variance per predict step (paper: Q = diag(0.01 × 6)), m² and deg².
DEFAULT_PROCESS_NOISE = 0.01

#: Frames a VO increment can be given in (:meth:`PoseKalman.predict`).
INCREMENT_FRAMES = ("world", "body")

#: What a correction's horizontal position can be (:meth:`PoseKalman.update`).
POSITIONS = ("camera", "look_point")

#: Lowest altitude (m) the tilt is solved at when an update keeps the look offset (:meth:`PoseKalman.update`).
_MIN_ALTITUDE_M = 1.0

#: Tolerance of the rotation check on ΔR (VO output may be float32).
_ROTATION_TOL = 1e-5


class PoseKalman:
    """6-DoF pose filter wrapping ``filterpy.kalman.KalmanFilter(dim_x=6, dim_z=5)``.

    Args:
        x0: (6,) initial state ``(x, y, z, ψ, θ, φ)``, metres and degrees.
        p0: initial covariance: a scalar, (6,) variances or a (6, 6) matrix, m² and deg².
        process_noise: ``Q`` added at every predict: a scalar, (6,) variances
            or a (6, 6) matrix (default ``diag(0.01 × 6)``).
        gate_chi2: if set, corrections whose squared Mahalanobis innovation
            ``yᵀ S⁻¹ y`` exceeds it are rejected; pick it for the number of
            measured components (e.g. χ²₀.₉₉₉: 20.5 for 5, 13.8 for 2).
        vo_scale: ``(variance at the start, variance added a frame)`` of the
            VO's scale factor ``k`` (starting at 1), estimated as a seventh
            state (beyond the paper); None: the paper's six states.
        process_noise_per_m: beyond the paper (None: off): variances added
            per metre of the VO's travel (a scalar, (6,) or (6, 6), m² and deg²
            a metre), beside ``Q``: a VO drifts with the distance it covers,
            not with the frames it sees, so a fast stretch earns more
            uncertainty than a slow one.
        adaptive_noise: beyond the paper (None: off): ``(corrections, max)``.
            ``Q`` and the per-metre noise are scaled by how much larger the
            innovations are than the filter predicts: the mean over about
            ``corrections`` corrections (an exponential average, rejected ones
            included) of ``yᵀS⁻¹y`` per measured component, clipped to
            ``[1, max]``. A VO that drifts faster than ``Q`` says makes the
            filter too sure of itself, and a sure filter rejects the
            corrections that would pull it back; this lets one ``Q`` serve a
            good VO and a poor one.
        adaptive_bias: beyond the paper (False: off; needs ``adaptive_noise``):
            ``Q``'s scale also follows the innovations' *mean*, not only their
            size: the average over the same ``corrections`` of the whitened
            innovation ``L⁻¹y`` (``S = LLᵀ``), whose squared norm per
            component a consistent filter keeps near ``α/(2−α)``
            (``α = 1/corrections``). A VO that drifts steadily makes every
            innovation point the same way long before any one of them is
            large against a noisy fix's ``R``; the ratio of the two is the
            scale (the larger of it and the size's).
        travel_jacobian: beyond the paper (False: ``F = I``, the paper's);
            with ``frame="body"`` increments, the prediction's Jacobian over
            the orientation, ``∂(R(ψ, θ, φ)·Δp)/∂(ψ, θ, φ)``, enters ``F``: the
            travel follows the filter's heading and tilt, so ``P`` learns how
            an orientation error moves the position, and the position and
            altitude corrections then correct the heading and tilt through
            that cross-covariance (an extended Kalman prediction). A VO whose
            rotation drifts faster than any orientation correction holds it
            is steered back by where the fixes find it.
        gate_heading_deg: beyond the paper (None: off): a correction whose
            heading lies further than this (degrees) from the filter's is
            rejected, before ``adaptive_noise`` reads its innovation. A camera
            network's heading errs by a degree or two on most pairs and by tens
            of degrees on a few; with ``fusion.position=camera`` such a heading
            also puts its camera position tens of metres off (it turns the look
            offset ``z·tanθ`` about the look point), and a filter whose ``P``
            the drift has grown takes both within ``gate_chi2``.

    Counters ``num_applied`` and ``num_rejected`` count corrections;
    ``last_mahalanobis2`` is the gate statistic of the latest ``update``.
    """

    def __init__(
        self,
        x0: ArrayLike,
        p0: ArrayLike,
        process_noise: ArrayLike = DEFAULT_PROCESS_NOISE,
        gate_chi2: float | None = None,
        vo_scale: ArrayLike | None = None,
        process_noise_per_m: ArrayLike | None = None,
        adaptive_noise: ArrayLike | None = None,
        travel_jacobian: bool = False,
        adaptive_bias: bool = False,
        gate_heading_deg: float | None = None,
    ) -> None:
        x0 = _vector("x0", x0, 6)
        if gate_heading_deg is not None and (
            isinstance(gate_heading_deg, bool) or not isinstance(gate_heading_deg, (int, float)) or not 0 < gate_heading_deg <= 180
        ):
            raise ConfigError(f"fusion.gate_heading_deg={gate_heading_deg!r}: give degrees in (0, 180], or null (no heading gate)")
        self.gate_heading_deg = None if gate_heading_deg is None else float(gate_heading_deg)
        if not isinstance(travel_jacobian, bool):
            raise ConfigError(f"fusion.travel_jacobian={travel_jacobian!r}: use true or false")
        self.travel_jacobian = travel_jacobian
        if not isinstance(adaptive_bias, bool):
            raise ConfigError(f"fusion.adaptive_bias={adaptive_bias!r}: use true or false")
        if adaptive_bias and adaptive_noise is None:
            raise ConfigError("fusion.adaptive_bias=true needs fusion.adaptive_noise ([corrections, max scale]): it scales the same Q")
        self.adaptive_bias = adaptive_bias
        self._bias: np.ndarray | None = None  # the average whitened innovation (adaptive_bias), per row of the latest layout
        self._bias_rows: tuple = ()  # the state component of each of its rows
        self.adaptive = checked_adaptive_noise(adaptive_noise)
        self.q_scale, self._nis = 1.0, 1.0  # the scale of Q, and the average innovation per component it follows
        self.q_per_m = None if process_noise_per_m is None else _config_matrix("process_noise_per_m", process_noise_per_m)
        p0, q = (_config_matrix(key, value) for key, value in (("init_variance", p0), ("process_noise", process_noise)))
        try:
            np.linalg.cholesky(p0)
        except np.linalg.LinAlgError:
            raise ConfigError("fusion.init_variance (p0): must be symmetric positive definite") from None
        if gate_chi2 is not None and (isinstance(gate_chi2, bool) or not isinstance(gate_chi2, (int, float)) or not gate_chi2 > 0):
            raise ConfigError(f"fusion.gate_chi2={gate_chi2!r}: must be > 0 or null (no gating)")
        scale = checked_vo_scale(vo_scale)
        self._n = 6 if scale is None else 7
        self._kf = KalmanFilter(dim_x=self._n, dim_z=5)
        if scale is None:
            self._kf.x, self._kf.P, self._kf.Q = x0[:, None], p0, q
        else:  # k starts at 1 (the VO's own scale), uncorrelated with the pose
            self._kf.x = np.append(x0, 1.0)[:, None]
            self._kf.P, self._kf.Q = (np.pad(m, (0, 1)) for m in (p0, q))
            self._kf.P[6, 6], self._kf.Q[6, 6] = scale
        self._wrap_angles()
        self.gate_chi2 = gate_chi2
        self.num_applied = 0
        self.num_rejected = 0
        self.last_mahalanobis2: float | None = None
        self.last_innovation_xy: np.ndarray | None = None  # the latest update's horizontal innovation (m), None where it measured none

    @property
    def state(self) -> np.ndarray:
        """(6,) copy of ``(x, y, z, ψ, θ, φ)``, metres and degrees."""
        return self._kf.x[:6, 0].copy()

    @property
    def covariance(self) -> np.ndarray:
        """(6, 6) copy of the pose's covariance ``P``, m² and deg²."""
        return self._kf.P[:6, :6].copy()

    @property
    def vo_scale(self) -> float | None:
        """The estimated scale factor ``k`` of the VO's travel, or None where it is not estimated."""
        return float(self._kf.x[6, 0]) if self._n == 7 else None

    def reset(self, x: ArrayLike, p: ArrayLike, keep: tuple[int, ...] = ()) -> None:
        """Restart the pose at ``x`` (6,) with covariance ``p`` (a scalar, (6,) or (6, 6)): a re-localization.

        The states indexed by ``keep`` (e.g. ``(TILT, ROLL)``: an attitude the re-localization does not measure better)
        keep their value and variance, and their correlation among themselves; ``x`` and ``p`` are not read there, and
        their correlation with the restarted states is dropped. The VO scale state, where there is one, keeps its value
        and variance; its correlation with the pose is dropped. ``adaptive_bias``'s average of the innovations starts
        again (they were against the pose left behind).
        """
        x, p = _vector("x", x, 6).copy(), covariance_matrix("p", p, 6).copy()
        keep = np.asarray(sorted(set(int(k) for k in keep)), int)
        if keep.size and not ((keep >= 0) & (keep < 6)).all():
            raise ValueError(f"keep={keep.tolist()}: pose state indices 0-5")
        if keep.size:
            x[keep] = self._kf.x[keep, 0]
            p[keep, :] = 0.0
            p[:, keep] = 0.0
            p[np.ix_(keep, keep)] = self._kf.P[np.ix_(keep, keep)]
        self._kf.x[:6, 0] = x
        self._kf.P[:6, :] = 0.0
        self._kf.P[:, :6] = 0.0
        self._kf.P[:6, :6] = p
        self._bias, self._bias_rows = None, ()
        self._wrap_angles()

    def pose(self) -> tuple[np.ndarray, float, float, float]:
        """``(position (3,) m, heading °, tilt °, roll °)`` of the current state."""
        x = self.state
        return x[:3], float(x[HEADING]), float(x[TILT]), float(x[ROLL])

    def predict(self, delta_p: ArrayLike, delta_r: ArrayLike, frame: str = "world") -> None:
        """Apply one VO increment, ``P += Q``.

        ``frame="world"`` (the paper): ``p += Δp``, ``R ← ΔR · R(ψ, θ, φ)``.
        ``frame="body"``: the increment is in the camera's frame and follows the
        filter's orientation, ``p += R·Δp``, ``R ← R · ΔR``.

        Args:
            delta_p: (3,) position increment, metres.
            delta_r: (3, 3) rotation increment on camera-to-world rotations.
            frame: ``world`` or ``body`` (:meth:`VOTrajectory.increments`).
        """
        if frame not in INCREMENT_FRAMES:
            raise ValueError(f"frame={frame!r}: use one of {INCREMENT_FRAMES}")
        delta_p = _vector("delta_p", delta_p, 3)
        delta_r = np.asarray(delta_r, dtype=np.float64)
        if delta_r.shape != (3, 3):
            raise ValueError(f"delta_r has shape {delta_r.shape}: expected (3, 3)")
        if not (np.allclose(delta_r @ delta_r.T, np.eye(3), atol=_ROTATION_TOL) and np.linalg.det(delta_r) > 0):
            raise ValueError("delta_r must be a rotation matrix (orthonormal, det +1)")
        x = self._kf.x[:, 0]
        r = rotation_wc(x[HEADING], x[TILT], x[ROLL])
        f = np.eye(self._n)  # F = I (the paper), but for the columns below
        coupled = frame == "body" and self.travel_jacobian
        if frame == "body":
            if coupled:  # ∂(R·Δp)/∂(ψ, θ, φ), by forward differences (degrees)
                f[:3, 3:6] = travel_jacobian(x[3:6], delta_p, r) * (x[6] if self._n == 7 else 1.0)
            delta_p, r_new = r @ delta_p, r @ delta_r
        else:
            r_new = delta_r @ r
        angles = np.array(heading_tilt_roll(r_new), dtype=np.float64)
        q = self._kf.Q if self.q_scale == 1.0 else self.q_scale * self._kf.Q
        if self._n == 6:
            self._kf.x = np.concatenate([x[:3] + delta_p, angles])[:, None]
        else:
            self._kf.x = np.concatenate([x[:3] + x[6] * delta_p, angles, x[6:]])[:, None]
            f[:3, 6] = delta_p  # ∂p/∂k: the travel the scale multiplies
        # P = F P Fᵀ + Q: P + Q where F = I (the paper's filter)
        self._kf.P = (f @ self._kf.P @ f.T if coupled or self._n == 7 else self._kf.P) + q
        if self.q_per_m is not None:
            self._kf.P[:6, :6] += self.q_scale * float(np.linalg.norm(delta_p)) * self.q_per_m

    def update(self, estimate: GeolocEstimate, position: str = "camera", keep_look_offset: bool = False) -> bool:
        """Correct with one geolocalization estimate; returns whether it was applied.

        ``z`` and ``R = M`` are restricted to ``estimate.measured``; the heading
        innovation is wrapped to ``[−180, 180)`` before filterpy sees it (its
        ``y = z − Hx`` does not wrap), and the heading is re-wrapped afterwards.

        ``position`` says what the horizontal measurement is. ``camera`` (the
        paper): the estimate's camera position, ``H`` = rows of ``I₆``.
        ``look_point`` (beyond the paper): the estimate's look point ĝ, where
        the filter's pose puts ``g(x) = (x + z·tanθ·sinψ, y + z·tanθ·cosψ)``;
        an extended Kalman update with ``H`` = the Jacobian of ``g`` at the
        prediction (:func:`look_point_model`), its columns of z, ψ and θ kept
        only where the estimate measures them: an unmeasured one enters ``g``
        as known and stays as it is. A network's tilt or heading
        error then moves its estimate of the camera far more than its estimate of the look point
        (1° of tilt ≈ 3 m at the flight's altitudes), and the filter relates
        the look point to its own pose. An estimate without a look point, or
        whose horizontal position is not measured, is taken as ``camera``.

        ``keep_look_offset`` (beyond the paper; look-point updates that measure
        the altitude but not the tilt): the look offset ``z·tanθ`` (how far
        ahead of the camera the optical axis meets the ground) stays as the
        prediction had it, and the tilt follows the corrected altitude,
        ``θ = atan(z·tanθ / z')``. ``g`` then has no altitude column: a
        corrected altitude no longer moves the camera along its heading by
        ``Δz·tanθ``. A monocular VO's altitude and tilt errors partly cancel in
        its look offset, which the filter would otherwise spoil with the
        network's altitude error (docs/notebook/training.md, ninth round). ``P`` is
        left as the update made it (the tilt's variance is not updated).
        """
        if position not in POSITIONS:
            raise ConfigError(f"fusion.position={position!r}: use one of {POSITIONS}")
        mask = _check_estimate(estimate)
        x = self._kf.x[:6, 0]
        offset = None
        if position == "look_point" and estimate.look_point is not None and mask[:2].all():
            look, look_cov = _check_look_point(estimate)
            rest = np.flatnonzero(mask[2:]) + 2  # z, heading, tilt as measured
            g, jac = look_point_model(x)
            jac[:, 2:5] *= mask[2:5]  # a component the estimate does not measure enters g as known: only what is measured is corrected
            if keep_look_offset and mask[2] and not mask[TILT]:
                offset = x[2] * np.tan(np.radians(x[TILT]))
                jac[:, 2] = 0.0  # g = p + offset·(sinψ, cosψ): the altitude moves the tilt, not the look point
            h = np.vstack([jac, np.eye(6)[rest]])
            r = np.zeros((2 + len(rest),) * 2)
            r[:2, :2] = look_cov
            r[2:, 2:] = estimate.covariance[np.ix_(rest, rest)]
            y = np.concatenate([look - g, estimate.vector[rest] - x[rest]])
            idx = np.concatenate([[-1, -1], rest])  # the state component of each row (-1: the look point)
        else:
            idx = np.flatnonzero(mask)
            h = np.eye(6)[idx]
            r = estimate.covariance[np.ix_(idx, idx)]
            y = estimate.vector[idx] - h @ x
        y[idx == HEADING] = wrap_deg(y[idx == HEADING])
        self.last_innovation_xy = y[:2].copy() if mask[:2].all() else None  # horizontal (camera or look point), m
        h = np.pad(h, ((0, 0), (0, self._n - 6)))  # a correction measures no VO scale: the gain reaches it through P
        x = self._kf.x[:, 0]
        s = h @ self._kf.P @ h.T + r
        self.last_mahalanobis2 = float(y @ np.linalg.solve(s, y))
        if self.gate_heading_deg is not None and (np.abs(y[idx == HEADING]) > self.gate_heading_deg).any():
            self.num_rejected += 1  # an outlier's heading: not evidence of how fast the VO drifts (adaptive_noise), nor a fix
            return False
        if self.adaptive is not None:
            n, top = self.adaptive
            self._nis += (self.last_mahalanobis2 / len(y) - self._nis) / n
            self.q_scale = float(np.clip(max(self._nis, self._bias_ratio(s, y, idx, 1.0 / n)), 1.0, top))
        if self.gate_chi2 is not None and self.last_mahalanobis2 > self.gate_chi2:
            self.num_rejected += 1
            return False
        # filterpy forms y = z − Hx itself: hand it the z that gives the wrapped y.
        self._kf.update((h @ x + y)[:, None], R=r, H=h)
        if offset is not None:
            self._kf.x[TILT, 0] = np.degrees(np.arctan2(offset, max(self._kf.x[2, 0], _MIN_ALTITUDE_M)))
        self._wrap_angles()
        self.num_applied += 1
        return True

    def _bias_ratio(self, s: np.ndarray, y: np.ndarray, rows: np.ndarray, alpha: float) -> float:
        """``adaptive_bias``: the mean whitened innovation's squared size per component over what a consistent filter's
        would be (0 where off, or where the measured components changed: the average restarts)."""
        if not self.adaptive_bias:
            return 0.0
        white = np.linalg.solve(np.linalg.cholesky(s), y)
        layout = tuple(rows.tolist())
        if self._bias is None or self._bias_rows != layout:
            self._bias, self._bias_rows = np.zeros(len(y)), layout
        self._bias += alpha * (white - self._bias)
        return float(np.mean(self._bias**2) / (alpha / (2.0 - alpha)))

    def _wrap_angles(self) -> None:
        """Heading and roll to ``[−180, 180)``, tilt to ``≥ 0``.

        A negative tilt is the same rotation as heading + 180°, roll + 180°;
        the next predict would turn it into that and flip the heading, so the
        tilt is clamped at nadir instead.
        """
        x = self._kf.x
        x[HEADING, 0] = wrap_deg(x[HEADING, 0])
        x[ROLL, 0] = wrap_deg(x[ROLL, 0])
        x[TILT, 0] = max(x[TILT, 0], 0.0)


#: Step (degrees) of the forward differences of :func:`travel_jacobian`.
_JACOBIAN_STEP_DEG = 1e-4


def travel_jacobian(angles: ArrayLike, travel_body: ArrayLike, r: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) ``∂(R(ψ, θ, φ)·Δp)/∂(ψ, θ, φ)`` in metres a degree: how a body-frame travel ``Δp`` (3,) moves in the world
    as the orientation ``angles`` (heading, tilt, roll, degrees) changes; ``r``: ``R(angles)`` where the caller has it."""
    angles, travel_body = np.asarray(angles, np.float64), np.asarray(travel_body, np.float64)
    base = (rotation_wc(*angles) if r is None else r) @ travel_body
    jac = np.empty((3, 3))
    for j in range(3):
        step = angles.copy()
        step[j] += _JACOBIAN_STEP_DEG
        jac[:, j] = (rotation_wc(*step) @ travel_body - base) / _JACOBIAN_STEP_DEG
    return jac


def checked_adaptive_noise(value: ArrayLike | None) -> tuple[float, float] | None:
    """``fusion.adaptive_noise`` as ``(corrections, max)``, or None (off)."""
    if value is None:
        return None
    try:
        n, top = (float(v) for v in np.asarray(value, dtype=float).ravel())
    except (TypeError, ValueError):
        raise ConfigError(f"fusion.adaptive_noise={value!r}: give [corrections, max scale], e.g. [10, 100], or null (off)") from None
    if not (n >= 1 and top >= 1):
        raise ConfigError(f"fusion.adaptive_noise={value!r}: the corrections averaged must be >= 1 and the largest scale >= 1")
    return n, top


def checked_vo_scale(value: ArrayLike | None) -> tuple[float, float] | None:
    """``fusion.vo_scale``: None, or ``(variance at the start > 0, variance added a frame ≥ 0)`` of the VO's scale factor; else a ConfigError naming the key."""
    if value is None:
        return None
    try:
        p0, q = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ConfigError(
            f"fusion.vo_scale={value!r}: give [variance at the start, variance added a frame] of the VO's scale factor, e.g. [1.0e-3, 1.0e-9], or null"
        ) from None
    if not (np.isfinite(p0) and np.isfinite(q) and p0 > 0 and q >= 0):
        raise ConfigError(f"fusion.vo_scale={value!r}: the variance at the start must be > 0 and the one added a frame >= 0")
    return p0, q


def look_point_model(state: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The look point ``g(x)`` (2,) of a state (x, y, z, ψ, θ, φ) and its Jacobian (2, 6) over the state (angles in degrees).

    ``g = (x + z·tanθ·sinψ, y + z·tanθ·cosψ)``: where the optical axis meets
    ``z = 0`` (:func:`xview.geometry.ground_point`); roll does not move it.
    """
    state = np.asarray(state, dtype=np.float64)
    z, psi_deg, theta_deg = state[2:5]
    psi, theta = np.radians(psi_deg), np.radians(theta_deg)
    tan, sec2 = np.tan(theta), 1.0 / np.cos(theta) ** 2
    s, c = np.sin(psi), np.cos(psi)
    deg = np.pi / 180.0
    g = ground_point(state[:3], psi_deg, theta_deg)
    jac = np.array([
        [1.0, 0.0, tan * s, z * tan * c * deg, z * sec2 * s * deg, 0.0],
        [0.0, 1.0, tan * c, -z * tan * s * deg, z * sec2 * c * deg, 0.0],
    ])  # fmt: skip
    return g, jac


def _check_estimate(estimate: GeolocEstimate) -> np.ndarray:
    """The (5,) bool mask of ``estimate`` after checking every field's shape and values."""
    position = np.asarray(estimate.position)
    if position.shape != (3,):
        raise ValueError(f"estimate.position has shape {position.shape}: expected (3,)")
    cov = np.asarray(estimate.covariance)
    if cov.shape != (5, 5):
        raise ValueError(f"estimate.covariance has shape {cov.shape}: expected (5, 5)")
    mask = np.asarray(estimate.measured)
    if mask.shape != (5,) or mask.dtype != bool:
        raise ValueError(f"estimate.measured has shape {mask.shape} and dtype {mask.dtype}: expected (5,) bool")
    if not mask.any():
        raise ValueError("estimate.measured selects no component")
    names = [c for c, m in zip(COMPONENTS, mask) if m]
    if not np.all(np.isfinite(estimate.vector[mask])):
        raise ValueError(f"estimate has non-finite measured components among {names}")
    if not np.all(np.isfinite(cov[np.ix_(mask, mask)])):
        raise ValueError(f"estimate.covariance is not finite on the measured components {names}")
    return mask


def _check_look_point(estimate: GeolocEstimate) -> tuple[np.ndarray, np.ndarray]:
    """``estimate.look_point`` (2,) and its covariance (2, 2), checked: finite, the covariance symmetric positive definite."""
    look = np.asarray(estimate.look_point, dtype=np.float64)
    if look.shape != (2,) or not np.all(np.isfinite(look)):
        raise ValueError(f"estimate.look_point must be a finite (2,) vector, got {estimate.look_point}")
    if estimate.look_point_covariance is None:
        raise ValueError("estimate.look_point has no look_point_covariance: give its (2, 2) covariance, m²")
    cov = covariance_matrix("estimate.look_point_covariance", estimate.look_point_covariance, 2)
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise ValueError(f"estimate.look_point_covariance must be positive definite, got {cov.tolist()}") from None
    return look, cov


def _config_matrix(key: str, value: ArrayLike) -> np.ndarray:
    """``fusion.<key>`` as a (6, 6) matrix (:func:`covariance_matrix`), or a ConfigError naming the key."""
    try:
        return covariance_matrix(f"fusion.{key}", value, 6)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"fusion.{key}={value!r}: {e} (give a scalar, 6 variances or a 6 x 6 matrix)") from None


def _vector(name: str, value: ArrayLike, n: int) -> np.ndarray:
    """``value`` as a finite float64 (n,) vector, or a ValueError naming ``name``."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} has shape {arr.shape}: expected ({n},)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def covariance_matrix(name: str, value: ArrayLike, n: int) -> np.ndarray:
    """(n, n) symmetric matrix from a scalar, (n,) variances or an (n, n) matrix."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape == (n,):
        if np.any(arr < 0):
            raise ValueError(f"{name} variances must be >= 0, got {arr}")
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise ValueError(f"{name} has shape {arr.shape}: expected a scalar, ({n},) or ({n}, {n})")
    if not (np.all(np.isfinite(arr)) and np.allclose(arr, arr.T)):
        raise ValueError(f"{name} must be a finite symmetric matrix")
    return arr
