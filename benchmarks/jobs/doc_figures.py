"""Figures in the prose, pinned to the committed results: ``pipealign figures``.

A page quotes a result through a marker, an HTML comment that neither GitHub nor MkDocs
renders, naming the file (relative to ``results/``) and what to read from it:

A path starting ``configs/`` reads the repository's configs instead (the tuned parameters
that ``pipealign tune`` wrote under ``configs/tuned/``).

* a value, inline: ``<!--fig suite/aggregate.csv controller=mpc.tuned score_iqm .2f-->0.80<!--/fig-->``.
  The tokens (split as a shell splits, so a value may be quoted) are the file, any number of
  row filters ``column=value`` (exactly one row must match), the field, and an optional
  format. The field is a column (a dotted key in a JSON or YAML file, where a filter picks
  one element of a list of records), ``VALUE[LOW,HIGH]`` for a value with its interval
  (``0.80 [0.78, 0.81]``), or ``#`` for the number of rows the filters match. The format is
  Python's (``.2f``, ``,d``, ``+.3f``); one ending in ``%`` writes a share in the docs'
  style, a space before the sign (``.0%``: 0.453 -> ``45 %``); a cell stored as an interval,
  ``[low, high]``, has each end formatted; no format writes the cell as stored.
* a block, on lines of their own: ``<!--include suite/leaderboard.md table=1-->``, the
  included text, ``<!--/include-->``. The block is the ``table=N``-th table (default the
  first) of a markdown file, counted from the first line holding ``after=TEXT`` when given.

Markers inside code spans and fenced code blocks are examples, never read. A value marker
never starts a line: CommonMark and MkDocs read a comment there as an HTML block, which ends
the paragraph. :func:`refresh`
rewrites every marked figure from the files; :func:`stale` lists those that differ. A marker
naming a missing file, row, column or table is a ValueError naming the page's line.
"""

from __future__ import annotations

import csv
import json
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import yaml

from pipealign.envs.files import atomic_write

# Neither the spec nor the text holds another comment: an unterminated marker never swallows
# the next one (and the prose between) into its text.
INLINE = re.compile(r"<!--fig (?P<spec>(?:(?!-->|<!--).)*?)-->(?P<text>(?:(?!<!--).)*?)<!--/fig-->")
INLINE_OPEN = "<!--fig "
MAX_FORMAT_DIGITS = 2  # a width or precision of 100 or more is no figure's (and can exhaust memory)
BLOCK_BEGIN = re.compile(r"^<!--include (?P<spec>.*?)-->\s*$")
BLOCK_END = "<!--/include-->"
STORED_INTERVAL = re.compile(r"^\[(?P<low>[^,\]]+), *(?P<high>[^\]]+)\]$")
LINE_START = re.compile(r"^\s*<!--fig ")
CODE_SPAN = re.compile(r"(`+).+?\1")
FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")  # CommonMark: up to 3 spaces, then 3+ of one char
COUNT = "#"
#: A path starting so is read from the repository's configs/ (the tuning studies' outputs).
CONFIGS = "configs/"
INTERVAL = re.compile(r"^(?P<value>[^\[\]]+)\[(?P<low>[^,\]]+),(?P<high>[^\]]+)\]$")


@dataclass(frozen=True)
class Figure:
    """One marked figure of a page: where it is, the text the page holds, the text the
    results give."""

    page: Path
    line: int
    text: str
    value: str
    source: str

    def describe(self, root: Path) -> str:
        where = self.page.relative_to(root) if self.page.is_relative_to(root) else self.page
        held = self.text if "\n" not in self.text else f"{self.text.count(chr(10)) + 1}-line block"
        wanted = self.value if "\n" not in self.value else "its regenerated text"
        return f"{where}:{self.line}: '{held}' is '{wanted}' in {shown(self.source)}"


def shown(name: str) -> str:
    """A marker's file as the repository names it."""
    return name if name.startswith(CONFIGS) else f"results/{name}"


