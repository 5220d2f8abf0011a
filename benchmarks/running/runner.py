"""The benchmark runner: every (variant, controller, scenario) episode, in a process pool.

Each episode is a pure function of its task (config, controller spec, frozen scenario), so the
results do not depend on the number of workers or their order. Finished episodes are stored
under ``<out>/episodes/<config hash>/<variant>/<controller>[/seed<N>]/<scenario>.npz`` (written to a
temporary name, then renamed: an interrupted run leaves no half-written file), and a rerun
skips them. An exception inside an episode is stored as a failed episode with its traceback
(``.failed.json``); the others complete.

Workers are started by ``workers.worker_context()`` (forkserver, never fork) and are handed
the parent's controller registry (``workers.registry_handover``): a controller that a user's
module or script registers runs in the workers too.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import math
import pickle
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pipealign.benchmarks.running.code_key import episode_code_key
from pipealign.benchmarks.running.episode import Task, run_episode
from pipealign.benchmarks.running.forked import beside
from pipealign.benchmarks.running.store import (
    EpisodeKey,
    clear_partial_writes,
    episode_path,
    load_episode,
    move_aside,
    read_stored,
    store_episode,
)
from pipealign.benchmarks.running.workers import (
    HANDOVER_ERRORS,
    EpisodeWorkers,
    WorkerSetupError,
    init_worker,
    process_pool,
    registry_handover,
)
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.benchmarks.spec.scenarios import variant_scenarios, variants
from pipealign.controllers import controller_class
from pipealign.envs.files import atomic_write, strict_json


def tasks(cfg: BenchConfig) -> list[Task]:
    out = []
    for var in variants(cfg):
        env = cfg.variant_env(var)
        for sc in variant_scenarios(cfg, var):
            for ctl in cfg.controllers:
                for seed, config in ctl.typed_configs():
                    out.append(Task(var.label, ctl, sc, env, seed, config, cfg.run.call_timeout_s))
    return out


def _pool_episode(name: str, blob: bytes) -> dict:
    """``run_episode`` in a pool worker, on a task pickled by the parent (``_submission``): a
    controller the worker could not import raises WorkerSetupError in the parent, instead of
    a failed episode stored, or a worker that dies reading its task."""
    if name in HANDOVER_ERRORS:
        raise WorkerSetupError(HANDOVER_ERRORS[name])
    try:
        task = pickle.loads(blob)
    except Exception as exc:  # noqa: BLE001
        raise WorkerSetupError(f"controller {name!r}: a benchmark worker process cannot read its "
                               f"task ({type(exc).__name__}: {exc}); its classes must be "
                               "importable by module and name") from None
    return run_episode(task)


def _submission(task: Task) -> tuple[str, bytes]:
    return task.controller.name, pickle.dumps(task, pickle.HIGHEST_PROTOCOL)


def in_workers(pool: EpisodeWorkers, todo: list[Task]):
    """``(task, result)`` of each of ``todo`` as ``pool``'s workers finish them: a worker that
    died, or was stopped past the limit, gives its episode a failure naming why; a controller
    no worker can import is a ValueError."""
    for i, (kind, value) in pool.map([_submission(t) for t in todo]):
        if kind == "setup":
            raise ValueError(value)
        yield todo[i], value if kind == "done" else {"ok": False, "traceback": value}


def _ray_episode(task: Task) -> dict:
    init_worker()
    return run_episode(task)


def _run_ray(todo: list[Task], address: str | None, workers: int, done) -> None:
    """The same tasks on a Ray cluster (``address``) or a local Ray instance of ``workers`` CPUs."""
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install 'pipealign[distributed]'") from None
    started = False
    if not ray.is_initialized():
        ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_ray_episode)
        pending = {remote.remote(t): t for t in todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                done(pending.pop(ref), ray.get(ref))
    finally:
        if started:
            ray.shutdown()


class EpisodePool:
    """Runs lists of tasks and returns their results in task order, keeping its workers (and
    their env caches) between calls: for callers that run many small batches, such as
    ``pipealign tune``'s scenario batches. ``workers == 1`` runs in this process; ``backend``
    ``ray`` sends the tasks to Ray (``address`` of a cluster, or a local instance). Episodes
    are pure functions of their tasks: the results do not depend on either. A controller call
    past its task's limit, or a worker that dies, fails that episode alone (``in_workers``)."""

    def __init__(self, workers: int = 1, backend: str = "local", address: str | None = None):
        if backend not in ("local", "ray"):
            raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
        self.workers, self.backend = workers, backend
        self._pool = self._remote = None
        self._started_ray = False
        if backend == "ray":
            try:
                import ray
            except ImportError:
                raise ValueError("--backend ray needs Ray: pip install 'pipealign[distributed]'") from None
            if not ray.is_initialized():
                ray.init(address=address, num_cpus=None if address else workers,
                         include_dashboard=False, log_to_driver=False, configure_logging=False)
                self._started_ray = True
            self._remote = ray.remote(num_cpus=1)(_ray_episode)
        elif workers > 1:
            self._handover = registry_handover()
            self._pool = EpisodeWorkers(workers, _pool_episode, self._handover)
        else:
            init_worker()

    def map(self, todo: list[Task]) -> list[dict]:
        if self._remote is not None:
            import ray

            files = sorted({t.controller.name for t in todo if ".py:" in t.controller.name})
            if files:
                raise ValueError(f"controller {files[0]!r}: a file plugin runs on the local backend "
                                 "(Ray's workers cannot import its module): install it as a package")
            return ray.get([self._remote.remote(t) for t in todo])
        if self._pool is not None:
            if not todo:
                return []
            handover = registry_handover({t.controller.name for t in todo})  # or ValueError
            if set(handover) - set(self._handover):  # registered since the workers started
                self._pool.close()
                self._pool = EpisodeWorkers(self.workers, _pool_episode, handover)
                self._handover = handover
            results = {id(t): r for t, r in in_workers(self._pool, todo)}
            return [results[id(t)] for t in todo]
        return [run_episode(t) for t in todo]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        if self._started_ray:
            import ray

            ray.shutdown()
            self._started_ray = False

    def __enter__(self) -> EpisodePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def episode_keys(cfg: BenchConfig, all_tasks: list[Task]) -> dict[tuple, EpisodeKey]:
    """Each task's full store key: the config hash, the task, the code key of what runs it
    (``code_key.py``; computed once per controller and config) and the digest of the task's
    content, which the code that builds tasks from a config (``spec/``) decides."""
    codes: dict[tuple[str, str], str] = {}
    dumps: dict[int, str] = {}

    def dump(model) -> str:  # scenarios and configs are shared by many tasks: once each
        if id(model) not in dumps:
            dumps[id(model)] = model.model_dump_json()
        return dumps[id(model)]

    out = {}
    for t in all_tasks:
        config = dump(t.controller_config)
        which = (t.controller.name, config)
        if which not in codes:
            codes[which] = episode_code_key(controller_class(t.controller.name), t.controller_config)
        content = "\n".join((dump(t.scenario), dump(t.env), config))
        out[t.key] = EpisodeKey(cfg.config_hash, *t.key, code=codes[which],
                                task=hashlib.sha256(content.encode()).hexdigest()[:16])
    return out


