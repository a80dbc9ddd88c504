"""Dataset generation: labels agree with images, determinism, resume, bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import ROOT, TINY, dataset_cfg
from xview import geometry as G
from xview.io import read_csv, read_image, read_json, write_json
from xview.sim import generate as gen
from xview.sim.dataset_spec import spec_from_config
from xview.sim.render import Renderer
from xview.sim.world import World

AUKERMAN = ROOT / "tests" / "data" / "aukerman" / "aukerman_crop.png"

# Small views over small worlds: seconds, not minutes.


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "tiny"
    return gen.generate(dataset_cfg(), out, root=ROOT, progress=False)


def test_layout_and_manifest(tiny):
    m = read_json(tiny / "manifest.json")
    assert m["complete"] and m["counts"] == {"train": 6, "val": 2, "test": 3}
    assert m["camera"] == {"hfov_deg": 60.0, "width_px": 32, "height_px": 32}
    assert m["satellite"] == {"side_m": 60.0, "size_px": 32, "jitter_m": 0.0}
    assert set(m["worlds"]) == {"boston", "miami", "portland"}
    assert m["worlds"]["portland"]["splits"] == ["test"]
    for split, n in m["counts"].items():
        rows = read_csv(tiny / split / "labels.csv")
        assert len(rows) == n and list(rows[0]) == list(gen.LABEL_COLUMNS)
        assert not (tiny / split / ".parts").exists()
    for _name, w in m["worlds"].items():
        meta = read_json(tiny / w["world"])
        for key in ("gsd_m", "x0_m", "y0_m", "map_image", "earth_image", "dsm_image"):
            assert key in meta
    # Test pairs come from the unseen city only.
    assert {r["city"] for r in read_csv(tiny / "test" / "labels.csv")} == {"portland"}


def test_labels_are_consistent(tiny):
    for split in gen.SPLITS:
        for r in read_csv(tiny / split / "labels.csv"):
            v = {k: float(r[k]) for k in ("x", "y", "z", "heading_deg", "tilt_deg", "sat_x", "sat_y", "rel_x", "rel_y", "rel_z")}
            np.testing.assert_allclose([v["rel_x"], v["rel_y"]], [v["x"] - v["sat_x"], v["y"] - v["sat_y"]], atol=2e-6)
            np.testing.assert_allclose([v["rel_x"], v["rel_y"], v["rel_z"]], G.relative_position(v["z"], v["heading_deg"], v["tilt_deg"]), atol=2e-5)
            assert 90 <= v["z"] <= 110 and 0 <= v["tilt_deg"] <= 15 and -180 <= v["heading_deg"] < 180


def test_centre_jitter_moves_the_crop_and_its_labels(tmp_path):
    """DESIGN §2: c = g + j with |j| <= jitter_m, labels r = (x − c_x, y − c_y, z), still in the cell square."""
    from xview.data.format import open_dataset

    out = gen.generate(dataset_cfg("dataset.satellite.jitter_m=8", "dataset.satellite.side_m=80"), tmp_path / "jit", root=ROOT, progress=False)
    assert read_json(out / "manifest.json")["satellite"]["jitter_m"] == 8.0
    offsets = []
    for r in read_csv(out / "train" / "labels.csv"):
        v = {k: float(r[k]) for k in ("x", "y", "z", "heading_deg", "tilt_deg", "sat_x", "sat_y", "rel_x", "rel_y", "rel_z")}
        np.testing.assert_allclose([v["rel_x"], v["rel_y"], v["rel_z"]], [v["x"] - v["sat_x"], v["y"] - v["sat_y"], v["z"]], atol=2e-6)
        g = G.ground_point(np.array([v["x"], v["y"], v["z"]]), v["heading_deg"], v["tilt_deg"])
        offsets.append(np.hypot(v["sat_x"] - g[0], v["sat_y"] - g[1]))
    assert max(offsets) <= 8.0 + 1e-6 and np.mean(offsets) > 2.0
    index = open_dataset(out)  # the reader accepts offsets within the manifest's jitter_m ...
    assert np.abs(index.splits["train"].rel[:, :2]).max() <= G.CELL_RANGE_M
    manifest = read_json(out / "manifest.json")
    manifest["satellite"]["jitter_m"] = 0.0
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"from the look point \(manifest satellite.jitter_m = 0.0\)"):  # ... and no farther
        open_dataset(out)


def test_stored_satellite_image_is_the_map_crop_at_its_centre(tiny):
    worlds = {}
    for r in read_csv(tiny / "train" / "labels.csv"):
        world = worlds.setdefault(r["city"], World.load(tiny / "worlds" / r["city"] / "world.json"))
        renderer = Renderer(world, spec_from_config(dataset_cfg()).camera)
        sat, ok = renderer.satellite(np.array([float(r["sat_x"]), float(r["sat_y"])]), 60.0, 32)
        assert ok
        np.testing.assert_array_equal(read_image(tiny / r["sat_image"]), sat)


def test_flat_uav_image_is_the_homography_warp_of_its_labels(tmp_path):
    cfg = dataset_cfg("dataset.render.flat=true", "dataset.render.noise_std=0", "dataset.render.antialias=false", "dataset.counts.train=4")
    out = gen.generate(cfg, tmp_path / "flat", root=ROOT, progress=False)
    cam = spec_from_config(cfg).camera
    for r in read_csv(out / "train" / "labels.csv"):
        world = World.load(out / "worlds" / r["city"] / "world.json")
        pos = np.array([float(r["x"]), float(r["y"]), float(r["z"])])
        h = G.homography_ground_to_image(pos, G.rotation_wc(float(r["heading_deg"]), float(r["tilt_deg"])), cam.k)
        a = world.raster_to_world()
        ref = cv2.warpPerspective(world.earth_rgb, h @ a, (cam.width_px, cam.height_px), flags=cv2.INTER_LINEAR)
        diff = np.abs(read_image(out / r["uav_image"]).astype(int) - ref)
        assert diff.mean() < 1.0 and np.percentile(diff, 99) <= 4


def test_deterministic_across_worker_counts(tiny, tmp_path):
    again = gen.generate(dataset_cfg(), tmp_path / "tiny", root=ROOT, num_workers=2, progress=False)
    for split in gen.SPLITS:
        assert (again / split / "labels.csv").read_bytes() == (tiny / split / "labels.csv").read_bytes()
        for p in sorted((tiny / split / "uav").glob("*.png"))[:4]:
            assert (again / split / "uav" / p.name).read_bytes() == p.read_bytes()


def test_other_seed_other_pairs(tiny, tmp_path):
    other = gen.generate(dataset_cfg("dataset.seed=1"), tmp_path / "tiny", root=ROOT, progress=False)
    assert (other / "train" / "labels.csv").read_bytes() != (tiny / "train" / "labels.csv").read_bytes()


def test_resume_after_interruption_gives_the_same_dataset(tiny, tmp_path, monkeypatch):
    real = gen._render_chunk
    calls = {"n": 0}

    def flaky(chunk):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(chunk)

    monkeypatch.setattr(gen, "_render_chunk", flaky)
    out = tmp_path / "tiny"
    with pytest.raises(KeyboardInterrupt):
        gen.generate(dataset_cfg(), out, root=ROOT, progress=False)
    assert not read_json(out / "manifest.json")["complete"]
    assert not (out / "train" / "labels.csv").exists()
    # No temporary or half-written file under a final name.
    assert not list(out.rglob("*.tmp"))
    monkeypatch.setattr(gen, "_render_chunk", real)
    gen.generate(dataset_cfg(), out, root=ROOT, progress=False)
    for split in gen.SPLITS:
        assert (out / split / "labels.csv").read_bytes() == (tiny / split / "labels.csv").read_bytes()


def test_refuses_a_folder_made_by_another_config(tiny):
    before = (tiny / "train" / "labels.csv").read_bytes()
    with pytest.raises(ValueError, match=r"dataset\.counts\.train: 6 -> 7"):
        gen.generate(dataset_cfg("dataset.counts.train=7"), tiny, root=ROOT, progress=False)
    assert (tiny / "train" / "labels.csv").read_bytes() == before


def test_a_dataset_made_before_render_supersample_reads_as_supersample_one(tiny, tmp_path):
    """A key added since a dataset was made (generate.ADDED_KEYS) takes the value it was made with: the folder still matches its config."""
    old = tmp_path / "old"
    shutil.copytree(tiny, old)
    manifest = read_json(old / "manifest.json")
    del manifest["config"]["render"]["supersample"]
    write_json(old / "manifest.json", manifest)
    assert gen.generate(dataset_cfg(), old, root=ROOT, progress=False) == old
    with pytest.raises(ValueError, match=r"dataset\.render\.supersample: 1 -> 2"):
        gen.generate(dataset_cfg("dataset.render.supersample=2"), old, root=ROOT, progress=False)


def test_refuses_a_folder_that_is_not_a_dataset(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not an xview dataset"):
        gen.generate(dataset_cfg(), tmp_path / "x", root=ROOT, progress=False)
    assert (tmp_path / "x" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    "override,match",
    [
        ("dataset.world.gsd_m=0", r"world\.gsd_m"),
        ("dataset.world.gsd_m=-1", r"world\.gsd_m"),
        ("dataset.sampling.tilt_deg=[0,90]", r"sampling\.tilt_deg"),
        ("dataset.sampling.tilt_deg=[-5,20]", r"sampling\.tilt_deg"),
        ("dataset.sampling.z_m=[0,50]", r"sampling\.z_m"),
        ("dataset.sampling.z_m=[-10,50]", r"sampling\.z_m"),
        ("dataset.satellite.side_m=10", r"satellite\.side_m"),
        ("dataset.sampling.z_m=[150,800]", r"cell square"),
        ("dataset.world.train=[atlantis]", r"world\.train.*atlantis"),
        ("dataset.counts.val=0", r"counts\.val"),
        ("dataset.render.supersample=0", r"render\.supersample"),
        ("dataset.render.supersample=2.5", r"render\.supersample"),
    ],
)
def test_bad_config_values_stop_early(override, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        gen.generate(dataset_cfg(override), tmp_path / "bad", root=ROOT, progress=False)
    assert not (tmp_path / "bad").exists()


def test_altitude_below_the_rooftops_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"sampling\.z_m.*tallest structure"):
        gen.generate(dataset_cfg("dataset.sampling.z_m=[2,110]"), tmp_path / "low", root=ROOT, progress=False)


def _ortho_overrides(path: str, gsd: str = "0.5") -> list[str]:
    return [
        "dataset.world.train=[auk]",
        "dataset.world.test=[auk]",
        f"+dataset.world.orthophotos.auk.path={path}",
        f"+dataset.world.orthophotos.auk.gsd_m={gsd}",
        "dataset.sampling.tilt_deg=[0,15]",
        "dataset.sampling.z_m=[30,40]",
        "dataset.satellite.side_m=50",
    ]


def test_orthophoto_dataset_never_touches_no_data(tmp_path):
    cfg = dataset_cfg(*_ortho_overrides(str(AUKERMAN)))
    out = gen.generate(cfg, tmp_path / "auk", root=ROOT, progress=False)
    world = World.load(out / "worlds" / "auk" / "world.json")
    assert world.valid is not None and 0.05 < 1 - world.valid.mean() < 0.6
    r = Renderer(world, spec_from_config(cfg).camera)
    for split in gen.SPLITS:
        for row in read_csv(out / split / "labels.csv"):
            u, v, _ = r.uav_coords(np.array([float(row["x"]), float(row["y"]), float(row["z"])]), float(row["heading_deg"]), float(row["tilt_deg"]))
            assert world.valid[np.round(v).astype(int), np.round(u).astype(int)].all()


def test_world_too_small_is_refused(tmp_path):
    cfg = dataset_cfg(*_ortho_overrides(str(AUKERMAN)), "dataset.sampling.z_m=[100,200]", "dataset.sampling.tilt_deg=[0,45]", "dataset.satellite.side_m=346")
    with pytest.raises(ValueError, match="too small"):
        gen.generate(cfg, tmp_path / "auk", root=ROOT, progress=False)


def test_missing_and_corrupt_rasters_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.png"):
        gen.generate(dataset_cfg(*_ortho_overrides(str(tmp_path / "nowhere.png"))), tmp_path / "a", root=ROOT, progress=False)
    bad = tmp_path / "corrupt.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    with pytest.raises(ValueError, match="corrupt.png"):
        gen.generate(dataset_cfg(*_ortho_overrides(str(bad))), tmp_path / "b", root=ROOT, progress=False)


def test_entry_point_runs_through_hydra(tmp_path):
    env = {**os.environ, "XVIEW_ROOT": str(tmp_path)}
    cmd = [
        sys.executable,
        "-m",
        "xview.sim.generate",
        "dataset=demo",
        "progress=false",
        "num_workers=1",
        *TINY,
        "dataset.counts.train=2",
        "dataset.counts.val=1",
        "dataset.counts.test=1",
    ]
    res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    m = read_json(tmp_path / "data" / "tiny" / "manifest.json")
    assert m["complete"] and m["counts"] == {"train": 2, "val": 1, "test": 1}
    assert (tmp_path / "outputs" / "generate").is_dir()
