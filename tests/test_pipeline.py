"""Evaluation, cached geolocalization and the simulated flight, on tiny checkpoints."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from tests.conftest import ROOT, cfgs, train_cfg
from xview import geometry as G
from xview.errors import ConfigError, UserError
from xview.evaluation.pairs import evaluate
from xview.fusion.correctors import make_geolocalizer
from xview.fusion.flight import load_flight
from xview.fusion.simulate import simulate
from xview.geoloc.database import SatelliteDatabase
from xview.io import read_csv, read_image, write_image
from xview.provenance import code_version
from xview.sim import generate as gen
from xview.sim.flight import generate_flight
from xview.training.loop import train

DATA = [
    "dataset.camera.width_px=96",
    "dataset.camera.height_px=96",
    "dataset.satellite.size_px=64",
    "dataset.counts.train=8",
    "dataset.counts.val=4",
    "dataset.counts.test=4",
]
# The world's checkpoints are read, never resumed: the best epoch's weights (as every fit keeps them), and no last.ckpt
# (a full checkpoint of the paper's scene model holds its optimiser's state beside 456 MB of weights; tests/test_train.py covers resuming).
SHORT = (
    "debug=limit",
    "trainer.max_epochs=1",
    "trainer.limit_train_batches=1",
    "trainer.limit_val_batches=1.0",
    "test=false",
    "logger=csv",
    "~callbacks.last_checkpoint",
)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A tiny dataset with a flight and one checkpoint of each model."""
    root = tmp_path_factory.mktemp("pipeline")
    ds, fl = cfgs(*DATA)
    data = gen.generate(ds, root / "data" / "tiny", root=ROOT, progress=False)
    flight = generate_flight(ds, fl, data, progress=False)
    ckpts = {}
    for model in ("scene", "camera_hybrid", "camera_regression", "camera_polar_hybrid", "scene_polar"):
        out = root / "runs" / model
        result = train(
            train_cfg(
                root / "data",
                out,
                f"model={model}",
                *SHORT,
                *[f"dataset.{o.split('.', 1)[1]}" for o in DATA],
                "dataset.world.cuboid_m=320",
                "dataset.world.test=[detroit]",
                *_flight_geometry(),
            )
        )
        ckpts[model] = {"path": result["best_ckpt"], "metrics": result["metrics"]}
    return {"root": root, "data": data, "flight": flight, "ckpts": ckpts}


def _flight_geometry() -> list[str]:
    from tests.conftest import DATA as FLIGHT_DATA

    return [o for o in FLIGHT_DATA if "counts" not in o and "cuboid" not in o and "world.test" not in o]


def test_evaluate_agrees_with_the_validation_metrics_of_training(world, tmp_path):
    res = evaluate(
        {
            "data_dir": str(world["data"]),
            "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"],
            "regression_ckpt": world["ckpts"]["camera_regression"]["path"],
            "scene_ckpt": world["ckpts"]["scene"]["path"],
            "splits": ["val", "test"],
            "batch_size": 4,
            "num_workers": 0,
        },
        tmp_path,
    )
    for model, row in (("camera_hybrid", "hybrid"), ("camera_regression", "regression")):
        logged = world["ckpts"][model]["metrics"]
        for name in ("horizontal_m_mean", "vertical_m_mean", "heading_deg_mean", "tilt_deg_mean"):
            assert res["camera"][row]["val"][name] == pytest.approx(logged[f"val/{name}"], rel=1e-4, abs=1e-3), (model, name)
    assert res["scene"]["val"]["auroc"] == pytest.approx(world["ckpts"]["scene"]["metrics"]["val/auroc"], abs=1e-4)
    assert 0.0 <= res["scene"]["test"]["recall@1"] <= res["scene"]["test"]["recall@5"] <= 1.0
    table = (tmp_path / "table_i.md").read_text()
    assert "hybrid, test (unseen cities)" in table and "regression, validation (seen cities)" in table
    assert (tmp_path / "pairs_hybrid_test.csv").exists() and (tmp_path / "scene_distances_val.png").exists()
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written["camera"]["hybrid"]["test"] and written["code"] == code_version()  # the code that made the figures (xview.provenance)


def test_evaluate_puts_chance_and_classical_rows_beside_the_rotation_aware_networks(world, tmp_path):
    c = world["ckpts"]
    res = evaluate(
        {
            "data_dir": str(world["data"]),
            "jitter_data_dir": str(world["data"]),
            "hybrid_ckpt": c["camera_polar_hybrid"]["path"],
            "scene_ckpt": c["scene_polar"]["path"],
            "splits": ["val", "test"],
            "batch_size": 4,
            "num_workers": 0,
            "progress": False,
        },
        tmp_path,
    )
    chance = res["reference"]["chance"]["val"]
    s = world["data"]
    from xview.data.format import open_dataset

    split = open_dataset(s).splits["val"]
    assert chance["horizontal_m_mean"] == pytest.approx(np.hypot(split.rel[:, 0], split.rel[:, 1]).mean(), rel=1e-5)  # the centre predictor
    assert chance["vertical_m_mean"] == pytest.approx(np.abs(split.rel[:, 2] - split.rel[:, 2].mean()).mean(), rel=1e-4)
    assert 0.0 <= res["reference"]["classical"]["test"]["success_rate"] <= 1.0
    assert res["scene_reference"]["chance"]["test"]["auroc"] == 0.5 and res["scene_model"] == "ScenePolar"
    assert res["camera"]["hybrid"]["model"] == "CameraPolarHybrid" and "val_jitter" in res["camera"]["hybrid"]
    table = (tmp_path / "table_i.md").read_text()
    assert "chance, validation (seen cities)" in table and "classical (SIFT + RANSAC), test (unseen cities)" in table and "paper hybrid" in table
    assert "chance, test" in (tmp_path / "scene.md").read_text()


def test_evaluate_refuses_a_checkpoint_in_the_wrong_slot(world, tmp_path):
    with pytest.raises(ValueError, match="hybrid_ckpt=.*SceneModel checkpoint, not a CameraHybrid or CameraPolarHybrid"):
        evaluate(
            {"data_dir": str(world["data"]), "hybrid_ckpt": world["ckpts"]["scene"]["path"], "splits": ["val"], "batch_size": 4, "num_workers": 0}, tmp_path
        )


@pytest.mark.parametrize("variant,polar", [("vo_scene", False), ("vo_hybrid", False), ("vo_regression", False), ("vo_scene", True), ("vo_hybrid", True)])
def test_cached_geolocalization_equals_running_the_full_networks(world, variant, polar):
    ckpts = {
        "scene_ckpt": world["ckpts"]["scene_polar" if polar else "scene"]["path"],
        "hybrid_ckpt": world["ckpts"]["camera_polar_hybrid" if polar else "camera_hybrid"]["path"],
        "regression_ckpt": world["ckpts"]["camera_regression"]["path"],
    }
    db = SatelliteDatabase.load(world["flight"])
    geo = make_geolocalizer(variant, db, ckpts, {"k": 3})
    flight = load_flight(world["flight"])
    for i in (5, 40):
        img = read_image(flight.frames[i])
        a, b = geo.correct(img, flight.positions[i, :2]), geo.correct_naive(img, flight.positions[i, :2])
        np.testing.assert_allclose(a.position[a.measured[:3]], b.position[b.measured[:3]], rtol=1e-4, atol=1e-3)
        np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-3, atol=1e-3)
        if a.measured[3]:
            assert abs(a.heading_deg - b.heading_deg) < 1e-2 and abs(a.tilt_deg - b.tilt_deg) < 1e-3
    # Each database crop went through the satellite branches once: a repeated correction encodes nothing new.
    seen = geo.encoded_crops
    geo.correct(read_image(flight.frames[40]), flight.positions[40, :2])
    assert 3 <= seen == geo.encoded_crops


def test_the_flight_config_chooses_the_networks_view(world):
    """geoloc.view_interpolation reaches the geolocalizer: its view of a frame is network_view's with that interpolation."""
    from xview.data.views import network_view

    ckpts = {"scene_ckpt": world["ckpts"]["scene"]["path"], "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"]}
    db = SatelliteDatabase.load(world["flight"])
    flight = load_flight(world["flight"])
    frame = read_image(flight.frames[5])
    views = {}
    for interp in ("area", "linear"):
        geo = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 2, "view_interpolation": interp})
        views[interp] = geo.network_view(frame)
        assert np.array_equal(views[interp], network_view(frame, flight.meta["camera"], flight.meta["network_camera"], interp))
    assert views["area"].shape == views["linear"].shape and not np.array_equal(views["area"], views["linear"])
    with pytest.raises(ConfigError, match="geoloc.view_interpolation='cubic'"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 2, "view_interpolation": "cubic"})


def test_a_camera_network_can_be_floored_at_its_own_errors(world):
    """geoloc.network_min_variance gives one camera network floors of its own: its M never claims less than they say, the
    other network keeps geoloc.min_variance's; a misnamed network or a bad floor names the key."""
    ckpts = {
        "scene_ckpt": world["ckpts"]["scene"]["path"],
        "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"],
        "regression_ckpt": world["ckpts"]["camera_regression"]["path"],
    }
    db = SatelliteDatabase.load(world["flight"])
    frame = read_image(load_flight(world["flight"]).frames[5])
    shared, own = [1e-3] * 5, [1e6, 2e6, 3e6, 4e6, 5e6]  # own: far above any spread of k = 3 estimates, so M is the floors
    geoloc = {"k": 3, "min_variance": shared, "network_min_variance": {"regression": own}}
    variance = lambda variant, cfg: np.diag(make_geolocalizer(variant, db, ckpts, cfg).correct(frame, db.centres[0]).covariance)  # noqa: E731
    np.testing.assert_allclose(variance("vo_regression", geoloc), own)
    without = variance("vo_regression", {"k": 3, "min_variance": shared})
    assert np.all(without < np.array(own)) and not np.allclose(without, own)  # without the key: its own spread, the shared floors
    assert np.all(variance("vo_hybrid", geoloc) < np.array(own))  # the hybrid keeps the shared floors
    refused = (
        ({"scene": own}, r"network_min_variance\.scene: not a camera network"),
        ({"hybrid": [1.0, 2.0]}, r"network_min_variance\.hybrid=.*five floors"),
        ([1.0], "a mapping"),
        ({"regression": "12345"}, r"network_min_variance\.regression=.*five floors"),
        ({"regression": [1.0, 1.0, 1.0, 1.0, float("inf")]}, r"network_min_variance\.regression=.*five floors"),
    )
    for bad, match in refused:
        with pytest.raises(ConfigError, match=match):
            make_geolocalizer("vo_scene", db, ckpts, {"k": 3, "network_min_variance": bad})  # refused whichever variant runs


