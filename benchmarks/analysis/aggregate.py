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
  from the crossed bootstrap (``stats.task_mean_bootstrap``): per resample, scenarios drawn
  within each task and whole training seeds drawn once for every task (a poor seed is poor
  everywhere: the seed spread stays in the interval), seeded from the entry's own stream
  (``stats.keyed_rng(seed, label)``), so an entry's interval is the same wherever it stands
  among the others (a leaderboard merging entries). With one variant it is that variant's IQM.
  A variant whose ``role`` is ``diagnostic`` is reported on its own and enters no aggregate;
* probability of improvement ``P(X > Y)``, a *paired* variant of rliable's (which compares every
  run of X with every run of Y, a Mann-Whitney statistic): for each variant, the chance that a
  random scenario's score of X beats Y's on the same scenario (ties count half), averaged over
  variants; each scenario's score the mean over training seeds (scores are finite: 0 when
  censored). Its interval treats seeds as units: per resample, one scenario draw per task
  shared by X and Y (the pairs stay paired; ``keyed_rng(seed, task)``), each entry's whole
  seeds drawn from its own stream (``keyed_rng(seed, "seeds", label)``), the same draw in every
  task, each scenario's score the mean over the drawn seeds;
* performance profile: the share of episodes with score above ``tau``, for ``tau`` in [0, 1].
"""

from __future__ import annotations

import math

import numpy as np

from pipealign.benchmarks.analysis.stats import (
    crossed,
    grid,
    iqm,
    keyed_rng,
    scenario_draws,
    seed_draws,
    task_mean_bootstrap,
)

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
    return list(_task_grids(rows, controller).values())


def _task_grids(rows: list[dict], controller: str) -> dict[str, np.ndarray]:
    """:func:`score_grids` by variant label, in the rows' order of variants."""
    out = {}
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant and r["controller"] == controller]
        if mine:
            out[variant] = grid([r["score"] for r in mine], [r["scenario"] for r in mine],
                                [r["training_seed"] for r in mine])
    return out


def _poi(x: np.ndarray, y: np.ndarray, axis=-1):
    """P(X > Y) + P(X = Y) / 2 over paired scenarios (per-scenario scores along ``axis``)."""
    out = np.mean((x > y) + 0.5 * (x == y), axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def _seed_means(g: np.ndarray, sc: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """(samples, scenarios) resampled per-scenario scores: the mean over the drawn seeds."""
    return crossed(g, sc, sd).reshape(sc.shape[0], sc.shape[1], -1).mean(axis=2)


def _entry_seed_draws(grids: list[np.ndarray], samples: int, seed: int, label: str) -> list[np.ndarray]:
    """One draw of whole seeds for an entry, the same in every task (drawn from the entry's own
    stream; tasks with another number of seeds get a draw of their own from it)."""
    rng = keyed_rng(seed, "seeds", label)
    shared: dict[int, np.ndarray] = {}
    return [shared.setdefault(g.shape[1], seed_draws(g.shape[1], samples, rng)) for g in grids]


def probability_of_improvement(a: list[np.ndarray], b: list[np.ndarray], samples: int, seed: int,
                               a_label: str = "a", b_label: str = "b",
                               tasks: list[str] | None = None) -> tuple[float, float, float]:
    """(estimate, low, high) of P(A > B), averaged over variants (``tasks``, their labels: one
    grid of each entry per task), per-scenario scores the mean over seeds; NaN when a score is
    undefined. The interval treats seeds as units (the module's docstring): the scenarios of a
    task drawn from ``keyed_rng(seed, task)``, shared by A and B; each entry's seeds from
    ``keyed_rng(seed, "seeds", label)``, the same draw in every task. An entry against itself
    (same grids, same label) reads 0.5 in every resample."""
    if any(np.isnan(g).any() for g in (*a, *b)):
        return math.nan, math.nan, math.nan
    names = tasks if tasks is not None else [str(i) for i in range(len(a))]
    est = float(np.mean([_poi(x.mean(axis=1), y.mean(axis=1)) for x, y in zip(a, b, strict=True)]))
    sa = _entry_seed_draws(a, samples, seed, a_label)
    sb = _entry_seed_draws(b, samples, seed, b_label)
    draws = np.zeros(samples)
    for x, y, task, da, db in zip(a, b, names, sa, sb, strict=True):
        sc = scenario_draws(x.shape[0], samples, keyed_rng(seed, task))
        draws += _poi(_seed_means(x, sc, da), _seed_means(y, sc, db), axis=1)
    draws /= len(a)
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
    normalized score, with its crossed-bootstrap interval (seeded by the controller's label:
    the same whatever other controllers are in ``rows`` and in whatever order), and the
    probability of improvement over ``baseline`` averaged over the same tasks (seeds as units,
    its draws keyed by task and label). The bootstrap draws the tasks in the order of their
    labels (episodes.csv's), whatever the rows' order. An entry with no episode on a task that
    others have gets a NaN aggregate (undefined: a mean over fewer tasks would rank it beside
    the others' as if it were theirs); ``variants`` counts the tasks it has."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    if tasks is not None:
        rows = [r for r in rows if r["variant"] in set(tasks)]
    present = sorted({r["variant"] for r in rows})  # the draws' order: not the rows'
    grids = {c: _task_grids(rows, c) for c in controllers}
    grids = {c: {t: g[t] for t in present if t in g} for c, g in grids.items()}
    out = []
    for c in controllers:
        if not grids[c]:
            continue
        mine = list(grids[c].values())
        entry_seed = int(keyed_rng(seed, c).integers(2**63))
        est, lo, hi = task_mean_bootstrap(mine, iqm, samples, entry_seed)
        if len(mine) < len(present):  # no episode on some task: no aggregate over them all
            est = lo = hi = math.nan
        row = {"controller": c, "variants": len(mine),
               "episodes": int(sum(g.size for g in mine)),
               "score_iqm": est, "score_ci_low": lo, "score_ci_high": hi,
               "poi_vs_baseline": math.nan, "poi_ci_low": math.nan, "poi_ci_high": math.nan}
        if baseline and c != baseline and baseline in grids and grids[c].keys() == grids[baseline].keys():
            names = list(grids[c])
            p, plo, phi = probability_of_improvement(mine, [grids[baseline][t] for t in names], samples,
                                                     seed + 7, c, baseline, names)
            row.update(poi_vs_baseline=p, poi_ci_low=plo, poi_ci_high=phi)
        out.append(row)
    return out
