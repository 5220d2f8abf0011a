"""``PipeAlign-v0``'s configuration: one pydantic schema, validated once, errors naming the field."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from numba import njit
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_serializer, model_validator

from .rig import PRESETS, LunetteConfig
from .sensing.calibration import load_calibration
from .sensing.camera import OcamCamera, camera_for_lens
from .world.realism import Realism
from .world.scenario import Scenario, paper_scenario

#: The longest episode a config may ask for: 100,000 steps (2,000 s of the lunette's 0.02 s
#: period); more is a typo that would fill memory with one trajectory.
MAX_HORIZON_STEPS = 100_000


def refuse_non_finite(doc, where: str = "") -> None:
    """Raise ValueError naming the first infinite or NaN number in a config document (nested
    mappings and lists; YAML's ``.inf``/``.nan``): a length, time or gain must be finite, and a
    model that allows infinity (a fault's default duration, forever) means it only by default."""
    if isinstance(doc, float) and not math.isfinite(doc):
        raise ValueError(f"{where or 'config'}: {doc} is not a finite number: give a finite "
                         "value (or leave the key out for its default)")
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        refuse_non_finite(value, f"{where}.{key}" if where else str(key))


#: The fields of the ``settle`` reward: dropped from a ``measured`` reward's record, so a config
#: written before them dumps (and hashes) as it did.
SETTLE_FIELDS = ("kind", "band_mm", "dwell_s")
#: The fine-error shaping's fields: dropped from the record while it is off (``fine_weight`` 0),
#: so a settle reward written before them dumps (and hashes) as it did.
FINE_FIELDS = ("fine_weight", "fine_mm")


class RewardConfig(BaseModel):
    """The env's reward, for RL (benchmarks use the metrics). ``kind``: ``measured`` (the default,
    as before ``settle`` existed: terms on the measured error, :func:`reward_of`) or ``settle``
    (what the suite scores, on the simulator's truth: :func:`settle_step`; only ``band_mm`` and
    ``dwell_s`` act, the measured terms are not read)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    kind: Literal["measured", "settle"] = "measured"
    band_mm: float = Field(1.0, gt=0, description="settle: the task's settling band (the "
                           "suite's metrics.band_mm or a task's own band_mm)")
    dwell_s: float = Field(1.0, ge=0, description="settle: how long the true error must stay in "
                           "the band to count as settled (the suite's metrics.dwell_s)")
    fine_weight: float = Field(0.0, ge=0, description="settle: weight c of the fine-error "
                               "potential -c log(1 + |e| / fine_mm), added to the shaping's (0: off)")
    fine_mm: float = Field(0.2, gt=0, description="settle: the fine-error potential's scale "
                           "(the log's knee: below it the pull is about linear)")
    error_scale_mm: float = Field(100.0, gt=0)
    effort_weight: float = Field(0.01, ge=0)
    bonus_band_mm: float = Field(1.0, gt=0)
    bonus: float = Field(0.1, ge=0)
    invalid_penalty: float = Field(1.0, ge=0)
    log_weight: float = Field(0.0, ge=0, description="precision term: log(1 + |e| / bonus band)")

    @model_validator(mode="after")
    def _settle_fields_act_under_settle(self):
        if self.kind == "measured":
            stray = sorted({"band_mm", "dwell_s", *FINE_FIELDS} & self.model_fields_set)
            if stray:
                raise ValueError(f"{', '.join(stray)}: acts only with kind 'settle' (the measured "
                                 "reward's band is bonus_band_mm)")
        return self

    @model_serializer(mode="wrap")
    def _record(self, handler):
        doc = handler(self)
        if self.kind == "measured":  # the record of a config older than the settle reward
            for key in SETTLE_FIELDS:
                doc.pop(key, None)
        if self.fine_weight == 0:
            for key in FINE_FIELDS:
                doc.pop(key, None)
        return doc

    def reward(self, error_mm: float, command_sq: float, u_max: float, valid: bool) -> float:
        """The ``measured`` reward (:func:`reward_of`); ``command_sq``: ``|u|^2``."""
        return reward_of(error_mm, command_sq, u_max, valid, self.params())

    def params(self) -> np.ndarray:
        """What :func:`reward_of` takes of this config."""
        return np.array([self.error_scale_mm, self.log_weight, self.effort_weight,
                         self.bonus_band_mm, self.bonus, self.invalid_penalty])

    def settle_params(self, u_max: float, dt_s: float, horizon_steps: int) -> np.ndarray:
        """What :func:`settle_step` takes of this config on a rig: the band (mm), the dwell
        (steps), the farthest a step at the speed limit moves the pipe (mm), a failure's cost
        (the whole episode's steps: at least the rest of it, whenever the failure comes) and the
        fine-error potential's weight and scale."""
        return np.array([self.band_mm, round(self.dwell_s / dt_s), u_max * dt_s, float(horizon_steps),
                         self.fine_weight, self.fine_mm])

    def settle(self, u_max: float, dt_s: float, horizon_steps: int) -> SettleReward | None:
        """The ``settle`` reward of one env on a rig, None for the ``measured`` kind."""
        return SettleReward(self.settle_params(u_max, dt_s, horizon_steps)) if self.kind == "settle" else None


class SettleReward:
    """One env's ``settle`` reward: its params (:meth:`RewardConfig.settle_params`) and state
    (steps in band, potential), for :func:`settle_start` and :func:`settle_step`."""

    def __init__(self, params: np.ndarray):
        self.params, self.state = params, np.zeros(2)

    def start(self, x: float, y: float) -> None:
        settle_start(x, y, self.state, self.params)

    def step(self, x: float, y: float, failed: bool) -> float:
        return settle_step(x, y, failed, self.state, self.params)


@njit(cache=True)
def reward_of(error_mm: float, command_sq: float, u_max: float, valid: bool, params) -> float:
    """The ``measured`` reward of ``RewardConfig`` (``params``: its :meth:`~RewardConfig.params`),
    compiled (the single env and the batched one both call it): ``-min(|e|, 500) / error_scale_mm
    - log_weight log(1 + min(|e|, 500) / bonus_band_mm) - effort_weight (|u| / u_max)^2 + bonus
    [valid and |e| < bonus_band_mm] - invalid_penalty [invalid]``, ``e`` the *measured* centre
    error (the log term keeps a gradient down to the last tenth of a millimetre)."""
    e = min(error_mm, 500.0)
    return (-e / params[0]
            - params[1] * math.log1p(e / params[3])
            - params[2] * command_sq / u_max**2
            + (params[4] if valid and error_mm < params[3] else 0.0)
            - (0.0 if valid else params[5]))


@njit(cache=True)
def measured_error_mm(x, y) -> float:
    """``float(np.hypot(x, y))`` of the observation's float32 centre (numpy's hypotf: the sum
    of squares in double, rounded once to float32)."""
    return float(np.float32(math.sqrt(np.float64(x) * np.float64(x) + np.float64(y) * np.float64(y))))


@njit(cache=True)
def step_reward(x, y, held: bool, command, u_max: float, valid: bool, params) -> float:
    """One step's reward: the error of the held centre (500 mm before any), the command's
    effort (``command @ command``, numpy's dot)."""
    err = measured_error_mm(x, y) if held else 500.0
    return reward_of(err, np.dot(command, command), u_max, valid, params)


@njit(cache=True)
def settle_potential(x, y, params) -> float:
    """The shaping's potential: minus the steps the larger axis's error outside the band needs
    at the speed limit (each axis has its own limit: about the time-optimal steps to the band),
    plus the fine-error potential ``-c log(1 + |e| / fine_mm)``: a pull that goes on inside the
    band, where the first term is flat (0 when ``c`` is)."""
    phi = -max(max(abs(x), abs(y)) - params[0], 0.0) / params[2]
    if params[4] > 0.0:
        phi -= params[4] * math.log1p(math.hypot(x, y) / params[5])
    return phi


@njit(cache=True)
def settle_start(x, y, state, params) -> None:
    """Set ``state`` (steps in band so far, potential) from the episode's first true centre."""
    error_mm = math.hypot(x, y)  # compiled: the single env and the batched one agree to the bit
    state[0] = 1.0 if error_mm <= params[0] else 0.0
    state[1] = settle_potential(x, y, params)


@njit(cache=True)
def settle_step(x, y, failed: bool, state, params) -> float:
    """One step's ``settle`` reward (``params``: :meth:`RewardConfig.settle_params`), ``(x, y)``
    the true centre after the step; updates ``state`` (:func:`settle_start`).

    ``-1`` for every step not yet settled (the error outside the band, or in it for no more
    than the dwell: the suite's settling time with its dwell, in steps), plus the shaping
    ``Phi(s') - Phi(s)`` toward the band (:func:`settle_potential`: a step at the speed limit
    toward the band earns +1, so the time-optimal approach costs nothing until the band),
    minus the failure's cost (the episode's steps) on the step that ends it by failure: more
    than staying outside the band for the rest of the episode would cost."""
    error_mm = math.hypot(x, y)
    state[0] = state[0] + 1.0 if error_mm <= params[0] else 0.0
    phi = settle_potential(x, y, params)
    r = phi - state[1] - (0.0 if state[0] > params[1] else 1.0)
    state[1] = phi
    return r - params[3] if failed else r


@njit(cache=True)
def settle_starts(which, truth, states, params) -> None:
    """:func:`settle_start` of the batched env's sub-envs ``which`` (``truth[i, :2]`` the true centre)."""
    for i in which:
        settle_start(truth[i, 0], truth[i, 1], states[i], params)


@njit(cache=True)
def settle_steps(which, truth, failures, states, params, rewards) -> None:
    """:func:`settle_step` of the batched env's sub-envs ``which`` into ``rewards``."""
    for i in which:
        rewards[i] = settle_step(truth[i, 0], truth[i, 1], failures[i] != 0, states[i], params)


class RenderConfig(BaseModel):
    """The frame's look (see :class:`RenderOptions`)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    noise_sigma: float = Field(2.5, ge=0)
    laser_power: float = Field(320.0, gt=0)
    glare_spots: int = Field(0, ge=0, le=50)
    reflection_ring: float = Field(0.0, ge=0, le=1)
    far_object: bool = False
    realism: Realism | None = Field(
        None, description="the realism factors (envs/world/realism.py): 'all', a factor's name, "
        "a list of names, or a mapping of factors to strengths; placed per scenario")


class UnityConfig(BaseModel):
    """Where the ``unity`` backend finds a simulator speaking the seed's protocol."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    host: str = "127.0.0.1"
    port: int = Field(55001, ge=1, le=65535)
    timeout_s: float = Field(10.0, gt=0)
    frame_time_s: float = Field(1 / 60, gt=0, description="how long one move command lasts")
    command_pause_s: float = Field(0.004, ge=0, description="wait after each command without "
                                   "a reply: the original server reads every 3 ms and merges "
                                   "commands closer than that (0 is safe with pipealign serve)")


class EnvConfig(BaseModel):
    """Everything ``PipeAlign-v0`` needs; validated once, errors name the field."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True,
                              allow_inf_nan=False)  # an infinite or NaN length is a typo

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
    horizon_steps: int | None = Field(None, ge=1, le=MAX_HORIZON_STEPS)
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
        "the scenario's true rig), 'snapshot-lens' (the same, refining the lens too: the sensor "
        "measures with the refined camera) or the path of a calibration file (pipealign "
        "calibrate; one with a refined lens gives the sensor that camera)")

    @model_validator(mode="after")
    def _check(self):
        if isinstance(self.scenario, str) and self.scenario not in ("paper", "random"):
            raise ValueError(f"scenario: must be 'paper', 'random' or a scenario, got {self.scenario!r}")
        if self.backend == "unity" and self.sensing == "fast":
            raise ValueError("sensing: the unity backend measures served frames: it needs "
                             "sensing 'image' (or 'none'), got 'fast'")
        if self.render.realism is not None and self.render.realism.any and (
                self.sensing != "image" or self.backend != "sim"):
            raise ValueError("render.realism: the realism factors are drawn into this project's "
                             "frames: they need sensing 'image' and backend 'sim'")
        if self.calibration not in (None, "snapshot", "snapshot-lens"):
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
        return camera_for_lens(self.lens, self.resolution)

    def plant(self) -> tuple[LunetteConfig, float, int, int]:
        """(lunette, dt, horizon steps, measurement delay), the preset's unless overridden."""
        p = PRESETS[self.preset]
        lunette = self.lunette or LunetteConfig(**p["lunette"])
        return (lunette, self.dt_s or p["dt_s"], self.horizon_steps or p["horizon_steps"],
                p["measurement_delay_steps"] if self.measurement_delay_steps is None
                else self.measurement_delay_steps)

    def paper_scenario(self) -> Scenario:
        """The paper's scenario on this rig. The seed's loop moves the pipe right after the
        frame of iteration 50 (t = 0.50 s), so its first frame that shows the step is the next
        one: the step strikes half a period after mid-episode (docs/seed.md)."""
        _, dt, steps, _ = self.plant()
        h = dt * steps
        return paper_scenario(h, h / 2 + dt / 2 if self.preset == "seed" else None)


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
        if not isinstance(data, dict):
            raise ValueError(f"{config}: an env config is a mapping of fields, got {type(data).__name__}")
        try:
            refuse_non_finite(data)  # what a user wrote: a model that allows infinity too
        except ValueError as exc:
            raise ValueError(f"{config}: {exc}") from None
    else:
        data = dict(config or {})
    data.update(overrides)
    try:
        return EnvConfig.model_validate(data)
    except ValidationError as exc:
        lines = [f"{'.'.join(str(p) for p in e['loc']) or 'config'}: {e['msg']}" for e in exc.errors()]
        raise ValueError("invalid env config:\n  " + "\n  ".join(lines)) from None
