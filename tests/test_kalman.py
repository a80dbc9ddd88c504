"""VO + geolocalization Kalman filter (DESIGN §6)."""

from pathlib import Path

import numpy as np
import pytest

from xview.errors import ConfigError
from xview.fusion.kalman import ROLL, TILT, PoseKalman, look_point_model
from xview.geoloc.estimate import GeolocEstimate, scene_only_pose
from xview.geometry import ground_point, rotation_wc


def _rotation(axis: np.ndarray, angle_deg: float) -> np.ndarray:
    """Right-handed rotation about a world axis (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    t = np.radians(angle_deg)
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def _estimate(position, heading, tilt, cov) -> GeolocEstimate:
    return GeolocEstimate(np.asarray(position, float), heading, tilt, np.asarray(cov, float), np.ones(5, dtype=bool))


def test_predict_and_update_match_hand_computation():
    p0 = np.diag([4.0, 4.0, 9.0, 25.0, 16.0, 1.0])
    kf = PoseKalman([10.0, 20.0, 100.0, 30.0, 15.0, 0.0], p0)
    kf.predict([1.0, 2.0, -1.0], np.eye(3))
    x_pred = np.array([11.0, 22.0, 99.0, 30.0, 15.0, 0.0])
    p_pred = p0 + 0.01 * np.eye(6)
    np.testing.assert_allclose(kf.state, x_pred, atol=1e-9)
    np.testing.assert_allclose(kf.covariance, p_pred)

    m = np.array(
        [
            [2.0, 0.5, 0.0, 0.0, 0.0],
            [0.5, 3.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 9.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 4.0],
        ]
    )
    assert kf.update(_estimate([13.0, 21.0, 101.0], 40.0, 12.0, m))
    h = np.eye(6)[:5]
    y = np.array([13.0, 21.0, 101.0, 40.0, 12.0]) - h @ x_pred
    k = p_pred @ h.T @ np.linalg.inv(h @ p_pred @ h.T + m)
    np.testing.assert_allclose(kf.state, x_pred + k @ y, atol=1e-9)
    np.testing.assert_allclose(kf.covariance, (np.eye(6) - k @ h) @ p_pred, atol=1e-9)
    assert kf.num_applied == 1 and kf.num_rejected == 0


def test_heading_innovation_wraps_across_the_seam():
    kf = PoseKalman([0.0, 0.0, 100.0, 179.0, 10.0, 0.0], np.diag([1.0, 1.0, 1.0, 25.0, 1.0, 1.0]), process_noise=0.0)
    kf.update(_estimate([0.0, 0.0, 100.0], -177.0, 10.0, np.diag([1.0, 1.0, 1.0, 25.0, 1.0])))
    # Innovation +4° (not −356°), gain 1/2: 179 + 2 = 181, wrapped to −179.
    np.testing.assert_allclose(kf.state[3], -179.0, atol=1e-9)
    _, heading, _, _ = kf.pose()
    assert -180.0 <= heading < 180.0


def test_predict_composes_rotations():
    kf = PoseKalman([0.0, 0.0, 100.0, 30.0, 20.0, 0.0], np.eye(6))
    # Heading is clockwise: +10° of heading is a rotation about world z by −10°.
    kf.predict(np.zeros(3), _rotation([0.0, 0.0, 1.0], -10.0))
    _, heading, tilt, roll = kf.pose()
    np.testing.assert_allclose([heading, tilt, roll], [40.0, 20.0, 0.0], atol=1e-9)
    # Pitching about the camera's x axis (in the world) tilts further toward the heading.
    x_cam = rotation_wc(heading, tilt)[:, 0]
    kf.predict([1.0, 0.0, 0.0], _rotation(x_cam, 5.0))
    position, heading, tilt, roll = kf.pose()
    np.testing.assert_allclose([heading, tilt, roll], [40.0, 25.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(position, [1.0, 0.0, 100.0])
    np.testing.assert_allclose(kf.covariance, np.eye(6) + 0.02 * np.eye(6))


def test_gating_rejects_an_outlier_and_accepts_an_inlier():
    kf = PoseKalman([0.0, 0.0, 100.0, 0.0, 10.0, 0.0], np.eye(6), gate_chi2=20.5)
    cov = np.eye(5)
    before = kf.state
    assert not kf.update(_estimate([300.0, 0.0, 100.0], 0.0, 10.0, cov))
    np.testing.assert_array_equal(kf.state, before)
    assert kf.num_rejected == 1 and kf.last_mahalanobis2 == pytest.approx(300.0**2 / 2)
    np.testing.assert_allclose(kf.last_innovation_xy, [300.0, 0.0])  # a rejected correction still tells which way it pointed
    assert kf.update(_estimate([1.0, -1.0, 101.0], 2.0, 11.0, cov))
    np.testing.assert_allclose(kf.last_innovation_xy, [1.0, -1.0])
    assert kf.num_applied == 1 and kf.state[0] == pytest.approx(0.5)


def test_the_heading_gate_rejects_a_heading_outlier_that_the_chi2_gate_takes():
    """gate_heading_deg: a fix whose heading lies further than the gate from the filter's is rejected, across the seam too,
    before adaptive_noise reads it, even where the filter's P is wide enough for the chi2 gate to take it."""
    wide = np.diag([400.0, 400.0, 100.0, 900.0, 100.0, 1.0])  # a drifting VO's filter: 20 m and 30 deg of sigma
    kf = PoseKalman([0.0, 0.0, 100.0, 170.0, 10.0, 0.0], wide, gate_chi2=40.0, adaptive_noise=[10, 100], gate_heading_deg=20.0)
    before = kf.state
    outlier = _estimate([40.0, 0.0, 100.0], 135.0, 10.0, np.eye(5))  # 35 deg off: the chi2 gate alone would take it
    assert not kf.update(outlier)
    assert kf.last_mahalanobis2 < 40.0 and kf.num_rejected == 1 and kf.q_scale == 1.0
    np.testing.assert_array_equal(kf.state, before)
    assert kf.update(_estimate([0.0, 0.0, 100.0], -175.0, 10.0, np.eye(5)))  # 15 deg off across the seam: taken
    assert kf.num_applied == 1
    ungated = PoseKalman([0.0, 0.0, 100.0, 170.0, 10.0, 0.0], wide, gate_chi2=40.0)
    assert ungated.update(outlier)
    with pytest.raises(ConfigError, match="gate_heading_deg"):
        PoseKalman(np.zeros(6), np.eye(6), gate_heading_deg=0.0)
    with pytest.raises(ConfigError, match="gate_heading_deg"):
        PoseKalman(np.zeros(6), np.eye(6), gate_heading_deg=True)


