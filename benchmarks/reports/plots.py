"""Benchmark plots (matplotlib, PNG): the paper's Fig. 7 per controller, controllers overlaid
on one scenario, and box plots of settling time and steady-state error."""

from __future__ import annotations

import functools
import hashlib
import io
import json
import pickle
from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np

from pipealign.envs.files import atomic_write

#: A title at a fixed height above its axes: placing it above the tick labels (matplotlib's
#: default) measures every axis again at each draw, 60 % of a Fig. 7 panel's time. None of
#: these plots has ticks above an axis.
STYLE = {"axes.titley": 1.0}


def pyplot():
    """matplotlib's pyplot on the Agg backend, imported at the first plot drawn (0.6 s): a
    report rebuilt from the same episodes draws none (:func:`kept_if_unchanged`)."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _subplots(*args, **kwargs):
    """``plt.subplots`` in ``STYLE`` (read when the axes are made)."""
    plt = pyplot()
    with plt.rc_context(STYLE):
        return plt.subplots(*args, **kwargs)


def save_png(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    pyplot().close(fig)
    atomic_write(path, buf.getvalue())


#: Beside a folder's plots: what each was drawn from (a digest of its inputs and of this code)
#: and the digest of the PNG that gave. Not committed (``.gitignore``): a clone draws anew.
PLOT_SOURCES = ".plot_sources.json"


@functools.cache
def _code_digest() -> bytes:
    return hashlib.sha256(Path(__file__).read_bytes() + matplotlib.__version__.encode()).digest()


def _read_sources(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def kept_if_unchanged(draw):
    """``draw(path, ...)``, one PNG at ``path``, skipped when the PNG there is the one this code
    drew from the same inputs (:data:`PLOT_SOURCES`): rebuilding a report from the same
    episodes draws nothing again (the plots were half a small run's time). A PNG edited or
    replaced since is drawn again."""
    @functools.wraps(draw)
    def drawn(path: Path, *args, **kwargs):
        path = Path(path)
        blob = pickle.dumps((draw.__name__, args, kwargs), pickle.HIGHEST_PROTOCOL)
        inputs = hashlib.sha256(blob + _code_digest()).hexdigest()
        index_path = path.parent / PLOT_SOURCES
        seen = _read_sources(index_path).get(path.name)
        if (isinstance(seen, dict) and seen.get("inputs") == inputs and path.is_file()
                and hashlib.sha256(path.read_bytes()).hexdigest() == seen.get("png")):
            return
        draw(path, *args, **kwargs)
        if not path.is_file():  # nothing written (a test's save_png)
            return
        _record_source(index_path, path.name,
                       {"inputs": inputs, "png": hashlib.sha256(path.read_bytes()).hexdigest()})
    return drawn


#: While :func:`collecting_sources` runs: the sources the plots drawn would have recorded, to
#: be recorded by the caller (a child drawing beside its parent: two writers of one index
#: would lose each other's entries).
_COLLECTED: list | None = None


def _record_source(index_path: Path, name: str, entry: dict) -> None:
    if _COLLECTED is not None:
        _COLLECTED.append((str(index_path), name, entry))
        return
    index = _read_sources(index_path)
    index[name] = entry
    atomic_write(index_path, json.dumps(index, indent=0, sort_keys=True).encode())


def collecting_sources(draw: Callable[[], None]) -> list:
    """``draw()``, its plots' source records returned instead of written (:func:`record_sources`
    writes them)."""
    global _COLLECTED
    _COLLECTED = []
    try:
        draw()
        return _COLLECTED
    finally:
        _COLLECTED = None


def record_sources(sources: list) -> None:
    for index_path, name, entry in sources:
        _record_source(Path(index_path), name, entry)


def _fixed_layout(fig, width_in: float, height_in: float, suptitle: bool = False,
                  gap_in: float = 0.9) -> None:
    """Margins (and ``gap_in`` between panels) fixed in inches, for figures whose labels are
    known: ``tight_layout`` draws the whole figure once more to measure them (40 % of a small
    run's plotting time)."""
    n = len(fig.axes)
    left, right = 0.8 / width_in, 1 - 0.15 / width_in
    panel = ((right - left) * width_in - (n - 1) * gap_in) / n
    fig.subplots_adjust(left=left, right=right, bottom=0.55 / height_in,
                        top=1 - (0.62 if suptitle else 0.35) / height_in, wspace=gap_in / panel)


@kept_if_unchanged
def fig7(path: Path, title: str, arrays: dict, band_mm: float | None = None) -> None:
    """Horizontal and vertical true error against time, and the XY path (the paper's Fig. 7).
    With ``band_mm`` (a failure's plot), a fourth panel: the distance from the axis against
    time on a log scale, the task's settling band drawn on it, so the plot shows when (or by
    how much) the centre missed the band."""
    t, xy = arrays["t_s"], arrays["true_centre_mm"]
    panels = 3 if band_mm is None else 4
    width = 4.0 * panels
    fig, ax = _subplots(1, panels, figsize=(width, 3.4))
    for i, name in enumerate(("horizontal", "vertical")):
        ax[i].plot(t, xy[:, i], lw=1.4)
        ax[i].axhline(0, color="k", lw=0.6)
        for s in arrays["segments_s"][1:]:
            ax[i].axvline(s, color="grey", ls=":", lw=0.8)
        ax[i].set(xlabel="t (s)", ylabel=f"{name} centre (mm)", title=f"({'ab'[i]}) {name}")
    ax[2].plot(xy[:, 0], xy[:, 1], lw=1.2)
    ax[2].plot([0], [0], "k+", ms=10)
    ax[2].set(xlabel="x (mm)", ylabel="y (mm)", title="(c) XY path", aspect="equal")
    if band_mm is not None:
        error = np.linalg.norm(xy, axis=1)
        ax[3].semilogy(t, np.maximum(error, 1e-3), lw=1.2)
        ax[3].axhline(band_mm, color="r", ls="--", lw=1.0, label=f"band {band_mm:g} mm")
        for s in arrays["segments_s"][1:]:
            ax[3].axvline(s, color="grey", ls=":", lw=0.8)
        ax[3].set(xlabel="t (s)", ylabel="distance from the axis (mm)", title="(d) error and band")
        ax[3].legend(fontsize=7, loc="upper right")
    fig.suptitle(title)
    _fixed_layout(fig, width, 3.4, suptitle=True)
    save_png(fig, path)


@kept_if_unchanged
def sweep(path: Path, summary: list[dict]) -> None:
    """Each controller's IQM normalized score across the variants, with its 95 % interval
    (censored episodes score 0, so the curve never hides a variant where a controller fails)."""
    variants = list(dict.fromkeys(r["variant"] for r in summary))
    fig, ax = _subplots(figsize=(max(6, 0.9 * len(variants)), 3.8))
    x = np.arange(len(variants))
    for controller in dict.fromkeys(r["controller"] for r in summary):
        rows = {r["variant"]: r for r in summary if r["controller"] == controller}
        est = np.array([rows[v]["score_iqm"] if v in rows else np.nan for v in variants])
        lo = np.array([rows[v]["score_ci"][0] if v in rows else np.nan for v in variants])
        hi = np.array([rows[v]["score_ci"][1] if v in rows else np.nan for v in variants])
        ax.plot(x, est, marker="o", lw=1.2, label=controller)
        ax.fill_between(x, lo, hi, alpha=0.2)
    ax.set_xticks(x, variants, rotation=30, ha="right", fontsize=7)
    ax.set(ylabel="score IQM (bound / settling, 0 censored)", ylim=(-0.02, 1.02),
           title="robustness sweep (95 % hierarchical bootstrap bands)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)


@kept_if_unchanged
def settled_share(path: Path, rows: list[dict]) -> None:
    """Kaplan-Meier-style: the share of a controller's episodes settled by each time after the
    segment's start (censored episodes never are), per segment."""
    segments = [("settling_time_s", "first segment")]
    if any(np.isfinite(r["oracle_recovery_s"]) for r in rows):  # a second segment exists
        segments.append(("recovery_time_s", "after the disturbance"))
    fig, axes = _subplots(1, len(segments), figsize=(5.5 * len(segments), 3.6), squeeze=False)
    for ax, (col, title) in zip(axes[0], segments, strict=True):
        horizon = max([r[col] for r in rows if np.isfinite(r[col])], default=1.0) * 1.1 + 0.1
        t = np.linspace(0.0, horizon, 400)
        for c in dict.fromkeys(r["controller"] for r in rows):
            v = np.array([r[col] for r in rows if r["controller"] == c], float)
            v = np.where(np.isnan(v), np.inf, v)
            ax.step(t, [(v <= x).mean() for x in t], where="post", lw=1.2, label=f"{c} (n={v.size})")
        ax.set(xlabel="time from the segment's start (s)", ylabel="share settled", ylim=(-0.02, 1.02),
               title=f"settled share, {title}")
        ax.legend(fontsize=7)
    _fixed_layout(fig, 5.5 * len(segments), 3.6)
    save_png(fig, path)


@kept_if_unchanged
def profiles(path: Path, rows: list[dict]) -> None:
    """Performance profiles (rliable): the share of episodes whose normalized score exceeds tau."""
    from pipealign.benchmarks.analysis.aggregate import TAUS, performance_profile, score_grids

    fig, ax = _subplots(figsize=(6, 3.8))
    for c in dict.fromkeys(r["controller"] for r in rows):
        ax.plot(TAUS, performance_profile(score_grids(rows, c)), lw=1.3, label=c)
    ax.set(xlabel="tau (normalized score: bound / settling time)", ylabel="share of episodes > tau",
           ylim=(-0.02, 1.02), title="performance profiles")
    ax.legend(fontsize=7)
    _fixed_layout(fig, 6, 3.8)
    save_png(fig, path)


def failures(out: Path, results: dict, rows: list[dict], inspected: list[bool],
             band_mm) -> list[str]:
    """Per entry with any episode to inspect (``report.inspected``: failed, or unsettled on a
    settling task), its worst one (the lowest score, then the first by key), as
    ``failure_<entry>.png``: report.html shows them. Each shows its task's settling band,
    ``band_mm(task)`` (``BenchConfig.band_mm``), on ``fig7``'s fourth panel. Returns the
    files' names."""
    worst: dict = {}
    for r, bad in zip(rows, inspected, strict=True):
        key = (r["variant"], r["controller"], r["scenario"], r["training_seed"])
        if not bad or key not in results or not results[key]["ok"]:
            continue
        mine = (r["score"] if np.isfinite(r["score"]) else -1.0, key)
        worst[r["controller"]] = min(worst.get(r["controller"], mine), mine)
    for controller, (_, key) in sorted(worst.items()):
        res = results[key]
        why = res["failure"] or "a segment never settled"
        fig7(out / f"failure_{controller}.png", f"{controller} on {key[0]}/{key[2]}"
             + (f" seed {key[3]}" if key[3] else "") + f": {why}", res["arrays"],
             band_mm=band_mm(key[0]))
    return [f"failure_{c}.png" for c in sorted(worst)]


def drop_other_entry_plots(out: Path, kept: set[str]) -> list[str]:
    """Remove the per-entry plots (``fig7_*.png``, ``failure_*.png``) that this run did not
    draw: an entry no longer in the config, or one with nothing left to inspect, keeps no plot
    of an earlier run beside the new report. Returns the names removed."""
    gone = sorted(p.name for pattern in ("fig7_*.png", "failure_*.png") for p in out.glob(pattern)
                  if p.name not in kept and p.is_file())
    for name in gone:
        (out / name).unlink()
    return gone


def suite_plots(out: Path, cfg, rows: list[dict], aggregate: list[dict]) -> None:
    """A suite's aggregate as intervals (rliable's style: each entry's point estimate and 95 %
    interval, ``aggregate.png``) and each task's distribution of episode scores per entry
    (``task_scores.png``)."""
    agg = sorted((a for a in aggregate if not a["controller"].endswith("_oracle")),
                 key=lambda a: a["score_iqm"])
    aggregate_intervals(out / "aggregate.png", [(a["controller"], a["score_iqm"], a["score_ci_low"],
                                                 a["score_ci_high"]) for a in agg])
    tasks = [v.label for v in cfg.variants]
    entries = [a["controller"] for a in reversed(agg)]
    task_scores(out / "task_scores.png", tasks, entries,
                [(r["variant"], r["controller"], r["score"]) for r in rows])


@kept_if_unchanged
def aggregate_intervals(path: Path, agg: list[tuple]) -> None:
    fig, ax = _subplots(figsize=(7, 0.45 * len(agg) + 1.2))
    y = np.arange(len(agg))
    est = np.array([a[1] for a in agg])
    lo, hi = np.array([a[2] for a in agg]), np.array([a[3] for a in agg])
    # A percentile interval need not hold its point estimate (one scenario a task: equal up to
    # rounding): the bar then ends at the point.
    ax.errorbar(est, y, xerr=[np.maximum(est - lo, 0.0), np.maximum(hi - est, 0.0)], fmt="o",
                capsize=4, lw=2)
    ax.set(yticks=y, yticklabels=[a[0] for a in agg], xlabel="aggregate score: the "
           "mean of the scored tasks' IQMs (95 % interval)", title="the suite's aggregate")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    save_png(fig, path)


@kept_if_unchanged
def task_scores(path: Path, tasks: list[str], entries: list[str], scores: list[tuple]) -> None:
    cols = 4
    fig, axes = _subplots(-(-len(tasks) // cols), cols, figsize=(14, 2.6 * -(-len(tasks) // cols)),
                             squeeze=False)
    for ax, task in zip(axes.ravel(), tasks, strict=False):
        data = [[x for t, c, x in scores if t == task and c == e and np.isfinite(x)] or [np.nan]
                for e in entries]
        ax.boxplot(data, tick_labels=entries, orientation="horizontal")
        ax.set(title=task, xlim=(-0.02, 1.02))
        ax.tick_params(labelsize=6)
    for ax in axes.ravel()[len(tasks):]:
        ax.axis("off")
    fig.suptitle("episode scores per task and entry")
    fig.tight_layout()
    save_png(fig, path)


def plot_all(out: Path, cfg, results: dict, rows: list[dict], summary: list[dict],
             inspected: list[bool] | None = None, aggregate: list[dict] | None = None,
             beside: Callable | None = None) -> None:
    """Every plot of a results folder. ``beside(fn, *args)`` (``running.forked.beside``, or
    None: all here) runs the trajectory plots (Fig. 7 per entry, the overlay) on the other core
    while this process draws the rest: half a small run's plotting time."""
    keys = sorted(k for k, r in results.items() if r["ok"])
    if not keys:  # nothing to draw: an earlier run's per-entry plots would pass for this one's
        drop_other_entry_plots(out, set())
        return
    variant, scenario = keys[0][0], keys[0][2]
    first_seed = {}
    for k in keys:  # a trained controller is drawn with its first training seed
        first_seed.setdefault(k[1], k[3])
    shown = [k for k in keys if k[0] == variant and k[2] == scenario and k[3] == first_seed[k[1]]]

    def trajectories() -> None:
        for k in shown:
            fig7(out / f"fig7_{k[1]}.png", f"{k[1]} on {scenario}", results[k]["arrays"])
        overlay(out / "overlay.png", scenario, cfg.band_mm(variant),
                {k[1]: (results[k]["arrays"]["t_s"], results[k]["arrays"]["true_centre_mm"])
                 for k in shown})

    if beside is not None:
        pyplot()  # imported once, before the other core starts, for both
    drawn = (beside or (lambda fn, *a: lambda: fn(*a)))(collecting_sources, trajectories)
    failed = failures(out, results, rows, inspected or [False] * len(rows), cfg.band_mm)
    learning_curves(out / "learning_curves.png", cfg)
    statistics_plots(out, cfg, rows, summary, aggregate)
    record_sources(drawn())
    drop_other_entry_plots(out, {f"fig7_{k[1]}.png" for k in shown} | set(failed))


@kept_if_unchanged
def overlay(path: Path, scenario: str, band_mm: float, paths: dict) -> None:
    """Every entry's true error against time and XY path on one scenario."""
    fig, ax = _subplots(1, 2, figsize=(11, 3.6))
    for label, (t, xy) in paths.items():
        e = np.linalg.norm(xy, axis=1)
        ax[0].semilogy(t, np.maximum(e, 1e-3), label=label, lw=1.1)
        ax[1].plot(xy[:, 0], xy[:, 1], label=label, lw=1.1)
    ax[0].axhline(band_mm, color="k", ls="--", lw=0.8)
    ax[0].set(xlabel="t (s)", ylabel="true error (mm)", title=f"controllers on {scenario}")
    ax[1].set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal", title="XY paths")
    ax[0].legend(fontsize=7)
    _fixed_layout(fig, 11, 3.6)
    save_png(fig, path)


def statistics_plots(out: Path, cfg, rows: list[dict], summary: list[dict],
                     aggregate: list[dict] | None = None) -> None:
    """The plots drawn from the episode rows and their statistics alone (box plots, settled
    share, profiles, a suite's aggregate and task scores, the sweep): what ``pipealign report
    --from-episodes`` redraws without the trajectories."""
    boxplots(out / "boxplots.png", rows)
    settled_share(out / "settled.png", rows)
    profiles(out / "profiles.png", rows)
    if cfg.run.report == "suite" and aggregate:
        suite_plots(out, cfg, rows, aggregate)
    if len({r["variant"] for r in summary}) > 1:
        sweep(out / "sweep.png", summary)


@kept_if_unchanged
def boxplots(path: Path, rows: list[dict]) -> None:
    """Per controller, the normalized score and the steady-state error of every episode."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, ax = _subplots(1, 2, figsize=(11, 3.6))
    # Every episode: a censored one scores 0; a failed one has no steady state and is counted.
    for i, (col, label) in enumerate((("score", "normalized score (every episode)"),
                                      ("steady_state_error_mm", "steady-state error (mm)"))):
        data = [[r[col] for r in rows if r["controller"] == c and np.isfinite(r[col])]
                for c in controllers]
        ax[i].boxplot([d if d else [np.nan] for d in data], tick_labels=controllers)
        missing = {c: sum(1 for r in rows if r["controller"] == c and not np.isfinite(r[col]))
                   for c in controllers}
        ax[i].set(ylabel=label, title=("" if not any(missing.values()) else "without a value: "
                                       + ", ".join(f"{c} {n}" for c, n in missing.items() if n)))
        ax[i].tick_params(axis="x", rotation=30, labelsize=7)
    fig.tight_layout()
    save_png(fig, path)


def learning_curves(path: Path, cfg) -> None:
    """Each learned entry's learning curves, one line per training seed: the tuning split's
    score against environment steps (``learning_curve.csv`` beside each model, written by
    ``pipealign train`` with ``curve:``), a star on the point a seed kept (``curve.keep:
    best``); no file when no entry has one."""
    import csv
    import json

    from pipealign.controllers import controller_class
    from pipealign.controllers.ppo import LearnedController

    curves: dict[str, dict[int, tuple[list, list, dict | None]]] = {}
    for c in cfg.controllers:
        kind = controller_class(c.name)
        if not (isinstance(kind, type) and issubclass(kind, LearnedController)) or not c.training_seeds:
            continue
        for seed, folder in kind.seed_folders(c.config, c.training_seeds).items():
            f = folder / "learning_curve.csv"
            if f.is_file():
                with f.open() as fh:
                    points = list(csv.DictReader(fh))
                run = f.with_name("run.json")
                kept = json.loads(run.read_text()).get("kept") if run.is_file() else None
                curves.setdefault(c.key, {})[seed] = ([float(r["env_steps"]) for r in points],
                                                      [float(r["score"]) for r in points], kept)
    if not curves:
        path.unlink(missing_ok=True)  # an earlier run's, now stale
        return
    fig, axes = _subplots(1, len(curves), figsize=(4.6 * len(curves), 3.4), squeeze=False)
    for ax, (entry, seeds) in zip(axes[0], curves.items(), strict=True):
        for seed, (steps, score, kept) in sorted(seeds.items()):
            line, = ax.plot(steps, score, "o-", ms=3, lw=1.1, label=f"seed {seed}")
            if kept:
                ax.plot(kept["env_steps"], kept["score"], "*", ms=11, color=line.get_color(), mec="k",
                        mew=0.5)
        marked = " (*: kept)" if any(point for *_, point in seeds.values()) else ""
        ax.set(xlabel="environment steps", ylabel="tuning split's score", ylim=(0, 1),
               title=f"{entry}: learning curves{marked}")
        from matplotlib.ticker import EngFormatter

        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 400k, not 400000 run into its neighbour
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)
