"""The suite's verdicts on hand-made numbers: practical equivalence, equal task weights, worst
cases, the ceiling, a ranking with each task left out, the trajectories kept for inspection and
saturation against the drive's real limit."""

import math

import numpy as np
import pytest

from pipealign.benchmarks.analysis import stats
from pipealign.benchmarks.analysis.verdicts import ceiling_gaps, leave_one_out, pair_verdict
from pipealign.benchmarks.reports.report import INSPECT_PER_CELL, inspected, kept_trajectories


@pytest.mark.parametrize("low, high, significant, verdict", [
    (0.03, 0.08, True, "different"),      # beyond the margin on the right
    (-0.09, -0.025, True, "different"),
    (0.005, 0.015, True, "equivalent"),   # significant, but smaller than what matters: a tie
    (-0.01, 0.019, False, "equivalent"),
    (0.01, 0.05, True, "undecided"),      # straddles the margin
    (0.03, 0.08, False, "undecided"),     # beyond it, but Holm did not reject
    (math.nan, math.nan, False, "undecided"),
])
def test_a_pair_is_different_equivalent_or_undecided(low, high, significant, verdict):
    assert pair_verdict(low, high, significant, 0.02) == verdict


def test_the_task_mean_weighs_every_task_the_same_and_is_the_iqm_for_one_task():
    rng = np.random.default_rng(0)
    easy = [rng.uniform(0.9, 1.0, (30, 1)) for _ in range(3)]
    hard = rng.uniform(0.0, 0.3, (10, 3))
    est, lo, hi = stats.task_mean_bootstrap([*easy, hard], stats.iqm, 500, 1)
    assert est == pytest.approx(np.mean([stats.iqm(g.ravel()) for g in [*easy, hard]]))
    assert lo <= est <= hi
    pooled = stats.iqm(np.concatenate([g.ravel() for g in [*easy, hard]]))
    assert pooled > 0.9 > est + 0.1  # pooling trims the hard task's episodes away
    assert stats.task_mean_bootstrap([hard], stats.iqm, 500, 3) == stats.hierarchical_bootstrap(
        [hard], stats.iqm, 500, 3)  # one task: the same draws, to the bit


def test_worst_cases_average_the_worst_tenth():
    assert stats.cvar(np.arange(30) / 30) == pytest.approx(np.mean([0, 1, 2]) / 30)
    assert stats.cvar([0.5, 0.9]) == 0.5  # at least one value
    assert math.isnan(stats.cvar([0.5, math.nan]))


def _row(task, c, settling, bound=1.0, **kw):
    return {"variant": task, "controller": c, "settling_time_s": settling,
            "oracle_settling_s": bound, "scenario": kw.get("scenario", "s0"),
            "training_seed": 0, "score": kw.get("score", 1.0), "success": kw.get("success", True),
            "failed": kw.get("failed", False), "failure": kw.get("failure", "")}


def test_a_task_at_the_ceiling_is_one_whose_best_entry_settles_at_the_bound():
    rows = [_row("nominal", "a", 1.02), _row("nominal", "b", 1.5), _row("slow", "a", 1.4),
            _row("slow", "b", math.nan)]
    gaps = ceiling_gaps(rows, ["a", "b"], {"nominal": 0.02, "slow": 0.02}, ["nominal", "slow"])
    assert gaps["nominal"] == pytest.approx(1.0) and gaps["slow"] == pytest.approx(20.0)


def test_the_ranking_with_each_task_left_out():
    scores = {("t1", "a"): 1.0, ("t1", "b"): 0.0, ("t2", "a"): 0.4, ("t2", "b"): 0.5,
              ("t3", "a"): 0.4, ("t3", "b"): 0.5}
    runs = leave_one_out(scores, ["t1", "t2", "t3"], ["a", "b"])
    assert [r["leader"] for r in runs] == ["a", "b", "a", "a"]  # t1 alone decides it


def test_inspect_keeps_the_first_scenario_the_failures_and_each_cells_extremes():
    keys, rows = [], []
    for i, (score, ok) in enumerate([(0.9, True), (0.5, True), (0.0, False), (0.7, True), (0.8, True)]):
        keys.append(("nominal", "a", f"s{i}", 0))
        rows.append(_row("nominal", "a", 1.0, scenario=f"s{i}", score=score, success=ok))
    keys.append(("vib", "a", "s0", 0))
    rows.append(_row("vib", "a", math.nan, score=0.3, success=False))  # tracking: never settles
    kept = kept_trajectories("inspect", keys, rows, {"vib"})
    assert kept == {keys[0], keys[2], keys[5]} | {keys[0]}  # first, failed, best/worst
    assert not inspected(rows[5], {"vib"}) and inspected(rows[2], {"vib"})
    assert kept_trajectories("first", keys, rows, set()) == {keys[0], keys[5]}
    # A task x entry failing everywhere keeps INSPECT_PER_CELL failures (its worst first) and its best.
    many = [("hard", "a", f"s{i:02d}", 0) for i in range(12)]
    lost = [_row("hard", "a", 1.0, scenario=k[2], score=0.01 * (i % 7), success=False)
            for i, k in enumerate(many)]
    kept = kept_trajectories("inspect", many, lost, set())
    # the worst five (s00 and s07 at 0, s01 and s08 at 0.01, s02), the first (s00), the best (s06)
    assert kept == {many[i] for i in (0, 7, 1, 8, 2, 6)} and INSPECT_PER_CELL == 5
    assert kept_trajectories("all", keys, rows, set()) == set(keys)
    # A learned entry's five seeds: the first scenario is kept for its first seed alone (the
    # others' arrays stay in the store), unless a seed's episode is a failure or an extreme.
    seeds = [("nominal", "ppo", s, seed) for s in ("s0", "s1") for seed in range(5)]
    scored = [_row("nominal", "ppo", 1.0, scenario=k[2], score=0.5 + 0.01 * i, success=True)
              for i, k in enumerate(seeds)]
    scored[3] = _row("nominal", "ppo", 1.0, scenario="s0", score=0.0, success=False)
    kept = kept_trajectories("inspect", seeds, scored, set())
    assert kept == {seeds[0], seeds[3], seeds[9]}  # first seed, the failure (the worst), the best
    assert kept_trajectories("first", seeds, scored, set()) == set(seeds[:5])


def test_saturation_counts_against_the_drive_that_really_saturates():
    from pipealign.benchmarks.analysis.episodes import lunette_limits
    from pipealign.benchmarks.analysis.metrics import saturation_share
    from pipealign.benchmarks.spec.config import BenchConfig

    cfg = BenchConfig.model_validate({
        "name": "m", "env": {"sensing": "fast", "resolution": 640},
        "scenarios": {"kind": "random", "n": 3, "master_seed": 4},
        "controllers": [{"name": "pid_pbvs"}],
        "variants": [{"label": "nominal"}, {"label": "slow-drive", "conditions": {
            "speed_limit_scale": [0.5, 0.6], "motor_gain": [0.9, 1.0]}}]})
    limits = lunette_limits(cfg)
    assert {v[0] for (task, _), v in limits.items() if task == "nominal"} == {100.0}
    slow = [v[0] for (task, _), v in limits.items() if task == "slow-drive"]
    assert all(50.0 / 1.0 <= s <= 60.0 / 0.9 + 1e-9 for s in slow)
    commands = np.array([[s * 0.995, 0.0] for s in slow[:1]] * 10 + [[10.0, 0.0]] * 10)
    assert saturation_share(commands, slow[0]) == 0.5
    assert saturation_share(commands, 100.0) == 0.0  # the nominal limit would miss it
