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

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from ..sensing.calibration import CalibrationError, calibrate
from ..sensing.camera import OcamCamera
from ..sensing.geometry import SensorGeometry
from ..sensing.target_model import CalibrationTarget, wall_hits
from . import jpeg
from . import realism as rz
from .render import RenderOptions, add_noise, shade_background
from .scene import Pipe, Scene


@dataclass(frozen=True)
class BuiltTarget:
    """The target as built: its drawing (``nominal``, what the calibration assumes) and how far
    the box came out from it. A welded box's two inner widths differ from the drawing and from
    each other (``width_error_mm``: x, y), and the black band's painted edge sits a little off
    its depth on each side (``band_error_mm``: +x, -x, +y, -y). Zero errors: the drawing."""

    nominal: CalibrationTarget = CalibrationTarget()
    width_error_mm: tuple[float, float] = (0.0, 0.0)
    band_error_mm: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name, n in (("width_error_mm", 2), ("band_error_mm", 4)):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != n or not all(np.isfinite(v)):
                raise ValueError(f"target.{name} must be {n} finite numbers, got {v}")
            object.__setattr__(self, name, v)
        if max(np.abs(self.width_error_mm)) >= 0.1 * self.nominal.width_mm or \
                max(np.abs(self.band_error_mm)) >= 0.5 * self.nominal.band_mm:
            raise ValueError("target: width_error_mm / band_error_mm are tolerances, not "
                             "another target (at most 10 % of the width, 50 % of the band)")

    @classmethod
    def draw(cls, nominal: CalibrationTarget, seed) -> BuiltTarget:
        """One box off the line: each width uniform within the drawing's
        +-``width_tolerance_mm``, each side's band edge within +-``band_tolerance_mm``, from
        ``seed`` (an int or a SeedSequence) alone."""
        rng = np.random.default_rng(seed)
        w = rng.uniform(-nominal.width_tolerance_mm, nominal.width_tolerance_mm, 2)
        b = rng.uniform(-nominal.band_tolerance_mm, nominal.band_tolerance_mm, 4)
        return cls(nominal, tuple(w), tuple(b))

    @property
    def halves(self) -> tuple[float, float]:
        """Half the inner widths (x, y), mm."""
        h = self.nominal.half
        return h + self.width_error_mm[0] / 2, h + self.width_error_mm[1] / 2

    @property
    def band_edges(self) -> np.ndarray:
        """(4,) the band edge's depth on each side (+x, -x, +y, -y), mm."""
        return self.nominal.band_mm + np.asarray(self.band_error_mm)

    def to_dict(self) -> dict:
        return {"width_error_x_mm": self.width_error_mm[0], "width_error_y_mm": self.width_error_mm[1],
                **{f"band_error_{s}_mm": v for s, v in zip(("px", "mx", "py", "my"),
                                                            self.band_error_mm, strict=True)}}


def offset_rig(scene: Scene, target: CalibrationTarget) -> np.ndarray:
    """The target frame's origin in the rig frame: on the pipe's axis, at the entrance depth."""
    x, y_up = scene.pipe.centre_mm
    return np.array([x, -y_up, target.entrance_mm])


_SIDE_LEVEL = np.array([182.0, 170.0, 163.0, 188.0])  # +x, -x, +y (floor), -y (roof): lit unevenly
_BAND_LEVEL = 22.0
_FRAME_RGB = np.array([96.0, 74.0, 52.0])  # the brown front frame with the plungers
_MARKER_RGB = np.array([40.0, 70.0, 215.0])


