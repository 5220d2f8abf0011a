"""A controller cannot hang, end or corrupt a run (benchmarks/running/episode.py's
ControllerCalls, workers.py's EpisodeWorkers): a call past its limit, a ``sys.exit``, its own
``KeyboardInterrupt``, a worker that dies and an in-place write into the observation each fail
(or leave untouched) one episode, in ``bench``, ``check`` and ``evaluate``; a real Ctrl-C still
stops the run, and no process of a run outlives its main process. The hostile controllers are
in tests/data/hostile_controllers.py; runs that need processes of their own run in a fresh
interpreter, in a session of its own, under a timeout."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.jobs import check as C
from pipealign.benchmarks.jobs import evaluate as E
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = f"{ROOT}/tests/data/hostile_controllers.py"

TINY = """
name: attacks
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: HORIZON}
scenarios: {kind: random, n: N, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
CONTROLLERS
run: {workers: WORKERS, baseline: BASELINE, bootstrap_samples: 200, call_timeout_s: LIMIT}
"""


def config(tmp_path, controllers, *, n=1, workers=1, limit=1, horizon=150, name="attacks.yaml"):
    """A tiny bench config; a controller named ``:Class`` is one of the hostile file's."""
    names = [f"{HOSTILE}{c}" if c.startswith(":") else c for c in controllers]
    text = (TINY.replace("CONTROLLERS", "\n".join(f"  - {{name: {json.dumps(c)}}}" for c in names))
            .replace("BASELINE", controllers[0].lstrip(":")).replace("WORKERS", str(workers))
            .replace("LIMIT", str(limit)).replace("HORIZON", str(horizon)).replace("N", str(n)))
    path = tmp_path / name
    path.write_text(text)
    return path


def by_controller(results: dict) -> dict:
    out: dict = {}
    for key, res in results.items():
        out.setdefault(key[1], []).append(res)
    return out


def last_line(res: dict) -> str:
    return res["traceback"].strip().splitlines()[-1]


def spawn(tmp_path, script: str) -> subprocess.Popen:
    """``script`` in a fresh interpreter, in a session of its own (its pid is its group's)."""
    (tmp_path / "job.py").write_text(textwrap.dedent(script))
    return subprocess.Popen([sys.executable, str(tmp_path / "job.py")], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def reap(proc: subprocess.Popen) -> None:
    """Wait for a killed main process without reading its pipes: an orphan would hold them open
    (the test must fail on what is left, not hang on it)."""
    proc.wait(timeout=30)
    proc.stdout.close()
    proc.stderr.close()


def finish(proc: subprocess.Popen, timeout: float = 240) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        raise AssertionError(f"hung for {timeout} s; stderr:\n{err[-3000:]}") from None
    return proc.returncode, out, err


def group(pgid: int) -> list[int]:
    """The live processes of process group ``pgid`` (zombies are dead: left out)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            found.append(int(entry))
    return found


# ------------------------------------------------------------------ in this process (1 worker)

def test_a_call_past_its_limit_fails_its_episode_and_the_alarm_is_cleared(tmp_path):
    before = signal.getsignal(signal.SIGALRM)
    path = config(tmp_path, ["pid_pbvs", ":Hangs", ":HangsLater"])
    cfg = load_bench_config(path)
    # how a run is done, as run.workers: the episodes' key is the same under any limit
    assert cfg.config_hash == load_bench_config(path, ["run.call_timeout_s=10"]).config_hash
    assert "call_timeout_s" not in load_bench_config(path, ["run.call_timeout_s=10"]).record()["run"]
    res = by_controller(runner.run(cfg, tmp_path / "store", progress=False))
    assert [r["ok"] for r in res["pid_pbvs"]] == [True]
    for name in ("Hangs", "HangsLater"):
        (r,) = res[name]
        assert not r["ok"] and last_line(r).endswith(
            "ControllerFault: act took longer than 1 s (run.call_timeout_s)")
        assert "hostile_controllers.py" in r["traceback"]  # where the call was stuck
    assert signal.getsignal(signal.SIGALRM) is before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_an_exit_or_an_interrupt_of_the_controller_fails_its_episode(tmp_path):
    cfg = load_bench_config(config(tmp_path, ["pid_pbvs", ":Exits", ":Interrupts"]))
    res = by_controller(runner.run(cfg, tmp_path / "store", progress=False))  # returns
    assert res["pid_pbvs"][0]["ok"]
    assert "act raised SystemExit(3): a controller call must return" in last_line(res["Exits"][0])
    assert "act raised KeyboardInterrupt (no Ctrl-C" in last_line(res["Interrupts"][0])
    assert "sys.exit(3)" in res["Exits"][0]["traceback"]  # the controller's own frame


def test_an_in_place_write_into_the_observation_changes_nothing_recorded(tmp_path):
    cfg = load_bench_config(config(tmp_path, [":Proportional", ":WritesItsObservation"]))
    res = by_controller(runner.run(cfg, tmp_path / "store", progress=False))
    (plain,), (writer,) = res["Proportional"], res["WritesItsObservation"]
    assert plain["ok"] and writer["ok"]
    measured = writer["arrays"]["measured_centre_mm"]
    assert np.abs(measured).max() > 10  # not zeroed
    for k, v in plain["arrays"].items():  # the same law: the same episode, to the bit
        if k != "compute_s":
            assert np.array_equal(v, writer["arrays"][k]), k


def test_check_names_the_limit_the_exit_and_the_write():
    def failed(spec, **kw):
        return {c.name: c.detail for c in C.run_checks(f"{HOSTILE}:{spec}", **kw) if not c.ok}

    hang = failed("Hangs", call_timeout_s=1)
    assert hang["finite commands"] == ("the episode raised: act took longer than 1 s (the limit "
                                       "of a controller call; run.call_timeout_s in a benchmark)")
    assert "survives lost frames" in hang
    assert "SystemExit(3)" in failed("Exits")["finite commands"]
    wrote = failed("WritesItsObservation")["leaves its observation intact"]
    assert wrote.startswith("act wrote into observation['centre_mm'] (check, step 0)")
    assert "leaves its observation intact" not in failed("Proportional")


def test_check_on_the_command_line_names_the_exit(capsys):
    assert main(["check", f"{HOSTILE}:Exits"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  finite commands: the episode raised: act raised SystemExit(3)" in out


SUITE = """
name: tinysuite
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 200}
scenarios: {kind: random, n: 2, master_seed: 41, radius_mm: 80, step_radius_mm: 40}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
variants:
  - {label: nominal}
run: {workers: 1, baseline: pid_pbvs, report: suite, bootstrap_samples: 300, call_timeout_s: 1}
"""


@pytest.mark.slow
def test_evaluate_fails_a_hanging_entry_and_ranks_it(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(SUITE)
    assert main(["bench", str(suite), "--out", str(tmp_path / "committed"),
                 "--store", str(tmp_path / "store"), "--no-progress"]) == 0
    ev = E.evaluate(f"{HOSTILE}:HangsLater", suite, tmp_path / "entry",
                    results=tmp_path / "committed", store=tmp_path / "store")
    assert [r["failure"] for r in ev.rows] == [
        "pipealign.benchmarks.running.episode.ControllerFault: act took longer than 1 s "
        "(run.call_timeout_s)"] * 2


# ------------------------------------------------------------------ processes of their own

SCRIPT = """
import json, sys
sys.path.insert(0, {root!r})
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.spec.config import load_bench_config

if __name__ == "__main__":
    cfg = load_bench_config({cfg!r})
    res = runner.run(cfg, {store!r}, workers=2, progress=False)
    with runner.EpisodePool(2) as pool:  # tune's and the curves' pool
        mapped = pool.map(runner.tasks(cfg))
    def row(r):
        return r["traceback"].strip().splitlines()[-1] if not r["ok"] else "ok"
    print(json.dumps({{"run": {{"|".join(map(str, k)): row(r) for k, r in res.items()}},
                       "map": [row(r) for r in mapped]}}))
"""


def test_a_dying_worker_and_a_call_stuck_in_c_each_fail_one_episode(tmp_path):
    cfg = config(tmp_path, ["pid_pbvs", ":KillsItsWorker", ":HoldsTheGil", ":Hangs"], workers=2)
    code, out, err = finish(spawn(tmp_path, SCRIPT.format(root=str(ROOT), cfg=str(cfg),
                                                          store=str(tmp_path / "store"))))
    assert code == 0, err[-3000:]
    doc = json.loads(out.strip().splitlines()[-1])
    rows = {}
    for key, line in doc["run"].items():
        rows.setdefault(key.split("|")[1], set()).add(line)
    assert rows["pid_pbvs"] == {"ok"}
    assert rows["KillsItsWorker"] == {"the worker process died (exit code 3) running this episode"}
    assert rows["HoldsTheGil"] == {"act took longer than 1 s (run.call_timeout_s) and never "
                                   "returned to Python: the worker running act was stopped"}
    assert rows["Hangs"] == {"pipealign.benchmarks.running.episode.ControllerFault: act took "
                             "longer than 1 s (run.call_timeout_s)"}
    assert doc["map"] == list(doc["run"].values())  # the same, in task order
    # The episodes the deaths did not touch are those of one worker, to the bit.
    alone = load_bench_config(config(tmp_path, ["pid_pbvs"], name="alone.yaml"))
    one = runner.run(alone, tmp_path / "one", workers=1, progress=False)
    two = runner.run(alone.model_copy(), tmp_path / "store", progress=False)  # read, not rerun
    for key, res in one.items():
        for k, v in res["arrays"].items():
            if k != "compute_s":
                assert np.array_equal(v, two[key]["arrays"][k]), (key, k)


BENCH = """
import sys
sys.path.insert(0, {root!r})
from pipealign.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", {cfg!r}, "--out", {out!r}, "--store", {store!r}, "--no-progress"]))
"""


def _started_workers(proc, tmp_path, wanted: int, timeout: float = 120) -> list[int]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        procs = group(proc.pid)
        if len(procs) >= wanted:
            return procs
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    raise AssertionError(f"the run's processes did not start: {group(proc.pid)}")


def assert_no_orphans(proc, procs: list[int]) -> None:
    """SIGKILL the main process alone; 5 s later no process of its group may be left."""
    os.kill(proc.pid, signal.SIGKILL)
    reap(proc)
    time.sleep(5)
    left = group(proc.pid)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert left == [], f"{left} of {procs} outlived the main process"


def test_no_process_outlives_a_killed_bench(tmp_path):
    # Long episodes: both workers are mid-episode, one in C code that holds the GIL.
    cfg = config(tmp_path, [":Slow", ":HoldsTheGil"], workers=2, limit=3600, horizon=1000)
    proc = spawn(tmp_path, BENCH.format(root=str(ROOT), cfg=str(cfg), out=str(tmp_path / "out"),
                                        store=str(tmp_path / "store")))
    # the main process, the resource tracker, the forkserver and 2 workers
    procs = _started_workers(proc, tmp_path, 5)
    time.sleep(1.0)  # into their episodes
    assert_no_orphans(proc, procs)


def test_no_process_outlives_a_bench_killed_in_its_bounds_phase(tmp_path):
    """Every episode stored: the only pool is the time-optimal bounds' (a plain process pool)."""
    cfg = config(tmp_path, ["pid_pbvs"], n=60, workers=2, limit=10, horizon=300)
    runner.run(load_bench_config(cfg), tmp_path / "store", workers=1, progress=False)
    proc = spawn(tmp_path, BENCH.format(root=str(ROOT), cfg=str(cfg), out=str(tmp_path / "out"),
                                        store=str(tmp_path / "store")))
    procs = _started_workers(proc, tmp_path, 4)  # main, resource tracker, forkserver, a worker
    assert_no_orphans(proc, procs)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_real_ctrl_c_stops_the_run(tmp_path, workers):
    cfg = config(tmp_path, [":Slow"], n=2, workers=workers, horizon=1000)
    proc = spawn(tmp_path, BENCH.format(root=str(ROOT), cfg=str(cfg), out=str(tmp_path / "out"),
                                        store=str(tmp_path / "store")))
    _started_workers(proc, tmp_path, 1 if workers == 1 else 5)
    time.sleep(4.0)  # into the episodes (1 worker: the main process builds its env first)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    code, _, err = finish(proc, timeout=60)
    assert code == 130, err[-3000:]
    assert list((tmp_path / "store").rglob("*.failed.json")) == []  # no episode blamed for it
    time.sleep(1.0)
    assert group(proc.pid) == []


@pytest.mark.parametrize("attack, why", [
    ("KillsItsWorker", "the worker process died (exit code 3) during the checks"),
    ("SwallowsEverything", "act took longer than 1 s"),
    ("IgnoresTheAlarm", "and never returned to Python: the worker running act was stopped"),
])
def test_check_survives_a_controller_that_ends_or_defeats_its_process(attack, why, capsys):
    """``pipealign check`` runs the checks in a worker of its own: what no alarm can stop in-process
    fails the checks with the reason, and the command ends with its verdict."""
    started = time.monotonic()
    code = main(["check", f"{HOSTILE}:{attack}", "--call-timeout-s", "1"])
    out = capsys.readouterr().out
    assert code == 1 and why in out and "FAIL  runs to the end" in out
    assert time.monotonic() - started < 60
