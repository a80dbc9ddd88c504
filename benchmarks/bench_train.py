"""Lightning loop vs a bare PyTorch loop, same model, data and steps; and GFLOP/s vs the matmul peak.

    make bench-train     # or: .venv/bin/python benchmarks/bench_train.py --experiment cpu_camera_hybrid --steps 30

The model, data module and optimiser are built from train.py's own config
(``--experiment``, on ``--dataset``, generated if missing). Both loops skip
``--warmup`` steps before timing. FLOPs of one training step (forward +
backward) are counted by ``torch.utils.flop_counter``; the peak is a large
float32 (and bf16) matmul on this machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import lightning as L
import torch
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from xview.models.scene import SceneModel
from xview.training.loop import build, model_class, resolve_monitor
from xview.training.precision import cpu_has_bf16, trainer_precision

ROOT = Path(__file__).resolve().parents[1]


class _Clock(L.Callback):
    def __init__(self, warmup: int):
        self.warmup, self.t0, self.t1 = warmup, None, None

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if trainer.global_step == self.warmup and self.t0 is None:
            self.t0 = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        self.t1 = time.perf_counter()


def _loss(model, batch):
    if isinstance(model, SceneModel):
        return model._step(batch)[0]
    return model.loss(model.training_forward(batch), batch)["loss"]  # as CameraModel.training_step


def matmul_peak(dtype: torch.dtype, n: int = 2048, reps: int = 10) -> float:
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    a @ b
    t0 = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2 * n**3 * reps / (time.perf_counter() - t0) / 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiment", default="cpu_camera_hybrid")
    ap.add_argument("--dataset", default="demo", help="dataset preset to train on (generated when missing)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("overrides", nargs="*", help="more train.py overrides, e.g. paths.data_dir=/tmp/data dataset.counts.train=64")
    args = ap.parse_args()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[
                f"experiment={args.experiment}",
                f"dataset={args.dataset}",
                f"paths.root_dir={ROOT}",
                f"paths.output_dir={ROOT / 'outputs' / 'bench_train'}",
                "data.num_workers=2",
                *args.overrides,
            ],
        )
    resolve_monitor(cfg)
    total = args.steps + args.warmup
    asked = str(cfg.trainer.precision)
    with open_dict(cfg):
        cfg.trainer.precision = trainer_precision(cfg)  # what train.py runs here
        cfg.trainer.max_steps = total
        cfg.trainer.max_epochs = 1000  # max_steps ends it; a cosine recipe's T_max follows max_epochs, which must stay > 0
        cfg.trainer.max_time = None
        cfg.trainer.limit_val_batches = 0
        cfg.trainer.enable_checkpointing = False
        cfg.trainer.enable_progress_bar = False
    L.seed_everything(0)
    dm = build(cfg.data, mode=model_class(cfg).pair_mode)
    dm.prepare_data()
    dm.setup()
    batch_size = int(cfg.data.batch_size)

    # Lightning: train.py's loop.
    clock = _Clock(args.warmup)
    trainer = build(cfg.trainer, callbacks=[clock], logger=False)
    trainer.fit(build(cfg.model), datamodule=dm)
    lightning_rate = args.steps * batch_size / (clock.t1 - clock.t0)

    # Bare PyTorch: same model class, optimiser, precision and data loader.
    model = build(cfg.model)
    model.train()
    opt = model.configure_optimizers()
    opt = opt["optimizer"] if isinstance(opt, dict) else opt
    bf16 = str(cfg.trainer.precision).startswith("bf16")
    loader = iter(dm.train_dataloader())
    t0 = None
    for step in range(total):
        if step == args.warmup:
            t0 = time.perf_counter()
        try:
            batch = next(loader)
        except StopIteration:
            loader = iter(dm.train_dataloader())
            batch = next(loader)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = _loss(model, batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    bare_rate = args.steps * batch_size / (time.perf_counter() - t0)

    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter, torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        _loss(model, batch).backward()
    gflop_per_pair = counter.get_total_flops() / batch_size / 1e9
    peak32 = matmul_peak(torch.float32)
    peak16 = matmul_peak(torch.bfloat16) if cpu_has_bf16() else float("nan")  # emulated bf16 (no AMX or AVX512-BF16) takes minutes and is no peak
    peak = peak16 if bf16 else peak32
    print(
        f"experiment {args.experiment} on dataset {args.dataset}: {type(model).__name__}, {cfg.data.image_size} px, batch {batch_size}, "
        f"precision {cfg.trainer.precision}, {torch.get_num_threads()} threads"
    )
    print(f"Lightning (train.py loop): {lightning_rate:7.1f} pairs/s")
    print(f"bare PyTorch loop:         {bare_rate:7.1f} pairs/s")
    print(f"ratio Lightning / bare:    {lightning_rate / bare_rate:7.3f}  (target >= 0.9)")
    print(f"training FLOPs: {gflop_per_pair:.2f} GFLOP per pair -> {gflop_per_pair * bare_rate:.1f} GFLOP/s achieved")
    print(
        f"matmul peak: {peak32:.1f} GFLOP/s float32, {peak16:.1f} GFLOP/s bf16 -> "
        f"{100 * gflop_per_pair * bare_rate / peak:.0f} % of the {'bf16' if bf16 else 'float32'} peak"
    )
    print(
        f"bf16 instructions (AMX, AVX512-BF16): {'yes' if cpu_has_bf16() else 'no'}; "
        f"the recipe asks {asked}, train.py runs {cfg.trainer.precision} (bf16_fallback)"
    )


if __name__ == "__main__":
    main()
