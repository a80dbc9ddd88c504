"""Generation throughput of both render engines vs the bare warp of the same views, side by side in one run.

    make bench-generate            # or: .venv/bin/python benchmarks/bench_generate.py --pairs 200

1. Generates a dataset (worlds + pairs) once, to have the worlds.
2. Generates it again, once per render engine (``numba``, the default, and
   ``numpy``, the reference it replaced), into fresh folders that already hold
   those worlds, so the time is the pairs alone: sampling, ray-marched
   anti-aliased rendering, PNG encoding and atomic writes, labels.
3. Warps the same views with bare ``cv2.warpPerspective`` (UAV, flat ground,
   bilinear, no anti-aliasing) and ``cv2.warpAffine`` (satellite), in memory.
4. Renders the dataset's own views of the train world in memory with each
   engine (the renderer alone: no world loading, PNG encoding or writes).
5. Renders flight frames at a real camera's resolution (``--flight-px``,
   512 by default) over the same world with each engine.

Steps 4 and 5 take the best of three rounds, the engines taking turns in
each, so that a busy moment of the machine does not decide the ratio.

Prints pairs/s and pixels/s per worker for each, the ratio of the engines,
and each engine's ratio to the bare warp.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from xview import geometry as G
from xview.io import read_csv
from xview.sim import generate as gen
from xview.sim.dataset_spec import spec_from_config
from xview.sim.render import ENGINES
from xview.sim.world import World

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="cpu", help="dataset preset whose geometry and image sizes to use")
    ap.add_argument("--pairs", type=int, default=240, help="train pairs to generate (val/test get a tenth each)")
    ap.add_argument("--workers", type=int, default=1, help="generation worker processes (the warp loop runs on one)")
    ap.add_argument("--flight-px", type=int, default=512, help="side of the flight frames rendered by each engine")
    ap.add_argument("--flight-frames", type=int, default=8, help="flight frames per engine")
    ap.add_argument("overrides", nargs="*", help="more generate.py overrides, e.g. dataset.world.cuboid_m=300 (a smaller world)")
    args = ap.parse_args()
    n_small = max(1, args.pairs // 10)
    overrides = [
        f"dataset={args.dataset}",
        "dataset.name=bench",
        f"dataset.counts.train={args.pairs}",
        f"dataset.counts.val={n_small}",
        f"dataset.counts.test={n_small}",
        "dataset.world.train=[chicago]",
        "dataset.world.test=[detroit]",
        *args.overrides,
    ]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = OmegaConf.to_container(compose("generate", overrides=overrides).dataset, resolve=True)
    spec = spec_from_config(cfg)
    tmp = Path(tempfile.mkdtemp(prefix="xview-bench-"))
    try:
        t0 = time.perf_counter()
        first = gen.generate(cfg, tmp / "a" / "bench", root=ROOT, num_workers=args.workers, progress=False)
        t_first = time.perf_counter() - t0
        from xview.io import read_json, write_json

        t_pairs = {}
        for engine in ENGINES:
            second = tmp / engine / "bench"
            second.mkdir(parents=True)
            shutil.copytree(first / "worlds", second / "worlds", copy_function=os.link)
            manifest = read_json(first / "manifest.json")
            manifest.update(complete=False)
            write_json(second / "manifest.json", manifest)
            t0 = time.perf_counter()
            gen.generate(cfg, second, root=ROOT, num_workers=args.workers, progress=False, engine=engine)
            t_pairs[engine] = time.perf_counter() - t0
        total = sum(spec.counts.values())

        rows = [r for s in gen.SPLITS for r in read_csv(second / s / "labels.csv")]
        worlds = {n: World.load(second / "worlds" / n / "world.json") for n in spec.world_names}
        cam, side, size = spec.camera, spec.sat_side_m, spec.sat_size_px
        t0 = time.perf_counter()
        for r in rows:
            w = worlds[r["city"]]
            pos = np.array([float(r["x"]), float(r["y"]), float(r["z"])])
            h = G.homography_ground_to_image(pos, G.rotation_wc(float(r["heading_deg"]), float(r["tilt_deg"])), cam.k)
            a = w.raster_to_world()
            cv2.warpPerspective(w.earth_rgb, h @ a, (cam.width_px, cam.height_px), flags=cv2.INTER_LINEAR)
            uv = w.to_pixel(np.array([float(r["sat_x"]), float(r["sat_y"])]))
            s = size / (side / w.gsd_m)
            m = np.array([[s, 0, size / 2 - 0.5 - s * (uv[0] + 0.5) + 0.5 * s], [0, s, size / 2 - 0.5 - s * (uv[1] + 0.5) + 0.5 * s]])
            cv2.warpAffine(w.map_rgb, m, (size, size), flags=cv2.INTER_LINEAR)
        t_warp = time.perf_counter() - t0
        flight = _flight_frames(worlds[spec.worlds_by_split["test"][0]], rows, cam.hfov_deg, args.flight_px, args.flight_frames)
        views = _dataset_views(worlds[spec.worlds_by_split["train"][0]], rows, cam, side, size)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    warp_rate = len(rows) / t_warp
    print(f"dataset preset {args.dataset}: {cam.width_px}x{cam.height_px} UAV, {size}x{size} satellite, {spec.gsd_m} m/px worlds")
    print(f"worlds + {total} pairs, first run:            {t_first:8.1f} s")
    for engine in ENGINES:
        rate = total / t_pairs[engine]
        print(
            f"generation ({engine:5s}), pairs written to disk: {rate:8.1f} pairs/s  "
            f"({args.workers} worker(s), {t_pairs[engine]:.1f} s); / bare warp {rate / warp_rate:.3f}"
        )
    print(f"bare warpPerspective + warpAffine, memory:   {warp_rate:8.1f} pairs/s  (1 process)")
    print(f"ratio numba / numpy, dataset pairs:          {t_pairs['numpy'] / t_pairs['numba']:8.2f} x")
    for engine in ENGINES:
        print(f"dataset views rendered in memory ({engine:5s}): {views[engine]:8.1f} pairs/s  (UAV + satellite, no world loading or PNG encoding)")
    print(f"ratio numba / numpy, dataset views:          {views['numba'] / views['numpy']:8.2f} x  (target >= 10x)")
    px = args.flight_px
    for engine in ENGINES:
        print(f"flight frames {px}x{px} ({engine:5s}):            {flight[engine]:8.2f} frames/s = {flight[engine] * px * px / 1e6:.2f} Mpx/s per worker")
    print(f"ratio numba / numpy, flight frames:          {flight['numba'] / flight['numpy']:8.2f} x  (target >= 10x)")


def _flight_frames(world: World, rows: list, hfov_deg: float, size: int, n: int, repeats: int = 3) -> dict[str, float]:
    """UAV frames/s of each engine at ``size`` px over the views of the first ``n`` test pairs (one process; the best of ``repeats``, engines interleaved)."""
    from xview.sim.render import Camera, Renderer

    views = [r for r in rows if r["city"] == world.name][:n]
    renderers = {engine: Renderer(world, Camera(hfov_deg, size, size), engine=engine) for engine in ENGINES}
    for r in renderers.values():
        r.uav(*_view(views[0]))  # compile / warm up

    def once(r) -> None:
        for v in views:
            r.uav(*_view(v))

    return _best_rates(renderers, once, len(views), repeats)


def _best_rates(renderers: dict, once, count: int, repeats: int) -> dict[str, float]:
    """Items/s of each engine's ``once(renderer)`` (``count`` items): the best of ``repeats`` rounds, the engines taking turns in each."""
    best = {engine: 0.0 for engine in renderers}
    for _ in range(repeats):
        for engine, r in renderers.items():
            t0 = time.perf_counter()
            once(r)
            best[engine] = max(best[engine], count / (time.perf_counter() - t0))
    return best


def _view(row: dict) -> tuple[np.ndarray, float, float]:
    """A labels.csv row's camera: position (3,), heading and tilt (°)."""
    return np.array([float(row["x"]), float(row["y"]), float(row["z"])]), float(row["heading_deg"]), float(row["tilt_deg"])


def _dataset_views(world: World, rows: list, cam, side_m: float, size: int, repeats: int = 3) -> dict[str, float]:
    """Pairs/s of each engine rendering the dataset's own views of ``world`` (UAV + satellite), in memory, one process (the best of ``repeats``)."""
    from xview.sim.render import Renderer

    views = [r for r in rows if r["city"] == world.name]
    renderers = {engine: Renderer(world, cam, engine=engine) for engine in ENGINES}
    for r in renderers.values():  # compile / warm up
        r.uav(*_view(views[0]))
        r.satellite(np.array([float(views[0]["sat_x"]), float(views[0]["sat_y"])]), side_m, size)

    def once(r) -> None:
        for v in views:
            r.uav(*_view(v))
            r.satellite(np.array([float(v["sat_x"]), float(v["sat_y"])]), side_m, size)

    return _best_rates(renderers, once, len(views), repeats)


if __name__ == "__main__":
    main()
