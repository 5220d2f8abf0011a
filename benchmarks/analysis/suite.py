"""The task suite's tables (``run.report: suite``): per-task scores, discrimination, leaderboard.

A suite is a benchmark whose variants are tasks (``configs/suite.yaml``). On top of the usual
outputs it writes:

* ``summary.csv``: per task and controller the IQM of the episodes' normalized scores
  (``score``, the hierarchical interval ``score_ci_low``/``score_ci_high``) and the settled
  share (every segment settled, no failure), then the usual summary's columns;
* ``discrimination.csv``: per task, every pair of non-oracle controllers: the median of the
  per-scenario score differences A - B (each scenario's score the mean over a controller's
  training seeds), its bootstrap interval (scenarios resampled, the pairs together, then each
  controller's seeds within a drawn scenario), and whether it excludes 0. Holm's step-down
  controls the family-wise error over a task's pairs: ordered by bootstrap p-value, the
  ``i``-th pair's interval is at level ``1 - alpha / (m - i)`` (``m`` pairs), and a pair is
  significant only when its interval and every earlier pair's exclude 0; once one does not,
  the later ones keep its level;
* ``leaderboard.md`` / ``leaderboard.csv``: tasks x controllers, each cell the task's score
  with its interval; the aggregate over all tasks (the IQM pooled over every task's episodes,
  the interval stratified by task, ``aggregate.py``) and the probability of improvement over
  the baseline; and each task's discrimination, with the reason it stays where no pair differs
  (the task's ``kept_because``).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pipealign.benchmarks.analysis.aggregate import score_grids

ALPHA = 0.05
LEADERBOARD_NOTE = (
    "Each cell: the IQM of the task's episode scores with its 95 % hierarchical bootstrap "
    "interval (scenarios, then training seeds). A settling task scores each segment's "
    "time-optimal bound over its settling time (1 at the physical limit, 0 when censored or "
    "failed); a tracking task the share of the disturbance's motion rejected after the "
    "transient (0: no better than holding the best fixed position). 'all tasks' pools every "
    "task's episodes, the interval stratified by task; P(better than the baseline) is the "
    "paired probability of improvement averaged over tasks. 'pairs differing': the pairs of "
    "controllers whose median paired score difference excludes 0 under Holm's step-down "
    "within the task (discrimination.csv).\n\n")
DISCRIMINATION_COLUMNS = ["task", "controller_a", "controller_b", "median_difference", "ci_low",
                          "ci_high", "ci_level", "p_bootstrap", "significant", "pairs"]


def suite_summary_rows(summary: list[dict]) -> list[dict]:
    """The usual summary's rows with the suite's leading columns (the module's docstring)."""
    out = []
    for r in summary:
        lo, hi = r["score_ci"]
        lead = {"task": r["variant"], "controller": r["controller"], "score": r["score_iqm"],
                "score_ci_low": lo, "score_ci_high": hi, "settled_share": r["success_rate"]}
        out.append({**lead, **{k: v for k, v in r.items() if k != "variant"}})
    return out


def paired_score_difference(a: np.ndarray, b: np.ndarray, samples: int,
                            seed: int) -> tuple[float, np.ndarray]:
    """(median of the per-scenario differences, its bootstrap distribution) of two (scenarios,
    seeds) score grids on the same scenarios (rows)."""
    rng = np.random.default_rng(seed)
    n = a.shape[0]
    est = np.median(a.mean(axis=1) - b.mean(axis=1))  # the usual median: A - B is -(B - A)
    sc = rng.integers(0, n, (samples, n))

    def resampled(g):
        sd = rng.integers(0, g.shape[1], (samples, n, g.shape[1]))
        return g[sc[:, :, None], sd].mean(axis=2)

    return float(est), np.median(resampled(a) - resampled(b), axis=1)


def bootstrap_p(draws: np.ndarray) -> float:
    """Two-sided bootstrap p-value of a difference being 0: twice the smaller tail at 0; NaN
    when a score is undefined (no bound, no tracking reference)."""
    if np.isnan(draws).any():
        return float("nan")
    return float(min(1.0, 2 * min(np.mean(draws <= 0), np.mean(draws >= 0))))


def discrimination_rows(rows: list[dict], controllers: list[str], samples: int,
                        seed: int) -> list[dict]:
    """Every task's pairs of ``controllers`` (non-oracle labels), Holm step-down within a task."""
    out = []
    for t, task in enumerate(dict.fromkeys(r["variant"] for r in rows)):
        grids = {c: score_grids([r for r in rows if r["variant"] == task], c) for c in controllers}
        grids = {c: g[0] for c, g in grids.items() if g}
        ids = {c: sorted({r["scenario"] for r in rows if r["variant"] == task and r["controller"] == c})
               for c in grids}
        pairs = []
        for k, (a, b) in enumerate(itertools.combinations([c for c in controllers if c in grids], 2)):
            if ids[a] != ids[b]:
                raise ValueError(f"{task}: {a} and {b} ran different scenarios; pairs need the same")
            est, draws = paired_score_difference(grids[a], grids[b], samples, seed + 1000 * t + k)
            pairs.append({"task": task, "controller_a": a, "controller_b": b,
                          "median_difference": est, "p_bootstrap": bootstrap_p(draws),
                          "pairs": int(grids[a].shape[0]), "_draws": draws})
        undefined = [p for p in pairs if math.isnan(p["p_bootstrap"])]  # outside the family
        for p in undefined:
            p.pop("_draws")
            p.update(ci_low=math.nan, ci_high=math.nan, ci_level=math.nan, significant=False)
        pairs = [p for p in pairs if not math.isnan(p["p_bootstrap"])]
        m, holding, level = len(pairs), True, 1 - ALPHA
        for i, p in enumerate(sorted(pairs, key=lambda x: x["p_bootstrap"])):
            if holding:  # after the first pair that does not differ, its level stays
                level = 1 - ALPHA / (m - i)
            lo, hi = np.quantile(p.pop("_draws"), [(1 - level) / 2, (1 + level) / 2],
                                 method="inverted_cdf")
            holding = holding and bool(lo > 0 or hi < 0)
            p.update(ci_low=float(lo), ci_high=float(hi), ci_level=level,
                     significant=holding)
        out.extend(pairs + undefined)
    return out


def _cell(r: dict) -> str:
    return f"{r['score']:.2f} [{r['score_ci_low']:.2f}, {r['score_ci_high']:.2f}]"


def leaderboard(cfg, summary: list[dict], aggregate: list[dict], discrimination: list[dict],
                controllers: list[str]) -> tuple[str, list[dict]]:
    """(markdown, csv rows) of the leaderboard (the module's docstring)."""
    tasks = list(dict.fromkeys(r["task"] for r in summary))
    by = {(r["task"], r["controller"]): r for r in summary}
    agg = {r["controller"]: r for r in aggregate}
    order = sorted(controllers, key=lambda c: -agg[c]["score_iqm"])
    head = "| task | " + " | ".join(order) + " | pairs differing |"
    lines = [head, "|" + "---|" * (len(order) + 2)]
    csv_rows = []
    for task in tasks:
        d = [x for x in discrimination if x["task"] == task]
        n_sig = sum(x["significant"] for x in d)
        cells = [_cell(by[(task, c)]) if (task, c) in by else "-" for c in order]
        lines.append(f"| {task} | " + " | ".join(cells) + f" | {n_sig} of {len(d)} |")
        for c in order:
            if (task, c) in by:
                r = by[(task, c)]
                csv_rows.append({"task": task, "controller": c, "score": r["score"],
                                 "score_ci_low": r["score_ci_low"], "score_ci_high": r["score_ci_high"],
                                 "settled_share": r["settled_share"]})
    lines.append("| **all tasks (IQM)** | " + " | ".join(
        f"**{agg[c]['score_iqm']:.2f}** [{agg[c]['score_ci_low']:.2f}, {agg[c]['score_ci_high']:.2f}]"
        for c in order) + " | |")
    base = cfg.run.baseline
    lines.append(f"| P(better than {base}) | " + " | ".join(
        "-" if c == base or not math.isfinite(agg[c]["poi_vs_baseline"]) else
        f"{agg[c]['poi_vs_baseline']:.2f} [{agg[c]['poi_ci_low']:.2f}, {agg[c]['poi_ci_high']:.2f}]"
        for c in order) + " | |")
    for c in order:
        a = agg[c]
        csv_rows.append({"task": "all", "controller": c, "score": a["score_iqm"],
                         "score_ci_low": a["score_ci_low"], "score_ci_high": a["score_ci_high"],
                         "poi_vs_baseline": a["poi_vs_baseline"], "poi_ci_low": a["poi_ci_low"],
                         "poi_ci_high": a["poi_ci_high"]})
    notes = []
    for v in cfg.variants:
        d = [x for x in discrimination if x["task"] == v.label]
        if d and not any(x["significant"] for x in d):
            notes.append(f"- **{v.label}**: no pair of controllers differs. Kept because "
                         f"{v.kept_because or 'no reason was given (kept_because)'}")
    text = "\n".join(lines) + "\n"
    if notes:
        text += "\nTasks that separate no pair:\n\n" + "\n".join(notes) + "\n"
    return text, csv_rows
