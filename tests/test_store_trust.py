"""The episode store under attack: episodes keyed by the code that made them, checked on read,
failures retried when the world outside failed, nothing read that the file does not vouch for.

Each test runs a tiny config in this process (fast sensing, one worker) and counts the episodes
the runner actually runs, so "reused" and "rerun" are observed, not assumed."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pipealign
from pipealign.benchmarks.jobs import bench
from pipealign.benchmarks.jobs.code_drift import code_changed, episode_sources
from pipealign.benchmarks.running import code_key, runner, store
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main

REPO = Path(__file__).resolve().parents[1]

TINY = """
name: tiny-store
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 120}
scenarios: {kind: random, n: 2, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
  - {name: pid_pbvs}
  - {name: ibvs}
run: {workers: 1, baseline: pid_pbvs, bootstrap_samples: 100}
"""


@pytest.fixture
def cfg(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return load_bench_config(path)


@pytest.fixture
def ran(monkeypatch):
    """The task keys the runner runs (in this process), in order."""
    seen = []
    real = runner.run_episode

    def counting(task, *args, **kwargs):
        seen.append(task.key)
        return real(task, *args, **kwargs)

    monkeypatch.setattr(runner, "run_episode", counting)
    yield seen
    code_key.forget()


def _files(store_dir: Path, suffix: str = ".npz") -> list[Path]:
    return sorted((store_dir / "episodes").rglob(f"*{suffix}"))


def _same(a: dict, b: dict) -> bool:
    """The same episodes, bit for bit (the law's measured compute times aside: wall clock)."""
    return a.keys() == b.keys() and all(
        a[k]["ok"] == b[k]["ok"] and (not a[k]["ok"] or all(
            np.array_equal(a[k]["arrays"][n], b[k]["arrays"][n])
            for n in a[k]["arrays"] if n != "compute_s"))
        for k in a)


def test_an_unchanged_tree_reuses_every_episode_and_a_new_version_reruns_them(cfg, tmp_path, ran,
                                                                              monkeypatch):
    first = runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert len(ran) == 4
    again = runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert len(ran) == 4 and _same(first, again)  # nothing rerun, the same numbers
    monkeypatch.setattr(pipealign, "__version__", "9.9.9")
    code_key.forget()
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert len(ran) == 8  # another version: every episode reruns


def _edit(monkeypatch, module_suffix: str) -> None:
    """As if the source of the module ending in ``module_suffix`` had been edited."""
    real = code_key._file_digest

    def edited(path):
        return "edited" if str(path).endswith(module_suffix) else real(path)

    code_key.forget()
    monkeypatch.setattr(code_key, "_file_digest", edited)


def test_a_changed_law_reruns_its_own_episodes_only(cfg, tmp_path, ran, monkeypatch, capsys):
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    ran.clear()
    _edit(monkeypatch, os.path.join("controllers", "pid_pbvs.py"))
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert sorted(ran) == sorted(k for k in runner.episode_keys(cfg, runner.tasks(cfg))
                                 if k[1] == "pid_pbvs")
    assert "2 stored episode(s) of 'tiny-store' were made by other code" in capsys.readouterr().err


def test_a_changed_world_reruns_every_episode(cfg, tmp_path, ran, monkeypatch):
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    ran.clear()
    _edit(monkeypatch, os.path.join("world", "lunette.py"))
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert len(ran) == 4


def test_the_key_follows_imports_not_what_happens_to_be_imported():
    from pipealign.controllers import controller_class

    pid = set(code_key.episode_code_files(controller_class("pid_pbvs")))
    mpc = set(code_key.episode_code_files(controller_class("mpc")))
    assert "pipealign.controllers.loop_design" in pid and "pipealign.controllers.mpc" not in pid
    assert "pipealign.controllers.fixed_order" in mpc and "pipealign.controllers.pid_pbvs" not in mpc
    assert {"pipealign.envs.world.lunette", "pipealign.envs.pipe_align_env",
            "pipealign.benchmarks.running.episode"} <= pid & mpc


def test_a_retrained_model_changes_a_learned_entrys_key(tmp_path):
    from pipealign.controllers import controller_class, controller_config

    models = tmp_path / "models" / "seed0"
    models.mkdir(parents=True)
    for f in (REPO / "results/models/ppo/seed0").iterdir():
        (models / f.name).write_bytes(f.read_bytes())
    ppo = controller_class("ppo")
    conf = controller_config("ppo", {"models_dir": str(tmp_path / "models")})
    before = code_key.episode_code_key(ppo, conf)
    (models / "model.zip").write_bytes((models / "model.zip").read_bytes() + b"\0")
    assert code_key.episode_code_key(ppo, conf) != before


@pytest.mark.parametrize("attack", ["truncated", "zero-byte", "random", "bit-flip", "swapped",
                                    "failed-garbage", "not-an-episode"])
def test_a_damaged_file_is_named_moved_aside_and_rerun(cfg, tmp_path, ran, capsys, attack):
    fresh = runner.run(cfg, tmp_path / "s", 1, progress=False)
    files = _files(tmp_path / "s")
    victim = files[0]
    data = victim.read_bytes()
    if attack == "truncated":
        victim.write_bytes(data[: len(data) // 2])
    elif attack == "zero-byte":
        victim.write_bytes(b"")
    elif attack == "random":
        victim.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif attack == "bit-flip":  # inside the compressed arrays: zlib, the zip's CRC or the checksum
        flipped = bytearray(data)
        flipped[len(data) // 3] ^= 0x10
        victim.write_bytes(bytes(flipped))
    elif attack == "swapped":  # another scenario's valid file in its place
        other = next(f for f in files if f.parent == victim.parent and f != victim)
        victim.write_bytes(other.read_bytes())
    elif attack == "failed-garbage":
        victim.unlink()
        victim = victim.with_suffix("").with_suffix(".failed.json")
        victim.write_text("{not json")
    elif attack == "not-an-episode":
        np.savez(victim, x=np.arange(3))
    ran.clear()
    capsys.readouterr()
    again = runner.run(cfg, tmp_path / "s", 1, progress=False)
    err = capsys.readouterr().err
    assert len(ran) == 1  # that episode alone
    assert str(victim.with_suffix("").with_suffix("")) in err and "moved to" in err
    assert "Traceback" not in err
    assert list((tmp_path / "s" / "corrupt").rglob("*")), "the damaged file is kept aside"
    assert _same(fresh, again)


def test_a_file_from_before_episodes_carried_their_key_is_stale(cfg, tmp_path, ran):
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    victim = _files(tmp_path / "s")[0]
    with np.load(victim) as z:
        old = {k: z[k] for k in z.files if k != "meta"}
    with open(victim, "wb") as f:  # the format as it was: no meta
        np.savez_compressed(f, **old)
    ran.clear()
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert len(ran) == 1 and not (tmp_path / "s" / "corrupt").exists()


def _failing(monkeypatch, exc_line: str) -> None:
    real = runner.run_episode

    def fail_first(task, *args, **kwargs):
        if task.key[1] == "pid_pbvs" and task.key[2].endswith("0000"):
            return {"ok": False, "traceback": f"Traceback (most recent call last):\n  x\n{exc_line}\n",
                    "environmental": exc_line.startswith("Connection")}
        return real(task, *args, **kwargs)

    monkeypatch.setattr(runner, "run_episode", fail_first)


def test_an_environmental_failure_is_retried_and_a_controllers_only_on_request(cfg, tmp_path, ran,
                                                                              monkeypatch):
    with monkeypatch.context() as mp:
        _failing(mp, "ConnectionRefusedError: [Errno 111] Connection refused")
        res = runner.run(cfg, tmp_path / "env", 1, progress=False)
        assert sum(not r["ok"] for r in res.values()) == 1
    ran.clear()
    res = runner.run(cfg, tmp_path / "env", 1, progress=False)  # the server is up again
    assert len(ran) == 1 and all(r["ok"] for r in res.values())
    assert not _files(tmp_path / "env", ".failed.json")

    with monkeypatch.context() as mp:
        _failing(mp, "ValueError: the law diverged")
        runner.run(cfg, tmp_path / "law", 1, progress=False)
    ran.clear()
    res = runner.run(cfg, tmp_path / "law", 1, progress=False)
    assert not ran and sum(not r["ok"] for r in res.values()) == 1  # a failure is a result
    res = runner.run(cfg, tmp_path / "law", 1, progress=False, retry_failed=True)
    assert len(ran) == 1 and all(r["ok"] for r in res.values())


def test_a_controllers_own_timeout_is_no_environmental_failure(cfg, tmp_path):
    """Only a connection or timeout error raised outside the controller's calls is the world's."""
    from pipealign.benchmarks.running.episode import run_episode
    from pipealign.controllers import REGISTRY

    class Sulks(REGISTRY["pid_pbvs"]):
        name = "sulks"

        def _act(self, observation):
            raise TimeoutError("the law gave up")

    task = runner.tasks(cfg)[0]
    REGISTRY["sulks"] = Sulks
    try:
        mine = run_episode(task.__class__(**{**task.__dict__, "controller": task.controller.model_copy(
            update={"name": "sulks", "label": "sulks"})}))
    finally:
        del REGISTRY["sulks"]
    assert not mine["ok"] and mine["environmental"] is False
    path = tmp_path / "ep"
    key = store.EpisodeKey("h", "base", "sulks", "s", 0, "c")
    store.store_episode(path, mine, key)
    assert store.read_stored(path, key).status == "ok"  # a result, not retried


def test_the_dry_run_counts_stale_and_damaged_episodes(cfg, tmp_path, monkeypatch):
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    files = _files(tmp_path / "s")
    assert files[0].parent.name == "ibvs"
    files[0].write_bytes(b"junk")  # one of IBVS's two, the other made by other code below
    _edit(monkeypatch, os.path.join("controllers", "ibvs.py"))
    p = bench.plan(cfg, tmp_path / "s", 1)
    assert (p["stored"], p["stale"], p["corrupt"], p["to_run"]) == (2, 1, 1, 2)
    text = bench.format_plan(p, tmp_path / "out")
    assert "2 reusable, 1 stale (made by other code" in text and "1 unreadable" in text


def test_a_report_from_a_damaged_store_names_the_file(tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    args = ["bench", str(path), "--store", str(tmp_path / "s"), "--out", str(tmp_path / "o"),
            "--no-progress"]
    assert main(args) == 0
    victim = _files(tmp_path / "s")[0]
    victim.write_bytes(victim.read_bytes()[:100])
    capsys.readouterr()
    assert main(["report", str(tmp_path / "o"), "--store", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unreadable" in err and "Traceback" not in err
    assert "pipealign bench with this --store" in err
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert set(run["episode_code"]) == {"pid_pbvs", "ibvs"}


def test_no_label_can_lead_a_file_out_of_the_store(tmp_path):
    for bad in ("..", "../../x", "/abs", "a/b", ""):
        with pytest.raises(ValueError, match="cannot name a folder of the store"):
            store.episode_path(tmp_path, "h", (bad, "pid_pbvs", "s-0000", 0))
        with pytest.raises(ValueError, match="cannot name a folder of the store"):
            store.episode_path(tmp_path, "h", ("base", "pid_pbvs", bad, 0))


def test_a_store_holds_no_code(tmp_path):
    """A pickled object in place of an episode is refused unread (``allow_pickle=False``)."""
    class Boom:
        def __reduce__(self):
            return (os.system, ("touch " + str(tmp_path / "pwned"),))

    path = tmp_path / "ep"
    np.savez(path.with_suffix(".npz"), failure=np.asarray(""), flags=np.asarray("[]"),
             t_s=np.array([Boom()], dtype=object))
    key = store.EpisodeKey("h", "base", "pid_pbvs", "s", 0, "c")
    got = store.read_stored(path, key)
    assert got.status == "corrupt" and not (tmp_path / "pwned").exists()


def _git(*args):
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=REPO).stdout.strip()


def test_reproduce_names_the_episode_code_changed_since_a_commit():
    sources = episode_sources(REPO / "configs/quick.yaml", REPO)
    assert "controllers/pid_pbvs.py" in sources and "benchmarks/running/episode.py" in sources
    assert "controllers/ppo.py" not in sources  # quick runs no learned entry
    if _git("rev-parse", "--is-shallow-repository") != "false":
        pytest.skip("needs a full (not shallow) git clone")
    root = _git("rev-list", "--max-parents=0", "HEAD").split()[0]
    said = code_changed("configs/quick.yaml", [root], REPO)
    assert said.startswith(f"{len(sources)} file(s) since {root[:8]}")  # none existed then


def test_tasks_built_otherwise_from_the_same_config_rerun(cfg, tmp_path, ran, monkeypatch):
    """The code that turns a config into tasks (spec/) is not in the code key: the task's content
    is in the key instead, so scenarios drawn otherwise under the same ids rerun."""
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    ran.clear()
    real = runner.tasks

    def nearer(c):
        return [t.__class__(**{**t.__dict__, "scenario": t.scenario.model_copy(update={
            "initial_offset_mm": tuple(0.1 * x for x in t.scenario.initial_offset_mm)})})
            for t in real(c)]

    monkeypatch.setattr(runner, "tasks", nearer)
    runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert len(ran) == 4


def test_a_report_never_reads_a_file_that_cannot_say_whose_episode_it_is(tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    assert main(["bench", str(path), "--store", str(tmp_path / "s"), "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 0
    a, b = _files(tmp_path / "s")[:2]  # ibvs's two scenarios
    with np.load(b) as z:
        other = {k: z[k] for k in z.files if k != "meta"}
    with open(a, "wb") as f:  # another scenario's episode, in the old format without its key
        np.savez_compressed(f, **other)
    capsys.readouterr()
    assert main(["report", str(tmp_path / "o"), "--store", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "made before episodes carried their key" in err and "Traceback" not in err


def test_the_dry_run_counts_the_failures_it_would_retry(cfg, tmp_path, monkeypatch):
    with monkeypatch.context() as mp:
        _failing(mp, "ValueError: the law diverged")
        runner.run(cfg, tmp_path / "s", 1, progress=False)
    assert bench.plan(cfg, tmp_path / "s", 1)["to_run"] == 0
    p = bench.plan(cfg, tmp_path / "s", 1, retry_failed=True)
    assert (p["retried"], p["to_run"]) == (1, 1)
    assert "1 failed, to retry; to run: 1" in bench.format_plan(p, tmp_path / "out")


def test_a_report_of_a_committed_folder_in_place_must_be_asked_for(capsys):
    before = (REPO / "results/quick/summary.csv").read_bytes()
    assert main(["report", str(REPO / "results/quick"), "--store", "/nonexistent"]) == 2
    err = capsys.readouterr().err
    assert "a committed results folder" in err and "--out" in err
    assert (REPO / "results/quick/summary.csv").read_bytes() == before
