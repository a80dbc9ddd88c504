"""Flight runs side by side, as a markdown table generated from their own files: ``python -m xview.results.compare_flights RUN [RUN ...]``.

Each ``simulate_flight.py`` run folder (``hydra.run.dir``, or a job of a
``-m`` sweep) holds one flight under one configuration. Runs whose overrides
differ only in the flight (``flight_name``, ``flight_dir``) make one row, named
by the overrides it does not share with every run; each flight is a column,
and the mean over the flights closes a row that ran them all (``--report``: flights shown after the mean and left out
of it, e.g. the test city's, which only reports where settings are chosen on the others). A cell is a
variant's position RMSE with its horizontal / vertical parts, and the VO's
scale at the end of the flight where the filter estimated it
(``fusion.vo_scale``). VO alone is one row where it is the same under every
configuration (as the VO's cache makes it), else one row a configuration.

    python -m xview.results.compare_flights outputs/fly/base/* outputs/fly/scale/* --report paper --out docs/notebook/rounds/fly.md

It reads only what the runs wrote (``table_ii.json``, ``.hydra/overrides.yaml``);
the training notebook's Table II comparisons (docs/notebook/rounds/) come from it, each with the command
that made it.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xview.errors import DataNotFoundError, UserError
from xview.io import markdown_table

#: Overrides that choose the flight, not the configuration: runs that differ only in these share a row.
FLIGHT_KEYS = ("flight_name", "flight_dir")
#: Overrides that name where a run writes, not what it computes.
IGNORED_KEYS = ("hydra.run.dir", "hydra.sweep.dir", "hydra.job.chdir")


@dataclass
class FlightRun:
    """One simulate_flight.py run: its folder, its summary (table_ii.json) and the overrides it ran with."""

    path: Path
    summary: dict[str, Any]
    overrides: list[str]
    across: tuple[str, ...] = ()  # keys that make columns, as the flight does (``--across``, e.g. fusion.start.seed)

    @property
    def folder(self) -> str:
        """The flight's folder name (``flight_name``), e.g. ``paper``."""
        return Path(str(self.summary.get("flight", "?"))).name

    @property
    def flight(self) -> str:
        """``<city> (<flight folder>)``, and its ``--across`` keys' values: the column the run fills."""
        own = [o.lstrip("+~") for o in self.overrides if _key(o) in self.across]
        return " ".join([f"{self.summary.get('city') or '?'} ({self.folder})", *own])

    @property
    def config(self) -> tuple[str, ...]:
        """The overrides that make the run's configuration: all but the flight's and the output folder's."""
        return tuple(o for o in self.overrides if _key(o) not in FLIGHT_KEYS + IGNORED_KEYS + self.across)


def _across_values(run: FlightRun) -> tuple:
    """The run's ``--across`` values in the order of the keys, each as a number where it is one (seed 10 after seed 2)."""
    values = {_key(o): o.split("=", 1)[1] for o in run.overrides if _key(o) in run.across}

    def ordered(v: str | None) -> tuple:
        try:
            return (0, float(v), "")
        except (TypeError, ValueError):
            return (1, 0.0, str(v))

    return tuple(ordered(values.get(k)) for k in run.across)


def _key(override: str) -> str:
    """An override's key, without Hydra's ``+``/``++``/``~`` prefix."""
    return override.split("=", 1)[0].lstrip("+~")


def read_flight_run(path: Path) -> FlightRun:
    """A run folder's summary and overrides; a clear error where the folder holds no simulate_flight.py run."""
    from xview.io import read_json

    path = Path(path)
    f = path / "table_ii.json"
    if not f.is_file():
        raise DataNotFoundError(
            f"{f} not found: give simulate_flight.py run folders (its hydra.run.dir, or the jobs of a -m sweep), each with its table_ii.json"
        )
    summary = read_json(f)
    if not isinstance(summary, dict) or not isinstance(summary.get("results"), dict):
        raise UserError(f"{f}: not a simulate_flight.py summary (no 'results'); was it written by another tool?")
    from xview.results.compare import command_words, hydra_overrides

    overrides = hydra_overrides(path)  # the job's own overrides (a sweep's command line holds every job's)
    if overrides is None:
        overrides = [w for w in command_words(str(summary.get("command", "")))[2:] if "=" in w and not w.startswith("-")]
    return FlightRun(path, summary, overrides)