def _say(line: str) -> None:
    tqdm.write(line, file=sys.stderr)


def from_store(cfg: BenchConfig, out: Path, all_tasks: list[Task], keys: dict,
               retry_failed: bool = False, say=_say) -> tuple[dict, list[Task]]:
    """The stored episodes of ``all_tasks`` that can be reused, and the tasks to run: missing,
    stale (other code), corrupt (moved aside, one line each) and retried failures
    (``store.read_stored``)."""
    results, todo, stale, retried = {}, [], 0, 0
    for t in all_tasks:
        path = episode_path(out, cfg.config_hash, t.key)
        got = read_stored(path, keys[t.key], retry_failed)
        if got.status == "ok":
            results[t.key] = got.episode
            continue
        if got.status == "corrupt":
            moved = move_aside(out, path)
            say(f"store: {path}: {got.reason}; moved to {moved[0] if moved else '-'}; "
                "its episode reruns")
        stale += got.status in ("stale", "unkeyed")
        retried += got.status == "failed"
        todo.append(t)
    if stale:
        say(f"store: {stale} stored episode(s) of {cfg.name!r} were made by other code "
            "(another pipealign version, world, sensing, env or controller): they rerun")
    if retried:
        say(f"store: {retried} failed episode(s) of {cfg.name!r} are retried "
            "(environmental failures always, others with --retry-failed)")
    return results, todo


