"""What the verbs share: a verb's description (``Verb``), argument types that refuse bad input
with one clear line, and the argument sets several verbs take."""

from __future__ import annotations

import argparse
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Verb:
    """One verb: its name, its line in ``pipealign --help``, its arguments and what it runs."""

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def numbers(n: int, names: str):
    """An argparse type: ``n`` comma-separated numbers (``names`` shows the form, e.g. 'X,Y')."""
    def parse(text: str) -> tuple[float, ...]:
        values = text.split(",")
        try:
            if len(values) == n:
                return tuple(float(v) for v in values)
        except ValueError:
            pass
        raise argparse.ArgumentTypeError(f"expected {n} numbers '{names}', got {text!r}")
    return parse


pair, triple = numbers(2, "X,Y"), numbers(3, "A,B,C")


def count(low: int, high: int, what: str):
    """An argparse type: a whole number in ``low..high`` (``what`` it counts, for the error)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number of {what}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{what}: {low} to {high}, got {value}")
        return value
    return parse


#: ``--workers``: at least one process (0 is not "the default"), at most the config's limit.
workers = count(1, 64, "worker processes")


def finite(minimum: float = 0.0, positive: bool = True):
    """An argparse type: a finite number above ``minimum`` (``positive``) or at least it."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or value < minimum or (positive and value == minimum):
            raise argparse.ArgumentTypeError(
                f"expected a finite number {'>' if positive else '>='} {minimum:g}, got {text!r}")
        return value
    return parse


length_mm = finite(0.0)


def output_file(text: str) -> str:
    """An argparse type: a file to write, checked before any work (a calibration's seconds are
    not spent to fail at the end): its folder exists, is a folder, may be written; the path is
    no folder. A full disk still fails at the write (``main`` names the path)."""
    path = Path(text)
    folder = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder: name a file in it")
    if not folder.exists():
        raise argparse.ArgumentTypeError(f"{text}: no folder {folder}: create it first")
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: the folder {folder} is not writable by you")
    return text


def port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port lies in 0..65535, got {value}")
    return value


def job(module: str, function: str):
    """A verb whose work is ``pipealign.benchmarks.<module>.<function>(args)``, imported only
    when it runs (``pipealign --help`` loads no benchmark)."""
    def run(args) -> int:
        from importlib import import_module

        return getattr(import_module(f"pipealign.benchmarks.{module}"), function)(args)
    return run


def config_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """A config path and its ``--set`` overrides (bench, tune, train)."""
    p.add_argument("config", help=what)
    p.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a config value (parsed as YAML); repeatable")


def run_arguments(p: argparse.ArgumentParser, store: str, kept: str) -> None:
    """Workers, the store a rerun resumes from, the backend, the progress bar (bench, tune)."""
    p.add_argument("--workers", type=workers, default=None,
                   help="processes, 1 to 64 (default: the config's)")
    p.add_argument("--store", default=store, help=f"where {kept} are kept: a rerun resumes ({store})")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool, or Ray (pip install 'pipealign[distributed]')")
    p.add_argument("--address", default=None, help="with --backend ray: the cluster's address")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


_NUMBER_PAIR = re.compile(r"^-?\d")


def join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--offset -300,-250`` through: argparse would take the value for an option."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and "," in tok \
                and _NUMBER_PAIR.match(tok) and tok.startswith("-"):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out
