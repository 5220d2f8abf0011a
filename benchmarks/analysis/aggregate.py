"""Aggregates across a benchmark's variants (tasks), after Agarwal et al., *Deep RL at the Edge
of the Statistical Precipice* (rliable): a normalized score per episode, its IQM with
stratified-bootstrap intervals, the probability of improvement over a baseline, and performance
profiles.

Written here rather than imported: rliable 1.2 pins ``arch < 8``, which fails to import with
pandas 3, and its bootstrap treats runs as independent, while ours are scenarios x training
seeds (``stats.hierarchical_bootstrap``). The definitions follow rliable's, adapted to paired
scenarios:

* normalized score of a segment: the time-optimal bound over the settling time (1 at the
  physical limit, capped there; 0 when censored); an episode's score is the mean over its segments, 0 for a
  failed episode; a tracking task's episodes score the share of the disturbance rejected
  instead (``episodes.tracking_score``): every statistic here reads the row's ``score``;
* the aggregate score: the mean over the scored variants (tasks) of each one's IQM (the mean of
  the middle 50 % of its episodes' scores), so that every task weighs the same; the interval
  from resampling scenarios (and seeds within them) inside each task
  (``stats.task_mean_bootstrap``). With one variant it is that variant's IQM. A variant whose
  ``role`` is ``diagnostic`` is reported on its own and enters no aggregate;
* probability of improvement ``P(X > Y)``, a *paired* variant of rliable's (which compares every
  run of X with every run of Y, a Mann-Whitney statistic): for each variant, the chance that a
  random scenario's score of X beats Y's on the same scenario (ties count half), averaged over
  variants; each scenario's score the mean over training seeds (scores are finite: 0 when
  censored); interval by the same stratified bootstrap;
* performance profile: the share of episodes with score above ``tau``, for ``tau`` in [0, 1].
"""

from __future__ import annotations

import math

import numpy as np

from pipealign.benchmarks.analysis.stats import grid, iqm, task_mean_bootstrap

TAUS = np.linspace(0.0, 1.0, 101)


def segment_score(settling_s: float, bound_s: float) -> float:
    """Bound / settling time, 0 when censored (NaN or inf); NaN when there is no bound."""
    if not (math.isfinite(bound_s) and bound_s >= 0):
        return math.nan
    if not math.isfinite(settling_s):
        return 0.0
    # Capped at 1: the bound is a lower bound; sampling can put a settling a step below it.
    return 1.0 if settling_s <= 0 else min(bound_s / settling_s, 1.0)


def episode_score(row: dict) -> float:
    """The mean normalized score of an episode's segments (0 for a failed episode)."""
    if row["failed"]:
        return 0.0
    pairs = [(row["settling_time_s"], row["oracle_settling_s"]),
             (row["recovery_time_s"], row["oracle_recovery_s"])]
    scores = [segment_score(s, b) for s, b in pairs if math.isfinite(b)]
    return float(np.mean(scores)) if scores else math.nan


def score_grids(rows: list[dict], controller: str) -> list[np.ndarray]:
    """One (scenarios, seeds) grid of episode scores (each row's ``score``: the settling score,
    or a tracking task's, ``episodes.py``) per variant, for ``controller``."""
    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant and r["controller"] == controller]
        if mine:
            out.append(grid([r["score"] for r in mine], [r["scenario"] for r in mine],
                            [r["training_seed"] for r in mine]))
    return out


def _poi(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) + P(X = Y) / 2 over paired scenarios (1-D arrays of per-scenario scores); NaN
    when a score is undefined."""
    if np.isnan(x).any() or np.isnan(y).any():
        return math.nan
    return float(np.mean((x > y) + 0.5 * (x == y)))


def probability_of_improvement(a: list[np.ndarray], b: list[np.ndarray], samples: int,
                               seed: int) -> tuple[float, float, float]:
    """(estimate, low, high) of P(A > B), averaged over variants, per-scenario scores the mean
    over seeds; the interval resamples scenarios within each variant (the pairs together)."""
    pa = [np.mean(g, axis=1) for g in a]
    pb = [np.mean(g, axis=1) for g in b]
    est = float(np.mean([_poi(x, y) for x, y in zip(pa, pb, strict=True)]))
    if math.isnan(est):
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    draws = np.zeros(samples)
    for x, y in zip(pa, pb, strict=True):
        idx = rng.integers(0, x.size, (samples, x.size)) if x.size > 1 else np.zeros((samples, 1), int)
        draws += np.mean((x[idx] > y[idx]) + 0.5 * (x[idx] == y[idx]), axis=1)
    draws /= len(pa)
    lo, hi = np.quantile(draws, [0.025, 0.975], method="inverted_cdf")
    return est, float(lo), float(hi)


def performance_profile(grids: list[np.ndarray], taus: np.ndarray = TAUS) -> np.ndarray:
    """Share of all episodes with a score above each ``tau`` (NaN where a score is undefined)."""
    scores = np.concatenate([g.ravel() for g in grids])
    if np.isnan(scores).any():
        return np.full(len(taus), np.nan)
    return np.array([np.mean(scores > t) for t in taus])


def aggregate_rows(rows: list[dict], baseline: str | None, samples: int, seed: int,
                   tasks: list[str] | None = None) -> list[dict]:
    """Per controller: the mean over ``tasks`` (default: every variant) of each task's IQM
    normalized score, with its interval, and the probability of improvement over
    ``baseline`` averaged over the same tasks."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    if tasks is not None:
        rows = [r for r in rows if r["variant"] in set(tasks)]
    grids = {c: score_grids(rows, c) for c in controllers}
    out = []
    for k, c in enumerate(controllers):
        if not grids[c]:
            continue
        est, lo, hi = task_mean_bootstrap(grids[c], iqm, samples, seed + 31 * k)
        row = {"controller": c, "variants": len(grids[c]),
               "episodes": int(sum(g.size for g in grids[c])),
               "score_iqm": est, "score_ci_low": lo, "score_ci_high": hi,
               "poi_vs_baseline": math.nan, "poi_ci_low": math.nan, "poi_ci_high": math.nan}
        if baseline and c != baseline and baseline in grids and len(grids[c]) == len(grids[baseline]):
            p, plo, phi = probability_of_improvement(grids[c], grids[baseline], samples, seed + 31 * k + 7)
            row.update(poi_vs_baseline=p, poi_ci_low=plo, poi_ci_high=phi)
        out.append(row)
    return out
