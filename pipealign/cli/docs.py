"""Documentation: the figures the prose quotes, rewritten from or checked against the committed
results (``benchmarks/jobs/doc_figures.py``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipealign.cli.arguments import Verb

GROUP = "documentation"


def cmd_figures(args) -> int:
    from pipealign.benchmarks.jobs import doc_figures, reproduce

    root = reproduce.repo_root()
    pages = [Path(p) for p in args.files] or doc_figures.default_pages(root)
    for page in pages:
        if not page.is_file():
            raise ValueError(f"{page} is not a file: name a markdown page (default: README.md "
                             "and docs/*.md)")
    results_dir = root / "results"
    if args.check:
        old = doc_figures.stale(pages, results_dir)
        for figure in old:
            print(figure.describe(root))
        if old:
            print(f"{len(old)} stale figure(s): 'pipealign figures' rewrites them from results/",
                  file=sys.stderr)
            return 1
        print(f"every marked figure of {len(pages)} page(s) matches results/")
        return 0
    changed = doc_figures.refresh(pages, results_dir)
    total = sum(changed.values())
    for page, n in changed.items():
        if n:
            print(f"{page}: {n} figure(s) rewritten")
    print(f"{total} figure(s) rewritten in {sum(1 for n in changed.values() if n)} of "
          f"{len(pages)} page(s)")
    return 0


def figures_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="*", metavar="FILE",
                   help="markdown pages (default: README.md and docs/*.md)")
    p.add_argument("--check", action="store_true",
                   help="rewrite nothing; list each stale figure (page:line, its text, the "
                        "value in results/) and exit 1 if any")


VERBS = (
    Verb("figures", "rewrite the figures and tables that README.md and docs/ quote from "
         "results/ (their markers), or --check them against the committed files",
         figures_arguments, cmd_figures),
)
