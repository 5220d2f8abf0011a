"""Scene geometry: the pipe, the laser plane, the camera's mounting, and the ring they make.

Frames
------
*Rig frame* (internal, right-handed, OpenCV-like): origin at the camera's optical centre,
x to the right, y **down**, z forward along the nominal optical axis, in mm.
*Reported* coordinates (pipe centres, measurements) are ``(x, y)`` with x to the right and
y **up**, as in the seed (facts.md): ``y_up = -y_rig``.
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

from .camera import OcamCamera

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
class Pipe:
    """The pipe's inner surface. ``centre_mm`` is (x right, y up) at the measured section."""

    diameter_mm: float = 1220.0
    centre_mm: tuple[float, float] = (0.0, 0.0)
    tilt_deg: tuple[float, float] = (0.0, 0.0)  # (pitch about x, yaw about y)
    ovality: float = 0.0
    ovality_angle_deg: float = 0.0
    far_end_mm: float = 2500.0  # open end ahead of the camera, along the axis from the section
    near_end_mm: float = 1500.0  # open end behind the camera

    def __post_init__(self) -> None:
        if not (math.isfinite(self.diameter_mm) and self.diameter_mm > 0):
            raise ValueError(f"pipe.diameter_mm must be positive, got {self.diameter_mm}")
        if not 0 <= self.ovality < 0.5:
            raise ValueError(f"pipe.ovality must lie in [0, 0.5), got {self.ovality}")
        if not all(math.isfinite(v) for v in (*self.centre_mm, *self.tilt_deg)):
            raise ValueError("pipe.centre_mm and pipe.tilt_deg must be finite")

    @property
    def radius_mm(self) -> float:
        return self.diameter_mm / 2.0

    @property
    def semi_axes(self) -> tuple[float, float]:
        r = self.radius_mm
        return r * (1 + self.ovality), r * (1 - self.ovality)

    def frame(self, section_depth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(point on axis, axis dir, major-axis dir, minor-axis dir) in the rig frame."""
        r_tilt = rot_y(self.tilt_deg[1]) @ rot_x(self.tilt_deg[0])
        axis = r_tilt @ np.array([0.0, 0.0, 1.0])
        ang = math.radians(self.ovality_angle_deg)
        # Major axis at ang from x towards y-up; y-up is -y in the rig frame.
        e1 = r_tilt @ np.array([math.cos(ang), -math.sin(ang), 0.0])
        e2 = r_tilt @ np.array([-math.sin(ang), -math.cos(ang), 0.0])
        c = np.array([self.centre_mm[0], -self.centre_mm[1], section_depth])
        return c, axis, e1, e2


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


@dataclass(frozen=True)
class Scene:
    """The true scene the renderer draws: pipe, laser plane, camera mounting, blockers.

    ``occluded_arcs_deg`` are azimuth intervals ``(start, end)`` of the pipe's section (from x
    towards y-up, degrees) where a roller, weld bead or other blocker hides the ring.
    """

    pipe: Pipe = Pipe()
    laser: LaserPlane = LaserPlane()
    camera_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    occluded_arcs_deg: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        r_min = min(self.pipe.semi_axes)
        if math.hypot(*self.pipe.centre_mm) >= r_min:
            raise ValueError(f"pipe.centre_mm {self.pipe.centre_mm} puts the camera outside the pipe "
                             f"(inner radius {r_min:.1f} mm)")

    @property
    def geometry(self) -> SensorGeometry:
        """The true sensor geometry (what a perfect calibration would recover)."""
        return SensorGeometry(self.laser, self.camera_rotation_deg)

    def wall_coordinates(self, points_rig: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth about the axis in deg, from x towards y-up; axial position from the section)."""
        c, axis, _, _ = self.pipe.frame(self.laser.distance_mm)
        r_tilt = rot_y(self.pipe.tilt_deg[1]) @ rot_x(self.pipe.tilt_deg[0])
        ex, ey_up = r_tilt[:, 0], -r_tilt[:, 1]
        rel = points_rig - c
        phi = np.degrees(np.arctan2(rel @ ey_up, rel @ ex)) % 360.0
        return phi, rel @ axis

    def occluded(self, azimuth_deg: np.ndarray) -> np.ndarray:
        hidden = np.zeros(np.shape(azimuth_deg), bool)
        for start, end in self.occluded_arcs_deg:
            span = (end - start) % 360.0
            hidden |= ((np.asarray(azimuth_deg) - start) % 360.0) <= span
        return hidden

    def ring(self, n: int = 3600) -> np.ndarray:
        """(n, 3) exact intersection of the laser plane with the pipe's inner wall, rig frame.

        Sampled uniformly in the ellipse's parametric angle, from its major axis towards y-up.
        """
        c, axis, e1, e2 = self.pipe.frame(self.laser.distance_mm)
        a, b = self.pipe.semi_axes
        t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        u = a * np.cos(t)[:, None] * e1 + b * np.sin(t)[:, None] * e2
        n_vec, d = self.laser.normal, float(self.laser.origin @ self.laser.normal)
        na = float(axis @ n_vec)
        if abs(na) < 1e-9:
            raise ValueError("the laser plane is parallel to the pipe's axis: no ring")
        s = (d - (c + u) @ n_vec) / na
        return c + u + s[:, None] * axis

    def visible_ring(self, camera: OcamCamera, n: int = 3600) -> tuple[np.ndarray, np.ndarray]:
        """Ring points (rig frame) and a mask of those inside the field and not occluded."""
        pts = self.ring(n)
        rays_cam = pts @ self.geometry.cam_to_rig  # rig -> camera is the transpose
        off_axis = np.arccos(np.clip(-rays_cam[:, 2] / np.linalg.norm(rays_cam, axis=1), -1, 1))
        visible = off_axis <= camera.half_fov
        az, _ = self.wall_coordinates(pts)
        return pts, visible & ~self.occluded(az)

    def true_centre_mm(self) -> tuple[float, float]:
        """Where the pipe's axis crosses the laser plane, reported (x, y-up)."""
        c, axis, _, _ = self.pipe.frame(self.laser.distance_mm)
        n_vec, d = self.laser.normal, float(self.laser.origin @ self.laser.normal)
        s = (d - c @ n_vec) / float(axis @ n_vec)
        p = c + s * axis
        return float(p[0]), float(-p[1])
