"""The fusion over a flight (DESIGN §6): predict with the VO, correct at 1 Hz, tell when it is lost and find itself again."""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from xview import geometry as G
from xview.errors import ConfigError, refuse_unknown_keys, whole_number
from xview.fusion.flight import Flight
from xview.fusion.kalman import (
    HEADING,
    INCREMENT_FRAMES,
    POSITIONS,
    ROLL,
    TILT,
    PoseKalman,
    checked_adaptive_noise,
    checked_vo_scale,
)
from xview.fusion.table import CORRECTION_COLUMNS, correction_quality
from xview.geoloc.estimate import COMPONENTS, GeolocEstimate
from xview.geoloc.localizer import config_value as _key
from xview.geoloc.relocalize import RelocalizeSettings
from xview.vo import VOTrajectory

log = logging.getLogger(__name__)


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
    adaptive_noise: list | None = None  # Q scaled by the innovations' size, [corrections averaged, largest scale]; None: off (the paper)
    start_offset_m: float = 0.0  # the filter starts this far from the true position (a kidnapped start; 0: known, the paper)
    start_heading_known: bool = True  # false: the filter starts with a random heading
    start_seed: int = 0  # the direction of the start's offset and its heading
    adaptive_bias: bool = False  # adaptive_noise follows the innovations' mean too (a steady drift); False: their size alone
    travel_jacobian: bool | str = False  # body increments: the prediction's F couples the travel to the orientation (an EKF); "angles": only
    #   for a variant whose fixes measure an angle (ANGLELESS_VARIANTS measure none); False: F = I (the paper)
    gate_heading_deg: float | None = None  # a correction whose heading lies further than this from the filter's is rejected; None: no such gate


#: ``fusion.travel_jacobian``'s values: off (the paper), on, or on only for a variant whose fixes measure an angle.
TRAVEL_JACOBIANS = (False, True, "angles")

#: The variants whose fixes measure no angle: the scene network's, a look point or a camera position alone. Coupled
#: (``fusion.travel_jacobian=angles`` leaves them uncoupled), their position innovations would turn the heading and tilt
#: with nothing to hold them: on boston's realistic validation flight the scene row went from 9.9 to 71.2 m.
ANGLELESS_VARIANTS = ("vo_scene",)


def couples_travel(settings: "FusionSettings", variant: str | None) -> bool:
    """Whether ``variant``'s filter couples the travel to the orientation (``fusion.travel_jacobian``; None: any variant).
    With ``angles``: where its fixes measure an angle the filter takes (the heading or the tilt in ``fusion.components``),
    which then holds the orientation the coupling lets the position fixes turn."""
    if settings.travel_jacobian == "angles":
        return variant not in ANGLELESS_VARIANTS and bool(settings.take[HEADING] or settings.take[TILT])
    return bool(settings.travel_jacobian)


#: Every key of the ``fusion`` config group (conf/flight.yaml): :func:`fusion_settings` refuses any other.
FUSION_KEYS = frozenset(
    {
        "correction_hz", "process_noise", "process_noise_per_m", "adaptive_noise", "adaptive_bias", "init_variance", "increments",
        "gate_chi2", "gate_heading_deg", "position", "components", "travel_jacobian", "keep_look_offset", "relocalize", "start", "vo_scale",
    }
)  # fmt: skip


def fusion_settings(fusion: Mapping[str, Any]) -> FusionSettings:
    """Check every key of the ``fusion`` config and return it as :class:`FusionSettings`.

    :func:`simulate` calls it before the (minute-long) VO run, so that an impossible value fails
    at once with a :class:`ConfigError` naming its key; :func:`fuse` calls it again for callers
    that fuse directly.
    """
    refuse_unknown_keys("fusion", fusion, FUSION_KEYS, "conf/flight.yaml")  # a misspelt key would otherwise run the flight without it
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
    bias, jacobian = _key(fusion, "adaptive_bias", False), _key(fusion, "travel_jacobian", False)  # PoseKalman below checks each
    if jacobian not in TRAVEL_JACOBIANS or isinstance(jacobian, (int, float)) and not isinstance(jacobian, bool):
        raise ConfigError(f"fusion.travel_jacobian={jacobian!r}: use true, false or angles (only for a variant whose fixes measure an angle)")
    if jacobian is not False and frame != "body":
        raise ConfigError(f"fusion.travel_jacobian={jacobian!r}: needs fusion.increments=body (world increments do not depend on the filter's orientation)")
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
    adaptive = checked_adaptive_noise(fusion.get("adaptive_noise"))
    PoseKalman(
        np.zeros(6),
        fusion["init_variance"],
        fusion["process_noise"],
        fusion.get("gate_chi2"),
        process_noise_per_m=per_m,
        adaptive_noise=fusion.get("adaptive_noise"),
        travel_jacobian=jacobian is not False,
        adaptive_bias=bias,
        gate_heading_deg=fusion.get("gate_heading_deg"),
    )  # the filter checks these, each a ConfigError naming its key
    start = dict(fusion.get("start") or {})
    unknown = sorted(set(start) - {"offset_m", "heading_known", "seed"})
    if unknown:
        raise ConfigError(f"fusion.start: unknown keys {unknown}; its keys are offset_m, heading_known, seed")
    offset, heading_known = float(start.get("offset_m", 0.0)), start.get("heading_known", True)
    if not offset >= 0 or not isinstance(heading_known, bool):
        raise ConfigError(f"fusion.start={start}: offset_m must be >= 0 metres and heading_known true or false")
    return FusionSettings(frame, take, position, keep_offset, hz, np.asarray(fusion["process_noise"], float).tolist(),
                          [str(n) for n in _key(fusion, "components", COMPONENTS)], None if scale is None else list(scale),
                          None if per_m is None else np.asarray(per_m, float).tolist(), RelocalizeSettings.from_config(fusion.get("relocalize")),
                          None if adaptive is None else list(adaptive), offset, heading_known,
                          whole_number("fusion.start.seed", start.get("seed", 0), "any seed", minimum=0), bias, jacobian,
                          None if fusion.get("gate_heading_deg") is None else float(fusion["gate_heading_deg"]))  # fmt: skip


