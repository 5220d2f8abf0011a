"""Scenarios: what a controller faces, as frozen data.

A scenario is an initial centre offset, a disturbance schedule, a fault schedule and its own
noise seeds. It is fixed before any controller runs; everything random in an episode (sensor
noise per frame, plant noise, dropped-frame draws, random-walk disturbances) is derived from
the scenario's seeds, one stream per purpose, and indexed by time or frame number, never by how
many draws a controller caused. So every controller meets exactly the same episode.

Sets of scenarios are generated from one master seed through ``numpy.random.SeedSequence``
with an independent child stream per purpose, saved as a JSON manifest with a content hash,
and reloaded identically.
"""

from __future__ import annotations

import hashlib
import json
import math
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Annotated, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..files import atomic_write, strict_json
from ..rig import LunetteConfig
from .lens import TruthLens

Pair = tuple[float, float]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Timed(_Frozen):
    t_s: float = Field(0.0, ge=0.0, description="onset, seconds from the start")
    duration_s: float = Field(math.inf, gt=0.0)

    def active(self, t: float) -> bool:
        return self.t_s <= t < self.t_s + self.duration_s


# ------------------------------------------------------------------ disturbances (pipe motion)
class Step(_Frozen):
    """The pipe jumps by ``delta_mm`` at ``t_s`` (the paper's disturbance)."""

    kind: Literal["step"] = "step"
    t_s: float = Field(ge=0.0)
    delta_mm: Pair

    def offset(self, t: float) -> np.ndarray:
        return np.asarray(self.delta_mm) if t >= self.t_s else np.zeros(2)


class Ramp(_Frozen):
    """The pipe drifts by ``delta_mm`` over ``duration_s`` from ``t_s`` (thermal sag, creep)."""

    kind: Literal["ramp"] = "ramp"
    t_s: float = Field(ge=0.0)
    duration_s: float = Field(gt=0.0)
    delta_mm: Pair

    def offset(self, t: float) -> np.ndarray:
        frac = min(max((t - self.t_s) / self.duration_s, 0.0), 1.0)
        return frac * np.asarray(self.delta_mm)


class Vibration(_Frozen):
    """Sinusoidal vibration of the pipe from ``t_s``: ``amplitude_mm * sin(2 pi f t + phase)``."""

    kind: Literal["vibration"] = "vibration"
    t_s: float = Field(0.0, ge=0.0)
    amplitude_mm: Pair
    frequency_hz: float = Field(gt=0.0)
    phase_rad: float = 0.0

    def offset(self, t: float) -> np.ndarray:
        if t < self.t_s:
            return np.zeros(2)
        return np.asarray(self.amplitude_mm) * math.sin(
            2 * math.pi * self.frequency_hz * (t - self.t_s) + self.phase_rad)


class RandomWalk(_Frozen):
    """A Brownian drift of the pipe from ``t_s``, ``sigma`` mm per sqrt(s) per axis, from ``seed``.

    Sampled on a fixed 10 ms grid (linear in between), so it is the same for every control rate.
    """

    kind: Literal["random_walk"] = "random_walk"
    t_s: float = Field(0.0, ge=0.0)
    sigma_mm_per_sqrt_s: float = Field(gt=0.0)
    seed: int = Field(ge=0)

    GRID_S: ClassVar[float] = 0.01
    MAX_S: ClassVar[float] = 600.0

    def offset(self, t: float) -> np.ndarray:
        if t <= self.t_s:
            return np.zeros(2)
        path = self.path()
        x = min((t - self.t_s) / self.GRID_S, len(path) - 1.0)
        i = int(x)
        j = min(i + 1, len(path) - 1)
        return path[i] + (x - i) * (path[j] - path[i])

    def path(self) -> np.ndarray:
        """The walk on its grid, (MAX_S / GRID_S + 1, 2) mm from its onset (read-only)."""
        return _walk(self.seed, self.sigma_mm_per_sqrt_s * math.sqrt(self.GRID_S),
                     int(self.MAX_S / self.GRID_S))


@lru_cache(maxsize=64)
def _walk(seed: int, step_std: float, n: int) -> np.ndarray:
    steps = np.random.default_rng(seed).standard_normal((n, 2)) * step_std
    path = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    path.flags.writeable = False
    return path


