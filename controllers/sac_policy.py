"""The SAC baseline's networks: an actor odd in the pipe's offset (torch, SB3), as PPO's is.

SAC's actor is a squashed Gaussian: the action is ``tanh`` of a sample around a mean. Here the
mean is ``W (h(f) - h(M f))`` with ``M`` the point reflection on every stacked frame
(``ppo_features.mirror``) and no bias, so it is odd, and ``tanh`` keeps it odd; the log standard
deviation is read from ``h(f) + h(M f)``, even, so exploration is the same on both sides. At the
goal at rest the deterministic action is exactly zero (``ppo_policy``'s docstring says why a
bias would be a steady-state error). The critics are SB3's plain ones.

The command of SAC's action ``y = tanh(m)`` (its ``squashing``, recorded in the model's
``policy_kwargs``, so each model keeps its own):

* ``signed-square`` (the models trained before the choice existed, and the default): the
  policy interface's signed square, ``u = y |y| u_max``; the limit is reached only as ``m``
  grows without bound, which SAC's entropy term resists (the committed models command about
  93 % of the limit far from the axis);
* ``tanh``: plain ``tanh`` scaled to a box a ninth wider than the limit and clipped there,
  ``u = clip(y / TANH_REACH, -1, 1) u_max``: the limit from ``y = 0.9`` (``m = 1.47``) on,
  odd as before.

Both go through the interface's signed square (:func:`interface_action` gives the action whose
signed square is the command), so training (:class:`SquashedActions`) and the controller map an
action alike by construction.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnvWrapper
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor, SACPolicy

from .ppo_features import mirror

#: SAC's squashings (the module's docstring); the first is the committed models'.
SQUASHINGS = ("signed-square", "tanh")
#: ``tanh``'s reach: the action at which the command reaches the limit. Fixed: a model records
#: only its squashing's name, so another reach would be another name.
TANH_REACH = 0.9


def interface_action(action, squashing: str) -> np.ndarray:
    """The action in [-1, 1] whose signed square (``ppo_features.command_of_action``) is the
    command of SAC's action ``action`` under ``squashing``."""
    a = np.asarray(action, np.float64)
    if squashing == "signed-square":
        return a
    if squashing != "tanh":
        raise ValueError(f"squashing: one of {', '.join(SQUASHINGS)}, got {squashing!r}")
    fraction = np.clip(a / TANH_REACH, -1.0, 1.0)
    return np.sign(fraction) * np.sqrt(np.abs(fraction))


class SquashedActions(VecEnvWrapper):
    """The policy interface's vec env as SAC with ``squashing`` meets it: each action mapped by
    :func:`interface_action` before the interface's signed square."""

    def __init__(self, venv, squashing: str):
        interface_action(0.0, squashing)  # an unknown name fails here, before training
        super().__init__(venv)
        self.squashing = squashing

    def step_async(self, actions) -> None:
        self.venv.step_async(interface_action(actions, self.squashing).astype(np.float32))

    def step_wait(self):
        return self.venv.step_wait()

    def reset(self):
        return self.venv.reset()


class OddActor(Actor):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.use_sde:
            raise ValueError("sac: use_sde is not supported by the symmetric actor")
        self.register_buffer("mirror", torch.tensor(mirror(self.features_dim), dtype=torch.float32))
        with torch.no_grad():
            self.mu.bias.zero_()
        self.mu.bias.requires_grad_(False)  # a bias would break the symmetry

    def get_action_dist_params(self, obs):
        features = self.extract_features(obs, self.features_extractor)
        h, h_mirrored = self.latent_pi(features), self.latent_pi(features * self.mirror)
        log_std = torch.clamp(self.log_std(h + h_mirrored), LOG_STD_MIN, LOG_STD_MAX)
        return self.mu(h - h_mirrored), log_std, {}


class SymmetricSACPolicy(SACPolicy):
    """SB3's SAC policy with :class:`OddActor`; ``squashing`` (the module's docstring) is kept
    with it (SB3 saves the policy's keyword arguments in ``model.zip``)."""

    def __init__(self, *args, squashing: str = "signed-square", **kwargs):
        interface_action(0.0, squashing)
        self.squashing = squashing
        super().__init__(*args, **kwargs)

    def _get_constructor_parameters(self) -> dict:
        return {**super()._get_constructor_parameters(), "squashing": self.squashing}

    def make_actor(self, features_extractor=None) -> OddActor:
        kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return OddActor(**kwargs).to(self.device)
