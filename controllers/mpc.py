"""Linear MPC on the lunette model, offset-free through a disturbance observer, solved by OSQP.

Per axis, the exact zero-order-hold model of the speed loop and integrator,
``v+ = a v + (1 - a) u``, ``p+ = p + tau (1 - a) v + (dt - tau (1 - a)) u``, ``a = exp(-dt/tau)``,
with a chain for the command delay: the lunette's state follows from the commands sent, so the
model runs it forward. The measured centre is ``p + d``, ``d`` what moves the pipe by itself
(offsets, disturbances); it is the one thing to estimate, by a steady-state Kalman filter on a
random walk (its closed form, :func:`random_walk_kalman_gain`; python-control's ``dlqe`` agrees
to an ulp) fed with ``y_k - p_{k - m}``, ``m`` the measurement delay. (With ``p`` estimated
too, ``p`` and ``d`` would be indistinguishable: an integrating plant cannot tell its own offset
from an output disturbance.) Because ``d`` is estimated and predicted constant, a step
disturbance leaves no steady-state error.

Each step solves, per axis, the condensed QP over ``horizon`` commands

    min  sum_k q (p_k + d)^2 + r u_k^2 + r_delta (u_k - u_{k-1})^2
    s.t. |u_k| <= speed limit,  |u_k - v_k| <= accel limit * tau  (the speed loop's rate stays
         under the acceleration limit, so the linear model is exact),  |p_k| <= travel limit,

with OSQP, warm-started from the last solution. If OSQP fails or reaches ``max_iterations``
(or an optional ``time_limit_s``, which makes runs timing-dependent), the command falls back
to a saturated proportional law on the estimate and the step is flagged (``flags()``).
``model_mismatch`` scales the model's time constant, to study robustness. On the seed rig
the model is its ideal integrator with the server's move time (``LunetteConfig.move_time_s``:
a command moves the rig for 1/60 s while the clock advances 0.01 s), and the default horizon of
20 steps is 0.2 s, twice the time the loop's one-step delay and its unlimited speed need.

Every product is taken by :mod:`.fixed_order`, never by ``@``: BLAS kernels sum in different
orders, and the loop turns that last bit into different commands on another machine. OSQP
does its own linear algebra, in a fixed order.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Literal

import numpy as np
from pydantic import Field

from .base import SETPOINT_DESCRIPTION, Controller, ControllerConfig, TaughtSetpoint, register, saturate
from .fixed_order import matmul, matvec


class MPCConfig(ControllerConfig):
    horizon: int = Field(20, ge=2, le=200, description="steps; 0.4 s covers a full stop")
    q: float = Field(1.0, gt=0)
    r: float = Field(1e-5, ge=0)
    r_delta: float = Field(1e-5, ge=0)
    process_noise_disturbance_mm: float = Field(2.0, gt=0, description="per step, random walk")
    measurement_noise_mm: float = Field(0.2, gt=0)
    model_mismatch: float = Field(1.0, gt=0, description="model tau = true tau * this")
    max_iterations: int = Field(4000, ge=1)
    time_limit_s: float | None = Field(None, gt=0, description="breaks bit-reproducibility")
    max_invalid_steps: int = Field(25, ge=1)
    setpoint: Literal["axis", "taught"] = Field("axis", description=SETPOINT_DESCRIPTION)

    @classmethod
    def suggest(cls, trial) -> MPCConfig:
        """The tuning search space (``pipealign tune``; ``trial`` an Optuna trial). ``q`` stays
        1: only the weights' ratios shape the law, so ``r`` and ``r_delta`` are the ratios,
        each 1e-7-1e-2, log (the design's 1e-5 two decades either way and more towards heavy
        damping: at 1e-2 a 100 mm/s command costs as much as 10 mm of error); ``horizon``
        10-60 steps, 0.2-1.2 s (a full stop from the speed limit takes about 0.4 s; longer costs
        solve time, which the score does not count but the rig would). The observer's gain
        depends only on the ratio of its two noises, so ``measurement_noise_mm`` stays 0.2 mm
        (the sensor's, about) and ``process_noise_disturbance_mm`` ranges 0.05-20 mm per step,
        log: from trusting the model for seconds to following every frame."""
        return cls(horizon=trial.suggest_int("horizon", 10, 60),
                   r=trial.suggest_float("r", 1e-7, 1e-2, log=True),
                   r_delta=trial.suggest_float("r_delta", 1e-7, 1e-2, log=True),
                   process_noise_disturbance_mm=trial.suggest_float(
                       "process_noise_disturbance_mm", 0.05, 20.0, log=True))


def random_walk_kalman_gain(process_noise: float, measurement_noise: float) -> float:
    """The steady-state Kalman gain of a random walk measured directly: the predicted variance
    solves ``P^2 = Q (P + R)`` (the scalar Riccati equation), and the gain is ``P / (P + R)``."""
    q, r = process_noise**2, measurement_noise**2
    p = (q + math.sqrt(q * q + 4 * q * r)) / 2
    return p / (p + r)


def axis_model(dt: float, tau: float, cmd_delay: int, move_time_s: float | None = None):
    """(A, B, index of p, index of v, index of the applied command or None) for one axis.

    State ``[p, v, w_1 .. w_c]``: position, speed, and the commands still in the delay line.
    ``move_time_s`` (an ideal speed loop only, ``tau = 0``): how long a command moves the axis,
    the seed server's frame time; None: the period.
    """
    n = 2 + cmd_delay
    A, B = np.zeros((n, n)), np.zeros((n, 1))
    P, V = 0, 1
    a = math.exp(-dt / tau) if tau > 0 else 0.0
    bv = tau * (1 - a)
    w = [2 + i for i in range(cmd_delay)]
    src = (A, w[-1]) if w else (B, 0)  # where the command acting this step comes from
    A[P, P], A[P, V], A[V, V] = 1.0, bv, a
    src[0][P, src[1]] += (dt if move_time_s is None or tau > 0 else move_time_s) - bv
    src[0][V, src[1]] += 1 - a
    if w:
        B[w[0], 0] = 1.0
        for i in range(1, cmd_delay):
            A[w[i], w[i - 1]] = 1.0
    return A, B, P, V, (w[-1] if w else None)


@register
class MPC(TaughtSetpoint, Controller):
    name = "mpc"
    Config = MPCConfig

    def _reset(self) -> None:
        if not hasattr(self, "A"):
            self._build()
        self._setup_solvers()  # fresh solvers: nothing of the last episode may steer this one
        self.x = np.zeros((self.A.shape[0], 2))  # lunette model state, one column per axis
        self.d = np.zeros(2)  # disturbance estimate
        m = self.rig.measurement_delay_steps
        self.p_history = deque(maxlen=m + 1)  # model positions, to align with delayed frames
        self.initialised = False
        self.u_prev = np.zeros(2)
        self.invalid_for = 0
        self._flags: list[str] = []
        self.solve_times_s: list[float] = []

    def flags(self) -> list[str]:
        return list(self._flags)

    def _build(self) -> None:
        cfg, rig = self.config, self.rig
        lun = rig.lunette
        self.tau = lun.tau_s * cfg.model_mismatch
        self.A, self.B, self.iP, self.iV, self.iApplied = axis_model(
            rig.dt_s, self.tau, lun.command_delay_steps, lun.move_time_s)
        A, B, n, N = self.A, self.B, self.A.shape[0], cfg.horizon
        self.kalman_gain = random_walk_kalman_gain(cfg.process_noise_disturbance_mm,
                                                   cfg.measurement_noise_mm)
        # Prediction: x_k = Phi_k x0 + Gam_k U for k = 1..N.
        Phi, Gam = np.zeros((N, n, n)), np.zeros((N, n, N))
        xk, gk = np.eye(n), np.zeros((n, N))
        for k in range(N):
            gk = matmul(A, gk)
            gk[:, k] += B[:, 0]
            xk = matmul(A, xk)
            Phi[k], Gam[k] = xk, gk
        # Constraint rows at step k use the state before the step (x0 for k = 0).
        prev_phi = np.concatenate([np.eye(n)[None], Phi[:-1]])
        prev_gam = np.concatenate([np.zeros((1, n, N)), Gam[:-1]])
        self.Fp, self.Gp = Phi[:, self.iP, :], Gam[:, self.iP, :]
        if self.iApplied is None:
            self.Fa, self.Ga = np.zeros((N, n)), np.eye(N)
        else:
            self.Fa, self.Ga = prev_phi[:, self.iApplied, :], prev_gam[:, self.iApplied, :]
        self.Fv, self.Gv = prev_phi[:, self.iV, :], prev_gam[:, self.iV, :]
        self.Dm = np.eye(N) - np.eye(N, k=-1)
        self.GpT = np.ascontiguousarray(self.Gp.T)
        self.DmT = np.ascontiguousarray(self.Dm.T)
        H = 2 * (cfg.q * matmul(self.GpT, self.Gp) + cfg.r * np.eye(N)
                 + cfg.r_delta * matmul(self.DmT, self.Dm))
        rows = [np.eye(N)]
        self.has_accel = lun.accel_limit_mm_s2 is not None and self.tau > 0
        if self.has_accel:
            rows.append(self.Ga - self.Gv)
        self.has_travel = lun.travel_limit_mm is not None
        if self.has_travel:
            rows.append(self.Gp)
        import scipy.sparse as sp  # here, not at import: a run without MPC never loads it (0.3-0.6 s)

        self._qp = (sp.csc_matrix(np.triu(H)), sp.csc_matrix(np.vstack(rows)))

    def _setup_solvers(self) -> None:
        import osqp

        cfg = self.config
        self._solved = osqp.SolverStatus.OSQP_SOLVED
        P, Acon = self._qp
        lo, hi = self._bounds(np.zeros(self.A.shape[0]))
        # Deterministic: a fixed rho-adaptation interval and an iteration cap (OSQP's defaults
        # adapt on measured time); a time limit, if asked for, makes results timing-dependent.
        settings = dict(verbose=False, warm_starting=True, eps_abs=1e-3, eps_rel=1e-4,
                        max_iter=cfg.max_iterations, adaptive_rho_interval=25, polishing=False)
        if cfg.time_limit_s is not None:
            settings["time_limit"] = cfg.time_limit_s
        self.solvers = []
        for _ in range(2):
            solver = osqp.OSQP()
            solver.setup(P, np.zeros(cfg.horizon), Acon, lo, hi, **settings)
            self.solvers.append(solver)

    def _bounds(self, x0: np.ndarray):
        lun, N = self.rig.lunette, self.config.horizon
        vmax = self.rig.speed_limit
        lo, hi = [np.full(N, -vmax)], [np.full(N, vmax)]
        if self.has_accel:
            slack = lun.accel_limit_mm_s2 * self.tau
            off = matvec(self.Fa - self.Fv, x0)
            lo.append(-slack - off)
            hi.append(slack - off)
        if self.has_travel:
            off = matvec(self.Fp, x0)
            lo.append(-lun.travel_limit_mm - off)
            hi.append(lun.travel_limit_mm - off)
        return np.concatenate(lo), np.concatenate(hi)

    def _estimate(self, y: np.ndarray | None) -> None:
        """Advance the lunette model with the last command; correct d with the measured centre."""
        if self.initialised:
            self.x = matmul(self.A, self.x) + self.B * self.u_prev[None, :]
        elif y is not None:
            # At rest, the first offset taken as the lunette's own position (so the travel
            # limit applies to it); whatever moves the pipe later goes into d.
            self.x[self.iP] = y
            self.initialised = True
        self.p_history.append(self.x[self.iP].copy())
        if y is not None and self.initialised:
            seen = self.p_history[0]  # the model's position when this frame was taken
            self.d = self.d + self.kalman_gain * (y - seen - self.d)

    def _act(self, observation: dict) -> np.ndarray:
        y = self.centre_error_mm(observation)
        valid = bool(observation["valid"][0]) and np.all(np.isfinite(y))
        self._estimate(y if valid else None)
        self.invalid_for = 0 if valid else self.invalid_for + 1
        if not self.initialised or self.invalid_for > self.config.max_invalid_steps:
            self._flags.append("no estimate")
            self.u_prev = self.u_prev * 0.7
            return self.u_prev
        cfg = self.config
        u = np.zeros(2)
        flag = ""
        for axis in range(2):
            x0 = self.x[:, axis]
            e1 = np.zeros(cfg.horizon)
            e1[0] = self.u_prev[axis]
            target = matvec(self.Fp, x0) + self.d[axis]  # predicted centre with no further command
            q = 2 * (cfg.q * matvec(self.GpT, target) - cfg.r_delta * matvec(self.DmT, e1))
            lo, hi = self._bounds(x0)
            solver = self.solvers[axis]
            solver.update(q=q, l=lo, u=hi)
            res = solver.solve(raise_error=False)
            self.solve_times_s.append(res.info.solve_time + res.info.update_time)
            if res.info.status_val == self._solved and np.all(np.isfinite(res.x)):
                u[axis] = res.x[0]
            else:  # safe fallback: a saturated proportional law on the estimate
                flag = f"fallback ({res.info.status})"
                u[axis] = -6.0 * float(x0[self.iP] + self.d[axis])
        u = saturate(u, self.rig.speed_limit)
        self._flags.append(flag)
        self.u_prev = u
        return u
