"""Metrics of a stored trajectory: pure functions of arrays, each defined in its docstring.

A trajectory is sampled at ``t`` (s) with the true centre error ``e`` (mm, Euclidean norm of
the true centre); a *segment* is ``[t0, t1)``: the start of the episode or a disturbance's
onset, to the next onset or the end.
"""

from __future__ import annotations

import math

import numpy as np


def settling_time(t: np.ndarray, error: np.ndarray, t0: float, t1: float,
                  band: float = 1.0) -> float:
    """Time from ``t0`` until the error enters the band for good within ``[t0, t1)``.

    The earliest sample time ``t_k >= t0`` after which every sample up to ``t1`` (excluded)
    has ``error <= band``, minus ``t0``; 0 if the segment starts inside the band and stays.
    NaN (censored: not settled) if the last sample of the segment is outside the band or the
    segment has no samples.
    """
    t, error = np.asarray(t, float), np.asarray(error, float)
    m = (t >= t0) & (t < t1)
    tt, ee = t[m], error[m]
    if tt.size == 0 or not (ee[-1] <= band):
        return math.nan
    outside = np.nonzero(~(ee <= band))[0]
    if outside.size == 0:
        return float(tt[0] - t0)
    return float(tt[outside[-1] + 1] - t0)
