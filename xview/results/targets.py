"""Every issue's targets, each with its measured number and whether it is met."""

from __future__ import annotations

from xview.io import markdown_table
from xview.results.plan import DRIFT_LABELS, DRIFT_STEPS, FLIGHTS, SUMMARIES, TIMED, is_validation
from xview.results.record import Source, _wall_text

#: Issue 31's bar for the procedural test split: no worse than 1.2 x the record's figures before the real tiles (docs/RESULTS.md
#: at 7b20284: the cpu_ hybrid on cpu_film's test split, horizontal m, vertical m, heading °, tilt °).
PROCEDURAL_TEST_BEFORE = {"horizontal_m": 11.71, "vertical_m": 11.43, "heading_deg": 2.39, "tilt_deg": 3.12}


#: Pair errors the networks with the matcher must match or beat (issue 31: the better of the network and the matcher, per column).
MATCHER_COLUMNS = ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg")


Rows = list[tuple[str, str, bool | None]]


def _flight_results(src: "Source", name: str) -> dict:
    return (src(f"{FLIGHTS[name][0]}/table_ii.json") or {}).get("results", {})


def _rmse(res: dict, variant: str) -> float:
    return res[variant]["position_rmse_m"]


def _share_row(label: str, res: dict, variant: str, share: float) -> tuple[str, str, bool]:
    """A target that ``variant``'s position RMSE is at most ``share`` × the VO's, with both numbers."""
    return label, f"{_rmse(res, variant):.2f} vs {share * _rmse(res, 'vo'):.2f}", _rmse(res, variant) <= share * _rmse(res, "vo")


def _drift_ratio_rows(src: "Source") -> Rows:
    """The realistic camera and the weak VO: the hybrid's share of the VO's error, and the oracle's."""
    rows: Rows = []
    r = lambda name: _flight_results(src, name)  # noqa: E731
    real = r("simulate_realistic")
    if "vo" in real and "vo_hybrid" in real:
        oracle = f"; the oracle, the truth with Table I's errors, {_rmse(real, 'vo_oracle') / _rmse(real, 'vo'):.2f} × VO" if "vo_oracle" in real else ""
        label = f"realistic camera: VO + hybrid ≤ 0.3 × VO (the VO drifts {real['vo']['position_rmse_pct']:.1f} %{oracle})"
        rows.append(_share_row(label, real, "vo_hybrid", 0.3))
    for name, city in (("simulate_weak", "Detroit"), ("simulate_weak_orlando", "Orlando")):
        w = r(name)
        if "vo" in w and "vo_hybrid" in w:
            rows.append(_share_row(f"weak VO, {city} ({w['vo']['position_rmse_pct']:.1f} % drift): VO + hybrid ≤ 0.3 × VO", w, "vo_hybrid", 0.3))
        if "vo" in w and "vo_oracle" in w:
            rows.append(_share_row(f"weak VO, {city}: the oracle ≤ 0.15 × VO", w, "vo_oracle", 0.15))
    return rows


def _long_and_kidnapped_rows(src: "Source") -> Rows:
    """The long flight's last minute against its first, and the kidnapped start's re-localization."""
    rows: Rows = []
    r = lambda name: _flight_results(src, name)
    long = r("simulate_long").get("vo_hybrid")
    if long:
        rows.append(
            (
                "long flight: the last minute's error ≤ 1.5 × the first minute's, VO + hybrid",
                f"{long['last_minute_rmse_m']:.2f} vs {1.5 * long['first_minute_rmse_m']:.2f}",
                long["last_minute_rmse_m"] <= 1.5 * long["first_minute_rmse_m"],
            )
        )
    for name, city in (("simulate_kidnapped", "Detroit"), ("simulate_kidnapped_orlando", "Orlando")):
        k = r(name).get("vo_hybrid")
        if k and "relocalized_s" in k:
            t, after = k["relocalized_s"], k["after_horizontal_rmse_m"]
            rows.append((f"kidnapped start, {city}: re-localized within 30 s", "never" if t is None else f"{t:.0f} s", t is not None and t <= 30))
            rows.append(
                (
                    f"kidnapped start, {city}: horizontal error ≤ 25 m after (RMSE)",
                    "—" if after is None else f"{after:.2f} m",
                    after is not None and after <= 25,
                )
            )
    return rows


