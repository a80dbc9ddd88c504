"""docs/RESULTS.md is written from run outputs alone: every section, the targets with their numbers, the runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from xview.results.page import write


def _camera(h: float, z: float, psi: float, tilt: float) -> dict:
    names = {"horizontal_m": h, "vertical_m": z, "error3d_m": h + z, "heading_deg": psi, "tilt_deg": tilt}
    out = {f"{k}_{s}": v for k, v in names.items() for s in ("mean", "median")}
    return {**out, "recall_25m": 0.5, "recall_50m": 0.8}


def linked_pages(doc: Path) -> str:
    """The pages RESULTS.md links to (docs/results/flights.md, runs.md, real.md and targets.md), which ``write`` writes beside it."""
    return "".join((doc.parent / "results" / name).read_text() for name in ("flights.md", "runs.md", "real.md", "targets.md"))


def test_results_are_written_from_the_outputs(tmp_path: Path):
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    (out / "evaluate").mkdir(parents=True)
    (out / "flight").mkdir()
    ev = {
        "command": "python evaluate.py dataset=cpu",
        "camera": {
            "hybrid": {"model": "CameraPolarHybrid", "val": _camera(15, 9, 4, 3), "test": _camera(18, 10, 5, 3.5), "val_jitter": _camera(25, 11, 9, 4)},
            "regression": {"model": "CameraRegression", "val": _camera(60, 20, 90, 9), "test": _camera(62, 21, 91, 9)},
        },
        "reference": {"chance": {"val": _camera(64, 24, 90, 11.3), "test": _camera(64.4, 24.3, 90, 11.3)}},
        "jitter_m": {"val": 0.0, "test": 0.0, "val_jitter": 25.0},
        "scene": {
            "val": {"auroc": 0.95, "recall@1": 0.8, "recall@5": 0.9, "recall@10": 0.95},
            "test": {"auroc": 0.96, "recall@1": 0.82, "recall@5": 0.9, "recall@10": 0.93},
        },
        "scene_model": "ScenePolar",
        "scene_reference": {
            "chance": {"test": {"auroc": 0.5, "recall@1": 0.005, "recall@5": 0.025, "recall@10": 0.05}},
            "classical": {"test": {"auroc": 0.72}},
        },
    }
    (out / "evaluate" / "metrics.json").write_text(json.dumps(ev))
    flight = {"command": "python simulate_flight.py", "city": "detroit", "camera": {"hfov_deg": 60, "width_px": 512, "height_px": 512}, "frames": 4000,
              "length_m": 2493.0, "k": 9, "vo_lost_frames": 0,
              "results": {v: {"position_rmse_m": m, "position_rmse_pct": m / 24.93, "heading_rmse_deg": 1.0, "tilt_rmse_deg": 1.0}
                          for v, m in (("vo", 100.0), ("vo_scene", 90.0), ("vo_regression", 80.0), ("vo_hybrid", 40.0), ("vo_oracle", 20.0))}}  # fmt: skip
    (out / "flight" / "table_ii.json").write_text(json.dumps(flight))
    runs = {
        "flight": {"command": "python -m xview.sim.flight dataset=cpu flight=paper", "wall_s": 306.0},
        "train_camera_hybrid": {"command": "python train.py experiment=cpu_camera_hybrid", "wall_s": 1700.0},
    }
    (out / "runs.json").write_text(json.dumps({k: {**r, "machine": "test cpu", "finished": "2026-12-13 12:00:00"} for k, r in runs.items()}))
    text = write(out, doc)
    assert doc.read_text() == text
    for section in ("## Summary", "## Table I", "## Scene localization", "## Ablation", "## Table II"):
        assert section in text, section
    assert "| [(issue 7)](results/targets.md#targets-issue-7) |" in text  # the summary counts each issue's targets, linked to their page
    targets = (doc.parent / "results" / "targets.md").read_text()
    assert "## Targets (issue 7)" in targets and "## Targets (issue 8)" in targets and "## Targets" not in text
    assert "`python train.py" not in text.split("## Targets")[0]  # the runs' commands are on their own page
    text += linked_pages(doc)
    assert "# Runs" in text
    assert "| cpu_ hybrid, val: mean heading deg ≤ 10 | 4.00 | met |" in text
    assert "| cpu_ hybrid, val: mean tilt deg ≤ 4 | 3.00 | met |" in text
    assert "| regression, val: horizontal below chance (64.0 m) | 60.00 | met |" in text
    assert "Table II: VO+hybrid ≤ 0.5 × VO | 40.00 vs 50.00 | met |" in text
    assert "Table II: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid | 100.00 ≥ 90.00 ≥ 80.00 ≥ 40.00 | met |" in text
    assert "| train_camera_hybrid: python train.py ≤ 30 min | 28.3 min | met |" in text
    assert "`python train.py experiment=cpu_camera_hybrid` | 28.3 min | test cpu |" in text
    assert "| VO position RMSE ≤ 5 % of the trajectory (512x512 px frames) (aim ≤ 2 %; ORB-SLAM2 5.5 %) | 4.01 % | met |" in text
    assert "| VO tilt RMSE ≤ 5° (ORB-SLAM2 10.9°) | 1.00° | met |" in text
    assert "flight=paper ≤ 10 min | 5.1 min | met |" in text
    assert "paper hybrid, validation (seen cities) | 33.23" in text and "chance, validation (seen cities)" in text


def test_the_nearest_crops_flight_and_the_corrections_quality_are_written(tmp_path: Path):
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    results = {
        v: {"position_rmse_m": m, "position_rmse_pct": m / 24.93, "heading_rmse_deg": 1.0, "tilt_rmse_deg": 1.0} for v, m in (("vo", 10.0), ("vo_hybrid", 6.0))
    }
    stats = {
        "vo": {"corrections": 0},
        "vo_hybrid": {"corrections": 199, "correction_horizontal_m": 21.5, "correction_sigma_m": 17.25, "correction_heading_deg": 9.5},
    }
    for folder, extra in (("flight", {}), ("flight_nearest", {"max_offset_m": 40.0})):
        (out / folder).mkdir(parents=True)
        summary = {
            "command": f"python simulate_flight.py ({folder})",
            "city": "detroit",
            "frames": 4000,
            "length_m": 2493.0,
            "k": 9,
            "vo_lost_frames": 0,
            "results": results,
            "stats": stats,
            **extra,
        }
        (out / folder / "table_ii.json").write_text(json.dumps(summary))
    text = write(out, doc) + linked_pages(doc)
    assert "the camera networks on their nearest crops (`geoloc.max_offset_m=40`" in text
    from xview.fusion.table import table_ii_markdown

    assert "camera variants: the candidates within 40 m" in table_ii_markdown(json.loads((out / "flight_nearest" / "table_ii.json").read_text()))
    assert "| VO + camera hybrid | 21.5 m | 17.2 m | 9.5° |" in text  # the corrections' own errors beside M's claim
    assert "python simulate_flight.py (flight_nearest)" in text


def test_the_map_crops_flight_is_written_with_its_own_targets(tmp_path: Path):
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    rows = {
        "flight": (("vo", 10.0), ("vo_scene", 9.0), ("vo_regression", 10.5), ("vo_hybrid", 11.0)),
        "flight_map": (("vo", 10.0), ("vo_scene", 9.0), ("vo_regression", 6.0), ("vo_hybrid", 4.5)),
    }
    for folder, extra in (("flight", {}), ("flight_map", {"crops": "map", "ring_m": 15.0})):
        (out / folder).mkdir(parents=True)
        results = {v: {"position_rmse_m": m, "position_rmse_pct": m / 24.93, "heading_rmse_deg": 1.0, "tilt_rmse_deg": 1.0} for v, m in rows[folder]}
        summary = {
            "command": f"python simulate_flight.py ({folder})",
            "city": "detroit",
            "frames": 4000,
            "length_m": 2493.0,
            "k": 9,
            "vo_lost_frames": 0,
            "results": results,
            **extra,
        }
        (out / folder / "table_ii.json").write_text(json.dumps(summary))
    text = write(out, doc) + linked_pages(doc)
    assert "crops cut from the map at the predicted look point (`geoloc.crops=map`" in text and "15 m ring" in text
    assert "| Table II: VO+hybrid ≤ 0.5 × VO | 11.00 vs 5.00 | **missed** |" in text
    assert "| Table II: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid | 10.00 ≥ 9.00 < 10.50 < 11.00 | **missed** |" in text
    assert "| Table II, crops cut from the map (`geoloc.crops=map`): VO+hybrid ≤ 0.5 × VO | 4.50 vs 5.00 | met |" in text
    assert (
        "| Table II, crops cut from the map (`geoloc.crops=map`): position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid | 10.00 ≥ 9.00 ≥ 6.00 ≥ 4.50 | met |"
        in text
    )


def test_the_search_sweep_on_the_validation_flights_is_tabulated(tmp_path: Path):
    """RESULTS.md's table of the choices behind correction=search comes from the sweeps' runs on both validation flights,
    one row per row that ran on either, with the mean of the two flights' figures where both ran it."""
    from xview.results.plan import SEARCH_SWEEP

    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    res = lambda m, h, v: {
        "position_rmse_m": m,
        "position_rmse_pct": m / 25.0,
        "horizontal_rmse_m": h,
        "vertical_rmse_m": v,
        "heading_rmse_deg": 2.47,
        "tilt_rmse_deg": 1.03,
    }  # noqa: E731
    for sweep, city, vo, rows in (("sweep_search_val", "boston", 8.99, ((0, 6.76), (3, 7.39))), ("sweep_search_val2", "springfield", 24.05, ((0, 9.24),))):
        for i, hybrid in rows:
            folder = out / sweep / f"{i:02d}"
            folder.mkdir(parents=True)
            summary = {
                "city": city,
                "results": {"vo": res(vo, 6.89, 5.77), "vo_hybrid": res(hybrid, 5.33, 4.16)},
                "stats": {"vo": {}, "vo_hybrid": {"correction_look_point_m": 4.5}},
            }
            (folder / "table_ii.json").write_text(json.dumps(summary))
    text = write(out, doc) + linked_pages(doc)
    assert "The choices behind `correction=search`, on the validation flights (boston, springfield)" in text
    assert "VO alone (position RMSE, horizontal / vertical): boston 8.99 m (6.89 / 5.77); springfield 24.05 m (6.89 / 5.77)." in text
    assert f"| {SEARCH_SWEEP[0][0]} | — | 6.76 m (5.33 / 4.16) | 9.24 m (5.33 / 4.16) | 8.00 m | 4.5 m / 4.5 m |" in text
    assert f"| {SEARCH_SWEEP[3][0]} | `fusion.components=[x,y]` | 7.39 m (5.33 / 4.16) | — | — | 4.5 m / — |" in text
    assert SEARCH_SWEEP[1][0] not in text  # a row that ran on neither flight is not shown