def test_k_larger_than_the_database_is_refused(world):
    db = SatelliteDatabase.load(world["flight"])
    with pytest.raises(ValueError, match=r"geoloc\.k=.*size of the satellite database"):
        make_geolocalizer("vo_scene", db, {"scene_ckpt": world["ckpts"]["scene"]["path"]}, {"k": len(db) + 1})


def test_flight_without_database_is_refused(world, tmp_path):
    with pytest.raises(FileNotFoundError, match="no satellite database"):
        SatelliteDatabase.load(tmp_path)


def _flight_cfg(world, **over) -> dict:
    cfg = {
        "flight_dir": str(world["flight"]),
        "scene_ckpt": world["ckpts"]["scene"]["path"],
        "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"],
        "regression_ckpt": world["ckpts"]["camera_regression"]["path"],
        "variants": ["vo", "vo_scene", "vo_regression", "vo_hybrid"],
        "geoloc": {"k": 2, "min_variance": [25.0, 25.0, 25.0, 4.0, 1.0]},
        "fusion": {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None},
        "vo": {"kind": "opencv", "align_distance_m": 100.0, "seed": 0, "params": {}},
    }
    cfg.update(over)
    return cfg


def test_simulate_flight_end_to_end_with_k_2(world, tmp_path):
    # The noise-model VO: this 80-frame, 5 Hz flight is too short for the real VO's
    # start-up (tests/test_vo.py and make demo run the real one).
    summary = simulate(_flight_cfg(world, vo={"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {}}), tmp_path)
    assert set(summary["results"]) == {"vo", "vo_scene", "vo_regression", "vo_hybrid"}
    for r in summary["results"].values():
        assert all(np.isfinite(v) for v in r.values())
        assert abs(r["horizontal_rmse_m"] ** 2 + r["vertical_rmse_m"] ** 2 - r["position_rmse_m"] ** 2) < 1e-6 * max(
            1.0, r["position_rmse_m"] ** 2
        )  # its two parts
    assert summary["stats"]["vo_hybrid"]["corrections"] > 0 and summary["stats"]["vo"]["corrections"] == 0
    assert json.loads((tmp_path / "table_ii.json").read_text())["code"] == code_version()
    # VO alone stays close over this short flight (it was aligned on the first 100 m).
    assert summary["results"]["vo"]["position_rmse_m"] < 20.0
    for f in ("table_ii.json", "table_ii.md", "trajectories.png", "errors.png", "trajectories.csv"):
        assert (tmp_path / f).exists(), f
    assert "VO + camera hybrid" in (tmp_path / "table_ii.md").read_text()
    assert summary["vo_output"] == "final" and "the filter read its final trajectory" in (tmp_path / "table_ii.md").read_text()
    assert list((tmp_path / "tensorboard").glob("events.*"))


def test_the_matcher_rows_run_the_flight_and_say_how_many_corrections_it_made(world, tmp_path):
    geoloc = {"k": 2, "min_variance": [25.0, 25.0, 25.0, 4.0, 1.0], "matcher": "sift", "matcher_min_inliers": 8}
    summary = simulate(
        _flight_cfg(
            world,
            variants=["vo", "vo_matcher", "vo_hybrid"],
            geoloc=geoloc,
            vo={"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {}, "output": "online"},
        ),
        tmp_path,
    )
    st = summary["stats"]
    assert st["vo_matcher"]["attempted"] == st["vo_hybrid"]["attempted"] > 0
    assert st["vo_matcher"]["corrections"] == st["vo_matcher"]["matched"] <= st["vo_matcher"]["attempted"]  # no match, no correction
    assert st["vo_hybrid"]["corrections"] == st["vo_hybrid"]["attempted"]  # the network where the matcher has nothing
    assert summary["matcher"]["kind"] == "sift" and summary["matcher"]["min_inliers"] == 8
    table = (tmp_path / "table_ii.md").read_text()
    assert "VO + matcher" in table and "Corrections from the matcher" in table and "with the matcher (sift" in table
    assert summary["vo_output"] == "online" and "`vo.output=online`" in table  # what the filter read, said beside the table


@pytest.mark.parametrize(
    ("geoloc", "match"),
    [
        ({"matcher": "orb"}, "geoloc.matcher='orb'"),
        ({"matcher": "sift", "matcher_min_inliers": 3}, "geoloc.matcher_min_inliers=3"),
        ({"matcher": "sift", "matcher_sigma": [1.0, 1.0]}, "geoloc.matcher_sigma"),
        ({"matcher": "sift", "matcher_min_inliers": 8, "matcher_confirm_min_inliers": 10}, "matcher_confirm_min_inliers=10"),  # as evaluate.py's rule
    ],
)
def test_bad_matcher_keys_name_themselves(world, geoloc, match):
    with pytest.raises(ConfigError, match=re.escape(match)):
        make_geolocalizer(
            "vo_hybrid",
            SatelliteDatabase.load(world["flight"]),
            {"scene_ckpt": world["ckpts"]["scene"]["path"], "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"]},
            {"k": 2, **geoloc},
        )


@pytest.mark.parametrize(
    ("fusion", "match"),  # a geoloc key is given as {"geoloc": {...}}
    [
        ({"keep_look_offset": "yes", "position": "look_point"}, "fusion.keep_look_offset='yes'"),
        ({"keep_look_offset": True}, "needs fusion.position=look_point"),
        ({"position": "ground"}, "fusion.position='ground'"),
        ({"increments": "map"}, "fusion.increments='map'"),
        ({"components": ["x", "w"]}, "fusion.components"),
        ({"correction_hz": 0.0}, "fusion.correction_hz=0.0"),
        ({"process_noise": [0.1, 0.1]}, "fusion.process_noise"),
        ({"init_variance": [1.0, -1.0, 1.0, 1.0, 1.0, 1.0]}, "fusion.init_variance"),
        ({"gate_chi2": -1.0}, "fusion.gate_chi2=-1.0"),
        ({"gate_chi2": "wide"}, "fusion.gate_chi2='wide'"),
        ({"vo_scale": [0.0, 1e-9]}, "fusion.vo_scale=[0.0, 1e-09]"),
        ({"geoloc": {"search_passes": 0}}, "geoloc.search_passes=0"),
        ({"geoloc": {"search_passes": 2}}, "needs geoloc.crops=map"),
    ],
)
def test_a_bad_fusion_key_fails_before_the_visual_odometry_runs(world, tmp_path, monkeypatch, fusion, match):
    """simulate checks every fusion key (and geoloc's search_passes, which only a summary reads without a network) first: a bad
    one is a ConfigError naming it, not a failure a minute later, after the VO."""
    import xview.fusion.simulate as fs  # where simulate() calls it

    def no_vo(*args, **kwargs):
        raise AssertionError("the VO ran before the fusion config was checked")

    monkeypatch.setattr(fs, "visual_odometry", no_vo)
    base = _flight_cfg(world, variants=["vo", "vo_oracle"], oracle={"horizontal_m": 2.0, "vertical_m": 1.0, "heading_deg": 1.0, "tilt_deg": 0.5})
    geoloc, fusion = fusion.get("geoloc", {}), {k: v for k, v in fusion.items() if k != "geoloc"}
    with pytest.raises(ConfigError, match=re.escape(match)):
        simulate({**base, "fusion": {**base["fusion"], **fusion}, "geoloc": {**base["geoloc"], **geoloc}}, tmp_path)
    assert not list(tmp_path.iterdir())  # nothing written


def test_a_kidnapped_start_is_found_again_by_relocalization_and_stays_lost_without_it(world, tmp_path):
    """fusion.start 300 m off with no heading: with fusion.relocalize the filter starts lost and restarts from the oracle's first pose."""
    oracle = {"horizontal_m": 2.0, "vertical_m": 1.0, "heading_deg": 1.0, "tilt_deg": 0.5, "seed": 0}
    vo = {"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {}}
    kidnap = {"offset_m": 300.0, "heading_known": False, "seed": 1}
    base = {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": 20.5, "start": kidnap}
    runs = {}
    for name, relocalize in (("off", None), ("on", {"lost_after": 2})):
        out = tmp_path / name
        summary = simulate(
            _flight_cfg(
                world,
                variants=["vo_oracle"],
                scene_ckpt=None,
                hybrid_ckpt=None,
                regression_ckpt=None,
                vo=vo,
                oracle=oracle,
                fusion={**base, "relocalize": relocalize},
            ),
            out,
        )
        runs[name] = summary
        traj = np.loadtxt(out / "trajectories.csv", delimiter=",", skiprows=1)
        truth = load_flight(world["flight"]).positions
        runs[name]["error"] = np.hypot(traj[:, 2] - truth[:, 0], traj[:, 3] - truth[:, 1])
    assert runs["off"]["error"][0] == pytest.approx(300.0) and runs["off"]["error"][-1] > 100.0  # gated: the true corrections look like outliers
    events = runs["on"]["stats"]["vo_oracle"]["events"]
    assert events[0]["event"] == "lost" and events[1]["event"] == "relocalized" and events[1]["t"] <= 1.0 + 1e-9  # at the first correction
    assert events[1]["error_m"] < 10.0 and runs["on"]["error"][int(events[1]["frame"]) :].max() < 15.0
    assert runs["on"]["start"] == {"offset_m": 300.0, "heading_known": False, "seed": 1} and runs["on"]["relocalize"]["lost_after"] == 2
    found = runs["on"]["results"]["vo_oracle"]
    assert found["relocalized_s"] <= 1.0 and found["after_horizontal_rmse_m"] < 10.0 and found["relocalizations"] >= 1
    assert "relocalized_s" not in runs["off"]["results"]["vo_oracle"] and "re-localized at 1 s" in (tmp_path / "on" / "table_ii.md").read_text()


class _FakeFlight:
    t = np.zeros(1)
    positions = np.zeros((1, 3))
    heading = np.zeros(1)


def test_a_relocalization_is_taken_once_enough_in_a_row_agree_as_the_vo_carries_them():
    from xview.fusion.filter import LostWatch
    from xview.geoloc.relocalize import RelocalizeSettings

    watch = LostWatch(RelocalizeSettings(confirm=2, confirm_m=50.0), lost=True)
    assert not watch.confirmed([500.0, 0.0], [0.0, 0.0])  # the first alone
    assert not watch.confirmed([-300.0, 200.0], [10.0, 0.0])  # elsewhere: the chain starts again from it
    assert watch.confirmed([-270.0, 230.0], [30.0, 20.0])  # 20 m on, the filter 20 m on: the same place, 14 m apart
    assert not watch.confirmed([0.0, 0.0], [0.0, 0.0])  # taken: the next episode starts afresh
    one = LostWatch(RelocalizeSettings(), lost=True)
    assert one.confirmed([1.0, 2.0], [0.0, 0.0])  # confirm = 1: the first is taken (the default)
    capped = LostWatch(RelocalizeSettings(max_jump_m=150.0), lost=True)
    assert capped.within_reach([900.0, 0.0], [0.0, 0.0])  # lost from the start (kidnapped): anywhere
    capped.relocalized(_FakeFlight(), 0, np.zeros(6))
    capped.lost = True  # then lost in flight: the VO has carried it, so only near where it is
    assert capped.within_reach([100.0, 100.0], [0.0, 0.0]) and not capped.within_reach([900.0, 0.0], [0.0, 0.0])
    turned = LostWatch(RelocalizeSettings(max_jump_m=150.0, max_turn_deg=45.0), lost=True)
    assert turned.within_reach([900.0, 0.0], [0.0, 0.0], 170.0, 0.0)  # from the start: any place, any heading
    turned.relocalized(_FakeFlight(), 0, np.zeros(6))
    turned.lost = True
    assert turned.within_reach([50.0, 0.0], [0.0, 0.0], 170.0, -170.0)  # 20 deg apart across the wrap: near enough
    assert not turned.within_reach([50.0, 0.0], [0.0, 0.0], 120.0, 0.0)  # near, but turned 120 deg: a look-alike
    assert not turned.within_reach([900.0, 0.0], [0.0, 0.0], 0.0, 0.0)
    with pytest.raises(ConfigError, match="max_turn_deg"):
        RelocalizeSettings.from_config({"max_turn_deg": 0})
    keeping = LostWatch(RelocalizeSettings(keep_within_m=25.0), lost=True)
    assert not keeping.where_it_was([10.0, 0.0], [0.0, 0.0])  # from the start: where the filter is says nothing
    keeping.relocalized(_FakeFlight(), 0, np.zeros(6))
    keeping.lost = True  # lost in flight: found 10 m from where the filter is, which was right and keeps its pose
    assert keeping.where_it_was([10.0, 0.0], [0.0, 0.0]) and not keeping.where_it_was([30.0, 0.0], [0.0, 0.0])
    keeping.relocalized(_FakeFlight(), 0, np.zeros(6), kept=True)
    assert keeping.events[-1]["kept"] and not keeping.lost and "kept" not in keeping.events[-2]
    assert not LostWatch(RelocalizeSettings(), lost=False).where_it_was([0.0, 0.0], [0.0, 0.0])  # off by default
    spaced = LostWatch(RelocalizeSettings(confirm=2, start_confirm_gap_s=5.0, start_confirm_along="fix"), lost=True, carry=lambda found, i: found[0])
    assert not spaced.confirmed([0.0, 0.0], [0.0, 0.0], 1.0, 10.0, 20)  # lost from the start: the chain is carried along each fix ...
    assert not spaced.due(3.0) and spaced.due(6.0)  # ... and spaced 5 s apart
    assert spaced.confirmed([5.0, 0.0], [0.0, 0.0], 6.0, 10.0, 120)
    spaced.relocalized(_FakeFlight(), 0, np.zeros(6))
    spaced.lost = True  # lost in flight: every correction, carried by the filter (no heading or frame needed)
    assert not spaced.confirmed([0.0, 0.0], [0.0, 0.0], 7.0) and spaced.due(7.5)
    with pytest.raises(ConfigError, match="start_confirm_along='vo'"):
        RelocalizeSettings.from_config({"start_confirm_along": "vo"})
    with pytest.raises(ConfigError, match="fusion.relocalize.agree_m='far': give a number"):
        RelocalizeSettings.from_config({"agree_m": "far"})
    with pytest.raises(ConfigError, match="fusion.relocalize.pool='vote'"):
        RelocalizeSettings.from_config({"pool": "vote"})
    with pytest.raises(ConfigError, match="fusion.relocalize.confirm=0"):
        RelocalizeSettings.from_config({"confirm": 0})


def test_a_relocalization_keeps_the_filters_tilt_unless_the_filter_takes_the_tilt_and_always_its_roll():
    """fusion.relocalize.attitude: filter keeps the roll (no correction measures it) and the tilt where fusion.components
    leaves it out; found restarts both from the found pose (its tilt, a level roll)."""
    from xview.fusion.filter import fusion_settings, kept_attitude
    from xview.fusion.kalman import ROLL, TILT

    base = {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6}
    settings = lambda **kw: fusion_settings({**base, **kw})  # noqa: E731
    assert kept_attitude(settings(relocalize={}, components=["x", "y", "z", "heading"])) == ()  # {} is off, as null
    assert kept_attitude(settings(relocalize={"lost_after": 2}, components=["x", "y", "z", "heading"])) == (TILT, ROLL)
    assert kept_attitude(settings(relocalize={"lost_after": 2}, components=None)) == (ROLL,)  # all five: the tilt is measured
    assert kept_attitude(settings(relocalize={"attitude": "found"}, components=["x", "y", "z", "heading"])) == ()
    with pytest.raises(ConfigError, match="fusion.relocalize.attitude='imu'"):
        settings(relocalize={"attitude": "imu"})


def test_only_strikes_that_point_the_same_way_say_lost_and_confirmations_are_spaced_in_time():
    from xview.fusion.filter import LostWatch
    from xview.geoloc.relocalize import RelocalizeSettings

    flight, small = _FakeFlight(), np.eye(6)  # sigma 1 m: only the strikes can say lost
    scattered = LostWatch(RelocalizeSettings(lost_after=3, lost_agree_m=30.0))
    for xy in ([80.0, 0.0], [-60.0, 40.0], [10.0, -90.0], [70.0, 70.0]):  # wrong corrections over a good VO: each elsewhere
        scattered.corrected(flight, 0, False, 99.0, small, np.array(xy))
    assert not scattered.lost and scattered.strikes == 1
    counting = LostWatch(RelocalizeSettings(lost_after=3))  # without lost_agree_m the same four strikes say lost
    for xy in ([80.0, 0.0], [-60.0, 40.0], [10.0, -90.0]):
        counting.corrected(flight, 0, False, 99.0, small, np.array(xy))
    assert counting.lost
    off = LostWatch(RelocalizeSettings(lost_after=3, lost_agree_m=30.0))
    for xy in ([80.0, 0.0], [95.0, 10.0], [88.0, -5.0]):  # the filter ~90 m off: every correction says so
        off.corrected(flight, 0, False, 99.0, small, np.array(xy))
    assert off.lost and off.events[-1]["event"] == "lost"
    broken = LostWatch(RelocalizeSettings(lost_after=2, lost_agree_m=30.0))
    broken.corrected(flight, 0, False, 99.0, small, np.array([80.0, 0.0]))
    broken.corrected(flight, 0, True, 1.0, small, np.array([1.0, 0.0]))  # a good correction between them ends the run
    broken.corrected(flight, 0, False, 99.0, small, np.array([82.0, 0.0]))
    assert not broken.lost
    spaced = LostWatch(RelocalizeSettings(confirm=2, confirm_gap_s=5.0), lost=True)
    assert spaced.due(1.0) and not spaced.confirmed([300.0, 0.0], [0.0, 0.0], 1.0)
    assert not spaced.due(3.0) and spaced.due(6.0)  # the next try waits 5 s of flight: another view of the ground
    assert spaced.confirmed([310.0, 0.0], [0.0, 0.0], 6.0) and spaced.due(7.0)
    with pytest.raises(ConfigError, match="lost_agree_m"):
        RelocalizeSettings.from_config({"lost_agree_m": 0})
    with pytest.raises(ConfigError, match="confirm_gap_s"):
        RelocalizeSettings.from_config({"confirm_gap_s": -1})


def test_a_chain_carried_along_each_fixs_own_heading_confirms_the_place_whatever_the_filters_heading():
    """confirm_along=fix: an earlier re-localization is carried by the VO's motion turned to its own heading (vo_carry), so
    two fixes of the right place agree though the lost filter flies another way; a look-alike whose next fix is elsewhere
    does not; the default (filter) carries them by the filter, which a wrong heading sends astray."""
    from xview.fusion.filter import LostWatch, vo_carry
    from xview.geoloc.relocalize import RelocalizeSettings
    from xview.vo import VOTrajectory

    n, heading = 101, 30.0  # the VO flies 1 m a frame on heading 30° (clockwise from +y)
    along = np.array([np.sin(np.radians(heading)), np.cos(np.radians(heading))])
    positions = np.column_stack([np.arange(n)[:, None] * along, np.full(n, 150.0)])
    vo = VOTrajectory(positions, G.rotation_wc(np.full(n, heading), np.full(n, 20.0)), np.zeros(n, bool), np.arange(n))
    carry = vo_carry(vo)
    true_heading = 120.0  # the place found at (500, 0), its camera heading 120°: 100 frames on it lies 100 m along 120°
    there = np.array([500.0, 0.0]) + 100.0 * np.array([np.sin(np.radians(true_heading)), np.cos(np.radians(true_heading))])
    np.testing.assert_allclose(carry((np.array([500.0, 0.0]), true_heading, 0), 100), there, atol=1e-9)
    fix = LostWatch(RelocalizeSettings(confirm=2, confirm_m=20.0, confirm_along="fix"), lost=True, carry=carry)
    filter_xy = np.array([0.0, 0.0]) + 100.0 * along  # the lost filter flew the VO's way, 90° off the truth
    assert not fix.confirmed([500.0, 0.0], [0.0, 0.0], 0.0, true_heading, 0)
    assert fix.confirmed(there + 5.0, filter_xy, 5.0, true_heading, 100)  # the same place, 7 m from where it was carried
    by_filter = LostWatch(RelocalizeSettings(confirm=2, confirm_m=20.0), lost=True)
    assert not by_filter.confirmed([500.0, 0.0], [0.0, 0.0], 0.0)
    assert not by_filter.confirmed(there + 5.0, filter_xy, 5.0)  # carried by the filter's wrong heading: 141 m apart
    lookalike = LostWatch(RelocalizeSettings(confirm=2, confirm_m=20.0, confirm_along="fix"), lost=True, carry=carry)
    assert not lookalike.confirmed([-400.0, 300.0], [0.0, 0.0], 0.0, 300.0, 0)
    assert not lookalike.confirmed([-420.0, 240.0], filter_xy, 5.0, 300.0, 100)  # its next fix is not where its motion went
    with pytest.raises(ConfigError, match="confirm_along='vo'"):
        RelocalizeSettings.from_config({"confirm_along": "vo"})


def test_a_kidnapped_starts_relocalization_bounds_the_next_only_once_it_has_held():
    """hold_after: lost again before hold_after corrections in a row held, the filter may restart anywhere (its first
    re-localization may have been a look-alike); once they have, only within max_jump_m of where its VO carried it."""
    from xview.fusion.filter import LostWatch
    from xview.geoloc.relocalize import RelocalizeSettings

    flight, small, far, near = _FakeFlight(), np.eye(6), [900.0, 0.0], [100.0, 100.0]
    watch = LostWatch(RelocalizeSettings(max_jump_m=150.0, hold_after=3), lost=True)
    watch.relocalized(flight, 0, np.zeros(6))
    for applied in (True, True, False, True, True):  # a strike starts the run again: 2 held of 3
        watch.corrected(flight, 0, applied, 1.0 if applied else 99.0, small)
    watch.lost = True
    assert watch.within_reach(far, [0.0, 0.0])  # not yet held: anywhere
    watch.relocalized(flight, 0, np.zeros(6))  # still from the start: the run of 3 again
    for _ in range(3):
        watch.corrected(flight, 0, True, 1.0, small)
    watch.lost = True
    assert watch.within_reach(near, [0.0, 0.0]) and not watch.within_reach(far, [0.0, 0.0])  # held: bounded
    with pytest.raises(ConfigError, match="hold_after"):
        RelocalizeSettings.from_config({"hold_after": -1})


def test_the_pooled_candidates_agree_in_look_point_and_with_agree_deg_in_heading():
    """One place seen at two headings: one group by look point alone, two with ``agree_deg`` (the larger is pooled)."""
    from xview.geoloc.relocalize import RelocalizeSettings, pooled_candidates

    looks = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 12.0], [500.0, 0.0]])
    heading = np.array([100.0, 10.0, 8.0, 100.0])  # the best-ranked disagrees with the two beside it by 90 deg
    np.testing.assert_array_equal(pooled_candidates(looks, heading, RelocalizeSettings(agree_m=60.0, pool="best")), [True, True, True, False])
    by_heading = RelocalizeSettings.from_config({"agree_m": 60.0, "agree_deg": 30.0, "pool": "consensus"})
    np.testing.assert_array_equal(pooled_candidates(looks, heading, by_heading), [False, True, True, False])
    wrapped = np.array([179.0, -179.0, -170.0, 0.0])  # across ±180 they agree
    np.testing.assert_array_equal(pooled_candidates(looks, wrapped, by_heading), [True, True, True, False])
    for bad in (0, 181):
        with pytest.raises(ConfigError, match="agree_deg"):
            RelocalizeSettings.from_config({"agree_deg": bad})


def test_the_network_relocalizer_ranks_the_whole_database_and_pools_the_agreeing_candidates(world):
    from xview.geoloc.relocalize import Relocalizer, RelocalizeSettings

    db = SatelliteDatabase.load(world["flight"])
    g = make_geolocalizer("vo_hybrid", db, {"scene_ckpt": world["ckpts"]["scene"]["path"], "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"]}, {"k": 2})
    frame = read_image(load_flight(world["flight"]).frames[10])
    found = Relocalizer(g, RelocalizeSettings(candidates=4))(frame)
    assert found.measured.all() and np.isfinite(found.vector).all()
    pooled = Relocalizer(g, RelocalizeSettings(candidates=4, pool="consensus", agree_m=1e6))(frame)  # one group of all four: best's too
    np.testing.assert_allclose(pooled.vector, Relocalizer(g, RelocalizeSettings(candidates=4, agree_m=1e6))(frame).vector)
    assert g.encoded_crops == len(db)  # every crop ranked, once
    with pytest.raises(ConfigError, match="needs a camera network"):
        Relocalizer(make_geolocalizer("vo_scene", db, {"scene_ckpt": world["ckpts"]["scene"]["path"]}, {"k": 2}), RelocalizeSettings())


def test_the_relocalizer_can_rank_map_crops_on_a_grid_indexed_once(world):
    """``grid_m``: the candidates are crops cut from the flight's map every grid_m metres, each wholly inside it, their
    scene codes indexed once (shared by a second relocalizer of the same scene network); the pose pools as before.
    Without the map (crops=grid) it says which key to set, as does a grid_m that is not > 0."""
    from xview.geoloc.database import SatelliteMap
    from xview.geoloc.relocalize import Relocalizer, RelocalizeSettings

    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": world["ckpts"]["scene"]["path"], "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"]}
    g = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "map", "ring_m": 12.0})
    first = Relocalizer(g, RelocalizeSettings(candidates=4, grid_m=20.0))
    centres, codes = first.grid
    side, m = float(g.satellite["side_m"]), SatelliteMap.load(world["flight"])
    assert len(centres) == len(codes) > 4 and all(m.contains(c, side) for c in centres)
    steps = np.diff(np.unique(np.round(centres[:, 0], 6)))
    np.testing.assert_allclose(steps, 20.0)
    again = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "map", "ring_m": 12.0})  # the same checkpoint loaded again
    assert Relocalizer(again, RelocalizeSettings(candidates=4, grid_m=20.0)).grid[1] is codes  # indexed once
    assert Relocalizer(g, RelocalizeSettings(candidates=4, grid_m=25.0)).grid[1] is not codes  # another grid, another index
    found = first(read_image(load_flight(world["flight"]).frames[10]))
    assert found.measured.all() and np.isfinite(found.vector).all() and g.encoded_crops == 0  # no database crop was used
    with pytest.raises(ConfigError, match="geoloc.crops=map"):
        Relocalizer(make_geolocalizer("vo_hybrid", db, ckpts, {"k": 2}), RelocalizeSettings(grid_m=20.0))
    with pytest.raises(ConfigError, match="grid_m"):
        RelocalizeSettings.from_config({"grid_m": 0})


