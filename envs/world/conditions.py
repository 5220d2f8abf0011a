"""Conditions drawn per scenario: a task family of the suite, or RL training's randomisation.

A :class:`Conditions` names ranges; :func:`apply_conditions` draws one value from each, for one
scenario, from its own stream ``SeedSequence([conditions.seed, *key])`` (``key``: the
scenario's index, and for training its master seed), always the same number of draws in the
same order, so scenario ``i``'s conditions never depend on any other scenario or on which
ranges are set. Uniform draws (unless said otherwise); integer ranges are inclusive. What each condition
stands for on a real rig:

* ``offset_radius_mm``: the initial offset's distance, uniform by area in that annulus (large
  offsets: near the travel limit and the edge of the lens's view), its direction uniform;
* plant mismatch (``tau_scale``, ``speed_limit_scale``, ``motor_gain``,
  ``command_delay_steps``): the true lunette's speed loop, drive limit, gain and command
  delay off the nominal model the controllers keep (a heavier pipe, a worn drive, a bus);
* actuator non-idealities (``backlash_mm``, ``deadband_mm_s``, ``stiction_mm_s``,
  ``stall_probability``): play in the gears, a drive's dead zone, static friction, an axis
  that stops for ``stall_s``;
* ``latency_steps``: extra frames of measurement latency all episode (a slower link, a queued
  frame);
* ``vibration_hz`` and ``vibration_mm`` (with ``random_walk_mm_per_sqrt_s``): the support
  vibrating (a press, a crane, the pipe's own sag oscillating) in a random direction and
  phase, plus a Brownian drift; they *replace* the scenario's step (a tracking task); with
  ``vibration_spacing: log`` the frequency is drawn log-uniform, as a sweep spaces them;
* ``ramp_mm_s``: the support drifting at that speed all episode, in a random direction (thermal
  sag, a creeping trestle); it replaces the step too;
* ``dropped_bursts``: that many bursts (at most 5) of lost frames (a network or exposure
  glitch) of ``burst_s`` each, starting anywhere in the episode; bursts may overlap, and a
  union longer than the env's ``max_lost_steps`` fails the episode for every controller;
* ``occlusion_deg``: an arc of the ring hidden all episode (a roller, a weld bead, a sensor
  cable), at a random azimuth;
* ``laser_power``: the laser's power scaled to that share for ``laser_drop_s`` (a dirty window,
  a failing diode);
* ``noise_scale``: the scenario's noise scale (``Scenario.noise_scale``: the camera's pixel noise
  and the drive's speed noise times that; a dim laser, a high-gain sensor, a worn drive);
* ``misalignment_deg``: a rotated rig, the camera's three rotations and the laser's pitch and
  roll each normal with that standard deviation (what a calibration removes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .scenario import (
    ActuatorStall,
    DroppedFrames,
    ExtraLatency,
    LaserPowerDrop,
    Misalignment,
    Occlusion,
    PlantDeviation,
    Ramp,
    Randomisation,
    RandomWalk,
    Scenario,
    Vibration,
    randomised_scenario,
)

Range = tuple[float, float]
IntRange = tuple[int, int]

#: Uniform draws per scenario (a fixed budget: adding a condition takes unused ones).
DRAWS = 40


class Conditions(BaseModel):
    """Ranges to draw a scenario's conditions from (the module's docstring); None: unchanged."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    seed: int = Field(0, ge=0, description="the conditions' own stream")
    offset_radius_mm: Range | None = None
    tau_scale: Range | None = None
    speed_limit_scale: Range | None = None
    motor_gain: Range | None = None
    command_delay_steps: IntRange | None = None
    backlash_mm: Range | None = None
    deadband_mm_s: Range | None = None
    stiction_mm_s: Range | None = None
    stall_probability: float = Field(0.0, ge=0.0, le=1.0)
    stall_s: Range = (0.5, 2.0)
    latency_steps: IntRange | None = None
    vibration_hz: Range | None = None
    vibration_mm: Range | None = None
    vibration_spacing: Literal["uniform", "log"] = "uniform"
    random_walk_mm_per_sqrt_s: Range | None = None
    ramp_mm_s: Range | None = None
    dropped_bursts: IntRange | None = None
    burst_s: Range = (0.1, 0.4)
    occlusion_deg: Range | None = None
    laser_power: Range | None = None
    laser_drop_s: Range = (0.5, 2.0)
    misalignment_deg: float | None = Field(None, ge=0.0)
    noise_scale: Range | None = None

    @model_validator(mode="after")
    def _ranges(self):
        for name, value in self:
            if isinstance(value, tuple) and not 0 <= value[0] <= value[1]:
                raise ValueError(f"{name}: need 0 <= low <= high, got {list(value)}")
        if (self.vibration_hz is None) != (self.vibration_mm is None):
            raise ValueError("vibration_hz: a vibration needs both vibration_hz and vibration_mm")
        if self.vibration_hz is not None and self.vibration_hz[0] <= 0:
            raise ValueError(f"vibration_hz: frequencies must be positive, got {list(self.vibration_hz)}")
        if self.vibration_hz is not None and self.ramp_mm_s is not None:
            raise ValueError("ramp_mm_s: a task has a vibration or a ramp, not both")
        for name in ("tau_scale", "speed_limit_scale", "motor_gain"):
            value = getattr(self, name)
            if value is not None and value[0] <= 0:
                raise ValueError(f"{name}: scales must be positive, got {list(value)}")
        if self.dropped_bursts is not None and self.dropped_bursts[1] > 5:
            raise ValueError(f"dropped_bursts: at most 5 bursts, got {list(self.dropped_bursts)}")
        if self.occlusion_deg is not None and self.occlusion_deg[1] >= 360:
            raise ValueError(f"occlusion_deg: an arc below 360 deg, got {list(self.occlusion_deg)}")
        if self.laser_power is not None and self.laser_power[1] >= 1:
            raise ValueError(f"laser_power: a drop scales the power below 1, got {list(self.laser_power)}")
        return self

    @property
    def replaces_disturbances(self) -> bool:
        return self.vibration_hz is not None or self.ramp_mm_s is not None


