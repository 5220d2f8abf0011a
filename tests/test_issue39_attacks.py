"""Attacks on issue 39's work: hostile episodes.csv files for ``pipealign report
--from-episodes``, and the suite's statistics on inputs that make a verdict or an ordering
depend on what else is in the table."""

import shutil
from pathlib import Path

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
