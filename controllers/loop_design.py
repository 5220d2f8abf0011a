"""Loop design on the rig's model (python-control), shared by the PID and IBVS's gain.

Per axis ``G(s) = g e^{-sT} / (s (tau s + 1))``: ``T`` the measurement and command delays plus
half a sample (zero-order hold), the delay as a 3rd-order Pade approximant; ``g`` the travel per
period over the period, ``RigModel.move_time_s / dt`` (1 but on the seed rig, whose command moves
the rig for the server's 1/60 s frame while the loop's clock advances 0.01 s). The design is
made on the unit plant (``g = 1``) and its gains divided by ``g``, which leaves every margin as
designed.

``Kp`` is set by bisection for the phase margin asked. An integral, with its corner a decade
below the crossover (``Ki = Kp wc / 10``), only where the model has something at the input for it
to reject (speed noise, a deadband, backlash: the ``lunette`` preset's speed noise); the seed
rig's model is an ideal integrator without any, which proportional action already brings to
zero error, and an integral would only add a slow tail (a closed-loop pole at its corner, 0.35 s
on the seed rig, longer than its 0.5 s segments).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import control as ct


def _control():
    """python-control, imported on the first design: it pulls in matplotlib's pyplot (about a
    second), which a controller built with explicit gains, or a report, never needs."""
    import control

    return control


def loop_delay_s(rig) -> float:
    return (rig.measurement_delay_steps + rig.lunette.command_delay_steps + 0.5) * rig.dt_s


def axis_plant(rig) -> ct.TransferFunction:
    """The unit plant of one axis (``g = 1``; the module's docstring)."""
    return _axis_plant(rig.lunette.tau_s, loop_delay_s(rig))


def _axis_plant(tau: float, delay_s: float) -> ct.TransferFunction:
    ct = _control()
    s = ct.tf("s")
    g = 1 / s if tau == 0 else 1 / (s * (tau * s + 1))
    num, den = ct.pade(delay_s, 3)
    return g * ct.tf(num, den)


def wants_integral(rig) -> bool:
    """Whether the model has an input disturbance for an integral to reject."""
    lun = rig.lunette
    return lun.speed_noise_mm_s > 0 or lun.deadband_mm_s > 0 or lun.backlash_mm > 0


def design(rig, phase_margin_deg: float = 60.0, integral: bool | None = None) -> dict:
    """Kp, Ki (0 without an integral), Kd = 0 for the phase margin asked, with the resulting
    margins. ``integral``: None decides from the model (:func:`wants_integral`)."""
    integral = wants_integral(rig) if integral is None else integral
    gains = dict(_design(rig.lunette.tau_s, loop_delay_s(rig), phase_margin_deg, integral))
    if rig.lunette.move_time_s is not None:  # the loop gain is Kp move_time_s / dt
        scale = rig.dt_s / rig.move_time_s
        gains.update(kp=gains["kp"] * scale, ki=gains["ki"] * scale)
    return gains


@lru_cache(maxsize=32)
def _design(tau: float, delay_s: float, phase_margin_deg: float, integral: bool) -> tuple:
    """The unit plant's gains, cached: the search costs ~0.1 s, once per rig."""
    plant = _axis_plant(tau, delay_s)
    ct = _control()
    s = ct.tf("s")

    def margins(kp):
        if not integral:
            gm, pm, _, wc = ct.margin(kp * plant)
            return gm, pm, wc, 0.0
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
