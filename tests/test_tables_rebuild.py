"""``pipealign report --from-episodes``: a results folder's statistics recomputed from its own
episodes.csv, with no episode store, equal to the bench's own within the 6 decimals of the
file; the trajectories and their plots untouched; verdict fields from a config that hashes as
the episodes' one; and the ``timing`` record every bench writes into run.json."""

import csv
import json
import math
import re
import shutil
from pathlib import Path

import pytest

from pipealign.benchmarks.jobs import bench
from pipealign.benchmarks.running import runner
from pipealign.cli import main

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "configs" / "quick.yaml"
STATISTICS = ("summary.csv", "summary.md", "aggregate.csv")
SUITE_TABLES = ("discrimination.csv", "leaderboard.csv", "leaderboard.md")
MINI_SUITE = """
name: mini_suite
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 300}
scenarios: {kind: random, n: 3, master_seed: 77, radius_mm: 150, step_radius_mm: 80}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
variants:
  - {label: nominal, purpose: the plain task}
  - {label: ramp, score: tracking, conditions: {ramp_mm_s: [5.0, 10.0]}, practical_difference: 0.05}
run: {report: suite, workers: 1, baseline: pid_pbvs, bootstrap_samples: 200}
"""


def _bench(argv: list[str], capsys) -> None:
    assert main(["bench", *argv, "--no-progress"]) == 0
    capsys.readouterr()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A root folder for the benches below, with the small suite's config and a shared store."""
    root = tmp_path_factory.mktemp("made")
    (root / "mini_suite.yaml").write_text(MINI_SUITE)
    return root


@pytest.fixture(scope="module")
def made_quick(made):
    """configs/quick.yaml's bench, run once."""
    argv = [str(QUICK), "--set", "scenarios.n=2", "--set", "run.bootstrap_samples=200",
            "--workers", "1", "--out", str(made / "quick")]
    assert main(["bench", *argv, "--store", str(made / "store"), "--no-progress"]) == 0
    return made / "quick"


@pytest.fixture(scope="module")
def made_suite(made):
    """The small suite's bench, run once."""
    argv = [str(made / "mini_suite.yaml"), "--out", str(made / "mini_suite")]
    assert main(["bench", *argv, "--store", str(made / "store"), "--no-progress"]) == 0
    return made / "mini_suite"


@pytest.fixture
def no_store():
    """A rebuild that reads the episode store, solves a bound or runs an episode fails."""
    def refuse(*args, **kwargs):
        raise AssertionError("the rebuild read the episode store or ran an episode")

    with pytest.MonkeyPatch.context() as mp:
        for name in ("run_episode", "from_store", "oracle_bounds"):
            mp.setattr(runner, name, refuse)
        mp.setattr(bench, "read_stored", refuse)
        yield


@pytest.fixture
def quick(made_quick, tmp_path, no_store):
    """A copy of the quick bench's folder."""
    shutil.copytree(made_quick, tmp_path / "quick")
    return tmp_path / "quick"


@pytest.fixture
def suite(made_suite, tmp_path, no_store):
    """A copy of the small suite's folder."""
    shutil.copytree(made_suite, tmp_path / "mini_suite")
    return tmp_path / "mini_suite"


NUMBER = re.compile(r"-?inf|nan|-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _same_cell(a: str, b: str, tol: float = 1e-5) -> bool:
    """Two cells equal but for their numbers, which agree within ``tol``."""
    if NUMBER.sub("#", a) != NUMBER.sub("#", b):
        return False
    for x, y in zip(map(float, NUMBER.findall(a)), map(float, NUMBER.findall(b)), strict=True):
        if not (x == y or (math.isnan(x) and math.isnan(y)) or abs(x - y) <= tol):
            return False
    return True


def _same_table(a: Path, b: Path) -> None:
    ra, rb = (list(csv.reader(p.open(newline=""))) for p in (a, b))
    assert ra[0] == rb[0] and len(ra) == len(rb), a.name
    for x, y in zip(ra[1:], rb[1:], strict=True):
        bad = [(h, u, v) for h, u, v in zip(ra[0], x, y, strict=True) if not _same_cell(u, v)]
        assert not bad, (a.name, bad[:3])


def _bytes(folder: Path, pattern: str = "*") -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob(pattern)) if p.is_file()}