def _pick(rng_value: float, bounds: Range | None) -> float:
    lo, hi = bounds
    return lo + (hi - lo) * rng_value


def _pick_int(rng_value: float, bounds: IntRange) -> int:
    lo, hi = bounds
    return min(lo + int(rng_value * (hi - lo + 1)), hi)


def apply_conditions(cond: Conditions, scenario: Scenario, key: Sequence[int],
                     horizon_s: float) -> Scenario:
    """``scenario`` under conditions drawn from ``cond`` (the module's docstring; ``key``: the
    split's master seed and the scenario's index for a suite's task): its faults
    added to the scenario's, its plant deviation and disturbances set where ``cond`` has them."""
    rng = np.random.default_rng(np.random.SeedSequence([cond.seed, *map(int, key)]))
    u = rng.uniform(size=DRAWS)
    g = rng.standard_normal(5)
    walk_seed = int(rng.integers(0, 2**31 - 1))
    update: dict = {}
    if cond.offset_radius_mm is not None:
        lo, hi = cond.offset_radius_mm
        r, a = math.sqrt(lo * lo + (hi * hi - lo * lo) * u[0]), 2 * math.pi * u[1]
        update["initial_offset_mm"] = (r * math.cos(a), r * math.sin(a))
    plant = {}
    for i, name in enumerate(("tau_scale", "speed_limit_scale", "motor_gain", "backlash_mm",
                              "deadband_mm_s", "stiction_mm_s")):
        if getattr(cond, name) is not None:
            plant[name] = _pick(u[2 + i], getattr(cond, name))
    if cond.command_delay_steps is not None:
        plant["extra_command_delay_steps"] = _pick_int(u[8], cond.command_delay_steps)
    if plant:
        update["plant"] = PlantDeviation(**plant)
    faults = list(scenario.faults)
    if u[9] < cond.stall_probability:
        t0 = round(horizon_s * (0.1 + 0.7 * u[10]), 6)
        faults.append(ActuatorStall(t_s=t0, duration_s=_pick(u[11], cond.stall_s), axis=int(u[12] < 0.5)))
    if cond.latency_steps is not None:
        steps = _pick_int(u[13], cond.latency_steps)
        if steps > 0:
            faults.append(ExtraLatency(steps=steps))
    if cond.dropped_bursts is not None:
        for k in range(_pick_int(u[14], cond.dropped_bursts)):
            faults.append(DroppedFrames(t_s=round(horizon_s * 0.9 * u[15 + 2 * k % 10], 6),
                                        duration_s=_pick(u[16 + 2 * k % 10], cond.burst_s)))
    if cond.occlusion_deg is not None:
        start, width = 360.0 * u[26], _pick(u[27], cond.occlusion_deg)
        if width > 0:
            faults.append(Occlusion(arc_deg=(start, (start + width) % 360.0)))
    if cond.laser_power is not None:
        faults.append(LaserPowerDrop(t_s=round(horizon_s * 0.8 * u[28], 6),
                                     duration_s=_pick(u[29], cond.laser_drop_s),
                                     scale=_pick(u[30], cond.laser_power)))
    if cond.misalignment_deg is not None and not scenario.misalignment():
        d = g * cond.misalignment_deg
        faults.append(Misalignment(camera_rotation_deg=tuple(float(v) for v in d[:3]),
                                   laser_pitch_deg=float(d[3]), laser_roll_deg=float(d[4])))
    update["faults"] = tuple(faults)
    if cond.noise_scale is not None:
        update["noise_scale"] = _pick(u[36], cond.noise_scale)
    if cond.replaces_disturbances:
        direction = 2 * math.pi * u[31]
        c, s = math.cos(direction), math.sin(direction)
        if cond.vibration_hz is not None:
            amp = _pick(u[32], cond.vibration_mm)
            lo, hi = cond.vibration_hz
            f = lo * (hi / lo) ** u[33] if cond.vibration_spacing == "log" else _pick(u[33], (lo, hi))
            dist = [Vibration(amplitude_mm=(amp * c, amp * s), frequency_hz=f,
                              phase_rad=2 * math.pi * u[34])]
            if cond.random_walk_mm_per_sqrt_s is not None:
                sigma = _pick(u[35], cond.random_walk_mm_per_sqrt_s)
                if sigma > 0:
                    dist.append(RandomWalk(sigma_mm_per_sqrt_s=sigma, seed=walk_seed))
        else:
            v = _pick(u[32], cond.ramp_mm_s)
            dist = [Ramp(t_s=0.0, duration_s=horizon_s, delta_mm=(v * horizon_s * c, v * horizon_s * s))]
        update["disturbances"] = tuple(dist)
    doc = scenario.model_dump(mode="json")  # validated anew: a copy would keep cached tables
    for k, v in update.items():
        doc[k] = ([x.model_dump(mode="json") for x in v] if isinstance(v, tuple | list)
                  and k in ("faults", "disturbances") else
                  v.model_dump(mode="json") if isinstance(v, BaseModel) else v)
    return Scenario.model_validate(doc)


