"""``PipeAlign-v0``: align a pipe's centre with a fisheye camera's axis by moving a lunette.

Observation (``Dict``), only what the sensor measured, held from the last valid frame:
    ``centre_mm`` (2,) measured centre, x right / y up, mm (0 before any valid frame);
    ``diameter_mm`` (1,); ``residual_rms_mm`` (1,) of the circle fit;
    ``ring_features`` (3,) IBVS feature ``(a, b, theta0)``, rad: the ring's colatitude
    ``theta(phi) = theta0 + a cos(phi) + b sin(phi)`` fitted over its points;
    ``valid`` (MultiBinary 1) whether *this* step's measurement is valid;
    ``age_steps`` (1,) how many steps old the held measurement is;
    ``previous_command`` (2,) the speed command applied last step, mm/s;
    ``image`` (S, S, 3) uint8, the frame downscaled, only with ``image_observation=True``.
    Ground truth (true centre, disturbance, faults) is in ``info`` only.
Action: speed commands for the horizontal and vertical axes, mm/s (``Box``), clipped to the
    lunette's speed limit (``info["clipped"]``); a non-finite action raises ValueError.
Reward (for RL; benchmarks use the metrics), ``reward.kind``: ``measured`` (the default, on the
    measured error: ``config.reward_of``) or ``settle`` (the suite's score on the truth: ``settle_step``).
Start: the scenario's initial offset (``reset(options={"scenario": ...})``, else the configured
    one: ``"paper"``, or ``"random"``, drawn from the env's seeded generator at each reset).
End: truncation at the fixed horizon; termination only on failure: the travel limit hit, the
    camera reaching the pipe's wall, or the ring lost for more than ``max_lost_steps``.

The env is glue: a :class:`~pipealign.envs.world.world.World` holds the truth and steps it, a
sensing strategy (``envs/sensors.py``, chosen once here) measures each step's truth, and this
class keeps the latency history, the held observation, the reward and the episode's end.
Sensing ``image`` renders each frame (incrementally) and runs the full perception pipeline on
it; ``fast`` projects the ring's points instead of rasterising (same pixel noise level, no
image), for RL training: clearly a model of the sensor, not the sensor. ``none`` measures
nothing (every observation invalid, never a "ring lost" failure): the benchmark runs
ground-truth controllers (oracles) so, since they never read a measurement.

The geometry the sensor assumes is the ideal one, a calibration file (``calibration: FILE``,
``pipealign calibrate``) or a calibration on the target through each episode's true rig
(``calibration: snapshot``). ``backend: unity`` takes frames from, and sends the lunette's
motion to, a server speaking the seed's protocol (``seed_protocol``), e.g. the authors' Unity
simulator or ``pipealign serve``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import EnvConfig, RenderConfig, RewardConfig, UnityConfig, load_env_config, step_reward
from .rig import RigModel
from .seed_protocol.client import SeedClient
from .seed_protocol.remote import ServedWorld
from .sensing.calibration import calibration_camera, load_calibration
from .sensing.perception import Measurement, RingSensor, ring_harmonics
from .sensors import FastSensing, ImageSensing, NoSensing, RemoteSensing, Sensing
from .world.fast_sensor import FAST_POINTS
from .world.render import RenderOptions, render_frame
from .world.scenario import ExtraLatency, Scenario, random_scenarios
from .world.scene import Pipe, Scene
from .world.target import snapshot_calibration, snapshot_lens_calibration
from .world.world import World, WorldState

__all__ = ["FAST_POINTS", "EnvConfig", "PipeAlignEnv", "RenderConfig", "RewardConfig", "RigModel",
           "UnityConfig", "load_env_config"]


class PipeAlignEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, config: str | Path | dict | EnvConfig | None = None,
                 render_mode: str | None = None, **overrides: Any):
        self.cfg = cfg = load_env_config(config, **overrides)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.camera = cfg.camera()
        self.lunette_cfg, self.dt, self.horizon, self.delay = cfg.plant()
        world = dict(lunette=self.lunette_cfg, dt_s=self.dt, pipe_diameter_mm=cfg.pipe_diameter_mm,
                     laser_distance_mm=cfg.laser_distance_mm, camera=self.camera)
        self.remote = None
        if cfg.backend == "unity":
            u = cfg.unity
            self.remote = SeedClient(u.host, u.port, u.timeout_s, u.command_pause_s)
            self.world = ServedWorld(self.remote, u.frame_time_s, **world)
        else:
            self.world = World(**world)
        # What the sensor assumes: the estimate (ideal, a file, or per episode a snapshot
        # calibration), never the truth.
        self.ideal = self.world.ideal
        self.nominal = (self.ideal if cfg.calibration in (None, "snapshot", "snapshot-lens")
                        else load_calibration(cfg.calibration))
        # The camera the sensor measures with: the given one, or a calibration's refined lens
        # (the world keeps rendering through its own, ``self.camera`` plus the truth lens).
        self.sensor_camera = ((cfg.calibration not in (None, "snapshot", "snapshot-lens")
                               and calibration_camera(cfg.calibration)) or self.camera)
        self.u_max = self.lunette_cfg.speed_limit_mm_s or 10000.0
        self.action_space = spaces.Box(-self.u_max, self.u_max, (2,), np.float32)
        self.observation_space = spaces.Dict(self._observation_spaces())
        r = cfg.render
        self.render_base = RenderOptions(
            noise_sigma=r.noise_sigma, laser_power=r.laser_power, glare_spots=r.glare_spots,
            reflection_ring=r.reflection_ring, far_object=r.far_object,
            realism=r.realism if r.realism is not None and r.realism.any else None)
        self.sensing = self._sensing()
        self.frame_budget = self.delay + 27  # measurements kept for latency faults
        self.scenario: Scenario | None = None
        self.reward_params = cfg.reward.params()
        self.settle = cfg.reward.settle(self.u_max, self.dt, self.horizon)  # None: the measured kind

    def _sensing(self) -> Sensing:
        cfg = self.cfg
        if cfg.sensing == "none":
            return NoSensing(self.sensor_camera, self.nominal)
        if self.remote is not None:
            return RemoteSensing(self.sensor_camera, self.nominal, self.remote)
        if cfg.sensing == "fast" and not cfg.image_observation:
            return FastSensing(self.sensor_camera, self.nominal, cfg.pipe_diameter_mm,
                               cfg.render.laser_power, cfg.fast_pixel_noise_px)
        return ImageSensing(self.sensor_camera, self.nominal)

    def _observation_spaces(self) -> dict:
        u = self.u_max
        obs = {
            "centre_mm": spaces.Box(-2000, 2000, (2,), np.float32),
            "diameter_mm": spaces.Box(0, 10000, (1,), np.float32),
            "residual_rms_mm": spaces.Box(0, 10000, (1,), np.float32),
            "ring_features": spaces.Box(-np.pi, np.pi, (3,), np.float32),
            "valid": spaces.MultiBinary(1),
            "age_steps": spaces.Box(0, 1e6, (1,), np.float32),
            "previous_command": spaces.Box(-u, u, (2,), np.float32),
        }
        if self.cfg.image_observation:
            s = self.cfg.image_size
            obs["image"] = spaces.Box(0, 255, (s, s, 3), np.uint8)
        return obs

    def close(self) -> None:
        if self.remote is not None:
            self.remote.close()
        super().close()

    def rig_model(self) -> RigModel:
        return RigModel(self.lunette_cfg, self.dt, self.horizon, self.delay, self.sensor_camera,
                        self.nominal, self.cfg.pipe_diameter_mm)

    # ------------------------------------------------------------------ episode
    def pick_scenario(self, options: dict | None) -> Scenario:
        """The scenario of the next episode: ``options["scenario"]``, else the configured one."""
        if options and options.get("scenario") is not None:
            sc = options["scenario"]
            if isinstance(sc, dict):
                sc = Scenario.model_validate(sc)
            if not isinstance(sc, Scenario):
                raise ValueError(f"options['scenario'] must be a Scenario or dict, got {type(sc).__name__}")
            return sc
        if isinstance(self.cfg.scenario, Scenario):
            return self.cfg.scenario
        horizon_s = self.horizon * self.dt
        if self.cfg.scenario == "paper":
            return self.cfg.paper_scenario()
        seed = int(self.np_random.integers(0, 2**31 - 1))
        return random_scenarios(1, seed, horizon_s, self.cfg.random_radius_mm).scenarios[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        sc = self.scenario = self.pick_scenario(options)
        self.state = self.world.reset(sc)
        if self.cfg.calibration == "snapshot":
            self.nominal = snapshot_calibration(self.camera, self.world.truth,
                                                self.cfg.pipe_diameter_mm, self.render_base.noise_sigma,
                                                self.world.camera)
        elif self.cfg.calibration == "snapshot-lens":
            self.nominal, camera = snapshot_lens_calibration(
                self.camera, self.world.truth, self.cfg.pipe_diameter_mm,
                self.render_base.noise_sigma, self.world.camera)
            if camera != self.sensor_camera:  # the sensor measures with the refined lens
                self.sensor_camera = camera
                self.sensing = self._sensing()
        self.render_options = replace(self.render_base,
                                      noise_sigma=self.render_base.noise_sigma * sc.noise_scale)
        if self.render_options.realism is not None:  # the wall's look: the scenario's own draw
            real = self.render_options.realism  # its seed picks another wall for every scenario
            place = int(np.random.SeedSequence([sc.noise_seed, 0x4EA1, real.seed]).generate_state(1)[0])
            self.render_options = replace(self.render_options,
                                          realism=self.render_options.realism.with_seed(place))
        self.sensing.reset(self.nominal, self.render_options, self.world.camera)
        self.settle and self.settle.start(*self.state.centre_mm)
        self.lost_steps = 0
        self.prev_command = np.zeros(2)
        self._held: Measurement | None = None
        self._held_features = None
        self._held_step = 0
        self._history: deque = deque(maxlen=self.frame_budget)
        m = self.sensing.measure(self.state)
        for _ in range(self._history.maxlen):
            self._history.append(m)
        obs, valid = self._observe()
        return obs, self._info(m, valid, np.zeros(2), False)

    def aligned_observation(self) -> dict:
        """The observation of a frame taken with the pipe aligned (centre at the camera's axis),
        through this episode's true rig: "teach by showing" for IBVS. The episode is untouched.
        """
        if self.scenario is None:
            raise RuntimeError("call reset() before aligned_observation()")
        truth = self.world.truth
        scene = Scene(pipe=Pipe(self.cfg.pipe_diameter_mm, (0.0, 0.0)), laser=truth.laser,
                      camera_rotation_deg=truth.camera_rotation_deg)
        frame = render_frame(self.world.camera, scene, self.render_options,
                             seed=np.random.SeedSequence([self.scenario.noise_seed, 2**31 - 1]))
        m = RingSensor(self.sensor_camera, self.nominal).measure(frame)
        feats = ring_harmonics(m.theta, m.phi) if m.valid else None
        return {"centre_mm": np.asarray(m.centre_mm if m.valid else (0.0, 0.0), np.float32),
                "ring_features": np.asarray(feats if feats is not None else (0.0,) * 3, np.float32),
                "valid": np.asarray([int(m.valid and feats is not None)], np.int8)}

    def true_centre_mm(self) -> np.ndarray:
        return self.world.true_centre_mm()

    def step(self, action):
        if self.scenario is None:
            raise RuntimeError("call reset() before step()")
        try:
            a = np.asarray(action, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (2,) or not (math.isfinite(a[0]) and math.isfinite(a[1])):
            raise ValueError(f"action must be 2 finite speeds (mm/s), got {action!r}")
        u = self.u_max
        cmd = np.array([min(max(a[0], -u), u), min(max(a[1], -u), u)])  # np.clip, without its cost
        self.state, applied = self.world.step(cmd)
        self.prev_command = cmd
        failure = "travel limit hit" if self.world.at_travel_limit else ""
        if math.hypot(*self.state.centre_mm) >= self.cfg.pipe_diameter_mm / 2 - self.cfg.wall_margin_mm:
            failure = "camera reached the pipe's wall"
            m = Measurement(False, "camera at the wall")
            self.sensing.lose_track()
        else:
            m = self.sensing.measure(self.state)
        self._history.append(m)
        obs, valid = self._observe()
        self.lost_steps = 0 if valid else self.lost_steps + 1
        if self.lost_steps > self.cfg.max_lost_steps and not failure and self.cfg.sensing != "none":
            failure = f"ring lost for {self.lost_steps} steps"
        c = obs["centre_mm"]
        reward = (self.settle.step(*self.state.centre_mm, bool(failure)) if self.settle else  # the truth
                  step_reward(c[0], c[1], self._held is not None, cmd, self.u_max, valid, self.reward_params))
        terminated = bool(failure)
        truncated = self.state.step >= self.horizon and not terminated
        clipped = bool(cmd[0] != a[0] or cmd[1] != a[1])
        info = self._info(m, valid, applied, clipped, a - cmd, failure)
        return obs, float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ what the agent sees
    def _observe(self) -> tuple[dict, bool]:
        extra = max((f.steps for f in self.state.faults if isinstance(f, ExtraLatency)), default=0)
        m = self._history[-1 - min(self.delay + extra, len(self._history) - 1)]
        step = self.state.step
        if m.valid:
            if m is not self._held:  # the features of a held measurement are fitted once
                self._held_features = (m.features if m.features is not None
                                       else ring_harmonics(m.theta, m.phi))
            self._held, self._held_step = m, step
        h = self._held
        feats = self._held_features if h is not None else None
        obs = {
            "centre_mm": np.asarray(h.centre_mm if h else (0.0, 0.0), np.float32),
            "diameter_mm": np.asarray([h.diameter_mm if h else 0.0], np.float32),
            "residual_rms_mm": np.asarray([h.residual_rms_mm if h else 0.0], np.float32),
            "ring_features": np.asarray(feats if feats is not None else (0.0, 0.0, 0.0), np.float32),
            "valid": np.asarray([int(m.valid)], np.int8),
            "age_steps": np.asarray([step - self._held_step if h else step], np.float32),
            "previous_command": np.asarray(self.prev_command, np.float32),
        }
        if self.cfg.image_observation:
            s = self.cfg.image_size
            frame = self.sensing.frame if self.sensing.frame is not None else np.zeros(
                (self.camera.height, self.camera.width, 3), np.uint8)
            obs["image"] = cv2.resize(frame, (s, s), interpolation=cv2.INTER_AREA)
        return obs, m.valid

    def _info(self, m: Measurement, valid: bool, applied, clipped: bool, clip_amount=(0.0, 0.0),
              failure: str = "") -> dict:
        st: WorldState = self.state
        return {
            "t_s": st.t_s, "step": st.step, "scenario_id": self.scenario.id,
            "true_centre_mm": tuple(st.centre_mm.tolist()),
            "true_error_mm": float(np.hypot(*st.centre_mm)),
            "disturbance_mm": tuple(st.disturbance_mm.tolist()),
            "lunette_mm": tuple(st.lunette_mm.tolist()),
            "measured_centre_mm": tuple(float(v) for v in m.centre_mm),
            "faults": [f.kind for f in st.faults],
            "frame_valid": bool(m.valid), "frame_reason": m.reason, "observation_valid": valid,
            "applied_command_mm_s": tuple(np.asarray(applied, float).tolist()),
            "clipped": clipped, "clip_amount_mm_s": tuple(np.asarray(clip_amount, float).tolist()),
            "failure": failure,
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        frame = self.sensing.frame
        if frame is None:  # fast sensing or a dropped frame: draw the pose now
            frame = render_frame(self.state.camera, self.state.scene(), self.render_options,
                                 seed=self.state.step)
        out = frame.copy()
        m = self._history[-1]
        if m.valid:
            pts = np.round(m.ring_rc[:, ::-1]).astype(np.int32)
            width = max(1, self.camera.width // 640)
            cv2.polylines(out, [pts], True, (0, 255, 0), width)
            c = self.camera.world2cam(
                (np.array([m.centre_mm[0], -m.centre_mm[1], self.cfg.laser_distance_mm])
                 @ self.nominal.cam_to_rig)[None, :])[0]
            if np.isfinite(c).all():
                cv2.drawMarker(out, (int(c[1]), int(c[0])), (0, 255, 0), cv2.MARKER_CROSS,
                               self.camera.width // 40, width)
        return out
