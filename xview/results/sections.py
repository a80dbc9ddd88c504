"""The sections of docs/RESULTS.md that read one run's summary each: the clauses of the search's text, a Table II variant,
the search's sweep, the ablation, the real tiles, the drift flights, and README's headline."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from xview.io import markdown_table
from xview.results.plan import (
    DEFAULT_DATASET,
    DRIFT_LABELS,
    DRIFT_STEPS,
    FLIGHTS,
    JITTER_FLOORS,
    ROLE_TRAIN_DATASETS,
    ROLES,
    SEARCH_SWEEP,
    SHARED_DATASETS,
    SUMMARIES,
    TIMED,
    TRAIN_DATASET,
    VAL_STEPS,
    is_validation,
    train_dataset,
)
from xview.results.record import (
    Source,
)
from xview.results.targets import MATCHER_COLUMNS, real_time

#: The pages beside docs/RESULTS.md that its long sections go to (docs/results/<name>).
FLIGHTS_PAGE, RUNS_PAGE, REAL_PAGE, TARGETS_PAGE = "flights.md", "runs.md", "real.md", "targets.md"


#: The search text's clause for ``fusion.vo_scale``.
_VO_SCALE_TEXT = "It also estimates the monocular VO's scale factor, which drifts by percent over a flight, as a seventh state (`fusion.vo_scale`). "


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
        f"so the search is cut where the predicted optical axis meets {where} and the look point it finds is moved ahead by h·tanθ to the ground. "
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
    own = "".join(
        f"; the {name}'s σ = {float(floors[2]) ** 0.5:.1f} m, its own, `geoloc.network_min_variance`"
        for name, floors in sorted((summary.get("network_min_variance") or {}).items())
    )
    return f"M never claims the altitude better than σ = {sigma:.1f} m (`geoloc.min_variance`{named}{own}). "


def _variant_section(title: str, text: str, summary: dict[str, Any]) -> list[str]:
    """A Table II variant: its heading, what differs from the paper's flight, and its table (without the table's own title)."""
    from xview.fusion.table import table_ii_markdown

    return [f"### {title}", "", text, "", _demote(table_ii_markdown(summary)).split("\n", 1)[1], ""]


HEADLINE = ("<!-- headline: written by python -m xview.results from docs/results/record; do not edit -->", "<!-- /headline -->")


def headline_markdown(ev: dict | None, flight: dict | None) -> str:
    """README's headline: the hybrid's Table I on the unseen cities and the real test tiles, the scene network, and Table II on
    the test city, each beside the paper and chance (docs/RESULTS.md has every table)."""
    from xview.evaluation.pairs import PAPER_TABLE_I
    from xview.fusion.table import PAPER_TABLE_II

    fmt = lambda m: "—" if not m else "/".join(f"{m[f'{k}_mean']:.1f}" for k in MATCHER_COLUMNS)  # noqa: E731
    cam, ref = (ev or {}).get("camera", {}).get("hybrid", {}), (ev or {}).get("reference", {})
    chance = ref.get("chance", {})
    paper = "/".join(f"{v:.1f}" for i, v in enumerate(PAPER_TABLE_I[("hybrid", "test")]) if i != 2)
    rows = [
        [
            "Table I, hybrid, unseen cities",
            fmt(cam.get("test")),
            paper,
            fmt(chance.get("test")),
            fmt(ref.get("classical", {}).get("test")),
        ],
        [
            "the same, real test tiles with the gap",
            fmt(cam.get("real_gap_test")),
            "—",
            fmt(chance.get("real_gap_test")),
            fmt(ref.get("classical", {}).get("real_gap_test")),
        ],
    ]
    scene, sc = (ev or {}).get("scene", {}), (ev or {}).get("scene_reference", {}).get("chance", {})
    cell = lambda m: "—" if not m else f"{m['auroc']:.3f}, {100 * m['recall@1']:.1f} %"  # noqa: E731
    for key, label in (("test", "unseen cities"), ("real_gap_test", "real tiles, gap")):
        rows.append([f"scene network, {label} (ROC-AUC, R@1)", cell(scene.get(key)), "histograms only", cell(sc.get(key)), ""])
    r = (flight or {}).get("results", {})
    if "vo" in r and "vo_hybrid" in r:
        rows.append(
            [
                f"Table II, {str(flight.get('city', '?')).title()}: VO + hybrid (VO alone), RMSE",
                f"{r['vo_hybrid']['position_rmse_m']:.1f} m ({r['vo']['position_rmse_m']:.1f} m)",
                f"{PAPER_TABLE_II['vo_hybrid'][0]:.1f} m ({PAPER_TABLE_II['vo'][0]:.1f} m)",
                "VO alone",
                "",
            ]
        )
    return markdown_table(["Table I: h m/v m/ψ °/θ °", "xview", "the paper", "chance", "SIFT + RANSAC"], rows)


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
    ]
    header = [
        "row",
        "keys beyond `correction=search`",
        *(f"{city}: VO + hybrid (horizontal / vertical)" for city, _ in flights),
        "mean",
        "the hybrid's look point error",
    ]
    rows = []
    for i, (label, extra) in enumerate(SEARCH_SWEEP):
        ran = [runs[i] for _, runs in flights]
        if not any(ran):
            continue
        cells = [rmse_cell(r["results"]["vo_hybrid"], " m") if r else "—" for r in ran]
        mean = f"{sum(r['results']['vo_hybrid']['position_rmse_m'] for r in ran) / len(ran):.2f} m" if all(ran) else "—"
        looks = [r["stats"]["vo_hybrid"].get("correction_look_point_m") if r else None for r in ran]
        look = " / ".join("—" if v is None else f"{v:.1f} m" for v in looks)
        keys = " ".join("`geoloc.min_variance` of the 25 m-jitter val errors" if e == JITTER_FLOORS else f"`{e}`" for e in extra) or "—"
        rows.append([label, keys, *cells, mean, look])
    return lines + [markdown_table(header, rows), ""]


def _training_data_label() -> str:
    """The roles' training data, e.g. ``mixed; the hybrids: mixed_tiles_gap``."""
    return "; ".join([TRAIN_DATASET, *(f"the {role.removeprefix('camera_')}s: {d}" for role, d in ROLE_TRAIN_DATASETS.items())])