Disturbance = Annotated[Step | Ramp | Vibration | RandomWalk, Field(discriminator="kind")]

#: A disturbance's row in :func:`disturbance_at`'s table: kind, onset, duration, delta or
#: amplitude (x, y), frequency, phase, the random walk's path.
STEP, RAMP, VIBRATION, RANDOM_WALK = 0.0, 1.0, 2.0, 3.0
WALK_GRID_S = RandomWalk.GRID_S  # a plain float for the compiled kernel


@njit(cache=True)
def disturbance_at(table, paths, t: float, out) -> None:
    """The sum of a scenario's disturbances at ``t`` into ``out`` (2), in the table's order:
    the equations of ``Step``, ``Ramp``, ``Vibration`` and ``RandomWalk.offset``, compiled
    (the single env and the batched one both step through it)."""
    x, y = 0.0, 0.0
    for r in range(table.shape[0]):
        kind, t_s = table[r, 0], table[r, 1]
        dx, dy = 0.0, 0.0
        if kind == STEP:
            if t >= t_s:
                dx, dy = table[r, 3], table[r, 4]
        elif kind == RAMP:
            frac = min(max((t - t_s) / table[r, 2], 0.0), 1.0)
            dx, dy = frac * table[r, 3], frac * table[r, 4]
        elif kind == VIBRATION:
            if t >= t_s:
                s = math.sin(2 * math.pi * table[r, 5] * (t - t_s) + table[r, 6])
                dx, dy = table[r, 3] * s, table[r, 4] * s
        elif t > t_s:
            path = paths[int(table[r, 7])]
            n = path.shape[0]
            g = min((t - t_s) / WALK_GRID_S, n - 1.0)
            i = int(g)
            j = min(i + 1, n - 1)
            dx = path[i, 0] + (g - i) * (path[j, 0] - path[i, 0])
            dy = path[i, 1] + (g - i) * (path[j, 1] - path[i, 1])
        x, y = x + dx, y + dy
    out[0], out[1] = x, y


def disturbance_rows(disturbances, first_path: int = 0) -> tuple[np.ndarray, list[np.ndarray]]:
    """:func:`disturbance_at`'s table of ``disturbances`` and their random walks' paths (the
    table's path column counts from ``first_path``)."""
    table = np.zeros((len(disturbances), 8))
    paths = []
    for r, d in enumerate(disturbances):
        if isinstance(d, Step):
            table[r] = (STEP, d.t_s, 0.0, *d.delta_mm, 0.0, 0.0, 0.0)
        elif isinstance(d, Ramp):
            table[r] = (RAMP, d.t_s, d.duration_s, *d.delta_mm, 0.0, 0.0, 0.0)
        elif isinstance(d, Vibration):
            table[r] = (VIBRATION, d.t_s, 0.0, *d.amplitude_mm, d.frequency_hz, d.phase_rad, 0.0)
        else:
            table[r] = (RANDOM_WALK, d.t_s, 0.0, 0.0, 0.0, 0.0, 0.0, first_path + len(paths))
            paths.append(d.path())
    return table, paths


# ------------------------------------------------------------------ faults (sensor and actuator)
class DroppedFrames(_Timed):
    """Each frame in the window is lost with ``probability`` (draws from ``seed`` by frame index)."""

    kind: Literal["dropped_frames"] = "dropped_frames"
    probability: float = Field(1.0, gt=0.0, le=1.0)
    seed: int = Field(0, ge=0)

    def dropped(self, frame: int, t: float) -> bool:
        if not self.active(t):
            return False
        return bool(np.random.default_rng([self.seed, frame]).uniform() < self.probability)


class Occlusion(_Timed):
    """An arc of the ring hidden (a roller, a weld bead): ``arc_deg = (start, end)`` azimuths."""

    kind: Literal["occlusion"] = "occlusion"
    arc_deg: Pair


class Glare(_Timed):
    """Specular glare spots on the wall."""

    kind: Literal["glare"] = "glare"
    spots: int = Field(4, ge=1, le=50)


