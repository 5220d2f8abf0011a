"""Your own controller: conformance (``check``), an entry evaluated on a suite's frozen split
beside its committed entries (``evaluate``), entry folders merged into one leaderboard
(``leaderboard``) and an entry folder's episodes rerun from its source (``verify``). A
controller is named as anywhere else: a registered name, an installed plugin's entry point,
``package.module:Class`` or ``path/to/file.py:Class``."""

from __future__ import annotations

import argparse
import json

from pipealign.cli.arguments import Verb, job, workers

GROUP = "your controller"

SPEC_HELP = ("the controller: a registered name, an installed plugin's entry point, "
             "package.module:Class or path/to/file.py:Class")


def _config_json(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"--config: not JSON ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"--config: a JSON object of the controller's fields, got {text!r}")
    return value


def check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("controller", help=SPEC_HELP)
    p.add_argument("--config", dest="config_json", type=_config_json, default=None,
                   help='the controller\'s config as a JSON object, e.g. \'{"k": 4}\'')


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not (0 < value <= 3600):
        raise argparse.ArgumentTypeError(f"a limit from 0 to 3600 s, got {text}")
    return value


def check_only_arguments(p: argparse.ArgumentParser) -> None:
    check_arguments(p)
    p.add_argument("--call-timeout-s", type=_positive_seconds, default=None,
                   help="the wall-time limit of one controller call, seconds (default 10, as "
                   "run.call_timeout_s in a benchmark)")


def evaluate_arguments(p: argparse.ArgumentParser) -> None:
    check_arguments(p)
    p.add_argument("--suite", default="configs/suite.yaml", help="the suite whose frozen split "
                   "the entry runs (default configs/suite.yaml)")
    p.add_argument("--results", default=None, help="the suite's committed results folder "
                   "(default results/<suite name>)")
    p.add_argument("--out", required=True, help="the entry's folder, e.g. runs/<label>: new, "
                   "empty or an earlier evaluation of the same entry (never under the "
                   "committed results/)")
    p.add_argument("--label", default=None, help="the entry's row label (default its name): "
                   "letters, digits and _ . + -")
    p.add_argument("--tuned", default=None, help="a pipealign tune output whose params the entry "
                   "runs (refused when it was tuned on the evaluation split)")
    p.add_argument("--scenarios", type=int, default=None,
                   help="only the split's first N scenarios (a quick look; the pairs use those)")
    p.add_argument("--workers", type=workers, default=None, help="processes (default the suite's)")
    p.add_argument("--store", default="runs/episodes", help="the episode store (default runs/episodes)")
    p.add_argument("--no-progress", action="store_true")


def leaderboard_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("suite_dir", help="the suite's committed results folder, e.g. results/suite")
    p.add_argument("entries", nargs="+", help="folders written by pipealign evaluate")
    p.add_argument("--out", default=None, help="write the merged leaderboard to this file, "
                   "outside the committed results/ (default: print it)")


def _share(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a share: {text!r} (e.g. 0.05 for 5 %)") from None
    if not (0 < value <= 1):
        raise argparse.ArgumentTypeError(f"a share above 0 and at most 1, got {text}")
    return value


def verify_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("entry_dir", help="a folder written by pipealign evaluate")
    p.add_argument("--share", type=_share, default=0.05,
                   help="the share of its episodes rerun (default 0.05, at least one episode)")
    p.add_argument("--seed", type=int, default=None, help="the sample's seed (default: drawn, "
                   "so a sender cannot know it; printed and recorded)")
    p.add_argument("--results", default=None, help="the suite's committed results folder whose "
                   "bounds score the episodes (default the one its run.json names)")
    p.add_argument("--workers", type=workers, default=None, help="processes (default: this one "
                   "for a sample under 60 episodes, else the suite's)")


VERBS = (
    Verb("check", "run a controller's conformance checks (finite, within limits, reset, lost "
         "frames, compute time, no ground truth); exit 0 only when all pass",
         check_only_arguments, job("jobs.check", "check_command")),
    Verb("evaluate", "run one controller on a suite's frozen split and rank it beside the "
         "suite's committed entries, which are read, never rerun",
         evaluate_arguments, job("jobs.evaluate", "evaluate_command")),
    Verb("leaderboard", "merge entry folders of pipealign evaluate into the suite's leaderboard",
         leaderboard_arguments, job("jobs.evaluate", "leaderboard_command")),
    Verb("verify", "rerun a seeded random share of an entry folder's episodes from the source "
         "its run.json names and check them against its episodes.csv; exit 1 naming any that "
         "disagree", verify_arguments, job("jobs.verify", "verify_command")),
)
