"""docs/RESULTS.md and README's headline, written from the runs' summaries (here, or in the committed record)."""

from __future__ import annotations

import json
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xview.io import markdown_table
from xview.provenance import version_label
from xview.results.plan import (
    DEFAULT_DATASET,
    DOC,
    DRIFT_LABELS,
    DRIFT_STEPS,
    FLIGHTS,
    JITTER_FLOORS,
    NEAREST_M,
    OUT,
    ROLES,
    ROOT,
    SEARCH_SWEEP,
    SHARED_DATASETS,
    TRAIN_DATASET,
    VAL_STEPS,
    dataset_of,
    inputs_of,
)
from xview.results.runner import (
    Source,
    _load,
    _wall_text,
    missing_runs,
    runs_dataset,
)
from xview.results.targets import MATCHER_COLUMNS, all_targets, targets_table

#: The search text's clause for ``fusion.vo_scale``.
_VO_SCALE_TEXT = (
    "It also estimates the VO's scale factor as a seventh state (`fusion.vo_scale`): the monocular VO's scale, fixed on the first 100 m, "
    "drifts by several percent over a flight, and the corrections measure it through the travel it multiplies (docs/notebook/training.md, thirteenth round). "
)


def _surface_text(summary: dict[str, Any]) -> str:
    """The search text's clause for ``geoloc.surface_height_m``: nothing on flat ground."""
    h = summary.get("surface_height_m")
    if not h:
        return ""
    window = f"their mean in a {float(summary.get('surface_window_m') or 60.0):g} m square about the look point"
    rasters = {
        "dsm": f"the surfaces of the flight world's true height map (`geoloc.surface_height_m=dsm`, {window}; a privileged input, which no user has)",
        "dem": f"the surfaces of a DEM as a user has one (`geoloc.surface_height_m=dem`: the flight's dem.tif, 30 m cells with 4 m of noise; {window})",
    }
    where = rasters[h] if h in rasters else f"surfaces {float(h):g} m above the ground (`geoloc.surface_height_m={h}`)"
    return (
        "The crops that look nearest lie short of the flat-ground look point, by the height of the roofs and crowns the image's centre shows times tanθ, "
        f"so the search is cut where the predicted optical axis meets {where} and the look point it finds is moved ahead by h·tanθ to the ground "
        "(docs/notebook/training.md, fourteenth round). "
    )


#: The search text's clause for ``fusion.keep_look_offset=true``.
_KEEP_OFFSET_TEXT = (
    "A corrected altitude moves the tilt, not the camera (`fusion.keep_look_offset=true`): the look offset z·tanθ stays as the VO had it, "
    "since the monocular VO's altitude and tilt errors partly cancel in it, and the network's altitude error no longer shifts the camera "
    "by Δz·tanθ along its heading (docs/notebook/training.md, ninth round). "
)


# ----------------------------------------------------------------------------
# write
# ----------------------------------------------------------------------------
def _plot(png: Path, copy: Path, alt: str, prefix: str = "results/") -> list[str]:
    """A run's plot copied beside docs/RESULTS.md, as a Markdown image line.

    Where the run is not on this machine (its figures come from the record), the
    copy committed with them stays; none if neither exists.
    """
    if png.exists():
        shutil.copy(png, copy)
    elif png.parent.exists() or not copy.exists():  # the run here made no such plot, or there is none to keep
        return []
    return [f"![{alt}]({prefix}{copy.name})"]


def _slope_clause(ev: dict | None) -> str:
    """`` (the hybrid recovers s of a crop's true look point offset …)`` from evaluate.py's ``look_point_slope``, or nothing where it was not measured."""
    slope = ((ev or {}).get("camera", {}).get("hybrid", {}).get("val_jitter") or {}).get("look_point_slope")
    if slope is None:
        return ""
    return f" (on the 25 m-jitter val set the hybrid's estimated offset has a slope of {slope:.2f} against the true one: `look_point_slope`, evaluate.py)"


