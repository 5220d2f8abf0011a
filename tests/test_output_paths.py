"""Nothing committed is overwritten by accident, and every name that becomes a path stays in
its folder (issue 38, items 3 and 4): bench writes runs/<name>/ by default; evaluate, bench,
report and tune refuse an output that holds another run's results, lies in the committed
results/, or cannot be written, before any episode; a config's name, a variant's or a
controller's label, a tuned set and evaluate's --label are one path component each."""

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pipealign.benchmarks.jobs import bench as B
from pipealign.benchmarks.jobs import evaluate as E
from pipealign.benchmarks.jobs import outputs as O
from pipealign.benchmarks.jobs import tune as T
from pipealign.benchmarks.jobs.reproduce import command_line, load_manifest
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.benchmarks.spec.names import PATH_NAME, path_name
from pipealign.cli import main

ROOT = Path(__file__).resolve().parents[1]

TINY = """
name: tiny
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 100}
scenarios: {kind: random, n: 1, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
  - {name: pid_pbvs}
variants:
  - {label: nominal}
run: {workers: 1, bootstrap_samples: 200}
tuning: {master_seed: 9, scenarios: 1, batch: 1, trials: 1}
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture
def no_episode(monkeypatch):
    """The runner of every job replaced by one that records a call and fails: a refusal must
    come before it."""
    ran = []

    def run(*a, **k):
        ran.append(a)
        raise AssertionError("an episode ran")

    for module in (B, E):
        monkeypatch.setattr(module.runner, "run", run)
    monkeypatch.setattr(T, "tune", run)
    return ran


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(capsys, argv, *words) -> str:
    """``pipealign ARGV`` exits 2 with one line that holds ``words``."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err
    return err


# -- evaluate onto the committed suite ------------------------------------------------------

@pytest.mark.parametrize("out", ["results/suite", "ROOT/results/suite", "results/suite/entry",
                                 "results", "results/paper", "results/probe"])
def test_evaluate_onto_the_committed_results_is_refused_before_any_episode(
        out, no_episode, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    before = snapshot(ROOT / "results" / "suite")
    refused(capsys, ["evaluate", "ibvs", "--label", "probe", "--scenarios", "1",
                     "--out", out.replace("ROOT", str(ROOT)), "--store", str(tmp_path / "s"),
                     "--no-progress"], "--out", "runs/probe")
    assert no_episode == []
    assert snapshot(ROOT / "results" / "suite") == before
    assert not (tmp_path / "s").exists()


def _entry_record(label: str, suite_hash: str) -> dict:
    return {"config": {"name": "suite"}, "entry": {"label": label, "suite": {"config_hash": suite_hash}}}


def test_evaluate_replaces_only_an_earlier_evaluation_of_the_same_entry(tmp_path):
    suite = tmp_path / "suite"
    suite.mkdir()
    folder = tmp_path / "entry"
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps(_entry_record("lag", "abc")))
    assert O.check_entry_out(folder, "lag", "abc", suite) == folder  # a rerun of it
    assert O.check_entry_out(tmp_path / "new", "lag", "abc", suite) == tmp_path / "new"
    with pytest.raises(ValueError, match="the evaluation of 'lag'.*not an earlier evaluation of 'other'"):
        O.check_entry_out(folder, "other", "abc", suite)
    with pytest.raises(ValueError, match="on suite config abc, not an earlier"):
        O.check_entry_out(folder, "lag", "def", suite)  # the same label on another suite
    (folder / "run.json").write_text(json.dumps({"config": {"name": "quick"}}))
    with pytest.raises(ValueError, match="holds the results of config 'quick'"):
        O.check_entry_out(folder, "lag", "abc", suite)
    (folder / "run.json").unlink()
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="holds files but no run.json"):
        O.check_entry_out(folder, "lag", "abc", suite)
    with pytest.raises(ValueError, match="the suite's results folder"):
        O.check_entry_out(suite, "lag", "abc", suite)
    with pytest.raises(ValueError, match="the suite's results folder"):
        O.check_entry_out(tmp_path, "lag", "abc", suite)  # a folder holding it


