"""Renderer identities: homography, parallax, satellite crops, rotation augmentation."""

import cv2
import numpy as np
import pytest

from tests.conftest import textured_world
from xview import geometry as G
from xview.errors import ConfigError
from xview.sim.render import ENGINES, Camera, Renderer, Texture, _corners

CAM = Camera(60.0, 160, 120)


@pytest.fixture(params=ENGINES)
def engine(request) -> str:
    """Every identity holds for both engines: the compiled one and the numpy reference."""
    return request.param


def _raster_to_image_homography(world, position, heading, tilt, cam):
    h_ground = G.homography_ground_to_image(np.asarray(position, float), G.rotation_wc(heading, tilt), cam.k)
    # (u, v, 1) raster → (x, y, 1) ground (DESIGN §1)
    a = world.raster_to_world()
    return h_ground @ a


@pytest.mark.parametrize("pose", [((10.0, -20.0, 150.0), 30.0, 40.0), ((-5.0, 7.0, 120.0), -150.0, 0.0), ((0.0, 0.0, 100.0), 95.0, 25.0)])
def test_flat_render_is_the_homography_warp(world, pose, engine):
    position, heading, tilt = pose
    r = Renderer(world, CAM, flat=True, antialias=False, engine=engine)
    img, ok = r.uav(position, heading, tilt)
    assert ok
    h = _raster_to_image_homography(world, position, heading, tilt, CAM)
    ref = cv2.warpPerspective(world.earth_rgb, h, (CAM.width_px, CAM.height_px), flags=cv2.INTER_LINEAR)
    diff = np.abs(img.astype(int) - ref.astype(int))
    assert diff.mean() < 0.6 and np.percentile(diff, 99) <= 3


def test_antialiased_flat_render_matches_homography_on_smooth_world(engine):
    world = textured_world(smooth=True)
    r = Renderer(world, CAM, flat=True, antialias=True, engine=engine)
    img, ok = r.uav((0.0, 0.0, 150.0), 60.0, 30.0)
    assert ok
    ref = cv2.warpPerspective(world.earth_rgb, _raster_to_image_homography(world, (0, 0, 150), 60.0, 30.0, CAM), (CAM.width_px, CAM.height_px))
    assert np.abs(img.astype(float) - ref).mean() < 2.0


@pytest.mark.parametrize("s", [2, 4])
def test_a_supersampled_view_is_the_mean_of_the_finer_view_and_keeps_the_geometry(s, engine):
    """render.supersample: each pixel is the mean of its s x s pixels of the camera at s times the resolution
    (as a flight frame comes down to the networks), and the view is still the homography of DESIGN §1."""
    world = textured_world(smooth=True)
    pose = ((0.0, 0.0, 150.0), 60.0, 30.0)
    img, ok = Renderer(world, CAM, flat=True, engine=engine, supersample=s).uav(*pose)
    fine, _ = Renderer(world, Camera(CAM.hfov_deg, CAM.width_px * s, CAM.height_px * s), flat=True, engine=engine).uav(*pose)
    mean = fine.reshape(CAM.height_px, s, CAM.width_px, s, 3).mean((1, 3))
    assert ok and img.shape == (CAM.height_px, CAM.width_px, 3)
    assert np.abs(img - mean).max() <= 0.5 + 1e-4
    ref = cv2.warpPerspective(world.earth_rgb, _raster_to_image_homography(world, pose[0], pose[1], pose[2], CAM), (CAM.width_px, CAM.height_px))
    assert np.abs(img.astype(float) - ref).mean() < 2.0


def test_a_supersampled_view_has_the_sensor_noise_per_pixel(world):
    pose = ((10.0, -20.0, 150.0), 30.0, 40.0)
    r = Renderer(world, CAM, supersample=4)
    clean, _ = r.uav(*pose)
    noisy, _ = r.uav(*pose, noise_std=6.0, rng=np.random.default_rng(0))
    assert np.std(noisy.astype(float) - clean) == pytest.approx(6.0, rel=0.05)  # not the 6/4 that noise on the finer samples would leave


@pytest.mark.parametrize("bad", [0, -1, 1.5, "4x", True])
def test_a_supersample_that_is_not_a_whole_number_from_one_is_refused(world, bad):
    with pytest.raises(ConfigError, match=r"render\.supersample"):
        Renderer(world, CAM, supersample=bad)


