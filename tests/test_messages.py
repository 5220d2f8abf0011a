"""Failures told and one clean line for every mistake (issue 41, items 2 and 5): a run ends
with a line counting its failed episodes and the first one's reason, and exits 1 when an entry
failed every episode; bad input is one line naming what is wrong (exit 2), never a traceback or
a validation dump."""

from __future__ import annotations

import runpy
import traceback

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from pipealign.benchmarks.jobs import evaluate as E
from pipealign.benchmarks.jobs.failures import Failures, reason
from pipealign.cli import main
from pipealign.cli.errors import usage
from pipealign.controllers import controller_class, controller_config, make_controller
from pipealign.controllers.base import ObservationKeyError
from pipealign.controllers.registry import constructor_arguments
from pipealign.envs.pipe_align_env import PipeAlignEnv

THREE = ("import numpy as np\n\n"
         "class ThreeOut:\n    def reset(self):\n        pass\n\n"
         "    def act(self, observation):\n        return np.zeros(3)\n")
MISTYPED = ("import numpy as np\n\n"
            "class Mistyped:\n    def reset(self):\n        pass\n\n"
            "    def act(self, observation):\n        return -observation['centre_pxx']\n")
SUITE = """
name: msgsuite
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 100}
scenarios: {kind: random, n: 1, master_seed: 41, radius_mm: 80, step_radius_mm: 40}
controllers:
  - {name: pid_pbvs}
variants:
  - {label: nominal}
run: {workers: 1, baseline: pid_pbvs, report: suite, bootstrap_samples: 100}
"""


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """``pipealign ARGV`` in this process: its exit status, stdout and stderr."""
    try:
        status = main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code
    got = capsys.readouterr()
    return status, got.out, got.err


