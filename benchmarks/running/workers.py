"""The benchmark's worker processes: how they start (forkserver, never fork) and how the
parent's controller registry reaches them.

A worker forked from a parent that has run an image env inherits locks that no thread of it
will release (OpenCV, numba, OpenBLAS pools) and hangs; a forkserver's workers are forked from
a fresh interpreter that has only imported the runner. Such workers know pipealign's own
controllers from their imports, not those a user's module or script registered: the parent
hands each worker the registry's entries by module and name, and the worker imports them.

Episodes run in ``EpisodeWorkers``, a small pool of its own: a worker that dies mid-episode
(``os._exit``, a segfault, killed) fails that episode alone and is replaced; one whose
controller call never returns to Python is stopped past its limit; and no worker outlives the
main process, however it ends (``_follow_parent``).
"""

from __future__ import annotations

import ctypes
import importlib
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.connection import wait

from pipealign.benchmarks.running.episode import WHAT, over_limit, share_slot
from pipealign.controllers import REGISTRY
from pipealign.controllers.registry import LOADED, load_controller

# Workers start with forkserver, never fork: forked from a parent that has run an image env
# (OpenCV/numba/OpenBLAS pools started), children inherit locks no thread releases and hang. The
# server is a fresh interpreter that only imports the runner (the preload; it runs nothing, so
# no pool is busy) and forks each worker from it. Measured, 2 workers on 2 cores: a pool starts
# in 3.2-4.2 s with spawn, every time; forkserver with the preload 2.2-3.3 s the first time,
# 0.1 s after (a bench starts two pools, tune more); `pipealign bench configs/quick.yaml`,
# median of 3: fork 12.6 s, spawn 19.0 s, forkserver 15.1 s (17.3 s without the preload).
# Workers import the main script themselves (not preloaded), as with spawn.
_PRELOAD = ["pipealign.benchmarks.running.runner"]


def worker_context() -> multiprocessing.context.BaseContext:
    """The start method of every process pool of the benchmarks (forkserver; spawn where the
    platform has none)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)  # only read when the server starts
    return ctx


class WorkerSetupError(RuntimeError):
    """A worker could not set up a task's controller (raised in the parent, never stored)."""


def _unreachable(cls: type) -> str | None:
    """Why a worker could not import ``cls`` by its module and qualified name (None: it can)."""
    module, qualname = cls.__module__, cls.__qualname__
    if "<locals>" in qualname:
        return "it is defined inside a function"
    mod = sys.modules.get(module)
    if mod is None:
        return f"its module {module!r} is not imported"
    if module == "__main__" and not getattr(mod, "__file__", None):
        return "it is defined in an interactive session (__main__ has no file to import)"
    obj = mod
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
    if obj is not cls:
        return f"{module}.{qualname} is another object (the class was redefined or renamed)"
    return None


def _cannot(name: str, cls: type, reason: str) -> str:
    return (f"controller {name!r} ({cls.__module__}.{cls.__qualname__}) cannot run in the "
            f"benchmark's worker processes: {reason}. A worker imports a registered controller "
            "by its module and name: define the class at the top level of an importable module "
            "(a script's own classes need `if __name__ == \"__main__\":` around its run), or "
            "run with 1 worker")


def registry_handover(needed=()) -> tuple[tuple[str, str, str], ...]:
    """``(name, module, qualname)`` of every registered controller, for the workers to import
    and register: a worker has pipealign's own from its imports, not those a user's module or
    script registered (a forked worker had them only because it was forked). ValueError naming
    the controller if one of ``needed`` cannot reach a worker; others that cannot are left out."""
    out = []
    for name, cls in REGISTRY.items():
        if name in LOADED:  # a plugin: the worker loads it by its spec, as this process did
            out.append((name, "", ""))
            continue
        reason = _unreachable(cls)
        if reason is None:
            out.append((name, cls.__module__, cls.__qualname__))
        elif name in needed:
            raise ValueError(_cannot(name, cls, reason))
    return tuple(out)


#: What the BLAS libraries (OpenBLAS, scipy's OpenBLAS, MKL, OpenMP's) read as they load.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

HANDOVER_ERRORS: dict[str, str] = {}  # in a worker: controllers its registry lacks, and why