class Results:
    """The committed result files, each read once; errors name the file as the marker does."""

    def __init__(self, results_dir: Path):
        self.dir = results_dir
        self._docs: dict[str, object] = {}

    def read(self, name: str) -> object:
        if name not in self._docs:
            base = self.dir.parent if name.startswith(CONFIGS) else self.dir
            top = base / "configs" if name.startswith(CONFIGS) else base
            path = (base / name).resolve()
            if not path.is_relative_to(top.resolve()):
                raise ValueError(f"{shown(name)} is outside {top.name}/: name a file under it")
            if not path.is_file():
                raise ValueError(f"{shown(name)} does not exist: name a committed results file")
            text = path.read_text(encoding="utf-8")
            if path.suffix == ".csv":
                self._docs[name] = list(csv.DictReader(text.splitlines()))
            elif path.suffix == ".json":
                self._docs[name] = json.loads(text)
            elif path.suffix in (".yaml", ".yml"):
                self._docs[name] = yaml.safe_load(text)
            else:
                self._docs[name] = text
        return self._docs[name]


def _matches(record: dict, filters: dict[str, str]) -> bool:
    for key, wanted in filters.items():
        have = record.get(key)
        if have is None:
            return False
        if str(have) == wanted:
            continue
        try:
            if float(have) != float(wanted):
                return False
        except (TypeError, ValueError):
            return False
    return True


def _records(name: str, doc: object, filters: dict[str, str]) -> list[dict]:
    if not isinstance(doc, list) or not all(isinstance(r, dict) for r in doc):
        raise ValueError(f"{shown(name)} holds no rows to filter: name a CSV file or a list")
    columns = {k for r in doc for k in r}
    for key in filters:
        if key not in columns:
            raise ValueError(f"{shown(name)} has no column {key!r} (it has: "
                             f"{', '.join(sorted(columns))})")
    return [r for r in doc if _matches(r, filters)]


def _one_row(name: str, doc: object, filters: dict[str, str]) -> dict:
    rows = _records(name, doc, filters)
    chosen = " ".join(f"{k}={v}" for k, v in filters.items()) or "(no filter)"
    if len(rows) != 1:
        raise ValueError(f"{len(rows)} rows of {shown(name)} match {chosen}: filter to exactly one")
    return rows[0]


def _field(name: str, doc: object, filters: dict[str, str], key: str) -> object:
    """The value at ``key`` (a column, or a dotted path whose lists are filtered to one record)."""
    if isinstance(doc, list):
        return _column(name, _one_row(name, doc, filters), key)
    node = doc
    for part in key.split("."):
        if isinstance(node, list):
            node = _one_row(name, node, filters)
        if not isinstance(node, dict) or part not in node:
            raise ValueError(f"{shown(name)} has no {key!r} (no {part!r} there)")
        node = node[part]
    if isinstance(node, list) and filters:
        raise ValueError(f"{shown(name)}'s {key!r} is a list: name a key inside its records")
    return node


def _column(name: str, row: dict, key: str) -> object:
    if key not in row:
        raise ValueError(f"{shown(name)} has no column {key!r} (it has: {', '.join(row)})")
    return row[key]


def format_value(value: object, spec: str) -> str:
    """``value`` written by the format ``spec`` (module docstring); a CSV cell is a number
    when it reads as one."""
    if not spec:
        return str(value)
    pair = STORED_INTERVAL.match(value) if isinstance(value, str) else None
    if pair:  # a CSV cell holding an interval, "[low, high]": each end formatted
        return f"[{format_value(pair['low'], spec)}, {format_value(pair['high'], spec)}]"
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError as exc:
            raise ValueError(f"{value!r} is not a number: drop the format {spec!r}") from exc
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{value!r} is not a number: drop the format {spec!r}")
    if re.search(rf"\d{{{MAX_FORMAT_DIGITS + 1},}}", spec):
        raise ValueError(f"the format {spec!r} asks for a width or precision of 100 or more: "
                         "name a figure's, such as '.2f'")
    if spec.endswith("d") or spec == ",":
        if not float(value).is_integer():
            raise ValueError(f"{value!r} is not a whole number: use a format such as ',.0f'")
        value = int(value)
    try:
        text = format(value, spec)
    except ValueError as exc:
        raise ValueError(f"{spec!r} is not a format for {value!r}: {exc}") from exc
    return text[:-1] + " %" if spec.endswith("%") else text


