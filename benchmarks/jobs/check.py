"""``pipealign check SPEC``: a controller's conformance run, before it enters a benchmark.

Each check is one line, ``PASS`` or ``FAIL`` with what it found; the exit status is 0 only when
all pass. On the ``lunette`` rig with fast sensing (the sensor's model; the checks are about the
controller, not the frames), one scenario of a random offset and a step:

* ``builds``: the spec resolves and the controller builds from the rig's model alone;
* ``observations only``: it does not declare that it reads ground truth (an ``*_oracle`` cannot
  enter a leaderboard);
* ``finite commands`` and ``within the drive's limits``: what its law returns (before the base
  class replaces a non-finite command by 0), every step of the episode;
* ``reset restores it``: the same episode run twice, ``reset()`` between, gives the same
  commands to the bit (a controller that keeps state across ``reset`` fails);

Each episode resets the controller and teaches it (``wants_teaching``) as the benchmark's runner
does; a law that returns anything but two commands fails the episode's checks, naming the shape.
* ``survives lost frames``: an episode with bursts of dropped frames and an occluded arc, then
  30 observations flagged invalid fed directly (the held values, as the env gives them, and
  NaN values, as a remote sensor may): no exception, every command finite;
* ``compute time``: the 99th percentile of its time per step against the control period;
* ``leaves its observation intact``: no call writes into the arrays it is handed (a benchmark
  hands each call its own copy, so such a write is lost; it is a bug all the same).

Every controller call runs as in a benchmark (``episode.ControllerCalls``): a call past the
limit (``call_timeout_s``, 10 s; ``pipealign check --call-timeout-s``) fails the checks of its
episode, naming the limit, and so does a ``SystemExit`` or a ``KeyboardInterrupt`` the controller
raises; a real Ctrl-C stops the run. ``pipealign check`` runs them in a worker process of its own
(``supervised_checks``), so a controller that ends its process or never returns from a call fails
the checks instead of ending or hanging the command.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass

import numpy as np

from pipealign.benchmarks.jobs.failures import reason
from pipealign.benchmarks.running.episode import (
    CALL_TIMEOUT_S,
    ControllerCalls,
    ControllerFault,
    handed_over,
)
from pipealign.controllers import controller_class, controller_config, make_controller

RIG = {"preset": "lunette", "resolution": 640, "sensing": "fast", "horizon_steps": 300}


@dataclass
class Check:
    name: str
    ok: bool
    detail: str
    usage: bool = False  # failed on the input itself (a spec or config): exit 2, as other verbs

    def line(self) -> str:
        return f"{'PASS' if self.ok else 'FAIL'}  {self.name}: {self.detail}"


def _scenarios():
    from pipealign.envs.world.scenario import DroppedFrames, Occlusion, Scenario, Step

    base = Scenario(id="check", initial_offset_mm=(180.0, -120.0), noise_seed=3, plant_seed=4,
                    disturbances=(Step(t_s=3.0, delta_mm=(-60.0, 40.0)),))
    faulty = base.model_copy(update={"id": "check-faults", "faults": (
        DroppedFrames(t_s=1.0, duration_s=0.3), DroppedFrames(t_s=3.5, duration_s=0.2),
        Occlusion(arc_deg=(30.0, 150.0)))})
    return base, faulty


class WrongShape(ValueError):
    """The law returned something other than two commands."""


LIMIT = "the limit of a controller call; run.call_timeout_s in a benchmark"


class Calls(ControllerCalls):
    """The controller calls of the checks, under the limit, each observation handed over as a
    copy and compared after the call: the first write into one is kept in ``wrote``."""

    def __init__(self, limit_s: float):
        super().__init__(limit_s, LIMIT)
        self.wrote = ""

    def act(self, ctl, obs: dict, where: str) -> np.ndarray:
        seen = handed_over(obs)
        u = self.call(1, ctl.raw_act, seen)
        if not self.wrote:
            for k, v in obs.items():
                if isinstance(v, np.ndarray) and not np.array_equal(v, seen[k], equal_nan=True):
                    self.wrote = f"act wrote into observation[{k!r}] ({where})"
                    break
        return u


def _episode(env, ctl, scenario, calls: Calls) -> tuple[np.ndarray, list[float], np.ndarray]:
    """The raw commands of the law, its times per step and the true final error; the
    controller is reset and, if it wants it, taught, as the benchmark's runner does."""
    obs, _ = env.reset(seed=0, options={"scenario": scenario})
    calls.call(5, ctl.reset)
    if ctl.wants_teaching:
        calls.call(2, ctl.teach, env.aligned_observation())
    raw, times = [], []
    while True:
        t0 = time.perf_counter()
        # the law's own output, unsanitised
        u = np.asarray(calls.act(ctl, obs, f"{scenario.id}, step {len(raw)}"), float)
        times.append(time.perf_counter() - t0)
        if u.shape != (2,):
            raise WrongShape(f"act returned shape {u.shape} at step {len(raw)}; a command is "
                             "two speeds, mm/s (horizontal, vertical)")
        raw.append(u)
        obs, _, term, trunc, info = env.step(np.where(np.isfinite(u), u, 0.0))
        if term or trunc:
            return np.array(raw), times, np.asarray(info["true_error_mm"])


