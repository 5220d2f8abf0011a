"""The figures the prose quotes from results/: markers rewritten from the committed files, a
check that finds every stale one, and a guard that no score is typed outside a marker."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pipealign.benchmarks.jobs import doc_figures as figs
from pipealign.cli import main

REPO = Path(__file__).resolve().parents[1]

AGGREGATE = """controller,variants,score_iqm,score_ci_low,score_ci_high,settled_share,diff_ci
mpc.tuned,14,0.796788,0.779847,0.812774,0.5,"[-0.340000, -0.300000]"
pid_pbvs,14,0.541,0.530,0.556,0.25,
"""
PAIRS = """task,controller_a,controller_b,verdict
nominal,a,b,different
nominal,a,c,undecided
heavy-pipe,a,b,different
"""
BOARD = """# suite: leaderboard

Each cell: words.

| task | a | b |
|---|---|---|
| nominal | 0.95 | 0.90 |

Worst cases:

| task | a | b |
|---|---|---|
| nominal | 0.89 | 0.80 |
"""


@pytest.fixture
def results(tmp_path) -> Path:
    d = tmp_path / "results"
    (d / "suite").mkdir(parents=True)
    (d / "suite" / "aggregate.csv").write_text(AGGREGATE)
    (d / "suite" / "discrimination.csv").write_text(PAIRS)
    (d / "suite" / "leaderboard.md").write_text(BOARD)
    (d / "suite" / "run.json").write_text('{"timing": {"wall_s": 2843.4}, '
                                          '"entries": [{"label": "a", "seeds": 5}]}')
    return d


def page(tmp_path, text: str) -> Path:
    p = tmp_path / "page.md"
    p.write_text(text)
    return p


def fig(spec: str, text: str = "?") -> str:
    return f"<!--fig {spec}-->{text}<!--/fig-->"


@pytest.mark.parametrize("spec, expected", [
    ("suite/aggregate.csv controller=mpc.tuned score_iqm .2f", "0.80"),
    ("suite/aggregate.csv controller=mpc.tuned score_iqm[score_ci_low,score_ci_high] .2f",
     "0.80 [0.78, 0.81]"),
    ("suite/aggregate.csv controller=pid_pbvs settled_share .0%", "25 %"),
    ("suite/aggregate.csv controller=pid_pbvs variants", "14"),
    ("suite/aggregate.csv controller=mpc.tuned diff_ci .2f", "[-0.34, -0.30]"),
    ("suite/aggregate.csv variants=14.0 #", "2"),
    ("suite/discrimination.csv task=nominal verdict=different #", "1"),
    ("suite/discrimination.csv task=vibration #", "0"),
    ("suite/run.json timing.wall_s ,.0f", "2,843"),
    ("suite/run.json label=a entries.seeds d", "5"),
    ("'suite/aggregate.csv' 'controller=mpc.tuned' score_iqm +.3f", "+0.797"),
])
def test_a_value_marker_reads_its_cell(results, spec, expected):
    assert figs.resolve(figs.Results(results), spec)[0] == expected


@pytest.mark.parametrize("spec, says", [
    ("suite/missing.csv controller=a score_iqm", "results/suite/missing.csv does not exist"),
    ("suite/aggregate.csv controller=nobody score_iqm", "0 rows of results/suite/aggregate.csv"),
    ("suite/aggregate.csv score_iqm", "2 rows"),
    ("suite/aggregate.csv controller=mpc.tuned no_such_column", "no column 'no_such_column'"),
    ("suite/aggregate.csv colour=red #", "no column 'colour'"),
    ("suite/aggregate.csv controller=mpc.tuned", "names no field"),
    ("suite/aggregate.csv controller=mpc.tuned controller .2f", "is not a number"),
    ("suite/aggregate.csv controller=mpc.tuned score_iqm d", "not a whole number"),
    ("suite/run.json timing.cpu_s", "no 'timing.cpu_s'"),
    ("../../outside.csv a=b c", "outside results/"),
    ("configs/../../outside.yaml a", "outside configs/"),
    ("configs/tuned/none.yaml params.gain", "configs/tuned/none.yaml does not exist"),
    ("suite/aggregate.csv 'controller=mpc", "does not parse"),
])
def test_a_marker_that_cannot_be_read_is_one_line_naming_the_page_line(results, tmp_path, spec,
                                                                        says):
    p = page(tmp_path, f"intro\n\nthe score {fig(spec)} here\n")
    with pytest.raises(ValueError, match=re.escape(says)) as err:
        figs.stale([p], results)
    assert str(err.value).startswith("page.md:3: ") and "\n" not in str(err.value)


def test_a_tuned_parameter_is_read_from_the_configs(results, tmp_path):
    tuned = tmp_path / "configs" / "tuned"
    tuned.mkdir(parents=True)
    (tuned / "ibvs.yaml").write_text("params: {gain_zero: 3.5319, gain_inf: 4.8395}\n")
    assert figs.resolve(figs.Results(results), "configs/tuned/ibvs.yaml params.gain_inf .2f") == (
        "4.84", "configs/tuned/ibvs.yaml")


def test_check_lists_each_stale_figure_and_refresh_rewrites_only_those(results, tmp_path):
    good = fig("suite/aggregate.csv controller=mpc.tuned score_iqm .2f", "0.80")
    bad = fig("suite/aggregate.csv controller=pid_pbvs score_iqm .2f", "0.55")
    p = page(tmp_path, f"# t\n\nMPC {good}, the PID {bad}.\n")
    old = figs.stale([p], results)
    assert [(f.line, f.text, f.value) for f in old] == [(3, "0.55", "0.54")]
    assert old[0].describe(tmp_path) == "page.md:3: '0.55' is '0.54' in results/suite/aggregate.csv"
    assert figs.refresh([p], results) == {p: 1}
    assert p.read_text() == f"# t\n\nMPC {good}, the PID {bad.replace('0.55', '0.54')}.\n"
    assert figs.stale([p], results) == [] and figs.refresh([p], results) == {p: 0}


def test_a_block_includes_a_table_of_a_generated_file(results, tmp_path):
    p = page(tmp_path, "before\n<!--include suite/leaderboard.md table=1-->\n| old |\n"
                       "<!--/include-->\n\nafter <!--include suite/leaderboard.md "
                       "after='Worst cases'-->\n<!--include suite/leaderboard.md after='Worst cases'-->\n"
                       "<!--/include-->\n")
    assert [f.line for f in figs.stale([p], results)] == [2, 7]
    figs.refresh([p], results)
    text = p.read_text()
    assert "| nominal | 0.95 | 0.90 |\n\n<!--/include-->" in text
    assert "| nominal | 0.89 | 0.80 |\n\n<!--/include-->" in text
    assert "| old |" not in text and "before\n" in text and figs.stale([p], results) == []


@pytest.mark.parametrize("marker, says", [
    ("<!--include suite/leaderboard.md table=3-->", "has 2 tables, not a table 3"),
    ("<!--include suite/leaderboard.md after=Nowhere-->", "no line holding 'Nowhere'"),
    ("<!--include suite/aggregate.csv-->", "not a markdown file"),
    ("<!--include suite/leaderboard.md rows=2-->", "is not table=N or after=TEXT"),
])
def test_a_block_that_cannot_be_read_is_refused(results, tmp_path, marker, says):
    p = page(tmp_path, f"{marker}\n<!--/include-->\n")
    with pytest.raises(ValueError, match=re.escape(says)):
        figs.stale([p], results)


def test_a_marker_that_starts_a_line_is_refused(results, tmp_path):
    # A comment at a line's start is an HTML block: the paragraph would end before it.
    p = page(tmp_path, "MPC scores\n  " + fig("suite/aggregate.csv controller=mpc.tuned score_iqm .2f")
             + " on the aggregate\n")
    with pytest.raises(ValueError, match="page.md:2: a marker starts the line"):
        figs.stale([p], results)


def test_an_unterminated_block_is_refused(results, tmp_path):
    p = page(tmp_path, "x\n<!--include suite/leaderboard.md-->\n| a |\n")
    with pytest.raises(ValueError, match=r"page.md:2: .* has no <!--/include-->"):
        figs.stale([p], results)


def test_markers_in_code_are_examples_never_read(results, tmp_path):
    text = (f"`{fig('suite/nowhere.csv a=b c')}` and\n```markdown\n{fig('suite/nowhere.csv a=b c')}\n"
            "<!--include suite/nowhere.md-->\n```\n")
    p = page(tmp_path, text)
    assert figs.stale([p], results) == [] and figs.refresh([p], results) == {p: 0}
    assert p.read_text() == text


def test_a_fence_closes_only_on_its_own_kind_and_indented_code_is_code(results, tmp_path):
    """A ``~~~`` line inside a ``` block (or a shorter fence) does not close it, and a block
    indented by four spaces after a blank line is code: their markers are examples. The
    marker after the real close is read (stale here: it is checked)."""
    bad = fig("suite/nowhere.csv a=b c")
    text = (f"````markdown\n~~~\n{bad}\n```\n{bad}\n````\n\nsome text\n\n    {bad}\n\n"
            "read " + fig("suite/aggregate.csv controller=pid_pbvs score_iqm .2f", "0.00") + "\n")
    p = page(tmp_path, text)
    stale = figs.stale([p], results)
    assert [f.line for f in stale] == [text.split("\n").index(text.split("\n")[-2]) + 1]