def resolve(results: Results, spec: str) -> tuple[str, str]:
    """The text the value marker ``spec`` stands for, and the file it reads."""
    try:
        tokens = shlex.split(spec)
    except ValueError as exc:
        raise ValueError(f"the marker's spec {spec!r} does not parse: {exc}") from exc
    name, rest = (tokens[0], tokens[1:]) if tokens else ("", [])
    filters = {}
    while rest and "=" in rest[0]:
        key, _, value = rest.pop(0).partition("=")
        filters[key] = value
    if not rest:
        raise ValueError(f"the marker {spec!r} names no field: FILE [COLUMN=VALUE ...] FIELD [FORMAT]")
    if len(rest) > 2:
        raise ValueError(f"the marker {spec!r} wants one field and at most one format after "
                         "its filters: FILE [COLUMN=VALUE ...] FIELD [FORMAT]")
    field, fmt = rest[0], (rest[1] if len(rest) == 2 else "")
    doc = results.read(name)
    if field == COUNT:
        return format_value(len(_records(name, doc, filters)), fmt or "d"), name
    interval = INTERVAL.match(field)
    if interval:
        value, low, high = (format_value(_field(name, doc, filters, interval[k].strip()), fmt)
                            for k in ("value", "low", "high"))
        return f"{value} [{low}, {high}]", name
    return format_value(_field(name, doc, filters, field), fmt), name


def markdown_table(text: str, name: str, table: int = 1, after: str | None = None) -> str:
    """The ``table``-th markdown table of ``text`` (1-based), counted from the first line
    holding ``after`` when given."""
    lines = text.splitlines()
    start = 0
    if after is not None:
        start = next((i for i, line in enumerate(lines) if after in line), -1)
        if start < 0:
            raise ValueError(f"{shown(name)} has no line holding {after!r}")
    tables, current = [], []
    for line in lines[start:] + [""]:
        if line.lstrip().startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    if not 1 <= table <= len(tables):
        raise ValueError(f"{shown(name)} has {len(tables)} tables"
                         f"{f' after {after!r}' if after else ''}, not a table {table}")
    return "\n".join(tables[table - 1])


def include(results: Results, spec: str) -> tuple[str, str]:
    """The text the block marker ``spec`` stands for, and the file it reads."""
    try:
        tokens = shlex.split(spec)
    except ValueError as exc:
        raise ValueError(f"the marker's spec {spec!r} does not parse: {exc}") from exc
    if not tokens:
        raise ValueError("an include marker names no file: <!--include FILE [table=N] [after=TEXT]-->")
    name, options = tokens[0], {}
    for token in tokens[1:]:
        key, sep, value = token.partition("=")
        if not sep or key not in ("table", "after"):
            raise ValueError(f"the include marker's {token!r} is not table=N or after=TEXT")
        options[key] = value
    text = results.read(name)
    if not isinstance(text, str) or not name.endswith(".md"):
        raise ValueError(f"{shown(name)} is not a markdown file: include a table of a .md file")
    try:
        table = int(options.get("table", "1"))
    except ValueError as exc:
        raise ValueError(f"table={options['table']!r} is not a number: table=1 is the first") from exc
    return markdown_table(text, name, table, options.get("after")), name


def _code_spans(line: str) -> list[tuple[int, int]]:
    """The spans of ``line`` inside code spans (markers there are examples)."""
    return [m.span() for m in CODE_SPAN.finditer(line)]