def run_checks(spec: str, config: dict | None = None,
               call_timeout_s: float = CALL_TIMEOUT_S) -> list[Check]:
    """Every check of the module's docstring, in order; a check that cannot run fails."""
    with Calls(call_timeout_s) as calls:
        return _checks(spec, config, calls)


def _checks(spec: str, config: dict | None, calls: Calls) -> list[Check]:
    from pipealign.envs.pipe_align_env import PipeAlignEnv

    out: list[Check] = []
    base, faulty = _scenarios()
    try:  # a spec that names no controller, a config it refuses: bad input, one line
        controller_config(spec, config or {})
    except ValueError as exc:
        return [Check("builds", False, str(exc), usage=True)]
    try:
        cls = controller_class(spec)
        env = PipeAlignEnv(config=RIG)
        env.reset(seed=0, options={"scenario": base})  # built after reset, as the runner does
        rig = env.rig_model()
        ctl = calls.call(3, make_controller, spec, rig, config or {})
    except Exception as exc:  # noqa: BLE001 - a check reports, it does not crash
        return [Check("builds", False, _why(exc))]
    out.append(Check("builds", True, f"{type(ctl).__name__} ({cls.name}) from the rig model"))
    oracle = bool(getattr(cls, "uses_ground_truth", False))
    out.append(Check("observations only", not oracle,
                     "reads ground truth: an oracle cannot enter a leaderboard" if oracle
                     else "declares no use of ground truth"))
    limit = rig.speed_limit
    try:
        first, times, err = _episode(env, ctl, base, calls)
    except Exception as exc:  # noqa: BLE001
        out += [Check(n, False, "the episode raised: " + _why(exc))
                for n in ("finite commands", "within the drive's limits", "reset restores it")]
    else:
        bad = np.flatnonzero(~np.isfinite(first).all(axis=1))
        out.append(Check("finite commands", not bad.size, f"a non-finite command at step {bad[0]}"
                         if bad.size else f"{len(first)} steps, every command finite"))
        peak = float(np.nanmax(np.abs(first))) if np.isfinite(first).any() else math.nan
        within = bool(np.isfinite(peak) and peak <= limit * (1 + 1e-9))
        out.append(Check("within the drive's limits", within,
                         f"peak {peak:.1f} mm/s against the {limit:g} mm/s limit"))
        try:
            second, _, _ = _episode(env, ctl, base, calls)
            same = first.shape == second.shape and np.array_equal(first, second, equal_nan=True)
            where = "" if same else _first_difference(first, second)
            out.append(Check("reset restores it", same, "the same episode twice gives the same "
                             "commands" if same else f"after reset() the commands differ{where}"))
        except Exception as exc:  # noqa: BLE001
            out.append(Check("reset restores it", False, "the second episode raised: " + _why(exc)))
        out.append(Check("compute time", *_timing(times, rig.dt_s)))
        final = f"; final true error {float(err):.2f} mm" if np.isfinite(err) else ""
        out[-1].detail += final
    out.append(Check("survives lost frames", *_survives(env, ctl, faulty, calls)))
    out.append(Check("leaves its observation intact", not calls.wrote, (
        f"{calls.wrote}: a controller must not write into its observation (a benchmark hands "
        "each call its own copy, so the write is lost): copy an array before changing it")
        if calls.wrote else "no call wrote into the observation it was handed"))
    return out


