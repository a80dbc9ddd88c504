"""Training runs side by side from their own files (python -m xview.results.compare)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from tests.conftest import train_cfg
from xview.errors import DataNotFoundError, UserError
from xview.provenance import code_version, version_label
from xview.results import compare
from xview.training.loop import train


@pytest.fixture(scope="module")
def run_dir(data_dir, tmp_path_factory):  # noqa: F811
    """A real 3-epoch fit of the cpu_ hybrid recipe on the tiny dataset, logged to TensorBoard."""
    out = tmp_path_factory.mktemp("run")
    train(
        train_cfg(data_dir, out, "experiment=cpu_camera_hybrid", "trainer.precision=32-true", "trainer.max_epochs=3", "test=false"),
        "python train.py experiment=cpu_camera_hybrid trainer.max_epochs=3",
    )
    return out


def test_a_run_reads_back_as_its_command_epochs_wall_time_and_curves(run_dir, tmp_path):
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["command"] == "python train.py experiment=cpu_camera_hybrid trainer.max_epochs=3" and metrics["fit_wall_s"] > 0
    run = compare.read_run(run_dir)
    assert run.epochs == 3 and run.wall_exact and run.wall_s == metrics["fit_wall_s"] and run.role == "hybrid"
    # The curves are the validation means in epoch order: the last is the fit's final value.
    for stem, _ in compare.METRICS:
        assert run.curves[stem][-1] == pytest.approx(metrics["metrics"][f"val/{stem}_mean"])
    # Without a best checkpoint's name, the best epoch is the monitored metric's best point.
    bare = tmp_path / "bare"
    shutil.copytree(run_dir / "tensorboard", bare / "tensorboard")
    (bare / "metrics.json").write_text(json.dumps({"metric": "val/heading_deg_mean", "mode": "min"}))
    heading = run.curves["heading_deg"]
    again = compare.read_run(bare)
    assert again.best_epoch == heading.index(min(heading)) + 1 and not again.wall_exact and again.command.startswith("(unknown")


def test_epochs_line_up_across_sittings_gaps_and_a_diverged_epoch(tmp_path):
    """Two event files (a fit resumed): the sanity check's NaN left out, a repeated epoch replaced, an unlogged one and a NaN kept as NaN."""
    from torch.utils.tensorboard import SummaryWriter

    run = tmp_path / "run"

    def sitting(points, t0):
        w = SummaryWriter(str(run / "tensorboard"))
        for step, epoch, value in points:
            w.add_scalar("epoch", epoch, step, walltime=t0 + step)
            for stem, _ in compare.METRICS:
                w.add_scalar(f"val/{stem}_mean", value, step, walltime=t0 + step)
        w.close()

    sitting([(0, 0, math.nan), (10, 0, 50.0), (20, 1, 40.0)], 1000.0)  # epochs 0, 1; then a crash
    sitting([(20, 1, 41.0), (40, 3, math.nan), (50, 4, 30.0)], 5000.0)  # epoch 1 again, epoch 2 never flushed, 3 diverged
    r = compare.read_run(run)
    c = r.curves["horizontal_m"]
    assert c[:2] == [50.0, 41.0] and math.isnan(c[2]) and math.isnan(c[3]) and c[4] == 30.0 and r.epochs == 5
    assert r.best_epoch == 5 and not r.wall_exact and r.wall_s == pytest.approx(20.0 + 30.0)  # each sitting's span, not the gap between
    assert "| nan | nan | 30.00 |" in compare.curves_markdown([r])