def run(cfg: BenchConfig, out: Path, workers: int | None = None, progress: bool = True,
        backend: str = "local", address: str | None = None, retry_failed: bool = False) -> dict:
    """Run (or resume) every episode of ``cfg``; returns ``{task key: stored result}``.

    A stored episode is reused only if its key, code key and checksum match (``from_store``);
    ``retry_failed`` reruns stored failures. ``backend="ray"`` sends the same tasks to Ray
    (``address`` of a cluster, or a local instance); the results are the same as the local pool's.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    out = Path(out)
    workers = workers or cfg.run.workers
    clear_partial_writes(out, cfg.config_hash)
    all_tasks = tasks(cfg)
    keys = episode_keys(cfg, all_tasks)
    results, todo = from_store(cfg, out, all_tasks, keys, retry_failed)
    tqdm.monitor_interval = 0  # no monitor thread left behind: the report's plots fork (plots.beside)
    bar = tqdm(total=len(all_tasks), initial=len(all_tasks) - len(todo), disable=not progress,
               desc=cfg.name, unit="episode", dynamic_ncols=True)
    failures = 0

    def done(task: Task, res: dict) -> None:
        nonlocal failures
        path = episode_path(out, cfg.config_hash, task.key)
        store_episode(path, res, keys[task.key])
        results[task.key] = load_episode(path)  # as a later run reads it back
        failures += not res["ok"]
        bar.update()
        bar.set_postfix(failed=failures)

    try:
        if backend == "ray":
            _run_ray(todo, address, workers, done)
        elif workers == 1 or _few_own(todo):
            init_worker()
            for t in todo:
                done(t, run_episode(t))
        elif todo:
            handover = registry_handover({t.controller.name for t in todo})
            with EpisodeWorkers(workers, _pool_episode, handover) as pool:
                for t, res in in_workers(pool, todo):
                    done(t, res)
    finally:
        bar.close()
    return {t.key: results[t.key] for t in all_tasks}


#: Up to this many episodes of pipealign's own controllers run in this process whatever the
#: workers: a pool's start (about a second per worker on 2 cores) costs more than it saves on a
#: few episodes (quick.yaml's 6: 7.4 s in-process against 9.8 s with 2 workers). Another's
#: controller (a plugin, a user's class) always runs in workers, where a hang is stopped.
IN_PROCESS_EPISODES = 8


def _few_own(todo: list[Task]) -> bool:
    from pipealign.controllers import REGISTRY
    from pipealign.controllers.registry import LOADED

    def own(name: str) -> bool:
        return name not in LOADED and REGISTRY.get(name, object).__module__.startswith("pipealign.")

    return len(todo) <= IN_PROCESS_EPISODES and all(own(t.controller.name) for t in todo)


#: Up to this many distinct segment problems are solved in this process: a pool's start (about
#: a second per worker on 2 cores) costs more than it saves on a few LPs of about 0.5 s each.
IN_PROCESS_BOUNDS = 4


def _bound_jobs(cfg: BenchConfig) -> dict:
    """Every segment problem of ``cfg``: ``{(variant, scenario id): (lunette, dt, segments, band)}``."""
    jobs = {}
    for var in variants(cfg):
        env_cfg = cfg.variant_env(var)
        nominal, dt, steps, _ = env_cfg.plant()
        for sc in variant_scenarios(cfg, var):
            lunette = nominal if sc.plant is None else sc.plant.bound_lunette(nominal)
            starts = sc.segment_starts_s(dt * steps)
            segs = []
            for i, t0 in enumerate(starts):
                t1 = starts[i + 1] if i + 1 < len(starts) else dt * steps
                before = sc.disturbance_mm(t0 - 1e-9)
                if i == 0:  # from the initial offset, the lunette at that offset
                    offset = np.asarray(sc.initial_offset_mm) + sc.disturbance_mm(0.0)
                    lunette0 = np.asarray(sc.initial_offset_mm)
                else:  # aligned and at rest when the disturbance strikes
                    offset, lunette0 = sc.disturbance_mm(t0) - before, -before
                segs.append((tuple(offset), tuple(lunette0), int(round((t1 - t0) / dt))))
            jobs[(var.label, sc.id)] = (lunette, dt, segs, cfg.band_mm(var.label))
    return jobs


def oracle_bounds(cfg: BenchConfig, workers: int = 1,
                  store: Path | None = None) -> dict[tuple[str, str], list[float]]:
    """The time-optimal bound (s) of every segment, per (variant, scenario id).

    Scenarios that pose the same problem are solved once. With ``store``, each problem's bounds
    are read from ``<store>/bounds/`` where an earlier run left them (keyed by the problem and
    the oracle's code key, so other code solves anew) and the new ones are written there; a
    few problems are solved in this process, more in a pool of ``workers``. The bounds are the
    same floats whichever way they were found (JSON keeps a float's every bit)."""
    jobs = _bound_jobs(cfg)
    unique = {}
    for key, job in jobs.items():
        unique.setdefault(_job_key(job), []).append(key)
    cache = BoundsCache(Path(store)) if store is not None else None
    results = {jk: got for jk in unique if cache and (got := cache.get(jk)) is not None}
    items = [jk for jk in unique if jk not in results]
    if workers > 1 and len(items) > IN_PROCESS_BOUNDS:
        with process_pool(workers) as pool:
            for jk, val in zip(items, pool.map(_bound, [jobs[unique[jk][0]] for jk in items]),
                               strict=True):
                results[jk] = val
    else:
        for jk in items:
            results[jk] = _bound(jobs[unique[jk][0]])
    if cache:
        for jk in items:
            cache.put(jk, results[jk])
    return {key: results[jk] for jk, keys in unique.items() for key in keys}


def bounds_beside_episodes(cfg: BenchConfig, store: Path | None) -> Callable[[], dict] | None:
    """:func:`oracle_bounds` of ``cfg`` started on the second core (``forked.beside``), to be
    solved while the episodes run (quick.yaml's: 1 s, then nothing), when they are few enough
    for one process (:data:`IN_PROCESS_BOUNDS`, stored ones not counted); returns the call that
    waits for them, or None when they are many (then solved afterwards in a pool, as before).
    The bounds are the same floats either way."""
    cache = BoundsCache(Path(store)) if store is not None else None
    pending = {_job_key(job) for job in _bound_jobs(cfg).values()}
    if cache:
        pending = {jk for jk in pending if cache.get(jk) is None}
    if len(pending) > IN_PROCESS_BOUNDS:
        return None
    return beside(oracle_bounds, cfg, 1, store)


class BoundsCache:
    """Solved segment problems under ``<store>/bounds/``: one JSON file per problem, named by
    the digest of the problem (``_job_key``), the oracle's code key and scipy's version (its
    HiGHS solves the LPs), holding the problem itself, which a read compares. A missing,
    unreadable or foreign file is solved again (and replaced)."""

    def __init__(self, store: Path):
        from pipealign.controllers.oracle import TimeOptimalOracle

        scipy_version = importlib.metadata.version("scipy")
        self.folder = store / "bounds"
        self.code = f"{episode_code_key(TimeOptimalOracle)} scipy {scipy_version}"

    def _path(self, job_key: str) -> Path:
        digest = hashlib.sha256(f"{self.code}\n{job_key}".encode()).hexdigest()[:24]
        return self.folder / f"{digest}.json"

    def get(self, job_key: str) -> list[float] | None:
        try:
            doc = json.loads(self._path(job_key).read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or doc.get("job") != job_key or doc.get("code") != self.code:
            return None
        bounds = doc.get("bounds_s")
        if not isinstance(bounds, list):
            return None
        return [math.nan if b is None else float(b) for b in bounds]

    def put(self, job_key: str, bounds: list[float]) -> None:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            atomic_write(self._path(job_key), strict_json(
                {"job": job_key, "code": self.code, "bounds_s": bounds}))
        except OSError:  # a read-only store: the bounds were found, only not kept
            pass


def _job_key(job) -> str:
    lunette, dt, segs, band = job
    return json.dumps([lunette.model_dump(), dt, [[list(map(float, o)), list(map(float, q)), n]
                                                  for o, q, n in segs], band])


def _bound(job) -> list[float]:
    from pipealign.controllers.oracle import min_settling_steps

    lunette, dt, segs, band = job
    out = []
    for offset, lunette0, n in segs:
        steps, _ = min_settling_steps(offset, lunette, dt, max(n, 1), band, "relaxed", lunette0)
        out.append(math.nan if steps is None else steps * dt)
    return out
