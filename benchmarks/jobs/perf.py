"""Speed of the sensing pipeline, stage by stage, on one core: ``pipealign perf``.

Each stage is timed on a sequence of frames of a pipe moving 2 mm per frame (played forth and
back), the way the sensor meets frames in a servo loop, so the pipeline runs in its tracking
mode. ``pipeline_full_search`` is the cost of a frame with no track (the first one, or after the
ring was lost).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path
from unittest import mock

import cv2
import numpy as np

from pipealign.benchmarks.jobs.small_runs import SMALL_RUN_TARGETS, small_run_benchmark
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.circlefit import robust_fit
from pipealign.envs.sensing.geometry import SensorGeometry
from pipealign.envs.sensing.perception import (
    PerceptionOptions,
    RingSensor,
    extract_ring,
    measure,
    reconstruct,
)
from pipealign.envs.world.render import render_frame
from pipealign.envs.world.scene import Pipe, Scene


def _stats(samples_s: list[float]) -> dict:
    ms = np.asarray(samples_s) * 1e3
    return {"median_ms": round(float(np.median(ms)), 4), "p90_ms": round(float(np.percentile(ms, 90)), 4)}


def _time(fn, args_seq, repeats: int) -> list[float]:
    out = []
    for i in range(repeats):
        args = args_seq[i % len(args_seq)]
        t0 = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t0)
    return out


def sensing_benchmark(resolution: int, frames: int = 12, repeats: int = 300,
                      render_repeats: int = 5) -> dict:
    """Median and p90 ms per frame for render, extract, reconstruct, fit and the whole pipeline."""
    camera = OcamCamera.seed_default(resolution)
    geometry, options = SensorGeometry(), PerceptionOptions()
    path = [(-120.0 + 2.0 * i, -80.0 + 1.5 * i) for i in range(frames)]
    scenes = [Scene(pipe=Pipe(centre_mm=p)) for p in path]
    render_frame(camera, scenes[0])  # the first frame builds the camera's caches and noise bank
    render_times = _time(lambda s, k: render_frame(camera, s, seed=k),
                         [(s, k) for k, s in enumerate(scenes)], render_repeats)
    images = [render_frame(camera, s, seed=k) for k, s in enumerate(scenes)]
    order = list(range(frames)) + list(range(frames - 2, 0, -1))  # forth and back

    tracks, rings, planes = [], [], []
    for k in range(frames):
        m, track = measure(images[k], camera, geometry, options)
        tracks.append(track)
        rings.append(extract_ring(images[k], camera, options, track.band))
        planes.append(reconstruct(rings[-1].rc, camera, geometry)[2])
    prev = [tracks[order[i - 1]] for i in range(len(order))]
    seq = [order[i] for i in range(len(order))]

    sensor = RingSensor(camera, geometry, options)
    sensor.measure(images[0])
    pipeline = _time(sensor.measure, [(images[k],) for k in seq], repeats)
    return {
        "render": _stats(render_times),
        "extract": _stats(_time(lambda im, t: extract_ring(im, camera, options, t.band),
                                [(images[k], p) for k, p in zip(seq, prev, strict=True)], repeats)),
        "reconstruct": _stats(_time(lambda r: reconstruct(r.rc, camera, geometry),
                                    [(rings[k],) for k in seq], repeats)),
        "fit": _stats(_time(lambda pts, t: robust_fit(pts, options.min_points,
                                                     prior=(t.centre_uv, t.radius)),
                            [(planes[k], p) for k, p in zip(seq, prev, strict=True)], repeats)),
        "pipeline": _stats(pipeline),
        "pipeline_full_search": _stats(_time(lambda im: measure(im, camera, geometry, options),
                                             [(images[k],) for k in seq], max(repeats // 5, 10))),
    }


@contextmanager
def _timed(spent: dict, *targets: tuple):
    """Time every call of each ``(owner, attribute, label)`` into ``spent[label]`` (s) while
    inside: how ``env_benchmark`` splits a step into its compiled parts and the rest."""
    def timer(fn, label):
        def call(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t0
        return call

    with ExitStack() as patches:
        for owner, name, label in targets:
            patches.enter_context(mock.patch.object(owner, name, timer(getattr(owner, name), label)))
        yield spent


def env_benchmark(resolution: int, sensing: str, episodes: int = 1, realism: str | None = None
                  ) -> dict:
    """``PipeAlign-v0`` steps per second under a proportional controller, over whole episodes
    of the paper's scenario (reset excluded): ``steps_per_s`` is the episode's mean rate, the
    background's redraws included (the pipe travels 640 mm: about 30 redraws), and
    ``median_steps_per_s`` that of a typical frame. ``realism``: the render's realism factors
    (e.g. "all"). With image sensing, ``split_ms`` is a step's mean time in the laser band's
    painting, the tracking frame, the background's redraws and the rest (Python, the world,
    JPEG)."""
    from pipealign.envs.pipe_align_env import PipeAlignEnv
    from pipealign.envs.sensing import perception
    from pipealign.envs.world import raster, render

    extra = {"render": {"realism": realism}} if realism else {}
    env = PipeAlignEnv(resolution=resolution, sensing=sensing, **extra)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(-3.0 * obs["centre_mm"])  # warm caches
    times = []
    parts = ((raster, "paint_ring", "band"), (perception, "track_ring", "tracking"),
             (render.FrameRenderer, "_redraw", "redraws"))
    with _timed({}, *parts) as spent:
        for _ in range(episodes):
            obs, _ = env.reset(seed=0)
            spent.clear()  # the reset's redraw and full search are not a step's
            start, done = len(times), False
            while not done:
                t0 = time.perf_counter()
                obs, _, term, trunc, _ = env.step(-3.0 * obs["centre_mm"])
                times.append(time.perf_counter() - t0)
                done = term or trunc
    out = {**_stats(times), "steps_per_s": round(len(times) / float(np.sum(times)), 1),
           "median_steps_per_s": round(1.0 / float(np.median(times)), 1)}
    if sensing == "image":
        last = times[start:]  # the last episode's steps: what spent holds
        split = {k: 1e3 * v / len(last) for k, v in spent.items()}
        split["rest"] = 1e3 * float(np.sum(last)) / len(last) - sum(split.values())
        out["split_ms"] = {k: round(v, 3) for k, v in split.items()}
    return out


def vector_env_benchmark(num_envs: int, resolution: int = 1920, steps: int | None = None) -> dict:
    """The batched env (``envs/vector_env.py``) in env steps per second: ``num_envs`` sub-envs
    on random scenarios under a proportional controller, autoresets included, over about
    ``steps`` env steps (default: 150k, at least 2 batched steps per env's episode)."""
    from pipealign.envs.vector_env import PipeAlignVectorEnv

    venv = PipeAlignVectorEnv(num_envs, resolution=resolution, sensing="fast", scenario="random")
    obs, _ = venv.reset(seed=0)
    obs, *_ = venv.step(-3.0 * obs["centre_mm"])  # compiled on the first call
    calls = max((steps or 150_000) // num_envs, 2 * venv.horizon)
    t0 = time.perf_counter()
    for _ in range(calls):
        obs, *_ = venv.step(-3.0 * obs["centre_mm"])
    wall = time.perf_counter() - t0
    return {"num_envs": num_envs, "steps_per_s": round(calls * num_envs / wall, 1),
            "median_ms": round(wall / calls * 1e3, 4), "p90_ms": round(wall / calls * 1e3, 4),
            "median_steps_per_s": round(calls * num_envs / wall, 1)}


def mpc_benchmark(episodes: int = 2) -> dict:
    """OSQP solve time per MPC step (both axes' QPs), on the paper's scenario, fast sensing."""
    from pipealign.controllers import make_controller
    from pipealign.envs.pipe_align_env import PipeAlignEnv

    env = PipeAlignEnv(resolution=640, sensing="fast")
    ctl = make_controller("mpc", env.rig_model())
    per_step = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        ctl.reset()
        for _ in range(env.horizon):
            obs, *_ = env.step(ctl.act(obs))
        per_step += ctl.compute_times_s
    ms = np.asarray(per_step) * 1e3
    return {"median_ms": round(float(np.median(ms)), 4), "p90_ms": round(float(np.percentile(ms, 90)), 4),
            "p99_ms": round(float(np.percentile(ms, 99)), 4)}


def serve_benchmark(size: int = 1920, frames: int = 60) -> dict:
    """``pipealign serve`` on loopback: op 0 frames per second at ``size`` x ``size`` while the
    rig moves 0.5 mm per frame (an op 7 before each op 0), the default unlit laser."""
    from pipealign.envs.seed_protocol import SeedClient, SeedServer, SeedSimulator

    server = SeedServer(SeedSimulator(), port=0)
    server.start()
    try:
        client = SeedClient(*server.server_address[:2])
        client.send(5, 100.0, -80.0, 0.0)
        client.image(size, size)  # connection, caches and the first full redraw
        times = []
        for _ in range(frames):
            t0 = time.perf_counter()
            client.send(7, 0.03)  # 0.5 mm in one frame time
            client.image(size, size)
            times.append(time.perf_counter() - t0)
        client.close()
    finally:
        server.shutdown()
        server.server_close()
    return {**_stats(times), "frames_per_s": round(len(times) / float(np.sum(times)), 1)}


def store_key_benchmark(repeats: int = 5) -> dict:
    """What the episode store's key costs a run of ``configs/quick.yaml``: every code key from a
    cold cache (``code_key.forget``: the sources read and hashed, the controllers' imports
    followed) and a stored episode of it written, then read back with its key and checksum
    verified, per episode; the total is the overhead quick's 6 episodes pay."""
    from pipealign.benchmarks.running import code_key, runner, store
    from pipealign.benchmarks.spec.config import load_bench_config

    repo = Path(__file__).resolve().parents[2]
    cfg = load_bench_config(repo / "configs/quick.yaml")
    todo = runner.tasks(cfg)
    keys_s = []
    for _ in range(repeats):
        code_key.forget()
        t0 = time.perf_counter()
        keys = runner.episode_keys(cfg, todo)
        keys_s.append(time.perf_counter() - t0)
    result = runner.run_episode(todo[0])
    read_s = []
    with tempfile.TemporaryDirectory(prefix="pipealign-perf-store-") as root:
        path = store.episode_path(Path(root), cfg.config_hash, todo[0].key)
        store.store_episode(path, result, keys[todo[0].key])
        for _ in range(20 * repeats):
            t0 = time.perf_counter()
            assert store.read_stored(path, keys[todo[0].key]).status == "ok"
            read_s.append(time.perf_counter() - t0)
    keys_ms, read_ms = 1e3 * float(np.median(keys_s)), 1e3 * float(np.median(read_s))
    return {"code_keys_ms": round(keys_ms, 2), "read_verified_ms": round(read_ms, 3),
            "quick_total_ms": round(keys_ms + len(todo) * read_ms, 1), "episodes": len(todo)}


def workload_benchmark(root: Path) -> dict:
    """Whole jobs timed as a user runs them (together about 17 minutes): ``pipealign bench
    configs/paper.yaml`` from an empty episode store on its 2 workers (report included),
    ``pipealign train configs/ppo_fast.yaml --seed 0`` (800k steps on the batched env), one seed
    of each of the suite's tuned learned recipes (PPO and SAC, their learning curves off: the
    training alone), and
    ``pipealign evaluate`` of the single-file example controller on the whole suite's split (its
    450 episodes from an empty store, the committed entries read, the merged leaderboard
    written), each in a fresh process writing under ``root``. The PPO seed's success and
    steady-state error are ``results/random_ppo_fast/``'s evaluation, not rerun here."""
    repo = Path(__file__).resolve().parents[2]
    jobs = {"paper_bench": ["bench", str(repo / "configs/paper.yaml"), "--out", str(root / "paper"),
                            "--store", str(root / "store"), "--no-progress"],
            "ppo_fast_seed": ["train", str(repo / "configs/ppo_fast.yaml"), "--seed", "0",
                              "--out", str(root / "ppo_fast"), "--no-progress"],
            "evaluate_suite": ["evaluate", f"{repo}/examples/leadlag_controller.py:LeadLag",
                               "--suite", str(repo / "configs/suite.yaml"), "--out",
                               str(root / "entry"), "--store", str(root / "store"), "--no-progress"]}
    for name in ("ppo_suite_tuned", "sac_suite_tuned"):  # the suite's learned entries, one seed
        jobs[f"{name}_seed"] = ["train", str(repo / f"configs/{name}.yaml"), "--seed", "0", "--set",
                                "curve=null", "--out", str(root / name), "--no-progress"]
    out = {}
    for name, argv in jobs.items():
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "pipealign.cli", *argv], cwd=repo,
                              stdout=subprocess.DEVNULL)
        if done.returncode:  # its own message is on stderr above; the figure is not made up
            raise ValueError(f"--long: `pipealign {' '.join(argv[:2])}` failed "
                             f"(exit {done.returncode}); no {name} figure")
        out[name] = {"wall_s": round(time.perf_counter() - t0, 1),
                     "on": "one process" if name.endswith("_seed") else "2 workers"}
    return out