def test_a_map_index_is_kept_beside_the_map_and_read_by_a_later_run(world, monkeypatch):
    """The crops' scene features go beside the map (one file per map, grid and network): a later process (here: the
    in-process indexes cleared) reads the same codes without running the network, and a damaged file is built again."""
    import xview.geoloc.relocalize as R

    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": world["ckpts"]["scene"]["path"], "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"]}
    g = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "map", "ring_m": 12.0})
    for old in Path(world["flight"]).glob("relocalize_index_*.npz"):  # another test's index: this one must write its own
        old.unlink()
    monkeypatch.setattr(R, "_INDEXES", {})
    centres, codes = R.map_index(g, 30.0)
    kept = list(Path(world["flight"]).glob("relocalize_index_*.npz"))
    assert kept and not list(Path(world["flight"]).glob(".relocalize_index_*"))  # written whole, no temporary left
    monkeypatch.setattr(R, "_INDEXES", {})
    monkeypatch.setattr(g.scene, "sat_features", lambda *a: pytest.fail("the kept index was not read"))
    centres2, codes2 = R.map_index(g, 30.0)
    np.testing.assert_array_equal(centres2, centres)
    assert torch.equal(codes2, codes)
    monkeypatch.undo()
    monkeypatch.setattr(R, "_INDEXES", {})
    path = R._index_file(g.sat_map, R._index_key(g, 30.0))
    whole = path.read_bytes()
    for damaged in (b"not an index", whole[: len(whole) // 2]):  # not a zip; a zip cut short (an interrupted copy)
        monkeypatch.setattr(R, "_INDEXES", {})
        path.write_bytes(damaged)
        assert torch.equal(R.map_index(g, 30.0)[1], codes)  # built again, and kept again
        assert np.load(path)["centres"].shape == centres.shape


def test_the_oracle_row_beats_a_drifting_vo_and_needs_no_network(world, tmp_path):
    """Truth + Table I noise at 1 Hz: the filter must pull a drifting VO back (a test of the fusion alone)."""
    drift = {"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {"sigma_p": 1.0, "sigma_deg": 0.3, "scale_bias": 0.2}}
    oracle = {"horizontal_m": 2.0, "vertical_m": 1.0, "heading_deg": 1.0, "tilt_deg": 0.5, "seed": 0}
    fusion = {"correction_hz": 1.0, "process_noise": 1.0, "init_variance": [1.0] * 6, "gate_chi2": None}  # a filter that expects this VO's drift
    summary = simulate(
        _flight_cfg(world, variants=["vo", "vo_oracle"], scene_ckpt=None, hybrid_ckpt=None, regression_ckpt=None, vo=drift, oracle=oracle, fusion=fusion),
        tmp_path,
    )
    r = summary["results"]
    assert r["vo_oracle"]["position_rmse_m"] < 0.5 * r["vo"]["position_rmse_m"]
    assert "VO + oracle" in (tmp_path / "table_ii.md").read_text()
    # The corrections' own errors are the oracle's: a mean horizontal error of horizontal_m (Rayleigh), σ = that / √(π/2).
    st = summary["stats"]["vo_oracle"]
    n = st["corrections"]
    assert n >= 10 and abs(st["correction_horizontal_m"] - 2.0) < 2.0 * 0.52 / np.sqrt(n) * 3 + 0.1
    assert abs(st["correction_sigma_m"] - 2.0 / np.sqrt(np.pi / 2)) < 1e-9
    assert abs(st["correction_heading_deg"] - 1.0) < 0.5
    # Against the predictions they corrected: the oracle's fixes do not depend on where the filter is, so those nearer the
    # truth than their prediction are the share of predictions further off than the fixes (most, over this VO's drift).
    assert st["correction_prior_m"] > st["correction_horizontal_m"] and 0.5 < st["correction_closer"] <= 1.0
    assert "σ claimed by M" in (tmp_path / "table_ii.md").read_text()
    assert f"{100 * st['correction_closer']:.0f} %" in (tmp_path / "table_ii.md").read_text()
    assert "correction_horizontal_m" not in summary["stats"]["vo"]
    # The correction log: one row per correction, the truth of its frame beside the estimate, and its plot.
    rows = read_csv(tmp_path / "corrections.csv")
    assert {r["variant"] for r in rows} == {"vo_oracle"} and len(rows) == n
    flight = load_flight(world["flight"])
    for r in rows[:5]:
        i = int(float(r["frame"]))
        np.testing.assert_allclose([float(r[f"{c}_true"]) for c in ("x", "y", "z")], flight.positions[i], atol=1e-3)
        assert float(r["applied"]) == 1.0 and abs(float(r["x_est"]) - float(r["x_true"])) < 6 * 2.0
    assert (tmp_path / "corrections.png").exists()


def test_the_vo_scale_state_learns_a_vo_that_overmeasures_its_travel(world, tmp_path):
    """fusion.vo_scale: over a VO whose every step is 20 % too long, the seventh state finds the VO's scale from the
    oracle's corrections (k toward 1/1.2), the fused camera ends closer to the truth than the six-state filter's, and
    the summary and Table II say so."""
    drift = {"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {"sigma_p": 0.01, "sigma_deg": 0.01, "scale_bias": 0.2}}
    oracle = {"horizontal_m": 2.0, "vertical_m": 1.0, "heading_deg": 1.0, "tilt_deg": 0.5, "seed": 0}
    fusion = {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None, "components": ["x", "y", "z"]}
    runs = {}
    for name, scale in (("six", None), ("seven", [0.05, 1e-6])):
        runs[name] = simulate(_flight_cfg(world, variants=["vo", "vo_oracle"], vo=drift, oracle=oracle, fusion={**fusion, "vo_scale": scale}), tmp_path / name)
    six, seven = runs["six"], runs["seven"]
    assert seven["vo_scale"] == [0.05, 1e-6] and six["vo_scale"] is None
    k = seven["stats"]["vo_oracle"]["vo_scale_final"]
    assert k < 0.95 and "vo_scale_final" not in six["stats"]["vo_oracle"] and "vo_scale_final" not in seven["stats"]["vo"]
    assert seven["results"]["vo_oracle"]["horizontal_rmse_m"] < six["results"]["vo_oracle"]["horizontal_rmse_m"]
    text = (tmp_path / "seven" / "table_ii.md").read_text()
    assert "the VO's scale a seventh state (σ 22.4 % at the start)" in text and f"scaled at the end of the flight by {k:.3f} (VO + oracle" in text
    assert "seventh state" not in (tmp_path / "six" / "table_ii.md").read_text()


def test_compare_flights_puts_each_configuration_beside_each_flight(world, tmp_path):
    """python -m xview.results.compare_flights: runs that differ only in the flight share a row, each flight is a column, the mean
    closes a row that ran them all, VO alone is one row where every configuration shares it; bad folders are named."""
    from xview.errors import DataNotFoundError
    from xview.results.compare_flights import main as compare_flights

    ds, fl = cfgs(*DATA, "flight.seed=1", "flight.name=second")
    second = generate_flight(ds, fl, world["data"], progress=False)
    drift = {"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {"sigma_p": 0.01, "sigma_deg": 0.01, "scale_bias": 0.2}}
    oracle = {"horizontal_m": 2.0, "vertical_m": 1.0, "heading_deg": 1.0, "tilt_deg": 0.5, "seed": 0}
    fusion = {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None, "components": ["x", "y", "z"]}
    runs = {}
    for flight in (world["flight"], second):
        for scale in (None, [0.05, 1e-6]):
            words = [
                f"flight_dir={flight}",
                "variants=[vo,vo_oracle]",
                *([] if scale is None else ["fusion.vo_scale=[0.05,1e-6]"]),
                f"hydra.run.dir=out/{flight.name}",
            ]
            out = tmp_path / f"{flight.name}_{'seven' if scale else 'six'}"
            cfg = _flight_cfg(world, flight_dir=str(flight), variants=["vo", "vo_oracle"], vo=drift, oracle=oracle, fusion={**fusion, "vo_scale": scale})
            runs[flight.name, scale is not None] = (out, simulate(cfg, out, " ".join(["python simulate_flight.py", *words])))
    md = tmp_path / "flights.md"
    text = compare_flights([str(out) for out, _ in runs.values()] + ["--out", str(md)])
    assert md.read_text() == text and text.startswith("Generated by `python -m xview.results.compare_flights ")
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    city = runs[second.name, False][1]["city"]
    assert rows[0] == f"| variant | keys | {city} ({world['flight'].name}) | {city} (second) | mean |"
    vo = [r for r in rows if r.startswith("| VO |")]
    assert len(vo) == 1 and "(every row's)" in vo[0]  # the same noise-model VO under both configurations
    six, seven = (
        next(r for r in rows if r.startswith("| VO + oracle") and cond(r))
        for cond in (lambda r: "vo_scale" not in r, lambda r: "`fusion.vo_scale=[0.05,1e-6]`" in r)
    )
    for row, on in ((six, False), (seven, True)):
        res = [runs[name, on][1]["results"]["vo_oracle"] for name in (world["flight"].name, second.name)]
        for r in res:
            assert f"{r['position_rmse_m']:.2f} ({r['horizontal_rmse_m']:.2f} / {r['vertical_rmse_m']:.2f})" in row
        assert row.endswith(f"| {(res[0]['position_rmse_m'] + res[1]['position_rmse_m']) / 2:.2f} |")
    assert f"k {runs[second.name, True][1]['stats']['vo_oracle']['vo_scale_final']:.3f}" in seven and ", k " not in six
    assert "(the shared overrides)" in six and "variants=[vo,vo_oracle]" not in six  # what every run shares is said once, above the table
    assert "VO 141.8 m" in text.split("| variant")[0]  # the paper's Table II beside it
    # --report: the second flight after the mean and out of it (the mean is the first flight's alone).
    reported = compare_flights([str(out) for out, _ in runs.values()] + ["--report", "second"])
    rows = [line for line in reported.splitlines() if line.startswith("| ")]
    assert rows[0] == f"| variant | keys | {city} ({world['flight'].name}) | mean | {city} (second) |"
    res = [runs[name, True][1]["results"]["vo_oracle"] for name in (world["flight"].name, second.name)]
    seven = next(r for r in rows if r.startswith("| VO + oracle") and "vo_scale" in r)
    assert f"| {res[0]['position_rmse_m']:.2f} | {res[1]['position_rmse_m']:.2f} (" in seven and "only reports (`--report`)" in reported
    with pytest.raises(UserError, match="--report nowhere: no run flew it"):
        compare_flights([str(out) for out, _ in runs.values()] + ["--report", "nowhere"])
    with pytest.raises(UserError, match="nothing is left to average"):
        compare_flights([str(out) for out, _ in runs.values()] + ["--report", "second", world["flight"].name])
    only = compare_flights([str(runs[second.name, True][0]), "--variants", "vo_oracle"])
    assert "| VO |" not in only and only.count("| VO + oracle") == 1
    with pytest.raises(DataNotFoundError, match=re.escape(str(tmp_path / "nothing" / "table_ii.json"))):
        compare_flights([str(tmp_path / "nothing")])
    twice = runs[second.name, True][0]
    with pytest.raises(UserError, match="with the same overrides"):
        compare_flights([str(twice), str(twice)])
    with pytest.raises(UserError, match="--variants vo_nope"):
        compare_flights([str(twice), "--variants", "vo_nope"])


def test_the_look_point_oracle_feeds_a_look_point_filter(world, tmp_path):
    """oracle.look_point_m: each oracle correction carries the true look point plus noise of that mean error, and a
    fusion.position=look_point filter takes it: with a precise look point and camera positions 40 m off on average, the
    fused camera stays far closer than the same filter fed the camera positions alone."""
    oracle = {"horizontal_m": 40.0, "vertical_m": 1.0, "heading_deg": 1.0, "tilt_deg": 0.5, "seed": 0}
    fusion = {
        "correction_hz": 1.0,
        "process_noise": 1.0,
        "init_variance": [1.0] * 6,
        "gate_chi2": None,
        "position": "look_point",
        "components": None,
    }  # the heading too: this VO drifts by 25°
    drift = {"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {"sigma_p": 1.0, "sigma_deg": 0.3, "scale_bias": 0.2}}
    runs = {}
    for name, look in (("camera", None), ("look", 1.0)):
        cfg = _flight_cfg(world, variants=["vo", "vo_oracle"], vo=drift, oracle={**oracle, "look_point_m": look}, fusion=fusion)
        runs[name] = simulate(cfg, tmp_path / name)
    look, camera = runs["look"], runs["camera"]
    assert look["oracle_look_point_m"] == 1.0 and camera["oracle_look_point_m"] is None
    assert look["results"]["vo_oracle"]["horizontal_rmse_m"] < 0.5 * camera["results"]["vo_oracle"]["horizontal_rmse_m"]
    st = look["stats"]["vo_oracle"]
    assert abs(st["correction_look_point_m"] - 1.0) < 0.5  # the look points' own mean error (Rayleigh, a few dozen draws)
    assert "correction_look_point_m" not in camera["stats"]["vo_oracle"] or not np.isfinite(camera["stats"]["vo_oracle"]["correction_look_point_m"])
    with pytest.raises(ConfigError, match="oracle.look_point_m=-2.0"):
        simulate(_flight_cfg(world, variants=["vo", "vo_oracle"], vo=drift, oracle={**oracle, "look_point_m": -2.0}, fusion=fusion), tmp_path / "bad")


def test_camera_variants_search_around_the_look_point(world):
    """DESIGN §5: the k crops nearest to g(p, ψ, θ) for the camera variants, nearest to p for the scene-only one."""
    from xview.geoloc.estimate import nearest_satellites

    c = world["ckpts"]
    db = SatelliteDatabase.load(world["flight"])
    state = np.array([3.0, -4.0, 100.0, 60.0, 12.0])
    g = G.ground_point(state[:3], state[3], state[4])
    hybrid = make_geolocalizer("vo_hybrid", db, {"scene_ckpt": c["scene"]["path"], "hybrid_ckpt": c["camera_hybrid"]["path"]}, {"k": 3})
    scene = make_geolocalizer("vo_scene", db, {"scene_ckpt": c["scene"]["path"]}, {"k": 3})
    np.testing.assert_allclose(hybrid.search_centre(state), g)
    np.testing.assert_allclose(scene.search_centre(state), state[:2])
    assert np.linalg.norm(g - state[:2]) > 20  # z·tanθ: the two are far apart
    assert list(nearest_satellites(db.centres, hybrid.search_centre(state), 3)) != list(nearest_satellites(db.centres, state[:2], 3))


def test_camera_variants_keep_only_the_candidates_near_the_look_point(world):
    """geoloc.max_offset_m: of the k nearest crops the camera variants keep those within it (the nearest always); the scene-only variant all k."""
    c = world["ckpts"]
    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": c["scene"]["path"], "hybrid_ckpt": c["camera_hybrid"]["path"]}
    prior = db.centres[len(db) // 2] + np.array([7.0, -4.0])
    every = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 6}).candidates(prior)
    dist = np.linalg.norm(db.centres[every] - prior, axis=1)
    assert len(every) == 6 and np.all(np.diff(dist) >= 0)
    radius = 0.5 * (dist[1] + dist[2])
    near = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 6, "max_offset_m": radius}).candidates(prior)
    assert list(near) == list(every[:2])
    assert list(make_geolocalizer("vo_hybrid", db, ckpts, {"k": 6, "max_offset_m": 0.1}).candidates(prior)) == [every[0]]
    assert len(make_geolocalizer("vo_scene", db, {"scene_ckpt": c["scene"]["path"]}, {"k": 6, "max_offset_m": 0.1}).candidates(prior)) == 6
    with pytest.raises(ConfigError, match="max_offset_m"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 6, "max_offset_m": -5.0})


def test_map_crops_centre_on_the_search_centre_and_equal_the_full_networks(world, tmp_path):
    """geoloc.crops=map: the camera variants cut k crops from satmap.png, the first on the search centre, the rest on a ring."""
    c = world["ckpts"]
    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": c["scene_polar"]["path"], "hybrid_ckpt": c["camera_polar_hybrid"]["path"]}
    geo = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 5, "crops": "map", "ring_m": 12.0})
    flight = load_flight(world["flight"])
    prior = flight.positions[40, :2] + np.array([3.0, -2.0])
    centres = geo.map_centres(prior)
    np.testing.assert_allclose(centres[0], prior)
    np.testing.assert_allclose(np.linalg.norm(centres[1:] - prior, axis=1), 12.0)
    img = read_image(flight.frames[40])
    a, b = geo.correct(img, prior), geo.correct_naive(img, prior)
    np.testing.assert_allclose(a.position[a.measured[:3]], b.position[b.measured[:3]], rtol=1e-4, atol=1e-3)
    assert abs(a.heading_deg - b.heading_deg) < 1e-2
    # The scene-only variant keeps the grid (its estimate is the crops' weighted centre).
    assert not make_geolocalizer("vo_scene", db, {"scene_ckpt": c["scene"]["path"]}, {"k": 3, "crops": "map"}).uses_map
    # Through the flight: each correction's crops are cut where the filter predicts the look point.
    summary = simulate(
        _flight_cfg(
            world,
            variants=["vo", "vo_hybrid"],
            geoloc={"k": 3, "crops": "map", "ring_m": 10.0, "min_variance": [25.0, 25.0, 25.0, 4.0, 1.0]},
            vo={"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {}},
            **ckpts,
        ),
        tmp_path,
    )
    assert summary["crops"] == "map" and summary["stats"]["vo_hybrid"]["corrections"] > 0
    assert "crops cut from the map on the predicted look point and a 10 m ring" in (tmp_path / "table_ii.md").read_text()
    with pytest.raises(ConfigError, match="geoloc.crops"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "tiles"})
    with pytest.raises(ConfigError, match="geoloc.weights"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "weights": "harmonic"})
    with pytest.raises(ConfigError, match="geoloc.look_point_from"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "look_point_from": "sky"})
    with pytest.raises(ConfigError, match="look_point_min_variance"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "look_point_min_variance": [36.0]})
    with pytest.raises(ConfigError, match="ring_m"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "map", "ring_m": 0.0})
    with pytest.raises(ConfigError, match="ring_m"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "map", "ring_m": [10.0, -5.0]})
    # Several rings: k - 1 crops on each, about the look point.
    rings = make_geolocalizer("vo_hybrid", db, ckpts, {"k": 5, "crops": "map", "ring_m": [6.0, 12.0]}).map_centres(prior)
    np.testing.assert_allclose(np.sort(np.linalg.norm(rings - prior, axis=1)), [0.0] + [6.0] * 4 + [12.0] * 4, atol=1e-9)
    with pytest.raises(ConfigError, match="max_offset_m"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "crops": "map", "max_offset_m": 40.0})


