"""The controller protocol, its registry, and small shared pieces.

A controller is built from its config section and the rig's model (:class:`RigModel`: the
lunette's nominal parameters, the camera model, the assumed sensor geometry; never the truth),
``reset()`` clears every internal state (it is given nothing: no seed, no scenario), and
``act(observation)`` returns the two speed commands (mm/s). ``act`` times the control law and
keeps the figures in ``compute_times_s``. Controllers that need ground truth are oracles: their
names end in ``_oracle``, they set ``uses_ground_truth`` and receive ``info`` as well; handing
``info`` to any other controller is refused.

Hooks the runner uses instead of reading a controller's config: ``wants_teaching`` (call
``teach(aligned_observation)`` before the episode), ``flags()`` (notes on the episode, e.g.
an MPC step that fell back to its backup law) and ``episode_inputs(config)`` (the data files
an episode reads, for the episode store's key).

The registry is filled by ``pipealign.controllers``' ``__init__``, which imports each
controller module; ``make_controller`` builds one by name.
"""

from __future__ import annotations

import difflib
import time
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from pipealign.envs.rig import RigModel

REGISTRY: dict[str, type[Controller]] = {}


class ControllerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObservationKeyError(KeyError):
    """A key the observation does not have: the message lists the keys it has (a KeyError, so
    ``except KeyError`` still catches it)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class Observation(dict):
    """The observation as a controller reads it: a plain ``dict`` whose missing key raises
    :class:`ObservationKeyError` naming the key, the closest key it has and all of them."""

    @classmethod
    def of(cls, observation):
        """``observation`` as an ``Observation`` (a shallow copy: the same arrays); anything
        but a plain dict is passed through as it is."""
        return cls(observation) if type(observation) is dict else observation

    def __missing__(self, key):
        keys = [str(k) for k in self]
        close = difflib.get_close_matches(str(key), keys, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ObservationKeyError(f"the observation has no key {key!r}{hint}; its keys: "
                                  f"{', '.join(keys)}")


def as_command(u) -> np.ndarray:
    """What a law returned as a float array of two speeds (any shape of two numbers passes, as
    the env takes it); ValueError naming what it was otherwise."""
    if u is None:
        raise ValueError("act returned None, want 2 speeds (mm/s: horizontal, vertical)")
    try:
        out = np.asarray(u, float)
    except (TypeError, ValueError):
        raise ValueError(f"act returned {type(u).__name__} {u!r:.60}, want 2 speeds "
                         "(mm/s: horizontal, vertical)") from None
    if out.size != 2:
        raise ValueError(f"act returned shape {out.shape}, want (2,)")
    return out


class Controller(ABC):
    """Base class: subclasses set ``name`` and ``Config`` and implement ``_reset`` and ``_act``."""

    name: ClassVar[str]
    Config: ClassVar[type[ControllerConfig]] = ControllerConfig
    uses_ground_truth: ClassVar[bool] = False

    def __init__(self, rig: RigModel, config: ControllerConfig | dict | None = None):
        self.rig = rig
        self.config = config if isinstance(config, self.Config) else self.Config(**(config or {}))
        self.compute_times_s: list[float] = []
        self.reset()

    def reset(self) -> None:
        self.compute_times_s = []
        self._reset()

    def act(self, observation: dict, info: dict | None = None) -> np.ndarray:
        """The law's command for ``observation``, timed, as a float array with every
        non-finite value replaced by 0. ValueError naming what the law returned when it is not
        two numbers (``act returned shape (3,), want (2,)``); a key the observation lacks raises
        :class:`ObservationKeyError`, listing the keys it has."""
        if info is not None and not self.uses_ground_truth:
            raise ValueError(f"{self.name}: reads observations only; info (ground truth) is for "
                             "controllers that declare uses_ground_truth (oracles)")
        observation = Observation.of(observation)
        t0 = time.perf_counter()
        u = self._act(observation, info) if self.uses_ground_truth else self._act(observation)
        self.compute_times_s.append(time.perf_counter() - t0)
        u = as_command(u)
        return np.where(np.isfinite(u), u, 0.0)  # never a non-finite command

    def raw_act(self, observation: dict) -> np.ndarray:
        """What the law returns, neither timed nor made finite (``pipealign check`` reads it)."""
        return self._act(Observation.of(observation))

    @property
    def wants_teaching(self) -> bool:
        """Whether ``teach(aligned_observation)`` must be called before the episode."""
        return False

    def flags(self) -> list[str]:
        """Notes on the episode so far (empty for most controllers)."""
        return []

    @classmethod
    def episode_inputs(cls, config: ControllerConfig) -> list[Path]:
        """The data files an episode with ``config`` reads besides code (a learned policy's
        model): their digests join the episode store's code key, so a retrained model reruns."""
        return []

    @abstractmethod
    def _reset(self) -> None: ...

    @abstractmethod
    def _act(self, observation: dict, *info: Any) -> np.ndarray: ...


