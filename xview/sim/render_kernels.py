"""Compiled kernels of the renderer (``render.engine=numba``): the same algorithm as the numpy
reference in :mod:`xview.sim.render`, one ray and one output pixel at a time.

The numpy engine marches all rays together through whole-array passes; most
of its time goes to temporaries and to the rays that are already done. Here
each ray stops at its own hit and cuts its own length into coarse segments
(the reference cuts every ray into as many as the longest needs), and each
pixel samples only the pyramid levels and taps it needs. What each step
computes (coarse segments of at most 8 m against the dilated DSM, fine
samples, bisection, nearest DSM samples, footprint from one-sided
differences, mip level and anisotropic taps) is the reference's, so the two
engines agree to a fraction of a grey level (tests/test_render.py); the
reference stays for that check and for the benchmark.

The kernels are serial: generation and flights run one frame per worker
process, so a worker is one core either way (and forked workers never
inherit a thread pool).

numba is a dependency for this alone: a per-ray early exit is what the numpy
formulation cannot express, and it is what makes 512 px flight frames cheap.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(inline="always")
def _at(field: np.ndarray, u: float, v: float, shift: int) -> float:
    """``field`` at raster pixel coordinates (u, v) (pixel corners at integers here), one cell per ``2**shift`` pixels, clamped."""
    h, w = field.shape
    iu = min(max(int(math.floor(u)) >> shift, 0), w - 1)
    iv = min(max(int(math.floor(v)) >> shift, 0), h - 1)
    return field[iv, iu]


@njit(inline="always")
def _above(bound: np.ndarray, shift: int, i: int, span: int, t_top: float, step: float, cz: float, dz: float, u0: float, v0: float, du: float, dv: float) -> bool:
    """Whether the ray's fine steps ``i … i + span`` end above ``bound`` at their midpoint (so meet nothing)."""
    t_mid = t_top + (i + 0.5 * span) * step
    return cz + (t_top + (i + span) * step) * dz > _at(bound, u0 + t_mid * du, v0 + t_mid * dv, shift)


