"""Controllers that break the protocol, each in one way (tests/test_plugins.py)."""

import numpy as np


class ReturnsNaN:
    def reset(self):
        pass

    def act(self, observation):
        return np.array([np.nan, 0.0])


class RaisesInAct:
    def reset(self):
        pass

    def act(self, observation):
        raise RuntimeError("the law divided by zero")


class KeepsStateAcrossReset:
    """Its integral survives reset(): the second episode starts where the first ended."""

    def __init__(self):
        self.integral = np.zeros(2)

    def reset(self):
        pass

    def act(self, observation):
        e = -np.asarray(observation["centre_mm"], float)
        self.integral += 0.02 * e
        return np.clip(3.0 * e + 0.5 * self.integral, -100, 100)


class NoAct:
    def reset(self):
        pass


not_a_class = 3
