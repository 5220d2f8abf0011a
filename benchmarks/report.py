"""Turning stored episodes into tables, plots and a run record (``pipealign bench`` outputs).

Files (all written atomically) in the output folder:
``episodes.csv`` one row per variant x controller x scenario x training seed, every metric;
``summary.csv`` / ``summary.md`` per variant and controller: settle rate, median and IQM with
95 % bootstrap intervals, the ratio to the time-optimal bound, paired comparisons with the
baseline; ``trajectories.npz`` ``<controller>/<scenario>/<training_seed>/<name>`` arrays (the
variant prefixes the controller when there are several; with ``run.trajectories: first`` only
the first scenario's); ``run.json`` the resolved config,
scenario hash, git commit, versions, command line, machine; PNG plots.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from pipealign.benchmarks.config import BenchConfig
from pipealign.envs.files import atomic_write

from . import metrics as M
from .stats import paired_comparison, summarise

COLUMNS = ["variant", "controller", "scenario", "training_seed", "success", "failed",
           "failure", "settling_time_s", "recovery_time_s", "settling_time_2pct_s",
           "rise_time_s", "overshoot_mm", "steady_state_error_mm", "steady_state_max_mm",
           "recovery_steady_state_error_mm", "measurement_bias_mm", "iae_mm_s", "itae_mm_s2",
           "rmse_mm", "control_effort", "actuator_travel_mm", "invalid_frames",
           "compute_ms_median", "compute_ms_p99", "oracle_settling_s", "oracle_ratio",
           "oracle_recovery_s", "recovery_oracle_ratio", "solver_flags"]


def episode_row(key, result, bounds, cfg: BenchConfig) -> dict:
    variant, controller, scenario, training_seed = key
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update(variant=variant, controller=controller, scenario=scenario,
               training_seed=training_seed, failed=not result["ok"], failure="", solver_flags=0)
    if not result["ok"]:
        row.update(success=False, failure=result["traceback"].strip().splitlines()[-1])
        return row
    a = result["arrays"]
    t, xy = a["t_s"], a["true_centre_mm"]
    e = np.linalg.norm(xy, axis=1)
    band, window = cfg.metrics.band_mm, cfg.metrics.steady_window_s
    starts = list(a["segments_s"])
    end = float(a["horizon_s"]) + 1e-9
    ends = [*starts[1:], end]
    settle = [M.settling_time(t, e, s0, s1, band) for s0, s1 in zip(starts, ends, strict=True)]
    dt = float(t[1] - t[0]) if len(t) > 1 else float(t[0])
    ss_mean, ss_max = M.steady_state(t, e, starts[0], ends[0], window)
    oracle = bounds.get((variant, scenario), [math.nan] * len(starts))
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
        rmse_mm=M.rmse(t, e, 0.0, end), control_effort=M.control_effort(a["command_mm_s"], dt),
        actuator_travel_mm=M.actuator_travel_mm(a["lunette_mm"]),
        invalid_frames=int((~a["valid"].astype(bool)).sum()),
        compute_ms_median=float(np.median(a["compute_s"]) * 1e3),
        compute_ms_p99=float(np.percentile(a["compute_s"], 99) * 1e3),
        oracle_settling_s=oracle[0],
        oracle_recovery_s=oracle[1] if len(oracle) > 1 else math.nan,
        solver_flags=len(result.get("flags", [])),
    )
    row["oracle_ratio"] = _ratio(row["settling_time_s"], row["oracle_settling_s"])
    row["recovery_oracle_ratio"] = _ratio(row["recovery_time_s"], row["oracle_recovery_s"])
    row["success"] = bool(not result["failure"] and all(np.isfinite(settle)))
    return row


def _ratio(a, b) -> float:
    return a / b if np.isfinite(a) and np.isfinite(b) and b > 0 else math.nan


def summary_rows(rows: list[dict], cfg: BenchConfig) -> list[dict]:
    samples, seed = cfg.run.bootstrap_samples, cfg.run.seed
    baseline = cfg.run.baseline
    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        vr = [r for r in rows if r["variant"] == variant]
        base = {r["scenario"]: r for r in vr if r["controller"] == baseline}
        for k, controller in enumerate(dict.fromkeys(r["controller"] for r in vr)):
            cr = [r for r in vr if r["controller"] == controller]
            col = {c: np.array([r[c] for r in cr], float) for c in
                   ("settling_time_s", "recovery_time_s", "steady_state_error_mm",
                    "oracle_ratio", "recovery_oracle_ratio", "overshoot_mm", "compute_ms_median")}
            s = summarise(col["settling_time_s"], samples, seed + 17 * k)
            r = summarise(col["recovery_time_s"], samples, seed + 17 * k + 5)
            row = {
                "variant": variant, "controller": controller, "episodes": len(cr),
                "success_rate": float(np.mean([x["success"] for x in cr])),
                "failed": int(sum(x["failed"] for x in cr)),
                "settling_median_s": s["median"], "settling_median_ci": s["median_ci"],
                "settling_iqm_s": s["iqm"], "settling_iqm_ci": s["iqm_ci"],
                "recovery_median_s": r["median"], "recovery_median_ci": r["median_ci"],
                "steady_state_median_mm": _nanmedian(col["steady_state_error_mm"]),
                "overshoot_median_mm": _nanmedian(col["overshoot_mm"]),
                "oracle_ratio_median": _nanmedian(col["oracle_ratio"]),
                "recovery_oracle_ratio_median": _nanmedian(col["recovery_oracle_ratio"]),
                "compute_ms_median": _nanmedian(col["compute_ms_median"]),
            }
            row.update(_across_seeds(cr))
            if baseline and controller != baseline and base:
                paired = [(x["settling_time_s"], base[x["scenario"]]["settling_time_s"])
                          for x in cr if x["scenario"] in base]
                cmp = paired_comparison([p[0] for p in paired], [p[1] for p in paired],
                                        samples, seed + 17 * k + 9)
                row.update(vs_baseline_settling_diff_s=cmp["median_difference"],
                           vs_baseline_diff_ci=cmp["median_difference_ci"],
                           vs_baseline_wilcoxon_p=cmp["wilcoxon_p"])
            out.append(row)
    return out


def _across_seeds(rows: list[dict]) -> dict:
    """A trained controller's spread across its training seeds: the standard deviation
    (ddof 1) of the per-seed settle rate and median settling time; NaN with one seed."""
    seeds = sorted({r["training_seed"] for r in rows})
    out = {"training_seeds": len(seeds), "success_rate_seed_sd": math.nan,
           "settling_median_seed_sd_s": math.nan}
    if len(seeds) > 1:
        per = [[r for r in rows if r["training_seed"] == s] for s in seeds]
        out["success_rate_seed_sd"] = float(np.std([np.mean([r["success"] for r in p]) for p in per],
                                                   ddof=1))
        out["settling_median_seed_sd_s"] = float(np.std(
            [_nanmedian([r["settling_time_s"] for r in p]) for p in per], ddof=1))
    return out


def _nanmedian(x) -> float:
    x = np.asarray(x, float)
    return float(np.median(x[np.isfinite(x)])) if np.isfinite(x).any() else math.nan


def _fmt(v, digits=3) -> str:
    if isinstance(v, tuple):
        return f"[{_fmt(v[0], digits)}, {_fmt(v[1], digits)}]"
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


def markdown_table(summary: list[dict]) -> str:
    cols = [("controller", "controller"), ("success_rate", "settled"),
            ("settling_median_s", "settling s (median)"), ("settling_median_ci", "95 % CI"),
            ("settling_iqm_s", "IQM"), ("oracle_ratio_median", "x bound"),
            ("recovery_median_s", "recovery s"), ("recovery_oracle_ratio_median", "x bound"),
            ("steady_state_median_mm", "steady error mm"), ("overshoot_median_mm", "overshoot mm"),
            ("settling_median_seed_sd_s", "seed sd s"), ("compute_ms_median", "compute ms")]
    lines = []
    for variant in dict.fromkeys(r["variant"] for r in summary):
        if len({r["variant"] for r in summary}) > 1:
            lines.append(f"\n### {variant}\n")
        lines.append("| " + " | ".join(h for _, h in cols) + " |")
        lines.append("|" + "---|" * len(cols))
        for r in (x for x in summary if x["variant"] == variant):
            lines.append("| " + " | ".join(_fmt(r.get(k, "")) for k, _ in cols) + " |")
    return "\n".join(lines)


def _csv(rows: list[dict], columns: list[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(v, 6) if isinstance(v, float | tuple) else v for k, v in r.items()})
    return buf.getvalue()


def provenance(argv: list[str]) -> dict:
    """Where a result came from: git commit, command line, package versions, machine."""
    def version(pkg):
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return None
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"git_commit": commit, "command_line": argv,
            "versions": {p: version(p) for p in ("pipealign", "numpy", "scipy", "opencv-python-headless",
                                                 "numba", "gymnasium", "osqp", "control", "torch",
                                                 "stable-baselines3")},
            "python": sys.version.split()[0], "machine": platform.platform(),
            "cpus": os.cpu_count()}


def run_record(cfg: BenchConfig, scenario_hash: str, argv: list[str]) -> dict:
    return {"config": cfg.model_dump(mode="json"), "config_hash": cfg.config_hash,
            "scenario_hash": scenario_hash, **provenance(argv)}


def write_outputs(out: Path, cfg: BenchConfig, results: dict, bounds: dict, scenario_hash: str,
                  argv: list[str]) -> tuple[list[dict], list[dict]]:
    out.mkdir(parents=True, exist_ok=True)
    keys = sorted(results)
    rows = [episode_row(k, results[k], bounds, cfg) for k in keys]
    summary = summary_rows(rows, cfg)
    atomic_write(out / "episodes.csv", _csv(rows, COLUMNS))
    atomic_write(out / "summary.csv", _csv(summary, list(dict.fromkeys(k for r in summary for k in r))))
    title = f"# {cfg.name}: benchmark summary\n\n"
    note = (f"Settling: time to stay within +-{cfg.metrics.band_mm:g} mm; 'x bound' is the ratio to "
            "the time-optimal bound (controllers/oracle.py). Medians with 95 % bootstrap "
            f"intervals ({cfg.run.bootstrap_samples} resamples, seeded).\n\n")
    atomic_write(out / "summary.md", title + note + markdown_table(summary) + "\n")
    several = len({k[0] for k in keys}) > 1
    first = min(k[2] for k in keys) if cfg.run.trajectories == "first" else None
    arrays = {}
    for k in keys:
        res = results[k]
        if not res["ok"] or (first is not None and k[2] != first):
            continue
        prefix = f"{k[0]}:{k[1]}" if several else k[1]
        for name in ("t_s", "true_centre_mm", "measured_centre_mm", "command_mm_s", "valid",
                     "segments_s"):
            a = res["arrays"][name]
            arrays[f"{prefix}/{k[2]}/{k[3]}/{name}"] = (
                a.astype(np.float32) if a.dtype == np.float64 and name != "t_s" else a)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write(out / "trajectories.npz", buf.getvalue())
    atomic_write(out / "run.json", json.dumps(run_record(cfg, scenario_hash, argv), indent=1) + "\n")
    from .plots import plot_all
    plot_all(out, cfg, results, rows, summary)
    return rows, summary