def test_the_scene_only_search_finds_the_look_point_the_hybrids_search_finds(world, tmp_path):
    """geoloc.scene_only=search: the scene-only variant cuts the crops a camera variant's search cuts about the predicted
    look point (on raised surfaces too) and weighs them as it does, so its look point is the hybrid's with
    look_point_from=centres (an identity); it measures x and y only, the camera the predicted look offset short of it."""
    c = world["ckpts"]
    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": c["scene_polar"]["path"], "hybrid_ckpt": c["camera_polar_hybrid"]["path"]}
    cfg = {"k": 5, "crops": "map", "ring_m": [8.0, 16.0], "weights": "softmin", "softmin_tau": 0.3, "look_point_from": "centres",
           "surface_height_m": 12.0, "look_point_min_variance": [9.0, 9.0]}  # fmt: skip
    hybrid = make_geolocalizer("vo_hybrid", db, ckpts, cfg)
    scene = make_geolocalizer("vo_scene", db, {"scene_ckpt": ckpts["scene_ckpt"]}, {**cfg, "scene_only": "search"})
    paper = make_geolocalizer("vo_scene", db, {"scene_ckpt": ckpts["scene_ckpt"]}, cfg)
    flight = load_flight(world["flight"])
    i = 40
    state = np.array([*flight.positions[i], flight.heading[i], 25.0])
    state[:2] += [9.0, -6.0]  # the filter a few metres off
    img = read_image(flight.frames[i])
    np.testing.assert_allclose(scene.search_centre(state), hybrid.search_centre(state), atol=1e-9)
    np.testing.assert_allclose(paper.search_centre(state), state[:2])  # the paper's: about the predicted camera
    found, searched = scene.correct_at(img, state), hybrid.correct_at(img, state)
    np.testing.assert_allclose(found.look_point, searched.look_point, atol=1e-9)
    np.testing.assert_allclose(found.look_point_covariance, searched.look_point_covariance, atol=1e-9)
    assert list(found.measured) == [True, True, False, False, False]
    g = G.ground_point(state[:3], state[3], state[4])
    np.testing.assert_allclose(found.position[:2], found.look_point - (g - state[:2]), atol=1e-9)
    assert np.linalg.norm(found.look_point - scene.search_centre(state)) > 1.0  # the surface shift undone: it is not the search centre
    centre = scene.search_centre(state)
    np.testing.assert_allclose(scene.correct_naive(img, centre).look_point, scene.correct(img, centre).look_point, rtol=1e-4, atol=1e-3)
    assert np.all(np.linalg.eigvalsh(found.look_point_covariance) >= 9.0 - 1e-9)
    with pytest.raises(ConfigError, match="geoloc.scene_only=search"):
        make_geolocalizer("vo_scene", db, {"scene_ckpt": ckpts["scene_ckpt"]}, {"k": 3, "scene_only": "search"})  # the grid's crops
    with pytest.raises(ConfigError, match="geoloc.scene_only"):
        make_geolocalizer("vo_scene", db, {"scene_ckpt": ckpts["scene_ckpt"]}, {**cfg, "scene_only": "camera"})
    # Through the flight: the look-point filter takes the scene's look point, and the title says so.
    summary = simulate(
        _flight_cfg(
            world,
            variants=["vo", "vo_scene"],
            geoloc={**cfg, "scene_only": "search", "min_variance": [25.0, 25.0, 25.0, 4.0, 1.0]},
            fusion={"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None, "position": "look_point"},
            vo={"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {}},
            **ckpts,
        ),
        tmp_path,
    )
    assert summary["scene_only"] == "search" and summary["stats"]["vo_scene"]["corrections"] > 0
    assert "the scene-only variant searches the same crops for the look point" in (tmp_path / "table_ii.md").read_text()


def test_a_second_search_pass_is_the_first_pass_about_its_own_look_point(world):
    """geoloc.search_passes=2: the estimate of one pass cut about the look point that the first pass found; the full networks agree."""
    c = world["ckpts"]
    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": c["scene_polar"]["path"], "hybrid_ckpt": c["camera_polar_hybrid"]["path"]}
    cfg = {"k": 5, "crops": "map", "ring_m": [8.0, 16.0], "weights": "softmin", "softmin_tau": 0.3, "look_point_from": "centres"}
    one, two = (make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "search_passes": n}) for n in (1, 2))
    flight = load_flight(world["flight"])
    img = read_image(flight.frames[40])
    prior = flight.positions[40, :2] + np.array([14.0, -9.0])
    first = one.correct(img, prior)
    assert np.linalg.norm(first.look_point - prior) > 1.0  # the first pass moved: the second is cut elsewhere
    again, second = one.correct(img, first.look_point), two.correct(img, prior)
    assert np.linalg.norm(again.look_point - first.look_point) > 1e-2  # the second pass moves again: a second pass ignored would fail below
    np.testing.assert_allclose(second.look_point, again.look_point, atol=1e-9)
    np.testing.assert_allclose(second.vector[second.measured], again.vector[again.measured], atol=1e-9)
    np.testing.assert_allclose(two.correct_naive(img, prior).look_point, second.look_point, rtol=1e-4, atol=1e-3)
    for bad in (0, 1.5, True):
        with pytest.raises(ConfigError, match="geoloc.search_passes"):
            make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "search_passes": bad})
    with pytest.raises(ConfigError, match="needs geoloc.crops=map"):
        make_geolocalizer("vo_hybrid", db, ckpts, {"k": 3, "search_passes": 2})


