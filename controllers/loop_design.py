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

A design is kept on disk (:func:`design_cache_file`, one small JSON file) under the digest of
this file and python-control's version: importing python-control costs 1.5-3 s (scipy.signal,
pyplot), more than a small run's episodes, and a rig's design never changes while neither does.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from functools import cache, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from ..envs.files import atomic_write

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


def design_cache_file() -> Path:
    """Where designs are kept: ``$PIPEALIGN_CACHE``, else ``$XDG_CACHE_HOME/pipealign`` (or
    ``~/.cache/pipealign``), file ``loop_design.json``."""
    root = os.environ.get("PIPEALIGN_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "pipealign")
    return Path(root) / "loop_design.json"


@cache
def _code_digest() -> str:
    from importlib.metadata import version

    return hashlib.sha256(Path(__file__).read_bytes() + version("control").encode()).hexdigest()[:16]


@lru_cache(maxsize=32)
def _design(tau: float, delay_s: float, phase_margin_deg: float, integral: bool) -> tuple:
    """The unit plant's gains, from the disk's cache or the search (~0.1 s, once per rig; then
    kept). A cache that cannot be read or written is passed by: the search answers."""
    key = f"{_code_digest()} {tau!r} {delay_s!r} {phase_margin_deg!r} {integral}"
    path = design_cache_file()
    try:
        kept = json.loads(path.read_text())
        kept = kept if isinstance(kept, dict) else {}
    except (OSError, ValueError):
        kept = {}
    found = kept.get(key)
    if isinstance(found, list) and found and all(
            isinstance(p, list) and len(p) == 2 and isinstance(p[0], str)
            and isinstance(p[1], int | float) and not isinstance(p[1], bool)
            and math.isfinite(p[1]) for p in found):  # JSON's NaN is read as a float
        return tuple((k, float(v)) for k, v in found)
    gains = _search(tau, delay_s, phase_margin_deg, integral)
    own = {k: v for k, v in kept.items() if k.startswith(_code_digest())}  # older code's go
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json.dumps({**own, key: gains}, indent=0))
    except OSError:
        pass
    return gains


def _search(tau: float, delay_s: float, phase_margin_deg: float, integral: bool) -> tuple:
    """The unit plant's gains: ``Kp`` by bisection on the phase margin."""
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
    return (("kp", lo), ("ki", float(ki)), ("kd", 0.0), ("phase_margin_deg", float(pm)),
            ("gain_margin_db", float(20 * math.log10(gm))), ("crossover_rad_s", float(wc)))
