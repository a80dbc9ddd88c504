"""Real imagery: tiles with no-data wedges, open water, the appearance gap, and the classical matcher."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import textured_world
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from xview import geometry as G
from xview.data.format import open_dataset
from xview.errors import ConfigError
from xview.evaluation.baselines import CameraGeometry, ClassicalMatcher
from xview.io import read_csv, read_image
from xview.sim import generate as gen
from xview.sim.appearance import Appearance
from xview.sim.dataset_spec import spec_from_config
from xview.sim.orthophoto import NO_DATA_FRINGE_PX, load_orthophoto, no_data_mask, water_mask
from xview.sim.render import Camera, Renderer
from xview.sim.world import World

ROOT = Path(__file__).resolve().parents[1]
MASSGIS = Path(os.environ.get("XVIEW_MASSGIS", ROOT.parent / "shared" / "data" / "massgis"))
TILE = MASSGIS / "17278960_15.png"  # suburb and forest, with a no-data wedge along its north and west


def real_cfg(preset: str, *overrides: str) -> dict:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("generate", overrides=[f"dataset={preset}", *overrides], return_hydra_config=False)
    return OmegaConf.to_container(cfg.dataset, resolve=True)


def tile_overrides(path: Path, *, pairs: int = 4, **ranges) -> list[str]:
    """A one-world dataset over the raster ``path``: small views (32 px) of dataset=real's geometry."""
    return [
        "dataset.name=tile",
        f"dataset.counts.train={pairs}", "dataset.counts.val=2", "dataset.counts.test=2",
        "dataset.world.train=[tile]", "dataset.world.val=null", "dataset.world.test=[tile]", "dataset.world.orthophotos={}",
        f"+dataset.world.orthophotos.tile.path={path}", "+dataset.world.orthophotos.tile.gsd_m=1.0",
        "dataset.camera.width_px=32", "dataset.camera.height_px=32", "dataset.satellite.size_px=32", "dataset.render.supersample=1",
        *[f"dataset.sampling.{k}={v}" for k, v in ranges.items()],
    ]  # fmt: skip


def assert_every_view_on_data(out: Path, cfg: dict) -> None:
    """Every UAV ray and every satellite crop pixel of every pair lands on valid data of its world."""
    spec = spec_from_config(cfg)
    worlds = {}
    for split in gen.SPLITS:
        for row in read_csv(out / split / "labels.csv"):
            world = worlds.setdefault(row["city"], World.load(out / "worlds" / row["city"] / "world.json"))
            assert world.valid is not None
            r = Renderer(world, spec.camera)
            u, v, _ = r.uav_coords(np.array([float(row["x"]), float(row["y"]), float(row["z"])]), float(row["heading_deg"]), float(row["tilt_deg"]))
            assert world.valid[np.round(v).astype(int), np.round(u).astype(int)].all(), row["pair_id"]
            su, sv = r.satellite_axes(np.array([float(row["sat_x"]), float(row["sat_y"])]), spec.sat_side_m, spec.sat_size_px)
            assert world.valid[np.round(sv).astype(int)[:, None], np.round(su).astype(int)[None, :]].all(), row["pair_id"]


def wedge_raster(tmp_path: Path) -> Path:
    """A 1500 x 1500 px textured raster at 1 m with a MassGIS-like near-white (252) wedge from its north-west corner."""
    world = textured_world(1500, 1.0, seed=3)
    rgb = world.map_rgb.copy()
    yy, xx = np.mgrid[:1500, :1500]
    rgb[xx + yy < 900] = 252
    path = tmp_path / "wedge.png"
    cv2.imwrite(str(path), rgb[..., ::-1])
    return path


def test_near_white_padding_and_its_blended_fringe_are_no_data():
    rgb = np.full((40, 40, 3), 90, np.uint8)
    rgb[:, :10] = 251  # padding, not pure white
    rgb[:, 10] = 170  # the blend of padding and imagery along its edge
    rgb[20:23, 25:28] = 253  # a bright roof inside the imagery
    valid = no_data_mask(rgb)
    assert not valid[:, : 10 + NO_DATA_FRINGE_PX].any()
    assert valid[:, 10 + NO_DATA_FRINGE_PX :].all()


