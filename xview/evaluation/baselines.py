"""Reference rows for every table: what chance gives, and what classical features + RANSAC give.

A network's figure means something only beside these:

* **chance** (from the evaluated split's own labels): the centre predictor
  ``r̂_xy = 0`` for the horizontal position, the split's mean altitude and
  tilt, a uniform guess of the heading (90° on average); for the scene
  network ROC-AUC 0.5 and Recall@K = K/N (N crops of the UAV image's city).
* **classical**: OpenCV SIFT features of the UAV and the satellite image
  (both upscaled, as they are small), Lowe's ratio test, a RANSAC
  homography UAV pixels → satellite pixels. The homography, the satellite
  crop's scale and the UAV intrinsics give the full camera pose (the ground
  plane's homography is ``K·[r₁ r₂ t]``, DESIGN §1); pairs where no homography
  is found, or it gives an impossible pose, fall back to the chance estimate,
  and the success rate is reported. As a scene score, the RANSAC inlier count.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from xview import geometry as G
from xview.data.format import Split
from xview.errors import ConfigError
from xview.io import read_image
from xview.models.metrics import PairErrors

log = logging.getLogger(__name__)

#: The matcher refuses a pose whose homography's rotation lies further than this (°) from a roll-free camera's (chosen on the
#: procedural and the real val pairs: docs/notebook/training.md, nineteenth round).
MAX_ROLL_DEG = 10.0

#: Uniform heading guess: its expected error is 90°; as a point estimate we use 0 (north), whose error |ψ| has that mean.
CHANCE_HEADING_DEG = 0.0


def chance_estimates(split: Split) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pair chance estimates from the split's own labels: r̂ (N, 3), ψ̂ (N,), θ̂ (N,)."""
    n = len(split)
    rel = np.zeros((n, 3))
    rel[:, 2] = split.rel[:, 2].mean()
    return rel, np.full(n, CHANCE_HEADING_DEG), np.full(n, split.tilt_deg.mean())


def pair_metrics(split: Split, rel_hat: np.ndarray, heading_hat: np.ndarray, tilt_hat: np.ndarray) -> dict[str, float]:
    """The DESIGN §7 pair errors of estimates on a split, through the same metric as the networks."""
    m = PairErrors()
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    m.update(t(rel_hat), t(split.rel), t(heading_hat), t(split.heading_deg), t(tilt_hat), t(split.tilt_deg))
    return {k: float(v) for k, v in m.compute().items()}


def chance_camera(split: Split) -> dict[str, float]:
    return pair_metrics(split, *chance_estimates(split))


def chance_recall(cities: np.ndarray, ks: Sequence[int]) -> dict[str, float]:
    """Recall@K of a random ranking of each UAV image's city crops: mean over pairs of min(K, N_city)/N_city."""
    _, inverse, counts = np.unique(cities, return_inverse=True, return_counts=True)
    n = counts[inverse].astype(float)
    return {f"recall@{k}": float(np.mean(np.minimum(k, n) / n)) for k in ks}


@dataclass(frozen=True)
class CameraGeometry:
    """What turns a UAV→satellite homography into a pose: the UAV intrinsics and the crop's ground scale."""

    k: np.ndarray  # (3, 3) UAV intrinsics at the stored image size
    sat_side_m: float
    sat_size_px: int

    def sat_pixel_to_ground(self) -> np.ndarray:
        """(3, 3) satellite pixel (u, v, 1) → ground (east, north, 1) relative to the crop centre, metres."""
        m = self.sat_side_m / self.sat_size_px
        c = (self.sat_size_px - 1) / 2.0
        return np.array([[m, 0.0, -m * c], [0.0, -m, m * c], [0.0, 0.0, 1.0]])


def camera_from_homography(h_uav_to_sat: np.ndarray, geo: CameraGeometry) -> tuple[np.ndarray, np.ndarray] | None:
    """Camera centre r (3,) m relative to the crop centre and rotation R_wc (3, 3) from a UAV→satellite pixel homography; None if impossible.

    The ground → UAV-image homography is ``K·[r₁ r₂ t]`` with ``r_i`` the
    columns of R_cw and ``t = −R_cw·C`` (geometry.homography_ground_to_image):
    undo K, fix the scale by the unit columns, complete and orthonormalise R.
    """
    ground_to_img = np.linalg.inv(geo.sat_pixel_to_ground() @ h_uav_to_sat)
    m = np.linalg.inv(geo.k) @ ground_to_img
    scale = 0.5 * (np.linalg.norm(m[:, 0]) + np.linalg.norm(m[:, 1]))
    if not np.isfinite(scale) or scale <= 0:
        return None
    for sign in (1.0, -1.0):
        r1, r2, t = (sign * m / scale).T
        u, _, vt = np.linalg.svd(np.column_stack([r1, r2, np.cross(r1, r2)]))
        r_cw = u @ vt
        if np.linalg.det(r_cw) < 0:
            continue
        centre = -r_cw.T @ t
        if centre[2] > 0:
            return centre, r_cw.T
    return None


