"""PID position-based visual servoing: the paper's method.

The feedback is the measured 3-D centre of the laser ring, ``e = r - p`` with ``r = (0, 0)``,
one PID per axis in the form ``u = Kp e + I - Kd dp_f/dt``: the derivative acts on the
low-pass filtered measurement (no kick from a step), the integral is clamped (it stops
integrating while the command is saturated in the direction that would wind it up), and the
command vector is scaled, not clipped per axis, so the pipe travels a straight line. While the
measurement is invalid the last command is held a few steps, then ramped to zero.

Gain design (``gains: design``), with python-control on the lunette model: per axis
``G(s) = e^{-sT} / (s (tau s + 1))``, ``T`` the measurement and command delays plus half a
sample (zero-order hold), the delay as a 3rd-order Pade approximant. ``Kp`` is set by bisection
for a phase margin of 60 degrees with the integral corner a decade below the crossover
(``Ki = Kp wc / 10``), no derivative (the speed loop already damps). For the ``lunette``
preset (tau 50 ms, T 30 ms) this gives Kp = 5.55 /s, Ki = 2.97 /s^2, crossover 5.38 rad/s,
phase margin 60.0 deg, gain margin 16.0 dB; ``PIDPBVS.design`` returns the figures.

``gains: seed`` is the seed's loop (docs/seed.md): Kp = 100 / 10000 m/s per mm = 10 mm/s per mm,
Ki = 0.1 /s, Kd = 0.1 s, on the seed preset's pure integrator.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Literal

import control as ct
import numpy as np
from pydantic import Field

from .base import Controller, ControllerConfig, InvalidHold, register, saturate


class PIDConfig(ControllerConfig):
    gains: Literal["design", "seed", "manual"] = "design"
    kp: float = Field(6.0, gt=0, description="manual gains: mm/s per mm")
    ki: float = Field(0.0, ge=0)
    kd: float = Field(0.0, ge=0)
    phase_margin_deg: float = Field(60.0, gt=10, lt=85)
    derivative_filter_s: float = Field(0.05, gt=0)
    hold_steps: int = Field(5, ge=0)


def loop_delay_s(rig) -> float:
    return (rig.measurement_delay_steps + rig.lunette.command_delay_steps + 0.5) * rig.dt_s


def axis_plant(rig) -> ct.TransferFunction:
    return _axis_plant(rig.lunette.tau_s, loop_delay_s(rig))


def _axis_plant(tau: float, delay_s: float) -> ct.TransferFunction:
    s = ct.tf("s")
    g = 1 / s if tau == 0 else 1 / (s * (tau * s + 1))
    num, den = ct.pade(delay_s, 3)
    return g * ct.tf(num, den)


@lru_cache(maxsize=32)
def _design(tau: float, delay_s: float, phase_margin_deg: float) -> tuple:
    """The gains of :meth:`PIDPBVS.design`, cached: the search costs ~0.1 s, once per rig."""
    plant = _axis_plant(tau, delay_s)
    s = ct.tf("s")

    def margins(kp):
        _, pm, _, wc = ct.margin(kp * plant)
        ki = kp * wc / 10
        gm, pm, _, wc = ct.margin((kp + ki / s) * plant)
        return gm, pm, wc, ki

    lo, hi = 0.01, 200.0
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        _, pm, _, _ = margins(mid)
        lo, hi = (mid, hi) if pm > phase_margin_deg else (lo, mid)
    gm, pm, wc, ki = margins(lo)
    return (("kp", lo), ("ki", ki), ("kd", 0.0), ("phase_margin_deg", float(pm)),
            ("gain_margin_db", float(20 * math.log10(gm))), ("crossover_rad_s", float(wc)))


@register
class PIDPBVS(Controller):
    name = "pid_pbvs"
    Config = PIDConfig

    @staticmethod
    def design(rig, phase_margin_deg: float = 60.0) -> dict:
        """Kp, Ki, Kd for the phase margin asked, with the resulting margins (python-control)."""
        return dict(_design(rig.lunette.tau_s, loop_delay_s(rig), phase_margin_deg))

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

    def _act(self, observation: dict) -> np.ndarray:
        valid = bool(observation["valid"][0])
        p = np.asarray(observation["centre_mm"], float)
        if not valid or not np.all(np.isfinite(p)):
            return self.hold(False, None)
        dt, g = self.rig.dt_s, self.gains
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