def test_generation_over_a_wedged_tile_never_draws_on_no_data(tmp_path):
    path = wedge_raster(tmp_path)
    cfg = real_cfg("real", *tile_overrides(path, pairs=12))
    out = gen.generate(cfg, tmp_path / "tile", root=ROOT, progress=False)
    world = World.load(out / "worlds" / "tile" / "world.json")
    assert 0.15 < 1 - world.valid.mean() < 0.3  # the wedge (18 %) and its fringe
    assert_every_view_on_data(out, cfg)


@pytest.mark.skipif(not TILE.is_file(), reason=f"no MassGIS tile at {TILE} (set XVIEW_MASSGIS)")
def test_generation_over_a_real_tile_crop_never_draws_on_its_no_data(tmp_path):
    rgb = cv2.imread(str(TILE))[300:1200, 300:1200]  # the middle: imagery and 42 % of the white wedge
    crop = tmp_path / "crop.png"
    cv2.imwrite(str(crop), rgb)
    world = load_orthophoto(crop, 1.0)
    assert world.valid is not None and 0.2 < 1 - world.valid.mean() < 0.8
    cfg = real_cfg("real", *tile_overrides(crop, pairs=10, **{"z_m": "[80,100]", "tilt_deg": "[0,20]"}), "dataset.satellite.side_m=200")
    out = gen.generate(cfg, tmp_path / "tile", root=ROOT, progress=False)
    assert_every_view_on_data(out, cfg)


def test_a_tile_samples_its_own_ranges_beside_a_procedural_city(tmp_path):
    path = wedge_raster(tmp_path)
    cfg = real_cfg(
        "real", *tile_overrides(path, pairs=12), "dataset.world.train=[tile,boston]", "dataset.world.cuboid_m=100", "dataset.world.gsd_m=1.0",
        "dataset.sampling.z_m=[100,200]", "dataset.sampling.tilt_deg=[0,45]", "dataset.satellite.side_m=346.41",
        "+dataset.world.orthophotos.tile.z_m=[100,110]", "+dataset.world.orthophotos.tile.tilt_deg=[0,10]",
    )  # fmt: skip
    out = gen.generate(cfg, tmp_path / "mixed", root=ROOT, progress=False)
    rows = read_csv(out / "train" / "labels.csv")
    tile = [r for r in rows if r["city"] == "tile"]
    city = [r for r in rows if r["city"] == "boston"]
    assert tile and city
    assert all(100 <= float(r["z"]) <= 110 and float(r["tilt_deg"]) <= 10 for r in tile)
    assert max(float(r["z"]) for r in city) > 110 and max(float(r["tilt_deg"]) for r in city) > 10


def test_a_split_of_its_own_worlds_never_shares_a_world(tmp_path):
    cfg = real_cfg("real")
    spec = spec_from_config(cfg)
    by = {s: set(spec.worlds_by_split[s]) for s in gen.SPLITS}
    assert by["train"] and by["val"] and by["test"]
    assert not (by["train"] & by["val"] or by["train"] & by["test"] or by["val"] & by["test"])
    mixed = spec_from_config(real_cfg("mixed"))
    assert {w for w in mixed.worlds_by_split["val"] if w.startswith("massgis")} == by["val"]
    assert mixed.for_world("massgis_17278960").tilt_range == (0.0, 30.0) and mixed.for_world("boston").tilt_range == (0.0, 45.0)


def test_a_tile_range_that_leaves_the_cells_is_refused():
    with pytest.raises(ConfigError, match=r"world\.orthophotos\.massgis_17278960"):
        spec_from_config(real_cfg("real", "dataset.world.orthophotos.massgis_17278960.z_m=[100,400]"))


def test_water_mask_finds_a_dark_smooth_lake_and_not_a_bright_field():
    world = textured_world(400, 1.0, seed=1)
    rgb = world.map_rgb.copy()
    rgb[50:200, 50:200] = (30, 50, 60)  # a lake: dark and smooth, 2.25 ha
    rgb[250:380, 250:380] = (150, 190, 120)  # a field: smooth but bright
    rgb[10:30, 300:320] = (30, 50, 60)  # a pond too small to count (400 m²)
    water = water_mask(rgb, None, 1.0)
    assert water[60:190, 60:190].mean() > 0.95
    assert not water[250:380, 250:380].any() and not water[10:30, 300:320].any()
    assert water.mean() < 0.2


