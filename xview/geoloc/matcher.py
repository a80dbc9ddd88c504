"""The classical matcher on a correction's best crops (geoloc.matcher=sift)."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from xview import geometry as G
from xview.errors import ConfigError, whole_number
from xview.evaluation.baselines import MAX_ROLL_DEG, MatchRule
from xview.geoloc.estimate import GeolocEstimate

log = logging.getLogger(__name__)

MATCHERS = (None, "sift")


@dataclass(frozen=True)
class MatcherSettings:
    """``geoloc.matcher`` and its keys (beyond the paper): the classical pose on a correction's best crops."""

    kind: str | None = None  # null: off (the paper); sift: OpenCV SIFT + ratio test + RANSAC homography
    crops: int = 3  # how many of the candidates, best scene distance first, the matcher tries
    min_inliers: int = 15  # a pose is taken from at least this many RANSAC inliers ...
    max_error_px: float = 1.5  # ... whose RMS transfer error is at most this (satellite px)
    confirm_min_inliers: int | None = 6  # ... or from this many where the camera network agrees (null: off) ...
    confirm_heading_deg: float = 10.0  # ... its heading within this ...
    confirm_m: float = 80.0  # ... and its position within this (MatchRule; chosen on the procedural and the real val pairs)
    max_roll_deg: float = MAX_ROLL_DEG  # a pose whose rotation lies further than this from a roll-free camera's is refused
    sigma: tuple[float, float, float, float] = (3.0, 3.0, 5.0, 2.0)  # its σ: horizontal m, vertical m, heading °, tilt °

    @classmethod
    def from_config(cls, geoloc: dict) -> "MatcherSettings":
        kind = geoloc.get("matcher")
        if kind not in MATCHERS:
            raise ConfigError(f"geoloc.matcher={kind!r}: use null (the networks alone, the paper) or sift")
        d = cls()
        crops = whole_number("geoloc.matcher_crops", geoloc.get("matcher_crops", d.crops), "the best crops the matcher tries, e.g. 3")
        inliers = whole_number("geoloc.matcher_min_inliers", geoloc.get("matcher_min_inliers", d.min_inliers), "a homography needs 4; e.g. 15", minimum=4)
        error = float(geoloc.get("matcher_max_error_px", d.max_error_px))
        sigma = tuple(float(v) for v in geoloc.get("matcher_sigma", d.sigma))
        if not error > 0 or len(sigma) != 4 or not all(v > 0 for v in sigma):
            raise ConfigError(
                f"geoloc.matcher_max_error_px={error}, geoloc.matcher_sigma={list(sigma)}: give an error > 0 px and "
                "four σ > 0 (horizontal m, vertical m, heading °, tilt °)"
            )
        confirm = geoloc.get("matcher_confirm_min_inliers", d.confirm_min_inliers)
        confirm = None if confirm is None else whole_number("geoloc.matcher_confirm_min_inliers", confirm, "e.g. 6, or null", minimum=4)
        got = cls(
            kind, crops, inliers, error, confirm,  # type: ignore[arg-type]
            float(geoloc.get("matcher_confirm_heading_deg", d.confirm_heading_deg)), float(geoloc.get("matcher_confirm_m", d.confirm_m)),
            float(geoloc.get("matcher_max_roll_deg", d.max_roll_deg)), sigma,  # type: ignore[arg-type]
        )  # fmt: skip
        _ = got.rule  # the thresholds checked now, not at the first correction (MatchRule: confirm_min_inliers ≤ min_inliers, as evaluate.py's)
        return got

    @property
    def rule(self) -> MatchRule:
        return MatchRule(self.min_inliers, self.max_error_px, self.confirm_min_inliers, self.confirm_heading_deg, self.confirm_m)


class CropMatcher:
    """The classical pose (SIFT + RANSAC, :class:`~xview.evaluation.baselines.ClassicalMatcher`) of a frame on a correction's best crops.

    The crops are tried in order of the scene network's distance; the pose of
    the one with the most inliers that passes the thresholds is the
    correction, with the covariance ``geoloc.matcher_sigma`` claims. Features
    of database crops are computed once per crop.
    """

    def __init__(self, settings: MatcherSettings, network_camera: dict, satellite: dict):
        from xview.evaluation.baselines import CameraGeometry, ClassicalMatcher

        k = G.intrinsics(float(network_camera["hfov_deg"]), int(network_camera["width_px"]), int(network_camera["height_px"]))
        geo = CameraGeometry(k, float(satellite["side_m"]), int(satellite["size_px"]))
        self.settings = settings
        self.matcher = ClassicalMatcher(geo, min_inliers=settings.min_inliers, max_error_px=settings.max_error_px, max_roll_deg=settings.max_roll_deg)
        self._features: dict[int, tuple] = {}
        s = settings.sigma
        self.covariance = np.diag([s[0] ** 2, s[0] ** 2, s[1] ** 2, s[2] ** 2, s[3] ** 2])

    def crop_features(self, key: int | None, image) -> tuple:
        """Features of a crop: ``image`` (an array, or a callable giving one), cached under ``key`` (a database index; None: not cached)."""
        if key is not None and key in self._features:
            return self._features[key]
        f = self.matcher.features(image() if callable(image) else image)
        if key is not None:
            self._features[key] = f
        return f

    def estimate(
        self,
        uav_rgb: np.ndarray,
        centres: np.ndarray,
        d: np.ndarray,
        crops: Sequence,
        keys: Sequence[int | None] | None = None,
        network: GeolocEstimate | None = None,
    ) -> GeolocEstimate | None:
        """The matcher's pose among the ``settings.crops`` best crops (lowest ``d``), or None where none passes.

        ``uav_rgb``: the frame's network view (the dataset camera); ``centres`` (k, 2) m and ``crops`` the candidates;
        ``network``: the camera network's estimate of the same frame, which confirms a weaker match (:class:`MatchRule`).
        """
        fu = self.matcher.features(uav_rgb)
        rule = self.settings.rule
        best, best_inliers = None, -1
        for j in np.argsort(d)[: self.settings.crops]:
            m = self.matcher.match(fu, self.crop_features(None if keys is None else keys[j], crops[j]))
            got = self.matcher.accept(m, 4, rule.max_error_px)
            if got is None or m.inliers <= best_inliers:
                continue
            xy = np.asarray(centres[j], float)[:2] + got[0][:2]
            if rule.takes(m, xy, got[1], None if network is None else (network.position[:2], network.heading_deg)):
                best, best_inliers = (centres[j], *got), m.inliers
        if best is None:
            return None
        centre, rel, heading, tilt = best
        position = np.array([centre[0] + rel[0], centre[1] + rel[1], rel[2]])
        return GeolocEstimate(
            position, float(heading), float(tilt), self.covariance.copy(), np.ones(5, bool),
            look_point=G.ground_point(position, heading, tilt), look_point_covariance=self.covariance[:2, :2].copy(), source="matcher",
        )  # fmt: skip