def test_antialiasing_suppresses_aliasing_at_high_tilt(engine):
    # A fine checkerboard (period 2 px) seen obliquely: a plain warp keeps its
    # full contrast as moiré, the pyramid averages it to its mean grey.
    n = 1600
    board = ((np.indices((n, n)).sum(0) % 2) * 255).astype(np.uint8)
    world = textured_world(size_px=n)
    world.earth_rgb[:] = board[..., None]
    pose = ((0.0, 0.0, 150.0), 0.0, 40.0)
    plain, _ = Renderer(world, CAM, flat=True, antialias=False, engine=engine).uav(*pose)
    smooth, _ = Renderer(world, CAM, flat=True, antialias=True, engine=engine).uav(*pose)
    far = slice(0, CAM.height_px // 2)  # upper half: each pixel covers many board squares
    assert plain[far].std() > 40
    assert smooth[far].std() < 12
    assert abs(smooth[far].mean() - 127.5) < 10


def test_world_point_projects_where_it_is_rendered(engine):
    # A 1-px-scale marker: render it and find it at the projected pixel.
    world = textured_world(smooth=True)
    world.earth_rgb[:] = 0
    uv = np.round(world.to_pixel(np.array([[-10.0, 60.0]]))).astype(int)[0]
    world.earth_rgb[uv[1] - 4 : uv[1] + 5, uv[0] - 4 : uv[0] + 5] = 255
    marker = world.to_world(uv.astype(float))
    position, heading, tilt = np.array([0.0, 0.0, 120.0]), -20.0, 30.0
    img, _ = Renderer(world, CAM, flat=True, engine=engine).uav(position, heading, tilt)
    expected, _ = G.project(np.array([[marker[0], marker[1], 0.0]]), position, G.rotation_wc(heading, tilt), CAM.k)
    ys, xs = np.nonzero(img[..., 0] > 100)
    weights = img[ys, xs, 0].astype(float)
    found = np.array([np.average(xs, weights=weights), np.average(ys, weights=weights)])
    np.testing.assert_allclose(found, expected[0], atol=0.75)


def test_roof_parallax_matches_pinhole(engine):
    # A roof of height h at horizontal offset appears where the pinhole model
    # puts (X, Y, h), not where its footprint (X, Y, 0) would project.
    h = 40.0
    box = (30.0, 50.0, 10.0, 30.0, h)
    world = textured_world(smooth=True, buildings=[box])
    position, heading, tilt = np.array([0.0, 0.0, 150.0]), 0.0, 0.0
    img, _ = Renderer(world, CAM, engine=engine).uav(position, heading, tilt)
    red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    ys, xs = np.nonzero(red)
    centre = np.array([0.5 * (box[0] + box[1]), 0.5 * (box[2] + box[3])])
    roof, _ = G.project(np.array([[*centre, h]]), position, G.rotation_wc(heading, tilt), CAM.k)
    foot, _ = G.project(np.array([[*centre, 0.0]]), position, G.rotation_wc(heading, tilt), CAM.k)
    found = np.array([xs.mean(), ys.mean()])
    # The roof is the visible top face: its centroid is the roof centre's projection.
    np.testing.assert_allclose(found, roof[0], atol=1.0)
    assert np.linalg.norm(roof[0] - foot[0]) > 5.0  # the displacement is real, not sub-pixel
    # Its apparent size scales with 1/(z − h).
    width_px = xs.max() - xs.min() + 1
    assert abs(width_px - 20.0 * CAM.k[0, 0] / (150.0 - h)) <= 2.0


def test_building_hides_what_lies_behind_it(engine):
    world = textured_world(smooth=True, buildings=[(-10.0, 10.0, 60.0, 80.0, 60.0)])
    world.earth_rgb[world.to_pixel(np.array([[0.0, 100.0]])).astype(int)[0][1] - 10 :, :][:0] = 0
    position, heading, tilt = np.array([0.0, 0.0, 150.0]), 0.0, 35.0
    r = Renderer(world, CAM, engine=engine)
    u, v, wall = r.uav_coords(position, heading, tilt)
    hit_y = world.to_world(np.stack([u, v], -1))[..., 1]
    # No pixel sees the ground strip right behind the building (occluded).
    behind = (hit_y > 80.5) & (hit_y < 90.0)
    col = CAM.width_px // 2
    assert not behind[:, col].any()
    assert (wall[:, col] > 0).any()  # the south wall faces the camera


def test_satellite_is_a_crop_of_the_map(engine):
    world = textured_world()
    r = Renderer(world, CAM, antialias=True, engine=engine)
    # Centre on a pixel corner, side = 200 px at 0.5 m, 100 output px: each
    # output pixel is a 2×2 block average of the raster.
    c = world.to_world(np.array([799.5, 799.5]))
    sat, ok = r.satellite(c, 100.0, 100)
    ref = cv2.resize(world.map_rgb[700:900, 700:900], (100, 100), interpolation=cv2.INTER_AREA).astype(float)
    err = np.abs(sat - ref).mean()
    shifted = np.abs(sat[:, 1:] - ref[:, :-1]).mean()  # one output pixel off
    assert ok and err < 10.0 and err < 0.7 * shifted
    # (Gaussian pyramid vs box filter: close, not equal.)
    # At native resolution it is the exact crop.
    sat1, _ = Renderer(world, CAM, antialias=False, engine=engine).satellite(c, 100.0, 200)
    np.testing.assert_array_equal(sat1, world.map_rgb[700:900, 700:900])


def test_satellite_is_north_up(engine):
    world = textured_world(smooth=True)
    world.map_rgb[:] = 0
    uv = np.round(world.to_pixel(np.array([[0.0, 50.0]]))).astype(int)[0]  # 50 m north of centre
    world.map_rgb[uv[1] - 3 : uv[1] + 4, uv[0] - 3 : uv[0] + 4] = 255
    sat, _ = Renderer(world, CAM, engine=engine).satellite(np.array([0.0, 0.0]), 200.0, 100)
    ys, xs = np.nonzero(sat[..., 0] > 60)
    assert abs(xs.mean() - 49.5) < 1.0 and abs(ys.mean() - 24.5) < 1.0


@pytest.mark.parametrize("k", [1, 2, 3])
def test_rotation_augmentation_equals_rendering_a_rotated_world(k, engine):
    """Rotating the world by k·90° CCW about g: the same UAV image comes from the rotated labels (DESIGN §2)."""
    world = textured_world(size_px=1600)
    position, heading, tilt = np.array([30.0, -45.0, 140.0]), 37.0, 30.0
    g = G.ground_point(position, heading, tilt)
    # Move the world so that g is its centre, then rotate the raster about it.
    world.x0_m, world.y0_m = world.x0_m + g[0], world.y0_m + g[1]
    rotated = textured_world(size_px=1600)
    rotated.x0_m, rotated.y0_m = world.x0_m, world.y0_m
    rotated.earth_rgb = np.ascontiguousarray(np.rot90(world.earth_rgb, k))
    rotated.map_rgb = np.ascontiguousarray(np.rot90(world.map_rgb, k))
    cam = Camera(60.0, 96, 96)
    img, _ = Renderer(world, cam, flat=True, engine=engine).uav(position, heading, tilt)
    sat, _ = Renderer(world, cam, flat=True, engine=engine).satellite(g, 200.0, 96)
    rel = G.relative_position(position[2], heading, tilt)
    rel2, heading2 = G.rotate_labels(rel[:2], heading, k)
    img2, _ = Renderer(rotated, cam, flat=True, engine=engine).uav(np.array([g[0] + rel2[0], g[1] + rel2[1], position[2]]), heading2, tilt)
    sat2, _ = Renderer(rotated, cam, flat=True, engine=engine).satellite(g, 200.0, 96)
    assert np.abs(img.astype(int) - img2.astype(int)).mean() < 1.0
    assert np.abs(np.rot90(sat, k).astype(int) - sat2.astype(int)).mean() < 1.0


def test_mirror_augmentation_equals_rendering_a_mirrored_world(engine):
    """Mirroring the world about the north-south line through g: the mirrored labels' camera sees the mirrored UAV image."""
    world = textured_world(size_px=1600)
    position, heading, tilt = np.array([30.0, -45.0, 140.0]), 37.0, 30.0
    g = G.ground_point(position, heading, tilt)
    world.x0_m, world.y0_m = world.x0_m + g[0], world.y0_m + g[1]  # g at the raster's centre, the mirror's axis
    mirrored = textured_world(size_px=1600)
    mirrored.x0_m, mirrored.y0_m = world.x0_m, world.y0_m
    mirrored.earth_rgb = np.ascontiguousarray(np.fliplr(world.earth_rgb))
    mirrored.map_rgb = np.ascontiguousarray(np.fliplr(world.map_rgb))
    cam = Camera(60.0, 96, 96)
    img, _ = Renderer(world, cam, flat=True, engine=engine).uav(position, heading, tilt)
    sat, _ = Renderer(world, cam, flat=True, engine=engine).satellite(g, 200.0, 96)
    rel = G.relative_position(position[2], heading, tilt)
    rel2, heading2 = G.mirror_labels(rel[:2], heading)
    img2, _ = Renderer(mirrored, cam, flat=True, engine=engine).uav(np.array([g[0] + rel2[0], g[1] + rel2[1], position[2]]), heading2, tilt)
    sat2, _ = Renderer(mirrored, cam, flat=True, engine=engine).satellite(g, 200.0, 96)
    assert np.abs(np.fliplr(img).astype(int) - img2.astype(int)).mean() < 1.0
    assert np.abs(np.fliplr(sat).astype(int) - sat2.astype(int)).mean() < 1.0
    assert np.abs(img.astype(int) - img2.astype(int)).mean() > 5.0  # the test can tell a mirror from none


def test_no_data_is_reported(engine):
    world = textured_world()
    world.valid = np.ones(world.shape, bool)
    world.valid[:, :200] = False  # a no-data strip along the west edge
    r = Renderer(world, CAM, engine=engine)
    _, ok = r.uav((0.0, 0.0, 120.0), 0.0, 0.0)
    assert ok
    _, ok = r.uav((-250.0, 0.0, 120.0), -90.0, 30.0)
    assert not ok
    _, ok = r.satellite(np.array([-300.0, 0.0]), 200.0, 64)
    assert not ok


def test_texture_pyramid_levels_halve():
    t = Texture(np.zeros((100, 64, 3), np.uint8))
    assert [lv.shape[:2] for lv in t.levels[:3]] == [(100, 64), (50, 32), (25, 16)]


def test_the_two_engines_render_the_same_views():
    """The compiled engine is the numpy reference's algorithm: same views, same looks, up to building edges."""
    rng = np.random.default_rng(3)
    boxes = [(x, x + rng.uniform(8, 30), y, y + rng.uniform(8, 30), rng.uniform(5, 45)) for x, y in rng.uniform(-150, 130, (25, 2))]
    world = textured_world(buildings=boxes)
    ref, fast = Renderer(world, CAM, engine="numpy"), Renderer(world, CAM, engine="numba")
    for position, heading, tilt in (((0.0, 0.0, 140.0), 20.0, 35.0), ((-40.0, 25.0, 110.0), -120.0, 10.0), ((30.0, -30.0, 180.0), 170.0, 44.0)):
        a, b = ref.uav(position, heading, tilt)[0].astype(float), fast.uav(position, heading, tilt)[0].astype(float)
        diff = np.abs(a - b)
        assert diff.mean() < 1.0 and (diff > 8).mean() < 0.03, (diff.mean(), (diff > 8).mean())
        ua, va, _ = ref.uav_coords(np.array(position), heading, tilt)
        ub, vb, _ = fast.uav_coords(np.array(position), heading, tilt)
        assert np.median(np.hypot(ua - ub, va - vb)) < 0.05  # the hit points agree to a twentieth of a raster pixel
    sa, sb = ref.satellite(np.array([5.0, -8.0]), 200.0, 96)[0].astype(float), fast.satellite(np.array([5.0, -8.0]), 200.0, 96)[0].astype(float)
    assert np.abs(sa - sb).max() <= 2.0


def test_rays_start_at_the_views_top_without_changing_a_hit():
    """The numba engine starts each ray at the DSM maximum under the view (not the world's tallest roof): the same hits."""
    from xview.sim import render as R
    from xview.sim.render_kernels import march

    # A 60 m tower far outside the view, low houses inside it.
    houses = [(-40.0, -25.0, 40.0, 55.0, 8.0), (10.0, 30.0, 60.0, 75.0, 12.0), (-5.0, 5.0, 20.0, 30.0, 6.0)]
    world = textured_world(buildings=[*houses, (-190.0, -170.0, -190.0, -170.0, 60.0)])
    r = Renderer(world, CAM)
    position, heading, tilt = np.array([0.0, -30.0, 120.0]), 10.0, 30.0
    r_wc = G.rotation_wc(heading, tilt)
    top = r._view_top(position, G.pixel_rays(_corners(CAM), r_wc, CAM.k))
    assert 12.0 <= top < 60.0  # the houses bound the view, the tower does not
    bounds, shifts = r._block_bounds
    w = world
    args = (CAM.height_px, CAM.width_px, *r._dsm_packed, bounds, shifts, w.x0_m, w.y0_m, w.gsd_m)
    rest = (R._COARSE_STEP_M, R._FINE_STEPS, R._WALL_DEPTH_M)
    u_top, v_top, wall_top = march(position, r_wc, CAM.k, *args, top, *rest)
    u_max, v_max, wall_max = march(position, r_wc, CAM.k, *args, r.h_max, *rest)
    miss = np.hypot(u_top - u_max, v_top - v_max)
    assert np.percentile(miss, 99.5) < 0.05 and ((wall_top > 0) == (wall_max > 0)).mean() > 0.995
    assert (wall_top > 0).any()  # the view does see walls


def test_satellite_grid_is_the_per_pixel_filter():
    """A north-up crop has one footprint everywhere: the numba engine's two-level remap equals its per-pixel filter."""
    world = textured_world()
    r = Renderer(world, CAM)
    for side_m, size in ((200.0, 96), (150.0, 40), (48.0, 96)):  # level 2.06 and 2.9 (trilinear), and magnified
        u, v = r.satellite_axes(np.array([5.0, -8.0]), side_m, size)
        grid = r.map.sample_grid(u, v)
        per_pixel = r.map.sample(*np.meshgrid(u, v))
        assert grid.shape == (size, size, 4)
        assert np.abs(grid - per_pixel).max() <= 1.0  # cv2.remap rounds each level to a grey level


def test_unknown_engine_is_refused():
    with pytest.raises(ValueError, match="render.engine"):
        Renderer(textured_world(size_px=64), CAM, engine="cuda")


@pytest.mark.parametrize("shift", [0, 1, 3, 5])
def test_block_maxima_are_the_maxima_of_each_block(shift):
    """The pooled block maxima equal a direct maximum over each 2**shift square, the border replicated to whole squares."""
    from xview.sim.render_kernels import block_bounds, block_maxima

    rng = np.random.default_rng(shift)
    dsm = rng.uniform(0, 50, (101, 77)).astype(np.float32)
    b = 1 << shift
    bh, bw = -(-101 // b), -(-77 // b)
    padded = np.pad(dsm, ((0, bh * b - 101), (0, bw * b - 77)), mode="edge")
    direct = padded.reshape(bh, b, bw, b).max(axis=(1, 3))
    np.testing.assert_array_equal(block_maxima(dsm, shift), direct)
    # ... and each bound is the maximum of its block and the 8 around it.
    bounds = block_bounds(dsm, shift)
    i, j = bh // 2, bw // 2
    assert bounds[i, j] == direct[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2].max()


@pytest.mark.parametrize("gsd_m", [0.5, 0.1])  # a fine step (0.5 m) is one raster pixel, then five
def test_march_finds_the_first_crossing_of_the_dsm(gsd_m):
    """Each ray's hit is where it first goes under the nearest-sampled DSM: a dense walk along the ray finds the same point."""
    rng = np.random.default_rng(5)
    boxes = [(x, x + rng.uniform(4, 25), y, y + rng.uniform(4, 25), rng.uniform(3, 40)) for x, y in rng.uniform(-120, 100, (40, 2))]
    world = textured_world(size_px=1600 if gsd_m >= 0.5 else 3000, gsd_m=gsd_m, buildings=boxes)  # 800 m, or the buildings and 300 m
    cam = Camera(60.0, 32, 24) if gsd_m >= 0.5 else Camera(60.0, 12, 10)
    r = Renderer(world, cam)
    position, heading, tilt = np.array([-10.0, -60.0, 130.0]), 25.0, 38.0
    u, v, wall = r.uav_coords(position, heading, tilt)
    rays = G.pixel_rays(cam.pixel_grid, G.rotation_wc(heading, tilt), cam.k).reshape(-1, 3)
    t_top, t_gnd = (r.h_max - position[2]) / rays[:, 2], -position[2] / rays[:, 2]
    # Dense samples from the tallest roof to the ground, at most 1/200 of a raster pixel apart horizontally.
    n = int(np.ceil(((t_gnd - t_top) * np.abs(rays[:, :2]).sum(1)).max() / gsd_m * 200)) + 1
    miss, same_wall = [], []
    chunks = max(1, len(rays) // 16)
    for d, u_hit, v_hit, w_hit in zip(np.array_split(rays, chunks), *(np.array_split(a.ravel(), chunks) for a in (u, v, wall))):
        t = np.linspace((r.h_max - position[2]) / d[:, 2], -position[2] / d[:, 2], n, axis=1)
        z = position[2] + t * d[:, 2:3]
        uv = [(position[i] + t * d[:, i : i + 1] - origin) * sign / world.gsd_m for i, origin, sign in ((0, world.x0_m, 1.0), (1, world.y0_m, -1.0))]
        assert (np.diff(uv[0], axis=1) ** 2 + np.diff(uv[1], axis=1) ** 2).max() < (1 / 200) ** 2
        rows, cols = (np.clip(np.floor(a).astype(int), 0, n_px - 1) for a, n_px in ((uv[1], world.dsm_m.shape[0]), (uv[0], world.dsm_m.shape[1])))
        top = world.dsm_m[rows, cols]
        under = z <= top
        at = (np.arange(len(d)), np.where(under.any(1), under.argmax(1), t.shape[1] - 1))
        miss.append(np.hypot(uv[0][at] - 0.5 - u_hit, uv[1][at] - 0.5 - v_hit))  # pixel centres at integers there
        same_wall.append((w_hit > 0) == (top[at] - z[at] > 0.5))
    miss = np.concatenate(miss)
    assert np.percentile(miss, 99) < 0.006, np.percentile(miss, 99)  # bisecting to 1/64 of a step (the reference) misses by up to 0.016
    assert np.concatenate(same_wall).mean() > 0.99
    assert (wall > 0).any() and (wall == 0).any()


def test_a_dsm_in_whole_centimetres_marches_as_uint16_with_the_same_hits():
    """A DSM read from its PNG (whole cm) is marched as uint16 (half the memory): the hits are the float32 DSM's, to the bit."""
    from xview.sim import render as R
    from xview.sim.render_kernels import march

    boxes = [(-40.0, -20.0, 10.0, 35.0, 12.34), (5.0, 30.0, -30.0, -5.0, 27.5), (-10.0, 0.0, -60.0, -40.0, 41.07)]
    r = Renderer(textured_world(buildings=boxes), CAM)
    packed, scale = r._dsm_packed
    assert packed.dtype == np.uint16 and scale == np.float32(0.01)
    fractional = Renderer(textured_world(buildings=[(-40.0, -20.0, 10.0, 35.0, 12.345678)]), CAM)
    assert fractional._dsm_packed[0].dtype == np.float32  # not whole cm: kept as it is
    position, heading, tilt = np.array([0.0, -70.0, 120.0]), 15.0, 35.0
    r_wc = G.rotation_wc(heading, tilt)
    top = r._view_top(position, G.pixel_rays(_corners(CAM), r_wc, CAM.k))
    bounds, shifts = r._block_bounds
    w = r.world
    rest = (bounds, shifts, w.x0_m, w.y0_m, w.gsd_m, top, R._COARSE_STEP_M, R._FINE_STEPS, R._WALL_DEPTH_M)
    as_uint16 = march(position, r_wc, CAM.k, CAM.height_px, CAM.width_px, packed, scale, *rest)
    as_float = march(position, r_wc, CAM.k, CAM.height_px, CAM.width_px, r.dsm, 1.0, *rest)
    for a, b in zip(as_uint16, as_float):
        np.testing.assert_array_equal(a, b)
    assert (as_uint16[2] > 0).any()


def test_the_crossing_walks_every_pixel_of_a_long_step():
    """A fine step over many raster pixels (a world finer than 0.5 m a pixel) is walked to its end: a wall 10 pixels on is met on its side."""
    from xview.sim.render_kernels import _crossing

    dsm = np.zeros((50, 50), np.float32)
    dsm[5, 14] = 10.0
    # The ray enters at raster (4.5, 5.5), one pixel a unit of t along u, and sinks one metre a unit from 10.5 m.
    t, top = _crossing(dsm, np.float32(1.0), 0.0, 10.0, 10.0, 10.5, -1.0, 4.5, 5.5, 1.0, 1e-4)
    assert t == pytest.approx(9.5) and top == 10.0  # the side of pixel 14, where the ray enters it at 1 m
    t, top = _crossing(dsm, np.float32(1.0), 0.0, 10.0, 10.0, 19.8, -1.0, 4.5, 5.5, 1.0, 1e-4)
    assert t == pytest.approx(9.8) and top == 10.0  # higher up, through its top (z = 10 at t = 9.8)
