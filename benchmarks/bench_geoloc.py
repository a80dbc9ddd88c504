"""One geolocalization correction, naive vs cached; and the flight's real-time factor.

    make bench-geoloc     # or: .venv/bin/python benchmarks/bench_geoloc.py --k 9 --size 224

1. Latency of one correction with k candidates at ``--size`` px: *naive* runs the
   k pairs through both full networks (scene + camera-hybrid, as the paper
   did); *cached* runs the UAV branches once and the heads for the k
   candidates, the satellite features computed once per database. Same run,
   same (random-init: latency does not depend on the weights) networks.
2. The demo flight (generated when missing): wall time of VO + Kalman fusion
   without networks, and with the cached hybrid correction at 1 Hz, against
   the flight's duration (real-time factor = flight time / wall time).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from xview.data.datasets import ImageLoader
from xview.flight_sim import fuse, load_flight, visual_odometry
from xview.geoloc import Geolocalizer, SatelliteDatabase
from xview.io import read_image, write_csv, write_image
from xview.models.camera import CameraHybrid
from xview.models.scene import SceneModel

ROOT = Path(__file__).resolve().parents[1]


def latency(fn, reps: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--k", type=int, default=9)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    torch.manual_seed(0)
    scene, hybrid = SceneModel().eval(), CameraHybrid(image_size=args.size).eval()
    loader = ImageLoader(args.size, (0.485, 0.456, 0.406), (0.229, 0.224, 0.225))
    rng = np.random.default_rng(0)
    tmp = Path(tempfile.mkdtemp(prefix="xview-geoloc-"))
    try:
        rows = []
        for i, (x, y) in enumerate(np.stack(np.meshgrid(np.arange(5) * 50.0, np.arange(5) * 50.0), -1).reshape(-1, 2)):
            write_image(tmp / f"{i}.png", rng.integers(0, 255, (args.size, args.size, 3), dtype=np.uint8))
            rows.append({"sat_id": i, "sat_x": x, "sat_y": y, "sat_image": f"{i}.png"})
        write_csv(tmp / "satdb.csv", ["sat_id", "sat_x", "sat_y", "sat_image"], rows)
        db = SatelliteDatabase.load(tmp)
        geo = Geolocalizer(db, scene, loader, hybrid, loader, k=args.k)
        uav = rng.integers(0, 255, (args.size, args.size, 3), dtype=np.uint8)
        prior = np.array([100.0, 100.0])
        with torch.inference_mode():
            naive = latency(lambda: geo.correct_naive(uav, prior), args.reps)
            cached = latency(lambda: geo.correct(uav, prior), args.reps)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"one correction, k = {args.k}, {args.size} px, scene + camera-hybrid, {torch.get_num_threads()} threads:")
    print(f"  naive (k pairs through both full networks): {1000 * naive:8.1f} ms")
    print(f"  cached (UAV branches once + k heads):       {1000 * cached:8.1f} ms")
    print(f"  ratio naive / cached:                       {naive / cached:8.1f}x  (target >= 10x)")

    flight_dir = ROOT / "data" / "demo" / "flights" / "demo"
    if not (flight_dir / "flight.json").exists():
        for cmd in (["-m", "xview.sim.generate", "dataset=demo"], ["-m", "xview.sim.flight", "dataset=demo", "flight=demo"]):
            subprocess.run([sys.executable, *cmd], cwd=ROOT, check=True)
    flight = load_flight(flight_dir)
    duration = len(flight.t) / flight.meta["rate_hz"]
    vo_cfg = {"kind": "opencv", "align_distance_m": 100.0, "params": {}, "seed": int(time.time())}  # a fresh seed: no VO cache
    t0 = time.perf_counter()
    vo, _ = visual_odometry(flight, vo_cfg)
    t_vo = time.perf_counter() - t0
    fusion = {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None}
    t0 = time.perf_counter()
    fuse(flight, vo, None, fusion)
    t_kf = time.perf_counter() - t0
    size = flight.meta["camera"]["width_px"]
    fl_loader = ImageLoader(size, (0.485, 0.456, 0.406), (0.229, 0.224, 0.225))
    geo = Geolocalizer(SatelliteDatabase.load(flight_dir), scene, fl_loader, CameraHybrid(image_size=size).eval(), fl_loader, k=args.k)
    t0 = time.perf_counter()
    with torch.inference_mode():
        fuse(flight, vo, geo, fusion)
    t_geo = time.perf_counter() - t0
    for p in flight_dir.glob(f"vo_opencv_*.npz"):
        if p.stat().st_mtime > time.time() - t_vo - t_kf - t_geo - 60:
            p.unlink()
    print(f"flight {flight_dir.relative_to(ROOT)}: {len(flight.t)} frames, {duration:.0f} s of flight, {size} px")
    print(f"  VO + Kalman, no networks:           {t_vo + t_kf:7.1f} s wall  -> real-time factor {duration / (t_vo + t_kf):6.1f}x")
    print(f"  VO + Kalman + hybrid geoloc at 1 Hz: {t_vo + t_geo:7.1f} s wall  -> real-time factor {duration / (t_vo + t_geo):6.1f}x")


if __name__ == "__main__":
    main()
