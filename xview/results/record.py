"""Reading the record: each step's entry and summary, under the outputs where it ran here, else in docs/results/record."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from xview.results.plan import (
    DEFAULT_DATASET,
    OUT,
    RECORD,
    SEARCH_SWEEP,
    STEPS,
    SUMMARIES,
    VAL_STEPS,
    dataset_of,
)


def _load(path: Path, default: Any = None) -> Any:
    return json.loads(path.read_text()) if path.exists() else default


def _wall_text(run: dict[str, Any]) -> str:
    """A step's wall time in the Runs table, with how it ran where that bears on it (``resumed``, ``threads``)."""
    text = f"{run['wall_s'] / 60:.1f} min"
    if run.get("resumed"):
        text += " (resumed: the earlier part of the generation not timed)"
    if run.get("threads"):
        text += f" ({run['threads']} thread{'s' * (run['threads'] > 1)}, beside other flights: `--jobs`)"
    return text


def runs_dataset(runs: dict[str, Any]) -> str:
    """The procedural dataset a set of runs is on: its data step's, else :data:`DEFAULT_DATASET`."""
    return (dataset_of(runs["data"].get("command", "")) or DEFAULT_DATASET) if "data" in runs else DEFAULT_DATASET


def default_dataset(record: Path = RECORD) -> str:
    """The dataset ``run`` takes without ``--dataset``: the committed record's, so that a rerun remakes what RESULTS.md shows."""
    return runs_dataset(_load(record / "runs.json", {}))


def missing_runs(out: Path = OUT, record: Path = RECORD) -> list[str]:
    """The steps of which neither this machine's outputs nor the record have a run with its summary (the sweep: each of its runs)."""
    sweeps = [sweep for _, _, sweep, _, _ in VAL_STEPS]
    names = [n for n in STEPS if n not in sweeps] + [f"{sweep}_{i:02d}" for sweep in sweeps for i in range(len(SEARCH_SWEEP))]

    def has(where: Path, name: str) -> bool:
        return name in _load(where / "runs.json", {}) and (name not in SUMMARIES or (where / SUMMARIES[name]).exists())

    return [n for n in names if not (has(out, n) or has(record, n))]


class Source:
    """The runs' summaries: under the outputs where a step ran here, else in the committed record."""

    def __init__(self, out: Path, record: Path):
        self.out, self.record = out, record

    def __call__(self, rel: str) -> dict[str, Any] | None:
        here = _load(self.out / rel)
        return here if here is not None else _load(self.record / rel)
