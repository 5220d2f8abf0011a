"""Attacks on issue 39's work: hostile episodes.csv files for ``pipealign report
--from-episodes``, and the suite's statistics on inputs that make a verdict or an ordering
depend on what else is in the table."""

import itertools
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipealign.cli import main

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def quick(tmp_path):
    """A copy of the committed quick bench's folder (6 episodes), to damage."""
    shutil.copytree(REPO / "results" / "quick", tmp_path / "quick")
    return tmp_path / "quick"


@pytest.mark.parametrize("damage, says", [
    (lambda t: t[:len(t) - len(t.splitlines()[-1]) // 2 - 1], "fewer cells"),  # cut mid-row
    (lambda t: t.rstrip("\n") + ",1,2\n", "more cells"),
])
def test_a_truncated_or_ragged_episodes_csv_is_one_line(quick, capsys, damage, says):
    path = quick / "episodes.csv"
    path.write_text(damage(path.read_text()))
    assert main(["report", str(quick), "--from-episodes"]) == 2
    err = capsys.readouterr().err
    assert says in err and "row 7" in err and "Traceback" not in err


def _edit_cell(text: str, column: str, value: str, row: int = 1) -> str:
    """episodes.csv's ``text`` with one cell replaced (``row`` 1: the first episode)."""
    lines = text.splitlines()
    col = lines[0].split(",").index(column)
    cells = lines[row].split(",")
    cells[col] = value
    lines[row] = ",".join(cells)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("column, value, says", [
    ("score", "5.0", "score 5.0 is outside [0, 1]"),
    ("score", "-0.5", "score -0.5 is outside [0, 1]"),
    ("score", "inf", "score inf is outside [0, 1]"),
    ("success", "yes", "success is 'yes', not True or False"),
    ("failed", "", "failed is '', not True or False"),
])
def test_an_edited_cell_out_of_its_range_is_one_line(quick, capsys, column, value, says):
    """A score outside [0, 1] or a flag that is not True/False was read silently (a flag as
    False); it is an edited or corrupted file, named with its row."""
    path = quick / "episodes.csv"
    path.write_text(_edit_cell(path.read_text(), column, value))
    assert main(["report", str(quick), "--from-episodes"]) == 2
    err = capsys.readouterr().err
    assert says in err and "row 2" in err and "Traceback" not in err


def _rows(task, controller, grid):
    """Episode rows of a (scenarios, seeds) grid of scores."""
    g = np.asarray(grid, float)
    return [{"variant": task, "controller": controller, "scenario": f"s{i:02d}", "training_seed": k,
             "failed": False, "score": float(g[i, k])} for i in range(g.shape[0]) for k in range(g.shape[1])]


def _table(seed=0, tasks=("t1", "t2", "t3")):
    rng = np.random.default_rng(seed)
    rows = []
    for t in tasks:
        rows += _rows(t, "pid", rng.uniform(size=(10, 1))) + _rows(t, "learned", rng.uniform(size=(10, 3)))
    return rows


def test_an_aggregate_interval_does_not_depend_on_the_order_of_the_rows_tasks():
    from pipealign.benchmarks.analysis.aggregate import aggregate_rows

    rows = _table()
    again = sorted(rows, key=lambda r: r["variant"] != "t3")  # t3's rows first
    a, b = (aggregate_rows(x, "pid", 500, 3, ["t1", "t2", "t3"]) for x in (rows, again))
    keys = ("score_iqm", "score_ci_low", "score_ci_high", "poi_ci_low", "poi_ci_high")
    flat = [[r[k] for r in x for k in keys] for x in (a, b)]
    assert flat[0] == pytest.approx(flat[1], nan_ok=True)


def test_an_entry_with_no_episode_on_a_scored_task_has_no_aggregate():
    from pipealign.benchmarks.analysis.aggregate import aggregate_rows

    rows = [r for r in _table() if not (r["controller"] == "learned" and r["variant"] == "t3")]
    agg = {r["controller"]: r for r in aggregate_rows(rows, "pid", 300, 3, ["t1", "t2", "t3"])}
    assert agg["learned"]["variants"] == 2 and math.isnan(agg["learned"]["score_iqm"])
    assert math.isnan(agg["learned"]["score_ci_low"]) and math.isnan(agg["learned"]["poi_vs_baseline"])
    assert math.isfinite(agg["pid"]["score_iqm"])


@pytest.mark.parametrize("controllers", list(itertools.permutations(["a", "b", "c"])))
def test_an_undefined_aggregate_ranks_last_whatever_the_entries_order(controllers):
    from pipealign.benchmarks.analysis.suite import leaderboard
    from pipealign.benchmarks.spec.config import BenchConfig

    cfg = BenchConfig.model_validate({
        "name": "m", "env": {"sensing": "fast", "resolution": 640},
        "scenarios": {"kind": "random", "n": 2, "master_seed": 1},
        "controllers": [{"name": "pid_pbvs"}], "variants": [{"label": "nominal"}],
        "run": {"report": "suite", "baseline": "pid_pbvs"}})
    scores = {"a": 0.4, "b": math.nan, "c": 0.8}
    rows = [{"variant": "nominal", "controller": c, "scenario": f"s{i}", "training_seed": 0,
             "score": 0.5, "settling_time_s": 2.0, "oracle_settling_s": 1.0}
            for c in scores for i in range(2)]
    summary = [{"task": "nominal", "controller": c, "score": 0.5, "score_ci_low": 0.4, "score_ci_high": 0.6,
                "settled_share": 1.0} for c in scores]
    aggregate = [{"controller": c, "score_iqm": s, "score_ci_low": s, "score_ci_high": s,
                  "poi_vs_baseline": math.nan, "poi_ci_low": math.nan, "poi_ci_high": math.nan}
                 for c, s in scores.items()]
    text, _ = leaderboard(cfg, summary, aggregate, [], list(controllers), rows)
    assert text.splitlines()[0].startswith("| task | c | a | b |")


@pytest.fixture
def results(tmp_path) -> Path:
    d = tmp_path / "results" / "suite"
    d.mkdir(parents=True)
    (d / "aggregate.csv").write_text("controller,score_iqm\nmpc,0.796788\npid,0.541\n")
    (d / "leaderboard.md").write_text("# b\n\n| t | a |\n|---|---|\n| n | 0.95 |\n\nx\n\n"
                                      "| t | b |\n|---|---|\n")
    return tmp_path / "results"


MPC = "<!--fig suite/aggregate.csv controller=mpc score_iqm .2f-->"
PID = "<!--fig suite/aggregate.csv controller=pid score_iqm .2f-->0.50<!--/fig-->"


@pytest.mark.parametrize("text, says", [
    (f"MPC scores {MPC}0.80 and more\n", "no <!--/fig--> after it"),  # would be left unpinned
    (f"MPC {MPC}0.80 beats {PID}\n", "no <!--/fig--> after it"),  # would swallow PID's marker
    ("a\n<!--include suite/leaderboard.md-->\nold\n\nprose kept\n<!--include suite/leaderboard.md "
     "table=2-->\n| t | b |\n<!--/include-->\n", "before the next include marker"),
    ("w <!--fig suite/aggregate.csv controller=mpc score_iqm 99999999999f-->0.80<!--/fig-->\n",
     "width or precision of 100"),  # was a MemoryError traceback
])
def test_an_unterminated_marker_or_a_huge_format_is_refused_and_no_page_changes(results, tmp_path,
                                                                                  text, says):
    from pipealign.benchmarks.jobs import doc_figures as figs

    page = tmp_path / "page.md"
    page.write_text(text)
    with pytest.raises(ValueError, match=re.escape(says)):
        figs.refresh([page], results)
    assert page.read_text() == text


def test_a_marker_example_in_code_beside_a_real_one_is_still_an_example(results, tmp_path):
    from pipealign.benchmarks.jobs import doc_figures as figs

    page = tmp_path / "page.md"
    page.write_text(f"write `<!--fig FILE FIELD` then {PID}\n")
    assert figs.refresh([page], results) == {page: 1}
    assert page.read_text() == f"write `<!--fig FILE FIELD` then {PID.replace('0.50', '0.54')}\n"
