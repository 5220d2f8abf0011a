"""The second core of a small run (``running/forked.py``): the bounds solved while the episodes
run and half the plots drawn in a forked child give what one process gives, and a child that
fails or cannot be forked changes nothing but the time."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from pipealign.benchmarks.running import forked, runner
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main

TINY = """
name: tiny
include: [{configs}/parts/env_lunette.yaml]
env: {{resolution: 320, horizon_steps: 150}}
scenarios: {{kind: random, n: 2, master_seed: 5, radius_mm: 60, step_radius_mm: 30}}
controllers:
  - {{name: pid_pbvs}}
  - {{name: mpc}}
run: {{workers: 1, baseline: pid_pbvs, bootstrap_samples: 100}}
"""
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
needs_fork = pytest.mark.skipif(not forked.fork_is_safe(), reason="no safe fork in this process")


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY.format(configs=CONFIGS))
    return path


def _pid_and(x):
    return os.getpid(), x


@needs_fork
def test_the_value_is_the_childs_computed_in_another_process():
    value = forked.beside(_pid_and, [1.5, float("inf")])
    pid, x = value()
    assert pid != os.getpid() and x == [1.5, float("inf")]


def test_with_another_thread_alive_it_runs_here_when_asked():
    calls = []
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        value = forked.beside(lambda: calls.append(os.getpid()) or "done")
        assert calls == []  # not run yet: only when its value is wanted
        assert value() == "done" and calls == [os.getpid()]
    finally:
        stop.set()
        other.join()


def _fails():
    raise ValueError("scenario 3: no such segment")


def _dies_in_a_child(parent: int):
    if os.getpid() != parent:
        os.kill(os.getpid(), 9)  # killed (out of memory, say) before it could answer
    return "computed here"


@needs_fork
def test_a_child_that_fails_or_is_killed_is_redone_here():
    with pytest.raises(ValueError, match="scenario 3: no such segment"):
        forked.beside(_fails)()  # the error is this process's own, as without the child
    assert forked.beside(_dies_in_a_child, os.getpid())() == "computed here"


def test_the_bounds_solved_beside_the_episodes_are_the_serial_ones(tiny, tmp_path):
    cfg = load_bench_config(tiny)
    value = runner.bounds_beside_episodes(cfg, tmp_path / "store")
    assert value is not None  # two scenarios: few enough for one process
    beside = value()
    assert beside == runner.oracle_bounds(cfg, 1, None)  # the same floats, to the bit
    assert all(all(b > 0 for b in v) for v in beside.values())
    # Stored now: nothing pending, so nothing is started the next time, and the store answers.
    again = runner.bounds_beside_episodes(cfg, tmp_path / "store")
    assert again is not None and again() == beside


def test_plots_drawn_by_the_child_are_recorded_and_not_drawn_again(tiny, tmp_path):
    out, store = tmp_path / "out", tmp_path / "s"
    assert main(["bench", str(tiny), "--store", str(store), "--out", str(out), "--no-progress"]) == 0
    sources = json.loads((out / ".plot_sources.json").read_text())
    drawn = {"fig7_pid_pbvs.png", "fig7_mpc.png", "overlay.png", "boxplots.png"}
    assert drawn <= set(sources)  # the child's plots and this process's, in one index
    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")}
    assert drawn <= set(stamps)
    assert main(["report", str(out), "--store", str(store)]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")} == stamps  # none redrawn