def _indented_code(lines: list[str], i: int) -> bool:
    """Whether ``lines[i]`` is an indented code block's line (4 spaces or a tab, after a blank
    line or another such line, not a list item's continuation: the pages indent those by 2)."""
    line = lines[i]
    if not (line.startswith("    ") or line.startswith("\t")) or not line.strip():
        return False
    j = i - 1
    while j >= 0 and (lines[j].startswith("    ") or lines[j].startswith("\t")) and lines[j].strip():
        j -= 1
    return j < 0 or not lines[j].strip()


def scan(page: Path, results: Results) -> tuple[list[Figure], str]:
    """Every marked figure of ``page`` and the page's text with each rewritten from the
    results. ValueError names the page's line for a marker that cannot be read."""
    lines = page.read_text(encoding="utf-8").split("\n")
    figures, out, fence, i = [], [], None, 0
    where = page.name
    while i < len(lines):
        line = lines[i]
        opens = FENCE.match(line)
        if fence is None and opens:
            fence = opens.group(1)  # closed only by the same character, at least as many
        elif fence is not None and opens and opens.group(1)[0] == fence[0] \
                and len(opens.group(1)) >= len(fence) and not line.strip().strip(fence[0]):
            fence, opens = None, True
        if fence is not None or opens or _indented_code(lines, i):
            out.append(line)
            i += 1
            continue
        begin = BLOCK_BEGIN.match(line)
        if begin:
            end = next((j for j in range(i + 1, len(lines))
                        if lines[j].strip() == BLOCK_END or BLOCK_BEGIN.match(lines[j])), None)
            if end is None or lines[end].strip() != BLOCK_END:  # never the next block's end
                raise ValueError(f"{where}:{i + 1}: the include marker has no {BLOCK_END} after it "
                                 "before the next include marker: close it")
            try:
                value, source = include(results, begin["spec"])
            except ValueError as exc:
                raise ValueError(f"{where}:{i + 1}: {exc}") from None
            held = "\n".join(lines[i + 1:end]).strip("\n")
            figures.append(Figure(page, i + 1, held, value, source))
            out += [line, "", value, "", lines[end]]
            i = end + 1
            continue
        code = _code_spans(line)
        if LINE_START.match(line):
            raise ValueError(f"{where}:{i + 1}: a marker starts the line, which Markdown reads as "
                             "an HTML block that ends the paragraph: move a word before it")
        pieces, last = [], 0
        starts = {m.start() for m in INLINE.finditer(line)}
        for at in (k for k in range(len(line)) if line.startswith(INLINE_OPEN, k)):
            if at not in starts and not any(a <= at < b for a, b in code):
                raise ValueError(f"{where}:{i + 1}: a value marker has no <!--/fig--> after it on "
                                 "its line (a marker and its figure stay on one line): close it")
        for m in INLINE.finditer(line):
            if any(a <= m.start() < b for a, b in code):
                continue
            try:
                value, source = resolve(results, m["spec"])
            except ValueError as exc:
                raise ValueError(f"{where}:{i + 1}: {exc}") from None
            figures.append(Figure(page, i + 1, m["text"], value, source))
            pieces += [line[last:m.start("text")], value]
            last = m.end("text")
        out.append("".join(pieces) + line[last:])
        i += 1
    return figures, "\n".join(out)


def default_pages(root: Path) -> list[Path]:
    """README.md and every page of docs/."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def stale(pages: list[Path], results_dir: Path) -> list[Figure]:
    """The marked figures of ``pages`` whose text differs from the results."""
    results = Results(results_dir)
    return [f for page in pages for f in scan(page, results)[0] if f.text != f.value]


def refresh(pages: list[Path], results_dir: Path) -> dict[Path, int]:
    """Rewrite every marked figure of ``pages`` from the results (each page written
    atomically, and only when it changes); the number of figures changed per page. Every
    page is read before any is written, so a bad marker leaves every page as it was."""
    results = Results(results_dir)
    scanned = [(page, *scan(page, results)) for page in pages]
    changed = {}
    for page, figures, text in scanned:
        n = sum(f.text != f.value for f in figures)
        if n:
            atomic_write(page, text)
        changed[page] = n
    return changed
