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
Reward (for RL; benchmarks use the metrics): ``-min(|e|, 500) / error_scale_mm
    - log_weight log(1 + min(|e|, 500) / bonus_band_mm) - effort_weight (|u| / u_max)^2
    + bonus [|e| < bonus_band_mm] - invalid_penalty [invalid]``, ``e`` the *measured* centre
    error (the log term keeps a gradient down to the last tenth of a millimetre).
Start: the scenario's initial offset (``reset(options={"scenario": ...})``, else the configured
    one: ``"paper"``, or ``"random"``, drawn from the env's seeded generator at each reset).
End: truncation at the fixed horizon; termination only on failure: the travel limit hit, the
    camera reaching the pipe's wall, or the ring lost for more than ``max_lost_steps``.

Sensing ``image`` renders each frame (incrementally, :class:`FrameRenderer`) and runs the full
perception pipeline on it; ``fast``
projects the ring's points instead of rasterising (same pixel noise level, no image), for RL
training: clearly a model of the sensor, not the sensor. ``none`` measures nothing (every
observation invalid, never a "ring lost" failure): the benchmark runs ground-truth controllers
(oracles) so, since they never read a measurement.

The geometry the sensor assumes is the ideal one, a calibration file (``calibration: FILE``,
``pipealign calibrate``) or a calibration on the target through each episode's true rig
(``calibration: snapshot``). ``backend: unity`` takes frames from, and sends the lunette's
motion to, a server speaking the seed's protocol (``seed_protocol``), e.g. the authors' Unity
simulator or ``pipealign serve``.
"""

from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import cv2
import gymnasium as gym
import numpy as np
import yaml
from gymnasium import spaces
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .calibration import CalibrationError, calibrate, load_calibration
from .camera import RHO_TOLERANCE_PX, OcamCamera
from .fast_sensor import measure_projected_ring
from .geometry import LaserPlane, Pipe, Scene, SensorGeometry, rot_x, rot_y
from .lunette import PRESETS, Lunette, LunetteConfig
from .perception import (
    Measurement,
    PerceptionOptions,
    RingSensor,
    fine_azimuths,
    ring_harmonics,
    validity_reason,
)
from .render import FrameRenderer, RenderOptions, render_frame
from .scenario import (
    ActuatorStall,
    DroppedFrames,
    ExtraLatency,
    Glare,
    LaserPowerDrop,
    Occlusion,
    Scenario,
    paper_scenario,
    random_scenarios,
)
from .seed_protocol import SeedClient
from .target import CalibrationTarget, render_target

FAST_POINTS = 64

#: Fast sensing's radial pixel noise, measured on the image pipeline's ring points (per-point
#: residual of the fit, in px): 0.035 px at 1920, 0.065 px at 640; a power law in between.
def _fast_noise_px(resolution: int) -> float:
    return 0.035 * (1920 / resolution) ** 0.56


class RewardConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    error_scale_mm: float = Field(100.0, gt=0)
    effort_weight: float = Field(0.01, ge=0)
    bonus_band_mm: float = Field(1.0, gt=0)
    bonus: float = Field(0.1, ge=0)
    invalid_penalty: float = Field(1.0, ge=0)
    log_weight: float = Field(0.0, ge=0, description="precision term: log(1 + |e| / bonus band)")


class RenderConfig(BaseModel):
    """The frame's look (see :class:`RenderOptions`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    noise_sigma: float = Field(2.5, ge=0)
    laser_power: float = Field(320.0, gt=0)
    glare_spots: int = Field(0, ge=0, le=50)
    reflection_ring: float = Field(0.0, ge=0, le=1)
    far_object: bool = False


