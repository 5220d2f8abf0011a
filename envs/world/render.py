"""Fisheye image synthesis: a shaded pipe interior with the laser ring, as the seed's camera sees it.

The frame is physically placed, not painted: every pixel's ray is intersected with the pipe's
wall, the laser's brightness is a Gaussian in the hit point's distance to the laser *sheet*
(so the ring's width, blur and saturation follow from the geometry), and noise is added last.
Speed comes from doing the expensive parts only where they matter: the diffuse background is
shaded on a coarse grid and upsampled, the laser only in a band around the projected ring
(supersampled there, so sub-pixel positions are not aliased).

Images are ``(H, W, 3)`` uint8 **RGB**, row 0 at the top, black outside the lens's field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import cv2
import numpy as np

from ..sensing.camera import OcamCamera
from ..sensing.geometry import rot_x, rot_y
from ..sensing.lens_kernels import cam2world_vector, world2cam_vector
from . import band_bytes, jpeg, noise, raster, realistic
from . import realism as rz
from .noise import add_noise
from .realism import Realism
from .scene import Pipe, Scene


@dataclass(frozen=True)
class RenderOptions:
    """How a frame looks. Defaults give a clean, slightly noisy frame like the seed's.

    laser_colour: RGB in [0, 1]; the laser adds ``laser_power * colour`` DN at the sheet's
        centre (more than 255 saturates, as real lines do), ``bloom`` of it to every channel.
    sheet_sigma_mm: Gaussian half-thickness of the laser sheet on the wall.
    blur_sigma_px: optical blur (Gaussian PSF) of the laser line, in pixels at 1920 px and
        scaled with resolution.
    noise_sigma: sensor noise (DN), Gaussian, independent per pixel and channel. Frames draw it
        as a randomly shifted, sign-flipped window of a fixed bank of Gaussian samples (drawing
        11 M fresh normals per 1920 px frame would cost more than the rest of the frame).
    glare_spots: specular highlights on the wall; ``reflection_ring``: strength of a faint second
        ring reflected ``reflection_offset_mm`` further along the pipe; ``far_object``: a bright
        red object seen through the pipe's far opening (a distractor for colour segmentation).
    laser_power_scale: a fault knob (laser power drop); ``laser_on`` switches the laser.
    realism: the realism factors (``realism.py``; None or all off: a clean frame). Frames with
        realism come from :class:`FrameRenderer`, also through :func:`render_frame`.
    """

    laser_colour: tuple[float, float, float] = (1.0, 0.0, 0.0)
    laser_power: float = 320.0
    laser_power_scale: float = 1.0
    laser_on: bool = True
    bloom: float = 0.06
    sheet_sigma_mm: float = 2.5
    blur_sigma_px: float = 0.8
    noise_sigma: float = 2.5
    glare_spots: int = 0
    reflection_ring: float = 0.0
    reflection_offset_mm: float = 180.0
    far_object: bool = False
    supersample: int | None = None  # laser samples per pixel side; None: 2 where the line is thin
    realism: Realism | None = None

    def __post_init__(self) -> None:
        if self.sheet_sigma_mm <= 0:
            raise ValueError(f"render.sheet_sigma_mm must be positive, got {self.sheet_sigma_mm}")
        if self.noise_sigma < 0:
            raise ValueError(f"render.noise_sigma must be >= 0, got {self.noise_sigma}")
        if self.supersample is not None and self.supersample < 1:
            raise ValueError(f"render.supersample must be >= 1, got {self.supersample}")


def shade_background(scene: Scene, rays: np.ndarray, far_object: bool,
                      rotation: np.ndarray | None = None) -> np.ndarray:
    """Diffuse radiance (float32 RGB, DN; 0 outside the field) of the pipe interior and what
    lies beyond its ends, along rays of any shape (..., 3), rig-frame or turned into it by
    ``rotation`` (e.g. the camera's ``cam_to_rig``): see ``raster.shade_background``."""
    pipe = scene.pipe
    c, axis, e1, e2 = pipe.frame(scene.laser.distance_mm)
    a, b = pipe.semi_axes
    q0 = np.array([-(e1 @ c) / a, -(e2 @ c) / b])
    out = raster.shade_background(np.ascontiguousarray(rays.reshape(-1, 3)),
                                  np.eye(3) if rotation is None else np.ascontiguousarray(rotation),
                                  np.stack([e1, e2, axis]), np.array([a, b], float), q0,
                                  float(pipe.far_end_mm), float(pipe.near_end_mm), bool(far_object))
    return out.reshape(rays.shape)


def _band_mask(camera: OcamCamera, scene: Scene, half_width: int) -> tuple[np.ndarray, tuple]:
    """uint8 mask (1 = band) of the pixels within ``half_width`` of the projected ring, cropped to
    the ring's bounding box, and the box's corner."""
    pts = scene.ring(max(360, camera.width // 3))  # chords stay within 0.01 px of the ring
    rc = camera.world2cam(pts @ scene.geometry.cam_to_rig)
    ok = np.isfinite(rc[:, 0])
    if not np.any(ok):
        return np.zeros((0, 0), np.uint8), (0, 0)
    r0 = max(int(np.floor(np.nanmin(rc[:, 0]))) - half_width - 1, 0)
    c0 = max(int(np.floor(np.nanmin(rc[:, 1]))) - half_width - 1, 0)
    r1 = min(int(np.ceil(np.nanmax(rc[:, 0]))) + half_width + 2, camera.height)
    c1 = min(int(np.ceil(np.nanmax(rc[:, 1]))) + half_width + 2, camera.width)
    if r1 <= r0 or c1 <= c0:
        return np.zeros((0, 0), np.uint8), (0, 0)
    mask = np.zeros((r1 - r0, c1 - c0), np.uint8)
    # Polyline through consecutive finite points (cv2 wants (x, y) = (col, row)).
    runs = np.split(np.arange(len(rc)), np.nonzero(~ok)[0])
    closed = bool(ok.all())
    for run in runs:
        run = run[ok[run]]
        if run.size < 2:
            continue
        xy = np.round((rc[run][:, ::-1] - (r0, c0)[::-1]) * 4).astype(np.int32)
        cv2.polylines(mask, [xy], closed, 1, thickness=2 * half_width + 1, lineType=cv2.LINE_8, shift=2)
    return mask, (r0, c0)


def _ring_spread_px(camera: OcamCamera, scene: Scene, shift_mm: float) -> float:
    """Largest image displacement (px) of ring points moved ``shift_mm`` along the pipe's axis."""
    pts = scene.ring(180)
    _, axis, _, _ = scene.pipe.frame(scene.laser.distance_mm)
    cam = scene.geometry.cam_to_rig
    a = camera.world2cam((pts - shift_mm * axis) @ cam)
    b = camera.world2cam((pts + shift_mm * axis) @ cam)
    d = np.linalg.norm(a - b, axis=1) / 2
    return float(np.nanmax(d)) if np.isfinite(d).any() else 0.0


BAND_SIGMAS = raster.BAND_SIGMAS


def _line_half_width(spread_px: float, blur: float) -> int:
    """Band half-width (px) that holds the laser line: BAND_SIGMAS of the sheet, imaged, plus blur."""
    return int(math.ceil(spread_px + 2.5 * blur + 1.5))


def shading_cell_px(height: int, width: int) -> int:
    """Side (px) of the grid cells the diffuse background is shaded on, then upsampled: it is
    smooth. A grid of at most 320 cells across, and cells of at least 4 px: at 640 px, 4 px
    cells are within 2 DN of per-pixel shading on 99 % of the field (2 px cells: 1 DN; the noise
    is 2.5 DN) at a quarter of the cost; only the far opening's sharp rim is smeared, as at any
    cell size."""
    return max(4, min(height, width) // 320)


def render_frame(camera: OcamCamera, scene: Scene, options: RenderOptions | None = None,
                 seed: int | np.random.SeedSequence = 0,
                 velocity_mm_s: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Render one fisheye frame of ``scene`` through ``camera``: (H, W, 3) uint8 RGB.

    Deterministic for a given ``seed``; noise and distractor placement use separate streams.
    With realism on, the frame is a fresh :class:`FrameRenderer`'s first (``velocity_mm_s``:
    the pipe's, for motion blur).
    """
    options = options or RenderOptions()
    if options.realism is not None and options.realism.any:
        return FrameRenderer(camera).render(scene, options, seed, velocity_mm_s).copy()
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    noise_rng, distractor_rng = (np.random.default_rng(s) for s in seq.spawn(2))
    h, w = camera.height, camera.width
    step = shading_cell_px(h, w)
    bg = shade_background(scene, camera.pixel_rays(step), options.far_object,
                           scene.geometry.cam_to_rig)
    img = cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR) if step > 1 else bg
    img = np.ascontiguousarray(img, dtype=np.float32)

    blur = options.blur_sigma_px * min(h, w) / 1920.0
    power = options.laser_power * options.laser_power_scale if options.laser_on else 0.0
    if power > 0:
        _draw_laser(camera, scene, options, img, power, blur)
    if options.glare_spots:
        _draw_glare(camera, img, options.glare_spots, distractor_rng)
    if options.noise_sigma > 0:
        add_noise(img, options.noise_sigma, noise_rng)
    # Round and saturate to uint8 (7x faster than clip + astype); the walls are never near 0 DN,
    # so folding negative values (abs) touches only the black surround, masked next.
    frame = cv2.convertScaleAbs(img)
    return cv2.bitwise_and(frame, frame, mask=camera.field_mask_u8())  # black outside the field


def _band_pixels(camera: OcamCamera, scene: Scene, options: RenderOptions, blur: float):
    """Rows and columns of the pixels that can hold laser light, and the line's scale.

    Returns ``(rows, cols, spread)``, ``spread`` the image size (px) of BAND_SIGMAS sheet sigmas.
    """
    spread = _ring_spread_px(camera, scene, BAND_SIGMAS * options.sheet_sigma_mm)
    mask, (r0, c0) = _band_mask(camera, scene, _line_half_width(spread, blur))
    if mask.size == 0:
        return np.zeros(0, int), np.zeros(0, int), spread
    pts = cv2.findNonZero(mask)
    if pts is None:
        return np.zeros(0, int), np.zeros(0, int), spread
    pts = pts.reshape(-1, 2)  # (x, y) = (col, row)
    return pts[:, 1] + r0, pts[:, 0] + c0, spread


def _supersampling(options: RenderOptions, spread: float) -> int:
    # Point samples of a line narrower than ~1 px alias (sub-pixel bias): supersample those.
    # (At 1920 px the sheet images 1.15 px wide: 1 and 2 samples measure the same, 0.006 mm.)
    return options.supersample or (2 if spread / BAND_SIGMAS < 1.0 else 1)


def _laser_light(scene: Scene, options: RenderOptions, rays_cam: np.ndarray,
                 sheet_sigma_mm: float) -> np.ndarray:
    """Laser irradiance (0..1 at the sheet's centre) along camera rays (n, k, 3), mean over k.

    The hot path of the renderer: one matrix product gives every projection the wall hit and
    the sheet distance need (hit point ``p = s * ray``, so ``n . p = s (n . ray)``).
    """
    n, k = rays_cam.shape[:2]
    pipe = scene.pipe
    c, axis, e1, e2 = pipe.frame(scene.laser.distance_mm)
    a, b = pipe.semi_axes
    normal, d = scene.laser.normal, float(scene.laser.origin @ scene.laser.normal)
    proj = np.column_stack([e1 / a, e2 / b, normal, axis])  # rig-frame projections
    rays = rays_cam.reshape(-1, 3)
    m = rays @ (scene.geometry.cam_to_rig.T @ proj).astype(np.float32)
    q0 = np.array([-(e1 @ c) / a, -(e2 @ c) / b], np.float32)
    qx, qy = m[:, 0], m[:, 1]
    qa = qx * qx + qy * qy
    qb = qx * q0[0] + qy * q0[1]
    qc = float(q0 @ q0) - 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (np.sqrt(np.maximum(qb * qb - qa * qc, 0.0)) - qb) / qa
    delta = s * m[:, 2] - d
    inv = np.float32(-0.5 / sheet_sigma_mm**2)
    light = np.exp(delta * delta * inv)
    if options.reflection_ring > 0:
        delta2 = delta - np.float32(options.reflection_offset_mm)
        light += np.float32(options.reflection_ring) * np.exp(delta2 * delta2 * inv)
    beyond = s * m[:, 3] > pipe.far_end_mm  # axial distance from the camera
    light[beyond | ~np.isfinite(light)] = 0.0
    if scene.occluded_arcs_deg:
        az, _ = scene.wall_coordinates(rays.astype(float) @ scene.geometry.cam_to_rig.T * s[:, None])
        light[scene.occluded(az)] = 0.0
    return light.reshape(n, k).mean(axis=1)


def _laser_colour(options: RenderOptions, power: float) -> np.ndarray:
    return np.asarray(options.laser_colour, np.float32) * power + options.bloom * power


def _draw_laser(camera, scene, options, img, power, blur) -> None:
    rows, cols, spread = _band_pixels(camera, scene, options, blur)
    if rows.size == 0:
        return
    k = _supersampling(options, spread)
    offs = (np.arange(k) + 0.5) / k - 0.5
    dr, dc = np.meshgrid(offs, offs, indexing="ij")
    sub = np.column_stack([(rows[:, None] + dr.ravel()).ravel(), (cols[:, None] + dc.ravel()).ravel()])
    light = _laser_light(scene, options, camera.cam2world(sub).reshape(len(rows), k * k, 3),
                         options.sheet_sigma_mm)
    r0, c0 = rows.min(), cols.min()
    layer = np.zeros((rows.max() - r0 + 1, cols.max() - c0 + 1), np.float32)
    layer[rows - r0, cols - c0] = light
    if blur > 0:
        layer = cv2.GaussianBlur(layer, (0, 0), blur)
    view = img[r0:r0 + layer.shape[0], c0:c0 + layer.shape[1]]
    view += layer[..., None] * _laser_colour(options, power)


_NO_SPANS = np.zeros((0, 3), np.int32)
_NO_PIXELS = np.zeros((0, 3), np.uint8)


def kernel_inputs(cam: OcamCamera, scene: Scene, options: RenderOptions) -> dict:
    """What ``raster.paint_ring`` takes that stays fixed while only the pipe's centre moves."""
    pipe, laser = scene.pipe, scene.laser
    n = max(360, cam.width // 3)  # chords stay within 0.01 px of the ring
    _, axis, e1, e2 = pipe.frame(laser.distance_mm)
    a, b = pipe.semi_axes
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    shape = a * np.cos(t)[:, None] * e1 + b * np.sin(t)[:, None] * e2  # as Scene.ring
    r_tilt = rot_y(pipe.tilt_deg[1]) @ rot_x(pipe.tilt_deg[0])
    ex, ey_up = r_tilt[:, 0], -r_tilt[:, 1]  # azimuth axes, as Scene.wall_coordinates
    normal = laser.normal
    d = float(laser.origin @ normal)
    along = float(axis @ normal)
    if abs(along) < 1e-9:
        raise ValueError("the laser plane is parallel to the pipe's axis: no ring")
    blur = options.blur_sigma_px * min(cam.height, cam.width) / 1920.0
    cam_to_rig = np.ascontiguousarray(scene.geometry.cam_to_rig)
    proj = cam_to_rig.T @ np.column_stack([e1 / a, e2 / b, normal, axis, ex, ey_up])
    params = np.array([0.0, 0.0, 0.0, d, 0.0, pipe.far_end_mm, options.reflection_ring,
                       options.reflection_offset_mm, 0.0, 0.0])
    return {
        "ring": np.ascontiguousarray(np.column_stack([shape, shape @ normal])),
        "scene": np.concatenate([axis, normal, e1 / a, e2 / b, ex, ey_up,
                                 [laser.distance_mm, d, along, options.sheet_sigma_mm, blur]]),
        "cam_to_rig": cam_to_rig, "w2c": world2cam_vector(cam),
        "invpol": np.asarray(cam.invpol, float), "lens": cam2world_vector(cam),
        "proj": np.ascontiguousarray(proj), "params": params,
        "arcs": np.array([(s, (e - s) % 360.0) for s, e in scene.occluded_arcs_deg],
                         float).reshape(-1, 2),
    }


_PIPE_LOOK = tuple(f.name for f in fields(Pipe) if f.name != "centre_mm")
_SCENE_LOOK = tuple(f.name for f in fields(Scene) if f.name != "pipe")


_PLAIN_LOOK = (np.zeros((0, 0, 3), np.float32), realistic.NO_SPECKLE, 0, 0.0, realistic.NO_SEAM)


class FrameRenderer:
    """Renders a camera's frame sequence incrementally: the environment's renderer.

    The expensive, slowly changing part, the diffuse background with its distractors and a
    full frame of noise, is redrawn only when the pipe moved more than ``refresh_mm`` since
    the last redraw, or anything else about the scene or the look changed. Every frame then
    redraws exactly, with fresh noise, the pixels of this frame's laser band, and puts the last
    frame's band back as the redraw left it; pixels outside the band keep the redraw's values.
    The optical blur of the line is folded into the sheet's width (at the ring's image scale)
    instead of filtering the image.

    Realism (``options.realism``): the redraw adds the wall's texture and seam stripe, the
    stray laser light, vignetting and the auto-exposure's gain to the background (all at the
    redraw's pipe position, like the rest of the background) and JPEG-compresses the frame;
    every frame then paints the line through the same texture, vignetting and gain, with the
    bead, speckle, motion blur and blooming, and recompresses the 16 x 16 blocks its band and
    the last one touch.

    ``render`` returns the renderer's own buffer: it is overwritten by the next call (copy it
    to keep it; do not draw on it, or the drawing outlives the frame).
    """

    def __init__(self, camera: OcamCamera, refresh_mm: float = 20.0):
        self.camera = camera
        self.refresh_mm = refresh_mm
        self._key = None
        self._centre = np.zeros(2)
        self._clean: np.ndarray | None = None  # background radiance, float, no noise
        self._frame: np.ndarray | None = None
        self._out: np.ndarray | None = None  # the JPEG-compressed frame, with realism's JPEG
        self._spans = _NO_SPANS  # the last frame's laser band, as row spans
        self._saved = _NO_PIXELS  # its pixels as the redraw left them
        self._look_arrays = _PLAIN_LOOK
        self._exposure = (0.0, 1.0)  # auto-exposure: the reference level and the gain
        self.redraws = 0

    def render(self, scene: Scene, options: RenderOptions, seed,
               velocity_mm_s: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        cam = self.camera
        seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        real = options.realism if options.realism is not None and options.realism.any else None
        key = self._look(scene, options)
        centre = scene.pipe.centre_mm
        if (self._clean is None or key != self._key
                or math.hypot(centre[0] - self._centre[0], centre[1] - self._centre[1])
                > self.refresh_mm):
            if key != self._key:
                self._inputs = kernel_inputs(cam, scene, options)
            noise_rng, distractor_rng = (np.random.default_rng(s) for s in seq.spawn(2))
            self._redraw(scene, options, noise_rng, distractor_rng)
            self._key, self._centre = key, centre
        power = options.laser_power * options.laser_power_scale if options.laser_on else 0.0
        last = self._spans
        if power <= 0:
            band_bytes.restore_spans(self._frame, self._saved, self._spans)
            self._spans, self._saved = _NO_SPANS, _NO_PIXELS
            return self._compressed(real, last)
        # The band's noise starts at a random offset of its bank (the frame's own stream; the
        # redraw's streams are spawned from the same seed only when a redraw happens).
        noise_key = int(seq.generate_state(1)[0]) & (raster.NOISE_BANK_SIZE - 1)
        k = self._inputs
        look, smear = _PLAIN_LOOK, np.zeros(2)
        if real is not None:
            gain_map, speckle, _, spill, seam = self._look_arrays
            look = (gain_map, speckle, rz.speckle_key(centre), spill, seam)
            power *= real.saturation_gain
            smear = np.asarray(velocity_mm_s, float) * real.exposure_s
        self._spans, self._saved = raster.paint_ring(
            self._frame, self._clean, self._spans, self._saved, np.asarray(centre, float),
            k["ring"], k["scene"], k["cam_to_rig"], k["w2c"], k["invpol"], k["lens"],
            cam.ss_array, k["proj"], k["params"], k["arcs"], _laser_colour(options, power),
            noise.band_noise_bank(), noise_key, options.noise_sigma, options.supersample or 0,
            smear, look)
        return self._compressed(real, last)

    def _compressed(self, real: Realism | None, last_spans: np.ndarray) -> np.ndarray:
        """The frame as sent: JPEG's blocks redone where this band or the last one lay."""
        if real is None or not real.jpeg_quality:
            return self._frame
        h, w = self._frame.shape[:2]
        flags = np.zeros(((h + 15) // 16, (w + 15) // 16), np.bool_)
        jpeg.flag_spans(flags, last_spans)
        jpeg.flag_spans(flags, self._spans)
        jpeg.compress_mcus(self._frame, self._out, flags, jpeg.quant_tables(real.jpeg_quality),
                           jpeg.DCT, jpeg.DCT_T)
        return self._out

    @staticmethod
    def _look(scene: Scene, options: RenderOptions) -> tuple:
        """Everything about the frame but the pipe's centre, the laser's power and the seed
        (every field, so that a field added to Scene or Pipe is never left out). With stray
        laser light in the background, the laser's power too."""
        p = scene.pipe
        real = options.realism
        stray = real is not None and (real.reflections or real.weld_seam)
        return (tuple(getattr(p, name) for name in _PIPE_LOOK),
                tuple(getattr(scene, name) for name in _SCENE_LOOK),
                options if stray or (options.laser_power_scale == 1.0 and options.laser_on)
                else replace(options, laser_power_scale=1.0, laser_on=True))

    def _redraw(self, scene, options, noise_rng, distractor_rng) -> None:
        """The background at full size, in uint8 from the start: the redraw is the costly part."""
        cam = self.camera
        h, w = cam.height, cam.width
        step = shading_cell_px(h, w)
        real = options.realism if options.realism is not None and options.realism.any else None
        shade = shade_background(scene, cam.pixel_rays(step), options.far_object,
                                 scene.geometry.cam_to_rig)
        if real is None:
            bg = cv2.convertScaleAbs(shade)
            # Into the last redraw's buffer: a fresh 11 MB one costs its page faults.
            reuse = self._clean if self._clean is not None and self._clean.shape == (h, w, 3) else None
            clean = (cv2.resize(bg, (w, h), dst=reuse, interpolation=cv2.INTER_LINEAR)
                     if step > 1 else bg)
        else:
            clean = self._realistic_background(scene, options, real, shade, step, distractor_rng)
        if options.glare_spots:
            _draw_glare(cam, clean, options.glare_spots, distractor_rng)
        self._clean = clean
        if self._frame is None:  # reused: a fresh 11 MB buffer would cost its page faults
            self._frame = np.empty_like(clean)
        bank, dr, dc, sign = noise.noise_window_int(h, w, options.noise_sigma, noise_rng)
        raster.compose_frame(clean, bank, dr, dc, sign, cam.field_columns(), self._frame)
        if real is not None and real.jpeg_quality:
            self._out = jpeg.compress(self._frame, real.jpeg_quality)
        self._spans, self._saved = _NO_SPANS, _NO_PIXELS
        self.redraws += 1

    def _realistic_background(self, scene, options, real: Realism, shade, step, rng) -> np.ndarray:
        """The redraw's background with realism (uint8); keeps the line's look for the frames."""
        power = options.laser_power * options.laser_power_scale * real.saturation_gain
        stray_on = bool(real.reflections or real.weld_seam) and options.laser_on and power > 0
        clean, self._look_arrays, self._exposure = realistic.redraw(
            self.camera, scene, real, shade, step, _laser_colour(options, power), stray_on,
            self._exposure, rng)
        return clean


def _draw_glare(camera: OcamCamera, img: np.ndarray, count: int, rng: np.random.Generator) -> None:
    """Specular spots: white Gaussian blobs at random places inside the field."""
    scale = min(camera.height, camera.width) / 1920.0
    for _ in range(count):
        ang, rad = rng.uniform(0, 2 * np.pi), rng.uniform(0.15, 0.9) * camera.rho_max
        r = camera.centre[0] + rad * math.sin(ang)
        c = camera.centre[1] + rad * math.cos(ang)
        sigma = rng.uniform(6, 18) * scale
        amp = rng.uniform(120, 240)
        half = int(3 * sigma) + 1
        r0, r1 = max(int(r) - half, 0), min(int(r) + half + 1, camera.height)
        c0, c1 = max(int(c) - half, 0), min(int(c) + half + 1, camera.width)
        if r1 <= r0 or c1 <= c0:
            continue
        rr, cc = np.mgrid[r0:r1, c0:c1]
        blob = (amp * np.exp(-((rr - r) ** 2 + (cc - c) ** 2) / (2 * sigma**2)))[..., None]
        patch = img[r0:r1, c0:c1]
        if img.dtype == np.uint8:
            patch[:] = np.clip(patch + blob, 0, 255).astype(np.uint8)
        else:
            patch += blob.astype(np.float32)
