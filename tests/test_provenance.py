"""Every result records the code that made it: the commit, a digest of the package and configs, and whether they were modified."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from xview.provenance import code_version, version_label


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True, text=True).stdout.strip()


def test_the_code_version_follows_the_code_not_the_docs(tmp_path: Path):
    repo = tmp_path / "repo"
    for rel, text in (("xview/a.py", "x = 1\n"), ("conf/train.yaml", "seed: 0\n"), ("docs/notes.md", "# notes\n")):
        (repo / rel).parent.mkdir(parents=True, exist_ok=True)
        (repo / rel).write_text(text)
    _git(tmp_path, "init", "-q", str(repo))
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "add", "-A")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "first")
    first = code_version(repo)
    assert first == {"commit": _git(repo, "rev-parse", "HEAD"), "code": first["code"], "modified": False}
    assert version_label(first) == first["commit"][:7]

    (repo / "docs" / "notes.md").write_text("# notes, again\n")  # docs alone: another commit, the same code
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "docs")
    docs = code_version(repo)
    assert docs["commit"] != first["commit"] and docs["code"] == first["code"] and not docs["modified"]

    (repo / "conf" / "train.yaml").write_text("seed: 1\n")  # a config changed in the work tree: modified, then a new digest once committed
    assert code_version(repo)["modified"] and version_label(code_version(repo)) == docs["commit"][:7] + "+"
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "conf")
    conf = code_version(repo)
    assert conf["code"] != docs["code"] and not conf["modified"]
    (repo / "xview" / "b.py").write_text("y = 2\n")  # a module git does not track yet
    assert code_version(repo)["modified"]

    assert code_version(repo / "xview") is None  # not a checkout's root: no claim about it
    assert code_version(tmp_path) is None and version_label(None) == "—"


def test_the_pipeline_records_each_steps_code_and_says_when_it_changed(tmp_path: Path, monkeypatch, capsys):
    import xview.results.runner as results  # where the Runner reads code_version
    from xview.results.page import write

    out, record, doc = tmp_path / "outputs", tmp_path / "record", tmp_path / "docs" / "RESULTS.md"
    done = out / "evaluate" / "metrics.json"
    make = f"import pathlib; p = pathlib.Path({str(done)!r}); p.parent.mkdir(parents=True, exist_ok=True); p.write_text('{{}}')"
    made = {"commit": "a" * 40, "code": "111111111111", "modified": False}
    monkeypatch.setattr(results, "code_version", lambda: made)
    results.Runner(out, record).step("evaluate", ["-c", make], done)
    assert json.loads((out / "runs.json").read_text())["evaluate"]["code"] == made
    assert json.loads((record / "runs.json").read_text())["evaluate"]["code"] == made
    write(out, doc, record)
    assert f"| {'a' * 7} | " in (doc.parent / "results" / "runs.md").read_text()  # the Runs page beside RESULTS.md

    results.Runner(out, record).step("evaluate", ["-c", make], done)  # the same code: done, nothing said
    assert "other code" not in capsys.readouterr().out
    monkeypatch.setattr(results, "code_version", lambda: {"commit": "b" * 40, "code": "222222222222", "modified": True})
    results.Runner(out, record).step("evaluate", ["-c", make], done)  # other code: kept (not refused), and said
    said = capsys.readouterr().out
    assert (
        "evaluate: done (" in said and "with other code in xview, conf" in said and f"(commit {'a' * 7}; this checkout {'b' * 7}+)" in said and "aside" in said
    )
    assert json.loads((out / "runs.json").read_text())["evaluate"]["code"] == made  # the run is still the one it was
