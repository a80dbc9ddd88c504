"""Rendering of UAV views and satellite crops from a :class:`~xview.sim.world.World`.

* **UAV view**: the pinhole camera of DESIGN §1 over the earth appearance. Each
  pixel's ray is marched against the DSM, so roofs shift with parallax and hide
  what lies behind them; walls get a facade shade. ``flat=True`` intersects the
  ground plane only (a pure homography of the raster).
* **Satellite view**: a north-up nadir orthographic crop of the map appearance.

Both sample the raster through :class:`Texture`, a mip pyramid with
anisotropic taps: at 45° tilt one output pixel covers tens of raster pixels
along the view direction, and a plain bilinear warp would alias.

Two engines compute the same thing (``render.engine``): ``numba`` (default),
compiled per-ray and per-pixel kernels in :mod:`xview.sim.render_kernels`,
and ``numpy``, the whole-array reference they are tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from xview import geometry as G
from xview.errors import ConfigError, whole_number
from xview.sim.world import World

#: Horizontal length of one coarse ray-march segment, metres (DSM skipping).
_COARSE_STEP_M = 8.0
#: Fine samples per coarse segment, and bisection rounds after the first hit.
_FINE_STEPS = 16
_BISECTIONS = 6
#: Taps along the major axis of an elongated pixel footprint.
_ANISO_TAPS = 4
#: A hit whose ray is this far below the DSM top is on a wall, metres.
_WALL_DEPTH_M = 0.5
_STOREY_M = 3.5
#: Wall shade, both engines: the colour keeps this share, the rest is concrete grey; then darker, more so in each
#: storey's window band (fractions of the storey).
_FACADE_KEEP, _FACADE_GREY = 0.55, 150.0
_WINDOW_BAND = (0.45, 0.8)
_WINDOW_SHADE, _WALL_SHADE = 0.58, 0.72
assert _FINE_STEPS >= 4 and _FINE_STEPS & (_FINE_STEPS - 1) == 0, "the kernels' alignment tests need a power of two"
ENGINES = ("numba", "numpy")


def _check_engine(engine: str) -> None:
    if engine not in ENGINES:
        raise ConfigError(f"render.engine={engine!r}: use one of {ENGINES}")


@dataclass(frozen=True)
class Camera:
    """The UAV camera: pinhole, square pixels, horizontal FOV (DESIGN §1)."""

    hfov_deg: float = 60.0
    width_px: int = 224
    height_px: int = 224

    @cached_property
    def k(self) -> np.ndarray:
        return G.intrinsics(self.hfov_deg, self.width_px, self.height_px)

    @cached_property
    def pixel_grid(self) -> np.ndarray:
        """(H, W, 2) pixel-centre coordinates (u, v)."""
        u, v = np.meshgrid(np.arange(self.width_px, dtype=np.float64), np.arange(self.height_px, dtype=np.float64))
        return np.stack([u, v], -1)


class Texture:
    """An RGB raster with a validity channel, as a mip pyramid for anti-aliased sampling.

    Level ``l`` is ``l`` rounds of ``cv2.pyrDown`` (Gaussian 5-tap, then
    decimation by 2), so raster coordinate ``u`` at level 0 is ``u / 2**l`` at
    level ``l``. The fourth channel is 255 where the raster has data and 0
    elsewhere; sampling outside the raster also gives 0 there, so a sampled
    alpha below 255 means the view touched no-data.
    """

    def __init__(self, rgb: np.ndarray, valid: np.ndarray | None = None, engine: str = "numba"):
        _check_engine(engine)
        self.engine = engine
        alpha = np.full(rgb.shape[:2], 255, np.uint8) if valid is None else valid.astype(np.uint8) * 255
        self.opaque = valid is None or bool(valid.all())  # alpha 255 on every level (a pyramid of a constant is that constant)
        self.levels = [np.dstack([rgb, alpha])]
        while min(self.levels[-1].shape[:2]) > 8:
            self.levels.append(cv2.pyrDown(self.levels[-1]))

    @cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The pyramid for the kernels: one flat buffer of RGBA texels, one uint32 each, with each level's first texel, height and width."""
        texels = [lv.shape[0] * lv.shape[1] for lv in self.levels]
        offsets = np.concatenate([[0], np.cumsum(texels)[:-1]]).astype(np.int64)
        data = np.concatenate([lv.ravel() for lv in self.levels]).view(np.uint32)
        return data, offsets, np.array([lv.shape[0] for lv in self.levels], np.int64), np.array([lv.shape[1] for lv in self.levels], np.int64)

    def sample(self, u: np.ndarray, v: np.ndarray, antialias: bool = True) -> np.ndarray:
        """Sample at raster coordinates (H, W) of a regular output grid.

        With ``antialias`` the footprint of each output pixel (from the
        Jacobian of ``u, v`` over the output grid) picks the pyramid level, and
        elongated footprints take several taps along their major axis.

        Returns:
            (H, W, 4) float32: RGB in [0, 255] and alpha (255 = all data).
        """
        u = u.astype(np.float32, copy=False)
        v = v.astype(np.float32, copy=False)
        if not antialias:
            return self._remap(0, u, v)
        if self.engine == "numba":
            from xview.sim.render_kernels import sample

            return sample(*self.packed, np.ascontiguousarray(u), np.ascontiguousarray(v), _ANISO_TAPS, self.opaque)
        major, minor, axis_u, axis_v = _footprint(u, v)
        taps = np.where(major > 2.0 * minor, _ANISO_TAPS, 1)
        lod = np.log2(np.maximum(np.maximum(major / taps, minor), 1.0)).astype(np.float32)
        lod = np.minimum(lod, len(self.levels) - 1)
        base = np.floor(lod).astype(np.int32)
        frac = lod - base
        out = np.zeros(u.shape + (4,), np.float32)
        for t in range(_ANISO_TAPS):
            offset = np.where(taps > 1, ((t + 0.5) / _ANISO_TAPS - 0.5) * major, 0.0).astype(np.float32)
            ut, vt = u + offset * axis_u, v + offset * axis_v
            for level in np.unique(np.concatenate([base.ravel(), np.minimum(base + 1, len(self.levels) - 1).ravel()])):
                weight = np.where(base == level, 1.0 - frac, 0.0) + np.where(base + 1 == level, frac, 0.0)
                if level == len(self.levels) - 1:
                    weight = np.where(base == level, 1.0, weight)
                if not weight.any():
                    continue
                out += (weight / _ANISO_TAPS)[..., None] * self._remap(int(level), ut, vt)
        return out

    def sample_grid(self, u_cols: np.ndarray, v_rows: np.ndarray, *, rounded: bool = False) -> np.ndarray:
        """Anti-aliased samples on an axis-aligned grid of one spacing (a north-up crop): (rows, cols, 4) float32, or uint8 if ``rounded``.

        ``u_cols`` and ``v_rows`` are the raster coordinates of the grid's
        columns and rows. What :meth:`sample` gives on their mesh; the numba
        engine takes the short way there: every pixel of such a grid has the
        same round footprint, so the filter is one trilinear sample between
        two pyramid levels, i.e. two ``cv2.warpAffine`` calls and a blend. (The
        numpy reference keeps its per-pixel path, which this is tested against.)
        ``rounded``: the image a crop needs, the blend rounded to uint8 by cv2 in
        the same pass (half the time of a float blend rounded afterwards); alpha
        255 means every sample saw data.
        """
        u_cols, v_rows = np.asarray(u_cols, np.float64), np.asarray(v_rows, np.float64)
        steps = np.abs(np.concatenate([np.diff(u_cols), np.diff(v_rows)]))
        if self.engine == "numpy" or steps.size < 2 or steps.max() - steps.min() > 1e-6 * steps.max():
            out = self.sample(*np.meshgrid(u_cols.astype(np.float32), v_rows.astype(np.float32)))
            return _to_uint8(out) if rounded else out
        lod = min(math.log2(max(float(steps.mean()), 1.0)), len(self.levels) - 1.0)
        base = int(math.floor(lod))
        frac = np.float32(lod - base)
        out = self._grid_u8(base, u_cols, v_rows)
        if base + 1 < len(self.levels) and frac > 0:
            return cv2.addWeighted(out, float(1 - frac), self._grid_u8(base + 1, u_cols, v_rows), float(frac), 0.0, dtype=cv2.CV_8U if rounded else cv2.CV_32F)
        return out if rounded else out.astype(np.float32)

    def _grid_u8(self, level: int, u_cols: np.ndarray, v_rows: np.ndarray) -> np.ndarray:
        """:meth:`_remap_u8` on the mesh of an evenly spaced grid: one ``cv2.warpAffine`` (no coordinate maps to build or read)."""
        s = 0.5**level
        du = (u_cols[-1] - u_cols[0]) / max(len(u_cols) - 1, 1)
        dv = (v_rows[-1] - v_rows[0]) / max(len(v_rows) - 1, 1)
        m = np.array([[du * s, 0.0, u_cols[0] * s], [0.0, dv * s, v_rows[0] * s]])
        return cv2.warpAffine(
            self.levels[level], m, (len(u_cols), len(v_rows)), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )

    def _remap(self, level: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self._remap_u8(level, u, v).astype(np.float32)

    def _remap_u8(self, level: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Bilinear RGBA (uint8) of pyramid level ``level`` at level-0 raster coordinates; 0 outside."""
        s = np.float32(0.5**level)
        return cv2.remap(self.levels[level], u * s, v * s, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def _corners(camera: Camera) -> np.ndarray:
    """The centres of a camera's corner pixels (4, 2)."""
    w, h = camera.width_px - 1.0, camera.height_px - 1.0
    return np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]])


