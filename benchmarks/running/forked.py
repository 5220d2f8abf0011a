"""Work for the second core of a small run: a function run in a forked child while this process
goes on, its value handed back through a pipe.

A small run spends most of its time in one process (its few episodes run there: a pool's start
costs more than it saves), so the second core idles. The oracle's bounds and half of the plots
need nothing the episodes or the other plots produce: a child forked when they can start does
them there. A fork is cheap where a pool's spawn is not: the child has every module its parent
imported.

A fork is taken only where it is safe: on Linux, and with no other thread alive in this
process (a thread holding a lock at the fork would leave the child's copy locked forever).
Elsewhere, and whenever the child fails (its error, a kill, a value that cannot be pickled),
the function runs in this process when its value is asked for: the caller then gets what a run
without the child gets, the same value or the same error.
"""

from __future__ import annotations

import os
import pickle
import sys
import threading
from collections.abc import Callable
from typing import Any


def fork_is_safe() -> bool:
    """Linux (where ``fork`` is the documented default of long standing), and no thread but
    this one."""
    return sys.platform == "linux" and threading.active_count() == 1


def beside(fn: Callable[..., Any], *args: Any) -> Callable[[], Any]:
    """Start ``fn(*args)`` in a forked child; returns ``value()`` (to be called once), which
    waits for the child and returns what ``fn`` returned. Without a safe fork, or when the child failed,
    ``value()`` calls ``fn(*args)`` here. ``fn`` must not need this process's later state, and
    what it writes must not race this process's own writes."""
    if not fork_is_safe():
        return lambda: fn(*args)
    sys.stdout.flush()
    sys.stderr.flush()
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: compute, send, and leave at once (no atexit, no buffers flushed)
        code = 1
        try:
            os.close(read_end)
            blob = pickle.dumps(fn(*args), pickle.HIGHEST_PROTOCOL)
            with os.fdopen(write_end, "wb") as pipe:
                pipe.write(blob)
            code = 0
        except BaseException:  # noqa: BLE001 - the parent computes it again and sees the error
            pass
        finally:
            os._exit(code)
    os.close(write_end)

    def value() -> Any:
        with os.fdopen(read_end, "rb") as pipe:
            blob = pipe.read()
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) == 0:
            try:
                return pickle.loads(blob)  # noqa: S301 - our own child's bytes
            except Exception:  # noqa: BLE001 - a value that does not come back: computed here
                pass
        return fn(*args)
    return value
