"""VO stage 4, keyframes: when a frame becomes a keyframe, and the tracks it starts.

A pose is estimated only at keyframes: once the median flow since the last
keyframe reaches ``min_flow_px`` (a short baseline gives a poorly conditioned
pose), when too few tracks are left to wait, or after ``max_frames`` frames;
frames in between are interpolated (:func:`xview.vo.trajectory.fill`). The
first (initialising) pair needs ``init_flow_factor`` times the flow: the
plane normal from a homography decomposition needs a longer baseline than
PnP does.
"""

from __future__ import annotations

import numpy as np

from xview.vo.initialisation import plane_points
from xview.vo.tracking import FeatureTracker, Tracks

WAIT, RESTART, ESTIMATE = "wait", "restart", "estimate"


class KeyframePolicy:
    def __init__(self, min_flow_px: float = 8.0, init_flow_factor: float = 2.0, max_frames: int = 20, min_tracked: int = 30, max_features: int = 300):
        self.min_flow_px, self.init_flow_factor, self.max_frames = min_flow_px, init_flow_factor, max_frames
        self.min_tracked, self.max_features = min_tracked, max_features

    def decide(self, cur: Tracks, initialised: bool, frames_since: int, gap: int) -> str:
        """``wait`` (not a keyframe yet), ``restart`` (no baseline to initialise and no tracks to wait), or ``estimate``."""
        flow = cur.flow_px
        need = self.min_flow_px * (1.0 if initialised else self.init_flow_factor)
        few = len(cur.pts) < max(2 * self.min_tracked, self.max_features // 3)
        old = initialised and frames_since >= self.max_frames
        if flow < need and not few and not old and gap == 0:
            return WAIT
        if not initialised and flow < need:
            return RESTART
        return ESTIMATE


def keyframe_tracks(tracker: FeatureTracker, k: np.ndarray, grey: np.ndarray, cur: Tracks, i: int, pose, plane, first_id: int) -> Tracks:
    """The new keyframe's tracks: the surviving ones plus new corners (ids from ``first_id``), whose landmarks start on the plane."""
    pts = tracker.detect(grey, cur.pts.astype(np.float32))
    m, new = len(cur.pts), len(pts) - len(cur.pts)
    xyz = np.vstack([cur.xyz, plane_points(k, pts[m:], *pose, plane)]) if new else cur.xyz
    uv0 = np.vstack([cur.uv0, pts[m:].astype(np.float64)]) if new else cur.uv0
    kf0 = np.concatenate([cur.kf0, np.full(new, i, int)])
    tri = np.concatenate([cur.tri, np.zeros(new, bool)])
    ids = np.concatenate([cur.ids, first_id + np.arange(new, dtype=np.int64)])
    return Tracks(grey, pts, pts.copy(), False, xyz, uv0, kf0, tri, ids)