def render_target(camera: OcamCamera, scene: Scene,
                  target: CalibrationTarget | BuiltTarget | None = None,
                  options: RenderOptions | None = None, seed: int = 0) -> np.ndarray:
    """Fisheye frame (H, W, 3) uint8 RGB of the target inside ``scene``'s pipe, seen through
    ``scene``'s true camera mounting, with ``scene``'s laser plane drawing its trace. ``target``:
    its drawing, or the box as built (:class:`BuiltTarget`)."""
    built = target if isinstance(target, BuiltTarget) else BuiltTarget(target or CalibrationTarget())
    target = built.nominal
    hx, hy = built.halves
    band_edge = built.band_edges
    options = options or RenderOptions()
    h, w = camera.height, camera.width
    rays = camera.pixel_rays(1).reshape(-1, 3).astype(np.float64) @ scene.geometry.cam_to_rig.T
    img = np.nan_to_num(shade_background(scene, rays.astype(np.float32), options.far_object),
                        nan=0.0).astype(np.float64)
    t = offset_rig(scene, target)
    o = -t  # the camera in the target frame
    ok = np.isfinite(rays[:, 2]) & (rays[:, 2] > 1e-6)
    s_e = np.where(ok, (t[2]) / np.where(ok, rays[:, 2], 1.0), np.nan)
    p_e = o + s_e[:, None] * rays  # on the entrance plane, target frame
    # The pipe's wall before the entrance plane hides the box (wide rays).
    c, _, _, _ = scene.pipe.frame(scene.laser.distance_mm)
    r_pipe = min(scene.pipe.semi_axes)
    front = ok & (np.hypot(p_e[:, 0] + t[0] - c[0], p_e[:, 1] + t[1] - c[1]) < r_pipe)
    inside = front & (np.abs(p_e[:, 0]) < hx) & (np.abs(p_e[:, 1]) < hy)

    def footprint(field: np.ndarray) -> np.ndarray:
        """Per-pixel change of a smooth field between neighbouring pixels (for coverage)."""
        f = field.reshape(h, w)
        gr, gc = np.gradient(np.where(np.isfinite(f), f, 0.0))
        return np.maximum(np.hypot(gr, gc).ravel(), 1e-6)

    def coverage(signed: np.ndarray) -> np.ndarray:
        return np.clip(0.5 + signed / footprint(signed), 0.0, 1.0)

    # Entrance frame: coverage of the opening (inside the square) against the frame around it.
    open_dist = np.minimum(hx - np.abs(p_e[:, 0]), hy - np.abs(p_e[:, 1]))
    cover_open = np.where(front, coverage(np.where(front, open_dist, 0.0)), 0.0)
    s, hit, side = wall_hits(rays, o, (hx, hy))
    z = hit[:, 2]
    cover_wall = coverage(np.where(inside | front, target.length_mm - z, 0.0))
    wall = _SIDE_LEVEL[side][:, None] * (1.0 - 0.18 * np.clip(z / target.length_mm, 0, 1))[:, None]
    wall = np.repeat(wall, 3, axis=1) * np.array([1.0, 0.99, 0.96])
    band = coverage(z - band_edge[side])[:, None]
    wall = band * wall + (1 - band) * _BAND_LEVEL
    # Markers sit at the corners: the nearest is the one on the hit's own corner.
    dz = np.minimum(np.abs(z - band_edge[side]), np.abs(z - target.length_mm))
    d_marker = np.sqrt((np.abs(hit[:, 0]) - hx) ** 2 + (np.abs(hit[:, 1]) - hy) ** 2 + dz ** 2)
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
    real = options.realism if options.realism is not None and options.realism.any else None
    if power > 0:
        layer = laser.reshape(h, w).astype(np.float32)
        img = img.reshape(h, w, 3)
        if real is not None:
            layer = _realistic_trace(layer, real, seed)
        img += layer[:, :, None] * (np.asarray(options.laser_colour, np.float32) * (1 - options.bloom)
                                    + options.bloom)
    img = img.reshape(h, w, 3)
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if real is not None:  # the camera's own factors; the box is painted: no steel texture
        if real.vignetting:  # optics first, then the sensor's bloom
            img *= rz.vignetting_map(camera, real.vignetting)[..., None]
        if real.saturation:
            hot = int(np.argmax(options.laser_colour))
            excess = np.maximum(img[..., hot] - 255.0, 0.0) * np.float32(rz.BLOOM_SPILL)
            for ch in {0, 1, 2} - {hot}:
                img[..., ch] += excess
    if options.noise_sigma > 0:
        add_noise(img, options.noise_sigma, np.random.default_rng(np.random.SeedSequence(seed)))
    frame = cv2.convertScaleAbs(np.ascontiguousarray(img))
    if real is not None and real.jpeg_quality:
        frame = jpeg.compress(frame, real.jpeg_quality)
    return cv2.bitwise_and(frame, frame, mask=camera.field_mask_u8())


def _realistic_trace(layer: np.ndarray, real, seed: int) -> np.ndarray:
    """The laser's trace on the target with the line's realism: brighter than full well
    (saturation) and grainy (speckle, a window of the bank from the frame's seed)."""
    layer = layer * np.float32(real.saturation_gain)
    if real.speckle:
        bank = rz.speckle_bank(real.speckle)
        start = int(np.random.default_rng([seed, 0x5BEC]).integers(0, len(bank)))
        r, c = np.indices(layer.shape, dtype=np.int64)  # hashed: the pattern never tiles
        at = (start + r * 0x9E3779B1 ^ c * 0x85EBCA77) & (len(bank) - 1)
        layer *= np.maximum(1.0 + bank[at], 0.0)
    return layer


def _snapshot(camera: OcamCamera, truth: SensorGeometry, pipe_diameter_mm: float,
              noise_sigma: float, truth_camera: OcamCamera | None, refine_lens: bool):
    scene = Scene(pipe=Pipe(pipe_diameter_mm), laser=truth.laser,
                  camera_rotation_deg=truth.camera_rotation_deg)
    target = CalibrationTarget.for_pipe(pipe_diameter_mm)
    image = render_target(truth_camera or camera, scene, target, RenderOptions(noise_sigma=noise_sigma),
                          seed=0)
    try:
        return calibrate(image, camera, target, refine_lens=refine_lens)
    except CalibrationError as exc:
        raise ValueError(f"snapshot calibration failed: {exc}") from None


@lru_cache(maxsize=32)
def snapshot_calibration(camera: OcamCamera, truth: SensorGeometry, pipe_diameter_mm: float,
                         noise_sigma: float, truth_camera: OcamCamera | None = None) -> SensorGeometry:
    """Calibrate on one image of the target, centred in the pipe, taken through the true rig
    and lens (``truth_camera``, default ``camera``) and fitted with the sensor's ``camera``
    (the same for every episode with that rig, hence cached). Raises ValueError when the
    calibration fails (the episode is then recorded as failed)."""
    return _snapshot(camera, truth, pipe_diameter_mm, noise_sigma, truth_camera, False).geometry


@lru_cache(maxsize=32)
def snapshot_lens_calibration(camera: OcamCamera, truth: SensorGeometry, pipe_diameter_mm: float,
                              noise_sigma: float, truth_camera: OcamCamera | None = None,
                              ) -> tuple[SensorGeometry, OcamCamera]:
    """:func:`snapshot_calibration` that also refines the lens (``refine_lens=True``): the
    geometry and the refined camera the sensor then measures with."""
    result = _snapshot(camera, truth, pipe_diameter_mm, noise_sigma, truth_camera, True)
    return result.geometry, result.camera