def test_the_tables_rebuilt_from_episodes_are_the_benchs_own(made_quick, quick, capsys):
    out = quick
    drawn = ("episodes.csv", "trajectories.npz", "overlay.png")
    kept = {k: v for k, v in _bytes(out).items() if k in drawn or k.startswith(("fig7_", "failure_"))}
    assert "trajectories.npz" in kept and any(k.startswith("fig7_") for k in kept)
    before = json.loads((out / "run.json").read_text())
    for name in STATISTICS:
        (out / name).unlink()
    assert main(["report", str(out), "--from-episodes", "--store", str(out / "nowhere")]) == 0
    said = capsys.readouterr()
    assert "from the 6 episodes of episodes.csv" in said.out
    plots = re.search(r"plots: (\d+) written, (\d+) the same bytes", said.out)
    assert plots and int(plots[1]) + int(plots[2]) == 3  # box plots, settled share, profiles
    assert "verdict fields" in said.err and "the recorded config's" in said.err
    for name in ("summary.csv", "aggregate.csv"):
        _same_table(made_quick / name, out / name)
    md_made, md_now = ((f / "summary.md").read_text().splitlines() for f in (made_quick, out))
    assert len(md_made) == len(md_now)
    assert all(_same_cell(a, b, 1.1e-3) for a, b in zip(md_made, md_now, strict=True))
    assert {k: v for k, v in _bytes(out).items() if k in kept} == kept  # trajectories untouched
    record = json.loads((out / "run.json").read_text())
    for key in ("git_commit", "git_dirty", "command_line", "versions", "config_hash",
                "scenario_hash", "episode_code", "timing"):
        assert record[key] == before[key], key
    tables = record["tables"]
    assert tables["from"] == "episodes.csv" and tables["command_line"][:2] == ["pipealign", "report"]
    assert tables["version"] and "git_dirty" in tables and "git_commit" in tables
    assert re.match(r"\d{4}-\d\d-\d\dT", tables["time"])
    assert "tables" not in before


def test_a_suite_rebuilds_its_discrimination_and_leaderboard(made_suite, suite, capsys):
    out = suite
    for name in (*STATISTICS, *SUITE_TABLES, "report.html"):
        (out / name).unlink()
    assert main(["report", str(out), "--from-episodes"]) == 0
    capsys.readouterr()
    for name in ("summary.csv", "aggregate.csv", "discrimination.csv", "leaderboard.csv"):
        _same_table(made_suite / name, out / name)
    assert "leaderboard" in (out / "leaderboard.md").read_text()
    assert "mini_suite" in (out / "report.html").read_text()


def test_verdict_fields_come_from_a_config_that_hashes_as_the_episodes(suite, capsys):
    out = suite
    edited = suite.parent / "edited.yaml"
    edited.write_text(MINI_SUITE.replace("practical_difference: 0.05", "practical_difference: 0.1")
                      .replace("purpose: the plain task", "purpose: the task as it is now"))
    assert main(["report", str(out), "--from-episodes", "--config", str(edited)]) == 0
    assert f"verdict fields (purpose, kept_because, role, practical_difference, " \
           f"practical_difference_reason): {edited}" in capsys.readouterr().err
    disc = list(csv.DictReader((out / "discrimination.csv").open()))
    assert {r["task"]: float(r["practical_difference"]) for r in disc} == {"nominal": 0.02, "ramp": 0.1}
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["variants"][1]["practical_difference"] == 0.1
    assert record["config"]["variants"][0]["purpose"] == "the task as it is now"
    assert record["tables"]["verdict_fields"] == str(edited)
    assert bench.read_run(out)[0].config_hash == record["config_hash"]  # still its episodes


def test_a_config_of_other_episodes_is_refused_in_one_line(suite, capsys):
    out = suite
    before = _bytes(out)
    other = suite.parent / "other.yaml"
    other.write_text(MINI_SUITE.replace("n: 3", "n: 4"))
    assert main(["report", str(out), "--from-episodes", "--config", str(other)]) == 2
    err = capsys.readouterr().err
    assert "describes other episodes" in err and len(err.strip().splitlines()) == 1, err
    assert _bytes(out) == before
    assert main(["report", str(out), "--config", str(other)]) == 2  # and only with --from-episodes
    assert "only with --from-episodes" in capsys.readouterr().err


