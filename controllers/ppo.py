"""Learned policies (stable-baselines3 PPO and SAC, sb3-contrib's RecurrentPPO) as controllers.

A policy sees the features of :mod:`.ppo_features`: the measured centre coarsely (``e / 100
mm``) and finely (``tanh(e / 2 mm)``, so that the last millimetre is as visible to the network as
the first hundred), the previous command as a fraction of the speed limit, the frame's validity
and the measurement's age, and, when it was trained with a history, the same for the last ``k``
frames (``k`` is read from the model's input size). Its action ``a`` in ``[-1, 1]^2`` maps to
``u = a |a| u_max`` (:func:`command_of_action`): full speed at the ends, and a fine lever near
zero (``a = 0.1`` is 1 mm/s), where holding the last tenth of a millimetre needs it and where
exploration noise would otherwise shake the pipe. :class:`PolicyInterface` applies the same
mapping to the environment during training, so the trained policy and its controller agree by
construction. At evaluation the action is the policy's deterministic one (its mean; SAC's
squashed mean); a recurrent policy carries its LSTM state from step to step, cleared by
``reset()``.

PPO's and SAC's networks (``ppo_policy``, ``sac_policy``) are odd in the offset and command
features, as the rig is symmetric, so the policy rests exactly on the axis. A model directory
holds ``model.zip`` and ``vecnormalize.pkl`` (the normalisation statistics: of the reward only
for the symmetric networks, and of the observation too for a plain one, applied here, frozen);
``training_seed`` picks ``<models_dir>/seed<N>``.
"""

from __future__ import annotations

import pickle
from functools import lru_cache
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field, model_validator

from .base import Controller, ControllerConfig, register
from .ppo_features import FeatureHistory, PolicyInterface, command_of_action, history_of, policy_features

__all__ = ["LearnedConfig", "LearnedController", "PPOController", "PolicyInterface",
           "RecurrentPPOController", "SACController", "check_model_dir", "command_of_action",
           "load_policy", "policy_features"]

_REPO = Path(__file__).resolve().parents[1]
TRAIN_HINT = {"ppo": "configs/ppo.yaml", "sac": "configs/sac_suite.yaml",
              "recurrent_ppo": "configs/recurrent_ppo_suite.yaml"}


def resolve_model_dir(path: str) -> Path:
    """A model directory as given, else relative to the repository (configs name it so)."""
    p = Path(path)
    return p if p.is_absolute() or p.exists() else _REPO / p


def check_model_dir(path: Path, algorithm: str = "ppo") -> None:
    """ValueError naming what is missing or unreadable in a model directory."""
    for name in ("model.zip", "vecnormalize.pkl"):
        if not (path / name).is_file():
            raise ValueError(f"model: {path / name} not found (train one with `pipealign train "
                             f"{TRAIN_HINT[algorithm]}`, or point models_dir at a trained run)")


def algorithm_class(name: str):
    """The SB3 (or sb3-contrib) class of a learned algorithm's name."""
    if name == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    import stable_baselines3

    from . import ppo_policy, sac_policy  # noqa: F401 - the network classes the models name

    return {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC}[name]


@lru_cache(maxsize=16)
def load_policy(model_dir: Path, algorithm: str = "ppo"):
    """(SB3 model, observation normaliser or None) of a model directory (cached: a benchmark
    builds a controller per episode, and loading costs more than an episode's inference)."""
    check_model_dir(model_dir, algorithm)
    try:
        model = algorithm_class(algorithm).load(model_dir / "model.zip", device="cpu")
        with open(model_dir / "vecnormalize.pkl", "rb") as f:
            norm = pickle.load(f)
    except Exception as exc:  # a truncated or foreign file: say which
        raise ValueError(f"model: cannot load {model_dir} as {algorithm}: {exc}") from exc
    shape = model.observation_space.shape
    if len(shape) != 1 or model.action_space.shape != (2,):
        raise ValueError(f"model: {model_dir} was trained for observations {shape} and actions "
                         f"{model.action_space.shape}, not (8 (k + 1),) and (2,)")
    try:
        history_of(shape[0])
    except ValueError as exc:
        raise ValueError(f"model: {model_dir}: {exc}") from None
    if not norm.norm_obs:
        return model, None
    rms = norm.obs_rms
    mean, scale = rms.mean.astype(np.float64), np.sqrt(rms.var.astype(np.float64) + norm.epsilon)
    return model, lambda x: np.clip((x - mean) / scale, -norm.clip_obs, norm.clip_obs)


