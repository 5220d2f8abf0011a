"""A PPO policy (stable-baselines3) as a controller, and the interface it was trained through.

The policy sees a small feature vector made from the observation (:func:`policy_features`):
the measured centre coarsely (``e / 100 mm``) and finely (``tanh(e / 2 mm)``, so that the last
millimetre is as visible to the network as the first hundred), the previous command as a
fraction of the speed limit, the frame's validity and the measurement's age. Its action ``a`` in
``[-1, 1]^2`` maps to ``u = a |a| u_max`` (:func:`command_of_action`): full speed at the ends,
and a fine lever near zero (``a = 0.1`` is 1 mm/s), where holding the last tenth of a
millimetre needs it and where exploration noise would otherwise shake the pipe.
:class:`PolicyInterface` applies the same mapping to the environment during training, so the
trained policy and this controller agree by construction. At evaluation the action is the
policy's mean (deterministic).

The network (``ppo_policy.SymmetricPolicy``) is odd in the offset and command features, as the
rig is symmetric, so the policy rests exactly on the axis. A model directory holds
``model.zip`` (SB3 PPO) and ``vecnormalize.pkl`` (the normalisation statistics: of the reward
only for this network, and of the observation too for a plain one, applied here, frozen);
``training_seed`` picks ``<models_dir>/seed<N>``.
"""

from __future__ import annotations

import pickle
from functools import lru_cache
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from .base import Controller, ControllerConfig, register
from .ppo_features import N_FEATURES, PolicyInterface, command_of_action, policy_features

__all__ = ["PPOConfig", "PPOController", "PolicyInterface", "check_model_dir", "command_of_action",
           "load_policy", "policy_features"]

_REPO = Path(__file__).resolve().parents[1]


def resolve_model_dir(path: str) -> Path:
    """A model directory as given, else relative to the repository (configs name it so)."""
    p = Path(path)
    return p if p.is_absolute() or p.exists() else _REPO / p


def check_model_dir(path: Path) -> None:
    """ValueError naming what is missing or unreadable in a model directory."""
    for name in ("model.zip", "vecnormalize.pkl"):
        if not (path / name).is_file():
            raise ValueError(f"model: {path / name} not found (train one with `pipealign train "
                             f"configs/ppo.yaml`, or point models_dir at a trained run)")


class PPOConfig(ControllerConfig):
    models_dir: str = Field("results/models/ppo", description="holds seed<N>/model.zip")
    training_seed: int = Field(0, ge=0)

    @model_validator(mode="after")
    def _model_exists(self):
        check_model_dir(self.model_dir)
        return self

    @property
    def model_dir(self) -> Path:
        return resolve_model_dir(self.models_dir) / f"seed{self.training_seed}"


@lru_cache(maxsize=8)
def load_policy(model_dir: Path):
    """(SB3 PPO model, observation normaliser or None) of a model directory (cached: a benchmark
    builds a controller per episode, and loading costs more than an episode's inference)."""
    from stable_baselines3 import PPO

    from . import ppo_policy  # noqa: F401 - the network class the model names

    check_model_dir(model_dir)
    try:
        model = PPO.load(model_dir / "model.zip", device="cpu")
        with open(model_dir / "vecnormalize.pkl", "rb") as f:
            norm = pickle.load(f)
    except Exception as exc:  # a truncated or foreign file: say which
        raise ValueError(f"model: cannot load {model_dir}: {exc}") from exc
    if model.observation_space.shape != (N_FEATURES,) or model.action_space.shape != (2,):
        raise ValueError(f"model: {model_dir} was trained for observations "
                         f"{model.observation_space.shape} and actions {model.action_space.shape}, "
                         f"not ({N_FEATURES},) and (2,)")
    if not norm.norm_obs:
        return model, None
    rms = norm.obs_rms
    mean, scale = rms.mean.astype(np.float64), np.sqrt(rms.var.astype(np.float64) + norm.epsilon)
    return model, lambda x: np.clip((x - mean) / scale, -norm.clip_obs, norm.clip_obs)


@register
class PPOController(Controller):
    name = "ppo"
    Config = PPOConfig

    def _reset(self) -> None:
        if not hasattr(self, "model"):
            import torch

            torch.set_num_threads(1)  # a 64-unit MLP: threads cost more than they give
            self.model, self.normalise = load_policy(self.config.model_dir)

    def _act(self, observation: dict) -> np.ndarray:
        x = policy_features(observation, self.rig.speed_limit)
        if self.normalise is not None:
            x = self.normalise(x)
        import torch

        from .ppo_policy import deterministic_action

        action = deterministic_action(self.model.policy, torch.from_numpy(x[None].astype(np.float32)))
        return command_of_action(action[0].numpy(), self.rig.speed_limit)