def test_two_runners_on_the_same_outputs_keep_each_others_steps(tmp_path: Path):
    """A second `python -m xview.results run --only ...` beside a first: neither's finished step drops out of runs.json."""
    from xview.results.runner import Runner

    out, record = tmp_path / "outputs", tmp_path / "record"
    writes = lambda p: ["-c", f"import pathlib; p = pathlib.Path({str(p)!r}); p.parent.mkdir(parents=True); p.write_text('{{}}')"]  # noqa: E731
    first, second = Runner(out, record), Runner(out, record)  # both started before either finished a step
    first.step("a", writes(out / "a" / "done.json"), out / "a" / "done.json")
    second.step("b", writes(out / "b" / "done.json"), out / "b" / "done.json")
    for f in (out / "runs.json", record / "runs.json"):
        assert set(json.loads(f.read_text())) == {"a", "b"}, f


def test_the_record_keeps_each_steps_figures_for_a_fresh_clone(tmp_path: Path):
    """A finished step's summary goes to the committed record; RESULTS.md reads it where this machine has no outputs."""
    import pytest

    from xview.results.runner import Runner, best_ckpt, preset_digests

    out, record, doc = tmp_path / "outputs", tmp_path / "docs" / "results" / "record", tmp_path / "docs" / "RESULTS.md"
    done = out / "evaluate_paper" / "metrics.json"
    paper = {"camera": {"hybrid": {"model": "CameraHybrid", "val": _camera(73.1, 21.3, 93.0, 10.2), "test": _camera(73.7, 21.6, 91.6, 10.1)}}}
    write_it = f"import json, pathlib; p = pathlib.Path({str(done)!r}); p.parent.mkdir(parents=True); p.write_text(json.dumps({paper!r}))"
    Runner(out, record).step("evaluate_paper", ["-c", write_it], done)
    assert json.loads((record / "evaluate_paper" / "metrics.json").read_text()) == paper
    assert "evaluate_paper" in json.loads((record / "runs.json").read_text())
    # Done is skipped; done by another command (a renumbered sweep row, changed keys) is refused, not taken as this one's.
    Runner(out, record).step("evaluate_paper", ["-c", write_it], done)
    with pytest.raises(SystemExit, match=r"(?s)evaluate_paper: its outputs .* another command.*was: python -c .*now: python -c pass.*aside"):
        Runner(out, record).step("evaluate_paper", ["-c", "pass"], done)
    assert json.loads(done.read_text()) == paper
    # ... and so is one made with other values in a preset its command selects (a comment alone does not count).
    conf = tmp_path / "conf"
    (conf / "correction").mkdir(parents=True)
    preset = conf / "correction" / "search.yaml"
    preset.write_text("fusion:\n  process_noise: [0.1, 0.1]   # Q\n")
    preset_step = out / "preset_step" / "metrics.json"
    make = f"import pathlib; p = pathlib.Path({str(preset_step)!r}); p.parent.mkdir(parents=True); p.write_text('{{}}')"
    Runner(out, record, conf).step("preset_step", ["-c", make, "correction=search"], preset_step)
    assert json.loads((out / "runs.json").read_text())["preset_step"]["presets"] == {
        "conf/correction/search.yaml": preset_digests(["correction=search"], conf)["conf/correction/search.yaml"]
    }
    preset.write_text("# the same values, another comment\nfusion:\n  process_noise: [0.1, 0.1]\n")
    Runner(out, record, conf).step("preset_step", ["-c", make, "correction=search"], preset_step)  # done: skipped, not refused
    preset.write_text("fusion:\n  process_noise: [0.02, 0.02]\n")
    with pytest.raises(SystemExit, match=r"preset_step: its outputs .* other values in conf/correction/search.yaml .*aside"):
        Runner(out, record, conf).step("preset_step", ["-c", make, "correction=search"], preset_step)

    # A fresh clone: no outputs, only the record; the paper's row of the ablation comes from it.
    fresh = tmp_path / "fresh_outputs"
    text = write(fresh, doc) + linked_pages(doc)
    assert "| camera hybrid | paper (`cpu_paper_camera_hybrid`) | CameraHybrid | 73.1 / 21.3 / 93.0 / 10.2 |" in text
    assert "| evaluate_paper | `python -c" in text
    # Outputs made here take precedence over the record.
    (fresh / "evaluate_paper").mkdir(parents=True)
    paper["camera"]["hybrid"]["val"] = _camera(70.0, 20.0, 90.0, 10.0)
    (fresh / "evaluate_paper" / "metrics.json").write_text(json.dumps(paper))
    assert "CameraHybrid | 70.0 / 20.0 / 90.0 / 10.0 |" in write(fresh, doc) + linked_pages(doc)

    # A step that finished before a step whose outputs it reads is flagged.
    runs = json.loads((record / "runs.json").read_text())
    runs["train_paper_camera_hybrid"] = {**runs["evaluate_paper"], "finished": "2999-01-01 00:00:00"}
    (record / "runs.json").write_text(json.dumps(runs))
    main = write(fresh, doc)
    assert "**(before train_paper_camera_hybrid, whose outputs it reads: rerun it)**" in linked_pages(doc)
    assert "**Stale:** evaluate_paper ran before train_paper_camera_hybrid, whose outputs they read" in main  # said on the summary too

    # The record keeps figures, not weights: a step that needs a checkpoint says which step makes it.
    (fresh / "train_camera_hybrid").mkdir()
    (fresh / "train_camera_hybrid" / "metrics.json").write_text(json.dumps({"best_ckpt": str(fresh / "gone.ckpt")}))
    with pytest.raises(SystemExit, match="--only train_camera_hybrid"):
        best_ckpt(fresh / "train_camera_hybrid")
    with pytest.raises(SystemExit, match="train_scene"):
        best_ckpt(fresh / "train_scene")


