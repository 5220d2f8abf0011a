"""Turning stored episodes into tables, plots, a report and a run record (``pipealign bench``).

Files (all written atomically) in the output folder:
``episodes.csv`` one row per variant x controller x scenario x training seed, every metric
(``episodes.py``); ``summary.csv`` / ``summary.md`` per variant and controller, censoring-aware
with hierarchical intervals and Holm-corrected paired comparisons (``summary.py``);
``aggregate.csv`` per controller across the variants: the IQM normalized score and the
probability of improvement over the baseline (``aggregate.py``); ``trajectories.npz``
``<controller>/<scenario>/<training_seed>/<name>`` arrays (the variant prefixes the controller
when there are several; with ``run.trajectories: first`` or ``inspect`` only the first
scenario's); ``inspect.npz`` (``run.trajectories: inspect``) the same for the other episodes a
reader must be able to inspect (``kept_trajectories``), in half precision;
``run.json`` the resolved config, scenario hash and provenance (``running/provenance.py``); PNG plots;
``report.html``, everything above in one self-contained page (``html_report.py``).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import yaml

from pipealign.benchmarks.analysis.aggregate import aggregate_rows
from pipealign.benchmarks.analysis.episodes import COLUMNS, episode_row, lunette_limits, tracking_references
from pipealign.benchmarks.analysis.suite import (
    DISCRIMINATION_COLUMNS,
    LEADERBOARD_NOTE,
    discrimination_rows,
    leaderboard,
    suite_summary_rows,
)
from pipealign.benchmarks.analysis.summary import (
    REPLICATES_NOTE,
    fmt,
    fmt_p,
    markdown_table,
    replicates_of_one_scenario,
    summary_rows,
)
from pipealign.benchmarks.reports.fig7 import report as fig7_report
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.benchmarks.spec.scenarios import variants
from pipealign.envs.files import atomic_write, strict_json

AGGREGATE_COLUMNS = ["controller", "variants", "episodes", "score_iqm", "score_ci_low",
                     "score_ci_high", "poi_vs_baseline", "poi_ci_low", "poi_ci_high"]


def csv_text(rows: list[dict], columns: list[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: fmt_p(v) if k.endswith(("_p", "_p_holm")) else
                    fmt(v, 6) if isinstance(v, float | tuple) else v for k, v in r.items()})
    return buf.getvalue()


def run_record(cfg: BenchConfig, scenario_hash: str, origin: dict) -> dict:
    return {"config": cfg.record(), "config_hash": cfg.config_hash,
            "scenario_hash": scenario_hash, **origin}


def summary_note(cfg: BenchConfig) -> str:
    m = cfg.metrics
    note = (f"Settling: time until the true error stays within +-{m.band_mm:g} mm to the "
            f"segment's end, for at least {m.dwell_s:g} s; otherwise censored. Censored episodes "
            "count as never settling (+inf): a median over more than half of them reads 'not "
            "settled'. 'settled' is the share of episodes that settled every segment without a "
            "failure. 'x bound' is the ratio to the time-optimal bound (controllers/oracle.py); "
            "'score' is bound / settling time (0 when censored), its IQM. Intervals: 95 % "
            f"hierarchical bootstrap ({cfg.run.bootstrap_samples} resamples, seeded) over "
            "scenarios, then training seeds within a scenario. 'vs baseline': median of the "
            "per-scenario differences in settling time (each scenario's value the median over "
            "training seeds), 'pairs' scenarios, Wilcoxon signed-rank p, Holm-corrected across "
            "this table."
            + "".join(f" {v.label}'s band is +-{v.band_mm:g} mm." for v in cfg.variants
                      if v.band_mm is not None))
    if replicates_of_one_scenario(cfg):
        note += " " + REPLICATES_NOTE
    return note + "\n\n"


def tuning_budgets(cfg: BenchConfig) -> list[dict]:
    """What each tuned entry's study spent (its tuned file's ``study``): trials, executed env
    steps where counted, episodes, time; a learned entry's also its final training (its seeds'
    run.json), tuned or not."""
    from pipealign.controllers.ppo import resolve_model_dir  # a path as given, else the repository's

    out = []
    for c in cfg.controllers:
        runs = _training_runs(c)
        path, name = cfg.tuned_file(c), c.tuned_from
        if path is None and runs:  # a learned recipe's study, named by its training run
            name = next((r["tuned"] for r in runs if r.get("tuned")), None)
            path = resolve_model_dir(name) if name else None
            name = _configs_relative(path) if name else "-"
        if path is None and not runs:
            continue
        s = (yaml.safe_load(path.read_text()) or {}).get("study", {}) if path and path.is_file() else {}
        if path is not None and not path.is_file():
            name += " (missing)"
        row = {"entry": c.key, "tuned_file": name,
               "budget": s.get("budget", "steps" if "budget_steps" in s else "trials") if s else "-",
               "trials": s.get("trials_complete", 0) + s.get("trials_pruned", 0) if s else "-",
               "trials_pruned": s.get("trials_pruned", "-"), "episodes_run": s.get("episodes_run", "-"),
               "steps_run": s.get("steps_run"), "steps_budget": s.get("steps_budget", s.get("budget_steps")),
               "trials_time_s": s.get("trials_time_s", "-")}
        if runs:
            row["final_training"] = _final_training(runs, len(c.training_seeds or [0]))
        out.append(row)
    return out


def _training_runs(c) -> list[dict]:
    """The run.json of each training seed of a learned entry (empty for a classical one)."""
    from pipealign.controllers import controller_class
    from pipealign.controllers.ppo import LearnedController

    kind = controller_class(c.name)
    if not (isinstance(kind, type) and issubclass(kind, LearnedController)):
        return []
    paths = [f / "run.json" for f in kind.seed_folders(c.config, c.training_seeds).values()]
    return [json.loads(p.read_text()) for p in paths if p.is_file()]


def _final_training(runs: list[dict], seeds: int) -> str:
    """``5 x 800,768 steps (kept 450,000-800,000), 1,651 s``: the seeds' steps, the points a
    ``curve.keep: best`` run kept, their training time; seeds without a run.json are named."""
    steps = sorted({r.get("total_timesteps", r["env_steps"]) for r in runs})
    text = f"{len(runs)} x " + " / ".join(f"{n:,}" for n in steps) + " steps"
    kept = [r["kept"]["env_steps"] for r in runs if r.get("kept")]
    if kept:
        text += f" (kept {min(kept):,}-{max(kept):,})"
    text += f", {sum(r.get('training_time_s', r['wall_time_s']) for r in runs):,.0f} s"
    return text + (f"; {seeds - len(runs)} seed(s) without a run.json" if seeds > len(runs) else "")


def _configs_relative(path: Path) -> str:
    """A tuned file's name as a config names it: relative to the repository's ``configs/``."""
    from pipealign.controllers.ppo import resolve_model_dir

    try:
        return str(Path(path).resolve().relative_to(resolve_model_dir("configs").resolve()))
    except ValueError:
        return str(path)


def write_suite_tables(out: Path, cfg: BenchConfig, rows: list[dict], table: list[dict],
                       aggregate: list[dict]) -> None:
    """``discrimination.csv`` and the leaderboard of a suite (``suite.py``)."""
    from pipealign.controllers import controller_class

    ctl = [c.key for c in cfg.controllers if not controller_class(c.name).uses_ground_truth]
    margins = {v.label: v.practical_difference for v in cfg.variants}
    disc = discrimination_rows(rows, ctl, cfg.run.bootstrap_samples, cfg.run.seed + 211, margins)
    atomic_write(out / "discrimination.csv", csv_text(disc, DISCRIMINATION_COLUMNS))
    text, board = leaderboard(cfg, table, aggregate, disc, ctl, rows, tuning_budgets(cfg))
    atomic_write(out / "leaderboard.md", f"# {cfg.name}: leaderboard\n\n" + LEADERBOARD_NOTE + text)
    atomic_write(out / "leaderboard.csv", csv_text(board, list(dict.fromkeys(k for r in board for k in r))))


def write_tables(out: Path, cfg: BenchConfig, rows: list[dict], fig7: str = "") -> tuple[list[dict],
                                                                                     list[dict]]:
    """The statistical files of a results folder from its episode rows: ``summary.csv``,
    ``aggregate.csv``, a suite's ``discrimination.csv`` and leaderboard, and ``summary.md``
    (``fig7``: its Fig. 7 section, drawn from a trajectory). Returns the summary rows (one per
    variant and controller) and the aggregate's."""
    summary = summary_rows(rows, cfg)
    scored = [v.label for v in variants(cfg) if v.role == "scored"]
    aggregate = aggregate_rows(rows, cfg.run.baseline, cfg.run.bootstrap_samples, cfg.run.seed + 101,
                               scored)
    table = suite_summary_rows(summary) if cfg.run.report == "suite" else summary
    atomic_write(out / "summary.csv", csv_text(table, list(dict.fromkeys(k for r in table for k in r))))
    atomic_write(out / "aggregate.csv", csv_text(aggregate, AGGREGATE_COLUMNS))
    if cfg.run.report == "suite":
        write_suite_tables(out, cfg, rows, table, aggregate)
    atomic_write(out / "summary.md", f"# {cfg.name}: benchmark summary\n\n" + summary_note(cfg)
                 + markdown_table(summary, replicates_of_one_scenario(cfg)) + "\n"
                 + ("\n" + fig7 if fig7 else ""))
    return summary, aggregate


