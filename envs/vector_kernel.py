"""The batched env's step, compiled (numba): N lunettes, scenarios and fast sensors in one call.

Nothing here is a second copy of the single env's equations: the plant is
``world.lunette.limit_command`` and ``move_axes``, the disturbances ``world.scenario.
disturbance_at``, the ring ``world.fast_sensor.ring_at`` and ``measure_projected_ring``, its
noise ``sensors.fast_noise_start``, the reward ``config.step_reward``, the very functions
``PipeAlignEnv`` steps through. What is here is the single env's bookkeeping in arrays: the
command queue, which faults are active, the latency history and the held measurement.

Per env, the state arrays (see :class:`~pipealign.envs.vector_env.PipeAlignVectorEnv`):
``plant`` (N, 6) position, speed and output per axis; ``history`` (N, H, M) the last H
measurements, ``M`` columns (``M_*``); ``held`` (N, M) the held one; ``counters`` (N, 5): step,
history head, held step (-1: none), lost steps, the command queue's head; the per-env
fast-sensing inputs and scenario tables. Faults are rows ``(kind, onset, end, a, b)`` of
``faults`` (``F_*`` kinds).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .config import step_reward
from .sensors import fast_noise_start
from .world.fast_sensor import FAST_POINTS, fit_is_valid, measure_projected_ring, ring_at
from .world.lunette import limit_command, move_axes
from .world.scenario import disturbance_at

#: Measurement columns: valid, centre x, y (mm), diameter, residual RMS, feature a, b, theta0,
#: features ok.
M_VALID, M_X, M_Y, M_DIAMETER, M_RMS, M_A, M_B, M_THETA0, M_FEATURES = range(9)
M_COLUMNS = 9
#: Fault kinds in the fault table (dropped frames are a per-frame mask, misalignment the truth).
F_OCCLUSION, F_LASER_POWER, F_STALL, F_LATENCY = 1.0, 2.0, 3.0, 4.0
#: Failure codes: none, the travel limit hit, the camera at the wall, the ring lost.
NO_FAILURE, TRAVEL_LIMIT, AT_WALL, RING_LOST = 0, 1, 2, 3
#: Counter columns.
C_STEP, C_HEAD, C_HELD_STEP, C_LOST, C_QUEUE = range(5)


@njit(cache=True)
def _active(row, t: float) -> bool:
    return row[1] <= t < row[2]


@njit(cache=True)
def sense(i, t, cx, cy, faults, n_faults, dropped, laser_power, sense_i, sense_f, rings, geo,
          lenses, invpols, sensor, bank, m_out) -> None:
    """Fast sensing of env ``i`` at step ``sense_i[i, 1]``'s time ``t`` with the pipe at
    ``(cx, cy)``: ``FastSensing.measure`` into ``m_out`` (M_COLUMNS).

    Per env: ``sense_i`` (noise seed, step); ``sense_f`` (pixel noise, true laser distance,
    the ring's slide along its axis, the wall's axes (6)); ``rings`` (FAST_POINTS, 4) the
    ring's shape about the centre and each point's plane offset; ``geo`` (5, 3) the true
    laser normal, the pipe's axis, the true camera-to-rig rotation; the world's lens and
    inverse polynomial. ``sensor``: the sensor's lens, polynomial, camera-to-rig, assumed
    plane, its origin, u, v and the fit's limits (min points, min arc, max residual)."""
    m_out[:] = np.nan
    m_out[M_VALID], m_out[M_FEATURES] = 0.0, 0.0
    step = sense_i[i, 1]
    if dropped[i, step]:
        return
    power = 1.0
    n_arcs = 0
    for r in range(n_faults[i]):
        row = faults[i, r]
        if _active(row, t):
            if row[0] == F_LASER_POWER:
                power = min(power, row[3])
            elif row[0] == F_OCCLUSION:
                n_arcs += 1
    if power * laser_power < 40.0:  # too dim for the extraction
        return
    arcs = np.empty((n_arcs, 2))
    k = 0
    for r in range(n_faults[i]):
        row = faults[i, r]
        if row[0] == F_OCCLUSION and _active(row, t):
            arcs[k, 0], arcs[k, 1] = row[3], row[4]
            k += 1
    start = fast_noise_start(sense_i[i, 0], step, bank.shape[0])
    noise = bank[start:start + FAST_POINTS]
    ring, wall = np.empty((FAST_POINTS, 3)), np.empty(9)
    f, g = sense_f[i], geo[i]
    ring_at(cx, cy, f[1], rings[i, :, :3], g[0], rings[i, :, 3], f[2], g[1], f[3:9], ring, wall)
    assumed_lens, ss, assumed_cam_to_rig, plane, fit = sensor
    _, out = measure_projected_ring(ring, g[2:5], wall, arcs, lenses[i], invpols[i], assumed_lens,
                                    ss, noise, f[0], assumed_cam_to_rig, plane)
    n = int(out[0])
    if n < fit[9] or not math.isfinite(out[3]):
        return
    cu, cv, radius, rms, arc = out[1], out[2], out[3], out[4], out[5]
    m_out[M_X] = fit[0] + cu * fit[3] + cv * fit[6]  # the assumed plane's origin + cu u + cv v
    m_out[M_Y] = -(fit[1] + cu * fit[4] + cv * fit[7])
    m_out[M_DIAMETER], m_out[M_RMS] = 2 * radius, rms
    m_out[M_VALID] = 1.0 if fit_is_valid(n, arc, rms, radius, int(fit[9]), fit[10], fit[11]) else 0.0
    if out[9] == 1.0:
        m_out[M_A], m_out[M_B], m_out[M_THETA0], m_out[M_FEATURES] = out[6], out[7], out[8], 1.0


