"""Self-contained HTML pages (jinja2): ``report.html`` in each results folder and
``results/index.html``, which ranks the controllers across every results folder.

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

import numpy as np
from jinja2 import Environment, select_autoescape
from scipy import stats

from pipealign.benchmarks.analysis.summary import cell, replicates_of_one_scenario, table_columns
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
<p class="note">{{ note }}</p>
{% for variant, rows in variants %}
{% if variants | length > 1 %}<h2>{{ variant }}</h2>{% endif %}
<table class="summary"><tr>{% for _, h in columns %}<th>{{ h }}</th>{% endfor %}</tr>
{% for r in rows %}<tr data-controller="{{ r.controller }}">{% for c in r.cells %}<td>{{ c }}</td>{% endfor %}</tr>
{% endfor %}</table>
{% endfor %}
<h2>Across variants</h2>
<p class="note">IQM of the normalized score (time-optimal bound / settling time, 0 when
censored) with its stratified 95 % interval, and the probability of improvement over the
baseline{% if baseline %} ({{ baseline }}){% endif %}.</p>
<table class="aggregate"><tr><th>controller</th><th>episodes</th><th>score IQM</th>
<th>95 % CI</th><th>P(better than baseline)</th><th>95 % CI</th></tr>
{% for a in aggregate %}<tr data-controller="{{ a.controller }}"><td>{{ a.controller }}</td>
<td>{{ a.episodes }}</td><td>{{ a.score }}</td><td>{{ a.score_ci }}</td><td>{{ a.poi }}</td>
<td>{{ a.poi_ci }}</td></tr>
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
<h1>pipealign: controllers across the shipped benchmarks</h1>
<p class="note">Each cell: the IQM of the normalized score (time-optimal bound / settling time,
0 when censored) with its 95 % interval, and the controller's rank among the N ranked in that
benchmark ("#r/N", 1 best, ties sharing their mean rank; oracles, which read the ground truth,
are shown but not ranked). The benchmarks field different controllers, so a mean rank compares
like with like only over the same benchmarks: rows are ordered by how many benchmarks a
controller ran in, then by its mean rank over them.</p>
<table class="ranking"><tr><th>controller</th><th>mean rank</th>
{% for name in names %}<th><a href="{{ name }}/report.html">{{ name }}</a></th>{% endfor %}</tr>
{% for c in controllers %}<tr data-controller="{{ c.name }}"><td>{{ c.name }}</td><td>{{ c.mean_rank }}</td>
{% for cell in c.cells %}<td>{{ cell }}</td>{% endfor %}</tr>
{% endfor %}</table>
<ul>{% for name in names %}<li><a href="{{ name }}/report.html">{{ name }}</a></li>{% endfor %}</ul>
</body></html>
""")


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def _f(v, digits=3) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.{digits}f}"


def write_report(out: Path, cfg, summary: list[dict], aggregate: list[dict], record: dict,
                 note: str) -> None:
    replicates = replicates_of_one_scenario(cfg)
    columns = table_columns(replicates)
    variants = []
    for variant in dict.fromkeys(r["variant"] for r in summary):
        rows = [{"controller": r["controller"], "cells": [cell(k, r.get(k, "")) for k, _ in columns]}
                for r in summary if r["variant"] == variant]
        variants.append((variant, rows))
    agg = [{"controller": a["controller"], "episodes": a["episodes"], "score": _f(a["score_iqm"]),
            "score_ci": f"[{_f(a['score_ci_low'])}, {_f(a['score_ci_high'])}]",
            "poi": _f(a["poi_vs_baseline"]),
            "poi_ci": f"[{_f(a['poi_ci_low'])}, {_f(a['poi_ci_high'])}]"} for a in aggregate]
    images = [(p.stem, _data_uri(p)) for p in sorted(out.glob("*.png"))]
    keys = ("git_commit", "git_dirty", "command_line", "config_hash", "scenario_hash", "python",
            "machine", "cpus", "versions")
    prov = [(k, json.dumps(record.get(k)) if isinstance(record.get(k), dict | list)
             else str(record.get(k))) for k in keys]
    html = _REPORT.render(name=cfg.name, note=note.strip(), variants=variants, columns=columns,
                          aggregate=agg, baseline=cfg.run.baseline,
                          images=images, provenance=prov, style=_STYLE, script=_SCRIPT,
                          config=json.dumps(record["config"], indent=1))
    atomic_write(out / "report.html", html)


def write_index(results: Path) -> Path | None:
    """``results/index.html`` from every ``results/<name>/aggregate.csv``; None when none."""
    folders = sorted(p.parent for p in results.glob("*/aggregate.csv"))
    if not folders:
        return None
    table = {}
    for f in folders:
        with open(f / "aggregate.csv") as fh:
            table[f.name] = {r["controller"]: r for r in csv.DictReader(fh)}
    names = list(table)
    ranks: dict[str, dict[str, float]] = {}
    for name, rows in table.items():  # oracles read the truth: shown, not ranked
        ranked = [c for c in rows if not c.endswith("_oracle")]
        score = np.array([float(rows[c]["score_iqm"]) for c in ranked])
        # Ties share their mean rank; an undefined score ranks last.
        r = stats.rankdata(np.where(np.isnan(score), -np.inf, -score), method="average")
        ranks[name] = {c: float(x) for c, x in zip(ranked, r, strict=True)}
    controllers = []
    for c in dict.fromkeys(c for rows in table.values() for c in rows):
        cells, mine = [], []
        for name in names:
            r = table[name].get(c)
            if r is None:
                cells.append("")
                continue
            rank = ranks[name].get(c)
            field = len(ranks[name])
            if rank is not None:
                mine.append(rank)
            cells.append(f"{float(r['score_iqm']):.3f} [{float(r['score_ci_low']):.3f}, "
                         f"{float(r['score_ci_high']):.3f}]"
                         + (f" #{rank:g}/{field}" if rank is not None else " (oracle)"))
        mean = sum(mine) / len(mine) if mine else math.inf
        controllers.append({"name": c, "mean_rank": f"{mean:.2f} (over {len(mine)})" if mine else "-",
                            "cells": cells, "_key": (-len(mine), mean)})
    controllers.sort(key=lambda c: c["_key"])
    path = results / "index.html"
    atomic_write(path, _INDEX.render(names=names, controllers=controllers, style=_STYLE,
                                     script=_SCRIPT))
    return path
