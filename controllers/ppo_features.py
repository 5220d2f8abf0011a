"""What a learned policy sees and commands: its features of a ``PipeAlign-v0`` observation, with
an optional history of earlier frames, the action's map to a speed command, the symmetry the
networks respect (``mirror``), and the wrapper that gives the env this interface for training.

History: a delayed MDP is Markov again when the state carries the commands still in flight
(Katsikopoulos & Engelbrecht, IEEE TAC 2003), so the features can stack the last ``history``
frames behind the current one (rl-baselines3-zoo's ``HistoryWrapper`` does the same), zeros
before the episode's first frame. The earlier frames are scaled by ``1 / sqrt(history)``, so the
input's norm stays that of about two frames whatever ``k``: unscaled, a tanh network's first
layer saturated and PPO learned far slower (held-out return after 250k steps -1464 against
-1115 scaled, the memoryless policy about -900). ``history: 0`` is the memoryless policy: the
frame alone.

Control period (opt-in, a recipe's ``period_feature``): one more input after the stacked
frames, the control period over ``PERIOD_SCALE_S`` (0.2 at the nominal 20 ms, 0.8 at 80 ms), so
one policy can serve cameras of several rates; the age and the history count steps, and a step
is that long. A policy with it has ``8 (k + 1) + 1`` inputs, one without ``8 (k + 1)``: the
input size says which (:func:`has_period`), and models trained before it are unchanged.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

N_FEATURES = 8  # one frame's features
COARSE_MM, FINE_MM, AGE_STEPS = 100.0, 2.0, 20.0
PERIOD_SCALE_S = 0.1  # the control period's input: dt / this
#: The point reflection through the camera's axis, on one frame: offset and command flip.
MIRROR = (-1.0,) * 6 + (1.0, 1.0)


def policy_features(observation: dict, speed_limit: float) -> np.ndarray:
    """One frame's features (float32, N_FEATURES) of a ``PipeAlign-v0`` observation."""
    e = np.asarray(observation["centre_mm"], np.float64)
    u = np.asarray(observation["previous_command"], np.float64) / speed_limit
    valid = float(observation["valid"][0])
    age = min(float(observation["age_steps"][0]), AGE_STEPS) / AGE_STEPS
    return np.array([*(e / COARSE_MM), *np.tanh(e / FINE_MM), *u, valid, age], np.float32)


def batch_features(observation: dict, speed_limit: float) -> np.ndarray:
    """:func:`policy_features` of each row of a batched observation (the arrays' first axis),
    (rows, N_FEATURES), the same numbers row by row, in one pass."""
    e = np.asarray(observation["centre_mm"], np.float64)
    u = np.asarray(observation["previous_command"], np.float64) / speed_limit
    valid = np.asarray(observation["valid"], np.float64)[:, :1]
    age = np.minimum(np.asarray(observation["age_steps"], np.float64)[:, :1], AGE_STEPS) / AGE_STEPS
    return np.concatenate([e / COARSE_MM, np.tanh(e / FINE_MM), u, valid, age], axis=1).astype(np.float32)


def n_features(history: int, period: bool = False) -> int:
    """The policy's input size with ``history`` earlier frames (and the control period)."""
    return N_FEATURES * (history + 1) + int(period)


def has_period(n: int) -> bool:
    """Whether a policy of ``n`` inputs takes the control period (one input after its frames)."""
    return n % N_FEATURES == 1 and n > N_FEATURES


def history_of(n: int) -> int:
    """The history a policy with ``n`` inputs was trained with (ValueError if none fits)."""
    frames = n - int(has_period(n))
    if frames < N_FEATURES or frames % N_FEATURES:
        raise ValueError(f"a policy of {n} inputs: not a whole number of {N_FEATURES}-feature "
                         "frames (and at most the control period)")
    return frames // N_FEATURES - 1


def mirror(n: int) -> tuple[float, ...]:
    """``MIRROR`` on each of the stacked frames; the control period, if any, is not flipped."""
    return MIRROR * (history_of(n) + 1) + (1.0,) * int(has_period(n))


class FeatureHistory:
    """The current frame's features and the last ``history`` frames' behind them, for ``rows``
    environments at once (a batched env's sub-envs; 1 for a single env or a controller); with
    ``period_s``, the control period's input after them."""

    def __init__(self, history: int, rows: int = 1, period_s: float | None = None):
        if history < 0:
            raise ValueError(f"history: at least 0, got {history}")
        if period_s is not None and not period_s > 0:
            raise ValueError(f"period_s: a control period is positive, got {period_s}")
        self.history = history
        self.frames = np.zeros((rows, history + 1, N_FEATURES), np.float32)
        self.period = None if period_s is None else np.float32(period_s / PERIOD_SCALE_S)

    @classmethod
    def for_inputs(cls, n: int, period_s: float, rows: int = 1) -> FeatureHistory:
        """The history a policy of ``n`` inputs reads (:func:`history_of`), its control period
        ``period_s`` as its last input if it takes one (:func:`has_period`)."""
        return cls(history_of(n), rows, period_s if has_period(n) else None)

    @property
    def size(self) -> int:
        return n_features(self.history, self.period is not None)

    def reset(self, rows=slice(None)) -> None:
        """Forget ``rows``' earlier frames (a new episode)."""
        self.frames[rows] = 0.0

    def push(self, features: np.ndarray, rows=slice(None)) -> np.ndarray:
        """Add each row's newest frame; the stacked features (newest first, the earlier frames
        scaled by ``1 / sqrt(history)``), (rows, n_features)."""
        f = self.frames[rows]
        f[:, 1:] = f[:, :-1].copy()
        f[:, 0] = features
        self.frames[rows] = f
        out = f.copy()
        if self.history:
            out[:, 1:] *= np.float32(1.0 / np.sqrt(self.history))
        out = out.reshape(len(f), -1)
        if self.period is not None:
            out = np.concatenate([out, np.full((len(f), 1), self.period, np.float32)], axis=1)
        return out


def command_of_action(action: np.ndarray, speed_limit: float) -> np.ndarray:
    """Speed command (mm/s) of a policy action in [-1, 1]^2: signed square, times the limit."""
    a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
    return a * np.abs(a) * speed_limit


class PolicyInterface(gym.Wrapper):
    """``PipeAlign-v0`` as the policy meets it: features (with ``history`` earlier frames, and
    with ``period_s`` the control period) in, a fraction of the speed limit out; with
    ``residual`` (a ``residual.ResidualLaw``), the action a correction on its law's command."""

    def __init__(self, env: gym.Env, speed_limit: float, history: int = 0,
                 period_s: float | None = None, residual=None):
        super().__init__(env)
        self.speed_limit = float(speed_limit)
        self.memory = FeatureHistory(history, period_s=period_s)
        self.residual, self._law = residual, None
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.memory.size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def _features(self, obs: dict) -> np.ndarray:
        if self.residual is not None:  # the law's command for this observation, as it would act
            self._law = self.residual.command(obs)
        return self.memory.push(policy_features(obs, self.speed_limit))[0]

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.memory.reset()
        if self.residual is not None:
            self.residual.reset()
        return self._features(obs), info

    def step(self, action):
        command = (command_of_action(action, self.speed_limit) if self.residual is None
                   else self.residual.add(self._law, action))
        obs, reward, term, trunc, info = self.env.step(command)
        return self._features(obs), reward, term, trunc, info
