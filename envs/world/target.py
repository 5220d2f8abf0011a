"""The calibration target's fisheye image (the paper's Fig. 4), and a snapshot calibration on it.

A square box, open at both ends, sits inside the pipe; plungers at its edges press on the wall,
so the box's axis *is* the pipe's axis and its centre the pipe's centre. Its four inner sides
are white with a black band at the entrance; blue markers sit at the inner corners where the
band ends and at the far end; the laser plane draws a square trace on the four sides.

Target frame: the rig's axes (x right, y down, z forward along the pipe's axis; the box is
mounted level, so its sides are horizontal and vertical), origin at the centre of the
entrance opening, ``offset_rig`` from the camera. A point is on a side when
``|x| = width / 2`` or ``|y| = width / 2`` with ``0 <= z <= length``.

The image goes through the same pipeline as the pipe's: optical blur, sensor noise, black
outside the lens's field. Edges are anti-aliased analytically (each pixel's coverage from the
signed distance to the edge over the pixel's footprint) so their sub-pixel position is real.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from ..sensing.calibration import CalibrationError, calibrate
from ..sensing.camera import OcamCamera
from ..sensing.geometry import SensorGeometry
from ..sensing.target_model import CalibrationTarget, wall_hits
from .render import RenderOptions, add_noise, shade_background
from .scene import Pipe, Scene


def offset_rig(scene: Scene, target: CalibrationTarget) -> np.ndarray:
    """The target frame's origin in the rig frame: on the pipe's axis, at the entrance depth."""
    x, y_up = scene.pipe.centre_mm
    return np.array([x, -y_up, target.entrance_mm])


_SIDE_LEVEL = np.array([182.0, 170.0, 163.0, 188.0])  # +x, -x, +y (floor), -y (roof): lit unevenly
_BAND_LEVEL = 22.0
_FRAME_RGB = np.array([96.0, 74.0, 52.0])  # the brown front frame with the plungers
_MARKER_RGB = np.array([40.0, 70.0, 215.0])


def render_target(camera: OcamCamera, scene: Scene, target: CalibrationTarget | None = None,
                  options: RenderOptions | None = None, seed: int = 0) -> np.ndarray:
    """Fisheye frame (H, W, 3) uint8 RGB of the target inside ``scene``'s pipe, seen through
    ``scene``'s true camera mounting, with ``scene``'s laser plane drawing its trace."""
    target = target or CalibrationTarget()
    options = options or RenderOptions()
    h, w = camera.height, camera.width
    rays = camera.pixel_rays(1).reshape(-1, 3).astype(np.float64) @ scene.geometry.cam_to_rig.T
    img = np.nan_to_num(shade_background(scene, rays.astype(np.float32), options.far_object),
                        nan=0.0).astype(np.float64)
    t = offset_rig(scene, target)
    o = -t  # the camera in the target frame
    hw = target.half
    ok = np.isfinite(rays[:, 2]) & (rays[:, 2] > 1e-6)
    s_e = np.where(ok, (t[2]) / np.where(ok, rays[:, 2], 1.0), np.nan)
    p_e = o + s_e[:, None] * rays  # on the entrance plane, target frame
    # The pipe's wall before the entrance plane hides the box (wide rays).
    c, _, _, _ = scene.pipe.frame(scene.laser.distance_mm)
    r_pipe = min(scene.pipe.semi_axes)
    front = ok & (np.hypot(p_e[:, 0] + t[0] - c[0], p_e[:, 1] + t[1] - c[1]) < r_pipe)
    inside = front & (np.abs(p_e[:, 0]) < hw) & (np.abs(p_e[:, 1]) < hw)

    def footprint(field: np.ndarray) -> np.ndarray:
        """Per-pixel change of a smooth field between neighbouring pixels (for coverage)."""
        f = field.reshape(h, w)
        gr, gc = np.gradient(np.where(np.isfinite(f), f, 0.0))
        return np.maximum(np.hypot(gr, gc).ravel(), 1e-6)

    def coverage(signed: np.ndarray) -> np.ndarray:
        return np.clip(0.5 + signed / footprint(signed), 0.0, 1.0)

    # Entrance frame: coverage of the opening (inside the square) against the frame around it.
    open_dist = hw - np.maximum(np.abs(p_e[:, 0]), np.abs(p_e[:, 1]))
    cover_open = np.where(front, coverage(np.where(front, open_dist, 0.0)), 0.0)
    s, hit, side = wall_hits(rays, o, hw)
    z = hit[:, 2]
    cover_wall = coverage(np.where(inside | front, target.length_mm - z, 0.0))
    wall = _SIDE_LEVEL[side][:, None] * (1.0 - 0.18 * np.clip(z / target.length_mm, 0, 1))[:, None]
    wall = np.repeat(wall, 3, axis=1) * np.array([1.0, 0.99, 0.96])
    band = coverage(z - target.band_mm)[:, None]
    wall = band * wall + (1 - band) * _BAND_LEVEL
    # Markers sit at the corners: the nearest is the one on the hit's own corner.
    dz = np.minimum(np.abs(z - target.band_mm), np.abs(z - target.length_mm))
    d_marker = np.sqrt((np.abs(hit[:, 0]) - hw) ** 2 + (np.abs(hit[:, 1]) - hw) ** 2 + dz ** 2)
    m = coverage(target.marker_radius_mm - d_marker)[:, None]
    wall = m * _MARKER_RGB + (1 - m) * wall
    laser = np.zeros(len(rays))
    power = options.laser_power * options.laser_power_scale if options.laser_on else 0.0
    if power > 0:
        n, d = scene.laser.normal, float(scene.laser.origin @ scene.laser.normal)
        delta = (hit + t) @ n - d
        laser = power * np.exp(-0.5 * (delta / options.sheet_sigma_mm) ** 2)
        laser = np.where(z > 0, laser, 0.0) * cover_wall
    beyond = img  # what the far opening shows: the pipe and the hangar behind the box
    box = cover_wall[:, None] * wall + (1 - cover_wall[:, None]) * beyond
    opened = cover_open[:, None] * box + (1 - cover_open[:, None]) * _FRAME_RGB
    img = np.where(front[:, None], opened, img).astype(np.float32)
    blur = options.blur_sigma_px * min(h, w) / 1920.0
    if power > 0:
        layer = laser.reshape(h, w).astype(np.float32)
        img = img.reshape(h, w, 3)
        img += layer[:, :, None] * (np.asarray(options.laser_colour, np.float32) * (1 - options.bloom)
                                    + options.bloom)
    img = img.reshape(h, w, 3)
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if options.noise_sigma > 0:
        add_noise(img, options.noise_sigma, np.random.default_rng(np.random.SeedSequence(seed)))
    frame = cv2.convertScaleAbs(np.ascontiguousarray(img))
    return cv2.bitwise_and(frame, frame, mask=camera.field_mask_u8())


@lru_cache(maxsize=32)
def snapshot_calibration(camera: OcamCamera, truth: SensorGeometry, pipe_diameter_mm: float,
                         noise_sigma: float, truth_camera: OcamCamera | None = None) -> SensorGeometry:
    """Calibrate on one image of the target, centred in the pipe, taken through the true rig
    and lens (``truth_camera``, default ``camera``) and fitted with the sensor's ``camera``
    (the same for every episode with that rig, hence cached). Raises ValueError when the
    calibration fails (the episode is then recorded as failed)."""
    scene = Scene(pipe=Pipe(pipe_diameter_mm), laser=truth.laser,
                  camera_rotation_deg=truth.camera_rotation_deg)
    target = CalibrationTarget.for_pipe(pipe_diameter_mm)
    image = render_target(truth_camera or camera, scene, target, RenderOptions(noise_sigma=noise_sigma),
                          seed=0)
    try:
        return calibrate(image, camera, target).geometry
    except CalibrationError as exc:
        raise ValueError(f"snapshot calibration failed: {exc}") from None

