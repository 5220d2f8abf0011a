"""Metrics of a stored trajectory: pure functions of arrays, each defined in its docstring.

A trajectory is sampled at ``t`` (s, after each control step) with the true centre ``xy``
(mm, N x 2) and its error ``e = |xy|`` (mm); a *segment* is ``[t0, t1)``: from the start of the
episode or a disturbance's onset to the next onset or the end.

Censoring: a settling time is NaN when the segment never settled (within its band for good and
for the dwell). NaN here means *censored*, not missing: summaries count it as ``+inf``
(``stats.py``), never drop it.
"""

from __future__ import annotations

import math

import numpy as np


def _segment(t, values, t0, t1):
    t = np.asarray(t, float)
    m = (t >= t0) & (t < t1)
    return t[m], np.asarray(values, float)[m]


def settling_time(t: np.ndarray, error: np.ndarray, t0: float, t1: float,
                  band: float = 1.0, dwell_s: float = 0.0) -> float:
    """Time from ``t0`` until the error enters the band for good within ``[t0, t1)``.

    The earliest sample time ``t_k >= t0`` after which every sample up to ``t1`` (excluded)
    has ``error <= band``, minus ``t0`` (the first sample's time after ``t0`` if the segment
    starts inside the band and stays: samples are taken after each control step).
    Settled only if it then stays in the band for at least ``dwell_s``: ``t1 - t_k >= dwell_s``
    (an error back in the band just before the segment ends has not shown it stays there).
    NaN (censored: not settled) otherwise, when the last sample of the segment is outside the
    band, or when the segment has no samples.
    """
    tt, ee = _segment(t, error, t0, t1)
    if tt.size == 0 or not (ee[-1] <= band):
        return math.nan
    outside = np.nonzero(~(ee <= band))[0]
    k = 0 if outside.size == 0 else outside[-1] + 1
    if t1 - tt[k] < dwell_s - 1e-9:
        return math.nan
    return float(tt[k] - t0)


def settling_time_2pct(t, error, t0, t1) -> float:
    """Settling time into a band of 2 % of the segment's initial error (python-control's
    ``step_info`` definition, ``SettlingTimeThreshold=0.02``), as :func:`settling_time`."""
    tt, ee = _segment(t, error, t0, t1)
    if tt.size == 0:
        return math.nan
    return settling_time(t, error, t0, t1, band=0.02 * ee[0])


def tracking(t, error, windows, band: float) -> tuple[float, float, float]:
    """(RMS, max, share of samples within ``band``) of the true error over ``windows``, a list
    of ``(start, end)``: for a continuing disturbance (vibration, ramp, random walk) the part of
    each segment after its transient. NaN when the windows hold no sample."""
    t, e = np.asarray(t, float), np.asarray(error, float)
    m = np.zeros(t.shape, bool)
    for a, b in windows:
        m |= (t >= a) & (t < b)
    if not m.any():
        return math.nan, math.nan, math.nan
    x = e[m]
    return float(np.sqrt(np.mean(x * x))), float(x.max()), float(np.mean(x <= band))


SATURATED = 0.99  # a command this share of the limit or more is at the limit


def saturation_share(commands, speed_limit: float | None) -> float:
    """Share of steps with either axis's command at the speed limit (NaN without a limit): how
    much of an episode the task is decided by the limit rather than by the controller. "At" is
    within 1 % of it: an MPC's solution lands a solver's tolerance short of the limit (99.999
    mm/s), and an exact test would count its steps by their last bits.

    ``speed_limit`` is the command at which the drive really saturates
    (``episodes.lunette_limits``): the nominal limit every controller is given, or, under a plant
    mismatch whose true drive is slower, the command that drive reaches its own limit at (the
    scenario's truth, which no controller knows; the metric may read it)."""
    if speed_limit is None:
        return math.nan
    u = np.abs(np.asarray(commands, float))
    if u.size == 0:
        return math.nan
    return float(np.mean(np.max(u, axis=1) >= SATURATED * speed_limit))


def travel_margin_mm(lunette_xy, travel_limit: float | None) -> float:
    """Smallest distance to the lunette's travel limit over the episode, mm (NaN without one)."""
    q = np.abs(np.asarray(lunette_xy, float))
    if travel_limit is None or q.size == 0:
        return math.nan
    return float(travel_limit - q.max())


def rise_time(t, error, t0, t1) -> float:
    """Time for the error to fall from 90 % to 10 % of the segment's initial error (NaN if never)."""
    tt, ee = _segment(t, error, t0, t1)
    if tt.size == 0 or ee[0] <= 0:
        return math.nan
    hi = np.nonzero(ee <= 0.9 * ee[0])[0]
    lo = np.nonzero(ee <= 0.1 * ee[0])[0]
    if hi.size == 0 or lo.size == 0:
        return math.nan
    return float(tt[lo[0]] - tt[hi[0]])


def overshoot_mm(t, xy, t0, t1) -> float:
    """Largest travel past the goal against the segment's initial direction, mm (0 if none).

    The initial offset ``xy(t0)`` defines the direction ``d``; overshoot is ``max(0, max_k
    -(xy_k . d))``: how far the centre went beyond the goal on the other side.
    """
    m = (np.asarray(t) >= t0) & (np.asarray(t) < t1)
    seg = np.asarray(xy, float)[m]
    if seg.shape[0] == 0:
        return math.nan
    n = np.linalg.norm(seg[0])
    if n == 0:
        return 0.0
    return float(max(0.0, np.max(-(seg @ (seg[0] / n)))))


def iae(t, error, t0, t1, dt: float) -> float:
    """Integral of the absolute error over the segment, mm s (rectangle rule, step ``dt``)."""
    _, ee = _segment(t, error, t0, t1)
    return float(ee.sum() * dt)


def itae(t, error, t0, t1, dt: float) -> float:
    """Integral of time-weighted absolute error, ``sum (t - t0) e dt``, mm s^2."""
    tt, ee = _segment(t, error, t0, t1)
    return float(((tt - t0) * ee).sum() * dt)


def rmse(t, error, t0, t1) -> float:
    _, ee = _segment(t, error, t0, t1)
    return float(np.sqrt(np.mean(ee**2))) if ee.size else math.nan


def steady_state(t, error, t0, t1, window_s: float) -> tuple[float, float]:
    """Mean and max true error over the last ``window_s`` of the segment, mm."""
    tt, ee = _segment(t, error, max(t0, t1 - window_s), t1)
    if ee.size == 0:
        return math.nan, math.nan
    return float(ee.mean()), float(ee.max())


def measurement_bias_mm(t, measured_xy, true_xy, valid, t0, t1, window_s: float) -> float:
    """Norm of the mean (measured - true) centre over valid frames of the last ``window_s``."""
    t = np.asarray(t)
    m = (t >= max(t0, t1 - window_s)) & (t < t1) & np.asarray(valid, bool)
    if not m.any():
        return math.nan
    d = np.asarray(measured_xy, float)[m] - np.asarray(true_xy, float)[m]
    return float(np.linalg.norm(d.mean(axis=0)))


def control_effort(commands, dt: float) -> float:
    """Integral of the squared command, ``sum |u|^2 dt``, (mm/s)^2 s."""
    u = np.asarray(commands, float)
    return float((u * u).sum() * dt)


def actuator_travel_mm(lunette_xy) -> float:
    """Total path length of the lunette, mm."""
    q = np.asarray(lunette_xy, float)
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()) if len(q) > 1 else 0.0
