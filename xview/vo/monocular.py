"""The monocular VO loop: tracking → initialisation → keyframes → pose → recovery (see the package docstring)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from xview.errors import ConfigError, settings_from
from xview.vo.initialisation import PlaneInitialiser, plane_points
from xview.vo.keyframes import RESTART, WAIT, KeyframePolicy, keyframe_tracks
from xview.vo.pose import PnPPose, Triangulator
from xview.vo.recovery import Recovery, extrapolate, given_pose, predict
from xview.vo.refinement import WindowAdjustment
from xview.vo.tracking import FeatureTracker, Tracks
from xview.vo.trajectory import VOTrajectories, VOTrajectory, as_given, fill


@dataclass(frozen=True)
class VOSettings:
    """The VO's keys (``vo.params``, conf/flight.yaml), checked as they are built.

    Keys:
        max_features: corners kept per frame.
        min_tracked: fewer tracked corners (or homography inliers) means tracking loss.
        keyframe_min_flow_px: median flow since the keyframe that makes a new keyframe
            (for a ``reference_width_px`` wide frame: it scales with the width).
        ransac_threshold_px: homography RANSAC inlier threshold.
        max_reprojection_px: median reprojection error above which a pose is rejected.
        fb_max_px: forward–backward KLT error above which a track is dropped.
        min_distance_px: minimum spacing of detected corners (scales with the width, too).
        max_gap: lost frames bridged by tracking from the last good frame
            before the features are re-initialised.
        init_flow_factor: the first (initialising) pair needs this many times
            ``keyframe_min_flow_px``.
        keyframe_max_frames: frames after which a keyframe is made whatever the flow.
        pnp_threshold_px: RANSAC PnP inlier threshold on the landmarks.
        min_parallax_deg: ray angle needed to (re-)triangulate a landmark.
        max_rotation_jump_deg: largest rotation from the constant-velocity guess accepted.
        window: keyframes of the local bundle adjustment (:mod:`~xview.vo.refinement`); 0 turns it off.
        plane_sigma: its prior on ground landmarks: σ of their distance to the plane, in camera heights.
        plane_prior: ``relative`` (the height in the adjustment) or ``fixed`` (the newest keyframe's before it, as
            before 2026-12-24): see :class:`~xview.vo.refinement.WindowAdjustment`.
        reference_width_px: the frame width the two scaled settings are given for. The
            resolution is a config value: the same settings hold a 128 px and a 512 px camera.
    """

    max_features: int = 400
    min_tracked: int = 30
    keyframe_min_flow_px: float = 8.0
    ransac_threshold_px: float = 1.0
    max_reprojection_px: float = 1.5
    fb_max_px: float = 0.5
    min_distance_px: float = 5.0
    max_gap: int = 10
    init_flow_factor: float = 2.0
    keyframe_max_frames: int = 20
    pnp_threshold_px: float = 2.0
    min_parallax_deg: float = 1.0
    max_rotation_jump_deg: float = 10.0
    window: int = 10
    plane_sigma: float = 0.1
    plane_prior: str = "relative"
    reference_width_px: int = 128

    def __post_init__(self) -> None:
        if self.reference_width_px < 1:
            raise ConfigError(f"vo.params.reference_width_px={self.reference_width_px}: must be >= 1 pixel")


class MonocularVO:
    """Monocular VO of a downward-looking camera over near-planar ground.

    Args:
        k: (3, 3) camera intrinsics, pixels.
        params: the VO's keys (:class:`VOSettings`, ``vo.params``).
    """

    def __init__(self, k: np.ndarray, **params):
        s = self.settings = settings_from(VOSettings, params, "vo.params")
        self.k = np.asarray(k, dtype=np.float64)
        self.min_tracked = s.min_tracked
        scale = (2.0 * self.k[0, 2] + 1.0) / s.reference_width_px  # the frame width, from the principal point at its centre
        self.tracker = FeatureTracker(s.max_features, s.min_distance_px * scale, s.fb_max_px)
        self.initialiser = PlaneInitialiser(self.k, s.min_tracked, s.ransac_threshold_px)
        self.keyframes = KeyframePolicy(s.keyframe_min_flow_px * scale, s.init_flow_factor, s.keyframe_max_frames, s.min_tracked, s.max_features)
        self.pnp = PnPPose(self.k, s.min_tracked, s.pnp_threshold_px, s.max_reprojection_px, s.max_rotation_jump_deg)
        self.triangulator = Triangulator(self.k, s.min_parallax_deg)
        self.recovery = Recovery(s.max_gap)
        self.refinement = WindowAdjustment(self.k, s.window, plane_sigma=s.plane_sigma, plane_prior=s.plane_prior)
        self.window = s.window

    def run(self, frames: Iterable[np.ndarray]) -> VOTrajectory:
        """Run over a sequence of RGB uint8 (H, W, 3) or grey (H, W) frames (streamed): the final trajectory
        (:meth:`trajectories`).

        Returns:
            The trajectory in the VO frame (first camera's axes, unit = its
            distance to the ground plane), up to a similarity of the world.
        Raises:
            RuntimeError: when no keyframe pair ever initialises (no trajectory).
        """
        return self.trajectories(frames).final

    def trajectories(self, frames: Iterable[np.ndarray]) -> VOTrajectories:
        """Run over the frames (as :meth:`run`): the trajectory as the VO ends with it, and as it gave it frame by frame."""
        # One BLAS thread: the window adjustment's products are small, and a pool's threads spin after each one, taking
        # the cores from KLT's (on the paper flight's frames, decoded: 41.9 s with one thread against 51.5–56.2 s).
        with threadpool_limits(limits=1, user_api="blas"):
            return self._run(frames)

    def _run(self, frames: Iterable[np.ndarray]) -> VOTrajectories:
        poses: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # keyframe index -> (position, R_wc)
        self._map = _Map()
        lost: list[bool] = []
        given: list[tuple[np.ndarray, np.ndarray] | None] = []  # each frame's pose as the VO gave it at that frame
        plane: tuple[np.ndarray, float] | None = None
        ref: Tracks | None = None
        kf, gap = -1, 0
        for i, frame in enumerate(frames):
            ref, kf, gap, plane = self._frame(frame, i, poses, lost, ref, kf, gap, plane)
            pose = given_pose(poses, i)  # copied: a later adjustment revises the keyframes, never what was given
            given.append(None if pose is None else (pose[0].copy(), pose[1].copy()))
        if plane is None or len(poses) < 2:
            raise RuntimeError(
                f"visual odometry failed on all {len(lost)} frames: no pair of frames gave a valid pose "
                f"(need >= {self.min_tracked} tracked corners and homography inliers; blank, textureless or too short a sequence?)"
            )
        final = fill(poses, np.array(lost))
        return VOTrajectories(final, as_given(given, final))

    def _frame(self, frame: np.ndarray, i: int, poses: dict, lost: list, ref: Tracks | None, kf: int, gap: int, plane):
        """One frame of the loop: tracking, a keyframe's pose and refinement, or a loss; the loop's state after it."""
        grey = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY) if frame.ndim == 3 else np.asarray(frame, np.uint8)
        lost.append(False)
        if ref is None:
            ref, kf = self._start(grey, i, poses), i
            return ref, kf, gap, plane
        pts, ok = self.tracker.track(ref.grey, grey, ref.pts)
        cur = ref.take(grey, pts[ok], ok)
        if len(cur.pts) >= self.min_tracked:
            decision = self.keyframes.decide(cur, plane is not None, i - kf, gap)
            if decision == WAIT:
                ref = cur
                return ref, kf, gap, plane
            if decision == RESTART:  # too short a baseline to initialise and too few corners to wait: start over here
                poses.clear()
                ref, kf, gap = self._start(grey, i, poses), i, 0
                return ref, kf, gap, plane
            pose = None
            if plane is None:
                init = self.initialiser.initialise(cur.pts_kf, cur.pts)
                if init is not None:
                    r, t, n = init
                    pose, plane = (-r.T @ t, r.T), (n, 1.0)
                    cur.xyz = plane_points(self.k, cur.pts_kf, *poses[kf], plane)
                    cur.kf0[:] = kf
                    self._map.observe(kf, cur.ids, cur.pts_kf)
            else:
                pose, inl = self.pnp.solve(cur, predict(poses, kf, i), plane)
                if pose is not None:
                    cur = cur.take(grey, cur.pts[inl], inl)
            if pose is not None:
                poses[i], kf, gap = pose, i, 0
                self.triangulator.update(cur, poses, pose, plane)
                self._refine(cur, i, poses, plane)
                ref = self._keyframe(grey, cur, i, poses[i], plane)
                return ref, kf, gap, plane
        lost[i] = True
        gap += 1
        if self.recovery.bridge(gap, ref):
            return ref, kf, gap, plane
        if plane is None:
            poses.clear()
            ref, kf, gap = self._start(grey, i, poses), i, 0
        else:  # re-initialise from the last good motion and the known plane: scale and frame are kept
            poses[i] = extrapolate(poses, i)
            empty = Tracks(grey, np.zeros((0, 2), np.float32), np.zeros((0, 2), np.float32))
            self._map.reset()  # the extrapolated pose shares no landmark with the keyframes before it
            ref = self._keyframe(grey, empty, i, poses[i], plane)
            ref.fresh, kf, gap = True, i, 0
        return ref, kf, gap, plane

    def _keyframe(self, grey: np.ndarray, cur: Tracks, i: int, pose, plane) -> Tracks:
        """Keyframe ``i``'s tracks (the survivors and new corners, :func:`keyframe_tracks`), the new ones observed there.

        A corner is seen first where it is detected: without that observation a landmark born at keyframe ``i`` would
        enter the refinement only from the next keyframe on, and when none of ``i``'s older tracks survives to the next
        keyframe, that keyframe and the ones after it would share no landmark with the window's fixed keyframe: a part
        of the window whose scale nothing holds (the plane prior alone pulls it toward the plane; DESIGN §6).
        """
        ref = self._map.claim(keyframe_tracks(self.tracker, self.k, grey, cur, i, pose, plane, self._map.next_id))
        if self.window >= 2:
            self._map.observe(i, ref.ids, ref.pts)
        return ref

    def _refine(self, cur: Tracks, i: int, poses: dict, plane) -> None:
        """Record keyframe ``i``'s observations, mark its ground tracks, and adjust the window (:mod:`~xview.vo.refinement`)."""
        if self.window < 2:  # no refinement: keep no map (it would only grow over the flight)
            return
        m = self._map
        m.observe(i, cur.ids, cur.pts)
        ground = self.initialiser.inliers(cur.pts_kf, cur.pts)  # the plane's homography: roofs, with parallax, are outliers
        if ground is not None:
            m.ground.update(int(t) for t in cur.ids[ground])
        finite = np.isfinite(cur.xyz).all(1)
        m.landmarks.update({int(t): x for t, x in zip(cur.ids[finite], cur.xyz[finite])})
        new_poses, new_points = self.refinement.adjust(poses, m.observations, m.landmarks, m.ground, plane)
        poses.update(new_poses)
        m.landmarks.update(new_points)
        for j, t in enumerate(cur.ids):
            if int(t) in new_points:
                cur.xyz[j] = new_points[int(t)]
        m.forget(keep=max(self.window, 2))

    def _start(self, grey: np.ndarray, i: int, poses: dict) -> Tracks | None:
        """A first keyframe (identity pose) when the image has enough corners."""
        pts = self.tracker.detect(grey, np.zeros((0, 2), np.float32))
        if len(pts) < self.min_tracked:
            return None
        poses[i] = (np.zeros(3), np.eye(3))
        self._map.reset()
        return self._map.claim(Tracks(grey, pts, pts.copy(), fresh=True, ids=self._map.next_id + np.arange(len(pts), dtype=np.int64)))


class _Map:
    """What the local refinement needs: each recent keyframe's observations, the landmarks, which are on the ground."""

    def __init__(self):
        self.next_id = 0
        self.reset()

    def reset(self) -> None:
        self.observations: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.landmarks: dict[int, np.ndarray] = {}
        self.ground: set[int] = set()

    def claim(self, tracks: Tracks) -> Tracks:
        """Mark the ids of new tracks (numbered from ``next_id``) as used."""
        if len(tracks.ids):
            self.next_id = max(self.next_id, int(tracks.ids.max()) + 1)
        return tracks

    def observe(self, frame: int, ids: np.ndarray, pts: np.ndarray) -> None:
        self.observations[frame] = (ids.copy(), np.asarray(pts, np.float64).copy())

    def forget(self, keep: int) -> None:
        """Drop all but the last ``keep`` keyframes, and the landmarks none of them sees."""
        for f in sorted(self.observations)[:-keep]:
            del self.observations[f]
        seen = set(int(t) for ids, _ in self.observations.values() for t in ids)
        self.landmarks = {t: x for t, x in self.landmarks.items() if t in seen}
        self.ground &= seen
