"""The benchmark's process pool: workers start with forkserver (``workers.worker_context``), so a
parent that has already run an image env does not hang them, and they are handed the parent's
registry entries for controllers from outside pipealign. Each check runs in a fresh interpreter
under a timeout: a hang fails the test instead of blocking the run."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

TINY = """
name: tiny
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 150}
scenarios: {kind: random, n: 3, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
CONTROLLERS
run: {workers: 2, baseline: BASELINE, bootstrap_samples: 200}
"""

# A controller in a user's module, outside the package: a P law with its own Config; its flags
# name the process that ran the episode.
USER_MODULE = '''
import os

import numpy as np

from pipealign.controllers.base import Controller, ControllerConfig, register


class HoldConfig(ControllerConfig):
    gain: float = 3.0


@register
class UserP(Controller):
    name = "user_p"
    Config = HoldConfig

    def _reset(self):
        pass

    def _act(self, observation):
        if not observation["valid"][0]:
            return np.zeros(2)
        return -self.config.gain * np.asarray(observation["centre_mm"], float)

    def flags(self):
        return [f"pid={os.getpid()}"]
'''


def tiny(tmp_path, controllers=("pid_pbvs", "mpc"), name="tiny.yaml"):
    text = (TINY.replace("CONTROLLERS", "\n".join(f"  - {{name: {c}}}" for c in controllers))
            .replace("BASELINE", controllers[0]))
    path = tmp_path / name
    path.write_text(text)
    return path


def python(tmp_path, script: str, *, how: str = "file", timeout: float = 180) -> dict:
    """Run ``script`` in a fresh interpreter, ``tmp_path`` on PYTHONPATH: from a file, ``-c``
    (a ``__main__`` without a file, as in an interactive session) or stdin; its last stdout
    line is JSON."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), *filter(None, [os.environ.get("PYTHONPATH")])])}
    script = textwrap.dedent(script)
    argv, given = {"c": ([sys.executable, "-c", script], None),
                   "stdin": ([sys.executable, "-"], script),
                   "file": ([sys.executable, str(tmp_path / "job.py")], None)}[how]
    if how == "file":
        (tmp_path / "job.py").write_text(script)
    # A session of its own: on a hang the whole group goes, the pool's workers too.
    proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(given, timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, stderr = proc.communicate()
        raise AssertionError(f"hung for {timeout} s; stderr:\n{stderr[-3000:]}") from None
    assert proc.returncode == 0, stderr[-3000:]
    return json.loads(stdout.strip().splitlines()[-1])


def test_a_bench_after_an_image_env_finishes(tmp_path):
    cfg = tiny(tmp_path)
    doc = python(tmp_path, f"""
        import json
        from pipealign.benchmarks.running import runner
        from pipealign.benchmarks.spec.config import load_bench_config
        from pipealign.envs.pipe_align_env import PipeAlignEnv

        if __name__ == "__main__":
            runner.IN_PROCESS_EPISODES = 0  # the pool, as a larger run's (six would run here)
            env = PipeAlignEnv(resolution=640, sensing="image")  # starts the libraries' threads
            env.reset(seed=0)
            cfg = load_bench_config({str(cfg)!r})
            res = runner.run(cfg, {str(tmp_path / "store")!r}, workers=2, progress=False)
            bounds = runner.oracle_bounds(cfg, workers=2)  # the bench's second pool
            print(json.dumps({{"ok": [r["ok"] for r in res.values()], "bounds": len(bounds)}}))
        """, timeout=120)
    assert doc == {"ok": [True] * 6, "bounds": 3}


def test_a_user_module_controller_reaches_the_workers(tmp_path):
    (tmp_path / "user_ctl.py").write_text(USER_MODULE)
    cfg = tiny(tmp_path, ("user_p",))
    doc = python(tmp_path, f"""
        import json, os
        from pipealign.benchmarks.running import runner
        from pipealign.benchmarks.spec.config import load_bench_config

        if __name__ == "__main__":
            with runner.EpisodePool(2) as pool:  # its workers start before the registration
                import user_ctl  # noqa: F401 - registers user_p
                cfg = load_bench_config({str(cfg)!r})
                mapped = pool.map(runner.tasks(cfg))
            res = runner.run(cfg, {str(tmp_path / "store")!r}, workers=2, progress=False)
            runs = [*mapped, *res.values()]
            print(json.dumps({{"ok": [r["ok"] for r in runs], "parent": os.getpid(),
                               "errors": [r.get("traceback", "") for r in runs],
                               "pids": sorted({{f for r in runs for f in r.get("flags", [])}})}}))
        """)
    assert doc["ok"] == [True] * 6, doc["errors"]
    assert doc["pids"] and f"pid={doc['parent']}" not in doc["pids"]  # run by the workers


def test_a_controller_no_worker_can_import_is_a_clear_error(tmp_path):
    ghost = tmp_path / "hidden" / "ghost_ctl.py"  # not on PYTHONPATH
    ghost.parent.mkdir()
    ghost.write_text(USER_MODULE.replace('"user_p"', '"ghost"'))
    store = tmp_path / "store"
    doc = python(tmp_path, f"""
        import importlib.util, json, pathlib, sys
        import numpy as np
        from pipealign.benchmarks.running import runner
        from pipealign.benchmarks.spec.config import load_bench_config
        from pipealign.controllers.base import Controller, register

        @register
        class Typed(Controller):  # in an interactive session: no module a worker can import
            name = "typed"
            def _reset(self):
                pass
            def _act(self, observation):
                return np.zeros(2)

        def local():
            @register
            class Inner(Typed):
                name = "inner"
        local()

        # A module loaded from a file under a name that no worker can import.
        spec = importlib.util.spec_from_file_location("ghost_ctl", {str(ghost)!r})
        sys.modules["ghost_ctl"] = module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)

        out = {{}}
        for name in ("typed", "inner", "ghost"):
            cfg = load_bench_config({str(tiny(tmp_path, ("pid_pbvs",)))!r},
                                    ["controllers.0.name=" + name, "run.baseline=" + name])
            try:
                runner.run(cfg, {str(store)!r}, workers=2, progress=False)
                out[name] = "no error"
            except ValueError as exc:
                out[name] = str(exc)
        # the others still run, beside the unusable registrations
        cfg = load_bench_config({str(tiny(tmp_path, ("pid_pbvs",)))!r}, ["scenarios.n=2"])
        res = runner.run(cfg, {str(tmp_path / "store2")!r}, workers=2, progress=False)
        out["others"] = [r["ok"] for r in res.values()]
        out["stored"] = [p.name for p in pathlib.Path({str(store)!r}).rglob("*.*")]
        print(json.dumps(out))
        """, how="c")
    assert "controller 'typed' (__main__.Typed)" in doc["typed"]
    assert "interactive session" in doc["typed"] and "1 worker" in doc["typed"]
    assert "controller 'inner'" in doc["inner"] and "inside a function" in doc["inner"]
    assert "controller 'ghost' (ghost_ctl.UserP) cannot be imported in a benchmark worker" in doc["ghost"]
    assert "No module named 'ghost_ctl'" in doc["ghost"]
    assert doc["others"] == [True, True]
    assert doc["stored"] == []  # a setup error is no episode result


def test_a_script_read_from_stdin_is_a_clear_error(tmp_path):
    doc = python(tmp_path, f"""
        import json
        from pipealign.benchmarks.running import runner
        from pipealign.benchmarks.spec.config import load_bench_config

        runner.IN_PROCESS_EPISODES = 0  # the pool, as a larger run's
        try:
            runner.run(load_bench_config({str(tiny(tmp_path))!r}), {str(tmp_path / "s")!r},
                       workers=2, progress=False)
        except ValueError as exc:
            print(json.dumps({{"error": str(exc)}}))
        """, how="stdin", timeout=60)
    assert "the main script '<stdin>' is no file" in doc["error"]


def test_a_few_episodes_from_a_stdin_script_run_in_its_process(tmp_path):
    """A small run of pipealign's own controllers needs no pool, so a script read from stdin
    (which a pool cannot start from) runs it."""
    doc = python(tmp_path, f"""
        import json
        from pipealign.benchmarks.running import runner
        from pipealign.benchmarks.spec.config import load_bench_config

        res = runner.run(load_bench_config({str(tiny(tmp_path))!r}), {str(tmp_path / "s")!r},
                         workers=2, progress=False)
        print(json.dumps({{"ok": [r["ok"] for r in res.values()]}}))
        """, how="stdin", timeout=120)
    assert doc == {"ok": [True] * 6}


def test_a_worker_runs_every_blas_library_on_one_thread_even_one_loaded_after_it_starts():
    """scipy.optimize and scipy.ndimage are imported on first use, so scipy's own OpenBLAS loads
    after ``init_worker``'s ``threadpool_limits``: it must still come up with one thread (two
    threads change the calibration's LAPACK results in the last bits)."""
    script = textwrap.dedent("""
        import json
        from pipealign.benchmarks.running.workers import init_worker
        init_worker()
        import scipy.ndimage, scipy.optimize  # noqa: F401 - loaded after the limit
        from threadpoolctl import threadpool_info
        print(json.dumps([(i["internal_api"], i["filepath"], i["num_threads"])
                          for i in threadpool_info()]))
    """)
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, env=env, check=True)
    pools = json.loads(out.stdout.strip().splitlines()[-1])
    assert any("scipy" in path for _, path, _ in pools), pools  # the late one is among them
    assert all(n == 1 for _, _, n in pools), pools


def test_an_episode_pool_worker_runs_every_blas_library_on_one_thread(tmp_path):
    """The same as a pool's worker sees it: forked from the forkserver (which preloaded the
    runner, and so numpy's OpenBLAS, with the machine's thread count), then ``init_worker``, then
    scipy loaded on first use. The parent runs with the thread variables unset, as a user's
    shell would, and with more threads than the worker may use."""
    script = """
        import json
        import os
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.pop(var, None)
        from pipealign.benchmarks.running.workers import EpisodeWorkers


        def pools_after_scipy():
            import cv2
            import scipy.ndimage, scipy.optimize  # noqa: F401 - loaded after the limit
            from threadpoolctl import threadpool_info
            pools = [[i["internal_api"], i["filepath"], i["num_threads"]] for i in threadpool_info()]
            return pools, cv2.getNumThreads()


        if __name__ == "__main__":
            from threadpoolctl import threadpool_info
            parent = max(i["num_threads"] for i in threadpool_info())  # numpy's, loaded above
            with EpisodeWorkers(1, pools_after_scipy) as pool:
                (_, (how, (pools, cv_threads))), = list(pool.map([()]))
            print(json.dumps({"how": how, "pools": pools, "cv": cv_threads, "parent_blas": parent}))
        """
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: every pool runs one thread anyway")
    doc = python(tmp_path, script, timeout=120)
    assert doc["how"] == "done"
    assert doc["parent_blas"] > 1  # the limit is the worker's, not the machine's
    assert any("scipy" in path for _, path, _ in doc["pools"]), doc
    assert all(n == 1 for _, _, n in doc["pools"]), doc
    assert doc["cv"] == 1