def test_results_md_is_not_rewritten_from_an_incomplete_record(tmp_path: Path):
    """Every step of the pipeline must have a run, here or in the record, before RESULTS.md is rewritten (else --partial)."""
    from xview.results.plan import SEARCH_SWEEP, STEPS, SUMMARIES, VAL_STEPS
    from xview.results.record import missing_runs

    out, record = tmp_path / "outputs", tmp_path / "record"
    sweeps = tuple(sweep for _, _, sweep, _, _ in VAL_STEPS)
    assert sweeps == ("sweep_search_val", "sweep_search_val2", "sweep_search_val3")
    everything = [n for n in STEPS if n not in sweeps] + [f"{sweep}_{i:02d}" for sweep in sweeps for i in range(len(SEARCH_SWEEP))]
    assert missing_runs(out, record) == everything
    record.mkdir()
    (record / "runs.json").write_text(json.dumps({n: {} for n in everything if n != "evaluate"}))
    for name, rel in SUMMARIES.items():
        if name != "evaluate":
            (record / rel).parent.mkdir(parents=True, exist_ok=True)
            (record / rel).write_text("{}")
    assert missing_runs(out, record) == ["evaluate"]
    (record / SUMMARIES["simulate"]).unlink()  # an entry without its summary is no run
    assert missing_runs(out, record) == ["evaluate", "simulate"]
    (record / SUMMARIES["simulate"]).write_text("{}")
    (out / "evaluate").mkdir(parents=True)
    (out / "runs.json").write_text(json.dumps({"evaluate": {}}))
    (out / "evaluate" / "metrics.json").write_text("{}")
    assert missing_runs(out, record) == []


def test_a_partial_rerun_checks_its_inputs_before_it_runs(tmp_path: Path):
    """``run --only`` on a fresh machine: a step whose inputs no wanted step makes fails before anything runs, naming them."""
    import pytest

    from xview.results.runner import preflight

    out, data = tmp_path / "outputs", tmp_path / "data"
    only = {"train_scene", "evaluate"}
    with pytest.raises(
        SystemExit, match=r"add data data_jitter data_real data_real_gap data_mixed train_camera_hybrid train_camera_regression to --only \(nothing was run\)"
    ):
        preflight(lambda n: n in only, out, data, "cpu")
    with pytest.raises(SystemExit, match=r"train_camera_hybrid needs train_procedural_camera_hybrid's outputs.*add train_procedural_camera_hybrid to --only"):
        preflight(lambda n: n in {"train_camera_hybrid", "data_mixed_tiles_gap"}, out, data, "cpu")
    with pytest.raises(SystemExit, match=r"train_camera_hybrid needs data_mixed_tiles_gap's outputs"):  # the hybrid's own mix
        preflight(lambda n: n in {"train_camera_hybrid", "data_mixed", "train_procedural_camera_hybrid"}, out, data, "cpu")
    (data / "mixed").mkdir(parents=True)
    (data / "mixed" / "manifest.json").write_text(json.dumps({"complete": False}))  # a generation interrupted: not there yet
    datasets = {"data", "data_jitter", "data_real", "data_real_gap", "train_procedural_camera_hybrid"}
    with pytest.raises(SystemExit, match="train_scene needs data_mixed's outputs"):
        preflight(lambda n: n in only | {"train_camera_hybrid", "train_camera_regression"} | datasets, out, data, "cpu")
    (data / "mixed" / "manifest.json").write_text(json.dumps({"complete": True}))
    (data / "mixed_tiles_gap").mkdir()
    (data / "mixed_tiles_gap" / "manifest.json").write_text(json.dumps({"complete": True}))
    with pytest.raises(SystemExit, match="evaluate needs data_real_gap's outputs"):
        preflight(lambda n: n in only | {"train_camera_hybrid", "train_camera_regression"} | datasets - {"data_real_gap"}, out, data, "cpu")
    preflight(lambda n: n in only | {"train_camera_hybrid", "train_camera_regression"} | datasets, out, data, "cpu")


def test_the_ablation_says_which_recipes_have_no_run_and_how_to_make_them(tmp_path: Path):
    """A partial record (``--partial``) keeps every ablation row: a recipe with no evaluation says the steps that make it."""
    from xview.results.sections import ablation_markdown

    ev = {
        "camera": {"hybrid": {"model": "CameraPolarHybrid", "val": _camera(13, 9, 4.5, 2.7), "test": _camera(14, 10, 4, 3)}},
        "scene": {"val": {"auroc": 0.99, "recall@1": 0.9}},
        "scene_model": "ScenePolar",
    }
    text = ablation_markdown(ev, None)
    paper = "`python -m xview.results run --only train_paper_camera_hybrid train_paper_scene train_paper_camera_regression evaluate_paper`"
    for row in (
        "| camera hybrid | paper (`cpu_paper_camera_hybrid`) | — | not in this record: ",
        "| camera regression | paper (`cpu_paper_camera_regression`) | — | not in this record: ",
        "| scene | paper (`cpu_paper_scene`) | — | not in this record: ",
    ):
        assert row + paper in text, row
    assert "| camera hybrid | cpu_ (`cpu_camera_hybrid`) | CameraPolarHybrid | 13.0 / 9.0 / 4.5 / 2.7 | 14.0 / 10.0 / 4.0 / 3.0 | — |" in text
    assert "cpu_ (`cpu_camera_regression`)" not in text  # evaluated, but without that role: nothing to say of it
    assert "| scene | cpu_ (`cpu_scene`) | ScenePolar | 0.990, R@1 90.0 % | — | |" in text
    text = ablation_markdown(None, {"camera": {"hybrid": {"model": "CameraHybrid", "val": _camera(73, 21, 93, 10)}}})
    assert (
        "| camera hybrid | cpu_ (`cpu_camera_hybrid`) | — | not in this record: "
        "`python -m xview.results run --only train_camera_hybrid train_scene train_camera_regression evaluate`" in text
    )

    # The whole document says that it is incomplete, and which steps would complete it.
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    (out / "evaluate").mkdir(parents=True)
    (out / "evaluate" / "metrics.json").write_text(json.dumps({**ev, "command": "python evaluate.py"}))
    (out / "runs.json").write_text(
        json.dumps({"evaluate": {"command": "python evaluate.py", "wall_s": 60.0, "machine": "test cpu", "finished": "2026-12-18 08:50:00"}})
    )
    head = write(out, doc).split("\n## ")[0]
    assert (
        "**Incomplete:** no run of data, data_jitter, data_real, data_real_gap, data_mixed, data_mixed_tiles_gap, flight, " in head
        and "`python -m xview.results run --only data data_jitter data_real " in head
    )
    named = head.split("**Incomplete:** no run of ")[1].split(" here or")[0].split(", ")
    assert "evaluate_paper" in named and "evaluate" not in named  # evaluate ran here
    # The command it gives runs: a sweep's rows (sweep_search_val_00 …) are named by their sweep's step, which --only takes.
    from xview.results.plan import STEPS

    assert "sweep_search_val_00" in named
    command = head.split("`python -m xview.results run --only ")[1].split("`")[0].split()
    assert set(command) <= set(STEPS) and "sweep_search_val" in command and len(command) == len(set(command))

    # A fit whose role's recipe has moved to other data since is named, with the step that refits it.
    runs = json.loads((out / "runs.json").read_text())
    runs["train_paper_camera_hybrid"] = {**runs["evaluate"], "command": "python train.py experiment=cpu_paper_camera_hybrid dataset=mixed"}
    runs["train_scene"] = {**runs["evaluate"], "command": "python train.py experiment=cpu_scene dataset=mixed"}
    (out / "runs.json").write_text(json.dumps(runs))
    head = write(out, doc).split("\n## ")[0]
    assert (
        "**Old training data:** train_paper_camera_hybrid (`dataset=mixed`, now `mixed_tiles_gap`) trained on other data than their recipes' "
        "now (rerun: `python -m xview.results run --only train_paper_camera_hybrid`)." in head
    )
    assert "train_scene (" not in head  # the scene's recipe still trains on mixed


