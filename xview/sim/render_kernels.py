"""Compiled kernels of the renderer (``render.engine=numba``): the same algorithm as the numpy
reference in :mod:`xview.sim.render`, one ray and one output pixel at a time.

The numpy engine marches all rays together through whole-array passes; most
of its time goes to temporaries and to the rays that are already done. Here
each ray stops at its own hit and cuts its own length into coarse segments
(the reference cuts every ray into as many as the longest needs), and each
pixel samples only the pyramid levels and taps it needs. What each step
computes (coarse segments of at most 8 m against the dilated DSM, fine
samples, nearest DSM samples, footprint from one-sided differences, mip
level and anisotropic taps) is the reference's, so the two engines agree to
a fraction of a grey level (tests/test_render.py); the reference stays for
that check and for the benchmark. One step is the limit of the reference's:
where it bisects the first fine step under the DSM, six rounds to 1/64 of a
step, the kernel walks the two or three DSM pixels of that step and finds
the crossing exactly (:func:`_crossing`).

Where the time went, and what took it out (``make bench-generate``): the
march starts at the DSM maximum under the view, not the world's tallest roof
(:meth:`Renderer._view_top`); alignment tests are bit masks, not integer
divisions; a ray whose last span has nothing above the ground around it ends
there without descending the hierarchy; the exact crossing reads two or
three DSM pixels where six bisection rounds read nine; the texels
are read as one uint32 each, weighted by integers (the 1/32 quantisation
makes each weight a whole 1/1024), and the alpha of an opaque texture is not
read at all; a ray a pixel inside the raster reads without clamps; the
footprint's one-sided differences are taken a row at a time; :func:`finish`
shades, adds noise and rounds in one pass (folding it into :func:`sample`
was slower); and a north-up satellite crop, one footprint everywhere, is two
``cv2.warpAffine`` calls and a blend rounded by cv2
(:meth:`Texture.sample_grid`). Each change leaves the hits and colours as
they were, up to rounding, but the exact crossing: on chicago's 128 px views
it moves hits by 0.004 px at the median and 0.015 px at the 99.9th
percentile (the bisection's 1/64 of a step), by up to 0.9 px on the rare ray
whose step holds two crossings (the bisection may settle on the later one),
and turns 0.02 % of the pixels between wall and roof.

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

#: LLVM may contract, reassociate and take reciprocals (~10 % here), but keeps NaN and inf semantics:
#: none reach the kernels, and the finite-math flags would hide one that did.
_FAST = {"contract", "reassoc", "nsz", "arcp"}


@njit(inline="always", fastmath=_FAST)
def _at(field: np.ndarray, u: float, v: float, shift: int, clamp: bool = True) -> float:
    """``field`` at raster pixel coordinates (u, v) (pixel corners at integers here), one cell per ``2**shift`` pixels, clamped.

    ``clamp=False`` for a ray that stays a pixel inside the raster: no clamps on its path.
    """
    if not clamp:
        return field[np.uint64(int(v) >> shift), np.uint64(int(u) >> shift)]  # unsigned: no wraparound test per read
    h, w = field.shape
    iu = min(max(int(u) >> shift, 0), w - 1)  # int() truncates: floor for u >= 0, and 0 or less (clamped to 0) below
    iv = min(max(int(v) >> shift, 0), h - 1)
    return field[np.uint64(iv), np.uint64(iu)]


@njit(inline="always", fastmath=_FAST)
def _skip(
    bound: np.ndarray,
    shift: int,
    i: int,
    span: int,
    n_fine: int,
    t_top: float,
    step: float,
    cz: float,
    dz: float,
    u0: float,
    v0: float,
    du: float,
    dv: float,
    clamp: bool,
) -> int:
    """What the ray's fine steps ``i … i + span`` can meet, from ``bound`` at their midpoint.

    1: nothing (they end above it; not the ray's last span, which ends on the
    ground); 2: the ground at the ray's end and nothing before (the last span,
    with nothing above the ground around it: the hit the fine samples would
    find, at ``n_fine``); 0: look closer.
    """
    t_mid = t_top + (i + 0.5 * span) * step
    top = _at(bound, u0 + t_mid * du, v0 + t_mid * dv, shift, clamp)
    if i + span < n_fine:
        return 1 if cz + (t_top + (i + span) * step) * dz > top else 0
    return 2 if top <= 0.0 else 0


@njit(inline="always", fastmath=_FAST)
def _crossing(dsm: np.ndarray, scale: np.float32, lo: float, hi: float, h_hi: float, cz: float, dz: float, u0: float, v0: float, du: float, dv: float) -> tuple:
    """Where the ray first meets the DSM between ``lo`` (above it) and ``hi`` (below it, on ``h_hi``): the ray parameter and the DSM height there.

    The DSM is sampled nearest, so it is one height per raster pixel: the ray
    walks the pixels it crosses in ``[lo, hi]`` (a fine step of 0.5 m: two or
    three at 0.5 m a pixel, more in a finer world) and meets the first whose
    height it is under, on the pixel's side (a wall) or through its top (a
    roof). That is the first crossing, which the reference's bisection
    approaches (to ``step / 2**bisections``, when the step holds one crossing),
    found exactly, with one DSM read per pixel instead of one per round.
    """
    h, w = dsm.shape
    u, v = u0 + lo * du, v0 + lo * dv
    iu, iv = int(math.floor(u)), int(math.floor(v))
    su = 1 if du > 0.0 else -1
    sv = 1 if dv > 0.0 else -1
    inf = math.inf
    tu = lo + ((iu + (su > 0)) - u) / du if du != 0.0 else inf  # where the ray leaves this pixel column ...
    tv = lo + ((iv + (sv > 0)) - v) / dv if dv != 0.0 else inf  # ... and row
    ku = abs(1.0 / du) if du != 0.0 else inf
    kv = abs(1.0 / dv) if dv != 0.0 else inf
    ta = lo
    for _ in range(int(abs((hi - lo) * du)) + int(abs((hi - lo) * dv)) + 3):  # every pixel boundary the step crosses, and margin
        tb = min(tu, tv, hi)
        top = np.float32(dsm[min(max(iv, 0), h - 1), min(max(iu, 0), w - 1)]) * scale
        if cz + ta * dz <= top:
            return ta, top  # under this pixel's top where the ray enters it: its side
        if cz + tb * dz <= top:
            return (top - cz) / dz, top  # through its top
        if tb >= hi:
            break
        if tu <= tv:
            iu += su
            tu += ku
        else:
            iv += sv
            tv += kv
        ta = tb
    return hi, h_hi  # only the fine sample's tolerance or the ray's end put it under: keep that sample


def block_bounds(dsm: np.ndarray, shift: int) -> np.ndarray:
    """Maxima of the DSM over squares of ``2**shift`` pixels, each taken with its 8 neighbours (B_h, B_w) float32.

    At any point p, the value of p's block bounds the DSM everywhere within
    ``2**shift`` pixels of p: a ray segment whose midpoint is p and whose half
    length is at most that, ending above it, meets nothing.
    """
    import cv2

    return cv2.dilate(block_maxima(dsm, shift), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)


def block_maxima(dsm: np.ndarray, shift: int) -> np.ndarray:
    """Maxima of the DSM over squares of ``2**shift`` pixels (the border replicated to whole squares), by ``shift`` rounds of 2×2 max pooling.

    Each round reads the image once, in contiguous slices; a single reduction
    over a (rows, 2**shift, cols, 2**shift) view took seconds on a city's DSM.
    """
    out = np.asarray(dsm, np.float32)
    for _ in range(shift):
        h, w = out.shape
        if h % 2 or w % 2:  # replicate the last row / column: the lookups clamp there too
            out = np.pad(out, ((0, h % 2), (0, w % 2)), mode="edge")
        out = np.maximum(np.maximum(out[0::2, 0::2], out[0::2, 1::2]), np.maximum(out[1::2, 0::2], out[1::2, 1::2]))
    return np.ascontiguousarray(out)


@njit(cache=True, fastmath=_FAST)
def march(
    centre: np.ndarray, r_wc: np.ndarray, k: np.ndarray, height: int, width: int,
    dsm: np.ndarray, dsm_scale: float, bounds: tuple, shifts: tuple,
    x0: float, y0: float, gsd: float, h_max: float, segment_m: float, fine_steps: int, wall_depth: float,
):  # fmt: skip
    """Where each pixel's ray first meets the DSM height field.

    Returns raster coordinates u, v (H, W) float32 of the hits and the hit's
    depth below the DSM top (H, W; > 0 on walls only). Each ray, from the
    height ``h_max`` to the ground, is cut into segments of at most
    ``segment_m`` horizontally and ``fine_steps`` fine samples each, as in
    the reference; a hierarchy skips what cannot be hit: groups of 4
    segments, segments, and quarters of a segment are each skipped when they
    end above ``bounds[0]``, ``[1]``, ``[2]`` (block maxima whose half side is
    at least half their length; ``shifts``: their blocks are ``2**shift`` pixels).
    Only the first quarter left is fine-sampled, and the crossing within its
    first fine step under the DSM found exactly (:func:`_crossing`, where the
    reference bisects). In a ray's last span with nothing above the ground
    around it, the hit is the ground at the ray's end, without descending.
    ``fine_steps`` is a power of two, at least 4 (the alignment tests are bit masks).
    """
    us = np.empty((height, width), np.float32)
    vs = np.empty((height, width), np.float32)
    walls = np.zeros((height, width))
    coarse, fine, micro = bounds
    coarse_px, fine_px, micro_px = shifts
    quarter = fine_steps // 4
    cx, cy, cz = centre[0], centre[1], centre[2]
    fx, fy, px, py = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    inv = 1.0 / gsd
    u0, v0 = (cx - x0) * inv, (y0 - cy) * inv  # the camera's raster position, pixel corners at integers
    h_dsm, w_dsm = dsm.shape
    scale = np.float32(dsm_scale)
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
                # Both ends (so all of it) a pixel or more inside the raster: its lookups need no clamps.
                ua, va, ub, vb = u0 + t_top * du, v0 + t_top * dv, u0 + t_gnd * du, v0 + t_gnd * dv
                clamp = not (1.0 <= min(ua, ub) and max(ua, ub) <= w_dsm - 1.0 and 1.0 <= min(va, vb) and max(va, vb) <= h_dsm - 1.0)
                found = False
                h_hit = 0.0
                group = 4 * fine_steps
                while i < n_fine and not found:
                    # Skip a group of four segments, a segment, or a quarter, the largest that cannot be hit;
                    # or, in the ray's last of any of them, end on bare ground.
                    verdict = 0
                    if i & (group - 1) == 0:
                        verdict = _skip(coarse, coarse_px, i, group, n_fine, t_top, step, cz, dz, u0, v0, du, dv, clamp)
                        span = group
                    if verdict == 0 and i & (fine_steps - 1) == 0:
                        verdict = _skip(fine, fine_px, i, fine_steps, n_fine, t_top, step, cz, dz, u0, v0, du, dv, clamp)
                        span = fine_steps
                    if verdict == 0:
                        verdict = _skip(micro, micro_px, i, quarter, n_fine, t_top, step, cz, dz, u0, v0, du, dv, clamp)
                        span = quarter
                    if verdict == 1:
                        i += span
                        continue
                    if verdict == 2:
                        t_hit, h_hit = t_top + n_fine * step, 0.0  # what the last fine sample would have read: no wall
                        break
                    for _ in range(quarter):  # fine samples up to the end of this quarter
                        i += 1
                        ts = t_top + i * step
                        h_hit = np.float32(_at(dsm, u0 + ts * du, v0 + ts * dv, 0, clamp)) * scale
                        if cz + ts * dz <= h_hit + 1e-6 or i == n_fine:
                            t_hit, h_hit = _crossing(dsm, scale, ts - step, ts, h_hit, cz, dz, u0, v0, du, dv)
                            found = True
                            break
                depth = h_hit - (cz + t_hit * dz)  # the DSM at the hit, as sampled there
                if depth > wall_depth:
                    walls[row, col] = depth
            us[row, col] = u0 + t_hit * du - 0.5  # pixel centres at integers (DESIGN §1, cv2)
            vs[row, col] = v0 + t_hit * dv - 0.5
    return us, vs, walls


@njit(cache=True, fastmath=_FAST)
def _derivs(a: np.ndarray) -> tuple:
    """One-sided differences of ``a`` (H, W) along columns and rows, each the smaller of forward and backward (edges replicate).

    Whole rows at a time, before the pixel loop (4 % faster than one pixel at
    a time there, measured on 128 px views). The values are the same up to
    float32 rounding; a pixel on the boundary of a mip level or of the
    anisotropic test may change side (samples within 0.07 grey levels).
    """
    h, w = a.shape
    along_cols = np.zeros((h, w), a.dtype)
    along_rows = np.zeros((h, w), a.dtype)
    if w >= 2:
        for row in range(h):
            along_cols[row, 0] = a[row, 1] - a[row, 0]
            for col in range(1, w - 1):
                fwd = a[row, col + 1] - a[row, col]
                bwd = a[row, col] - a[row, col - 1]
                along_cols[row, col] = fwd if abs(fwd) < abs(bwd) else bwd
            along_cols[row, w - 1] = a[row, w - 1] - a[row, w - 2]
    if h >= 2:
        for col in range(w):
            along_rows[0, col] = a[1, col] - a[0, col]
            along_rows[h - 1, col] = a[h - 1, col] - a[h - 2, col]
        for row in range(1, h - 1):
            for col in range(w):
                fwd = a[row + 1, col] - a[row, col]
                bwd = a[row, col] - a[row - 1, col]
                along_rows[row, col] = fwd if abs(fwd) < abs(bwd) else bwd
    return along_cols, along_rows


@njit(inline="always", fastmath=_FAST)
def _bilinear(data: np.ndarray, offset: int, lh: int, lw: int, x: float, y: float, acc: np.ndarray, weight: float, opaque: bool) -> None:
    """``acc += weight ·`` the bilinear RGBA sample at (x, y) of one pyramid level; texels outside count as 0.

    ``data`` holds one RGBA texel per uint32 (R in the low byte: little-endian machines); ``offset``
    is the level's first texel. Weights are quantised to 1/32 as
    cv2.remap's INTER_LINEAR does. ``opaque``: every texel's alpha is 255, so
    a sample whose four texels are all inside has alpha 255 without reading it.
    """
    xq = int(np.rint(x * 32.0))  # in 1/32 texel; >> 5 floors, negatives included
    yq = int(np.rint(y * 32.0))
    ix, iy = xq >> 5, yq >> 5
    fx, fy = xq & 31, yq & 31
    if ix >= 0 and iy >= 0 and ix + 1 < lw and iy + 1 < lh:  # all four texels inside (nearly every sample)
        # Integer weights in 1/1024 (they sum to 1024): each channel is summed exactly in integers, then scaled once.
        i00, i01, i10, i11 = (32 - fx) * (32 - fy), fx * (32 - fy), (32 - fx) * fy, fx * fy
        scale = weight * (1.0 / 1024.0)
        b0 = offset + iy * lw + ix
        b1 = b0 + lw
        ub0, ub1 = np.uint64(b0), np.uint64(b1)  # unsigned: no wraparound test per read (the indices are inside)
        t00, t01, t10, t11 = data[ub0], data[ub0 + np.uint64(1)], data[ub1], data[ub1 + np.uint64(1)]
        if opaque:
            acc[3] += weight * 255.0
        for c in range(3 if opaque else 4):
            sh = 8 * c
            acc[c] += scale * (i00 * ((t00 >> sh) & 255) + i01 * ((t01 >> sh) & 255) + i10 * ((t10 >> sh) & 255) + i11 * ((t11 >> sh) & 255))
        return
    ax, ay = fx * 0.03125, fy * 0.03125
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
            t = data[offset + yy * lw + xx]
            for c in range(4):
                acc[c] += wxy * ((t >> (8 * c)) & 255)


@njit(cache=True, fastmath=_FAST)
def sample(
    data: np.ndarray, offsets: np.ndarray, heights: np.ndarray, widths: np.ndarray, u: np.ndarray, v: np.ndarray, taps_max: int, opaque: bool
) -> np.ndarray:
    """Anti-aliased RGBA samples (H, W, 4) float32 of a packed mip pyramid at raster coordinates u, v (H, W) float32.

    ``data``, ``offsets``, ``heights``, ``widths``: :attr:`Texture.packed`
    (uint32 RGBA texels, each level's first texel and size); ``opaque``:
    :attr:`Texture.opaque` (no texel without data).

    The reference's footprint filter: the Jacobian of (u, v) over the output
    grid gives an ellipse; its minor axis (or major / taps) picks the level,
    trilinear between two levels, and elongated footprints (major > 2·minor)
    take ``taps_max`` taps along the major axis.
    """
    h, w = u.shape
    n_levels = len(offsets)
    scales = np.empty(n_levels)
    for level in range(n_levels):
        scales[level] = 0.5**level
    out = np.empty((h, w, 4), np.float32)
    acc = np.zeros(4)
    u_x, u_y = _derivs(u)
    v_x, v_y = _derivs(v)
    for row in range(h):
        for col in range(w):
            ux, vx = u_x[row, col], v_x[row, col]
            uy, vy = u_y[row, col], v_y[row, col]
            a = ux * ux + uy * uy
            b = ux * vx + uy * vy
            c = vx * vx + vy * vy
            root = math.sqrt(max((a - c) ** 2 + 4.0 * b * b, 0.0))
            lam = 0.5 * (a + c + root)
            major = math.sqrt(max(lam, 0.0))
            minor = math.sqrt(max(0.5 * (a + c - root), 0.0))
            taps = taps_max if major > 2.0 * minor else 1
            lod = math.log2(max(max(major / taps, minor), 1.0))
            lod = min(lod, n_levels - 1.0)
            base = int(math.floor(lod))
            frac = lod - base
            nxt = min(base + 1, n_levels - 1)
            both = base + 1 < n_levels and frac > 0.0  # trilinear: this level and the next
            w_base = (1.0 if base == n_levels - 1 else 1.0 - frac) / taps
            w_next = frac / taps
            o0, h0, w0, s0 = offsets[base], heights[base], widths[base], scales[base]
            o1, h1, w1, s1 = offsets[nxt], heights[nxt], widths[nxt], scales[nxt]
            acc[0] = acc[1] = acc[2] = acc[3] = 0.0
            if taps == 1:
                ut, vt = u[row, col], v[row, col]
                _bilinear(data, o0, h0, w0, ut * s0, vt * s0, acc, w_base, opaque)
                if both:
                    _bilinear(data, o1, h1, w1, ut * s1, vt * s1, acc, w_next, opaque)
            else:  # along the major axis: the eigenvector of λ_max (the reference's angle ½·atan2(2b, a − c))
                axis_u, axis_v = 1.0, 0.0
                e1u, e1v = lam - c, b
                e2u, e2v = b, lam - a
                if e1u * e1u + e1v * e1v < e2u * e2u + e2v * e2v:
                    e1u, e1v = e2u, e2v
                n = math.sqrt(e1u * e1u + e1v * e1v)
                if n > 0.0:
                    axis_u, axis_v = e1u / n, e1v / n
                for t in range(taps):
                    off = ((t + 0.5) / taps - 0.5) * major
                    ut = u[row, col] + off * axis_u
                    vt = v[row, col] + off * axis_v
                    _bilinear(data, o0, h0, w0, ut * s0, vt * s0, acc, w_base, opaque)
                    if both:
                        _bilinear(data, o1, h1, w1, ut * s1, vt * s1, acc, w_next, opaque)
            for ch in range(4):
                out[row, col, ch] = acc[ch]
    return out


@njit(cache=True, fastmath=_FAST)
def finish(rgba: np.ndarray, wall: np.ndarray, noise: np.ndarray, facade: tuple) -> tuple:
    """The UAV image from its samples, in one pass: wall shade, sensor noise, rounding to uint8.

    ``rgba`` (H, W, 4) float32 from :func:`sample`; ``wall`` (H, W) the depth
    below the DSM top (> 0 on walls); ``noise`` (H, W, 3) float32 grey
    levels, or empty for none. The shade is the reference's ``_facade``: the
    colour toward concrete grey, darker, with a window band per storey;
    ``facade`` = (colour kept, grey added, storey m, band start, band end,
    window shade, wall shade), the reference's constants.
    Returns (H, W, 3) uint8 and the smallest alpha.
    """
    keep, grey, storey_m, band_lo, band_hi, window, plain = facade
    keep, grey, window, plain = np.float32(keep), np.float32(grey), np.float32(window), np.float32(plain)
    h, w = wall.shape
    out = np.empty((h, w, 3), np.uint8)
    noisy = noise.size > 0
    alpha = np.float32(255.0)
    for row in range(h):
        for col in range(w):
            depth = wall[row, col]
            shade = np.float32(1.0)
            if depth > 0.0:
                phase = (depth / storey_m) % 1.0
                shade = window if band_lo < phase < band_hi else plain
            for ch in range(3):
                x = rgba[row, col, ch]
                if depth > 0.0:
                    x = (keep * x + grey) * shade
                if noisy:
                    x += noise[row, col, ch]
                out[row, col, ch] = np.uint8(min(max(x + np.float32(0.5), np.float32(0.0)), np.float32(255.0)))
            alpha = min(alpha, rgba[row, col, 3])
    return out, alpha
