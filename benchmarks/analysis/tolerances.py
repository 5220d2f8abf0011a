"""What "the same result" means on another machine: every tolerance, stated once, with its reason.

On one machine a config and its seeds give the same bytes (whatever the number of workers, on a
rerun and on a resume): the determinism tests check that exactly. On another machine a BLAS
kernel that sums in another order, or another CPU, changes a last bit somewhere (a calibration's
least squares, a learned policy's matrix products), and a closed loop grows that bit into a
frame: a pipe that enters the band one control period sooner. So a regenerated table is compared
with the committed one cell by cell under the tolerances below, which are physical: what a rig
could not tell apart.

A regeneration that differs by more is a real change (code, inputs, or a result that hangs on a
boundary the tolerances do not excuse), and the report names the cell, both values and the
tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = ["BAND_MM", "CALIBRATION_TOLERANCES", "COLUMN_TOLERANCES", "Deviation", "LENGTH_MM",
           "RELATIVE", "SCORE", "Tolerance", "compare_calibration", "compare_episode_rows",
           "compare_trajectories", "format_deviations", "max_deviations"]

BAND_MM = 1.0
LENGTH_MM = 0.05
"""Lengths: a twentieth of the +-1 mm settling band, a tenth of the sensor's own noise."""
SCORE = 0.01
"""Scores and shares: a hundredth, under the 0.02 that the suite's verdicts treat as mattering."""
RELATIVE = 0.01
"""Integrals over the transient and path lengths: 1 %. A transient shifted by one 0.02 s period
at the speed limit moves them by about period / transient, 0.02 / 3 s, under 1 %."""


@dataclass(frozen=True)
class Tolerance:
    kind: str  # "exact", "absolute", "relative", "period", "ratio", "ignored"
    value: float = 0.0
    reason: str = ""


_EXACT = Tolerance("exact", reason="identity, counts and flags: exact (a success flag may differ "
                                   "only where a time sits within one period of its boundary)")
_LEN = Tolerance("absolute", LENGTH_MM, "a length: a twentieth of the band")
_TIME = Tolerance("period", 1.0, "a time: within one control period (the closed loop turns a last "
                                 "bit into a frame sooner or later)")
_RATIO = Tolerance("ratio", SCORE, "a ratio of times: within 0.01, or what its times make it "
                                   "(they are held to a period)")
_SHARE = Tolerance("absolute", SCORE, "a share of samples or a score: within 0.01")
_REL = Tolerance("relative", RELATIVE, "an integral or a path: within 1 %")

COLUMN_TOLERANCES: dict[str, Tolerance] = {
    **dict.fromkeys(["variant", "controller", "scenario", "training_seed", "success", "failed",
                     "failure", "invalid_frames", "solver_flags"], _EXACT),
    **dict.fromkeys(["settling_time_s", "recovery_time_s", "settling_time_2pct_s", "rise_time_s",
                     "oracle_settling_s", "oracle_recovery_s"], _TIME),
    **dict.fromkeys(["overshoot_mm", "steady_state_error_mm", "steady_state_max_mm",
                     "recovery_steady_state_error_mm", "measurement_bias_mm", "tracking_rms_mm",
                     "tracking_max_mm", "travel_margin_mm"], _LEN),
    **dict.fromkeys(["iae_mm_s", "itae_mm_s2", "rmse_mm", "control_effort", "actuator_travel_mm"],
                    _REL),
    **dict.fromkeys(["oracle_ratio", "recovery_oracle_ratio", "score"], _RATIO),
    **dict.fromkeys(["time_in_band_share", "saturation_share"], _SHARE),
    **dict.fromkeys(["compute_ms_median", "compute_ms_p99"],
                    Tolerance("ignored", reason="wall-clock time: never the same twice")),
}
"""``episodes.csv``'s columns. A column not listed is compared exactly."""

FLIPPABLE = {"success"}  # the flag that a time on its boundary may flip
CENSORABLE = {c for c, t in COLUMN_TOLERANCES.items() if t in (_TIME, _RATIO)}  # NaN when censored