def _stored_dtype(name: str, small: bool):
    """float32 for a trajectory's samples (t_s stays float64), float16 for those of an episode
    kept only for inspection (times within 4 ms, a fifth of a period; segment starts float32)."""
    if small and name != "segments_s":
        return np.float16
    return np.float32


def inspected(row: dict, tracking: set[str]) -> bool:
    """An episode a reader must be able to inspect: it failed (crashed or terminated), or, on
    a settling task, left a segment unsettled (a tracking task never settles by design)."""
    return bool(row["failed"] or row["failure"] or (row["variant"] not in tracking and not row["success"]))


INSPECT_PER_CELL = 5  # failures kept per task x entry in inspect.npz; the store keeps them all


def kept_trajectories(mode: str, keys: list, rows: list[dict], tracking: set[str]) -> set:
    """The episodes whose arrays trajectories.npz keeps (``RunSpec.trajectories``); ``rows``
    are the episode rows in ``keys``' order."""
    if mode == "all":
        return set(keys)
    first = min(k[2] for k in keys)
    kept = {k for k in keys if k[2] == first}
    if mode == "inspect":
        # One replicate of the first scenario per task x entry (a learned entry's first training
        # seed): its other seeds' arrays stay in the store, unless a failure or an extreme below.
        first_rep: dict = {}
        for k in kept:
            first_rep[k[:2]] = min(first_rep.get(k[:2], k[3]), k[3])
        kept = {k for k in kept if k[3] == first_rep[k[:2]]}
        bad: dict = {}
        cells: dict = {}
        for k, r in zip(keys, rows, strict=True):
            score = r["score"] if math.isfinite(r["score"]) else -1.0
            if inspected(r, tracking) and not r["failed"]:  # a crashed episode has no arrays
                bad.setdefault((k[0], k[1]), []).append((score, k))
            if math.isfinite(r["score"]):
                cells.setdefault((k[0], k[1]), []).append((r["score"], k))
        # At most INSPECT_PER_CELL of a task x entry's failures (its worst, then the first by
        # key): an entry failing a whole task would otherwise fill the file with one story.
        for failures in bad.values():
            kept |= {k for _, k in sorted(failures)[:INSPECT_PER_CELL]}
        for scored in cells.values():
            kept |= {min(scored)[1], max(scored)[1]}
    return kept