def _altitude_floor_clause(summary: dict[str, Any], ev: dict | None) -> str:
    """`` M never claims the altitude better than σ = … m (…). `` from a search run's floors, naming the Table I split they match."""
    floors = summary.get("min_variance") or []
    if len(floors) < 3:
        return ""
    from xview.fusion.correctors import sigma_from_mean_errors

    sigma = float(floors[2]) ** 0.5
    named = ""
    for split, what in (("val", "centred val errors"), ("val_jitter", "25 m-jitter val errors")):
        m = ((ev or {}).get("camera", {}).get("hybrid", {}).get(split)) or {}
        if (
            "vertical_m_mean" in m
            and abs(float(sigma_from_mean_errors({k: m[f"{k}_mean"] for k in ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg")})[2]) - sigma) < 0.05
        ):
            named = f", the hybrid's {what}"
    return f"M never claims the altitude better than σ = {sigma:.1f} m (`geoloc.min_variance`{named}). "


def _variant_section(title: str, text: str, summary: dict[str, Any]) -> list[str]:
    """A Table II variant: its heading, what differs from the paper's flight, and its table (without the table's own title)."""
    from xview.fusion.table import table_ii_markdown

    return [f"### {title}", "", text, "", _demote(table_ii_markdown(summary)).split("\n", 1)[1], ""]


@dataclass
class _Page:
    """What every section of the results pages reads: the runs' summaries (here, or in the record) and where plots go."""

    out: Path
    assets: Path
    src: Source
    runs: dict[str, Any]
    dataset: str
    ev: dict | None
    ev_paper: dict | None
    ev_procedural: dict | None
    flight: dict | None
    search: dict | None
    map_flight: dict | None

    @classmethod
    def read(cls, out: Path, doc: Path, record: Path) -> "_Page":
        src = Source(out, record)
        runs = {**_load(record / "runs.json", {}), **_load(out / "runs.json", {})}
        assets = doc.parent / "results"
        assets.mkdir(parents=True, exist_ok=True)
        return cls(
            out, assets, src, runs, runs_dataset(runs),
            src("evaluate/metrics.json"), src("evaluate_paper/metrics.json"), src("evaluate_procedural/metrics.json"),
            src("flight/table_ii.json"), src("flight_search/table_ii.json"), src("flight_map/table_ii.json"),
        )  # fmt: skip

    def plot(self, step: str, name: str, alt: str, prefix: str = "results/") -> list[str]:
        """``step``'s ``name``.png beside the pages (see :func:`_plot`)."""
        return _plot(self.out / step / f"{name}.png", self.assets / f"{step}_{name}.png", alt, prefix)


#: The pages beside docs/RESULTS.md that its long sections go to (docs/results/<name>).
FLIGHTS_PAGE, RUNS_PAGE, REAL_PAGE = "flights.md", "runs.md", "real.md"


def real_page(p: "_Page") -> str:
    """docs/results/real.md: the real tiles' Table I with each split over land and over open water as rows of their own."""
    from xview.evaluation.pairs import REAL_SETS, table_i_markdown

    lines = [
        "# Real imagery, over land and over open water",
        "",
        "Generated by `python -m xview.results` with [RESULTS.md](../RESULTS.md), from the same runs.",
        "",
    ]
    if not p.ev or not any(k in (p.ev.get("sets") or {}) for k in REAL_SETS):
        return "\n".join(lines + ["Not run yet: `python -m xview.results run --only evaluate`."]) + "\n"
    merged = json.loads(json.dumps(p.ev))
    procedural = (p.ev_procedural or {}).get("camera", {}).get("hybrid")
    if procedural:
        merged["camera"] = {"hybrid, procedural only": procedural, **merged["camera"]}
    return (
        "\n".join(lines + [_demote(table_i_markdown(merged, p.ev["command"], sets=REAL_SETS, title="Real imagery — every split, over land and water"))]) + "\n"
    )


def _header(p: _Page, absent: list[str]) -> list[str]:
    lines = [
        "# Results",
        "",
        "Generated by `python -m xview.results` from the runs in [the Runs page](results/runs.md) (`python -m xview.results run` made them); "
        "never edited by hand. Every network starts from random initialisation: no Places365 or other pretrained weights exist on this machine.",
        "",
    ]
    mixed = [n for n, r in p.runs.items() if dataset_of(r.get("command", "")) not in (None, p.dataset)]
    if mixed:  # a whole rerun on another dataset, interrupted: the record holds both
        lines += [
            f"**Mixed datasets:** {', '.join(mixed)} ran on another dataset than the data step's ({p.dataset}); "
            "they are flagged on the [Runs page](results/runs.md) "
            f"(`python -m xview.results run --dataset {p.dataset}` reruns them).",
            "",
        ]
    if absent:  # written with --partial
        lines += [
            f"**Incomplete:** no run of {', '.join(absent)} here or in docs/results/record; the sections that need them say so "
            f"(`python -m xview.results run --only {' '.join(absent)}`).",
            "",
        ]
    return lines


def _summary(p: _Page, targets: list[tuple[str, list[tuple[str, str, bool | None]], str]]) -> list[str]:
    """The one-screen summary: the headline figures beside the paper, chance and SIFT + RANSAC, and each issue's targets counted."""
    counts = []
    for title, rows, _ in targets:
        anchor = title.lower().replace(" ", "-").replace("(", "").replace(")", "").replace(",", "")
        counts.append([f"[{title.removeprefix('Targets ')}](#{anchor})", *(sum(1 for *_, ok in rows if ok is want) for want in (True, False, None))])
    lines = ["## Summary", "", headline_markdown(p.ev, p.search or p.flight), ""]
    stale = _stale(p.runs)
    if stale:  # a figure beside those it depends on, made before them: said where the figure is shown
        steps = sorted({re.sub(r"_\d\d$", "", name) if name.startswith("sweep_") else name for name in stale})  # a sweep's rows: the sweep
        lines += [
            f"**Stale:** {', '.join(steps)} ran before {', '.join(sorted({d for ds in stale.values() for d in ds}))}, whose outputs "
            f"they read: their figures come from the networks before (`python -m xview.results run --only {' '.join(steps)}`).",
            "",
        ]
    lines.append(markdown_table(["targets", "met", "missed", "not measured"], counts))
    return lines + ["", f"Every Table II variant and the search's choices: [flights]({'results/' + FLIGHTS_PAGE}).", ""]


def _stale(runs: dict[str, Any]) -> dict[str, list[str]]:
    """Each step that finished before a step whose outputs it reads (:func:`inputs_of`): step → those inputs."""
    stale = {}
    for name, r in runs.items():
        later = [d for d in inputs_of(name) if d in runs and runs[d]["finished"] > r["finished"]]
        if later:
            stale[name] = later
    return stale


def _table_i(p: _Page) -> list[str]:
    from xview.evaluation.pairs import PROCEDURAL_SETS, scene_markdown, table_i_markdown

    if not p.ev:
        return ["## Table I", "", "Not run yet: `python -m xview.results run --only evaluate`.", ""]
    lines = [_demote(table_i_markdown(p.ev, p.ev["command"], sets=PROCEDURAL_SETS)), ""]
    if p.ev.get("scene"):
        lines += [_demote(scene_markdown(p.ev, p.ev["command"], sets=PROCEDURAL_SETS)), ""]
        for split in ("val", "test"):
            lines += _plot(p.out / "evaluate" / f"scene_distances_{split}.png", p.assets / f"scene_distances_{split}.png", f"scene distances, {split}")
        lines.append("")
    return lines


def _search_text(p: _Page) -> str:
    """What ``correction=search`` does beyond the paper, from its runs' own settings: written once, on the main page."""
    from xview.fusion.table import process_noise_label, ring_label

    summary = p.search or p.src("flight_search_val/table_ii.json") or {}
    comps = summary.get("components") or ["x", "y", "z"]  # the runs' own fusion.components and Q (conf/correction/search.yaml)
    q = process_noise_label(summary.get("process_noise"))
    q_text = f"Q = {q} a frame, against the paper's 0.01" if q else "Q stays the paper's"
    text = (
        "Beyond the paper (`correction=search`, conf/correction/search.yaml): the camera variants cut their crops from the map about the predicted look "
        f"point on {ring_label(summary.get('ring_m', [10.0, 20.0]))}, weight them by the softmin of the scene network's distances "
        "(standardised within each correction), which tell a crop centred on the look point from one a few metres off, and put the look point where the "
        f"weights put it among the crop centres: the camera networks' own offsets shrink toward the crop centre{_slope_clause(p.ev)}. "
        "The filter takes that look point through g(p, ψ, θ) in an extended Kalman update"
        f"{', with the altitude,' if 'z' in comps else ''} and keeps the VO's orientation, which drifts less than the networks err"
        f"{'' if 'z' in comps else ', and its altitude'} (`fusion.components=[{','.join(comps)}]`; {q_text}). "
        f"{_VO_SCALE_TEXT if summary.get('vo_scale') else ''}{_surface_text(summary)}"
        f"{_KEEP_OFFSET_TEXT if summary.get('keep_look_offset') and 'z' in comps else ''}"
        f"{_altitude_floor_clause(summary, p.ev) if 'z' in comps else ''}The scene-only row is the paper's; "
        + (
            f"the oracle measures what the search measures: the look point, the true one plus Gaussian noise of the hybrid's Table I look-point error "
            f"({summary['oracle_look_point_m']:.1f} m on val, `oracle.look_point_m`){', and the altitude with its Table I error' if 'z' in comps else ''}; "
            if summary.get("oracle_look_point_m")
            else "the oracle, which has no look point, corrects the camera position, "
        )
        + f"its heading{' and tilt' if 'z' in comps else ', tilt and altitude'} left out like the networks'."
    )
    if summary.get("view_interpolation") == "linear":
        text += (
            " The networks see each frame through bilinear samples at their own resolution (`geoloc.view_interpolation=linear`), which they read "
            "without the altitude and tilt bias of the default area-averaged view (`python -m xview.evaluation.view_check`; docs/TRAINING.md)."
        )
    return text


def _table_ii(p: _Page) -> list[str]:
    """The paper's flight, and the look-point search the headline reports (chosen on the validation flights)."""
    from xview.fusion.table import table_ii_markdown

    if p.flight:
        lines = [_demote(table_ii_markdown(p.flight)), ""]
        for name in ("trajectories", "errors"):
            lines += p.plot("flight", name, f"flight {name}")
        lines.append("")
    else:
        lines = ["## Table II", "", "Not run yet: `python -m xview.results run --only simulate`.", ""]
    if p.search:
        lines += _variant_section("Table II, the look-point search (`correction=search`), chosen on the validation flights", _search_text(p), p.search)
        for name in ("errors", "corrections"):
            lines += p.plot("flight_search", name, f"flight {name}, look-point search")
        lines.append("")
    return lines + [f"The other variants (a VO that drifts, body-frame increments, nearest crops, map crops, the matcher) and the validation "
                    f"flights the search was chosen on: [flights](results/{FLIGHTS_PAGE}).", ""]  # fmt: skip


def flights_page(p: _Page) -> str:
    """docs/results/flights.md: every Table II variant beyond the headline's, and the validation flights with the search's choices."""
    from xview.fusion.table import ring_label

    lines = ["# Table II, every variant", "", "Generated by `python -m xview.results` with [RESULTS.md](../RESULTS.md), from the same runs.", ""]
    paper_vo = p.src("flight_paper_vo/table_ii.json")
    if paper_vo:
        lines += _variant_section(
            "Table II with a VO that drifts",
            "The same flight and networks, the VO without its local bundle adjustment (`+vo.params.window=0`), "
            f"which drifts by {paper_vo['results']['vo']['position_rmse_pct']:.1f} % (the paper's ORB-SLAM2: 5.5 %), "
            "so the corrections have something to correct. "
            "With the paper's Q = 0.01 the filter trusts the VO far more than a 1 Hz correction" + _oracle_share_clause(paper_vo) + ".",
            paper_vo,
        )
        lines += p.plot("flight_paper_vo", "trajectories", "flight trajectories, paper-like VO", prefix="") + [""]
    for name, what in (("flight_body", "the VO with its local bundle adjustment"), ("flight_paper_vo_body", "the VO without it (`+vo.params.window=0`)")):
        body = p.src(f"{name}/table_ii.json")
        if body:
            lines += _variant_section(
                f"Table II, VO increments in the body frame (`fusion.increments=body`), {what}",
                "Beyond the paper: the VO's motion in its own camera frame, re-expressed in the filter's orientation, "
                "so that a corrected heading also corrects the direction of travel (the paper's filter moves along the VO's drifted frame).",
                body,
            )
    nearest = p.src("flight_nearest/table_ii.json")
    if nearest:
        lines += _variant_section(
            f"Table II, the camera networks on their nearest crops (`geoloc.max_offset_m={NEAREST_M:g}`, M floored at the hybrid's 25 m-jitter val errors)",
            f"Beyond the paper: of the k = {nearest['k']} candidates "
            "(for 9, a 3×3 block of the 50 m grid, up to 100 m from the look point) the camera "
            f"variants keep those within {NEAREST_M:g} m, which the networks' training jitter covers, and M never claims less than "
            "the hybrid's errors on the 25 m-jitter val set (`geoloc.min_variance`, from evaluate.py). "
            "The scene-only row is the paper's.",
            nearest,
        )
    if p.map_flight:
        lines += _variant_section(
            "Table II, the camera networks on crops cut from the map at the predicted look point "
            "(`geoloc.crops=map`, M floored at the hybrid's 25 m-jitter val errors)",
            f"Beyond the paper: instead of the 50 m grid's crops, the camera variants cut their k = {p.map_flight['k']} crops from the flight region's "
            "georeferenced map (`satmap.png`): one centred on the look point g(p, ψ, θ) predicted by the filter, "
            f"the others on {ring_label(p.map_flight['ring_m'])} "
            "about it. Their crops are then off the true look point by the filter's own error (and the ring), not by up to 35 m of grid. M has the floors "
            "of the nearest-crops table above (`geoloc.min_variance`, from evaluate.py), so that the two differ only in their crops. "
            "The scene-only row is the paper's.",
            p.map_flight,
        )
    matcher = p.src("flight_matcher/table_ii.json")
    if matcher:
        m = matcher.get("matcher") or {}
        lines += _variant_section(
            "Table II with the matcher (`geoloc.matcher=sift`), the look-point search",
            "Beyond the paper: the search of RESULTS.md's Table II, and each camera variant also runs SIFT + RANSAC on its "
            f"{m.get('crops', 3)} crops the scene network ranks best, taking that pose (with σ {', '.join(f'{v:g}' for v in m.get('sigma', []))}: "
            f"horizontal m, vertical m, heading °, tilt °) where it has ≥ {m.get('min_inliers')} inliers within {m.get('max_error_px')} px, and its "
            "network's estimate elsewhere. The matcher row is SIFT alone on the scene network's best crops: where it finds no pose there is no correction.",
            matcher,
        )
    city = (p.search or p.flight or {}).get("city")
    test_city = str(city).title() if city else "test city's"
    for _, sim, _, _, _ in VAL_STEPS:
        val = p.src(f"{FLIGHTS[sim][0]}/table_ii.json")
        if val:
            said = "The search as [RESULTS.md](../RESULTS.md) describes it." if p.search else _search_text(p)  # there, or here where no test flight ran
            lines += _variant_section(
                f"Table II on a validation flight ({val.get('city')}, a seen city), the look-point search (`correction=search`): "
                "where its settings were chosen",
                f"{said} Its settings were chosen on the mean of the validation flights' figures; the {test_city} table there only reports them.",
                val,
            )
    lines += sweep_markdown(p.src)
    return "\n".join(lines) + "\n"


def runs_page(p: _Page) -> str:
    """docs/results/runs.md: every step's command, wall time, machine and code, with the steps to rerun flagged."""
    lines = [
        "# Runs",
        "",
        "Each step's figures are kept in docs/results/record/ (`python -m xview.results run --only <step>` reruns one). "
        "Code: the commit each step ran at (+: with changes to the code not committed; ?: whether it had any not known; —: not recorded).",
        "",
    ]
    mixed = {n for n, r in p.runs.items() if dataset_of(r.get("command", "")) not in (None, p.dataset)}
    rows = []
    stale = _stale(p.runs)
    for name, r in p.runs.items():
        flag = f" **(before {', '.join(stale[name])}, whose outputs it reads: rerun it)**" if name in stale else ""
        if name in mixed:
            flag += f" **(on dataset {dataset_of(r['command'])}, not {p.dataset}: rerun it)**"
        rows.append([name, f"`{r['command']}`", _wall_text(r), r["machine"], version_label(r.get("code")), r["finished"] + flag])
    lines.append(markdown_table(["step", "command", "wall time", "machine", "code", "finished (UTC)"], rows))
    return "\n".join(lines) + "\n"


def _write_page(path: Path, text: str) -> str:
    text = text.replace(str(ROOT) + os.sep, "")  # paths relative to the repository
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return text


def write(out: Path = OUT, doc: Path = DOC, record: Path | None = None, readme: Path | None = None) -> str:
    """docs/RESULTS.md and its linked pages (docs/results/flights.md, runs.md) from the outputs under ``out``, or the record
    (default: ``results/record`` beside ``doc``) where a step has none; missing steps are said to be missing. Returns the main page."""
    p = _Page.read(out, doc, doc.parent / "results" / "record" if record is None else record)
    targets = all_targets(p.src, p.ev, p.runs)
    lines = _header(p, missing_runs(out, p.src.record)) + _summary(p, targets) + _table_i(p)
    lines += real_markdown(p.ev, p.ev_procedural, out, p.assets)
    lines += [ablation_markdown(p.ev, p.ev_paper, p.dataset, p.ev_procedural), ""]
    lines += _table_ii(p) + drift_markdown(p.src, out, p.assets)
    for title, rows, preface in targets:
        lines += [targets_table(title, rows, preface), ""]
    _write_page(p.assets / FLIGHTS_PAGE, flights_page(p))
    _write_page(p.assets / RUNS_PAGE, runs_page(p))
    _write_page(p.assets / REAL_PAGE, real_page(p))
    text = _write_page(doc, "\n".join(lines) + "\n")
    readme = ROOT / "README.md" if readme is None and doc == DOC else readme
    if readme is not None and readme.exists():
        write_headline(readme, headline_markdown(p.ev, p.search or p.flight))
    return text


HEADLINE = ("<!-- headline: written by python -m xview.results from docs/results/record; do not edit -->", "<!-- /headline -->")


def headline_markdown(ev: dict | None, flight: dict | None) -> str:
    """README's headline: the hybrid's Table I on the unseen cities and the real test tiles, the scene network, and Table II on
    the test city, each beside the paper and chance (docs/RESULTS.md has every table)."""
    from xview.evaluation.pairs import PAPER_TABLE_I
    from xview.fusion.table import PAPER_TABLE_II

    fmt = lambda m: "—" if not m else " / ".join(f"{m[f'{k}_mean']:.1f}" for k in MATCHER_COLUMNS)  # noqa: E731
    cam, ref = (ev or {}).get("camera", {}).get("hybrid", {}), (ev or {}).get("reference", {})
    chance = ref.get("chance", {})
    paper = " / ".join(f"{v:.1f}" for i, v in enumerate(PAPER_TABLE_I[("hybrid", "test")]) if i != 2)
    lines = ["| | xview | the paper | chance | SIFT + RANSAC |", "|---|---|---|---|---|"]
    lines.append(
        "| Table I, the camera hybrid, unseen cities (horiz. m / vert. m / heading ° / tilt °) | "
        f"{fmt(cam.get('test'))} | {paper} | {fmt(chance.get('test'))} | {fmt(ref.get('classical', {}).get('test'))} |"
    )
    lines.append(
        f"| the same, real test tiles with the appearance gap | {fmt(cam.get('real_gap_test'))} | — | {fmt(chance.get('real_gap_test'))} | "
        f"{fmt(ref.get('classical', {}).get('real_gap_test'))} |"
    )
    scene, sc = (ev or {}).get("scene", {}), (ev or {}).get("scene_reference", {}).get("chance", {})
    cell = lambda m: "—" if not m else f"{m['auroc']:.3f}, {100 * m['recall@1']:.1f} %"  # noqa: E731
    for key, label in (("test", "unseen cities"), ("real_gap_test", "real test tiles with the gap")):
        lines.append(f"| the scene network, {label} (ROC-AUC, Recall@1) | {cell(scene.get(key))} | histograms only | {cell(sc.get(key))} | |")
    r = (flight or {}).get("results", {})
    if "vo" in r and "vo_hybrid" in r:
        lines.append(
            f"| Table II, {str(flight.get('city', '?')).title()}: VO + hybrid (VO alone), position RMSE | "
            f"{r['vo_hybrid']['position_rmse_m']:.1f} m ({r['vo']['position_rmse_m']:.1f} m) | "
            f"{PAPER_TABLE_II['vo_hybrid'][0]:.1f} m ({PAPER_TABLE_II['vo'][0]:.1f} m) | VO alone | |"
        )
    return "\n".join(lines)


def write_headline(readme: Path, table: str) -> None:
    """Replace the block between README's :data:`HEADLINE` markers with ``table``."""
    text = readme.read_text()
    start, end = text.find(HEADLINE[0]), text.find(HEADLINE[1])
    if start < 0 or end < start:
        return
    new = text[: start + len(HEADLINE[0])] + "\n" + table + "\n" + text[end:]
    if new != text:
        tmp = readme.with_suffix(".tmp")
        tmp.write_text(new)
        tmp.replace(readme)


def sweep_markdown(src: "Source") -> list[str]:
    """The table of the choices behind ``correction=search`` (:data:`SEARCH_SWEEP`) on each validation flight, from their
    summaries in ``src``, with the mean of the flights' figures where every flight ran the row; nothing where none ran."""
    from xview.fusion.table import rmse_cell

    flights = []  # (city, the runs of SEARCH_SWEEP's rows: None where one did not run)
    for _, _, sweep, city, _ in VAL_STEPS:
        runs = [src(f"{sweep}/{i:02d}/table_ii.json") for i in range(len(SEARCH_SWEEP))]
        if any(runs):
            flights.append((next(r for r in runs if r).get("city", city), runs))
    if not flights:
        return []
    vo_text = "; ".join(f"{city} {rmse_cell(next(r for r in runs if r)['results']['vo'], ' m')}" for city, runs in flights)
    lines = [
        f"### The choices behind `correction=search`, on the validation flights ({', '.join(city for city, _ in flights)})",
        "",
        "Each row is `python simulate_flight.py … correction=search <its keys>` on each flight "
        f"(`python -m xview.results run --only {' '.join(s for _, _, s, _, _ in VAL_STEPS)}`; "
        f"the commands are on the [Runs page](runs.md)). VO alone (position RMSE, horizontal / vertical): {vo_text}.",
        "",
        "| row | keys beyond `correction=search` | "
        + " | ".join(f"{city}: VO + hybrid (horizontal / vertical)" for city, _ in flights)
        + " | mean | the hybrid's look point error |",
        "|---|---|" + "---|" * len(flights) + "---|---|",
    ]
    for i, (label, extra) in enumerate(SEARCH_SWEEP):
        ran = [runs[i] for _, runs in flights]
        if not any(ran):
            continue
        cells = [rmse_cell(r["results"]["vo_hybrid"], " m") if r else "—" for r in ran]
        mean = f"{sum(r['results']['vo_hybrid']['position_rmse_m'] for r in ran) / len(ran):.2f} m" if all(ran) else "—"
        looks = [r["stats"]["vo_hybrid"].get("correction_look_point_m") if r else None for r in ran]
        look = " / ".join("—" if v is None else f"{v:.1f} m" for v in looks)
        keys = " ".join("`geoloc.min_variance` of the 25 m-jitter val errors" if e == JITTER_FLOORS else f"`{e}`" for e in extra) or "—"
        lines.append(f"| {label} | {keys} | {' | '.join(cells)} | {mean} | {look} |")
    return lines + [""]


def ablation_markdown(ev: dict | None, ev_paper: dict | None, dataset: str = DEFAULT_DATASET, ev_procedural: dict | None = None) -> str:
    """Each role's paper recipe against its cpu_ recipe, on the same data and budget, and the procedural-only hybrid; evaluated on ``dataset``."""
    lines = [
        f"## Ablation — the paper's recipe and the cpu_ recipe, same data ({TRAIN_DATASET}), each fit ≤ 30 min "
        f"(wall times: the Runs page), evaluated on {dataset}",
        "",
        "Camera roles: horizontal / vertical (m), heading / tilt (°), means. Scene: ROC-AUC, Recall@1 among the city's crops. "
        "The procedural-only hybrid is the cpu_ recipe before the real tiles (`cpu_procedural_camera_hybrid`, on the procedural cities alone), "
        "the fit the cpu_ camera networks start from; the real tiles' figures of every row are in the Real imagery section.",
        "",
        "| role | recipe | model | validation | test | validation, crops off-centre |",
        "|---|---|---|---|---|---|",
    ]
    if not ev and not ev_paper:
        return "\n".join(lines[:1] + ["", "Not run yet: `python -m xview.results run`."])
    fmt = lambda m: "—" if m is None else f"{m['horizontal_m_mean']:.1f} / {m['vertical_m_mean']:.1f} / {m['heading_deg_mean']:.1f} / {m['tilt_deg_mean']:.1f}"  # noqa: E731
    cell = lambda m: "—" if m is None else f"{m['auroc']:.3f}, R@1 {100 * m['recall@1']:.1f} %"  # noqa: E731

    def missing(label: str, recipe: str, kind: str) -> str:
        """A recipe with no evaluation here or in the record: said, with the steps that make it (its evaluation reads all three roles' checkpoints)."""
        steps = " ".join([*(f"train_{kind}{r}" for r in ROLES), "evaluate" + ("_paper" if kind else "")])
        return f"| {label} | {recipe} | — | not in this record: `python -m xview.results run --only {steps}` | | |"

    row = (ev_procedural or {}).get("camera", {}).get("hybrid")
    if row:
        lines.append(
            f"| camera hybrid | procedural only (`cpu_procedural_camera_hybrid`) | {row['model']} | "
            f"{fmt(row.get('val'))} | {fmt(row.get('test'))} | {fmt(row.get('val_jitter'))} |"
        )
    for role in ("hybrid", "regression"):
        for kind, recipe, e in (("paper_", "paper (`cpu_paper_camera_" + role + "`)", ev_paper), ("", "cpu_ (`cpu_camera_" + role + "`)", ev)):
            row = (e or {}).get("camera", {}).get(role)
            if row:
                lines.append(f"| camera {role} | {recipe} | {row['model']} | {fmt(row.get('val'))} | {fmt(row.get('test'))} | {fmt(row.get('val_jitter'))} |")
            elif e is None:
                lines.append(missing(f"camera {role}", recipe, kind))
    for kind, recipe, e in (("paper_", "paper (`cpu_paper_scene`)", ev_paper), ("", "cpu_ (`cpu_scene`)", ev)):
        s = (e or {}).get("scene")
        if s:
            lines.append(f"| scene | {recipe} | {e.get('scene_model')} | {cell(s.get('val'))} | {cell(s.get('test'))} | |")
        elif e is None:
            lines.append(missing("scene", recipe, kind))
    return "\n".join(lines)


def real_markdown(ev: dict | None, ev_procedural: dict | None, out: Path, assets: Path) -> list[str]:
    """The real tiles' section: Table I on their val and test splits without and with the appearance gap (the procedural-only
    hybrid beside the cpu_ networks), open water as its own rows, and the scene table."""
    from xview.evaluation.pairs import REAL_SETS, scene_markdown, table_i_markdown

    if not ev or not any(k in (ev.get("sets") or {}) for k in REAL_SETS):
        return ["## Real imagery", "", f"Not run yet: `python -m xview.results run --only {' '.join(f'data_{d}' for d in SHARED_DATASETS)} evaluate`.", ""]
    merged = json.loads(json.dumps(ev))
    procedural = (ev_procedural or {}).get("camera", {}).get("hybrid")
    if procedural:
        merged["camera"] = {"hybrid, procedural only": procedural, **merged["camera"]}
    lines = [
        "## Real imagery",
        "",
        "The 14 MassGIS orthophoto tiles (1.5 km at 1 m, leaf-off Massachusetts; `conf/dataset/real.yaml`): 8 train (in `dataset=mixed`, beside the "
        "cpu cities), 3 val and 3 test, never a tile in two splits; each tile's white no-data wedges masked, so that no view or crop draws on them; "
        "z 100–150 m and tilt 0–30°, which a 1.5 km tile holds. `real`: the UAV views and the crops from the same raster; `real_gap`: every UAV view with "
        "an appearance of its own (white balance, grade, gamma, contrast, saturation, haze, blur, shadows, a light field; `conf/dataset/real_gap.yaml`), "
        "as a photo of another day and sensor differs from the map. A pair whose view is at least half over open water has nothing to match: such "
        "pairs are rows of their own (over land, over open water), beside the whole split. The cpu_ networks train on `dataset=mixed`, the camera "
        "networks starting from the procedural-only hybrid (`model.pretrained`), which is the ablation's row here. The rows with the matcher take "
        "SIFT + RANSAC's pose where it has enough inliers within the error threshold (`matcher_min_inliers`, `matcher_max_error_px` of evaluate.py), "
        "the network's elsewhere. The paper has no real-imagery figure (its own Table I is above). Each split over land and over open "
        f"water, beside the paper's rows: [the real tiles' page](results/{REAL_PAGE}).",
        "",
        _demote(table_i_markdown(merged, ev["command"], sets=REAL_SETS, title="Real imagery — camera localization on the MassGIS tiles", subsets=False)),
        "",
    ]
    if ev.get("scene"):
        lines += [_demote(scene_markdown(ev, ev["command"], sets=REAL_SETS)), ""]
        for key in ("real_gap_val", "real_gap_test"):
            lines += _plot(out / "evaluate" / f"scene_distances_{key}.png", assets / f"scene_distances_{key}.png", f"scene distances, {key}")
        lines.append("")
    return lines


def drift_markdown(src: "Source", out: Path, assets: Path) -> list[str]:
    """Table II where drift matters (issue 32): each flight's row with the robust correction, and the error over time."""
    runs = {name: src(f"{FLIGHTS[name][0]}/table_ii.json") for name in DRIFT_STEPS}
    if not any(runs.values()):
        return []
    from xview.fusion.table import rmse_cell

    variants = ("vo", "vo_scene", "vo_regression", "vo_hybrid", "vo_oracle")
    lines = [
        "## Table II where drift matters: the robust correction (`correction=robust`)",
        "",
        "Beyond the paper (conf/correction/robust.yaml): the look-point search above, with an innovation gate (`fusion.gate_chi2`), process noise "
        "that grows with the VO's travel (`fusion.process_noise_per_m`), and a filter that tells when it is lost and finds itself again over the whole "
        "database (`fusion.relocalize`: the scene network ranks every crop, the camera network verifies the best). The search reads the flight's DEM "
        "(30 m cells, 4 m of noise), as a user has one: the map, that DEM, the camera and the frames are all that any row but the oracle reads; the "
        "oracle reads the truth (plus Table I's errors). Position RMSE, m (horizontal / vertical); the validation flights are over a seen city, "
        "Detroit and Orlando unseen.",
        "",
        "| flight | km | VO | VO + scene | VO + regression | VO + hybrid | oracle | hybrid / VO | the hybrid re-localized |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, run in runs.items():
        if not run:
            lines.append(f"| {DRIFT_LABELS[name]} | not run: `python -m xview.results run --only {name}` | | | | | | | |")
            continue
        r = run["results"]
        cells = [rmse_cell(r[v]) if v in r else "—" for v in variants]
        ratio = f"{r['vo_hybrid']['position_rmse_m'] / r['vo']['position_rmse_m']:.2f}" if "vo" in r and "vo_hybrid" in r else "—"
        h = r.get("vo_hybrid", {})
        found = (
            "—"
            if "relocalized_s" not in h
            else ("never" if h["relocalized_s"] is None else f"at {h['relocalized_s']:.0f} s, then {h['after_horizontal_rmse_m']:.1f} m")
        )
        lines.append(f"| {DRIFT_LABELS[name]} | {run['length_m'] / 1000:.1f} | " + " | ".join(cells) + f" | {ratio} | {found} |")
    lines.append("")
    for name, title in (("simulate_long", "the long flight"), ("simulate_kidnapped", "the kidnapped start"), ("simulate_weak", "the weak VO")):
        lines += _plot(out / FLIGHTS[name][0] / "errors.png", assets / f"{FLIGHTS[name][0]}_errors.png", f"position error over time, {title}")
    return lines + [""]


def _oracle_share_clause(summary: dict[str, Any]) -> str:
    """What share of the VO's error the oracle keeps on a flight, as a clause (none without both rows)."""
    r = summary.get("results") or {}
    if "vo" not in r or "vo_oracle" not in r or not r["vo"]["position_rmse_m"]:
        return ""
    share = r["vo_oracle"]["position_rmse_m"] / r["vo"]["position_rmse_m"]
    return (
        f": even the oracle keeps {100 * share:.0f} % of the VO's position RMSE "
        f"({r['vo_oracle']['position_rmse_m']:.1f} against {r['vo']['position_rmse_m']:.1f} m)"
    )


def _demote(markdown: str) -> str:
    """A generated table's own '# Title' as a '## Title' section of RESULTS.md."""
    return markdown.replace("\n# ", "\n## ") if not markdown.startswith("# ") else "#" + markdown
