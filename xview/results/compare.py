"""Training runs side by side, as a markdown table generated from their own files: ``python -m xview.results.compare RUN [RUN ...]``.

For each ``train.py`` run folder: the command that made it, the epochs it ran,
its wall time, its best epoch and the validation errors there (TensorBoard),
and, with ``--eval DIR``, the ``evaluate.py`` figures of its checkpoint
(validation and the 25 m-jitter set). Beside them: the chance row of the
split's own labels, the paper's Table I and issue 7's bars. Then the
validation errors after every epoch, one table a metric, so that two recipes
can be compared where both are at the same point of their fit.

    python -m xview.results.compare outputs/a outputs/b --eval outputs/eval_a outputs/eval_b --out docs/compare.md

It reads only what the runs wrote (``metrics.json``, ``.hydra/overrides.yaml``,
``tensorboard/``); the training notebook's tables (docs/notebook/rounds/) come from it,
each with the command that made it.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xview.errors import DataNotFoundError, UserError
from xview.io import markdown_table
from xview.provenance import version_label

#: The validation errors compared: TensorBoard tag stem (``val/<stem>_mean``), column label.
METRICS = (("horizontal_m", "horizontal m"), ("vertical_m", "vertical m"), ("heading_deg", "heading °"), ("tilt_deg", "tilt °"))
#: ``evaluate.py``'s checkpoint slots and the row each fills.
CKPT_SLOTS = {"hybrid_ckpt": "hybrid", "regression_ckpt": "regression"}
ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Run:
    """One ``train.py`` run folder, read back."""

    path: Path
    command: str
    curves: dict[str, list[float]]  # metric stem → val mean after each epoch (index = epoch − 1; NaN where none was logged or it diverged)
    best_epoch: int | None  # 1-based
    wall_s: float | None
    wall_exact: bool  # the fit's own clock over every sitting (metrics.json), else an estimate from TensorBoard's events
    role: str  # "hybrid" | "regression" (what an evaluate.py row of its checkpoint is called)
    evaluated: dict[str, dict[str, float]] = field(default_factory=dict)  # evaluation set → evaluate.py's metrics
    chance: dict[str, dict[str, float]] = field(default_factory=dict)  # evaluation set → the chance row of that evaluation
    code: dict | None = None  # the code that made it (metrics.json, xview.provenance); None for runs made before it was recorded

    @property
    def epochs(self) -> int:
        return max((len(v) for v in self.curves.values()), default=0)


def read_run(path: Path) -> Run:
    """A run folder's command, per-epoch validation curves, best epoch and wall time; a clear error if it is not one."""
    path = Path(path).resolve()
    if not path.is_dir():
        raise DataNotFoundError(f"{path}: no such folder; pass a folder train.py wrote (hydra.run.dir, e.g. outputs/train/runs/<date>_<time>)")
    metrics = _json(path / "metrics.json") or {}
    if "camera" in metrics:
        raise UserError(f"{path}: an evaluate.py folder (its metrics.json has camera rows); pass it with --eval, and the train.py run folder as a run")
    tb = path / "tensorboard"
    if not tb.is_dir():
        raise DataNotFoundError(
            f"{path}: no tensorboard/ folder; pass a folder train.py wrote (hydra.run.dir, e.g. outputs/train/runs/<date>_<time>) with logger=tensorboard"
        )
    command = metrics.get("command") or _command_from_overrides(path)
    curves, spans = _val_curves(tb)
    if not any(math.isfinite(v) for c in curves.values() for v in c):
        raise UserError(f"{tb}: no validation point in its event files (val/*_mean); did the run finish an epoch?")
    best = _best_epoch(metrics, curves)
    wall = metrics.get("fit_wall_s")
    exact = wall is not None and bool(metrics.get("fit_wall_complete", True))
    if wall is None and spans:
        wall = sum(spans)  # each event file is one sitting: the time between sittings is left out
    role = "regression" if "regression" in _model_target(path).lower() else "hybrid"
    return Run(path, command, curves, best, None if wall is None else float(wall), exact, role, code=metrics.get("code"))


