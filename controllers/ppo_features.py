"""What the PPO policy sees and commands: its features of a ``PipeAlign-v0`` observation, the
action's map to a speed command, the symmetry the network respects (``MIRROR``), and the
wrapper that gives the env this interface for training."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

N_FEATURES = 8
COARSE_MM, FINE_MM, AGE_STEPS = 100.0, 2.0, 20.0
#: The point reflection through the camera's axis, on the features: offset and command flip.
MIRROR = (-1.0,) * 6 + (1.0, 1.0)


def policy_features(observation: dict, speed_limit: float) -> np.ndarray:
    """The policy's input (float32, N_FEATURES) from a ``PipeAlign-v0`` observation."""
    e = np.asarray(observation["centre_mm"], np.float64)
    u = np.asarray(observation["previous_command"], np.float64) / speed_limit
    valid = float(observation["valid"][0])
    age = min(float(observation["age_steps"][0]), AGE_STEPS) / AGE_STEPS
    return np.array([*(e / COARSE_MM), *np.tanh(e / FINE_MM), *u, valid, age], np.float32)


def command_of_action(action: np.ndarray, speed_limit: float) -> np.ndarray:
    """Speed command (mm/s) of a policy action in [-1, 1]^2: signed square, times the limit."""
    a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
    return a * np.abs(a) * speed_limit


class PolicyInterface(gym.Wrapper):
    """``PipeAlign-v0`` as the policy meets it: features in, a fraction of the speed limit out."""

    def __init__(self, env: gym.Env, speed_limit: float):
        super().__init__(env)
        self.speed_limit = float(speed_limit)
        self.observation_space = spaces.Box(-np.inf, np.inf, (N_FEATURES,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return policy_features(obs, self.speed_limit), info

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(command_of_action(action, self.speed_limit))
        return policy_features(obs, self.speed_limit), reward, term, trunc, info
