"""``pipealign bench`` and ``pipealign report``: a config run into a results folder, what a run
would do (``--dry-run``), and a results folder rebuilt from the episode store.

A results folder is a pure function of its config's stored episodes (the runner stores them,
``reports.report.write_outputs`` writes the tables, report and plots from them), so ``report``
rebuilds one without running an episode: after a change to a metric, a table or a plot, or
when the tables were deleted. ``report --from-episodes`` needs no store: it recomputes the
statistics from the folder's own ``episodes.csv`` (:func:`rebuild_from_episodes`). Every bench
records what it cost in ``run.json``'s ``timing`` (``provenance.RunClock``).
"""

from __future__ import annotations

import copy
import csv
import json
import math
import sys
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

from pipealign.benchmarks.analysis.episodes import COLUMNS, rows_from_csv
from pipealign.benchmarks.analysis.summary import markdown_table, replicates_of_one_scenario
from pipealign.benchmarks.jobs.failures import Failures
from pipealign.benchmarks.jobs.outputs import check_bench_out, check_folder, is_committed
from pipealign.benchmarks.reports.html_report import write_index, write_report
from pipealign.benchmarks.reports.report import (
    redraw_statistics_plots,
    summary_note,
    write_if_changed,
    write_outputs,
    write_tables,
)
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.running.forked import beside
from pipealign.benchmarks.running.provenance import RunClock, git_state, provenance, uses_torch
from pipealign.benchmarks.running.store import episode_path, read_stored
from pipealign.benchmarks.spec.config import VERDICT_FIELDS, BenchConfig, first_error, load_bench_config
from pipealign.benchmarks.spec.scenarios import scenarios
from pipealign.envs.files import atomic_write, strict_json
from pipealign.envs.world.scenario import ScenarioSet

#: Seconds an env step costs a worker, by sensing, as ``pipealign perf`` measured them on the
#: project's 2-core AMD EPYC (docs/performance.md): image sensing ``a + b * (side / 1920)^2``
#: (1.6 ms at 1920 px, 0.53 at 640), with every realism factor ``1.0 + 17`` ms the same way,
#: fast sensing and a ground-truth controller's blind env 0.06 ms. A controller adds its own
#: step (MPC's OSQP solves 0.3 ms, PPO's policy 0.05 ms); each episode costs 0.05 s to set up.
STEP_S = {"image": (0.4e-3, 1.2e-3), "realistic": (1.0e-3, 17e-3), "fast": (6e-5, 0.0),
          "none": (6e-5, 0.0)}
CONTROLLER_STEP_S = {"mpc": 3e-4, "ppo": 5e-5}
EPISODE_S = 0.05
#: What a run costs besides its episodes: the workers' start and the report (seconds).
RUN_S = 5.0


def _step_s(env, controller: str, oracle: bool) -> float:
    sensing = "none" if oracle else env.sensing
    if sensing == "image" and env.render.realism is not None and env.render.realism.any:
        sensing = "realistic"
    a, b = STEP_S.get(sensing, STEP_S["image"])
    return a + b * (env.resolution / 1920) ** 2 + CONTROLLER_STEP_S.get(controller, 2e-5)


def plan(cfg: BenchConfig, store: Path, workers: int, retry_failed: bool = False) -> dict:
    """What a run of ``cfg`` would do: its episodes per task and controller, how many the store
    already holds (each read and checked as the run would: reusable, stale, damaged, a failure
    to retry), the episode rows and summary cells it writes, and its expected time."""
    from pipealign.controllers import controller_class

    todo = runner.tasks(cfg)
    keys = runner.episode_keys(cfg, todo)
    per, found, cpu_s = Counter(), Counter(), 0.0
    for t in todo:
        per[(t.variant, t.controller.key)] += 1
        status = read_stored(episode_path(store, cfg.config_hash, t.key), keys[t.key],
                             retry_failed).status
        found["stale" if status == "unkeyed" else status] += 1
        if status == "ok":
            continue
        _, _, steps, _ = t.env.plant()
        oracle = controller_class(t.controller.name).uses_ground_truth
        cpu_s += EPISODE_S + steps * _step_s(t.env, t.controller.name, oracle)
    remote = cfg.env.backend == "unity" or any(t.env.backend == "unity" for t in todo)
    return {"name": cfg.name, "config_hash": cfg.config_hash, "episodes": len(todo),
            "stored": found["ok"], "stale": found["stale"], "corrupt": found["corrupt"],
            "retried": found["failed"],
            "to_run": len(todo) - found["ok"],
            "scenarios": len(scenarios(cfg)), "tasks": len({t.variant for t in todo}),
            "controllers": [c.key for c in cfg.controllers],
            "cells": [{"variant": v, "controller": c, "episodes": n} for (v, c), n in per.items()],
            "workers": workers, "expected_cpu_s": None if remote else round(cpu_s, 1),
            "expected_s": None if remote else round(
                RUN_S + cpu_s / max(min(workers, len(todo) - found["ok"]), 1), 1)}


