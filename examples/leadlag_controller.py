"""A lead-lag position law in one file, entered without touching pipealign.

    pipealign check examples/leadlag_controller.py:LeadLag
    pipealign evaluate examples/leadlag_controller.py:LeadLag --suite configs/suite.yaml --out runs/leadlag

A plain class: pipealign adapts anything with ``reset()`` and ``act(observation)``. Per axis,
``u = k (e + (a - b) x)`` with ``x' = -b x + e``: ``k (s + a) / (s + b)``, a lag with its zero
``a`` above its pole ``b`` (more gain at low frequency, for the final approach), ``e`` the
measured centre's error in mm, ``u`` the speed command in mm/s.
"""

import numpy as np
from pydantic import Field

from pipealign.controllers import ControllerConfig


class LeadLagConfig(ControllerConfig):
    k: float = Field(5.0, gt=0, description="gain, mm/s per mm")
    zero: float = Field(3.0, gt=0, description="rad/s")
    pole: float = Field(1.0, gt=0, description="rad/s")

    @classmethod
    def suggest(cls, trial):  # the search space of pipealign tune
        return cls(k=trial.suggest_float("k", 1.0, 10.0), zero=trial.suggest_float("zero", 0.5, 10.0),
                   pole=trial.suggest_float("pole", 0.1, 10.0))


class LeadLag:
    name = "leadlag"
    Config = LeadLagConfig

    def __init__(self, rig, config):
        self.dt, self.limit, self.c = rig.dt_s, rig.speed_limit, config

    def reset(self):
        self.x = np.zeros(2)  # the filter's state: all of it is cleared here

    def act(self, observation):
        if not observation["valid"][0]:
            return np.zeros(2)  # no measurement this frame: stop rather than guess
        e = -np.asarray(observation["centre_mm"], float)
        u = self.c.k * (e + (self.c.zero - self.c.pole) * self.x)
        self.x += self.dt * (-self.c.pole * self.x + e)
        return np.clip(u, -self.limit, self.limit)
