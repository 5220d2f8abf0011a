"""The suite's verdicts, as pure functions of its rows: when a difference matters, which tasks
the speed limit decides, the worst cases, and whether a ranking leans on one task.

* **Practical equivalence** (two one-sided tests read off one interval, as in clinical
  equivalence trials): a pair is *practically different* when it is significant (Holm) and its
  interval lies entirely beyond the task's ``practical_difference``, *equivalent* when its
  interval lies entirely within it, *undecided* otherwise. A significant difference smaller
  than what matters is a tie, never a win.
* **Ceiling**: a settling task whose best entry settles, at the median over its episodes,
  within two control periods of the time-optimal bound measures the speed limit, not the
  controllers; it stays as a sanity check, flagged.
* **Worst cases**: the mean of the worst 10 % of an entry's scenario scores (CVaR), each
  scenario's score the mean over training seeds.
* **Leave one task out**: the aggregate's ranking recomputed without each scored task in turn.
"""

from __future__ import annotations

import math

import numpy as np

from pipealign.benchmarks.analysis.aggregate import score_grids
from pipealign.benchmarks.analysis.stats import cvar

CEILING_PERIODS = 2.0  # within this many control periods of the bound: the speed limit decides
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
                best = min(best, float(np.median(gaps)))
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