def one_line(err: str, *names: str) -> str:
    """``err`` is one line naming each of ``names``: no traceback, no pydantic dump."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "pydantic" not in err and "http" not in err, err
    for name in names:
        assert name in lines[0], (name, err)
    return lines[0]


@pytest.fixture(scope="module")
def rig():
    env = PipeAlignEnv(config={"resolution": 640, "sensing": "fast"})
    env.reset(seed=0)
    return env.rig_model()


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    """A one-episode suite and its committed folder."""
    root = tmp_path_factory.mktemp("msgsuite")
    (root / "suite.yaml").write_text(SUITE)
    (root / "three.py").write_text(THREE)
    assert main(["bench", str(root / "suite.yaml"), "--out", str(root / "committed"),
                 "--store", str(root / "store"), "--no-progress"]) == 0
    return root


# ------------------------------------------------------------------ a failure's reason


def test_a_failure_reason_is_one_readable_line_not_a_traceback():
    try:  # a real traceback: frames, their code, then the error
        raise ValueError("act returned shape (3,), want (2,)")
    except ValueError:
        text = traceback.format_exc()
    assert "File" in text and reason(text) == "act returned shape (3,), want (2,)"
    assert reason("pipealign.benchmarks.running.episode.ControllerFault: act took longer than "
                  "1 s (run.call_timeout_s)") == "act took longer than 1 s (run.call_timeout_s)"
    assert reason("KeyError: 'k'") == "KeyError: 'k'"  # another error keeps its class
    assert reason("ValueError: invalid config:\n  a.b: wrong") == "invalid config: a.b: wrong"
    died = "the worker process died (exit code 1) running this episode"
    assert reason(died) == died


def test_failures_are_counted_by_entry_and_an_entry_that_failed_every_episode_is_named():
    rows = [{"controller": c, "variant": "nominal", "scenario": f"s{i}", "failed": failed,
             "failure": "ValueError: act returned shape (3,), want (2,)" if failed else ""}
            for c, failed in (("good", False), ("half", True), ("half", False), ("dead", True),
                              ("dead", "True")) for i in (0,)]
    f = Failures.of_rows(rows)
    assert (f.failed, f.episodes, f.all_failed()) == (3, 5, ["dead"])
    assert f.line() == ("3 of 5 episodes failed (half 1 of 2, dead 2 of 2); the first: act "
                        "returned shape (3,), want (2,) (half, nominal, s0)")
    assert f.verdict().startswith("every episode of dead failed (2 of 2); the first: act returned")
    ok = Failures.of_results({("nominal", "good", "s0", 0): {"ok": True}})
    assert ok.verdict() is None and ok.line() == "none of 1 episodes failed"


# ------------------------------------------------------------------ what a controller is told


def test_a_command_of_the_wrong_shape_is_named(rig, tmp_path):
    (tmp_path / "three.py").write_text(THREE)
    ctl = make_controller(f"{tmp_path}/three.py:ThreeOut", rig)
    obs = {"centre_mm": np.zeros(2, np.float32), "valid": np.array([1], np.int8)}
    with pytest.raises(ValueError, match=r"^act returned shape \(3,\), want \(2,\)$"):
        ctl.act(obs)
    ctl.inner.act = lambda observation: None
    with pytest.raises(ValueError, match="act returned None"):
        ctl.act(obs)
    ctl.inner.act = lambda observation: [[1.0, 2.0]]  # two numbers in any shape, as the env takes
    assert ctl.act(obs).tolist() == [[1.0, 2.0]]


def test_a_mistyped_observation_key_names_the_key_and_lists_the_keys(rig, tmp_path):
    (tmp_path / "mistyped.py").write_text(MISTYPED)
    ctl = make_controller(f"{tmp_path}/mistyped.py:Mistyped", rig)
    obs = {"centre_mm": np.zeros(2, np.float32), "valid": np.array([1], np.int8)}
    with pytest.raises(KeyError) as e:  # still a KeyError for the law's own except clauses
        ctl.act(obs)
    assert isinstance(e.value, ObservationKeyError)
    assert str(e.value) == ("the observation has no key 'centre_pxx' (did you mean 'centre_mm'?); "
                            "its keys: centre_mm, valid")
    with pytest.raises(ObservationKeyError, match="no key 'centre_pxx'"):
        ctl.raw_act(obs)  # pipealign check's path too


def test_a_constructor_that_cannot_be_called_names_the_signatures_accepted(tmp_path):
    (tmp_path / "ctor.py").write_text("class Ctor:\n    def __init__(self, a, b, c):\n        pass\n\n"
                                      "    def reset(self):\n        pass\n\n"
                                      "    def act(self, observation):\n        return [0, 0]\n")
    with pytest.raises(ValueError) as e:
        controller_class(f"{tmp_path}/ctor.py:Ctor")
    one_line(str(e.value), "Ctor(a, b, c)", "missing a required argument: 'c'",
             "(rig, config), (rig), (config) or ()")

    class Fine:
        def __init__(self, rig, config, extra=1):
            pass

    class Wrong:
        def __init__(self, rig, *, must):
            pass

    assert constructor_arguments(Fine, "r", "c") == ("r", "c")
    with pytest.raises(TypeError, match=r"Wrong\(rig, \*, must\).*takes \(rig, config\)"):
        constructor_arguments(Wrong, "r", "c")


def test_an_unknown_config_key_is_one_line_naming_the_fields():
    with pytest.raises(ValueError) as e:
        controller_config("pid_pbvs", {"kpp": 3, "kp": -1})
    line = one_line(str(e.value), "pid_pbvs.kpp: unknown key; allowed: ", "kp", "ki",
                    "pid_pbvs.kp: Input should be greater than 0")
    assert line.startswith("invalid controller config: ")


def test_main_gives_a_validation_error_that_escaped_its_wording_one_line():
    class M(BaseModel):
        k: int

    with pytest.raises(ValidationError) as e:
        M(k="x", other=1)
    assert usage(e.value) == "k: Input should be a valid integer, unable to parse string as an integer"
    assert usage(ValueError("--x: bad")) == "--x: bad"


# ------------------------------------------------------------------ the verbs' lines


def test_evaluate_and_check_refuse_an_unknown_config_key_in_one_line(capsys, tmp_path):
    status, _, err = run_cli(capsys, "evaluate", "pid_pbvs", "--config", '{"kpp": 3}',
                             "--out", str(tmp_path / "e"), "--no-progress")
    assert status == 2
    one_line(err, "pipealign evaluate: error:", "pid_pbvs.kpp: unknown key; allowed:", "kp")
    assert not (tmp_path / "e").exists()  # refused before anything ran
    status, out, err = run_cli(capsys, "check", "pid_pbvs", "--config", '{"kpp": 3}')
    assert status == 2 and out == ""
    one_line(err, "pipealign check: error:", "pid_pbvs.kpp: unknown key")


def test_compare_names_the_columns_when_the_metric_is_none(capsys, tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "summary.csv").write_text("variant,controller,score_iqm\nnominal,mpc,0.9\n")
    status, out, err = run_cli(capsys, "compare", str(tmp_path / "run"), "--metric", "score")
    assert status == 2 and out == ""
    one_line(err, "'score' is not a column", "did you mean 'score_iqm'",
             "its columns: variant, controller, score_iqm")
    assert run_cli(capsys, "compare", str(tmp_path / "run"), "--metric", "score_iqm")[0] == 0


def test_leaderboard_says_a_missing_folder_does_not_exist(capsys, tmp_path):
    status, _, err = run_cli(capsys, "leaderboard", str(tmp_path), str(tmp_path / "nope"))
    assert status == 2
    one_line(err, f"{tmp_path / 'nope'}: the folder does not exist")
    status, _, err = run_cli(capsys, "leaderboard", str(tmp_path / "gone"), str(tmp_path))
    assert status == 2 and "gone: the folder does not exist" in err


FAILED = "ValueError: act returned shape (3,), want (2,)"


def _rows(failed: list[bool]) -> list[dict]:
    return [{"controller": "ThreeOut", "variant": "nominal", "scenario": f"random-000{i}",
             "failed": f, "failure": FAILED if f else ""} for i, f in enumerate(failed)]


@pytest.mark.parametrize("failed, status", [([True, True], 1), ([False, True], 0), ([False], 0)])
def test_evaluate_ends_with_the_failures_and_exits_1_when_every_episode_failed(
        capsys, monkeypatch, tmp_path, failed, status):
    def evaluate(*a, **k):
        return E.Evaluation(tmp_path, "ThreeOut", _rows(failed), "x\n| task |\n\nrest")

    monkeypatch.setattr(E, "evaluate", evaluate)
    got, out, err = run_cli(capsys, "evaluate", "pid_pbvs", "--out", str(tmp_path / "e"))
    assert got == status
    n = sum(failed)
    assert f"({len(failed)} episodes of ThreeOut, {n} failed; merged_leaderboard.md)" in out
    if status:
        one_line(err, "pipealign evaluate: error: every episode of ThreeOut failed (2 of 2); the "
                 "first: act returned shape (3,), want (2,) (ThreeOut, nominal, random-0000)")
    elif n:
        assert out.strip().splitlines()[-1] == (
            "1 of 2 episodes failed (ThreeOut 1 of 2); the first: act returned shape (3,), want "
            "(2,) (ThreeOut, nominal, random-0001)") and err == ""
    else:
        assert "the first" not in out and err == ""


def test_bench_exits_1_when_an_entry_failed_every_episode(capsys, monkeypatch, tmp_path):
    from pipealign.benchmarks.jobs import bench

    tb = f'Traceback (most recent call last):\n  File "x.py", line 1, in act\n    boom()\n{FAILED}\n'
    results = {("nominal", "pid_pbvs", "random-0000", 0): {"ok": True},
               ("nominal", "ThreeOut", "random-0000", 0): {"ok": False, "traceback": tb}}
    monkeypatch.setattr(bench, "run_bench", lambda *a, **k: (results, []))
    monkeypatch.setattr(bench, "markdown_table", lambda *a: "| table |")
    status, out, err = run_cli(capsys, "bench", "configs/quick.yaml", "--out", str(tmp_path / "o"),
                               "--store", str(tmp_path / "s"), "--no-progress")
    assert status == 1 and "(2 episodes, 1 failed; report.html)" in out
    one_line(err, "pipealign bench: error: every episode of ThreeOut failed (1 of 1); the first: "
             "act returned shape (3,), want (2,) (ThreeOut, nominal, random-0000)")


@pytest.mark.slow
def test_evaluate_of_a_controller_returning_three_numbers_exits_1_with_the_reason(capsys, suite):
    """The issue's case end to end: every episode fails, the folder is still written."""
    status, out, err = run_cli(capsys, "evaluate", f"{suite}/three.py:ThreeOut",
                               "--suite", str(suite / "suite.yaml"), "--results",
                               str(suite / "committed"), "--out", str(suite / "three"),
                               "--store", str(suite / "store"), "--no-progress")
    assert status == 1
    assert "(1 episodes of ThreeOut, 1 failed; merged_leaderboard.md)" in out
    assert err.strip().splitlines()[-1] == (
        "pipealign evaluate: error: every episode of ThreeOut failed (1 of 1); the first: act "
        "returned shape (3,), want (2,) (ThreeOut, nominal, random-0000)")
    assert (suite / "three" / "merged_leaderboard.md").is_file()