def refuse_inactive(config: BaseModel, mode: str, acting: dict[str, set[str]]) -> None:
    """Refuse a field set by hand that the chosen ``mode`` ignores: ``acting`` maps each of the
    mode field's values to the fields only it reads (``{name: pid_pbvs, config: {kp: 3}}``
    would otherwise run the designed gains under the label ``pid_pbvs``)."""
    chosen = getattr(config, mode)
    for value, fields in acting.items():
        if value == chosen:
            continue
        for name in sorted(fields & config.model_fields_set):
            raise ValueError(f"{name}: acts only with {mode} {value!r}, and {mode} is {chosen!r}: "
                             f"set {mode}: {value} or leave {name} out")


SETPOINT_DESCRIPTION = (
    "axis: drive the measured centre to the camera's axis; taught: to the centre measured at the "
    "aligned pose before the episode (teach by showing), which cancels the bias a rotated rig "
    "puts on the measurement at that pose")


class TaughtSetpoint:
    """For a position-based law whose config has ``setpoint`` (:data:`SETPOINT_DESCRIPTION`):
    with ``taught``, the runner calls ``teach`` before the episode, and the law servoes
    ``centre_mm - setpoint_mm`` to zero. The same information IBVS's taught ``s*`` gets."""

    setpoint_mm = np.zeros(2)  # the axis until taught; teaching survives reset(), as IBVS's s*

    @property
    def wants_teaching(self) -> bool:
        return self.config.setpoint == "taught"

    def teach(self, aligned_observation: dict) -> None:
        """Record the set-point from an observation taken at the aligned pose."""
        c = np.asarray(aligned_observation["centre_mm"], float)
        if not bool(aligned_observation["valid"][0]) or not np.all(np.isfinite(c)):
            raise ValueError("teach: the aligned observation has no valid ring")
        self.setpoint_mm = c

    def centre_error_mm(self, observation: dict) -> np.ndarray:
        """The measured centre relative to the set-point (what the law drives to zero)."""
        return np.asarray(observation["centre_mm"], float) - self.setpoint_mm


def register(cls: type[Controller]) -> type[Controller]:
    REGISTRY[cls.name] = cls
    return cls


def saturate(u: np.ndarray, limit: float) -> np.ndarray:
    """Scale a command vector so no axis exceeds ``limit``: the direction (a straight path) stays."""
    peak = float(np.max(np.abs(u)))
    return u * (limit / peak) if peak > limit else u


class InvalidHold:
    """What to do while the measurement is invalid: hold the last command a few steps, then
    ramp it to zero (a stale measurement must not drive the pipe far)."""

    def __init__(self, hold_steps: int = 5, decay: float = 0.7):
        self.hold_steps, self.decay = hold_steps, decay
        self.reset()

    def reset(self) -> None:
        self.last = np.zeros(2)
        self.invalid_for = 0

    def __call__(self, valid: bool, command: np.ndarray | None) -> np.ndarray:
        if valid and command is not None and np.all(np.isfinite(command)):
            self.invalid_for = 0
            self.last = np.asarray(command, float)
            return self.last
        self.invalid_for += 1
        if self.invalid_for > self.hold_steps:
            self.last = self.last * self.decay
        return self.last