def write_outputs(out: Path, cfg: BenchConfig, results: dict, bounds: dict, scenario_hash: str,
                  origin: dict, beside=None) -> tuple[list[dict], list[dict]]:
    """Every output of a run, from its stored episodes (``results``: ``{task key: episode}``)
    and segment bounds; ``origin``: the run's provenance (``running.provenance``), taken when it
    started; ``beside``: ``plots.plot_all``'s. Nothing here runs an episode: ``pipealign
    report`` rebuilds a folder with it."""
    out.mkdir(parents=True, exist_ok=True)
    keys = sorted(results)
    limits = lunette_limits(cfg)
    references = tracking_references(cfg)
    rows = [episode_row(k, results[k], bounds, cfg, limits, references) for k in keys]
    atomic_write(out / "episodes.csv", csv_text(rows, COLUMNS))
    fig7 = fig7_report(out, cfg, results)  # the paper's figure against a run, if asked for
    summary, aggregate = write_tables(out, cfg, rows, fig7)
    several = len({k[0] for k in keys}) > 1
    tracking = {v.label for v in variants(cfg) if v.score == "tracking"}
    kept = kept_trajectories(cfg.run.trajectories, keys, rows, tracking)
    first = min(k[2] for k in keys)
    files: dict[str, dict] = {"trajectories.npz": {}}
    if cfg.run.trajectories == "inspect":
        files["inspect.npz"] = {}
    for k in keys:
        res = results[k]
        if not res["ok"] or k not in kept:
            continue
        prefix = f"{k[0]}:{k[1]}" if several else k[1]
        # The episodes kept for inspection beyond the first scenario go to inspect.npz, in half
        # precision (0.25 mm at 300 mm, finer near the axis: enough to see a failure; the store
        # keeps every bit), so that trajectories.npz stays the first scenario's, as elsewhere.
        small = cfg.run.trajectories == "inspect" and k[2] != first
        arrays = files["inspect.npz" if small else "trajectories.npz"]
        for name in ("t_s", "true_centre_mm", "measured_centre_mm", "command_mm_s", "valid",
                     "segments_s"):
            a = res["arrays"][name]
            if a.dtype == np.float64:
                a = a.astype(_stored_dtype(name, small)) if (small or name != "t_s") else a
            arrays[f"{prefix}/{k[2]}/{k[3]}/{name}"] = a
    if "inspect.npz" not in files:
        (out / "inspect.npz").unlink(missing_ok=True)  # an earlier inspect run's, now stale
    for name, arrays in files.items():
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write(out / name, buf.getvalue())
    record = run_record(cfg, scenario_hash, origin)
    atomic_write(out / "run.json", strict_json(record, indent=1))
    from pipealign.benchmarks.reports.html_report import write_report
    from pipealign.benchmarks.reports.plots import plot_all

    plot_all(out, cfg, results, rows, summary, [inspected(r, tracking) for r in rows], aggregate,
             beside)
    write_report(out, cfg, summary, aggregate, record, summary_note(cfg))
    return rows, summary