def ablation_markdown(ev: dict | None, ev_paper: dict | None, dataset: str = DEFAULT_DATASET, ev_procedural: dict | None = None) -> str:
    """Each role's paper recipe against its cpu_ recipe, on the same data and budget, and the procedural-only hybrid; evaluated on ``dataset``."""
    lines = [
        f"## Ablation — the paper's recipe and the cpu_ recipe, same data ({_training_data_label()}), each fit ≤ 30 min "
        f"(wall times: the Runs page), evaluated on {dataset}",
        "",
        "Camera roles: horizontal / vertical (m), heading / tilt (°), means. Scene: ROC-AUC, Recall@1 among the city's crops. "
        "The procedural-only hybrid is the cpu_ recipe before the real tiles (`cpu_procedural_camera_hybrid`, on the procedural cities alone), "
        "the fit the cpu_ camera networks start from; the real tiles' figures of every row are in the Real imagery section.",
        "",
    ]
    if not ev and not ev_paper:
        return "\n".join(lines[:1] + ["", "Not run yet: `python -m xview.results run`."])
    fmt = lambda m: "—" if m is None else f"{m['horizontal_m_mean']:.1f} / {m['vertical_m_mean']:.1f} / {m['heading_deg_mean']:.1f} / {m['tilt_deg_mean']:.1f}"  # noqa: E731
    cell = lambda m: "—" if m is None else f"{m['auroc']:.3f}, R@1 {100 * m['recall@1']:.1f} %"  # noqa: E731

    def missing(label: str, recipe: str, kind: str) -> list[str]:
        """A recipe with no evaluation here or in the record: said, with the steps that make it (its evaluation reads all three roles' checkpoints)."""
        steps = " ".join([*(f"train_{kind}{r}" for r in ROLES), "evaluate" + ("_paper" if kind else "")])
        return [label, recipe, "—", f"not in this record: `python -m xview.results run --only {steps}`", "", ""]

    rows: list[list[str]] = []
    row = (ev_procedural or {}).get("camera", {}).get("hybrid")
    if row:
        rows.append(
            [
                "camera hybrid",
                "procedural only (`cpu_procedural_camera_hybrid`)",
                row["model"],
                fmt(row.get("val")),
                fmt(row.get("test")),
                fmt(row.get("val_jitter")),
            ]
        )
    for role in ("hybrid", "regression"):
        for kind, recipe, e in (("paper_", "paper (`cpu_paper_camera_" + role + "`)", ev_paper), ("", "cpu_ (`cpu_camera_" + role + "`)", ev)):
            row = (e or {}).get("camera", {}).get(role)
            if row:
                rows.append([f"camera {role}", recipe, row["model"], fmt(row.get("val")), fmt(row.get("test")), fmt(row.get("val_jitter"))])
            elif e is None:
                rows.append(missing(f"camera {role}", recipe, kind))
    for kind, recipe, e in (("paper_", "paper (`cpu_paper_scene`)", ev_paper), ("", "cpu_ (`cpu_scene`)", ev)):
        s = (e or {}).get("scene")
        if s:
            rows.append(["scene", recipe, e.get("scene_model"), cell(s.get("val")), cell(s.get("test")), ""])
        elif e is None:
            rows.append(missing("scene", recipe, kind))
    return "\n".join([*lines, markdown_table(["role", "recipe", "model", "validation", "test", "validation, crops off-centre"], rows)])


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
        "pairs are rows of their own (over land, over open water), beside the whole split. The cpu_ networks train on "
        f"`dataset={TRAIN_DATASET}` (the hybrid on `{train_dataset('camera_hybrid')}`), the camera "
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
    """Table II where drift matters (issue 32): each test flight's row with the robust correction, and the error over time
    (the validation flights' rows: :func:`drift_validation_markdown`, on the flights page)."""
    runs = {name: src(f"{FLIGHTS[name][0]}/table_ii.json") for name in DRIFT_STEPS if not is_validation(name)}
    if not any(runs.values()):
        return []
    lines = [
        "## Table II where drift matters: the robust correction (`correction=robust`)",
        "",
        "Beyond the paper (conf/correction/robust.yaml, chosen on the validation flights): the look-point search above, the networks' heading and "
        "tilt taken (the tilt's Q 100× smaller: averaged, not followed), the VO's travel turned by them (`fusion.increments=body`) through a "
        "prediction whose Jacobian couples the travel to the orientation (`fusion.travel_jacobian=angles`: not for the scene row, whose fixes "
        "measure no angle), the hybrid's altitude and tilt biases by estimated tilt, fitted on its val pairs, taken off its fixes "
        "(`geoloc.network_bias`), an innovation gate, process noise that grows with the VO's travel and with the "
        "innovations' size (`fusion.adaptive_noise`), and a filter that tells when it is lost and finds itself again over the whole database "
        "(`fusion.relocalize`: the scene network ranks crops cut from the map every 12.5 m, indexed once before the flight (`grid_m`), the camera "
        "network's poses on the best are grouped, two in a row must agree). "
        "Every row but the oracle reads only what a user has: the map, the flight's DEM (30 m cells, 4 m of noise), the camera and the "
        "frames; the oracle reads the truth plus Table I's errors; each VO its final trajectory (`vo.output=final`). "
        "The weak VO's rows run `correction=robust_drift` (conf/correction/robust_drift.yaml, "
        "chosen on the weak-VO validation flights): the networks' camera position taken, a Q "
        "as large as that VO's errors, scaled by the innovations' mean too (`fusion.adaptive_bias`), the Jacobian for every row, no biases "
        "taken off, a gate sized for five components (`fusion.gate_chi2=40`), a heading gate "
        "(`fusion.gate_heading_deg=15`) and, lost in flight, "
        "a reach of 300 m (`fusion.relocalize.max_jump_m`: robust's 150 m, which the weak VO outruns while lost). "
        "Position RMSE, m (horizontal / vertical), over Detroit and Orlando (unseen); the "
        f"validation flights over a seen city, where the settings and the candidates are chosen, are on [the flights page](results/{FLIGHTS_PAGE}).",
        "",
    ]
    lines += [_drift_table(runs), ""]
    lines += [
        "**Real time** (issue 32: at least 2× on the 2 cores, the networks at 1 Hz, re-localization included). Each test flight is flown "
        "again alone on the machine (`python -m xview.results run --only time_<its step>`: VO + hybrid, the VO run again with "
        "`vo.cache=false`, never beside another flight). The VO decodes its frames on a thread of its own; the re-localization's map "
        "index is built before the flight, as a map is indexed before flying, and not counted. Wall times, s:",
        "",
        _real_time_table(src),
        "",
    ]
    for name, title in (("simulate_long", "the long flight"), ("simulate_kidnapped", "the kidnapped start"), ("simulate_weak", "the weak VO")):
        lines += _plot(out / FLIGHTS[name][0] / "errors.png", assets / f"{FLIGHTS[name][0]}_errors.png", f"position error over time, {title}")
    return lines + [""]