@njit(cache=True)
def observe(i, extra, history, held, counters, delay, obs_f, obs_valid) -> bool:
    """``PipeAlignEnv._observe`` for env ``i``: the measurement ``delay + extra`` steps back
    becomes the held one when valid; the observation's row into ``obs_f`` (centre 2, diameter,
    RMS, features 3, age) and ``obs_valid``; returns its validity."""
    H = history.shape[1]
    back = min(delay + extra, H - 1)
    m = history[i, (counters[i, C_HEAD] - 1 - back) % H]
    step = counters[i, C_STEP]
    valid = m[M_VALID] == 1.0
    if valid:
        held[i, :] = m
        counters[i, C_HELD_STEP] = step
    h = held[i]
    if counters[i, C_HELD_STEP] >= 0:
        obs_f[i, 0], obs_f[i, 1] = np.float32(h[M_X]), np.float32(h[M_Y])
        obs_f[i, 2], obs_f[i, 3] = np.float32(h[M_DIAMETER]), np.float32(h[M_RMS])
        ok = h[M_FEATURES] == 1.0
        obs_f[i, 4] = np.float32(h[M_A]) if ok else 0.0
        obs_f[i, 5] = np.float32(h[M_B]) if ok else 0.0
        obs_f[i, 6] = np.float32(h[M_THETA0]) if ok else 0.0
        obs_f[i, 7] = np.float32(step - counters[i, C_HELD_STEP])
    else:
        obs_f[i, :7] = 0.0
        obs_f[i, 7] = np.float32(step)
    obs_valid[i] = 1 if valid else 0
    return valid


@njit(cache=True)
def _extra_latency(faults, n_faults, i, t) -> int:
    extra = 0
    for r in range(n_faults[i]):
        row = faults[i, r]
        if row[0] == F_LATENCY and _active(row, t):
            extra = max(extra, int(row[3]))
    return extra


@njit(cache=True)
def reset_envs(which, dt, delay, plant, dist, n_dist, paths, faults, n_faults, dropped,
               laser_power, sense_i, sense_f, rings, geo, lenses, invpols, sensor, bank, history, held,
               counters, obs_f, obs_valid, truth) -> None:
    """The first measurement and observation of the envs in ``which`` (their scenario's arrays
    already set, step 0): ``PipeAlignEnv.reset`` after the world's."""
    m = np.empty(M_COLUMNS)
    d = np.empty(2)
    for i in which:
        counters[i, :] = 0
        counters[i, C_HELD_STEP] = -1
        sense_i[i, 1] = 0
        disturbance_at(dist[i, :n_dist[i]], paths, 0.0, d)
        cx, cy = plant[i, 4] + d[0], plant[i, 5] + d[1]
        truth[i, 0], truth[i, 1], truth[i, 2], truth[i, 3] = cx, cy, d[0], d[1]
        sense(i, 0.0, cx, cy, faults, n_faults, dropped, laser_power, sense_i, sense_f, rings,
              geo, lenses, invpols, sensor, bank, m)
        for k in range(history.shape[1]):
            history[i, k] = m
        held[i, :] = np.nan
        observe(i, _extra_latency(faults, n_faults, i, 0.0), history, held, counters, delay,
                obs_f, obs_valid)


