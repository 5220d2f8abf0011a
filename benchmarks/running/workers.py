"""The benchmark's worker processes: how they start (forkserver, never fork) and how the
parent's controller registry reaches them.

A worker forked from a parent that has run an image env inherits locks that no thread of it
will release (OpenCV, numba, OpenBLAS pools) and hangs; a forkserver's workers are forked from
a fresh interpreter that has only imported the runner. Such workers know pipealign's own
controllers from their imports, not those a user's module or script registered: the parent
hands each worker the registry's entries by module and name, and the worker imports them.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor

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


HANDOVER_ERRORS: dict[str, str] = {}  # in a worker: controllers its registry lacks, and why


def init_worker(handover: tuple[tuple[str, str, str], ...] = ()) -> None:
    """One thread per worker: OpenBLAS and OpenCV pools would otherwise spin against the other
    workers on the same cores. Then the parent's controllers (``registry_handover``): one
    that fails to import here fails the tasks that use it (``runner._pool_episode``), not the pool."""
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


def process_pool(workers: int, handover=()) -> ProcessPoolExecutor:
    main = sys.modules["__main__"]
    path = getattr(main, "__file__", None)
    if getattr(main, "__spec__", None) is None and path is not None and not os.path.isfile(
            os.path.join(multiprocessing.process.ORIGINAL_DIR or "", path)):
        raise ValueError(f"the main script {path!r} is no file: the benchmark's worker processes "
                         "import it (forkserver): run it from a file, or with 1 worker")
    return ProcessPoolExecutor(max_workers=workers, mp_context=worker_context(),
                               initializer=init_worker, initargs=(handover,))
