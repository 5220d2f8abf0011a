"""The batched env as stable-baselines3 meets it: a ``VecEnv`` of the policy's features.

:class:`BatchedPolicyVecEnv` wraps one :class:`~pipealign.envs.vector_env.PipeAlignVectorEnv`
(same-step autoreset, as SB3 expects: the last observation in ``infos[i]
["terminal_observation"]``, ``"TimeLimit.truncated"`` on a horizon's end) and maps its
observations and actions as ``controllers.ppo_features.PolicyInterface`` does for one env, in
one pass over the rows: features (each sub-env with its own history of frames, and with
``period`` the control period) in, a fraction of the speed limit out. ``pipealign train`` uses
it with ``train.vec_env: batched`` (SB3's ``VecMonitor`` on top gives the episodes' returns).
:class:`ConcatVecEnv` puts several vec envs side by side as one (a training family's env of its
own config each: another camera rate, a heavier lunette).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from pipealign.controllers.ppo_features import FeatureHistory, batch_features, command_of_action
from pipealign.controllers.residual import ResidualLaw
from pipealign.envs.vector_env import PipeAlignVectorEnv


def batched_features(obs: dict, speed_limit: float) -> np.ndarray:
    """``policy_features`` of each sub-env's row of a batched observation, (N, N_FEATURES): one
    frame each."""
    return batch_features(obs, speed_limit)


class BatchedPolicyVecEnv(VecEnv):
    def __init__(self, venv: PipeAlignVectorEnv, history: int = 0, period: bool = False,
                 residual=None):
        if not venv.same_step:
            raise ValueError("autoreset_mode: SB3 needs the batched env built with 'same-step'")
        self.venv = venv
        self.speed_limit = float(venv.rig_model().speed_limit)
        self.memory = FeatureHistory(history, venv.num_envs, venv.dt if period else None)
        # A residual recipe's law (controllers/residual.py), one per sub-env, and its commands.
        self.residual = None if residual is None else ResidualLaw(residual, venv.rig_model(), venv.num_envs)
        self._law = np.zeros((venv.num_envs, 2))
        super().__init__(venv.num_envs,
                         spaces.Box(-np.inf, np.inf, (self.memory.size,), np.float32),
                         spaces.Box(-1.0, 1.0, (2,), np.float32))
        self._actions = np.zeros((venv.num_envs, 2))
        self._seed: int | None = None

    def reset(self):
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None  # seeded once, as SB3's own vec envs are
        self.memory.reset()
        if self.residual is not None:
            self.residual.reset()
            self._law = self.residual.commands(obs)
        return self.memory.push(batched_features(obs, self.speed_limit))

    def seed(self, seed: int | None = None):
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    @property
    def law_commands(self) -> np.ndarray:
        """A residual recipe's law's command on each row's current frame (mm/s, (N, 2)); zeros
        without a law."""
        return self._law

    def command_async(self, commands: np.ndarray) -> None:
        """Step with these speed commands (mm/s, one row per sub-env, clipped to the limit), not
        through the action's map: an imitation's rollout of whichever command it chose."""
        c = np.asarray(commands, np.float64).reshape(self.num_envs, 2)
        self._actions = np.clip(c, -self.speed_limit, self.speed_limit)

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, np.float64).reshape(self.num_envs, 2)
        self._actions = (command_of_action(a, self.speed_limit) if self.residual is None  # all rows at once
                         else self.residual.add(self._law, a))

    def step_wait(self):
        obs, rewards, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        infos = [{} for _ in range(self.num_envs)]
        if dones.any():  # the ended episodes' last frames, then their rows start afresh
            final = self.memory.push(batched_features(info["final_obs"], self.speed_limit)[dones], dones)
            self.memory.reset(dones)
        if self.residual is not None:  # a row just reset: its law starts afresh on the first frame
            self.residual.reset(np.flatnonzero(dones))
            self._law = self.residual.commands(obs)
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


class ConcatVecEnv(VecEnv):
    """Vec envs of the same spaces side by side as one: sub-env ``i`` of the whole is the
    ``i``-th across them in order; each steps its own rows (``step_async`` to all, then
    ``step_wait`` on each, so a subprocess vec env among them steps while the others do)."""

    def __init__(self, parts: list[VecEnv]):
        if not parts:
            raise ValueError("ConcatVecEnv: needs at least one vec env")
        first = parts[0]
        for p in parts[1:]:
            if p.observation_space != first.observation_space or p.action_space != first.action_space:
                raise ValueError("ConcatVecEnv: every part needs the same observation and action "
                                 f"spaces, got {p.observation_space} and {first.observation_space}")
        self.parts = parts
        self.bounds = np.cumsum([0] + [p.num_envs for p in parts])
        super().__init__(int(self.bounds[-1]), first.observation_space, first.action_space)

    def _split(self, rows) -> list[np.ndarray]:
        return [rows[a:b] for a, b in zip(self.bounds[:-1], self.bounds[1:], strict=True)]

    def reset(self):
        return np.concatenate([p.reset() for p in self.parts])

    def seed(self, seed: int | None = None):
        return sum((p.seed(None if seed is None else seed + int(a))
                    for p, a in zip(self.parts, self.bounds, strict=False)), [])

    def step_async(self, actions: np.ndarray) -> None:
        for p, a in zip(self.parts, self._split(np.asarray(actions)), strict=True):
            p.step_async(a)

    def step_wait(self):
        obs, rewards, dones, infos = zip(*(p.step_wait() for p in self.parts), strict=True)
        return (np.concatenate(obs), np.concatenate(rewards).astype(np.float32),
                np.concatenate(dones), sum(map(list, infos), []))

    def close(self) -> None:
        for p in self.parts:
            p.close()

    def _each(self, indices):
        """(part, its own indices) for the whole's ``indices``."""
        idx = np.asarray(self._get_indices(indices))
        for k, p in enumerate(self.parts):
            own = idx[(idx >= self.bounds[k]) & (idx < self.bounds[k + 1])] - self.bounds[k]
            if len(own):
                yield p, [int(i) for i in own]

    def get_attr(self, attr_name: str, indices=None) -> list:
        return sum((p.get_attr(attr_name, own) for p, own in self._each(indices)), [])

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        for p, own in self._each(indices):
            p.set_attr(attr_name, value, own)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        return sum((p.env_method(method_name, *method_args, indices=own, **method_kwargs)
                    for p, own in self._each(indices)), [])

    def env_is_wrapped(self, wrapper_class, indices=None) -> list:
        return sum((p.env_is_wrapped(wrapper_class, own) for p, own in self._each(indices)), [])

    def get_images(self):
        return sum((list(p.get_images()) for p in self.parts), [])