def _json(path: Path) -> Any:
    """The file's JSON, or None where there is none (a clear error where it is corrupt)."""
    from xview.io import read_json

    return read_json(path) if path.is_file() else None


def hydra_overrides(path: Path) -> list[str] | None:
    """The overrides a Hydra run (or a job of a ``-m`` sweep) ran with, from its ``.hydra/overrides.yaml``; None where it has none."""
    f = Path(path) / ".hydra" / "overrides.yaml"
    if not f.is_file():
        return None
    from omegaconf import OmegaConf

    return [str(o) for o in OmegaConf.load(f)]


def command_words(command: str) -> list[str]:
    """A recorded command's words: as a shell splits them, or at the spaces where a tool joined them unquoted."""
    try:
        return shlex.split(command)
    except ValueError:
        return command.split()


def _command_from_overrides(path: Path) -> str:
    """``python train.py <overrides>`` from Hydra's record of the run (``.hydra/overrides.yaml``)."""
    overrides = hydra_overrides(path)
    if overrides is None:
        return "(unknown: no metrics.json command nor .hydra/overrides.yaml)"
    return " ".join(["python train.py", *(shlex.quote(o) for o in overrides)])


def _model_target(path: Path) -> str:
    f = path / "run_config.yaml"
    if not f.is_file():
        return ""
    from omegaconf import OmegaConf

    return str(OmegaConf.select(OmegaConf.load(f), "model._target_") or "")


