"""Training runs side by side, as a markdown table generated from their own files: ``python -m xview.compare RUN [RUN ...]``.

For each ``train.py`` run folder: the command that made it, the epochs it ran,
its wall time, its best epoch and the validation errors there (TensorBoard),
and, with ``--eval DIR``, the ``evaluate.py`` figures of its checkpoint
(validation and the 25 m-jitter set). Beside them: the chance row of the
split's own labels, the paper's Table I and issue 7's bars. Then the
validation errors after every epoch, one table a metric, so that two recipes
can be compared where both are at the same point of their fit.

    python -m xview.compare outputs/a outputs/b --eval outputs/eval_a outputs/eval_b --out docs/compare.md

It reads only what the runs wrote (``metrics.json``, ``.hydra/overrides.yaml``,
``tensorboard/``); docs/TRAINING.md's tables of recent rounds come from it,
each with the command that made it.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from xview.errors import DataNotFoundError, UserError

#: The validation errors compared: TensorBoard tag stem (``val/<stem>_mean``), column label.
METRICS = (("horizontal_m", "horizontal m"), ("vertical_m", "vertical m"), ("heading_deg", "heading °"), ("tilt_deg", "tilt °"))
#: ``evaluate.py``'s checkpoint slots and the row each fills.
CKPT_SLOTS = {"hybrid_ckpt": "hybrid", "regression_ckpt": "regression"}
ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Run:
    """One ``train.py`` run folder, read back."""

    path: Path
    command: str
    curves: dict[str, list[float]]  # metric stem → val mean after each epoch (1-based order)
    best_epoch: int | None  # 1-based
    wall_s: float | None
    wall_exact: bool  # from metrics.json (the fit's own clock), else TensorBoard's first to last event
    role: str  # "hybrid" | "regression" | "" (what an evaluate.py row of its checkpoint is called)
    evaluated: dict[str, dict[str, float]] = field(default_factory=dict)  # evaluation set → evaluate.py's metrics

    @property
    def epochs(self) -> int:
        return max((len(v) for v in self.curves.values()), default=0)


def read_run(path: Path) -> Run:
    """A run folder's command, per-epoch validation curves, best epoch and wall time; a clear error if it is not one."""
    path = Path(path)
    tb = path / "tensorboard"
    if not tb.is_dir():
        raise DataNotFoundError(f"{path}: no tensorboard/ folder; pass the folder train.py wrote (hydra.run.dir), e.g. outputs/<date>/<time>")
    metrics = _json(path / "metrics.json") or {}
    command = metrics.get("command") or _command_from_overrides(path)
    curves, first, last = _val_curves(tb)
    if not any(curves.values()):
        raise UserError(f"{tb}: no validation point in its event files (val/*_mean); did the run finish an epoch?")
    best = _best_epoch(metrics, curves)
    wall = metrics.get("fit_wall_s")
    role = "regression" if "regression" in _model_target(path).lower() else "hybrid"
    return Run(path, command, curves, best, float(wall) if wall is not None else (last - first if last > first else None), wall is not None, role)


def _json(path: Path) -> Any:
    return json.loads(path.read_text()) if path.is_file() else None


def _command_from_overrides(path: Path) -> str:
    """``python train.py <overrides>`` from Hydra's record of the run (``.hydra/overrides.yaml``)."""
    f = path / ".hydra" / "overrides.yaml"
    if not f.is_file():
        return "(unknown: no metrics.json command nor .hydra/overrides.yaml)"
    from omegaconf import OmegaConf

    return " ".join(["python train.py", *(shlex.quote(str(o)) for o in OmegaConf.load(f))])


def _model_target(path: Path) -> str:
    f = path / "run_config.yaml"
    if not f.is_file():
        return ""
    from omegaconf import OmegaConf

    return str(OmegaConf.select(OmegaConf.load(f), "model._target_") or "")