def test_the_search_flight_says_its_q_and_view_from_its_own_summary(tmp_path: Path):
    """The search's text and Table II's header take Q and the network view from the run's summary, not from the preset."""
    from xview.fusion.table import process_noise_label, table_ii_markdown

    assert process_noise_label(0.01) is None and process_noise_label([0.01] * 6) is None and process_noise_label(None) is None
    assert process_noise_label([0.1, 0.1, 0.01, 0.01, 0.01, 0.01]) == "diag(0.1, 0.1, 0.01, 0.01, 0.01, 0.01)"
    assert process_noise_label([[0.1, 0.05, 0, 0, 0, 0], [0.05, 0.1, 0, 0, 0, 0], *[[0] * 6] * 4]) == "a full 6 x 6 matrix"
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    results = {
        v: {"position_rmse_m": m, "position_rmse_pct": m / 24.93, "heading_rmse_deg": 1.0, "tilt_rmse_deg": 1.0} for v, m in (("vo", 10.0), ("vo_hybrid", 6.0))
    }
    base = {
        "city": "detroit",
        "frames": 4000,
        "length_m": 2493.0,
        "k": 9,
        "vo_lost_frames": 0,
        "results": results,
        "crops": "map",
        "ring_m": [10.0, 20.0],
        "components": ["x", "y", "z"],
    }
    runs = {
        "flight_search": {
            "process_noise": [0.1, 0.1, 0.01, 0.01, 0.01, 0.01],
            "view_interpolation": "linear",
            "keep_look_offset": True,
            "oracle_look_point_m": 6.395,
            "surface_height_m": "dsm",
            "surface_window_m": 60.0,
        },
        "flight_search_val": {"process_noise": 0.01, "view_interpolation": "area", "city": "boston"},
    }
    for folder, extra in runs.items():
        (out / folder).mkdir(parents=True)
        (out / folder / "table_ii.json").write_text(json.dumps({"command": f"python simulate_flight.py ({folder})", **base, **extra}))
    text = write(out, doc) + linked_pages(doc)
    assert "`fusion.components=[x,y,z]`; Q = diag(0.1, 0.1, 0.01, 0.01, 0.01, 0.01) a frame, against the paper's 0.01" in text
    assert "through bilinear samples at their own resolution (`geoloc.view_interpolation=linear`)" in text
    header = lambda folder: table_ii_markdown(json.loads((out / folder / "table_ii.json").read_text())).splitlines()[0]  # noqa: E731
    assert "Q = diag(0.1, 0.1, 0.01" in header("flight_search") and "brought down by `linear` interpolation" in header("flight_search")
    assert "Q =" not in header("flight_search_val") and "interpolation" not in header("flight_search_val")  # the paper's Q and the default view go unsaid
    assert "(`fusion.keep_look_offset=true`)" in text and "its altitude moving the tilt" in header("flight_search")
    assert "moving the tilt" not in header("flight_search_val")
    assert "(`geoloc.surface_height_m=dsm`" in text and "on the surfaces of the true height map above the ground" in header("flight_search")
    assert "surfaces" not in header("flight_search_val")  # flat ground goes unsaid
    assert (
        "the oracle measures what the search measures: the look point" in text
        and "(6.4 m on val, `oracle.look_point_m`), and the altitude with its Table I error; its heading and tilt left out" in text
    )  # Detroit's run has it
    assert "the oracle, which has no look point" not in text  # the text follows the search summary (Detroit's first), not a fixed sentence


def test_the_pipeline_trains_the_cpu_recipes_on_another_dataset_and_never_mixes_two(tmp_path: Path):
    """``run --dataset cpu_film``: the cpu_ recipes with ``dataset=cpu_film``; a partial rerun on another dataset than the record's is refused."""
    import pytest
    from hydra import compose, initialize_config_dir

    from xview.results.plan import ROOT, dataset_of, train_args
    from xview.results.runner import check_one_dataset

    assert train_args("camera_hybrid", "", "cpu") == [
        "train.py",
        "experiment=cpu_camera_hybrid",
        "dataset=mixed_tiles_gap",
    ]  # the cpu_ and paper_ recipes: their role's mixed data (the hybrids': the gap on the tiles' views only)
    assert train_args("camera_hybrid", "paper_", "cpu") == ["train.py", "experiment=cpu_paper_camera_hybrid", "dataset=mixed_tiles_gap"]
    assert train_args("scene", "paper_", "cpu_film") == ["train.py", "experiment=cpu_paper_scene", "dataset=mixed"]
    assert train_args("camera_hybrid", "procedural_", "cpu_film") == [
        "train.py",
        "experiment=cpu_procedural_camera_hybrid",
        "dataset=cpu_film",
    ]  # the procedural dataset
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=train_args("camera_hybrid", "procedural_", "cpu")[1:])
        mixed = compose("train", overrides=train_args("camera_hybrid", "", "cpu_film")[1:])
    assert cfg.dataset.name == "cpu" and cfg.model._target_.endswith("CameraPolarHybrid")  # the command line's dataset wins over the recipe's
    assert mixed.dataset.name == "mixed_tiles_gap" and mixed.data.batch_size == cfg.data.batch_size  # the procedural recipe on the mixed data
    assert mixed.dataset.appearance_worlds == "orthophotos" and mixed.dataset.appearance.haze == [0.0, 0.3]
    for command, dataset in (
        ("python train.py experiment=cpu_scene hydra.run.dir=x", "cpu"),
        ("python -m xview.sim.generate dataset=cpu_film_jitter25", "cpu_film"),
        ("python evaluate.py dataset=cpu_film jitter_data_dir=data/cpu_film_jitter25", "cpu_film"),
        ("python -m xview.sim.generate dataset=cpu", "cpu"),
        ("python train.py experiment=cpu_scene dataset=mixed", None),
        ("python -m xview.sim.generate dataset=real_gap", None),
    ):  # shared by every run
        assert dataset_of(command) == dataset, command

    recorded = {
        "data": {"command": "python -m xview.sim.generate dataset=cpu"},
        "train_camera_hybrid": {"command": "python train.py experiment=cpu_camera_hybrid"},
        "evaluate": {"command": "python evaluate.py dataset=cpu"},
    }
    with pytest.raises(
        SystemExit, match=r"record's data, train_camera_hybrid ran on dataset cpu.*run --dataset cpu_film`, which resumes\) \(nothing was run\)"
    ):
        check_one_dataset("cpu_film", {"evaluate"}, recorded)
    check_one_dataset("cpu_film", None, recorded)  # the whole pipeline replaces every step
    check_one_dataset("cpu_film", {"data", "train_camera_hybrid", "evaluate"}, recorded)  # ... and so does a rerun of all the others
    recorded["sweep_search_val_03"] = {"command": "python simulate_flight.py dataset=cpu flight_name=paper_val"}  # a sweep's row counts as its step
    with pytest.raises(SystemExit, match="record's sweep_search_val ran on dataset cpu, .*pass --dataset cpu to rerun"):
        check_one_dataset("cpu_film", {"data", "train_camera_hybrid", "evaluate"}, recorded)
    check_one_dataset("cpu_film", {"data", "train_camera_hybrid", "evaluate", "sweep_search_val"}, recorded)
    check_one_dataset("cpu", {"evaluate"}, recorded)  # the record's own dataset

    # Runs on another dataset on this machine: refused once, before anything runs (each step would be refused in its turn).
    from xview.results.runner import run

    here = tmp_path / "here"
    here.mkdir()
    (here / "runs.json").write_text(json.dumps({"data": {"command": "python -m xview.sim.generate dataset=cpu"}}))
    with pytest.raises(SystemExit, match=r"here holds runs on dataset cpu, not cpu_film: move it aside .*\(nothing was run\)"):
        run("cpu_film", None, out=here, record=tmp_path / "here_record")
    assert not (tmp_path / "here_record").exists()


def test_run_defaults_to_the_records_dataset(tmp_path: Path):
    """``run`` without ``--dataset`` reruns on the committed record's dataset, so ``make results-run`` remakes the record a clone holds."""
    from xview.results.plan import DEFAULT_DATASET
    from xview.results.record import default_dataset

    record = tmp_path / "record"
    assert default_dataset(record) == DEFAULT_DATASET  # no record: cpu_film
    record.mkdir()
    (record / "runs.json").write_text(json.dumps({"train_scene": {"command": "python train.py experiment=cpu_scene dataset=cpu_film"}}))
    assert default_dataset(record) == DEFAULT_DATASET  # no data step: nothing says which dataset the record is
    (record / "runs.json").write_text(json.dumps({"data": {"command": "python -m xview.sim.generate dataset=cpu"}}))
    assert default_dataset(record) == "cpu"
    (record / "runs.json").write_text(json.dumps({"data": {"command": "python -m xview.sim.generate"}}))
    assert default_dataset(record) == "cpu"  # the recipes' own

    # An interrupted whole rerun leaves both in the record: RESULTS.md says so, and flags the steps to rerun.
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    out.mkdir()
    when = {"wall_s": 60.0, "machine": "test cpu", "finished": "2026-12-18 08:50:00"}
    (out / "runs.json").write_text(
        json.dumps(
            {
                "data": {**when, "command": "python -m xview.sim.generate dataset=cpu_film"},
                "train_camera_hybrid": {**when, "command": "python train.py experiment=cpu_camera_hybrid"},
            }
        )
    )
    text = write(out, doc, record=tmp_path / "no_record") + linked_pages(doc)
    assert "**Mixed datasets:** train_camera_hybrid ran on another dataset than the data step's (cpu_film)" in text
    assert "same data (mixed; the hybrids: mixed_tiles_gap), each fit ≤ 30 min (wall times: the Runs page), evaluated on cpu_film" in text
    assert (
        "| train_camera_hybrid | `python train.py experiment=cpu_camera_hybrid` | 1.0 min | test cpu | — | "
        "2026-12-18 08:50:00 **(on dataset cpu, not cpu_film: rerun it)** |" in text
    )