def test_scene_only_update_corrects_horizontal_position_only():
    kf = PoseKalman([0.0, 0.0, 100.0, 30.0, 10.0, 0.0], np.diag([100.0, 100.0, 50.0, 50.0, 50.0, 50.0]))
    est = scene_only_pose(np.array([[40.0, 0.0], [60.0, 0.0], [50.0, 10.0], [50.0, -10.0]]), np.ones(4))
    assert kf.update(est)
    var_xy = np.diag(est.covariance)[:2]
    np.testing.assert_allclose(kf.state[:2], 100.0 / (100.0 + var_xy) * np.array([50.0, 0.0]))
    np.testing.assert_allclose(kf.state[2:], [100.0, 30.0, 10.0, 0.0])


def test_tilt_stays_at_or_above_nadir():
    kf = PoseKalman([0.0, 0.0, 100.0, 30.0, 1.0, 0.0], np.eye(6) * 4.0)
    kf.update(_estimate([0.0, 0.0, 100.0], 30.0, -5.0, np.eye(5)))
    assert kf.state[4] == 0.0 and kf.state[3] == pytest.approx(30.0)


def test_wrong_shapes_raise_naming_the_input():
    kf = PoseKalman(np.zeros(6), np.eye(6))
    good = _estimate([0.0, 0.0, 100.0], 0.0, 10.0, np.eye(5))
    with pytest.raises(ValueError, match="estimate.position"):
        kf.update(GeolocEstimate(np.zeros(2), 0.0, 10.0, np.eye(5), good.measured))
    with pytest.raises(ValueError, match="estimate.covariance"):
        kf.update(GeolocEstimate(good.position, 0.0, 10.0, np.eye(6), good.measured))
    with pytest.raises(ValueError, match="estimate.measured"):
        kf.update(GeolocEstimate(good.position, 0.0, 10.0, np.eye(5), np.ones(5, dtype=int)))
    with pytest.raises(ValueError, match="delta_p"):
        kf.predict(np.zeros(2), np.eye(3))
    with pytest.raises(ValueError, match="delta_r"):
        kf.predict(np.zeros(3), np.eye(2))
    with pytest.raises(ValueError, match="x0"):
        PoseKalman(np.zeros(5), np.eye(6))
    np.testing.assert_array_equal(kf.state, np.zeros(6))  # nothing was applied


def _yawed_vo_flight(drift_deg: float):
    """A curved flight and a VO that is exact but for a constant yaw of its frame about the start."""
    from types import SimpleNamespace

    from xview.vo.trajectory import VOTrajectory

    n = 60
    t = np.arange(n) / 20.0
    heading = 10.0 + 1.5 * np.arange(n)  # a turn
    tilt = 20.0 + 5.0 * np.sin(np.arange(n) / 9.0)
    psi = np.radians(heading)
    positions = np.cumsum(np.stack([np.sin(psi), np.cos(psi), 0.02 * np.ones(n)], 1) * 0.6, axis=0) + [100.0, 200.0, 150.0]
    rotations = np.stack([rotation_wc(h, th) for h, th in zip(heading, tilt)])
    a = np.radians(drift_deg)
    yaw = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    vo = VOTrajectory(positions=positions[0] + (positions - positions[0]) @ yaw.T, rotations=yaw @ rotations, lost=np.zeros(n, bool), keyframes=np.arange(n))
    flight = SimpleNamespace(t=t, positions=positions, heading=heading, tilt=tilt, roll=np.zeros(n), meta={"rate_hz": 20.0})
    return flight, vo


def test_body_frame_increments_follow_the_filter_not_the_vo_frame():
    """fusion.increments=body: a VO whose frame is yawed 40° still moves the filter along the true track
    (the filter starts at the true pose); the paper's world-frame increments turn it by those 40°."""
    from xview.fusion.filter import fuse

    flight, vo = _yawed_vo_flight(40.0)
    fusion = {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 1.0}
    body, _, _ = fuse(flight, vo, None, {**fusion, "increments": "body"})
    np.testing.assert_allclose(body[:, :3], flight.positions, atol=1e-6)
    np.testing.assert_allclose(body[:, 3], flight.heading, atol=1e-6)
    np.testing.assert_allclose(body[:, 4], flight.tilt, atol=1e-6)
    world, _, _ = fuse(flight, vo, None, {**fusion, "increments": "world"})
    assert np.abs(world[-1, :2] - flight.positions[-1, :2]).max() > 10.0  # ~36 m of travel, turned by 40°


