"""Per (variant, controller) summaries of ``episodes.csv`` rows, and the markdown table.

Every settling statistic counts every episode: a censored settling time is ``+inf`` and a
failed (crashed or terminated) episode is censored too, so a median over a set more than half
censored reads "not settled" and its interval may reach ``inf``; so do the steady state and the
ratios to the bound. Metrics that can be undefined without a failure (tracking after the
transient, saturation share without a speed limit, travel margin without a travel limit,
overshoot, compute time) are summarised over the episodes where they are defined.

Success apart from speed: each cell gives the settled share (``success_rate``: every segment
settled, no failure) and the completed share (``completed_share``: ran to its end without a
failure), each with its interval; ``success_share`` is the cell's success rate, the settled
share on a settling task and the completed share on a tracking task (``score: tracking``, which
never settles by design). Beside the score, on the successful episodes only: the median
settling time (``settling_success_median_s``, NaN on a tracking task) and the median final error
(``final_error_success_median_mm``, the steady-state error; over completed episodes on a
tracking task); NaN when no episode succeeded.

Intervals come from the crossed bootstrap (``stats.hierarchical_bootstrap``): per resample,
scenarios with replacement and whole training seeds with replacement, so a learned entry's
seed spread is in its interval. Paired comparisons with the baseline (settling time) take one
value per scenario, the median over its training seeds, so ``vs_baseline_pairs`` is the number
of scenarios; their interval treats seeds as units too (``stats.paired_comparison``) and their
Wilcoxon p-values, on the per-scenario medians, are Holm-corrected across the table. When the
scenarios are noise replicates of one scenario (``scenarios.kind: paper``) the intervals are
that scenario's spread and no p-value is given: they say nothing about other scenarios.
"""

from __future__ import annotations

import math

import numpy as np

from pipealign.benchmarks.analysis.stats import (
    censored,
    grid,
    hierarchical_bootstrap,
    holm,
    iqm,
    keyed_rng,
    median,
    paired_comparison,
)
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.benchmarks.spec.scenarios import variants

REPLICATES_NOTE = ("The scenarios are noise replicates of one scenario: each interval is the "
                   "within-scenario spread (a bootstrap over replicates), not uncertainty over "
                   "scenarios, and no p-value is given.")


def replicates_of_one_scenario(cfg: BenchConfig) -> bool:
    return cfg.scenarios.kind == "paper"


def _grid(rows: list[dict], column) -> np.ndarray:
    """(scenarios, seeds) grid of ``column`` (a row's key, or a function of the row)."""
    value = column if callable(column) else (lambda r: r[column])
    return grid([value(r) for r in rows], [r["scenario"] for r in rows],
                [r["training_seed"] for r in rows])


def _interval(rows, column, statistic, samples, seed, as_censored=True):
    g = _grid(rows, column)
    return hierarchical_bootstrap([censored(g) if as_censored else g], statistic, samples, seed)


def completed(row: dict) -> bool:
    """The episode ran to its end: it neither crashed nor terminated on a failure."""
    return not row["failed"] and not row["failure"]


def _success(rows: list[dict], tracking: bool, samples: int, seed: int, settled: tuple) -> dict:
    """The success columns of a cell (the module's docstring); ``settled``: the settled share's
    (estimate, low, high), already drawn."""
    done = _interval(rows, lambda r: float(completed(r)), np.mean, samples, seed, as_censored=False)
    share = done if tracking else settled
    wins = [r for r in rows if (completed(r) if tracking else r["success"])]
    return {"completed_share": done[0], "completed_share_ci": done[1:],
            "success_share": share[0], "success_share_ci": share[1:],
            # A tracking task never settles by design: no settling time to report on it.
            "settling_success_median_s": math.nan if tracking else _median(
                [r for r in rows if r["success"]], "settling_time_s"),
            "final_error_success_median_mm": _median(wins, "steady_state_error_mm")}