class LaserPowerDrop(_Timed):
    """The laser's power scaled by ``scale`` (0 switches it off)."""

    kind: Literal["laser_power_drop"] = "laser_power_drop"
    scale: float = Field(0.3, ge=0.0, lt=1.0)


class Misalignment(_Frozen):
    """Calibration error: the true rig differs from what the sensor assumes, all episode long."""

    kind: Literal["misalignment"] = "misalignment"
    camera_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    laser_pitch_deg: float = 0.0
    laser_roll_deg: float = 0.0
    laser_distance_error_mm: float = 0.0

    def active(self, t: float) -> bool:
        return True


class ActuatorStall(_Timed):
    """An axis (0 horizontal, 1 vertical) does not move whatever it is commanded."""

    kind: Literal["actuator_stall"] = "actuator_stall"
    axis: Literal[0, 1]


class ExtraLatency(_Timed):
    """The measurement arrives ``steps`` control periods later than usual."""

    kind: Literal["extra_latency"] = "extra_latency"
    steps: int = Field(ge=1, le=25)


Fault = Annotated[DroppedFrames | Occlusion | Glare | LaserPowerDrop | Misalignment
                  | ActuatorStall | ExtraLatency, Field(discriminator="kind")]


# ------------------------------------------------------------------ the true plant
class PlantDeviation(_Frozen):
    """How the true lunette differs from the nominal one every controller models (plant
    mismatch, actuator non-idealities), all episode long. Scales multiply the nominal values;
    ``None`` keeps them. ``motor_gain``: the drive's speed per unit of command, before its
    speed limit. ``stiction_mm_s``: an axis at rest (speed below a tenth of it) breaks away
    only for a larger command (static friction; the deadband acts once moving), tested as the
    command reaches the drive, after any command delay."""

    tau_scale: float = Field(1.0, gt=0.0)
    speed_limit_scale: float = Field(1.0, gt=0.0)
    motor_gain: float = Field(1.0, gt=0.0)
    extra_command_delay_steps: int = Field(0, ge=0, le=10)
    backlash_mm: float | None = Field(None, ge=0.0)
    deadband_mm_s: float | None = Field(None, ge=0.0)
    stiction_mm_s: float = Field(0.0, ge=0.0)

    def lunette(self, nominal: LunetteConfig) -> LunetteConfig:
        """The true lunette's config (the motor gain and stiction act on commands: ``World``
        scales them and passes the stiction to ``Lunette.step``)."""
        lim = nominal.speed_limit_mm_s
        update = {"tau_s": nominal.tau_s * self.tau_scale,
                  "speed_limit_mm_s": None if lim is None else lim * self.speed_limit_scale,
                  "command_delay_steps": nominal.command_delay_steps + self.extra_command_delay_steps}
        if self.backlash_mm is not None:
            update["backlash_mm"] = self.backlash_mm
        if self.deadband_mm_s is not None:
            update["deadband_mm_s"] = self.deadband_mm_s
        return nominal.model_copy(update=update)

    def bound_lunette(self, nominal: LunetteConfig) -> LunetteConfig:
        """The true lunette as the time-optimal bound sees it: commands within the nominal
        limit reach at most ``motor_gain`` times it (and never the true limit's excess)."""
        true = self.lunette(nominal)
        lim = nominal.speed_limit_mm_s
        if lim is None:
            return true
        return true.model_copy(update={"speed_limit_mm_s": min(true.speed_limit_mm_s,
                                                               self.motor_gain * lim)})


