"""VO stage 5, recovery from tracking loss.

Too few tracks or inliers, a pose below the plane or with a large
reprojection error: the frame is marked ``lost`` and the last good frame stays
the reference, so a short gap is bridged by tracking across it; after
``max_gap`` lost frames the features are re-initialised on the current frame,
whose pose is extrapolated with the constant velocity of the last keyframes,
with landmarks on the known plane: scale and frame are kept, the plane is not
re-estimated.
"""

from __future__ import annotations

from xview.vo.tracking import Tracks
from xview.vo.trajectory import interpolate


def extrapolate(poses: dict, i: int):
    """Constant-velocity pose at frame ``i`` from the last two keyframes."""
    newest = reversed(poses)  # the VO adds keyframes in frame order (an adjustment only revises them): the last two, in O(1)
    b, a = next(newest), next(newest)
    return interpolate(*poses[a], *poses[b], (i - a) / (b - a))


def predict(poses: dict, kf: int, i: int):
    """Constant-velocity guess of frame ``i``'s pose (the last keyframe's pose while there is one keyframe)."""
    return extrapolate(poses, i) if len(poses) >= 2 else poses[kf]


def given_pose(poses: dict, i: int):
    """Frame ``i``'s pose from what the VO knows once it has taken frame ``i`` and none after it: a keyframe's own (refined
    as far as the window has refined it then), else constant velocity from the last two keyframes (the one keyframe's pose
    while there is one); None before the first."""
    if i in poses:
        return poses[i]
    if len(poses) < 2:
        return next(iter(poses.values()), None)
    return extrapolate(poses, i)


class Recovery:
    def __init__(self, max_gap: int = 10):
        self.max_gap = max_gap

    def bridge(self, gap: int, ref: Tracks) -> bool:
        """Keep the last good frame as the reference, unless the gap is too long or it is a re-initialisation that never tracked."""
        return gap <= self.max_gap and not ref.fresh