def pose_from_homography(h_uav_to_sat: np.ndarray, geo: CameraGeometry) -> tuple[np.ndarray, float, float, float] | None:
    """Camera (r (3,) m relative to the crop centre, ψ °, θ °) from a UAV→satellite pixel homography, and the rotation (°) it leaves out.

    The camera has no roll: (ψ, θ) are those of the roll-free rotation nearest
    to the homography's (:func:`~xview.geometry.heading_tilt_fit`), and the
    last value is the angle between the two; None if no camera fits.
    """
    got = camera_from_homography(h_uav_to_sat, geo)
    if got is None:
        return None
    centre, r_wc = got
    heading, tilt = G.heading_tilt_fit(r_wc)
    from xview.vo.trajectory import log_so3

    left_out = log_so3(G.rotation_wc(heading, tilt).T @ r_wc)  # the rotation from the roll-free camera to the homography's
    return centre, heading, tilt, float(np.degrees(np.linalg.norm(left_out)))


@dataclass(frozen=True)
class Match:
    """One UAV image against one satellite crop: the RANSAC homography, its inlier count and their transfer error."""

    h: np.ndarray | None  # (3, 3) UAV → satellite pixels; None below 4 matches or where RANSAC found none
    inliers: int
    error_px: float  # RMS transfer error of the inliers, satellite pixels (inf without h)


@dataclass(frozen=True)
class MatchRule:
    """When a matcher's pose is taken over a network's: a strong match alone, a weaker one where the network agrees.

    Strong: at least ``min_inliers`` RANSAC inliers. Confirmed (beyond the
    paper; off where ``confirm_min_inliers`` is None): at least
    ``confirm_min_inliers``, with a heading within ``confirm_heading_deg`` and a
    position within ``confirm_m`` of the network's estimate on the same image.
    Both at most ``max_error_px`` RMS transfer error. A few inliers alone
    often fit a wrong place; the network's agreement makes them a pose.
    """

    min_inliers: int = 15
    max_error_px: float = 1.5
    confirm_min_inliers: int | None = None
    confirm_heading_deg: float = 10.0
    confirm_m: float = 80.0

    def __post_init__(self):
        if self.min_inliers < 4 or (self.confirm_min_inliers is not None and not 4 <= self.confirm_min_inliers <= self.min_inliers):
            raise ConfigError(
                f"matcher_min_inliers={self.min_inliers}, matcher_confirm_min_inliers={self.confirm_min_inliers}: a homography needs 4 "
                "inliers; give 4 ≤ confirm ≤ min_inliers (e.g. 6 and 15), or null for strong matches only"
            )
        if not (self.max_error_px > 0 and self.confirm_heading_deg > 0 and self.confirm_m > 0):
            raise ConfigError(
                f"matcher_max_error_px={self.max_error_px}, matcher_confirm_heading_deg={self.confirm_heading_deg}, "
                f"matcher_confirm_m={self.confirm_m}: each must be > 0"
            )

    @classmethod
    def from_config(cls, cfg, prefix: str = "matcher_") -> "MatchRule":
        """From ``<prefix>min_inliers``, ``max_error_px``, ``confirm_min_inliers``, ``confirm_heading_deg``, ``confirm_m`` (absent: the defaults)."""
        d, get = cls(), lambda key, default: default if cfg.get(prefix + key) is None else cfg.get(prefix + key)
        confirm = cfg.get(prefix + "confirm_min_inliers")
        return cls(
            int(get("min_inliers", d.min_inliers)), float(get("max_error_px", d.max_error_px)), None if confirm is None else int(confirm),
            float(get("confirm_heading_deg", d.confirm_heading_deg)), float(get("confirm_m", d.confirm_m)),
        )  # fmt: skip

    @property
    def least_inliers(self) -> int:
        return self.min_inliers if self.confirm_min_inliers is None else self.confirm_min_inliers

    def takes(self, m: "Match", xy: np.ndarray, heading_deg: float, network: tuple[np.ndarray, float] | None = None) -> bool:
        """Whether the pose (``xy`` m, ``heading_deg``) of a possible match ``m`` is taken, given the network's (xy, ψ) in the same frame."""
        if m.error_px > self.max_error_px or m.inliers < self.least_inliers:
            return False
        if m.inliers >= self.min_inliers:
            return True
        if network is None:
            return False
        dxy = np.asarray(xy, float)[:2] - np.asarray(network[0], float)[:2]
        return abs(float(G.wrap_deg(heading_deg - network[1]))) <= self.confirm_heading_deg and float(np.hypot(*dxy)) <= self.confirm_m