# The ratio columns: (settling column, bound column) of each segment they divide.
_RATIO_OF = {"oracle_ratio": [("settling_time_s", "oracle_settling_s")],
             "recovery_oracle_ratio": [("recovery_time_s", "oracle_recovery_s")],
             "score": [("settling_time_s", "oracle_settling_s"),
                       ("recovery_time_s", "oracle_recovery_s")]}

CALIBRATION_TOLERANCES: dict[str, Tolerance] = {
    "deg": Tolerance("absolute", 1e-5, "a calibrated angle's error: the least squares converge to "
                                       "the same optimum along another path (kernels differ near "
                                       "1e-8 deg); 1e-5 deg is a thousandth of its spread over "
                                       "trials"),
    "mm": Tolerance("absolute", 1e-4, "a calibrated length's error: the same optimum, 1e-4 mm"),
    "px": Tolerance("absolute", 1e-4, "a reprojection residual: the same optimum, 1e-4 px"),
    "scale": Tolerance("relative", 1e-6, "a lens scale (dimensionless): the same optimum"),
    "2sd": Tolerance("absolute", 0.05, "a share of trials within two standard deviations: a trial "
                                      "whose error sits on that line may cross it (2 of 40)"),
}
"""Table 1's and the accuracy table's numbers, by the unit their name (or its parent's) ends in;
anything else exactly."""


@dataclass(frozen=True)
class Deviation:
    where: str  # the row, e.g. "base/mpc/random-0000/0"
    column: str
    got: object
    want: object
    tolerance: str
    ok: bool

    def line(self) -> str:
        verdict = "within" if self.ok else "BEYOND"
        return (f"{self.where} {self.column}: {self.got} against {self.want} committed "
                f"({verdict} {self.tolerance})")


def _float(value) -> float | None:
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _same(a, b) -> bool:
    fa, fb = _float(a), _float(b)
    if fa is not None and fb is not None:
        return fa == fb or (math.isnan(fa) and math.isnan(fb))
    return str(a) == str(b)


def _describe(tol: Tolerance, period_s: float) -> str:
    if tol.kind == "period":
        return f"one period, {period_s:g} s"
    if tol.kind == "relative":
        return f"{tol.value:.0%}"
    if tol.kind == "ratio":
        return f"{tol.value:g}, or what its times make it"
    if tol.kind == "absolute":
        return f"{tol.value:g}"
    return tol.kind


def _segment_ratio(column: str, settle: float, bound: float) -> float:
    if column == "score":  # aggregate.segment_score: bound / settling, capped at 1
        return 1.0 if settle <= 0 else min(bound / settle, 1.0)
    return settle / bound


def _ratio_of_times(column: str, row: Mapping) -> float | None:
    """A ratio column recomputed from its row's own times (None where one is censored)."""
    parts = []
    for settle_col, bound_col in _RATIO_OF[column]:
        t, b = _float(row.get(settle_col)), _float(row.get(bound_col))
        if b is None or not math.isfinite(b):
            continue  # no bound for this segment: not part of the score
        if t is None or not math.isfinite(t) or b <= 0:
            return None
        parts.append(_segment_ratio(column, t, b))
    if not parts:
        return None
    return float(np.mean(parts)) if column == "score" else parts[0]


def _within(column: str, tol: Tolerance, got, want, period_s: float, row_got: Mapping,
            row_want: Mapping, flips: bool, tracking: bool) -> bool:
    if tol.kind == "ignored" or _same(got, want):
        return True
    g, w = _float(got), _float(want)
    if tol.kind == "exact" or g is None or w is None:
        return flips and column in FLIPPABLE
    if math.isnan(g) or math.isnan(w):  # censored in one run only: a boundary case
        return flips and column in CENSORABLE
    if tol.kind == "ratio" and tracking and column == "score":
        tol = _SHARE  # a tracking task's score is a share of the motion rejected
    if tol.kind == "absolute":
        return abs(g - w) <= tol.value + 1e-12
    if tol.kind == "relative":
        return abs(g - w) <= tol.value * max(abs(g), abs(w)) + 1e-9
    if tol.kind == "period":
        return abs(g - w) <= period_s * tol.value + 1e-9
    if tol.kind == "ratio":
        if abs(g - w) <= tol.value + 1e-12:
            return True
        if (g == 0) != (w == 0):  # a score of 0: censored in one run only
            return flips
        # Beyond 0.01, a ratio may move only as its times do (each held to a period, as its
        # own cell): it must be what both rows' times make it, to the csv's six decimals.
        return all(r is not None and abs(v - r) <= 2e-6 for v, r in
                   ((g, _ratio_of_times(column, row_got)), (w, _ratio_of_times(column, row_want))))
    raise ValueError(f"unknown tolerance kind {tol.kind!r}")