def test_the_table_puts_each_run_beside_its_evaluation_chance_the_paper_and_the_bars(run_dir, tmp_path):
    ev = tmp_path / "eval"
    (ev / ".hydra").mkdir(parents=True)
    val = {f"{s}_mean": v for s, v in zip(("horizontal_m", "vertical_m", "heading_deg", "tilt_deg"), (11.0, 12.0, 13.0, 14.0))}
    chance = {f"{s}_mean": 99.0 for s in ("horizontal_m", "vertical_m", "heading_deg", "tilt_deg")}
    ckpt = Path(json.loads((run_dir / "metrics.json").read_text())["best_ckpt"])
    # An evaluation from before metrics.json recorded its checkpoints: the command's path, relative to where evaluate.py ran.
    (ev / ".hydra" / "hydra.yaml").write_text(f"hydra:\n  runtime:\n    cwd: {run_dir.parent}\n")
    (ev / "metrics.json").write_text(
        json.dumps(
            {
                "command": f"python evaluate.py dataset=cpu hybrid_ckpt={ckpt.relative_to(run_dir.parent)}",
                "camera": {"hybrid": {"model": "CameraPolarHybrid", "val": val}},
                "reference": {"chance": {"val": chance}},
            }
        )
    )
    text = compare.main([str(run_dir), "--eval", str(ev), "--labels", "tiny | run"])
    summary, _, per_epoch = text.partition("Commands:")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in summary.splitlines() if line.startswith("| ")}
    assert "| 3 |" in rows["tiny \\| run"] and "11.00 / 12.00 / 13.00 / 14.00" in rows["tiny \\| run"]  # the label's | escaped
    assert "99.00 / 99.00 / 99.00 / 99.00" in rows["chance (centre, mean z and θ, uniform ψ)"]
    assert "33.23 / 15.72 / 32.07 / 6.08" in rows["the paper's hybrid (its data)"]
    assert "≤ 20 / ≤ 12 / ≤ 10 / ≤ 4" in rows["issue 7's bars (cpu_ hybrid)"]
    assert (
        text.startswith("Generated by `python -m xview.results.compare ") and "`python train.py experiment=cpu_camera_hybrid trainer.max_epochs=3`" in per_epoch
    )
    assert f"trainer.max_epochs=3` (code {version_label(code_version())})" in per_epoch  # the commit the run was made at (xview.provenance)
    assert per_epoch.count("after each epoch") == 4 and per_epoch.count("| tiny \\| run | ") == 4
    # evaluate.py's own record of its checkpoints (absolute) wins over the command.
    (ev / "metrics.json").write_text(
        json.dumps({"command": "python evaluate.py hybrid_ckpt=moved.ckpt", "checkpoints": {"hybrid_ckpt": str(ckpt)}, "camera": {"hybrid": {"val": val}}})
    )
    assert "11.00 / 12.00" in compare.main([str(run_dir), "--no-curves", "--eval", str(ev)])
    # Written atomically where --out says.
    compare.main([str(run_dir), "--out", str(tmp_path / "c.md"), "--no-curves"])
    assert "after each epoch" not in (tmp_path / "c.md").read_text()


def test_bad_folders_fail_with_a_message_naming_them(run_dir, tmp_path):
    with pytest.raises(DataNotFoundError, match=f"{tmp_path}: no tensorboard/ folder"):
        compare.read_run(tmp_path)
    with pytest.raises(DataNotFoundError, match="no such folder"):
        compare.read_run(tmp_path / "nowhere")
    ev = tmp_path / "eval"
    ev.mkdir()
    (ev / "metrics.json").write_text(json.dumps({"command": "python evaluate.py hybrid_ckpt=/elsewhere/epoch_000.ckpt", "camera": {"hybrid": {"val": {}}}}))
    with pytest.raises(UserError, match=f"{ev}: it evaluates no checkpoint inside the run folders given"):
        compare.main([str(run_dir), "--eval", str(ev)])
    with pytest.raises(UserError, match="an evaluate.py folder"):  # the two kinds of folder swapped
        compare.main([str(ev)])
    with pytest.raises(DataNotFoundError, match="not a train.py run"):
        compare.main([str(run_dir), "--eval", str(run_dir)])
    with pytest.raises(UserError, match="--labels: 2 names for 1 runs"):
        compare.main([str(run_dir), "--labels", "a", "b"])


