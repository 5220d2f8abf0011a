"""The lunette: two motor axes (horizontal, vertical) that move the pipe.

Per axis, the structure of the paper's Fig. 3: speed command -> closed speed loop of the motor
(a first-order lag with time constant ``tau_s``, its acceleration limited) -> integrator ->
position. Around it: a speed limit, a deadband on the command, backlash between motor and
pipe, speed noise, a travel limit, and a command delay.

Integration is exact for a command held over the control period: the lag is solved in closed
form, split where the acceleration limit starts or stops binding, so results do not depend on
the control period beyond the hold itself. Backlash is applied at the end of each period.

Presets (their parameters live in ``envs/rig.py``, the rig's description)
-------
``lunette`` (default), a realistic rig:
    speed limit 100 mm/s (large lunettes move a pipe of several tonnes slowly, typically
    50-150 mm/s), acceleration 500 mm/s^2 (reaches full speed in 0.2 s without shaking the
    pipe), speed-loop time constant 50 ms (a servo drive's closed speed loop), travel +-450 mm
    about the aligned position, deadband and backlash off, speed noise 0.2 mm/s, command applied
    at once; the camera runs at 50 Hz (``dt = 0.02 s``) with one frame of measurement latency;
    episodes last 12 s (600 steps): the paper's 390 mm start takes at least 3.1 s at the speed
    limit, and a controller 1.5 times slower than PID-PBVS (3.7 s) still settles before the
    mid-episode disturbance at 6 s, with 2 s of steady state left.
``seed``, the seed's experiment (``docs/seed.md``): a pure integrator (no lag, no limits, no noise),
    ``dt = 0.01 s``, 100 steps, the command applied one sample late, no measurement latency;
    each command moves the rig for the Unity server's frame time, 1/60 s (``move_time_s``),
    while the loop's clock advances 0.01 s: what the seed's server does with a move command.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numba import njit

from ..rig import PRESETS, LunetteConfig

__all__ = ["PRESETS", "Lunette", "LunetteConfig", "lag_step", "limit_command", "move_axes",
           "plant_params"]


@njit(cache=True)
def lag_step(v0: float, target: float, tau: float, amax: float, t: float) -> tuple[float, float]:
    """Exact speed and travelled distance after ``t`` of a first-order lag towards ``target``
    whose rate is limited to ``amax`` (``inf``: no limit)."""
    if tau == 0.0:
        return target, target * t
    gap = target - v0
    dist = 0.0
    if abs(gap) > amax * tau:
        # Rate-limited phase: constant acceleration until the lag's own rate drops below amax.
        t1 = min((abs(gap) - amax * tau) / amax, t)
        a = math.copysign(amax, gap)
        dist += v0 * t1 + 0.5 * a * t1 * t1
        v0 += a * t1
        t -= t1
        gap = target - v0
        if t <= 0.0:
            return v0, dist
    decay = math.exp(-t / tau)
    dist += target * t - gap * tau * (1.0 - decay)
    return target - gap * decay, dist


@njit(cache=True)
def limit_command(command, speed_limit: float, deadband: float, out) -> None:
    """The command as the drive takes it: within the speed limit (``inf``: none), 0 in the deadband."""
    for i in range(2):
        c = min(max(command[i], -speed_limit), speed_limit)
        out[i] = 0.0 if abs(c) < deadband else c


@njit(cache=True)
def move_axes(position, speed, output, new_output, applied, noise, stall_x: bool, stall_y: bool,
              params) -> bool:
    """One period of both axes: ``position`` and ``speed`` in place, the pipe's side into
    ``new_output`` (``output`` the last one, for backlash); True when the travel limit was hit.
    ``noise``: the period's speed noise (mm/s, 2); ``params``: :func:`plant_params`."""
    tau, amax, move, travel, backlash = params[0], params[1], params[2], params[3], params[4]
    hit = False
    for i in range(2):
        stalled = stall_x if i == 0 else stall_y
        target = 0.0 if stalled else applied[i]
        v, d = lag_step(speed[i], target, tau, amax, move)
        if stalled:
            v, d = 0.0, 0.0
        x = position[i] + d + noise[i] * move
        if abs(x) > travel:
            x, v = math.copysign(travel, x), 0.0
            hit = True
        position[i], speed[i] = x, v
    half = backlash / 2
    for i in range(2):
        new_output[i] = (min(max(output[i], position[i] - half), position[i] + half)
                         if backlash > 0 else position[i])
    return hit


def plant_params(cfg: LunetteConfig, dt: float) -> np.ndarray:
    """What :func:`move_axes` needs of a config: tau, acceleration limit, move time, travel
    limit, backlash (a missing limit is ``inf``)."""
    move = dt if cfg.move_time_s is None else cfg.move_time_s
    inf = math.inf
    return np.array([cfg.tau_s, inf if cfg.accel_limit_mm_s2 is None else cfg.accel_limit_mm_s2,
                     move, inf if cfg.travel_limit_mm is None else cfg.travel_limit_mm,
                     cfg.backlash_mm])


class Lunette:
    """Two independent axes; ``step(command, dt)`` advances one control period.

    ``position`` is the motor-side position driven by the commands; ``output`` is what moves
    the pipe (equal to it without backlash). Noise comes from the generator given at reset,
    the plant's own stream.
    """

    def __init__(self, config: LunetteConfig):
        self.config = config
        self._params, self._params_dt = None, None
        self.reset(np.zeros(2), np.random.default_rng(0))

    def reset(self, position_mm, rng: np.random.Generator) -> None:
        self.position = np.array(position_mm, float)
        self.output = self.position.copy()
        self.speed = np.zeros(2)
        self.rng = rng
        self._queue: deque = deque([np.zeros(2)] * self.config.command_delay_steps)
        self.at_travel_limit = False

    def step(self, command_mm_s, dt: float, stalled=(False, False),
             stiction_mm_s: float = 0.0) -> np.ndarray:
        """Apply a speed command (mm/s, 2 axes) for ``dt`` s; returns the applied (clipped) command.

        ``stiction_mm_s``: static friction (the true plant's, ``scenario.PlantDeviation``): an
        axis at rest (speed under a tenth of it) ignores a smaller command as it arrives, after
        the command delay and before the drive's limit and deadband (static maps: where they act
        in the delay does not matter)."""
        cfg = self.config
        self._queue.append(np.array(command_mm_s, float))
        arrived = self._queue.popleft()
        if stiction_mm_s > 0:
            at_rest = np.abs(self.speed) < 0.1 * stiction_mm_s
            arrived = np.where(at_rest & (np.abs(arrived) < stiction_mm_s), 0.0, arrived)
        applied = np.empty(2)
        lim = cfg.speed_limit_mm_s
        limit_command(arrived, math.inf if lim is None else lim, cfg.deadband_mm_s, applied)
        noise = (self.rng.standard_normal(2) * cfg.speed_noise_mm_s
                 if cfg.speed_noise_mm_s > 0 else np.zeros(2))
        if self._params is None or self._params_dt != dt:
            self._params, self._params_dt = plant_params(cfg, dt), dt
        output = np.empty(2)  # a new array: earlier states keep theirs
        self.at_travel_limit = move_axes(self.position, self.speed, self.output, output, applied,
                                         noise, bool(stalled[0]), bool(stalled[1]), self._params)
        self.output = output
        return applied