def init_worker(handover: tuple[tuple[str, str, str], ...] = ()) -> None:
    """One thread per worker: OpenBLAS and OpenCV pools would otherwise spin against the other
    workers on the same cores. Then the parent's controllers (``registry_handover``): one
    that fails to import here fails the tasks that use it (``runner._pool_episode``), not the pool.

    ``threadpool_limits`` reaches only the libraries already loaded; scipy's own OpenBLAS loads
    later (scipy.optimize and scipy.ndimage are imported on first use), and reads its thread
    count from the environment as it loads: hence the variables, set first."""
    for var in BLAS_THREAD_VARIABLES:
        os.environ[var] = "1"
    import cv2
    from threadpoolctl import threadpool_limits

    cv2.setNumThreads(1)
    threadpool_limits(1)
    for name, module, qualname in handover:
        try:
            if not module:
                load_controller(name)
                continue
            obj = importlib.import_module(module)
            for part in qualname.split("."):
                obj = getattr(obj, part)
        except BaseException as exc:  # noqa: BLE001 - reported by the tasks that need it
            where = f"{module}.{qualname}" if module else "a plugin"
            HANDOVER_ERRORS[name] = (f"controller {name!r} ({where}) cannot be "
                                      f"imported in a benchmark worker process: "
                                      f"{type(exc).__name__}: {exc}")
        else:
            REGISTRY[name] = obj


def _check_main_script() -> None:
    main = sys.modules["__main__"]
    path = getattr(main, "__file__", None)
    if getattr(main, "__spec__", None) is None and path is not None and not os.path.isfile(
            os.path.join(multiprocessing.process.ORIGINAL_DIR or "", path)):
        raise ValueError(f"the main script {path!r} is no file: the benchmark's worker processes "
                         "import it (forkserver): run it from a file, or with 1 worker")


def process_pool(workers: int, handover=()) -> ProcessPoolExecutor:
    """A plain process pool of the benchmark's workers, for work that runs no controller (the
    oracle bounds); episodes run in ``EpisodeWorkers``."""
    _check_main_script()
    return ProcessPoolExecutor(max_workers=workers, mp_context=worker_context(),
                               initializer=_pool_init, initargs=(handover, os.getpid()))


def _pool_init(handover, main_pid: int) -> None:
    _follow_parent(main_pid)  # no orphans of a killed run here either (the bounds' phase)
    init_worker(handover)


