"""VO stage 2, initialisation: the ground plane and the first motion from a homography.

Seen from 100–200 m the city is nearly a plane, where the essential matrix is
degenerate. The first keyframe pair is initialised from the RANSAC homography
(``cv2.findHomography`` + ``cv2.decomposeHomographyMat``), keeping the
physically valid solution: reference points in front of the camera, the
plane normal closest to the optical axis (the ground lies below a camera
tilted ≤ 45° from nadir). That fixes the ground plane in the VO frame and the
VO unit: the first camera's distance to the plane is 1.
"""

from __future__ import annotations

import cv2
import numpy as np


def rays(k: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(M, 3) camera rays ``K⁻¹(u, v, 1)`` with unit z."""
    return np.column_stack([(pts[:, 0] - k[0, 2]) / k[0, 0], (pts[:, 1] - k[1, 2]) / k[1, 1], np.ones(len(pts))])


def plane_points(k: np.ndarray, pts: np.ndarray, pos: np.ndarray, r_wc: np.ndarray, plane: tuple[np.ndarray, float]) -> np.ndarray:
    """Back-project pixels onto the VO ground plane ``n·X = d``: (M, 3), NaN where it is not in front."""
    n, d = plane
    r = rays(k, pts) @ r_wc.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (d - n @ pos) / (r @ n)
    s = np.where(s > 0, s, np.nan)
    return pos + s[:, None] * r


class PlaneInitialiser:
    """The first pair's relative pose and the ground plane.

    Args:
        k: (3, 3) intrinsics.
        min_tracked: fewer homography inliers is a failure.
        ransac_threshold_px: homography RANSAC inlier threshold.
    """

    def __init__(self, k: np.ndarray, min_tracked: int = 30, ransac_threshold_px: float = 1.0):
        self.k, self.min_tracked, self.ransac_threshold_px = k, min_tracked, ransac_threshold_px

    def inliers(self, pts_kf: np.ndarray, pts: np.ndarray) -> np.ndarray | None:
        """Homography RANSAC inlier mask, or None when too few or degenerate."""
        if len(pts) < max(self.min_tracked, 4):
            return None
        h, mask = cv2.findHomography(pts_kf, pts, cv2.RANSAC, self.ransac_threshold_px, maxIters=500, confidence=0.995)
        if h is None or mask is None or int(mask.sum()) < self.min_tracked:
            return None
        return mask.ravel().astype(bool)

    def initialise(self, pts_kf: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(R_c1c0, t, n) from the homography, the plane ``n·X = 1`` in camera 0; None if invalid."""
        inl = self.inliers(pts_kf, pts)
        if inl is None:
            return None
        h, _ = cv2.findHomography(pts_kf[inl], pts[inl], 0)
        if h is None:
            return None
        _, rs, ts, ns = cv2.decomposeHomographyMat(h, self.k)
        m0 = rays(self.k, pts_kf[inl])
        best = None
        for r, t, n in zip(rs, ts, ns):
            n = n.ravel()
            # Physically valid: reference points in front (n·m > 0 for the plane n·X = d > 0);
            # among those the normal nearest the optical axis (the ground is below).
            if np.mean(m0 @ n > 0) < 0.9:
                continue
            if best is None or n[2] > best[2][2]:
                best = (r, t.ravel(), n)
        return best
