"""One row of metrics per stored episode (``episodes.csv``), computed from its trajectory.

Definitions are in ``metrics.py``. Settling needs the dwell (``metrics.dwell_s``); a NaN
settling time is censored (never settled), never missing; an episode that terminated on a
failure (travel limit, wall, ring lost) is censored in every segment, and a crashed one too.
``success``: every segment settled so and no failure termination. Tracking metrics cover each
segment after its first ``metrics.transient_s``: for continuing disturbances (vibration, ramp,
random walk) they are the score (``tracking_score``, for a variant with ``score: tracking``);
for a step they are the steady state.
"""

from __future__ import annotations

import math

import numpy as np

from pipealign.benchmarks.analysis import metrics as M
from pipealign.benchmarks.analysis.aggregate import episode_score
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.benchmarks.spec.scenarios import variant_scenarios, variants

COLUMNS = ["variant", "controller", "scenario", "training_seed", "success", "failed",
           "failure", "settling_time_s", "recovery_time_s", "settling_time_2pct_s",
           "rise_time_s", "overshoot_mm", "steady_state_error_mm", "steady_state_max_mm",
           "recovery_steady_state_error_mm", "measurement_bias_mm", "iae_mm_s", "itae_mm_s2",
           "rmse_mm", "tracking_rms_mm", "tracking_max_mm", "time_in_band_share",
           "control_effort", "saturation_share", "actuator_travel_mm", "travel_margin_mm",
           "invalid_frames", "compute_ms_median", "compute_ms_p99", "oracle_settling_s",
           "oracle_ratio", "oracle_recovery_s", "recovery_oracle_ratio", "score",
           "solver_flags"]


_TEXT = {"variant", "controller", "scenario", "failure"}


def rows_from_csv(records: list[dict[str, str]]) -> list[dict]:
    """``episodes.csv``'s rows (``csv.DictReader``'s strings) typed as :func:`episode_row`
    makes them: text, the training seed and solver flags as ints, ``success`` and ``failed`` as
    bools, every metric a float (``inf`` and ``nan`` included), to the file's 6 decimals."""
    out = []
    for rec in records:
        row: dict = {}
        for k, v in rec.items():
            if k in _TEXT:
                row[k] = v
            elif k in ("success", "failed"):
                row[k] = v == "True"
            elif k in ("training_seed", "solver_flags", "invalid_frames"):
                f = float(v) if v != "" else math.nan
                row[k] = int(f) if math.isfinite(f) else f  # NaN for a crashed episode
            else:
                row[k] = float(v) if v != "" else math.nan
        out.append(row)
    return out


def tracking_score(tracking_rms_mm: float, reference_mm: float) -> float:
    """The share of the disturbance's motion rejected: ``1 - tracking RMS / reference``, the
    reference the RMS of the disturbance about its mean over the same windows (holding the best
    fixed position scores 0, perfect tracking 1), clipped to [0, 1]; NaN without a reference."""
    if not (math.isfinite(reference_mm) and reference_mm > 0):
        return math.nan
    if not math.isfinite(tracking_rms_mm):
        return 0.0
    return float(min(max(1.0 - tracking_rms_mm / reference_mm, 0.0), 1.0))


def tracking_references(cfg: BenchConfig) -> dict[tuple[str, str], float]:
    """Per (variant, scenario id) of a tracking-scored variant: the RMS of the disturbance about
    its mean over the tracking windows (each segment after ``metrics.transient_s``), at the
    control times: the error of holding the best fixed position, what a tracking score of 0
    means (``episodes.tracking_score``)."""
    out = {}
    for var in variants(cfg):
        if var.score != "tracking":
            continue
        _, dt, steps, _ = cfg.variant_env(var).plant()
        t = dt * np.arange(1, steps + 1)
        for sc in variant_scenarios(cfg, var):
            starts = sc.segment_starts_s(dt * steps)
            ends = [*starts[1:], dt * steps + 1e-9]
            mask = np.zeros(t.shape, bool)
            for s0, s1 in zip(starts, ends, strict=True):
                mask |= (t >= s0 + cfg.metrics.transient_s) & (t < s1)
            d = np.array([sc.disturbance_mm(x) for x in t[mask]]).reshape(-1, 2)
            out[(var.label, sc.id)] = (float(np.sqrt(np.mean(np.sum((d - d.mean(axis=0)) ** 2, axis=1))))
                                       if len(d) else math.nan)
    return out


def lunette_limits(cfg: BenchConfig) -> dict[tuple[str, str], tuple]:
    """Per (variant, scenario id): ``(the command at which the drive saturates, the travel
    limit)`` (None: no limit). The first is the nominal speed limit (the action's bound), or,
    where the scenario's true drive is slower (a plant deviation: a lower speed limit or motor
    gain), the command that drive reaches its own limit at: what ``saturation_share`` counts."""
    out = {}
    for v in variants(cfg):
        nominal = cfg.variant_env(v).plant()[0]
        for sc in variant_scenarios(cfg, v):
            limit = nominal.speed_limit_mm_s
            if limit is not None and sc.plant is not None:
                true = sc.plant.lunette(nominal).speed_limit_mm_s
                limit = min(limit, true / sc.plant.motor_gain)
            out[(v.label, sc.id)] = (limit, nominal.travel_limit_mm)
    return out


