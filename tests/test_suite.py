"""The suite's tables: per-task scores, discrimination with Holm's step-down, the leaderboard."""

import csv

import numpy as np
import pytest

from pipealign.benchmarks.analysis.suite import ALPHA, bootstrap_p, discrimination_rows
from pipealign.benchmarks.reports import report
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.running.provenance import provenance
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.envs.world.conditions import Conditions, apply_conditions
from pipealign.envs.world.scenario import random_scenarios


def _rows(task, controller, scores, seeds=(0,)):
    return [{"variant": task, "controller": controller, "scenario": f"s{i:02d}", "training_seed": s,
             "failed": False, "score": v}
            for i, v in enumerate(scores) for s in seeds]


def test_a_better_controller_differs_and_equal_ones_do_not():
    rng = np.random.default_rng(0)
    base = rng.uniform(0.3, 0.7, 25)
    rows = (_rows("t", "a", base) + _rows("t", "b", base + 0.2 + rng.normal(0, 0.02, 25))
            + _rows("t", "c", base))
    disc = discrimination_rows(rows, ["a", "b", "c"], 4000, 1)
    out = {(r["controller_a"], r["controller_b"]): r for r in disc}
    assert out[("a", "b")]["significant"] and out[("b", "c")]["significant"]
    assert out[("a", "b")]["iqm_difference"] == pytest.approx(-0.2, abs=0.02)
    assert not out[("a", "c")]["significant"] and out[("a", "c")]["iqm_difference"] == 0.0
    assert out[("a", "c")]["verdict"] == "equivalent" and out[("a", "c")]["ties"] == 25
    # Holm's step-down: a-b and b-c tie at p = 0, so both get the strictest level, alpha / 3
    # (in either order); the last gets alpha / 1.
    assert out[("a", "b")]["p_bootstrap"] == out[("b", "c")]["p_bootstrap"] == 0.0
    levels = sorted(r["ci_level"] for r in out.values())
    assert levels == pytest.approx([1 - ALPHA, 1 - ALPHA / 3, 1 - ALPHA / 3])


def test_holm_keeps_the_first_failing_level_and_stops():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.3, 0.7, 12)
    rows = (_rows("t", "a", base) + _rows("t", "b", base + rng.normal(0, 0.05, 12))
            + _rows("t", "c", base + rng.normal(0, 0.05, 12)))
    out = discrimination_rows(rows, ["a", "b", "c"], 2000, 3)
    assert not any(r["significant"] for r in out)
    assert [r["ci_level"] for r in out] == pytest.approx([1 - ALPHA / 3] * 3)


def test_undefined_scores_stay_out_of_the_family_and_scores_are_read_from_the_rows():
    rng = np.random.default_rng(4)
    base = rng.uniform(0.3, 0.7, 20)
    rows = (_rows("t", "a", base) + _rows("t", "b", base + 0.3)
            + _rows("t", "c", np.where(np.arange(20) == 3, np.nan, base)))
    disc = discrimination_rows(rows, ["a", "b", "c"], 2000, 5)
    out = {(r["controller_a"], r["controller_b"]): r for r in disc}
    assert np.isnan(out[("a", "c")]["p_bootstrap"]) and not out[("a", "c")]["significant"]
    # The one defined pair is a family of one.
    assert out[("a", "b")]["significant"] and out[("a", "b")]["ci_level"] == pytest.approx(1 - ALPHA)
    # A tracking row's own score, not a settling score recomputed from its columns.
    assert out[("a", "b")]["iqm_difference"] == pytest.approx(-0.3)
    assert np.isnan(out[("a", "c")]["sign_p"]) and out[("a", "c")]["verdict"] == "undecided"


def test_the_bootstrap_p_counts_ties_at_zero_half():
    assert bootstrap_p(np.zeros(100)) == 1.0
    # Half the draws at 0, half above: P(d < 0) + P(d = 0) / 2 = 0.25, so p = 0.5 (twice the
    # smaller tail with the ties counted whole would give 1).
    assert bootstrap_p(np.r_[np.zeros(50), np.ones(50)]) == pytest.approx(0.5)
    assert bootstrap_p(np.ones(100)) == 0.0 and np.isnan(bootstrap_p(np.r_[1.0, np.nan]))


