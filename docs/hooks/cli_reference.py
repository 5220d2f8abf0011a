"""A mkdocs hook: the command line's page lists every verb's ``--help``, taken from the parser
when the site is built, so the page cannot drift from the code (``<!-- verbs -->`` marks where)."""

from __future__ import annotations

import contextlib
import io
import os

MARKER = "<!-- verbs -->"


def _help(argv: list[str]) -> str:
    from pipealign.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
        main(argv)
    return buf.getvalue().rstrip()


def verbs_markdown() -> str:
    from pipealign.cli import GROUPS

    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal: the page is always 100 wide
    out = []
    for group in GROUPS:
        out.append(f"## {group.GROUP[0].upper()}{group.GROUP[1:]}\n")
        for verb in group.VERBS:
            out += [f"### `pipealign {verb.name}`\n", f"```text\n{_help([verb.name, '--help'])}\n```\n"]
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if page.file.src_uri == "cli.md" and MARKER in markdown:
        return (markdown.replace(MARKER, verbs_markdown())
                .replace("<!-- version -->", _help(["--version"]).strip()))
    return markdown
