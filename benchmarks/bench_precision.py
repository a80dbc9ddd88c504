"""One training step of a recipe's network in bf16 autocast and in float32, side by side: is bf16 worth it on this CPU?

    make bench-precision     # or: .venv/bin/python benchmarks/bench_precision.py --experiment cpu_camera_hybrid --batch 64

Builds the recipe's model from train.py's config (``--experiment``), feeds it
random images and labels of the recipe's size, and times forward, loss,
backward and an AdamW step, best of ``--steps`` after ``--warmup``, first in
bf16 autocast, then in float32. With AMX or AVX512-BF16 bf16 is the faster;
without them oneDNN emulates it, and ``bf16_fallback`` (train.py,
evaluate.py; xview/training/precision.py) runs such a fit in float32.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from xview.training.precision import cpu_has_bf16

ROOT = Path(__file__).resolve().parents[1]


def step_seconds(model, batch: dict, bf16: bool, steps: int, warmup: int) -> float:
    """The best wall time of one training step (forward, loss, backward, AdamW) over ``steps`` after ``warmup``."""
    opt = torch.optim.AdamW(model.parameters(), 1e-4)
    best = float("inf")
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = model.loss(model.training_forward(batch), batch)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if i >= warmup:
            best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiment", default="cpu_camera_hybrid", help="a camera recipe (its model and image size)")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    args = ap.parse_args()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[f"experiment={args.experiment}"])
    torch.manual_seed(0)
    model = instantiate(cfg.model).train()
    size, b = int(cfg.data.image_size), args.batch
    batch = {
        "uav": torch.rand(b, 3, size, size),
        "sat": torch.rand(b, 3, size, size),
        "heading": torch.rand(b) * 360 - 180,
        "tilt": torch.rand(b) * 45,
        "rel": torch.randn(b, 3) * 30 + torch.tensor([0.0, 0.0, 150.0]),
    }
    bf16 = step_seconds(model, batch, True, args.steps, args.warmup)
    fp32 = step_seconds(model, batch, False, args.steps, args.warmup)
    print(
        f"{args.experiment}: {type(model).__name__}, {size} px, batch {b}, {torch.get_num_threads()} threads; "
        f"bf16 instructions (AMX, AVX512-BF16): {'yes' if cpu_has_bf16() else 'no'}"
    )
    print(f"training step, bf16 autocast: {bf16:7.3f} s")
    print(f"training step, float32:       {fp32:7.3f} s")
    print(f"ratio bf16 / float32:         {bf16 / fp32:7.2f}  (< 1: bf16 pays here)")


if __name__ == "__main__":
    main()