#: ``pipealign perf --long``'s training figures: (recipe, overrides, env steps). The ``batched``
#: one is PPO's learner on the batched env alone (the recipe's nominal family only).
TRAINING_RUNS = {"ppo_suite_fast": ("configs/ppo_suite_fast.yaml", [], 100_000),
                 "ppo_suite_fast_batched": ("configs/ppo_suite_fast.yaml",
                                            ["randomisation.families=[{label: nominal}]"], 100_000),
                 "sac_suite_fast": ("configs/sac_suite_fast.yaml", ["sac.learning_starts=1000"], 40_000),
                 "ppo_residual": ("configs/ppo_residual.yaml", [], 100_000)}


def training_benchmark(recipe: str, overrides: list[str], steps: int) -> dict:
    """Training env steps per second of a recipe's learner (``model.learn``: rollouts or
    replay, and updates; no evaluation, checkpoint or curve) over ``steps`` env steps in this
    process, with the machine's load average beside it (a shared machine's figure is read
    with its load)."""

    import torch

    from pipealign.benchmarks.jobs.training import build_model, training_envs
    from pipealign.benchmarks.spec.train_config import load_train_config

    repo = Path(__file__).resolve().parents[2]
    cfg = load_train_config(repo / recipe, overrides)
    torch.set_num_threads(cfg.train.torch_threads)
    model, venv = build_model(cfg, training_envs(cfg), seed=0)
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    venv.close()
    return {"steps_per_s": round(model.num_timesteps / wall, 1),
            "steps_per_cpu_s": round(model.num_timesteps / cpu, 1), "env_steps": int(model.num_timesteps),
            "n_envs": cfg.train.n_envs, "load_before": round(load, 2),
            "load_after": round(os.getloadavg()[0], 2)}