def test_the_search_floors_its_altitude_at_the_centred_val_errors_and_its_sweep_keeps_the_jitter_row(tmp_path: Path, monkeypatch):
    """The search's flights and sweeps take M's floors from the hybrid's centred val errors (its crops lie a few metres from
    the look point); the nearest-crops and map flights, and the sweep's marked row, from its 25 m-jitter val errors."""
    import xview.results.runner as R  # where run() reads preflight and Runner
    from xview.fusion.correctors import floor_overrides
    from xview.results.plan import JITTER_FLOORS, ROLES, SEARCH_SWEEP, regression_floors, search_floors
    from xview.results.sections import _altitude_floor_clause

    out = tmp_path / "outputs"
    for role in ROLES:
        (out / f"train_{role}").mkdir(parents=True)
        (out / f"train_{role}" / "best.ckpt").write_bytes(b"")
        (out / f"train_{role}" / "metrics.json").write_text(json.dumps({"best_ckpt": str(out / f"train_{role}" / "best.ckpt")}))
    split = lambda h, z: {**_camera(h, z, 4.0, 3.0), "look_point_m_mean": 6.0}  # noqa: E731
    (out / "evaluate").mkdir()
    (out / "evaluate" / "metrics.json").write_text(
        json.dumps({"camera": {"hybrid": {"val": split(13.0, 9.0), "val_jitter": split(20.0, 13.0)}, "regression": {"val": split(19.0, 13.0)}}})
    )
    ran: dict[str, list[str]] = {}
    monkeypatch.setattr(R, "preflight", lambda *a, **k: None)
    monkeypatch.setattr(R.Runner, "step", lambda self, name, args, done: ran.__setitem__(name, args))
    R.run("cpu_film", {"simulate_map", "simulate_search", "sweep_search_val"}, out=out, record=tmp_path / "record")
    centred, jitter = search_floors(out / "evaluate" / "metrics.json"), floor_overrides(out / "evaluate" / "metrics.json")
    assert centred == floor_overrides(out / "evaluate" / "metrics.json", split="val") and centred != jitter
    assert centred[0] in ran["simulate_search"] and jitter[0] not in ran["simulate_search"]
    assert jitter[0] in ran["simulate_map"] and centred[0] not in ran["simulate_map"]
    # The regression network's M is floored at its own centred val errors on the search's flights (the sweep runs the hybrid alone).
    (own,) = regression_floors(out / "evaluate" / "metrics.json")
    assert own == "geoloc.network_min_variance={regression:" + floor_overrides(out / "evaluate" / "metrics.json", "regression", "val")[0].split("=", 1)[1] + "}"
    assert own in ran["simulate_search"] and own not in ran["simulate_map"] and own not in ran["sweep_search_val_00"]
    (tmp_path / "no_regression.json").write_text(json.dumps({"camera": {"hybrid": {"val": split(13.0, 9.0)}}}))
    assert regression_floors(tmp_path / "no_regression.json") == []  # no regression network evaluated: the shared floors
    marked = next(i for i, (_, extra) in enumerate(SEARCH_SWEEP) if JITTER_FLOORS in extra)
    for i in range(len(SEARCH_SWEEP)):
        args = ran[f"sweep_search_val_{i:02d}"]
        assert JITTER_FLOORS not in args
        assert (jitter if i == marked else centred)[0] in args, i

    # RESULTS.md: the marked row's keys say what it changes; the search's text says which errors floor its altitude.
    res = {"position_rmse_m": 7.0, "position_rmse_pct": 0.3, "horizontal_rmse_m": 4.0, "vertical_rmse_m": 5.0, "heading_rmse_deg": 2.0, "tilt_rmse_deg": 1.0}
    shown = tmp_path / "shown"
    (shown / "sweep_search_val" / f"{marked:02d}").mkdir(parents=True)
    (shown / "sweep_search_val" / f"{marked:02d}" / "table_ii.json").write_text(
        json.dumps({"city": "boston", "results": {"vo": res, "vo_hybrid": res}, "stats": {"vo_hybrid": {}}})
    )
    text = write(shown, tmp_path / "RESULTS.md", record=tmp_path / "no_record") + linked_pages(tmp_path / "RESULTS.md")
    assert f"| {SEARCH_SWEEP[marked][0]} | `geoloc.min_variance` of the 25 m-jitter val errors |" in text
    ev = json.loads((out / "evaluate" / "metrics.json").read_text())
    for floors, named in ((centred, "the hybrid's centred val errors"), (jitter, "the hybrid's 25 m-jitter val errors")):
        variances = json.loads(floors[0].split("=", 1)[1])
        assert (
            _altitude_floor_clause({"min_variance": variances}, ev)
            == f"M never claims the altitude better than σ = {variances[2] ** 0.5:.1f} m (`geoloc.min_variance`, {named}). "
        )
    assert (
        _altitude_floor_clause({"min_variance": [1.0, 1.0, 4.0, 1.0, 1.0]}, ev) == "M never claims the altitude better than σ = 2.0 m (`geoloc.min_variance`). "
    )  # neither split's
    assert _altitude_floor_clause({"min_variance": [1.0, 1.0, 4.0, 1.0, 1.0], "network_min_variance": {"regression": [1.0, 1.0, 9.0, 1.0, 1.0]}}, ev) == (
        "M never claims the altitude better than σ = 2.0 m (`geoloc.min_variance`; the regression's σ = 3.0 m, its own, `geoloc.network_min_variance`). "
    )
    assert _altitude_floor_clause({}, ev) == ""


def test_the_timed_flights_fly_their_steps_alone_after_every_other_step(tmp_path: Path, monkeypatch):
    """The real-time factor's steps (``time_<step>``): each drift test flight's own command, VO + hybrid alone and its VO run
    again, into its own folder; ``run`` runs them after the other flights, one at a time whatever ``--jobs`` says."""
    from hydra import compose, initialize_config_dir

    import xview.results.runner as R
    from xview.results.plan import DRIFT_STEPS, FLIGHTS, ROLES, ROOT, SUMMARIES, TIMED, TIMED_OVERRIDES, is_validation

    assert set(TIMED.values()) == {n for n in DRIFT_STEPS if not is_validation(n)} and "simulate_kidnapped" in TIMED.values()
    out = tmp_path / "outputs"
    for role in ROLES:
        (out / f"train_{role}").mkdir(parents=True)
        (out / f"train_{role}" / "best.ckpt").write_bytes(b"")
        (out / f"train_{role}" / "metrics.json").write_text(json.dumps({"best_ckpt": str(out / f"train_{role}" / "best.ckpt")}))
    (out / "evaluate").mkdir()
    split = {**_camera(13.0, 9.0, 4.0, 3.0), "look_point_m_mean": 6.0}
    (out / "evaluate" / "metrics.json").write_text(json.dumps({"camera": {"hybrid": {"val": split, "val_jitter": split}}}))
    calls: list[tuple[list[str], int]] = []
    ran: dict[str, list[str]] = {}

    def steps(self, todo, jobs=1):
        calls.append(([name for name, _, _ in todo], jobs))
        ran.update({name: args for name, args, _ in todo})

    monkeypatch.setattr(R, "preflight", lambda *a, **k: None)
    monkeypatch.setattr(R.Runner, "steps", steps)
    R.run("cpu_film", {"simulate_kidnapped", "time_simulate_kidnapped"}, out=out, record=tmp_path / "record", jobs=2)
    assert calls == [(["simulate_kidnapped"], 2), (["time_simulate_kidnapped"], 1)]
    base, timed = ran["simulate_kidnapped"], ran["time_simulate_kidnapped"]
    assert timed == [*base[:-1], *TIMED_OVERRIDES, f"hydra.run.dir={out / 'time_flight_kidnapped'}"]
    assert base[-1] == f"hydra.run.dir={out / FLIGHTS['simulate_kidnapped'][0]}"
    assert SUMMARIES["time_simulate_kidnapped"] == "time_flight_kidnapped/table_ii.json"
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("flight", overrides=[*FLIGHTS["simulate_kidnapped"][1], *TIMED_OVERRIDES])
    assert list(cfg.variants) == ["vo_hybrid"] and cfg.vo.cache is False


def test_every_row_of_the_search_sweep_is_a_valid_flight_config():
    """Each SEARCH_SWEEP row composed with conf/correction/search.yaml through Hydra: its fusion keys and its look-point
    surface agree (e.g. a row with the network's own look point, or the camera position, says flat ground), so that
    no row of ``run --only sweep_search_val*`` fails after its VO has run."""
    from hydra import compose, initialize_config_dir

    from xview.fusion.filter import fusion_settings
    from xview.fusion.simulate import check_surface, correction_settings
    from xview.results.plan import JITTER_FLOORS, ROOT, SEARCH_SWEEP

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for _label, extra in SEARCH_SWEEP:
            cfg = compose("flight", overrides=["correction=search", *[e for e in extra if e != JITTER_FLOORS]])
            geoloc, fusion = (dict(cfg[k]) for k in ("geoloc", "fusion"))
            settings = fusion_settings(fusion)
            check_surface(correction_settings(geoloc, settings), settings, ["vo", "vo_hybrid"])


