"""Monocular visual odometry over a mostly planar scene (SPEC §6).

The paper runs ORB-SLAM2 and fixes its scale and frame with the ground truth of
the first 100 m. :class:`MonocularVO` is a real, small monocular VO for the
UAV's downward-looking camera, built on OpenCV:

* **Tracking**: Shi–Tomasi corners (``cv2.goodFeaturesToTrack``) tracked frame
  to frame with pyramidal KLT (``cv2.calcOpticalFlowPyrLK``) and a
  forward–backward check; new corners are detected at every keyframe where the
  image is empty of tracks.
* **Keyframes**: a pose is estimated only once the median flow since the last
  keyframe reaches ``keyframe_min_flow_px`` (a short baseline gives a poorly
  conditioned pose); frames in between are interpolated (linear position,
  geodesic rotation).
* **Pose: homography + plane, not the essential matrix.** Seen from 100–200 m
  the city is nearly a plane, where the essential matrix is degenerate. The
  first keyframe pair is initialised from the RANSAC homography
  (``cv2.findHomography`` + ``cv2.decomposeHomographyMat``), keeping the
  physically valid solution: reference points in front of the camera, the
  plane normal closest to the optical axis (the ground lies below a camera
  tilted ≤ 45° from nadir). That fixes the ground plane in the VO frame and the
  VO unit: the first camera's distance to the plane is 1. After that every
  track carries a 3-D landmark: born on the plane (back-projected from its
  keyframe's pose), then re-triangulated (midpoint of the rays from its birth
  keyframe and the current keyframe, once the parallax exceeds
  ``min_parallax_deg``, kept between 20 % of the camera height below and 80 %
  above the plane). Roofs thus get their own depth instead of biasing a planar
  fit (Detroit's buildings reach 55 m under a 100-200 m flight). Each keyframe's
  pose is RANSAC PnP on those landmarks from the constant-velocity guess, then
  Levenberg-Marquardt; a pose that jumps more than ``max_rotation_jump_deg``
  from the guess is rejected. Keyframes come at ``keyframe_min_flow_px`` median
  flow or ``keyframe_max_frames`` frames, whichever is first. The landmarks
  carry the monocular scale from keyframe to keyframe.
* **Tracking loss** (too few tracks or homography inliers, a pose below the
  plane or with a large reprojection error): the frame is marked ``lost`` and
  the last good frame stays the reference, so a short gap is bridged by
  tracking across it; after ``max_gap`` lost frames the features are
  re-initialised on the current frame, whose pose is extrapolated with the
  constant velocity of the last keyframes, with landmarks on the known plane
  (scale and frame are kept, the plane is not re-estimated).

The VO frame is the first camera's frame (OpenCV axes) with the unit above;
:func:`align_to_ground_truth` maps it to the world frame. :func:`noise_model_vo`
is a separate, synthetic stand-in for fast tests only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

import cv2
import numpy as np

from xview.errors import ConfigError


@dataclass(frozen=True)
class VOTrajectory:
    """A camera trajectory, one row per frame.

    Attributes:
        positions: (N, 3) camera centres (world frame, metres, after
            :func:`align_to_ground_truth`; VO units and frame before).
        rotations: (N, 3, 3) camera-to-world (or camera-to-VO-frame) rotations.
        lost: (N,) bool, frames whose pose is not measured (tracking lost);
            their pose is bridged by interpolation or constant velocity.
        keyframes: (K,) int indices of the frames whose pose was estimated.
    """

    positions: np.ndarray
    rotations: np.ndarray
    lost: np.ndarray
    keyframes: np.ndarray

    def increments(self) -> tuple[np.ndarray, np.ndarray]:
        """Frame-to-frame increments in the trajectory's frame (SPEC §6).

        Returns:
            ``delta_p`` (N−1, 3) with ``p[k+1] = p[k] + delta_p[k]`` and
            ``delta_r`` (N−1, 3, 3) with ``R[k+1] = delta_r[k] @ R[k]``.
        """
        delta_p = np.diff(self.positions, axis=0)
        delta_r = self.rotations[1:] @ np.swapaxes(self.rotations[:-1], -1, -2)
        return delta_p, delta_r


# ----------------------------------------------------------------------------
# Rotation helpers
# ----------------------------------------------------------------------------
def _log_so3(r: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.ascontiguousarray(r, dtype=np.float64))[0].ravel()


def _exp_so3(w: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(w, dtype=np.float64).reshape(3, 1))[0]


def _interpolate(p0: np.ndarray, r0: np.ndarray, p1: np.ndarray, r1: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose at fraction ``s`` of the way from pose 0 to pose 1 (``s`` may lie outside [0, 1])."""
    return p0 + s * (p1 - p0), _exp_so3(s * _log_so3(r1 @ r0.T)) @ r0


