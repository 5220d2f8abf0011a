"""A small run's fixed costs, each in a fresh process: ``pipealign perf --small-runs N`` (and
once among ``pipealign perf --long``'s workloads). Issue 41's targets are the quick config's
bench from an empty store and its report's rebuild; the record (``small_runs``) keeps every
run, its load and CPU seconds, so a slow spell of the machine shows as the range, not the
median (docs/performance.md, Small runs).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: Issue 41's targets for a small run, idle, on 2 cores.
SMALL_RUN_TARGETS = {"bench_quick_empty_store": "<= 5 s idle", "report_rebuild": "<= 2 s idle"}


def load_1m() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _children_cpu_s() -> float:
    """User and system CPU seconds of this process's waited-for children, and of theirs that
    they waited for: a small run's helpers are forked and waited for (``running/forked.py``),
    so they count; a worker pool's would not (its forkserver is never waited for), and a small
    run of pipealign's own controllers starts none."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def small_run_benchmark(root: Path, flag: str = "--long") -> dict:
    """The fixed costs of a small run, each beside the 1-minute load average it started at
    (``os.getloadavg``: on a shared machine the figures are the load's as much as the code's):
    ``pipealign bench configs/quick.yaml`` from an empty store and again from the full one,
    ``pipealign report`` rebuilding its folder, each in a fresh process; and the phases every
    run pays: importing the bench job (a fresh process), the segments' time-optimal bounds
    solved (the first run) and read back from the store (every later one), and the numerics
    record of a run without a learned entry (torch not imported)."""
    from pipealign.benchmarks.running import provenance, runner
    from pipealign.benchmarks.spec.config import load_bench_config

    repo = Path(__file__).resolve().parents[2]
    store, out = root / "store", root / "quick"
    commands = {"bench_quick_empty_store": ["bench", str(repo / "configs/quick.yaml"), "--store",
                                            str(store), "--out", str(out), "--no-progress"],
                "bench_quick_full_store": ["bench", str(repo / "configs/quick.yaml"), "--store",
                                           str(store), "--out", str(out), "--no-progress"],
                "report_rebuild": ["report", str(out), "--store", str(store)],
                "import_bench_job": None}
    figures = {}
    for name, argv in commands.items():
        load, t0, cpu0 = load_1m(), time.perf_counter(), _children_cpu_s()
        command = ([sys.executable, "-m", "pipealign.cli", *argv] if argv else
                   [sys.executable, "-c", "import pipealign.benchmarks.jobs.bench"])
        done = subprocess.run(command, cwd=repo, stdout=subprocess.DEVNULL)
        if done.returncode:  # its own message is on stderr above
            raise ValueError(f"{flag}: `{' '.join(command[2:5])}` failed (exit {done.returncode})")
        # CPU seconds beside the wall time: the same work taking twice the CPU time is the
        # machine's slow spell, not the code's (docs/performance.md, Small runs).
        figures[name] = {"wall_s": round(time.perf_counter() - t0, 2), "load_1m": load,
                         "cpu_s": round(_children_cpu_s() - cpu0, 2)}
    cfg = load_bench_config(repo / "configs/quick.yaml")
    for name, where in (("bounds_solved", None), ("bounds_from_store", store)):
        load, t0 = load_1m(), time.perf_counter()
        runner.oracle_bounds(cfg, cfg.run.workers, where)
        figures[name] = {"wall_s": round(time.perf_counter() - t0, 2), "load_1m": load}
    load, t0 = load_1m(), time.perf_counter()
    provenance.numerics(torch=provenance.uses_torch(cfg))
    figures["numerics_record"] = {"wall_s": round(time.perf_counter() - t0, 2), "load_1m": load}
    return figures