def test_unknown_increment_frame_is_a_config_error():
    from xview.errors import ConfigError
    from xview.fusion.filter import fuse

    flight, vo = _yawed_vo_flight(0.0)
    with pytest.raises(ConfigError, match="fusion.increments='camera'"):
        fuse(flight, vo, None, {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 1.0, "increments": "camera"})


def test_fuse_hands_keep_look_offset_to_the_filter():
    """fusion.keep_look_offset through fuse: an exact VO and corrections that put the look point where the filter looks
    but the altitude 10 m higher; with the key the camera stays on the track and the tilt drops, without it the camera moves."""
    from xview.fusion.filter import fuse

    flight, vo = _yawed_vo_flight(0.0)

    def corrector(fl, i, state):
        truth = flight.positions[i]
        return GeolocEstimate(
            truth + [0.0, 0.0, 10.0],
            float("nan"),
            float("nan"),
            np.diag([1e-4, 1e-4, 1e-4, np.nan, np.nan]),
            np.array([True, True, True, False, False]),
            look_point=ground_point(truth, flight.heading[i], flight.tilt[i]),
            look_point_covariance=np.eye(2) * 1e-4,
        )

    fusion = {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 1.0, "position": "look_point"}
    kept, _, _ = fuse(flight, vo, corrector, {**fusion, "keep_look_offset": True})
    moved, _, _ = fuse(flight, vo, corrector, fusion)
    i = 20  # the first correction
    np.testing.assert_allclose(kept[i, :2], flight.positions[i, :2], atol=1e-2)
    assert kept[i, 4] < flight.tilt[i] - 1.0
    assert np.linalg.norm(moved[i, :2] - flight.positions[i, :2]) > 3.0 and abs(moved[i, 4] - flight.tilt[i]) < 1e-3


def test_fuse_hands_gate_heading_deg_to_the_filter():
    """fusion.gate_heading_deg through fuse: an exact VO and fixes at the true position 1 m east but 40° off in heading;
    with a 15° gate every one is rejected and the filter is the VO's, without it they are taken and pull its heading."""
    from xview.fusion.filter import fuse

    flight, vo = _yawed_vo_flight(0.0)

    def corrector(fl, i, state):
        return GeolocEstimate(
            flight.positions[i] + [1.0, 0.0, 0.0],
            float(flight.heading[i] + 40.0),
            float(flight.tilt[i]),
            np.diag([1.0, 1.0, 1.0, 4.0, 4.0]),
            np.array([True, True, True, True, False]),
        )

    fusion = {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 4.0, "position": "camera", "components": ["x", "y", "z", "heading"]}
    alone, _, _ = fuse(flight, vo, None, fusion)
    gated, stats, _ = fuse(flight, vo, corrector, {**fusion, "gate_heading_deg": 15.0})
    taken, open_stats, _ = fuse(flight, vo, corrector, fusion)
    assert stats["attempted"] == open_stats["attempted"] > 0
    assert stats["rejected"] == stats["attempted"] and open_stats["rejected"] == 0
    np.testing.assert_allclose(gated, alone, atol=1e-9)
    assert (taken[-1, 3] - alone[-1, 3]) > 10.0 and taken[-1, 0] - alone[-1, 0] > 0.3


@pytest.mark.parametrize(
    ("fusion", "match"),
    [({"keep_look_offset": True}, "needs fusion.position=look_point"), ({"keep_look_offset": "yes", "position": "look_point"}, "use true or false")],
)
def test_keep_look_offset_outside_a_look_point_update_is_a_config_error(fusion, match):
    from xview.errors import ConfigError
    from xview.fusion.filter import fuse

    flight, vo = _yawed_vo_flight(0.0)
    with pytest.raises(ConfigError, match=match):
        fuse(flight, vo, None, {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 1.0, **fusion})


def test_look_point_jacobian_matches_finite_differences():
    x = np.array([10.0, -20.0, 140.0, 35.0, 25.0, 3.0])
    g, jac = look_point_model(x)
    np.testing.assert_allclose(g, ground_point(x[:3], x[3], x[4]), atol=1e-9)
    eps = 1e-5
    numeric = np.column_stack([(look_point_model(x + eps * e)[0] - look_point_model(x - eps * e)[0]) / (2 * eps) for e in np.eye(6)])
    np.testing.assert_allclose(jac, numeric, rtol=1e-6, atol=1e-8)


def test_look_point_update_moves_the_position_the_orientation_is_sure_of():
    """A sure orientation and altitude: the look point's innovation goes into x, y alone, by the amount that puts g(x) on the measurement."""
    truth = np.array([100.0, 50.0, 150.0, 60.0, 30.0, 0.0])
    prior = truth + np.array([6.0, -4.0, 0.0, 0.0, 0.0, 0.0])
    kf = PoseKalman(prior, [100.0, 100.0, 1e-6, 1e-6, 1e-6, 1e-6], process_noise=0.0)
    camera = np.array([prior[0] + 40.0, prior[1], np.nan])  # a camera position 40 m off, which the look point update must not read
    cov = np.diag([1e-4, 1e-4, np.nan, np.nan, np.nan])
    est = GeolocEstimate(
        camera,
        float("nan"),
        float("nan"),
        cov,
        np.array([True, True, False, False, False]),
        look_point=ground_point(truth[:3], truth[3], truth[4]),
        look_point_covariance=np.eye(2) * 1e-4,
    )
    assert kf.update(est, position="look_point")
    np.testing.assert_allclose(kf.state[:2], truth[:2], atol=1e-3)
    np.testing.assert_allclose(kf.state[2:], prior[2:], atol=1e-3)
    # position="camera" (the paper) reads the camera position instead.
    paper = PoseKalman(prior, [100.0, 100.0, 1e-6, 1e-6, 1e-6, 1e-6], process_noise=0.0)
    paper.update(est, position="camera")
    np.testing.assert_allclose(paper.state[:2], camera[:2], atol=1e-3)
    with pytest.raises(ConfigError, match="fusion.position"):
        kf.update(est, position="sky")


