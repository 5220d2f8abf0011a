"""Controllers from outside the package (controllers/registry.py), their conformance checks
(pipealign check) and an entry evaluated beside a suite's committed entries (pipealign evaluate)."""

import csv
import json
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.jobs import check as C
from pipealign.benchmarks.jobs import evaluate as E
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main
from pipealign.controllers import REGISTRY, Controller, controller_class, make_controller
from pipealign.controllers import registry as P
from pipealign.envs.pipe_align_env import PipeAlignEnv

ROOT = Path(__file__).resolve().parents[1]
LEADLAG = f"{ROOT}/examples/leadlag_controller.py:LeadLag"
LQR_SRC = ROOT / "examples" / "pipealign_lqr" / "src"
BROKEN = f"{ROOT}/tests/data/broken_controllers.py"


@pytest.fixture
def lqr_importable(monkeypatch):
    monkeypatch.syspath_prepend(str(LQR_SRC))


def _episode_error(ctl) -> float:
    env = PipeAlignEnv(config={"preset": "lunette", "resolution": 640, "sensing": "fast",
                               "horizon_steps": 250})
    obs, info = env.reset(seed=0, options={"scenario": {"id": "a", "initial_offset_mm": [150, -90]}})
    ctl.reset()
    for _ in range(250):
        obs, _, _, _, info = env.step(ctl.act(obs))
    return info["true_error_mm"]


def test_a_file_a_module_and_an_entry_point_each_name_a_controller(lqr_importable, monkeypatch):
    leadlag = controller_class(LEADLAG)
    assert issubclass(leadlag, Controller) and leadlag.name == "leadlag"  # a plain class, adapted
    lqr = controller_class("pipealign_lqr.lqr:LQR")
    assert lqr.__name__ == "LQR"  # a Controller subclass, as it is
    fake = [EntryPoint("lqr-fake", "pipealign_lqr.lqr:LQR", P.GROUP)]
    monkeypatch.setattr(P, "entry_points", lambda group: fake if group == P.GROUP else [])
    assert controller_class("lqr-fake") is lqr
    rig = PipeAlignEnv(config={"resolution": 640, "sensing": "fast"}).rig_model()
    for spec in (LEADLAG, "pipealign_lqr.lqr:LQR"):
        assert _episode_error(make_controller(spec, rig)) < 1.0  # they servo the pipe home
    with pytest.raises(ValueError, match="LeadLag.k: Input should be greater than 0"):
        make_controller(LEADLAG, rig, {"k": -1})  # its own Config validates


@pytest.mark.parametrize("spec, message", [
    ("nosuch", "unknown 'nosuch'; choose one of .*pid_pbvs.*module:Class"),
    ("tests/data/none.py:X", "no file tests/data/none.py"),
    (f"{BROKEN}:Missing", "has no 'Missing'"),
    (f"{BROKEN}:NoAct", r"NoAct is no controller: it needs reset\(\) and act\(observation\) "
                        r"\(missing: act\)"),
    (f"{BROKEN}:not_a_class", "is not a class"),
    ("no_such_module_x:Y", "module 'no_such_module_x' does not import"),
    ("a:b:c-d", "expected module:Class"),
])
def test_a_bad_spec_fails_in_one_line_naming_it(spec, message):
    with pytest.raises(ValueError, match=message) as e:
        controller_class(spec)
    assert "\n" not in str(e.value) and spec.split(":")[0] in str(e.value)