def _flips(row_got: Mapping, row_want: Mapping, period_s: float,
           boundaries_s: Iterable[float]) -> bool:
    """Whether the rows differ in a segment's censoring where the run that settled did so
    within one period of that segment's last chance (its end less the dwell): only there may a
    success flag (and the censored times and scores) differ."""
    for col, bound in zip(("settling_time_s", "recovery_time_s"), boundaries_s, strict=False):
        g, w = _float(row_got.get(col)), _float(row_want.get(col))
        if g is None or w is None or math.isnan(g) == math.isnan(w):
            continue
        settled = w if math.isnan(g) else g
        if abs(settled - bound) <= period_s + 1e-9:
            return True
    return False


def compare_episode_rows(got: list[Mapping], want: list[Mapping],
                         period_s: float | Mapping[str, float],
                         boundaries_s: Mapping[tuple[str, str], list[float]] | None = None,
                         tracking_variants: Iterable[str] = ()) -> list[Deviation]:
    """Every differing cell of two ``episodes.csv`` tables (rows as dicts), as :class:`Deviation`;
    ``ok`` says whether it lies within :data:`COLUMN_TOLERANCES`. Rows are matched on (variant,
    controller, scenario, training seed); a row in one table only, or twice in one, is a
    deviation beyond any tolerance. ``period_s``: the control period (or one per variant);
    ``boundaries_s``: per (variant, scenario) the last settling time each segment allows (its
    length less the dwell), for the flags' rule; ``tracking_variants``: those scored on tracking."""
    def key(r):
        return f"{r['variant']}/{r['controller']}/{r['scenario']}/{r['training_seed']}"

    out = []
    tables = []
    for rows in (got, want):
        keys = [key(r) for r in rows]
        out += [Deviation(k, "(row)", "twice", "once", "exact", False)
                for k in sorted({k for k in keys if keys.count(k) > 1})]
        tables.append({key(r): r for r in rows})
    g_rows, w_rows = tables
    out += [Deviation(k, "(row)", "present" if k in g_rows else "missing",
                      "present" if k in w_rows else "missing", "exact", False)
            for k in sorted(set(g_rows) ^ set(w_rows))]
    tracking = set(tracking_variants)
    for k in [k for k in w_rows if k in g_rows]:
        rg, rw = g_rows[k], w_rows[k]
        period = period_s.get(rw["variant"], math.nan) if isinstance(period_s, Mapping) else period_s
        bounds = (boundaries_s or {}).get((rw["variant"], rw["scenario"]), [])
        flips = _flips(rg, rw, period, bounds)
        for col in dict.fromkeys([*rw, *rg]):
            a, b = rg.get(col, ""), rw.get(col, "")
            if _same(a, b):
                continue
            tol = COLUMN_TOLERANCES.get(col, _EXACT)
            if tol.kind == "ignored":
                continue
            ok = _within(col, tol, a, b, period, rg, rw, flips, rw["variant"] in tracking)
            out.append(Deviation(k, col, a, b, _describe(tol, period), ok))
    return out


