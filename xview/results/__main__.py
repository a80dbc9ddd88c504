"""python -m xview.results [run]: make the runs, then write docs/RESULTS.md."""

from __future__ import annotations

import argparse
import sys

from xview.results.page import write
from xview.results.plan import (
    DEFAULT_DATASET,
    DOC,
    OUT,
    REAL_DATASETS,
    RECORD,
    ROOT,
    STEPS,
    TRAIN_DATASET,
)
from xview.results.record import _load, default_dataset, missing_runs
from xview.results.runner import run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("action", nargs="?", default="write", choices=("write", "run"))
    ap.add_argument(
        "--dataset",
        help=f"the procedural dataset the data, procedural fit, evaluation and flight steps run on (default: the record's, {default_dataset()}; "
        f"the cpu_ and paper_ recipes train on {TRAIN_DATASET}, the real tiles are {' and '.join(REAL_DATASETS)})",
    )
    ap.add_argument("--only", nargs="*", help=f"steps to run (default: all): {', '.join(STEPS)}")
    ap.add_argument("--jobs", type=int, default=1, help="run: the flights and the sweeps' rows this many at a time, the cores shared among them (default 1)")
    ap.add_argument(
        "--partial", action="store_true", help="write RESULTS.md even where some steps have no run, here or in the record (they are said to be missing)"
    )
    args = ap.parse_args()
    unknown = sorted(set(args.only or ()) - set(STEPS))
    if unknown:
        raise SystemExit(f"error: --only {' '.join(unknown)}: no such step; the steps are {', '.join(STEPS)}")
    if args.action == "run":
        if args.dataset is None:
            args.dataset = default_dataset()
            where = (
                "the record's (docs/results/record/runs.json)"
                if "data" in _load(RECORD / "runs.json", {})
                else f"{DEFAULT_DATASET}: the record has no data step"
            )
            print(f"[results] dataset {args.dataset}: {where}; --dataset picks another", file=sys.stderr)
        run(args.dataset, set(args.only) if args.only else None, jobs=args.jobs)
    missing = missing_runs()
    if missing and not args.partial:
        # A RESULTS.md written from an incomplete record would drop the tables it shows now.
        print(
            f"[results] {DOC.relative_to(ROOT)} left as it was: no run of {', '.join(missing)} here or in docs/results/record; "
            f"run them (`python -m xview.results run --only <step> …`) or pass --partial",
            file=sys.stderr,
        )
        raise SystemExit(0 if args.action == "run" else 2)
    write()
    print(f"wrote {DOC.relative_to(ROOT)} from {OUT.relative_to(ROOT)} and docs/results/record")


def cli() -> None:
    """``main`` with the entry points' convention: a message on stderr, exit status 2."""
    try:
        main()
    except SystemExit as e:
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
            raise SystemExit(2) from None
        raise


if __name__ == "__main__":
    cli()
