"""Geometry identities (DESIGN §1–3)."""

import numpy as np
import pytest
import torch

from xview import geometry as G

RNG = np.random.default_rng(0)


def test_rotation_matches_spec_axes():
    r = G.rotation_wc(0.0, 0.0)
    np.testing.assert_allclose(r, np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    th = 30.0
    r = G.rotation_wc(0.0, th)
    c, s = np.cos(np.radians(th)), np.sin(np.radians(th))
    np.testing.assert_allclose(r[:, 2], [0, s, -c], atol=1e-12)
    np.testing.assert_allclose(r[:, 1], [0, -c, -s], atol=1e-12)


@pytest.mark.parametrize("heading,tilt", [(0, 0), (90, 20), (-135, 45), (179.9, 10), (-180, 33)])
def test_optical_axis_is_third_column(heading, tilt):
    np.testing.assert_allclose(G.rotation_wc(heading, tilt)[:, 2], G.optical_axis(heading, tilt), atol=1e-12)


def test_heading_east_looks_east():
    # ψ = 90 (east), θ > 0: the optical axis leans east, image up is east.
    d = G.optical_axis(90.0, 30.0)
    assert d[0] > 0.4 and abs(d[1]) < 1e-12
    up_in_image = -G.rotation_wc(90.0, 0.0)[:, 1]  # −y_c
    np.testing.assert_allclose(up_in_image, [1, 0, 0], atol=1e-12)


def test_rotations_are_orthonormal_and_invertible():
    psi = RNG.uniform(-180, 180, 200)
    th = RNG.uniform(0.5, 45, 200)
    phi = RNG.uniform(-30, 30, 200)
    r = G.rotation_wc(psi, th, phi)
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    psi2, th2, phi2 = G.heading_tilt_roll(r)
    np.testing.assert_allclose(G.angle_diff_deg(psi2, psi), 0, atol=1e-8)
    np.testing.assert_allclose(th2, th, atol=1e-8)
    np.testing.assert_allclose(G.angle_diff_deg(phi2, phi), 0, atol=1e-8)
    # One pose at a time (the renderer's path) gives the same matrices, to the bit.
    for i in range(0, 200, 17):
        np.testing.assert_array_equal(G.rotation_wc(float(psi[i]), float(th[i]), float(phi[i])), r[i])
    psi0, th0, phi0 = G.heading_tilt_roll(G.rotation_wc(123.0, 0.0))
    assert abs(psi0 - 123.0) < 1e-8 and abs(th0) < 1e-6 and phi0 == 0


def test_the_roll_free_fit_inverts_rotation_wc_and_keeps_the_heading_near_nadir():
    for psi, th in zip(RNG.uniform(-180, 180, 50), RNG.uniform(0, 60, 50)):
        got = G.heading_tilt_fit(G.rotation_wc(psi, th))
        assert abs(G.angle_diff_deg(got[0], psi)) < 1e-6 and abs(got[1] - th) < 1e-6
    # 0.2° of tilt and a 0.3° rotation error about the axis (an estimate's): the optical axis's heading swings, the fit's does not
    noise = G.rotation_wc(0.0, 0.3) @ G.rotation_wc(0.0, 0.0).T  # a small rotation about the world x axis
    r = noise @ G.rotation_wc(70.0, 0.2)
    axis_heading = G.heading_tilt_roll(r)[0]
    fit_heading, fit_tilt = G.heading_tilt_fit(r)
    assert abs(G.angle_diff_deg(axis_heading, 70.0)) > 30.0
    assert abs(G.angle_diff_deg(fit_heading, 70.0)) < 1.0 and fit_tilt < 0.6


def test_project_then_backproject_is_identity():
    k = G.intrinsics(60.0, 224, 160)
    for _ in range(20):
        pos = np.array([RNG.uniform(-500, 500), RNG.uniform(-500, 500), RNG.uniform(100, 200)])
        r = G.rotation_wc(RNG.uniform(-180, 180), RNG.uniform(0, 45))
        px = np.column_stack([RNG.uniform(0, 224, 50), RNG.uniform(0, 160, 50)])
        ground = G.backproject_to_ground(px, pos, r, k)
        np.testing.assert_allclose(ground[:, 2], 0.0, atol=1e-9)
        back, depth = G.project(ground, pos, r, k)
        assert (depth > 0).all()
        np.testing.assert_allclose(back, px, atol=1e-8)


def test_image_centre_hits_the_ground_point():
    k = G.intrinsics(60.0, 225, 225)  # odd size: the centre is a pixel centre
    pos = np.array([10.0, -20.0, 150.0])
    psi, th = 37.0, 25.0
    hit = G.backproject_to_ground(np.array([[112.0, 112.0]]), pos, G.rotation_wc(psi, th), k)[0]
    np.testing.assert_allclose(hit[:2], G.ground_point(pos, psi, th), atol=1e-9)
    rel = G.relative_position(pos[2], psi, th)
    np.testing.assert_allclose(pos[:2] - hit[:2], rel[:2], atol=1e-9)


def test_homography_agrees_with_projection():
    k = G.intrinsics(60.0, 200, 200)
    pos = np.array([3.0, 4.0, 120.0])
    r = G.rotation_wc(-60.0, 40.0)
    h = G.homography_ground_to_image(pos, r, k)
    pts = np.column_stack([RNG.uniform(-50, 50, 30), RNG.uniform(-50, 50, 30), np.zeros(30)])
    uvw = np.column_stack([pts[:, :2], np.ones(30)]) @ h.T
    np.testing.assert_allclose(uvw[:, :2] / uvw[:, 2:], G.project(pts, pos, r, k)[0], atol=1e-8)


def test_intrinsics_fov():
    k = G.intrinsics(60.0, 224, 224)
    assert np.isclose(np.degrees(2 * np.arctan(112 / k[0, 0])), 60.0)
    assert np.isclose(G.vfov_deg(60.0, 224, 112), np.degrees(2 * np.arctan(np.tan(np.radians(30)) / 2)))
    with pytest.raises(ValueError, match="hfov_deg"):
        G.intrinsics(180.0, 10, 10)


def test_view_margin_is_the_far_corner():
    m = G.view_margin_m(60.0, 224, 224, 200.0, 45.0)
    # The centre column's far edge is 200·tan(75°) ≈ 746 m; corners reach farther.
    assert 746.0 < m < 1000.0
    with pytest.raises(ValueError, match="horizon"):
        G.view_margin_m(60.0, 224, 224, 200.0, 60.0)


def test_raster_world_round_trip_and_convention():
    gsd, x0, y0 = 0.5, 100.0, 900.0
    np.testing.assert_allclose(G.pixel_to_world(np.array([0.0, 0.0]), gsd, x0, y0), [100.25, 899.75])
    uv = RNG.uniform(0, 1000, (40, 2))
    np.testing.assert_allclose(G.world_to_pixel(G.pixel_to_world(uv, gsd, x0, y0), gsd, x0, y0), uv, atol=1e-9)


def test_label_range_and_sign():
    z = RNG.uniform(100, 200, 1000)
    psi = RNG.uniform(-180, 180, 1000)
    th = RNG.uniform(0, 45, 1000)
    r = G.relative_position(z, psi, th)
    assert np.abs(r[:, :2]).max() <= 200.0 + 1e-9
    # Heading north, tilted: the UAV is south of the ground point.
    assert G.relative_position(np.array(150.0), np.array(0.0), np.array(30.0))[1] < 0


def test_relative_position_torch_matches_numpy():
    z, psi, th = np.array([120.0, 180.0]), np.array([-170.0, 45.0]), np.array([10.0, 44.0])
    rt = G.relative_position(torch.tensor(z), torch.tensor(psi), torch.tensor(th)).numpy()
    np.testing.assert_allclose(rt, G.relative_position(z, psi, th), atol=1e-9)


def test_look_point_offset_is_the_crop_jitter():
    """A crop centred on the look point has offset 0; one shifted by −j from it (the centre j behind the look point) has offset j; torch agrees."""
    z, psi, th = RNG.uniform(100, 200, 50), RNG.uniform(-180, 180, 50), RNG.uniform(0, 45, 50)
    centred = G.relative_position(z, psi, th)  # the label of a crop centred on the look point
    np.testing.assert_allclose(G.look_point_offset(centred, psi, th), 0.0, atol=1e-9)
    jitter = RNG.uniform(-30, 30, (50, 2))
    shifted = centred + np.column_stack([jitter, np.zeros(50)])  # the crop centre moved by −jitter: the UAV is jitter further from it
    np.testing.assert_allclose(G.look_point_offset(shifted, psi, th), jitter, atol=1e-9)
    # The world-frame identity: centre + offset is the ground point of the pose.
    centre = RNG.uniform(-100, 100, (50, 2))
    position = np.column_stack([centre + shifted[:, :2], z])
    np.testing.assert_allclose(centre + G.look_point_offset(shifted, psi, th), G.ground_point(position, psi, th), atol=1e-9)
    t = G.look_point_offset(torch.tensor(shifted), torch.tensor(psi), torch.tensor(th)).numpy()
    np.testing.assert_allclose(t, jitter, atol=1e-9)


@pytest.mark.parametrize("num_cells", [4, 16, 64, 256])
def test_cell_round_trip_including_edges(num_cells):
    n = G.cells_per_side(num_cells)
    idx = np.arange(num_cells)
    centres = G.cell_center(idx, num_cells)
    np.testing.assert_array_equal(G.cell_index(centres, num_cells), idx)
    w = 400.0 / n
    # Points just inside every cell's corners map to that cell.
    for dx, dy in [(-0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (0.5, -0.5)]:
        pts = centres + np.array([dx, dy]) * (w - 1e-6)
        np.testing.assert_array_equal(G.cell_index(pts, num_cells), idx)
    # The outer edges of the square belong to the border cells.
    corners = np.array([[-200.0, 200.0], [200.0, 200.0], [-200.0, -200.0], [200.0, -200.0]])
    np.testing.assert_array_equal(G.cell_index(corners, num_cells), [0, n - 1, n * (n - 1), n * n - 1])


def test_cell_layout_row0_is_north():
    # 8×8 paper grid: the north-west corner is cell 0, east grows the column.
    assert G.cell_index(np.array([[-190.0, 190.0]]), 64)[0] == 0
    assert G.cell_index(np.array([[-140.0, 190.0]]), 64)[0] == 1
    assert G.cell_index(np.array([[-190.0, 140.0]]), 64)[0] == 8
    np.testing.assert_allclose(G.cell_center(np.array([0]), 64)[0], [-175.0, 175.0])


def test_cell_torch_matches_numpy():
    pts = RNG.uniform(-200, 200, (100, 2))
    np.testing.assert_array_equal(G.cell_index(torch.tensor(pts), 64).numpy(), G.cell_index(pts, 64))
    np.testing.assert_allclose(G.cell_center(torch.arange(64), 64).numpy(), G.cell_centers(64))


@pytest.mark.parametrize("bad", [0, 3, 8, 15, 1, -4])
def test_num_cells_must_be_square(bad):
    with pytest.raises(ValueError, match="num_cells"):
        G.cells_per_side(bad)


def test_cell_index_rejects_points_outside():
    with pytest.raises(ValueError, match="outside"):
        G.cell_index(np.array([[0.0, 250.0]]), 64)


def test_wrap_and_diff_across_the_seam():
    np.testing.assert_allclose(G.wrap_deg(np.array([180.0, -180.0, 190.0, -190.0, 540.0])), [-180, -180, -170, 170, -180])
    assert np.isclose(G.angle_diff_deg(179.0, -179.0), -2.0)
    assert np.isclose(G.angle_diff_deg(-179.0, 179.0), 2.0)
    t = G.angle_diff_deg(torch.tensor([179.0]), torch.tensor([-179.0]))
    assert torch.allclose(t, torch.tensor([-2.0]))


def test_circular_mean():
    m = G.circular_mean_deg(np.array([170.0, -170.0]))
    assert abs(abs(m) - 180.0) < 1e-9
    assert np.isclose(
        G.circular_mean_deg(np.array([10.0, 30.0]), np.array([3.0, 1.0])),
        np.degrees(np.arctan2(3 * np.sin(np.radians(10)) + np.sin(np.radians(30)), 3 * np.cos(np.radians(10)) + np.cos(np.radians(30)))),
    )
    assert np.isclose(G.circular_mean_deg(np.array([-90.0, 0.0])), -45.0)


@pytest.mark.parametrize("k", [0, 1, 2, 3, 5, -1])
def test_rotate_labels_matches_rot90_of_a_vector(k):
    # A satellite image with one marked pixel east-north of the centre: after
    # np.rot90 the pixel's offset is the rotated label.
    n = 101
    img = np.zeros((n, n))
    rel = np.array([20.0, 35.0])  # metres = pixels here; east, north
    img[50 - 35, 50 + 20] = 1
    rot = np.rot90(img, k)
    v, u = np.argwhere(rot == 1)[0]
    expected = np.array([u - 50.0, 50.0 - v])
    got, psi = G.rotate_labels(rel, np.array(10.0), k)
    np.testing.assert_allclose(got, expected)
    assert np.isclose(psi, G.wrap_deg(10.0 - 90.0 * k))


def test_rotate_labels_keeps_label_consistency():
    z = RNG.uniform(100, 200, 300)
    psi = RNG.uniform(-180, 180, 300)
    th = RNG.uniform(0, 45, 300)
    r = G.relative_position(z, psi, th)
    for k in range(4):
        r2, psi2 = G.rotate_labels(r[:, :2], psi, k)
        np.testing.assert_allclose(r2, G.relative_position(z, psi2, th)[:, :2], atol=1e-9)


def test_raster_matrix_agrees_with_pixel_to_world():
    gsd, x0, y0 = 0.5, 100.0, 900.0
    uv = RNG.uniform(0, 1000, (20, 2))
    xy = (np.column_stack([uv, np.ones(20)]) @ G.raster_to_world_matrix(gsd, x0, y0).T)[:, :2]
    np.testing.assert_allclose(xy, G.pixel_to_world(uv, gsd, x0, y0), atol=1e-9)
    assert np.isclose(G.label_reach_m(200.0, 45.0), 200.0)
