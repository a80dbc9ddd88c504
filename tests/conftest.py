"""Shared fixtures: small synthetic worlds with known content."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from xview.sim.world import World


def textured_world(size_px: int = 1600, gsd_m: float = 0.5, *, seed: int = 0, smooth: bool = False, buildings=()) -> World:
    """A square world centred on the origin with a non-repeating texture.

    ``buildings``: (x_min, x_max, y_min, y_max, height) boxes in metres.
    ``smooth`` keeps only low frequencies (so anti-aliasing barely changes it).
    """
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (size_px // 16, size_px // 16, 3), dtype=np.uint8)
    tex = cv2.resize(coarse, (size_px, size_px), interpolation=cv2.INTER_CUBIC).astype(np.float32)
    if not smooth:
        tex = 0.6 * tex + rng.uniform(0, 100, (size_px, size_px, 3))
    else:
        tex = cv2.GaussianBlur(tex, (0, 0), 8)
    half = size_px * gsd_m / 2
    world = World("synthetic", gsd_m, -half, half, np.clip(tex, 0, 255).astype(np.uint8), np.clip(tex * 0.9 + 10, 0, 255).astype(np.uint8), np.zeros((size_px, size_px), np.float32))
    for x0, x1, y0, y1, h in buildings:
        (u0, v0), (u1, v1) = np.round(world.to_pixel(np.array([[x0, y1], [x1, y0]])) + 0.5).astype(int)
        world.dsm_m[v0:v1, u0:u1] = h
        world.earth_rgb[v0:v1, u0:u1] = (250, 30, 30)
        world.map_rgb[v0:v1, u0:u1] = (250, 30, 30)
    return world


@pytest.fixture(scope="session")
def world() -> World:
    return textured_world()
