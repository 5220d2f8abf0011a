"""Whether the code that makes a committed benchmark's episodes changed since the commit that
made them (``pipealign reproduce --list``): the files of ``running/code_key.py``'s code key of
each of its controllers, compared by git with the commit its ``run.json`` names. A change is
news, not a verdict: ``reproduce NAME --check`` says whether the episodes still agree."""

from __future__ import annotations

import subprocess
from pathlib import Path

from pipealign.benchmarks.running.code_key import episode_code_files


def episode_sources(config_path: Path, root: Path) -> list[str]:
    """The repository paths of the code every episode of a benchmark config runs."""
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.controllers import controller_class

    cfg = load_bench_config(config_path)
    out = set()
    for c in cfg.controllers:
        for path in episode_code_files(controller_class(c.name)).values():
            try:
                out.add(Path(path).resolve().relative_to(root.resolve()).as_posix())
            except ValueError:  # an installed package or a plugin outside the checkout
                continue
    return sorted(out)


def code_changed(config: str, commits: list[str], root: Path) -> str:
    """"unchanged" when no episode source of the benchmark ``config`` (a repository path) changed
    since ``commits``, else which changed (or why it cannot be told)."""
    if not commits:
        return "unknown (no provenance)"
    files = episode_sources(root / config, root)
    if not files:
        return "unknown (the package is not this checkout)"
    changed: list[str] = []
    for commit in dict.fromkeys(commits):
        res = subprocess.run(["git", "diff", "--name-only", commit, "--", *files],
                             capture_output=True, text=True, cwd=root, timeout=30)
        if res.returncode != 0:
            return f"unknown (commit {commit[:8]} is not in this history)"
        changed += res.stdout.split()
    changed = list(dict.fromkeys(changed))
    if not changed:
        return "unchanged"
    return f"{len(changed)} file(s) since {commits[0][:8]}: " + ", ".join(changed[:2]) + (
        ", ..." if len(changed) > 2 else "")
