"""Weighted pose and covariance of one geolocalization correction (DESIGN §5, paper eq. 3–4)."""

import numpy as np
import pytest

from xview.geoloc.estimate import nearest_satellites, scene_only_pose, softmin_weights, weighted_pose
from xview.geometry import angle_diff_deg, ground_point, look_point_offset


def _inputs(k: int = 3):
    centres = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 50.0]])[:k]
    rel = np.array([[1.0, 2.0, 100.0], [-3.0, 4.0, 110.0], [5.0, -6.0, 120.0]])[:k]
    return centres, rel, np.array([10.0, 20.0, 30.0])[:k], np.array([5.0, 10.0, 20.0])[:k], np.array([1.0, 2.0, 4.0])[:k]


def test_weighted_pose_matches_hand_computation():
    centres, rel, heading, tilt, d = _inputs()
    # Three points span a plane: their position covariance is singular, so the
    # floor matters; a tiny one leaves the sample covariance unchanged.
    est = weighted_pose(centres, rel, heading, tilt, d, min_variance=(1e-6,) * 5)
    w = np.array([1.0, 0.5, 0.25])
    positions = np.array([[1.0, 2.0, 100.0], [47.0, 4.0, 110.0], [5.0, 44.0, 120.0]])
    np.testing.assert_allclose(est.position, (w[:, None] * positions).sum(0) / 1.75)
    rad = np.radians(heading)
    np.testing.assert_allclose(est.heading_deg, np.degrees(np.arctan2(w @ np.sin(rad), w @ np.cos(rad))))
    np.testing.assert_allclose(est.tilt_deg, (5.0 + 5.0 + 5.0) / 1.75)
    # Plain (unweighted) sample covariance, k − 1 normalisation, block diagonal.
    expected = np.zeros((5, 5))
    expected[:3, :3] = np.cov(positions.T)
    expected[3, 3] = (10.0**2 + 0.0 + 10.0**2) / 2  # deviations from the circular mean 20°
    expected[4, 4] = np.var(tilt, ddof=1)
    np.testing.assert_allclose(est.covariance, expected, atol=1e-5)
    assert est.measured.all() and est.measured.dtype == bool


def test_heading_mean_and_spread_across_the_seam():
    centres, rel, _, tilt, _ = _inputs(2)
    est = weighted_pose(centres, rel, np.array([170.0, -170.0]), tilt, np.array([1.0, 1.0]))
    assert abs(angle_diff_deg(est.heading_deg, 180.0)) < 1e-9
    assert -180.0 <= est.heading_deg < 180.0
    np.testing.assert_allclose(est.covariance[3, 3], 2 * 10.0**2)  # ±10° deviations, not ±170°


def test_closer_feature_distance_dominates():
    centres, rel, heading, tilt, _ = _inputs()
    est = weighted_pose(centres, rel, heading, tilt, np.array([1e-3, 10.0, 10.0]))
    np.testing.assert_allclose(est.position, [1.0, 2.0, 100.0], atol=0.1)
    assert abs(est.heading_deg - 10.0) < 0.01 and abs(est.tilt_deg - 5.0) < 0.01
    exact = weighted_pose(centres, rel, heading, tilt, np.array([0.0, 1.0, 1.0]))
    assert np.all(np.isfinite(exact.position))
    np.testing.assert_allclose(exact.position, [1.0, 2.0, 100.0], atol=1e-6)


@pytest.mark.parametrize(
    "rel",
    [
        np.array([[1.0, 2.0, 100.0]]),  # k = 1
        np.tile([1.0, 2.0, 100.0], (4, 1)),  # identical estimates
        np.array([[0.0, 0.0, 100.0], [10.0, 10.0, 110.0], [20.0, 20.0, 120.0]]),  # collinear: rank 1
    ],
)
def test_covariance_is_never_singular(rel):
    k = rel.shape[0]
    centres = np.zeros((k, 2))
    est = weighted_pose(centres, rel, np.full(k, 45.0), np.full(k, 10.0), np.ones(k), min_variance=(1.0, 2.0, 3.0, 4.0, 5.0))
    np.linalg.cholesky(est.covariance)
    assert np.all(np.diag(est.covariance) >= np.array([1.0, 2.0, 3.0, 4.0, 5.0]) - 1e-9)
    if k > 1:  # the floor only adds: M ⪰ the sample covariance
        assert np.linalg.eigvalsh(est.covariance[:3, :3] - np.cov(rel.T)).min() > -1e-9


