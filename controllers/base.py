"""The controller protocol, its registry, and small shared pieces.

A controller is built from its config section and the rig's model (:class:`RigModel`: the
lunette's nominal parameters, the camera model, the assumed sensor geometry; never the truth),
``reset(scenario_seed)`` clears every internal state, and ``act(observation)`` returns the two
speed commands (mm/s). ``act`` times the control law and keeps the figures in
``compute_times_s``. Controllers that need ground truth are oracles: their names end in
``_oracle``, they set ``uses_ground_truth`` and receive ``info`` as well.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from pipealign.envs.pipe_align_env import RigModel
from pydantic import BaseModel, ConfigDict, ValidationError

REGISTRY: dict[str, type[Controller]] = {}


class ControllerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Controller(ABC):
    """Base class: subclasses set ``name`` and ``Config`` and implement ``_reset`` and ``_act``."""

    name: ClassVar[str]
    Config: ClassVar[type[ControllerConfig]] = ControllerConfig
    uses_ground_truth: ClassVar[bool] = False

    def __init__(self, rig: RigModel, config: ControllerConfig | dict | None = None):
        self.rig = rig
        self.config = config if isinstance(config, self.Config) else self.Config(**(config or {}))
        self.compute_times_s: list[float] = []
        self.reset(0)

    def reset(self, scenario_seed: int = 0) -> None:
        self.compute_times_s = []
        self._reset(scenario_seed)

    def act(self, observation: dict, info: dict | None = None) -> np.ndarray:
        t0 = time.perf_counter()
        u = self._act(observation, info) if self.uses_ground_truth else self._act(observation)
        self.compute_times_s.append(time.perf_counter() - t0)
        u = np.asarray(u, float)
        return np.where(np.isfinite(u), u, 0.0)  # never a non-finite command

    @abstractmethod
    def _reset(self, scenario_seed: int) -> None: ...

    @abstractmethod
    def _act(self, observation: dict, *info: Any) -> np.ndarray: ...


def register(cls: type[Controller]) -> type[Controller]:
    REGISTRY[cls.name] = cls
    return cls


def make_controller(name: str, rig: RigModel, config: dict | None = None) -> Controller:
    """A registered controller by name; errors name the controller or the bad field."""
    _import_all()
    if name not in REGISTRY:
        raise ValueError(f"controller: unknown {name!r}; choose one of {', '.join(sorted(REGISTRY))}")
    cls = REGISTRY[name]
    try:
        cfg = cls.Config(**(config or {}))
    except ValidationError as exc:
        lines = [f"{name}.{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()]
        raise ValueError("invalid controller config:\n  " + "\n  ".join(lines)) from None
    return cls(rig, cfg)


def _import_all() -> None:
    from pipealign.controllers import ibvs, mpc, oracle, pid_pbvs, ppo  # noqa: F401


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