def test_a_search_on_raised_surfaces_is_cut_where_the_axis_meets_them_and_gives_the_ground_look_point(world, tmp_path, caplog):
    """geoloc.surface_height_m: the search is cut where the predicted optical axis meets a surface h above the ground
    (the ground point of the camera h lower: an identity), and the look point it finds is moved ahead by h·tanθ to the
    flat-ground g the filter models; ``dsm`` reads h from the flight world's height map."""
    from xview.geoloc.surface import SurfaceHeight, surface_shift

    c = world["ckpts"]
    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": c["scene_polar"]["path"], "hybrid_ckpt": c["camera_polar_hybrid"]["path"]}
    cfg = {"k": 5, "crops": "map", "ring_m": [8.0, 16.0], "weights": "softmin", "softmin_tau": 0.3, "look_point_from": "centres"}
    flat, raised = (make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "surface_height_m": h}) for h in (None, 12.0))
    flight = load_flight(world["flight"])
    i = 40
    state = np.array([*flight.positions[i], flight.heading[i], 25.0])
    g = G.ground_point(state[:3], state[3], state[4])
    np.testing.assert_allclose(flat.search_centre(state), g)
    np.testing.assert_allclose(raised.search_centre(state), G.ground_point(state[:3] - [0.0, 0.0, 12.0], state[3], state[4]), atol=1e-9)
    assert np.linalg.norm(raised.search_centre(state) - g) == pytest.approx(12.0 * np.tan(np.radians(25.0)))
    img = read_image(flight.frames[i])
    found = raised.correct(img, raised.search_centre(state))
    np.testing.assert_allclose(raised.correct_at(img, state).look_point - found.look_point, g - raised.search_centre(state), atol=1e-9)
    np.testing.assert_allclose(flat.correct_at(img, state).look_point, flat.correct(img, g).look_point)  # flat ground: the correction as before
    # dsm: the mean of the world's height map about the point (a plateau 20 m high, half in the window).
    dsm = np.zeros((100, 100), np.float32)
    dsm[:, 50:] = 20.0
    surface = SurfaceHeight(dsm=dsm, gsd_m=1.0, x0_m=0.0, y0_m=100.0, window_m=20.0)
    assert surface(np.array([50.0, 50.0])) == pytest.approx(10.0) and surface(np.array([20.0, 50.0])) == 0.0 and surface(np.array([80.0, 50.0])) == 20.0
    from_world = make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "surface_height_m": "dsm", "surface_window_m": 40.0})
    from xview.sim.world import World

    w_json = (Path(world["flight"]) / json.loads((Path(world["flight"]) / "flight.json").read_text())["world"]).resolve()
    w = World.load(w_json)
    col, row = np.round(w.to_pixel(g)).astype(int)
    half = int(round(20.0 / w.gsd_m))
    h = float(w.dsm_m[max(0, row - half) : row + half + 1, max(0, col - half) : col + half + 1].mean())
    assert h > 0.5  # a city: the test below compares something
    assert np.linalg.norm(from_world.search_centre(state) - g) == pytest.approx(h * np.tan(np.radians(25.0)), rel=0.05)
    # With a height map that varies, correct_at undoes exactly the shift its search centre made, and the flight's corrector is correct_at.
    from xview.fusion.correctors import NetworkCorrector

    found = from_world.correct(img, from_world.search_centre(state))
    np.testing.assert_allclose(from_world.correct_at(img, state).look_point - found.look_point, g - from_world.search_centre(state), atol=1e-9)
    np.testing.assert_allclose(NetworkCorrector(from_world)(flight, i, state).look_point, from_world.correct_at(img, state).look_point, atol=1e-9)
    # The surface stays between the ground and the camera, whatever the map or the prediction says.
    np.testing.assert_allclose(surface_shift(state, 1e4), surface_shift(state, 0.95 * state[2]))
    np.testing.assert_allclose(surface_shift(np.array([0.0, 0.0, -3.0, 10.0, 30.0]), 12.0), [0.0, 0.0])
    # Through the flight, recorded in its summary.
    summary = simulate(
        _flight_cfg(
            world,
            variants=["vo", "vo_scene", "vo_hybrid"],
            geoloc={**cfg, "min_variance": [25.0, 25.0, 25.0, 4.0, 1.0], "surface_height_m": "dsm", "surface_window_m": 60.0},
            fusion={"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None, "position": "look_point"},
            vo={"kind": "noise_model", "align_distance_m": 100.0, "seed": 0, "params": {}},
            **ckpts,
        ),
        tmp_path,
    )
    assert summary["surface_height_m"] == "dsm" and summary["surface_window_m"] == 60.0 and summary["stats"]["vo_hybrid"]["corrections"] > 0
    for bad in (-1.0, "roof", True):
        with pytest.raises(ConfigError, match="geoloc.surface_height_m"):
            make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "surface_height_m": bad})
    for window in (0.0, "wide"):
        with pytest.raises(ConfigError, match="geoloc.surface_window_m"):
            make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "surface_height_m": "dsm", "surface_window_m": window})
    # Only a look-point filter takes the moved look point: the flight fails before anything loads, whatever the camera variants.
    with pytest.raises(ConfigError, match="only fusion.position=look_point"):
        simulate(
            _flight_cfg(
                world,
                variants=["vo", "vo_hybrid"],
                geoloc={**cfg, "surface_height_m": 5.0},
                fusion={"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None},
            ),
            tmp_path / "camera",
        )
    with pytest.raises(ConfigError, match="geoloc.surface_height_m='roof'"):
        simulate(_flight_cfg(world, variants=["vo", "vo_scene"], geoloc={**cfg, "surface_height_m": "roof"}), tmp_path / "roof")
    with pytest.raises(ConfigError, match="look_point_from=centres"):
        make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "look_point_from": "network", "surface_height_m": 5.0})
    assert (
        make_geolocalizer("vo_scene", db, {"scene_ckpt": c["scene"]["path"]}, {"k": 3, "surface_height_m": 5.0}).surface is None
    )  # the scene-only variant estimates a camera position
    # A world without a height map: flat ground, and a warning that says what to give instead.
    import logging
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(w_json.parent, bare / "world")
    meta = json.loads((bare / "world" / "world.json").read_text())
    meta.pop("dsm_image")
    (bare / "world" / "world.json").write_text(json.dumps(meta))
    (bare / "flight").mkdir()
    (bare / "flight" / "flight.json").write_text(json.dumps({"world": "../world/world.json"}))
    with caplog.at_level(logging.WARNING, logger="xview.geoloc"):
        flat_world = SurfaceHeight.from_config("dsm", 60.0, bare / "flight")
    assert flat_world(g) == 0.0 and "has no height map" in caplog.text and "geoloc.surface_height_m=5" in caplog.text