def test_flight_runs_across_a_key_fill_columns_and_the_mean_can_average_the_error_after_a_relocalization(tmp_path):
    """compare_flights --across fusion.start.seed: runs that differ in the start's seed share a row, a column each; a
    re-localizing run's cell says when and how far off after; --metric after averages that."""
    from xview.results.compare_flights import FlightRun, flights_markdown

    def run(name: str, seed: int, confirm: str, after: float, found: float | None = 3.0) -> FlightRun:
        res = {"position_rmse_m": 50.0, "horizontal_rmse_m": 49.0, "vertical_rmse_m": 2.0, "relocalized_s": found}
        res["after_horizontal_rmse_m"] = None if found is None else after
        summary = {"city": "boston", "flight": f"data/flights/{name}", "results": {"vo_hybrid": res}, "stats": {"vo_hybrid": {"attempted": 199}}}
        overrides = [f"flight_name={name}", f"fusion.start.seed={seed}", f"+r.confirm_along={confirm}"]
        return FlightRun(tmp_path / f"{name}_{seed}_{confirm}", summary, overrides, ("fusion.start.seed",))

    runs = [run("paper_val", s, c, a) for (s, c, a) in ((0, "filter", 10.0), (1, "filter", 30.0), (0, "fix", 8.0), (1, "fix", 12.0))]
    text = flights_markdown(runs, "cmd", metric="after")
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert rows[0] == "| variant | keys | boston (paper_val) fusion.start.seed=0 | boston (paper_val) fusion.start.seed=1 | mean |"
    fix = next(r for r in rows if "confirm_along=fix" in r)
    assert "re-localized at 3 s, 8.0 m after" in fix and fix.endswith("| 10.00 |")  # (8 + 12) / 2
    assert "horizontal RMSE after the first re-localization" in text
    lost = flights_markdown([run("paper_val", 0, "fix", 8.0, found=None)], "cmd", metric="after")
    assert "never re-localized" in lost and lost.count("| — |") == 1  # no figure to average
    with pytest.raises(UserError, match="--metric nowhere"):
        flights_markdown(runs, "cmd", metric="nowhere")
    # Runs in a shell glob's order (job 10 before job 2), two flights interleaved: each flight's columns together, in
    # the order the flights first came, its seeds as numbers.
    globbed = [run(name, seed, "fix", 8.0) for name, seed in (("paper_val2", 10), ("paper_val", 2), ("paper_val2", 2), ("paper_val", 10))]
    header = next(line for line in flights_markdown(globbed, "cmd").splitlines() if line.startswith("| variant"))
    assert [c.strip() for c in header.split("|")[3:-2]] == [
        f"boston ({name}) fusion.start.seed={seed}" for name, seed in (("paper_val2", 2), ("paper_val2", 10), ("paper_val", 2), ("paper_val", 10))
    ]


def test_capture_bins_each_correction_by_its_prediction_and_measures_the_gain(tmp_path):
    """python -m xview.results.capture: a correction 2 m off a prediction 6 m off, the filter moved half way to it; one
    as far off as its prediction (50 m), not applied; and the VO's heading error growing 2 deg a second."""
    from xview.fusion.table import CORRECTION_COLUMNS
    from xview.results import capture

    flight, run = tmp_path / "flight", tmp_path / "run"
    flight.mkdir()
    run.mkdir()
    (flight / "trajectory.csv").write_text("t,heading_deg\n" + "".join(f"{i * 0.5},10.0\n" for i in range(5)))
    (run / "table_ii.json").write_text(json.dumps({"flight": str(flight), "city": "testville", "results": {"vo_hybrid": {"position_rmse_m": 12.0}}}))
    heading = [10.0 + i for i in range(5)]  # 1 deg every half second
    (run / "trajectories.csv").write_text(
        "frame,t,vo_heading_deg,vo_hybrid_x,vo_hybrid_y\n" + "".join(f"{i},{i * 0.5},{heading[i]},{[0, 0, 4.0, 0, 0][i]},0\n" for i in range(5))
    )
    rows = []
    for frame, applied, est, prior in ((2, 1.0, 8.0, 0.0), (4, 0.0, 150.0, 150.0)):  # truth at x = 6 m, then 100 m
        truth = {2: 6.0, 4: 100.0}[frame]
        row = dict.fromkeys(CORRECTION_COLUMNS, 0.0) | {"frame": frame, "applied": applied, "x_est": est, "x_true": truth, "x_prior": prior}
        rows.append("vo_hybrid," + ",".join(str(row[c]) for c in CORRECTION_COLUMNS))
    (run / "corrections.csv").write_text("variant," + ",".join(CORRECTION_COLUMNS) + "\n" + "\n".join(rows) + "\n")
    text = capture.main([str(run), "--bins", "0", "10", "40"])
    assert "| 0–10 m | 1 | 2.0 m | 100 % | 0.50 |" in text  # moved 4 m of the 8 m step
    assert "| over 40 m | 1 | 50.0 m | 0 % | — |" in text  # as far off as its prediction; not applied: no gain
    assert "10–40 m" not in text and "2.00° RMS over one second" in text and "position RMSE 12.0 m" in text
    with pytest.raises(DataNotFoundError, match="corrections.csv"):
        capture.main([str(tmp_path)])
