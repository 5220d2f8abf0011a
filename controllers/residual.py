"""A residual policy: a classical law's command plus a bounded learned correction.

``u = clip(u_law + bound * u_max * a, -u_max, u_max)`` per axis, with ``u_law`` the command of a
registered classical controller (the tuned PID-PBVS, say) on the same observation and ``a`` in
``[-1, 1]^2`` the policy's action. The policy sees the features every learned entry sees
(``ppo_features``); the law sees the observation every classical entry sees, so the entry has the
same information as any other. Training zero-initialises the policy's last layer, so training
starts from the law's own score (residual policy learning: Silver et al. 2018, Johannink et al.
2019). The law and the bound are the training recipe's (``residual:``), recorded in the model
folder's ``config.json``, so an entry cannot run a model beside another law than it trained with.

:class:`ResidualLaw` runs one law per row (a batched training env's sub-env, or one for a
controller); :func:`residual_command` adds the correction.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from pipealign.envs.rig import RigModel

from .base import register
from .ppo import LearnedConfig, LearnedController, models_needed


class ResidualSpec(BaseModel):
    """The classical law under a residual policy and the correction's bound."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    controller: str = Field(description="a registered classical controller (not learned, not an oracle)")
    params: dict = Field({}, description="its config (a training recipe's ``residual.tuned`` lays "
                         "a pipealign tune output's params here)")
    bound: float = Field(0.3, gt=0, le=1, description="the correction's largest size, a fraction "
                         "of the speed limit")
    tuned: str | None = Field(None, description="the pipealign tune output the params came from "
                              "(a record; the params are what acts)")

    @field_validator("controller")
    @classmethod
    def _classical(cls, name: str) -> str:
        from .base import REGISTRY

        if name not in REGISTRY:
            raise ValueError(f"{name!r} is not a registered controller ({', '.join(sorted(REGISTRY))})")
        kind = REGISTRY[name]
        if issubclass(kind, LearnedController) or kind.uses_ground_truth:
            raise ValueError(f"{name!r}: the law under a residual policy is a classical controller "
                             "that reads observations only")
        return name


def residual_command(law_command: np.ndarray, action: np.ndarray, bound: float,
                     speed_limit: float) -> np.ndarray:
    """The law's command plus ``bound * speed_limit`` times the action (clipped to [-1, 1]),
    within the speed limit per axis (rows of either shape (2,) or (N, 2))."""
    a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
    return np.clip(law_command + bound * speed_limit * a, -speed_limit, speed_limit)


class ResidualLaw:
    """``spec``'s law, one controller per row, each on its row's observations in turn."""

    def __init__(self, spec: ResidualSpec, rig: RigModel, rows: int = 1):
        from .registry import make_controller

        self.spec = spec
        self.laws = [make_controller(spec.controller, rig, spec.params) for _ in range(rows)]
        self.speed_limit = float(rig.speed_limit)

    def reset(self, rows=None) -> None:
        for i in range(len(self.laws)) if rows is None else rows:
            self.laws[int(i)].reset()

    def commands(self, observation: dict) -> np.ndarray:
        """Each row's law's command for its row of a batched observation, (rows, 2)."""
        out = np.empty((len(self.laws), 2))
        for i, law in enumerate(self.laws):
            out[i] = law.act({k: v[i] for k, v in observation.items()})
        return out

    def command(self, observation: dict) -> np.ndarray:
        """The one row's law's command for a single env's observation."""
        return self.laws[0].act(observation)

    def add(self, law_command: np.ndarray, action: np.ndarray) -> np.ndarray:
        return residual_command(law_command, action, self.spec.bound, self.speed_limit)


def residual_of(model_dir: Path) -> ResidualSpec | None:
    """The residual spec a trained model's folder records (its recipe's ``config.json``), None
    for a pure policy's; ValueError when the record is unreadable."""
    path = Path(model_dir) / "config.json"
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text()).get("residual")
        return None if doc is None else ResidualSpec.model_validate(doc)
    except (ValueError, AttributeError) as exc:
        raise ValueError(f"model: {path}: its residual section is unreadable ({exc})") from None


class ResidualConfig(LearnedConfig):
    models_dir: str = Field("results/models/ppo_residual", description="holds seed<N>/model.zip "
                            "and the recipe (config.json) that names the law")

    @model_validator(mode="after")
    def _names_its_law(self):
        if models_needed() and residual_of(self.model_dir) is None:
            raise ValueError(f"models_dir: {self.model_dir / 'config.json'} names no residual law "
                             "(a pure policy's model: use controller ppo)")
        return self


@register
class PPOResidualController(LearnedController):
    """PPO's correction on a classical law (the module's docstring): the law and the bound are the
    model folder's, the policy's action its deterministic one."""

    name = "ppo_residual"
    Config = ResidualConfig

    @classmethod
    def episode_inputs(cls, config: LearnedConfig) -> list[Path]:
        """The model, its normalisation and the recipe that names the law."""
        return sorted([*super().episode_inputs(config), config.model_dir / "config.json"])

    def _reset(self) -> None:
        super()._reset()
        if not hasattr(self, "law"):
            self.law = ResidualLaw(residual_of(self.config.model_dir), self.rig)
        self.law.reset()

    def _act(self, observation: dict) -> np.ndarray:
        import torch

        x = torch.from_numpy(self.features(observation).astype(np.float32))
        law = self.law.command(observation)
        with torch.no_grad():
            action = self.action(x)
        return self.law.add(law, action[0].numpy())