def test_log_spaced_vibration_frequencies():
    cond = Conditions(vibration_hz=(0.2, 4.0), vibration_mm=(1.0, 1.0), vibration_spacing="log")
    sc = random_scenarios(1, 1, 12.0).scenarios[0]
    f = [apply_conditions(cond, sc, [i], 12.0).disturbances[0].frequency_hz for i in range(400)]
    assert np.median(f) == pytest.approx(np.sqrt(0.2 * 4.0), rel=0.15)


def test_a_suite_writes_its_tables(tmp_path):
    doc = {"name": "mini", "env": {"sensing": "fast", "resolution": 640},
           "scenarios": {"kind": "random", "n": 4, "master_seed": 77},
           "controllers": [{"name": "pid_pbvs"}, {"name": "mpc"}],
           "variants": [{"label": "nominal", "purpose": "the plain task"},
                        {"label": "ramp", "score": "tracking", "kept_because": "drift is common",
                         "conditions": {"ramp_mm_s": [5.0, 10.0]}, "practical_difference": 0.05},
                        {"label": "large", "role": "diagnostic",
                         "conditions": {"offset_radius_mm": [200.0, 300.0]}}],
           "run": {"report": "suite", "baseline": "pid_pbvs", "bootstrap_samples": 200}}
    cfg = BenchConfig.model_validate(doc)
    results = runner.run(cfg, tmp_path / "store", progress=False)
    report.write_outputs(tmp_path / "out", cfg, results, runner.oracle_bounds(cfg), "h",
                         provenance(["t"]))
    summary = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    lead = ["task", "controller", "score", "score_ci_low", "score_ci_high", "settled_share"]
    assert list(summary[0])[:6] == lead
    assert {r["task"] for r in summary} == {"nominal", "ramp", "large"}
    ramp = [float(r["score"]) for r in summary if r["task"] == "ramp" and r["controller"] == "mpc"]
    assert 0.5 < ramp[0] <= 1.0  # a ramp is tracked
    disc = list(csv.DictReader((tmp_path / "out" / "discrimination.csv").open()))
    assert [(r["task"], r["controller_a"], r["controller_b"]) for r in disc] == [
        ("nominal", "pid_pbvs", "mpc"), ("ramp", "pid_pbvs", "mpc"), ("large", "pid_pbvs", "mpc")]
    assert [float(r["practical_difference"]) for r in disc] == [0.02, 0.05, 0.02]
    for r in disc:  # the verdict follows from the row's own interval, record and margin
        lo, hi, m = float(r["ci_low"]), float(r["ci_high"]), float(r["practical_difference"])
        delta, wins, losses = float(r["iqm_difference"]), int(r["wins"]), int(r["losses"])
        record = float(r["sign_p_holm"]) < ALPHA and np.sign(wins - losses) == np.sign(delta) != 0
        want = ("different" if r["significant"] == "True" and (lo > m or hi < -m)
                else ("different" if abs(delta) > m else "equivalent") if record
                else "equivalent" if -m <= lo and hi <= m else "undecided")
        assert r["verdict"] == want
        assert int(r["wins"]) + int(r["losses"]) + int(r["ties"]) == int(r["pairs"])
        assert (r["practically_different"], r["equivalent"]) == (
            str(want == "different"), str(want == "equivalent"))
    board = (tmp_path / "out" / "leaderboard.md").read_text()
    assert "**aggregate (2 tasks)**" in board and "P(better than pid_pbvs)" in board
    assert "averages the 2 scored tasks (nominal, ramp)" in board and "| large |" in board
    assert "Worst cases" in board and "left out" in board
    # The aggregate is the mean of the scored tasks' IQMs, recomputed from episodes.csv.
    from pipealign.benchmarks.analysis.stats import iqm

    rows = list(csv.DictReader((tmp_path / "out" / "episodes.csv").open()))
    agg = {r["controller"]: r for r in csv.DictReader((tmp_path / "out" / "aggregate.csv").open())}
    for c in ("pid_pbvs", "mpc"):
        per_task = [iqm([float(r["score"]) for r in rows if r["controller"] == c and r["variant"] == v])
                    for v in ("nominal", "ramp")]
        assert float(agg[c]["score_iqm"]) == pytest.approx(np.mean(per_task), abs=1e-6)
        assert agg[c]["variants"] == "2"
    # The hash ignores the words and what only the verdicts read.
    words = BenchConfig.model_validate({**doc, "variants": [{"label": "nominal"}, {
        "label": "ramp", "score": "tracking", "conditions": {"ramp_mm_s": [5.0, 10.0]}},
        {"label": "large", "conditions": {"offset_radius_mm": [200.0, 300.0]}}]})
    assert words.config_hash == cfg.config_hash