class UnityConfig(BaseModel):
    """Where the ``unity`` backend finds a simulator speaking the seed's protocol."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    host: str = "127.0.0.1"
    port: int = Field(55001, ge=1, le=65535)
    timeout_s: float = Field(10.0, gt=0)
    frame_time_s: float = Field(1 / 60, gt=0, description="how long one move command lasts")
    command_pause_s: float = Field(0.004, ge=0, description="wait after each command without "
                                   "a reply: the original server reads every 3 ms and merges "
                                   "commands closer than that (0 is safe with pipealign serve)")


class EnvConfig(BaseModel):
    """Everything ``PipeAlign-v0`` needs; validated once, errors name the field."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    preset: Literal["lunette", "seed"] = "lunette"
    resolution: int = Field(1920, ge=64, le=4096, description="image side, px")
    lens: str = Field("seed", description="seed | equidistant-180 | equidistant-210 | ...")
    sensing: Literal["image", "fast", "none"] = "image"
    pipe_diameter_mm: float = Field(1220.0, gt=0)
    laser_distance_mm: float = Field(666.0, gt=0, description="laser plane ahead of the camera")
    scenario: str | Scenario = "paper"
    random_radius_mm: float = Field(300.0, gt=0)
    lunette: LunetteConfig | None = None
    dt_s: float | None = Field(None, gt=0)
    horizon_steps: int | None = Field(None, ge=1)
    measurement_delay_steps: int | None = Field(None, ge=0, le=25)
    max_lost_steps: int = Field(25, ge=1)
    wall_margin_mm: float = Field(20.0, ge=0)
    render: RenderConfig = RenderConfig()
    reward: RewardConfig = RewardConfig()
    image_observation: bool = False
    image_size: int = Field(64, ge=16, le=512)
    fast_pixel_noise_px: float | None = Field(None, ge=0)
    backend: Literal["sim", "unity"] = Field(
        "sim", description="sim: this project's simulator in-process; unity: a live server "
        "speaking the seed's protocol (the authors' Unity simulator or pipealign serve)")
    unity: UnityConfig = UnityConfig()
    calibration: str | None = Field(
        None, description="the geometry the sensor assumes: None (ideal: camera straight, laser "
        "square to the axis), 'snapshot' (calibrate on the target before each episode, through "
        "the scenario's true rig) or the path of a calibration file (pipealign calibrate)")

    @model_validator(mode="after")
    def _check(self):
        if isinstance(self.scenario, str) and self.scenario not in ("paper", "random"):
            raise ValueError(f"scenario: must be 'paper', 'random' or a scenario, got {self.scenario!r}")
        if self.backend == "unity" and self.sensing == "fast":
            raise ValueError("sensing: the unity backend measures served frames: it needs "
                             "sensing 'image' (or 'none'), got 'fast'")
        if self.calibration not in (None, "snapshot"):
            try:
                load_calibration(self.calibration)
            except ValueError as exc:
                raise ValueError(f"calibration: {exc}") from None
        if not re.fullmatch(r"seed|equidistant-\d+(\.\d+)?", self.lens):
            raise ValueError(f"lens: must be 'seed' or 'equidistant-DEG', got {self.lens!r}")
        half = self.camera().half_fov
        ring_angle = math.atan2(self.pipe_diameter_mm / 2, self.laser_distance_mm)
        if ring_angle > half - math.radians(2):
            raise ValueError(
                f"laser_distance_mm: a {self.pipe_diameter_mm:g} mm pipe with the laser plane "
                f"{self.laser_distance_mm:g} mm ahead puts the ring {math.degrees(ring_angle):.1f} deg "
                f"off axis, outside the lens's field (half-angle {math.degrees(half):.1f} deg)")
        return self

    def camera(self) -> OcamCamera:
        return _camera(self.lens, self.resolution)

    def plant(self) -> tuple[LunetteConfig, float, int, int]:
        """(lunette, dt, horizon steps, measurement delay), the preset's unless overridden."""
        p = PRESETS[self.preset]
        lunette = self.lunette or LunetteConfig(**p["lunette"])
        return (lunette, self.dt_s or p["dt_s"], self.horizon_steps or p["horizon_steps"],
                p["measurement_delay_steps"] if self.measurement_delay_steps is None
                else self.measurement_delay_steps)