def test_labels_give_the_share_of_each_view_over_open_water(tmp_path):
    path = tmp_path / "lake.png"
    world = textured_world(1500, 1.0, seed=2)
    rgb = world.map_rgb.copy()
    rgb[:, 750:] = (30, 50, 60)  # the east half is a lake
    cv2.imwrite(str(path), rgb[..., ::-1])
    cfg = real_cfg("real", *tile_overrides(path, pairs=24))
    out = gen.generate(cfg, tmp_path / "lake", root=ROOT, progress=False)
    split = open_dataset(out).splits["train"]
    assert split.water is not None and np.isfinite(split.water).all()
    east = split.position[:, 0] > 1050  # farther into the lake than a view reaches (260 m; the raster spans x 0-1500 m, the shore at 750)
    west = split.position[:, 0] < 450
    assert east.any() and west.any()
    assert (split.water[east] > 0.9).all() and (split.water[west] < 0.1).all()


def test_the_appearance_gap_changes_the_uav_images_and_nothing_else(tmp_path):
    path = wedge_raster(tmp_path)
    plain = real_cfg("real", *tile_overrides(path, pairs=6))
    gap = real_cfg("real_gap", *tile_overrides(path, pairs=6))
    assert spec_from_config(gap).appearance.active and not spec_from_config(plain).appearance.active
    a = gen.generate(plain, tmp_path / "plain", root=ROOT, progress=False)
    b = gen.generate(gap, tmp_path / "gap", root=ROOT, progress=False)
    for split in gen.SPLITS:
        assert (a / split / "labels.csv").read_bytes() == (b / split / "labels.csv").read_bytes()
        for row in read_csv(a / split / "labels.csv"):
            np.testing.assert_array_equal(read_image(a / row["sat_image"]), read_image(b / row["sat_image"]))
            diff = np.abs(read_image(a / row["uav_image"]).astype(int) - read_image(b / row["uav_image"])).mean()
            assert diff > 2.0, row["pair_id"]


def test_the_appearance_can_be_kept_to_the_orthophotos_views(tmp_path):
    """``dataset.appearance_worlds=orthophotos``: a tile's views get the gap, a procedural city's keep its renderer's look."""
    path = wedge_raster(tmp_path)
    mixed = [*tile_overrides(path, pairs=6), "dataset.world.train=[tile,boston]", "dataset.world.cuboid_m=60"]
    runs = {
        name: gen.generate(real_cfg(preset, *mixed, *extra), tmp_path / name, root=ROOT, progress=False)
        for name, preset, extra in [("plain", "real", []), ("all", "real_gap", []), ("tiles", "real_gap", ["dataset.appearance_worlds=orthophotos"])]
    }
    rows = read_csv(runs["plain"] / "train" / "labels.csv")
    assert {r["city"] for r in rows} == {"tile", "boston"}
    for r in rows:
        plain, every, tiles = (read_image(runs[n] / r["uav_image"]).astype(int) for n in ("plain", "all", "tiles"))
        assert np.abs(every - plain).mean() > 2.0, r["pair_id"]  # every view gets the gap
        if r["city"] == "tile":
            np.testing.assert_array_equal(tiles, every)  # the tile's views: the same gap
        else:
            np.testing.assert_array_equal(tiles, plain)  # the city's views: none
    for name in ("all", "tiles"):
        assert (runs[name] / "train" / "labels.csv").read_bytes() == (runs["plain"] / "train" / "labels.csv").read_bytes()
    with pytest.raises(ConfigError, match="dataset.appearance_worlds"):
        spec_from_config(real_cfg("real_gap", "dataset.appearance_worlds=cities"))
    old = gen.with_added_defaults({k: v for k, v in real_cfg("real_gap").items() if k != "appearance_worlds"})
    assert old["appearance_worlds"] == "all"  # a dataset made before the key reads as every world's views


def test_an_appearance_is_drawn_per_view_and_repeats_with_its_seed():
    look = Appearance.from_config(real_cfg("real_gap")["appearance"], "dataset.appearance")
    img = textured_world(64, 1.0, seed=4).map_rgb
    one, again, other = (look.apply(img, np.random.default_rng(s)) for s in (5, 5, 6))
    np.testing.assert_array_equal(one, again)
    assert np.abs(one.astype(int) - other).mean() > 1.0
    assert one.shape == img.shape and one.dtype == np.uint8
    assert Appearance().apply(img, np.random.default_rng(0)) is img  # the defaults change nothing


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [("gamma", [0.0, 1.0], "gamma"), ("haze", [0.2, 0.1], "low must not exceed"), ("shadow", 1.5, r"shadow=1\.5"), ("sepia", 0.1, "unknown keys")],
)
def test_bad_appearance_values_name_their_key(key, value, match):
    with pytest.raises(ConfigError, match=match):
        Appearance.from_config({key: value}, "dataset.appearance")


