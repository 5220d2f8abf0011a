"""PID position-based visual servoing: the paper's method.

The feedback is the measured 3-D centre of the laser ring, ``e = r - p`` with ``r = (0, 0)``,
one PID per axis in the form ``u = Kp e + I - Kd dp_f/dt``: the derivative acts on the
low-pass filtered measurement (no kick from a step), the integral is clamped (it stops
integrating while the command is saturated in the direction that would wind it up), and the
command vector is scaled, not clipped per axis, so the pipe travels a straight line. While the
measurement is invalid the last command is held a few steps, then ramped to zero.

Gain design (``gains: design``), with python-control on the rig's model
(``loop_design.py``): per axis ``G(s) = g e^{-sT} / (s (tau s + 1))``, ``T`` the measurement
and command delays plus half a sample, ``g`` the command's move time over the period. ``Kp`` is
set by bisection for a phase margin of 60 degrees, with an integral (corner a decade below the
crossover, ``Ki = Kp wc / 10``) where the model has an input disturbance for it to reject, no
derivative (the speed loop already damps). For the ``lunette`` preset (tau 50 ms, T 30 ms)
this gives Kp = 5.55 /s, Ki = 2.97 /s^2, crossover 5.38 rad/s, phase margin 60.0 deg, gain
margin 16.0 dB; for the ``seed`` rig (an ideal integrator, T 15 ms, g = 5/3) Kp = 20.9 /s
and no integral, crossover 34.9 rad/s. ``PIDPBVS.design`` returns the figures.

``gains: seed`` is the seed's loop (docs/seed.md): Kp = 100 / 10000 m/s per mm = 10 mm/s per mm,
Ki = 0.1 /s, Kd = 0.1 s. By default in this module's form (derivative on the filtered
measurement, clamped integral); ``seed_loop: true`` computes them as the seed's MATLAB loop
does: the proportional and derivative terms on the previous frame's error (the loop computes
the next command from the error it kept from the last iteration), the derivative on the raw
error, differenced from zero before the first frame (so a kick at the start and at each jump),
the integral the sum of ``e dt`` up to the current frame, no saturation but the rig's. That
form is what reproduces the paper's Fig. 7 (``configs/seed_fig7.yaml``); the filtered form is
the better controller (no derivative kick) and stays the default.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from .base import (
    SETPOINT_DESCRIPTION,
    Controller,
    ControllerConfig,
    InvalidHold,
    TaughtSetpoint,
    refuse_inactive,
    register,
    saturate,
)
from .loop_design import axis_plant, design, loop_delay_s

__all__ = ["PIDPBVS", "PIDConfig", "axis_plant", "design", "loop_delay_s"]


class PIDConfig(ControllerConfig):
    gains: Literal["design", "seed", "manual"] = "design"
    kp: float = Field(6.0, gt=0, description="manual gains: mm/s per mm")
    ki: float = Field(0.0, ge=0)
    kd: float = Field(0.0, ge=0)
    phase_margin_deg: float = Field(60.0, gt=10, lt=85)
    derivative_filter_s: float = Field(0.05, gt=0)
    hold_steps: int = Field(5, ge=0)
    seed_loop: bool = Field(False, description="gains: seed only: compute the PID as the "
                            "seed's MATLAB loop does (the module's docstring)")
    setpoint: Literal["axis", "taught"] = Field("axis", description=SETPOINT_DESCRIPTION)

    @model_validator(mode="after")
    def _fields_act_under_their_gains(self):
        if self.seed_loop and self.gains != "seed":
            raise ValueError(f"seed_loop: the seed's loop runs the seed's gains: it needs "
                             f"gains 'seed', got {self.gains!r}")
        refuse_inactive(self, "gains", {"manual": {"kp", "ki", "kd"}, "design": {"phase_margin_deg"}})
        return self

    @classmethod
    def suggest(cls, trial) -> PIDConfig:
        """The tuning search space (``pipealign tune``; ``trial`` an Optuna trial), manual gains.

        The designer's ranges, around the ``lunette`` design (Kp 5.55 /s, Ki 2.97 /s^2, no
        derivative): ``structure`` P, PI or PID (the plant integrates already: P alone leaves no
        error after a step, an integral rejects the speed noise's bias at the price of a tail);
        ``kp`` a decade either way, 0.5-50 /s, log (past about 30 /s the 30 ms loop delay takes
        the phase margin away; the tuner should find that edge, not be fenced from it);
        ``ki`` 0.1-30 /s^2, log (a corner from 1/50 of a slow crossover to above a fast one);
        ``kd`` 0.002-0.5 s, log (at most ten speed-loop time constants), with
        ``derivative_filter_s`` 5-200 ms, log (one to forty frames)."""
        structure = trial.suggest_categorical("structure", ["P", "PI", "PID"])
        kw = {"gains": "manual", "kp": trial.suggest_float("kp", 0.5, 50.0, log=True)}
        if structure in ("PI", "PID"):
            kw["ki"] = trial.suggest_float("ki", 0.1, 30.0, log=True)
        if structure == "PID":
            kw["kd"] = trial.suggest_float("kd", 0.002, 0.5, log=True)
            kw["derivative_filter_s"] = trial.suggest_float("derivative_filter_s", 0.005, 0.2, log=True)
        return cls(**kw)


@register
class PIDPBVS(TaughtSetpoint, Controller):
    name = "pid_pbvs"
    Config = PIDConfig

    @staticmethod
    def design(rig, phase_margin_deg: float = 60.0) -> dict:
        """Kp, Ki, Kd for the phase margin asked, with the resulting margins (python-control;
        ``loop_design.py``)."""
        return design(rig, phase_margin_deg)

    def _reset(self) -> None:
        cfg = self.config
        if not hasattr(self, "gains"):
            if cfg.gains == "design":
                self.gains = self.design(self.rig, cfg.phase_margin_deg)
            elif cfg.gains == "seed":
                self.gains = {"kp": 10.0, "ki": 0.1, "kd": 0.1}
            else:
                self.gains = {"kp": cfg.kp, "ki": cfg.ki, "kd": cfg.kd}
        self.integral = np.zeros(2)
        self.filtered: np.ndarray | None = None
        self.hold = InvalidHold(cfg.hold_steps)
        self.errors = [np.zeros(2), np.zeros(2)]  # the seed loop's last two errors (zero before)

    def _act(self, observation: dict) -> np.ndarray:
        valid = bool(observation["valid"][0])
        p = self.centre_error_mm(observation)
        if not valid or not np.all(np.isfinite(p)):
            return self.hold(False, None)
        dt, g = self.rig.dt_s, self.gains
        if self.config.seed_loop:
            return self.hold(True, self._seed_loop(-p, dt, g))
        alpha = dt / (self.config.derivative_filter_s + dt)
        prev = self.filtered if self.filtered is not None else p
        self.filtered = prev + alpha * (p - prev)
        rate = (self.filtered - prev) / dt
        e = -p
        raw = g["kp"] * e + self.integral - g["kd"] * rate
        u = saturate(raw, self.rig.speed_limit)
        # Clamping anti-windup: integrate unless saturated with the error pushing further out.
        winding = (np.abs(raw) > np.abs(u) + 1e-9) & (np.sign(e) == np.sign(raw))
        self.integral = np.where(winding, self.integral, self.integral + g["ki"] * e * dt)
        return self.hold(True, u)

    def _seed_loop(self, e: np.ndarray, dt: float, g: dict) -> np.ndarray:
        """The seed's MATLAB loop: P and D on the previous frame's error, D raw, the integral up
        to this frame (the module's docstring)."""
        self.integral = self.integral + g["ki"] * e * dt
        last, before = self.errors
        u = g["kp"] * last + g["kd"] * (last - before) / dt + self.integral
        self.errors = [e, last]
        return saturate(u, self.rig.speed_limit)