def write_if_changed(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` (atomically) unless the file there already holds these bytes;
    whether it wrote. A committed binary redrawn to the same bytes then stays as it is."""
    try:
        if path.read_bytes() == data:
            return False
    except OSError:  # not there (or unreadable): written
        pass
    atomic_write(path, data)
    return True


def redraw_statistics_plots(out: Path, cfg: BenchConfig, rows: list[dict], summary: list[dict],
                            aggregate: list[dict]) -> tuple[list[str], list[str]]:
    """Redraw the plots drawn from the rows and their statistics (``plots.statistics_plots``)
    into a scratch folder, then copy into ``out`` only those whose bytes differ (matplotlib's
    Agg PNGs carry no date and ``save_png`` drops the version, so the same figure is the same
    bytes). The plots drawn from trajectories are not touched. Returns the names rewritten and
    those left as they were."""
    import tempfile

    from pipealign.benchmarks.reports.plots import statistics_plots

    rewritten, unchanged = [], []
    with tempfile.TemporaryDirectory(prefix="pipealign-plots-") as scratch:
        statistics_plots(Path(scratch), cfg, rows, summary, aggregate)
        for png in sorted(Path(scratch).glob("*.png")):
            (rewritten if write_if_changed(out / png.name, png.read_bytes()) else unchanged).append(png.name)
    return rewritten, unchanged
