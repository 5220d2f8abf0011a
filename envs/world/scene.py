"""The true scene: the pipe (an elliptic cylinder, possibly tilted) and what the renderer draws.

Frames and the pipe's parametrisation are those of ``sensing.geometry``: the pipe's centre is
given (x right, y up, mm) where its axis crosses the nominal laser plane, the section the sensor
measures; ovality ``o`` gives semi-axes ``R (1 + o)`` and ``R (1 - o)``, the first at
``ovality_angle_deg`` from x towards y-up; the axis is ``Ry(yaw) Rx(pitch) @ (0, 0, 1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sensing.camera import OcamCamera
from ..sensing.geometry import LaserPlane, SensorGeometry, pipe_frame, plane_cut, rot_x, rot_y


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
        return pipe_frame(self.centre_mm, self.tilt_deg, self.ovality_angle_deg, section_depth)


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
        return plane_cut(self.pipe.frame(self.laser.distance_mm), self.pipe.semi_axes, self.laser, n)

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
