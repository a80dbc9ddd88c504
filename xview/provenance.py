"""Which code made a result: the commit, and whether the package or its configs differed from it.

Every summary that records its command (train.py's metrics.json, evaluate.py's
metrics.json, simulate_flight.py's table_ii.json, the results pipeline's
runs.json) also records :func:`code_version`, so that a figure can be traced
to the code that made it, not only to its command line.
"""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: What a result depends on besides its command: the package and the configs (not the docs, the tests or the record).
CODE_PATHS = ("xview", "conf", "train.py", "evaluate.py", "simulate_flight.py")


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def code_version(root: Path = ROOT) -> dict | None:
    """``{"commit", "code", "modified"}`` of the checkout at ``root``; None outside a git checkout (e.g. an installed wheel).

    ``commit`` is HEAD; ``code`` a digest of :data:`CODE_PATHS` as committed
    (git's tree hashes), which a commit of docs alone leaves as it is;
    ``modified`` whether any of them differs from HEAD in the work tree
    or holds files git does not track (then ``code`` is not the whole story); None where git could not say.
    """
    top = _git(root, "rev-parse", "--show-toplevel")
    if not top or Path(top).resolve() != Path(root).resolve():  # not a checkout of its own (e.g. a package inside some other repository)
        return None
    commit = _git(root, "rev-parse", "HEAD")
    if not commit:
        return None
    trees = [_git(root, "rev-parse", f"HEAD:{p}") or "-" for p in CODE_PATHS]
    # --no-optional-locks: a status during a long run must not take .git/index.lock from the user's own commit
    status = _git(root, "--no-optional-locks", "status", "--porcelain", "--untracked-files=normal", "--", *CODE_PATHS)
    return {"commit": commit, "code": hashlib.sha256(" ".join(trees).encode()).hexdigest()[:12], "modified": None if status is None else bool(status)}


def version_label(version: dict | None) -> str:
    """A short label of :func:`code_version`: ``f20e53e``, ``f20e53e+`` where the code was modified (``?``: not known), ``—`` where unknown."""
    if not version:
        return "—"
    return version["commit"][:7] + {True: "+", None: "?"}.get(version.get("modified"), "")
