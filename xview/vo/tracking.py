"""VO stage 1, tracking: Shi–Tomasi corners, pyramidal KLT with a forward–backward check, and the tracks' state."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Tracks:
    """The last well-tracked frame: its image, its corners, their keyframe positions and landmarks."""

    grey: np.ndarray
    pts: np.ndarray  # (M, 2) pixels in this frame
    pts_kf: np.ndarray  # (M, 2) the same corners in the keyframe
    fresh: bool = False  # set by a (re-)initialisation until a frame tracks from it
    xyz: np.ndarray | None = None  # (M, 3) landmarks in the VO frame (NaN: unknown)
    uv0: np.ndarray | None = None  # (M, 2) pixels in the keyframe where each track was born
    kf0: np.ndarray | None = None  # (M,) that keyframe's index
    tri: np.ndarray | None = None  # (M,) bool, landmark triangulated (else on the plane)
    ids: np.ndarray | None = None  # (M,) int, each track's identity for its whole life

    def __post_init__(self):
        m = len(self.pts)
        if self.ids is None:
            self.ids = np.full(m, -1, np.int64)
        if self.xyz is None:
            self.xyz = np.full((m, 3), np.nan)
        if self.uv0 is None:
            self.uv0 = self.pts_kf.astype(np.float64).copy()
        if self.kf0 is None:
            self.kf0 = np.full(m, -1, int)
        if self.tri is None:
            self.tri = np.zeros(m, bool)

    def take(self, grey: np.ndarray, pts: np.ndarray, keep: np.ndarray) -> "Tracks":
        """The tracks ``keep`` at their new pixels ``pts`` (already subset) in frame ``grey``."""
        return Tracks(grey, pts, self.pts_kf[keep], self.fresh, self.xyz[keep], self.uv0[keep], self.kf0[keep], self.tri[keep], self.ids[keep])

    @property
    def flow_px(self) -> float:
        """Median displacement of the tracks since their keyframe, pixels."""
        return float(np.median(np.linalg.norm(self.pts - self.pts_kf, axis=1))) if len(self.pts) else 0.0


class FeatureTracker:
    """Detects corners where the image has no track, and tracks them frame to frame.

    Args:
        max_features: corners kept per frame.
        min_distance_px: minimum spacing of detected corners.
        fb_max_px: forward–backward KLT error above which a track is dropped.
        window_px: KLT window side.
    """

    def __init__(self, max_features: int = 300, min_distance_px: float = 5.0, fb_max_px: float = 0.5, window_px: int = 15):
        self.max_features, self.min_distance_px, self.fb_max_px = max_features, min_distance_px, fb_max_px
        self._klt = dict(winSize=(window_px, window_px), maxLevel=3, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03))

    def detect(self, grey: np.ndarray, existing: np.ndarray) -> np.ndarray:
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

    def track(self, grey0: np.ndarray, grey1: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
