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
  the later ones keep its level. Against the task's ``practical_difference`` the same interval
  says whether the pair is practically different, equivalent or undecided (``verdicts.py``);
* ``leaderboard.md`` / ``leaderboard.csv``: tasks x controllers, each cell the task's score
  with its interval, and per task its pairs practically different, equivalent and undecided
  and whether the speed limit decides it (ceiling); the aggregate over the scored tasks (the
  mean of the tasks' IQMs, ``aggregate.py``) and the probability of improvement over the
  baseline; the diagnostic tasks apart; the worst 10 % of scenarios (CVaR) per task and entry;
  the ranking with each task left out; and the reason a task stays where no pair differs
  (the task's ``kept_because``).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pipealign.benchmarks.analysis.aggregate import score_grids
from pipealign.benchmarks.analysis.verdicts import (
    CEILING_PERIODS,
    ceiling_gaps,
    leave_one_out,
    pair_verdict,
    worst_case,
)

ALPHA = 0.05
LEADERBOARD_NOTE = (
    "Each cell: the IQM of the task's episode scores with its 95 % hierarchical bootstrap "
    "interval (scenarios, then training seeds). A settling task scores each segment's "
    "time-optimal bound over its settling time (1 at the physical limit, 0 when censored or "
    "failed); a tracking task the share of the disturbance's motion rejected after the "
    "transient (0: no better than holding the best fixed position). Per task, its pairs of "
    "entries: 'different' when the median paired score difference is significant under Holm's "
    "step-down within the task and its interval lies entirely beyond the task's practical "
    "difference (default 0.02), 'equivalent' when the interval lies entirely within it, "
    "'undecided' otherwise (discrimination.csv). 'ceiling': the best entry settles within "
    f"{CEILING_PERIODS:g} control periods of the time-optimal bound, at the median (the speed "
    "limit decides the task). The aggregate is the mean of the scored tasks' IQMs, every task "
    "weighing the same, its interval resampling scenarios within each task; P(better than the "
    "baseline) is the paired probability of improvement averaged over the same tasks. "
    "Diagnostic tasks are reported apart and enter no aggregate.\n\n")
DISCRIMINATION_COLUMNS = ["task", "controller_a", "controller_b", "median_difference", "ci_low",
                          "ci_high", "ci_level", "p_bootstrap", "significant", "pairs",
                          "practical_difference", "practically_different", "equivalent", "verdict"]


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
                        seed: int, margins: dict[str, float] | None = None,
                        pairs_with: str | None = None) -> list[dict]:
    """Every task's pairs of ``controllers`` (non-oracle labels), Holm step-down within a task,
    each pair's verdict against the task's practical difference (``margins``, default 0.02).
    ``pairs_with``: only the pairs of that controller, one family per task (an entry evaluated
    beside a suite's committed entries, whose own pairs keep their family)."""
    out = []
    present = dict.fromkeys(r["variant"] for r in rows)
    order = [v for v in (margins or {}) if v in present] + [v for v in present if v not in (margins or {})]
    for t, task in enumerate(order):  # the config's order of tasks
        grids = {c: score_grids([r for r in rows if r["variant"] == task], c) for c in controllers}
        grids = {c: g[0] for c, g in grids.items() if g}
        ids = {c: sorted({r["scenario"] for r in rows if r["variant"] == task and r["controller"] == c})
               for c in grids}
        pairs = []
        combos = [(a, b) for a, b in itertools.combinations([c for c in controllers if c in grids], 2)
                  if pairs_with is None or pairs_with in (a, b)]
        for k, (a, b) in enumerate(combos):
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
        margin = (margins or {}).get(task, 0.02)
        for p in pairs + undefined:
            verdict = pair_verdict(p["ci_low"], p["ci_high"], p["significant"], margin)
            p.update(practical_difference=margin, practically_different=verdict == "different",
                     equivalent=verdict == "equivalent", verdict=verdict)
        out.extend(pairs + undefined)
    return out


def _cell(r: dict) -> str:
    return f"{r['score']:.2f} [{r['score_ci_low']:.2f}, {r['score_ci_high']:.2f}]"


def _verdict_counts(discrimination: list[dict], task: str) -> dict[str, int]:
    d = [x for x in discrimination if x["task"] == task]
    return {v: sum(x["verdict"] == v for x in d) for v in ("different", "equivalent", "undecided")}


def leaderboard(cfg, summary: list[dict], aggregate: list[dict], discrimination: list[dict],
                controllers: list[str], rows: list[dict],
                budgets: list[dict] | None = None) -> tuple[str, list[dict]]:
    """(markdown, csv rows) of the leaderboard (the module's docstring)."""
    variants = {v.label: v for v in cfg.variants}
    present = {r["task"] for r in summary}
    tasks = [v.label for v in cfg.variants if v.label in present]  # the config's order
    scored = [t for t in tasks if variants[t].role == "scored"]
    diagnostic = [t for t in tasks if t not in scored]
    by = {(r["task"], r["controller"]): r for r in summary}
    agg = {r["controller"]: r for r in aggregate}
    order = sorted(controllers, key=lambda c: -agg[c]["score_iqm"])
    periods = {t: cfg.variant_env(variants[t]).plant()[1] for t in tasks}
    gaps = ceiling_gaps(rows, controllers, periods, [t for t in tasks if variants[t].score == "settling"])
    head = ("| task | " + " | ".join(order) + " | different | equivalent | undecided | ceiling |",
            "|" + "---|" * (len(order) + 5))
    csv_rows, blocks = [], {}
    for role, group in (("scored", scored), ("diagnostic", diagnostic)):
        lines = list(head)
        for task in group:
            n = _verdict_counts(discrimination, task)
            ceiling = (f"yes ({gaps[task]:.1f} periods)" if gaps.get(task, math.inf) <= CEILING_PERIODS
                       else "-")
            cells = [_cell(by[(task, c)]) if (task, c) in by else "-" for c in order]
            lines.append(f"| {task} | " + " | ".join(cells) + f" | {n['different']} | "
                         f"{n['equivalent']} | {n['undecided']} | {ceiling} |")
            for c in order:
                if (task, c) in by:
                    r = by[(task, c)]
                    csv_rows.append({"task": task, "role": variants[task].role, "controller": c,
                                     "score": r["score"], "score_ci_low": r["score_ci_low"],
                                     "score_ci_high": r["score_ci_high"],
                                     "settled_share": r["settled_share"],
                                     "score_cvar10": worst_case(rows, task, c),
                                     "ceiling_periods": gaps.get(task, math.nan)})
        blocks[role] = lines
    lines = blocks["scored"]
    lines.append(f"| **aggregate ({len(scored)} tasks)** | " + " | ".join(
        f"**{agg[c]['score_iqm']:.2f}** [{agg[c]['score_ci_low']:.2f}, {agg[c]['score_ci_high']:.2f}]"
        for c in order) + " | | | | |")
    base = cfg.run.baseline
    lines.append(f"| P(better than {base}) | " + " | ".join(
        "-" if c == base or not math.isfinite(agg[c]["poi_vs_baseline"]) else
        f"{agg[c]['poi_vs_baseline']:.2f} [{agg[c]['poi_ci_low']:.2f}, {agg[c]['poi_ci_high']:.2f}]"
        for c in order) + " | | | | |")
    for c in order:
        a = agg[c]
        csv_rows.append({"task": "aggregate", "role": "scored", "controller": c,
                         "score": a["score_iqm"], "score_ci_low": a["score_ci_low"],
                         "score_ci_high": a["score_ci_high"], "poi_vs_baseline": a["poi_vs_baseline"],
                         "poi_ci_low": a["poi_ci_low"], "poi_ci_high": a["poi_ci_high"]})
    text = "\n".join(lines) + "\n\n" + (
        f"The aggregate averages the {len(scored)} scored tasks ({', '.join(scored)}).")
    if diagnostic:
        text += (" Diagnostic tasks, decided by construction for some entries and left out of "
                 "every aggregate:\n\n" + "\n".join(blocks["diagnostic"]) + "\n")
    text += "\n" + _worst_cases(order, tasks, rows) + "\n" + _left_out(by, scored, order)
    if budgets:
        text += "\n" + _budgets(budgets)
    notes = [f"- **{v.label}**: no pair of entries is practically different. Kept because "
             f"{v.kept_because or 'no reason was given (kept_because)'}"
             for v in cfg.variants if v.label in tasks
             and not _verdict_counts(discrimination, v.label)["different"]]
    if notes:
        text += "\nTasks on which no pair is practically different:\n\n" + "\n".join(notes) + "\n"
    return text, csv_rows


def _worst_cases(order: list[str], tasks: list[str], rows: list[dict]) -> str:
    lines = ["Worst cases: the mean score of each entry's worst 10 % of scenarios (CVaR) per "
             "task.\n", "| task | " + " | ".join(order) + " |", "|" + "---|" * (len(order) + 1)]
    for task in tasks:
        lines.append(f"| {task} | " + " | ".join(f"{worst_case(rows, task, c):.2f}" for c in order) + " |")
    return "\n".join(lines) + "\n"


def _budgets(budgets: list[dict]) -> str:
    lines = ["What each tuned entry's study spent (its tuned file): trials finished (pruned among "
             "them), executed env steps against the budget where the budget is in steps, episodes, "
             "the trials' time; a learned entry's final training besides (its seeds, the steps of "
             "each, their training time).\n",
             "| entry | tuned file | budget | trials (pruned) | env steps run / budget | episodes | time s "
             "| final training |",
             "|---|---|---|---|---|---|---|---|"]
    for b in budgets:
        steps = (f"{b['steps_run']:,} / {b['steps_budget']:,}" if b["steps_run"] is not None else "-")
        trials = f"{b['trials']} ({b['trials_pruned']})" if b["trials"] != "-" else "- (untuned)"
        lines.append(f"| {b['entry']} | {b['tuned_file']} | {b['budget']} | {trials} "
                     f"| {steps} | {b['episodes_run']} | {b['trials_time_s']} "
                     f"| {b.get('final_training', '-')} |")
    return "\n".join(lines) + "\n"


def _left_out(by: dict, scored: list[str], order: list[str]) -> str:
    scores = {(t, c): by[(t, c)]["score"] for t in scored for c in order if (t, c) in by}
    runs = leave_one_out(scores, scored, order)
    changed = sum(r["leader"] != runs[0]["leader"] for r in runs[1:])
    lines = [f"The ranking by the aggregate's point estimate, with every scored task and with each "
             f"left out in turn: the leader changes in {changed} of {len(runs) - 1}.\n",
             "| left out | leader | ranking |", "|---|---|---|"]
    lines += [f"| {r['left_out'] or '(none)'} | {r['leader']} | {' > '.join(r['ranking'])} |" for r in runs]
    return "\n".join(lines) + "\n"