def _robust_rows(src: "Source") -> Rows:
    """The clean flights without the true height map: the paper's order, and the hybrid's share of the VO's error."""
    rows: Rows = []
    r, rmse = lambda name: _flight_results(src, name), _rmse
    for name, city in (("simulate_robust", "Detroit"), ("simulate_robust_orlando", "Orlando")):
        c = r(name)
        order = ("vo", "vo_scene", "vo_regression", "vo_hybrid")
        if all(v in c for v in order):
            shown = f"{rmse(c, order[0]):.2f}" + "".join(f" {'≥' if rmse(c, a) >= rmse(c, b) else '<'} {rmse(c, b):.2f}" for a, b in zip(order, order[1:]))
            rows.append(
                (
                    f"clean flight, {city}, without the true height map: VO ≥ + scene ≥ + regression ≥ + hybrid",
                    shown,
                    all(rmse(c, a) >= rmse(c, b) for a, b in zip(order, order[1:])),
                )
            )
            rows.append(_share_row(f"clean flight, {city}: VO + hybrid ≤ 0.5 × VO", c, "vo_hybrid", 0.5))
    return rows


def real_time(run: dict | None) -> tuple[float, float, float] | None:
    """A Table II run's VO + hybrid wall times and its real-time factor: (VO s, fusion s, flight s / their sum); None without them."""
    st = (run or {}).get("stats", {}).get("vo_hybrid")
    if not st or not run.get("duration_s"):
        return None
    vo_s, fusion_s = run.get("vo_wall_s") or 0.0, st["wall_s"]
    return vo_s, fusion_s, run["duration_s"] / (vo_s + fusion_s)


def _real_time_rows(src: "Source") -> Rows:
    """Each drift test flight's real-time factor, from its timed step's wall times (:data:`TIMED`: VO + hybrid and its VO run
    again, alone on the machine); a flight whose timed step has not run reads its Table II step's, said to be beside other
    flights where it was (``--jobs``). The validation flights' are for choosing settings, not targets."""
    rows: Rows = []
    timed = {step: name for name, step in TIMED.items()}
    for name in (n for n in DRIFT_STEPS if not is_validation(n)):
        alone = src(SUMMARIES[timed[name]]) if name in timed else None
        run = alone or src(f"{FLIGHTS[name][0]}/table_ii.json")
        timed_run = real_time(run)
        if timed_run:
            vo_s, fusion_s, factor = timed_run
            beside = not alone and ((src("runs.json") or {}).get(name) or {}).get("threads")
            where = ", beside other flights (`--jobs`)" if beside else ""
            how = "alone" if alone else f"its Table II run's{where}: `{timed.get(name, 'a timed step')}` has not run"
            rows.append(
                (
                    f"{DRIFT_LABELS[name]}: VO + hybrid at ≥ 2× real time (its fusion, corrections and re-localization included)",
                    f"{factor:.2f}× (VO {vo_s:.0f} s + fusion {fusion_s:.0f} s for {run['duration_s']:.0f} s, {how})",
                    factor >= 2.0,
                )
            )
    return rows


def drift_rows(src: "Source") -> Rows:
    """Issue 32's targets on the test flights (Detroit, Orlando), with the numbers."""
    return _drift_ratio_rows(src) + _long_and_kidnapped_rows(src) + _robust_rows(src) + _real_time_rows(src)