def test_simulate_flight_entry_point_sweeps_k(world, tmp_path):
    env = {**os.environ, "XVIEW_ROOT": str(tmp_path)}
    c = world["ckpts"]
    cmd = [
        sys.executable, "simulate_flight.py", "-m", "geoloc.k=1,2", "correction=paper,search", f"flight_dir={world['flight']}",
        f"scene_ckpt={c['scene']['path']}", f"hybrid_ckpt={c['camera_hybrid']['path']}", "variants=[vo,vo_hybrid,vo_oracle]", "vo.kind=noise_model",
        "oracle.look_point_m=5.0",
    ]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    sweep = next((tmp_path / "outputs" / "simulate_flight" / "multiruns").iterdir())
    assert "no job of the sweep finished" not in res.stdout + res.stderr and "4 of 4 jobs completed" in res.stdout + res.stderr
    assert [j["completed"] for j in OmegaConf.load(sweep / "best.yaml").jobs] == [True] * 4
    runs = [json.loads((d / "table_ii.json").read_text()) for d in sweep.iterdir() if (d / "table_ii.json").exists()]
    assert sorted((r["k"], r["position"]) for r in runs) == [(1, "camera"), (1, "look_point"), (2, "camera"), (2, "look_point")]
    search = next(r for r in runs if r["position"] == "look_point" and r["k"] == 2)  # conf/correction/search.yaml, through Hydra
    assert (
        search["search_passes"] == 1
        and search["crops"] == "map"
        and search["ring_m"] == [10.0, 20.0]
        and search["weights"] == "softmin"
        and search["components"] == ["x", "y", "z"]
    )
    assert search["process_noise"] == [0.02, 0.02, 0.01, 0.01, 0.01, 0.01] and search["view_interpolation"] == "area" and search["keep_look_offset"] is False
    assert search["surface_height_m"] == "dem" and search["surface_window_m"] == 60.0  # the search on the surfaces of the flight's DEM
    paper = next(r for r in runs if r["position"] == "camera")
    assert not paper["keep_look_offset"] and paper["surface_height_m"] is None
    assert search["stats"]["vo_hybrid"]["corrections"] > 0 and "correction_look_point_m" in search["stats"]["vo_hybrid"]
    assert search["oracle_look_point_m"] == 5.0 and "correction_look_point_m" in search["stats"]["vo_oracle"]  # oracle.look_point_m through Hydra
    # The sweep's jobs side by side (python -m xview.results.compare_flights): one row a job, named by its own overrides (.hydra/overrides.yaml).
    from xview.results.compare_flights import main as compare_flights

    text = compare_flights([str(d) for d in sorted(sweep.iterdir()) if (d / "table_ii.json").exists()] + ["--variants", "vo_hybrid"])
    rows = [line for line in text.splitlines() if line.startswith("| VO + camera hybrid")]
    assert len(rows) == 4 and all(f"`geoloc.k={r['k']}`" in row for r, row in zip(sorted(runs, key=lambda r: (r["k"], r["position"] == "look_point")), rows))
    assert sum("`correction=search`" in row for row in rows) == 2 and "vo.kind=noise_model" in text.split("| variant")[0]