def summary_rows(rows: list[dict], cfg: BenchConfig) -> list[dict]:
    samples, seed = cfg.run.bootstrap_samples, cfg.run.seed
    baseline, replicates = cfg.run.baseline, replicates_of_one_scenario(cfg)
    tracking = {v.label for v in variants(cfg) if v.score == "tracking"}
    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        vr = [r for r in rows if r["variant"] == variant]
        base = [r for r in vr if r["controller"] == baseline]
        for controller in dict.fromkeys(r["controller"] for r in vr):
            cr = [r for r in vr if r["controller"] == controller]
            # Keyed by the cell, not its position: an entry evaluated beside the committed ones
            # gets the intervals a full report gives it.
            s0 = int(keyed_rng(seed, variant, controller).integers(2**62))
            share = _interval(cr, "success", np.mean, samples, s0 + 1, as_censored=False)
            settle = _interval(cr, "settling_time_s", median, samples, s0 + 2)
            settle_iqm = _interval(cr, "settling_time_s", iqm, samples, s0 + 3)
            recovery = _interval(cr, "recovery_time_s", median, samples, s0 + 4)
            score = _interval(cr, "score", iqm, samples, s0 + 5, as_censored=False)
            row = {
                "variant": variant, "controller": controller, "episodes": len(cr),
                "scenarios": len({r["scenario"] for r in cr}),
                "failed": int(sum(x["failed"] for x in cr)),
                "success_rate": share[0], "success_rate_ci": share[1:],
                "settling_median_s": settle[0], "settling_median_ci": settle[1:],
                "settling_iqm_s": settle_iqm[0], "settling_iqm_ci": settle_iqm[1:],
                "recovery_median_s": recovery[0], "recovery_median_ci": recovery[1:],
                "score_iqm": score[0], "score_ci": score[1:],
                "oracle_ratio_median": _median(cr, "oracle_ratio"),
                "recovery_oracle_ratio_median": _median(cr, "recovery_oracle_ratio"),
                "steady_state_median_mm": _median(cr, "steady_state_error_mm"),
                "overshoot_median_mm": _defined_median(cr, "overshoot_mm"),
                "tracking_rms_median_mm": _defined_median(cr, "tracking_rms_mm"),
                "saturation_share_median": _defined_median(cr, "saturation_share"),
                "travel_margin_min_mm": _defined(cr, "travel_margin_mm", np.min),
                "compute_ms_median": _defined_median(cr, "compute_ms_median"),
            }
            row.update(_success(cr, variant in tracking, samples, s0 + 6, share))
            row.update(_across_seeds(cr))
            if baseline and controller != baseline and base:
                cmp = paired_comparison(_grid(cr, "settling_time_s"), _grid(base, "settling_time_s"),
                                        samples, s0 + 9, test=not replicates, a_label=controller,
                                        b_label=baseline)
                row.update(vs_baseline_pairs=cmp["pairs"],
                           vs_baseline_settling_diff_s=cmp["median_difference"],
                           vs_baseline_diff_ci=cmp["median_difference_ci"],
                           vs_baseline_wilcoxon_p=cmp["wilcoxon_p"])
            out.append(row)
    adjusted = holm([r.get("vs_baseline_wilcoxon_p", math.nan) for r in out])
    for r, p in zip(out, adjusted, strict=True):
        if "vs_baseline_wilcoxon_p" in r:
            r["vs_baseline_p_holm"] = float(p)
    return out


def _median(rows, column) -> float:
    """Median of a column where NaN means censored or failed (settling, ratios to the bound,
    steady state of an episode that never reached its end): NaN counts as ``+inf``; NaN when
    there is no row."""
    return median(censored([r[column] for r in rows]))


def _defined(rows, column, statistic) -> float:
    """A statistic over the episodes where the metric is defined (NaN: it cannot be, e.g. no
    sample after the transient, no travel limit, a crashed episode); NaN when none is."""
    x = np.asarray([r[column] for r in rows], float)
    x = x[np.isfinite(x)]
    return float(statistic(x)) if x.size else math.nan


def _defined_median(rows, column) -> float:
    return _defined(rows, column, np.median)


def _across_seeds(rows: list[dict]) -> dict:
    """A trained controller's spread across its training seeds: the standard deviation
    (ddof 1) of the per-seed settle rate and median settling time (censored counted); NaN with
    one seed or when a seed's median is not settled."""
    seeds = sorted({r["training_seed"] for r in rows})
    out = {"training_seeds": len(seeds), "success_rate_seed_sd": math.nan,
           "settling_median_seed_sd_s": math.nan}
    if len(seeds) > 1:
        per = [[r for r in rows if r["training_seed"] == s] for s in seeds]
        out["success_rate_seed_sd"] = float(np.std([np.mean([r["success"] for r in p]) for p in per],
                                                   ddof=1))
        medians = [_median(p, "settling_time_s") for p in per]
        if all(math.isfinite(m) for m in medians):
            out["settling_median_seed_sd_s"] = float(np.std(medians, ddof=1))
    return out


