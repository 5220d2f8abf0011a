"""The task suite's tables (``run.report: suite``): per-task scores, discrimination, leaderboard.

A suite is a benchmark whose variants are tasks (``configs/suite.yaml``). On top of the usual
outputs it writes:

* ``summary.csv``: per task and controller the IQM of the episodes' normalized scores
  (``score``, the hierarchical interval ``score_ci_low``/``score_ci_high``) and the settled
  share (every segment settled, no failure), then the usual summary's columns;
* ``discrimination.csv``: per task, every pair of non-oracle controllers A, B on the same
  scenarios. The pair's statistic is the difference of the cells' own statistic, Delta =
  IQM(A) - IQM(B), each IQM over the cell's pooled (scenarios x training seeds) episode scores,
  so a verdict never contradicts the two cells shown. Its paired bootstrap: per task one draw
  of scenarios with replacement, shared by every pair of the task (``keyed_rng(seed, task)``),
  and each entry's whole training seeds drawn with replacement from its own stream
  (``keyed_rng(seed, "seeds", label)``), the same draws in every task; each resample's Delta is
  the difference of the two resampled grids' IQMs (every drawn seed on every drawn scenario).
  The draws depend on neither the table's order nor what else is in it: two one-seed entries
  with identical scores get identical rows against any third (a learned entry's seed draws are
  its own, so two identical learned entries differ by their seed draws alone). The bootstrap
  p-value is two-sided, resampled differences within ``TIE`` of 0 counted half (mid-p):
  ``2 min(P(d < 0) + P(d = 0) / 2, P(d > 0) + P(d = 0) / 2)``. Holm's step-down controls the
  family-wise error over a task's pairs: ordered by that p-value, the ``i``-th pair's interval
  (percentile, ``inverted_cdf``) is at level ``1 - alpha / (m - i)`` (``m`` pairs, alpha
  0.05; pairs with equal p-values share the first one's level), and a pair is ``significant``
  only when its interval and every earlier pair's exclude 0; once one does not, the later ones
  keep its level. Beside it, the exact sign test: each scenario's score the mean over the
  entry's seeds, ``wins``/``losses``/``ties`` (a difference within ``TIE`` a tie),
  ``scipy.stats.binomtest`` on wins + losses (two-sided; 1 with none), Holm-adjusted within the
  task's pairs of one-seed entries, the only ones it may decide (``sign_p_holm``; NaN for a
  learned entry's pair). The verdict (margin m = the task's ``practical_difference``,
  default 0.02; ``verdicts.pair_decision``): ``different`` if significant and the interval lies
  entirely beyond m (``decided_by`` ``interval``); else, if both entries have one training seed
  (the sign test's units are scenarios: it cannot see a learned entry's other training runs,
  whose spread only the interval holds), ``sign_p_holm`` < alpha and the
  record's direction agrees with Delta's sign (wins > losses exactly when Delta > 0),
  ``different`` when ``|Delta|`` > m and ``equivalent`` otherwise (``sign test``: a consistent
  record is never undecided, its direction settled, the point estimate saying whether its size
  matters); else ``equivalent`` if the interval lies within [-m, m] (``interval``); else
  ``undecided`` (``decided_by`` empty). A pair with an undefined score (NaN) stays outside both
  families and reads ``undecided``;
* ``leaderboard.md`` / ``leaderboard.csv``: tasks x controllers, each cell the task's score
  with its interval and the cell's success rate, and per task its pairs practically different,
  equivalent and undecided and whether the speed limit decides it (ceiling:
  ``verdicts.at_ceiling``); the aggregate over the scored tasks (the mean of the tasks' IQMs,
  ``aggregate.py``) and the probability of improvement over the baseline; the diagnostic tasks
  apart; success apart from speed (per task and entry the success rate, the settled share on a
  settling task and the completed share on a tracking task, with its 95 % interval, and over
  the successful episodes the median settling time and final error); each learned entry's
  aggregate per training seed, their mean and spread (``verdicts.seed_aggregates``; in the csv
  as ``task: aggregate, role: seed`` rows with their ``training_seed``); the worst
  10 % of scenarios (CVaR) per task and entry; the ranking with each task left out; the
  tuning budgets; what each task adds (the Kendall tau between the entries' order on it and by
  the mean of the other scored tasks, ``verdicts.rank_agreement``, and whether every pair is a
  tie); and every task's ``kept_because`` (a scored task without one is named).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pipealign.benchmarks.analysis.aggregate import score_grids
from pipealign.benchmarks.analysis.stats import crossed, holm, iqm, keyed_rng, scenario_draws, seed_draws
from pipealign.benchmarks.analysis.verdicts import (
    CEILING_PERIODS,
    at_ceiling,
    ceiling_gaps,
    leave_one_out,
    pair_decision,
    rank_agreement,
    seed_aggregates,
    ties_every_pair,
    worst_case,
)

ALPHA = 0.05
SUCCESS_KEYS = ["success_share", "settling_success_median_s", "final_error_success_median_mm"]
TIE = 1e-9  # a score difference within this is a tie (the sign test's, the bootstrap's mid-p)
LEADERBOARD_NOTE = (
    "Each cell: the IQM of the task's episode scores with its 95 % bootstrap interval (per "
    "resample, scenarios drawn with replacement and a learned entry's whole training seeds, each "
    "seed one trained policy), then the cell's success rate (the settled share on a settling "
    "task, the completed share on a tracking task). A settling task scores each segment's "
    "time-optimal bound over its settling time (1 at the physical limit, 0 when censored or "
    "failed); a tracking task the share of the disturbance's motion rejected after the "
    "transient (0: no better than holding the best fixed position). Per task, its pairs of "
    "entries, on Delta = the difference of the two cells' IQMs with a paired bootstrap (the "
    "same scenario draws for every pair of the task, each entry's seeds its own draws, the same "
    "in every task) and Holm's step-down within the task: 'different' when Delta's interval "
    "excludes 0 under Holm and lies entirely beyond the task's practical difference m (default "
    "0.02); else, when the exact sign test of the per-scenario wins and losses (each scenario's "
    "score the mean over seeds) is significant under Holm and agrees with Delta's sign, and both "
    "entries have one training seed (a learned entry's pairs are decided by the interval alone, "
    "which holds its seeds' spread), "
    "'different' if |Delta| > m and 'equivalent' if not; else 'equivalent' when the interval "
    "lies entirely within [-m, m], 'undecided' otherwise (discrimination.csv: decided_by, "
    "wins, losses, ties). 'ceiling': the best entry settles within "
    f"{CEILING_PERIODS:g} control periods of the time-optimal bound, at the median (the speed "
    "limit decides the task). The aggregate is the mean of the scored tasks' IQMs, every task "
    "weighing the same, its interval resampling scenarios within each task and whole training "
    "seeds, the same seeds in every task; P(better than the baseline) is the paired probability "
    "of improvement averaged over the same tasks. Diagnostic tasks are reported apart and enter "
    "no aggregate.\n\n")
DISCRIMINATION_COLUMNS = ["task", "controller_a", "controller_b", "iqm_difference", "ci_low",
                          "ci_high", "ci_level", "p_bootstrap", "significant", "wins", "losses",
                          "ties", "sign_p", "sign_p_holm", "pairs", "practical_difference",
                          "practically_different", "equivalent", "verdict", "decided_by"]


def suite_summary_rows(summary: list[dict]) -> list[dict]:
    """The usual summary's rows with the suite's leading columns (the module's docstring)."""
    out = []
    for r in summary:
        lo, hi = r["score_ci"]
        lead = {"task": r["variant"], "controller": r["controller"], "score": r["score_iqm"],
                "score_ci_low": lo, "score_ci_high": hi, "settled_share": r["success_rate"]}
        out.append({**lead, **{k: v for k, v in r.items() if k != "variant"}})
    return out


def bootstrap_p(draws: np.ndarray) -> float:
    """Two-sided bootstrap p-value of a difference being 0, ties at 0 (``|d|`` <= ``TIE``)
    counted half (mid-p): ``2 min(P(d < 0) + P(d = 0) / 2, P(d > 0) + P(d = 0) / 2)``, at most 1;
    NaN when a score is undefined (no bound, no tracking reference)."""
    if np.isnan(draws).any():
        return math.nan
    zero = np.mean(np.abs(draws) <= TIE) / 2
    return float(min(1.0, 2 * min(np.mean(draws < -TIE) + zero, np.mean(draws > TIE) + zero)))


def sign_record(a: np.ndarray, b: np.ndarray) -> tuple[int, int, int, float]:
    """(wins, losses, ties, p) of A against B on the same scenarios (rows of (scenarios, seeds)
    score grids): each scenario's score the mean over the entry's seeds, a difference within
    ``TIE`` a tie; p the exact two-sided binomial (sign) test on wins + losses, 1 with none,
    NaN when a score is undefined."""
    d = a.mean(axis=1) - b.mean(axis=1)
    wins, losses = int(np.sum(d > TIE)), int(np.sum(d < -TIE))
    ties = int(np.sum(np.abs(d) <= TIE))
    if np.isnan(d).any():
        return wins, losses, ties, math.nan
    from scipy import stats  # imported here: 0.8 s a process, paid only by the tests that need it
    p = stats.binomtest(wins, wins + losses).pvalue if wins + losses else 1.0
    return wins, losses, ties, float(p)


def _holm_intervals(pairs: list[dict]) -> None:
    """Each pair's interval at its Holm step-down level (the module's docstring), in place."""
    m, holding, level, i = len(pairs), True, 1 - ALPHA, 0
    ranked = sorted(pairs, key=lambda x: x["p_bootstrap"])
    for _, group in itertools.groupby(ranked, key=lambda x: x["p_bootstrap"]):
        group = list(group)  # tied p-values share the first one's (strictest) level
        if holding:  # after the first group that does not differ, its level stays
            level = 1 - ALPHA / (m - i)
        excluded = []
        for p in group:
            lo, hi = np.quantile(p.pop("_draws"), [(1 - level) / 2, (1 + level) / 2],
                                 method="inverted_cdf")
            excluded.append(bool(lo > 0 or hi < 0))
            p.update(ci_low=float(lo), ci_high=float(hi), ci_level=level,
                     significant=holding and excluded[-1])
        holding = holding and all(excluded)
        i += len(group)


def discrimination_rows(rows: list[dict], controllers: list[str], samples: int,
                        seed: int, margins: dict[str, float] | None = None,
                        pairs_with: str | None = None) -> list[dict]:
    """Every task's pairs of ``controllers`` (non-oracle labels): the IQM difference, its
    paired bootstrap interval at the Holm level, the sign test, and the verdict against the
    task's practical difference (``margins``, default 0.02), as the module's docstring states.
    ``pairs_with``: only the pairs of that controller, one family per task (an entry evaluated
    beside a suite's committed entries, whose own pairs keep their family); its draws are those
    it would have in the whole table (keyed streams)."""
    out = []
    present = dict.fromkeys(r["variant"] for r in rows)
    order = [v for v in (margins or {}) if v in present] + [v for v in present if v not in (margins or {})]
    seed_draw = {}  # an entry's seeds: one stream, the same draws in every task
    for task in order:  # the config's order of tasks
        mine = [r for r in rows if r["variant"] == task]
        grids = {c: g[0] for c in controllers if (g := score_grids(mine, c))}
        ids = {c: sorted({r["scenario"] for r in mine if r["controller"] == c}) for c in grids}
        combos = [(a, b) for a, b in itertools.combinations([c for c in controllers if c in grids], 2)
                  if pairs_with is None or pairs_with in (a, b)]
        for a, b in combos:
            if ids[a] != ids[b]:
                raise ValueError(f"{task}: {a} and {b} ran different scenarios; pairs need the same")
        if not combos:
            continue
        sc = scenario_draws(grids[combos[0][0]].shape[0], samples, keyed_rng(seed, task))
        resampled = {}
        for c in {x for pair in combos for x in pair}:
            n_seeds = grids[c].shape[1]
            if (c, n_seeds) not in seed_draw:
                seed_draw[(c, n_seeds)] = seed_draws(n_seeds, samples, keyed_rng(seed, "seeds", c))
            resampled[c] = np.asarray(iqm(crossed(grids[c], sc, seed_draw[(c, n_seeds)]), axis=1))
        pairs = []
        for a, b in combos:
            draws = resampled[a] - resampled[b]
            wins, losses, ties, sign_p = sign_record(grids[a], grids[b])
            pairs.append({"task": task, "controller_a": a, "controller_b": b,
                          "iqm_difference": iqm(grids[a].ravel()) - iqm(grids[b].ravel()),
                          "p_bootstrap": bootstrap_p(draws), "wins": wins, "losses": losses,
                          "ties": ties, "sign_p": sign_p, "pairs": int(grids[a].shape[0]),
                          "_draws": draws})
        # The sign test's units are scenarios: it can settle a pair of one-seed entries, never a
        # learned entry's, whose other training runs it cannot see (their spread is the
        # interval's). Its Holm family is the pairs it may decide, so a one-seed pair's
        # verdict does not depend on how many learned entries share the table.
        one_seed = {c: grids[c].shape[1] == 1 for c in grids}
        tested = [p for p in pairs if one_seed[p["controller_a"]] and one_seed[p["controller_b"]]]
        for p in pairs:
            p["sign_p_holm"] = math.nan
        for p, adjusted in zip(tested, holm([p["sign_p"] for p in tested]), strict=True):
            p["sign_p_holm"] = float(adjusted)
        defined = [p for p in pairs if not math.isnan(p["p_bootstrap"])]
        for p in pairs:  # an undefined score keeps its pair outside the family
            if math.isnan(p["p_bootstrap"]):
                p.pop("_draws")
                p.update(ci_low=math.nan, ci_high=math.nan, ci_level=math.nan, significant=False)
        _holm_intervals(defined)
        margin = (margins or {}).get(task, 0.02)
        for p in pairs:
            verdict, by = pair_decision(p["ci_low"], p["ci_high"], p["significant"], margin,
                                        p["iqm_difference"], p["sign_p_holm"] < ALPHA,
                                        p["wins"], p["losses"])
            p.update(practical_difference=margin, practically_different=verdict == "different",
                     equivalent=verdict == "equivalent", verdict=verdict, decided_by=by)
        out.extend(pairs)
    return out


def _percent(v) -> str:
    return f"{100 * v:.0f}" if isinstance(v, float | int) and math.isfinite(v) else "-"


def _share(v) -> str:
    text = _percent(v)
    return text if text == "-" else text + " %"


def _success_ci(r: dict) -> tuple[float, float]:
    """A summary row's success interval: the tuple of a fresh summary, or a committed
    summary.csv's ``[low, high]`` read back; NaN when the row has neither."""
    ci = r.get("success_share_ci")
    if isinstance(ci, str):
        try:
            ci = [float(x) for x in ci.strip("[] ").split(",")]
        except ValueError:
            ci = None
    if isinstance(ci, tuple | list) and len(ci) == 2:
        return float(ci[0]), float(ci[1])
    return math.nan, math.nan


def _cell(r: dict) -> str:
    return (f"{r['score']:.2f} [{r['score_ci_low']:.2f}, {r['score_ci_high']:.2f}] · "
            f"{_share(r.get('success_share'))}")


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
    # An undefined aggregate (NaN) last: a NaN key would leave the order to the input's.
    order = sorted(controllers, key=lambda c: -agg[c]["score_iqm"] if math.isfinite(agg[c]["score_iqm"])
                   else math.inf)
    periods = {t: cfg.variant_env(variants[t]).plant()[1] for t in tasks}
    gaps = ceiling_gaps(rows, controllers, periods, [t for t in tasks if variants[t].score == "settling"])
    taus = rank_agreement({k: r["score"] for k, r in by.items()}, tasks, scored, order)
    head = ("| task | " + " | ".join(order) + " | different | equivalent | undecided | ceiling |",
            "|" + "---|" * (len(order) + 5))
    csv_rows, blocks = [], {}
    for role, group in (("scored", scored), ("diagnostic", diagnostic)):
        lines = list(head)
        for task in group:
            n = _verdict_counts(discrimination, task)
            ceiling = f"yes ({gaps[task]:.1f} periods)" if at_ceiling(gaps.get(task, math.inf)) else "-"
            cells = [_cell(by[(task, c)]) if (task, c) in by else "-" for c in order]
            lines.append(f"| {task} | " + " | ".join(cells) + f" | {n['different']} | "
                         f"{n['equivalent']} | {n['undecided']} | {ceiling} |")
            for c in order:
                if (task, c) in by:
                    r = by[(task, c)]
                    lo, hi = _success_ci(r)
                    csv_rows.append({"task": task, "role": variants[task].role, "controller": c,
                                     "score": r["score"], "score_ci_low": r["score_ci_low"],
                                     "score_ci_high": r["score_ci_high"],
                                     "settled_share": r["settled_share"],
                                     **{k: r.get(k, math.nan) for k in SUCCESS_KEYS},
                                     "success_ci_low": lo, "success_ci_high": hi,
                                     "score_cvar10": worst_case(rows, task, c),
                                     "ceiling_periods": gaps.get(task, math.nan),
                                     "rank_agreement_tau": taus.get(task, math.nan)})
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
    text += "\n" + _success_table(order, tasks, by, variants)
    per_seed = seed_aggregates([r for r in rows if r["controller"] in order], scored)
    text += _seed_table(per_seed, order)
    for c in order:  # the per-seed aggregates in the csv too: prose quotes them from there
        for sd, value in (per_seed.get(c) or {}).items():
            csv_rows.append({"task": "aggregate", "role": "seed", "controller": c,
                             "training_seed": sd, "score": value})
    text += "\n" + _worst_cases(order, tasks, rows) + "\n" + _left_out(by, scored, order)
    if budgets:
        text += "\n" + _budgets(budgets)
    return text + "\n" + _task_worth(cfg, tasks, scored, taus, discrimination), csv_rows


def _success_table(order: list[str], tasks: list[str], by: dict, variants: dict) -> str:
    lines = ["Success apart from speed: per task and entry the success rate with its 95 % interval "
             "(a settling task: the settled share, every segment settled and no failure; a "
             "tracking task, which never settles by design: the completed share, run to the end "
             "without a failure), then over the successful episodes the median settling time (none "
             "on a tracking task) and the median final (steady-state) error.\n",
             "| task | " + " | ".join(order) + " |", "|" + "---|" * (len(order) + 1)]
    for task in tasks:
        cells = []
        for c in order:
            r = by.get((task, c))
            if r is None or "success_share" not in r:
                cells.append("-")
                continue
            lo, hi = _success_ci(r)
            t, e = (r.get(k, math.nan) for k in SUCCESS_KEYS[1:])
            tracking = variants[task].score == "tracking"  # never settles: no settling time
            cells.append(f"{_share(r['success_share'])} [{_percent(lo)}, {_percent(hi)}]"
                         + ("" if tracking else " · " + (f"{t:.2f} s" if math.isfinite(t) else "- s"))
                         + " · " + (f"{e:.2f} mm" if math.isfinite(e) else "- mm"))
        lines.append(f"| {task} ({variants[task].score}) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seed_table(per_seed: dict[str, dict[int, float]], order: list[str]) -> str:
    entries = [c for c in order if c in per_seed]
    if not entries:
        return ""
    seeds = sorted({s for c in entries for s in per_seed[c]})
    lines = ["\nLearned entries by training seed: each seed's aggregate (the mean over the scored "
             "tasks of the IQM of that seed's episodes; each seed is one trained policy), their "
             "mean and their spread (max - min, with the range).\n",
             "| entry | " + " | ".join(f"seed {s}" for s in seeds) + " | mean | spread |",
             "|" + "---|" * (len(seeds) + 3)]
    for c in entries:
        v = per_seed[c]
        lo, hi = min(v.values()), max(v.values())
        lines.append(f"| {c} | " + " | ".join(f"{v[s]:.2f}" if s in v else "-" for s in seeds)
                     + f" | {np.mean(list(v.values())):.2f} | {hi - lo:.2f} ({lo:.2f}-{hi:.2f}) |")
    return "\n".join(lines) + "\n"


def _task_worth(cfg, tasks: list[str], scored: list[str], taus: dict[str, float],
                discrimination: list[dict]) -> str:
    lines = ["What each task adds: the rank agreement with the other tasks (the Kendall tau-b "
             "between the entries' scores on the task and their mean over the other scored "
             "tasks; 1: it orders the entries as the others do) and whether every pair of "
             "entries is a tie (equivalent) on it.\n",
             "| task | role | rank agreement with the other tasks (Kendall tau) | every pair a tie |",
             "|---|---|---|---|"]
    for v in cfg.variants:
        if v.label in tasks:
            tau = taus.get(v.label, math.nan)
            lines.append(f"| {v.label} | {v.role} | {f'{tau:.2f}' if math.isfinite(tau) else '-'} | "
                         f"{'yes' if ties_every_pair(discrimination, v.label) else 'no'} |")
    lines.append("\nWhy each task is kept (its kept_because):\n")
    for v in cfg.variants:
        if v.label in tasks and (v.kept_because or v.label in scored):
            lines.append(f"- **{v.label}**: " + (v.kept_because or "no reason was given (kept_because)"))
    return "\n".join(lines) + "\n"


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