def _val_curves(tb: Path) -> tuple[dict[str, list[float]], list[float]]:
    """Each metric's validation means by epoch, and each event file's span (first to last event, seconds).

    The epoch of a point is Lightning's ``epoch`` scalar at the same step; the
    sanity check's point (step 0, before any training) is left out, a resumed
    sitting's repeat of a step replaces the earlier value, and an epoch with
    no point (a sitting whose last events were never flushed) or a diverged
    one (NaN) stays NaN, so that epochs line up across runs.
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    def load(where: Path):
        return EventAccumulator(str(where), size_guidance={"scalars": 0, "images": 1, "histograms": 1, "tensors": 1}).Reload()

    files = sorted(tb.glob("events.out.tfevents.*"))
    spans = []
    for f in files:
        acc = load(f)
        times = [e.wall_time for tag in acc.Tags().get("scalars", []) for e in acc.Scalars(tag)]
        if times:
            spans.append(max(times) - min(times))
    events = load(tb)  # every file of the folder, in order
    tags = set(events.Tags().get("scalars", []))
    epoch_at = {e.step: int(e.value) for e in events.Scalars("epoch")} if "epoch" in tags else {}
    curves: dict[str, list[float]] = {}
    for stem, _ in METRICS:
        tag = f"val/{stem}_mean"
        points = [e for e in events.Scalars(tag) if e.step > 0] if tag in tags else []
        by_epoch: dict[int, float] = {}
        for i, e in enumerate(points):
            by_epoch[epoch_at.get(e.step, i)] = e.value  # no epoch scalar at that step: the point's place in order
        n = max(by_epoch, default=-1) + 1
        curves[stem] = [by_epoch.get(k, math.nan) for k in range(n)]
    return curves, spans


def _best_epoch(metrics: dict, curves: dict[str, list[float]]) -> int | None:
    """1-based: from the best checkpoint's name (``epoch_NNN.ckpt``, 0-based), else the monitored metric's best point."""
    m = re.fullmatch(r"epoch_(\d+)\.ckpt", Path(str(metrics.get("best_ckpt") or "")).name)
    if m:
        return int(m.group(1)) + 1
    stem = str(metrics.get("metric", "val/horizontal_m_mean")).removeprefix("val/").removesuffix("_mean")
    finite = [(v, i) for i, v in enumerate(curves.get(stem) or []) if math.isfinite(v)]
    if not finite:
        return None
    return (max(finite) if metrics.get("mode") == "max" else min(finite))[1] + 1


def attach_evaluations(runs: Sequence[Run], eval_dirs: Sequence[Path]) -> None:
    """Give each run the ``evaluate.py`` figures of a checkpoint inside its folder (the last ``--eval`` naming one wins)."""
    for d in eval_dirs:
        d = Path(d).resolve()
        res = _json(d / "metrics.json")
        if not isinstance(res, dict) or "camera" not in res:
            raise DataNotFoundError(
                f"{d}: no evaluate.py metrics.json (with camera rows) there; pass the folder evaluate.py wrote (hydra.run.dir), not a train.py run"
            )
        matched = False
        for slot, ckpt in _evaluated_checkpoints(d, res).items():
            for run in runs:
                row = res["camera"].get(CKPT_SLOTS[slot])
                if run.path in ckpt.parents and row:
                    run.evaluated = {k: v for k, v in row.items() if isinstance(v, dict)}
                    run.chance = res.get("reference", {}).get("chance", {})
                    matched = True
        if not matched:
            raise UserError(
                f"{d}: it evaluates no checkpoint inside the run folders given ({', '.join(str(r.path) for r in runs)}); "
                "pass the run folder its hybrid_ckpt / regression_ckpt lies in"
            )


def _evaluated_checkpoints(d: Path, res: dict) -> dict[str, Path]:
    """slot → absolute checkpoint path: metrics.json's own record, else the command's ``hybrid_ckpt=…`` (relative to the folder evaluate.py ran from)."""
    if res.get("checkpoints"):
        return {k: Path(v) for k, v in res["checkpoints"].items() if k in CKPT_SLOTS}
    command = res.get("command")
    if not isinstance(command, str):
        return {}
    words = command_words(command)  # evaluate.py may have joined its arguments unquoted
    cwd = _hydra_cwd(d) or ROOT
    found = {}
    for word in words:
        slot, _, value = word.lstrip("+").partition("=")
        if slot in CKPT_SLOTS and value:
            found[slot] = (Path(value) if Path(value).is_absolute() else cwd / value).resolve()
    return found


def _hydra_cwd(d: Path) -> Path | None:
    f = d / ".hydra" / "hydra.yaml"
    if not f.is_file():
        return None
    from omegaconf import OmegaConf

    cwd = OmegaConf.select(OmegaConf.load(f), "hydra.runtime.cwd")
    return Path(str(cwd)) if cwd else None


def _fmt(m: dict[str, float] | None, suffix: str = "_mean") -> str:
    if not m:
        return "—"
    return " / ".join(f"{m[f'{stem}{suffix}']:.2f}" if f"{stem}{suffix}" in m else "—" for stem, _ in METRICS)


def _minutes(run: Run) -> str:
    if run.wall_s is None:
        return "—"
    return f"{run.wall_s / 60:.1f} min" if run.wall_exact else f"≈ {run.wall_s / 60:.1f} min"


def _label(run: Run, labels: Sequence[str] | None, i: int) -> str:
    if labels:
        return labels[i].replace("|", "\\|")
    try:
        return f"`{run.path.relative_to(Path.cwd())}`"
    except ValueError:
        return f"`{run.path}`"


def summary_markdown(runs: Sequence[Run], labels: Sequence[str] | None = None) -> str:
    """Each run beside the chance row, the paper's Table I and issue 7's bars (horizontal / vertical / heading / tilt means)."""
    from xview.evaluation.pairs import PAPER_TABLE_I, TABLE_I_TARGETS

    heads = " / ".join(label for _, label in METRICS)
    header = ["run", "epochs", "fit", "best epoch", f"val at the best epoch (TensorBoard): {heads}", "evaluate.py, val", "evaluate.py, 25 m-jitter val"]
    rows: list[list[Any]] = []
    for i, r in enumerate(runs):
        at_best = {f"{s}_mean": r.curves[s][r.best_epoch - 1] for s, _ in METRICS if r.best_epoch and len(r.curves.get(s, [])) >= r.best_epoch}
        rows.append(
            [_label(r, labels, i), r.epochs, _minutes(r), r.best_epoch or "—", _fmt(at_best), _fmt(r.evaluated.get("val")), _fmt(r.evaluated.get("val_jitter"))]
        )
    chances = {json.dumps(r.chance, sort_keys=True): r.chance for r in runs if r.chance}  # one row per distinct evaluation data
    for _k, chance in enumerate(chances.values()):
        which = "" if len(chances) == 1 else f", the evaluation of {', '.join(_label(r, labels, i) for i, r in enumerate(runs) if r.chance == chance)}"
        rows.append([f"chance (centre, mean z and θ, uniform ψ{which})", "", "", "", "", _fmt(chance.get("val")), _fmt(chance.get("val_jitter"))])
    for role in sorted({r.role for r in runs}):
        p = PAPER_TABLE_I.get((role, "val"))
        if p:
            rows.append([f"the paper's {role} (its data)", "", "", "", "", f"{p[0]:.2f} / {p[1]:.2f} / {p[3]:.2f} / {p[4]:.2f}", ""])
    if any(r.role == "hybrid" for r in runs):
        bar = lambda split: " / ".join(f"≤ {TABLE_I_TARGETS[split][s]}" if s in TABLE_I_TARGETS[split] else "—" for s, _ in METRICS)  # noqa: E731
        rows.append(["issue 7's bars (cpu_ hybrid)", "", "≤ 30 min", "", "", bar("val"), bar("val_jitter")])
    lines = [markdown_table(header, rows), "", "Commands:", ""] + [
        f"- {_label(r, labels, i)}: `{r.command}`" + (f" (code {version_label(r.code)})" if r.code else "") for i, r in enumerate(runs)
    ]
    return "\n".join(lines)


def curves_markdown(runs: Sequence[Run], labels: Sequence[str] | None = None) -> str:
    """The validation means after each epoch: one table a metric, a row a run (``nan``: no point, or a diverged epoch)."""
    n = max((r.epochs for r in runs), default=0)
    out: list[str] = []
    for stem, label in METRICS:
        rows = []
        for k, r in enumerate(runs):
            c = r.curves.get(stem, [])
            rows.append([_label(r, labels, k), *(f"{c[i]:.2f}" if i < len(c) else "" for i in range(n))])
        out += [f"Validation {label} (mean) after each epoch:", "", markdown_table(["run", *(str(i + 1) for i in range(n))], rows), ""]
    return "\n".join(out).rstrip()


def compare_markdown(runs: Sequence[Run], command: str, labels: Sequence[str] | None = None, curves: bool = True) -> str:
    parts = [f"Generated by `{command}`.", "", summary_markdown(runs, labels)]
    if curves:
        parts += ["", curves_markdown(runs, labels)]
    return "\n".join(parts) + "\n"


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(prog="python -m xview.results.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="train.py run folders (hydra.run.dir)")
    p.add_argument("--eval", nargs="+", default=[], type=Path, help="evaluate.py run folders of their checkpoints (after the runs)")
    p.add_argument("--labels", nargs="+", default=None, help="a name for each run, in order (default: its folder)")
    p.add_argument("--no-curves", action="store_true", help="the summary only, not the per-epoch tables")
    p.add_argument("--out", type=Path, default=None, help="write the markdown here (default: print it)")
    args = p.parse_args(argv)
    if args.labels is not None and len(args.labels) != len(args.runs):
        raise UserError(f"--labels: {len(args.labels)} names for {len(args.runs)} runs; give one a run, in the same order")
    runs = [read_run(r) for r in args.runs]
    attach_evaluations(runs, args.eval)
    labels = args.labels or None
    from xview.io import command_line, print_or_write

    return print_or_write(compare_markdown(runs, command_line("python -m xview.results.compare", argv), labels, curves=not args.no_curves), args.out)


if __name__ == "__main__":
    from xview.cli import run_task

    run_task(lambda _: main(), None, None)