def test_look_point_update_shares_the_innovation_with_an_unsure_heading():
    """With the heading measured (however loosely) and as unsure as the position, a look point off to the side is explained
    partly by the heading (the EKF's Jacobian); with the heading not measured, it stays and the position takes it all."""
    truth = np.array([0.0, 0.0, 150.0, 0.0, 30.0, 0.0])
    g = ground_point(truth[:3], truth[3], truth[4]) + np.array([5.0, 0.0])  # 5 m east of where the prior looks, heading north
    cov = np.diag([1.0, 1.0, 1.0, 1e8, 1.0])  # the heading measured at the prior's value, with no weight to speak of
    both = GeolocEstimate(np.zeros(3), 0.0, float("nan"), cov, np.array([True, True, False, True, False]), look_point=g, look_point_covariance=np.eye(2))
    kf = PoseKalman(truth, [25.0, 25.0, 1e-6, 25.0, 1e-6, 1e-6], process_noise=0.0)
    kf.update(both, position="look_point")
    x = kf.state
    assert 0.5 < x[0] < 5.0 and x[3] > 0.5  # both moved east / clockwise
    np.testing.assert_allclose(look_point_model(x)[0], g, atol=1.0)  # and together they nearly explain it (R = 1 m²)
    position_only = GeolocEstimate(
        np.zeros(3), float("nan"), float("nan"), cov, np.array([True, True, False, False, False]), look_point=g, look_point_covariance=np.eye(2)
    )
    kf = PoseKalman(truth, [25.0, 25.0, 1e-6, 25.0, 1e-6, 1e-6], process_noise=0.0)
    kf.update(position_only, position="look_point")
    assert kf.state[3] == truth[3] and kf.state[4] == truth[4] and kf.state[0] > 4.0


def test_look_point_update_wraps_a_heading_across_the_seam():
    """A taken heading of −179° against a prediction of 179° is a 2° innovation, not 358°, in the look point update too."""
    x0 = np.array([0.0, 0.0, 150.0, 179.0, 20.0, 0.0])
    kf = PoseKalman(x0, [1.0, 1.0, 1.0, 4.0, 1.0, 1.0], process_noise=0.0)
    est = GeolocEstimate(
        np.zeros(3),
        -179.0,
        20.0,
        np.diag([1.0, 1.0, 1.0, 4.0, 1.0]),
        np.ones(5, bool),
        look_point=ground_point(x0[:3], x0[3], x0[4]),
        look_point_covariance=np.eye(2),
    )
    kf.update(est, position="look_point")
    assert abs(kf.state[3]) > 179.0  # moved across the seam by about 1°, not back through 0°


def test_keep_look_offset_moves_the_tilt_with_a_measured_altitude_not_the_camera():
    """An altitude measured 10 m above the prediction, the look point where the prediction looks: with keep_look_offset
    the camera stays, z·tanθ stays, and the tilt solves θ = atan(z·tanθ / z'); without it the camera moves by Δz·tanθ."""
    prior = np.array([100.0, 50.0, 150.0, 60.0, 30.0, 0.0])
    g = ground_point(prior[:3], prior[3], prior[4])
    cov = np.diag([1e-4, 1e-4, 1e-4, np.nan, np.nan])
    est = GeolocEstimate(
        np.array([0.0, 0.0, 160.0]),
        float("nan"),
        float("nan"),
        cov,
        np.array([True, True, True, False, False]),
        look_point=g,
        look_point_covariance=np.eye(2) * 1e-4,
    )
    kept = PoseKalman(prior, [100.0, 100.0, 100.0, 1e-6, 1e-6, 1e-6], process_noise=0.0)
    assert kept.update(est, position="look_point", keep_look_offset=True)
    x = kept.state
    np.testing.assert_allclose(x[2], 160.0, atol=1e-2)
    np.testing.assert_allclose(x[:2], prior[:2], atol=1e-2)
    np.testing.assert_allclose(x[2] * np.tan(np.radians(x[4])), prior[2] * np.tan(np.radians(prior[4])), rtol=1e-9)
    np.testing.assert_allclose(look_point_model(x)[0], g, atol=1e-2)
    assert x[4] < prior[4] - 1.0 and x[3] == prior[3]
    moved = PoseKalman(prior, [100.0, 100.0, 100.0, 1e-6, 1e-6, 1e-6], process_noise=0.0)
    moved.update(est, position="look_point")
    back = np.array([np.sin(np.radians(prior[3])), np.cos(np.radians(prior[3]))])
    np.testing.assert_allclose(moved.state[:2], prior[:2] - 10.0 * np.tan(np.radians(prior[4])) * back, atol=1e-2)
    assert moved.state[4] == prior[4]
    # A measured tilt, or a camera-position update, is left to the plain update.
    with_tilt = GeolocEstimate(
        np.array([0.0, 0.0, 160.0]),
        float("nan"),
        25.0,
        np.diag([1e-4, 1e-4, 1e-4, np.nan, 1e-4]),
        np.array([True, True, True, False, True]),
        look_point=g,
        look_point_covariance=np.eye(2) * 1e-4,
    )
    a, b = (PoseKalman(prior, [100.0, 100.0, 100.0, 1e-6, 1.0, 1e-6], process_noise=0.0) for _ in range(2))
    a.update(with_tilt, position="look_point", keep_look_offset=True)
    b.update(with_tilt, position="look_point")
    np.testing.assert_array_equal(a.state, b.state)
    c, d = (PoseKalman(prior, [100.0, 100.0, 100.0, 1e-6, 1e-6, 1e-6], process_noise=0.0) for _ in range(2))
    c.update(est, position="camera", keep_look_offset=True)
    d.update(est, position="camera")
    np.testing.assert_array_equal(c.state, d.state)


