"""The PPO baseline's network: an actor that is odd in the pipe's offset (torch, SB3).

The rig is symmetric under the point reflection through the camera's axis: a pipe off by ``e``
moving at ``u`` is the mirror image of one off by ``-e`` moving at ``-u``. The actor is built to
respect that: its mean action is ``W (h(f) - h(M f))`` with ``M`` flipping the signs of the
offset and command features of every stacked frame (``controllers.ppo_features.mirror``) and no
output bias, so it is an odd function of them and exactly zero at the goal at rest. A plain MLP
learns an almost odd function with a small bias, and a bias is a steady-state error: the policy
comes to rest where its output crosses zero, tenths of a millimetre off the axis. The critic is a plain MLP.

Observations reach the network unnormalised (the features are already of unit scale, and a
running mean would break the symmetry); ``VecNormalize`` normalises the reward only.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from torch import nn

from .ppo_features import mirror


def _mlp(n_in: int, arch: list[int], activation) -> nn.Sequential:
    layers, d = [], n_in
    for width in arch:
        layers += [nn.Linear(d, width), activation()]
        d = width
    return nn.Sequential(*layers)


def _forward(layers: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """The layers' own forwards in turn: what calling ``layers`` computes, without nn.Module's
    call machinery (half of a 64-unit MLP's time at batch 1)."""
    for layer in layers:
        x = layer.forward(x)
    return x


class OddActorExtractor(nn.Module):
    """Latent features: the actor's odd under ``MIRROR``, the critic's unconstrained."""

    def __init__(self, feature_dim: int, arch: list[int], activation):
        super().__init__()
        self.policy_net = _mlp(feature_dim, arch, activation)
        self.value_net = _mlp(feature_dim, arch, activation)
        self.latent_dim_pi = self.latent_dim_vf = arch[-1] if arch else feature_dim
        self.register_buffer("mirror", torch.tensor(mirror(feature_dim), dtype=torch.float32))

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return _forward(self.policy_net, features) - _forward(self.policy_net, features * self.mirror)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.value_net(features)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)


class SymmetricPolicy(ActorCriticPolicy):
    """SB3's actor-critic with :class:`OddActorExtractor` and a bias-free action layer."""

    def _build_mlp_extractor(self) -> None:
        arch = self.net_arch if isinstance(self.net_arch, list) else self.net_arch["pi"]
        self.mlp_extractor = OddActorExtractor(self.features_dim, list(arch), self.activation_fn)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        with torch.no_grad():
            self.action_net.bias.zero_()
        self.action_net.bias.requires_grad_(False)  # a bias would break the symmetry

    def set_training_mode(self, mode: bool) -> None:
        # predict() calls this every step, and walking the modules costs more than the network
        # (the networks have no dropout or batch norm: the mode changes no number anyway).
        if self.training != mode:
            super().set_training_mode(mode)

    def _predict(self, observation: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """predict()'s action; the deterministic one (SB3's evaluations, the controller) is the
        Gaussian's mean straight from the actor: the very tensor SB3 returns, without building
        the distribution (half the time)."""
        if deterministic and type(self.action_dist) is DiagGaussianDistribution:  # not squashed
            features = BasePolicy.extract_features(self, observation, self.pi_features_extractor)
            return self.action_net.forward(self.mlp_extractor.forward_actor(features))
        return super()._predict(observation, deterministic)


def deterministic_action(policy: ActorCriticPolicy, observation: torch.Tensor) -> torch.Tensor:
    """The policy's deterministic action for a batch of observations, without predict()'s
    conversions and checks (the controller's path; a :class:`SymmetricPolicy` takes its fast one)."""
    with torch.no_grad():
        return policy._predict(observation, deterministic=True)
