"""The suite's paired verdict (IQM difference, crossed bootstrap, sign test beside it), the
ceiling's tolerance, a learned entry's seeds and what each task adds, on hand-made scores and on
the committed suite's episodes."""

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.analysis.episodes import rows_from_csv
from pipealign.benchmarks.analysis.stats import iqm
from pipealign.benchmarks.analysis.suite import discrimination_rows
from pipealign.benchmarks.analysis.verdicts import (
    CEILING_PERIODS,
    at_ceiling,
    ceiling_gaps,
    pair_decision,
    rank_agreement,
    seed_aggregates,
    ties_every_pair,
)

ROOT = Path(__file__).resolve().parents[1]


def _rows(task, controller, scores):
    """Episode rows of ``scores``: one per scenario (1-D) or a (scenarios, seeds) grid."""
    g = np.asarray(scores, float)
    g = g[:, None] if g.ndim == 1 else g
    return [{"variant": task, "controller": controller, "scenario": f"s{i:02d}",
             "training_seed": k, "failed": False, "score": float(g[i, k])}
            for i in range(g.shape[0]) for k in range(g.shape[1])]


def _pairs(disc):
    return {(r["task"], r["controller_a"], r["controller_b"]): r for r in disc}


def test_a_one_sided_record_with_ties_at_zero_is_different():
    """heavy-pipe's shape: A settles 17 of 30 scenarios, B none; 13 ties at 0, no loss."""
    rng = np.random.default_rng(0)
    a = np.zeros(30)
    a[rng.permutation(30)[:17]] = rng.uniform(0.19, 0.72, 17)
    b = np.zeros(30)
    r = discrimination_rows(_rows("t", "a", a) + _rows("t", "b", b), ["a", "b"], 2000, 0)[0]
    assert (r["wins"], r["losses"], r["ties"]) == (17, 0, 13)
    assert r["verdict"] == "different" and r["iqm_difference"] > 0.02
    assert r["iqm_difference"] == pytest.approx(iqm(a))  # the cells' own statistic
    # The old rule, the median of the per-scenario differences: a resampled median is 0 when
    # 15 or more of the 30 draws are ties, so its interval reaches 0 and the pair was undecided.
    sc = np.random.default_rng(0).integers(0, 30, (2000, 30))
    medians = np.median((a - b)[sc], axis=1)
    assert np.quantile(medians, 0.025, method="inverted_cdf") == 0.0
    assert np.mean(medians == 0) > 0.1


@pytest.mark.parametrize("seed", [0, 1, 7, 2024, 99991])
def test_identical_entries_get_identical_rows_whatever_the_seed_and_order(seed):
    rng = np.random.default_rng(seed + 5)
    rows = []
    for task, shift in (("t1", 0.01), ("t2", 0.04), ("t3", 0.0)):
        base = rng.uniform(0.3, 0.9, 30)
        rows += _rows(task, "a", base) + _rows(task, "a2", base)  # identical, two labels
        rows += _rows(task, "c", base + shift + rng.normal(0, 0.03, 30))
        rows += _rows(task, "d", base - 0.1 + rng.normal(0, 0.02, 30))
    seen = {}
    for order in (["a", "a2", "c", "d"], ["a2", "a", "c", "d"], ["c", "d", "a2", "a"]):
        out = _pairs(discrimination_rows(rows, order, 1000, seed))
        for task in ("t1", "t2", "t3"):
            for third in ("c", "d"):
                first = order.index("a") < order.index(third)
                row = {x: out[(task, x, third) if first else (task, third, x)] for x in ("a", "a2")}
                mine, twin = ({k: v for k, v in row[x].items() if not k.startswith("controller")}
                              for x in ("a", "a2"))
                assert mine == twin, (task, third, order)
                seen.setdefault((task, third, first), mine)
                assert seen[(task, third, first)] == mine  # the same row in any order
            pair = out.get((task, "a", "a2")) or out[(task, "a2", "a")]
            assert pair["verdict"] == "equivalent" and pair["iqm_difference"] == 0.0