def compare_trajectories(got: Mapping[str, np.ndarray], want: Mapping[str, np.ndarray],
                         where: str) -> list[Deviation]:
    """One episode's stored trajectory against the committed one, as a tube in time: each sample
    within :data:`LENGTH_MM` (commands: the speed that moves the pipe that far in one period) of
    the committed samples at the same step or one step either side (a NaN matches a NaN);
    ``valid`` exactly."""
    out = []
    dt = float(np.median(np.diff(want["t_s"]))) if len(want.get("t_s", [])) > 1 else 1.0
    if "valid" in want and not np.array_equal(np.asarray(got["valid"], bool),
                                              np.asarray(want["valid"], bool)):
        n = int(np.sum(np.asarray(got["valid"], bool) != np.asarray(want["valid"], bool))) \
            if np.shape(got["valid"]) == np.shape(want["valid"]) else "all"
        out.append(Deviation(where, "valid", f"{n} frames differ", "0", "exact", False))
    for name, tol in (("true_centre_mm", LENGTH_MM), ("measured_centre_mm", LENGTH_MM),
                      ("command_mm_s", LENGTH_MM / dt)):
        if name not in want:
            continue
        w = np.asarray(want[name], float)
        g = np.asarray(got[name], float)
        if g.shape != w.shape:
            out.append(Deviation(where, name, g.shape, w.shape, "the same shape", False))
            continue
        err = _tube_error(g, w)
        worst = float(np.nanmax(err)) if err.size else 0.0
        if worst > 0:
            out.append(Deviation(where, name, f"largest deviation {worst:.6g}", "0",
                                 f"{tol:g} within one step", worst <= tol + 1e-12))
    return out


def _tube_error(g: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per sample of ``g``, its distance to the nearest of ``w``'s samples one step either side."""
    g2, w2 = g.reshape(len(g), -1), w.reshape(len(w), -1)
    best = np.full(g2.shape, np.inf)
    for shift in (-1, 0, 1):
        sh = np.full_like(w2, np.inf)  # no neighbour beyond the ends
        if shift < 0:
            sh[1:] = w2[:-1]
        elif shift > 0:
            sh[:-1] = w2[1:]
        else:
            sh = w2
        d = np.abs(g2 - sh)
        d[np.isnan(g2) & np.isnan(sh)] = 0.0  # an invalid frame where the other run has one
        best = np.fmin(best, d)
    return np.where(np.isnan(best), np.inf, best).max(axis=1)


def compare_calibration(got: Mapping, want: Mapping, where: str, unit: str | None = None
                        ) -> list[Deviation]:
    """Two Table 1 or accuracy records (a trial's row or a summary, nested dicts allowed) under
    :data:`CALIBRATION_TOLERANCES`, by the unit a field's name (or its parent's) ends in;
    anything without a unit exactly."""
    out = []
    for k in dict.fromkeys([*want, *got]):
        a, b = got.get(k), want.get(k)
        u = next((u for u in CALIBRATION_TOLERANCES
                  if str(k).endswith(f"_{u}") or f"_{u}_" in str(k)), unit)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += compare_calibration(a, b, f"{where}/{k}", u)
            continue
        if _same(a, b):
            continue
        fa, fb = _float(a), _float(b)
        if u is None or fa is None or fb is None:
            out.append(Deviation(where, str(k), a, b, "exact", False))
            continue
        tol = CALIBRATION_TOLERANCES[u]
        limit = tol.value * (max(abs(fa), abs(fb)) if tol.kind == "relative" else 1.0)
        out.append(Deviation(where, str(k), a, b, f"{tol.value:g} {u}",
                             abs(fa - fb) <= limit + 1e-12))
    return out


def max_deviations(deviations: Iterable[Deviation]) -> dict[str, float]:
    """The largest absolute difference per column among deviations between two finite numbers
    (flags and censored cells are counted by :func:`format_deviations`, not sized here)."""
    worst: dict[str, float] = {}
    for d in deviations:
        a, b = _float(d.got), _float(d.want)
        if a is not None and b is not None and math.isfinite(a) and math.isfinite(b):
            worst[d.column] = max(worst.get(d.column, 0.0), abs(a - b))
    return worst


def format_deviations(deviations: list[Deviation], limit: int = 20) -> str:
    """The deviations beyond tolerance first, then those within, one line each."""
    bad = [d for d in deviations if not d.ok]
    good = [d for d in deviations if d.ok]
    lines = [d.line() for d in bad[:limit]]
    if len(bad) > limit:
        lines.append(f"... and {len(bad) - limit} more beyond tolerance")
    lines.append(f"{len(bad)} cells beyond tolerance, {len(good)} within it")
    return "\n".join(lines)