class Scenario(_Frozen):
    """One episode's conditions. Offsets are (x right, y up) in mm."""

    id: str
    initial_offset_mm: Pair
    disturbances: tuple[Disturbance, ...] = ()
    faults: tuple[Fault, ...] = ()
    noise_seed: int = Field(0, ge=0, description="sensor noise, one stream per frame index")
    plant_seed: int = Field(0, ge=0, description="motor noise")
    noise_scale: float = Field(1.0, ge=0, description="scales sensor and motor noise; 0: noiseless")
    truth_lens: TruthLens | None = Field(None, description="the lens that renders the frames "
                                         "(world/lens.py); None: the sensor's own")
    plant: PlantDeviation | None = Field(None, description="the true lunette's deviation from "
                                         "the nominal; None: the nominal")

    @model_validator(mode="after")
    def _one_misalignment(self):
        if sum(isinstance(f, Misalignment) for f in self.faults) > 1:
            raise ValueError("faults: at most one misalignment per scenario")
        return self

    def segment_starts_s(self, horizon_s: float) -> list[float]:
        """Start times of the segments: 0 and each step's or ramp's onset within the horizon."""
        onsets = sorted({d.t_s for d in self.disturbances
                         if isinstance(d, Step | Ramp) and 0 < d.t_s < horizon_s})
        return [0.0, *onsets]

    def disturbance_mm(self, t: float) -> np.ndarray:
        """The sum of the disturbances at ``t`` (each ``offset(t)``, through the compiled
        :func:`disturbance_at`)."""
        total = np.empty(2)
        disturbance_at(*self.disturbance_table, t, total)
        return total

    @cached_property
    def disturbance_table(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`disturbance_at`'s table and paths for this scenario (built once)."""
        table, paths = disturbance_rows(self.disturbances)
        return table, (np.stack(paths) if paths else np.zeros((0, 1, 2)))

    def active_faults(self, t: float) -> list:
        return [f for f in self.faults if f.active(t)]

    def misalignment(self) -> Misalignment | None:
        return next((f for f in self.faults if isinstance(f, Misalignment)), None)


def paper_scenario(horizon_s: float, step_s: float | None = None) -> Scenario:
    """The paper's experiment: start at (-300, -250) mm; at mid-episode (or ``step_s``), once
    aligned, a step moves the pipe by (200, -150) mm, i.e. to (200, -150) when it was at the
    goal."""
    t_s = horizon_s / 2 if step_s is None else step_s
    return Scenario(id="paper", initial_offset_mm=(-300.0, -250.0),
                    disturbances=(Step(t_s=t_s, delta_mm=(200.0, -150.0)),))


class ScenarioSet(_Frozen):
    """A named, hashed list of scenarios, generated from ``master_seed`` (or written by hand)."""

    name: str
    master_seed: int | None = None
    scenarios: tuple[Scenario, ...]

    @property
    def content_hash(self) -> str:
        # A scenario without a truth lens or plant deviation hashes as before those fields.
        payload = json.dumps([s.model_dump(mode="json", exclude={k for k in ("truth_lens", "plant")
                                                                 if getattr(s, k) is None})
                              for s in self.scenarios], sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(payload.encode()).hexdigest()

    def save(self, path: str | Path) -> None:
        path = Path(path)
        doc = self.model_dump(mode="json")
        doc["content_hash"] = self.content_hash
        atomic_write(path, strict_json(doc, indent=1, sort_keys=True))

    @classmethod
    def load(cls, path: str | Path) -> ScenarioSet:
        path = Path(path)
        doc = json.loads(path.read_text())
        expected = doc.pop("content_hash", None)
        loaded = cls.model_validate(doc)
        if expected is not None and expected != loaded.content_hash:
            raise ValueError(f"{path}: content hash mismatch: the manifest was edited "
                             f"(stored {expected[:12]}..., content {loaded.content_hash[:12]}...)")
        return loaded


def random_scenarios(n: int, master_seed: int, horizon_s: float, radius_mm: float = 300.0,
                     step_radius_mm: float = 200.0, name: str = "random") -> ScenarioSet:
    """``n`` scenarios: offsets uniform in a disc of ``radius_mm``, one random step disturbance
    (uniform in a disc of ``step_radius_mm``) at 40-60 % of the horizon.

    Each purpose (offsets, disturbances, seeds) has its own child stream of ``master_seed`` and
    draws a fixed number of values per scenario, so scenario i never depends on anything else.
    """
    offsets_ss, steps_ss, seeds_ss = np.random.SeedSequence(master_seed).spawn(3)
    off_rng, step_rng, seed_rng = (np.random.default_rng(s) for s in (offsets_ss, steps_ss, seeds_ss))
    scenarios = []
    for i in range(n):
        r, a = radius_mm * math.sqrt(off_rng.uniform()), off_rng.uniform(0, 2 * math.pi)
        sr, sa, st = (step_radius_mm * math.sqrt(step_rng.uniform()),
                      step_rng.uniform(0, 2 * math.pi), step_rng.uniform(0.4, 0.6))
        noise_seed, plant_seed = (int(v) for v in seed_rng.integers(0, 2**31 - 1, 2))
        scenarios.append(Scenario(
            id=f"{name}-{i:04d}", initial_offset_mm=(r * math.cos(a), r * math.sin(a)),
            disturbances=(Step(t_s=round(st * horizon_s, 6),
                               delta_mm=(sr * math.cos(sa), sr * math.sin(sa))),),
            noise_seed=noise_seed, plant_seed=plant_seed))
    return ScenarioSet(name=name, master_seed=master_seed, scenarios=tuple(scenarios))


class Randomisation(_Frozen):
    """The distribution RL training draws its scenarios from (domain randomisation).

    Offsets uniform in a disc of ``radius_mm``; with ``step_probability`` a step disturbance
    (uniform in a disc of ``step_radius_mm``) at 30-70 % of the horizon, else with
    ``ramp_probability`` a ramp of that size over 1-3 s; sensor and motor noise scaled by a
    factor uniform in ``noise_scale``; with ``latency_probability`` an extra measurement latency
    of 1 to ``max_extra_latency_steps`` frames all episode; with ``calibration_probability`` a
    misalignment: camera rotations and laser pitch/roll normal with ``calibration_sigma_deg``.
    """

    radius_mm: float = Field(350.0, gt=0)
    step_probability: float = Field(0.7, ge=0, le=1)
    ramp_probability: float = Field(0.15, ge=0, le=1)
    step_radius_mm: float = Field(250.0, ge=0)
    noise_scale: Pair = (0.5, 2.0)
    latency_probability: float = Field(0.3, ge=0, le=1)
    max_extra_latency_steps: int = Field(2, ge=1, le=25)
    calibration_probability: float = Field(0.0, ge=0, le=1)
    calibration_sigma_deg: float = Field(0.5, ge=0)

    @model_validator(mode="after")
    def _check(self):
        lo, hi = self.noise_scale
        if not 0 <= lo <= hi:
            raise ValueError(f"noise_scale: need 0 <= low <= high, got {self.noise_scale}")
        return self


def randomised_scenario(spec: Randomisation, master_seed: int, index: int,
                        horizon_s: float) -> Scenario:
    """Scenario ``index`` of the stream ``master_seed``: a pure function of the two, drawn from
    its own ``SeedSequence([master_seed, index])`` (a fixed number of draws, in a fixed order)."""
    rng = np.random.default_rng(np.random.SeedSequence([master_seed, index]))
    u = rng.uniform(size=12)
    noise_seed, plant_seed = (int(v) for v in rng.integers(0, 2**31 - 1, 2))
    r, a = spec.radius_mm * math.sqrt(u[0]), 2 * math.pi * u[1]
    sr, sa = spec.step_radius_mm * math.sqrt(u[2]), 2 * math.pi * u[3]
    delta = (sr * math.cos(sa), sr * math.sin(sa))
    disturbances: tuple = ()
    if u[4] < spec.step_probability:
        disturbances = (Step(t_s=round((0.3 + 0.4 * u[5]) * horizon_s, 6), delta_mm=delta),)
    elif u[4] < spec.step_probability + spec.ramp_probability:
        disturbances = (Ramp(t_s=round((0.3 + 0.4 * u[5]) * horizon_s, 6),
                             duration_s=1.0 + 2.0 * u[6], delta_mm=delta),)
    faults: list = []
    if u[7] < spec.latency_probability:
        faults.append(ExtraLatency(steps=1 + int(u[8] * spec.max_extra_latency_steps)))
    if u[9] < spec.calibration_probability:
        g = rng.standard_normal(5) * spec.calibration_sigma_deg
        faults.append(Misalignment(camera_rotation_deg=tuple(g[:3]), laser_pitch_deg=g[3],
                                   laser_roll_deg=g[4]))
    lo, hi = spec.noise_scale
    return Scenario(id=f"rand{master_seed}-{index:07d}", initial_offset_mm=(r * math.cos(a), r * math.sin(a)),
                    disturbances=disturbances, faults=tuple(faults), noise_seed=noise_seed,
                    plant_seed=plant_seed, noise_scale=lo + (hi - lo) * u[10])
