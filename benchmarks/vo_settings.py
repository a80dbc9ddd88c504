"""The VO's settings compared on flights: drift, heading, tilt and scale, a row per (flight, setting), as a generated page.

    .venv/bin/python benchmarks/vo_settings.py --flights paper_val paper_val2 \\
        --row "as kept" --row "plane σ 0.05: plane_sigma=0.05" --out docs/notebook/rounds/<page>.md --jobs 2

A row is ``label[: key=value[, key=value …]]`` with the keys of ``vo.params`` (VOSettings, xview/vo/monocular.py).
Each run is xview's MonocularVO over every frame (or the first ``--frames``), its scale and frame fixed on the first
100 m of ground truth (DESIGN §6), as the flights' own VO. Runs are kept under ``outputs/vo_settings/<flight>/`` by
their settings and the VO's code, so a page is written again without running anything that has not changed.
Choose settings on validation flights only (paper_val*, long_val): the test flights report them.

The scale column is the VO's travel over the truth's in the last minute, after the alignment on the first 100 m: a
monocular VO whose scale drifts shows it there before its position error does.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from xview import geometry as G  # noqa: E402
from xview.errors import ConfigError  # noqa: E402
from xview.fusion.flight import load_flight  # noqa: E402
from xview.fusion.table import errors  # noqa: E402
from xview.io import atomic_write_bytes, prefetched, read_image  # noqa: E402
from xview.vo import MonocularVO, VOTrajectory, align_to_ground_truth  # noqa: E402


def parse_row(text: str) -> tuple[str, dict]:
    """``label: key=value, …`` → (label, params); numbers become numbers."""
    label, _, rest = text.partition(":")
    params = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise SystemExit(f"--row {text!r}: {item!r} is not key=value (e.g. 'plane σ 0.05: plane_sigma=0.05')")
        try:
            params[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            params[key.strip()] = value.strip()
    return label.strip(), params


def vo_code() -> str:
    import xview.vo

    return hashlib.sha1(b"".join(p.read_bytes() for p in sorted(Path(xview.vo.__file__).parent.glob("*.py")))).hexdigest()


def run_one(folder: str, params: dict, frames: int, cache_root: str) -> dict:
    """One (flight, setting): the VO's figures, from its kept run or a new one."""
    flight = load_flight(folder)
    n = frames or len(flight.frames)
    key = hashlib.sha1(json.dumps({"params": params, "frames": n, "code": vo_code()}, sort_keys=True).encode()).hexdigest()[:12]
    cache = Path(cache_root) / Path(folder).name / f"{key}.npz"
    if cache.exists():
        z = np.load(cache)
        raw = VOTrajectory(z["positions"], z["rotations"], z["lost"], z["keyframes"])
    else:
        cam = flight.meta["camera"]
        vo = MonocularVO(G.intrinsics(cam["hfov_deg"], cam["width_px"], cam["height_px"]), **params)
        raw = vo.run(prefetched(lambda p: read_image(p, grey=True), flight.frames[:n]))
        buf = io.BytesIO()
        np.savez(buf, positions=raw.positions, rotations=raw.rotations, lost=raw.lost, keyframes=raw.keyframes)
        cache.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(cache, buf.getvalue())
    positions, rotations = flight.positions[:n], flight.rotations[:n]
    aligned = align_to_ground_truth(raw, positions, rotations, 100.0)
    states = np.column_stack([aligned.positions, np.column_stack(G.heading_tilt_roll(aligned.rotations))])
    sub = type(flight)(flight.folder, flight.meta, flight.t[:n], positions, flight.heading[:n], flight.tilt[:n], flight.roll[:n], flight.frames[:n])
    e = errors(sub, states)
    last = sub.t >= sub.t[-1] - 60.0
    travel = lambda p: float(np.linalg.norm(np.diff(p[last], axis=0), axis=1).sum())  # noqa: E731
    e["scale_last_minute"] = travel(aligned.positions) / max(travel(positions), 1e-9)
    e["lost"] = int(aligned.lost.sum())
    e["length_m"], e["duration_s"], e["city"] = float(sub.length_m), float(sub.t[-1] - sub.t[0]), flight.meta["city"]
    return e


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flights", nargs="+", required=True, help="flight folders, or names under --data (e.g. paper_val long_val)")
    ap.add_argument("--data", default=str(ROOT / "data" / "cpu_film" / "flights"), help="where flight names are looked up")
    ap.add_argument("--row", action="append", required=True, help="'label' or 'label: key=value, …' (vo.params); repeat")
    ap.add_argument("--frames", type=int, default=0, help="only the first N frames of each flight (0: all)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time")
    ap.add_argument("--out", help="write the page here (markdown); else print it")
    ap.add_argument("--title", default="The VO's settings on the flights")
    args = ap.parse_args()
    rows = [parse_row(r) for r in args.row]
    folders = []
    for f in args.flights:
        folder = Path(f) if Path(f).is_dir() else Path(args.data) / f
        if not (folder / "flight.json").exists():
            raise SystemExit(f"--flights {f}: no flight at {folder} (make it with python -m xview.sim.flight, or give its folder)")
        folders.append(folder)
    for label, params in rows:  # a bad key fails here, before any run
        try:
            MonocularVO(np.eye(3), **params)
        except (ConfigError, TypeError) as e:
            raise SystemExit(f"--row {label!r}: {e}") from e
    cache_root = str(ROOT / "outputs" / "vo_settings")
    jobs = [(str(f), p, args.frames, cache_root) for f in folders for _, p in rows]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(run_one, *zip(*jobs)))
    command = "python benchmarks/vo_settings.py " + " ".join(sys.argv[1:])
    lines = [f"# {args.title}", "", f"Generated by `{command}`; never edited by hand.", ""]
    lines += ["| flight | VO setting | position RMSE | heading RMSE | tilt RMSE | scale, last minute | frames lost |", "|---|---|---|---|---|---|---|"]
    for i, folder in enumerate(folders):
        for j, (label, params) in enumerate(rows):
            e = results[i * len(rows) + j]
            name = f"{folder.name} ({e['city']}, {e['length_m'] / 1000:.1f} km, {e['duration_s']:.0f} s)" if j == 0 else ""
            setting = label + (f" (`{', '.join(f'{k}={v}' for k, v in params.items())}`)" if params else "")
            lines.append(
                f"| {name} | {setting} | {e['position_rmse_m']:.1f} m ({e['position_rmse_pct']:.2f} %) | {e['heading_rmse_deg']:.2f}° | "
                f"{e['tilt_rmse_deg']:.2f}° | {e['scale_last_minute']:.2f} | {e['lost']} |"
            )
    lines.append("")
    for j, (label, _) in enumerate(rows):
        mean = np.mean([results[i * len(rows) + j]["position_rmse_pct"] for i in range(len(folders))])
        lines.append(f"- {label}: mean drift {mean:.2f} % of the length over the {len(folders)} flights")
    text = "\n".join(lines) + "\n"
    if args.out:
        atomic_write_bytes(Path(args.out), text.encode())
        print(f"wrote {args.out}")
    print(text)


if __name__ == "__main__":
    main()