def _val_curves(tb: Path) -> tuple[dict[str, list[float]], float, float]:
    """Each metric's validation means in epoch order (the sanity check's NaN and repeated steps of a resume dropped), and the events' first and last wall time."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tb), size_guidance={"scalars": 0, "images": 1, "histograms": 1, "tensors": 1}).Reload()
    tags = set(events.Tags().get("scalars", []))
    curves: dict[str, list[float]] = {}
    first, last = math.inf, -math.inf
    for stem, _ in METRICS:
        tag = f"val/{stem}_mean"
        if tag not in tags:
            curves[stem] = []
            continue
        by_step: dict[int, float] = {}
        for e in events.Scalars(tag):
            if math.isfinite(e.value):
                by_step[e.step] = e.value  # a resumed run logs an epoch again: keep the later value
            first, last = min(first, e.wall_time), max(last, e.wall_time)
        curves[stem] = [by_step[s] for s in sorted(by_step)]
    for tag in tags:  # the fit's first event (step 0) may be in another tag
        for e in events.Scalars(tag)[:1]:
            first = min(first, e.wall_time)
    return curves, first, last


def _best_epoch(metrics: dict, curves: dict[str, list[float]]) -> int | None:
    """1-based: from the best checkpoint's name (``epoch_NNN.ckpt``, 0-based), else the monitored metric's best point."""
    m = re.search(r"epoch_(\d+)", str(metrics.get("best_ckpt") or ""))
    if m:
        return int(m.group(1)) + 1
    stem = str(metrics.get("metric", "val/horizontal_m_mean")).removeprefix("val/").removesuffix("_mean")
    curve = curves.get(stem) or []
    if not curve:
        return None
    pick = max if metrics.get("mode") == "max" else min
    return curve.index(pick(curve)) + 1


def attach_evaluations(runs: Sequence[Run], eval_dirs: Sequence[Path]) -> None:
    """Give each run the ``evaluate.py`` figures of a checkpoint inside its folder (the last ``--eval`` naming one wins)."""
    for d in eval_dirs:
        d = Path(d)
        res = _json(d / "metrics.json")
        if res is None or "command" not in res:
            raise DataNotFoundError(f"{d}: no evaluate.py metrics.json with its command; pass the folder evaluate.py wrote (hydra.run.dir)")
        matched = False
        for word in shlex.split(res["command"]):
            slot, _, value = word.partition("=")
            if slot not in CKPT_SLOTS or not value:
                continue
            ckpt = _absolute(Path(value))
            for run in runs:
                if _absolute(run.path) in ckpt.parents and CKPT_SLOTS[slot] in res.get("camera", {}):
                    row = res["camera"][CKPT_SLOTS[slot]]
                    run.evaluated = {k: v for k, v in row.items() if isinstance(v, dict)}
                    run.evaluated["_chance"] = res.get("reference", {}).get("chance", {})  # type: ignore[assignment]
                    matched = True
        if not matched:
            raise UserError(f"{d}: its command ({res['command']}) evaluates no checkpoint of the runs given; pass the run folder its hybrid_ckpt / regression_ckpt lies in")


def _absolute(p: Path) -> Path:
    return (p if p.is_absolute() else ROOT / p).resolve()


def _fmt(m: dict[str, float] | None, suffix: str = "_mean") -> str:
    if not m:
        return "—"
    return " / ".join(f"{m[f'{stem}{suffix}']:.2f}" if f"{stem}{suffix}" in m else "—" for stem, _ in METRICS)


def _minutes(run: Run) -> str:
    if run.wall_s is None:
        return "—"
    return f"{run.wall_s / 60:.1f} min" if run.wall_exact else f"≈ {run.wall_s / 60:.1f} min"


def _label(run: Run, labels: dict[Path, str]) -> str:
    return labels.get(run.path, f"`{run.path}`")


def summary_markdown(runs: Sequence[Run], labels: dict[Path, str] | None = None) -> str:
    """Each run beside the chance row, the paper's hybrid and issue 7's bars (horizontal / vertical / heading / tilt means)."""
    from xview.evaluation import PAPER_TABLE_I, TABLE_I_TARGETS

    labels = labels or {}
    heads = " / ".join(label for _, label in METRICS)
    lines = [f"| run | epochs | fit | best epoch | val at the best epoch (TensorBoard): {heads} | evaluate.py, val | evaluate.py, 25 m-jitter val |", "|---|---|---|---|---|---|---|"]
    chance: dict[str, Any] = {}
    for r in runs:
        at_best = {f"{s}_mean": r.curves[s][r.best_epoch - 1] for s, _ in METRICS if r.best_epoch and len(r.curves.get(s, [])) >= r.best_epoch}
        lines.append(f"| {_label(r, labels)} | {r.epochs} | {_minutes(r)} | {r.best_epoch or '—'} | {_fmt(at_best)} | {_fmt(r.evaluated.get('val'))} | {_fmt(r.evaluated.get('val_jitter'))} |")
        chance = chance or r.evaluated.get("_chance", {})
    if chance:
        lines.append(f"| chance (centre, mean z and θ, uniform ψ) | | | | | {_fmt(chance.get('val'))} | {_fmt(chance.get('val_jitter'))} |")
    for role in sorted({r.role for r in runs}):
        p = PAPER_TABLE_I.get((role, "val"))
        if p:
            lines.append(f"| the paper's {role} (its data) | | | | | {p[0]:.2f} / {p[1]:.2f} / {p[3]:.2f} / {p[4]:.2f} | |")
    bar = lambda split: " / ".join(f"≤ {TABLE_I_TARGETS[split][s]}" if s in TABLE_I_TARGETS[split] else "–" for s, _ in METRICS)  # noqa: E731
    lines.append(f"| issue 7's bars (hybrid) | | ≤ 30 min | | | {bar('val')} | {bar('val_jitter')} |")
    lines += ["", "Commands:", ""] + [f"- {_label(r, labels)}: `{r.command}`" for r in runs]
    return "\n".join(lines)


def curves_markdown(runs: Sequence[Run], labels: dict[Path, str] | None = None) -> str:
    """The validation means after each epoch: one table a metric, a row a run."""
    labels = labels or {}
    n = max((r.epochs for r in runs), default=0)
    out: list[str] = []
    for stem, label in METRICS:
        out += [f"Validation {label} (mean) after each epoch:", "", "| run | " + " | ".join(str(i + 1) for i in range(n)) + " |", "|---|" + "---|" * n]
        for r in runs:
            c = r.curves.get(stem, [])
            out.append(f"| {_label(r, labels)} | " + " | ".join(f"{c[i]:.2f}" if i < len(c) else "" for i in range(n)) + " |")
        out.append("")
    return "\n".join(out).rstrip()


def compare_markdown(runs: Sequence[Run], command: str, labels: dict[Path, str] | None = None, curves: bool = True) -> str:
    parts = [f"Generated by `{command}`.", "", summary_markdown(runs, labels)]
    if curves:
        parts += ["", curves_markdown(runs, labels)]
    return "\n".join(parts) + "\n"


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(prog="python -m xview.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="train.py run folders (hydra.run.dir)")
    p.add_argument("--eval", nargs="*", default=[], type=Path, help="evaluate.py run folders of their checkpoints")
    p.add_argument("--labels", nargs="*", default=None, help="a name for each run, in order (default: its folder)")
    p.add_argument("--no-curves", action="store_true", help="the summary only, not the per-epoch tables")
    p.add_argument("--out", type=Path, default=None, help="write the markdown here (default: print it)")
    args = p.parse_args(argv)
    if args.labels is not None and len(args.labels) != len(args.runs):
        raise UserError(f"--labels: {len(args.labels)} names for {len(args.runs)} runs; give one a run, in the same order")
    runs = [read_run(r) for r in args.runs]
    attach_evaluations(runs, args.eval)
    labels = dict(zip((r.path for r in runs), args.labels)) if args.labels else None
    command = " ".join(["python -m xview.compare", *(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))])
    text = compare_markdown(runs, command, labels, curves=not args.no_curves)
    if args.out is None:
        print(text, end="")
    else:
        from xview.io import atomic_write_bytes

        atomic_write_bytes(args.out, text.encode())
    return text


if __name__ == "__main__":
    from xview.errors import run_task

    run_task(lambda _: main(), None, None)