def test_wrong_shapes_and_distances_raise():
    centres, rel, heading, tilt, d = _inputs()
    with pytest.raises(ValueError, match="rel"):
        weighted_pose(centres, rel[:, :2], heading, tilt, d)
    with pytest.raises(ValueError, match="distances"):
        weighted_pose(centres, rel, heading, tilt, -d)


def test_nearest_satellites_order_and_k_errors():
    gx, gy = np.meshgrid(np.arange(5) * 50.0, np.arange(4) * 50.0)
    db = np.column_stack([gx.ravel(), gy.ravel()])
    idx = nearest_satellites(db, np.array([60.0, 45.0]), 4)
    np.testing.assert_array_equal(idx, [6, 7, 1, 11])  # (50,50), (100,50), (50,0), (50,100)
    dist = np.hypot(*(db[idx] - [60.0, 45.0]).T)
    assert np.all(np.diff(dist) >= 0)
    for bad in (0, db.shape[0] + 1):
        with pytest.raises(ValueError, match=rf"geoloc\.k={bad}.*{db.shape[0]}"):
            nearest_satellites(db, np.array([0.0, 0.0]), bad)


def test_scene_only_pose_measures_horizontal_position_only():
    centres = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 50.0], [50.0, 50.0]])
    est = scene_only_pose(centres, np.array([1.0, 1.0, 1.0, 3.0]))
    np.testing.assert_array_equal(est.measured, [True, True, False, False, False])
    np.testing.assert_allclose(est.position[:2], [20.0, 20.0])  # weights 1, 1, 1, 1/3
    assert np.isnan(est.position[2]) and np.isnan(est.heading_deg) and np.isnan(est.tilt_deg)
    np.testing.assert_allclose(est.covariance[:2, :2], np.cov(centres.T))
    np.linalg.cholesky(est.covariance[:2, :2])


def test_softmin_weights_are_scale_free_and_sharpen_with_tau():
    d = np.array([0.30, 0.32, 0.35, 0.31])
    w = softmin_weights(d, 0.3)
    assert w.argmax() == 0 and np.all(np.diff(w[[0, 3, 1, 2]]) < 0)  # nearer looks heavier
    np.testing.assert_allclose(softmin_weights(10.0 * d + 3.0, 0.3), w)  # standardised: the feature scale does not matter
    sharp = softmin_weights(d, 0.01)
    assert sharp[0] / sharp.sum() > 0.99
    np.testing.assert_allclose(softmin_weights(np.full(3, 0.4), 0.3), 1.0)  # equal distances, equal weights
    with pytest.raises(Exception, match="softmin_tau"):
        softmin_weights(d, 0.0)


def test_look_point_from_the_network_and_from_the_centres():
    centres, rel, heading, tilt, d = _inputs()
    net = weighted_pose(centres, rel, heading, tilt, d)
    w = 1.0 / d
    positions = np.column_stack([centres + rel[:, :2], rel[:, 2]])
    np.testing.assert_allclose(net.look_point, w @ ground_point(positions, heading, tilt) / w.sum())  # each estimate's own look point, weighted
    np.testing.assert_allclose(net.look_point, w @ (centres + look_point_offset(rel, heading, tilt)) / w.sum())
    sharp = softmin_weights(d, 0.05)
    search = weighted_pose(centres, rel, heading, tilt, d, weights=sharp, look_point_from="centres")
    np.testing.assert_allclose(search.look_point, sharp @ centres / sharp.sum())
    np.testing.assert_allclose(search.position, sharp @ positions / sharp.sum())  # the pose takes the same weights
    assert np.linalg.eigvalsh(search.look_point_covariance).min() >= 1.0 - 1e-9  # floored (min_variance[:2] = 1 m²)
    floored = weighted_pose(centres, rel, heading, tilt, d, look_point_min_variance=(36.0, 49.0), look_point_from="centres")
    assert floored.look_point_covariance[0, 0] >= 36.0 - 1e-9 and floored.look_point_covariance[1, 1] >= 49.0 - 1e-9
    with pytest.raises(Exception, match="look_point_from"):
        weighted_pose(centres, rel, heading, tilt, d, look_point_from="sky")


