"""One geolocalization correction, naive vs cached; and the flight's real-time factor with the correction it uses.

    make bench-geoloc     # or: .venv/bin/python benchmarks/bench_geoloc.py --k 9 --size 224 [--flight data/cpu_film/flights/paper]

1. Latency of one correction with k candidates at ``--size`` px: *naive* runs the
   k pairs through both full networks (scene + camera-hybrid, as the paper
   did); *cached* runs the UAV branches once and the heads for the k
   candidates, the satellite features computed once per database. Same run,
   same (random-init: latency does not depend on the weights) networks.
2. A re-localization's ranking of a map index of ``--index-crops`` crops: ``distance`` on the codes against
   ``index_distance`` on the kept spectra (the same distances).
3. A flight (``--flight``; the demo flight, generated when missing, by default): the wall time of the VO and the Kalman
   fusion without networks, and with the cpu_ recipes' networks (random init, the recipes' architectures and input
   size) correcting at 1 Hz, with the paper's correction, the one Table II's headline uses (``correction=search``:
   crops cut from the map about the predicted look point, the DEM's surfaces) and the one the drift flights use
   (``correction=robust``: the same, with its lost detection and re-localization, whose map index is built before
   the timing, as before a flight), against the flight's duration (real-time factor = flight time / wall time).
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
from xview.fusion.filter import fuse, fusion_settings
from xview.fusion.flight import load_flight, visual_odometry
from xview.geoloc.database import SatelliteDatabase
from xview.geoloc.localizer import Geolocalizer, LocalizerSettings
from xview.io import write_csv, write_image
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
    ap.add_argument("--flight", help="a flight folder (python -m xview.sim.flight); default: the demo flight, generated when missing")
    ap.add_argument("--vo", default="opencv", choices=("opencv", "noise_model"), help="the VO: opencv (the real one) or noise_model (fast tests only)")
    ap.add_argument("--index-crops", type=int, default=12096, help="the re-localization's index size (boston's map every 12.5 m: 12096)")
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
        geo = Geolocalizer(db, scene, loader, hybrid, loader, LocalizerSettings(k=args.k))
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
    index_ranking(args.index_crops, args.reps)

    flight_dir = Path(args.flight) if args.flight else ROOT / "data" / "demo" / "flights" / "demo"
    if not (flight_dir / "flight.json").exists():
        if args.flight:
            raise SystemExit(f"error: no flight at {flight_dir}: make one with python -m xview.sim.flight")
        for cmd in (["-m", "xview.sim.generate", "dataset=demo"], ["-m", "xview.sim.flight", "dataset=demo", "flight=demo"]):
            subprocess.run([sys.executable, *cmd], cwd=ROOT, check=True)
    flight_rates(flight_dir, args.k, args.vo)


def index_ranking(crops: int, reps: int) -> None:
    """A re-localization's ranking of a map index (``fusion.relocalize.grid_m``) by the cpu_ scene network (random init, its
    descriptor's shape; random unit descriptors): ``distance`` on the codes, every crop's spectrum computed anew, against
    ``index_distance`` on what ``index_codes`` keeps, in chunks. Same run, the same distances."""
    scene, _, loader = recipe_networks()
    with torch.inference_mode():
        f_uav = scene.uav_features(torch.rand(1, 3, loader.size, loader.size))
        codes = torch.nn.functional.normalize(torch.rand(crops, *f_uav.shape[1:]), dim=1)
        indexed = scene.index_codes(codes)
        same = torch.equal(scene.distance(f_uav, codes), scene.index_distance(f_uav, indexed))
        plain = latency(lambda: scene.distance(f_uav, codes), reps)
        kept = latency(lambda: scene.index_distance(f_uav, indexed), reps)
    print(f"a re-localization's ranking of {crops} indexed crops, the cpu_ scene network's descriptors {tuple(f_uav.shape[1:])}:")
    print(f"  distance on the codes:            {1000 * plain:8.1f} ms")
    print(f"  index_distance on the index:      {1000 * kept:8.1f} ms  ({plain / kept:.1f}x; the same distances: {same})")


def recipe_networks() -> tuple[torch.nn.Module, torch.nn.Module, ImageLoader]:
    """The cpu_ recipes' scene and camera-hybrid networks (random init) and their input loader."""
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    nets = []
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for experiment in ("cpu_scene", "cpu_camera_hybrid"):
            cfg = compose("train", overrides=[f"experiment={experiment}"])
            nets.append(instantiate(cfg.model).eval())
    return nets[0], nets[1], ImageLoader(int(cfg.data.image_size), cfg.data.mean, cfg.data.std)


def flight_rates(flight_dir: Path, k: int, vo_kind: str = "opencv") -> None:
    """The flight's wall time with VO and fusion alone, then with the paper's and the search's corrections at 1 Hz."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from xview.fusion.correctors import NetworkCorrector, geolocalizer_for

    flight = load_flight(flight_dir)
    duration = len(flight.t) / flight.meta["rate_hz"]
    vo_cfg = {"kind": vo_kind, "align_distance_m": 100.0, "params": {}, "seed": int(time.time())}  # a fresh seed: no VO cache
    t0 = time.perf_counter()
    vo, _ = visual_odometry(flight, vo_cfg)
    t_vo = time.perf_counter() - t0
    for p in flight_dir.glob(f"vo_{vo_kind}_*.npz"):  # this run's cache only: its seed is no one else's
        if p.stat().st_mtime > time.time() - t_vo - 60:
            p.unlink()
    scene, camera, loader = recipe_networks()
    db = SatelliteDatabase.load(flight_dir)
    print(
        f"flight {flight_dir.relative_to(ROOT) if flight_dir.is_relative_to(ROOT) else flight_dir}: {len(flight.t)} frames, {duration:.0f} s of flight, "
        f"{flight.meta['camera']['width_px']} px; the cpu_ recipes' networks (random init), {loader.size} px, {torch.get_num_threads()} threads"
    )
    base = {"correction_hz": 1.0, "process_noise": 0.01, "init_variance": [1.0] * 6, "gate_chi2": None}
    t0 = time.perf_counter()
    fuse(flight, vo, None, base)
    t_kf = time.perf_counter() - t0
    print(f"  VO + Kalman, no networks:            {t_vo + t_kf:7.1f} s wall -> real-time factor {duration / (t_vo + t_kf):6.1f}x")
    for correction in ("paper", "search", "robust"):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = OmegaConf.to_container(compose("flight", overrides=[f"correction={correction}", f"geoloc.k={k}"]), resolve=False)
        relocalize = fusion_settings(cfg["fusion"]).relocalize
        corrector = NetworkCorrector(geolocalizer_for(db, scene, loader, camera, loader, cfg["geoloc"]), relocalize)
        t0 = time.perf_counter()
        with torch.inference_mode():
            _, stats, _ = fuse(flight, vo, corrector, cfg["fusion"])
        t_geo = time.perf_counter() - t0
        print(
            f"  VO + Kalman + the hybrid at 1 Hz, correction={correction}: {t_vo + t_geo:7.1f} s wall -> real-time factor {duration / (t_vo + t_geo):6.1f}x "
            f"({1000 * stats['mean_correction_s']:.0f} ms a correction)"
        )


if __name__ == "__main__":
    main()