def test_a_look_point_without_its_covariance_is_refused():
    est = GeolocEstimate(np.zeros(3), 0.0, 10.0, np.eye(5), np.ones(5, bool), look_point=np.zeros(2))
    with pytest.raises(ValueError, match="look_point_covariance"):
        PoseKalman(np.array([0.0, 0.0, 100.0, 0.0, 10.0, 0.0]), 1.0).update(est, position="look_point")


def test_fusion_components_keep_the_vo_orientation_and_the_log_holds_every_correction():
    """fusion.components=[x, y, z]: corrections move the position but never the heading or tilt (P stays block-diagonal),
    so the filter's orientation is the VO's; the log keeps what the corrector measured, taken or not."""
    from xview.fusion.correctors import OracleCorrector
    from xview.fusion.filter import CORRECTION_COLUMNS, fuse

    flight, vo = _yawed_vo_flight(10.0)
    fusion = {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 4.0}
    oracle = {"horizontal_m": 2.0, "vertical_m": 1.0, "heading_deg": 3.0, "tilt_deg": 2.0}
    alone, _, _ = fuse(flight, vo, None, fusion)
    full, _, _ = fuse(flight, vo, OracleCorrector(oracle), fusion)
    position_only, stats, log = fuse(flight, vo, OracleCorrector(oracle), {**fusion, "components": ["x", "y", "z"]})
    np.testing.assert_allclose(position_only[:, 3:], alone[:, 3:], atol=1e-9)
    assert np.abs(full[:, 3] - alone[:, 3]).max() > 0.5  # with heading taken, the oracle's headings pull it
    assert np.abs(position_only[:, :3] - alone[:, :3]).max() > 0.5
    assert log.shape == (stats["corrections"], len(CORRECTION_COLUMNS)) and stats["corrections"] == len(range(5, 60, 5))
    col = {c: log[:, j] for j, c in enumerate(CORRECTION_COLUMNS)}
    assert np.isfinite(col["heading_est"]).all()  # measured, though not taken
    np.testing.assert_allclose(col["x_true"], flight.positions[col["frame"].astype(int), 0])
    with pytest.raises(ConfigError, match="fusion.components"):
        fuse(flight, vo, None, {**fusion, "components": ["x", "roll"]})


def test_the_vo_scale_state_predicts_through_its_jacobian_and_is_learned_from_position_corrections():
    """fusion.vo_scale: a seventh state k with p += k·Δp and P = F P Fᵀ + Q (F = I but ∂p/∂k = Δp); a VO that under-measures
    the travel by 10 % is learned from corrections of the position alone, and its pose then tracks the truth."""
    x0 = [0.0, 0.0, 100.0, 90.0, 10.0, 0.0]
    kf = PoseKalman(x0, np.eye(6), process_noise=0.01, vo_scale=(1e-3, 1e-9))
    assert kf.vo_scale == 1.0 and kf.state.shape == (6,) and kf.covariance.shape == (6, 6)
    p = kf._kf.P.copy()
    kf.predict([2.0, 0.0, 0.0], np.eye(3))
    f = np.eye(7)
    f[:3, 6] = [2.0, 0.0, 0.0]
    q = np.diag([0.01] * 6 + [1e-9])
    np.testing.assert_allclose(kf._kf.P, f @ p @ f.T + q)
    np.testing.assert_allclose(kf.state[:3], [2.0, 0.0, 100.0])

    truth, plain = np.array([0.0, 0.0]), PoseKalman(x0, np.eye(6), process_noise=0.01)
    rng = np.random.default_rng(0)
    for i in range(1, 2001):  # 12.5 m/s east at 20 Hz, the VO says 0.9 of it; a position fix (σ 3 m) every second
        truth += [0.625, 0.0]
        for f_ in (kf, plain):
            f_.predict([0.9 * 0.625, 0.0, 0.0], np.eye(3))
            if i % 20 == 0:
                est = GeolocEstimate(
                    np.array([*(truth + rng.normal(0, 3.0, 2)), 100.0]),
                    90.0,
                    10.0,
                    np.diag([9.0, 9.0, 25.0, 1.0, 1.0]),
                    np.array([True, True, False, False, False]),
                )
                f_.update(est)
    assert abs(kf.vo_scale - 1 / 0.9) < 0.02  # the VO's scale, found
    lag = lambda f_: abs(f_.state[0] - truth[0])  # noqa: E731
    assert lag(kf) < 2.0 < lag(plain)  # the plain filter trails a VO that under-measures


