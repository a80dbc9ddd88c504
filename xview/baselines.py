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
  plane's homography is ``K·[r₁ r₂ t]``, SPEC §1); pairs where no homography
  is found, or it gives an impossible pose, fall back to the chance estimate,
  and the success rate is reported. As a scene score, the RANSAC inlier count.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
import torch

from xview import geometry as G
from xview.data.format import Split
from xview.io import read_image
from xview.models.metrics import PairErrors

log = logging.getLogger(__name__)

#: Uniform heading guess: its expected error is 90°; as a point estimate we use 0 (north), whose error |ψ| has that mean.
CHANCE_HEADING_DEG = 0.0


def chance_estimates(split: Split) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pair chance estimates from the split's own labels: r̂ (N, 3), ψ̂ (N,), θ̂ (N,)."""
    n = len(split)
    rel = np.zeros((n, 3))
    rel[:, 2] = split.rel[:, 2].mean()
    return rel, np.full(n, CHANCE_HEADING_DEG), np.full(n, split.tilt_deg.mean())


def pair_metrics(split: Split, rel_hat: np.ndarray, heading_hat: np.ndarray, tilt_hat: np.ndarray) -> dict[str, float]:
    """The SPEC §7 pair errors of estimates on a split, through the same metric as the networks."""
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


def pose_from_homography(h_uav_to_sat: np.ndarray, geo: CameraGeometry) -> tuple[np.ndarray, float, float] | None:
    """Camera (r (3,) m relative to the crop centre, ψ °, θ °) from a UAV→satellite pixel homography; None if impossible.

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
            heading, tilt, _ = G.heading_tilt_roll(r_cw.T)
            return centre, float(heading), float(tilt)
    return None


class ClassicalMatcher:
    """SIFT + ratio test + RANSAC homography between a UAV image and a satellite crop."""

    def __init__(self, geo: CameraGeometry, upscale: float = 2.0, ratio: float = 0.85, min_inliers: int = 15, ransac_px: float = 1.5):
        self.geo, self.upscale, self.ratio, self.min_inliers, self.ransac_px = geo, upscale, ratio, min_inliers, ransac_px
        self.sift = cv2.SIFT_create()
        self.matcher = cv2.BFMatcher(cv2.NORM_L2)

    def features(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Keypoints (M, 2) in the image's own pixel coordinates, and their descriptors."""
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        big = cv2.resize(grey, None, fx=self.upscale, fy=self.upscale, interpolation=cv2.INTER_CUBIC)
        kps, desc = self.sift.detectAndCompute(big, None)
        pts = np.array([k.pt for k in kps], np.float32).reshape(-1, 2)
        return (pts + 0.5) / self.upscale - 0.5, desc

    def homography(self, uav: tuple, sat: tuple) -> tuple[np.ndarray | None, int]:
        """UAV → satellite pixel homography and its RANSAC inlier count (None, count below the minimum)."""
        (pu, du), (ps, ds) = uav, sat
        if du is None or ds is None or len(du) < 2 or len(ds) < 2:
            return None, 0
        good = [m for m, n in (p for p in self.matcher.knnMatch(du, ds, k=2) if len(p) == 2) if m.distance < self.ratio * n.distance]
        if len(good) < 4:
            return None, 0
        src = pu[[m.queryIdx for m in good]]
        dst = ps[[m.trainIdx for m in good]]
        h, mask = cv2.findHomography(src, dst, cv2.RANSAC, self.ransac_px)
        inliers = int(mask.sum()) if mask is not None else 0
        return (h if h is not None and inliers >= self.min_inliers else None), inliers

    def pose(self, uav: tuple, sat: tuple) -> tuple[np.ndarray, float, float] | None:
        h, _ = self.homography(uav, sat)
        if h is None:
            return None
        got = pose_from_homography(h, self.geo)
        if got is None:
            return None
        rel, heading, tilt = got
        if not (0 < rel[2] < 1000 and tilt < 80 and np.all(np.abs(rel[:2]) < 2 * G.CELL_RANGE_M)):
            return None
        return got


def classical_camera(split: Split, matcher: ClassicalMatcher, progress: bool = False) -> tuple[dict[str, float], np.ndarray]:
    """Pair errors of the classical pose (chance where it fails) and the per-pair success flags."""
    from tqdm import tqdm

    rel, heading, tilt = chance_estimates(split)
    ok = np.zeros(len(split), bool)
    for i in tqdm(range(len(split)), desc=f"classical {split.name}", disable=not progress):
        got = matcher.pose(matcher.features(read_image(split.uav_paths[i])), matcher.features(read_image(split.sat_paths[i])))
        if got is not None:
            rel[i], heading[i], tilt[i] = got
            ok[i] = True
    metrics = pair_metrics(split, rel, heading, tilt)
    metrics["success_rate"] = float(ok.mean())
    return metrics, ok


def classical_scene(split: Split, negatives: Sequence[int], matcher: ClassicalMatcher, progress: bool = False) -> dict[str, float]:
    """ROC-AUC of the RANSAC inlier count: each UAV image with its crop and with the non-matching crop ``negatives[i]``."""
    from torchmetrics.classification import BinaryAUROC
    from tqdm import tqdm

    pos, neg = np.zeros(len(split)), np.zeros(len(split))
    for i in tqdm(range(len(split)), desc=f"classical scene {split.name}", disable=not progress):
        fu = matcher.features(read_image(split.uav_paths[i]))
        pos[i] = matcher.homography(fu, matcher.features(read_image(split.sat_paths[i])))[1]
        neg[i] = matcher.homography(fu, matcher.features(read_image(split.sat_paths[int(negatives[i])])))[1]
    auroc = BinaryAUROC()
    auroc.update(torch.as_tensor(np.concatenate([pos, neg]), dtype=torch.float32), torch.cat([torch.ones(len(pos)), torch.zeros(len(neg))]).long())
    return {"auroc": float(auroc.compute()), "inliers_match_mean": float(pos.mean()), "inliers_non_match_mean": float(neg.mean())}