def fuse(
    flight: Flight,
    vo: VOTrajectory,
    corrector: Callable[[Flight, int, np.ndarray], GeolocEstimate] | None,
    fusion: Mapping[str, Any],
    variant: str | None = None,
) -> tuple[np.ndarray, dict[str, Any], np.ndarray]:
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

    ``variant`` names the Table II variant fused (``fusion.travel_jacobian=angles`` reads it: :func:`couples_travel`).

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
    kf = PoseKalman(
        start_state(truth0, settings),
        np.asarray(fusion["init_variance"], float),
        fusion["process_noise"],
        fusion.get("gate_chi2"),
        settings.vo_scale,
        settings.process_noise_per_m,
        settings.adaptive_noise,
        couples_travel(settings, variant),
        settings.adaptive_bias,
        settings.gate_heading_deg,
    )
    watch = LostWatch(
        settings.relocalize,
        lost=settings.start_offset_m > 0 or not settings.start_heading_known,
        carry=vo_carry(vo) if "fix" in _carries(settings.relocalize) else None,
    )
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
            if watch.lost and relocalize is not None:  # the whole database, then a fresh start from the pose found (once confirmed)
                found = relocalize(flight, i) if watch.due(float(flight.t[i])) else None
                reach = found is not None and watch.within_reach(found.position[:2], kf.state[:2], found.heading_deg, kf.state[HEADING])
                if reach and watch.confirmed(found.position[:2], kf.state[:2], float(flight.t[i]), found.heading_deg, i):
                    kept = watch.where_it_was(found.position[:2], kf.state[:2])
                    if not kept:
                        kf.reset(
                            np.r_[found.position, found.heading_deg, found.tilt_deg, 0.0],
                            np.square(settings.relocalize.reset_sigma),
                            keep=kept_attitude(settings),
                        )
                    watch.relocalized(flight, i, kf.state, kept)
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
            watch.corrected(flight, i, applied, m2, kf.covariance, kf.last_innovation_xy)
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


def _apart(a: np.ndarray, b: np.ndarray) -> float:
    """The horizontal distance between two (2,) points, m."""
    return float(np.hypot(*(np.asarray(a, float)[:2] - np.asarray(b, float)[:2])))


def _carries(settings: RelocalizeSettings | None) -> tuple:
    """How a confirmation chain may be carried over a flight: in flight, and while lost from the start."""
    return () if settings is None else (settings.confirm_along, settings.start_confirm_along)


def kept_attitude(settings: FusionSettings) -> tuple[int, ...]:
    """The states a re-localization leaves as the filter has them (``fusion.relocalize.attitude``): with ``filter``, the
    roll, which no correction measures, and the tilt unless ``fusion.components`` takes it. A filter lost in flight or
    from a kidnapped start still has the VO's attitude to gravity, which the VO (or an IMU) keeps far better than the
    camera network's tilt and a level roll would restore it (``found``); a filter that takes no tilt never corrects a
    wrong one, and with body increments a wrong tilt or roll turns every later step of the VO."""
    if settings.relocalize is None or settings.relocalize.attitude == "found":
        return ()
    return (ROLL,) if settings.take[TILT] else (TILT, ROLL)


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