def test_a_learned_entrys_seeds_are_units_of_its_interval():
    rng = np.random.default_rng(3)
    base = rng.uniform(0.4, 0.8, 30)
    seed_effect = np.array([-0.15, 0.10, -0.12, 0.12, 0.05])  # two poor policies of five
    learned = base[:, None] + seed_effect[None, :] + rng.normal(0, 0.01, (30, 5))
    classical = base - 0.05
    crossed = discrimination_rows(_rows("t", "learned", learned) + _rows("t", "pid", classical),
                                  ["learned", "pid"], 2000, 1)[0]
    # The same episodes with every (scenario, seed) taken as a scenario of one seed.
    pooled = _rows("t", "learned", learned.ravel()) + _rows("t", "pid", np.repeat(classical, 5))
    flat = discrimination_rows(pooled, ["learned", "pid"], 2000, 1)[0]
    # (the same Delta but for the IQM's trimming of 30 against 150 values)
    assert crossed["iqm_difference"] == pytest.approx(flat["iqm_difference"], abs=0.005)
    width, flat_width = crossed["ci_high"] - crossed["ci_low"], flat["ci_high"] - flat["ci_low"]
    assert width > 2 * flat_width
    # The seeds' spread (a seed 0.15 below to 0.12 above) lies within the pair's interval.
    assert crossed["ci_low"] < crossed["iqm_difference"] - 0.05
    assert crossed["ci_high"] > crossed["iqm_difference"] + 0.05


@pytest.mark.parametrize("args, want", [
    # low, high, significant, margin, delta, record significant, wins, losses
    ((-0.1, 0.2, False, 0.02, 0.01, True, 30, 0), ("equivalent", "sign test")),  # tiny, consistent
    ((-0.1, 0.2, False, 0.02, 0.05, True, 30, 0), ("different", "sign test")),
    ((-0.1, 0.2, False, 0.02, -0.05, True, 30, 0), ("undecided", "")),  # the record contradicts
    ((-0.01, 0.01, False, 0.02, -0.005, True, 30, 0), ("equivalent", "interval")),
    ((-0.1, 0.2, False, 0.02, 0.0, True, 30, 0), ("undecided", "")),  # 0 agrees with no record
    ((-0.1, 0.2, False, 0.02, 0.05, False, 30, 0), ("undecided", "")),
    ((0.03, 0.2, True, 0.02, 0.1, False, 12, 10), ("different", "interval")),
    ((math.nan, math.nan, False, 0.02, math.nan, True, 30, 0), ("undecided", "")),
])
def test_the_verdict_rule(args, want):
    assert pair_decision(*args) == want


def test_a_learned_entrys_consistent_record_does_not_decide_its_pair():
    """Seeds far apart whose mean beats B by a hair in every scenario: the record is consistent
    over scenarios, but another training run could land anywhere in the seeds' spread, so only
    the interval (which holds that spread) may decide: undecided. The same per-scenario means
    as one seed are consistent and small: not different."""
    rng = np.random.default_rng(8)
    base = rng.uniform(0.55, 0.65, 30)
    spread = np.array([-0.2, -0.1, 0.0, 0.1, 0.2])  # seeds far apart, their mean 0
    tiny = base[:, None] + 0.005 + spread[None, :]  # every scenario's seed mean 0.005 above
    r = discrimination_rows(_rows("t", "a", tiny) + _rows("t", "b", base), ["a", "b"], 2000, 2)[0]
    # Consistent over scenarios (the record is reported), but never tested: not a one-seed pair.
    assert (r["wins"], r["losses"]) == (30, 0) and r["sign_p"] < 1e-6 and math.isnan(r["sign_p_holm"])
    assert not r["ci_low"] >= -0.02 or not r["ci_high"] <= 0.02  # the interval alone: undecided
    assert abs(r["iqm_difference"]) < 0.02
    assert (r["verdict"], r["decided_by"]) == ("undecided", "")
    one = discrimination_rows(_rows("t", "a", tiny.mean(axis=1)) + _rows("t", "b", base), ["a", "b"],
                              2000, 2)[0]
    assert one["verdict"] == "equivalent"
    # Most scenarios a hair worse, a few much better: the record says B, the IQMs say A.
    c = base - 0.001
    c[np.argsort(base)[12:18]] += 0.4  # middle scenarios, inside both IQMs' windows
    r = discrimination_rows(_rows("t", "c", c) + _rows("t", "b", base), ["c", "b"], 2000, 2)[0]
    assert (r["wins"], r["losses"]) == (6, 24) and r["sign_p_holm"] < 0.05
    assert r["iqm_difference"] > 0
    assert r["decided_by"] != "sign test"
    lo, hi, m = r["ci_low"], r["ci_high"], r["practical_difference"]
    assert r["verdict"] == ("different" if r["significant"] and (lo > m or hi < -m)
                            else "equivalent" if -m <= lo and hi <= m else "undecided")


