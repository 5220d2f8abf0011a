"""Training seeds as units: the aggregate, P(better) and the vs-baseline comparison resample
whole seeds (crossed with scenarios); a cell's success apart from its speed."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.analysis import stats as S
from pipealign.benchmarks.analysis.aggregate import aggregate_rows, probability_of_improvement
from pipealign.benchmarks.analysis.episodes import COLUMNS, rows_from_csv
from pipealign.benchmarks.analysis.summary import summary_rows
from pipealign.benchmarks.spec.config import BenchConfig, load_bench_config

ROOT = Path(__file__).resolve().parents[1]


def _rows(grids: list[np.ndarray], controller: str) -> list[dict]:
    """episodes.csv-like rows of one entry from one (scenarios, seeds) score grid per task."""
    return [{"variant": f"t{t}", "controller": controller, "scenario": f"s{i:02d}",
             "training_seed": j, "failed": False, "score": float(g[i, j])}
            for t, g in enumerate(grids) for i in range(g.shape[0]) for j in range(g.shape[1])]


def _spread_entry(levels=(0.6, 0.2, 1.0, 0.4, 0.8), tasks=3, scenarios=30, seed=1) -> list[np.ndarray]:
    """Seeds whose policies differ widely (each seed's level on every task), a scenario effect
    and episode noise, clipped to scores in [0, 1]."""
    rng = np.random.default_rng(seed)
    lv = np.asarray(levels)[None, :]
    return [np.clip(lv + rng.normal(0, 0.05, (scenarios, 1)) + rng.normal(0, 0.05, (scenarios, lv.size)),
                    0, 1) for _ in range(tasks)]


def _seed_only_interval(grids: list[np.ndarray], samples=4000) -> tuple[float, float]:
    """The bootstrap over whole seeds alone: the per-seed aggregates (mean over tasks of the
    seed's IQM) resampled, their mean, the 2.5 / 97.5 percentiles."""
    per = np.array([np.mean([S.iqm(g[:, j]) for g in grids]) for j in range(grids[0].shape[1])])
    draws = per[np.random.default_rng(0).integers(0, per.size, (samples, per.size))].mean(axis=1)
    lo, hi = np.quantile(draws, [0.025, 0.975])
    return float(lo), float(hi)


def _scenario_only_width(grids: list[np.ndarray], samples=2000) -> float:
    """The old reading: scenarios resampled within each task, every seed kept on each."""
    rng = np.random.default_rng(5)
    values = np.zeros(samples)
    for g in grids:
        sc = S.scenario_draws(g.shape[0], samples, rng)
        values += S.iqm(g[sc].reshape(samples, -1), axis=1)
    lo, hi = np.quantile(values / len(grids), [0.025, 0.975])
    return float(hi - lo)


def _aggregate(rows, controller, samples=2000, seed=0, baseline=None, tasks=None) -> dict:
    return next(a for a in aggregate_rows(rows, baseline, samples, seed, tasks)
                if a["controller"] == controller)


def test_an_entrys_aggregate_interval_covers_its_seeds_spread():
    grids = _spread_entry()
    a = _aggregate(_rows(grids, "learned"), "learned")
    lo, hi = _seed_only_interval(grids)
    assert a["score_ci_low"] <= lo + 0.01 and a["score_ci_high"] >= hi - 0.01
    # Resampling within scenarios alone averages the seed effect away: far narrower.
    assert a["score_ci_high"] - a["score_ci_low"] > 2 * _scenario_only_width(grids)
    assert a["score_ci_low"] < a["score_iqm"] < a["score_ci_high"]


def test_an_entrys_aggregate_interval_does_not_depend_on_its_place_in_the_table():
    learned = _rows(_spread_entry(), "learned")
    rng = np.random.default_rng(2)
    classical = _rows([rng.uniform(0.3, 0.9, (30, 1)) for _ in range(3)], "classical")
    other = _rows(_spread_entry(levels=(0.3, 0.5, 0.7, 0.2, 0.9), seed=3), "other")
    keys = ("score_iqm", "score_ci_low", "score_ci_high")
    for entry in ("learned", "classical"):
        alone = _aggregate([r for r in learned + classical if r["controller"] == entry], entry)
        for rows in (learned + classical + other, other + classical + learned, classical + learned):
            got = _aggregate(rows, entry)
            assert [got[k] for k in keys] == [alone[k] for k in keys], entry


def test_probability_of_improvement_resamples_whole_seeds():
    rng = np.random.default_rng(4)
    base = [rng.uniform(0.3, 0.7, (30, 1)) for _ in range(3)]
    offsets = np.array([-0.3, -0.15, 0.0, 0.15, 0.3])  # mean zero: the same per-scenario means
    spread = [b + 0.02 + offsets[None, :] for b in base]
    same = [np.repeat(g.mean(axis=1, keepdims=True), 5, axis=1) for g in spread]
    p_spread = probability_of_improvement(spread, base, 2000, 0, "learned", "base")
    p_same = probability_of_improvement(same, base, 2000, 0, "learned", "base")
    assert p_spread[0] == p_same[0]  # the point estimate reads the per-scenario means
    assert p_spread[2] - p_spread[1] > 2 * (p_same[2] - p_same[1])
    assert p_spread[1] <= p_spread[0] <= p_spread[2]
    # An entry against itself: 0.5 in every resample, whatever its seeds.
    assert probability_of_improvement(spread, spread, 500, 0, "learned", "learned") == (0.5, 0.5, 0.5)
    # Through the aggregate: the same tasks paired by name, the interval the same wherever the
    # entry stands.
    rows = _rows(spread, "learned") + _rows(base, "base")
    a = _aggregate(rows, "learned", baseline="base")
    b = _aggregate(_rows(base, "base") + _rows(same, "x") + _rows(spread, "learned"), "learned",
                   baseline="base")
    assert (a["poi_vs_baseline"], a["poi_ci_low"], a["poi_ci_high"]) == pytest.approx(
        (b["poi_vs_baseline"], b["poi_ci_low"], b["poi_ci_high"]), abs=0)
    assert a["poi_vs_baseline"] == pytest.approx(p_spread[0])


def test_the_settling_comparison_resamples_whole_seeds():
    rng = np.random.default_rng(6)
    base = rng.normal(3.0, 0.3, (40, 1))
    spread = base + 0.4 + np.array([-1.0, -0.5, 0.0, 0.5, 1.0])[None, :]
    same = np.repeat(np.median(spread, axis=1, keepdims=True), 5, axis=1)
    wide = S.paired_comparison(spread, base, 2000, 1, a_label="learned", b_label="base")
    narrow = S.paired_comparison(same, base, 2000, 1, a_label="learned", b_label="base")
    # The point estimate and the Wilcoxon p read the per-scenario medians: the same.
    assert wide["median_difference"] == narrow["median_difference"] == pytest.approx(0.4, abs=0.1)
    assert wide["wilcoxon_p"] == narrow["wilcoxon_p"]
    (wl, wh), (nl, nh) = wide["median_difference_ci"], narrow["median_difference_ci"]
    assert wh - wl > 2 * (nh - nl) and wl <= wide["median_difference"] <= wh
    # One seed each: exactly the scenario-only bootstrap of the per-scenario differences.
    one = rng.normal(3.5, 0.3, (40, 1))
    d = S.paired_differences(one[:, 0], base[:, 0])
    want = S.hierarchical_bootstrap([d[:, None]], S.median, 1000, 3)[1:]
    assert S.paired_comparison(one, base, 1000, 3)["median_difference_ci"] == want


def _episode(variant, controller, scenario, **kw) -> dict:
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update({"variant": variant, "controller": controller, "scenario": scenario,
                "training_seed": 0, "failed": False, "failure": "", "success": False, "score": 0.0,
                **kw})
    return row


def test_success_apart_from_speed():
    cfg = BenchConfig.model_validate({
        "name": "s", "env": {"sensing": "fast", "resolution": 640},
        "scenarios": {"kind": "random", "n": 4, "master_seed": 4},
        "controllers": [{"name": "pid_pbvs"}, {"name": "mpc"}], "run": {"bootstrap_samples": 200},
        "variants": [{"label": "settle"}, {"label": "track", "score": "tracking",
                                            "conditions": {"ramp_mm_s": [5.0, 10.0]}}]})
    rows = [
        _episode("settle", "pid_pbvs", "a", success=True, settling_time_s=2.0, steady_state_error_mm=0.1),
        _episode("settle", "pid_pbvs", "b", success=True, settling_time_s=4.0, steady_state_error_mm=0.3),
        _episode("settle", "pid_pbvs", "c", steady_state_error_mm=5.0),  # never settled
        _episode("settle", "pid_pbvs", "d", failure="travel limit hit"),
        _episode("track", "pid_pbvs", "a", steady_state_error_mm=1.0),  # tracking never settles
        _episode("track", "pid_pbvs", "b", steady_state_error_mm=2.0),
        _episode("track", "pid_pbvs", "c", steady_state_error_mm=3.0),
        _episode("track", "pid_pbvs", "d", failure="camera reached the pipe's wall",
                 steady_state_error_mm=0.01),
        *[_episode("settle", "mpc", s, steady_state_error_mm=1.0) for s in "abcd"],
    ]
    out = {(r["variant"], r["controller"]): r for r in summary_rows(rows, cfg)}
    settle, track, none = out["settle", "pid_pbvs"], out["track", "pid_pbvs"], out["settle", "mpc"]
    assert settle["success_share"] == settle["success_rate"] == 0.5
    assert settle["completed_share"] == 0.75  # the unsettled one ran to its end
    assert settle["success_share_ci"] == settle["success_rate_ci"]
    # Over the two settled episodes only (all four would read the lower median 4.0).
    assert settle["settling_success_median_s"] == 2.0 and settle["settling_median_s"] == 4.0
    assert settle["final_error_success_median_mm"] == 0.1
    # A tracking task succeeds by completing: the failed episode is out of both.
    assert track["success_rate"] == 0.0 and track["success_share"] == track["completed_share"] == 0.75
    assert track["success_share_ci"] == track["completed_share_ci"]
    lo, hi = track["completed_share_ci"]
    assert 0.0 <= lo <= 0.75 <= hi <= 1.0 and lo < hi
    assert track["final_error_success_median_mm"] == 2.0
    assert math.isnan(track["settling_success_median_s"])
    # No success: NaN, not an error.
    assert none["success_share"] == 0.0 and none["success_share_ci"] == (0.0, 0.0)
    assert math.isnan(none["settling_success_median_s"])
    assert math.isnan(none["final_error_success_median_mm"])


def test_the_committed_learned_aggregates_cover_their_seeds_spread():
    """results/suite: SAC's aggregate interval, with seeds as units, at least as wide as a
    bootstrap over its five whole seeds (issue 39: about [0.33, 0.61] on 14 tasks)."""
    cfg = load_bench_config(ROOT / "configs" / "suite.yaml")
    scored = [v.label for v in cfg.variants if v.role == "scored"]
    with (ROOT / "results" / "suite" / "episodes.csv").open() as f:
        rows = rows_from_csv([r for r in csv.DictReader(f) if r["controller"] == "sac.suite-tuned"])
    rows = [r for r in rows if r["variant"] in scored]
    a = _aggregate(rows, "sac.suite-tuned", seed=cfg.run.seed + 101, tasks=scored)
    grids = [S.grid([r["score"] for r in rows if r["variant"] == t],
                    [r["scenario"] for r in rows if r["variant"] == t],
                    [r["training_seed"] for r in rows if r["variant"] == t]) for t in scored]
    assert all(g.shape == (30, 5) for g in grids)
    lo, hi = _seed_only_interval(grids)
    assert a["score_ci_low"] <= lo and a["score_ci_high"] >= hi
    assert a["score_ci_high"] - a["score_ci_low"] > 0.2  # the seeds' spread, not the scenarios'