def _follow_parent(main_pid: int) -> None:
    """End this worker when the main process is gone, even if it is stuck in C code holding
    the GIL: the kernel's parent-death signal, its parent being the forkserver, which exits when
    no process holds its "alive" pipe's write end (the worker closes its own copy: it starts
    no processes), and, where there is no prctl, a thread that watches the main process."""
    server = getattr(multiprocessing.forkserver, "_forkserver", None)
    alive = getattr(server, "_forkserver_alive_fd", None)
    if isinstance(alive, int):
        os.close(alive)
        server._forkserver_alive_fd = None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        parent = os.getppid()
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # it died before the prctl took
            os._exit(1)
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(main_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # the pid is another user's now: ours is gone
                os._exit(1)

    threading.Thread(target=watch, name="follow-parent", daemon=True).start()


def _serve(conn, fn, handover, slots, offset: int, main_pid: int) -> None:
    """A worker's loop: ``fn(*job)`` for each job received, its reply sent back; ends at EOF
    (the parent is gone) or on ``None``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops the pool
    _follow_parent(main_pid)
    init_worker(handover)
    share_slot(slots, offset)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            reply = ("done", fn(*job))
        except WorkerSetupError as exc:
            reply = ("setup", str(exc))
        conn.send(reply)


class _Worker:
    def __init__(self, process, conn, offset: int):
        self.process, self.conn, self.offset = process, conn, offset
        self.job: int | None = None


class EpisodeWorkers:
    """``workers`` processes (forkserver) that each run one job at a time: ``map`` yields
    ``(index, reply)`` as jobs finish, the reply ``("done", result)``, ``("setup", message)``
    (``WorkerSetupError``) or ``("lost", reason)``: the worker died running the job, or its
    controller call passed its limit without returning to Python and the worker was stopped.
    Such a worker is replaced and the other jobs go on. ``close`` (or the ``with`` block's end,
    a Ctrl-C included) stops every worker."""

    def __init__(self, workers: int, fn, handover=()):
        _check_main_script()
        self.ctx, self.fn, self.handover = worker_context(), fn, handover
        self.slots = self.ctx.RawArray("d", 3 * workers)  # deadline, limit, WHAT code
        self.workers = [self._start(3 * i) for i in range(workers)]
        self.starts_failed = 0

    def _start(self, offset: int) -> _Worker:
        mine, theirs = self.ctx.Pipe()
        self.slots[offset] = 0.0
        process = self.ctx.Process(target=_serve, daemon=True, name="pipealign-worker",
                                   args=(theirs, self.fn, self.handover, self.slots, offset,
                                         os.getpid()))
        process.start()
        theirs.close()  # the worker's end: its death is our EOF
        return _Worker(process, mine, offset)

    def _replace(self, w: _Worker) -> None:
        w.conn.close()
        if w.process.is_alive():
            w.process.kill()
        w.process.join()
        self.workers[self.workers.index(w)] = self._start(w.offset)

    def map(self, jobs: list[tuple]):
        try:
            yield from self._map(jobs)
        finally:  # left early (an error, a setup failure): no stale job outlives the call
            for w in self.workers:
                if w.job is not None:
                    w.process.kill()
                    w.process.join()
                    w.job = None

    def _map(self, jobs: list[tuple]):
        for w in list(self.workers):  # stopped by a call left early: started again
            if not w.process.is_alive():
                self._replace(w)
        queue = deque(range(len(jobs)))
        while queue or any(w.job is not None for w in self.workers):
            for w in list(self.workers):
                if w.job is None and queue:
                    try:
                        w.conn.send(jobs[queue[0]])
                    except OSError:  # it died idle: another takes the job in the next round
                        self._died_idle(w)
                        continue
                    w.job = queue.popleft()
            busy = [w for w in self.workers if w.job is not None]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy], 0.25)
            for w in busy:
                reply = self._reply(w, ready)
                if reply is not None:
                    index, w.job = w.job, None
                    yield index, reply

    def _died_idle(self, w: _Worker) -> None:
        self.starts_failed += 1
        if self.starts_failed > 3 * len(self.workers):
            raise RuntimeError(f"benchmark worker processes die before any episode (exit code "
                               f"{w.process.exitcode}): run with 1 worker to see why")
        self._replace(w)

    def _reply(self, w: _Worker, ready) -> tuple | None:
        if w.conn in ready:
            try:
                return w.conn.recv()
            except (EOFError, OSError):
                pass  # it died before its reply: below
        if w.process.sentinel in ready or not w.process.is_alive():
            w.process.join()
            reason = died(w.process.exitcode)
        else:
            deadline, limit, what = self.slots[w.offset:w.offset + 3]
            if not deadline or time.monotonic() < deadline:
                return None
            reason = (over_limit(int(what), limit) + " and never returned to Python: the "
                      f"worker running {WHAT[int(what)] or 'it'} was stopped")
        self._replace(w)
        return ("lost", reason)

    def close(self, wait_s: float = 2.0) -> None:
        """Stop every worker: asked to end, killed after ``wait_s`` (0: at once)."""
        for w in self.workers:
            try:
                w.conn.send(None)
            except OSError:
                pass
        end = time.monotonic() + wait_s
        for w in self.workers:
            w.process.join(max(0.0, end - time.monotonic()))
            if w.process.is_alive():
                w.process.kill()
                w.process.join()
            w.conn.close()
        self.workers = []

    def __enter__(self) -> EpisodeWorkers:
        return self

    def __exit__(self, kind, *exc) -> None:
        self.close(0.0 if kind is not None else 2.0)  # a Ctrl-C, an error: no episode to wait for


def died(exitcode: int | None) -> str:
    """Why a worker's episode has no result: the worker process died (its exit code or signal)."""
    if exitcode is not None and exitcode < 0:
        try:
            how = f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            how = f"killed by signal {-exitcode}"
    else:
        how = f"exit code {exitcode}"
    return f"the worker process died ({how}) running this episode"
