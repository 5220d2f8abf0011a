"""pipealign verify: a seeded share of an entry folder's episodes rerun from the source its
run.json names and compared with its episodes.csv within the stated tolerances; the record it
writes, and pipealign leaderboard's mark of a verified entry."""

import csv
import json
import shutil
from pathlib import Path

import pytest

from pipealign.benchmarks.jobs import evaluate as E
from pipealign.benchmarks.jobs import verify as V
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main

ROOT = Path(__file__).resolve().parents[1]

@pytest.fixture(scope="module")
def suite(tiny_suite):
    """The tiny suite's committed folder and an entry evaluated on it from a file of its own."""
    root = tiny_suite
    shutil.copy(ROOT / "examples" / "leadlag_controller.py", root / "leadlag.py")
    E.evaluate(f"{root}/leadlag.py:LeadLag", root / "tinysuite.yaml", root / "entry",
               results=root / "committed", store=root / "store")
    return root


@pytest.fixture
def entry(suite, tmp_path):
    """A copy of the evaluated entry's folder, free to edit."""
    return Path(shutil.copytree(suite / "entry", tmp_path / "entry"))


def _rows(folder: Path) -> list[dict]:
    return list(csv.DictReader((folder / "episodes.csv").open()))


def _write_rows(folder: Path, rows: list[dict]) -> None:
    with (folder / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def _sampled(folder: Path, share: float, seed: int) -> str:
    """The one episode a share of a quarter draws with ``seed`` (the entry has four)."""
    chosen = V.sample(sorted(V.row_key(r) for r in _rows(folder)), share, seed)
    assert len(chosen) == 1
    return "/".join(map(str, chosen[0]))


def _leaderboard(suite: Path, entry: Path) -> str:
    return E.merge(load_bench_config(suite / "tinysuite.yaml"), [suite / "committed", entry])


def test_the_sample_is_seeded_a_share_of_the_episodes_and_never_empty():
    keys = list(range(200))
    assert V.sample(keys, 0.05, 7) == V.sample(keys, 0.05, 7)
    assert len(V.sample(keys, 0.05, 7)) == 10 and V.sample(keys, 0.05, 7) != V.sample(keys, 0.05, 8)
    assert len(V.sample(keys, 0.001, 1)) == 1 and V.sample(keys, 1.0, 1) == keys


def test_an_honest_folder_agrees_is_recorded_and_marked_on_the_leaderboard(suite, entry, capsys):
    assert "(verified)" not in _leaderboard(suite, entry)
    assert main(["verify", str(entry), "--share", "0.25", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "1 of 4 episodes rerun" in out and "every one agrees" in out
    rec = json.loads((entry / "run.json").read_text())["verified"]
    assert rec["agreed"] is True and rec["seed"] == 3 and rec["share"] == 0.25
    assert rec["episodes_rerun"] == [_sampled(entry, 0.25, 3)] and rec["episodes_total"] == 4
    assert rec["pipealign"] and "git_commit" in rec and rec["disagreed"] == []
    board = _leaderboard(suite, entry)
    assert "| leadlag (verified) |" in board and "leadlag (verified): pipealign verify reran 1" in board
    # The table edited after it was verified: the mark goes.
    rows = _rows(entry)
    rows[0]["rmse_mm"] = "0.000001"
    _write_rows(entry, rows)
    assert V.verified(entry) is None and "(verified)" not in _leaderboard(suite, entry)


def test_an_edited_episode_is_caught_and_named(suite, entry, capsys):
    seed = 5
    target = _sampled(entry, 0.25, seed)
    rows = _rows(entry)
    for r in rows:  # a better steady state than the controller makes (beyond the 0.05 mm)
        if "/".join((r["variant"], r["controller"], r["scenario"], r["training_seed"])) == target:
            r["steady_state_error_mm"] = f"{float(r['steady_state_error_mm']) - 0.2:.6f}"
    _write_rows(entry, rows)
    assert main(["verify", str(entry), "--share", "0.25", "--seed", str(seed)]) == 1
    out = capsys.readouterr().out
    assert f"{target} steady_state_error_mm" in out and "BEYOND" in out
    assert out.strip().splitlines()[-1].endswith(f"1 episode(s) disagree: {target}; recorded in run.json")
    rec = json.loads((entry / "run.json").read_text())["verified"]
    assert rec["agreed"] is False and rec["disagreed"] == [target]
    assert "(verified)" not in _leaderboard(suite, entry)


def test_a_difference_within_the_tolerances_agrees(suite, entry):
    seed = 5
    target = _sampled(entry, 0.25, seed)
    rows = _rows(entry)
    for r in rows:  # a hundredth of a millimetre: under the 0.05 mm a length may move
        if "/".join((r["variant"], r["controller"], r["scenario"], r["training_seed"])) == target:
            r["steady_state_error_mm"] = f"{float(r['steady_state_error_mm']) + 0.01:.6f}"
    _write_rows(entry, rows)
    rec = V.verify(entry, 0.25, seed)
    assert rec["agreed"] is True and rec["cells_within_tolerance"] == 1


def test_a_missing_or_added_row_is_a_disagreement_whatever_the_sample(suite, entry):
    rows = _rows(entry)
    _write_rows(entry, rows[1:] + [dict(rows[1], scenario="random-0099")])
    rec = V.verify(entry, 0.25, 0)
    gone = "/".join(map(str, V.row_key(rows[0])))
    added = "/".join(map(str, V.row_key(dict(rows[1], scenario="random-0099"))))
    assert rec["agreed"] is False and gone in rec["disagreed"] and added in rec["disagreed"]


def test_a_source_edited_after_evaluation_is_refused_before_it_runs(suite, entry, capsys, tmp_path):
    source = suite / "leadlag.py"
    original = source.read_bytes()
    ran = tmp_path / "imported"
    try:
        source.write_bytes(original + f"\nopen({str(ran)!r}, 'w').close()\n".encode())
        assert main(["verify", str(entry), "--seed", "1"]) == 2
    finally:
        source.write_bytes(original)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the source changed since" in err[0] and str(source) in err[0]
    assert not ran.exists()  # the edited file was never imported
    assert "verified" not in json.loads((entry / "run.json").read_text())


def test_a_folder_without_an_entry_is_one_line(tmp_path, capsys):
    assert main(["verify", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip().endswith("no run.json (not a folder of pipealign evaluate)")
    with pytest.raises(SystemExit) as exc:  # argparse's usage error
        main(["verify", str(tmp_path), "--share", "0"])
    assert exc.value.code == 2 and "a share above 0 and at most 1" in capsys.readouterr().err