class LearnedConfig(ControllerConfig):
    algorithm: ClassVar[str] = "ppo"  # which SB3 class loads the model
    models_dir: str = Field("results/models/ppo", description="holds seed<N>/model.zip")
    training_seed: int = Field(0, ge=0)

    @model_validator(mode="after")
    def _model_exists(self):
        check_model_dir(self.model_dir, self.algorithm)
        return self

    @property
    def model_dir(self) -> Path:
        return resolve_model_dir(self.models_dir) / f"seed{self.training_seed}"


class LearnedController(Controller):
    """A trained policy of ``Config.algorithm``; subclasses name the algorithm."""

    Config = LearnedConfig

    @classmethod
    def models_dir_of(cls, config: dict | None) -> str:
        """The model folder an entry's ``config`` names (without validating it), else the default."""
        return (config or {}).get("models_dir") or cls.Config.model_fields["models_dir"].default

    @classmethod
    def seed_folders(cls, config: dict | None, training_seeds: list[int]) -> dict[int, Path]:
        """Each training seed's model folder of an entry (``training_seeds``, else its config's)."""
        root = resolve_model_dir(cls.models_dir_of(config))
        seeds = training_seeds or [(config or {}).get("training_seed", 0)]
        return {s: root / f"seed{s}" for s in seeds}

    def _reset(self) -> None:
        if not hasattr(self, "model"):
            import torch

            torch.set_num_threads(1)  # a small MLP: threads cost more than they give
            self.model, self.normalise = load_policy(self.config.model_dir, self.Config.algorithm)
            self.memory = FeatureHistory(history_of(self.model.observation_space.shape[0]))
        self.memory.reset()

    def features(self, observation: dict) -> np.ndarray:
        x = self.memory.push(policy_features(observation, self.rig.speed_limit))
        return x if self.normalise is None else self.normalise(x)

    def _act(self, observation: dict) -> np.ndarray:
        import torch

        x = torch.from_numpy(self.features(observation).astype(np.float32))
        with torch.no_grad():
            action = self.action(x)
        return command_of_action(action[0].numpy(), self.rig.speed_limit)

    def action(self, x):
        from .ppo_policy import deterministic_action

        return deterministic_action(self.model.policy, x)


class PPOConfig(LearnedConfig):
    pass


@register
class PPOController(LearnedController):
    name = "ppo"
    Config = PPOConfig


class SACConfig(LearnedConfig):
    models_dir: str = Field("results/models/sac_suite", description="holds seed<N>/model.zip")
    algorithm: ClassVar[str] = "sac"


@register
class SACController(LearnedController):
    name = "sac"
    Config = SACConfig

    def action(self, x):
        return self.model.policy.actor(x, deterministic=True)  # tanh of the mean


class RecurrentPPOConfig(LearnedConfig):
    models_dir: str = Field("results/models/recurrent_ppo_suite",
                            description="holds seed<N>/model.zip")
    algorithm: ClassVar[str] = "recurrent_ppo"


@register
class RecurrentPPOController(LearnedController):
    """sb3-contrib's RecurrentPPO: an LSTM policy, its state carried across steps."""

    name = "recurrent_ppo"
    Config = RecurrentPPOConfig

    def _reset(self) -> None:
        super()._reset()
        self.state, self.start = None, np.ones((1,), bool)

    def _act(self, observation: dict) -> np.ndarray:
        action, self.state = self.model.predict(self.features(observation), state=self.state,
                                                episode_start=self.start, deterministic=True)
        self.start = np.zeros((1,), bool)
        return command_of_action(np.asarray(action)[0], self.rig.speed_limit)