def test_evaluated_pairs_draw_as_they_would_in_the_whole_table():
    rng = np.random.default_rng(4)
    rows = []
    for c, shift in (("a", 0.0), ("b", 0.03), ("c", 0.1), ("new", 0.05)):
        rows += _rows("t", c, rng.uniform(0.3, 0.8, (20, 3 if c == "new" else 1)) + shift)
    whole = _pairs(discrimination_rows(rows, ["a", "b", "c", "new"], 1000, 6))
    mine = _pairs(discrimination_rows(rows, ["a", "b", "c", "new"], 1000, 6, pairs_with="new"))
    assert set(mine) == {k for k in whole if "new" in k}
    for k, r in mine.items():
        assert (r["iqm_difference"], r["p_bootstrap"], r["wins"]) == (
            whole[k]["iqm_difference"], whole[k]["p_bootstrap"], whole[k]["wins"])


def test_the_ceiling_allows_for_rounding():
    assert at_ceiling(2.0000000000000018) and at_ceiling(CEILING_PERIODS)
    assert not at_ceiling(2.001) and not at_ceiling(math.inf)
    # A gap of exactly two 20 ms periods, as the floats compute it.
    rows = [{"variant": "p", "controller": "a", "settling_time_s": 1.0 + 0.04, "oracle_settling_s": 1.0}]
    gap = ceiling_gaps(rows, ["a"], {"p": 0.02}, ["p"])["p"]
    assert gap > CEILING_PERIODS and at_ceiling(gap)


def test_seed_aggregates_average_each_seeds_task_iqms():
    rows = []
    for task, shift in (("t1", 0.0), ("t2", 0.1), ("diag", 0.5)):
        for seed, level in ((0, 0.2), (1, 0.6)):
            for i, v in enumerate([0.0, level, level, 1.0]):  # IQM: the middle two, `level`
                rows.append({"variant": task, "controller": "learned", "training_seed": seed,
                             "scenario": f"s{i}", "score": v + shift})
        rows += [{"variant": task, "controller": "pid", "training_seed": 0, "scenario": f"s{i}",
                  "score": 0.5} for i in range(4)]
    got = seed_aggregates(rows, ["t1", "t2"])
    assert set(got) == {"learned"}  # one seed: no per-seed row
    assert got["learned"] == pytest.approx({0: 0.25, 1: 0.65})
    assert math.isnan(seed_aggregates(rows, ["t1", "nowhere"])["learned"][0])


def test_rank_agreement_and_ties():
    scores = {}
    for task, values in (("t1", (0.9, 0.5, 0.1)), ("t2", (0.8, 0.6, 0.2)), ("t3", (0.1, 0.5, 0.9)),
                         ("flat", (0.0, 0.0, 0.0))):
        scores.update({(task, c): v for c, v in zip("abc", values, strict=True)})
    tau = rank_agreement(scores, ["t1", "t2", "t3", "flat"], ["t1", "t2", "t3"], list("abc"))
    # t3 against the mean of t1 and t2 (0.85, 0.55, 0.15): the reverse order.
    assert tau["t3"] == pytest.approx(-1.0)
    # t1 against the mean of t2 and t3 (0.45, 0.55, 0.55): two discordant pairs, one tied in
    # the mean; tau-b = (0 - 2) / sqrt(3 * 2).
    assert tau["t1"] == pytest.approx(-2 / math.sqrt(6))
    assert math.isnan(tau["flat"])  # every entry the same: no order
    disc = [{"task": "x", "verdict": "equivalent"}, {"task": "x", "verdict": "equivalent"},
            {"task": "y", "verdict": "equivalent"}, {"task": "y", "verdict": "undecided"}]
    assert ties_every_pair(disc, "x") and not ties_every_pair(disc, "y")
    assert not ties_every_pair(disc, "z")


