"""Statistics for benchmark tables: robust centres with seeded bootstrap intervals, and paired
comparisons on the same scenarios. Pure functions of arrays (NaN entries are dropped)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def iqm(x) -> float:
    """Interquartile mean: the mean of the middle 50 % (scipy's trimmed mean, 25 % each side)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(stats.trim_mean(x, 0.25)) if x.size else math.nan


def _iqm_along(x, axis=-1):
    """The interquartile mean along an axis (for the vectorised bootstrap; finite input)."""
    return stats.trim_mean(x, 0.25, axis=axis)


def bootstrap_ci(x, statistic, samples: int, seed: int, level: float = 0.95):
    """Percentile bootstrap interval of ``statistic`` (seeded: the same inputs give the same
    interval); ``(nan, nan)`` under two finite values. ``np.median`` and :func:`iqm` are
    evaluated on all resamples at once (the same resamples as one at a time)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 2 or np.all(x == x[0]):
        v = statistic(x) if x.size else math.nan
        return float(v), float(v)
    along = {np.median: np.median, iqm: _iqm_along}.get(statistic)
    res = stats.bootstrap((x,), along or statistic, n_resamples=samples, confidence_level=level,
                          method="percentile", random_state=np.random.default_rng(seed),
                          vectorized=along is not None)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def summarise(x, samples: int, seed: int) -> dict:
    x = np.asarray(x, float)
    fin = x[np.isfinite(x)]
    med_lo, med_hi = bootstrap_ci(fin, np.median, samples, seed)
    iqm_lo, iqm_hi = bootstrap_ci(fin, iqm, samples, seed + 1)
    return {"n": int(x.size), "n_finite": int(fin.size),
            "median": float(np.median(fin)) if fin.size else math.nan,
            "median_ci": (med_lo, med_hi), "iqm": iqm(fin), "iqm_ci": (iqm_lo, iqm_hi)}


def paired_comparison(a, b, samples: int, seed: int) -> dict:
    """``a - b`` on the same scenarios: median difference with a paired bootstrap interval and
    the Wilcoxon signed-rank test's p-value (pairs with a NaN are dropped)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    out = {"pairs": int(ok.sum()), "median_difference": float(np.median(d)) if d.size else math.nan}
    out["median_difference_ci"] = bootstrap_ci(d, np.median, samples, seed)
    if d.size >= 2 and np.any(d != 0):
        out["wilcoxon_p"] = float(stats.wilcoxon(d).pvalue)
    else:
        out["wilcoxon_p"] = math.nan
    return out