def test_a_bad_marker_leaves_every_page_as_it_was(results, tmp_path):
    first = tmp_path / "a.md"
    first.write_text("PID " + fig("suite/aggregate.csv controller=pid_pbvs score_iqm .2f", "0.55"))
    second = tmp_path / "b.md"
    second.write_text("nobody " + fig("suite/aggregate.csv controller=nobody score_iqm .2f", "0.55"))
    with pytest.raises(ValueError, match="b.md:1"):
        figs.refresh([first, second], results)
    assert "0.55" in first.read_text()


def test_the_verb_exits_1_on_stale_figures_and_2_on_a_bad_marker(tmp_path, capsys):
    # The verb reads the repository's results/: a page of figures that cannot match them.
    stale_page = page(tmp_path, "tasks: " + fig("suite/aggregate.csv controller=mpc.tuned variants",
                                                "no such count"))
    assert main(["figures", "--check", str(stale_page)]) == 1
    out = capsys.readouterr()
    assert "page.md:1: 'no such count' is '" in out.out and "1 stale figure" in out.err
    assert stale_page.read_text().endswith("no such count<!--/fig-->")
    bad = tmp_path / "bad.md"
    bad.write_text("tasks: " + fig("suite/aggregate.csv controller=nobody variants"))
    assert main(["figures", "--check", str(bad)]) == 2
    assert "bad.md:1: 0 rows of results/suite/aggregate.csv" in capsys.readouterr().err
    assert main(["figures", str(tmp_path / "absent.md")]) == 2