@pytest.fixture(scope="module")
def committed():
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.controllers import controller_class

    cfg = load_bench_config(ROOT / "configs" / "suite.yaml")
    with (ROOT / "results" / "suite" / "episodes.csv").open() as f:
        rows = rows_from_csv(list(csv.DictReader(f)))
    keys = [c.key for c in cfg.controllers if not controller_class(c.name).uses_ground_truth]
    margins = {v.label: v.practical_difference for v in cfg.variants}
    disc = discrimination_rows(rows, keys, cfg.run.bootstrap_samples, cfg.run.seed + 211, margins)
    return rows, keys, disc


def test_the_committed_heavy_pipe_separates_mpc_from_every_entry_that_never_settles(committed):
    rows, keys, disc = committed
    heavy = [r for r in rows if r["variant"] == "heavy-pipe"]
    zero = [c for c in keys if all(r["score"] == 0 for r in heavy if r["controller"] == c)]
    assert len(zero) >= 3 and "mpc.tuned" not in zero
    out = _pairs(disc)
    seeds = {c: {r["training_seed"] for r in heavy if r["controller"] == c} for c in zero}
    for c in zero:
        r = out.get(("heavy-pipe", "mpc.tuned", c)) or out[("heavy-pipe", c, "mpc.tuned")]
        if len(seeds[c]) == 1:  # a one-seed entry: decided (the interval or the sign test)
            assert r["verdict"] == "different", c
        else:  # a learned entry's seeds widen its interval under Holm over the task's 28 pairs
            assert r["verdict"] in ("different", "undecided"), c


def test_the_committed_tuned_proportional_laws_get_the_same_verdicts(committed):
    _, keys, disc = committed
    out = _pairs(disc)

    def verdict(task, a, b):
        return (out.get((task, a, b)) or out[(task, b, a)])["verdict"]

    tasks = list(dict.fromkeys(r["task"] for r in disc))
    others = [c for c in keys if c not in ("pid_pbvs.tuned", "ibvs.tuned")]
    for task, c in itertools.product(tasks, others):
        assert verdict(task, "pid_pbvs.tuned", c) == verdict(task, "ibvs.tuned", c), (task, c)


