"""The calibration target's description (the paper's Fig. 4): what the calibration knows.

A square box, open at both ends, sits inside the pipe; plungers at its edges press on the wall,
so the box's axis *is* the pipe's axis and its centre the pipe's centre. Its four inner sides
are white with a black band at the entrance; blue markers sit at the inner corners where the
band ends and at the far end; the laser plane draws a square trace on the four sides.

Target frame: the rig's axes (x right, y down, z forward along the pipe's axis; the box is
mounted level), origin at the centre of the entrance opening. A point is on a side when
``|x| = width / 2`` or ``|y| = width / 2`` with ``0 <= z <= length``. The world draws it
(``world.target.render_target``); the calibration fits it (``sensing.calibration``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CalibrationTarget:
    """Dimensions (mm) and placement of the box. ``entrance_mm``: depth of its entrance opening
    ahead of the camera along the pipe's axis. Defaults fit a 1220 mm pipe (diagonal 990 mm)."""

    width_mm: float = 700.0
    length_mm: float = 1000.0
    band_mm: float = 120.0
    marker_radius_mm: float = 14.0
    entrance_mm: float = 250.0
    #: How far the box as built may be off its drawing: each inner width within
    #: +-``width_tolerance_mm``, each side's band edge within +-``band_tolerance_mm``. Zero: the
    #: box is taken as drawn; otherwise the calibration fits the as-built values too, each
    #: pulled towards the drawing by a prior as wide as its tolerance.
    width_tolerance_mm: float = 0.0
    band_tolerance_mm: float = 0.0
    #: The inner widths (x, y) as measured on the built box, less the drawing's width: where
    #: the fit's prior on the widths centres (with ``width_tolerance_mm`` then the measurement's
    #: accuracy). The calibration's scale rests on them: no image tells a 1 mm wider box from
    #: a nearer one.
    measured_width_offsets_mm: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("width_mm", "length_mm", "band_mm", "marker_radius_mm", "entrance_mm"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"target.{name} must be positive, got {v}")
        for name, most in (("width_tolerance_mm", 0.05 * self.width_mm),
                           ("band_tolerance_mm", 0.25 * self.band_mm)):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 <= v <= most):
                raise ValueError(f"target.{name} must lie in [0, {most:g}] mm, got {v}")
        m = tuple(float(v) for v in self.measured_width_offsets_mm)
        if len(m) != 2 or not all(math.isfinite(v) and abs(v) < 0.05 * self.width_mm for v in m):
            raise ValueError("target.measured_width_offsets_mm must be 2 offsets (mm) within 5 % "
                             f"of the width, got {self.measured_width_offsets_mm}")
        object.__setattr__(self, "measured_width_offsets_mm", m)
        if self.band_mm >= self.length_mm:
            raise ValueError(f"target.band_mm ({self.band_mm}) must be shorter than the box "
                             f"({self.length_mm} mm)")

    @classmethod
    def for_pipe(cls, diameter_mm: float) -> CalibrationTarget:
        """The default target scaled to a pipe of another diameter (1220 mm: the default)."""
        k = diameter_mm / 1220.0
        d = cls()
        return cls(d.width_mm * k, d.length_mm * k, d.band_mm * k, d.marker_radius_mm * k,
                   d.entrance_mm * k)

    @property
    def half(self) -> float:
        return self.width_mm / 2.0

    def markers(self) -> np.ndarray:
        """(8, 3) marker centres, target frame: the 4 corners where the band ends, then the 4
        at the far end, each corner in the order (+x +y), (-x +y), (-x -y), (+x -y)."""
        h = self.half
        corners = [(h, h), (-h, h), (-h, -h), (h, -h)]
        return np.array([(x, y, z) for z in (self.band_mm, self.length_mm) for x, y in corners])


def wall_hits(rays: np.ndarray, origin: np.ndarray, half: float | tuple[float, float]):
    """Where rays (n, 3) from ``origin`` (target frame, inside the box's section) first meet a
    side plane: (range s, hit points (n, 3), side index 0..3 for +x, -x, +y, -y). ``half``: the
    section's half width, or its two half widths (x, y) for a box built off square."""
    hx, hy = (half, half) if np.ndim(half) == 0 else half
    with np.errstate(divide="ignore", invalid="ignore"):
        sx = np.where(rays[:, 0] > 0, (hx - origin[0]) / rays[:, 0],
                      (-hx - origin[0]) / rays[:, 0])
        sy = np.where(rays[:, 1] > 0, (hy - origin[1]) / rays[:, 1],
                      (-hy - origin[1]) / rays[:, 1])
    sx = np.where(np.isfinite(sx) & (sx > 0), sx, np.inf)
    sy = np.where(np.isfinite(sy) & (sy > 0), sy, np.inf)
    on_x = sx <= sy
    s = np.where(on_x, sx, sy)
    side = np.where(on_x, np.where(rays[:, 0] > 0, 0, 1), np.where(rays[:, 1] > 0, 2, 3))
    return s, origin + s[:, None] * rays, side
