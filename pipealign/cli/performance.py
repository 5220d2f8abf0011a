"""Performance: the sensing pipeline's speed, stage by stage, and the long workloads."""

from __future__ import annotations

import argparse

from pipealign.cli.arguments import Verb
from pipealign.envs.files import strict_json

GROUP = "performance"


def cmd_perf(args) -> int:
    from pipealign.benchmarks.jobs import perf
    if args.small_runs is not None:
        return _small_runs(args)
    if args.out is not None:
        raise ValueError("--out: writes the --small-runs record; give --small-runs N with it")
    results = perf.run(repeats=args.repeats, long=args.long)
    print(strict_json(results) if args.json else perf.format_table(results) + "\n", end="")
    return 0


def _small_runs(args) -> int:
    from pathlib import Path

    from pipealign.benchmarks.jobs import small_runs
    from pipealign.envs.files import atomic_write

    if args.long:
        raise ValueError("--small-runs: times the small runs alone; --long times them once among "
                         "the workloads: give one of the two")
    if args.small_runs < 1:
        raise ValueError(f"--small-runs: {args.small_runs}: at least 1 run")
    out = Path(args.out) if args.out is not None else None
    if out is not None:  # before minutes of runs: a path that cannot be written fails now
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.is_dir():
            raise ValueError(f"--out: {out} is a folder: name the record's file, e.g. "
                             f"{out / 'small_runs.json'}")
    record = small_runs.small_runs(args.small_runs)
    if out is not None:
        atomic_write(out, strict_json(record, indent=1) + "\n")
    print(strict_json(record) if args.json else small_runs.format_small_runs(record) + "\n", end="")
    return 0


def perf_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeats", type=int, default=300, help="timed frames per stage")
    p.add_argument("--long", action="store_true", help="also time paper.yaml and a PPO seed")
    p.add_argument("--small-runs", type=int, metavar="N", help="time only a small run's fixed costs "
                   "(issue 41's targets), N times each in a fresh process: median and range; then once "
                   "with numba's cache empty, as a fresh install's first run")
    p.add_argument("--out", metavar="FILE", help="with --small-runs: write its record (JSON) here")


VERBS = (
    Verb('perf', "benchmark the sensing pipeline's speed, stage by stage",
         perf_arguments, cmd_perf),
)