def test_the_leaderboard_shows_success_seeds_the_ceiling_and_why_each_task_stays():
    from pipealign.benchmarks.analysis.suite import leaderboard
    from pipealign.benchmarks.spec.config import BenchConfig

    cfg = BenchConfig.model_validate({
        "name": "m", "env": {"sensing": "fast", "resolution": 640},
        "scenarios": {"kind": "random", "n": 4, "master_seed": 1},
        "controllers": [{"name": "pid_pbvs"}, {"name": "mpc"}],
        "variants": [{"label": "nominal", "kept_because": "the reference task"},
                     {"label": "drift", "score": "tracking", "conditions": {"ramp_mm_s": [1.0, 2.0]}},
                     {"label": "odd", "role": "diagnostic"}],
        "run": {"report": "suite", "baseline": "pid_pbvs"}})
    period = cfg.variant_env(cfg.variants[0]).plant()[1]
    rows = []
    for task in ("nominal", "drift", "odd"):
        for i in range(4):
            rows.append({"variant": task, "controller": "pid", "scenario": f"s{i}", "training_seed": 0,
                         "score": 0.9, "settling_time_s": 1.0 + 2 * period, "oracle_settling_s": 1.0})
            for seed, score in ((0, 0.8), (1, 0.4)):
                rows.append({"variant": task, "controller": "learned", "scenario": f"s{i}",
                             "training_seed": seed, "score": score, "settling_time_s": 3.0,
                             "oracle_settling_s": 1.0})
    summary = [{"task": t, "controller": "pid", "score": 0.9, "score_ci_low": 0.85, "score_ci_high": 0.95,
                "settled_share": 1.0, "success_share": 1.0, "success_share_ci": (1.0, 1.0),
                "settling_success_median_s": 1.04, "final_error_success_median_mm": 0.031}
               for t in ("nominal", "drift", "odd")]
    summary += [{"task": t, "controller": "learned", "score": 0.6, "score_ci_low": 0.4, "score_ci_high": 0.8,
                 "settled_share": 0.7, "success_share": 0.7,
                 "success_share_ci": "[0.500000, 0.900000]",  # a committed summary.csv read back
                 "settling_success_median_s": 3.0, "final_error_success_median_mm": math.nan}
                for t in ("nominal", "drift")]
    summary.append({"task": "odd", "controller": "learned", "score": 0.6, "score_ci_low": 0.4,
                    "score_ci_high": 0.8, "settled_share": 0.7})  # before the success keys
    aggregate = [{"controller": c, "score_iqm": s, "score_ci_low": s, "score_ci_high": s,
                  "poi_vs_baseline": math.nan, "poi_ci_low": math.nan, "poi_ci_high": math.nan}
                 for c, s in (("pid", 0.9), ("learned", 0.6))]
    disc = [{"task": t, "verdict": "different"} for t in ("nominal", "drift")] + [
        {"task": "odd", "verdict": "equivalent"}]
    text, board = leaderboard(cfg, summary, aggregate, disc, ["learned", "pid"], rows)
    # A gap of two periods, as the floats compute it, is at the ceiling.
    assert ("| nominal | 0.90 [0.85, 0.95] · 100 % | 0.60 [0.40, 0.80] · 70 % | 1 | 0 | 0 "
            "| yes (2.0 periods) |") in text
    assert "| odd | 0.90 [0.85, 0.95] · 100 % | 0.60 [0.40, 0.80] · - |" in text
    # A tracking task never settles: its cells carry no settling time.
    assert "| drift (tracking) | 100 % [100, 100] · 0.03 mm | 70 % [50, 90] · - mm |" in text
    assert "| learned | 0.80 | 0.40 | 0.60 | 0.40 (0.40-0.80) |" in text  # the scored tasks' seeds
    assert "| pid |" not in text.split("Learned entries by training seed")[1].split("Worst")[0]
    assert "- **nominal**: the reference task" in text
    assert "- **drift**: no reason was given (kept_because)" in text and "- **odd**" not in text
    assert "| odd | diagnostic | 1.00 | yes |" in text  # ranks as the scored tasks do
    first = {(r["task"], r["controller"]): r for r in board}
    assert first[("drift", "learned")]["success_ci_low"] == 0.5
    assert first[("drift", "learned")]["settling_success_median_s"] == 3.0
    assert math.isnan(first[("odd", "learned")]["success_share"])
    assert "rank_agreement_tau" in first[("nominal", "pid")]


def test_a_one_seed_pairs_sign_test_does_not_depend_on_the_learned_entries_beside_it():
    """The sign test's Holm family is the pairs it may decide (one-seed entries'): adding learned
    entries to the table leaves a one-seed pair's adjusted p and verdict as they were."""
    rng = np.random.default_rng(3)
    a = rng.uniform(0.5, 0.7, 30)
    b = a - 0.03 * (rng.uniform(size=30) > 0.3)  # a consistent record, 0.02-0.03 in size
    rows = _rows("t", "a", a) + _rows("t", "b", b)
    alone = discrimination_rows(rows, ["a", "b"], 1000, 4)[0]
    learned = [_rows("t", f"l{k}", rng.uniform(0.0, 1.0, (30, 5))) for k in range(4)]
    crowd = discrimination_rows(rows + sum(learned, []), ["a", "b", "l0", "l1", "l2", "l3"], 1000, 4)
    beside = _pairs(crowd)[("t", "a", "b")]
    assert beside["sign_p_holm"] == alone["sign_p_holm"] and beside["verdict"] == alone["verdict"]
    assert all(math.isnan(r["sign_p_holm"]) for r in crowd if "l0" in (r["controller_a"], r["controller_b"]))