def vo_carry(vo: VOTrajectory) -> Callable[[tuple, int], np.ndarray]:
    """``carry((xy, heading, j), i)``: where a pose found at frame ``j`` (horizontal ``xy``, heading in degrees) lies at frame
    ``i`` by the VO's horizontal motion between the two, turned from the VO's heading at ``j`` to that pose's own (the
    VO's motion as its camera saw it, whatever its world heading)."""
    vo_heading = np.degrees(np.arctan2(-vo.rotations[:, 1, 0], vo.rotations[:, 0, 0]))  # of the camera's x axis: well conditioned at nadir too

    def carry(found: tuple, i: int) -> np.ndarray:
        xy, heading, j = found
        d = vo.positions[i, :2] - vo.positions[j, :2]
        a = np.radians(heading - vo_heading[j])  # headings clockwise from +y: (sin h, cos h) turned by a is (sin(h + a), cos(h + a))
        return np.asarray(xy, float) + np.array([d[0] * np.cos(a) + d[1] * np.sin(a), -d[0] * np.sin(a) + d[1] * np.cos(a)])

    return carry


class LostWatch:
    """Whether the filter is lost (``fusion.relocalize``): ``lost_after`` corrections in a row rejected or with a squared
    Mahalanobis innovation past ``lost_chi2`` (with ``lost_agree_m``: and horizontal innovations that agree with each
    other, so that scattered wrong corrections over a good VO are not taken for the filter being off), or a horizontal σ
    past ``lost_sigma_m``; and which re-localizations it takes (:meth:`due`, :meth:`within_reach`, :meth:`confirmed`,
    :meth:`where_it_was`). ``events`` logs each change: ``{"t", "frame", "event": lost | relocalized, "error_m"}`` (the
    filter's horizontal error then; ``"kept": True`` where the filter was found where it was and kept its pose)."""

    def __init__(self, settings: RelocalizeSettings | None, lost: bool = False, carry: Callable[[tuple, int], np.ndarray] | None = None):
        self.settings, self.strikes, self.events = settings, 0, []
        self.carry = carry  # confirm_along=fix: (xy, heading, frame) of a re-localization -> its xy at another frame (vo_carry)
        self.lost = bool(lost and settings is not None)
        self.chain: list[tuple] = []  # the re-localizations in a row that agree so far: each (found xy, heading, frame, the filter's xy then)
        self.chain_t: float | None = None  # the flight time of the chain's latest
        self.strike_xy: np.ndarray | None = None  # the latest strike's horizontal innovation (lost_agree_m)
        self.from_start = self.lost  # lost from the start (a kidnapped start): where the filter is says nothing
        self.unheld = 0  # corrections a re-localization from the start must still hold before it bounds the next (hold_after)
        if self.lost:
            self.events.append({"t": 0.0, "frame": 0, "event": "lost", "error_m": None})

    def corrected(self, flight: Flight, i: int, applied: bool, m2: float, covariance: np.ndarray, innovation_xy: np.ndarray | None = None) -> None:
        s = self.settings
        if s is None:
            return
        strike = not applied or not m2 <= s.lost_chi2
        if not strike:
            self.strikes, self.strike_xy = 0, None
            self.unheld = max(0, self.unheld - 1)  # one more correction held since a re-localization from the start
            self.from_start = self.from_start and self.unheld > 0
        else:
            if self.unheld:  # a strike starts that run of held corrections again
                self.unheld = s.hold_after
            if s.lost_agree_m is None:
                self.strikes += 1
            else:  # a strike extends the run only where it points the same way as the one before
                xy = None if innovation_xy is None else np.asarray(innovation_xy, float)
                agree = xy is not None and self.strike_xy is not None and _apart(xy, self.strike_xy) <= s.lost_agree_m
                self.strikes = self.strikes + 1 if agree else 1
                self.strike_xy = xy
        sigma = float(np.sqrt(max(covariance[0, 0], covariance[1, 1])))
        if self.strikes >= s.lost_after or sigma > s.lost_sigma_m:
            self.lost, self.strikes, self.strike_xy = True, 0, None
            self.events.append({"t": float(flight.t[i]), "frame": i, "event": "lost", "error_m": None})
            log.info(
                "lost at t = %.1f s (frame %d): %s",
                flight.t[i],
                i,
                f"sigma {sigma:.0f} m" if sigma > s.lost_sigma_m else f"{s.lost_after} large innovations in a row",
            )

    def due(self, t: float) -> bool:
        """Whether a re-localization is worth running at flight time ``t``: always, but ``confirm_gap_s`` after the chain's latest
        (``start_confirm_gap_s`` while lost from the start, where set)."""
        s = self.settings
        gap = s.start_confirm_gap_s if self.from_start and s.start_confirm_gap_s is not None else s.confirm_gap_s
        return self.chain_t is None or t - self.chain_t >= gap - 1e-9

    def _along(self) -> str:
        """How the chain is carried now: ``confirm_along``, or ``start_confirm_along`` while lost from the start where set."""
        s = self.settings
        return s.start_confirm_along if self.from_start and s.start_confirm_along is not None else s.confirm_along

    def within_reach(self, found_xy: np.ndarray, filter_xy: np.ndarray, found_heading: float | None = None, filter_heading: float | None = None) -> bool:
        """Whether a re-localization lies within ``max_jump_m`` of the filter, and (with ``max_turn_deg`` and both headings
        given) heads within that of the filter's heading, where it was lost in flight (its VO has carried it since: a good
        VO's heading is still nearly right when its position is tens of metres off); anywhere for a filter lost from the
        start, or without the caps."""
        s = self.settings
        if self.from_start:
            return True
        near = s.max_jump_m is None or _apart(found_xy, filter_xy) <= s.max_jump_m
        turned = s.max_turn_deg is not None and found_heading is not None and filter_heading is not None
        return near and not (turned and abs(float(G.angle_diff_deg(found_heading, filter_heading))) > s.max_turn_deg)

    def confirmed(self, found_xy: np.ndarray, filter_xy: np.ndarray, t: float = 0.0, heading_deg: float | None = None, frame: int | None = None) -> bool:
        """Whether a re-localization (``found_xy`` and ``heading_deg``, the filter's own ``filter_xy`` at that ``frame``, flight
        time ``t``) completes ``confirm`` in a row that agree within ``confirm_m``: each earlier one carried to this frame by
        the filter's VO-predicted motion since (``confirm_along=filter``), or by the VO's motion turned to its own heading
        (``fix``: :attr:`carry`); :meth:`due` spaces them ``confirm_gap_s`` apart."""
        s = self.settings
        if self._along() == "fix" and (self.carry is None or heading_deg is None or frame is None):
            raise ValueError("LostWatch: confirm_along=fix needs carry (vo_carry of the flight's VO) and each re-localization's heading and frame")
        here = (np.asarray(found_xy, float), heading_deg, frame, np.asarray(filter_xy, float))
        if self.chain and not _apart(self._carried(self.chain[-1], here), here[0]) <= s.confirm_m:
            self.chain = []
        self.chain.append(here)
        self.chain_t = float(t)
        if len(self.chain) < s.confirm:
            return False
        self.chain, self.chain_t = [], None
        return True

    def _carried(self, earlier: tuple, now: tuple) -> np.ndarray:
        """Where an earlier re-localization of the chain, (xy, heading, frame, the filter's xy then), lies at ``now``'s frame:
        moved as the filter moved since (``confirm_along=filter``), or by the VO turned to its own heading (``fix``)."""
        if self._along() == "fix":
            return self.carry(earlier[:3], now[2])
        return earlier[0] + (now[3] - earlier[3])

    def where_it_was(self, found_xy: np.ndarray, filter_xy: np.ndarray) -> bool:
        """Whether a confirmed re-localization lies within ``keep_within_m`` of the filter lost in flight: the filter keeps
        its pose, since it was where it is found and the corrections that struck it were wrong."""
        cap = self.settings.keep_within_m
        return not self.from_start and cap is not None and _apart(found_xy, filter_xy) <= cap

    def relocalized(self, flight: Flight, i: int, state: np.ndarray, kept: bool = False) -> None:
        """The filter restarted from a re-localization (``kept``: found where it was, and kept its pose). Lost from the
        start, it stays "from the start" (the next may lie anywhere) until ``hold_after`` corrections in a row have held,
        since a first re-localization may be a look-alike."""
        self.unheld = self.settings.hold_after if self.from_start else 0
        self.lost, self.from_start = False, self.unheld > 0
        error = _apart(state[:2], flight.positions[i, :2])
        heading_error = float(abs(G.angle_diff_deg(state[3], flight.heading[i])))
        event = {"t": float(flight.t[i]), "frame": i, "event": "relocalized", "error_m": error, "heading_error_deg": heading_error}
        self.events.append(event | ({"kept": True} if kept else {}))
        log.info(
            "re-localized at t = %.1f s (frame %d), %.1f m and %.1f deg from the truth%s",
            flight.t[i],
            i,
            error,
            heading_error,
            ": found where it was, its pose kept" if kept else "",
        )


def _correct(kf: PoseKalman, estimate: GeolocEstimate, settings: FusionSettings) -> tuple[bool, float]:
    """One correction of ``kf`` with the components of ``estimate`` the filter takes (``fusion.components``): whether it was applied,
    and its squared Mahalanobis innovation."""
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
    return np.concatenate(
        [
            [i, flight.t[i], float(applied), m2],
            np.where(estimate.measured, estimate.vector, np.nan),
            sigma,
            truth,
            prior,
            look,
            G.ground_point(flight.positions[i], flight.heading[i], flight.tilt[i]),
        ]
    )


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