def format_plan(p: dict, out: Path) -> str:
    lines = [f"{p['name']} (config {p['config_hash']}): {p['episodes']} episodes = "
             f"{p['tasks']} task(s) x {p['scenarios']} scenarios x the controllers' runs "
             f"({', '.join(p['controllers'])})",
             f"  in the store: {p['stored']} reusable"
             + (f", {p['stale']} stale (made by other code: they rerun)" if p["stale"] else "")
             + (f", {p['corrupt']} unreadable or another episode's (moved aside, rerun)"
                if p["corrupt"] else "")
             + (f", {p['retried']} failed, to retry" if p["retried"] else "") + f"; to run: {p['to_run']}",
             f"  writes {out}/: episodes.csv ({p['episodes']} rows), summary.csv "
             f"({len(p['cells'])} cells), aggregate.csv, run.json, report.html, plots"]
    if p["expected_s"] is None:
        lines.append("  expected time: not estimated (a served simulator sets its own pace)")
    else:
        lines.append(f"  expected time: about {_duration(p['expected_s'])} on {p['workers']} "
                     f"worker(s), {_duration(p['expected_cpu_s'])} of episodes' CPU (from the "
                     "per-step costs pipealign perf measures on a 2-core EPYC; within a factor "
                     "of two on a machine like it)")
    width = max(len(c["variant"]) for c in p["cells"])
    lines += ["", f"  {'task':<{width}}  controller: episodes"]
    for variant in dict.fromkeys(c["variant"] for c in p["cells"]):
        row = [f"{c['controller']}: {c['episodes']}" for c in p["cells"] if c["variant"] == variant]
        lines.append(f"  {variant:<{width}}  " + ", ".join(row))
    return "\n".join(lines)


def _duration(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.1f} h"


def bench_command(args) -> int:
    overrides = list(args.set or []) + ([f"run.workers={args.workers}"] if args.workers else [])
    cfg = load_bench_config(args.config, overrides)  # every error before any episode
    # runs/ is git-ignored: a plain bench never writes over the committed results/<name>,
    # which pipealign reproduce regenerates with an explicit --out.
    out = Path(args.out or Path("runs") / cfg.name)
    workers = args.workers or cfg.run.workers
    if args.json and not args.dry_run:
        raise ValueError("--json: only with --dry-run (a run writes its tables to --out)")
    check_bench_out(out, cfg.name)  # where it writes, before the first episode (or the plan)
    check_folder(args.store, "--store")
    if args.dry_run:
        p = plan(cfg, Path(args.store), workers, getattr(args, "retry_failed", False))
        print(strict_json(p, indent=1) if args.json else format_plan(p, out), end="" if args.json else "\n")
        return 0
    results, summary = run_bench(cfg, out, Path(args.store), workers, progress=not args.no_progress,
                                 backend=args.backend, address=args.address,
                                 argv=["pipealign", *args.argv],
                                 retry_failed=getattr(args, "retry_failed", False))
    print(markdown_table(summary, replicates_of_one_scenario(cfg)))
    failures = Failures.of_results(results)
    index = _index(out)
    print(f"\nwrote {out}/ ({len(results)} episodes, {failures.failed} failed; report.html)"
          + (f", {index}" if index else ""))
    if failures.verdict():  # an entry that failed every episode: a table of zeros, no result
        raise RuntimeError(failures.verdict())
    if failures.failed:
        print(failures.line())
    return 0