def episode_row(key, result, bounds, cfg: BenchConfig, limits: dict,
                references: dict | None = None) -> dict:
    """``limits``: :func:`lunette_limits` (the drive's saturating command, the travel limit);
    ``references``: :func:`tracking_references`, for the variants
    scored on tracking (their ``score`` is :func:`tracking_score`; failed episodes score 0)."""
    variant, controller, scenario, training_seed = key
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update(variant=variant, controller=controller, scenario=scenario,
               training_seed=training_seed, failed=not result["ok"], failure="", solver_flags=0)
    oracle = bounds.get((variant, scenario), [math.nan, math.nan])
    row.update(oracle_settling_s=oracle[0], oracle_recovery_s=oracle[1] if len(oracle) > 1 else math.nan)
    if not result["ok"]:
        row.update(success=False, failure=result["traceback"].strip().splitlines()[-1], score=0.0)
        return row
    a = result["arrays"]
    t, xy = a["t_s"], a["true_centre_mm"]
    e = np.linalg.norm(xy, axis=1)
    m = cfg.metrics
    band, window = cfg.band_mm(variant), m.steady_window_s
    starts = list(a["segments_s"])
    end = float(a["horizon_s"]) + 1e-9
    ends = [*starts[1:], end]
    settle = [M.settling_time(t, e, s0, s1, band, m.dwell_s) for s0, s1 in zip(starts, ends, strict=True)]
    if result["failure"]:  # terminated early: no segment was seen to its end
        settle = [math.nan] * len(settle)
    dt = float(t[1] - t[0]) if len(t) > 1 else float(t[0])
    ss_mean, ss_max = M.steady_state(t, e, starts[0], ends[0], window)
    track = M.tracking(t, e, [(s0 + m.transient_s, s1) for s0, s1 in zip(starts, ends, strict=True)],
                       band)
    speed_limit, travel_limit = limits[(variant, scenario)]
    row.update(
        failure=result["failure"],
        settling_time_s=settle[0],
        recovery_time_s=settle[1] if len(settle) > 1 else math.nan,
        settling_time_2pct_s=M.settling_time_2pct(t, e, starts[0], ends[0]),
        rise_time_s=M.rise_time(t, e, starts[0], ends[0]),
        overshoot_mm=M.overshoot_mm(t, xy, starts[0], ends[0]),
        steady_state_error_mm=ss_mean, steady_state_max_mm=ss_max,
        recovery_steady_state_error_mm=(M.steady_state(t, e, starts[1], ends[1], window)[0]
                                        if len(starts) > 1 else math.nan),
        measurement_bias_mm=M.measurement_bias_mm(t, a["measured_centre_mm"], xy, a["valid"],
                                                  starts[0], ends[0], window),
        iae_mm_s=M.iae(t, e, 0.0, end, dt), itae_mm_s2=M.itae(t, e, 0.0, end, dt),
        rmse_mm=M.rmse(t, e, 0.0, end),
        tracking_rms_mm=track[0], tracking_max_mm=track[1], time_in_band_share=track[2],
        control_effort=M.control_effort(a["command_mm_s"], dt),
        saturation_share=M.saturation_share(a["command_mm_s"], speed_limit),
        actuator_travel_mm=M.actuator_travel_mm(a["lunette_mm"]),
        travel_margin_mm=M.travel_margin_mm(a["lunette_mm"], travel_limit),
        invalid_frames=int((~a["valid"].astype(bool)).sum()),
        compute_ms_median=float(np.median(a["compute_s"]) * 1e3),
        compute_ms_p99=float(np.percentile(a["compute_s"], 99) * 1e3),
        solver_flags=len(result.get("flags", [])),
    )
    row["oracle_ratio"] = _ratio(row["settling_time_s"], row["oracle_settling_s"])
    row["recovery_oracle_ratio"] = _ratio(row["recovery_time_s"], row["oracle_recovery_s"])
    row["success"] = bool(not result["failure"] and all(np.isfinite(settle)))
    row["score"] = episode_score(row)
    if references is not None and (variant, scenario) in references:
        row["score"] = (0.0 if result["failure"] else
                        tracking_score(row["tracking_rms_mm"], references[(variant, scenario)]))
    return row


def _ratio(a, b) -> float:
    """Settling over the bound; ``inf`` when censored (NaN without a bound)."""
    if not (math.isfinite(b) and b > 0):
        return math.nan
    return a / b if math.isfinite(a) else math.inf