def test_the_matcher_recovers_a_known_pose_from_a_rendered_homography():
    world = textured_world(1200, 0.5, seed=7)
    cam = Camera(60.0, 160, 160)
    r = Renderer(world, cam, flat=True)
    pos, heading, tilt = np.array([12.0, -20.0, 110.0]), 37.0, 18.0
    uav, ok_u = r.uav(pos, heading, tilt)
    g = G.ground_point(pos, heading, tilt)
    side, size = 180.0, 160
    sat, ok_s = r.satellite(g, side, size)
    assert ok_u and ok_s
    matcher = ClassicalMatcher(CameraGeometry(cam.k, side, size))
    m = matcher.match(matcher.features(uav), matcher.features(sat))
    assert m.inliers >= 50 and m.error_px < 1.0
    rel, psi, theta = matcher.accept(m)
    truth = G.relative_position(pos[2], heading, tilt)
    assert np.linalg.norm(rel - truth) < 2.0
    assert abs(G.angle_diff_deg(psi, heading)) < 1.0 and abs(theta - tilt) < 1.0
    assert matcher.accept(m, min_inliers=m.inliers + 1) is None
    assert matcher.accept(m, max_error_px=m.error_px / 2) is None


def test_a_correction_with_the_matcher_takes_the_pose_of_its_best_matching_crop():
    from xview.geoloc.matcher import CropMatcher, MatcherSettings

    world = textured_world(1200, 0.5, seed=7)
    cam = Camera(60.0, 160, 160)
    r = Renderer(world, cam, flat=True)
    pos, heading, tilt = np.array([12.0, -20.0, 110.0]), 37.0, 18.0
    uav, _ = r.uav(pos, heading, tilt)
    g = G.ground_point(pos, heading, tilt)
    centres = np.array([g + (60.0, -150.0), g + (8.0, -5.0), g + (-140.0, 90.0)])  # far, near the look point, far
    crops = [r.satellite(c, 180.0, 160)[0] for c in centres]
    network_camera, satellite = {"hfov_deg": 60.0, "width_px": 160, "height_px": 160}, {"side_m": 180.0, "size_px": 160}
    matcher = CropMatcher(MatcherSettings("sift", crops=2), network_camera, satellite)
    est = matcher.estimate(uav, centres, np.array([0.5, 1.0, 2.0]), crops)  # the near crop is second best by scene distance
    assert est is not None and est.source == "matcher" and est.measured.all()
    assert np.linalg.norm(est.position - pos) < 2.0 and abs(G.angle_diff_deg(est.heading_deg, heading)) < 1.0
    np.testing.assert_allclose(est.look_point, G.ground_point(est.position, est.heading_deg, est.tilt_deg))
    np.testing.assert_allclose(np.sqrt(np.diag(est.covariance)), [3.0, 3.0, 3.0, 5.0, 2.0])
    only_first = CropMatcher(MatcherSettings("sift", crops=1), network_camera, satellite)
    assert only_first.estimate(uav, centres, np.array([0.5, 1.0, 2.0]), crops) is None  # the far crop shows other ground


def test_the_matchers_heading_holds_at_nadir():
    """At a tilt of a fraction of a degree the optical axis's azimuth is noise; the roll-free fit reads the heading from the image's rotation."""
    world = textured_world(1200, 0.5, seed=7)
    cam = Camera(60.0, 160, 160)
    r = Renderer(world, cam, flat=True)
    matcher = ClassicalMatcher(CameraGeometry(cam.k, 180.0, 160))
    for heading, tilt in ((-120.0, 0.3), (45.0, 0.0)):
        pos = np.array([-30.0, 25.0, 120.0])
        uav, _ = r.uav(pos, heading, tilt)
        sat, _ = r.satellite(G.ground_point(pos, heading, tilt), 180.0, 160)
        _, psi, theta = matcher.accept(matcher.match(matcher.features(uav), matcher.features(sat)))
        assert abs(G.angle_diff_deg(psi, heading)) < 1.0 and theta < 1.5