def run_bench(cfg: BenchConfig, out: Path, store: Path, workers: int | None = None,
              progress: bool = True, backend: str = "local", address: str | None = None,
              argv: list[str] | None = None, retry_failed: bool = False) -> tuple[dict, list[dict]]:
    """Run (or resume from ``store``) every episode of ``cfg`` and write the results folder
    ``out``; returns the stored episodes and the summary rows. What ``pipealign bench`` does,
    for a script (a controller the script registers takes part: see docs/evaluate.md)."""
    workers = workers or cfg.run.workers
    clock = run_clock(cfg, Path(store), workers)
    origin = provenance(argv or ["run_bench", cfg.name], uses_torch(cfg))  # before any output
    origin["episode_code"] = episode_code(cfg)
    bounds = runner.bounds_beside_episodes(cfg, Path(store))
    results = runner.run(cfg, Path(store), workers, progress=progress, backend=backend,
                         address=address, retry_failed=retry_failed)
    summary = _write(Path(out), cfg, results, workers, origin, Path(store),
                     bounds() if bounds is not None else None)
    add_timing(Path(out), clock)
    return results, summary


def run_clock(cfg: BenchConfig, store: Path, workers: int) -> RunClock:
    """A clock on a run of ``cfg``'s episodes from ``store`` (``provenance.RunClock``)."""
    return RunClock([episode_path(store, cfg.config_hash, t.key) for t in runner.tasks(cfg)], workers)


def add_timing(out: Path, clock: RunClock) -> None:
    """``run.json``'s ``timing`` (what the run cost: ``RunClock.record``), taken once its
    report is written; not part of the config or its hash."""
    record = json.loads((out / "run.json").read_text())
    record["timing"] = clock.record()
    atomic_write(out / "run.json", strict_json(record, indent=1))


def episode_code(cfg: BenchConfig) -> dict[str, str]:
    """The code key of each entry's episodes (``running/code_key.py``), by label (and
    ``/seed<N>`` for a learned entry's training seeds), as ``run.json`` records it."""
    all_tasks = runner.tasks(cfg)
    keys = runner.episode_keys(cfg, all_tasks)
    return {t.controller.key + (f"/seed{t.training_seed}" if t.training_seed else ""): keys[t.key].code
            for t in all_tasks}


def _write(out: Path, cfg: BenchConfig, results: dict, workers: int, origin: dict,
           store: Path | None = None, bounds: dict | None = None) -> list[dict]:
    if bounds is None:  # read from the store where solved before
        bounds = runner.oracle_bounds(cfg, workers, store)
    sset = ScenarioSet(name=cfg.name, scenarios=tuple(scenarios(cfg)))
    return write_outputs(out, cfg, results, bounds, sset.content_hash, origin, beside)[1]


def _index(out: Path) -> Path | None:
    """The index ranks every results folder: rebuilt only for a folder inside results/."""
    return write_index(out.parent) if out.parent.resolve() == Path("results").resolve() else None


RUN_KEYS = ("config", "config_hash", "scenario_hash")


def read_run(folder: Path) -> tuple[BenchConfig, dict]:
    """A results folder's config and its ``run.json`` record; ValueError naming what is wrong
    when the folder is no results folder, or was made by a version whose episodes differ."""
    from pydantic import ValidationError

    path = Path(folder) / "run.json"
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{folder}: no run.json (not a results folder of pipealign bench)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read it ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
        raise ValueError(f"{path}: no config object in it (not a run.json of pipealign bench)")
    for key in ("config_hash", "scenario_hash"):
        if not isinstance(record.get(key), str):
            raise ValueError(f"{path}: no {key} in it (not a run.json of pipealign bench)")
    try:
        cfg = BenchConfig.model_validate(record["config"])
    except ValidationError as exc:
        raise ValueError(first_error(f"{path}: config", exc)) from None
    except ValueError as exc:  # e.g. a controller this process has not registered
        raise ValueError(f"{path}: config: {exc} (a controller a script registered must be "
                         "registered again: call jobs.bench.rebuild from that script)") from None
    if cfg.config_hash != record["config_hash"]:
        raise ValueError(f"{path}: its config hashes to {cfg.config_hash} here, "
                         f"{record['config_hash']} when it ran (another version's episodes): "
                         "rerun pipealign bench")
    here = ScenarioSet(name=cfg.name, scenarios=tuple(scenarios(cfg))).content_hash
    if here != record["scenario_hash"]:
        raise ValueError(f"{path}: this version draws other scenarios from its config ({here}, "
                         f"{record['scenario_hash']} when it ran): rerun pipealign bench")
    return cfg, record


