"""Monocular VO on the cpu paper flight: drift, heading and tilt RMSE, frames/s and the real-time factor.

    make bench-vo            # or: .venv/bin/python benchmarks/bench_vo.py --flight data/cpu_film/flights/paper

Runs xview's MonocularVO (no cache) over every frame of the flight, fixes its
scale and frame on the first 100 m of ground truth (DESIGN §6, as the paper did
with ORB-SLAM2), and prints, beside the paper's ORB-SLAM2 figures:

* position RMSE in metres and in % of the trajectory length (drift);
* heading RMSE (wrapped) and tilt RMSE, degrees;
* frames marked lost, and whether every loss was recovered;
* frames/s of the VO alone (frames decoded beforehand, timed apart) and the
  real-time factor (flight duration / VO time) on this machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from xview import geometry as G
from xview.fusion.flight import load_flight
from xview.fusion.table import errors
from xview.io import read_image
from xview.vo import MonocularVO, align_to_ground_truth

ROOT = Path(__file__).resolve().parents[1]
PAPER_ORB_SLAM2 = {"position_rmse_pct": 5.5, "position_rmse_m": 141.8, "heading_rmse_deg": 3.2, "tilt_rmse_deg": 10.9}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--flight",
        default=str(ROOT / "data" / "cpu_film" / "flights" / "paper"),
        help="a flight folder (python -m xview.sim.flight dataset=cpu_film flight=paper)",
    )
    ap.add_argument("--frames", type=int, default=0, help="only the first N frames (0: all)")
    args = ap.parse_args()
    flight = load_flight(args.flight)
    n = args.frames or len(flight.frames)
    cam = flight.meta["camera"]
    t0 = time.perf_counter()
    grey = [cv2.cvtColor(read_image(p), cv2.COLOR_RGB2GRAY) for p in flight.frames[:n]]
    t_decode = time.perf_counter() - t0
    vo = MonocularVO(G.intrinsics(cam["hfov_deg"], cam["width_px"], cam["height_px"]))
    t0 = time.perf_counter()
    raw = vo.run(grey)
    t_vo = time.perf_counter() - t0
    positions, rotations = flight.positions[:n], flight.rotations[:n]
    aligned = align_to_ground_truth(raw, positions, rotations, 100.0)
    states = np.column_stack([aligned.positions, np.column_stack(G.heading_tilt_roll(aligned.rotations))])
    sub = type(flight)(flight.folder, flight.meta, flight.t[:n], positions, flight.heading[:n], flight.tilt[:n], flight.roll[:n], flight.frames[:n])
    e = errors(sub, states)
    duration = n / float(flight.meta["rate_hz"])
    lost = aligned.lost
    recovered = not lost[-1] if lost.any() else True
    print(f"flight {flight.folder} ({flight.meta['city']}): {n} frames, {sub.length_m:.0f} m, {cam['width_px']}x{cam['height_px']} px at {cam['hfov_deg']:g}°")
    print(f"{'':26s}{'xview VO':>14s}{'paper ORB-SLAM2':>18s}")
    print(f"{'position RMSE':26s}{e['position_rmse_m']:11.1f} m {PAPER_ORB_SLAM2['position_rmse_m']:14.1f} m")
    print(f"{'  % of the length':26s}{e['position_rmse_pct']:11.2f} % {PAPER_ORB_SLAM2['position_rmse_pct']:14.1f} %")
    print(f"{'heading RMSE':26s}{e['heading_rmse_deg']:11.2f} ° {PAPER_ORB_SLAM2['heading_rmse_deg']:14.1f} °")
    print(f"{'tilt RMSE':26s}{e['tilt_rmse_deg']:11.2f} ° {PAPER_ORB_SLAM2['tilt_rmse_deg']:14.1f} °")
    print(f"{'frames lost':26s}{int(lost.sum()):12d}   (every loss recovered: {'yes' if recovered else 'no'})")
    print(f"{'VO frames/s':26s}{n / t_vo:12.1f}   (decoding the PNGs apart: {n / t_decode:.0f} frames/s)")
    print(f"{'real-time factor':26s}{duration / t_vo:11.2f} x  ({duration:.0f} s of flight in {t_vo:.1f} s; target >= 2x)")


if __name__ == "__main__":
    main()
