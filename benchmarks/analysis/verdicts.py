"""The suite's verdicts, as pure functions of its rows: when a difference matters, which tasks
the speed limit decides, the worst cases, and whether a ranking leans on one task.

* **Practical equivalence** (two one-sided tests read off one interval, as in clinical
  equivalence trials): a pair is *practically different* when it is significant (Holm) and its
  interval lies entirely beyond the task's ``practical_difference``, *equivalent* when its
  interval lies entirely within it, *undecided* otherwise. A significant difference smaller
  than what matters is a tie, never a win (:func:`pair_verdict`). Beside the interval, the
  pair's record of wins and losses over scenarios (:func:`pair_decision`): a record that the
  sign test finds significant (Holm) and whose direction agrees with the difference's sign is
  never undecided: ``different`` when the difference exceeds the margin, ``equivalent`` when
  not.
* **Ceiling**: a settling task whose best entry settles, at the median over its episodes,
  within two control periods of the time-optimal bound (``CEILING_TOLERANCE`` periods of
  floating-point slack: a gap of exactly two periods computes as 2.0000000000000018) measures
  the speed limit, not the controllers; it stays as a sanity check, flagged.
* **Seeds**: a learned entry's aggregate per training seed (each seed one trained policy).
* **What a task adds**: the Kendall tau between the entries' order on a task and their order
  by the mean of the other scored tasks (1: the task ranks as the others do, so it adds no new
  order; low or negative: it ranks otherwise), and whether every pair of the task is a tie.
* **Worst cases**: the mean of the worst 10 % of an entry's scenario scores (CVaR), each
  scenario's score the mean over training seeds.
* **Leave one task out**: the aggregate's ranking recomputed without each scored task in turn.
"""

from __future__ import annotations

import math
import warnings
from collections import defaultdict

import numpy as np

from pipealign.benchmarks.analysis.aggregate import score_grids
from pipealign.benchmarks.analysis.stats import cvar, iqm, median

CEILING_PERIODS = 2.0  # within this many control periods of the bound: the speed limit decides
CEILING_TOLERANCE = 1e-9  # periods: a gap of exactly two periods computes as 2.0000000000000018
WORST_SHARE = 0.1


def pair_verdict(low: float, high: float, significant: bool, margin: float) -> str:
    """``different``, ``equivalent`` or ``undecided`` for a difference's interval."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return "undecided"
    if significant and (low > margin or high < -margin):
        return "different"
    if -margin <= low and high <= margin:
        return "equivalent"
    return "undecided"


def pair_decision(low: float, high: float, significant: bool, margin: float, difference: float,
                  record_significant: bool, wins: int, losses: int) -> tuple[str, str]:
    """(verdict, decided_by) of a pair: ``different`` by the interval when it is significant and
    lies entirely beyond ``margin``; else, when the sign test of the record is significant and
    its direction agrees with the difference's sign (wins > losses exactly when
    ``difference`` > 0; a difference of 0 agrees with no record; the caller asks it only of
    one-seed entries), ``different`` when
    ``|difference|`` > ``margin`` and ``equivalent`` otherwise, by the sign test; else the
    interval's ``equivalent`` or ``undecided`` (``decided_by`` then ``interval`` or empty)."""
    if not (math.isfinite(low) and math.isfinite(high) and math.isfinite(difference)):
        return "undecided", ""
    if significant and (low > margin or high < -margin):
        return "different", "interval"
    if record_significant and wins != losses and np.sign(wins - losses) == np.sign(difference):
        return ("different" if abs(difference) > margin else "equivalent"), "sign test"
    verdict = pair_verdict(low, high, False, margin)
    return verdict, "interval" if verdict == "equivalent" else ""


def at_ceiling(gap_periods: float) -> bool:
    """Whether a task's best gap to the bound (:func:`ceiling_gaps`) is within the ceiling."""
    return gap_periods <= CEILING_PERIODS + CEILING_TOLERANCE