_FAST_NOISE_BANK = np.random.default_rng(0xFA57).standard_normal(1 << 16)


def _fast_noise_draws(noise_seed: int, frame_index: int) -> np.ndarray:
    """FAST_POINTS standard normals for one frame: a window of a fixed bank at a place hashed
    from (noise seed, frame) (a SeedSequence per frame would cost more than the whole step)."""
    h = (noise_seed * 0x9E3779B97F4A7C15 + frame_index * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    h = ((h ^ (h >> 31)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    start = (h ^ (h >> 29)) % (len(_FAST_NOISE_BANK) - FAST_POINTS)
    return _FAST_NOISE_BANK[start:start + FAST_POINTS]


@lru_cache(maxsize=32)
def _snapshot_calibration(lens: str, resolution: int, truth: SensorGeometry, pipe_diameter_mm: float,
                          noise_sigma: float) -> SensorGeometry:
    """Calibrate on one image of the target, centred in the pipe, taken through the true rig
    (the same for every episode with that rig, hence cached). Raises ValueError when the
    calibration fails (the episode is then recorded as failed)."""
    camera = _camera(lens, resolution)
    scene = Scene(pipe=Pipe(pipe_diameter_mm), laser=truth.laser,
                  camera_rotation_deg=truth.camera_rotation_deg)
    target = CalibrationTarget.for_pipe(pipe_diameter_mm)
    image = render_target(camera, scene, target, RenderOptions(noise_sigma=noise_sigma), seed=0)
    try:
        return calibrate(image, camera, target).geometry
    except CalibrationError as exc:
        raise ValueError(f"snapshot calibration failed: {exc}") from None


@lru_cache(maxsize=8)
def _camera(lens: str, resolution: int) -> OcamCamera:
    """One camera object per lens and size, so its cached pixel grids serve every env."""
    if lens == "seed":
        return OcamCamera.seed_default(resolution)
    return OcamCamera.equidistant(float(lens.split("-", 1)[1]), resolution)


def load_env_config(config: str | Path | dict | EnvConfig | None = None, **overrides) -> EnvConfig:
    """An :class:`EnvConfig` from a YAML/JSON path, a dict, or a config, with keyword overrides.

    Raises ValueError naming each bad field.
    """
    if isinstance(config, EnvConfig):
        if not overrides:
            return config
        data = config.model_dump()
    elif isinstance(config, (str, Path)):
        try:
            data = yaml.safe_load(Path(config).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"{config}: cannot read env config ({exc})") from exc
    else:
        data = dict(config or {})
    data.update(overrides)
    try:
        return EnvConfig.model_validate(data)
    except ValidationError as exc:
        lines = [f"{'.'.join(str(p) for p in e['loc']) or 'config'}: {e['msg']}" for e in exc.errors()]
        raise ValueError("invalid env config:\n  " + "\n  ".join(lines)) from None


@dataclass(frozen=True)
class RigModel:
    """What a controller may know about the rig: the models, never the scenario's truth.

    The lunette's nominal parameters, the control period and delays, the camera model and the
    sensor geometry the measurement assumes (nominal or calibrated), the pipe's nominal size.
    """

    lunette: LunetteConfig
    dt_s: float
    horizon_steps: int
    measurement_delay_steps: int
    camera: OcamCamera
    geometry: SensorGeometry
    pipe_diameter_mm: float

    @property
    def speed_limit(self) -> float:
        return self.lunette.speed_limit_mm_s or 10000.0


class PipeAlignEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, config: str | Path | dict | EnvConfig | None = None,
                 render_mode: str | None = None, **overrides: Any):
        self.cfg = load_env_config(config, **overrides)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.camera = self.cfg.camera()
        self.lunette_cfg, self.dt, self.horizon, self.delay = self.cfg.plant()
        self.lunette = Lunette(self.lunette_cfg)
        # What the sensor assumes ("nominal" even when calibrated: it is the estimate, not the
        # truth); with snapshot calibration it is set at each reset.
        self.ideal = SensorGeometry(LaserPlane(self.cfg.laser_distance_mm))
        self.nominal = (self.ideal if self.cfg.calibration in (None, "snapshot")
                        else load_calibration(self.cfg.calibration))
        self.u_max = self.lunette_cfg.speed_limit_mm_s or 10000.0
        self.action_space = spaces.Box(-self.u_max, self.u_max, (2,), np.float32)
        obs = {
            "centre_mm": spaces.Box(-2000, 2000, (2,), np.float32),
            "diameter_mm": spaces.Box(0, 10000, (1,), np.float32),
            "residual_rms_mm": spaces.Box(0, 10000, (1,), np.float32),
            "ring_features": spaces.Box(-np.pi, np.pi, (3,), np.float32),
            "valid": spaces.MultiBinary(1),
            "age_steps": spaces.Box(0, 1e6, (1,), np.float32),
            "previous_command": spaces.Box(-self.u_max, self.u_max, (2,), np.float32),
        }
        if self.cfg.image_observation:
            s = self.cfg.image_size
            obs["image"] = spaces.Box(0, 255, (s, s, 3), np.uint8)
        self.observation_space = spaces.Dict(obs)
        self._render_base = RenderOptions(
            noise_sigma=self.cfg.render.noise_sigma, laser_power=self.cfg.render.laser_power,
            glare_spots=self.cfg.render.glare_spots, reflection_ring=self.cfg.render.reflection_ring,
            far_object=self.cfg.render.far_object)
        self.sensor = RingSensor(self.camera, self.nominal, PerceptionOptions())
        self.renderer = FrameRenderer(self.camera)
        # Fast sensing projects FAST_POINTS points; their noise is scaled up so that the fitted
        # centre is as noisy as the image pipeline's, which fits fine_azimuths() points.
        per_point = (self.cfg.fast_pixel_noise_px if self.cfg.fast_pixel_noise_px is not None
                     else _fast_noise_px(self.cfg.resolution))
        n_image = fine_azimuths(self.camera, self.sensor.options)
        self._fast_noise = per_point * math.sqrt(FAST_POINTS / n_image)
        self._fast_options = PerceptionOptions(min_points=FAST_POINTS // 4)
        self._frame: np.ndarray | None = None
        self.scenario: Scenario | None = None
        self.remote = None
        if self.cfg.backend == "unity":
            u = self.cfg.unity
            self.remote = SeedClient(u.host, u.port, u.timeout_s, u.command_pause_s)

    def close(self) -> None:
        if self.remote is not None:
            self.remote.close()
        super().close()

    def rig_model(self) -> RigModel:
        return RigModel(self.lunette_cfg, self.dt, self.horizon, self.delay, self.camera,
                        self.nominal, self.cfg.pipe_diameter_mm)

    # ------------------------------------------------------------------ episode
    def _pick_scenario(self, options: dict | None) -> Scenario:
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
            return paper_scenario(horizon_s)
        seed = int(self.np_random.integers(0, 2**31 - 1))
        return random_scenarios(1, seed, horizon_s, self.cfg.random_radius_mm).scenarios[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        sc = self._pick_scenario(options)
        self.scenario = sc
        self.truth = self._true_geometry(sc)
        if self.cfg.calibration == "snapshot":
            self.nominal = _snapshot_calibration(self.cfg.lens, self.cfg.resolution, self.truth,
                                                 self.cfg.pipe_diameter_mm,
                                                 self._render_base.noise_sigma)
            self.sensor.geometry = self.nominal
        self.lunette = Lunette(self.lunette_cfg.model_copy(update={
            "speed_noise_mm_s": self.lunette_cfg.speed_noise_mm_s * sc.noise_scale}))
        self.lunette.reset(sc.initial_offset_mm, np.random.default_rng(sc.plant_seed))
        self._render_options = replace(self._render_base,
                                       noise_sigma=self._render_base.noise_sigma * sc.noise_scale)
        self.sensor.reset()
        self.renderer = FrameRenderer(self.camera)  # nothing carries over between episodes
        self.step_count, self.t = 0, 0.0
        if self.remote is not None:
            self._start_remote()
        self._snapshot()
        self.lost_steps = 0
        self.prev_command = np.zeros(2)
        self._held: Measurement | None = None
        self._held_features = None
        self._held_step = 0
        self._history: deque = deque(maxlen=self.delay + 27)
        m = self._sense()
        for _ in range(self._history.maxlen):
            self._history.append(m)
        obs, valid = self._observe()
        return obs, self._info(m, valid, np.zeros(2), False)

    def _true_geometry(self, sc: Scenario) -> SensorGeometry:
        mis = sc.misalignment()
        if mis is None:
            return self.ideal
        return SensorGeometry(
            LaserPlane(self.cfg.laser_distance_mm + mis.laser_distance_error_mm,
                       mis.laser_pitch_deg, mis.laser_roll_deg), mis.camera_rotation_deg)

    def aligned_observation(self) -> dict:
        """The observation of a frame taken with the pipe aligned (centre at the camera's axis),
        through this episode's true rig: "teach by showing" for IBVS. The episode is untouched.
        """
        if self.scenario is None:
            raise RuntimeError("call reset() before aligned_observation()")
        scene = Scene(pipe=Pipe(self.cfg.pipe_diameter_mm, (0.0, 0.0)), laser=self.truth.laser,
                      camera_rotation_deg=self.truth.camera_rotation_deg)
        frame = render_frame(self.camera, scene, self._render_options,
                             seed=np.random.SeedSequence([self.scenario.noise_seed, 2**31 - 1]))
        m = RingSensor(self.camera, self.nominal).measure(frame)
        feats = ring_harmonics(m.theta, m.phi) if m.valid else None
        return {"centre_mm": np.asarray(m.centre_mm if m.valid else (0.0, 0.0), np.float32),
                "ring_features": np.asarray(feats if feats is not None else (0.0,) * 3, np.float32),
                "valid": np.asarray([int(m.valid and feats is not None)], np.int8)}

    def _snapshot(self) -> None:
        """The truth at the current time, computed once per step for every use in it."""
        self._faults = self.scenario.active_faults(self.t)
        self._disturbance = self.scenario.disturbance_mm(self.t)
        if self.remote is not None:  # the server's rig, as it reports it (op 2)
            x, y, _ = self.remote.position()
            self._centre = -np.array([x, y], float)
        else:
            self._centre = self.lunette.output + self._disturbance

    # ------------------------------------------------------------------ unity backend
    # The server's rig is minus the pipe's centre (seed_protocol); our lunette model decides
    # each step's motion, sent as one move per axis (m/s for one frame time), and a jump of
    # the scenario's disturbance as an absolute position.
    def _start_remote(self) -> None:
        self.remote.connect()  # a fresh connection: the server's frame count starts at 0
        self.remote.send(4, 1.0)
        self.remote.send(3, 0.0)
        self._remote_set(self.true_centre_mm())

    def _remote_set(self, centre: np.ndarray) -> None:
        self.remote.send(5, -float(centre[0]), -float(centre[1]), 0.0)
        self._sent_disturbance = self.scenario.disturbance_mm(self.t)

    def _drive_remote(self, lunette_before: np.ndarray) -> None:
        d = self.scenario.disturbance_mm(self.t)
        if np.any(d != self._sent_disturbance):
            self._remote_set(self.true_centre_mm())
            return
        move = (self.lunette.output - lunette_before) / (1000.0 * self.cfg.unity.frame_time_s)
        self.remote.send(7, -float(move[0]))
        self.remote.send(6, -float(move[1]))

    def true_centre_mm(self) -> np.ndarray:
        return self.lunette.output + self.scenario.disturbance_mm(self.t)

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
        faults = self._faults  # those active over this step: set at its start (_snapshot)
        stalled = (False, False) if not faults else tuple(
            any(isinstance(f, ActuatorStall) and f.axis == i for f in faults) for i in range(2))
        before = self.lunette.output.copy() if self.remote is not None else None
        applied = self.lunette.step(cmd, self.dt, stalled)
        self.prev_command = cmd
        self.step_count += 1
        self.t = self.step_count * self.dt
        if self.remote is not None:
            self._drive_remote(before)
        self._snapshot()

        failure = ""
        if self.lunette.at_travel_limit:
            failure = "travel limit hit"
        if math.hypot(*self._centre) >= self.cfg.pipe_diameter_mm / 2 - self.cfg.wall_margin_mm:
            failure = "camera reached the pipe's wall"
            m = Measurement(False, "camera at the wall")
            self.sensor.reset()
        else:
            m = self._sense()
        self._history.append(m)
        obs, valid = self._observe()
        self.lost_steps = 0 if valid else self.lost_steps + 1
        if self.lost_steps > self.cfg.max_lost_steps and not failure and self.cfg.sensing != "none":
            failure = f"ring lost for {self.lost_steps} steps"
        err = float(np.hypot(*obs["centre_mm"])) if self._held is not None else 500.0
        r = self.cfg.reward
        reward = (-min(err, 500.0) / r.error_scale_mm
                  - r.log_weight * math.log1p(min(err, 500.0) / r.bonus_band_mm)
                  - r.effort_weight * float(cmd @ cmd) / self.u_max**2
                  + (r.bonus if valid and err < r.bonus_band_mm else 0.0)
                  - (0.0 if valid else r.invalid_penalty))
        terminated = bool(failure)
        truncated = self.step_count >= self.horizon and not terminated
        clipped = bool(cmd[0] != a[0] or cmd[1] != a[1])
        info = self._info(m, valid, applied, clipped, a - cmd, failure)
        return obs, float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ sensing
    def _scene(self, faults) -> Scene:
        arcs = tuple(tuple(f.arc_deg) for f in faults if isinstance(f, Occlusion))
        return Scene(pipe=Pipe(self.cfg.pipe_diameter_mm, tuple(self._centre)),
                     laser=self.truth.laser, camera_rotation_deg=self.truth.camera_rotation_deg,
                     occluded_arcs_deg=arcs)

    def _sense(self) -> Measurement:
        """The frame of the current true pose, measured (or not, for a dropped frame)."""
        faults = self._faults
        frame_index = self.step_count
        dropped = any(isinstance(f, DroppedFrames) and f.dropped(frame_index, self.t)
                      for f in faults)
        remote = self.remote is not None and self.cfg.sensing == "image"
        # The server draws its own scene (the protocol cannot carry the scenario's sensor
        # faults); a dropped frame is still fetched, so its frame count stays the step count.
        frame = self.remote.image(self.camera.height, self.camera.width) if remote else None
        if dropped:
            self.sensor.reset()
            self._frame = None
            return Measurement(False, "dropped frame")
        if remote:
            self._frame = frame
            return self.sensor.measure(frame)
        power = min((f.scale for f in faults if isinstance(f, LaserPowerDrop)), default=1.0)
        if self.cfg.sensing == "none":
            return Measurement(False, "no sensing (a ground-truth controller's episode)")
        if self.cfg.sensing == "fast" and not self.cfg.image_observation:
            self._frame = None
            if power * self.cfg.render.laser_power < 40.0:  # too dim for the extraction to see
                self.sensor.reset()
                return Measurement(False, "laser ring not found (laser too dim)")
            return self._fast_sense(faults, _fast_noise_draws(self.scenario.noise_seed, frame_index))
        scene = self._scene(faults)
        glare = sum(f.spots for f in faults if isinstance(f, Glare))
        options = self._render_options
        if glare or power != 1.0:
            options = replace(options, glare_spots=options.glare_spots + glare,
                              laser_power_scale=power)
        frame_seed = np.random.SeedSequence([self.scenario.noise_seed, frame_index])
        self._frame = self.renderer.render(scene, options, frame_seed)
        return self.sensor.measure(self._frame)

    def _fast_sense(self, faults, noise: np.ndarray) -> Measurement:
        """Fast sensing (compiled, ``fast_sensor``): ``project_ring`` then ``measure_ring``
        without outlier rejection, and the IBVS feature, in one pass, for the scene
        ``_scene(faults)`` describes (built only when its shape changes: it costs more than
        the kernel). ``noise``: FAST_POINTS standard normals, the radial pixel noise."""
        k = self._fast_kernel_inputs()
        x, y = self._centre
        c = np.array([x, -y, self.truth.laser.distance_mm])  # as Pipe.frame
        _, normal, offset, along, axis = k["ring"]
        ring = c + k["ring"][0] + ((offset - c @ normal) / along)[:, None] * axis
        wall = np.concatenate([c, k["wall_axes"]])
        arcs = np.array([(f.arc_deg[0], (f.arc_deg[1] - f.arc_deg[0]) % 360.0)
                         for f in faults if isinstance(f, Occlusion)], float).reshape(-1, 2)
        rc, out = measure_projected_ring(ring, k["true_cam_to_rig"], wall, arcs, k["lens"],
                                         k["invpol"], self.camera._ss_array, noise,
                                         self._fast_noise * self.scenario.noise_scale,
                                         k["assumed_cam_to_rig"], k["plane"])
        n = int(out[0])
        if n < self._fast_options.min_points:
            return Measurement(False, f"laser ring not found ({n} laser points)", n_points=n)
        cu, cv, radius, rms, arc = (float(x) for x in out[1:6])
        if not math.isfinite(radius):
            return Measurement(False, "no circle fits the laser points", n_points=n)
        laser = self.nominal.laser
        c3 = laser.origin + cu * k["u"] + cv * k["v"]
        return Measurement(
            valid=not (reason := validity_reason(n, arc, rms, radius, self._fast_options)),
            reason=reason, centre_mm=(float(c3[0]), float(-c3[1])), diameter_mm=2 * radius,
            residual_rms_mm=rms, n_points=n, ring_rc=rc,
            features=out[6:9].copy() if out[9] == 1.0 else None)

    def _fast_kernel_inputs(self) -> dict:
        """What fast sensing needs that stays fixed while only the pipe's centre moves (cached)."""
        key = (self.cfg.pipe_diameter_mm, self.truth, self.nominal)
        if getattr(self, "_fast_key", None) != key:
            scene = Scene(pipe=Pipe(self.cfg.pipe_diameter_mm), laser=self.truth.laser,
                          camera_rotation_deg=self.truth.camera_rotation_deg)
            cam, pipe = self.camera, scene.pipe
            c, axis, e1, e2 = pipe.frame(scene.laser.distance_mm)
            a, b = pipe.semi_axes
            t = np.linspace(0.0, 2 * math.pi, FAST_POINTS, endpoint=False)
            shape = a * np.cos(t)[:, None] * e1 + b * np.sin(t)[:, None] * e2  # as Scene.ring
            normal = scene.laser.normal
            offset = float(scene.laser.origin @ normal) - shape @ normal
            r_tilt = rot_y(pipe.tilt_deg[1]) @ rot_x(pipe.tilt_deg[0])
            ai, laser = cam._affine_inverse_t, self.nominal.laser
            u, v = laser.basis()
            self._fast_inputs = {
                "ring": (shape, normal, offset, float(axis @ normal), axis),
                "wall_axes": np.concatenate([r_tilt[:, 0], -r_tilt[:, 1]]),
                "true_cam_to_rig": np.ascontiguousarray(scene.geometry.cam_to_rig),
                "assumed_cam_to_rig": np.ascontiguousarray(self.nominal.cam_to_rig),
                "lens": np.array([*cam.centre, *cam.affine, ai[0, 0], ai[0, 1], ai[1, 0], ai[1, 1],
                                  cam.half_fov, cam.rho_max + RHO_TOLERANCE_PX,
                                  cam.height, cam.width], float),
                "invpol": np.asarray(cam.invpol, float),
                "plane": np.concatenate([laser.origin, laser.normal, u, v]),
                "u": u, "v": v,
            }
            self._fast_key = key
        return self._fast_inputs

    def _observe(self) -> tuple[dict, bool]:
        extra = max((f.steps for f in self._faults if isinstance(f, ExtraLatency)), default=0)
        m = self._history[-1 - min(self.delay + extra, len(self._history) - 1)]
        if m.valid:
            if m is not self._held:  # the features of a held measurement are fitted once
                self._held_features = (m.features if m.features is not None
                                       else ring_harmonics(m.theta, m.phi))
            self._held, self._held_step = m, self.step_count
        h = self._held
        feats = self._held_features if h is not None else None
        obs = {
            "centre_mm": np.asarray(h.centre_mm if h else (0.0, 0.0), np.float32),
            "diameter_mm": np.asarray([h.diameter_mm if h else 0.0], np.float32),
            "residual_rms_mm": np.asarray([h.residual_rms_mm if h else 0.0], np.float32),
            "ring_features": np.asarray(feats if feats is not None else (0.0, 0.0, 0.0), np.float32),
            "valid": np.asarray([int(m.valid)], np.int8),
            "age_steps": np.asarray([self.step_count - self._held_step if h else self.step_count],
                                    np.float32),
            "previous_command": np.asarray(self.prev_command, np.float32),
        }
        if self.cfg.image_observation:
            s = self.cfg.image_size
            frame = self._frame if self._frame is not None else np.zeros(
                (self.camera.height, self.camera.width, 3), np.uint8)
            obs["image"] = cv2.resize(frame, (s, s), interpolation=cv2.INTER_AREA)
        return obs, m.valid

    def _info(self, m: Measurement, valid: bool, applied, clipped: bool, clip_amount=(0.0, 0.0),
              failure: str = "") -> dict:
        centre = self._centre
        return {
            "t_s": self.t, "step": self.step_count, "scenario_id": self.scenario.id,
            "true_centre_mm": tuple(centre.tolist()),
            "true_error_mm": float(np.hypot(*centre)),
            "disturbance_mm": tuple(self._disturbance.tolist()),
            "lunette_mm": tuple(self.lunette.output.tolist()),
            "measured_centre_mm": tuple(float(v) for v in m.centre_mm),
            "faults": [f.kind for f in self._faults],
            "frame_valid": bool(m.valid), "frame_reason": m.reason, "observation_valid": valid,
            "applied_command_mm_s": tuple(np.asarray(applied, float).tolist()),
            "clipped": clipped, "clip_amount_mm_s": tuple(np.asarray(clip_amount, float).tolist()),
            "failure": failure,
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        frame = self._frame
        if frame is None:  # fast sensing or a dropped frame: draw the pose now
            frame = render_frame(self.camera, self._scene(self._faults),
                                 self._render_options, seed=self.step_count)
        out = frame.copy()
        m = self._history[-1]
        if m.valid:
            pts = np.round(m.ring_rc[:, ::-1]).astype(np.int32)
            cv2.polylines(out, [pts], True, (0, 255, 0), max(1, self.camera.width // 640))
            c = self.camera.world2cam(
                (np.array([m.centre_mm[0], -m.centre_mm[1], self.cfg.laser_distance_mm])
                 @ self.nominal.cam_to_rig)[None, :])[0]
            if np.isfinite(c).all():
                cv2.drawMarker(out, (int(c[1]), int(c[0])), (0, 255, 0), cv2.MARKER_CROSS,
                               self.camera.width // 40, max(1, self.camera.width // 640))
        return out

