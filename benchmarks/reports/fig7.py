"""The paper's Fig. 7 against a simulated run: the digitized curves, the differences, the overlay.

``docs/fig7_digitized.csv`` holds the figure's blue "feedback" curves of panels (a) and (b),
read off its pixels: one row per loop iteration (``t_s`` every 0.01 s), ``nan`` where the curve
could not be read. A run is compared by its *measured* centre (what the figure plots), at the
same times; the steep samples right after each jump are left out (``Fig7Spec.left_out_s``).
Pure functions of arrays, but :func:`load_digitized` and :func:`plot_overlay`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

DIGITIZED = Path(__file__).resolve().parents[2] / "docs" / "fig7_digitized.csv"


def load_digitized(path: str | Path = DIGITIZED) -> dict[str, np.ndarray]:
    """``{"t_s", "x_mm", "y_mm"}`` from the digitized figure (ValueError naming what is wrong)."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the digitized Fig. 7 ({exc.strerror})") from None
    cols = ("t_s", "x_mm", "y_mm")
    if not rows or any(c not in rows[0] for c in cols):
        raise ValueError(f"{path}: needs the columns {', '.join(cols)}")
    try:
        return {c: np.array([float(r[c]) for r in rows]) for c in cols}
    except ValueError as exc:
        raise ValueError(f"{path}: not a number ({exc})") from None


def simulated_curve(arrays: dict, initial_mm) -> tuple[np.ndarray, np.ndarray]:
    """(t, measured centre) of a stored episode, with its initial offset at t = 0 (the
    measurement of the first frame, which the trajectory does not store)."""
    t = np.concatenate([[0.0], np.asarray(arrays["t_s"], float)])
    xy = np.vstack([np.asarray(initial_mm, float)[None], np.asarray(arrays["measured_centre_mm"], float)])
    return t, xy


def rms_difference(t_sim, xy_sim, digitized: dict, left_out_s) -> dict:
    """Per axis, the RMS of simulated minus digitized over the digitized samples that were read
    and lie outside every ``[a, b]`` of ``left_out_s``: ``{"x_mm", "y_mm", "x_samples",
    "y_samples"}``. The simulated curve is taken at the digitized times (nearest sample)."""
    t = digitized["t_s"]
    keep = np.ones(t.shape, bool)
    for a, b in left_out_s:
        keep &= ~((t >= a - 1e-9) & (t <= b + 1e-9))
    idx = np.clip(np.searchsorted(t_sim, t - 1e-9), 0, len(t_sim) - 1)
    out = {}
    for i, axis in enumerate("xy"):
        ref = digitized[f"{axis}_mm"]
        m = keep & np.isfinite(ref) & (np.abs(t_sim[idx] - t) < 1e-6)
        d = xy_sim[idx[m], i] - ref[m]
        out[f"{axis}_mm"] = float(np.sqrt(np.mean(d * d))) if m.any() else math.nan
        out[f"{axis}_samples"] = int(m.sum())
    return out


def largest_rebound_mm(t, xy, segments_s) -> float:
    """How far either axis's distance to the goal ever rises again within a segment, mm: 0 for
    a curve that converges monotonically (each segment taken from its first sample on)."""
    t = np.asarray(t, float)
    starts = list(segments_s)
    worst = 0.0
    for s0, s1 in zip(starts, [*starts[1:], math.inf], strict=True):
        seg = np.abs(np.asarray(xy, float)[(t >= s0) & (t < s1)])
        if len(seg):
            worst = max(worst, float(np.max(seg - np.minimum.accumulate(seg, axis=0))))
    return worst


def path_deviation_mm(t, xy, segments_s) -> float:
    """The XY path's largest distance from the straight line between each segment's first
    sample and the goal (0, 0), mm."""
    t = np.asarray(t, float)
    starts = list(segments_s)
    worst = 0.0
    for s0, s1 in zip(starts, [*starts[1:], math.inf], strict=True):
        seg = np.asarray(xy, float)[(t >= s0) & (t < s1)]
        if len(seg) == 0 or not np.hypot(*seg[0]) > 0:
            continue
        d = seg[0] / np.hypot(*seg[0])
        worst = max(worst, float(np.max(np.abs(seg[:, 0] * d[1] - seg[:, 1] * d[0]))))
    return worst


