"""The SAC baseline's networks: an actor odd in the pipe's offset (torch, SB3), as PPO's is.

SAC's actor is a squashed Gaussian: the action is ``tanh`` of a sample around a mean. Here the
mean is ``W (h(f) - h(M f))`` with ``M`` the point reflection on every stacked frame
(``ppo_features.mirror``) and no bias, so it is odd, and ``tanh`` keeps it odd; the log standard
deviation is read from ``h(f) + h(M f)``, even, so exploration is the same on both sides. At the
goal at rest the deterministic action is exactly zero (``ppo_policy``'s docstring says why a
bias would be a steady-state error). The critics are SB3's plain ones.
"""

from __future__ import annotations

import torch
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor, SACPolicy

from .ppo_features import mirror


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
    """SB3's SAC policy with :class:`OddActor`."""

    def make_actor(self, features_extractor=None) -> OddActor:
        kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return OddActor(**kwargs).to(self.device)