def test_a_file_that_does_not_import_names_the_file_and_the_error(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("class Broken(:\n    pass\n")
    with pytest.raises(ValueError, match=r"bad.py does not import \(SyntaxError"):
        controller_class(f"{bad}:Broken")


def test_importing_pipealign_imports_no_plugin():
    code = ("import sys, pipealign, pipealign.controllers, pipealign.benchmarks.spec.config; "
            "print(sorted(m for m in sys.modules if m.startswith(('pipealign_plugin', 'pipealign_lqr'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(LQR_SRC), "PATH": ""})
    assert out.stdout.strip() == "[]"


def test_a_config_names_a_file_controller_and_two_workers_run_it(tmp_path):
    (tmp_path / "c.yaml").write_text(f"""
name: plug
env: {{preset: lunette, resolution: 640, sensing: fast, horizon_steps: 200}}
scenarios: {{kind: random, n: 2, master_seed: 5, radius_mm: 60, step_radius_mm: 30}}
controllers:
  - {{name: "{LEADLAG}", config: {{k: 4.0}}}}
  - {{name: pid_pbvs}}
run: {{workers: 2, baseline: pid_pbvs, bootstrap_samples: 200}}
""")
    assert main(["bench", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "o"),
                 "--store", str(tmp_path / "s"), "--no-progress"]) == 0
    rows = list(csv.DictReader((tmp_path / "o" / "episodes.csv").open()))
    assert {r["controller"] for r in rows} == {"leadlag", "pid_pbvs"}
    assert all(r["failed"] == "False" for r in rows)


def test_check_passes_the_examples_and_names_the_check_each_broken_one_fails(lqr_importable, capsys):
    for spec in (LEADLAG, "pipealign_lqr.lqr:LQR", "pid_pbvs"):
        checks = C.run_checks(spec)
        assert all(c.ok for c in checks), [c.line() for c in checks if not c.ok]
        assert [c.name for c in checks] == ["builds", "observations only", "finite commands",
                                            "within the drive's limits", "reset restores it",
                                            "compute time", "survives lost frames",
                                            "leaves its observation intact"]
    for name, failing in (("ReturnsNaN", "finite commands"), ("RaisesInAct", "finite commands"),
                          ("KeepsStateAcrossReset", "reset restores it")):
        checks = {c.name: c for c in C.run_checks(f"{BROKEN}:{name}")}
        assert not checks[failing].ok, name
        assert main(["check", f"{BROKEN}:{name}"]) == 1
        out = capsys.readouterr().out
        assert f"FAIL  {failing}:" in out
    assert "the law divided by zero" in {c.name: c for c in C.run_checks(f"{BROKEN}:RaisesInAct")}[
        "finite commands"].detail
    assert not {c.name: c for c in C.run_checks("time_optimal_oracle")}["observations only"].ok


def test_an_adapted_controller_resets_its_inner_state_and_never_returns_non_finite():
    rig = PipeAlignEnv(config={"resolution": 640, "sensing": "fast"}).rig_model()
    ctl = make_controller(f"{BROKEN}:ReturnsNaN", rig)
    obs = {"centre_mm": np.zeros(2, np.float32), "valid": np.array([1], np.int8)}
    assert np.all(np.isfinite(ctl.act(obs)))  # the base class's guard still holds
    assert REGISTRY[f"{BROKEN}:ReturnsNaN"] is type(ctl)


SUITE = """
name: tinysuite
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 200}
scenarios: {kind: random, n: 3, master_seed: 41, radius_mm: 80, step_radius_mm: 40}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
variants:
  - {label: nominal}
  - {label: laggy, conditions: {seed: 2, latency_steps: [1, 2]}}
run: {workers: 1, baseline: pid_pbvs, report: suite, bootstrap_samples: 300}
"""


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite")
    (root / "tinysuite.yaml").write_text(SUITE)
    assert main(["bench", str(root / "tinysuite.yaml"), "--out", str(root / "committed"),
                 "--store", str(root / "store"), "--no-progress"]) == 0
    return root


def _cells(path: Path, entries: set[str]) -> dict:
    rows = csv.DictReader(path.open())
    return {(r["task"], r["controller"]): (r["score"], r["score_ci_low"], r["score_ci_high"])
            for r in rows if r["controller"] in entries}


def test_evaluate_ranks_an_entry_beside_the_committed_ones_without_rerunning_them(tiny_suite, monkeypatch):
    root = tiny_suite
    ran = []
    real = E.runner.run

    def spy(cfg, *a, **k):
        ran.append([c.key for c in cfg.controllers])
        return real(cfg, *a, **k)

    monkeypatch.setattr(E.runner, "run", spy)
    ev = E.evaluate(LEADLAG, root / "tinysuite.yaml", root / "entry", results=root / "committed",
                    store=root / "store")
    assert ran == [["leadlag"]]  # only the entry ran
    bounds = {(r["variant"], r["scenario"]): r["oracle_settling_s"]
              for r in csv.DictReader((root / "committed" / "episodes.csv").open())}
    assert all(bounds[(r["variant"], r["scenario"])] == f"{r['oracle_settling_s']:.6f}" for r in ev.rows)
    assert len(ev.rows) == 6 and {r["controller"] for r in ev.rows} == {"leadlag"}
    committed = _cells(root / "committed" / "leaderboard.csv", {"pid_pbvs", "mpc"})
    merged = _cells(root / "entry" / "merged_leaderboard.csv", {"pid_pbvs", "mpc"})
    assert merged == committed  # every committed cell as committed, the aggregate included
    assert _cells(root / "entry" / "merged_leaderboard.csv", {"leadlag"})
    old = list(csv.DictReader((root / "committed" / "discrimination.csv").open()))
    new = list(csv.DictReader((root / "entry" / "merged_discrimination.csv").open()))
    assert new[:len(old)] == old  # the committed pairs keep their family and verdicts
    added = new[len(old):]
    assert {(r["task"], r["controller_a"], r["controller_b"]) for r in added} == {
        (t, c, "leadlag") for t in ("nominal", "laggy") for c in ("pid_pbvs", "mpc")}
    run = json.loads((root / "entry" / "run.json").read_text())["entry"]
    assert run["spec"] == LEADLAG and run["uses_ground_truth"] is False and len(run["source_sha256"]) == 64
    assert run["suite"]["config_hash"] == load_bench_config(root / "tinysuite.yaml").config_hash
    # Merging again from the folders alone gives the same leaderboard.
    assert E.merge(load_bench_config(root / "tinysuite.yaml"), [root / "committed", root / "entry"]) \
        == (root / "entry" / "merged_leaderboard.md").read_text()
    # A slice recomputes every committed cell on its scenarios, and says so.
    sl = E.evaluate(LEADLAG, root / "tinysuite.yaml", root / "slice", results=root / "committed",
                    store=root / "store", scenarios=1, label="leadlag-1")
    assert "a slice of 1 scenarios" in sl.leaderboard and len(sl.rows) == 2


def test_evaluate_refuses_what_would_make_the_row_dishonest(tiny_suite, tmp_path):
    root = tiny_suite
    tuned = tmp_path / "t.yaml"
    tuned.write_text(f"controller: {LEADLAG}\nparams: {{k: 3.0}}\n"
                     "study: {tuning_split: {master_seed: 41}}\n")
    with pytest.raises(ValueError, match="tuned on master seed 41, the evaluation split"):
        E.evaluate(LEADLAG, root / "tinysuite.yaml", tmp_path / "e", results=root / "committed",
                   tuned=tuned, store=root / "store")
    with pytest.raises(ValueError, match="'mpc' is a committed entry"):
        E.evaluate("mpc", root / "tinysuite.yaml", tmp_path / "e", results=root / "committed",
                   store=root / "store")
    other = tmp_path / "tinysuite.yaml"
    other.write_text(SUITE.replace("master_seed: 41", "master_seed: 42"))
    with pytest.raises(ValueError, match="made from another suite config"):
        E.evaluate(LEADLAG, other, tmp_path / "e", results=root / "committed", store=root / "store")


def test_an_installed_plugins_entry_point_is_checked_and_evaluated_by_name(tmp_path):
    try:
        installed = "lqr" in P.installed_names()
    except Exception:  # noqa: BLE001
        installed = False
    if not installed:
        pytest.skip("examples/pipealign_lqr is not installed (CI installs it)")
    out = subprocess.run([sys.executable, "-m", "pipealign.cli", "check", "lqr"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "every check passed" in out.stdout
    # And it takes its row on a two-scenario slice of the committed suite.
    ev = E.evaluate("lqr", ROOT / "configs" / "suite.yaml", tmp_path / "lqr", scenarios=2,
                    results=ROOT / "results" / "suite", store=tmp_path / "store")
    assert ev.label == "lqr" and "| lqr |" not in ev.leaderboard.split("\n")[0]
    assert "lqr" in ev.leaderboard and all(not r["failed"] for r in ev.rows)


def test_the_python_api_takes_a_class_defined_in_a_notebook(tiny_suite):
    class Hold:  # defined here, as in a notebook cell: no worker could import it
        name = "hold"

        def reset(self):
            pass

        def act(self, observation):
            return np.clip(-3.0 * np.asarray(observation["centre_mm"], float), -100, 100)

    import pipealign

    root = tiny_suite
    ev = pipealign.evaluate(Hold, root / "tinysuite.yaml", root / "hold", results=root / "committed",
                            store=root / "store", workers=2)
    assert ev.label == "hold" and len(ev.rows) == 6 and "| hold |" not in ev.leaderboard.split("\n")[0]
    assert "hold" in (root / "hold" / "merged_leaderboard.md").read_text()


def test_check_names_a_wrong_shape_and_a_plain_class_takes_its_config_alone(tmp_path):
    (tmp_path / "shapes.py").write_text(
        "import numpy as np\n\n"
        "class Three:\n    def reset(self):\n        pass\n\n"
        "    def act(self, observation):\n        return np.zeros(3)\n\n"
        "class ConfigOnly:\n    def __init__(self, config):\n        self.config = config\n\n"
        "    def reset(self):\n        pass\n\n"
        "    def act(self, observation):\n        return np.zeros(2)\n")
    checks = {c.name: c for c in C.run_checks(f"{tmp_path}/shapes.py:Three")}
    assert not checks["finite commands"].ok and "shape (3,)" in checks["finite commands"].detail
    ctl = make_controller(f"{tmp_path}/shapes.py:ConfigOnly",
                          PipeAlignEnv(config={"resolution": 640, "sensing": "fast"}).rig_model())
    assert ctl.inner.config is ctl.config  # given the config, not the rig


def test_an_edited_plugin_file_changes_the_config_hash(tmp_path):
    law = tmp_path / "law.py"
    law.write_text("class Law:\n    def reset(self):\n        pass\n\n"
                   "    def act(self, observation):\n        return [0.0, 0.0]\n")
    doc = {"name": "h", "env": {"sensing": "fast", "resolution": 640},
           "scenarios": {"kind": "random", "n": 1, "master_seed": 3},
           "controllers": [{"name": f"{law}:Law"}]}
    from pipealign.benchmarks.spec.config import BenchConfig

    first = BenchConfig.model_validate(doc).config_hash
    law.write_text(law.read_text().replace("0.0, 0.0", "1.0, 0.0"))
    P.REGISTRY.pop(f"{law}:Law")  # a new process would load the edited file
    import sys as _sys

    _sys.modules.pop(next(m for m in _sys.modules if m.startswith("pipealign_plugin_law_")))
    assert BenchConfig.model_validate(doc).config_hash != first  # its stored episodes rerun