def test_localizer_settings_from_a_geoloc_config_keep_the_defaults_of_absent_and_null_keys():
    """A geoloc node written before a key existed (absent) or with it null gets that key's default; given keys are typed."""
    from xview.geoloc.localizer import RING_M, LocalizerSettings

    old = LocalizerSettings.from_config({"k": 9})
    assert old == LocalizerSettings(search_passes=None) and old.ring_m == RING_M  # search_passes null: one pass, as 1
    nulls = LocalizerSettings.from_config({"k": 4, "weights": None, "softmin_tau": None, "look_point_from": None, "view_interpolation": None})
    assert (nulls.k, nulls.weights, nulls.softmin_tau, nulls.look_point_from, nulls.view_interpolation) == (4, "inverse", 0.3, "network", "area")
    given = LocalizerSettings.from_config({"k": "3", "ring_m": 15, "crops": "map", "weights": "softmin", "softmin_tau": "0.5", "search_passes": 2})
    assert (given.k, given.ring_m, given.crops, given.softmin_tau, given.search_passes) == (3, 15.0, "map", 0.5, 2)
    assert LocalizerSettings.from_config({"k": 9, "ring_m": [10, 20]}).ring_m == [10.0, 20.0]


def test_network_bias_fits_the_biases_by_estimated_tilt_and_takes_them_off():
    """Pairs whose altitude estimate is 4 m low and tilt 1.5° high below 20° of estimated tilt, and 2 m high above: the
    fit finds each window's mean, and taking it off leaves each window's mean error at zero (an identity at the windows'
    tilts, the linear interpolation between them)."""
    from xview.geoloc.calibration import AT_TILT_DEG, NetworkBias, bias_override, fit_bias

    rng = np.random.default_rng(0)
    tilt_true = rng.uniform(0.0, 45.0, 4000)
    z_true = rng.uniform(100.0, 200.0, 4000)
    tilt_hat = np.clip(tilt_true + 1.5 * (tilt_true < 20) + rng.normal(0, 0.3, 4000), 0, 50)
    z_hat = z_true + np.where(tilt_hat < 20, -4.0, 2.0) + rng.normal(0, 1.0, 4000)
    bias = fit_bias(tilt_hat, tilt_true, z_hat, z_true)
    assert bias.at_tilt_deg == AT_TILT_DEG
    np.testing.assert_allclose(bias.z_m, [-4.0, -4.0, 2.0, 2.0, 2.0], atol=0.25)
    np.testing.assert_allclose(bias.tilt_deg[:2], [1.5, 1.5], atol=0.1)
    rel = np.column_stack([np.zeros(5), np.zeros(5), np.full(5, 150.0)])
    fixed_rel, fixed_tilt = bias.apply(rel, np.array(AT_TILT_DEG))
    np.testing.assert_allclose(fixed_rel[:, 2], 150.0 - np.array(bias.z_m))
    np.testing.assert_allclose(fixed_tilt, np.array(AT_TILT_DEG) - np.array(bias.tilt_deg))
    np.testing.assert_array_equal(rel[:, 2], 150.0)  # the caller's array is left as it was
    assert bias.apply(rel[:1], np.array([0.5]))[1][0] == 0.0  # 0.5° less a bias of ~1.5°: no tilt below nadir
    again = NetworkBias.from_config("hybrid", bias.as_config())
    assert again == bias and bias_override({"hybrid": bias}).startswith("geoloc.network_bias={hybrid:{at_tilt_deg:[5,15,25,35,45],z_m:[")


@pytest.mark.parametrize(
    ("given", "match"),
    [
        ({"hybrid": [1, 2]}, "network_bias.hybrid=.*give"),
        ({"hybrid": {"at_tilt_deg": [5, 15], "z_m": [1.0], "tilt_deg": [0.0, 0.0]}}, "one bias at each"),
        ({"hybrid": {"at_tilt_deg": [15, 5], "z_m": [1.0, 1.0], "tilt_deg": [0.0, 0.0]}}, "must increase"),
        ({"hybrid": {"at_tilt_deg": [5, 15], "z_m": "1,2", "tilt_deg": [0.0, 0.0]}}, "z_m=.*finite numbers"),
        ({"hybrid": {"at_tilt_deg": [5, 15], "z_m": [1.0, float("nan")], "tilt_deg": [0.0, 0.0]}}, "z_m=.*finite numbers"),
        ({"scene": {"at_tilt_deg": [5], "z_m": [1.0], "tilt_deg": [0.0]}}, "network_bias.scene: not a camera network"),
        ([1.0], "give a mapping"),
    ],
)
def test_a_bad_network_bias_is_a_config_error_naming_the_key(given, match):
    from xview.errors import ConfigError
    from xview.geoloc.calibration import network_bias

    with pytest.raises(ConfigError, match=match):
        network_bias({"network_bias": given}, ("hybrid", "regression"))
    assert network_bias({"network_bias": None}, ("hybrid",)) == {}