def checked_supersample(supersample) -> int:
    """``render.supersample``: a whole number >= 1, or a ConfigError naming the key."""
    return whole_number("render.supersample", supersample, "1: sample each pixel once through the mip pyramid; 4: film 4x4 samples a pixel and average them")


def _footprint(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """Footprint ellipse of each output pixel in raster pixels: major, minor axis lengths and the major direction.

    One-sided differences, taking the smaller of forward and backward, so that
    an occlusion edge (a jump in ``u, v``) does not blur its neighbours.
    """

    def deriv(a: np.ndarray, axis: int) -> np.ndarray:
        d = np.diff(a, axis=axis)
        fwd = np.concatenate([d, np.take(d, [-1], axis)], axis)
        bwd = np.concatenate([np.take(d, [0], axis), d], axis)
        return np.where(np.abs(fwd) < np.abs(bwd), fwd, bwd)

    ux, vx, uy, vy = deriv(u, 1), deriv(v, 1), deriv(u, 0), deriv(v, 0)
    # Singular values of J = [[ux, uy], [vx, vy]] from the eigenvalues of J·Jᵀ.
    a, b, c = ux * ux + uy * uy, ux * vx + uy * vy, vx * vx + vy * vy
    root = np.sqrt(np.maximum((a - c) ** 2 + 4 * b * b, 0.0))
    major = np.sqrt(np.maximum(0.5 * (a + c + root), 0.0))
    minor = np.sqrt(np.maximum(0.5 * (a + c - root), 0.0))
    angle = 0.5 * np.arctan2(2 * b, a - c)
    return major, minor, np.cos(angle).astype(np.float32), np.sin(angle).astype(np.float32)


class Renderer:
    """Renders one world: build once (pyramids, DSM bounds), then render many views."""

    def __init__(self, world: World, camera: Camera, *, flat: bool = False, antialias: bool = True, engine: str = "numba", supersample: int = 1):
        _check_engine(engine)
        self.world = world if not flat else world.flat()
        self.camera = camera
        self.supersample = checked_supersample(supersample)
        # The UAV image is filmed at ``supersample`` times the camera's resolution, then each pixel averages its
        # supersample x supersample samples: a sensor pixel integrates the light over its area (render.supersample).
        self.film_camera = camera if self.supersample == 1 else Camera(camera.hfov_deg, camera.width_px * self.supersample, camera.height_px * self.supersample)
        self.antialias = antialias
        self.engine = engine
        self.dsm = np.ascontiguousarray(self.world.dsm_m, dtype=np.float32)
        self.h_max = float(self.dsm.max()) if self.dsm.size else 0.0

    # The pyramids and bounds are built on first use: a flight renders UAV views only, a crop satellite views only.
    @cached_property
    def earth(self) -> Texture:
        return Texture(self.world.earth_rgb, self.world.valid, self.engine)

    @cached_property
    def map(self) -> Texture:
        return Texture(self.world.map_rgb, self.world.valid, self.engine)

    @cached_property
    def dsm_bound(self) -> np.ndarray:
        """The reference's bound: the DSM maximum within half a coarse segment of every pixel (square kernel ⊇ disc).

        A ray segment above it cannot meet a surface.
        """
        r = int(math.ceil(0.5 * _COARSE_STEP_M / self.world.gsd_m)) + 1
        return cv2.dilate(self.dsm, np.ones((2 * r + 1, 2 * r + 1), np.uint8))

    # -- UAV ------------------------------------------------------------------
    def uav_coords(self, position: np.ndarray, heading_deg: float, tilt_deg: float, roll_deg: float = 0.0, camera: Camera | None = None):
        """Where each UAV pixel's ray meets the world, for the renderer's camera (or ``camera``).

        Returns:
            ``(u, v)`` raster coordinates (H, W) of the hit points, and the
            height above the hit's DSM top (H, W, metres; > 0 on walls only, 0
            on roofs and ground).
        """
        camera = camera or self.camera
        position = np.asarray(position, dtype=np.float64)
        r_wc = G.rotation_wc(heading_deg, tilt_deg, roll_deg)
        shape = (camera.height_px, camera.width_px)
        corner_rays = G.pixel_rays(_corners(camera), r_wc, camera.k)
        if (corner_rays[:, 2] >= 0).any():  # a ray's z is affine in the pixel: extreme at a corner
            raise ValueError(f"tilt {tilt_deg}°: part of the view looks above the horizon")
        if self.h_max > 0 and position[2] <= self.h_max:
            raise ValueError(f"UAV altitude {position[2]:.1f} m is not above the tallest structure ({self.h_max:.1f} m)")
        if self.engine == "numba":
            from xview.sim.render_kernels import march

            w = self.world
            bounds, sizes = self._block_bounds
            top = self._view_top(position, corner_rays) if self.h_max > 0 else 0.0
            return march(
                position,
                r_wc,
                camera.k,
                shape[0],
                shape[1],
                *self._dsm_packed,
                bounds,
                sizes,
                w.x0_m,
                w.y0_m,
                w.gsd_m,
                top,
                _COARSE_STEP_M,
                _FINE_STEPS,
                _WALL_DEPTH_M,
            )
        d = G.pixel_rays(camera.pixel_grid, r_wc, camera.k).reshape(-1, 3)
        if self.h_max <= 0:
            t = -position[2] / d[:, 2]
            depth_below_top = np.zeros(len(d))
        else:
            t, depth_below_top = self._march(position, d)
        hit = position[:2] + t[:, None] * d[:, :2]
        uv = self.world.to_pixel(hit)
        return uv[:, 0].reshape(shape), uv[:, 1].reshape(shape), depth_below_top.reshape(shape)

    @cached_property
    def _dsm_packed(self) -> tuple[np.ndarray, float]:
        """The DSM for the numba march: uint16 centimetres where that is exactly the float32 DSM (a world read from its PNG),
        else float32 metres; and the unit."""
        cm = np.float32(0.01)
        if self.dsm.size and 0.0 <= self.dsm.min() and self.dsm.max() <= 65535 * cm:
            packed = np.rint(self.dsm / cm).astype(np.uint16)
            if np.array_equal(packed.astype(np.float32) * cm, self.dsm):
                return packed, float(cm)
        return self.dsm, 1.0

    @cached_property
    def _block_bounds(self) -> tuple[tuple[np.ndarray, ...], tuple[int, ...]]:
        """The numba engine's DSM maxima over blocks of half the length of a group of 4 segments, a segment and a quarter segment."""
        from xview.sim.render_kernels import block_bounds

        # Blocks of 2**shift pixels, at least half the length each level skips (larger blocks only skip less).
        shifts = tuple(
            max(0, math.ceil(math.log2(max(1.0, 0.5 * length / self.world.gsd_m)))) for length in (4 * _COARSE_STEP_M, _COARSE_STEP_M, _COARSE_STEP_M / 4)
        )
        return tuple(block_bounds(self.dsm, s) for s in shifts), shifts

    def _view_top(self, position: np.ndarray, corner_rays: np.ndarray) -> float:
        """The highest DSM top this view's rays can meet: the DSM maximum under the view's frustum between the ground and ``h_max``.

        That part of the frustum is the convex hull of where the four corner
        rays cross the planes z = 0 and z = ``h_max`` (the camera is above
        both), so its bounding box, widened to whole blocks of the coarsest
        block bounds (dilated by a block), holds every point a ray can meet.
        The numba engine starts each ray there, not at the world's tallest roof.
        """
        d = corner_rays
        t = np.concatenate([-position[2] / d[:, 2], (self.h_max - position[2]) / d[:, 2]])
        xy = position[:2] + t[:, None] * np.concatenate([d, d])[:, :2]
        uv = self.world.to_pixel(xy) + 0.5  # pixel corners at integers, as the kernels index
        (coarse, *_), (shift, *_) = self._block_bounds
        lo = np.clip((np.floor(uv.min(0)).astype(np.int64) - 1) >> shift, 0, np.array(coarse.shape[::-1]) - 1)
        hi = np.clip((np.floor(uv.max(0)).astype(np.int64) + 1) >> shift, 0, np.array(coarse.shape[::-1]) - 1)
        return min(self.h_max, float(coarse[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1].max()))

    def _segments(self, c: np.ndarray, d: np.ndarray) -> int:
        """How many coarse segments of ≤ ``_COARSE_STEP_M`` cover the longest ray from the DSM top to the ground."""
        if self.h_max <= 0:
            return 1
        t_top = np.maximum((self.h_max - c[2]) / d[:, 2], 0.0)
        t_gnd = -c[2] / d[:, 2]
        return max(1, int(math.ceil(float(((t_gnd - t_top) * np.hypot(d[:, 0], d[:, 1])).max()) / _COARSE_STEP_M)))

    def _march(self, c: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First intersection of rays ``c + t·d`` with the DSM height field.

        Coarse segments whose lowest point stays above the dilated DSM bound are
        skipped; the first candidate segment is fine-sampled, then the crossing
        refined by bisection. Returns ray parameters and wall depths.
        """
        t_top = np.maximum((self.h_max - c[2]) / d[:, 2], 0.0)
        t_gnd = -c[2] / d[:, 2]
        n_seg = self._segments(c, d)
        edges = t_top[:, None] + (t_gnd - t_top)[:, None] * (np.arange(n_seg + 1) / n_seg)
        mid = 0.5 * (edges[:, :-1] + edges[:, 1:])
        low = c[2] + edges[:, 1:] * d[:, 2:3]  # ray height at each segment's end
        candidate = low <= self._height(self.dsm_bound, c, d, mid)
        candidate[:, -1] = True  # the last segment ends on the ground
        t_hit = np.empty(len(d))
        todo = np.arange(len(d))
        next_seg = np.zeros(len(d), np.int64)
        while todo.size:
            cand = candidate[todo]
            cand[np.arange(cand.shape[1])[None, :] < next_seg[todo, None]] = False
            seg = cand.argmax(1)
            t0, t1 = edges[todo, seg], edges[todo, seg + 1]
            steps = t0[:, None] + (t1 - t0)[:, None] * (np.arange(1, _FINE_STEPS + 1) / _FINE_STEPS)
            below = c[2] + steps * d[todo, 2:3] <= self._height(self.dsm, c, d[todo], steps) + 1e-6
            below[seg == n_seg - 1, -1] = True  # the ground ends every ray
            found = below.any(1)
            first = below.argmax(1)
            hi = steps[np.arange(len(todo)), first]
            lo = np.where(first > 0, steps[np.arange(len(todo)), np.maximum(first - 1, 0)], t0)
            done = todo[found]
            t_hit[done] = self._bisect(c, d[done], lo[found], hi[found])
            next_seg[todo[~found]] = seg[~found] + 1
            todo = todo[~found]
        depth = self._height(self.dsm, c, d, t_hit[:, None])[:, 0] - (c[2] + t_hit * d[:, 2])
        return t_hit, np.where(depth > _WALL_DEPTH_M, depth, 0.0)

    def _bisect(self, c: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            below = c[2] + mid * d[:, 2] <= self._height(self.dsm, c, d, mid[:, None])[:, 0]
            hi = np.where(below, mid, hi)
            lo = np.where(below, lo, mid)
        return hi

    def _height(self, field: np.ndarray, c: np.ndarray, d: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Samples of a height field at ray points ``c + t·d``; t is (N, S)."""
        x = c[0] + t * d[:, 0:1]
        y = c[1] + t * d[:, 1:2]
        u = ((x - self.world.x0_m) / self.world.gsd_m - 0.5).astype(np.float32)
        v = ((self.world.y0_m - y) / self.world.gsd_m - 0.5).astype(np.float32)
        return _remap_any(field, u, v)

    def uav(
        self, position, heading_deg: float, tilt_deg: float, roll_deg: float = 0.0, *, noise_std: float = 0.0, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, bool]:
        """Render the UAV image at a pose (DESIGN §1).

        Args:
            position: (3,) metres, world frame; z above ground.
            noise_std: sensor noise, grey levels (needs ``rng``).
        Returns:
            (H, W, 3) uint8 RGB image, and whether every pixel saw valid data.
        """
        if noise_std > 0 and rng is None:
            raise ValueError("sensor noise needs a random generator (rng)")
        u, v, wall = self.uav_coords(position, heading_deg, tilt_deg, roll_deg, self.film_camera)
        rgba = self.earth.sample(u, v, self.antialias)
        if self.supersample == 1:
            return self._finish(rgba, wall, noise_std, rng)
        # Each pixel averages its s x s samples (cv2.INTER_AREA over whole blocks is their mean); the noise is the sensor's, per pixel.
        fine, ok = self._finish(rgba, wall, 0.0, None)
        img = cv2.resize(fine.astype(np.float32), (self.camera.width_px, self.camera.height_px), interpolation=cv2.INTER_AREA)
        if noise_std > 0:
            img += rng.normal(0.0, noise_std, img.shape).astype(np.float32)
        return _to_uint8(img), ok

    def _finish(self, rgba: np.ndarray, wall: np.ndarray, noise_std: float, rng: np.random.Generator | None) -> tuple[np.ndarray, bool]:
        """The UAV image from its samples: wall shade, sensor noise, uint8; and whether every pixel saw valid data."""
        if self.engine == "numba":
            from xview.sim.render_kernels import finish

            noise = rng.normal(0.0, noise_std, rgba.shape[:2] + (3,)).astype(np.float32) if noise_std > 0 else np.empty((0, 0, 3), np.float32)
            facade = (_FACADE_KEEP, (1.0 - _FACADE_KEEP) * _FACADE_GREY, _STOREY_M, *_WINDOW_BAND, _WINDOW_SHADE, _WALL_SHADE)
            img, alpha = finish(rgba, np.ascontiguousarray(wall, np.float64), noise, facade)
            return img, bool(alpha >= 254.5)
        rgb = rgba[..., :3]
        if (wall > 0).any():
            rgb = np.where((wall > 0)[..., None], _facade(rgb, wall), rgb)
        if noise_std > 0:
            rgb = rgb + rng.normal(0.0, noise_std, rgb.shape).astype(np.float32)
        return _to_uint8(rgb), bool(rgba[..., 3].min() >= 254.5)

    # -- satellite --------------------------------------------------------------
    def satellite_axes(self, center_xy: np.ndarray, side_m: float, size_px: int) -> tuple[np.ndarray, np.ndarray]:
        """Raster coordinates of the columns (u, N) and rows (v, N) of a north-up crop of side ``side_m`` centred on ``center_xy``."""
        return self.orthophoto_axes(center_xy[0] - side_m / 2.0, center_xy[1] + side_m / 2.0, side_m / size_px, size_px, size_px)

    def orthophoto_axes(self, x_left: float, y_top: float, m_per_px: float, width_px: int, height_px: int) -> tuple[np.ndarray, np.ndarray]:
        """Raster coordinates of the columns (u, W) and rows (v, H) of a north-up image whose top-left corner is (x_left, y_top)."""
        cols = x_left + (np.arange(width_px) + 0.5) * m_per_px
        rows = y_top - (np.arange(height_px) + 0.5) * m_per_px
        u = self.world.to_pixel(np.stack([cols, np.zeros(width_px)], -1))[:, 0]
        v = self.world.to_pixel(np.stack([np.zeros(height_px), rows], -1))[:, 1]
        return u, v

    def orthophoto(self, x_left: float, y_top: float, m_per_px: float, width_px: int, height_px: int) -> tuple[np.ndarray, bool]:
        """A north-up map image (H, W, 3) uint8 of any extent at ``m_per_px``, and whether it is all valid data."""
        u, v = self.orthophoto_axes(x_left, y_top, m_per_px, width_px, height_px)
        return self._map_image(u, v)

    def satellite(self, center_xy, side_m: float, size_px: int) -> tuple[np.ndarray, bool]:
        """The satellite image of a pair: (N, N, 3) uint8 map crop, and whether it is all valid data."""
        return self._map_image(*self.satellite_axes(np.asarray(center_xy, dtype=np.float64), side_m, size_px))

    def _map_image(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, bool]:
        if self.antialias:
            rgba = self.map.sample_grid(u, v, rounded=True)
        else:
            rgba = _to_uint8(self.map.sample(*np.meshgrid(u, v), antialias=False))
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), bool(rgba[..., 3].min() == 255)


def _facade(rgb: np.ndarray, depth_below_top: np.ndarray) -> np.ndarray:
    """Wall shade: the roof-edge colour toward concrete grey, darker, with window bands per storey."""
    base = _FACADE_KEEP * rgb + np.float32((1.0 - _FACADE_KEEP) * _FACADE_GREY)
    phase = (depth_below_top / _STOREY_M) % 1.0
    shade = np.where((phase > _WINDOW_BAND[0]) & (phase < _WINDOW_BAND[1]), _WINDOW_SHADE, _WALL_SHADE).astype(np.float32)
    return base * shade[..., None]


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
    return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)


def _remap_any(field: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Nearest samples of a 2-D height field at maps of any shape (cv2.remap takes < 32767 rows).

    Nearest, not bilinear: a DSM is a step function at building edges, and a
    bilinear ramp would put wall hits half-way up a one-pixel slope.
    """
    n = u.size
    if n == 0:
        return np.zeros(u.shape)
    width = 1024
    pad = (-n) % width
    uf = np.concatenate([u.ravel(), np.zeros(pad, np.float32)]).reshape(-1, width)
    vf = np.concatenate([v.ravel(), np.zeros(pad, np.float32)]).reshape(-1, width)
    out = cv2.remap(field, uf, vf, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[:n].reshape(u.shape).astype(np.float64)