@pytest.mark.slow
def test_pipealign_evaluate_in_a_script_without_the_guard_runs_in_this_process(suite):
    import subprocess
    import sys

    (suite / "noguard.py").write_text(
        "import pipealign\n"
        f"ev = pipealign.evaluate({str(suite / 'three.py') + ':ThreeOut'!r}, "
        f"{str(suite / 'suite.yaml')!r}, {str(suite / 'ng')!r}, results={str(suite / 'committed')!r}, "
        f"store={str(suite / 'store')!r}, workers=2)\n"
        "print('rows', len(ev.rows), ev.rows[0]['failure'])\n")
    done = subprocess.run([sys.executable, str(suite / "noguard.py")], capture_output=True,
                          text=True, timeout=300, cwd=suite)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "runs in this process (1 worker)" in done.stderr and "died" not in done.stdout
    assert "act returned shape (3,), want (2,)" in done.stdout


def test_check_ends_with_the_first_failure_s_reason(capsys, monkeypatch, tmp_path):
    from pipealign.benchmarks.jobs import check as C

    (tmp_path / "three.py").write_text(THREE)
    spec = f"{tmp_path}/three.py:ThreeOut"
    checks = C.run_checks(spec)  # in this process; the verb runs the same in a worker
    monkeypatch.setattr(C, "supervised_checks", lambda *a: checks)
    status, out, _ = run_cli(capsys, "check", spec)
    assert status == 1
    last = out.strip().splitlines()[-1]
    assert "4 of 7 checks failed (finite commands" in last
    assert "the first: finite commands: the episode raised: act returned shape (3,) at step 0" in last
    assert "WrongShape" not in out  # the reason, not the class of the harness's error
    monkeypatch.setattr(C, "supervised_checks", lambda *a: C.run_checks("no_such_module_x:Y"))
    status, out, err = run_cli(capsys, "check", "no_such_module_x:Y")
    assert status == 2 and out == ""  # a spec that names nothing is bad input, as for evaluate
    one_line(err, "pipealign check: error: controller 'no_such_module_x:Y'", "does not import")


# ------------------------------------------------------------------ pipealign.evaluate in a script


@pytest.mark.parametrize("guarded", [False, True])
def test_a_script_without_the_main_guard_is_seen(tmp_path, guarded):
    body = "from pipealign.benchmarks.jobs.evaluate import unguarded_main_script as u\n"
    body += ("if __name__ == '__main__':\n    seen = u()\n" if guarded else "seen = u()\n")
    body += "def later():\n    return u()\ninside = later()\n"  # a call through a function
    (tmp_path / "script.py").write_text(body)
    got = runpy.run_path(str(tmp_path / "script.py"), run_name="__main__")
    assert got["seen"] is (not guarded)
    assert got["inside"] is True  # the module-level line that called it is unguarded
    assert E.unguarded_main_script() is False  # pytest's own main module has its guard