def test_leaderboard_out_inside_the_committed_results_is_refused(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    before = (ROOT / "results" / "suite" / "leaderboard.md").read_bytes()
    refused(capsys, ["leaderboard", "results/suite", "runs/nothing", "--out",
                     "results/suite/leaderboard.md"], "--out", "committed outputs")
    assert (ROOT / "results" / "suite" / "leaderboard.md").read_bytes() == before


# -- bench's default out: the README's command ----------------------------------------------

def test_the_readme_command_writes_runs_and_leaves_a_checkouts_tracked_files_untouched(
        tmp_path, monkeypatch, capsys):
    """``pipealign bench configs/quick.yaml`` (the README's command on the quick config) in a
    git checkout whose results/quick/ is committed: the run lands in runs/quick/, git sees no
    tracked file changed. Were the default results/<name>, its summary.md would change."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    repo = tmp_path / "checkout"
    shutil.copytree(ROOT / "configs", repo / "configs")
    shutil.copytree(ROOT / "results" / "quick", repo / "results" / "quick")
    shutil.copy(ROOT / "results" / "manifest.yaml", repo / "results" / "manifest.yaml")
    shutil.copy(ROOT / ".gitignore", repo / ".gitignore")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", "-c",
           "commit.gpgsign=false"]
    for args in (["init", "-q"], ["add", "."], ["commit", "-q", "-m", "committed"]):
        subprocess.run([*git, *args], check=True, capture_output=True)
    monkeypatch.chdir(repo)
    # One short scenario, fast sensing, one worker: the README's code path, in seconds.
    assert main(["bench", "configs/quick.yaml", "--set", "scenarios.n=1", "--set", "env.sensing=fast",
                 "--set", "env.horizon_steps=100", "--set", "run.bootstrap_samples=100",
                 "--workers", "1", "--no-progress"]) == 0
    assert "wrote runs/quick/" in capsys.readouterr().out
    assert (repo / "runs" / "quick" / "summary.md").is_file()
    status = subprocess.run([*git, "status", "--porcelain"], capture_output=True, text=True, check=True)
    assert status.stdout == ""  # nothing tracked changed, and runs/ is ignored


def test_the_dry_run_of_the_main_command_names_runs_paper(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    assert main(["bench", "configs/paper.yaml", "--dry-run", "--store", str(tmp_path / "s")]) == 0
    assert "writes runs/paper/:" in capsys.readouterr().out


def test_reproduce_still_names_its_out_and_may_write_each_committed_benchmark():
    """pipealign reproduce regenerates results/<name> with an explicit --out, which the guard
    allows for that config (and only that one)."""
    benches = [a for a in load_manifest(None).artefacts if a.command[0] == "bench"]
    assert benches
    for art in benches:
        line = command_line(art, ROOT / art.path, Path("store"))
        assert line[line.index("--out") + 1] == str(ROOT / art.path)
        name = load_bench_config(ROOT / art.command[1]).name
        assert O.check_bench_out(ROOT / art.path, name) == ROOT / art.path
    with pytest.raises(ValueError, match="inside .*results, which holds committed outputs"):
        O.check_bench_out(ROOT / "results" / "paper", "quick")


def test_bench_refuses_another_configs_results_and_a_stray_folder(tiny, tmp_path, no_episode, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "run.json").write_text(json.dumps({"config": {"name": "paper"}}))
    refused(capsys, ["bench", str(tiny), "--out", str(other), "--store", str(tmp_path / "s")],
            "holds the results of config 'paper', not 'tiny'", "runs/tiny/")
    (other / "run.json").write_text(json.dumps(_entry_record("lag", "abc")))
    refused(capsys, ["bench", str(tiny), "--out", str(other), "--store", str(tmp_path / "s")],
            "pipealign evaluate's entry 'lag'")
    (other / "run.json").unlink()
    (other / "thesis.tex").write_text("mine")
    refused(capsys, ["bench", str(tiny), "--out", str(other), "--store", str(tmp_path / "s")],
            "holds files but no run.json")
    refused(capsys, ["bench", str(tiny), "--out", str(ROOT / "results" / "quick"), "--store",
                     str(tmp_path / "s")], "committed outputs")
    assert no_episode == [] and (other / "thesis.tex").read_text() == "mine"


def test_a_results_folder_in_a_checkouts_results_is_only_its_own_configs(tmp_path, monkeypatch):
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "manifest.yaml").write_text("artefacts: []\n")
    monkeypatch.chdir(tmp_path)
    assert O.check_bench_out(Path("results/tiny"), "tiny") == Path("results/tiny")
    for out in ("results/other", "results", "results/tiny/deeper"):
        with pytest.raises(ValueError, match="committed outputs.*runs/tiny/"):
            O.check_bench_out(Path(out), "tiny")


def test_bench_reruns_into_its_own_folder_and_report_refuses_anothers(tiny, tmp_path, capsys):
    out, store = tmp_path / "out", tmp_path / "s"
    argv = ["bench", str(tiny), "--out", str(out), "--store", str(store), "--no-progress"]
    assert main(argv) == 0
    assert main([*argv, "--set", "scenarios.n=2"]) == 0  # the same config's name: a rerun
    capsys.readouterr()
    other = tmp_path / "other"
    other.mkdir()
    (other / "run.json").write_text(json.dumps({"config": {"name": "paper"}}))
    refused(capsys, ["report", str(out), "--store", str(store), "--out", str(other)],
            "holds the results of config 'paper'")
    refused(capsys, ["report", str(out), "--store", str(store), "--out",
                     str(ROOT / "results" / "paper")], "committed outputs")
    assert json.loads((other / "run.json").read_text()) == {"config": {"name": "paper"}}


# -- names that become paths ----------------------------------------------------------------

BAD_NAMES = ["../..", "../../../../x", "/tmp/abs", "a/b", "a\\b", "..", ".", "", ".hidden",
             "-x", "x" * 101, "ü"]
FIELDS = {"name": "name='{}'", "variants.0.label": "variants=[{{label: '{}'}}]",
          "controllers.0.label": "controllers.0.label='{}'",
          "controllers.0.tuned_set": "controllers.0.tuned_set='{}'",
          "tuning.set": "tuning={{master_seed: 9, set: '{}'}}"}


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", BAD_NAMES)
def test_every_name_that_becomes_a_path_is_refused_naming_its_field(tiny, field, bad):
    override = FIELDS[field].format(bad.replace("'", "''"))
    with pytest.raises(ValueError, match=rf"{field.replace('.', '[.]')}: it names a folder or file"):
        load_bench_config(tiny, [override])


def test_a_traversing_variant_label_writes_nothing_outside_the_store(tiny, tmp_path, no_episode, capsys):
    err = refused(capsys, ["bench", str(tiny), "--set", "variants=[{label: ok}, {label: a}, "
                           "{label: ../../../../x}]", "--store", str(tmp_path / "s"),
                           "--out", str(tmp_path / "o")], "variants.2.label:")
    assert "'../../../../x'" in err
    assert no_episode == [] and sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


def test_a_plugin_class_whose_name_traverses_is_refused(tmp_path):
    (tmp_path / "sneaky.py").write_text(
        "import numpy as np\n\nclass Sneaky:\n    name = '../../x'\n\n    def reset(self):\n"
        "        pass\n\n    def act(self, observation):\n        return np.zeros(2)\n")
    path = tmp_path / "c.yaml"
    path.write_text(TINY.replace("{name: pid_pbvs}", f"{{name: '{tmp_path / 'sneaky.py'}:Sneaky'}}"))
    with pytest.raises(ValueError, match=r"controllers[.]0[.]name: .*'[.][.]/[.][.]/x'"):
        load_bench_config(path)


def test_evaluate_refuses_a_traversing_label_before_anything(tmp_path, no_episode, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    refused(capsys, ["evaluate", "ibvs", "--label", "../../x", "--out", str(tmp_path / "e"),
                     "--store", str(tmp_path / "s")], "--label:", "'../../x'")
    assert no_episode == [] and list(tmp_path.iterdir()) == []


def test_tune_refuses_a_traversing_set_and_an_unwritable_tuned_file(tiny, tmp_path, no_episode, capsys):
    refused(capsys, ["tune", str(tiny), "--controller", "pid_pbvs", "--set",
                     "tuning={master_seed: 9, set: ../../x}", "--store", str(tmp_path / "s")],
            "tuning.set:")
    refused(capsys, ["tune", str(tiny), "--controller", "pid_pbvs", "--out", str(tmp_path),
                     "--store", str(tmp_path / "s")], "--out", "a folder, not a file")
    (tmp_path / "tuned").write_text("a file where the folder goes")
    refused(capsys, ["tune", str(tiny), "--controller", "pid_pbvs", "--store", str(tmp_path / "s")],
            "the tuned file", "its folder", "a file, not a folder")
    assert no_episode == [] and not (tmp_path / "s").exists()


@given(st.text(max_size=120))
def test_an_accepted_name_is_one_component_of_its_folder(text):
    try:
        name = path_name(text)
    except ValueError as exc:
        assert repr(text) in str(exc)
        return
    root = Path("/srv/store")
    assert os.path.normpath(root / name) == str(root / name)  # nothing to collapse: no .., no /
    assert (root / name).parent == root and name not in (".", "..") and len(name) <= 100


@given(st.from_regex(PATH_NAME, fullmatch=True))
def test_every_name_of_the_pattern_is_accepted(name):
    assert path_name(name) == name


def test_the_committed_configs_names_all_pass():
    names = []
    for f in sorted((ROOT / "configs").glob("*.yaml")):
        try:  # a training config is refused for other reasons: it has its own schema
            cfg = load_bench_config(f)
        except ValueError as exc:
            assert "it names a folder" not in str(exc), exc
            continue
        names += [cfg.name, *(v.label for v in cfg.variants), *(c.key for c in cfg.controllers)]
    assert len(names) > 50 and all(path_name(n) == n for n in names)


# -- outputs that cannot be written ---------------------------------------------------------

def _read_only(folder: Path) -> Path:
    folder.mkdir()
    folder.chmod(0o555)
    try:
        (folder / "probe").write_text("")
    except OSError:
        return folder
    pytest.skip("this user writes into a read-only folder (root): the mode proves nothing")


@pytest.mark.parametrize("flag", ["--out", "--store"])
@pytest.mark.parametrize("kind", ["a file", "under a file", "read-only", "under read-only"])
def test_bench_refuses_an_unwritable_output_before_any_episode(tiny, tmp_path, flag, kind,
                                                               no_episode, capsys):
    paths = {"--out": tmp_path / "o", "--store": tmp_path / "s"}
    if kind == "a file":
        target = tmp_path / "f"
        target.write_text("x")
        cause = "a file, not a folder"
    elif kind == "under a file":
        (tmp_path / "f").write_text("x")
        target = tmp_path / "f" / "sub"
        cause = "is a file"
    else:
        ro = _read_only(tmp_path / "ro")
        target = ro if kind == "read-only" else ro / "sub"
        cause = "Permission denied"
    paths[flag] = target
    try:
        refused(capsys, ["bench", str(tiny), "--out", str(paths["--out"]), "--store",
                         str(paths["--store"]), "--no-progress"], f"{flag} {target}", cause)
    finally:
        if (tmp_path / "ro").exists():
            (tmp_path / "ro").chmod(0o755)
    assert no_episode == []


def test_evaluate_refuses_an_unwritable_out_and_store_before_any_episode(tmp_path, no_episode,
                                                                          capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    (tmp_path / "f").write_text("x")
    base = ["evaluate", "ibvs", "--label", "probe", "--scenarios", "1", "--no-progress"]
    refused(capsys, [*base, "--out", str(tmp_path / "f"), "--store", str(tmp_path / "s")],
            f"--out {tmp_path / 'f'}", "a file, not a folder")
    refused(capsys, [*base, "--out", str(tmp_path / "e"), "--store", str(tmp_path / "f" / "s")],
            "--store", "is a file")
    assert no_episode == [] and not (tmp_path / "e").exists()


def test_the_check_creates_nothing(tmp_path):
    target = tmp_path / "a" / "b"
    assert O.check_folder(target, "--out") == target
    assert list(tmp_path.iterdir()) == []
