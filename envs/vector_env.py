"""``PipeAlign-v0`` batched: N envs with fast sensing stepped in one compiled call.

``gym.make_vec("PipeAlign-v0", num_envs=N, vectorization_mode="vector_entry_point",
sensing="fast", ...)`` builds a :class:`PipeAlignVectorEnv`: the same config as the single env
(``config=`` and keyword overrides), the same observations, rewards and episode ends as N
``PipeAlignEnv`` on the same scenarios, to the bit (``tests/test_vector_env.py``). One core,
two front ends: the step runs the single env's own compiled functions (``vector_kernel.py``).

* Autoreset: gymnasium 1.x's next-step mode by default (the step after an episode's end resets
  that sub-env, ignores its action and returns its first observation, reward 0);
  ``autoreset_mode="same-step"`` resets at once and puts the last observation in
  ``info["final_obs"]`` (what SB3 expects: ``benchmarks/jobs/sb3_vec.py``).
* Scenarios: each sub-env picks its own as the single env does (the configured one, or
  ``"random"`` from its own generator), ``reset(options={"scenario": [s0, s1, ...]})`` per env
  (one scenario for all is allowed), or ``scenario_stream(index, episode) -> Scenario``.
* Seeding: ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (a list: one each), as
  gymnasium's ``SyncVectorEnv``.
* ``render()`` draws sub-env 0's true pose (``render_mode="rgb_array"``); ``call``,
  ``get_attr``, ``set_attr`` reach this env's attributes.
* Refused on build, naming the field: sensing other than ``fast``, ``image_observation``,
  ``backend: unity``, ``calibration: snapshot`` / ``snapshot-lens`` (a per-episode render).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from .config import EnvConfig, load_env_config, settle_starts, settle_steps
from .pipe_align_env import PipeAlignEnv
from .sensors import FAST_NOISE_BANK, FastSensing
from .vector_kernel import (
    AT_WALL,
    C_LOST,
    C_STEP,
    F_LASER_POWER,
    F_LATENCY,
    F_OCCLUSION,
    F_STALL,
    M_COLUMNS,
    RING_LOST,
    TRAVEL_LIMIT,
    reset_envs,
    step_envs,
)
from .world.fast_sensor import FAST_POINTS, kernel_inputs
from .world.lens import truth_camera
from .world.lunette import plant_params
from .world.render import render_frame
from .world.scenario import (
    ActuatorStall,
    DroppedFrames,
    ExtraLatency,
    LaserPowerDrop,
    Occlusion,
    Scenario,
    disturbance_rows,
)
from .world.scene import Pipe, Scene
from .world.world import true_geometry

FAILURES = {TRAVEL_LIMIT: "travel limit hit", AT_WALL: "camera reached the pipe's wall"}


def _refuse(cfg: EnvConfig) -> None:
    if cfg.sensing != "fast":
        raise ValueError(f"sensing: the batched env has fast sensing only, got {cfg.sensing!r}")
    if cfg.image_observation:
        raise ValueError("image_observation: the batched env has no frames (fast sensing)")
    if cfg.backend != "sim":
        raise ValueError(f"backend: the batched env simulates in-process ('sim'), got {cfg.backend!r}")
    if cfg.calibration in ("snapshot", "snapshot-lens"):
        raise ValueError(f"calibration: {cfg.calibration!r} renders a target each episode; the "
                         "batched env takes None or a calibration file")


class PipeAlignVectorEnv(gym.vector.VectorEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode":
                gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, config: Any = None, render_mode: str | None = None,
                 autoreset_mode: str = "next-step",
                 scenario_stream: Callable[[int, int], Scenario] | None = None, **overrides: Any):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs: must be a positive integer, got {num_envs!r}")
        if autoreset_mode not in ("next-step", "same-step"):
            raise ValueError(f"autoreset_mode: 'next-step' or 'same-step', got {autoreset_mode!r}")
        self.cfg = cfg = load_env_config(config, **overrides)
        _refuse(cfg)
        # The single env's construction is the template: camera, assumed geometry, spaces.
        self.template = PipeAlignEnv(cfg, render_mode=render_mode)
        t = self.template
        self.num_envs, self.render_mode, self.scenario_stream = num_envs, render_mode, scenario_stream
        self.same_step = autoreset_mode == "same-step"
        self.metadata = {**self.metadata, "autoreset_mode": gym.vector.AutoresetMode.SAME_STEP
                         if self.same_step else gym.vector.AutoresetMode.NEXT_STEP}
        self.single_observation_space = t.observation_space
        self.single_action_space = t.action_space
        self.observation_space = batch_space(t.observation_space, num_envs)
        self.action_space = batch_space(t.action_space, num_envs)
        self.dt, self.horizon, self.delay, self.u_max = t.dt, t.horizon, t.delay, t.u_max
        lun = t.lunette_cfg
        self._drive_cache: dict = {}
        sensing: FastSensing = t.sensing
        self._noise_px = sensing.noise_px
        self._sensor = self._sensor_arrays(sensing)
        self._inputs: dict = {}
        n, H = num_envs, t.frame_budget
        self.plant = np.zeros((n, 6))
        # Each sub-env's true lunette (its scenario's plant deviation): drive, plant, delay.
        self.drives, self.plant_params = np.zeros((n, 4)), np.zeros((n, 5))
        self.queue, self.queue_len = np.zeros((n, lun.command_delay_steps, 2)), np.zeros(n, np.int64)
        self.plant_noise = np.zeros((n, self.horizon, 2))
        self.dist, self.n_dist = np.zeros((n, 1, 8)), np.zeros(n, np.int64)
        self.paths, self._path_keys = np.zeros((0, 1, 2)), {}
        self.faults, self.n_faults = np.zeros((n, 1, 5)), np.zeros(n, np.int64)
        self.dropped = np.zeros((n, self.horizon + 1), np.bool_)
        self.sense_i = np.zeros((n, 2), np.int64)
        self.sense_f = np.zeros((n, 9))
        self.rings = np.zeros((n, FAST_POINTS, 4))
        self.geo = np.zeros((n, 5, 3))
        self.lenses, self.invpols = np.zeros((n, 13)), np.zeros((n, 1))
        self.history = np.zeros((n, H, M_COLUMNS))
        self.held = np.zeros((n, M_COLUMNS))
        self.counters = np.zeros((n, 5), np.int64)
        self.obs_f = np.zeros((n, 8), np.float32)
        self.obs_valid = np.zeros((n, 1), np.int8)
        self.prev_command = np.zeros((n, 2), np.float32)
        self.rewards = np.zeros(n)
        self.failures = np.zeros(n, np.int64)
        self.truncated = np.zeros(n, np.bool_)
        self.applied = np.zeros((n, 2))
        self.truth = np.zeros((n, 4))
        self._settle = None if t.settle is None else t.settle.params  # the settle reward's
        self._settle_state = np.zeros((n, 2))  # per sub-env: steps in band, potential
        self.scenarios: list[Scenario | None] = [None] * n
        self.episodes = np.zeros(n, np.int64)
        self._autoreset = np.zeros(n, np.bool_)
        self._rngs = [None] * n
        self._all = np.arange(n)

    # ------------------------------------------------------------------ per-env inputs
    def _sensor_arrays(self, sensing: FastSensing) -> tuple:
        k = kernel_inputs(self.template.camera, self.cfg.pipe_diameter_mm, self.template.ideal,
                          sensing.geometry, sensing.camera)
        o = sensing.options_fit
        fit = np.array([*sensing.geometry.laser.origin, *k["u"], *k["v"], o.min_points,
                        o.min_arc_deg, o.max_residual_fraction])
        return (k["assumed_lens"], k["ss"], k["assumed_cam_to_rig"], k["plane"], fit)

    def _world_inputs(self, sc: Scenario):
        """Fast sensing's arrays for the scenario's true rig and lens (cached: most share them)."""
        mis = sc.misalignment()
        truth = self.template.ideal if mis is None else true_geometry(sc, self.cfg.laser_distance_mm)
        camera = truth_camera(sc.truth_lens, self.template.camera)
        key = (truth, camera)
        if key not in self._inputs:
            s = self.template.sensing
            k = kernel_inputs(camera, self.cfg.pipe_diameter_mm, truth, s.geometry, s.camera)
            shape, normal, offset, along, axis = k["ring"]
            self._inputs[key] = (np.column_stack([shape, offset]),
                                 np.vstack([normal, axis, k["true_cam_to_rig"]]),
                                 k["lens"], k["invpol"], float(along), k["wall_axes"],
                                 truth.laser.distance_mm)
        return self._inputs[key]

    def _pick(self, i: int, options: dict | None) -> Scenario:
        if options and options.get("scenario") is not None:
            sc = options["scenario"]
            sc = sc[i] if isinstance(sc, (list, tuple)) else sc
        elif self.scenario_stream is not None:
            sc = self.scenario_stream(i, int(self.episodes[i]))
        else:
            sc = None
        env = self.template  # the single env's choice, from sub-env i's own generator
        env.np_random = self._rngs[i]
        return env.pick_scenario({"scenario": sc})

    def _drive(self, deviation) -> tuple:
        """The true lunette's drive (speed limit, deadband, motor gain, stiction), its
        ``plant_params`` and command delay: ``World.reset``'s ``scenario.plant.lunette``."""
        if deviation not in self._drive_cache:
            if len(self._drive_cache) >= 4 * self.num_envs:  # drawn deviations rarely repeat
                self._drive_cache = {}
            lun = self.template.lunette_cfg
            true = lun if deviation is None else deviation.lunette(lun)
            gain, stiction = (1.0, 0.0) if deviation is None else (deviation.motor_gain,
                                                                   deviation.stiction_mm_s)
            lim = np.inf if true.speed_limit_mm_s is None else true.speed_limit_mm_s
            self._drive_cache[deviation] = (np.array([lim, true.deadband_mm_s, gain, stiction]),
                                            plant_params(true, self.dt), true.command_delay_steps)
        return self._drive_cache[deviation]

    def _compact_paths(self, loading: int) -> None:
        """Keep only the random walks' paths another sub-env's scenario still reads (sub-env
        ``loading`` is taking a new one), their slots renumbered in those envs' tables."""
        key_of = {slot: key for key, slot in self._path_keys.items()}
        kept, keys = {}, {}
        for j in range(self.num_envs):
            if j == loading:
                continue
            for r in range(self.n_dist[j]):
                if self.dist[j, r, 0] == 3.0:  # a random walk's row: column 7 is its slot
                    old = int(self.dist[j, r, 7])
                    if old not in kept:
                        kept[old] = len(kept)
                        keys[key_of[old]] = kept[old]
                    self.dist[j, r, 7] = kept[old]
        self.paths = self.paths[list(kept)] if kept else self.paths[:0]
        self._path_keys = keys

    def _load(self, i: int, sc: Scenario) -> None:
        """Sub-env ``i``'s scenario into the arrays (``World.reset``'s part)."""
        if len(self._path_keys) >= 4 * self.num_envs:  # forget the walks no env reads
            self._compact_paths(i)
        self.scenarios[i] = sc
        lun = self.template.lunette_cfg
        self.plant[i] = (*sc.initial_offset_mm, 0.0, 0.0, *sc.initial_offset_mm)
        self.drives[i], self.plant_params[i], delay = self._drive(sc.plant)
        if delay > self.queue.shape[1]:
            self.queue = np.pad(self.queue, ((0, 0), (0, delay - self.queue.shape[1]), (0, 0)))
        self.queue_len[i] = delay
        self.queue[i] = 0.0
        noise = lun.speed_noise_mm_s * sc.noise_scale
        self.plant_noise[i] = (np.random.default_rng(sc.plant_seed).standard_normal((self.horizon, 2))
                               * noise if noise > 0 else 0.0)  # the plant's stream, drawn ahead
        table, paths = disturbance_rows(sc.disturbances)
        for r, d in enumerate(sc.disturbances):  # random walks' paths: a shared pool
            if table[r, 0] == 3.0:
                table[r, 7] = self._path_slot(d, paths.pop(0))
        self.dist = _fit_rows(self.dist, len(table))
        self.dist[i, :len(table)], self.n_dist[i] = table, len(table)
        rows, dropped = [], []
        for f in sc.faults:
            end = f.t_s + f.duration_s if hasattr(f, "duration_s") else np.inf
            if isinstance(f, Occlusion):
                rows.append((F_OCCLUSION, f.t_s, end, f.arc_deg[0], (f.arc_deg[1] - f.arc_deg[0]) % 360.0))
            elif isinstance(f, LaserPowerDrop):
                rows.append((F_LASER_POWER, f.t_s, end, f.scale, 0.0))
            elif isinstance(f, ActuatorStall):
                rows.append((F_STALL, f.t_s, end, float(f.axis), 0.0))
            elif isinstance(f, ExtraLatency):
                rows.append((F_LATENCY, f.t_s, end, float(f.steps), 0.0))
            elif isinstance(f, DroppedFrames):
                dropped.append(f)
        self.faults = _fit_rows(self.faults, len(rows))
        if rows:
            self.faults[i, :len(rows)] = rows
        self.n_faults[i] = len(rows)
        self.dropped[i] = False
        for k in range(self.horizon + 1) if dropped else ():
            self.dropped[i, k] = any(f.dropped(k, k * self.dt) for f in dropped)
        ring, geo, lens, invpol, along, wall_axes, distance = self._world_inputs(sc)
        if invpol.shape[0] > self.invpols.shape[1]:
            self.invpols = np.pad(self.invpols, ((0, 0), (0, invpol.shape[0] - self.invpols.shape[1])))
        # Zeros above the top coefficient leave Horner's evaluation exact.
        self.invpols[i] = 0.0
        self.invpols[i, :invpol.shape[0]] = invpol
        self.rings[i], self.geo[i], self.lenses[i] = ring, geo, lens
        self.sense_f[i] = (self._noise_px * sc.noise_scale, distance, along, *wall_axes)
        self.sense_i[i, 0] = sc.noise_seed
        self.prev_command[i] = 0.0
        self.episodes[i] += 1

    def _path_slot(self, walk, path: np.ndarray) -> int:
        key = (walk.seed, walk.sigma_mm_per_sqrt_s)
        if key not in self._path_keys:
            if self.paths.shape[1:] != path.shape:  # the horizon's: the same for every episode
                self.paths, self._path_keys = np.zeros((0,) + path.shape), {}
            self._path_keys[key] = len(self.paths)
            self.paths = np.concatenate([self.paths, path[None]])
        return self._path_keys[key]

    def _kernel_reset(self, which: np.ndarray) -> None:
        reset_envs(which, self.dt, self.delay, self.plant, self.dist, self.n_dist, self.paths,
                   self.faults, self.n_faults, self.dropped, self.cfg.render.laser_power,
                   self.sense_i, self.sense_f, self.rings, self.geo, self.lenses, self.invpols,
                   self._sensor, FAST_NOISE_BANK, self.history, self.held, self.counters,
                   self.obs_f, self.obs_valid, self.truth)
        if self._settle is not None:
            settle_starts(which, self.truth, self._settle_state, self._settle)

    def _reset_some(self, which, options: dict | None = None) -> None:
        for i in which:
            self._load(int(i), self._pick(int(i), options))
        self._kernel_reset(np.asarray(which, np.int64))

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: a list needs {n} seeds (one per sub-env), got {len(seeds)}")
        sc = (options or {}).get("scenario")
        if isinstance(sc, (list, tuple)) and len(sc) != n:
            raise ValueError(f"options['scenario']: a list needs {n} scenarios, got {len(sc)}")
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i] = gym.utils.seeding.np_random(s)[0]
        self._reset_some(self._all, options)
        self._autoreset[:] = False
        return self._obs(), self._info()

    def step(self, actions):
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, 2) or not np.isfinite(a).all():
            raise ValueError(f"actions: must be ({self.num_envs}, 2) finite speeds (mm/s), "
                             f"got shape {a.shape}" + ("" if a.shape != (self.num_envs, 2) else
                                                       " with non-finite values"))
        if self.scenarios[0] is None:
            raise RuntimeError("call reset() before step()")
        restart = np.flatnonzero(self._autoreset)
        live = np.flatnonzero(~self._autoreset) if len(restart) else self._all
        step_envs(live, np.ascontiguousarray(a), self.dt, self.delay, self.horizon, self.u_max,
                  self.drives, self.plant_params,
                  self.cfg.pipe_diameter_mm / 2 - self.cfg.wall_margin_mm, self.cfg.max_lost_steps,
                  self.template.reward_params, self.plant, self.queue, self.queue_len, self.plant_noise,
                  self.dist, self.n_dist, self.paths, self.faults, self.n_faults, self.dropped,
                  self.cfg.render.laser_power, self.sense_i, self.sense_f, self.rings, self.geo,
                  self.lenses, self.invpols, self._sensor, FAST_NOISE_BANK, self.history,
                  self.held, self.counters, self.obs_f, self.obs_valid, self.prev_command,
                  self.rewards, self.failures, self.truncated, self.applied, self.truth)
        if self._settle is not None:
            settle_steps(live, self.truth, self.failures, self._settle_state, self._settle, self.rewards)
        terminated, truncated = self.failures != 0, self.truncated.copy()
        rewards = self.rewards.copy()
        if len(restart):
            self._reset_some(restart)
            rewards[restart], terminated[restart], truncated[restart] = 0.0, False, False
        done = terminated | truncated
        info = self._info(terminated)
        if self.same_step and done.any():  # reset now; the last observation goes in info
            final_obs, final_info = self._obs(), info
            self._reset_some(np.flatnonzero(done))
            info = {**self._info(), "failure": final_info["failure"], "final_obs": final_obs,
                    "final_info": final_info, "_final_obs": done, "_final_info": done}
        elif not self.same_step:
            self._autoreset = done
        return self._obs(), rewards, terminated, truncated, info

    def _obs(self) -> dict:
        f = self.obs_f
        return {"centre_mm": f[:, 0:2].copy(), "diameter_mm": f[:, 2:3].copy(),
                "residual_rms_mm": f[:, 3:4].copy(), "ring_features": f[:, 4:7].copy(),
                "valid": self.obs_valid.copy(), "age_steps": f[:, 7:8].copy(),
                "previous_command": self.prev_command.copy()}

    def _info(self, terminated: np.ndarray | None = None) -> dict:
        c = self.truth[:, :2]
        info = {"true_centre_mm": c.copy(), "true_error_mm": np.hypot(c[:, 0], c[:, 1]),
                "disturbance_mm": self.truth[:, 2:4].copy(), "lunette_mm": self.plant[:, 4:6].copy(),
                "step": self.counters[:, C_STEP].copy(), "t_s": self.counters[:, C_STEP] * self.dt,
                "applied_command_mm_s": self.applied.copy(),
                "scenario_id": np.array([s.id for s in self.scenarios], object)}
        failure = np.full(self.num_envs, "", object)
        if terminated is not None and terminated.any():
            for i in np.flatnonzero(terminated):
                code = int(self.failures[i])
                failure[i] = (f"ring lost for {self.counters[i, C_LOST]} steps" if code == RING_LOST
                              else FAILURES[code])
        info["failure"] = failure
        mask = np.ones(self.num_envs, np.bool_)
        info.update({f"_{k}": mask for k in list(info)})
        return info

    def render(self):
        """Sub-env 0's true pose as the single env's renderer draws it (fast sensing has no frame)."""
        if self.render_mode != "rgb_array":
            return None
        sc = self.scenarios[0]
        if sc is None:
            raise RuntimeError("call reset() before render()")
        mis = sc.misalignment()
        truth = self.template.ideal if mis is None else true_geometry(sc, self.cfg.laser_distance_mm)
        scene = Scene(pipe=Pipe(self.cfg.pipe_diameter_mm, tuple(self.truth[0, :2])),
                      laser=truth.laser, camera_rotation_deg=truth.camera_rotation_deg)
        return render_frame(truth_camera(sc.truth_lens, self.template.camera), scene,
                            self.template.render_base, seed=int(self.counters[0, C_STEP]))

    def rig_model(self):
        return self.template.rig_model()

    def call(self, name: str, *args, **kwargs) -> tuple:
        """This env's attribute ``name`` (called with the arguments when callable), once per
        sub-env as gymnasium's vector envs return it."""
        value = getattr(self, name)
        value = value(*args, **kwargs) if callable(value) else value
        return (value,) * self.num_envs

    def get_attr(self, name: str) -> tuple:
        return (getattr(self, name),) * self.num_envs

    def set_attr(self, name: str, values) -> None:
        setattr(self, name, values)

    def close_extras(self, **kwargs) -> None:
        self.template.close()


def _fit_rows(table: np.ndarray, rows: int) -> np.ndarray:
    """``table`` (N, R, C) with room for ``rows`` rows per env."""
    if rows <= table.shape[1]:
        return table
    return np.pad(table, ((0, 0), (0, rows - table.shape[1]), (0, 0)))