def small_runs(repeats: int) -> dict:
    """``pipealign perf --small-runs N``: :func:`small_run_benchmark` ``repeats`` times, each in a
    fresh scratch folder, with every figure's median and range over them and the run's
    provenance (commit, machine, numerics): the record ``docs/performance.md`` quotes
    (``results/perf/small_runs.json``). Several runs because this machine's speed drifts by up
    to twice over a day for the same work; the median is the figure, the range its spread."""
    from pipealign.benchmarks.running.provenance import provenance

    if repeats < 1:
        raise ValueError(f"--small-runs: {repeats}: at least 1 run")
    origin = provenance(["perf", "--small-runs", str(repeats)], torch=False)  # before any run
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="pipealign-perf-") as root:
            runs.append(small_run_benchmark(Path(root), "--small-runs"))
    with tempfile.TemporaryDirectory(prefix="pipealign-perf-") as root:
        first = first_run(Path(root))
    summary = {}
    for name in runs[0]:
        wall = [r[name]["wall_s"] for r in runs]
        summary[name] = {"median_s": round(float(np.median(wall)), 2), "min_s": min(wall),
                         "max_s": max(wall), "under_target": _under_target(name, wall)}
        cpu = [r[name]["cpu_s"] for r in runs if "cpu_s" in r[name]]
        if cpu:  # a command's own CPU time (the phases timed in this process have none)
            summary[name] |= {"cpu_median_s": round(float(np.median(cpu)), 2), "cpu_min_s": min(cpu),
                              "cpu_max_s": max(cpu)}
    return {**origin, "runs": runs, "summary": summary, "first_run": first,
            "targets": dict(SMALL_RUN_TARGETS)}


def first_run(root: Path) -> dict:
    """``pipealign bench configs/quick.yaml`` as a fresh install's first run meets it: numba's
    cache empty (``NUMBA_CACHE_DIR`` a new folder), so every kernel it calls is compiled."""
    repo = Path(__file__).resolve().parents[2]
    argv = [sys.executable, "-m", "pipealign.cli", "bench", str(repo / "configs/quick.yaml"),
            "--store", str(root / "store"), "--out", str(root / "quick"), "--no-progress"]
    load, t0, cpu0 = load_1m(), time.perf_counter(), _children_cpu_s()
    done = subprocess.run(argv, cwd=repo, stdout=subprocess.DEVNULL,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(root / "numba")})
    if done.returncode:
        raise ValueError(f"--small-runs: the first run (numba's cache empty) failed (exit {done.returncode})")
    return {"bench_quick_empty_numba_cache": {"wall_s": round(time.perf_counter() - t0, 2),
                                              "load_1m": load, "cpu_s": round(_children_cpu_s() - cpu0, 2)}}


def _under_target(name: str, wall: list[float]) -> str | None:
    """How many of the runs met the figure's target ("4 of 5"), None for a figure without one."""
    target = SMALL_RUN_TARGETS.get(name)
    if target is None:
        return None
    limit = float(target.split()[1])
    return f"{sum(w <= limit for w in wall)} of {len(wall)}"


def format_small_runs(record: dict) -> str:
    """The table ``pipealign perf --small-runs`` prints: each figure's median and range."""
    loads = ", ".join(str(r["bench_quick_empty_store"]["load_1m"]) for r in record["runs"])
    lines = [f"{'small run (fresh process each)':<32}{'median s':>10}{'range s':>16}   target",
             f"{len(record['runs'])} runs, load {loads} at each run's start"]
    for name, fig in record["summary"].items():
        target = SMALL_RUN_TARGETS.get(name)
        cpu = (f"  CPU {fig['cpu_median_s']:.2f} s ({fig['cpu_min_s']:.2f}-{fig['cpu_max_s']:.2f})"
               if "cpu_median_s" in fig else "")
        lines.append(f"{name:<32}{fig['median_s']:>10.2f}{fig['min_s']:>8.2f}-{fig['max_s']:<7.2f}"
                     + (f"   {target} ({fig['under_target']} under it)" if target else "") + cpu)
    for name, fig in record.get("first_run", {}).items():
        lines.append(f"{name:<32}{fig['wall_s']:>10.2f}{'(once)':>16}   a fresh install's first run, "
                     f"every kernel compiled  CPU {fig['cpu_s']:.2f} s")
    return "\n".join(lines)
