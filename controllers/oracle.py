"""The physical limit: the fewest steps in which the lunette can bring the TRUE offset into the
settling band and keep it there, and a controller that plays such a command sequence.

Per segment (the start, and each disturbance's onset) the question "can the centre be inside
the band from step N on?" is a linear program on the discrete-time plant,
solved by scipy's HiGHS; bisection on N finds the least N. Two versions of the plant:

* ``relaxed`` (the bound): any trajectory the true plant can make satisfies it, so its least N
  is a lower bound for every controller. Per step, ``v+ = a v + (1 - a) w`` for some effective
  command ``|w| <= v_max`` (``w = 0`` while commands are still in the delay line); with an
  acceleration limit, ``|v+ - v| <= a_max dt`` and the step's travel within
  ``a_max dt^2 / 2`` of both ``v dt`` and ``v+ dt`` (speed is monotone within a step and its
  rate bounded) and at most ``v_max dt``; without one, the exact lag. The 2-D band is relaxed
  to its circumscribed octagon. Travel limits bound the lunette.
* ``exact`` (playable): the linear lag with commands held over each step and kept within
  ``a_max tau`` of the speed, so the rate limit never binds and the model is the plant itself;
  this is what ``time_optimal_oracle`` sends, a few steps slower than the bound.

Measurement latency does not enter: an oracle needs no measurement. The played plan aims at
half the band (a margin for motor noise). The settling time of a segment is ``N dt``; the
bound is the reference for the benchmark's settling-time ratios.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from pydantic import Field

from .base import Controller, ControllerConfig, register

TAIL_STEPS = 25  # the band must hold this long after N (0.5 s at 50 Hz) for N to count


def _plant_lp(offset_mm, lunette, dt: float, steps: int, settle_at: int, band: float,
              mode: str, lunette0_mm, substeps: int):
    """Constraint matrices of the feasibility LP, on a grid of ``steps * substeps`` intervals.

    Variables per axis ``[w (M), v (M+1), p (M+1)]``, ``M = steps * substeps``; ``w`` is the
    effective command of each interval (held over a control step in ``exact`` mode).
    """
    h = dt / substeps
    # Travel per interval of an ideal speed loop: the command's move time (the seed server's
    # frame time), or the interval itself.
    h_move = h if lunette.move_time_s is None else lunette.move_time_s / substeps
    M = steps * substeps
    tau, vmax = lunette.tau_s, lunette.speed_limit_mm_s or 1e4
    amax = lunette.accel_limit_mm_s2
    rate_limited = amax is not None and tau > 0
    a = math.exp(-h / tau) if tau > 0 else 0.0
    bv = tau * (1 - a)
    nw, nv = M, M + 1
    per_axis = nw + 2 * nv
    n = 2 * per_axis
    eq_rows, in_rows = [], []  # (terms, rhs) and (terms, lo, hi)

    def idx(axis, kind, j):
        return axis * per_axis + {"w": 0, "v": nw, "p": nw + nv}[kind] + j

    bounds = [(None, None)] * n
    delay = lunette.command_delay_steps * substeps
    for axis in range(2):
        for j in range(M):
            w, v0, v1 = idx(axis, "w", j), idx(axis, "v", j), idx(axis, "v", j + 1)
            p0, p1 = idx(axis, "p", j), idx(axis, "p", j + 1)
            bounds[w] = (0.0, 0.0) if j < delay else (-vmax, vmax)
            if mode == "exact" and j % substeps:
                eq_rows.append(([(w, 1.0), (w - 1, -1.0)], 0.0))  # a command holds a whole step
            eq_rows.append(([(v1, 1.0), (v0, -a), (w, -(1 - a))], 0.0))
            if mode == "relaxed" and rate_limited:
                # Speed is monotone within an interval and changes at most amax per second.
                slack = amax * h * h / 2
                in_rows.append(([(v1, 1.0), (v0, -1.0)], -amax * h, amax * h))
                in_rows.append(([(p1, 1.0), (p0, -1.0), (v0, -h)], -slack, slack))
                in_rows.append(([(p1, 1.0), (p0, -1.0), (v1, -h)], -slack, slack))
                in_rows.append(([(p1, 1.0), (p0, -1.0)], -vmax * h, vmax * h))
            else:
                eq_rows.append(([(p1, 1.0), (p0, -1.0), (v0, -bv),
                                 (w, -((h if tau > 0 else h_move) - bv))], 0.0))
                if mode == "exact" and rate_limited:
                    in_rows.append(([(w, 1.0), (v0, -1.0)], -amax * tau, amax * tau))
        bounds[idx(axis, "v", 0)] = (0.0, 0.0)
        if mode == "exact":  # a playable plan ends at rest, so zero commands keep it there
            bounds[idx(axis, "v", M)] = (0.0, 0.0)
        bounds[idx(axis, "p", 0)] = (float(offset_mm[axis]), float(offset_mm[axis]))
        if lunette.travel_limit_mm is not None:
            shift = float(offset_mm[axis]) - float(lunette0_mm[axis])  # centre - lunette
            for j in range(substeps, M + 1, substeps):
                in_rows.append(([(idx(axis, "p", j), 1.0)], shift - lunette.travel_limit_mm,
                                shift + lunette.travel_limit_mm))
    diag = band * math.sqrt(2)
    for k in range(settle_at, steps + 1):  # the band is checked at control steps
        px, py = idx(0, "p", k * substeps), idx(1, "p", k * substeps)
        in_rows += [([(px, 1.0)], -band, band), ([(py, 1.0)], -band, band),
                    ([(px, 1.0), (py, 1.0)], -diag, diag), ([(px, 1.0), (py, -1.0)], -diag, diag)]

    import scipy.sparse as sp  # here, as linprog below: a run whose bounds are stored never loads it

    def matrix(rows):
        r = [i for i, (terms, *_) in enumerate(rows) for _ in terms]
        c = [col for terms, *_ in rows for col, _ in terms]
        v = [val for terms, *_ in rows for _, val in terms]
        return sp.csr_matrix((v, (r, c)), shape=(len(rows), n))

    return (matrix(eq_rows), np.array([b for _, b in eq_rows]), matrix(in_rows),
            np.array([lo for _, lo, _ in in_rows]), np.array([hi for *_, hi in in_rows]),
            bounds, nw, per_axis)


def _feasible(offset_mm, lunette, dt, settle_at, band, mode, lunette0_mm, substeps):
    import scipy.sparse as sp
    from scipy.optimize import linprog  # here: a run whose bounds are stored never imports it

    steps = settle_at + TAIL_STEPS
    A_eq, b_eq, A_in, lo, hi, bounds, nw, per_axis = _plant_lp(
        offset_mm, lunette, dt, steps, settle_at, band, mode, lunette0_mm, substeps)
    problem = dict(A_ub=sp.vstack([A_in, -A_in]).tocsr(), b_ub=np.concatenate([hi, -lo]),
                   A_eq=A_eq, b_eq=b_eq, bounds=bounds)
    res = linprog(np.zeros(A_eq.shape[1]), method="highs", **problem)
    if res.status == 4:  # numerical trouble in simplex on these degenerate feasibility LPs
        res = linprog(np.zeros(A_eq.shape[1]), method="highs-ipm", **problem)
    if res.status != 0:
        return None
    x = res.x
    # Commands per control step (the first interval of each).
    return np.column_stack([x[:nw:substeps], x[per_axis:per_axis + nw:substeps]])


def min_settling_steps(offset_mm, lunette, dt: float, max_steps: int, band: float = 1.0,
                       mode: str = "relaxed", lunette0_mm=None, substeps: int | None = None):
    """Least N (<= ``max_steps``) with the centre in the band from step N for TAIL_STEPS more.

    ``relaxed`` (a lower bound) or ``exact`` (playable). ``substeps`` refines the relaxed grid;
    with the travel per interval also capped by the speed limit, the relaxation's slack only acts
    while accelerating, and 1, 2 and 5 substeps give the same N on the paper's scenario.
    Returns ``(N, commands)`` with one command row per control step, or ``(None, None)`` if
    no N <= ``max_steps`` works.
    Requiring the band for only TAIL_STEPS, not to the segment's end, weakens the condition:
    the result stays a lower bound.
    """
    if mode not in ("relaxed", "exact"):
        raise ValueError(f"mode must be 'relaxed' or 'exact', got {mode!r}")
    substeps = substeps or 1
    lunette0 = offset_mm if lunette0_mm is None else lunette0_mm

    def solve(n):
        return _feasible(offset_mm, lunette, dt, n, band, mode, lunette0, substeps)

    if math.hypot(*offset_mm) <= band:
        plan = solve(0)
        if plan is not None:
            return 0, plan
    lo, hi = 0, max_steps
    if mode == "relaxed":  # the playable plan is feasible here too and far cheaper to find
        hi, _ = min_settling_steps(offset_mm, lunette, dt, max_steps, band, "exact", lunette0)
        if hi is None:
            hi = max_steps
        best = solve(hi)
    else:
        lo, hi, best = _bracket(solve, _steps_guess(offset_mm, lunette, dt, band, max_steps), max_steps)
    if best is None:
        return None, None
    if mode == "relaxed" and hi > 16 and solve(hi - 16) is None:  # a few steps under the plan
        lo = hi - 16
    while hi - lo > 1:
        mid = (lo + hi) // 2
        plan = solve(mid)
        if plan is None:
            lo = mid
        else:
            hi, best = mid, plan
    return hi, best


def _steps_guess(offset_mm, lunette, dt: float, band: float, max_steps: int) -> int:
    """About the exact plan's N: the larger axis's travel at the speed limit, plus the lag, the
    ramp to full speed and the delay (within a few steps on the lunette's long moves)."""
    vmax = lunette.speed_limit_mm_s or 1e4
    ramp = vmax / lunette.accel_limit_mm_s2 if lunette.accel_limit_mm_s2 else 0.0
    travel = max(max(abs(float(offset_mm[0])), abs(float(offset_mm[1]))) - band, 0.0) / vmax
    n = math.ceil((travel + lunette.tau_s + ramp) / dt) + lunette.command_delay_steps
    return min(max(n, 1), max_steps)


def _bracket(solve, guess: int, max_steps: int):
    """``(lo, hi, plan)``: ``lo`` infeasible (0: the offset outside the band), ``hi`` feasible
    with its plan, found from ``guess`` outwards in doubling strides; ``(lo, max_steps, None)``
    when even ``max_steps`` is infeasible. The exact plan's feasibility is monotone in N (a plan
    that ends at rest in the band stays there with zero commands), so the bisection between
    them finds the same least N, and its plan, whatever the guess."""
    plan, step = solve(guess), 4
    if plan is not None:
        lo, hi, best = 0, guess, plan
        while hi - step > 0:
            below = solve(hi - step)
            if below is None:
                return hi - step, hi, best
            hi, best, step = hi - step, below, 2 * step
        return lo, hi, best
    lo = guess
    while lo < max_steps:
        n = min(lo + step, max_steps)
        plan = solve(n)
        if plan is not None:
            return lo, n, plan
        lo, step = n, 2 * step
    return lo, max_steps, None


@lru_cache(maxsize=64)
def _exact_plan(offset_mm: tuple, lunette, dt: float, steps: int, band: float, lunette0_mm: tuple):
    """The playable plan (read-only), cached: every scenario of a set that starts from the same
    state (the paper's 21 runs) asks for the same first plan."""
    _, plan = min_settling_steps(offset_mm, lunette, dt, steps, band, "exact", lunette0_mm)
    if plan is not None:
        plan.flags.writeable = False
    return plan


class OracleConfig(ControllerConfig):
    band_mm: float = Field(1.0, gt=0)
    plan_band_fraction: float = Field(0.5, gt=0, le=1, description=(
        "the played plan aims at this fraction of the band, a margin for motor noise"))


@register
class TimeOptimalOracle(Controller):
    """Plays the ``exact`` minimum-time sequence for the true offset, replanned at each
    disturbance onset from the true state (it reads ``info``: an oracle)."""

    name = "time_optimal_oracle"
    Config = OracleConfig
    uses_ground_truth = True

    def _reset(self) -> None:
        self.plan: np.ndarray | None = None
        self.k = 0
        self.last_disturbance: tuple | None = None
        self.bounds_s: list[float | None] = []

    def _act(self, observation: dict, info: dict | None = None) -> np.ndarray:
        if info is None:
            raise ValueError("time_optimal_oracle needs the environment's info (ground truth)")
        dist = tuple(info["disturbance_mm"])
        if self.plan is None or dist != self.last_disturbance:
            rig = self.rig
            left = max(rig.horizon_steps - int(info["step"]), 1)
            band = self.config.band_mm * self.config.plan_band_fraction
            plan = _exact_plan(tuple(info["true_centre_mm"]), rig.lunette, rig.dt_s, left, band,
                               tuple(info["lunette_mm"]))
            self.plan = plan if plan is not None else np.zeros((left, 2))
            self.k, self.last_disturbance = 0, dist
        # The plan holds the commands *applied* at each step: send them a delay ahead.
        k = self.k + self.rig.lunette.command_delay_steps
        self.k += 1
        return self.plan[k] if k < len(self.plan) else np.zeros(2)
