"""The installed package carries what entering needs (issue 41): the shipped configs, found by
name; the suite's reference, which ``pipealign evaluate`` reads outside a checkout; and, for
the models it does not carry, one line saying which folder is missing and how to get it.

The slow test is CI's wheel step (``.ci/run``) for a developer: the wheel built, its code (not
the editable checkout) on the path, and in an empty folder outside the checkout a controller
file checked and evaluated on one scenario per task."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from pipealign.benchmarks.jobs.catalog import configs
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.benchmarks.spec.packaged import ROOT, config_names, config_path, suite_reference
from pipealign.controllers import controller_config
from pipealign.controllers.ppo import models_not_needed

REPO = Path(__file__).resolve().parents[1]
# What evaluate reads of the suite's reference (benchmarks/jobs/evaluate.py).
REFERENCE = ("run.json", "episodes.csv", "summary.csv", "aggregate.csv", "discrimination.csv",
             "leaderboard.csv")
LAW = '''import numpy as np


class Law:
    def __init__(self, rig):
        self.limit = rig.speed_limit

    def reset(self):
        pass

    def act(self, observation):
        if not observation["valid"][0]:
            return np.zeros(2)
        return np.clip(-3.0 * np.asarray(observation["centre_mm"], float), -self.limit, self.limit)
'''


def test_a_config_is_found_by_name_outside_a_checkout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an empty folder: no configs/ in it
    for name in ("quick", "quick.yaml", "configs/quick.yaml"):
        assert config_path(name) == ROOT / "configs" / "quick.yaml", name
    shipped = load_bench_config(REPO / "configs" / "quick.yaml")
    assert load_bench_config("quick").config_hash == shipped.config_hash
    committed = json.loads((REPO / "results" / "suite" / "run.json").read_text())["config_hash"]
    assert load_bench_config("suite").config_hash == committed  # the packaged suite, as committed
    # A tuned config reads its tuned/ files beside the packaged config.
    assert load_bench_config("paper_tuned").config_hash == \
        load_bench_config(REPO / "configs" / "paper_tuned.yaml").config_hash


def test_a_file_wins_over_a_packaged_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    mine = tmp_path / "configs" / "quick.yaml"
    mine.write_text("name: mine\ncontrollers: [{name: pid_pbvs}]\n")
    assert config_path("configs/quick.yaml") == Path("configs/quick.yaml")
    assert load_bench_config("configs/quick.yaml").name == "mine"
    assert load_bench_config("quick").name == "quick"  # a bare name is still the package's


def test_an_unknown_name_is_one_line_listing_the_packaged_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for wrong in ("quik", "configs/quik.yaml", str(tmp_path / "nowhere.yaml")):
        with pytest.raises(ValueError) as exc:
            load_bench_config(wrong)
        text = str(exc.value)
        assert "\n" not in text and text.startswith(wrong), text
        assert "packaged: " in text and "quick" in text and "suite" in text, text
    assert config_names() == sorted(p.stem for p in (REPO / "configs").glob("*.yaml"))


def test_list_shows_the_packaged_configs_by_name_outside_a_checkout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    names = [c["config"] for c in configs()]
    assert "quick" in names and "suite" in names and all("/" not in n for n in names)
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "own.yaml").write_text("# Mine.\ncontrollers: [{name: pid_pbvs}]\n")
    assert [c["config"] for c in configs()] == ["configs/own.yaml"]  # a checkout's own first
    with pytest.raises(ValueError, match="no configs"):
        configs(tmp_path / "empty")


def test_the_suite_reference_is_the_working_folders_else_the_packages(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert suite_reference("suite") == (ROOT / "results" / "suite", "the installed package's")
    (tmp_path / "results" / "suite").mkdir(parents=True)
    (tmp_path / "results" / "suite" / "run.json").write_text("{}")
    assert suite_reference("suite") == (Path("results/suite"), "the working folder's")


def test_tuned_files_are_the_packages_outside_a_checkout(tmp_path, monkeypatch):
    """The merged leaderboard's tuning budgets read the committed entries' tuned files."""
    from pipealign.benchmarks.jobs.bench import read_run

    monkeypatch.chdir(tmp_path)
    with models_not_needed():
        committed, _ = read_run(ROOT / "results" / "suite")
    tuned = [c for c in committed.controllers if c.tuned_from]
    assert tuned and all(committed.tuned_file(c) == ROOT / "configs" / c.tuned_from for c in tuned)
    by_name = load_bench_config("paper_tuned")
    assert [by_name.tuned_file(c) for c in by_name.controllers if c.tuned_from] == \
        [ROOT / "configs" / c.tuned_from for c in by_name.controllers if c.tuned_from] != []


def test_missing_models_are_one_line_naming_the_folder_and_how_to_get_it():
    with pytest.raises(ValueError) as exc:
        controller_config("ppo", {"models_dir": "results/models/ppo_suite_tuned_gone"})
    text = str(exc.value).splitlines()[-1]
    assert "models_dir results/models/ppo_suite_tuned_gone: no such folder" in text
    assert "checkout of the repository" in text and "pipealign train" in text
    with pytest.raises(ValueError, match="pipealign train ppo_suite_tuned`"):
        controller_config("ppo", {"models_dir": "/nowhere/ppo_suite_tuned"})
    with models_not_needed():  # a committed entry read to rank another beside it
        assert controller_config("ppo", {"models_dir": "/nowhere/ppo_suite_tuned"}).training_seed == 0
    with pytest.raises(ValueError, match="no such folder"):
        controller_config("ppo", {"models_dir": "/nowhere/ppo_suite_tuned"})  # and on again


def _package_data() -> set[str]:
    """The repository files pyproject.toml's package data puts in the wheel."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11
    setup = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    dirs = setup["package-dir"]
    out = set()
    for package, patterns in setup["package-data"].items():
        top = next(p for p in sorted(dirs, key=len, reverse=True) if package.startswith(p))
        folder = REPO / dirs[top] / Path(*package[len(top) + 1:].split(".")) if package != top \
            else REPO / dirs[top]
        out |= {str(f.relative_to(REPO)) for pat in patterns for f in folder.glob(pat)}
    return out