def run(resolutions=(1920, 640), repeats: int = 300, env_episodes: int = 1,
        long: bool = False) -> dict:
    """All figures of ``pipealign perf``, keyed by resolution ("1920x1920", ...); ``long`` adds
    :func:`workload_benchmark`'s (minutes)."""
    from threadpoolctl import threadpool_limits

    cv2.setNumThreads(1)  # one core, as the targets are stated
    threadpool_limits(1)
    out = {f"{r}x{r}": sensing_benchmark(r, repeats=repeats) for r in resolutions}
    for r in resolutions:
        out[f"{r}x{r}"]["env_step_image"] = env_benchmark(r, "image", env_episodes)
        out[f"{r}x{r}"]["env_step_realistic"] = env_benchmark(r, "image", env_episodes, "all")
        out[f"{r}x{r}"]["env_step_fast"] = env_benchmark(r, "fast", 5 * env_episodes)
    out["batched"] = {f"vector_fast_n{n}": vector_env_benchmark(n) for n in VECTOR_SIZES}
    out["batched"]["single_fast"] = env_benchmark(1920, "fast", 5 * env_episodes)
    out["controllers"] = {"mpc_step": mpc_benchmark()}
    out["serve"] = {"op0_1920": serve_benchmark(1920)}
    out["store"] = {"quick_key": store_key_benchmark()}
    if long:
        out["training"] = {name: training_benchmark(*args) for name, args in TRAINING_RUNS.items()}
        with tempfile.TemporaryDirectory(prefix="pipealign-perf-") as root:
            out["small_run"] = small_run_benchmark(Path(root))
            out["workloads"] = workload_benchmark(Path(root))
    return out