def test_every_figure_of_the_readme_and_docs_matches_the_committed_results():
    pages = figs.default_pages(REPO)
    old = figs.stale(pages, REPO / "results")
    assert not old, "stale figures ('pipealign figures' rewrites them):\n" + "\n".join(
        f.describe(REPO) for f in old)


# The guard: no score typed in the prose of these pages. A score-like figure is a two-decimal
# number from 0.00 to 1.00 not followed by a unit, or a percentage.
GUARDED = ["README.md", "docs/suite.md", "docs/training.md", "docs/benchmarks.md", "docs/index.md",
           "docs/evaluate.md", "docs/tuning.md"]
SCORE_LIKE = re.compile(r"(?<![\d.\w])(?:0\.\d\d|1\.00)(?!\d)"
                        r"(?!\s*(?:-\s*[\d.]+\s*)?(?:mm|s|ms|Hz|/s|px|x|deg|m)\b)"
                        r"|(?<![\d.])\d+(?:\.\d+)? ?%")
#: Figures that look like scores and are not results: (pages, the phrase, why it stays typed).
NOT_RESULTS = [
    (GUARDED, r"95 %", "the intervals' level, a constant of the statistics"),
    (["README.md"], r"(beyond|within) 0\.02", "the practical difference, a config value (suite.yaml)"),
    (["docs/suite.md"], r"\(default 0\.02", "the practical difference's default"),
    (["docs/suite.md"], r"worst 10 %", "CVaR's definition"),
    (["docs/suite.md"], r"\+-20 %|\+-15 %|up to 30 % weaker", "a task's condition ranges (suite.yaml)"),
    (["docs/training.md", "docs/suite.md"], r"(gamma|lambda|tau) [\d.]+(-[\d.]+)?",
     "hyperparameters and their ranges"),
    (["docs/suite.md", "docs/training.md"], r"r = 0\.99",
     "issue 39's measurement of fast sensing against images, named there; no results file"),
    (["docs/benchmarks.md"], r"cannot reach 0\.05", "the tests' 5 % level, a constant of the statistics"),
    (["docs/benchmarks.md"], r"target: 5 %|within 1 % of the speed limit|20 % dropped frames",
     "a target, a metric's definition and a fault's size (configs)"),
    (["docs/benchmarks.md"], r"\[0, 0\.04\] and\s+\[0\.49, 0\.54\] s",
     "the time windows left out of the Fig. 7 comparison (seconds)"),
    (["docs/evaluate.md"], r"\(0\.02 on the", "the lunette rig's control period, s (a constant)"),
]


def prose(text: str) -> str:
    """``text`` without its markers' figures, included blocks, code blocks and code spans."""
    text = re.sub(r"(?ms)^<!--include .*?-->$.*?^<!--/include-->$", "", text)
    text = re.sub(r"<!--fig .*?-->.*?<!--/fig-->", "", text)
    text = re.sub(r"(?ms)^\s*(```|~~~).*?^\s*\1", "", text)
    return re.sub(r"(`+).+?\1", "", text)


def test_no_score_is_typed_outside_a_marker_in_the_guarded_pages():
    typed, used = [], set()
    for name in GUARDED:
        text = prose((REPO / name).read_text())
        for k, (pages, phrase, _why) in enumerate(NOT_RESULTS):
            if name in pages:
                text, n = re.subn(phrase, "", text)
                used |= {k} if n else set()
        typed += [f"{name}: ...{text[max(0, m.start() - 50):m.end() + 10]!r}"
                  for m in SCORE_LIKE.finditer(text)]
    assert not typed, ("scores typed in the prose: make each a <!--fig--> marker "
                       "(docs/reproducibility.md), or a constant in NOT_RESULTS:\n" + "\n".join(typed))
    assert used == set(range(len(NOT_RESULTS))), "an allowed phrase no page holds any more: drop it"


def test_the_guard_sees_a_typed_score_and_a_share(tmp_path):
    text = prose("MPC scores 0.80 and settles 45 % of them; `0.80` in code, "
                 f"{fig('x.csv a', '0.80')} in a marker, 0.25 mm and 0.50 s are not scores.")
    assert [m[0] for m in SCORE_LIKE.finditer(text)] == ["0.80", "45 %"]
