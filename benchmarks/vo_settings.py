"""The VO's settings compared on flights: drift, heading, tilt and scale, a row per (flight, setting), as a generated page.

    .venv/bin/python benchmarks/vo_settings.py --flights paper_val paper_val2 \\
        --row "as kept" --row "plane σ 0.05: plane_sigma=0.05" --out docs/notebook/rounds/<page>.md --jobs 2

A row is ``label[: key=value[, key=value …]]`` with the keys of ``vo.params`` (VOSettings, xview/vo/monocular.py), and
``output`` (``vo.output``: ``final``, the run's refined and interpolated trajectory, or ``online``, each frame's pose as
the VO gave it then); the two outputs of one setting come from one run.
Each run is xview's MonocularVO over every frame, its scale and frame fixed on the first 100 m of ground truth
(DESIGN §6): the flight's own VO (``visual_odometry``), cached beside the flight by its settings and the VO's code, so
a page is written again without running anything that has not changed, and the kept settings reuse the flights' runs.
Choose settings on validation flights only (paper_val*, long_val): the test flights report them.

The scale column is the VO's travel over the truth's in the last minute, after the alignment on the first 100 m: a
monocular VO whose scale drifts shows it there before its position error does.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from xview import geometry as G  # noqa: E402
from xview.errors import ConfigError  # noqa: E402
from xview.fusion.flight import load_flight, visual_odometry, vo_output  # noqa: E402
from xview.fusion.table import errors  # noqa: E402
from xview.io import atomic_write_bytes  # noqa: E402
from xview.vo import MonocularVO  # noqa: E402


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


VO_KEYS = ("output",)  # a row's keys of conf/flight.yaml's vo: itself, not of vo.params


def vo_config(row: dict) -> dict:
    """The flight's ``vo`` config node for a row's keys (conf/flight.yaml's, the row's ``vo.params`` and :data:`VO_KEYS`)."""
    params = {k: v for k, v in row.items() if k not in VO_KEYS}
    own = {k: row[k] for k in VO_KEYS if k in row}
    return {"kind": "opencv", "align_distance_m": 100.0, "seed": 0, "cache": True, "params": params, **own}


def run_vo(folder: str, row: dict) -> None:
    """The VO of a (flight, setting), into its cache beside the flight (where it is not there yet)."""
    visual_odometry(load_flight(folder), vo_config(row))


def run_one(folder: str, params: dict) -> dict:
    """One (flight, setting): the VO's figures. The VO runs as a flight's own does (visual_odometry, conf/flight.yaml's
    vo: with these params), and shares its cache beside the flight: the kept settings' row reuses simulate_flight's."""
    flight = load_flight(folder)
    cfg = vo_config(params)
    aligned, _ = visual_odometry(flight, cfg)
    states = np.column_stack([aligned.positions, np.column_stack(G.heading_tilt_roll(aligned.rotations))])
    e = errors(flight, states)
    last = flight.t >= flight.t[-1] - 60.0
    travel = lambda p: float(np.linalg.norm(np.diff(p[last], axis=0), axis=1).sum())  # noqa: E731
    e["scale_last_minute"] = travel(aligned.positions) / max(travel(flight.positions), 1e-9)
    e["lost"] = int(aligned.lost.sum())
    e["length_m"], e["duration_s"], e["city"] = float(flight.length_m), float(flight.t[-1] - flight.t[0]), flight.meta["city"]
    return e


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flights", nargs="+", required=True, help="flight folders, or names under --data (e.g. paper_val long_val)")
    ap.add_argument("--data", default=str(ROOT / "data" / "cpu_film" / "flights"), help="where flight names are looked up")
    ap.add_argument("--row", action="append", required=True, help="'label' or 'label: key=value, …' (vo.params); repeat")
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
            cfg = vo_config(params)
            MonocularVO(np.eye(3), **cfg["params"])
            vo_output(cfg)
        except (ConfigError, TypeError) as e:
            raise SystemExit(f"--row {label!r}: {e}") from e
    jobs = [(str(f), p) for _, p in rows for f in folders]  # a row over every flight, then the next: list the kept settings last to reuse the flights' runs
    runs = {}  # one VO run per (flight, setting): the outputs of a setting share its run's cache, so run it once first
    for folder, p in jobs:
        runs.setdefault((folder, json.dumps(vo_config(p)["params"], sort_keys=True)), (folder, p))
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        list(pool.map(run_vo, *zip(*runs.values())))
        done = list(pool.map(run_one, *zip(*jobs)))  # read from the caches
    results = [done[j * len(folders) + i] for i in range(len(folders)) for j in range(len(rows))]  # by flight, then row
    command = shlex.join(["python", "benchmarks/vo_settings.py", *sys.argv[1:]])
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
        mean = {k: np.mean([results[i * len(rows) + j][k] for i in range(len(folders))]) for k in ("position_rmse_pct", "heading_rmse_deg", "tilt_rmse_deg")}
        lines.append(
            f"- {label}: over the {len(folders)} flights, mean drift {mean['position_rmse_pct']:.2f} % of the length, "
            f"heading RMSE {mean['heading_rmse_deg']:.2f}°, tilt RMSE {mean['tilt_rmse_deg']:.2f}°"
        )
    text = "\n".join(lines) + "\n"
    if args.out:
        atomic_write_bytes(Path(args.out), text.encode())
        print(f"wrote {args.out}")
    print(text)


if __name__ == "__main__":
    main()
