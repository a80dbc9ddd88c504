"""Frames, camera, pair labels, cells and angles (DESIGN §1–3).

The one home of xview's geometry: the renderer, the dataset, the models, the
metrics and the filter all call these functions.

Conventions (DESIGN §1):

* World frame of a city: ``x`` east, ``y`` north, ``z`` up, metres; ground ``z = 0``.
* Raster (orthophoto, north-up): column ``u`` east, row ``v`` south, continuous
  coordinates with integers at pixel centres (the OpenCV convention), so
  ``x = x0 + (u + 0.5)·gsd`` and ``y = y0 − (v + 0.5)·gsd``.
* Camera axes are OpenCV's (x right, y down, z forward); pixel coordinates have
  integers at pixel centres and the principal point at ``((W−1)/2, (H−1)/2)``.
* Heading ``ψ``: compass degrees, 0 = north, 90 = east, in ``[−180, 180)``.
  Tilt ``θ``: degrees from nadir, the camera pitching toward its heading.
  Roll ``φ``: degrees about the optical axis (0 in every dataset).

Angles are degrees at every interface; radians live only inside functions.
The angle and cell functions accept numpy arrays or torch tensors (the models
use the same code); the rest is numpy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from xview.errors import ConfigError

#: Half side of the square of relative positions cut into cells (DESIGN §3), metres.
CELL_RANGE_M = 200.0


# ----------------------------------------------------------------------------
# Array namespace: numpy or torch, without importing torch here.
# ----------------------------------------------------------------------------
def _xp(a: Any):
    """The array module of ``a``: torch for tensors, numpy otherwise."""
    if type(a).__module__.startswith("torch"):
        import torch

        return torch
    return np


# ----------------------------------------------------------------------------
# Angles
# ----------------------------------------------------------------------------
def wrap_deg(angle_deg):
    """Wrap degrees to ``[−180, 180)``; numpy arrays, tensors and floats."""
    return (angle_deg + 180.0) % 360.0 - 180.0


def angle_diff_deg(a_deg, b_deg):
    """Wrapped difference ``a − b`` in ``[−180, 180)`` degrees (DESIGN §4)."""
    return wrap_deg(a_deg - b_deg)


def circular_mean_deg(angles_deg, weights=None, axis: int = -1):
    """Weighted circular mean of headings, degrees in ``[−180, 180)``.

    ``weights`` default to 1; they need not sum to 1. Means around the ±180°
    seam come out near ±180°, not near 0.
    """
    xp = _xp(angles_deg)
    rad = angles_deg * (math.pi / 180.0)
    w = xp.ones_like(rad) if weights is None else weights
    s = (w * xp.sin(rad)).sum(axis)
    c = (w * xp.cos(rad)).sum(axis)
    return wrap_deg(xp.arctan2(s, c) * (180.0 / math.pi))


# ----------------------------------------------------------------------------
# Rotations
# ----------------------------------------------------------------------------
def _rot_z(angle_rad: np.ndarray) -> np.ndarray:
    """(…, 3, 3) right-handed rotation about +z by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def rotation_wc(heading_deg, tilt_deg, roll_deg=0.0) -> np.ndarray:
    """Camera-to-world rotation ``R_wc = Rz(−ψ)·T(θ)·Rz_cam(φ)`` (DESIGN §1).

    Columns are the camera axes x_c, y_c, z_c in the world frame. Inputs are
    degrees, broadcast together; the result has shape ``(…, 3, 3)``.
    """
    if all(isinstance(a, (float, int)) for a in (heading_deg, tilt_deg, roll_deg)):
        return _rotation_wc_one(float(heading_deg), float(tilt_deg), float(roll_deg))
    psi, th, phi = np.broadcast_arrays(*(np.radians(np.asarray(a, dtype=np.float64)) for a in (heading_deg, tilt_deg, roll_deg)))
    c, s = np.cos(th), np.sin(th)
    z, o = np.zeros_like(c), np.ones_like(c)
    # Columns x_c = (1,0,0), y_c = (0,−cosθ,−sinθ), z_c = (0,sinθ,−cosθ).
    tilt = np.stack([np.stack([o, z, z], -1), np.stack([z, -c, s], -1), np.stack([z, -s, -c], -1)], -2)
    return _rot_z(-psi) @ tilt @ _rot_z(phi)