# ----------------------------------------------------------------------------
# Visual odometry
# ----------------------------------------------------------------------------
@dataclass
class _Reference:
    """The last well-tracked frame: its image, its corners and their keyframe positions."""

    grey: np.ndarray
    pts: np.ndarray  # (M, 2) pixels in this frame
    pts_kf: np.ndarray  # (M, 2) the same corners in the keyframe
    fresh: bool = False  # set by a (re-)initialisation until a frame tracks from it
    xyz: np.ndarray | None = None  # (M, 3) landmarks in the VO frame (NaN: unknown)
    uv0: np.ndarray | None = None  # (M, 2) pixels in the keyframe where each track was born
    kf0: np.ndarray | None = None  # (M,) that keyframe's index
    tri: np.ndarray | None = None  # (M,) bool, landmark triangulated (else on the plane)

    def __post_init__(self):
        m = len(self.pts)
        if self.xyz is None:
            self.xyz = np.full((m, 3), np.nan)
        if self.uv0 is None:
            self.uv0 = self.pts_kf.astype(np.float64).copy()
        if self.kf0 is None:
            self.kf0 = np.full(m, -1, int)
        if self.tri is None:
            self.tri = np.zeros(m, bool)

    def take(self, grey: np.ndarray, pts: np.ndarray, keep: np.ndarray) -> "_Reference":
        """The tracks ``keep`` at their new pixels ``pts`` (already subset) in frame ``grey``."""
        return _Reference(grey, pts, self.pts_kf[keep], self.fresh, self.xyz[keep], self.uv0[keep], self.kf0[keep], self.tri[keep])