def test_the_vo_scale_config_is_checked():
    with pytest.raises(ConfigError, match="fusion.vo_scale"):
        PoseKalman(np.zeros(6), np.eye(6), vo_scale=(0.0, 1e-9))
    with pytest.raises(ConfigError, match="fusion.vo_scale"):
        PoseKalman(np.zeros(6), np.eye(6), vo_scale=[1e-3])
    with pytest.raises(ConfigError, match="fusion.vo_scale"):
        PoseKalman(np.zeros(6), np.eye(6), vo_scale=(1e-3, -1.0))
    assert PoseKalman(np.zeros(6), np.eye(6)).vo_scale is None  # the paper's six states


def test_process_noise_per_metre_grows_the_covariance_with_the_distance_travelled():
    still, moving = (PoseKalman(np.zeros(6), np.eye(6), process_noise=0.01, process_noise_per_m=[0.5, 0.5, 0.1, 0.0, 0.0, 0.0]) for _ in range(2))
    for _ in range(10):
        still.predict(np.zeros(3), np.eye(3))
        moving.predict(np.array([3.0, 4.0, 0.0]), np.eye(3))  # 5 m a frame
    assert still.covariance[0, 0] == pytest.approx(1.0 + 10 * 0.01)
    assert moving.covariance[0, 0] == pytest.approx(1.0 + 10 * 0.01 + 50 * 0.5)
    assert moving.covariance[2, 2] == pytest.approx(1.0 + 10 * 0.01 + 50 * 0.1) and moving.covariance[3, 3] == pytest.approx(1.1)
    with pytest.raises(ValueError, match="fusion.process_noise_per_m"):
        PoseKalman(np.zeros(6), np.eye(6), process_noise_per_m=[1.0, 2.0])


def test_adaptive_noise_scales_q_by_the_innovations_a_filter_did_not_expect():
    """Innovations as large as the filter predicts leave Q alone; ones ten times its σ scale Q up, to at most max."""
    rng = np.random.default_rng(0)
    cov = np.diag([4.0, 4.0, 4.0, 1.0, 1.0])
    calm, surprised = (PoseKalman(np.zeros(6), np.eye(6) * 4.0, process_noise=0.01, adaptive_noise=[10, 50]) for _ in range(2))
    for _ in range(40):
        for kf, scale in ((calm, 1.0), (surprised, 10.0)):
            sigma = np.sqrt(np.diag(kf.covariance)[:5] + np.diag(cov))  # the innovation's σ the filter predicts
            z = kf.state[:5] + scale * sigma * rng.normal(size=5)
            kf.update(_estimate(z[:3], z[3], abs(z[4]), cov))
            kf.predict(np.zeros(3), np.eye(3))
    assert calm.q_scale < 2.0 and surprised.q_scale == pytest.approx(50.0)
    before = surprised.covariance[0, 0]
    surprised.predict(np.zeros(3), np.eye(3))
    assert surprised.covariance[0, 0] - before == pytest.approx(50.0 * 0.01)
    with pytest.raises(ConfigError, match="fusion.adaptive_noise"):
        PoseKalman(np.zeros(6), np.eye(6), adaptive_noise=[0, 10])


def test_a_flight_figure_without_a_number_is_left_out_of_tensorboard():
    """A filter lost and never found again has relocalized_s None: the other figures are still logged (it crashed the run)."""
    from xview.fusion.simulate import scalars

    got = scalars({"vo": {"position_rmse_m": 11.5}, "vo_hybrid": {"position_rmse_m": 5.0, "relocalized_s": None, "relocalizations": 0}})
    assert got == [("flight/vo/position_rmse_m", 11.5), ("flight/vo_hybrid/position_rmse_m", 5.0), ("flight/vo_hybrid/relocalizations", 0.0)]


def test_the_travel_jacobian_is_the_derivative_of_the_rotated_travel():
    """``∂(R·Δp)/∂ψ`` of a compass heading (clockwise seen from above) is ``−ẑ × (R·Δp)`` a radian, at any tilt and roll;
    the tilt's column is ``Rz(−ψ)·∂T/∂θ·Rz(φ)·Δp`` and the roll's ``R·(ẑ × Δp)``, each a radian."""
    from xview.fusion.kalman import travel_jacobian
    from xview.geometry import rotation_wc

    rng = np.random.default_rng(3)
    deg = np.pi / 180.0
    for _ in range(5):
        angles, travel = np.array([rng.uniform(-180, 180), rng.uniform(1, 45), rng.uniform(-10, 10)]), rng.normal(size=3) * 5.0
        jac, world = travel_jacobian(angles, travel), rotation_wc(*angles) @ travel
        np.testing.assert_allclose(jac[:, 0], -np.cross([0.0, 0.0, 1.0], world) * deg, atol=1e-5)
        c, s = np.cos(angles[1] * deg), np.sin(angles[1] * deg)
        d_tilt = np.array([[0.0, 0.0, 0.0], [0.0, s, c], [0.0, -c, s]])  # ∂T/∂θ of T's columns (1,0,0), (0,−cosθ,−sinθ), (0,sinθ,−cosθ)
        roll_free = rotation_wc(angles[0], 0.0) @ np.diag([1.0, -1.0, -1.0])  # Rz(−ψ), as T(0) = diag(1, −1, −1); Rz(φ) = T(0)·R(0, 0, φ)
        np.testing.assert_allclose(jac[:, 1], roll_free @ d_tilt @ (np.diag([1.0, -1.0, -1.0]) @ rotation_wc(0.0, 0.0, angles[2]) @ travel) * deg, atol=1e-5)
        np.testing.assert_allclose(jac[:, 2], rotation_wc(*angles) @ np.cross([0.0, 0.0, 1.0], travel) * deg, atol=1e-5)