def real_rows(ev: dict | None) -> list[tuple[str, str, bool | None]]:
    """Issue 31's targets: the real test tiles with the appearance gap (hybrid, with the matcher, scene) and the procedural test split."""
    rows: list[tuple[str, str, bool | None]] = []
    cam, ref = (ev or {}).get("camera", {}), (ev or {}).get("reference", {})
    key = "real_gap_test"
    h, c, cl, hm = cam.get("hybrid", {}).get(key), ref.get("chance", {}).get(key), ref.get("classical", {}).get(key), cam.get("hybrid + matcher", {}).get(key)
    if h:
        rows.append(("real test tiles, with the gap: hybrid heading ≤ 10°", f"{h['heading_deg_mean']:.2f}°", h["heading_deg_mean"] <= 10))
    if h and c:
        for name, share in (("horizontal_m", 0.5), ("vertical_m", 0.7)):
            rows.append(
                (
                    f"real test tiles, with the gap: hybrid {name.split('_')[0]} ≤ {share} × chance ({c[f'{name}_mean']:.2f} m)",
                    f"{h[f'{name}_mean']:.2f} m",
                    h[f"{name}_mean"] <= share * c[f"{name}_mean"],
                )
            )
    if h and cl and hm:
        for name in MATCHER_COLUMNS:
            best = min(h[f"{name}_mean"], cl[f"{name}_mean"])
            rows.append(
                (
                    f"real test tiles, with the gap: hybrid + matcher {name.replace('_', ' ')} ≤ the better of hybrid and matcher ({best:.2f})",
                    f"{hm[f'{name}_mean']:.2f}",
                    hm[f"{name}_mean"] <= best + 1e-9,
                )
            )
    s, sc = (ev or {}).get("scene", {}).get(key), (ev or {}).get("scene_reference", {}).get("chance", {}).get(key)
    if s:
        rows.append(("real test tiles, with the gap: scene ROC-AUC ≥ 0.9", f"{s['auroc']:.3f}", s["auroc"] >= 0.9))
        if sc:
            rows.append(
                (
                    f"real test tiles, with the gap: scene Recall@1 ≥ 10 × chance ({100 * sc['recall@1']:.2f} %)",
                    f"{100 * s['recall@1']:.1f} %",
                    s["recall@1"] >= 10 * sc["recall@1"],
                )
            )
    t = cam.get("hybrid", {}).get("test")
    if t:
        for name, before in PROCEDURAL_TEST_BEFORE.items():
            rows.append(
                (
                    f"procedural test: hybrid {name.replace('_', ' ')} ≤ 1.2 × {before} (before the real tiles)",
                    f"{t[f'{name}_mean']:.2f}",
                    t[f"{name}_mean"] <= 1.2 * before,
                )
            )
    return rows


def _check(ok: bool | None) -> str:
    return "—" if ok is None else ("met" if ok else "**missed**")


def table_ii_targets(flight: dict | None, label: str) -> list[tuple[str, str, bool | None]]:
    """Table II's targets on one flight summary: the paper's ordering, VO+hybrid ≤ 0.5 × VO, and the oracle's margin."""
    if not flight:
        return []
    rows: list[tuple[str, str, bool | None]] = []
    r = {k: v["position_rmse_m"] for k, v in flight["results"].items()}
    order = ("vo", "vo_scene", "vo_regression", "vo_hybrid")
    missing = [k for k in order if k not in r]
    if missing:  # a flight run without some variants: the ordering is not measured, and says which
        rows.append((f"{label}: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid", f"not run: {', '.join(missing)}", None))
    else:  # each comparison shown as it is: ≥ where it holds, < where it fails (to the metre's hundredth)
        shown = f"{r[order[0]]:.2f}" + "".join(f" {'≥' if r[a] >= r[b] else '<'} {r[b]:.2f}" for a, b in zip(order, order[1:]))
        rows.append((f"{label}: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid", shown, all(r[a] >= r[b] for a, b in zip(order, order[1:]))))
    if "vo" in r and "vo_hybrid" in r:
        rows.append((f"{label}: VO+hybrid ≤ 0.5 × VO", f"{r['vo_hybrid']:.2f} vs {0.5 * r['vo']:.2f}", r["vo_hybrid"] <= 0.5 * r["vo"]))
    if "vo" in r and "vo_oracle" in r:
        rows.append(
            (f"{label}: the oracle beats VO alone by a wide margin (≤ 0.5 ×)", f"{r['vo_oracle']:.2f} vs {r['vo']:.2f}", r["vo_oracle"] <= 0.5 * r["vo"])
        )
    return rows