class TrainingFamily(BaseModel):
    """One task family of RL training, as a suite's task poses it: the task's ``label``, its
    ``env`` overrides laid over the recipe's env as a variant's are over a suite's (a heavier
    lunette, another camera rate; ``horizon_steps`` is training's own), its ``conditions``
    (None: the base randomisation alone) and its settling band (``band_mm``: the reward's band
    for its episodes; None: the recipe's)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    label: str = Field(min_length=1)
    env: dict = {}
    conditions: Conditions | None = None
    band_mm: float | None = Field(None, gt=0)


class TrainingRandomisation(Randomisation):
    """RL training's randomisation (:class:`~pipealign.envs.world.scenario.Randomisation`) with
    ``conditions``: each scenario of the stream takes one of them, or none, with equal chances
    (its own draw), so training covers the conditions of a suite's tasks; or with ``families``
    (:class:`TrainingFamily`, each a suite task's env, conditions and band): each scenario
    takes one of them, equal chances, none left out (``benchmarks/jobs/training.py`` gives each
    env of its own config its share of the training envs)."""

    conditions: list[Conditions] = []
    families: list[TrainingFamily] = []

    @model_validator(mode="after")
    def _one_kind(self):
        if self.conditions and self.families:
            raise ValueError("families: a recipe lists its conditions or its families, not both "
                             "(drop an included list with conditions: [])")
        labels = [f.label for f in self.families]
        if len(set(labels)) != len(labels):
            twice = sorted({x for x in labels if labels.count(x) > 1})
            raise ValueError(f"families: each label once, {twice} repeated")
        return self


def training_scenario(spec: Randomisation, master_seed: int, index: int, horizon_s: float) -> Scenario:
    """Scenario ``index`` of the training stream ``master_seed``: ``randomised_scenario``, then,
    with :class:`TrainingRandomisation`'s conditions, one of them drawn (or none) and applied,
    keyed ``[master_seed, index]`` (with its families, one family drawn and its conditions
    applied); without either the scenario is ``randomised_scenario``'s."""
    sc = randomised_scenario(spec, master_seed, index, horizon_s)
    families = getattr(spec, "families", [])
    if families:  # one family each, equal chances, keyed as the conditions' pick
        pick = np.random.default_rng(np.random.SeedSequence([master_seed, index, len(families)]))
        cond = families[int(pick.integers(len(families)))].conditions
        return sc if cond is None else apply_conditions(cond, sc, [master_seed, index], horizon_s)
    conditions = getattr(spec, "conditions", [])
    if not conditions:
        return sc
    pick = np.random.default_rng(np.random.SeedSequence([master_seed, index, len(conditions)]))
    k = int(pick.integers(len(conditions) + 1))
    return sc if k == 0 else apply_conditions(conditions[k - 1], sc, [master_seed, index], horizon_s)
