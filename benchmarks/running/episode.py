"""One episode: a task (variant, controller, frozen scenario, env and controller configs) run to
its horizon in this process, its whole trajectory returned as arrays (or its failure, with the
traceback). The runner (``runner.py``) decides where and when; this module is what an episode
*is*, and its source is part of every stored episode's code key (``store.py``).

Every call into the controller (building it, ``teach``, ``act``) goes through ``ControllerCalls``:
a wall-time limit per call (``run.call_timeout_s``), a ``SystemExit``, a ``KeyboardInterrupt``
that no Ctrl-C caused or any other ``BaseException`` of the controller turned into a failed
episode, and observations handed over as copies, so that what is recorded is the env's value,
never what a controller wrote into its own copy."""

from __future__ import annotations

import signal
import threading
import time
import traceback
from dataclasses import dataclass

import numpy as np

from pipealign.benchmarks.spec.config import ControllerSpec
from pipealign.controllers import ControllerConfig, controller_class, make_controller
from pipealign.envs.config import EnvConfig
from pipealign.envs.world.scenario import Scenario

CALL_TIMEOUT_S = 10.0  # run.call_timeout_s's default
#: The exceptions of a failure of the world outside an episode (raised outside the
#: controller's calls): a served simulator refused, dropped or timed out the connection.
ENVIRONMENTAL = (ConnectionError, TimeoutError)


@dataclass(frozen=True)
class Task:
    variant: str
    controller: ControllerSpec
    scenario: Scenario
    env: EnvConfig  # the variant's env, validated
    training_seed: int
    controller_config: ControllerConfig  # the controller's own Config, the training seed set
    call_timeout_s: float = CALL_TIMEOUT_S  # run.call_timeout_s: how it runs, not what it is

    @property
    def key(self) -> tuple[str, str, str, int]:
        """(variant, controller label, scenario id, training seed: 0 for untrained ones)."""
        return (self.variant, self.controller.key, self.scenario.id, self.training_seed)


_ENVS: dict = {}


def _env(cfg: EnvConfig):
    """A worker's env for ``cfg`` (kept: building one costs more than a short episode), keyed
    by the typed config's canonical JSON."""
    from pipealign.envs.pipe_align_env import PipeAlignEnv

    key = cfg.model_dump_json()
    if key not in _ENVS:
        if len(_ENVS) >= 4:
            _ENVS.pop(next(iter(_ENVS))).close()
        _ENVS[key] = PipeAlignEnv(config=cfg)
    return _ENVS[key]


BUILD_FACTOR = 10  # building a controller may import its libraries and load a model (torch: 6 s)
KILL_GRACE_S = 1.0  # after the limit, the pool's parent stops a worker that never returned
WHAT = ("", "act", "teach", "building the controller", "flags", "reset")  # a call's code


class ControllerFault(Exception):
    """A controller call that ran past its limit, or ended with a ``BaseException`` that is no
    error (``SystemExit``, a ``KeyboardInterrupt`` of its own, ...): its episode fails."""


class _Expired(BaseException):
    """Raised by the alarm inside a controller call: no ``except Exception`` of the controller's
    catches it."""


class ControllerCalls:
    """The controller calls of one episode, in this thread: each under a wall-time limit.

    The limit is SIGALRM (``setitimer``), armed only while a controller call runs and cleared
    before the harness goes on, so it never fires in the harness's own code; it repeats every
    0.5 s if a controller swallows it. It cannot interrupt C code that never returns to Python
    (a pool worker's parent stops such a worker: ``share_slot``), and outside the main thread
    there is no alarm. A real Ctrl-C (SIGINT, seen by a handler installed for the episode) still
    stops the run, raised inside the controller's call or at the next one; a
    ``KeyboardInterrupt`` the controller raises itself fails its episode."""

    def __init__(self, limit_s: float = CALL_TIMEOUT_S, setting: str = "run.call_timeout_s"):
        self.limit_s, self.setting = float(limit_s), setting
        self.armed = self.sigint = self.raised = False
        self._saved: dict = {}

    def __enter__(self) -> ControllerCalls:
        if threading.current_thread() is threading.main_thread():
            self._saved[signal.SIGALRM] = signal.signal(signal.SIGALRM, self._alarm)
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not a worker's
                self._saved[signal.SIGINT] = signal.signal(signal.SIGINT, self._interrupt)
        return self

    def __exit__(self, kind, *exc) -> None:
        if signal.SIGALRM in self._saved:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
        self._saved.clear()
        if self.sigint and kind is None:  # a Ctrl-C after the last call
            raise KeyboardInterrupt

    def _alarm(self, signum, frame) -> None:
        if self.armed:
            raise _Expired

    def _interrupt(self, signum, frame) -> None:
        # Raised in the controller's call, or at the next one: never inside the env's own code
        # (a KeyboardInterrupt through a C++ extension's callback aborts the process).
        self.sigint = True
        if self.armed:
            raise KeyboardInterrupt

    def call(self, what: int, fn, *args):
        """``fn(*args)``, one controller call (``what``: a code of ``WHAT``), under the limit."""
        if self.sigint:
            raise KeyboardInterrupt
        limit = self.limit_s * (BUILD_FACTOR if what == 3 else 1)
        if _SLOT is not None:
            _SLOT[0][_SLOT[1]:_SLOT[1] + 3] = [time.monotonic() + limit + KILL_GRACE_S, limit, what]
        alarm = signal.SIGALRM in self._saved
        try:
            if alarm:
                self.armed = True
                signal.setitimer(signal.ITIMER_REAL, limit, 0.5)
            return fn(*args)
        except _Expired as exc:
            raise ControllerFault(over_limit(what, limit, self.setting)) from exc
        except KeyboardInterrupt as exc:
            if self.sigint:  # the user's Ctrl-C: the run stops
                raise
            raise ControllerFault(f"{WHAT[what]} raised KeyboardInterrupt (no Ctrl-C: the "
                                  "controller's own)") from exc
        except Exception:
            self.raised = True  # the controller's own error: never the world's fault
            raise
        except BaseException as exc:  # noqa: BLE001 - a controller must not end the process
            raise ControllerFault(f"{WHAT[what]} raised {type(exc).__name__}({_args(exc)}): a "
                                  "controller call must return a value, not end the process"
                                  ) from exc
        finally:
            self.armed = False
            if alarm:
                signal.setitimer(signal.ITIMER_REAL, 0)
            if _SLOT is not None:
                _SLOT[0][_SLOT[1]] = 0.0