class MonocularVO:
    """Monocular VO of a downward-looking camera over near-planar ground (see the module docstring).

    Args:
        k: (3, 3) camera intrinsics, pixels.
        max_features: corners kept per frame.
        min_tracked: fewer tracked corners (or homography inliers) means tracking loss.
        keyframe_min_flow_px: median flow since the keyframe that makes a new keyframe.
        ransac_threshold_px: homography RANSAC inlier threshold.
        max_reprojection_px: median reprojection error above which a pose is rejected.
        fb_max_px: forward–backward KLT error above which a track is dropped.
        min_distance_px: minimum spacing of detected corners.
        max_gap: lost frames bridged by tracking from the last good frame
            before the features are re-initialised.
        init_flow_factor: the first (initialising) pair needs this many times
            ``keyframe_min_flow_px``: the plane normal from a homography
            decomposition needs a longer baseline than planar PnP does.
        keyframe_max_frames: frames after which a keyframe is made whatever the flow.
        pnp_threshold_px: RANSAC PnP inlier threshold on the landmarks.
        min_parallax_deg: ray angle needed to (re-)triangulate a landmark.
        max_rotation_jump_deg: largest rotation from the constant-velocity guess accepted.
    """

    def __init__(
        self,
        k: np.ndarray,
        *,
        max_features: int = 300,
        min_tracked: int = 30,
        keyframe_min_flow_px: float = 8.0,
        ransac_threshold_px: float = 1.0,
        max_reprojection_px: float = 1.5,
        fb_max_px: float = 0.5,
        min_distance_px: float = 5.0,
        max_gap: int = 10,
        init_flow_factor: float = 2.0,
        keyframe_max_frames: int = 20,
        pnp_threshold_px: float = 2.0,
        min_parallax_deg: float = 1.0,
        max_rotation_jump_deg: float = 10.0,
    ):
        self.k = np.asarray(k, dtype=np.float64)
        self.max_features = max_features
        self.min_tracked = min_tracked
        self.keyframe_min_flow_px = keyframe_min_flow_px
        self.ransac_threshold_px = ransac_threshold_px
        self.max_reprojection_px = max_reprojection_px
        self.fb_max_px = fb_max_px
        self.min_distance_px = min_distance_px
        self.max_gap = max_gap
        self.init_flow_factor = init_flow_factor
        self.keyframe_max_frames = keyframe_max_frames
        self.pnp_threshold_px = pnp_threshold_px
        self.min_parallax_deg = min_parallax_deg
        self.max_rotation_jump_deg = max_rotation_jump_deg
        self._klt = dict(winSize=(15, 15), maxLevel=3, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03))

    # -- features ---------------------------------------------------------------
    def _detect(self, grey: np.ndarray, existing: np.ndarray) -> np.ndarray:
        """Existing corners plus new ones where the image has none, (M, 2) float32."""
        need = self.max_features - len(existing)
        if need <= 0:
            return existing
        mask = np.full(grey.shape, 255, np.uint8)
        for x, y in existing:
            cv2.circle(mask, (int(round(x)), int(round(y))), int(self.min_distance_px), 0, -1)
        new = cv2.goodFeaturesToTrack(grey, need, 0.01, self.min_distance_px, mask=mask, blockSize=5)
        if new is None:
            return existing
        return np.vstack([existing, new.reshape(-1, 2)]).astype(np.float32)

    def _track(self, grey0: np.ndarray, grey1: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """KLT with forward–backward check: (M, 2) tracked positions and (M,) bool validity."""
        if len(pts) == 0:
            return pts, np.zeros(0, bool)
        p0 = pts.reshape(-1, 1, 2)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(grey0, grey1, p0, None, **self._klt)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(grey1, grey0, p1, None, **self._klt)
        h, w = grey1.shape
        p1 = p1.reshape(-1, 2)
        ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm(back.reshape(-1, 2) - pts, axis=1) < self.fb_max_px)
        ok &= (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
        return p1, ok

    # -- geometry ---------------------------------------------------------------
    def _inliers(self, pts_kf: np.ndarray, pts: np.ndarray) -> np.ndarray | None:
        """Homography RANSAC inlier mask, or None when too few or degenerate."""
        if len(pts) < max(self.min_tracked, 4):
            return None
        h, mask = cv2.findHomography(pts_kf, pts, cv2.RANSAC, self.ransac_threshold_px, maxIters=500, confidence=0.995)
        if h is None or mask is None or int(mask.sum()) < self.min_tracked:
            return None
        return mask.ravel().astype(bool)

    def _initialise(self, pts_kf: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """First pair: (R_c1c0, t, n) from the homography, the plane ``n·X = 1`` in camera 0; None if invalid."""
        inl = self._inliers(pts_kf, pts)
        if inl is None:
            return None
        h, _ = cv2.findHomography(pts_kf[inl], pts[inl], 0)
        if h is None:
            return None
        _, rs, ts, ns = cv2.decomposeHomographyMat(h, self.k)
        m0 = self._rays(pts_kf[inl])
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

    def _rays(self, pts: np.ndarray) -> np.ndarray:
        """(M, 3) normalised camera rays ``K⁻¹(u, v, 1)`` with unit z."""
        return np.column_stack([(pts[:, 0] - self.k[0, 2]) / self.k[0, 0], (pts[:, 1] - self.k[1, 2]) / self.k[1, 1], np.ones(len(pts))])

    def _plane_points(self, pts: np.ndarray, pos: np.ndarray, r_wc: np.ndarray, plane: tuple[np.ndarray, float]) -> np.ndarray:
        """Back-project pixels onto the VO ground plane ``n·X = d``: (M, 3), NaN where it is not in front."""
        n, d = plane
        rays = self._rays(pts) @ r_wc.T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (d - n @ pos) / (rays @ n)
        s = np.where(s > 0, s, np.nan)
        return pos + s[:, None] * rays

    def _pose(self, pts_kf: np.ndarray, pts: np.ndarray, kf_pose: tuple[np.ndarray, np.ndarray], plane: tuple[np.ndarray, float]) -> tuple[np.ndarray, np.ndarray] | None:
        """Pose (position, R_wc) of the current frame from the keyframe's plane points; None if rejected."""
        inl = self._inliers(pts_kf, pts)
        if inl is None:
            return None
        x = self._plane_points(pts_kf[inl], *kf_pose, plane)
        good = np.isfinite(x).all(1)
        if good.sum() < self.min_tracked:
            return None
        x, uv = x[good], pts[inl][good].astype(np.float64)
        ok, rvec, tvec = cv2.solvePnP(x, uv, self.k, None, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            return None
        rvec, tvec = cv2.solvePnPRefineLM(x, uv, self.k, None, rvec, tvec)
        proj, _ = cv2.projectPoints(x, rvec, tvec, self.k, None)
        if np.median(np.linalg.norm(proj.reshape(-1, 2) - uv, axis=1)) > self.max_reprojection_px:
            return None
        r_cw = _exp_so3(rvec)
        pos = -r_cw.T @ tvec.ravel()
        n, d = plane
        if d - n @ pos <= 0:  # the camera must stay on its side of the ground
            return None
        return pos, r_cw.T

    # -- main loop --------------------------------------------------------------
    def run(self, frames: Iterable[np.ndarray]) -> VOTrajectory:
        """Run over a sequence of RGB uint8 (H, W, 3) or grey (H, W) frames (streamed).

        Returns:
            The trajectory in the VO frame (first camera's axes, unit = its
            distance to the ground plane), up to a similarity of the world.
        Raises:
            RuntimeError: when no keyframe pair ever initialises (no trajectory).
        """
        poses: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # keyframe index -> (position, R_wc)
        lost: list[bool] = []
        plane: tuple[np.ndarray, float] | None = None
        ref: _Reference | None = None
        kf = -1
        gap = 0
        for i, frame in enumerate(frames):
            grey = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY) if frame.ndim == 3 else np.asarray(frame, np.uint8)
            lost.append(False)
            if ref is None:
                ref, kf = self._start(grey, i, poses), i
                continue
            pts, ok = self._track(ref.grey, grey, ref.pts)
            cur = ref.take(grey, pts[ok], ok)
            if len(cur.pts) >= self.min_tracked:
                flow = float(np.median(np.linalg.norm(cur.pts - cur.pts_kf, axis=1)))
                few = len(cur.pts) < max(2 * self.min_tracked, self.max_features // 3)
                long = plane is not None and i - kf >= self.keyframe_max_frames
                if flow < self.keyframe_min_flow_px * (self.init_flow_factor if plane is None else 1.0) and not few and not long and gap == 0:
                    ref = cur
                    continue
                if plane is None and flow < self.init_flow_factor * self.keyframe_min_flow_px:
                    # Too short a baseline to initialise and too few corners to wait: start over here.
                    poses.clear()
                    ref, kf, gap = self._start(grey, i, poses), i, 0
                    continue
                if plane is None:
                    init = self._initialise(cur.pts_kf, cur.pts)
                    pose = None
                    if init is not None:
                        r, t, n = init
                        pose, plane = (-r.T @ t, r.T), (n, 1.0)
                        cur.xyz = self._plane_points(cur.pts_kf, *poses[kf], plane)
                        cur.kf0[:] = kf
                else:
                    pose, inl = self._pnp(cur, self._predict(poses, kf, i), plane)
                    if pose is not None:
                        cur = cur.take(grey, cur.pts[inl], inl)
                if pose is not None:
                    poses[i], kf, gap = pose, i, 0
                    self._triangulate(cur, poses, pose, plane)
                    ref = self._keyframe_ref(grey, cur, i, pose, plane)
                    continue
            # Lost: keep the last good frame as the reference, unless the gap is too
            # long or the reference is a re-initialisation that never tracked (a bad frame).
            lost[i] = True
            gap += 1
            if gap <= self.max_gap and not ref.fresh:
                continue
            if plane is None:
                poses.clear()
                ref, kf, gap = self._start(grey, i, poses), i, 0
            else:
                # Re-initialise from the last good motion and the known plane: scale and frame are kept.
                poses[i] = self._extrapolate(poses, i)
                empty = _Reference(grey, np.zeros((0, 2), np.float32), np.zeros((0, 2), np.float32))
                ref = self._keyframe_ref(grey, empty, i, poses[i], plane)
                ref.fresh, kf, gap = True, i, 0
        if plane is None or len(poses) < 2:
            raise RuntimeError(
                f"visual odometry failed on all {len(lost)} frames: no pair of frames gave a valid pose "
                f"(need >= {self.min_tracked} tracked corners and homography inliers; blank, textureless or too short a sequence?)"
            )
        return self._fill(poses, np.array(lost))

    def _keyframe_ref(self, grey, cur: _Reference, i: int, pose, plane) -> _Reference:
        """The new keyframe's reference: the surviving tracks plus new corners, landmarks on the plane."""
        pts = self._detect(grey, cur.pts.astype(np.float32))
        m, new = len(cur.pts), len(pts) - len(cur.pts)
        xyz = np.vstack([cur.xyz, self._plane_points(pts[m:], *pose, plane)]) if new else cur.xyz
        uv0 = np.vstack([cur.uv0, pts[m:].astype(np.float64)]) if new else cur.uv0
        kf0 = np.concatenate([cur.kf0, np.full(new, i, int)])
        tri = np.concatenate([cur.tri, np.zeros(new, bool)])
        return _Reference(grey, pts, pts.copy(), False, xyz, uv0, kf0, tri)

    def _predict(self, poses: dict, kf: int, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Constant-velocity guess of frame ``i``'s pose (the last keyframe's pose with one keyframe)."""
        return self._extrapolate(poses, i) if len(poses) >= 2 else poses[kf]

    def _pnp(self, cur: _Reference, guess, plane):
        """Pose (position, R_wc) from the tracks' landmarks by RANSAC PnP from ``guess``, and the inlier mask; (None, None) if rejected."""
        good = np.isfinite(cur.xyz).all(1)
        if good.sum() < self.min_tracked:
            return None, None
        idx = np.flatnonzero(good)
        x, uv = cur.xyz[idx], cur.pts[idx].astype(np.float64)
        p0, r0 = guess
        rvec = _log_so3(r0.T).reshape(3, 1)
        tvec = (-r0.T @ p0).reshape(3, 1)
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            x, uv, self.k, None, rvec.copy(), tvec.copy(), useExtrinsicGuess=True, iterationsCount=100,
            reprojectionError=self.pnp_threshold_px, confidence=0.99, flags=cv2.SOLVEPNP_ITERATIVE,
        )
        if not ok or inl is None or len(inl) < self.min_tracked:
            return None, None
        inl = inl.ravel()
        rvec, tvec = cv2.solvePnPRefineLM(x[inl], uv[inl], self.k, None, rvec, tvec)
        proj, _ = cv2.projectPoints(x, rvec, tvec, self.k, None)
        err = np.linalg.norm(proj.reshape(-1, 2) - uv, axis=1)
        keep = err < self.pnp_threshold_px
        if keep.sum() < self.min_tracked or np.median(err[keep]) > self.max_reprojection_px:
            return None, None
        r_cw = _exp_so3(rvec)
        pos = -r_cw.T @ tvec.ravel()
        n, d = plane
        if d - n @ pos <= 0:  # the camera must stay on its side of the ground
            return None, None
        # An implausible jump from the constant-velocity guess is a failure, not a motion.
        if np.degrees(np.linalg.norm(_log_so3(r_cw.T @ r0.T))) > self.max_rotation_jump_deg:
            return None, None
        mask = np.zeros(len(cur.pts), bool)
        mask[idx[keep]] = True
        return (pos, r_cw.T), mask

    def _triangulate(self, cur: _Reference, poses: dict, pose, plane) -> None:
        """Re-triangulate every track from its birth keyframe and this keyframe (midpoint), where the parallax suffices."""
        if len(cur.pts) == 0:
            return
        pos, r = pose
        known = np.array([k0 in poses for k0 in cur.kf0])
        if not known.any():
            return
        c1 = np.array([poses[k0][0] if ok else pos for k0, ok in zip(cur.kf0, known)])
        r1 = np.array([poses[k0][1] if ok else r for k0, ok in zip(cur.kf0, known)])
        d1 = np.einsum("nij,nj->ni", r1, self._rays(cur.uv0))
        d2 = self._rays(cur.pts.astype(np.float64)) @ r.T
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

    def _start(self, grey: np.ndarray, i: int, poses: dict) -> _Reference | None:
        """A first keyframe (identity pose) when the image has enough corners."""
        pts = self._detect(grey, np.zeros((0, 2), np.float32))
        if len(pts) < self.min_tracked:
            return None
        poses[i] = (np.zeros(3), np.eye(3))
        return _Reference(grey, pts, pts.copy(), fresh=True)

    def _keyframe_pose(self, pts_kf, pts, kf: int, poses: dict, plane):
        """Pose of the current frame against keyframe ``kf``; on the first pair also the plane."""
        if plane is None:
            init = self._initialise(pts_kf, pts)
            if init is None:
                return None
            r, t, n = init
            # The first keyframe's pose is the identity: the VO frame is its camera frame.
            return (-r.T @ t, r.T), (n, 1.0)
        return self._pose(pts_kf, pts, poses[kf], plane)

    @staticmethod
    def _extrapolate(poses: dict, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Constant-velocity pose at frame ``i`` from the last two keyframes."""
        (a, (pa, ra)), (b, (pb, rb)) = sorted(poses.items())[-2:]
        return _interpolate(pa, ra, pb, rb, (i - a) / (b - a))

    @staticmethod
    def _fill(poses: dict, lost: np.ndarray) -> VOTrajectory:
        """Poses of every frame: interpolated between keyframes, constant velocity beyond the ends."""
        n = len(lost)
        idx = np.array(sorted(poses))
        pos, rot = np.empty((n, 3)), np.empty((n, 3, 3))
        for i in range(n):
            j = int(np.clip(np.searchsorted(idx, i, side="right") - 1, 0, len(idx) - 2))
            a, b = idx[j], idx[j + 1]
            pos[i], rot[i] = _interpolate(*poses[a], *poses[b], (i - a) / (b - a))
        lost = lost.copy()
        lost[: idx[0]] = True
        return VOTrajectory(pos, rot, lost, idx[~lost[idx]])


# ----------------------------------------------------------------------------
# Alignment (paper: scale and frame fixed on the first 100 m)
# ----------------------------------------------------------------------------
def align_to_ground_truth(vo: VOTrajectory, gt_positions: np.ndarray, gt_rotations: np.ndarray | None = None, distance_m: float = 100.0) -> VOTrajectory:
    """Map a VO trajectory into the world by the similarity fitted on the first ``distance_m`` metres.

    Umeyama fit of ``gt ≈ s·Q·vo + t`` over the frames until the ground-truth
    path length reaches ``distance_m``. The paper's first 100 m are a straight
    line, where positions alone leave the rotation about that line free; with
    ``gt_rotations`` the rotation also matches the camera orientations
    (``Q ≈ R_gt·R_voᵀ``, equal weight to the normalised position term).

    Args:
        vo: trajectory in the VO frame (N frames).
        gt_positions: (N, 3) world frame, metres.
        gt_rotations: (N, 3, 3) camera-to-world, or None.
    Returns:
        The whole trajectory in the world frame: positions ``s·Q·p + t``,
        rotations ``Q·R``.
    """
    gt = np.asarray(gt_positions, dtype=np.float64)
    if gt.shape != vo.positions.shape:
        raise ValueError(f"gt_positions {gt.shape} must match the VO positions {vo.positions.shape}")
    path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gt, axis=0), axis=1))])
    m = int(np.searchsorted(path, distance_m)) + 1
    if m > len(gt) or path[-1] < distance_m:
        raise ConfigError(f"the trajectory is {path[-1]:.1f} m long: it must exceed distance_m={distance_m} m to fix the VO scale")
    p, q = vo.positions[:m], gt[:m]
    pc, qc = p - p.mean(0), q - q.mean(0)
    sp, sq = np.sqrt((pc**2).sum(1).mean()), np.sqrt((qc**2).sum(1).mean())
    if sp <= 0:
        raise ValueError("the VO positions do not move over the alignment stretch: the scale is undefined")
    cov = (qc / sq).T @ (pc / sp) / m
    if gt_rotations is not None:
        cov = cov + (np.asarray(gt_rotations, dtype=np.float64)[:m] @ np.swapaxes(vo.rotations[:m], -1, -2)).mean(0)
    u, _, vt = np.linalg.svd(cov)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rot = u @ d @ vt
    scale = float(np.sum(qc * (pc @ rot.T)) / np.sum(pc**2))
    trans = q.mean(0) - scale * rot @ p.mean(0)
    return replace(vo, positions=scale * vo.positions @ rot.T + trans, rotations=rot @ vo.rotations)


# ----------------------------------------------------------------------------
# Noise model (fast tests only)
# ----------------------------------------------------------------------------
def noise_model_vo(gt_positions: np.ndarray, gt_rotations: np.ndarray, rng: np.random.Generator, sigma_p: float = 0.02, sigma_deg: float = 0.05, scale_bias: float = 0.01) -> VOTrajectory:
    """A NOISE-MODEL stand-in for VO, for fast tests only; never used for results.

    The ground-truth increments corrupted as a drifting VO would be: each
    position increment is scaled by ``1 + scale_bias``, rotated by the
    accumulated rotation error and perturbed by N(0, ``sigma_p``²) metres per
    axis; each rotation increment gets a random rotation of N(0,
    ``sigma_deg``²) degrees per axis. Errors accumulate (random walk), so the
    drift grows with the distance flown. World frame, starting at the truth.
    """
    gt_p = np.asarray(gt_positions, dtype=np.float64)
    gt_r = np.asarray(gt_rotations, dtype=np.float64)
    n = len(gt_p)
    pos, rot = np.empty((n, 3)), np.empty((n, 3, 3))
    pos[0], rot[0] = gt_p[0], gt_r[0]
    err = np.eye(3)  # accumulated rotation error, world frame
    for i in range(n - 1):
        err = _exp_so3(np.radians(rng.normal(0.0, sigma_deg, 3))) @ err
        pos[i + 1] = pos[i] + err @ ((1.0 + scale_bias) * (gt_p[i + 1] - gt_p[i])) + rng.normal(0.0, sigma_p, 3)
        rot[i + 1] = err @ gt_r[i + 1]
    return VOTrajectory(pos, rot, np.zeros(n, bool), np.arange(n))