def test_every_drift_step_of_the_plan_is_a_valid_flight_config():
    """Each correction=robust / robust_drift step of the plan composed through Hydra: its fusion keys check, and its
    look-point surface agrees with what its filter takes (robust_drift takes the camera position: flat ground)."""
    from hydra import compose, initialize_config_dir

    from xview.fusion.filter import fusion_settings
    from xview.fusion.simulate import check_surface, correction_settings
    from xview.results.plan import DRIFT_STEPS, FLIGHTS, ROOT

    assert {"simulate_weak", "simulate_weak_val_drift", "simulate_robust"} <= set(DRIFT_STEPS)
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for step in DRIFT_STEPS:
            cfg = compose("flight", overrides=list(FLIGHTS[step][1]))
            geoloc, fusion = (dict(cfg[k]) for k in ("geoloc", "fusion"))
            settings = fusion_settings(fusion)
            check_surface(correction_settings(geoloc, settings), settings, ["vo", "vo_hybrid"])
            if "correction=robust_drift" in FLIGHTS[step][1]:
                assert settings.position == "camera" and settings.travel_jacobian and settings.adaptive_bias


def test_the_flights_run_side_by_side_with_the_cores_shared_and_a_failure_stops_the_rest(tmp_path: Path):
    """``run --jobs 2``: flight steps overlap, each with its share of the threads and its output in logs/; every step is
    checked before any runs; after a failure nothing new starts and the failure names its log; a resumed generation says so."""
    import os

    import pytest

    from xview.results.record import _wall_text
    from xview.results.runner import THREAD_VARS, Runner, run

    out, record = tmp_path / "out", tmp_path / "record"

    def writes(done: Path, wait_for: Path | None = None) -> list[str]:  # a step: wait for the other's file (if any), then write the threads it was given
        wait = (
            f"import time; t = time.time()\nwhile not pathlib.Path({str(wait_for)!r}).exists() and time.time() - t < 30: time.sleep(0.05)\n" if wait_for else ""
        )
        code = (
            f"import os, pathlib\n{wait}done = pathlib.Path({str(done)!r}); done.parent.mkdir(parents=True, exist_ok=True)\n"
            "done.write_text(os.environ.get('OMP_NUM_THREADS', ''))"
        )
        return ["-c", code]

    a, b = out / "a" / "table_ii.json", out / "b" / "table_ii.json"
    runner = Runner(out, record)
    runner.steps([("a", writes(a, wait_for=b), a), ("b", writes(b), b)], jobs=2)  # a waits for b: in order, a would wait out its 30 s
    threads = max(1, (os.cpu_count() or 1) // 2)
    assert a.read_text() == b.read_text() == str(threads)
    runs = json.loads((out / "runs.json").read_text())
    assert runs["a"]["threads"] == threads and runs["a"]["wall_s"] < 25 and "resumed" not in runs["a"]
    assert set(json.loads((record / "runs.json").read_text())) == {"a", "b"}
    assert (out / "logs" / "a.log").exists()
    assert _wall_text(runs["a"]).endswith("beside other flights: `--jobs`)")
    assert set(THREAD_VARS) >= {"OMP_NUM_THREADS", "OPENCV_FOR_THREADS_NUM"}

    # Done steps are skipped; one made by another command is refused before any step runs.
    c = out / "c" / "table_ii.json"
    with pytest.raises(SystemExit, match=r"step a: its outputs .* were made by another command"):
        Runner(out, record).steps([("c", writes(c), c), ("a", ["-c", "pass"], a)], jobs=2)
    assert not c.exists()

    # A failure: the step beside it finishes and is recorded, no later step starts, and the failure names its log.
    d, e, f = (out / n / "table_ii.json" for n in "def")
    slow = ["-c", f"import time, pathlib; time.sleep(2); p = pathlib.Path({str(d)!r}); p.parent.mkdir(); p.write_text('{{}}')"]
    with pytest.raises(SystemExit, match=r"step boom failed with status 3; .*its output: .*logs/boom\.log"):
        Runner(out, record).steps(
            [
                ("boom", ["-c", "import sys; print('boom'); sys.exit(3)"], out / "boom" / "table_ii.json"),
                ("d", slow, d),
                ("e", writes(e), e),
                ("f", writes(f), f),
            ],
            jobs=2,
        )
    assert (out / "logs" / "boom.log").read_text().strip() == "boom"
    runs = json.loads((out / "runs.json").read_text())
    assert "d" in runs and d.exists() and "boom" not in runs
    assert not e.exists() and not f.exists()
    with pytest.raises(SystemExit, match="--jobs 0: give 1 or more"):
        run("cpu", None, out=out, record=record, jobs=0)

    # A data step whose folder held earlier work: its time is this run's part only, and the Runs table says so.
    data = tmp_path / "data" / "manifest.json"
    data.parent.mkdir()
    (data.parent / "part").write_text("")
    runner = Runner(out, record)
    runner.step("data", ["-c", f"import pathlib; pathlib.Path({str(data)!r}).write_text('')"], data)
    assert runner.runs["data"]["resumed"] is True and "threads" not in runner.runs["data"]
    assert _wall_text(runner.runs["data"]).endswith("(resumed: the earlier part of the generation not timed)")
    fresh = tmp_path / "fresh"
    runner = Runner(fresh, tmp_path / "fresh_record")  # a generation from nothing: timed in full
    runner.step(
        "data",
        ["-c", f"import pathlib; p = pathlib.Path({str(fresh / 'd' / 'manifest.json')!r}); p.parent.mkdir(); p.write_text('{{}}')"],
        fresh / "d" / "manifest.json",
    )
    assert "resumed" not in runner.runs["data"] and _wall_text(runner.runs["data"]).endswith(" min")
    from xview.results.plan import DATA_STEPS, data_done

    # A generation interrupted after it wrote its metadata (complete: false) is not done, though its step has an entry.
    meta = fresh / "d" / "manifest.json"
    meta.write_text(json.dumps({"complete": False}))
    assert not runner.done("data", ["-c", "pass"], meta)
    meta.write_text(json.dumps({"complete": True}))
    assert runner.done("data", ["-c", f"import pathlib; p = pathlib.Path({str(meta)!r}); p.parent.mkdir(); p.write_text('{{}}')"], meta)
    flight = fresh / "flights" / "paper"
    flight.mkdir(parents=True)
    (flight / "satmap.json").write_text("{}")  # the map is written before the trajectory and the database
    (flight / "flight.json").write_text(json.dumps({"complete": False}))
    runner.runs["flight"] = {"command": "python -c pass"}
    marker = data_done(tmp_path, "fresh")["flight"]
    assert marker == flight / "flight.json"  # the flight's own metadata marks it, not its map
    assert not runner.done("flight", ["-c", "pass"], marker)
    (flight / "flight.json").write_text(json.dumps({"complete": True}))
    assert runner.done("flight", ["-c", "pass"], marker)

    assert set(DATA_STEPS) == set(data_done(tmp_path, "cpu"))  # the steps flagged as resumed are exactly the generations
    from xview.results.targets import issue8_rows, targets_table

    resumed = {"flight": {"command": "python -m xview.sim.flight dataset=cpu flight=paper", "wall_s": 5.0, "resumed": True}}
    assert "flight=paper ≤ 10 min | 0.1 min (resumed: the earlier part of the generation not timed) | — |" in targets_table(
        "T", issue8_rows(None, resumed)
    )  # not met by a resume


def test_table_ii_targets_show_each_comparison_as_it_is_and_a_missing_variant_as_not_run():
    """The ordering's figures: ≥ where a comparison holds, < where it fails; a flight without a variant: not measured, named."""
    from xview.results.sections import _oracle_share_clause
    from xview.results.targets import issue7_rows, table_ii_targets, targets_table

    res = lambda **m: {"results": {k: {"position_rmse_m": v} for k, v in m.items()}}  # noqa: E731
    rows = table_ii_targets(res(vo=11.78, vo_scene=11.46, vo_regression=11.83, vo_hybrid=7.75, vo_oracle=6.96), "T")
    assert rows[0] == ("T: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid", "11.78 ≥ 11.46 < 11.83 ≥ 7.75", False)
    assert rows[1] == ("T: VO+hybrid ≤ 0.5 × VO", "7.75 vs 5.89", False)
    assert rows[2][2] is False and rows[2][1] == "6.96 vs 11.78"
    assert table_ii_targets(res(vo=10.0, vo_hybrid=4.0), "T")[0] == (
        "T: position RMSE VO ≥ VO+scene ≥ VO+regression ≥ VO+hybrid",
        "not run: vo_scene, vo_regression",
        None,
    )
    assert table_ii_targets(None, "T") == []
    assert _oracle_share_clause(res(vo=280.0, vo_oracle=129.0)) == ": even the oracle keeps 46 % of the VO's position RMSE (129.0 against 280.0 m)"
    assert _oracle_share_clause(res(vo=280.0)) == ""
    # The paper_ fits are held to the same 30 min as the cpu_ ones (the ablation's same budget).
    runs = {"train_paper_scene": {"wall_s": 1900.0}, "train_scene": {"wall_s": 900.0}}
    text = targets_table("T", issue7_rows(None, None, runs))
    assert (
        "| train_paper_scene: python train.py ≤ 30 min | 31.7 min | **missed** |" in text
        and "| train_scene: python train.py ≤ 30 min | 15.0 min | met |" in text
    )


def test_the_real_tiles_get_their_section_with_the_procedural_only_row_open_water_and_their_targets(tmp_path: Path):
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"
    (out / "evaluate").mkdir(parents=True)
    (out / "evaluate_procedural").mkdir()
    sets = {k: {"data_dir": "d", "split": k.rsplit("_", 1)[-1]} for k in ("val", "test", "real_gap_val", "real_gap_test")}
    hybrid = {
        "model": "CameraPolarHybrid",
        "test": _camera(13, 12, 2.5, 3.3),
        "real_gap_test": _camera(15, 7, 6, 8),
        "real_gap_test/land": _camera(14, 7, 4, 8),
        "real_gap_test/water": _camera(40, 11, 70, 12),
    }
    matched = {"model": "CameraPolarHybrid + SIFT", "real_gap_test": {**_camera(3, 1, 5, 3), "matcher_rate": 0.9}}
    ev = {
        "command": "python evaluate.py", "sets": sets, "subset_counts": {"real_gap_test/land": 285, "real_gap_test/water": 15},
        "camera": {"hybrid": hybrid, "hybrid + matcher": matched},
        "reference": {"chance": {"real_gap_test": _camera(34, 12, 90, 7.7), "real_gap_test/land": _camera(34, 12, 90, 7.7),
                                 "real_gap_test/water": _camera(33, 11, 88, 8)},
                      "classical": {"real_gap_test": {**_camera(2, 0.5, 6, 2), "success_rate": 0.97}}},
        "scene": {"real_gap_test": {"auroc": 0.93, "recall@1": 0.2, "recall@5": 0.5, "recall@10": 0.6}}, "scene_model": "ScenePolar",
        "scene_reference": {"chance": {"real_gap_test": {"auroc": 0.5, "recall@1": 0.01, "recall@5": 0.05, "recall@10": 0.1}}},
    }  # fmt: skip
    (out / "evaluate" / "metrics.json").write_text(json.dumps(ev))
    (out / "evaluate_procedural" / "metrics.json").write_text(
        json.dumps({"camera": {"hybrid": {"model": "CameraPolarHybrid", "test": _camera(12, 11, 2.4, 3.1), "real_gap_test": _camera(31, 22, 41, 8)}}})
    )
    text = write(out, doc) + linked_pages(doc)
    real = text.split("## Real imagery\n")[1].split("\n## Ablation")[0]
    assert "| hybrid, procedural only (CameraPolarHybrid), real tiles with the appearance gap, test | 31.00 (31.00)" in real
    assert (
        "| hybrid + matcher (CameraPolarHybrid + SIFT), real tiles with the appearance gap, test | 3.00 (3.00) | 1.00 (1.00)" in real
        and "matcher's pose for 90 %" in real
    )
    assert "over open water (15 pairs)" not in real  # the whole splits here; over land and over open water on the real tiles' page
    water = (doc.parent / "results" / "real.md").read_text()
    assert "real tiles with the appearance gap, test, over open water (15 pairs) | 33.00" in water and "over land (285 pairs)" in water
    assert "| scene (ScenePolar), real tiles with the appearance gap, test | 0.930 | 20.0 % |" in real
    assert "| camera hybrid | procedural only (`cpu_procedural_camera_hybrid`) | CameraPolarHybrid | — | 12.0 / 11.0 / 2.4 / 3.1 | — |" in text
    targets = text.split("## Targets (issue 31, real imagery)")[1]
    assert "| real test tiles, with the gap: hybrid heading ≤ 10° | 6.00° | met |" in targets
    assert "hybrid horizontal ≤ 0.5 × chance (34.00 m) | 15.00 m | met |" in targets and "hybrid vertical ≤ 0.7 × chance (12.00 m) | 7.00 m | met |" in targets
    assert "hybrid + matcher heading deg ≤ the better of hybrid and matcher (6.00) | 5.00 | met |" in targets
    assert "hybrid + matcher horizontal m ≤ the better of hybrid and matcher (2.00) | 3.00 | **missed** |" in targets
    assert "scene ROC-AUC ≥ 0.9 | 0.930 | met |" in targets and "scene Recall@1 ≥ 10 × chance (1.00 %) | 20.0 % | met |" in targets
    assert "procedural test: hybrid vertical m ≤ 1.2 × 11.43 (before the real tiles) | 12.00 | met |" in targets
    assert "procedural test: hybrid tilt deg ≤ 1.2 × 3.12 (before the real tiles) | 3.30 | met |" in targets


def test_the_readme_headline_is_written_between_its_markers_from_the_record(tmp_path: Path):
    from xview.results.sections import HEADLINE

    out, doc, readme = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md", tmp_path / "README.md"
    (out / "evaluate").mkdir(parents=True)
    (out / "flight_search").mkdir()
    readme.write_text(f"# xview\n\n{HEADLINE[0]}\nold\n{HEADLINE[1]}\n\nmore\n")
    ev = {
        "command": "python evaluate.py",
        "camera": {"hybrid": {"model": "CameraPolarHybrid", "test": _camera(12, 11, 2.4, 3.1)}},
        "reference": {"chance": {"test": _camera(64.4, 24.3, 91.5, 11.3)}},
        "scene": {"test": {"auroc": 0.99, "recall@1": 0.95}},
    }
    (out / "evaluate" / "metrics.json").write_text(json.dumps(ev))
    flight = {
        "command": "python simulate_flight.py",
        "city": "detroit",
        "frames": 4000,
        "length_m": 2500.0,
        "k": 9,
        "vo_lost_frames": 0,
        "results": {
            v: {"position_rmse_m": m, "position_rmse_pct": m / 25, "heading_rmse_deg": 1.0, "tilt_rmse_deg": 1.0} for v, m in (("vo", 11.8), ("vo_hybrid", 5.6))
        },
    }
    (out / "flight_search" / "table_ii.json").write_text(json.dumps(flight))
    write(out, doc, readme=readme)
    text = readme.read_text()
    assert text.startswith("# xview\n\n") and text.endswith(f"{HEADLINE[1]}\n\nmore\n") and "old" not in text
    assert "| Table I, hybrid, unseen cities | 12.0/11.0/2.4/3.1 | 33.9/16.1/31.7/6.3 | 64.4/24.3/91.5/11.3 | — |" in text
    assert "| Table II, Detroit: VO + hybrid (VO alone), RMSE | 5.6 m (11.8 m) | 36.0 m (141.8 m) | VO alone | |" in text
    assert "| scene network, unseen cities (ROC-AUC, R@1) | 0.990, 95.0 % | histograms only | — | |" in text
    assert all(len(line) <= 120 for line in text.splitlines())  # README's lines, the headline's too


def test_the_drift_flights_get_their_table_and_issue_32s_targets(tmp_path: Path):
    out, doc = tmp_path / "outputs", tmp_path / "docs" / "RESULTS.md"

    def flight(folder: str, rmse: dict, vo_wall_s: float = 40.0, **extra) -> None:
        (out / folder).mkdir(parents=True)
        results = {
            v: {
                "position_rmse_m": m,
                "position_rmse_pct": m / 25,
                "horizontal_rmse_m": m * 0.8,
                "vertical_rmse_m": m * 0.6,
                "heading_rmse_deg": 1.0,
                "tilt_rmse_deg": 1.0,
                "first_minute_rmse_m": 5.0,
                "last_minute_rmse_m": 6.0,
                **extra.get(v, {}),
            }
            for v, m in rmse.items()
        }
        summary = {
            "command": "python simulate_flight.py",
            "city": "detroit",
            "frames": 4000,
            "length_m": 2500.0,
            "duration_s": 200.0,
            "k": 9,
            "vo_lost_frames": 0,
            "vo_wall_s": vo_wall_s,
            "results": results,
            "stats": {"vo_hybrid": {"wall_s": 50.0}},
        }
        (out / folder / "table_ii.json").write_text(json.dumps(summary))

    all5 = lambda vo, h: {"vo": vo, "vo_scene": vo * 0.9, "vo_regression": vo * 0.5, "vo_hybrid": h, "vo_oracle": h * 0.5}  # noqa: E731
    flight("flight_realistic", all5(40.0, 10.0))
    flight("flight_weak", all5(280.0, 60.0))
    flight(
        "flight_kidnapped",
        all5(300.0, 8.0),
        vo_hybrid={"relocalized_s": 1.0, "after_horizontal_rmse_m": 7.5, "after_horizontal_max_m": 20.0, "relocalizations": 1},
    )
    flight("flight_robust", all5(12.0, 5.5))
    flight("time_flight_kidnapped", {"vo_hybrid": 8.0}, vo_wall_s=60.0)  # its timed step, alone: 200 / (60 + 50) s
    text = write(out, doc) + linked_pages(doc)
    table = text.split("## Table II where drift matters")[1].split("\n## ")[0]
    label = "the realistic camera (`flight=realistic`, the VO's focal length 1 % off, its frames undistorted by the lens's calibration)"
    assert f"| {label} | 2.5 | 40.00 (32.00 / 24.00) |" in table and "| 0.25 | — |" in table
    assert "| a kidnapped start (300 m off, no heading) | 2.5 |" in table and "at 1 s, then 7.5 m |" in table
    assert "| the long flight (`flight=long`, 15 min) | not run: `python -m xview.results run --only simulate_long` |" in table
    assert "| a kidnapped start (300 m off, no heading) | 200 | 60.0 | 50.0 (0, 0) | 0 ms | **1.82×** |" in table  # its timed step's
    assert "| the clean paper flight | not run: `python -m xview.results run --only time_simulate_robust` |" in table
    targets = text.split("## Targets (issue 32, drift)")[1]
    oracle = "the oracle, the truth with Table I's errors, 0.12 × VO"
    assert f"| realistic camera: VO + hybrid ≤ 0.3 × VO (the VO drifts 1.6 %; {oracle}) | 10.00 vs 12.00 | met |" in targets
    assert (
        "| weak VO, Detroit (11.2 % drift): VO + hybrid ≤ 0.3 × VO | 60.00 vs 84.00 | met |" in targets
        and "| weak VO, Detroit: the oracle ≤ 0.15 × VO | 30.00 vs 42.00 | met |" in targets
    )
    assert (
        "| kidnapped start, Detroit: re-localized within 30 s | 1 s | met |" in targets
        and "| kidnapped start, Detroit: horizontal error ≤ 25 m after (RMSE) | 7.50 m | met |" in targets
    )
    assert "| clean flight, Detroit, without the true height map: VO ≥ + scene ≥ + regression ≥ + hybrid | 12.00 ≥ 10.80 ≥ 6.00 ≥ 5.50 | met |" in targets
    assert "| clean flight, Detroit: VO + hybrid ≤ 0.5 × VO | 5.50 vs 6.00 | met |" in targets
    assert (
        "the clean paper flight: VO + hybrid at ≥ 2× real time (its fusion, corrections and re-localization included) | 2.22× (VO 40 s + fusion "
        "50 s for 200 s, its Table II run's: `time_simulate_robust` has not run) | met |"
    ) in targets
    assert (
        "a kidnapped start (300 m off, no heading): VO + hybrid at ≥ 2× real time (its fusion, corrections and re-localization included) | "
        "1.82× (VO 60 s + fusion 50 s for 200 s, alone) | **missed** |"
    ) in targets


def test_the_committed_results_pages_are_what_the_record_writes(tmp_path: Path):
    """`make results` on a fresh clone: docs/RESULTS.md, its linked pages and README's headline, rebuilt from the committed
    record alone (no outputs/), are the committed ones: every figure on them comes from the record."""
    import shutil

    from xview.results.sections import FLIGHTS_PAGE, REAL_PAGE, RUNS_PAGE, TARGETS_PAGE

    root = Path(__file__).resolve().parents[1]
    docs = tmp_path / "docs"
    (docs / "results").mkdir(parents=True)
    for png in (root / "docs" / "results").glob("*.png"):  # the plots committed beside the pages (their runs are not here)
        shutil.copy(png, docs / "results" / png.name)
    shutil.copy(root / "README.md", tmp_path / "README.md")
    text = write(tmp_path / "no_outputs", docs / "RESULTS.md", record=root / "docs" / "results" / "record", readme=tmp_path / "README.md")
    assert text == (root / "docs" / "RESULTS.md").read_text(), "docs/RESULTS.md is not what the record writes: run `make results`"
    for page in (FLIGHTS_PAGE, RUNS_PAGE, REAL_PAGE, TARGETS_PAGE):
        assert (docs / "results" / page).read_text() == (root / "docs" / "results" / page).read_text(), page
    assert (tmp_path / "README.md").read_text() == (root / "README.md").read_text(), "README's headline: run `make results`"
    assert len(text.encode()) <= 30_000  # the main page reads in a minute; the long sections are on the linked pages


def test_the_main_page_is_its_template_with_the_sections_in_place():
    """xview/results/page.md: fixed lines kept, each $name line replaced by its section (an empty one leaves nothing);
    a section the template does not place, or a $name no section fills, is an error."""
    from xview.results.page import from_template

    template = "# Title\n\n$one\n$two\ntail"
    assert from_template(template, {"one": ["a", "b"], "two": []}) == ["# Title", "", "a", "b", "tail"]
    with pytest.raises(KeyError, match=r"places no \$two"):
        from_template("$one", {"one": [], "two": ["x"]})
    with pytest.raises(KeyError, match=r"\$three is no section"):
        from_template("$one\n$three", {"one": []})


def test_the_robust_steps_take_the_hybrids_biases_fitted_on_its_validation_pairs(tmp_path: Path, monkeypatch):
    """correction=robust's flights get geoloc.network_bias for the hybrid, fitted on evaluate.py's validation pairs and the
    split's labels; the search's and the weak VO's (robust_drift) flights do not; without the pairs, nothing."""
    import xview.results.runner as R
    from xview.geoloc.calibration import bias_override, fit_bias_from_pairs
    from xview.results.plan import ROLES, hybrid_bias

    out = tmp_path / "outputs"
    for role in ROLES:
        (out / f"train_{role}").mkdir(parents=True)
        (out / f"train_{role}" / "best.ckpt").write_bytes(b"")
        (out / f"train_{role}" / "metrics.json").write_text(json.dumps({"best_ckpt": str(out / f"train_{role}" / "best.ckpt")}))
    split = {**_camera(13.0, 9.0, 4.0, 3.0), "look_point_m_mean": 6.0}
    (out / "evaluate").mkdir()
    (out / "evaluate" / "metrics.json").write_text(json.dumps({"camera": {"hybrid": {"val": split, "val_jitter": split}}}))
    labels = tmp_path / "data" / "cpu_film" / "val" / "labels.csv"
    labels.parent.mkdir(parents=True)
    rng = np.random.default_rng(0)
    tilt, z = rng.uniform(0, 45, 60), rng.uniform(100, 200, 60)
    labels.write_text("pair_id,tilt_deg,rel_z\n" + "".join(f"val_{i:06d},{t:.3f},{h:.3f}\n" for i, (t, h) in enumerate(zip(tilt, z))))
    (out / "evaluate" / "pairs_hybrid_val.csv").write_text(
        "pair_id,tilt_hat,rel_z_hat\n" + "".join(f"val_{i:06d},{t + 1.0:.3f},{h - 3.0:.3f}\n" for i, (t, h) in enumerate(zip(tilt, z)))
    )
    assert hybrid_bias(tmp_path / "nowhere", labels) == []
    (want,) = hybrid_bias(out / "evaluate", labels)
    assert want == bias_override({"hybrid": fit_bias_from_pairs(out / "evaluate" / "pairs_hybrid_val.csv", labels)})
    assert "z_m:[-3,-3,-3,-3,-3],tilt_deg:[1,1,1,1,1]" in want
    ran: dict[str, list[str]] = {}
    monkeypatch.setattr(R, "ROOT", tmp_path)
    monkeypatch.setattr(R, "preflight", lambda *a, **k: None)
    monkeypatch.setattr(R.Runner, "step", lambda self, name, args, done: ran.__setitem__(name, args))
    R.run("cpu_film", {"simulate_robust", "simulate_weak", "simulate_search"}, out=out, record=tmp_path / "record")
    assert want in ran["simulate_robust"] and want not in ran["simulate_weak"] and want not in ran["simulate_search"]