def block_bounds(dsm: np.ndarray, shift: int) -> np.ndarray:
    """Maxima of the DSM over squares of ``2**shift`` pixels, each taken with its 8 neighbours (B_h, B_w) float32.

    At any point p, the value of p's block bounds the DSM everywhere within
    ``2**shift`` pixels of p: a ray segment whose midpoint is p and whose half
    length is at most that, ending above it, meets nothing.
    """
    import cv2

    block_px = 1 << shift
    h, w = dsm.shape
    bh, bw = -(-h // block_px), -(-w // block_px)
    padded = np.empty((bh * block_px, bw * block_px), np.float32)
    padded[:h, :w] = dsm
    padded[h:, :w] = dsm[h - 1 : h, :]  # replicate the border, as the lookups clamp
    padded[:, w:] = padded[:, w - 1 : w]
    blocks = padded.reshape(bh, block_px, bw, block_px).max(axis=(1, 3))
    return cv2.dilate(blocks, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)


@njit(cache=True)
def march(
    centre: np.ndarray, r_wc: np.ndarray, k: np.ndarray, height: int, width: int,
    dsm: np.ndarray, bounds: tuple, shifts: tuple,
    x0: float, y0: float, gsd: float, h_max: float, segment_m: float, fine_steps: int, bisections: int, wall_depth: float,
):  # fmt: skip
    """Where each pixel's ray first meets the DSM height field.

    Returns raster coordinates u, v (H, W) float64 of the hits and the hit's
    depth below the DSM top (H, W; > 0 on walls only). Each ray, from the
    height ``h_max`` to the ground, is cut into segments of at most
    ``segment_m`` horizontally and ``fine_steps`` fine samples each, as in
    the reference; a hierarchy skips what cannot be hit: groups of 4
    segments, segments, and quarters of a segment are each skipped when they
    end above ``bounds[0]``, ``[1]``, ``[2]`` (block maxima whose half side is
    at least half their length; ``shifts``: their blocks are ``2**shift`` pixels).
    Only the first quarter left is fine-sampled and its crossing bisected.
    """
    us = np.empty((height, width))
    vs = np.empty((height, width))
    walls = np.zeros((height, width))
    coarse, fine, micro = bounds
    coarse_px, fine_px, micro_px = shifts
    quarter = fine_steps // 4
    cx, cy, cz = centre[0], centre[1], centre[2]
    fx, fy, px, py = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    inv = 1.0 / gsd
    u0, v0 = (cx - x0) * inv, (y0 - cy) * inv  # the camera's raster position, pixel corners at integers
    for row in range(height):
        for col in range(width):
            xc = (col - px) / fx
            yc = (row - py) / fy
            dx = r_wc[0, 0] * xc + r_wc[0, 1] * yc + r_wc[0, 2]
            dy = r_wc[1, 0] * xc + r_wc[1, 1] * yc + r_wc[1, 2]
            dz = r_wc[2, 0] * xc + r_wc[2, 1] * yc + r_wc[2, 2]
            du, dv = dx * inv, -dy * inv  # raster pixels per unit of t
            t_gnd = -cz / dz
            t_hit = t_gnd
            if h_max > 0.0:
                t_top = max((h_max - cz) / dz, 0.0)
                n_seg = 4 * max(1, int(math.ceil((t_gnd - t_top) * math.sqrt(dx * dx + dy * dy) / (4.0 * segment_m))))
                n_fine = n_seg * fine_steps
                step = (t_gnd - t_top) / n_fine
                i = 0  # fine steps done; the ray is at t_top + i·step
                found = False
                group = 4 * fine_steps
                while i < n_fine and not found:
                    # Skip a group of four segments, a segment, or a quarter, the largest that cannot be hit.
                    if i % group == 0 and i + group < n_fine and _above(coarse, coarse_px, i, group, t_top, step, cz, dz, u0, v0, du, dv):
                        i += group
                        continue
                    if i % fine_steps == 0 and i + fine_steps < n_fine and _above(fine, fine_px, i, fine_steps, t_top, step, cz, dz, u0, v0, du, dv):
                        i += fine_steps
                        continue
                    if i + quarter < n_fine and _above(micro, micro_px, i, quarter, t_top, step, cz, dz, u0, v0, du, dv):
                        i += quarter
                        continue
                    for _ in range(quarter):  # fine samples up to the end of this quarter
                        i += 1
                        ts = t_top + i * step
                        if cz + ts * dz <= _at(dsm, u0 + ts * du, v0 + ts * dv, 0) + 1e-6 or i == n_fine:
                            lo, hi = ts - step, ts
                            for _ in range(bisections):
                                m = 0.5 * (lo + hi)
                                if cz + m * dz <= _at(dsm, u0 + m * du, v0 + m * dv, 0):
                                    hi = m
                                else:
                                    lo = m
                            t_hit = hi
                            found = True
                            break
                depth = _at(dsm, u0 + t_hit * du, v0 + t_hit * dv, 0) - (cz + t_hit * dz)
                if depth > wall_depth:
                    walls[row, col] = depth
            us[row, col] = u0 + t_hit * du - 0.5  # pixel centres at integers (SPEC §1, cv2)
            vs[row, col] = v0 + t_hit * dv - 0.5
    return us, vs, walls


@njit(inline="always")
def _deriv(a: np.ndarray, row: int, col: int, axis: int) -> float:
    """One-sided difference of ``a`` along ``axis``, the smaller of forward and backward (edges replicate)."""
    h, w = a.shape
    n = w if axis == 1 else h
    i = col if axis == 1 else row
    if n < 2:
        return 0.0
    if axis == 1:
        fwd = a[row, i + 1] - a[row, i] if i < n - 1 else a[row, n - 1] - a[row, n - 2]
        bwd = a[row, i] - a[row, i - 1] if i > 0 else a[row, 1] - a[row, 0]
    else:
        fwd = a[i + 1, col] - a[i, col] if i < n - 1 else a[n - 1, col] - a[n - 2, col]
        bwd = a[i, col] - a[i - 1, col] if i > 0 else a[1, col] - a[0, col]
    return fwd if abs(fwd) < abs(bwd) else bwd


@njit(inline="always")
def _bilinear(data: np.ndarray, offset: int, lh: int, lw: int, x: float, y: float, out: np.ndarray, weight: float) -> None:
    """``out += weight ·`` the bilinear RGBA sample at (x, y) of one pyramid level; texels outside count as 0.

    Weights are quantised to 1/32 as cv2.remap's INTER_LINEAR does.
    """
    xq = np.rint(x * 32.0)
    yq = np.rint(y * 32.0)
    ix = int(math.floor(xq / 32.0))
    iy = int(math.floor(yq / 32.0))
    ax = (xq - ix * 32.0) / 32.0
    ay = (yq - iy * 32.0) / 32.0
    for dy in range(2):
        yy = iy + dy
        if yy < 0 or yy >= lh:
            continue
        wy = ay if dy == 1 else 1.0 - ay
        for dx in range(2):
            xx = ix + dx
            if xx < 0 or xx >= lw:
                continue
            wxy = weight * wy * (ax if dx == 1 else 1.0 - ax)
            if wxy == 0.0:
                continue
            base = offset + (yy * lw + xx) * 4
            for c in range(4):
                out[c] += wxy * data[base + c]


@njit(cache=True)
def sample(data: np.ndarray, offsets: np.ndarray, heights: np.ndarray, widths: np.ndarray, u: np.ndarray, v: np.ndarray, taps_max: int) -> np.ndarray:
    """Anti-aliased RGBA samples (H, W, 4) float32 of a packed mip pyramid at raster coordinates u, v (H, W) float32.

    The reference's footprint filter: the Jacobian of (u, v) over the output
    grid gives an ellipse; its minor axis (or major / taps) picks the level,
    trilinear between two levels, and elongated footprints (major > 2·minor)
    take ``taps_max`` taps along the major axis.
    """
    h, w = u.shape
    n_levels = len(offsets)
    out = np.zeros((h, w, 4), np.float32)
    acc = np.zeros(4)
    for row in range(h):
        for col in range(w):
            ux, vx = _deriv(u, row, col, 1), _deriv(v, row, col, 1)
            uy, vy = _deriv(u, row, col, 0), _deriv(v, row, col, 0)
            a = ux * ux + uy * uy
            b = ux * vx + uy * vy
            c = vx * vx + vy * vy
            root = math.sqrt(max((a - c) ** 2 + 4.0 * b * b, 0.0))
            lam = 0.5 * (a + c + root)
            major = math.sqrt(max(lam, 0.0))
            minor = math.sqrt(max(0.5 * (a + c - root), 0.0))
            taps = taps_max if major > 2.0 * minor else 1
            axis_u, axis_v = 1.0, 0.0
            if taps > 1:  # the major axis: the eigenvector of λ_max (the reference's angle ½·atan2(2b, a − c))
                e1u, e1v = lam - c, b
                e2u, e2v = b, lam - a
                if e1u * e1u + e1v * e1v < e2u * e2u + e2v * e2v:
                    e1u, e1v = e2u, e2v
                n = math.sqrt(e1u * e1u + e1v * e1v)
                if n > 0.0:
                    axis_u, axis_v = e1u / n, e1v / n
            lod = math.log2(max(max(major / taps, minor), 1.0))
            lod = min(lod, n_levels - 1.0)
            base = int(math.floor(lod))
            frac = lod - base
            acc[:] = 0.0
            for t in range(taps):
                off = ((t + 0.5) / taps - 0.5) * major if taps > 1 else 0.0
                ut = u[row, col] + off * axis_u
                vt = v[row, col] + off * axis_v
                w_base = 1.0 if base == n_levels - 1 else 1.0 - frac
                s = 0.5**base
                _bilinear(data, offsets[base], heights[base], widths[base], ut * s, vt * s, acc, w_base / taps)
                if base + 1 < n_levels and frac > 0.0:
                    s = 0.5 ** (base + 1)
                    _bilinear(data, offsets[base + 1], heights[base + 1], widths[base + 1], ut * s, vt * s, acc, frac / taps)
            for ch in range(4):
                out[row, col, ch] = acc[ch]
    return out