def rebuild(folder: Path, store: Path, out: Path | None = None, workers: int | None = None,
            argv: list[str] | None = None) -> dict:
    """Rebuild a results folder's tables, report and plots from the episode store, running no
    episode; the segments' time-optimal bounds and tracking references are recomputed from the
    config (pure functions of it; the scenario hash check above proves the scenarios are the
    ones the episodes ran). ``run.json`` keeps the run's provenance and records the rebuild
    under ``report_rebuilt``; a rebuild from a dirty tree marks the folder dirty. Returns the
    stored episodes."""
    cfg, record = read_run(folder)
    store = Path(store)
    all_tasks = runner.tasks(cfg)
    full = runner.episode_keys(cfg, all_tasks)
    keys = [t.key for t in all_tasks]
    found = {k: read_stored(episode_path(store, cfg.config_hash, k), full[k]) for k in keys}
    missing = [k for k in keys if found[k].status in ("missing", "corrupt", "unkeyed")]
    if missing:
        first = found[missing[0]]
        raise ValueError(f"{store}: {len(missing)} of {len(keys)} episodes of {cfg.name!r} (config "
                         f"{cfg.config_hash}) are not stored or unreadable (first: "
                         f"{'/'.join(map(str, missing[0]))}{': ' + first.reason if first.reason else ''});"
                         " pipealign bench with this --store runs only those")
    results = {k: found[k].episode for k in keys}
    stale = sum(found[k].status == "stale" for k in keys)
    if stale:  # a report reads what is stored; the tables say what made it
        print(f"note: {stale} of {len(keys)} stored episodes of {cfg.name!r} were made by other "
              "code than this checkout's; the rebuilt tables are theirs (pipealign bench with "
              "this --store reruns them)", file=sys.stderr)
    # An earlier --from-episodes record names tables this rebuild replaces.
    origin = {k: v for k, v in record.items() if k not in (*RUN_KEYS, "tables")}
    now = provenance(argv or ["rebuild", str(folder)], torch=False)  # its commit and tree
    origin["report_rebuilt"] = {k: now[k] for k in ("command_line", "git_commit", "git_dirty")}
    if stale:
        origin["report_rebuilt"]["stale_episodes"] = stale
    if now["git_dirty"]:  # the tables come from uncommitted code: say so where it counts
        origin["git_dirty"] = True
        origin["git_dirty_paths"] = list(dict.fromkeys([*origin.get("git_dirty_paths", []),
                                                        *now.get("git_dirty_paths", [])]))
    _write(Path(out) if out else Path(folder), cfg, results, workers or cfg.run.workers, origin,
           store)
    return results


def report_command(args) -> int:
    out = Path(args.out) if args.out else Path(args.dir)
    from_episodes = getattr(args, "from_episodes", False)
    if getattr(args, "config", None) and not from_episodes:
        raise ValueError("--config: only with --from-episodes (a rebuild from the store reads "
                         "the config recorded in run.json)")
    if out.resolve() != Path(args.dir).resolve():  # elsewhere: not over another run's folder
        check_bench_out(out, read_run(Path(args.dir))[0].name)
    elif not args.out and is_committed(out):
        raise ValueError(f"{args.dir}: a committed results folder; a rebuild in place rewrites "
                         f"it: say so with --out {args.dir}, or rebuild a copy with --out "
                         f"runs/{out.name}")
    check_folder(out, "--out" if args.out else "DIR")
    if from_episodes:
        rows, (written, same) = rebuild_from_episodes(Path(args.dir), out, args.config,
                                                      ["pipealign", *args.argv])
        index = _index(out)
        print(f"rebuilt {out}/'s tables from the {len(rows)} episodes of episodes.csv (none run; "
              f"plots: {len(written)} written, {len(same)} the same bytes, left as they were; "
              "trajectories untouched)" + (f", {index}" if index else ""))
        return 0
    results = rebuild(Path(args.dir), Path(args.store), out, args.workers, ["pipealign", *args.argv])
    index = _index(out)
    failed = sum(not r["ok"] for r in results.values())
    print(f"rebuilt {out}/ from {len(results)} stored episodes ({failed} failed; none run)"
          + (f", {index}" if index else ""))
    return 0