def ceiling_gaps(rows: list[dict], controllers: list[str], periods_s: dict[str, float],
                 settling_tasks: list[str]) -> dict[str, float]:
    """Per settling task: the best entry's median, over its episodes, of the first segment's
    settling time minus its time-optimal bound, in control periods (``inf`` when the median
    episode never settles)."""
    out = {}
    for task in settling_tasks:
        best = math.inf
        for c in controllers:
            gaps = [r["settling_time_s"] - r["oracle_settling_s"] for r in rows
                    if r["variant"] == task and r["controller"] == c]
            gaps = [g if math.isfinite(g) else math.inf for g in gaps]
            if gaps:
                best = min(best, median(np.asarray(gaps, float)))  # the lower median, as stats.py's
        out[task] = best / periods_s[task]
    return out


def worst_case(rows: list[dict], task: str, controller: str, share: float = WORST_SHARE) -> float:
    """The mean of the worst ``share`` of the controller's scenario scores on ``task``."""
    grids = score_grids([r for r in rows if r["variant"] == task], controller)
    return cvar(grids[0].mean(axis=1), share) if grids else math.nan


def leave_one_out(task_scores: dict[tuple[str, str], float], tasks: list[str],
                  controllers: list[str]) -> list[dict]:
    """The ranking by the mean of per-task scores with every task, then without each in turn:
    ``{"left_out", "leader", "ranking"}`` rows (``left_out`` None for all tasks)."""
    def ranking(kept: list[str]) -> list[str]:
        mean = {c: float(np.mean([task_scores[(t, c)] for t in kept])) for c in controllers}
        return sorted(controllers, key=lambda c: (-mean[c] if math.isfinite(mean[c]) else math.inf, c))

    out = []
    for left in [None, *tasks]:
        order = ranking([t for t in tasks if t != left])
        out.append({"left_out": left, "leader": order[0], "ranking": order})
    return out


def seed_aggregates(rows: list[dict], tasks: list[str]) -> dict[str, dict[int, float]]:
    """Per controller with more than one training seed, each seed's aggregate: the mean over
    ``tasks`` of the IQM of that seed's episode scores on the task (NaN where a seed has no
    episode on a task, or a score is undefined)."""
    scores: dict[tuple, list[float]] = defaultdict(list)
    seeds: dict[str, set] = defaultdict(set)
    for r in rows:
        seeds[r["controller"]].add(r["training_seed"])
        if r["variant"] in tasks:
            scores[(r["controller"], r["training_seed"], r["variant"])].append(r["score"])
    return {c: {s: float(np.mean([iqm(scores.get((c, s, t), [])) for t in tasks])) for s in sorted(own)}
            for c, own in seeds.items() if len(own) > 1}


def rank_agreement(task_scores: dict[tuple[str, str], float], tasks: list[str], scored: list[str],
                   controllers: list[str]) -> dict[str, float]:
    """Per task, the Kendall tau (tau-b: ties allowed) between the entries' scores on the task
    and their mean over the other scored tasks; NaN when fewer than two entries have both, when
    either order is one tie (every entry the same), or when no other scored task exists."""
    out = {}
    for task in tasks:
        others = [t for t in scored if t != task]
        x, y = [], []
        for c in controllers:
            mine = task_scores.get((task, c), math.nan)
            rest = [task_scores.get((t, c), math.nan) for t in others]
            if others and math.isfinite(mine) and all(math.isfinite(v) for v in rest):
                x.append(mine)
                y.append(float(np.mean(rest)))
        tau = math.nan
        if len(x) > 1:
            with warnings.catch_warnings():  # a constant order: NaN, said in the docstring
                warnings.simplefilter("ignore")
                from scipy import stats  # imported here: 0.8 s a process, paid only by the tests that need it
                tau = float(stats.kendalltau(x, y).statistic)
        out[task] = tau
    return out


def ties_every_pair(discrimination: list[dict], task: str) -> bool:
    """Whether every pair of ``task`` reads ``equivalent`` (none in the table: False)."""
    verdicts = [d["verdict"] for d in discrimination if d["task"] == task]
    return bool(verdicts) and all(v == "equivalent" for v in verdicts)
