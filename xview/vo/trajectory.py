"""A VO trajectory, rotation helpers, the similarity alignment on the first 100 m (DESIGN §6), and the test-only noise model."""

from __future__ import annotations

from dataclasses import dataclass, replace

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

    def increments(self, frame: str = "world") -> tuple[np.ndarray, np.ndarray]:
        """Frame-to-frame increments (DESIGN §6), in the trajectory's frame or in the camera's.

        Returns, for ``frame="world"``: ``delta_p`` (N−1, 3) with
        ``p[k+1] = p[k] + delta_p[k]`` and ``delta_r`` (N−1, 3, 3) with
        ``R[k+1] = delta_r[k] @ R[k]``; for ``frame="body"``: the same motion in
        camera k's frame, ``p[k+1] = p[k] + R[k] @ delta_p[k]`` and
        ``R[k+1] = R[k] @ delta_r[k]``.
        """
        delta_p = np.diff(self.positions, axis=0)
        r_t = np.swapaxes(self.rotations[:-1], -1, -2)
        if frame == "body":
            return np.einsum("nij,nj->ni", r_t, delta_p), r_t @ self.rotations[1:]
        return delta_p, self.rotations[1:] @ r_t


@dataclass(frozen=True)
class VOTrajectories:
    """One VO run's two trajectories of the same frames (``vo.output``, DESIGN §6).

    Attributes:
        final: each frame's pose as the VO ends the run with it: every keyframe as the later window adjustments left
            it, the frames between keyframes interpolated (a batch VO's trajectory, as the paper's ORB-SLAM2 output is).
        online: each frame's pose as the VO gave it at that frame, from that frame and those before it only: what a
            filter flying with it reads. A keyframe's pose as adjusted then, the frames after it extrapolated at constant
            velocity; never revised.
    """

    final: VOTrajectory
    online: VOTrajectory


def log_so3(r: np.ndarray) -> np.ndarray:
    """(3,) axis-angle vector of a rotation matrix."""
    return cv2.Rodrigues(np.ascontiguousarray(r, dtype=np.float64))[0].ravel()


def exp_so3(w: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of an axis-angle vector."""
    return cv2.Rodrigues(np.asarray(w, dtype=np.float64).reshape(3, 1))[0]


def interpolate(p0: np.ndarray, r0: np.ndarray, p1: np.ndarray, r1: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose at fraction ``s`` of the way from pose 0 to pose 1 (``s`` may lie outside [0, 1])."""
    return p0 + s * (p1 - p0), exp_so3(s * log_so3(r1 @ r0.T)) @ r0


def fill(poses: dict, lost: np.ndarray) -> VOTrajectory:
    """Poses of every frame from the keyframes' ``{index: (position, R_wc)}``: interpolated between them, constant velocity beyond the ends."""
    n = len(lost)
    idx = np.array(sorted(poses))
    pos, rot = np.empty((n, 3)), np.empty((n, 3, 3))
    for i in range(n):
        if i in poses:  # a keyframe's own pose, bit for bit (the last one's interpolation at s = 1 rounds its rotation)
            pos[i], rot[i] = poses[i]
            continue
        j = int(np.clip(np.searchsorted(idx, i, side="right") - 1, 0, len(idx) - 2))
        a, b = idx[j], idx[j + 1]
        pos[i], rot[i] = interpolate(*poses[a], *poses[b], (i - a) / (b - a))
    lost = lost.copy()
    lost[: idx[0]] = True
    return VOTrajectory(pos, rot, lost, idx[~lost[idx]])


def as_given(given: list, final: VOTrajectory) -> VOTrajectory:
    """The trajectory of the poses given frame by frame (``given``: ``(position, R_wc)`` or None before the VO's first),
    lost where ``final`` is; the frames before the first given pose hold it (no motion known yet)."""
    first = next(g for g in given if g is not None)
    poses = [first if g is None else g for g in given]
    return replace(final, positions=np.array([p for p, _ in poses], dtype=np.float64), rotations=np.array([r for _, r in poses], dtype=np.float64))


def align_to_ground_truth(vo: VOTrajectory, gt_positions: np.ndarray, gt_rotations: np.ndarray | None = None, distance_m: float = 100.0) -> VOTrajectory:
    """Map a VO trajectory into the world by the similarity fitted on its first ``distance_m`` metres
    (:func:`ground_truth_similarity`)."""
    return apply_similarity(vo, ground_truth_similarity(vo, gt_positions, gt_rotations, distance_m))


def apply_similarity(vo: VOTrajectory, similarity: tuple[float, np.ndarray, np.ndarray]) -> VOTrajectory:
    """The trajectory mapped by ``(s, Q, t)``: positions ``s·Q·p + t``, rotations ``Q·R``."""
    scale, rot, trans = similarity
    return replace(vo, positions=scale * vo.positions @ rot.T + trans, rotations=rot @ vo.rotations)


def ground_truth_similarity(
    vo: VOTrajectory, gt_positions: np.ndarray, gt_rotations: np.ndarray | None = None, distance_m: float = 100.0
) -> tuple[float, np.ndarray, np.ndarray]:
    """The similarity ``(s, Q, t)`` that maps a VO trajectory into the world, fitted on the first ``distance_m`` metres.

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
        ``(s, Q, t)``: scale, (3, 3) rotation and (3,) translation (:func:`apply_similarity`).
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
    return scale, rot, trans


def noise_model_vo(
    gt_positions: np.ndarray, gt_rotations: np.ndarray, rng: np.random.Generator, sigma_p: float = 0.02, sigma_deg: float = 0.05, scale_bias: float = 0.01
) -> VOTrajectory:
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
        err = exp_so3(np.radians(rng.normal(0.0, sigma_deg, 3))) @ err
        pos[i + 1] = pos[i] + err @ ((1.0 + scale_bias) * (gt_p[i + 1] - gt_p[i])) + rng.normal(0.0, sigma_p, 3)
        rot[i + 1] = err @ gt_r[i + 1]
    return VOTrajectory(pos, rot, np.zeros(n, bool), np.arange(n))