#: The files of a results folder drawn from trajectories or the training runs, which
#: --from-episodes cannot redraw: copied as they are into another --out.
TRAJECTORY_FILES = ("trajectories.npz", "inspect.npz", "overlay.png", "learning_curves.png",
                    "fig7_*.png", "failure_*.png")


def verdict_config(cfg: BenchConfig, record: dict, config: str | Path | None) -> tuple[BenchConfig, str]:
    """``cfg`` (the recorded config) with each task's verdict fields (``VERDICT_FIELDS``: role,
    kept_because, practical_difference and its reason, purpose; no episode reads them) taken
    from the current config file: ``config``, or by default ``configs/<name>.yaml`` when it
    exists and hashes as the episodes' config. Returns it and where its verdict fields come
    from, in words. ValueError when ``config`` hashes otherwise (its episodes are other ones)."""
    path = Path(config) if config else Path("configs") / f"{cfg.name}.yaml"
    if config is None and not path.is_file():
        return cfg, f"the recorded config's (no {path})"
    try:
        current = load_bench_config(path)
    except ValueError as exc:
        if config is not None:
            raise ValueError(f"--config {path}: {exc}") from None
        return cfg, f"the recorded config's ({path} does not load: {str(exc).splitlines()[0]})"
    if current.config_hash != record["config_hash"]:
        if config is not None:
            raise ValueError(f"--config {path}: its config hash is {current.config_hash}, the "
                             f"episodes' {record['config_hash']}: it describes other episodes; "
                             "name the config they ran, or leave --config out")
        return cfg, (f"the recorded config's ({path} hashes to {current.config_hash}, the "
                     f"episodes' config to {record['config_hash']})")
    doc = copy.deepcopy(record["config"])
    now = {v["label"]: v for v in current.record()["variants"]}
    for v in doc["variants"]:
        for key in VERDICT_FIELDS:  # record() leaves a field at its default out
            if key in now[v["label"]]:
                v[key] = now[v["label"]][key]
            else:
                v.pop(key, None)
    merged = BenchConfig.model_validate(doc)
    if merged.config_hash != record["config_hash"]:  # verdict fields are outside the hash
        raise ValueError(f"{path}: its verdict fields change the config hash (a version whose "
                         "hash covers them): rebuild from the episode store")
    return merged, str(path)


def episode_rows(folder: Path, cfg: BenchConfig) -> list[dict]:
    """``folder/episodes.csv`` typed (``rows_from_csv``), in its order; ValueError when it is
    missing, lacks a column this version reads, or holds other episodes than ``cfg``'s tasks."""
    path = Path(folder) / "episodes.csv"
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            records, header = list(reader), reader.fieldnames or []
    except FileNotFoundError:
        raise ValueError(f"{path}: not there, and --from-episodes reads it: rebuild from the "
                         "episode store (pipealign report without --from-episodes)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path}: cannot read it ({exc})") from None
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: no column {missing[0]!r} (written by an older version): "
                         "rebuild from the episode store (pipealign report without --from-episodes)")
    for line, rec in enumerate(records, start=2):
        # DictReader fills a short (truncated) row with None and keys a long one's extra cells None.
        if None in rec or None in rec.values():
            raise ValueError(f"{path}: row {line} has {'more' if None in rec else 'fewer'} cells than "
                             "the header (a truncated or corrupted file): rerun pipealign bench, or "
                             "rebuild from the episode store (pipealign report without --from-episodes)")
        for col in ("success", "failed"):  # rows_from_csv would read any other text as False
            if rec[col] not in ("True", "False"):
                raise ValueError(f"{path}: row {line}: {col} is {rec[col]!r}, not True or False")
    try:
        rows = rows_from_csv(records)
    except ValueError as exc:
        raise ValueError(f"{path}: not a number where one belongs ({exc})") from None
    for line, r in enumerate(rows, start=2):  # a score is a share: within [0, 1], or undefined
        if not (math.isnan(r["score"]) or 0.0 <= r["score"] <= 1.0):
            raise ValueError(f"{path}: row {line}: score {r['score']} is outside [0, 1] (an edited "
                             "or corrupted file): rerun pipealign bench")
    have = [(r["variant"], r["controller"], r["scenario"], r["training_seed"]) for r in rows]
    want = {t.key for t in runner.tasks(cfg)}
    if len(have) != len(want) or set(have) != want:
        extra = sorted(map(str, set(have) - want))[:1] or ["none"]
        lost = sorted(map(str, want - set(have)))[:1] or ["none"]
        raise ValueError(f"{path}: {len(have)} rows, not the {len(want)} episodes of its "
                         f"config (not in the config: {extra[0]}; not in the table: {lost[0]}): "
                         "rerun pipealign bench")
    return rows