def test_by_default_the_verdict_fields_are_configs_name_when_it_hashes_alike(suite, monkeypatch,
                                                                           capsys):
    folder = suite.parent
    monkeypatch.chdir(folder)
    (folder / "configs").mkdir()
    (folder / "configs" / "mini_suite.yaml").write_text(
        MINI_SUITE.replace("purpose: the plain task", "purpose: read from configs"))
    assert main(["report", "mini_suite", "--from-episodes"]) == 0
    assert "verdict fields" in capsys.readouterr().err
    assert json.loads(Path("mini_suite/run.json").read_text())["config"]["variants"][0][
        "purpose"] == "read from configs"
    (folder / "configs" / "mini_suite.yaml").write_text(MINI_SUITE.replace("n: 3", "n: 5"))
    assert main(["report", "mini_suite", "--from-episodes"]) == 0
    err = capsys.readouterr().err
    assert "the recorded config's (configs/mini_suite.yaml hashes to" in err


def test_a_committed_folder_is_rebuilt_in_place_only_when_out_names_it(capsys):
    before = _bytes(REPO / "results" / "quick")
    assert main(["report", str(REPO / "results" / "quick"), "--from-episodes"]) == 2
    err = capsys.readouterr().err
    assert "a committed results folder" in err and "--out" in err and len(err.strip().splitlines()) == 1
    assert _bytes(REPO / "results" / "quick") == before


def test_a_checkouts_committed_folder_is_rebuilt_when_out_names_it(quick, monkeypatch, capsys):
    root = quick.parent
    (root / "results").mkdir()
    (root / "results" / "manifest.yaml").write_text("artefacts: []\n")
    shutil.move(quick, root / "results" / "quick")
    monkeypatch.chdir(root)
    (Path("results/quick") / "summary.csv").unlink()
    assert main(["report", "results/quick", "--from-episodes"]) == 2
    assert "a committed results folder" in capsys.readouterr().err
    assert not Path("results/quick/summary.csv").exists()
    assert main(["report", "results/quick", "--from-episodes", "--out", "results/quick"]) == 0
    assert Path("results/quick/summary.csv").is_file()


def test_a_rebuild_elsewhere_is_a_whole_folder_and_the_source_is_untouched(quick, capsys):
    src, out = quick, quick.parent / "copy"
    before = _bytes(src)
    assert main(["report", str(src), "--from-episodes", "--out", str(out)]) == 0
    assert _bytes(src) == before
    now = _bytes(out)
    for name in ("episodes.csv", "trajectories.npz", "overlay.png", "report.html", *STATISTICS):
        assert name in now, name
    assert now["trajectories.npz"] == before["trajectories.npz"]


def test_same_figures_are_same_bytes_and_are_not_rewritten(suite, capsys):
    """matplotlib's Agg PNG carries no date, and save_png drops its version: a redrawn figure
    of the same rows has the same bytes, and the rebuild leaves the file as it is."""
    out = suite
    assert main(["report", str(out), "--from-episodes"]) == 0
    capsys.readouterr()
    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")}
    rows, (written, same) = bench.rebuild_from_episodes(out)
    assert written == [] and "boxplots.png" in same and "task_scores.png" in same
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")} == stamps
    png = (out / "boxplots.png").read_bytes()
    assert b"tEXt" not in png and b"tIME" not in png  # no metadata chunk, no time stamp
    rows[0]["score"] = 0.0 if rows[0]["score"] > 0.5 else 1.0  # other rows: other bytes
    from pipealign.benchmarks.reports.report import redraw_statistics_plots

    cfg = bench.read_run(out)[0]
    rewritten, _ = redraw_statistics_plots(out, cfg, rows, *bench.write_tables(out, cfg, rows))
    assert "boxplots.png" in rewritten


