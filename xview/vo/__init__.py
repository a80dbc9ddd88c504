"""Monocular visual odometry over a mostly planar scene (DESIGN §6).

The paper runs ORB-SLAM2 and fixes its scale and frame with the ground truth of
the first 100 m. :class:`MonocularVO` is a real, small monocular VO for the
UAV's downward-looking camera, built on OpenCV, in five stages, each its own
module: :mod:`~xview.vo.tracking`, :mod:`~xview.vo.initialisation`,
:mod:`~xview.vo.keyframes`, :mod:`~xview.vo.pose` and :mod:`~xview.vo.recovery`,
run by :mod:`~xview.vo.monocular`:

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

* **Two outputs** (:class:`VOTrajectories`, ``vo.output``): ``final``, the
  trajectory as the run ends with it (keyframes as the window adjustments left
  them, the frames between interpolated: what the paper's ORB-SLAM2 output is,
  and not causal), and ``online``, each frame's pose as the VO gave it at that
  frame (a keyframe's as adjusted then, the frames after it extrapolated at
  constant velocity; the first pose held until the VO initialises): what a
  filter flying with the VO reads.

The VO frame is the first camera's frame (OpenCV axes) with the unit above;
:func:`align_to_ground_truth` maps it to the world frame. :func:`noise_model_vo`
is a separate, synthetic stand-in for fast tests only.
"""

from xview.vo.monocular import MonocularVO
from xview.vo.trajectory import (
    VOTrajectories,
    VOTrajectory,
    align_to_ground_truth,
    apply_similarity,
    ground_truth_similarity,
    noise_model_vo,
)

__all__ = [
    "MonocularVO",
    "VOTrajectories",
    "VOTrajectory",
    "align_to_ground_truth",
    "apply_similarity",
    "ground_truth_similarity",
    "noise_model_vo",
]
