"""A user's mistake prints one line, ``error: <message>``, and exits with status 2; a bug keeps its traceback."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from xview.cli import one_line
from xview.errors import ConfigError, DataError, DataNotFoundError, UserError

ROOT = Path(__file__).resolve().parents[1]


def run(args: list[str], tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    environ.update(XVIEW_ROOT=str(tmp_path), **env)
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=environ, capture_output=True, text=True, timeout=300)


def assert_one_line_error(res: subprocess.CompletedProcess, *names: str) -> str:
    """Status 2, no traceback, and exactly one ``error:`` line on stderr naming every given key or file."""
    out = res.stdout + res.stderr
    assert res.returncode == 2, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    lines = [line for line in res.stderr.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, res.stderr[-3000:]
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


def test_error_types_are_the_builtin_types_they_replace():
    assert issubclass(ConfigError, ValueError) and issubclass(DataError, ValueError)
    assert issubclass(DataNotFoundError, FileNotFoundError)
    assert all(issubclass(c, UserError) for c in (ConfigError, DataError, DataNotFoundError))
    assert one_line(ConfigError("model.k=0:\n  must be\t>= 1")) == "error: model.k=0: must be >= 1"


def test_train_bad_config_value(tmp_path):
    res = run(["train.py", "model.num_cells=60", f"paths.data_dir={tmp_path / 'data'}", "data.generate=null"], tmp_path)
    assert_one_line_error(res, "model.num_cells=60", "perfect square")


def test_train_unknown_model_keyword_names_the_node(tmp_path):
    res = run(["train.py", "+model.no_such_option=1", f"paths.data_dir={tmp_path / 'data'}", "data.generate=null"], tmp_path)
    assert_one_line_error(res, "model", "no_such_option")


def test_train_missing_dataset(tmp_path):
    res = run(["train.py", "dataset=demo", f"paths.data_dir={tmp_path / 'nowhere'}", "data.generate=null", "logger=csv"], tmp_path)
    assert_one_line_error(res, str(tmp_path / "nowhere" / "demo"), "xview.sim.generate")


def test_evaluate_missing_checkpoint(tmp_path):
    res = run(["evaluate.py", f"hybrid_ckpt={tmp_path / 'missing.ckpt'}"], tmp_path)
    assert_one_line_error(res, "hybrid_ckpt=", "missing.ckpt", "not found")


def test_simulate_flight_without_a_flight(tmp_path):
    res = run(["simulate_flight.py", "variants=[vo]", f"flight_dir={tmp_path / 'noflight'}"], tmp_path)
    assert_one_line_error(res, "noflight", "python -m xview.sim.flight")


def test_generate_impossible_value(tmp_path):
    res = run(["-m", "xview.sim.generate", "dataset=demo", "dataset.sampling.tilt_deg=[0,95]"], tmp_path)
    assert_one_line_error(res, "dataset.sampling.tilt_deg")
    assert not (tmp_path / "data" / "demo").exists()  # nothing written


def test_flight_without_its_dataset(tmp_path):
    res = run(["-m", "xview.sim.flight", "dataset=demo", "flight=demo"], tmp_path)
    assert_one_line_error(res, "world.json", "generate the dataset first")


def test_demo_stops_at_the_first_user_error(tmp_path):
    (tmp_path / "data" / "demo").mkdir(parents=True)
    (tmp_path / "data" / "demo" / "notes.txt").write_text("not a dataset")
    res = run(["-m", "xview.results.demo"], tmp_path)
    assert_one_line_error(res, "data/demo", "not an xview dataset")
    assert "demo stopped at step 1/5" in res.stderr


def test_full_error_shows_the_traceback_of_a_user_error(tmp_path):
    res = run(["-m", "xview.sim.generate", "dataset=demo", "dataset.counts.train=0"], tmp_path, HYDRA_FULL_ERROR="1")
    assert res.returncode != 0 and "Traceback" in res.stderr and "ConfigError" in res.stderr and "dataset.counts.train" in res.stderr


def test_a_bug_keeps_its_traceback(tmp_path):
    # The real evaluate.py entry point, with evaluate() replaced by code that has a bug.
    script = (
        "import runpy, sys, xview.evaluation.pairs as e\n"
        "def broken(*a, **k):\n"
        "    return {}['no such key']\n"
        "e.evaluate = broken\n"
        "sys.argv = ['evaluate.py', 'hybrid_ckpt=x.ckpt']\n"
        "runpy.run_path('evaluate.py', run_name='__main__')\n"
    )
    res = run(["-c", script], tmp_path)
    assert res.returncode == 1, res.stderr[-3000:]
    assert "Traceback" in res.stderr and "KeyError" in res.stderr and "no such key" in res.stderr
    assert not any(line.startswith("error: ") for line in res.stderr.splitlines())


@pytest.mark.parametrize("kind", ["user", "bug"])
def test_multirun_job_failure_is_logged_and_the_sweep_goes_on(tmp_path, kind):
    # evaluate.py -m: job 0 fails (a missing checkpoint, or a bug), job 1 too, and the sweep reaches its end.
    patch = "import xview.evaluation.pairs as e\ne.evaluate = lambda *a, **k: 1 / 0\n" if kind == "bug" else ""
    script = patch + "import runpy, sys\nsys.argv = ['evaluate.py', '-m', 'hybrid_ckpt=a.ckpt,b.ckpt']\nrunpy.run_path('evaluate.py', run_name='__main__')\n"
    res = run(["-c", script], tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    sweep = next((tmp_path / "outputs" / "evaluate" / "multiruns").iterdir())
    failed = [(sweep / job / "failed.txt").read_text() for job in ("0", "1")]
    if kind == "user":
        assert failed[0].startswith("error: hybrid_ckpt=a.ckpt") and "Traceback" not in failed[0]
    else:
        assert "Traceback" in failed[0] and "ZeroDivisionError" in failed[0]


def test_a_job_run_again_drops_its_earlier_failure(tmp_path, monkeypatch):
    """run_task in a multirun: a job rerun into a folder whose failed.txt an earlier run left loses it when it succeeds,
    and a job that fails again writes its own reason, not the earlier one's."""
    import xview.cli as cli

    monkeypatch.setattr(cli, "_multirun", lambda: True)
    stale = tmp_path / "failed.txt"
    stale.write_text("error: an earlier run's reason\n")
    assert cli.run_task(lambda cfg: 1.5, None, tmp_path) == 1.5
    assert not stale.exists()

    def fails(cfg):
        raise ConfigError("model.num_cells=15: not a square")

    stale.write_text("error: an earlier run's reason\n")
    assert math.isnan(cli.run_task(fails, None, tmp_path))
    assert stale.read_text().startswith("error: model.num_cells=15")
