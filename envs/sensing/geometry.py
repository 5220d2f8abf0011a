"""The rig's geometry: frames, the laser plane, the camera's mounting, and the ring a plane
cuts on a pipe's wall. Used for the truth (``world.scene``) and for the sensor's assumed model.

Frames
------
*Rig frame* (internal, right-handed, OpenCV-like): origin at the camera's optical centre,
x to the right, y **down**, z forward along the nominal optical axis, in mm.
*Reported* coordinates (pipe centres, measurements) are ``(x, y)`` with x to the right and
y **up**, as in the seed (``docs/seed.md``): ``y_up = -y_rig``.
*Camera frame* is OCamCalib's (X down, Y right, Z backwards); for a camera mounted without
rotation ``rig = OCAM_TO_RIG @ cam``. A mounting rotation ``R = Rz(c) Ry(b) Rx(a)`` (the seed's
order, degrees, about the rig axes) gives ``rig = R @ OCAM_TO_RIG @ cam``.

The laser plane passes through ``(0, 0, distance)`` with normal ``R_laser @ (0, 0, 1)``, where
``R_laser = Ry(roll) Rx(pitch)``: pitch tilts it about the horizontal axis, roll about the
vertical one (rotation about its own normal would not change the plane).

The pipe is an elliptic cylinder whose axis passes through ``centre`` at the depth of the
nominal laser plane (``z = distance``), the section the sensor measures; its direction is
``R_tilt @ (0, 0, 1)`` with ``R_tilt = Ry(yaw) Rx(pitch)``. Ovality ``o`` gives semi-axes
``R (1 + o)`` and ``R (1 - o)``, the first at ``ovality_angle_deg`` from x towards y-up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

OCAM_TO_RIG = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def rot_x(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)


def rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], float)


def rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def rotation_zyx(a_deg: float, b_deg: float, c_deg: float) -> np.ndarray:
    """The seed's composition ``R = Rz(c) Ry(b) Rx(a)``, angles in degrees."""
    return rot_z(c_deg) @ rot_y(b_deg) @ rot_x(a_deg)


@dataclass(frozen=True)
class LaserPlane:
    """The laser sheet: ``distance_mm`` ahead of the optical centre, tilted by pitch and roll."""

    distance_mm: float = 666.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance_mm) and self.distance_mm > 0):
            raise ValueError(f"laser.distance_mm must be positive (the plane must lie ahead of "
                             f"the camera), got {self.distance_mm}")

    # Cached: the sensing loop asks for these every frame.
    @cached_property
    def rotation(self) -> np.ndarray:
        return rot_y(self.roll_deg) @ rot_x(self.pitch_deg)

    @cached_property
    def normal(self) -> np.ndarray:
        return self.rotation[:, 2].copy()

    @cached_property
    def origin(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.distance_mm])

    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Axes (u right, v up) of the 2-D coordinates the ring is fitted in: the rig's x and
        y-up, so a point's coordinates are its position across the pipe's axis (the projection
        along it). A tilted plane cuts the pipe in an ellipse; projected along the axis it is
        the pipe's circular section again, so a calibrated tilt gives the true diameter. For
        an untilted plane these are the plane's own axes (the nominal case is unchanged)."""
        return np.array([1.0, 0.0, 0.0]), np.array([-0.0, -1.0, -0.0])

    def intersect(self, rays_rig: np.ndarray) -> np.ndarray:
        """Points where rays from the origin meet the plane; NaN where they never do (ahead)."""
        n = self.normal
        denom = rays_rig @ n
        num = float(self.origin @ n)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = num / denom
        s = np.where(s > 0, s, np.nan)
        return rays_rig * s[:, None]


@dataclass(frozen=True)
class SensorGeometry:
    """What the measurement assumes about the rig: camera mounting and laser plane.

    This is the *estimate* (nominal or calibrated) the perception pipeline uses; the scene's
    truth may differ by the calibration error.
    """

    laser: LaserPlane = LaserPlane()
    camera_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @cached_property
    def cam_to_rig(self) -> np.ndarray:
        return rotation_zyx(*self.camera_rotation_deg) @ OCAM_TO_RIG


def pipe_frame(centre_mm, tilt_deg, ovality_angle_deg: float, section_depth: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A pipe's (point on axis, axis dir, major-axis dir, minor-axis dir) in the rig frame;
    ``centre_mm`` (x right, y up) at the section ``section_depth`` ahead, ``tilt_deg`` (pitch
    about x, yaw about y), the major axis at ``ovality_angle_deg`` from x towards y-up."""
    r_tilt = rot_y(tilt_deg[1]) @ rot_x(tilt_deg[0])
    axis = r_tilt @ np.array([0.0, 0.0, 1.0])
    ang = math.radians(ovality_angle_deg)
    # Major axis at ang from x towards y-up; y-up is -y in the rig frame.
    e1 = r_tilt @ np.array([math.cos(ang), -math.sin(ang), 0.0])
    e2 = r_tilt @ np.array([-math.sin(ang), -math.cos(ang), 0.0])
    c = np.array([centre_mm[0], -centre_mm[1], section_depth])
    return c, axis, e1, e2


def plane_cut(frame, semi_axes: tuple[float, float], laser: LaserPlane, n: int) -> np.ndarray:
    """(n, 3) points where ``laser`` cuts the elliptic cylinder of ``frame`` (:func:`pipe_frame`)
    and ``semi_axes``, rig frame, uniform in the ellipse's parametric angle from its major axis
    towards y-up."""
    c, axis, e1, e2 = frame
    a, b = semi_axes
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    u = a * np.cos(t)[:, None] * e1 + b * np.sin(t)[:, None] * e2
    n_vec, d = laser.normal, float(laser.origin @ laser.normal)
    na = float(axis @ n_vec)
    if abs(na) < 1e-9:
        raise ValueError("the laser plane is parallel to the pipe's axis: no ring")
    s = (d - (c + u) @ n_vec) / na
    return c + u + s[:, None] * axis


def round_pipe_ring(diameter_mm: float, centre_mm, laser: LaserPlane, n: int) -> np.ndarray:
    """The ring a straight round pipe of ``diameter_mm`` centred at ``centre_mm`` shows on
    ``laser``: the sensor's model of the scene (what IBVS's desired feature assumes)."""
    frame = pipe_frame(centre_mm, (0.0, 0.0), 0.0, laser.distance_mm)
    return plane_cut(frame, (diameter_mm / 2.0, diameter_mm / 2.0), laser, n)