def test_vo_failure_over_the_whole_flight_is_a_clear_error(world, tmp_path):
    import shutil

    copy = tmp_path / "flight"
    shutil.copytree(world["flight"], copy)
    for p in (copy / "frames").glob("*.png"):
        write_image(p, np.zeros((96, 96, 3), np.uint8))
    with pytest.raises(RuntimeError, match="visual odometry failed on all 80 frames"):
        simulate(_flight_cfg(world, flight_dir=str(copy), variants=["vo"]), tmp_path / "out")


def test_bad_vo_kind_and_missing_checkpoint(world, tmp_path):
    with pytest.raises(ValueError, match="vo.kind"):
        simulate(_flight_cfg(world, variants=["vo"], vo={"kind": "magic", "align_distance_m": 100.0}), tmp_path)
    with pytest.raises(ValueError, match="needs hybrid_ckpt"):
        simulate(_flight_cfg(world, hybrid_ckpt=None), tmp_path)


def test_look_point_slope_measures_how_much_offset_is_recovered():
    from xview.evaluation.pairs import look_point_slope

    rng = np.random.default_rng(0)
    n = 200
    z, psi, th = rng.uniform(100, 200, n), rng.uniform(-180, 180, n), rng.uniform(5, 40, n)
    jitter = rng.uniform(-25, 25, (n, 2))
    rel = G.relative_position(z, psi, th) + np.column_stack([jitter, np.zeros(n)])
    t = lambda a: torch.as_tensor(a, dtype=torch.float64)  # noqa: E731
    exact = torch.cat([t(rel), t(psi)[:, None], t(th)[:, None]], 1)
    assert abs(look_point_slope(exact, t(rel), t(psi), t(th)) - 1.0) < 1e-9
    half = G.relative_position(z, psi, th) + np.column_stack([0.5 * jitter, np.zeros(n)])  # recovers half of every offset
    assert abs(look_point_slope(torch.cat([t(half), t(psi)[:, None], t(th)[:, None]], 1), t(rel), t(psi), t(th)) - 0.5) < 1e-9
    centred = G.relative_position(z, psi, th)
    assert look_point_slope(exact, t(centred), t(psi), t(th)) is None  # crops on their look points: nothing to fit