def test_episodes_csv_of_other_episodes_is_refused(quick, capsys):
    out = quick
    lines = (out / "episodes.csv").read_text().splitlines(keepends=True)
    (out / "episodes.csv").write_text("".join(lines[:-1]))
    assert main(["report", str(out), "--from-episodes"]) == 2
    assert "5 rows, not the 6 episodes" in capsys.readouterr().err
    header = lines[0].rstrip("\n").split(",")
    cut = header.index("score")
    (out / "episodes.csv").write_text("".join(
        ",".join(c for i, c in enumerate(line.rstrip("\n").split(",")) if i != cut) + "\n"
        for line in lines))
    assert main(["report", str(out), "--from-episodes"]) == 2
    assert "no column 'score'" in capsys.readouterr().err
    (out / "episodes.csv").unlink()
    assert main(["report", str(out), "--from-episodes"]) == 2
    assert "episodes.csv: not there" in capsys.readouterr().err


def test_a_bench_records_what_it_cost(made, made_quick, made_suite, capsys):
    timing = json.loads((made_quick / "run.json").read_text())["timing"]
    assert timing["wall_s"] > 0 and timing["cpu_s"] > 0 and timing["cpu_count"] >= 1
    assert timing["workers"] == 1 and timing["episodes_run"] == 6 and timing["episodes_reused"] == 0
    assert all(timing[k] is None or timing[k] >= 0 for k in ("load_1m_start", "load_1m_end"))
    again = made / "again"
    _bench([str(made / "mini_suite.yaml"), "--store", str(made / "store"), "--out", str(again)], capsys)
    timing = json.loads((again / "run.json").read_text())["timing"]
    episodes = len(list(csv.DictReader((again / "episodes.csv").open())))
    assert (timing["episodes_run"], timing["episodes_reused"]) == (0, episodes)
    assert "timing" not in json.loads((made_suite / "run.json").read_text())["config"]



def test_an_evaluation_records_what_it_cost(made, made_suite):
    from pipealign.benchmarks.jobs.evaluate import evaluate

    ev = evaluate("ibvs", made / "mini_suite.yaml", made / "entry", results=made_suite,
                  store=made / "store", workers=1)
    timing = json.loads((ev.folder / "run.json").read_text())["timing"]
    assert timing["wall_s"] > 0 and timing["cpu_s"] > 0 and timing["workers"] == 1
    assert (timing["episodes_run"], timing["episodes_reused"]) == (len(ev.rows), 0)
    assert "entry" in json.loads((ev.folder / "run.json").read_text())


GRANDCHILD = "import sys, time\nwhile time.process_time() < 0.4: pass\nprint(flush=True)\nsys.stdin.read()"
BURN = f"""
import subprocess, sys
child = subprocess.Popen([sys.executable, "-c", {GRANDCHILD!r}], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE)
child.stdout.readline()
print(flush=True)
sys.stdin.read()
child.stdin.close(); child.wait()
"""


def test_cpu_seconds_count_a_live_grandchild(tmp_path):
    """A pool's workers are a forkserver's children: alive, never waited for by this process,
    so os.times misses them; cpu_seconds reads them from /proc."""
    import os
    import subprocess
    import sys

    from pipealign.benchmarks.running.provenance import cpu_seconds

    if not Path("/proc/self/stat").is_file():
        pytest.skip("no /proc")
    start, times = cpu_seconds(), os.times()
    child = subprocess.Popen([sys.executable, "-c", BURN], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        child.stdout.readline()  # the grandchild has burnt 0.4 s of CPU and waits
        assert os.times().children_user == times.children_user  # not seen by os.times
        assert cpu_seconds() - start >= 0.38
    finally:
        child.stdin.close()
        child.wait()


def test_a_rebuild_from_the_store_replaces_the_tables_record(made, made_quick, tmp_path, capsys):
    out = tmp_path / "quick"
    shutil.copytree(made_quick, out)
    assert main(["report", str(out), "--from-episodes"]) == 0
    assert "tables" in json.loads((out / "run.json").read_text())
    assert main(["report", str(out), "--store", str(made / "store")]) == 0
    record = json.loads((out / "run.json").read_text())
    assert "tables" not in record and record["report_rebuilt"]["command_line"][:2] == ["pipealign", "report"]
    assert (out / "summary.csv").read_bytes() == (made_quick / "summary.csv").read_bytes()