def over_limit(what: int, limit: float, setting: str = "run.call_timeout_s") -> str:
    """The failure of a call that ran past ``limit``, naming the setting."""
    scaled = f"{BUILD_FACTOR} x " if what == 3 else ""
    return f"{WHAT[what]} took longer than {limit:g} s ({scaled}{setting})"


def _args(exc: BaseException) -> str:
    return ", ".join(map(repr, exc.args))


_SLOT: tuple | None = None  # (shared array, offset) of a pool worker: see share_slot


def share_slot(array, offset: int) -> None:
    """In a pool worker: publish each controller call's deadline, limit and ``WHAT`` code at
    ``array[offset:offset + 3]`` (deadline 0 between calls), for the parent to stop a worker
    whose call never returns to Python."""
    global _SLOT
    _SLOT = (array, offset)


def handed_over(obs: dict) -> dict:
    """The observation as the controller gets it: its own copy of every array, so that what it
    writes into them changes neither the env's held measurement nor what is recorded."""
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in obs.items()}


def run_episode(task: Task) -> dict:
    """One episode: the whole trajectory as arrays, or a failure with its traceback (a
    controller call past ``task.call_timeout_s``, or one that raised anything, ``SystemExit``
    included, fails it: ``ControllerCalls``)."""
    calls = ControllerCalls(task.call_timeout_s)
    try:
        with calls:
            return _episode(task, calls)
    except Exception as exc:  # noqa: BLE001 - one bad episode must not stop the others
        # The world outside failed (a served simulator down or slow), not the controller: the
        # store retries such an episode on every run.
        outside = isinstance(exc, ENVIRONMENTAL) and not calls.raised
        return {"ok": False, "traceback": traceback.format_exc(), "environmental": outside}


def _episode(task: Task, calls: ControllerCalls) -> dict:
    oracle = controller_class(task.controller.name).uses_ground_truth
    # An oracle never reads a frame.
    env = _env(task.env.model_copy(update={"sensing": "none"}) if oracle else task.env)
    obs, info = env.reset(seed=0, options={"scenario": task.scenario})
    # After reset: a snapshot calibration sets the geometry the controller may know.
    ctl = calls.call(3, make_controller, task.controller.name, env.rig_model(),
                     task.controller_config)
    if ctl.wants_teaching:
        calls.call(2, ctl.teach, env.aligned_observation())  # fresh arrays, its own
    rec = {k: [] for k in ("t_s", "true_centre_mm", "measured_centre_mm", "command_mm_s",
                           "valid", "lunette_mm")}
    failure = ""
    while True:
        seen = handed_over(obs)
        u = calls.call(1, ctl.act, seen, info) if oracle else calls.call(1, ctl.act, seen)
        obs, _, term, trunc, info = env.step(u)
        rec["t_s"].append(info["t_s"])
        rec["true_centre_mm"].append(info["true_centre_mm"])
        rec["measured_centre_mm"].append(tuple(obs["centre_mm"].tolist()))  # a copy, now
        rec["command_mm_s"].append(info["applied_command_mm_s"])
        rec["valid"].append(bool(obs["valid"][0]))
        rec["lunette_mm"].append(info["lunette_mm"])
        if term or trunc:
            failure = info["failure"]
            break
    arrays = {k: np.asarray(v, float if k != "valid" else bool) for k, v in rec.items()}
    arrays["compute_s"] = np.asarray(ctl.compute_times_s, float)
    arrays["segments_s"] = np.asarray(task.scenario.segment_starts_s(env.horizon * env.dt))
    arrays["horizon_s"] = np.asarray(env.horizon * env.dt)
    return {"ok": True, "arrays": arrays, "failure": failure,
            "flags": [f for f in calls.call(4, ctl.flags) if f]}
