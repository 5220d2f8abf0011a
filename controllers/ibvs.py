"""Image-based visual servoing on the ring's first harmonic.

Feature: lift the ring's points to unit rays, fit ``theta(phi) = theta0 + a cos(phi) + b
sin(phi)`` (colatitude against azimuth, the observation's ``ring_features``), and servo
``s = (a, b)``; ovality lives in the second harmonic and a missing arc only drops rows of the
fit, so neither moves ``s``.

Law (eye-to-hand: the camera is fixed, the pipe moves with velocity ``v``): ``s' = L v`` and
``v = -lambda(|e|) L^+ e``, ``e = s - s*``, the command scaled (not clipped) to the speed limit.
Interaction matrix ``L``, three ways:

* ``analytic``, at the goal: a pipe offset ``(x, y)`` moves the wall seen at azimuth ``phi`` by
  ``x cos(phi) + y sin(phi)``, and ``d theta / d r = cos^2(theta*) / D = sin(2 theta*) / (2 R)``;
  with the camera rolled by ``psi`` (the mounting's rotation about the optical axis, the
  seed's ``Rz``), ``L = k Rot(psi)``, ``k = sin(2 theta*) / (2 R)``; the sign of ``psi`` was
  settled against the finite differences (a test keeps it so);
* ``numeric``: central finite differences of the modelled features through the camera model;
* ``broyden``: estimated online, ``J += beta (ds - J dq) dq^T / (dq^T dq)``, updated only when
  the pipe moved more than ``broyden_min_step_mm``, started from ``analytic`` or ``numeric``.

``dq`` is the displacement the commands produced, from the lunette model, aligned with the
measurement's delay. ``s*`` comes from the model (the ring of the aligned pipe through the
camera model and the assumed geometry) or is taught from a frame at the aligned pose
(:meth:`IBVS.teach`), which needs no laser-plane calibration. The gain is ViSP's adaptive one,
``lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf``, ``x = |L^+ e|_inf`` in mm, its
defaults tuned on the ``lunette`` rig; ``gain: design`` makes it the constant that the PID's
design gives a proportional loop on the rig's model (``loop_design.py``, 60 degrees of phase
margin: 20.9 /s on the seed rig, whose commands move the rig 5/3 of a period each).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from pipealign.envs.sensing.geometry import SensorGeometry, round_pipe_ring
from pipealign.envs.sensing.perception import ring_harmonics

from .base import Controller, ControllerConfig, InvalidHold, refuse_inactive, register, saturate
from .loop_design import design


def model_features(rig, offset_mm=(0.0, 0.0), roll_deg: float | None = None, n: int = 720):
    """``(a, b, theta0)`` of the ring a pipe at ``offset_mm`` would show, through the model."""
    g = rig.geometry
    rot = g.camera_rotation_deg if roll_deg is None else (*g.camera_rotation_deg[:2], roll_deg)
    ring = round_pipe_ring(rig.pipe_diameter_mm, tuple(offset_mm), g.laser, n)
    rays_cam = ring @ SensorGeometry(g.laser, rot).cam_to_rig
    rays_cam /= np.linalg.norm(rays_cam, axis=1, keepdims=True)
    theta = np.arccos(np.clip(-rays_cam[:, 2], -1, 1))
    phi = np.arctan2(-rays_cam[:, 0], rays_cam[:, 1])
    return ring_harmonics(theta, phi)


def analytic_interaction(rig, roll_deg: float = 0.0) -> np.ndarray:
    r = rig.pipe_diameter_mm / 2
    theta = math.atan2(r, rig.geometry.laser.distance_mm)
    k = math.sin(2 * theta) / (2 * r)
    c, s = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    return k * np.array([[c, -s], [s, c]])  # k Rot(psi)


def numeric_interaction(rig, at_mm=(0.0, 0.0), step_mm: float = 1.0,
                        roll_deg: float | None = None) -> np.ndarray:
    cols = []
    for axis in range(2):
        d = np.zeros(2)
        d[axis] = step_mm
        hi = model_features(rig, np.asarray(at_mm) + d, roll_deg)[:2]
        lo = model_features(rig, np.asarray(at_mm) - d, roll_deg)[:2]
        cols.append((hi - lo) / (2 * step_mm))
    return np.column_stack(cols)


class IBVSConfig(ControllerConfig):
    interaction: Literal["analytic", "numeric", "broyden"] = "analytic"
    broyden_start: Literal["analytic", "numeric"] = "analytic"
    broyden_beta: float = Field(0.3, gt=0, le=1)
    broyden_min_step_mm: float = Field(0.5, gt=0)
    desired: Literal["model", "taught"] = "model"
    roll_estimate_deg: float = 0.0
    gain: Literal["adaptive", "design"] = Field("adaptive", description=(
        "adaptive: ViSP's law with gain_zero, gain_inf, gain_slope; design: a constant gain "
        "designed on the rig's model"))
    phase_margin_deg: float = Field(60.0, gt=10, lt=85, description="gain: design only")
    gain_zero: float = Field(6.0, gt=0, description="lambda at zero error, 1/s")
    gain_inf: float = Field(3.0, gt=0, description="lambda at large error, 1/s")
    gain_slope: float = Field(0.3, gt=0, description="lambda'(0), 1/(s mm)")
    hold_steps: int = Field(5, ge=0)

    @model_validator(mode="after")
    def _fields_act_under_their_modes(self):
        refuse_inactive(self, "gain", {"adaptive": {"gain_zero", "gain_inf", "gain_slope"},
                                       "design": {"phase_margin_deg"}})
        refuse_inactive(self, "interaction", {"broyden": {"broyden_start", "broyden_beta",
                                                          "broyden_min_step_mm"}})
        return self

    @classmethod
    def suggest(cls, trial) -> IBVSConfig:
        """The tuning search space (``pipealign tune``; ``trial`` an Optuna trial): ViSP's
        adaptive gain, the interaction matrix and desired features as designed (analytic, from
        the model). The designer's ranges, a decade either way of the ``lunette`` defaults:
        ``gain_zero`` (lambda at zero error) 0.6-60 /s and ``gain_inf`` (far from the goal)
        0.3-30 /s, log: far away the speed limit saturates the command anyway, near the goal the
        loop's delay bounds the gain as it bounds the PID's Kp; ``gain_slope`` (lambda'(0))
        0.03-3 /(s mm), log: how fast the gain rises as the error shrinks, from tens of mm to a
        fraction of one."""
        return cls(gain="adaptive",
                   gain_zero=trial.suggest_float("gain_zero", 0.6, 60.0, log=True),
                   gain_inf=trial.suggest_float("gain_inf", 0.3, 30.0, log=True),
                   gain_slope=trial.suggest_float("gain_slope", 0.03, 3.0, log=True))


@register
class IBVS(Controller):
    name = "ibvs"
    Config = IBVSConfig

    def _reset(self) -> None:
        cfg = self.config
        if not hasattr(self, "L0"):
            start = cfg.broyden_start if cfg.interaction == "broyden" else cfg.interaction
            self.L0 = (analytic_interaction(self.rig, cfg.roll_estimate_deg) if start == "analytic"
                       else numeric_interaction(self.rig, roll_deg=cfg.roll_estimate_deg))
            self.s_model = model_features(self.rig, roll_deg=cfg.roll_estimate_deg)[:2]
        if not hasattr(self, "designed_gain") and cfg.gain == "design":
            self.designed_gain = design(self.rig, cfg.phase_margin_deg, integral=False)["kp"]
        self.L = self.L0.copy()
        if cfg.desired == "model" or not hasattr(self, "s_taught"):
            self.s_star = self.s_model.copy()
        else:
            self.s_star = self.s_taught.copy()
        self.hold = InvalidHold(cfg.hold_steps)
        delay = self.rig.measurement_delay_steps + self.rig.lunette.command_delay_steps
        self._commands: deque = deque([np.zeros(2)] * (delay + 1), maxlen=delay + 1)
        self._last_s: np.ndarray | None = None
        self._moved = np.zeros(2)

    @property
    def wants_teaching(self) -> bool:
        return self.config.desired == "taught"

    def teach(self, aligned_observation: dict) -> None:
        """Record ``s*`` from an observation taken at the aligned pose (teach by showing)."""
        s = np.asarray(aligned_observation["ring_features"][:2], float)
        if not bool(aligned_observation["valid"][0]) or not np.all(np.isfinite(s)):
            raise ValueError("teach: the aligned observation has no valid ring")
        self.s_taught = s
        self.s_star = s.copy()

    def gain(self, x: float) -> float:
        c = self.config
        if c.gain == "design":
            return self.designed_gain
        a = c.gain_zero - c.gain_inf
        return c.gain_inf if a <= 0 else a * math.exp(-c.gain_slope * x / a) + c.gain_inf

    def _act(self, observation: dict) -> np.ndarray:
        s = np.asarray(observation["ring_features"][:2], float)
        valid = bool(observation["valid"][0]) and np.all(np.isfinite(s))
        # The displacement the lunette made between this measurement and the last one.
        self._moved += self._commands[0] * self.rig.move_time_s
        if not valid:
            self._last_s = None
            u = self.hold(False, None)
        else:
            if self.config.interaction == "broyden" and self._last_s is not None:
                self._broyden(s - self._last_s, self._moved)
            jumped = (self._last_s is not None and np.linalg.norm(s - self._last_s)
                      > 3.0 * float(np.linalg.norm(self.L, 2)) * max(np.hypot(*self._moved), 1.0))
            if (self._last_s is None or jumped
                    or np.hypot(*self._moved) >= self.config.broyden_min_step_mm):
                self._last_s, self._moved = s, np.zeros(2)
            step = np.linalg.pinv(self.L) @ (s - self.s_star)  # mm
            u = self.hold(True, saturate(-self.gain(float(np.max(np.abs(step)))) * step,
                                         self.rig.speed_limit))
        self._commands.append(np.asarray(u, float))
        return u

    def _broyden(self, ds: np.ndarray, dq: np.ndarray) -> None:
        n2 = float(dq @ dq)
        if math.sqrt(n2) < self.config.broyden_min_step_mm:
            return
        # A feature change far larger than any motion of ours explains is the pipe moving by
        # itself (a disturbance): it says nothing about L. A wrong L rotates the prediction but
        # keeps its size, so the test is on sizes, and a badly rotated start still learns.
        gain = float(np.linalg.norm(self.L, 2))
        if np.linalg.norm(ds) > 3.0 * gain * math.sqrt(n2):
            return
        self.L = self.L + self.config.broyden_beta * np.outer(ds - self.L @ dq, dq) / n2
