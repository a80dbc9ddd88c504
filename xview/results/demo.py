"""``make demo``: the whole pipeline on the embedded default world, step by step.

generate the demo dataset → its flight → train scene, camera_hybrid and
camera_regression (``demo_`` experiments) → evaluate them (Table I) →
simulate the flight (Table II). Each step is the README's own command, run
as a subprocess; the tables and the paths of the plots and TensorBoard logs
are printed at the end.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from xview.errors import USER_ERROR_STATUS

ROOT = Path(__file__).resolve().parents[2]
MODELS = ("camera_hybrid", "scene", "camera_regression")  # the hybrid first: the scene network starts from its polar trunks


class StepFailed(Exception):
    """A step's command failed; it has printed its own message."""

    def __init__(self, title: str, status: int):
        super().__init__(f"{title}: exit status {status}")
        self.status = status


def run(args: list[str], title: str) -> float:
    print(f"\n=== {title}\n$ {' '.join(['python', *args])}", flush=True)
    t0 = time.perf_counter()
    status = subprocess.run([sys.executable, *args], cwd=ROOT).returncode
    if status != 0:
        raise StepFailed(title, status)
    return time.perf_counter() - t0


def _shown(path: Path) -> Path:
    """``path`` relative to the repository when it lies inside it."""
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def main() -> None:
    try:
        pipeline()
    except StepFailed as e:
        # The step printed its own one-line error (status 2) or its traceback (a bug).
        print(f"demo stopped at step {e}", file=sys.stderr)
        sys.exit(e.status if e.status == USER_ERROR_STATUS else 1)


def pipeline() -> None:
    t_start = time.perf_counter()
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    base = Path(os.environ.get("XVIEW_ROOT", ROOT)) / "outputs" / "demo" / stamp
    times = {}
    times["generate"] = run(["-m", "xview.sim.generate", "dataset=demo"], "1/5 dataset (data/demo)")
    times["flight"] = run(["-m", "xview.sim.flight", "dataset=demo", "flight=demo"], "2/5 flight and satellite database (data/demo/flights/demo)")
    ckpts = {}
    for m in MODELS:
        run_dir = base / f"train_{m}"
        extra = [f"model.pretrained={ckpts['camera_hybrid']}"] if m == "scene" else []
        times[f"train_{m}"] = run(["train.py", f"experiment=demo_{m}", *extra, f"hydra.run.dir={run_dir}"], f"3/5 train {m}")
        ckpts[m] = json.loads((run_dir / "metrics.json").read_text())["best_ckpt"]
    slots = [f"scene_ckpt={ckpts['scene']}", f"hybrid_ckpt={ckpts['camera_hybrid']}", f"regression_ckpt={ckpts['camera_regression']}"]
    times["evaluate"] = run(["evaluate.py", "dataset=demo", *slots, f"hydra.run.dir={base / 'evaluate'}"], "4/5 evaluate (Table I)")
    from xview.fusion.correctors import oracle_overrides

    oracle = oracle_overrides(base / "evaluate" / "metrics.json")  # the oracle row at the hybrid's own validation errors
    times["flight_sim"] = run(
        ["simulate_flight.py", "dataset=demo", "flight_name=demo", *slots, *oracle, f"hydra.run.dir={base / 'flight'}"], "5/5 simulate the flight (Table II)"
    )
    total = time.perf_counter() - t_start
    print("\n" + (base / "evaluate" / "table_i.md").read_text())
    print((base / "evaluate" / "scene.md").read_text())
    print((base / "flight" / "table_ii.md").read_text())
    print("Plots:")
    for p in sorted([*(base / "evaluate").glob("*.png"), *(base / "flight").glob("*.png")]):
        print(f"  {_shown(p)}")
    print(f"TensorBoard: .venv/bin/tensorboard --logdir {_shown(base)}")
    print("Wall time: " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items()) + f"; total {total / 60:.1f} min")


if __name__ == "__main__":
    main()
