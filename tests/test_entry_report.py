"""An evaluated entry's report.html is the comparison (html_report.entry_section): the merged
leaderboard with the entry's column marked among the committed entries, its verdict against
each of them per task with the direction, its per-task scores and its worst episodes; and a
report whose scenarios are noise replicates of one scenario prints no interval for P(better)."""

import csv
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from pipealign.benchmarks.jobs import evaluate as E
from pipealign.benchmarks.reports import html_report as H
from pipealign.benchmarks.spec.config import BenchConfig

ROOT = Path(__file__).resolve().parents[1]
LEADLAG = f"{ROOT}/examples/leadlag_controller.py:LeadLag"

@pytest.fixture(scope="module")
def entry(tiny_suite):
    """The tiny suite's committed folder and a controller of its own evaluated on one scenario."""
    root = tiny_suite
    ev = E.evaluate(LEADLAG, root / "tinysuite.yaml", root / "leadlag", results=root / "committed",
                    store=root / "store", scenarios=1)
    return ev.folder


class _Tables(HTMLParser):
    """Each table of a page by its class: rows of (cell tag, its attributes, its text)."""

    def __init__(self):
        super().__init__()
        self.tables, self._table, self._cell = {}, None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self._table = self.tables.setdefault(attrs.get("class", ""), [])
        elif tag == "tr" and self._table is not None:
            self._table.append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = [tag, attrs, ""]
            self._table[-1].append(self._cell)

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None
        elif tag in ("td", "th"):
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[2] += data


def _page(folder: Path) -> tuple[str, dict]:
    text = (folder / "report.html").read_text()
    parser = _Tables()
    parser.feed(text)
    return text, parser.tables


def test_the_entry_report_opens_with_the_merged_leaderboard_its_column_marked(entry):
    text, tables = _page(entry)
    head = [(attrs.get("data-controller"), attrs.get("class")) for _, attrs, _ in tables["leaderboard"][0]]
    assert ("mpc", None) in head and ("pid_pbvs", None) in head  # the committed entries
    assert ("leadlag", "entry") in head  # the entry among them, marked
    assert text.index("Merged leaderboard") < text.index("against each committed entry") \
        < text.index("own tables")  # the comparison first, the entry's own tables after
    # Every score cell of the entry's column is marked, and no committed one.
    col = [i for i, (c, _) in enumerate(head) if c == "leadlag"][0]
    body = [r for r in tables["leaderboard"][1:] if len(r) == len(head)]
    assert body and all("entry" in r[col][1].get("class", "") for r in body)
    assert not any("entry" in c[1].get("class", "") for r in body for i, c in enumerate(r) if i != col)


def test_the_entry_report_gives_its_verdict_and_direction_against_each_committed_entry(entry):
    _, tables = _page(entry)
    rows = tables["verdicts"]
    others = [attrs["data-controller"] for tag, attrs, _ in rows[0] if tag == "th" and attrs]
    assert others == [c for c in ("mpc", "pid_pbvs") if c in others] and len(others) == 2
    shown = {(r[0][2], o): c[2].split()[0] for r in rows[1:] if r[0][2] in ("nominal", "laggy")
             for o, c in zip(others, r[1:], strict=True)}
    want = {}
    for d in csv.DictReader((entry / "merged_discrimination.csv").open()):
        if "leadlag" not in (d["controller_a"], d["controller_b"]):
            continue
        other = d["controller_a"] if d["controller_b"] == "leadlag" else d["controller_b"]
        mine = float(d["iqm_difference"]) * (1 if d["controller_a"] == "leadlag" else -1)
        want[(d["task"], other)] = (("better" if mine > 0 else "worse") if d["verdict"] == "different"
                                    else d["verdict"])
    assert shown == want and len(want) == 4  # two tasks x two committed entries
    scores = {r[0][2]: r[1][2] for r in tables["entry-scores"][1:]}
    board = {r["task"]: f"{float(r['score']):.3f}" for r in
             csv.DictReader((entry / "merged_leaderboard.csv").open()) if r["controller"] == "leadlag"}
    assert scores == {t: board[t] for t in ("nominal", "laggy")}
    assert len(tables["worst"]) == 1 + 2  # its two episodes, worst first
    assert 'alt="failure_leadlag"' in (entry / "report.html").read_text()


@pytest.mark.parametrize("a, b, diff, verdict, want", [
    ("leadlag", "mpc", 0.3, "different", "better"), ("mpc", "leadlag", 0.3, "different", "worse"),
    ("mpc", "leadlag", -0.3, "different", "better"), ("mpc", "leadlag", 0.01, "equivalent", "equivalent"),
])
def test_a_pairs_verdict_is_read_from_the_entrys_side(a, b, diff, verdict, want):
    d = {"controller_a": a, "controller_b": b, "iqm_difference": str(diff),
         "ci_low": str(diff - 0.1), "ci_high": str(diff + 0.1), "verdict": verdict}
    word, size = H.pair_verdict(d, "leadlag")
    assert word == want
    sign = 1 if a == "leadlag" else -1
    assert size.startswith(f"{sign * diff:+.2f}")
    lo, hi = sorted((sign * (diff - 0.1), sign * (diff + 0.1)))
    assert size.endswith(f"[{lo:+.2f}, {hi:+.2f}]")


def _aggregate_page(tmp_path: Path, kind: str) -> str:
    cfg = BenchConfig.model_validate({
        "name": "replicates", "env": {"preset": "lunette", "resolution": 640, "sensing": "fast"},
        "scenarios": {"kind": kind, "n": 3}, "controllers": [{"name": "pid_pbvs"}, {"name": "mpc"}],
        "run": {"baseline": "pid_pbvs"}})
    agg = [{"controller": c, "episodes": 3, "score_iqm": 0.9, "score_ci_low": 0.89,
            "score_ci_high": 0.91, "poi_vs_baseline": p, "poi_ci_low": p, "poi_ci_high": p}
           for c, p in (("mpc", 1.0), ("pid_pbvs", float("nan")))]
    H.write_report(tmp_path, cfg, [], agg, {"config": cfg.record()}, "")
    text = (tmp_path / "report.html").read_text()
    start = text.index('<table class="aggregate">')
    return text[start:text.index("</table>", start)]


def test_replicates_of_one_scenario_print_no_interval_for_p_better(tmp_path):
    table = _aggregate_page(tmp_path, "paper")
    assert "[1.000, 1.000]" not in table and "within-scenario spread" in table
    assert "95 % CI" not in table and re.search(r"<td>1\.000</td>\s*</tr>", table)
    # Scenarios drawn at random: the interval is printed, as a 95 % one.
    table = _aggregate_page(tmp_path, "random")
    assert "[1.000, 1.000]" in table and "95 % CI" in table


def test_an_entry_rebuilt_from_its_episodes_keeps_its_comparison(entry, tmp_path, capsys):
    """``pipealign report ENTRY --from-episodes --out COPY`` rebuilds the entry's own tables, and
    its page still opens with the merged leaderboard (the merged tables travel with it)."""
    from pipealign.cli import main

    copy = tmp_path / "copy"
    assert main(["report", str(entry), "--from-episodes", "--out", str(copy)]) == 0
    capsys.readouterr()
    assert (copy / "merged_leaderboard.md").read_bytes() == (entry / "merged_leaderboard.md").read_bytes()
    text, tables = _page(copy)
    assert "Merged leaderboard" in text and text.index("Merged leaderboard") < text.index("own tables")
    assert ("leadlag", "entry") in [(a.get("data-controller"), a.get("class"))
                                    for _, a, _ in tables["leaderboard"][0]]