def test_with_a_scale_state_the_prediction_uses_the_whole_jacobian_of_its_transition():
    """With ``vo_scale`` (7 states, as correction=robust_drift runs) and the travel Jacobian, ``P ← F P Fᵀ + Q`` with
    ``F`` the numerical Jacobian of ``x ↦ (p + k·R(ψ, θ, φ)·Δp, angles, k)`` for a pure translation."""
    from xview.geometry import rotation_wc

    x0, travel = np.array([5.0, -3.0, 120.0, 40.0, 20.0, 2.0]), np.array([0.3, -0.8, 0.4])
    p0 = np.diag([4.0, 4.0, 9.0, 25.0, 16.0, 1.0])
    kf = PoseKalman(x0, p0, process_noise=0.0, vo_scale=[1e-3, 0.0], travel_jacobian=True)
    kf.predict(travel, np.eye(3), frame="body")

    def move(x):
        return np.concatenate([x[:3] + x[6] * rotation_wc(*x[3:6]) @ travel, x[3:]])

    x, f = np.append(x0, 1.0), np.empty((7, 7))
    for j in range(7):
        step = np.zeros(7)
        step[j] = 1e-6
        f[:, j] = (move(x + step) - move(x - step)) / 2e-6
    p = np.zeros((7, 7))
    p[:6, :6], p[6, 6] = p0, 1e-3
    np.testing.assert_allclose(kf.covariance, (f @ p @ f.T)[:6, :6], rtol=1e-4, atol=1e-8)  # the filter's forward differences


def test_with_the_travel_jacobian_a_position_fix_corrects_a_wrong_heading():
    """A filter whose heading is 10° off flies 200 m 'straight ahead' in its body frame; the fixes of where it really is
    turn its heading back with the travel Jacobian (the cross-covariance the prediction builds), and leave it as it
    was without (F = I: a position fix cannot reach the heading)."""
    from xview.geometry import rotation_wc

    true_heading, x0 = 0.0, np.array([0.0, 0.0, 100.0, 10.0, 20.0, 0.0])
    ahead_body = rotation_wc(true_heading, 20.0).T @ np.array([0.0, 1.0, 0.0])  # 1 m north, in the camera's frame
    runs = {}
    for coupled in (False, True):
        kf = PoseKalman(x0, [1.0, 1.0, 1.0, 100.0, 1.0, 1.0], process_noise=0.0, travel_jacobian=coupled)
        for step in range(1, 201):
            kf.predict(ahead_body, np.eye(3), frame="body")
            if step % 20 == 0:
                truth = np.array([0.0, float(step), 100.0])
                est = GeolocEstimate(truth, 0.0, 20.0, np.diag([4.0, 4.0, 4.0, 1.0, 1.0]), np.array([True, True, True, False, False]))
                kf.update(est)
        runs[coupled] = abs(kf.state[3] - true_heading)
    assert runs[False] == pytest.approx(10.0, abs=1e-6) and runs[True] < 2.0
    with pytest.raises(ConfigError, match="fusion.travel_jacobian"):
        PoseKalman(x0, 1.0, travel_jacobian="yes")


def test_adaptive_bias_scales_q_for_innovations_that_keep_one_sign():
    """Innovations of 1.5 σ of the filter's own S, always the same way (a drift), barely move the size-only scale
    (their NIS is about 2); with ``adaptive_bias`` their mean, which a consistent filter keeps near 0, scales Q up.
    Zero-mean innovations of the same size leave the bias scale near 1."""
    cov = np.diag([4.0, 4.0, 4.0, 1.0, 1.0])

    def scale(bias: bool, signs) -> float:
        kf = PoseKalman([0.0, 0.0, 100.0, 0.0, 20.0, 0.0], np.eye(6) * 4.0, process_noise=0.01, adaptive_noise=[10, 1000], adaptive_bias=bias)
        for sign in signs:
            sigma = np.sqrt(np.diag(kf.covariance)[:5] + np.diag(cov))
            z = kf.state[:5] + 1.5 * sigma * sign
            kf.update(_estimate(z[:3], z[3], z[4], cov))
            kf.predict(np.zeros(3), np.eye(3))
        return kf.q_scale

    steady, alternating = np.ones((40, 5)), np.array([[1, -1, 1, -1, 1], [-1, 1, -1, 1, -1]] * 20)
    assert scale(False, steady) < 3.0 and scale(True, steady) > 10.0
    assert scale(True, alternating) < 3.0
    kf = PoseKalman([0.0, 0.0, 100.0, 0.0, 20.0, 0.0], np.eye(6) * 4.0, adaptive_noise=[10, 1000], adaptive_bias=True)
    kf._bias, kf._bias_rows = np.full(5, 3.0), (0, 1, 2, 3, 4)  # a drift's average, then a re-localization: it starts again
    kf.reset([0.0, 0.0, 100.0, 0.0, 20.0, 0.0], 4.0)
    assert kf._bias is None
    with pytest.raises(ConfigError, match="fusion.adaptive_bias"):
        PoseKalman(np.zeros(6), np.eye(6), adaptive_bias=True)  # without adaptive_noise