#: The issues' targets: median ms per frame for the tracking pipeline, env steps per second.
TARGETS = {("1920x1920", "pipeline"): "<= 2 ms", ("640x640", "pipeline"): "<= 0.5 ms",
           ("1920x1920", "env_step_image"): ">= 1000/s", ("640x640", "env_step_image"): ">= 3000/s",
           ("640x640", "env_step_realistic"): ">= 1000/s",
           ("1920x1920", "env_step_fast"): ">= 10000/s", ("640x640", "env_step_fast"): ">= 10000/s",
           ("batched", "vector_fast_n256"): ">= 250000/s",
           ("workloads", "paper_bench"): "<= 75 s (issue 41)", ("workloads", "ppo_fast_seed"): "<= 120 s",
           ("workloads", "evaluate_suite"): "<= 180 s",
           ("workloads", "ppo_suite_tuned_seed"): "<= 300 s",
           ("workloads", "sac_suite_tuned_seed"): "<= 300 s",
           ("serve", "op0_1920"): ">= 30 frames/s",
           ("training", "ppo_suite_fast"): ">= 20000/s", ("training", "ppo_suite_fast_batched"): ">= 20000/s",
           ("training", "sac_suite_fast"): ">= 1500/s (5 x the tuned SAC's 300)",
           ("store", "quick_key"): "<= 250 ms (5 % of a 5 s quick bench)",
           **{("small_run", name): t for name, t in SMALL_RUN_TARGETS.items()}}
