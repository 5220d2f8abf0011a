"""The batched env as stable-baselines3 meets it: a ``VecEnv`` of the policy's features.

:class:`BatchedPolicyVecEnv` wraps one :class:`~pipealign.envs.vector_env.PipeAlignVectorEnv`
(same-step autoreset, as SB3 expects: the last observation in ``infos[i]
["terminal_observation"]``, ``"TimeLimit.truncated"`` on a horizon's end) and maps its
observations and actions as ``controllers.ppo_features.PolicyInterface`` does for one env, row
by row: features (each sub-env with its own history of frames) in, a fraction of the speed
limit out. ``pipealign train`` uses it with ``train.vec_env: batched`` (SB3's ``VecMonitor`` on
top gives the episodes' returns).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from pipealign.controllers.ppo_features import (
    FeatureHistory,
    command_of_action,
    n_features,
    policy_features,
)
from pipealign.envs.vector_env import PipeAlignVectorEnv


def batched_features(obs: dict, speed_limit: float) -> np.ndarray:
    """``policy_features`` of each sub-env's row of a batched observation, (N, N_FEATURES): one
    frame each."""
    n = obs["centre_mm"].shape[0]
    return np.stack([policy_features({k: v[i] for k, v in obs.items()}, speed_limit)
                     for i in range(n)])


class BatchedPolicyVecEnv(VecEnv):
    def __init__(self, venv: PipeAlignVectorEnv, history: int = 0):
        if not venv.same_step:
            raise ValueError("autoreset_mode: SB3 needs the batched env built with 'same-step'")
        self.venv = venv
        self.speed_limit = float(venv.rig_model().speed_limit)
        super().__init__(venv.num_envs,
                         spaces.Box(-np.inf, np.inf, (n_features(history),), np.float32),
                         spaces.Box(-1.0, 1.0, (2,), np.float32))
        self._actions = np.zeros((venv.num_envs, 2))
        self._seed: int | None = None
        self.memory = FeatureHistory(history, venv.num_envs)

    def reset(self):
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None  # seeded once, as SB3's own vec envs are
        self.memory.reset()
        return self.memory.push(batched_features(obs, self.speed_limit))

    def seed(self, seed: int | None = None):
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, np.float64).reshape(self.num_envs, 2)
        self._actions = np.stack([command_of_action(row, self.speed_limit) for row in a])

    def step_wait(self):
        obs, rewards, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        infos = [{} for _ in range(self.num_envs)]
        if dones.any():  # the ended episodes' last frames, then their rows start afresh
            final = self.memory.push(batched_features(info["final_obs"], self.speed_limit)[dones], dones)
            self.memory.reset(dones)
        # A row just reset pushes its new episode's first frame onto zeros; the others, their next.
        features = self.memory.push(batched_features(obs, self.speed_limit))
        if dones.any():
            for j, i in enumerate(np.flatnonzero(dones)):
                infos[i]["terminal_observation"] = final[j]
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                infos[i]["failure"] = info["failure"][i]
        return features, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list:
        return [False] * len(self._get_indices(indices))

    def get_images(self):
        return [self.venv.render()] + [None] * (self.num_envs - 1)
