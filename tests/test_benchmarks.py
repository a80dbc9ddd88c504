"""The benchmarks run (their figures are for `make bench`, never asserted as timings here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_precision_times_both_precisions_side_by_side():
    cmd = [
        sys.executable,
        str(ROOT / "benchmarks" / "bench_precision.py"),
        "--experiment",
        "demo_camera_hybrid",
        "--batch",
        "2",
        "--steps",
        "1",
        "--warmup",
        "0",
    ]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert any("bf16 instructions (AMX, AVX512-BF16): " in line for line in lines)
    step = {name: float(line.split(":")[1].split()[0]) for line in lines for name in ("bf16 autocast", "float32") if f"training step, {name}:" in line}
    assert set(step) == {"bf16 autocast", "float32"} and all(v > 0 for v in step.values())
    ratio = float(next(line for line in lines if line.startswith("ratio bf16 / float32:")).split(":")[1].split()[0])
    assert abs(ratio - step["bf16 autocast"] / step["float32"]) < 0.01 + 0.01 * ratio  # the printed ratio is the two printed times'


def test_bench_train_runs_train_pys_loop_beside_a_bare_one(tmp_path):
    from tests.conftest import TINY

    cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_train.py"), "--experiment", "cpu_camera_hybrid", "--steps", "2", "--warmup", "1",
           f"paths.data_dir={tmp_path}", *TINY, "data.image_size=32", "trainer.precision=32-true"]  # fmt: skip
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    rates = {
        name: float(line.split(":")[1].split()[0])
        for line in out.stdout.splitlines()
        for name in ("Lightning (train.py loop)", "bare PyTorch loop")
        if line.startswith(name)
    }
    assert set(rates) == {"Lightning (train.py loop)", "bare PyTorch loop"} and all(v > 0 for v in rates.values())


def test_bench_geoloc_times_a_correction_and_the_flight_with_the_correction_it_uses(tmp_path):
    from tests.conftest import cfgs
    from xview.sim import generate as gen
    from xview.sim.flight import generate_flight

    ds, fl = cfgs()
    flight = generate_flight(ds, fl, gen.generate(ds, tmp_path / "tiny", root=ROOT, progress=False), progress=False)
    cmd = [
        sys.executable,
        str(ROOT / "benchmarks" / "bench_geoloc.py"),
        "--k",
        "2",
        "--size",
        "64",
        "--reps",
        "1",
        "--flight",
        str(flight),
        "--vo",
        "noise_model",
        "--index-crops",
        "300",
    ]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    text = out.stdout
    assert "ratio naive / cached:" in text and "correction=paper:" in text and "correction=search:" in text and "ms a correction" in text
    assert "correction=robust:" in text  # the drift flights' correction, re-localization included
    assert "ranking of 300 indexed crops" in text and "the same distances: True" in text


def test_bench_vo_tracks_a_flight_and_prints_orb_slam2_beside(tmp_path):
    """make bench-vo, then benchmarks/vo_settings.py, on a short 128 px flight (the VO needs corners to track: the 48 px test flights have too few)."""
    from tests.conftest import cfgs
    from xview.sim import generate as gen
    from xview.sim.flight import generate_flight

    ds, fl = cfgs("flight.camera.width_px=128", "flight.camera.height_px=128")
    flight = generate_flight(ds, fl, gen.generate(ds, tmp_path / "tiny", root=ROOT, progress=False), progress=False)
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_vo.py"), "--flight", str(flight)], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-3000:]
    rows = {line.split("  ")[0].strip(): line for line in out.stdout.splitlines()}
    assert {"position RMSE", "heading RMSE", "tilt RMSE", "VO frames/s", "real-time factor"} <= set(rows), out.stdout
    assert "paper ORB-SLAM2" in out.stdout and float(rows["VO frames/s"].split()[2]) > 0

    # benchmarks/vo_settings.py on the same flight: a row per setting in a generated page, and a bad key refused first.
    tool = [sys.executable, str(ROOT / "benchmarks" / "vo_settings.py"), "--flights", str(flight)]
    page = tmp_path / "page.md"
    out = subprocess.run(
        [*tool, "--row", "fixed prior: plane_prior=fixed, plane_sigma=0.02", "--row", "as kept", "--row", "online: output=online", "--out", str(page)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    table = [line for line in page.read_text().splitlines() if line.startswith("| ") and " m (" in line]
    assert len(table) == 3 and "`plane_prior=fixed, plane_sigma=0.02`" in table[0] and "| as kept |" in table[1], page.read_text()
    assert "`output=online`" in table[2] and table[2].split("|")[3] != table[1].split("|")[3]  # its own position RMSE
    assert "Generated by `python benchmarks/vo_settings.py" in page.read_text()
    assert len(list(flight.glob("vo_opencv_*.npz"))) == 2  # cached beside the flight, as a flight's own VO; one run, both outputs
    for row, word in (("typo: plane_sigmaa=0.1", "plane_sigmaa"), ("causal: output=causal", "vo.output")):
        bad = subprocess.run([*tool, "--row", row], cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert bad.returncode != 0 and word in bad.stderr, bad.stderr[-2000:]


def test_bench_generate_times_both_engines_side_by_side():
    """make bench-generate at a tiny size: the numba and numpy engines, each against the bare warp, and their ratios."""
    cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_generate.py"), "--dataset", "demo", "--pairs", "2", "--flight-px", "32", "--flight-frames", "1",
           "dataset.world.cuboid_m=300"]  # fmt: skip
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    ratios = {
        line.split(",")[1].split(":")[0].strip(): float(line.split(":")[1].split()[0])
        for line in out.stdout.splitlines()
        if line.startswith("ratio numba / numpy")
    }
    assert set(ratios) == {"dataset pairs", "dataset views", "flight frames"} and all(v > 0 for v in ratios.values()), out.stdout
