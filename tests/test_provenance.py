"""Where shipped results come from: every committed ``run.json`` names a commit of this
repository's history and a clean tree (``benchmarks/running/provenance.py`` says what counts)."""

import json
import subprocess
from pathlib import Path

import pytest

from pipealign.benchmarks.running import provenance

ROOT = Path(__file__).resolve().parents[1]
RUNS = sorted((ROOT / "results").rglob("run.json"))


def _git(*args):
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=ROOT)


def _history_available() -> bool:
    ok = _git("rev-parse", "--is-shallow-repository")
    return ok.returncode == 0 and ok.stdout.strip() == "false"


@pytest.mark.skipif(not _history_available(), reason="needs a full (not shallow) git clone")
@pytest.mark.parametrize("path", RUNS, ids=[str(p.relative_to(ROOT)) for p in RUNS])
def test_every_shipped_run_comes_from_a_committed_clean_tree(path):
    run = json.loads(path.read_text())
    commit = run.get("git_commit")
    assert commit, f"{path}: no git_commit"
    assert _git("merge-base", "--is-ancestor", commit, "HEAD").returncode == 0, (
        f"{path}: commit {commit} is not in this branch's history")
    assert run.get("git_dirty") is False, f"{path}: made from a dirty tree {run.get('git_dirty_paths')}"


def test_results_outputs_do_not_dirty_the_tree_but_models_and_code_do():
    assert not provenance.counts_as_dirty("results/paper/episodes.csv")
    assert provenance.counts_as_dirty("results/models/ppo/seed0/model.zip")
    assert provenance.counts_as_dirty("envs/world/render.py")
    assert provenance.counts_as_dirty("notes.txt")


def test_the_git_state_names_the_checkout():
    state = provenance.git_state()
    head = _git("rev-parse", "HEAD").stdout.strip()
    assert state["git_commit"] == head
    assert isinstance(state["git_dirty"], bool)