def issue7_rows(
    ev: dict | None, flight: dict | None, runs: dict, map_flight: dict | None = None, search: dict | None = None
) -> list[tuple[str, str, bool | None]]:
    """Every target of the issue, with the measured number and whether it is met."""
    from xview.evaluation.pairs import TABLE_I_TARGETS

    rows: list[tuple[str, str, bool | None]] = []
    cam = (ev or {}).get("camera", {})
    hyb, reg = cam.get("hybrid", {}), cam.get("regression", {})
    chance = (ev or {}).get("reference", {}).get("chance", {})
    for split, lim in TABLE_I_TARGETS.items():
        for key, limit in lim.items():
            m = hyb.get(split)
            v = None if m is None else m[f"{key}_mean"]
            rows.append((f"cpu_ hybrid, {split}: mean {key.replace('_', ' ')} ≤ {limit}", "—" if v is None else f"{v:.2f}", None if v is None else v <= limit))
    for split in ("val", "test"):
        r, h, c = reg.get(split), hyb.get(split), chance.get(split)
        if r and c:
            rows.append(
                (
                    f"regression, {split}: horizontal below chance ({c['horizontal_m_mean']:.1f} m)",
                    f"{r['horizontal_m_mean']:.2f}",
                    r["horizontal_m_mean"] < c["horizontal_m_mean"],
                )
            )
        if r and h:
            rows.append(
                (
                    f"regression, {split}: horizontal worse than the hybrid ({h['horizontal_m_mean']:.1f} m)",
                    f"{r['horizontal_m_mean']:.2f}",
                    r["horizontal_m_mean"] > h["horizontal_m_mean"],
                )
            )
    scene, sref = (ev or {}).get("scene", {}), (ev or {}).get("scene_reference", {})
    for split in ("val", "test"):
        s = scene.get(split)
        if s:
            rows.append((f"scene, {split}: ROC-AUC ≥ 0.85", f"{s['auroc']:.3f}", s["auroc"] >= 0.85))
            cl = sref.get("classical", {}).get(split)
            if cl:
                rows.append((f"scene, {split}: ROC-AUC above the classical row ({cl['auroc']:.3f})", f"{s['auroc']:.3f}", s["auroc"] > cl["auroc"]))
    s, c = scene.get("test"), sref.get("chance", {}).get("test")
    if s and c:
        rows.append((f"scene, test: Recall@1 ≥ 10 × chance ({100 * c['recall@1']:.2f} %)", f"{100 * s['recall@1']:.1f} %", s["recall@1"] >= 10 * c["recall@1"]))
    rows += table_ii_targets(flight, "Table II")
    rows += table_ii_targets(map_flight, "Table II, crops cut from the map (`geoloc.crops=map`)")
    rows += table_ii_targets(search, "Table II, the look-point search (`correction=search`)")
    for name, run in runs.items():  # the cpu_ fits' budget, and the paper_ fits' (the ablation's same budget)
        if name.startswith("train_"):
            rows.append((f"{name}: python train.py ≤ 30 min", f"{run['wall_s'] / 60:.1f} min", run["wall_s"] <= 30 * 60))
    return rows


def issue8_rows(flight: dict | None, runs: dict) -> list[tuple[str, str, bool | None]]:
    """Issue 8's targets: the flight's generation time and the VO on the cpu paper flight (better than ORB-SLAM2)."""
    rows: list[tuple[str, str, bool | None]] = []
    if "flight" in runs:
        f = runs["flight"]
        rows.append((f"{f['command']} ≤ 10 min", _wall_text(f), None if f.get("resumed") else f["wall_s"] <= 600))  # a resumed generation: not timed in full
    vo = (flight or {}).get("results", {}).get("vo")
    if vo:
        cam = flight.get("camera") or {}
        where = f" ({cam['width_px']}x{cam['height_px']} px frames)" if cam else ""
        rows += [
            (f"VO position RMSE ≤ 5 % of the trajectory{where} (aim ≤ 2 %; ORB-SLAM2 5.5 %)", f"{vo['position_rmse_pct']:.2f} %", vo["position_rmse_pct"] <= 5),
            ("VO heading RMSE ≤ 3° (ORB-SLAM2 3.2°)", f"{vo['heading_rmse_deg']:.2f}°", vo["heading_rmse_deg"] <= 3),
            ("VO tilt RMSE ≤ 5° (ORB-SLAM2 10.9°)", f"{vo['tilt_rmse_deg']:.2f}°", vo["tilt_rmse_deg"] <= 5),
            ("VO frames lost", str(flight.get("vo_lost_frames", "—")), None),
        ]
    return rows


def targets_table(title: str, rows: list[tuple[str, str, bool | None]], preface: str = "") -> str:
    """A section of targets: each row's target, the measured number, and met, **missed** or — (not measured)."""
    table = markdown_table(["target", "measured", ""], [(t, v, _check(ok)) for t, v, ok in rows] or [("not run yet", "", "")])
    return "\n".join([f"## {title}", "", *([preface, ""] if preface else []), table])


def all_targets(src: "Source", ev: dict | None, runs: dict) -> list[tuple[str, list[tuple[str, str, bool | None]], str]]:
    """Every issue's targets as (title, rows, preface), in RESULTS.md's order."""
    flight = src("flight/table_ii.json")
    return [
        ("Targets (issue 7)", issue7_rows(ev, flight, runs, src("flight_map/table_ii.json"), src("flight_search/table_ii.json")), ""),
        ("Targets (issue 8)", issue8_rows(flight, runs), "Frames per second and the real-time factor: `make bench-vo`."),
        ("Targets (issue 31, real imagery)", real_rows(ev), "Held-out real places are evaluated outside the project."),
        ("Targets (issue 32, drift)", drift_rows(src), ""),
    ]
