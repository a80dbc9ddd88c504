"""The flight camera's effects, each tested as an identity or a measured property."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xview import geometry as G
from xview.errors import ConfigError
from xview.sim.camera_effects import (
    CameraEffects,
    blur_length_px,
    distort_points,
    distortion_maps,
    exposure_gains,
    jpeg,
    jpeg_bytes,
    motion_blur,
    sensor_noise,
    undistort_points,
    undistortion_maps,
    vignette,
)

K = G.intrinsics(60.0, 256, 256)


def moving(speed_mps: float = 40.0, turn_dps: float = 0.0):
    """A camera flying east at ``speed_mps`` over flat ground, 100 m up, 20° tilted, turning at ``turn_dps``."""
    return lambda t: (np.array([speed_mps * t, 0.0, 100.0]), 90.0 + turn_dps * t, 20.0)


@pytest.mark.parametrize(("speed", "turn"), [(40.0, 0.0), (0.0, 80.0), (25.0, 40.0)])
def test_the_blur_of_a_point_is_as_long_as_its_projected_motion_over_the_exposure(speed, turn):
    frame = np.zeros((256, 256, 3), np.float32)
    frame[150:152, 100:102] = 255.0  # a bright point of 2 x 2 px
    pose = moving(speed, turn)
    blurred = motion_blur(frame, K, pose, 1.0, 0.1, 64)
    w = blurred[..., 0]
    ys, xs = np.mgrid[:256, :256]
    pts = np.stack([xs[w > 0], ys[w > 0]], -1).astype(float)
    cov = np.cov(pts.T, aweights=w[w > 0])
    streak = math.sqrt(12.0 * (np.linalg.eigvalsh(cov)[-1] - 0.25))  # a uniform streak of length L has variance L²/12 along it (less the point's own)
    expected = blur_length_px(K, pose, 1.0, 0.1, (100.5, 150.5))
    assert expected > 5.0
    assert abs(streak - expected) < 0.1 * expected + 0.5, (streak, expected)
    assert abs(blurred.sum() - frame.sum()) / frame.sum() < 0.02  # blur moves light, it makes none


def test_a_still_camera_is_not_blurred():
    frame = np.random.default_rng(0).uniform(0, 255, (256, 256, 3)).astype(np.float32)
    np.testing.assert_allclose(motion_blur(frame, K, moving(0.0, 0.0), 1.0, 0.05, 8), frame, atol=1e-3)


def test_the_lens_distortion_round_trips_and_its_maps_put_each_ideal_pixel_where_the_lens_does():
    d = (-0.12, 0.03)
    pts = np.random.default_rng(1).uniform(0, 255, (200, 2))
    np.testing.assert_allclose(undistort_points(distort_points(pts, K, d), K, d), pts, atol=1e-6)
    assert np.abs(distort_points(pts, K, d) - pts).max() > 3.0  # barrel: the corners move by pixels
    mx, my = distortion_maps(K, 256, 256, d)
    for r, c in ((30, 40), (180, 200), (5, 250)):  # the ideal pixel a map names goes, through the lens, to that pixel of the distorted frame
        np.testing.assert_allclose(distort_points(np.array([[mx[r, c], my[r, c]]], float), K, d)[0], [c, r], atol=1e-3)
    np.testing.assert_allclose([mx[128, 128], my[128, 128]], [128.0, 128.0], atol=0.6)  # the centre stays


def test_undistorting_a_filmed_frame_gives_back_the_ideal_one():
    import cv2

    from xview.fusion.flight import undistorted

    d = (-0.08, 0.01)  # flight=realistic's lens
    u, v = np.meshgrid(np.arange(256.0), np.arange(256.0))
    ideal = (127.5 + 60.0 * np.sin(u / 9.0) * np.cos(v / 13.0))[..., None].repeat(3, -1).astype(np.uint8)  # smooth: interpolation errs little
    filmed = cv2.remap(ideal, *distortion_maps(K, 256, 256, d), cv2.INTER_LINEAR)
    mx, my = undistortion_maps(K, 256, 256, d)
    for r, c in ((30, 40), (180, 200), (250, 5)):  # each ideal pixel is read where the lens put it
        np.testing.assert_allclose([mx[r, c], my[r, c]], distort_points(np.array([[c, r]], float), K, d)[0], atol=1e-4)
    (back,) = undistorted([filmed], K, {"width_px": 256, "height_px": 256}, d)
    inner = np.s_[20:-20, 20:-20]
    assert np.abs(back[inner].astype(float) - ideal[inner]).mean() < 1.0 < np.abs(filmed[inner].astype(float) - ideal[inner]).mean()


def test_the_auto_exposure_follows_a_step_in_brightness_with_its_time_constant():
    means = np.r_[np.full(100, 100.0), np.full(200, 50.0)]  # the scene halves in brightness at frame 100
    gains = exposure_gains(means, rate_hz=20.0, time_constant_s=1.0, target=100.0)
    assert gains[99] == pytest.approx(1.0)
    assert gains[120] == pytest.approx(1.0 + (2.0 - 1.0) * (1 - math.exp(-1.0)), rel=0.03)  # 63 % of the way after tau = 1 s
    assert gains[-1] == pytest.approx(2.0, rel=1e-3)


def test_sensor_noise_has_the_variance_of_shot_and_read_noise():
    rng = np.random.default_rng(2)
    for level in (20.0, 120.0):
        noisy = sensor_noise(np.full((200, 200, 3), level, np.float32), 0.5, 3.0, rng)
        assert noisy.var() == pytest.approx(0.5 * level + 9.0, rel=0.05)
        assert noisy.mean() == pytest.approx(level, abs=0.1)


def test_vignetting_keeps_the_centre_and_darkens_the_corners_by_its_strength():
    v = vignette(101, 81, 0.35)
    assert v[40, 50] == pytest.approx(1.0) and v[0, 0] == pytest.approx(0.65) and v[-1, -1] == pytest.approx(0.65)


def test_jpeg_loses_detail_at_a_low_quality():
    import cv2

    grey = cv2.GaussianBlur(np.random.default_rng(3).uniform(0, 255, (64, 64)), (0, 0), 1.0)
    img = np.repeat(np.clip((grey - grey.mean()) * 4 + 128, 0, 255).astype(np.uint8)[..., None], 3, -1)  # fine grey texture (no chroma to subsample)
    low, high = (np.abs(jpeg(img, q).astype(int) - img).mean() for q in (20, 100))
    assert low > 3 * high and low > 2.0


def test_a_compressing_cameras_stored_file_decodes_to_the_frame_it_films(tmp_path):
    """A flight stores a JPEG camera's frames as its encoder's files: read back, each is the frame ``film`` gives, bit for
    bit (the sensor's frame, ``exposed``, through the same encoder and decoder)."""
    from xview.io import read_image

    rng = np.random.default_rng(4)
    k = G.intrinsics(60.0, 96, 96)
    frame = rng.integers(0, 255, (96, 96, 3), dtype=np.uint8)
    camera = CameraEffects(vignetting=0.3, read_noise=3.0, jpeg_quality=70)
    filmed = camera.film(frame, k, moving(), 0.0, 1.0, np.random.default_rng(5))
    sensed = camera.exposed(frame, k, moving(), 0.0, 1.0, np.random.default_rng(5))
    (tmp_path / "f.jpg").write_bytes(jpeg_bytes(sensed, 70))
    np.testing.assert_array_equal(read_image(tmp_path / "f.jpg"), filmed)
    assert np.abs(sensed.astype(int) - filmed).mean() > 1.0  # the encoder did change the pixels


def test_the_camera_films_in_the_order_light_meets_it_and_the_defaults_change_nothing():
    frame = np.full((64, 64, 3), 100, np.uint8)
    k = G.intrinsics(60.0, 64, 64)
    rng = np.random.default_rng(4)
    assert not CameraEffects().active
    np.testing.assert_array_equal(CameraEffects().film(frame, k, moving(), 0.0, 1.0, rng), frame)
    out = CameraEffects(vignetting=0.5).film(frame, k, moving(), 0.0, 1.2, rng)
    assert out[32, 32, 0] == 120 and out[0, 0, 0] == 60  # the gain after the vignette: 100 x 0.5 x 1.2


@pytest.mark.parametrize(
    ("cfg", "match"),
    [
        ({"exposure_s": -1}, r"exposure_s=-1.0: must be >= 0"),
        ({"jpeg_quality": 101}, "jpeg_quality=101"),
        ({"distortion": [0.1]}, "distortion"),
        ({"vignetting": 1.0}, "vignetting=1.0"),
        ({"shutter": 1}, "unknown keys"),
        ({"read_noise": "loud"}, "read_noise='loud': give a number"),
    ],
)
def test_bad_effects_name_their_key(cfg, match):
    with pytest.raises(ConfigError, match=match):
        CameraEffects.from_config(cfg)


@pytest.mark.parametrize(("key", "value"), [("undistort", "yes"), ("intrinsics_error", 0.7)])
def test_the_vo_calibration_keys_are_checked_before_the_vo_runs(tmp_path, key, value):
    from types import SimpleNamespace

    from xview.fusion.flight import visual_odometry

    flight = SimpleNamespace(folder=tmp_path, meta={"camera": {"hfov_deg": 60.0, "width_px": 64, "height_px": 64}}, frames=[])
    with pytest.raises(ConfigError, match=f"vo.{key}"):
        visual_odometry(flight, {"kind": "opencv", "align_distance_m": 100.0, key: value})