def _cell(result: dict[str, float] | None, stats: dict[str, Any] | None) -> str:
    if result is None:
        return "—"
    from xview.fusion.table import rmse_cell

    text = rmse_cell(result)
    if stats and "vo_scale_final" in stats:
        text += f", k {stats['vo_scale_final']:.3f}"
    if "relocalized_s" in result and (stats or {}).get("attempted"):  # a corrected filter that can re-localize (not VO alone)
        found = result["relocalized_s"]
        text += ", never re-localized" if found is None else f", re-localized at {found:.0f} s, {result['after_horizontal_rmse_m']:.1f} m after"
    return text


#: What a row's mean averages (``--metric``): a variant's figure in table_ii.json, and how the table says it.
METRICS = {"position": ("position_rmse_m", "position RMSE"), "after": ("after_horizontal_rmse_m", "horizontal RMSE after the first re-localization")}


def _paper_line(variants: Sequence[str]) -> list[str]:
    """The paper's Table II figures of ``variants`` (its own flight of about 2.6 km), to read the table against."""
    from xview.fusion.table import LABELS, PAPER_TABLE_II

    known = [v for v in variants if v in PAPER_TABLE_II]
    if not known:
        return []
    return [
        "The paper's Table II (its flight, position RMSE): "
        + "; ".join(f"{LABELS.get(v, v)} {PAPER_TABLE_II[v][0]:.1f} m" for v in known)
        + ("; VO alone is this table's chance row." if "vo" in known else ".")
    ]


def _keys_label(config: Sequence[str], shared: set[str]) -> str:
    own = [o for o in config if o not in shared]
    return " ".join(f"`{o}`" for o in own) or "(the shared overrides)"


