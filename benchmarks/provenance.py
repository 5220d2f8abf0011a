"""Where a result came from: the commit, whether the tree was clean, the command, the versions.

Taken when a run *starts* (``pipealign bench``, ``pipealign train``), so a run's own outputs
cannot make it look dirty. ``git_dirty`` is whether ``git status --porcelain`` lists any change
outside ``results/`` (tracked edits and untracked files), with ``results/models/`` counted: the
shipped models are inputs of the benchmarks. Other results folders are outputs; regenerating one
does not change what the next run computes. Shipped results and models must have
``git_dirty: false`` and a commit in the history (``tests/test_provenance.py``).
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("pipealign", "numpy", "scipy", "opencv-python-headless", "numba", "gymnasium", "osqp",
            "control", "torch", "stable-baselines3")


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def counts_as_dirty(path: str) -> bool:
    """Whether a changed path makes the tree dirty for provenance (see the module's docstring)."""
    return not path.startswith("results/") or path.startswith("results/models/")


def git_state() -> dict:
    """``git_commit`` (None outside a repository), ``git_dirty`` and the first dirty paths."""
    commit = (_git("rev-parse", "HEAD") or "").strip() or None
    status = _git("status", "--porcelain", "--untracked-files=all")
    if commit is None or status is None:
        return {"git_commit": commit, "git_dirty": None, "git_dirty_paths": []}
    paths = []  # both sides of a rename or copy: code moved into results/ is still a change
    for line in status.splitlines():
        if line.strip():
            paths += [p.strip('"') for p in line[3:].split(" -> ")]
    dirty = list(dict.fromkeys(p for p in paths if counts_as_dirty(p)))
    return {"git_commit": commit, "git_dirty": bool(dirty), "git_dirty_paths": dirty[:20]}


def provenance(argv: list[str]) -> dict:
    """Commit and tree state, command line, package versions, machine."""
    def version(pkg):
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return None
    return {**git_state(), "command_line": argv,
            "versions": {p: version(p) for p in PACKAGES},
            "python": sys.version.split()[0], "machine": platform.platform(),
            "cpus": os.cpu_count()}