def fmt(v, digits=3) -> str:
    if isinstance(v, tuple):
        return f"[{fmt(v[0], digits)}, {fmt(v[1], digits)}]"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return "nan" if not math.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


def fmt_p(v) -> str:
    """A p-value with its magnitude (3 significant digits)."""
    return f"{v:.3g}" if isinstance(v, float) and math.isfinite(v) else fmt(v)


def cell(key: str, v) -> str:
    """A table cell: a censored settling statistic reads "not settled"."""
    if key in ("settling_median_s", "settling_iqm_s", "recovery_median_s") and v == math.inf:
        return "not settled"
    return fmt_p(v) if key.endswith(("_p", "_p_holm")) else fmt(v)


def table_columns(replicates: bool) -> list[tuple[str, str]]:
    spread = "within-scenario spread" if replicates else "95 % CI"
    return [("controller", "controller"), ("success_rate", "settled"),
            ("success_rate_ci", spread), ("settling_median_s", "settling s (median)"),
            ("settling_median_ci", spread), ("settling_iqm_s", "IQM"),
            ("oracle_ratio_median", "x bound"), ("recovery_median_s", "recovery s"),
            ("steady_state_median_mm", "steady error mm"), ("score_iqm", "score IQM"),
            ("score_ci", spread), ("vs_baseline_settling_diff_s", "vs baseline s"),
            ("vs_baseline_pairs", "pairs"), ("vs_baseline_p_holm", "p (Holm)"),
            ("settling_median_seed_sd_s", "seed sd s"), ("compute_ms_median", "compute ms")]


def markdown_table(summary: list[dict], replicates: bool = False) -> str:
    cols = table_columns(replicates)
    lines = []
    several = len({r["variant"] for r in summary}) > 1
    for variant in dict.fromkeys(r["variant"] for r in summary):
        if several:
            lines.append(f"\n### {variant}\n")
        lines.append("| " + " | ".join(h for _, h in cols) + " |")
        lines.append("|" + "---|" * len(cols))
        for r in (x for x in summary if x["variant"] == variant):
            lines.append("| " + " | ".join(cell(k, r.get(k, "")) for k, _ in cols) + " |")
    return "\n".join(lines)


def compare_table(dirs: list[str], metric: str) -> str:
    """``pipealign compare``: ``metric`` of each controller's summary rows, one column per
    benchmark output folder (its ``summary.csv``), as a markdown table."""
    import csv
    from pathlib import Path

    runs, columns = [], {}  # columns: every folder's, in order
    for d in dirs:
        path = Path(d) / "summary.csv"
        if not path.is_file():
            raise ValueError(f"{d}: no summary.csv (not a benchmark output folder)")
        with path.open() as f:
            reader = csv.DictReader(f)
            runs.append((Path(d).name, list(reader)))
            columns.update(dict.fromkeys(reader.fieldnames or ()))
    if metric not in columns:  # a table of dashes would say nothing
        import difflib

        close = difflib.get_close_matches(metric, list(columns), n=1)
        raise ValueError(f"--metric {metric!r} is not a column of summary.csv"
                         + (f" (did you mean {close[0]!r}?)" if close else "")
                         + f"; its columns: {', '.join(columns)}")

    def task(r: dict) -> str:
        return r.get("task") or r.get("variant") or ""

    cells = list(dict.fromkeys((task(r), r["controller"]) for _, rows in runs for r in rows))
    several = len({t for t, _ in cells}) > 1  # one row per task and controller, each labelled
    head = ("| task | controller | " if several else "| controller | ") + " | ".join(
        name for name, _ in runs) + " |"
    lines = [f"{metric} per run", "", head, "|" + "---|" * (len(runs) + 1 + several)]
    for t, c in cells:
        values = []
        for _, rows in runs:
            got = [r.get(metric, "") for r in rows if r["controller"] == c and task(r) == t]
            values.append(got[0] if got and got[0] != "" else "-")
        lines.append("| " + (f"{t} | " if several else "") + f"{c} | " + " | ".join(values) + " |")
    return "\n".join(lines) + "\n"
