"""The benchmarks run (their figures are for `make bench`, never asserted as timings here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_precision_times_both_precisions_side_by_side():
    cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_precision.py"), "--experiment", "demo_camera_hybrid", "--batch", "2", "--steps", "1", "--warmup", "0"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert any("bf16 instructions (AMX, AVX512-BF16): " in line for line in lines)
    step = {name: float(line.split(":")[1].split()[0]) for line in lines for name in ("bf16 autocast", "float32") if f"training step, {name}:" in line}
    assert set(step) == {"bf16 autocast", "float32"} and all(v > 0 for v in step.values())
    ratio = float(next(line for line in lines if line.startswith("ratio bf16 / float32:")).split(":")[1].split()[0])
    assert abs(ratio - step["bf16 autocast"] / step["float32"]) < 0.01 + 0.01 * ratio  # the printed ratio is the two printed times'
