"""Performance: the sensing pipeline's speed, stage by stage, and the long workloads."""

from __future__ import annotations

import argparse

from pipealign.cli.arguments import Verb
from pipealign.envs.files import strict_json

GROUP = "performance"


def cmd_perf(args) -> int:
    from pipealign.benchmarks.jobs import perf
    results = perf.run(repeats=args.repeats, long=args.long)
    print(strict_json(results) if args.json else perf.format_table(results) + "\n", end="")
    return 0


def perf_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeats", type=int, default=300, help="timed frames per stage")
    p.add_argument("--long", action="store_true", help="also time paper.yaml and a PPO seed")


VERBS = (
    Verb('perf', "benchmark the sensing pipeline's speed, stage by stage",
         perf_arguments, cmd_perf),
)