def test_view_check_reads_each_network_view_against_the_rendered_one(world, tmp_path):
    """``python -m xview.evaluation.view_check``: the networks' view rendered at the flight's poses beside the flight's frames
    brought down by each interpolation (48 px frames to the dataset's 32 px: area and linear differ)."""
    from xview.data.views import VIEW_INTERPOLATIONS
    from xview.evaluation.view_check import RENDERED, main, view_errors

    ckpt = world["ckpts"]["camera_hybrid"]["path"]
    errors = view_errors(world["flight"], ckpt, every=20, first=5)
    assert list(errors) == [RENDERED, *(f"flight frame, {k}" for k in VIEW_INTERPOLATIONS)]
    assert all(e["frames"] == len(range(5, 80, 20)) for e in errors.values())
    assert all(np.isfinite(list(e.values())).all() and e["altitude_std_m"] >= 0 and e["look_point_m"] >= 0 for e in errors.values())
    assert errors["flight frame, area"] != errors["flight frame, linear"]
    out = tmp_path / "view.md"
    text = main(["--flight", str(world["flight"]), "--ckpt", str(ckpt), "--every", "20", "--first", "5", "--out", str(out)])
    assert out.read_text() == text and "python -m xview.evaluation.view_check --flight" in text and text.count("\n| ") == 4
    with pytest.raises(UserError, match="none from --first"):
        view_errors(world["flight"], ckpt, first=10_000)


def test_relocalize_check_counts_the_frames_whose_best_crop_is_the_place(world, tmp_path):
    """``python -m xview.evaluation.relocalize_check``: one row per grid (0: the database's), shares between 0 and 1, top-k
    at least top-1; an impossible radius is a one-line error."""
    from xview.evaluation.relocalize_check import main, recall

    scene, camera = world["ckpts"]["scene"]["path"], world["ckpts"]["camera_hybrid"]["path"]
    rows = recall(world["flight"], scene, camera, [0.0, 20.0], every=20, candidates=3, radius_m=30.0)
    assert [r["grid_m"] for r in rows] == [0.0, 20.0] and all(r["frames"] == len(range(0, 80, 20)) for r in rows)
    assert all(0.0 <= r["top1"] <= r["topk"] <= 1.0 and r["best_m"] >= 0 for r in rows)
    assert rows[0]["crops"] == len(SatelliteDatabase.load(world["flight"]))
    out = tmp_path / "recall.md"
    args = ["--flight", str(world["flight"]), "--scene-ckpt", str(scene), "--camera-ckpt", str(camera), "--grids", "0", "20", "--every", "20"]
    text = main([*args, "--out", str(out)])
    assert out.read_text() == text and "python -m xview.evaluation.relocalize_check --flight" in text and text.count("\n| ") == 3
    with pytest.raises(UserError, match="radius"):
        recall(world["flight"], scene, camera, [0.0], radius_m=0.0)


def test_network_bias_is_taken_off_the_camera_networks_poses_in_a_correction(world, tmp_path):
    """geoloc.network_bias through make_geolocalizer: the hybrid's poses come out with its biases at their estimated tilt
    taken off (here constant: 3 m and 1°), for the hybrid alone; fit_bias_from_pairs names a pair the labels lack."""
    from xview.errors import DataError
    from xview.geoloc.calibration import fit_bias_from_pairs

    db = SatelliteDatabase.load(world["flight"])
    ckpts = {"scene_ckpt": world["ckpts"]["scene"]["path"], "hybrid_ckpt": world["ckpts"]["camera_hybrid"]["path"]}
    cfg = {"k": 3, "crops": "map", "ring_m": 12.0}
    bias = {"hybrid": {"at_tilt_deg": [5.0, 45.0], "z_m": [3.0, 3.0], "tilt_deg": [1.0, 1.0]}}
    plain, biased = make_geolocalizer("vo_hybrid", db, ckpts, cfg), make_geolocalizer("vo_hybrid", db, ckpts, {**cfg, "network_bias": bias})
    frame = plain.network_view(read_image(load_flight(world["flight"]).frames[10]))
    centres = plain.map_centres(np.asarray(db.centres[0]))
    crops = plain._map_crops(centres)
    with torch.no_grad():
        out = plain.camera(plain.camera_loader.tensor(frame)[None].expand(len(crops), -1, -1, -1), torch.stack([plain.camera_loader.tensor(c) for c in crops]))
    rel, heading, tilt = plain.camera_pose(out)
    rel_b, heading_b, tilt_b = biased.camera_pose(out)
    np.testing.assert_allclose(rel_b[:, 2], rel[:, 2] - 3.0)
    np.testing.assert_allclose(rel_b[:, :2], rel[:, :2])
    np.testing.assert_allclose(tilt_b, tilt - 1.0)
    np.testing.assert_allclose(heading_b, heading)
    assert make_geolocalizer("vo_scene", db, ckpts, {**cfg, "network_bias": bias}).bias is None
    (tmp_path / "pairs.csv").write_text("pair_id,tilt_hat,rel_z_hat\nval_9,20.0,150.0\n")
    (tmp_path / "labels.csv").write_text("pair_id,tilt_deg,rel_z\nval_1,20.0,150.0\n")
    with pytest.raises(DataError, match="val_9 is not in"):
        fit_bias_from_pairs(tmp_path / "pairs.csv", tmp_path / "labels.csv")


def test_track_errors_split_a_known_offset_along_and_across_the_heading(world, tmp_path):
    """python -m xview.results.track_errors: a track 2 m ahead along the true heading and 1 m to its left, its tilt 1°
    high, reads +2 / +1 m and δθ +1° in every window, and the shift column is −h·(1°)/cos²θ averaged over the window."""
    from xview.results.track_errors import main as track_errors

    flight = load_flight(world["flight"])
    psi, theta = np.radians(flight.heading), np.radians(flight.tilt)
    ahead, right = np.stack([np.sin(psi), np.cos(psi)], 1), np.stack([np.cos(psi), -np.sin(psi)], 1)
    xy = flight.positions[:, :2] + 2.0 * ahead - 1.0 * right
    run = tmp_path / "run"
    run.mkdir()
    (run / "table_ii.json").write_text(json.dumps({"flight": str(flight.folder)}))
    lines = ["frame,t,vo_x,vo_y,vo_z,vo_heading_deg,vo_tilt_deg"] + [
        f"{i},{flight.t[i]:.3f},{xy[i, 0]:.4f},{xy[i, 1]:.4f},{flight.positions[i, 2]:.3f},{flight.heading[i]:.3f},{flight.tilt[i] + 1.0:.4f}"
        for i in range(len(flight.t))
    ]
    (run / "trajectories.csv").write_text("\n".join(lines) + "\n")
    window = float(flight.t[-1]) / 2 + 1e-3  # two windows
    track_errors([str(run), "--window", str(window), "--out", str(tmp_path / "t.md")])
    row = next(line for line in (tmp_path / "t.md").read_text().splitlines() if line.startswith("| vo |"))
    first = flight.t < window
    want = float(np.mean(-flight.positions[first, 2] * np.radians(1.0) / np.cos(theta[first]) ** 2))
    assert row.split(" | ")[1] == f"+2.0 / +1.0, δθ +1.0°: {want:+.1f}"
    with pytest.raises(SystemExit, match="no variant vo_hybrid"):
        track_errors([str(run), "--variants", "vo_hybrid"])
