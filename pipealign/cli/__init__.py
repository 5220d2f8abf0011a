"""The ``pipealign`` command line: one verb per job, the verbs in groups, one module a group
(``run``, ``entries``, ``learning``, ``sensing``, ``seed_protocol``, ``performance``, ``docs``),
each declaring its ``VERBS``; ``arguments`` holds what they share. A verb's work lives in the layers below
(mostly ``pipealign.benchmarks.jobs``), imported only when the verb runs."""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
import traceback
from collections.abc import Sequence

from pipealign.cli import docs, entries, errors, learning, performance, run, seed_protocol, sensing
from pipealign.cli.arguments import join_negative_values

GROUPS = (run, entries, learning, sensing, seed_protocol, performance, docs)


def _version() -> str:
    from pipealign import __version__

    return __version__


def _grouped_verbs() -> str:
    width = max(len(v.name) for g in GROUPS for v in g.VERBS) + 2
    out = []
    for group in GROUPS:
        out.append(f"{group.GROUP}:")
        for v in group.VERBS:
            lines = textwrap.wrap(v.help, 96 - width) or [""]
            out += [f"  {v.name:<{width}}{lines[0]}", *(" " * (width + 2) + x for x in lines[1:])]
        out.append("")
    return "\n".join(out) + "'pipealign VERB --help' shows a verb's arguments."


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pipealign", usage="pipealign [-h] [--version] VERB ...",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Benchmark suite for vision-based pipe alignment: a fisheye camera on the pipe's "
                    "axis, a laser ring on its wall, a lunette that moves it.",
        epilog=_grouped_verbs())
    parser.add_argument("--version", action="version", version=f"pipealign {_version()}")
    # The verbs are listed by group in the epilog, not in argparse's one flat list.
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB", help=argparse.SUPPRESS)
    for group in GROUPS:
        for verb in group.VERBS:
            p = sub.add_parser(verb.name, help=verb.help, description=verb.help,
                               prog=f"pipealign {verb.name}")  # not the usage line's text
            verb.arguments(p)
            p.set_defaults(func=verb.run)
    return parser


#: Set to 1 for the traceback behind an error's one line (a bug report wants it).
DEBUG_VARIABLE = "PIPEALIGN_DEBUG"


def console_main() -> int:
    """The ``pipealign`` command: :func:`main`, then the objects of every module it imported
    are frozen (``gc.freeze``) so that the interpreter's last collection at exit passes them
    by: it took 0.4 s of a small run's 5 s. Not in :func:`main`, which tests and scripts call
    in a process that goes on."""
    import gc

    code = main()
    gc.freeze()
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Run one verb. Exit status: 0 done; 2 bad input (usage, a config, a file's contents);
    1 the world failed it (a file that cannot be written, a dead worker, no server, out of
    memory) or a run failed (an entry that failed every episode, a failed check); 130
    interrupted (Ctrl-C). Every failure is one line on stderr naming its cause
    and the way out; ``PIPEALIGN_DEBUG=1`` prints the traceback above it."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(join_negative_values(argv))
    args.argv = argv  # recorded in run.json as given
    try:
        return args.func(args)
    except BrokenPipeError:  # `pipealign list | head`: the reader had enough, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except ValueError as exc:  # bad input: one clear line, no traceback
        return _fail(args, errors.usage(exc), 2)
    except KeyboardInterrupt:
        return _fail(args, errors.interrupted(args), 130)
    except ConnectionError as exc:  # before OSError, its base: a server's address is the cause
        return _fail(args, errors.connection(args, exc), 1)
    except OSError as exc:
        return _fail(args, errors.os_error(args, exc), 1)
    except MemoryError:
        return _fail(args, "out of memory: use a smaller config (fewer workers, scenarios, a "
                     "lower resolution) or a machine with more memory", 1)
    except RuntimeError as exc:  # a dead worker, a failed job: its message says what happened
        return _fail(args, str(exc) or type(exc).__name__, 1)


def _fail(args, message: str, status: int) -> int:
    """Print ``message`` as the verb's error (the traceback first under PIPEALIGN_DEBUG=1)."""
    if os.environ.get(DEBUG_VARIABLE, "0") != "0":
        traceback.print_exc()
    print(f"pipealign {args.verb}: error: {message}", file=sys.stderr)
    return status