class ClassicalMatcher:
    """SIFT + ratio test + RANSAC homography between a UAV image and a satellite crop.

    A pose is accepted when the homography has at least ``min_inliers``
    inliers whose RMS transfer error is at most ``max_error_px`` satellite
    pixels, and the pose it gives is possible (:meth:`accept`): above the
    ground, in reach of the crop, and within ``max_roll_deg`` of a camera
    without roll (a wrong match's homography often needs a rolled one).
    """

    def __init__(
        self,
        geo: CameraGeometry,
        upscale: float = 2.0,
        ratio: float = 0.85,
        min_inliers: int = 15,
        ransac_px: float = 1.5,
        max_error_px: float = float("inf"),
        max_roll_deg: float = MAX_ROLL_DEG,
    ):
        self.geo, self.upscale, self.ratio, self.min_inliers, self.ransac_px = geo, upscale, ratio, min_inliers, ransac_px
        self.max_error_px, self.max_roll_deg = max_error_px, max_roll_deg
        if not max_roll_deg > 0:
            raise ConfigError(
                f"matcher_max_roll_deg={max_roll_deg}: give an angle > 0 degrees (e.g. {MAX_ROLL_DEG:g}) that a pose may lie from a roll-free camera"
            )
        self.sift = cv2.SIFT_create()
        self.matcher = cv2.BFMatcher(cv2.NORM_L2)

    def features(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Keypoints (M, 2) in the image's own pixel coordinates, and their descriptors."""
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        big = cv2.resize(grey, None, fx=self.upscale, fy=self.upscale, interpolation=cv2.INTER_CUBIC)
        kps, desc = self.sift.detectAndCompute(big, None)
        pts = np.array([k.pt for k in kps], np.float32).reshape(-1, 2)
        return (pts + 0.5) / self.upscale - 0.5, desc

    def match(self, uav: tuple, sat: tuple) -> Match:
        """The RANSAC homography of two images' :meth:`features`, whatever its inlier count."""
        (pu, du), (ps, ds) = uav, sat
        if du is None or ds is None or len(du) < 2 or len(ds) < 2:
            return Match(None, 0, float("inf"))
        good = [m for m, n in (p for p in self.matcher.knnMatch(du, ds, k=2) if len(p) == 2) if m.distance < self.ratio * n.distance]
        if len(good) < 4:
            return Match(None, 0, float("inf"))
        src = pu[[m.queryIdx for m in good]]
        dst = ps[[m.trainIdx for m in good]]
        h, mask = cv2.findHomography(src, dst, cv2.RANSAC, self.ransac_px)
        if h is None or mask is None or not mask.any():
            return Match(None, 0, float("inf"))
        keep = mask.ravel() > 0
        moved = cv2.perspectiveTransform(src[keep].reshape(-1, 1, 2).astype(np.float64), h).reshape(-1, 2)
        error = float(np.sqrt(np.mean(np.sum((moved - dst[keep]) ** 2, axis=1))))
        return Match(h, int(keep.sum()), error)

    def homography(self, uav: tuple, sat: tuple) -> tuple[np.ndarray | None, int]:
        """UAV → satellite pixel homography and its RANSAC inlier count (None, count below the minimum)."""
        m = self.match(uav, sat)
        return (m.h if m.h is not None and m.inliers >= self.min_inliers else None), m.inliers

    def accept(self, m: Match, min_inliers: int | None = None, max_error_px: float | None = None) -> tuple[np.ndarray, float, float] | None:
        """The pose of a match (r (3,) m relative to the crop centre, ψ °, θ °) where it passes the thresholds
        (this matcher's, or those given) and is possible; else None."""
        min_inliers = self.min_inliers if min_inliers is None else min_inliers
        max_error_px = self.max_error_px if max_error_px is None else max_error_px
        if m.h is None or m.inliers < min_inliers or m.error_px > max_error_px:
            return None
        got = pose_from_homography(m.h, self.geo)
        if got is None:
            return None
        rel, heading, tilt, roll = got
        if not (0 < rel[2] < 1000 and tilt < 80 and roll <= self.max_roll_deg and np.all(np.abs(rel[:2]) < 2 * G.CELL_RANGE_M)):
            return None
        return rel, heading, tilt

    def pose(self, uav: tuple, sat: tuple) -> tuple[np.ndarray, float, float] | None:
        return self.accept(self.match(uav, sat))


@dataclass
class ClassicalRun:
    """The matcher over a split: every pair's match and the pose it gives at the matcher's own thresholds."""

    matcher: ClassicalMatcher
    matches: list[Match]
    estimates: np.ndarray  # (N, 5): r̂ (3), ψ̂, θ̂; chance where no pose was accepted
    ok: np.ndarray  # (N,) bool

    def accepted(self, rule: MatchRule, network: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(N, 5) poses and (N,) flags of the matches ``rule`` takes (NaN rows elsewhere), beside the network's estimates (N, 5) if given."""
        est = np.full((len(self.matches), 5), np.nan)
        ok = np.zeros(len(self.matches), bool)
        for i, m in enumerate(self.matches):
            got = self.matcher.accept(m, 4, rule.max_error_px)  # possible at all; the rule says whether it is taken
            if got is not None and rule.takes(m, got[0], got[1], None if network is None else (network[i, :2], float(network[i, 3]))):
                est[i, :3], est[i, 3], est[i, 4] = got
                ok[i] = True
        return est, ok


def run_classical(split: Split, matcher: ClassicalMatcher, progress: bool = False) -> ClassicalRun:
    """SIFT + RANSAC on every pair of a split; chance estimates where no pose is accepted."""
    from xview.io.progress import bar

    rel, heading, tilt = chance_estimates(split)
    est = np.column_stack([rel, heading, tilt])
    ok = np.zeros(len(split), bool)
    matches = []
    for i in bar(range(len(split)), desc=f"classical {split.name}", disable=not progress):
        m = matcher.match(matcher.features(read_image(split.uav_paths[i])), matcher.features(read_image(split.sat_paths[i])))
        matches.append(m)
        got = matcher.accept(m)
        if got is not None:
            est[i, :3], est[i, 3], est[i, 4] = got
            ok[i] = True
    return ClassicalRun(matcher, matches, est, ok)


def classical_camera(split: Split, matcher: ClassicalMatcher, progress: bool = False) -> tuple[dict[str, float], np.ndarray]:
    """Pair errors of the classical pose (chance where it fails) and the per-pair success flags."""
    run = run_classical(split, matcher, progress)
    metrics = pair_metrics(split, run.estimates[:, :3], run.estimates[:, 3], run.estimates[:, 4])
    metrics["success_rate"] = float(run.ok.mean())
    return metrics, run.ok


def classical_scene(split: Split, negatives: Sequence[int], matcher: ClassicalMatcher, progress: bool = False) -> dict[str, float]:
    """ROC-AUC of the RANSAC inlier count: each UAV image with its crop and with the non-matching crop ``negatives[i]``."""
    from torchmetrics.classification import BinaryAUROC

    from xview.io.progress import bar

    pos, neg = np.zeros(len(split)), np.zeros(len(split))
    for i in bar(range(len(split)), desc=f"classical scene {split.name}", disable=not progress):
        fu = matcher.features(read_image(split.uav_paths[i]))
        pos[i] = matcher.homography(fu, matcher.features(read_image(split.sat_paths[i])))[1]
        neg[i] = matcher.homography(fu, matcher.features(read_image(split.sat_paths[int(negatives[i])])))[1]
    auroc = BinaryAUROC()
    auroc.update(torch.as_tensor(np.concatenate([pos, neg]), dtype=torch.float32), torch.cat([torch.ones(len(pos)), torch.zeros(len(neg))]).long())
    return {"auroc": float(auroc.compute()), "inliers_match_mean": float(pos.mean()), "inliers_non_match_mean": float(neg.mean())}