def drift_validation_markdown(src: "Source") -> list[str]:
    """The robust correction's validation flights (over a seen city): the kept settings and each candidate's rows."""
    runs = {name: src(f"{FLIGHTS[name][0]}/table_ii.json") for name in DRIFT_STEPS if is_validation(name)}
    if not any(runs.values()):
        return []
    lines = [
        "## Where drift matters: the validation flights (`correction=robust`)",
        "",
        "The flight plans over boston (a seen city) on which `correction=robust` and its candidates are chosen, each candidate a config key "
        "beside the kept settings; the test flights' rows are in RESULTS.md. Position RMSE, m (horizontal / vertical).",
        "",
    ]
    return lines + [_drift_table(runs), ""]


def _drift_table(runs: dict[str, Any]) -> str:
    from xview.fusion.table import rmse_cell

    variants = ("vo", "vo_scene", "vo_regression", "vo_hybrid", "vo_oracle")
    header = ["flight", "km", "VO", "VO + scene", "VO + regression", "VO + hybrid", "oracle", "hybrid / VO", "the hybrid re-localized"]
    rows = []
    for name, run in runs.items():
        if not run:
            rows.append([DRIFT_LABELS[name], f"not run: `python -m xview.results run --only {name}`", *[""] * 7])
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
        rows.append([DRIFT_LABELS[name], f"{run['length_m'] / 1000:.1f}", *cells, ratio, found])
    return markdown_table(header, rows)


def _real_time_table(src: "Source") -> str:
    """The timed steps (:data:`TIMED`): each flight's VO and fusion wall time alone on the machine, and its real-time factor."""
    header = ["flight", "flight time", "VO", "fusion (corrections, re-localizations)", "a correction", "real-time factor"]
    rows = []
    for name, step in TIMED.items():
        run = src(SUMMARIES[name])
        timed = real_time(run)
        if not timed or not run.get("vo_wall_s"):
            rows.append([DRIFT_LABELS[step], f"not run: `python -m xview.results run --only {name}`", *[""] * 4])
            continue
        vo_s, fusion_s, factor = timed
        st = run["stats"]["vo_hybrid"]
        found = sum(e["event"] == "relocalized" for e in st.get("events", []))
        rows.append(
            [
                DRIFT_LABELS[step],
                f"{run['duration_s']:.0f}",
                f"{vo_s:.1f}",
                f"{fusion_s:.1f} ({st.get('attempted', 0)}, {found})",
                f"{1000 * st.get('mean_correction_s', 0.0):.0f} ms",
                f"**{factor:.2f}×**",
            ]
        )
    return markdown_table(header, rows)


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
