"""Run and compare: a config run into a results folder (``bench``, ``--dry-run`` to see what it
would do), a folder rebuilt from the episode store (``report``), folders side by side
(``compare``), the index across them (``index``), what a config may name (``list``) and the
committed artefacts checked or rebuilt (``reproduce``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipealign.cli.arguments import Verb, config_arguments, job, run_arguments, workers

GROUP = "run and compare"


def bench_arguments(p: argparse.ArgumentParser) -> None:
    config_arguments(p, "a YAML config, e.g. configs/paper.yaml")
    p.add_argument("--out", default=None, help="output folder (default runs/<config name>; "
                   "refused when it holds another config's results or lies in the committed "
                   "results/ but results/<config name>, which pipealign reproduce regenerates)")
    run_arguments(p, "runs/episodes", "finished episodes")
    p.add_argument("--dry-run", action="store_true", help="validate the config and print what "
                   "would run (episodes, rows, expected time); run nothing")
    p.add_argument("--json", action="store_true", help="with --dry-run: print one JSON object")
    p.add_argument("--retry-failed", action="store_true", help="rerun the episodes the store "
                   "holds as failed (environmental failures, a refused connection or a timeout, "
                   "are retried without it)")


def report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", help="a results folder of pipealign bench (it holds run.json)")
    p.add_argument("--store", default="runs/episodes",
                   help="the episode store its run used (default runs/episodes)")
    p.add_argument("--out", default=None, help="write the rebuilt folder here (default: DIR "
                   "itself; refused as bench's --out is)")
    p.add_argument("--workers", type=workers, default=None,
                   help="processes for the segments' time-optimal bounds (default: the config's)")
    p.add_argument("--from-episodes", action="store_true", help="no episode store: recompute "
                   "the statistics (summary, aggregate, a suite's discrimination and "
                   "leaderboard, report.html, the plots drawn from them) from DIR's own "
                   "episodes.csv (6 decimals); trajectories and their plots are kept as they are "
                   "(--store and --workers are not read)")
    p.add_argument("--config", default=None, help="with --from-episodes: the config whose "
                   "tasks' verdict fields (role, practical_difference, purpose, ...) the tables "
                   "use; it must hash as the episodes' config (default configs/<name>.yaml when "
                   "it does, else the recorded config)")


def compare_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dirs", nargs="+")
    p.add_argument("--metric", default="settling_median_s", help="a summary.csv column")
    p.add_argument("--out", default=None, help="also write the table to this file")


def cmd_compare(args) -> int:
    from pipealign.benchmarks.analysis.summary import compare_table
    from pipealign.benchmarks.running.provenance import numerics_warnings

    text = compare_table(args.dirs, args.metric)
    print(text)
    for line in numerics_warnings(args.dirs):
        print(line, file=sys.stderr)
    if args.out:
        Path(args.out).write_text(text)
    return 0


def index_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", nargs="?", default="results", help="the folder of results folders")


def cmd_index(args) -> int:
    from pipealign.benchmarks.reports.html_report import write_index

    index = write_index(Path(args.results))
    if index is None:
        raise ValueError(f"{args.results}: no results folder with an aggregate.csv in it")
    print(f"wrote {index}")
    return 0


def list_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", nargs="?", choices=("all", "controllers", "configs"), default="all")
    p.add_argument("--configs", default="configs", help="the folder of configs (default configs/)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def reproduce_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", help="artefacts (default: all; see --list)")
    for flag, what in (("--list", "each artefact and whether it is stale"),
                       ("--check", "regenerate into a temporary folder, compare with the committed"),
                       ("--stale", "rebuild what is stale, in dependency order")):
        p.add_argument(flag, action="store_true", help=what)
    p.add_argument("--keep", default=None, help="with --check: regenerate into this folder instead")
    p.add_argument("--manifest", default=None, help="default results/manifest.yaml")


VERBS = (
    Verb("bench", "run a benchmark config: every controller on every scenario",
         bench_arguments, job("jobs.bench", "bench_command")),
    Verb("report", "rebuild a results folder's tables, report and plots from the episode store, "
         "or its statistics from its episodes.csv (runs nothing)", report_arguments,
         job("jobs.bench", "report_command")),
    Verb("compare", "side-by-side table of benchmark output folders", compare_arguments, cmd_compare),
    Verb("index", "results/index.html: the suite's leaderboard, then every shipped benchmark",
         index_arguments, cmd_index),
    Verb("list", "the registered controllers with their config fields, and the configs with "
         "their purpose", list_arguments, job("jobs.catalog", "list_command")),
    Verb("reproduce", "list, check (within the stated tolerances) or rebuild the committed "
         "artefacts of results/manifest.yaml", reproduce_arguments, job("jobs.reproduce", "command")),
)
