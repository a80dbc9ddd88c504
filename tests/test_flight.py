"""Flight generation: smooth dynamics, frames that match the trajectory, the satellite database."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import DATA, FLIGHT, cfgs
from xview import geometry as G
from xview.io import read_csv, read_image, read_json
from xview.sim import generate as gen
from xview.sim.dataset_spec import spec_from_config
from xview.sim.flight import flight_spec, generate_flight, trajectory
from xview.sim.render import Renderer
from xview.sim.world import World

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> Path:
    ds, fl = cfgs()
    data = gen.generate(ds, tmp_path_factory.mktemp("data") / "tiny", root=ROOT, progress=False)
    return generate_flight(ds, fl, data, progress=False)


def test_paper_trajectory_matches_spec():
    ds, fl = cfgs(
        "flight.frames=4000",
        "flight.rate_hz=20",
        "flight.speed_mps=12.5",
        "flight.straight_s=10",
        "dataset.world.cuboid_m=1000",
        "dataset.sampling.z_m=[100,200]",
        "dataset.sampling.tilt_deg=[0,45]",
        "dataset.satellite.side_m=346.41",
        "flight.tilt_deg=[5,40]",
    )
    d = spec_from_config(ds)
    spec = flight_spec(fl, d.z_range, d.tilt_range)
    traj = trajectory(spec, (-500.0, 500.0, -500.0, 500.0))
    steps = np.hypot(np.diff(traj["x"]), np.diff(traj["y"]))
    assert len(traj["t"]) == 4000 and np.isclose(traj["t"][-1], 199.95)
    assert 2300 < steps.sum() < 2700
    straight = traj["t"] < 10.0
    assert steps[straight[1:]].sum() > 100.0
    for k in ("z", "heading_deg", "tilt_deg"):
        assert np.ptp(traj[k][straight]) < 1e-9  # pure translation
    assert np.ptp(traj["z"]) > 20 and np.ptp(traj["tilt_deg"]) > 10  # they do vary later
    assert 100 <= traj["z"].min() and traj["z"].max() <= 200
    assert 0 <= traj["tilt_deg"].min() and traj["tilt_deg"].max() <= 45
    turn = np.abs(G.angle_diff_deg(traj["heading_deg"][1:], traj["heading_deg"][:-1])) * 20
    assert turn.max() <= 12.0 + 1e-9
    # Smooth: no jumps in speed or heading rate.
    assert np.abs(np.diff(steps * 20)).max() < 0.5
    # Travel direction is the heading.
    travel = np.degrees(np.arctan2(np.diff(traj["x"]), np.diff(traj["y"])))
    assert np.abs(G.angle_diff_deg(travel, traj["heading_deg"][1:])).max() < 1.0


def test_frames_are_renders_of_the_trajectory(flight):
    meta = read_json(flight / "flight.json")
    assert meta["complete"] and meta["frames"] == 80
    rows = read_csv(flight / "trajectory.csv")
    assert list(rows[0]) == ["frame", "image", "t", "x", "y", "z", "heading_deg", "tilt_deg", "roll_deg"]
    world = World.load((flight / meta["world"]).resolve())
    ds, fl = cfgs()
    d = spec_from_config(ds)
    camera = flight_spec(fl, d.z_range, d.tilt_range, d.camera).camera
    assert meta["camera"] == {"hfov_deg": 60.0, "width_px": 48, "height_px": 48} and meta["network_camera"]["width_px"] == 32  # its own camera
    r = Renderer(world, camera)
    for row in rows[::37]:
        pos = np.array([float(row["x"]), float(row["y"]), float(row["z"])])
        img, ok = r.uav(pos, float(row["heading_deg"]), float(row["tilt_deg"]))
        frame = read_image(flight / row["image"])
        assert ok and frame.shape == (48, 48, 3) and np.abs(frame.astype(float) - img).mean() < 3.0  # up to sensor noise


def test_satellite_database_covers_the_flight(flight):
    meta = read_json(flight / "flight.json")
    db = read_csv(flight / "satdb.csv")
    assert len(db) == meta["satdb_count"] and list(db[0]) == ["sat_id", "sat_x", "sat_y", "sat_image"]
    centres = np.array([[float(r["sat_x"]), float(r["sat_y"])] for r in db])
    steps = np.diff(np.unique(centres[:, 0]))
    assert np.allclose(steps, 25.0)
    traj = read_csv(flight / "trajectory.csv")
    for row in traj[::10]:
        d = np.hypot(centres[:, 0] - float(row["x"]), centres[:, 1] - float(row["y"]))
        assert (d < 40).sum() >= 4  # neighbours on every side
    img = read_image(flight / db[0]["sat_image"])
    assert img.shape == (32, 32, 3)


def test_satellite_map_crops_are_the_database_crops(flight):
    """satmap.png cut at a database crop's centre is that crop (up to resampling), and a crop off the map is refused."""
    from xview.geoloc.database import SatelliteMap

    meta = read_json(flight / "flight.json")
    side, size = meta["satellite"]["side_m"], meta["satellite"]["size_px"]
    sat_map = SatelliteMap.load(flight)
    assert np.isclose(sat_map.m_per_px, side / size)
    db = read_csv(flight / "satdb.csv")
    for row in db[:: max(1, len(db) // 5)]:
        centre = np.array([float(row["sat_x"]), float(row["sat_y"])])
        crop = sat_map.crop(centre, side, size).astype(float)
        ref = read_image(flight / row["sat_image"]).astype(float)
        assert crop.shape == ref.shape and np.abs(crop - ref).mean() < 6.0
        # A crop moved east by 10 m shows the map shifted 10 m west in the image.
        moved = sat_map.crop(centre + np.array([10.0, 0.0]), side, size).astype(float)
        shift = int(round(10.0 / sat_map.m_per_px))
        assert np.abs(moved[:, :-shift] - crop[:, shift:]).mean() < np.abs(moved - crop).mean()
    far = np.array([sat_map.x_left - side, sat_map.y_top])
    with pytest.raises(ValueError, match="leaves the satellite map"):
        sat_map.crop(far, side, size)
    assert sat_map.contains(sat_map.clamp(far, side), side)


def test_resume_keeps_frames_and_refuses_other_config(flight):
    before = (flight / "frames" / "000010.png").stat().st_mtime_ns
    (flight / "frames" / "000011.png").unlink()
    ds, fl = cfgs()
    generate_flight(ds, fl, flight.parents[1], progress=False)
    assert (flight / "frames" / "000010.png").stat().st_mtime_ns == before
    assert (flight / "frames" / "000011.png").exists()
    (flight / "satmap.json").unlink()  # a flight made before the map: resuming adds it
    generate_flight(ds, fl, flight.parents[1], progress=False)
    assert (flight / "satmap.json").exists()
    _, other = cfgs("flight.speed_mps=10.5")
    with pytest.raises(ValueError, match=r"flight\.speed_mps"):
        generate_flight(ds, other, flight.parents[1], progress=False)


def test_bad_flight_values(tmp_path):
    ds, fl = cfgs("flight.straight_s=5")
    d = spec_from_config(ds)
    with pytest.raises(ValueError, match=r"flight\.straight_s.*100 m"):
        flight_spec(fl, d.z_range, d.tilt_range)
    _, fl = cfgs("flight.tilt_deg=[0,60]")
    with pytest.raises(ValueError, match=r"flight\.tilt_deg"):
        flight_spec(fl, d.z_range, d.tilt_range)
    with pytest.raises(FileNotFoundError, match="generate the dataset first"):
        generate_flight(*cfgs(), tmp_path / "nothing", progress=False)


def test_flight_entry_point_runs_through_hydra(flight, tmp_path):
    env = {**os.environ, "XVIEW_ROOT": str(tmp_path)}
    (tmp_path / "data").symlink_to(flight.parents[2])
    cmd = [sys.executable, "-m", "xview.sim.flight", "dataset=demo", *DATA, *FLIGHT, "flight.name=again", "progress=false", "num_workers=2"]
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    again = tmp_path / "data" / "tiny" / "flights" / "again"
    assert (again / "trajectory.csv").read_bytes() == (flight / "trajectory.csv").read_bytes()
    assert (again / "frames" / "000042.png").read_bytes() == (flight / "frames" / "000042.png").read_bytes()


def test_flight_camera_must_contain_the_networks_field_of_view():
    ds, fl = cfgs("flight.camera.hfov_deg=50")
    d = spec_from_config(ds)
    with pytest.raises(ValueError, match=r"flight\.camera: .*does not contain the dataset camera's field of view"):
        flight_spec(fl, d.z_range, d.tilt_range, d.camera)


def test_networks_see_their_training_field_of_view_of_a_wider_frame():
    """A 90° frame's centre crop at 60° is what a 60° camera at the same pose films (flat world: a homography)."""
    from tests.conftest import textured_world
    from xview.data.views import field_of_view_crop
    from xview.sim.render import Camera

    world = textured_world(smooth=True)
    pose = (np.array([5.0, -10.0, 130.0]), 40.0, 20.0)
    wide, _ = Renderer(world, Camera(90.0, 200, 160), flat=True).uav(*pose)
    narrow, _ = Renderer(world, Camera(60.0, 115, 115), flat=True).uav(*pose)
    crop = field_of_view_crop(wide, 90.0, 60.0, 1.0)
    assert crop.shape == (115, 115, 3)
    assert np.abs(crop.astype(float) - narrow).mean() < 4.0
    with pytest.raises(ValueError, match="widen flight.camera"):
        field_of_view_crop(wide, 90.0, 60.0, 0.5)


def test_network_view_brings_a_finer_frame_to_the_networks_resolution():
    """``area`` is the mean of each 4x4 block of a frame filmed at 4x the networks' resolution; ``linear`` is the
    bilinear sample at each network pixel's centre, which for 4x lies between the block's middle four pixels."""
    from xview.data.views import network_view
    from xview.errors import ConfigError

    frame = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    cams = {"hfov_deg": 60.0, "width_px": 64, "height_px": 64}, {"hfov_deg": 60.0, "width_px": 16, "height_px": 16}
    blocks = frame.astype(float).reshape(16, 4, 16, 4, 3)
    area = network_view(frame, *cams, "area")
    linear = network_view(frame, *cams, "linear")
    assert area.shape == linear.shape == (16, 16, 3)
    assert np.abs(area - blocks.mean(axis=(1, 3))).max() <= 0.5 + 1e-9
    assert np.abs(linear - blocks[:, 1:3, :, 1:3].mean(axis=(1, 3))).max() <= 0.5 + 1e-9
    assert np.array_equal(network_view(frame, cams[0], cams[0], "linear"), frame)  # already at the networks' resolution
    with pytest.raises(ConfigError, match="geoloc.view_interpolation='cubic'"):
        network_view(frame, *cams, "cubic")


def test_the_realistic_camera_films_the_same_flight_through_its_effects(flight, tmp_path):
    """flight=realistic's effects: the same plan, trajectory and database, frames filmed through them; the effects recorded."""
    ds, fl = cfgs("flight=realistic", *FLIGHT, "flight.name=real_camera")
    real = generate_flight(ds, fl, flight.parent.parent, progress=False)
    assert read_csv(real / "trajectory.csv") == [dict(r, image=r["image"].replace(".png", ".jpg")) for r in read_csv(flight / "trajectory.csv")]
    assert not any((real / "frames").glob("*.png"))  # the camera's JPEGs, as its encoder wrote them
    assert (real / "satdb.csv").read_text() == (flight / "satdb.csv").read_text()
    meta = read_json(real / "flight.json")
    assert meta["camera"]["effects"]["jpeg_quality"] == 70 and "effects" not in read_json(flight / "flight.json")["camera"]
    clean, filmed = (read_image(f / "frames" / name).astype(float) for f, name in ((flight, "000040.png"), (real, "000040.jpg")))
    assert clean.shape == filmed.shape and np.abs(clean - filmed).mean() > 3.0
    h, w = filmed.shape[:2]
    corner, centre = (
        filmed[:6, :6].mean() / clean[:6, :6].mean(),
        filmed[h // 2 - 3 : h // 2 + 3, w // 2 - 3 : w // 2 + 3].mean() / clean[h // 2 - 3 : h // 2 + 3, w // 2 - 3 : w // 2 + 3].mean(),
    )
    assert corner < 0.85 * centre  # vignetted
    from xview.errors import DataError

    (real / "frames" / "000000.jpg").rename(real / "frames" / "000000.png")  # a folder of an older xview: PNG frames
    with pytest.raises(DataError, match="PNG frames"):
        generate_flight(ds, fl, flight.parent.parent, progress=False)


def test_the_flight_writes_the_dem_a_user_would_have_and_the_search_reads_it(flight):
    """dem.tif: the height map averaged over 30 m cells, plus 4 m of noise, as a GeoTIFF; geoloc.surface_height_m=dem reads it."""
    from xview.geoloc.surface import SurfaceHeight
    from xview.sim.orthophoto import read_dem

    heights, gsd, x0, y0 = read_dem(flight / "dem.tif")
    world = World.load((flight / read_json(flight / "flight.json")["world"]).resolve())
    per = int(round(30.0 / world.gsd_m))
    assert gsd == pytest.approx(per * world.gsd_m) and (x0, y0) == (world.x0_m, world.y0_m)
    assert heights.shape == (world.shape[0] // per, world.shape[1] // per) and heights.min() >= 0
    block = world.dsm_m[:per, :per].mean()
    from tests.conftest import textured_world
    from xview.sim.flight import write_flight_dem

    flat = textured_world(600, 0.5)
    flat.dsm_m[:] = 20.0  # roofs everywhere: the clamp at 0 m never bites
    check = flight.parent / "dem_check"
    check.mkdir()
    write_flight_dem(check, flat, 30.0, 4.0, seed=0)
    noisy = read_dem(check / "dem.tif")[0]
    assert noisy.shape == (10, 10) and abs(float(noisy.mean()) - 20.0) < 2.0 and 2.5 < float(noisy.std()) < 5.5  # 4 m of noise about the cell means
    surface = SurfaceHeight.from_config("dem", 30.0, flight)
    assert surface(np.array([x0 + 0.5 * gsd, y0 - 0.5 * gsd])) == pytest.approx(float(heights[0, 0]), abs=1e-4)
    assert np.isfinite(block)
    with pytest.raises(FileNotFoundError, match="nowhere.tif"):
        SurfaceHeight.from_config("dem", 30.0, flight, dem=flight / "nowhere.tif")
