"""VO stage 3, pose: RANSAC PnP on the tracks' landmarks, and their (re-)triangulation.

After initialisation every track carries a 3-D landmark: born on the plane
(back-projected from its keyframe's pose), then re-triangulated (midpoint of
the rays from its birth keyframe and the current keyframe, once the parallax
exceeds ``min_parallax_deg``, kept between 20 % of the camera height below
and 80 % above the plane). Roofs thus get their own depth instead of biasing
a planar fit. Each keyframe's pose is RANSAC PnP on those landmarks from the
constant-velocity guess, then Levenberg-Marquardt; a pose that jumps more
than ``max_rotation_jump_deg`` from the guess is rejected.
"""

from __future__ import annotations

import cv2
import numpy as np

from xview.vo.initialisation import rays
from xview.vo.tracking import Tracks
from xview.vo.trajectory import exp_so3, log_so3

Pose = tuple[np.ndarray, np.ndarray]  # (position (3,), R_wc (3, 3)) in the VO frame


class PnPPose:
    """A keyframe's pose from its tracks' landmarks.

    Args:
        k: (3, 3) intrinsics.
        min_tracked: fewer inliers is a failure.
        pnp_threshold_px: RANSAC PnP inlier threshold.
        max_reprojection_px: median reprojection error above which a pose is rejected.
        max_rotation_jump_deg: largest rotation from the guess accepted.
    """

    def __init__(
        self, k: np.ndarray, min_tracked: int = 30, pnp_threshold_px: float = 2.0, max_reprojection_px: float = 1.5, max_rotation_jump_deg: float = 10.0
    ):
        self.k, self.min_tracked = k, min_tracked
        self.pnp_threshold_px, self.max_reprojection_px, self.max_rotation_jump_deg = pnp_threshold_px, max_reprojection_px, max_rotation_jump_deg

    def solve(self, cur: Tracks, guess: Pose, plane: tuple[np.ndarray, float]) -> tuple[Pose | None, np.ndarray | None]:
        """Pose by RANSAC PnP from ``guess``, and the inlier mask over the tracks; (None, None) if rejected."""
        good = np.isfinite(cur.xyz).all(1)
        if good.sum() < self.min_tracked:
            return None, None
        idx = np.flatnonzero(good)
        x, uv = cur.xyz[idx], cur.pts[idx].astype(np.float64)
        p0, r0 = guess
        rvec = log_so3(r0.T).reshape(3, 1)
        tvec = (-r0.T @ p0).reshape(3, 1)
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            x, uv, self.k, None, rvec.copy(), tvec.copy(), useExtrinsicGuess=True, iterationsCount=100,
            reprojectionError=self.pnp_threshold_px, confidence=0.99, flags=cv2.SOLVEPNP_ITERATIVE,
        )  # fmt: skip
        if not ok or inl is None or len(inl) < self.min_tracked:
            return None, None
        inl = inl.ravel()
        rvec, tvec = cv2.solvePnPRefineLM(x[inl], uv[inl], self.k, None, rvec, tvec)
        proj, _ = cv2.projectPoints(x, rvec, tvec, self.k, None)
        err = np.linalg.norm(proj.reshape(-1, 2) - uv, axis=1)
        keep = err < self.pnp_threshold_px
        if keep.sum() < self.min_tracked or np.median(err[keep]) > self.max_reprojection_px:
            return None, None
        r_cw = exp_so3(rvec)
        pos = -r_cw.T @ tvec.ravel()
        n, d = plane
        if d - n @ pos <= 0:  # the camera must stay on its side of the ground
            return None, None
        # An implausible jump from the constant-velocity guess is a failure, not a motion.
        if np.degrees(np.linalg.norm(log_so3(r_cw.T @ r0.T))) > self.max_rotation_jump_deg:
            return None, None
        mask = np.zeros(len(cur.pts), bool)
        mask[idx[keep]] = True
        return (pos, r_cw.T), mask


class Triangulator:
    """Re-triangulates every track from its birth keyframe and the current keyframe (midpoint of the two rays)."""

    def __init__(self, k: np.ndarray, min_parallax_deg: float = 1.0):
        self.k, self.min_parallax_deg = k, min_parallax_deg

    def update(self, cur: Tracks, poses: dict[int, Pose], pose: Pose, plane: tuple[np.ndarray, float]) -> None:
        """Where the parallax suffices and the point is plausible (near the ground), the track's landmark moves there."""
        if len(cur.pts) == 0:
            return
        pos, r = pose
        known = np.array([k0 in poses for k0 in cur.kf0])
        if not known.any():
            return
        c1 = np.array([poses[k0][0] if ok else pos for k0, ok in zip(cur.kf0, known)])
        r1 = np.array([poses[k0][1] if ok else r for k0, ok in zip(cur.kf0, known)])
        d1 = np.einsum("nij,nj->ni", r1, rays(self.k, cur.uv0))
        d2 = rays(self.k, cur.pts.astype(np.float64)) @ r.T
        d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
        d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
        w = c1 - pos
        b, dd, e = np.sum(d1 * d2, 1), np.sum(d1 * w, 1), np.sum(d2 * w, 1)
        den = 1.0 - b**2
        with np.errstate(divide="ignore", invalid="ignore"):
            s1 = (b * e - dd) / den
            s2 = (e - b * dd) / den
        x = 0.5 * (c1 + s1[:, None] * d1 + pos + s2[:, None] * d2)
        n, dist = plane
        height = dist - n @ pos  # camera height over the plane
        above = dist - x @ n  # landmark height over the plane (positive: above the ground)
        parallax = np.degrees(np.arccos(np.clip(b, -1.0, 1.0)))
        ok = known & (parallax > self.min_parallax_deg) & (s1 > 0) & (s2 > 0) & (above > -0.2 * height) & (above < 0.8 * height)
        ok &= np.isfinite(x).all(1)
        cur.xyz[ok] = x[ok]
        cur.tri |= ok
