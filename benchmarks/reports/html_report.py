"""Self-contained HTML pages (jinja2): ``report.html`` in each results folder and
``results/index.html``, which leads with the task suite's leaderboard and lists the other
shipped benchmarks with what each is for.

A suite's report leads with its leaderboard: tasks x entries, each cell the task's IQM with its
interval, coloured by score, with the task's purpose under its name and its pairs practically
different, equivalent and undecided; then the aggregate's intervals, the per-task score
distributions and the practically different pairs; the per-task detail tables follow, folded.

A report holds the summary tables, the aggregate, every plot of its folder (embedded as data
URIs: the page needs no network and no other file), the config and the provenance. On load a
small script marks ``<body>`` with how many images loaded and how many did not, which the
browser test reads (``tests/test_report_browser.py``).
"""

from __future__ import annotations

import base64
import csv
import json
import math
from pathlib import Path

from jinja2 import Environment, select_autoescape
from markupsafe import escape

from pipealign.benchmarks.analysis.summary import cell, replicates_of_one_scenario, table_columns
from pipealign.benchmarks.analysis.verdicts import at_ceiling
from pipealign.envs.files import atomic_write

_ENV = Environment(autoescape=select_autoescape(default=True), trim_blocks=True, lstrip_blocks=True)

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 0.8em 0 1.6em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.8em; }
.note { color: #555; max-width: 60em; }
.purpose { display: block; color: #666; font-size: 0.8em; }
table.leaderboard td:first-child { min-width: 18em; max-width: 26em; }
table.leaderboard { font-size: 0.8em; }
td.score { text-align: center; white-space: nowrap; }
table.benchmarks td:nth-child(2) { text-align: left; }
tr.aggregate td { font-weight: bold; }
details { margin: 0.4em 0; } summary { cursor: pointer; font-weight: 600; }
th.entry, td.entry { outline: 3px solid #1a5fb4; outline-offset: -3px; font-weight: bold; }
td.verdict-better { background: #d6f5d6; } td.verdict-worse { background: #f8d7d7; }
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images', String(imgs.length));
  document.body.setAttribute('data-images-loaded', String(ok));
});
"""

_REPORT = _ENV.from_string("""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{{ name }}: pipealign report</title>
<style>{{ style }}</style><script>{{ script | safe }}</script></head>
<body data-report="{{ name }}">
<h1>{{ name }}</h1>
{% if entry %}
<p class="note" data-entry="{{ entry.label }}"><b>{{ entry.label }}</b>, evaluated on this suite's frozen
split ({{ entry.episodes }} episodes), beside its committed entries, which were read, never rerun:
it ranks {{ entry.rank }} by aggregate score. Its column is marked in the merged leaderboard.</p>
<h2>Merged leaderboard</h2>
{% elif board %}
<h2>Leaderboard</h2>
{% endif %}
{% if board %}
<p class="note">{{ board.note }}</p>
{{ board.table | safe }}
<h2>Practically different pairs</h2>
<p class="note">Per task, the pairs whose paired score difference is significant (Holm) and
whose interval lies beyond the task's practical difference ("A &gt; B": A scores higher), and
how many pairs are equivalent (interval within it) or undecided.</p>
<table class="pairs"><tr><th>task</th><th>practically different</th><th>equivalent</th><th>undecided</th></tr>
{% for p in board.pairs %}<tr><td>{{ p.task }}</td><td>{{ p.different }}</td><td>{{ p.equivalent }}</td><td>{{ p.undecided }}</td></tr>
{% endfor %}</table>
{% endif %}
{% if entry %}
<h2>{{ entry.label }} against each committed entry</h2>
<p class="note">Per task, the pair's verdict seen from {{ entry.label }}: better or worse where
practically different (significant, Holm within the entry's pairs of the task, and beyond the
task's practical difference), else equivalent (interval within it) or undecided; then the IQM
score difference, {{ entry.label }} minus the committed entry, with its interval at the
Holm-adjusted level that decided the pair (merged_discrimination.csv: ci_level).</p>
<table class="verdicts"><tr><th>task</th>{% for c in entry.others %}<th data-controller="{{ c }}">{{ c }}</th>{% endfor %}</tr>
{% for v in entry.verdicts %}<tr data-task="{{ v.task }}"><td>{{ v.task }}</td>{% for word, size in v.cells %}<td class="verdict-{{ word }}">{{ word }} {{ size }}</td>{% endfor %}</tr>
{% endfor %}<tr class="aggregate"><td>tasks better / worse / equivalent / undecided</td>{% for c, t in entry.tally %}<td>{{ t.better }} / {{ t.worse }} / {{ t.equivalent }} / {{ t.undecided }}</td>{% endfor %}</tr>
</table>
<h2>{{ entry.label }} per task</h2>
<table class="entry-scores"><tr><th>task</th><th>score IQM</th><th>95 % CI</th><th>success</th><th>rank</th></tr>
{% for r in entry.scores %}<tr data-task="{{ r.task }}"><td>{{ r.task }}</td><td>{{ r.score }}</td><td>{{ r.ci }}</td><td>{{ r.success }}</td><td>{{ r.rank }}</td></tr>
{% endfor %}</table>
<h2>{{ entry.label }}'s worst episodes</h2>
<table class="worst"><tr><th>task</th><th>scenario</th><th>training seed</th><th>score</th><th>settled</th><th>failure</th></tr>
{% for r in entry.worst %}<tr><td>{{ r.task }}</td><td>{{ r.scenario }}</td><td>{{ r.seed }}</td><td>{{ r.score }}</td><td>{{ r.success }}</td><td>{{ r.failure }}</td></tr>
{% endfor %}</table>
{% for title, uri in entry.plots %}<figure><img src="{{ uri }}" alt="{{ title }}"><figcaption>{{ title }}</figcaption></figure>
{% endfor %}
<h2>{{ entry.label }}'s own tables</h2>
{% endif %}
<p class="note">{{ note }}</p>
{% for variant, purpose, rows, cols in variants %}
{% if board %}<details><summary>{{ variant }}{% if purpose %}: {{ purpose }}{% endif %}</summary>
{% elif variants | length > 1 %}<h2>{{ variant }}</h2>{% endif %}
<table class="summary"><tr>{% for _, h in cols %}<th>{{ h }}</th>{% endfor %}</tr>
{% for r in rows %}<tr data-controller="{{ r.controller }}">{% for c in r.cells %}<td>{{ c }}</td>{% endfor %}</tr>
{% endfor %}</table>
{% if board %}</details>{% endif %}
{% endfor %}
<h2>Across variants</h2>
<p class="note">The mean over the scored variants of each one's IQM normalized score
(time-optimal bound / settling time, 0 when censored; a tracking task's share of the
disturbance rejected), with its {{ "within-scenario spread" if replicates else "95 % interval" }},
and the probability of improvement over the
baseline{% if baseline %} ({{ baseline }}){% endif %}{% if replicates %}: here over paired
noise replicates of the one scenario, so it is printed without an interval and, like the tables
above, says nothing about other scenarios{% endif %}.</p>
<table class="aggregate"><tr><th>controller</th><th>episodes</th><th>score IQM</th>
<th>{{ "within-scenario spread" if replicates else "95 % CI" }}</th><th>P(better than baseline)</th>
{% if not replicates %}<th>95 % CI</th>{% endif %}</tr>
{% for a in aggregate %}<tr data-controller="{{ a.controller }}"><td>{{ a.controller }}</td>
<td>{{ a.episodes }}</td><td>{{ a.score }}</td><td>{{ a.score_ci }}</td><td>{{ a.poi }}</td>
{% if not replicates %}<td>{{ a.poi_ci }}</td>{% endif %}</tr>
{% endfor %}</table>
<h2>Plots</h2>
{% for title, uri in images %}<figure><img src="{{ uri }}" alt="{{ title }}"><figcaption>{{ title }}</figcaption></figure>
{% endfor %}
<h2>Provenance</h2>
<table class="provenance">{% for k, v in provenance %}<tr><th>{{ k }}</th><td>{{ v }}</td></tr>{% endfor %}</table>
<h2>Config</h2>
<pre>{{ config }}</pre>
</body></html>
""")

_INDEX = _ENV.from_string("""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>pipealign results</title>
<style>{{ style }}</style><script>{{ script | safe }}</script></head>
<body data-report="index">
<h1>pipealign: the shipped benchmarks</h1>
{% if board %}
<h2><a href="{{ board.name }}/report.html">Leaderboard: the task suite</a></h2>
<p class="note">{{ board.note }}</p>
{{ board.table | safe }}
{% endif %}
<h2>The other benchmarks</h2>
<p class="note">Each answers its own question, so their scores are not ranked across them: the
best entry is the one with the highest aggregate score (the mean of its variants' IQM
normalized scores) in that benchmark.</p>
<table class="benchmarks"><tr><th>benchmark</th><th>what it is for</th><th>entries</th><th>best entry (score, 95 % CI)</th></tr>
{% for b in benchmarks %}<tr data-benchmark="{{ b.name }}"><td><a href="{{ b.name }}/report.html">{{ b.name }}</a></td>
<td>{{ b.purpose }}</td><td>{{ b.entries }}</td><td>{{ b.best }}</td></tr>
{% endfor %}</table>
{% if others %}<h2>Other runs in this folder</h2>
<p class="note">The smoke test and folders with no shipped config of their name (a user's runs):
listed, not ranked.</p>
<ul>{% for name in others %}<li><a href="{{ name }}/report.html">{{ name }}</a></li>{% endfor %}</ul>{% endif %}
</body></html>
""")



def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def _f(v, digits=3) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.{digits}f}"


TRACKING_HIDDEN = ("success_rate", "settling", "recovery", "oracle_ratio", "vs_baseline")


def _columns(replicates: bool, tracking: bool) -> list[tuple[str, str]]:
    """A variant's table columns; a tracking task never settles by design, so it shows its
    tracking error instead of settling columns that would read 'not settled' and inf."""
    cols = table_columns(replicates)
    if not tracking:
        return cols
    keep = [(k, h) for k, h in cols if not k.startswith(TRACKING_HIDDEN)]
    return keep[:1] + [("tracking_rms_median_mm", "tracking RMS mm")] + keep[1:]


def _colour(score: float) -> str:
    """A cell's background: red (0) through yellow to green (1)."""
    if not math.isfinite(score):
        return "#eeeeee"
    return f"hsl({120 * min(max(score, 0.0), 1.0):.0f}, 60%, 82%)"


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def suite_board(folder: Path, cfg_record: dict, prefix: str = "", highlight: str | None = None
                ) -> dict | None:
    """The leaderboard of a suite's folder as an HTML table, from its leaderboard.csv and
    discrimination.csv (``prefix`` ``merged_``: an entry folder's merged tables), the column of
    ``highlight`` marked; None when the folder holds no suite."""
    if not (folder / f"{prefix}leaderboard.csv").is_file():
        return None
    board = _read_csv(folder / f"{prefix}leaderboard.csv")
    path = folder / f"{prefix}discrimination.csv"
    disc = _read_csv(path) if path.is_file() else []
    variants = {v["label"]: v for v in cfg_record.get("variants", [])}
    agg = {r["controller"]: r for r in board  # "all": 0.1's; a "seed" row is one seed's aggregate
           if r["task"] in ("aggregate", "all") and r.get("role") != "seed"}
    entries = sorted(agg, key=lambda c: -float(agg[c]["score"]))
    tasks = list(dict.fromkeys(r["task"] for r in board if r["task"] not in ("aggregate", "all")))
    if not entries or not tasks:
        return None
    cells = {(r["task"], r["controller"]): r for r in board}
    first = {r["task"]: r for r in reversed(board)}  # a row of each task: its role and ceiling
    counts = {t: {v: sum(1 for d in disc if d["task"] == t and d.get("verdict") == v)
                  for v in ("different", "equivalent", "undecided")} for t in tasks}

    def score_cell(r: dict | None) -> str:
        if r is None:
            return "<td>-</td>"
        s = float(r["score"])
        share = r.get("success_share") or ""  # success beside the score (none on an aggregate)
        success = f" · {float(share):.0%}".replace("%", " %") if share not in ("", "nan") else ""
        mark = " entry" if r["controller"] == highlight else ""
        return (f'<td class="score{mark}" style="background:{_colour(s)}">{s:.2f} '
                f'[{float(r["score_ci_low"]):.2f}, {float(r["score_ci_high"]):.2f}]{success}</td>')

    def head(c: str) -> str:
        return (f'<th class="entry" data-controller="{escape(c)}">{escape(c)} (this entry)</th>'
                if c == highlight else f'<th data-controller="{escape(c)}">{escape(c)}</th>')

    rows = ['<table class="leaderboard"><tr><th>task</th>'
            + "".join(head(c) for c in entries)
            + "<th>different</th><th>equivalent</th><th>undecided</th><th>ceiling</th></tr>"]
    for role in ("scored", "diagnostic"):
        mine = [t for t in tasks if (first[t].get("role") or "scored") == role]
        if role == "diagnostic" and mine:
            rows.append(f'<tr><th colspan="{len(entries) + 5}">diagnostics: decided by construction '
                        "for some entries, in no aggregate</th></tr>")
        for t in mine:
            purpose = (variants.get(t) or {}).get("purpose") or ""
            gap = first[t].get("ceiling_periods") or ""
            ceiling = "yes" if gap not in ("", "nan") and at_ceiling(float(gap)) else "-"
            rows.append(f'<tr data-task="{t}"><td>{t}<span class="purpose">{purpose}</span></td>'
                        + "".join(score_cell(cells.get((t, c))) for c in entries)
                        + "".join(f"<td>{counts[t][v]}</td>" for v in ("different", "equivalent", "undecided"))
                        + f"<td>{ceiling}</td></tr>")
        if role == "scored":
            rows.append('<tr class="aggregate"><td>aggregate (scored tasks)</td>'
                        + "".join(score_cell(agg[c]) for c in entries) + "<td></td>" * 4 + "</tr>")
    rows.append("</table>")
    pairs = []
    for t in tasks:
        diff = []
        for d in disc:
            if d["task"] == t and d.get("verdict") == "different":
                a, b = d["controller_a"], d["controller_b"]
                delta = d.get("iqm_difference", d.get("median_difference"))  # an older table's column
                diff.append(f"{a} > {b}" if float(delta) > 0 else f"{b} > {a}")
        pairs.append({"task": t, "different": ", ".join(diff) or "none", **{
            k: counts[t][k] for k in ("equivalent", "undecided")}})
    note = ("Each cell: the task's IQM score with its 95 % interval, red (0) to green (1), then "
            "its success rate (settled share; completed share on a tracking task); the "
            "aggregate is the mean over the scored tasks. 'different', 'equivalent', 'undecided': "
            "the task's pairs of entries against its practical difference; 'ceiling': the best "
            "entry settles within two control periods of the time-optimal bound (leaderboard.md "
            "says how each is counted).")
    return {"name": folder.name, "table": "".join(rows), "pairs": pairs, "note": note,
            "entries": entries, "aggregate": agg, "cells": cells, "tasks": tasks, "disc": disc}


def _num(v: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def pair_verdict(d: dict, label: str) -> tuple[str, str]:
    """A pair's verdict seen from ``label`` (a side of it): the word, with the direction where
    it is different, and its IQM difference with the interval, ``label`` minus the other."""
    sign = 1.0 if d["controller_a"] == label else -1.0  # the table's difference is a - b
    delta = sign * _num(d.get("iqm_difference", d.get("median_difference")))
    lo, hi = sorted((sign * _num(d.get("ci_low")), sign * _num(d.get("ci_high"))))
    verdict = d.get("verdict") or "undecided"
    word = ("better" if delta > 0 else "worse") if verdict == "different" else verdict
    interval = f" [{_signed(lo)}, {_signed(hi)}]" if math.isfinite(lo) and math.isfinite(hi) else ""
    return word, f"{_signed(delta)}{interval}" if math.isfinite(delta) else "-"


def _signed(v: float) -> str:
    text = f"{v:+.2f}"
    return "+0.00" if text == "-0.00" else text  # a tie reads as one, whichever side it is seen from


WORST_SHOWN = 5  # an entry's worst episodes listed by name


def entry_section(out: Path, label: str, cfg_record: dict) -> dict | None:
    """What an entry folder of ``pipealign evaluate`` opens with, from its merged tables: the
    merged leaderboard with the entry's column marked, its rank, its verdict against each
    committed entry per task (better / worse when practically different, else equivalent or
    undecided, with the IQM difference, entry minus committed), its per-task scores and success
    rates with its rank on each task, and its worst episodes with the failure plots beside them.
    None when the folder holds no merged leaderboard."""
    board = suite_board(out, cfg_record, prefix="merged_", highlight=label)
    if board is None or label not in board["entries"]:
        return None
    others = [c for c in board["entries"] if c != label]
    disc = [d for d in board["disc"] if label in (d["controller_a"], d["controller_b"])]
    verdicts, tally = [], {c: dict.fromkeys(("better", "worse", "equivalent", "undecided"), 0)
                           for c in others}
    for t in board["tasks"]:
        cells = {}
        for d in (d for d in disc if d["task"] == t):
            other = d["controller_b"] if d["controller_a"] == label else d["controller_a"]
            word, size = pair_verdict(d, label)
            cells[other] = (word, size)
            if other in tally:
                tally[other][word] = tally[other].get(word, 0) + 1
        verdicts.append({"task": t, "cells": [cells.get(c, ("-", "")) for c in others]})
    scores = []
    for t in board["tasks"]:
        mine = board["cells"].get((t, label))
        if mine is None:
            continue
        ranked = sorted((_num(board["cells"][(t, c)]["score"]) for c in board["entries"]
                         if (t, c) in board["cells"]), reverse=True)
        score = _num(mine["score"])
        share = _num(mine.get("success_share"))
        scores.append({"task": t, "score": f"{score:.3f}", "ci": f"[{_num(mine['score_ci_low']):.3f}, "
                       f"{_num(mine['score_ci_high']):.3f}]",
                       "success": "-" if not math.isfinite(share) else f"{share:.0%}".replace("%", " %"),
                       "rank": f"{1 + sum(v > score for v in ranked)} of {len(ranked)}"})
    episodes = _read_csv(out / "episodes.csv") if (out / "episodes.csv").is_file() else []
    mine = [r for r in episodes if r.get("controller") == label]
    # Worst first: a crash, then a failure, then the lowest score (NaN as the lowest).
    mine.sort(key=lambda r: (r.get("failed") != "True", not r.get("failure"),
                             _num(r.get("score")) if math.isfinite(_num(r.get("score"))) else -1.0))
    worst = [{"task": r["variant"], "scenario": r["scenario"], "seed": r.get("training_seed", ""),
              "score": r.get("score", ""), "success": r.get("success", ""),
              "failure": "crashed" if r.get("failed") == "True" else (r.get("failure") or "-")}
             for r in mine[:WORST_SHOWN]]
    mine_score = _num(board["aggregate"][label]["score"])  # NaN (no episode on a task): last
    place = len(board["entries"]) if not math.isfinite(mine_score) else 1 + sum(
        _num(board["aggregate"][c]["score"]) > mine_score for c in others)
    return {"label": label, "board": board, "others": others, "verdicts": verdicts,
            "tally": [(c, tally[c]) for c in others], "scores": scores, "worst": worst,
            "episodes": len(mine), "rank": f"{place} of {len(board['entries'])}",
            "plots": [(p.stem, _data_uri(p)) for p in sorted(out.glob("failure_*.png"))]}


def write_report(out: Path, cfg, summary: list[dict], aggregate: list[dict], record: dict,
                 note: str, entry: str | None = None) -> None:
    """``report.html`` of a results folder. ``entry``: the label of the entry whose folder of
    ``pipealign evaluate`` this is; its page then opens with where it stands among the committed
    entries (:func:`entry_section`, from the folder's merged tables) instead of its own
    one-column leaderboard."""
    replicates = replicates_of_one_scenario(cfg)
    spec = {v.label: v for v in cfg.variants}
    variants = []
    present = dict.fromkeys(r["variant"] for r in summary)
    for variant in [*(v for v in spec if v in present), *(v for v in present if v not in spec)]:
        v = spec.get(variant)
        cols = _columns(replicates, v is not None and v.score == "tracking")
        rows = [{"controller": r["controller"], "cells": [cell(k, r.get(k, "")) for k, _ in cols]}
                for r in summary if r["variant"] == variant]
        variants.append((variant, v.purpose if v else None, rows, cols))
    agg = [{"controller": a["controller"], "episodes": a["episodes"], "score": _f(a["score_iqm"]),
            "score_ci": f"[{_f(a['score_ci_low'])}, {_f(a['score_ci_high'])}]",
            "poi": _f(a["poi_vs_baseline"]),
            "poi_ci": f"[{_f(a['poi_ci_low'])}, {_f(a['poi_ci_high'])}]"} for a in aggregate]
    section = entry_section(out, entry, record["config"]) if entry else None
    shown = {"failure_*.png"} if section else set()  # already beside the worst episodes
    images = [(p.stem, _data_uri(p)) for p in sorted(out.glob("*.png"))
              if not any(p.match(g) for g in shown)]
    keys = ("git_commit", "git_dirty", "command_line", "config_hash", "scenario_hash", "python",
            "machine", "cpus", "versions")
    prov = [(k, json.dumps(record.get(k)) if isinstance(record.get(k), dict | list)
             else str(record.get(k))) for k in keys]
    html = _REPORT.render(name=cfg.name, note=note.strip(), variants=variants, entry=section,
                          board=section["board"] if section else suite_board(out, record["config"]),
                          aggregate=agg, baseline=cfg.run.baseline, replicates=replicates,
                          images=images, provenance=prov, style=_STYLE, script=_SCRIPT,
                          config=json.dumps(record["config"], indent=1))
    atomic_write(out / "report.html", html)


def write_index(results: Path) -> Path | None:
    """``results/index.html``: the suite's leaderboard first, then every other folder whose name
    is a shipped config's (``configs/<name>.yaml`` beside ``results/``; the smoke test aside)
    with what it is for and its best entry; other folders (a user's runs) listed, not ranked.
    None when no folder holds an aggregate.csv."""
    from pipealign.benchmarks.spec.purpose import config_purpose

    folders = sorted(p.parent for p in results.glob("*/aggregate.csv"))
    if not folders:
        return None
    configs = results.resolve().parent / "configs"
    shipped = [f for f in folders if (configs / f"{f.name}.yaml").is_file() and f.name not in SMOKE]
    shipped.sort(key=lambda f: f.name != "suite")  # the suite leads; other leaderboards are listed
    board, benchmarks = None, []
    for f in shipped:
        record = json.loads((f / "run.json").read_text()) if (f / "run.json").is_file() else {}
        if board is None and (f / "leaderboard.csv").is_file():
            board = suite_board(f, record.get("config", {}))
            continue
        agg = [r for r in _read_csv(f / "aggregate.csv") if not r["controller"].endswith("_oracle")]
        best = max(agg, key=lambda r: float(r["score_iqm"]) if math.isfinite(float(r["score_iqm"]))
                   else -math.inf, default=None)
        benchmarks.append({
            "name": f.name, "purpose": config_purpose(configs / f"{f.name}.yaml"),
            "entries": len(agg),
            "best": "-" if best is None else (f"{best['controller']}: {float(best['score_iqm']):.3f} "
                                              f"[{float(best['score_ci_low']):.3f}, "
                                              f"{float(best['score_ci_high']):.3f}]")})
    others = [f.name for f in folders if f not in shipped]
    path = results / "index.html"
    atomic_write(path, _INDEX.render(board=board, benchmarks=benchmarks, others=others,
                                     style=_STYLE, script=_SCRIPT))
    return path


#: Results folders that are smoke tests, not benchmarks: the index lists them with a user's runs.
SMOKE = {"quick"}