@njit(cache=True)
def step_envs(which, actions, dt, delay, horizon, u_max, drives, plant_params, wall_mm,
              max_lost, reward_params, plant, queue, queue_len, plant_noise, dist, n_dist, paths, faults,
              n_faults, dropped, laser_power, sense_i, sense_f, rings, geo, lenses, invpols, sensor,
              bank, history, held, counters, obs_f, obs_valid, prev_command, rewards, failures,
              truncated, applied_out, truth) -> None:
    """One step of the envs in ``which``: ``PipeAlignEnv.step`` (the world's step, sensing,
    observation, reward, the episode's end) in arrays.

    Each env's true lunette is its own (the scenario's plant deviation, ``World.step``):
    ``drives`` (N, 4) its speed limit, deadband, motor gain and stiction; ``plant_params``
    (N, 5) :func:`~pipealign.envs.world.lunette.plant_params`; ``queue_len`` (N) its command
    delay in steps, a ring of the last ``queue_len[i]`` commands in ``queue[i]``."""
    cmd, arrived, applied, noise = np.empty(2), np.empty(2), np.empty(2), np.empty(2)
    new_out, d, m = np.empty(2), np.empty(2), np.empty(M_COLUMNS)
    for i in which:
        step = counters[i, C_STEP]
        t0 = step * dt
        stall_x, stall_y = False, False  # the faults active over this step: set at its start
        for r in range(n_faults[i]):
            row = faults[i, r]
            if row[0] == F_STALL and _active(row, t0):
                if row[3] == 0.0:
                    stall_x = True
                else:
                    stall_y = True
        gain, stiction = drives[i, 2], drives[i, 3]
        for a in range(2):
            cmd[a] = min(max(actions[i, a], -u_max), u_max)
            arrived[a] = cmd[a] * gain if gain != 1.0 else cmd[a]
        Q = queue_len[i]
        if Q > 0:  # the drive's command delay: a ring of the last Q commands
            head = counters[i, C_QUEUE]
            late0, late1 = queue[i, head, 0], queue[i, head, 1]
            queue[i, head, 0], queue[i, head, 1] = arrived[0], arrived[1]
            arrived[0], arrived[1] = late0, late1
            counters[i, C_QUEUE] = (head + 1) % Q
        p = plant[i]
        if stiction > 0.0:  # an axis at rest ignores a command below its static friction
            for a in range(2):
                if abs(p[2 + a]) < 0.1 * stiction and abs(arrived[a]) < stiction:
                    arrived[a] = 0.0
        limit_command(arrived, drives[i, 0], drives[i, 1], applied)
        noise[0], noise[1] = plant_noise[i, step, 0], plant_noise[i, step, 1]
        hit = move_axes(p[0:2], p[2:4], p[4:6], new_out, applied, noise, stall_x, stall_y,
                        plant_params[i])
        p[4], p[5] = new_out[0], new_out[1]
        step += 1
        counters[i, C_STEP] = step
        sense_i[i, 1] = step
        t = step * dt
        disturbance_at(dist[i, :n_dist[i]], paths, t, d)
        cx, cy = p[4] + d[0], p[5] + d[1]
        truth[i, 0], truth[i, 1], truth[i, 2], truth[i, 3] = cx, cy, d[0], d[1]
        applied_out[i, 0], applied_out[i, 1] = applied[0], applied[1]
        failure = TRAVEL_LIMIT if hit else NO_FAILURE
        if math.hypot(cx, cy) >= wall_mm:
            failure = AT_WALL
            m[:] = np.nan
            m[M_VALID], m[M_FEATURES] = 0.0, 0.0
        else:
            sense(i, t, cx, cy, faults, n_faults, dropped, laser_power, sense_i, sense_f, rings,
                  geo, lenses, invpols, sensor, bank, m)
        H = history.shape[1]
        history[i, counters[i, C_HEAD]] = m
        counters[i, C_HEAD] = (counters[i, C_HEAD] + 1) % H
        prev_command[i, 0], prev_command[i, 1] = np.float32(cmd[0]), np.float32(cmd[1])
        valid = observe(i, _extra_latency(faults, n_faults, i, t), history, held, counters, delay,
                        obs_f, obs_valid)
        counters[i, C_LOST] = 0 if valid else counters[i, C_LOST] + 1
        if counters[i, C_LOST] > max_lost and failure == NO_FAILURE:
            failure = RING_LOST
        rewards[i] = step_reward(obs_f[i, 0], obs_f[i, 1], counters[i, C_HELD_STEP] >= 0, cmd,
                                 u_max, valid, reward_params)
        failures[i] = failure
        truncated[i] = step >= horizon and failure == NO_FAILURE