def _fig7_section(summary_md: Path) -> str:
    """The Fig. 7 section of a summary.md (drawn from a trajectory): kept as it is."""
    text = summary_md.read_text() if summary_md.is_file() else ""
    at = text.find("\n## Fig. 7")
    return text[at + 1:] if at >= 0 else ""


def rebuild_from_episodes(folder: Path, out: Path | None = None, config: str | Path | None = None,
                          argv: list[str] | None = None) -> tuple[list[dict], tuple[list[str],
                                                                                     list[str]]]:
    """Recompute a results folder's statistics from its own ``episodes.csv`` and ``run.json``,
    with no episode store: ``summary.csv``/``.md``, ``aggregate.csv``, a suite's
    ``discrimination.csv`` and leaderboard, ``report.html`` and the plots drawn from the rows
    (``plots.statistics_plots``), a PNG rewritten only when its bytes change. The trajectories
    (``trajectories.npz``, ``inspect.npz``) and the plots drawn from them stay as they are
    (copied as they are into another ``out``), and so does summary.md's Fig. 7 section.

    Each task's verdict fields come from the current config (:func:`verdict_config`; one line
    on stderr says which). ``run.json`` keeps the episodes' provenance (``git_commit``, ...,
    what ``pipealign reproduce`` and ``code_drift`` read) and gains ``tables``: the commit,
    dirty flag and version that recomputed the statistics, ``from: episodes.csv``, the time.

    episodes.csv holds 6 decimals, so the statistics can differ from a rebuild from the store
    (full precision) in the 6th decimal. Returns the rows and the plots' names: those written
    (new bytes) and those left as they were (the same bytes)."""
    import pipealign

    folder = Path(folder)
    out = Path(out) if out else folder
    cfg, record = read_run(folder)
    cfg, source = verdict_config(cfg, record, config)
    print(f"verdict fields ({', '.join(VERDICT_FIELDS)}): {source}", file=sys.stderr)
    rows = episode_rows(folder, cfg)
    fig7 = _fig7_section(folder / "summary.md")
    if cfg.fig7 is not None and not fig7:
        print(f"note: {folder}/summary.md has no Fig. 7 section to keep; a rebuild from the "
              "store draws it", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    entry = record.get("entry") if isinstance(record.get("entry"), dict) else None
    if out.resolve() != folder.resolve():  # a complete folder: episodes, trajectories, record
        # An evaluated entry's merged tables (its comparison with the committed entries) too.
        for name in ("episodes.csv", *TRAJECTORY_FILES, *(("merged_*",) if entry else ())):
            for f in sorted(folder.glob(name)):
                write_if_changed(out / f.name, f.read_bytes())
    summary, aggregate = write_tables(out, cfg, rows, fig7)
    state = git_state()
    record = {**record, "config": cfg.record(), "tables": {
        "from": "episodes.csv", "git_commit": state["git_commit"], "git_dirty": state["git_dirty"],
        "git_dirty_paths": state["git_dirty_paths"], "version": pipealign.__version__,
        "time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command_line": argv or ["rebuild_from_episodes", str(folder)], "verdict_fields": source}}
    atomic_write(out / "run.json", strict_json(record, indent=1))
    plots = redraw_statistics_plots(out, cfg, rows, summary, aggregate)
    # An evaluated entry's page opens with its comparison, as pipealign evaluate wrote it.
    shown = entry.get("label") if entry and (out / "merged_leaderboard.md").is_file() else None
    write_report(out, cfg, summary, aggregate, record, summary_note(cfg), entry=shown)
    return rows, plots
