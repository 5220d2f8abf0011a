"""LQR on the lunette's nominal model, with a steady-state Kalman observer per axis.

Per axis the state is ``[p, v, d]``: the measured centre, the axis's speed (the first-order
speed loop, time constant ``tau``) and the support's drift ``d`` (mm/s), which the observer
estimates and the command cancels, so a drifting support leaves no steady error. The frame arrives one or more
periods late (``rig.measurement_delay_steps``): the observer corrects the state it predicted
for the frame's time and replays the commands since. A subclass of ``Controller``: the typed
base class's path; ``reset`` clears everything an episode leaves.
"""

from collections import deque

import numpy as np
from pydantic import Field
from scipy.linalg import solve_discrete_are

from pipealign.controllers import Controller, ControllerConfig


class LQRConfig(ControllerConfig):
    q_position: float = Field(1.0, gt=0, description="weight on the centre's error, per mm^2")
    r_command: float = Field(1e-4, gt=0, description="weight on the command, per (mm/s)^2")
    measurement_noise_mm: float = Field(0.2, gt=0)
    drift_noise_mm_s: float = Field(0.5, gt=0, description="the drift's random walk, per step")

    @classmethod
    def suggest(cls, trial):
        return cls(r_command=trial.suggest_float("r_command", 1e-6, 1e-2, log=True),
                   drift_noise_mm_s=trial.suggest_float("drift_noise_mm_s", 0.05, 5.0, log=True))


class LQR(Controller):
    name = "lqr"
    Config = LQRConfig

    def __init__(self, rig, config=None):
        dt, tau = rig.dt_s, max(rig.lunette.tau_s, 1e-3)
        a = np.exp(-dt / tau)
        self.A = np.array([[1.0, tau * (1 - a), dt], [0.0, a, 0.0], [0.0, 0.0, 1.0]])
        self.B = np.array([[dt - tau * (1 - a)], [1 - a], [0.0]])
        self.C = np.array([[1.0, 0.0, 0.0]])
        super().__init__(rig, config)
        c = self.config
        Ac, Bc = self.A[:2, :2], self.B[:2]
        P = solve_discrete_are(Ac, Bc, np.diag([c.q_position, 1e-6]), np.array([[c.r_command]]))
        self.K = np.linalg.solve(c.r_command + Bc.T @ P @ Bc, Bc.T @ P @ Ac)  # (1, 2)
        Q = np.diag([1e-2, 1.0, c.drift_noise_mm_s ** 2])
        S = solve_discrete_are(self.A.T, self.C.T, Q, np.array([[c.measurement_noise_mm ** 2]]))
        self.L = S @ self.C.T / (self.C @ S @ self.C.T + c.measurement_noise_mm ** 2)  # (3, 1)

    def _reset(self):
        self.x = None  # per axis [p, v, d], set from the first valid frame
        self.past = deque(maxlen=self.rig.measurement_delay_steps)  # commands since the frame

    def _act(self, observation):
        y = np.asarray(observation["centre_mm"], float)
        if self.x is None:
            if not observation["valid"][0]:
                return np.zeros(2)
            self.x = np.stack([[y[i], 0.0, 0.0] for i in range(2)], axis=1)  # (3, 2)
        elif observation["valid"][0]:
            # The frame shows the state before the commands still in flight: correct it there.
            then = self.x.copy()
            for u in reversed(self.past):
                then = np.linalg.solve(self.A, then - self.B * u)
            then += self.L * (y - self.C @ then)
            for u in self.past:
                then = self.A @ then + self.B * u
            self.x = then
        u = -(self.K @ self.x[:2]).ravel() - self.x[2]  # the state fed back, the drift cancelled
        u = np.clip(u, -self.rig.speed_limit, self.rig.speed_limit)
        self.x = self.A @ self.x + self.B * u
        if self.past.maxlen:
            self.past.append(u)
        return u