def test_a_reset_can_keep_the_attitude_it_does_not_measure():
    """reset(keep=...): the kept states keep their value, variance and correlation among themselves; the rest restart."""
    p0 = np.diag([4.0, 4.0, 9.0, 2.0, 3.0, 5.0])
    p0[4, 5] = p0[5, 4] = 1.5  # tilt and roll correlated
    p0[0, 4] = p0[4, 0] = 0.7  # and the tilt with x
    kf = PoseKalman([10.0, 20.0, 150.0, 30.0, 22.0, 3.0], p0)
    kf.reset([0.0, 0.0, 140.0, -40.0, 35.0, 0.0], [1.0, 1.0, 2.0, 3.0, 4.0, 6.0], keep=(TILT, ROLL))
    assert kf.state == pytest.approx([0.0, 0.0, 140.0, -40.0, 22.0, 3.0])
    p = kf.covariance[:6, :6]
    assert np.diag(p) == pytest.approx([1.0, 1.0, 2.0, 3.0, 3.0, 5.0]) and p[4, 5] == p[5, 4] == 1.5
    assert p[0, 4] == p[4, 0] == 0.0  # the restarted x no longer correlates with the kept tilt
    kf.reset([1.0, 2.0, 130.0, 10.0, 35.0, 0.0], 4.0)  # keep nothing: the whole pose restarts
    assert kf.state == pytest.approx([1.0, 2.0, 130.0, 10.0, 35.0, 0.0]) and np.diag(kf.covariance[:6, :6]) == pytest.approx([4.0] * 6)
    with pytest.raises(ValueError, match="keep"):
        kf.reset(np.zeros(6), 1.0, keep=(6,))


def test_fusion_refuses_a_key_it_does_not_have_and_knows_every_key_of_the_config():
    """A misspelt fusion key is a ConfigError naming it (not a flight run without it); FUSION_KEYS is conf/flight.yaml's group."""
    from omegaconf import OmegaConf

    from xview.fusion.filter import FUSION_KEYS, fusion_settings

    conf = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "flight.yaml")
    assert set(conf.fusion) == FUSION_KEYS
    fusion = {"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 1.0}
    fusion_settings(fusion)
    with pytest.raises(ConfigError, match=r"fusion\.gate_heading: not a key of fusion"):
        fusion_settings({**fusion, "gate_heading": 15.0})


def test_geoloc_refuses_a_key_it_does_not_have_and_knows_every_key_of_the_config():
    """A misspelt geoloc key is a ConfigError naming it, before the flight's VO runs; GEOLOC_KEYS is conf/flight.yaml's group."""
    from omegaconf import OmegaConf

    from xview.fusion.filter import fusion_settings
    from xview.fusion.simulate import correction_settings
    from xview.geoloc.localizer import GEOLOC_KEYS

    conf = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "flight.yaml")
    assert set(conf.geoloc) == GEOLOC_KEYS
    geoloc = OmegaConf.to_container(conf.geoloc)
    settings = fusion_settings({"init_variance": [1.0] * 6, "process_noise": 0.01, "correction_hz": 1.0})
    assert correction_settings(geoloc, settings)["k"] == geoloc["k"]
    with pytest.raises(ConfigError, match=r"geoloc\.softmin_tao: not a key of geoloc"):
        correction_settings({**geoloc, "softmin_tao": 0.3}, settings)


def test_travel_jacobian_angles_couples_only_a_variant_whose_fixes_measure_an_angle():
    """fusion.travel_jacobian=angles through fuse: the scene-only variant (its fixes: a position, no angle) is fused as with
    the key off, every other variant as with it on; a yawed VO and position fixes 2 m off, so that coupling shows."""
    from xview.errors import ConfigError
    from xview.fusion.filter import couples_travel, fuse, fusion_settings

    flight, vo = _yawed_vo_flight(5.0)

    def corrector(fl, i, state):
        return GeolocEstimate(flight.positions[i] + [2.0, 0.0, 0.0], float("nan"), float("nan"), np.diag([1.0, 1.0, 1.0, np.nan, np.nan]),
                              np.array([True, True, True, False, False]))  # fmt: skip

    fusion = {"init_variance": [1.0, 1.0, 1.0, 25.0, 4.0, 1.0], "process_noise": 0.01, "correction_hz": 4.0, "increments": "body"}
    off, _, _ = fuse(flight, vo, corrector, {**fusion, "travel_jacobian": False})
    on, _, _ = fuse(flight, vo, corrector, {**fusion, "travel_jacobian": True})
    assert np.abs(on - off).max() > 1e-3  # the coupling changes this flight
    for variant, same in (("vo_scene", off), ("vo_hybrid", on), ("vo_oracle", on), (None, on)):
        got, _, _ = fuse(flight, vo, corrector, {**fusion, "travel_jacobian": "angles"}, variant)
        np.testing.assert_array_equal(got, same)
    settings = fusion_settings({**fusion, "travel_jacobian": "angles"})
    assert not couples_travel(settings, "vo_scene") and couples_travel(settings, "vo_regression")
    position_only = fusion_settings({**fusion, "travel_jacobian": "angles", "components": ["x", "y", "z"]})
    assert not couples_travel(position_only, "vo_hybrid")  # no angle taken: nothing would hold the coupled orientation
    assert couples_travel(fusion_settings({**fusion, "travel_jacobian": "angles", "components": ["x", "y", "tilt"]}), "vo_hybrid")
    for bad, match in (("sometimes", "use true, false or angles"), (1, "use true, false or angles"), ("true", "use true"), (1.0, "use true")):
        with pytest.raises(ConfigError, match=match):
            fusion_settings({**fusion, "travel_jacobian": bad})
    with pytest.raises(ConfigError, match="needs fusion.increments=body"):
        fusion_settings({**fusion, "travel_jacobian": "angles", "increments": "world"})