#: The batched env's sizes ``pipealign perf`` measures (one core), beside the single fast env.
VECTOR_SIZES = (1, 16, 64, 256)


def _target(section: str, name: str) -> str:
    """"  target: ..." for a figure an issue set a target for, else nothing (a figure measured
    for the record, such as the residual's training speed)."""
    target = TARGETS.get((section, name))
    return f"  target: {target}" if target else ""


def format_table(results: dict) -> str:
    sensing = {k: v for k, v in results.items()
               if k not in ("controllers", "serve", "batched", "workloads", "store", "small_run",
                             "training")}
    lines = [f"{'stage':<22}" + "".join(f"{k + ' median/p90 ms':>30}" for k in sensing)
             + "   [env steps/s: episode mean, median frame]"]
    stages = next(iter(sensing.values())).keys()
    for stage in stages:
        row = f"{stage:<22}"
        for res in sensing.values():
            s = res[stage]
            row += f"{s['median_ms']:>18.3f} / {s['p90_ms']:<9.3f}"
            if "steps_per_s" in s:
                row += f"[{s['steps_per_s']:.0f}/s, {s['median_steps_per_s']:.0f}/s] "
        targets = [f"{res} {TARGETS[(res, stage)]}" for res in sensing if (res, stage) in TARGETS]
        if targets:
            row += "  target: " + ", ".join(targets)
        lines.append(row)
    for res, figs in sensing.items():
        for stage, fig in figs.items():
            if "split_ms" in fig:
                lines.append(f"  {res} {stage}, ms a step: " + ", ".join(
                    f"{k} {v:.3f}" for k, v in fig["split_ms"].items()))
    for name, fig in results.get("batched", {}).items():
        target = TARGETS.get(("batched", name))
        lines.append(f"{name:<22}{fig['steps_per_s']:>18.0f} env steps/s (one core)"
                     + (f"  target: {target}" if target else ""))
    for name, fig in results.get("small_run", {}).items():
        target = TARGETS.get(("small_run", name))
        lines.append(f"small run: {name:<24}{fig['wall_s']:>8.2f} s wall at load {fig['load_1m']}"
                     + (f"  target: {target}" if target else ""))
    for name, fig in results.get("training", {}).items():
        lines.append(f"train {name:<16}{fig['steps_per_s']:>18.0f} env steps/s ({fig['steps_per_cpu_s']:.0f} "
                     f"a CPU second, {fig['n_envs']} envs, load {fig['load_before']:.1f}-"
                     f"{fig['load_after']:.1f})" + _target("training", name))
    for name, fig in results.get("workloads", {}).items():
        lines.append(f"{name:<22}{fig['wall_s']:>18.1f} s wall ({fig.get('on', '')})"
                     + _target("workloads", name))
    for name, fig in results.get("controllers", {}).items():
        lines.append(f"{name:<22}{fig['median_ms']:>18.3f} / {fig['p90_ms']:.3f} (p99 {fig['p99_ms']:.3f})")
    for name, fig in results.get("store", {}).items():
        lines.append(f"store {name:<16}{fig['quick_total_ms']:>18.1f} ms: code keys "
                     f"{fig['code_keys_ms']:.1f} ms + {fig['episodes']} x {fig['read_verified_ms']:.2f} "
                     f"ms an episode read and verified" + _target("store", name))
    for name, fig in results.get("serve", {}).items():
        lines.append(f"serve {name:<16}{fig['median_ms']:>18.3f} / {fig['p90_ms']:.3f}  "
                     f"[{fig['frames_per_s']:.0f} frames/s]" + _target("serve", name))
    return "\n".join(lines)