def compare(arrays: dict, initial_mm, left_out_s, digitized: dict | None = None) -> dict:
    """Everything the summary reports about a run against Fig. 7."""
    digitized = load_digitized() if digitized is None else digitized
    t, xy = simulated_curve(arrays, initial_mm)
    # The jump's own sample is the first of its segment: the segments start at the frames.
    frames = [float(t[np.searchsorted(t, s - 1e-9)]) for s in arrays["segments_s"]]
    return {**rms_difference(t, xy, digitized, left_out_s),
            "largest_rebound_mm": largest_rebound_mm(t, xy, frames),
            "path_deviation_mm": path_deviation_mm(t, xy, frames)}


def markdown(label: str, result: dict, left_out_s) -> str:
    gaps = ", ".join(f"[{a:g}, {b:g}]" for a, b in left_out_s)
    return (f"## Fig. 7: {label} against the paper's figure\n\n"
            f"The measured centre of {label}'s noiseless run against `docs/fig7_digitized.csv` "
            f"(the paper's Fig. 7, digitized), leaving out t in {gaps} s (the steep samples at "
            "the jumps):\n\n"
            "| axis | RMS difference mm | samples |\n| --- | --- | --- |\n"
            f"| x | {result['x_mm']:.2f} | {result['x_samples']} |\n"
            f"| y | {result['y_mm']:.2f} | {result['y_samples']} |\n\n"
            f"Monotone: the largest rebound of either axis towards its offset is "
            f"{result['largest_rebound_mm']:.2f} mm; straight: the XY path stays within "
            f"{result['path_deviation_mm']:.2f} mm of the line from each segment's start to the "
            "goal. Overlay: `fig7_overlay.png`.\n")


def plot_overlay(path: Path, label: str, arrays: dict, initial_mm, result: dict,
                 digitized: dict | None = None) -> None:
    """The paper's three panels: x and y against time, the XY path; digitized and simulated."""
    from pipealign.benchmarks.reports.plots import pyplot, save_png

    plt = pyplot()
    digitized = load_digitized() if digitized is None else digitized
    t, xy = simulated_curve(arrays, initial_mm)
    fig, ax = plt.subplots(1, 3, figsize=(11, 3.3))
    for i, axis in enumerate("xy"):
        ax[i].plot(t, xy[:, i], lw=1.3, label=f"{label} (simulated)")
        ax[i].plot(digitized["t_s"], digitized[f"{axis}_mm"], ".", ms=3.5, color="C3",
                   label="Fig. 7, digitized")
        ax[i].axhline(0, color="k", lw=0.5)
        name = ("horizontal", "vertical")[i]
        ax[i].set(xlabel="t (s)", ylabel=f"{name} centre (mm)",
                  title=f"({'ab'[i]}) {name}: RMS {result[f'{axis}_mm']:.1f} mm")
    both = np.isfinite(digitized["x_mm"]) & np.isfinite(digitized["y_mm"])
    ax[2].plot(xy[:, 0], xy[:, 1], lw=1.2)
    ax[2].plot(digitized["x_mm"][both], digitized["y_mm"][both], ".", ms=3.5, color="C3")
    ax[2].plot([0], [0], "k+", ms=10)
    ax[2].set(xlabel="x (mm)", ylabel="y (mm)", title="(c) XY path", aspect="equal")
    ax[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_png(fig, path)


def report(out: Path, cfg, results: dict) -> str:
    """For a config with ``fig7``: the overlay plot (``fig7_overlay.png``) and the summary's
    section (markdown; empty without ``fig7`` or when the run is missing or failed)."""
    spec = cfg.fig7
    if spec is None:
        return ""
    keys = sorted(k for k in results if k[1] == spec.controller and k[2] == "paper-noiseless")
    if not keys or not results[keys[0]]["ok"]:
        return (f"## Fig. 7\n\nNo noiseless run of {spec.controller} to compare with the "
                "paper's figure.\n")
    arrays = results[keys[0]]["arrays"]
    initial = cfg.env.paper_scenario().initial_offset_mm
    result = compare(arrays, initial, spec.left_out_s)
    plot_overlay(out / "fig7_overlay.png", spec.controller, arrays, initial, result)
    return markdown(spec.controller, result, spec.left_out_s)
