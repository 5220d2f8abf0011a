"""Statistics for benchmark tables: pure functions of arrays, censoring-aware and hierarchical.

Censored values are ``+inf`` (a settling time that never came), never dropped: a median over a
set with more than half censored is ``inf`` ("not settled"), and so is an IQM with more than a
quarter. Medians and quantiles are taken without interpolation (``inverted_cdf``: the lower
median, as Kaplan-Meier reads it), so ``inf`` stays ``inf`` and +-inf never average to NaN.

Data are grouped ``(stratum, scenario, training seed)``: a benchmark's scenarios are the
independent units, strata (variants, tasks) are fixed, and a trained controller's seeds are
units too: each seed is one trained policy, run on every scenario, so seeds and scenarios are
*crossed*. The bootstrap draws, per resample, the scenarios with replacement within each
stratum and, independently, whole training seeds with replacement, the same seeds in every
stratum (seed 2's policy is the same policy on every task); the resampled grid is every drawn
seed on every drawn scenario (:func:`hierarchical_bootstrap`). Drawing whole seeds keeps the
seed effect (a poor seed is poor everywhere), which resampling episodes within a scenario
would average away. A controller with one seed resamples scenarios only, as before seeds were
units. Paired comparisons draw the scenarios once for both entries of a pair (every pair of a
task the same draws: :func:`keyed_rng`), and each entry's seeds from its own stream. Seeded:
the same inputs give the same intervals. NaN means *undefined* (no value can exist), not
censored: statistics of undefined values are NaN, never silently dropped.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np


def censored(x) -> np.ndarray:
    """Floats with NaN (censored) as ``+inf``."""
    x = np.asarray(x, float)
    return np.where(np.isnan(x), np.inf, x)


def iqm(x, axis=-1):
    """Interquartile mean: the mean of the middle 50 % (25 % trimmed each side); ``inf`` when
    more than a quarter of the values are. NaN (undefined, not censored) gives NaN."""
    x = np.asarray(x, float)
    undefined = np.isnan(x).any(axis=axis)
    x = np.sort(x, axis=axis)
    n = x.shape[axis]
    if n == 0:
        return math.nan
    lo = int(n * 0.25)
    mid = np.take(x, range(lo, n - lo), axis=axis)
    with np.errstate(invalid="ignore"):
        out = np.where(undefined, np.nan, np.mean(mid, axis=axis))
    return float(out) if np.ndim(out) == 0 else out


def median(x, axis=-1):
    """The lower median (``inverted_cdf``: the smallest value with at least half the values at
    or below it), as the Kaplan-Meier median reads a censored sample: ``inf`` only when more
    than half are; +-inf stay ordered (a median is never NaN from them). NaN gives NaN."""
    x = np.asarray(x, float)
    if x.size == 0:
        return math.nan
    out = np.quantile(x, 0.5, method="inverted_cdf", axis=axis)
    out = np.where(np.isnan(x).any(axis=axis), np.nan, out)
    return float(out) if np.ndim(out) == 0 else out


def settled_share(x, axis=-1):
    """Share of finite (settled) values."""
    out = np.mean(np.isfinite(np.asarray(x, float)), axis=axis)
    return float(out) if np.ndim(out) == 0 else out


STATISTICS = {"median": median, "iqm": iqm, "settled_share": settled_share, "mean": np.mean}


def grid(values, scenarios, seeds) -> np.ndarray:
    """(scenarios, seeds) array of ``values`` (one per episode) indexed by its scenario and seed
    labels; every scenario must have every seed (NaN fills a missing episode: censored)."""
    sc = sorted(set(scenarios))  # sorted: two controllers' grids pair row by row
    sd = sorted(set(seeds))
    out = np.full((len(sc), len(sd)), np.nan)
    for v, a, b in zip(values, scenarios, seeds, strict=True):
        out[sc.index(a), sd.index(b)] = v
    return out


def keyed_rng(seed: int, *keys: str) -> np.random.Generator:
    """A random stream of its own for ``seed`` and ``keys`` (a task, an entry's label): an
    entry's draws are the same whatever else is in the table and in whatever order, so two
    pairs of one task see the same scenarios and one entry the same seeds in every task."""
    words = [int.from_bytes(hashlib.sha256(k.encode()).digest()[:8], "little") for k in keys]
    return np.random.default_rng([seed, *words])


def scenario_draws(n: int, samples: int, rng: np.random.Generator) -> np.ndarray:
    """(samples, n) scenario indices drawn with replacement; one scenario is kept as it is
    (nothing to resample: the interval is then the seeds' spread, or none)."""
    return rng.integers(0, n, (samples, n)) if n > 1 else np.zeros((samples, 1), int)


def seed_draws(n: int, samples: int, rng: np.random.Generator) -> np.ndarray:
    """(samples, n) whole training seeds drawn with replacement (zeros for one seed)."""
    return rng.integers(0, n, (samples, n))


def crossed(g: np.ndarray, sc: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """(samples, scenarios x seeds) resampled episodes of a (scenarios, seeds) grid: every drawn
    seed (``sd``, (samples, seeds)) on every drawn scenario (``sc``, (samples, scenarios))."""
    samples = sc.shape[0]
    return g[sc[:, :, None], sd[:, None, :]].reshape(samples, -1)


def _strata_draws(strata: list[np.ndarray], samples: int, rng: np.random.Generator):
    """Each stratum's scenario draws, then one draw of seeds shared by every stratum (the same
    policies in every task; strata with another number of seeds draw their own)."""
    sc = [scenario_draws(g.shape[0], samples, rng) for g in strata]
    shared: dict[int, np.ndarray] = {}
    sd = [shared.setdefault(g.shape[1], seed_draws(g.shape[1], samples, rng)) for g in strata]
    return sc, sd


def _interval(values: np.ndarray, level: float) -> tuple[float, float]:
    a = (1 - level) / 2
    lo, hi = np.quantile(values, [a, 1 - a], method="inverted_cdf")
    return float(lo), float(hi)


def hierarchical_bootstrap(strata: list[np.ndarray], statistic, samples: int, seed: int,
                           level: float = 0.95) -> tuple[float, float, float]:
    """(estimate, low, high) of ``statistic`` over every episode of ``strata`` (each a
    (scenarios, seeds) array): per resample, scenarios are drawn with replacement within each
    stratum and whole training seeds with replacement, the same for every stratum (the
    module's docstring); the statistic is taken over the pooled resampled episodes. With one
    seed the scenario draws are those of a scenario-only bootstrap with the same seed."""
    rng = np.random.default_rng(seed)
    flat = np.concatenate([g.ravel() for g in strata])
    est = statistic(flat)
    sc, sd = _strata_draws(strata, samples, rng)
    pooled = np.concatenate([crossed(g, a, b) for g, a, b in zip(strata, sc, sd, strict=True)], axis=1)
    values = np.asarray(statistic(pooled, axis=1), float)
    return (float(est), *_interval(values, level))


def task_mean_bootstrap(strata: list[np.ndarray], statistic, samples: int, seed: int,
                        level: float = 0.95) -> tuple[float, float, float]:
    """(estimate, low, high) of the mean over strata (tasks) of ``statistic`` on each one's
    episodes: every task weighs the same, however many episodes it has and however hard it is
    (a pooled IQM would trim whole hard tasks). Resampled as :func:`hierarchical_bootstrap`
    resamples (one draw of seeds for every task), the same draws in the same order: with one
    stratum the two agree to the bit."""
    rng = np.random.default_rng(seed)
    est = float(np.mean([statistic(g.ravel()) for g in strata]))
    sc, sd = _strata_draws(strata, samples, rng)
    values = np.zeros(samples)
    for g, a, b in zip(strata, sc, sd, strict=True):
        values += np.asarray(statistic(crossed(g, a, b), axis=1), float)
    values /= len(strata)
    return (est, *_interval(values, level))


def cvar(scores, share: float = 0.1) -> float:
    """Conditional value at risk of a score (higher is better): the mean of the worst ``share``
    of the values, at least one of them (safe-control-gym's worst-case figure); NaN when a value
    is undefined or there is none."""
    x = np.sort(np.asarray(scores, float).ravel())
    if x.size == 0 or np.isnan(x).any():
        return math.nan
    return float(np.mean(x[:max(1, math.ceil(share * x.size - 1e-9))]))


def holm(pvalues) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values (NaN entries are left out and stay NaN)."""
    p = np.asarray(pvalues, float)
    out = np.full(p.shape, np.nan)
    ok = np.nonzero(np.isfinite(p))[0]
    if ok.size == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    m = order.size
    running = 0.0
    for i, j in enumerate(order):
        running = max(running, min(1.0, (m - i) * p[j]))
        out[j] = running
    return out


def _finite_stand_in(d: np.ndarray) -> np.ndarray:
    """``d`` with +-inf replaced by +-(a value beyond every finite |d|): the signed-rank test
    uses only ranks and signs, which this keeps."""
    fin = np.abs(d[np.isfinite(d)])
    big = 2.0 * (fin.max() if fin.size else 1.0) + 1.0
    return np.where(np.isposinf(d), big, np.where(np.isneginf(d), -big, d))


def paired_differences(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` per scenario, with censored (``inf``) values: both censored is a tie (0), one
    censored is ``+-inf``."""
    a, b = censored(a), censored(b)
    with np.errstate(invalid="ignore"):
        d = a - b
    return np.where(np.isinf(a) & np.isinf(b), 0.0, d)


#: The fewest non-zero pairs a Wilcoxon p-value is given for. On 5 or fewer the exact two-sided
#: test cannot reach 0.05 (its least p is 2 / 2^n: 0.0625 at 5), and the normal approximation
#: taken under ties is no approximation there: the p-value would only look like evidence. A
#: small run (quick.yaml's 2 scenarios) then also skips scipy.stats' import (0.6 s).
MIN_TEST_PAIRS = 6


def paired_comparison(a_grid: np.ndarray, b_grid: np.ndarray, samples: int, seed: int,
                      test: bool = True, a_label: str = "a", b_label: str = "b") -> dict:
    """Controller A against B on the same scenarios (rows of the (scenarios, seeds) grids):
    each scenario's value is the (lower) median over its training seeds, ``inf`` when most of
    them never settled; the median of the per-scenario differences with a bootstrap interval in
    which seeds are units: per resample, one scenario draw shared by A and B (the pairs stay
    paired), each entry's whole seeds drawn from its own stream (``keyed_rng(seed, "seeds",
    label)``), each scenario's value the median over the drawn seeds. With one seed each the
    interval is the scenario-only bootstrap's with the same seed. The Wilcoxon signed-rank
    p-value is on the per-scenario medians (normal approximation when differences tie;
    ``test=False``, or fewer than :data:`MIN_TEST_PAIRS` non-zero pairs: NaN)."""
    ga, gb = censored(a_grid), censored(b_grid)
    d = paired_differences(median(ga, axis=1), median(gb, axis=1))
    out = {"pairs": int(d.size), "median_difference": median(d) if d.size else math.nan}
    if d.size > 1:
        sc = scenario_draws(d.size, samples, np.random.default_rng(seed))
        a = median(crossed(ga, sc, seed_draws(ga.shape[1], samples, keyed_rng(seed, "seeds", a_label)))
                   .reshape(samples, d.size, -1), axis=2)
        b = median(crossed(gb, sc, seed_draws(gb.shape[1], samples, keyed_rng(seed, "seeds", b_label)))
                   .reshape(samples, d.size, -1), axis=2)
        lo, hi = _interval(median(paired_differences(a, b), axis=1), 0.95)
    else:
        lo = hi = out["median_difference"]
    out["median_difference_ci"] = (lo, hi)
    nz = d[d != 0]
    out["wilcoxon_p"] = math.nan
    if test and nz.size >= MIN_TEST_PAIRS:
        x = _finite_stand_in(nz)
        ties = np.unique(np.abs(x)).size < x.size  # the exact null assumes none
        from scipy import stats  # imported here: 0.8 s a process, paid only by the tests that need it
        out["wilcoxon_p"] = float(stats.wilcoxon(x, method="approx" if ties else "auto").pvalue)
    return out