def test_the_package_data_is_every_config_and_the_suites_small_files():
    data = _package_data()
    every_yaml = {str(p.relative_to(REPO)) for p in (REPO / "configs").rglob("*.yaml")}
    assert every_yaml <= data  # configs include parts/ and tuned/ files by relative path
    assert {f"results/suite/{n}" for n in REFERENCE} <= data
    assert not [f for f in data if f.endswith((".npz", ".html", ".png")) or "models" in f]


def _reuse_compiled_kernels(package: Path) -> None:
    """numba's compiled kernels of the checkout beside the wheel's byte-identical sources, which
    get the checkout's mtimes (a kernel is valid while its source's mtime and size are), as
    .ci/run does: else every kernel compiles again. A kernel missed is compiled, never wrong."""
    for room in ("envs", "controllers", "benchmarks"):
        for kernel in (REPO / room).rglob("*.nb[ic]"):
            twin = package / kernel.relative_to(REPO)
            twin.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(kernel, twin)
        for source in (REPO / room).rglob("*.py"):
            twin = package / source.relative_to(REPO)
            if twin.is_file():
                stat = source.stat()
                os.utime(twin, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def _run(argv, cwd, env, timeout=600):
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow  # a wheel built and installed, a check and 15 episodes: about a minute
def test_the_wheel_checks_and_evaluates_a_controller_in_an_empty_folder(tmp_path):
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                  "-w", str(tmp_path / "dist"), str(REPO)], REPO, os.environ)
    assert built.returncode == 0, built.stderr[-2000:]
    wheel, = (tmp_path / "dist").glob("pipealign-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "pipealign/configs/quick.yaml" in names and "pipealign/configs/parts/controllers.yaml" in names
    assert all(f"pipealign/results/suite/{n}" in names for n in REFERENCE)
    assert not [n for n in names if n.endswith((".npz", ".html", ".png")) or "/models/" in n]
    site = tmp_path / "site"
    done = _run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                 str(wheel)], tmp_path, os.environ)
    assert done.returncode == 0, done.stderr[-2000:]
    _reuse_compiled_kernels(site / "pipealign")
    # The wheel's code ahead of the editable checkout (PYTHONPATH comes before site-packages,
    # where the editable install's finder sits); the environment's dependencies as they are.
    env = {**os.environ, "PYTHONPATH": str(site), "COLUMNS": "120"}
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "law.py").write_text(LAW)
    where = _run([sys.executable, "-c", "import pipealign; print(pipealign.__file__)"], empty, env)
    assert where.stdout.strip() == str(site / "pipealign" / "__init__.py"), where
    cli = [sys.executable, "-m", "pipealign.cli"]
    listed = _run([*cli, "list", "configs"], empty, env)
    assert listed.returncode == 0 and "  quick " in listed.stdout, listed
    wrong = _run([*cli, "bench", "quik"], empty, env)
    assert wrong.returncode == 2 and len(wrong.stderr.strip().splitlines()) == 1, wrong
    models = _run([*cli, "bench", "suite", "--dry-run"], empty, env)
    assert models.returncode == 2 and "models_dir results/models/ppo_suite_tuned: no such folder" \
        in models.stderr and "Traceback" not in models.stderr, models
    check = _run([*cli, "check", "law.py:Law"], empty, env)
    assert check.returncode == 0, check.stdout + check.stderr
    ev = _run([*cli, "evaluate", "law.py:Law", "--scenarios", "1", "--out", "entry", "--no-progress"],
              empty, env)
    assert ev.returncode == 0, ev.stdout[-3000:] + ev.stderr[-3000:]
    assert f"the suite's reference: {site / 'pipealign' / 'results' / 'suite'}/ (the installed " \
           "package's)" in ev.stdout
    assert "| Law |" in (empty / "entry" / "merged_leaderboard.md").read_text()
    assert {p.name for p in empty.iterdir()} - {"__pycache__"} == {"entry", "law.py", "runs"}