def test_tuning_on_a_subset_of_tasks_names_unknown_ones_and_reads_its_set(tmp_path):
    from pipealign.benchmarks.jobs.tune import split_config
    from pipealign.benchmarks.spec.config import load_bench_config

    doc = {"name": "t", "env": {"sensing": "image", "resolution": 640},
           "scenarios": {"kind": "random", "n": 2, "master_seed": 5},
           "controllers": [{"name": "pid_pbvs"}],
           "variants": [{"label": "a"}, {"label": "b", "conditions": {"latency_steps": [1, 2]}}],
           "tuning": {"master_seed": 6, "variants": ["b"], "env": {"sensing": "fast"}, "set": "s"}}
    split = split_config(BenchConfig.model_validate(doc), "pid_pbvs")
    assert [v.label for v in split.variants] == ["b"] and split.env.sensing == "fast"
    with pytest.raises(ValueError, match=r"tuning.variants: \['c'\]"):
        BenchConfig.model_validate({**doc, "tuning": {**doc["tuning"], "variants": ["c"]}})
    (tmp_path / "tuned" / "s").mkdir(parents=True)
    (tmp_path / "tuned" / "s" / "pid_pbvs.yaml").write_text(
        "controller: pid_pbvs\nparams: {gains: manual, kp: 2.5}\n")
    import yaml

    (tmp_path / "c.yaml").write_text(yaml.safe_dump({**doc, "controllers": [
        {"name": "pid_pbvs", "params": "tuned", "tuned_set": "s"}]}))
    cfg = load_bench_config(tmp_path / "c.yaml")
    assert cfg.controllers[0].tuned_from == "tuned/s/pid_pbvs.yaml"
    assert cfg.controllers[0].typed_configs()[0][1].kp == 2.5


def test_the_committed_aggregate_is_the_mean_of_the_scored_tasks_iqms():
    """results/suite/aggregate.csv recomputed from its own episodes.csv: each entry's aggregate
    is the mean over the scored tasks (the diagnostic ones left out) of the task's IQM."""
    import json
    from pathlib import Path

    from pipealign.benchmarks.analysis.stats import iqm

    folder = Path(__file__).resolve().parents[1] / "results" / "suite"
    cfg = json.loads((folder / "run.json").read_text())["config"]
    scored = [v["label"] for v in cfg["variants"] if v.get("role", "scored") == "scored"]
    assert 0 < len(scored) < len(cfg["variants"])  # rotated-rig is a diagnostic
    rows = list(csv.DictReader((folder / "episodes.csv").open()))
    for a in csv.DictReader((folder / "aggregate.csv").open()):
        per_task = [iqm([float(r["score"]) for r in rows
                         if r["controller"] == a["controller"] and r["variant"] == t]) for t in scored]
        got = float(a["score_iqm"])  # the csv keeps 6 decimals
        assert got == pytest.approx(np.mean(per_task), abs=1e-6), a["controller"]
        assert int(a["variants"]) == len(scored)