def _survives(env, ctl, faulty, calls: Calls) -> tuple[bool, str]:
    try:
        raw, _, _ = _episode(env, ctl, faulty, calls)
        obs, _ = env.reset(seed=0, options={"scenario": faulty})
        calls.call(5, ctl.reset)
        calls.act(ctl, obs, "after reset")
        bad = [{**obs, "valid": np.array([0], np.int8)},
               {**obs, "centre_mm": np.full(2, np.nan, np.float32),
                "ring_features": np.full(3, np.nan, np.float32), "valid": np.array([0], np.int8)}]
        fed = [np.asarray(calls.act(ctl, o, "an invalid observation"), float) for o in bad * 15]
    except Exception as exc:  # noqa: BLE001
        return False, "raised: " + _why(exc)
    finite = np.isfinite(raw).all() and all(np.isfinite(u).all() for u in fed)
    return bool(finite), ("dropped frames, an occluded arc and 30 invalid observations, every "
                          "command finite" if finite else "a non-finite command on a lost frame")


def _timing(times: list[float], dt: float) -> tuple[bool, str]:
    p50, p99 = (float(np.percentile(times, q)) * 1e3 for q in (50, 99))
    return p99 < dt * 1e3, (f"median {p50:.3f} ms, p99 {p99:.3f} ms per step against the "
                            f"{dt * 1e3:g} ms period")


def _first_difference(a: np.ndarray, b: np.ndarray) -> str:
    n = min(len(a), len(b))
    diff = np.flatnonzero(~np.isclose(a[:n], b[:n], rtol=0, atol=0, equal_nan=True).all(axis=1))
    return f" from step {diff[0]}" if diff.size else " in length"


def _why(exc: BaseException) -> str:
    if isinstance(exc, ControllerFault):
        return str(exc)
    return reason("".join(traceback.format_exception_only(type(exc), exc)))


def supervised_checks(spec: str, config: dict | None = None,
                      call_timeout_s: float = CALL_TIMEOUT_S) -> list[Check]:
    """``run_checks`` in a worker process of its own, watched from this one: a controller that
    ends its process (``os._exit``), or whose call outlives the limit without returning to
    Python (C code, a swallowed alarm, a timer it cleared), fails the checks, naming why,
    instead of ending or hanging ``pipealign check``."""
    from pipealign.benchmarks.running.workers import EpisodeWorkers, registry_handover

    with EpisodeWorkers(1, run_checks, registry_handover()) as worker:
        [(_, (kind, value))] = list(worker.map([(spec, config, call_timeout_s)]))
    if kind == "done":
        return value
    if kind == "setup":
        raise ValueError(value)
    return [Check("runs to the end", False, value.replace("running this episode",
                                                           "during the checks"))]


def check_command(args) -> int:
    """``pipealign check``: print one line per check, then one that counts the failed checks
    and gives the first one's reason; 0 only when all pass, 1 when one fails, 2 (ValueError)
    when the spec or the config is refused before anything runs."""
    limit = getattr(args, "call_timeout_s", None) or CALL_TIMEOUT_S
    if args.config_json is not None:  # refused here, before a worker starts for the checks
        controller_config(args.controller, args.config_json)
    checks = supervised_checks(args.controller, args.config_json, limit)
    if checks and checks[0].usage:
        raise ValueError(checks[0].detail)
    for c in checks:
        print(c.line())
    failed = [c for c in checks if not c.ok]
    print(f"{args.controller}: " + ("every check passed" if not failed else
                                    f"{len(failed)} of {len(checks)} checks failed "
                                    f"({', '.join(c.name for c in failed)}); the first: "
                                    f"{failed[0].name}: {failed[0].detail}"))
    return 0 if not failed else 1
