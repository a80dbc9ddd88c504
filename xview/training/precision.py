"""bf16 on a CPU: fast where the CPU has bf16 instructions (AMX, AVX512-BF16), emulated and far slower than float32 elsewhere.

The cpu_ and demo recipes train under ``trainer.precision=bf16-mixed``, which
on a CPU with AMX runs a training step several times faster than float32.
Without those instructions oneDNN emulates bf16: a training step of the
cpu_ hybrid at batch 64 took 19.8 s in bf16 against 2.2 s in float32 on a
2-core AMD EPYC with AVX2 only (docs/TRAINING.md), so a fit bounded by
``trainer.max_time`` would see a ninth of its steps. ``bf16_fallback=true``
(train.py and evaluate.py; the default) runs such a fit or evaluation in
float32 instead and says so in the log; ``false`` keeps bf16 wherever.
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch

log = logging.getLogger(__name__)


def cpu_has_bf16() -> bool:
    """Whether this CPU computes bf16 in hardware (AMX tiles or AVX512-BF16)."""
    try:
        return bool(torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported())
    except AttributeError:  # an older or newer torch without these probes: read the CPU's flags
        try:
            flags = Path("/proc/cpuinfo").read_text().split()
        except OSError:
            return False
        return "amx_bf16" in flags or "avx512_bf16" in flags


def on_cpu(accelerator: str | None) -> bool:
    """Whether a Trainer with this ``accelerator`` runs on the CPU."""
    return accelerator == "cpu" or (accelerator in (None, "auto") and not torch.cuda.is_available())


def effective_precision(precision: str, cpu: bool, fallback: bool = True, has_bf16: bool | None = None) -> str:
    """``precision``, or ``32-true`` where it asks for bf16 on a CPU without bf16 instructions (and ``fallback``)."""
    if not (fallback and cpu and str(precision).startswith("bf16")):
        return str(precision)
    if cpu_has_bf16() if has_bf16 is None else has_bf16:
        return str(precision)
    log.warning(
        "precision %s on a CPU without bf16 instructions (AMX, AVX512-BF16) is emulated and several times slower than float32: "
        "running 32-true instead (bf16_fallback=false keeps bf16)",
        precision,
    )
    return "32-true"


def trainer_precision(cfg) -> str:
    """The precision a train.py config really runs here: ``trainer.precision`` after ``bf16_fallback``."""
    return effective_precision(cfg.trainer.get("precision", "32-true"), on_cpu(cfg.trainer.get("accelerator")), bool(cfg.get("bf16_fallback", True)))