def flights_markdown(
    runs: Sequence[FlightRun], command: str, variants: Sequence[str] | None = None, report: Sequence[str] = (), metric: str = "position"
) -> str:
    """The table: one row a (variant, configuration), one column a flight (and its ``--across`` keys), and the mean of
    ``metric`` (:data:`METRICS`) where a row ran every flight but those of ``report`` (flight folder names), which come after the mean."""
    if metric not in METRICS:
        raise UserError(f"--metric {metric}: use one of {' '.join(METRICS)}")
    figure, figure_label = METRICS[metric]
    from xview.fusion.table import LABELS
    from xview.geoloc.localizer import VARIANTS

    folders = {r.folder for r in runs}
    unknown_flights = sorted(set(report) - folders)
    if unknown_flights:
        raise UserError(f"--report {' '.join(unknown_flights)}: no run flew it; the runs flew {' '.join(sorted(folders))}")
    folder_order = list(dict.fromkeys(r.folder for r in runs))
    by_flight = {r.flight: r for r in runs}  # a flight's columns together, its --across values in order (numbers as numbers)
    flights = sorted(by_flight, key=lambda f: (folder_order.index(by_flight[f].folder), _across_values(by_flight[f])))
    folder_of = {f: r.folder for f, r in by_flight.items()}
    reported = [f for f in flights if folder_of[f] in set(report)]
    averaged = [f for f in flights if f not in reported]
    if not averaged:
        raise UserError(f"--report {' '.join(report)}: that is every flight, so nothing is left to average")
    flights = averaged + reported
    configs = list(dict.fromkeys(r.config for r in runs))
    grid: dict[tuple[tuple[str, ...], str], FlightRun] = {}
    for r in runs:
        other = grid.setdefault((r.config, r.flight), r)
        if other is not r:
            raise UserError(f"{other.path} and {r.path} ran {r.flight} with the same overrides: give one of them (or tell them apart by an override)")
    present = {v for r in runs for v in r.summary["results"]}
    unknown = sorted(set(variants or ()) - set(VARIANTS))
    if unknown:
        raise UserError(f"--variants {' '.join(unknown)}: use some of {' '.join(VARIANTS)}")
    chosen = [v for v in VARIANTS if v in present and (variants is None or v in variants)]
    if not chosen:
        raise UserError(f"none of the runs has the variants {' '.join(variants or ())}: they ran {' '.join(sorted(present))}")
    shared = set.intersection(*(set(c) for c in configs))
    common = [o for o in configs[0] if o in shared]
    lines = [
        f"Generated by `{command}`.",
        "",
        f"Every run: `python simulate_flight.py {' '.join(shlex.quote(o) for o in common)}` with the keys of its row and its flight "
        "(`flight_name` or `flight_dir`). "
        "Position RMSE m (horizontal / vertical); k: the VO's scale at the end of the flight (`fusion.vo_scale`); a lost filter's first "
        f"re-localization and the horizontal RMSE after it. The mean: of the {figure_label}.",
        *_paper_line(chosen),
        *([f"The mean is over {', '.join(averaged)}; {', '.join(reported)} only report{'s' if len(reported) == 1 else ''} (`--report`)."] if reported else []),
        "",
    ]
    rows = []

    def vo_is_shared() -> bool:
        for f in flights:
            figures = {tuple(sorted(grid[c, f].summary["results"]["vo"].items())) for c in configs if (c, f) in grid and "vo" in grid[c, f].summary["results"]}
            if len(figures) > 1:
                return False
        return True

    for v in chosen:
        one_vo = v == "vo" and len(configs) > 1 and vo_is_shared()
        for c in [None] if one_vo else configs:
            picked = [
                next((grid[k, f] for k in (configs if c is None else [c]) if (k, f) in grid and v in grid[k, f].summary["results"]), None) for f in flights
            ]
            results = [None if r is None else r.summary["results"][v] for r in picked]
            cells = [_cell(res, None if r is None else (r.summary.get("stats") or {}).get(v)) for r, res in zip(picked, results)]
            means = results[: len(averaged)]
            known = all(means) and all(res.get(figure) is not None for res in means)
            mean = f"{sum(res[figure] for res in means) / len(means):.2f}" if known else "—"
            keys = "(every row's)" if c is None else _keys_label(c, shared)
            rows.append([LABELS.get(v, v), keys, *cells[: len(averaged)], mean, *cells[len(averaged) :]])
    lines += [markdown_table(["variant", "keys", *averaged, "mean", *reported], rows), "", "The runs:", ""]
    lines += [f"- `{r.path}`: `python simulate_flight.py {' '.join(shlex.quote(o) for o in r.overrides)}`" for r in runs]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(prog="python -m xview.results.compare_flights", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="simulate_flight.py run folders (hydra.run.dir, or the jobs of a -m sweep)")
    p.add_argument("--variants", nargs="+", default=None, help="the variants to show (default: every one the runs have), e.g. vo vo_hybrid")
    p.add_argument(
        "--report", nargs="+", default=(), help="flights (their folder, e.g. paper) shown after the mean and left out of it: flights that only report"
    )
    p.add_argument("--across", nargs="+", default=(), help="override keys whose runs fill columns beside the flight's, e.g. fusion.start.seed")
    p.add_argument("--metric", default="position", choices=tuple(METRICS), help="what the mean averages: position (RMSE) or after (a re-localization)")
    p.add_argument("--out", type=Path, default=None, help="write the markdown here (default: print it)")
    args = p.parse_args(argv)
    runs = [dataclasses.replace(read_flight_run(r), across=tuple(args.across)) for r in args.runs]
    from xview.io import command_line, print_or_write

    command = command_line("python -m xview.results.compare_flights", argv)
    return print_or_write(flights_markdown(runs, command, args.variants, args.report, args.metric), args.out)


if __name__ == "__main__":
    from xview.cli import run_task

    run_task(lambda _: main(), None, None)