def _rotation_wc_one(heading_deg: float, tilt_deg: float, roll_deg: float) -> np.ndarray:
    """:func:`rotation_wc` of one pose: the same products, without the broadcasting (a renderer builds one per frame)."""
    psi, th, phi = np.radians(heading_deg), np.radians(tilt_deg), np.radians(roll_deg)
    c, s = np.cos(th), np.sin(th)
    cp, sp = np.cos(-psi), np.sin(-psi)
    cr, sr = np.cos(phi), np.sin(phi)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, -c, s], [0.0, -s, -c]])
    return np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]]) @ tilt @ np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])


def heading_tilt_roll(r_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`rotation_wc`: (ψ, θ, φ) degrees from ``(…, 3, 3)`` rotations.

    At θ = 0 heading and roll are one rotation; the roll is then taken as 0.
    """
    r = np.asarray(r_wc, dtype=np.float64)
    tilt = np.degrees(np.arccos(np.clip(-r[..., 2, 2], -1.0, 1.0)))
    sin_t = np.sqrt(np.clip(1.0 - r[..., 2, 2] ** 2, 0.0, None))
    nadir = sin_t < 1e-9
    # Heading from the optical axis where it leans, from x_c at nadir (roll 0).
    heading = np.where(nadir, np.arctan2(-r[..., 1, 0], r[..., 0, 0]), np.arctan2(r[..., 0, 2], r[..., 1, 2]))
    rest = np.swapaxes(rotation_wc(np.degrees(heading), tilt), -1, -2) @ r  # = Rz_cam(φ)
    roll = np.where(nadir, 0.0, np.arctan2(rest[..., 1, 0], rest[..., 0, 0]))
    return wrap_deg(np.degrees(heading)), tilt, wrap_deg(np.degrees(roll))


def heading_tilt_fit(r_wc: np.ndarray, iterations: int = 8) -> tuple[float, float]:
    """(ψ, θ) degrees of the roll-free rotation :func:`rotation_wc` (ψ, θ, 0) nearest to one ``(3, 3)`` rotation (Frobenius).

    The camera model has no roll (DESIGN §1), so an estimated rotation (a
    homography's, with noise and some roll) is projected on it.
    :func:`heading_tilt_roll` takes ψ from the optical axis, whose horizontal
    part is sin θ long: near nadir a small error there swings ψ by tens of
    degrees. Here ψ and θ maximise ``tr(R(ψ, θ, 0)ᵀ·R_wc)``, each in closed form
    given the other, from ψ of the camera's x axis (well conditioned at any tilt).
    """
    r = np.asarray(r_wc, dtype=np.float64)
    psi = np.arctan2(-r[1, 0], r[0, 0])
    theta = np.arccos(np.clip(-r[2, 2], -1.0, 1.0))
    for _ in range(iterations):
        a = r @ rotation_wc(0.0, np.degrees(theta)).T  # tr((Rz(−ψ)·T(θ))ᵀ·R) = tr(Rz(ψ)·a)
        psi = np.arctan2(a[0, 1] - a[1, 0], a[0, 0] + a[1, 1])
        b = _rot_z(psi) @ r  # tr(T(θ)ᵀ·b) = b₀₀ − cos θ·(b₁₁ + b₂₂) + sin θ·(b₁₂ − b₂₁)
        theta = max(0.0, np.arctan2(b[1, 2] - b[2, 1], -(b[1, 1] + b[2, 2])))
    return float(wrap_deg(np.degrees(psi))), float(np.degrees(theta))


def optical_axis(heading_deg, tilt_deg) -> np.ndarray:
    """Unit optical axis in the world, ``(sinθ·sinψ, sinθ·cosψ, −cosθ)``, shape (…, 3)."""
    psi, th = np.radians(heading_deg), np.radians(tilt_deg)
    return np.stack(np.broadcast_arrays(np.sin(th) * np.sin(psi), np.sin(th) * np.cos(psi), -np.cos(th)), -1)


# ----------------------------------------------------------------------------
# Camera
# ----------------------------------------------------------------------------
def intrinsics(hfov_deg: float, width_px: int, height_px: int) -> np.ndarray:
    """(3, 3) pinhole matrix: square pixels, principal point at the image centre."""
    if not 0.0 < hfov_deg < 180.0:
        raise ConfigError(f"camera.hfov_deg={hfov_deg}: a horizontal field of view must lie in (0, 180) degrees")
    if width_px < 1 or height_px < 1:
        raise ConfigError(f"camera size {width_px}x{height_px}: width_px and height_px must be >= 1")
    f = 0.5 * width_px / math.tan(math.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, (width_px - 1) / 2.0], [0.0, f, (height_px - 1) / 2.0], [0.0, 0.0, 1.0]])


def vfov_deg(hfov_deg: float, width_px: int, height_px: int) -> float:
    """Vertical field of view of the pinhole of :func:`intrinsics`, degrees."""
    return math.degrees(2.0 * math.atan(math.tan(math.radians(hfov_deg) / 2.0) * height_px / width_px))


def project(points_w: np.ndarray, position: np.ndarray, r_wc: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into the camera.

    Args:
        points_w: (N, 3) metres, world frame.
        position: (3,) camera centre, metres, world frame.
        r_wc: (3, 3) camera-to-world rotation.
        k: (3, 3) intrinsics.
    Returns:
        (N, 2) pixel coordinates and (N,) depths along the optical axis (metres;
        ≤ 0 means behind the camera).
    """
    pc = (np.asarray(points_w, dtype=np.float64) - position) @ r_wc  # rows: R_cw · (p − c)
    uvw = pc @ k.T
    return uvw[:, :2] / uvw[:, 2:3], pc[:, 2]


def pixel_rays(pixels: np.ndarray, r_wc: np.ndarray, k: np.ndarray) -> np.ndarray:
    """World directions (…, 3) of the rays through pixels (…, 2); not normalised, z_c component 1."""
    px = np.asarray(pixels, dtype=np.float64)
    cam = np.stack([(px[..., 0] - k[0, 2]) / k[0, 0], (px[..., 1] - k[1, 2]) / k[1, 1], np.ones(px.shape[:-1])], -1)
    return cam @ r_wc.T


def backproject_to_ground(pixels: np.ndarray, position: np.ndarray, r_wc: np.ndarray, k: np.ndarray, ground_z: float = 0.0) -> np.ndarray:
    """Intersect pixel rays with the plane ``z = ground_z``.

    Args:
        pixels: (…, 2) pixel coordinates.
        position, r_wc, k: camera centre (world, metres), rotation, intrinsics.
    Returns:
        (…, 3) metres, world frame; NaN where the ray never reaches the plane.
    """
    d = pixel_rays(pixels, r_wc, k)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ground_z - position[2]) / d[..., 2]
    t = np.where(t > 0, t, np.nan)
    return position + t[..., None] * d


def homography_ground_to_image(position: np.ndarray, r_wc: np.ndarray, k: np.ndarray) -> np.ndarray:
    """(3, 3) homography from ground-plane points ``(x, y, 1)`` (z = 0, world) to pixels."""
    r_cw = r_wc.T
    t = -r_cw @ position
    return k @ np.column_stack([r_cw[:, 0], r_cw[:, 1], t])


def view_margin_m(hfov_deg: float, width_px: int, height_px: int, z_max_m: float, tilt_max_deg: float) -> float:
    """Largest horizontal distance from the camera to any ground point it sees, metres.

    Over every heading, altitude ≤ ``z_max_m`` and tilt ≤ ``tilt_max_deg``: the
    footprint is a convex quadrilateral that grows with altitude and tilt, so the
    maximum is at one of the image corners at the largest altitude and tilt.
    """
    if tilt_max_deg + vfov_deg(hfov_deg, width_px, height_px) / 2.0 >= 90.0:
        raise ConfigError(
            f"tilt {tilt_max_deg}° + half the vertical FOV reaches the horizon: the view would be unbounded; lower sampling.tilt_deg or camera.hfov_deg"
        )
    k = intrinsics(hfov_deg, width_px, height_px)
    corners = np.array([[-0.5, -0.5], [width_px - 0.5, -0.5], [-0.5, height_px - 0.5], [width_px - 0.5, height_px - 0.5]])
    pos = np.array([0.0, 0.0, z_max_m])
    ground = backproject_to_ground(corners, pos, rotation_wc(0.0, tilt_max_deg), k)
    return float(np.max(np.hypot(ground[:, 0], ground[:, 1])))


# ----------------------------------------------------------------------------
# Raster <-> world
# ----------------------------------------------------------------------------
def raster_to_world_matrix(gsd_m: float, x0_m: float, y0_m: float) -> np.ndarray:
    """(3, 3) affine map of homogeneous raster (u, v, 1) to ground (x, y, 1) (DESIGN §1)."""
    return np.array([[gsd_m, 0.0, x0_m + 0.5 * gsd_m], [0.0, -gsd_m, y0_m - 0.5 * gsd_m], [0.0, 0.0, 1.0]])


def world_to_pixel(xy: np.ndarray, gsd_m: float, x0_m: float, y0_m: float) -> np.ndarray:
    """(…, 2) world metres → (…, 2) raster (u, v), integers at pixel centres."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.stack([(xy[..., 0] - x0_m) / gsd_m - 0.5, (y0_m - xy[..., 1]) / gsd_m - 0.5], -1)


def pixel_to_world(uv: np.ndarray, gsd_m: float, x0_m: float, y0_m: float) -> np.ndarray:
    """(…, 2) raster (u, v) → (…, 2) world metres (DESIGN §1)."""
    uv = np.asarray(uv, dtype=np.float64)
    return np.stack([x0_m + (uv[..., 0] + 0.5) * gsd_m, y0_m - (uv[..., 1] + 0.5) * gsd_m], -1)


# ----------------------------------------------------------------------------
# Pair labels (DESIGN §2)
# ----------------------------------------------------------------------------
def relative_position(z_m, heading_deg, tilt_deg):
    """UAV position relative to the ground point: (…, 3) ``(−z·tanθ·sinψ, −z·tanθ·cosψ, z)``.

    Works on numpy arrays and torch tensors.
    """
    xp = _xp(z_m)
    psi = heading_deg * (math.pi / 180.0)
    reach = z_m * xp.tan(tilt_deg * (math.pi / 180.0))
    return xp.stack([-reach * xp.sin(psi), -reach * xp.cos(psi), z_m + 0.0 * reach], -1)


def look_point_offset(rel, heading_deg, tilt_deg):
    """Where the optical axis meets the ground, relative to the satellite centre: (…, 2) metres.

    A pair's label ``rel`` (…, 3) is the UAV relative to the satellite centre;
    the look point lies ``z·tanθ`` ahead of the UAV along ψ, so this is
    ``rel_xy − relative_position(z, ψ, θ)_xy`` (0 for a crop centred on it, the
    jitter offset otherwise). Works on numpy arrays and torch tensors.
    """
    return rel[..., :2] - relative_position(rel[..., 2], heading_deg, tilt_deg)[..., :2]


def label_reach_m(z_max_m: float, tilt_max_deg: float) -> float:
    """Largest horizontal UAV ↔ ground-point offset ``z_max·tan θ_max`` (metres)."""
    return float(z_max_m * math.tan(math.radians(tilt_max_deg)))


def ground_point(position: np.ndarray, heading_deg, tilt_deg) -> np.ndarray:
    """Where the optical axis meets ``z = 0``: (…, 2) metres, world frame.

    Args:
        position: (…, 3) UAV positions, metres, world frame (z above ground).
    """
    position = np.asarray(position, dtype=np.float64)
    r = relative_position(position[..., 2], heading_deg, tilt_deg)
    return position[..., :2] - r[..., :2]


def rotate_labels(rel_xy, heading_deg, k: int):
    """Labels after rotating the satellite image by ``k·90°`` counter-clockwise.

    ``np.rot90(sat, k)`` re-expresses the pair in the rotated frame:
    ``r_xy' = Rot(k·90°)·r_xy`` and ``ψ' = wrap(ψ − k·90°)`` (DESIGN §2); z, θ and
    the UAV image do not change. ``rel_xy`` is (…, 2) metres; numpy or torch.
    """
    xp = _xp(rel_xy)
    k = int(k) % 4
    x, y = rel_xy[..., 0], rel_xy[..., 1]
    rotated = [(x, y), (-y, x), (-x, -y), (y, -x)][k]
    return xp.stack(rotated, -1), wrap_deg(heading_deg - 90.0 * k)


def mirror_labels(rel_xy, heading_deg):
    """Labels after mirroring both images left to right (``np.fliplr`` of the UAV and the satellite image).

    The pair is then that of the world mirrored about the north-south line
    through the look point, seen by the mirrored camera (roll 0 stays 0):
    ``r_xy' = (−r_x, r_y)`` and ``ψ' = wrap(−ψ)``; z and θ do not change.
    ``rel_xy`` is (…, 2) metres; numpy or torch.
    """
    xp = _xp(rel_xy)
    return xp.stack([-rel_xy[..., 0], rel_xy[..., 1]], -1), wrap_deg(-heading_deg)


# ----------------------------------------------------------------------------
# Horizontal cells (DESIGN §3)
# ----------------------------------------------------------------------------
def cells_per_side(num_cells: int) -> int:
    """n for an n×n grid of ``num_cells`` cells; a clear error unless a square ≥ 4."""
    n = math.isqrt(int(num_cells)) if num_cells > 0 else 0
    if n < 2 or n * n != num_cells:
        raise ConfigError(f"model.num_cells={num_cells}: must be a perfect square >= 4 (e.g. 16, 64, 256)")
    return n


def cell_index(rel_xy, num_cells: int, range_m: float = CELL_RANGE_M):
    """Cell index ``row·n + col`` of relative positions (…, 2) metres; row 0 is north.

    Points on the outer edge of ``[−R, R]²`` belong to the border cells; points
    farther out are an error (they cannot come from a valid label).
    """
    xp = _xp(rel_xy)
    n = cells_per_side(num_cells)
    w = 2.0 * range_m / n
    if bool((abs(rel_xy) > range_m * (1 + 1e-9)).any()):
        raise ValueError(f"relative position outside the cell square [-{range_m}, {range_m}] m")
    col = xp.clip(xp.floor((rel_xy[..., 0] + range_m) / w), 0, n - 1)
    row = xp.clip(xp.floor((range_m - rel_xy[..., 1]) / w), 0, n - 1)
    idx = row * n + col
    return idx.long() if xp is not np else idx.astype(np.int64)


def cell_center(index, num_cells: int, range_m: float = CELL_RANGE_M):
    """Centres (…, 2) metres of cells given by index (…,); numpy or torch."""
    xp = _xp(index)
    n = cells_per_side(num_cells)
    w = 2.0 * range_m / n
    row, col = index // n, index % n
    return xp.stack([-range_m + (col + 0.5) * w, range_m - (row + 0.5) * w], -1)


def cell_centers(num_cells: int, range_m: float = CELL_RANGE_M) -> np.ndarray:
    """(num_cells, 2) centres of every cell, in index order, metres."""
    return cell_center(np.arange(num_cells), num_cells, range_m).astype(np.float64)