def test_a_pose_is_read_from_an_exact_homography_and_a_rolled_camera_is_refused():
    """The homography of a camera (ground → UAV image, through the crop's pixels) gives back its pose; a roll is what it leaves out."""
    from xview.evaluation.baselines import Match, pose_from_homography

    k, side, size = G.intrinsics(60.0, 160, 160), 180.0, 160
    geo = CameraGeometry(k, side, size)
    rel, heading = np.array([14.0, -9.0, 120.0]), -35.0
    forward = np.array([np.sin(np.radians(heading)), np.cos(np.radians(heading)), 0.0])  # the horizontal direction the camera looks
    for bank in (0.0, 4.0, 20.0):  # a camera banked about that direction: no heading and tilt without roll make it
        r_wc = cv2.Rodrigues(np.radians(bank) * forward)[0] @ G.rotation_wc(heading, 22.0)
        ground_to_uav = G.homography_ground_to_image(rel, r_wc, k)
        uav_to_sat = np.linalg.inv(ground_to_uav @ geo.sat_pixel_to_ground())  # satellite px → ground → UAV px, inverted
        got = pose_from_homography(uav_to_sat, geo)
        assert got is not None and abs(got[3] - bank) < 0.5
        if bank == 0.0:
            np.testing.assert_allclose(got[0], rel, atol=1e-6)
            assert abs(G.angle_diff_deg(got[1], heading)) < 1e-6 and abs(got[2] - 22.0) < 1e-6 and got[3] < 1e-6
        accepted = ClassicalMatcher(geo, max_roll_deg=10.0).accept(Match(uav_to_sat, 100, 0.1))
        assert (accepted is None) == (bank > 10.0)
    with pytest.raises(ConfigError, match="matcher_max_roll_deg=0"):
        ClassicalMatcher(geo, max_roll_deg=0)


def test_a_weak_match_is_taken_only_where_the_network_agrees():
    from xview.evaluation.baselines import Match, MatchRule

    rule = MatchRule(min_inliers=15, max_error_px=1.5, confirm_min_inliers=6, confirm_heading_deg=10.0, confirm_m=80.0)
    strong, weak, few, blurred = Match(np.eye(3), 40, 0.5), Match(np.eye(3), 8, 0.5), Match(np.eye(3), 5, 0.5), Match(np.eye(3), 40, 2.0)
    xy = np.array([10.0, -5.0])
    assert rule.takes(strong, xy, 30.0) and not rule.takes(blurred, xy, 30.0)
    assert not rule.takes(weak, xy, 30.0)  # no network to agree
    assert rule.takes(weak, xy, 30.0, (xy + (50.0, 50.0), 38.0))  # 71 m and 8°
    assert not rule.takes(weak, xy, 30.0, (xy + (60.0, 60.0), 38.0))  # 85 m
    assert not rule.takes(weak, xy, -175.0, (xy, 170.0))  # 15° across ±180
    assert rule.takes(weak, xy, -175.0, (xy, 178.0))  # 7° across ±180
    assert not rule.takes(few, xy, 30.0, (xy, 30.0))
    assert not MatchRule(confirm_min_inliers=None).takes(weak, xy, 30.0, (xy, 30.0))
    assert MatchRule.from_config({"matcher_confirm_min_inliers": 6, "matcher_confirm_m": None}) == MatchRule(confirm_min_inliers=6)
    with pytest.raises(ConfigError, match="matcher_confirm_min_inliers=20"):
        MatchRule(min_inliers=15, confirm_min_inliers=20)
    with pytest.raises(ConfigError, match="matcher_confirm_m=0"):
        MatchRule.from_config({"matcher_confirm_m": 0})


def test_per_image_normalisation_removes_a_capture_gain_and_offset_per_channel():
    from xview.data.datasets import ImageLoader

    img = textured_world(64, 1.0, seed=8).map_rgb.astype(np.float32)
    graded = np.clip(img * np.array([0.7, 0.9, 0.8]) + np.array([30.0, 10.0, 20.0]), 0, 255)  # no clipping for these values
    loader = ImageLoader(64, (0.485, 0.456, 0.406), (0.229, 0.224, 0.225), normalize="image")
    a, b = (loader.normalised(np.round(x).astype(np.uint8)) for x in (img, graded))
    assert float((a - b).abs().max()) < 0.05  # rounding to uint8 only
    assert abs(float(a.mean())) < 1e-4 and abs(float(a.std()) - 1.0) < 0.02
    with pytest.raises(ConfigError, match="data.normalize='imagenet'"):
        ImageLoader(64, (0, 0, 0), (1, 1, 1), normalize="imagenet")
