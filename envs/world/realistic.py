"""The realism factors' full-frame part, drawn at each background redraw (numba kernels and
their drivers): the wall's texture and weld seam, the stray laser light, vignetting and the
auto-exposure's gain (``realism.py`` says what each is; ``render.FrameRenderer`` calls
:func:`realistic_background` and paints the line's part every frame).

Costly per-pixel work is kept off the full frame: the wall's coordinates are found on the
shading grid and upsampled (they are smooth), the texture is read with ``cv2.remap``, and the
stray light, which is soft, is evaluated on a 2 px grid and only near the laser sheet.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit

from ..sensing.camera import OcamCamera
from ..sensing.geometry import rot_x, rot_y
from . import realism as rz
from .raster import EXP_TABLE, exp_neg
from .realism import Realism
from .scene import Scene


@njit(cache=True)
def _wall_hit(rays, i, rotation, e1, e2, axis, a, b, q0, qc):
    """Ray ``i`` (camera frame) turned into the rig frame and its distance factor ``s`` to the
    wall (the hit is ``s`` times the ray); s = NaN when the ray is NaN or parallel to the axis."""
    rx, ry, rz_ = float(rays[i, 0]), float(rays[i, 1]), float(rays[i, 2])
    x = rotation[0, 0] * rx + rotation[0, 1] * ry + rotation[0, 2] * rz_
    y = rotation[1, 0] * rx + rotation[1, 1] * ry + rotation[1, 2] * rz_
    z = rotation[2, 0] * rx + rotation[2, 1] * ry + rotation[2, 2] * rz_
    q1x = (x * e1[0] + y * e1[1] + z * e1[2]) / a
    q1y = (x * e2[0] + y * e2[1] + z * e2[2]) / b
    qa = q1x * q1x + q1y * q1y
    if not qa > 0.0:
        return x, y, z, math.nan
    qb = q1x * q0[0] + q1y * q0[1]
    return x, y, z, (math.sqrt(max(qb * qb - qa * qc, 0.0)) - qb) / qa


@njit(cache=True)
def wall_texture_coords(rays, rotation, frame_vectors, semi_axes, q0, az_axes, az_origin, far,
                        near, texels):
    """Per ray (n, 3): the wall point's texture column (azimuth, in texels, plus the offset),
    the same shifted by half the texture (to upsample across the wrap), the texture row (axial
    mm / texel + offset) and 1 on the wall / 0 beyond the pipe's ends or the field: (n, 4)
    float32. texels: columns, azimuth offset, axial texel (mm), axial offset."""
    n = rays.shape[0]
    out = np.zeros((n, 4), np.float32)
    e1, e2, axis = frame_vectors[0], frame_vectors[1], frame_vectors[2]
    qc = q0[0] * q0[0] + q0[1] * q0[1] - 1.0
    tw = texels[0]
    for i in range(n):
        x, y, z, s = _wall_hit(rays, i, rotation, e1, e2, axis, semi_axes[0], semi_axes[1], q0, qc)
        if not s == s:
            continue
        axial = s * (x * axis[0] + y * axis[1] + z * axis[2])
        ax = s * (x * az_axes[0, 0] + y * az_axes[0, 1] + z * az_axes[0, 2]) - az_origin[0]
        ay = s * (x * az_axes[1, 0] + y * az_axes[1, 1] + z * az_axes[1, 2]) - az_origin[1]
        u = (math.atan2(ay, ax) / (2.0 * math.pi) * tw + texels[1]) % tw
        out[i, 0], out[i, 1] = u, (u + 0.5 * tw) % tw
        out[i, 2] = axial / texels[2] + texels[3]
        out[i, 3] = 1.0 if -near <= axial <= far else 0.0
    return out


@njit(cache=True)
def stray_light(rays, rotation, frame_vectors, semi_axes, q0, az_axes, az_origin, far, normal, d,
                blobs, seam):
    """Stray laser light (relative to the line's peak) where rays (n, 3) meet the wall: the
    ``blobs`` (m, 6: azimuth, azimuth half-span, offset from the sheet, its sigma, azimuth sigma,
    peak; see ``realism.stray_light_layout``) and the seam's glint (``seam``: azimuth, half-width
    (deg), glint peak, axial sigma (mm); peak 0: none). Arguments as
    :func:`wall_texture_coords`; ``normal``, ``d``: the sheet."""
    n = rays.shape[0]
    out = np.zeros(n, np.float32)
    e1, e2, axis = frame_vectors[0], frame_vectors[1], frame_vectors[2]
    qc = q0[0] * q0[0] + q0[1] * q0[1] - 1.0
    reach = 5.0 * seam[3] if seam[2] > 0.0 else 0.0  # farther from the sheet: no stray light
    for k in range(blobs.shape[0]):
        reach = max(reach, abs(blobs[k, 2]) + 6.0 * blobs[k, 3])
    for i in range(n):
        x, y, z, s = _wall_hit(rays, i, rotation, e1, e2, axis, semi_axes[0], semi_axes[1], q0, qc)
        if not s == s or s * (x * axis[0] + y * axis[1] + z * axis[2]) > far:
            continue
        delta = s * (x * normal[0] + y * normal[1] + z * normal[2]) - d
        if abs(delta) > reach:
            continue
        ax = s * (x * az_axes[0, 0] + y * az_axes[0, 1] + z * az_axes[0, 2]) - az_origin[0]
        ay = s * (x * az_axes[1, 0] + y * az_axes[1, 1] + z * az_axes[1, 2]) - az_origin[1]
        az = math.degrees(math.atan2(ay, ax))
        total = 0.0
        for k in range(blobs.shape[0]):
            t = (delta - blobs[k, 2]) / blobs[k, 3]
            e = 0.5 * t * t
            if e >= 30.0:
                continue
            off = (az - blobs[k, 0] + 540.0) % 360.0 - 180.0
            if blobs[k, 4] > 0.0:  # a spot
                u = off / blobs[k, 4]
                e += 0.5 * u * u
            else:  # an arc, its ends softened over 10 degrees
                edge = abs(off) - blobs[k, 1]
                if edge > 0.0:
                    e += 0.5 * (edge / 10.0) ** 2
            total += blobs[k, 5] * exp_neg(e, EXP_TABLE)
        if seam[2] > 0.0:
            off = (az - seam[0] + 540.0) % 360.0 - 180.0
            if abs(off) < seam[1]:
                t = delta / seam[3]
                total += seam[2] * (1.0 - (off / seam[1]) ** 2) * exp_neg(0.5 * t * t, EXP_TABLE)
        out[i] = total
    return out


@njit(cache=True)
def wrap_columns(ua, ub, tw):
    """The texture column of every pixel from the two upsampled copies (``ub`` shifted by half
    the texture): across the azimuth's wrap an upsampled copy blends columns from both sides
    into any value, while the other copy is valid there and near the texture's middle; so the
    copy nearer the middle is taken."""
    out = np.empty_like(ua)
    half = np.float32(tw / 2)
    for r in range(ua.shape[0]):
        for c in range(ua.shape[1]):
            u = ua[r, c]
            if abs(ub[r, c] - half) < abs(u - half):
                u = ub[r, c] - half
                if u < 0:
                    u += np.float32(tw)
            out[r, c] = u
    return out


@njit(cache=True)
def compose_background(shade, sampled, strength, on_wall, u, seam, stray, colour, vignette,
                       field_cols):
    """The redraw's background, float32 (H, W, 3), the line's gain map (albedo times
    vignetting, (H, W, 3)) and the background's mean over the lens's field.

    shade: diffuse radiance; sampled: the texture read at each pixel (or empty), blended in by
    ``strength`` on the wall (``on_wall``, or empty with neither texture nor seam); u: the
    pixel's texture column (for the seam); seam: its column, half-width (columns), the stripe's
    extra albedo (0: none), the texture's width; stray: stray light (H, W) or empty; colour:
    the line's peak (DN per channel); vignette: relative illumination (H, W) or empty."""
    h, w = shade.shape[0], shade.shape[1]
    bg = np.empty((h, w, 3), np.float32)
    gain = np.empty((h, w, 3), np.float32)
    total, count = 0.0, 0
    tw = np.float32(seam[3])
    k = np.float32(strength)
    has_wall, has_tex, has_seam = on_wall.shape[0] > 0, sampled.shape[0] > 0, seam[2] > 0.0
    has_stray, has_vig = stray.shape[0] > 0, vignette.shape[0] > 0
    s0, s1, s2 = np.float32(seam[0]), np.float32(seam[1]), np.float32(seam[2])
    c0_, c1_, c2_ = np.float32(colour[0]), np.float32(colour[1]), np.float32(colour[2])
    for r in range(h):
        f0, f1 = field_cols[r, 0], field_cols[r, 1]
        for c in range(w):
            a0 = a1 = a2 = np.float32(1.0)
            if has_wall:
                wgt = on_wall[r, c]
                if wgt > 0.0:
                    if has_tex:
                        a0 = np.float32(1.0) + k * (sampled[r, c, 0] - np.float32(1.0))
                        a1 = np.float32(1.0) + k * (sampled[r, c, 1] - np.float32(1.0))
                        a2 = np.float32(1.0) + k * (sampled[r, c, 2] - np.float32(1.0))
                    if has_seam:
                        off = abs(u[r, c] - s0)
                        off = min(off, tw - off)
                        if off < s1:
                            f = np.float32(1.0) + s2 * np.float32(math.sqrt(1.0 - off / s1))
                            a0, a1, a2 = a0 * f, a1 * f, a2 * f
                    a0 = max(np.float32(1.0) + wgt * (a0 - np.float32(1.0)), np.float32(0.0))
                    a1 = max(np.float32(1.0) + wgt * (a1 - np.float32(1.0)), np.float32(0.0))
                    a2 = max(np.float32(1.0) + wgt * (a2 - np.float32(1.0)), np.float32(0.0))
            vig = vignette[r, c] if has_vig else np.float32(1.0)
            a0, a1, a2 = a0 * vig, a1 * vig, a2 * vig
            v0, v1, v2 = shade[r, c, 0] * a0, shade[r, c, 1] * a1, shade[r, c, 2] * a2
            if has_stray:
                st = stray[r, c]
                v0 += st * c0_ * a0
                v1 += st * c1_ * a1
                v2 += st * c2_ * a2
            bg[r, c, 0], bg[r, c, 1], bg[r, c, 2] = v0, v1, v2
            gain[r, c, 0], gain[r, c, 1], gain[r, c, 2] = a0, a1, a2
            if f0 <= c < f1:
                total += v0 + v1 + v2
                count += 1
    return bg, gain, total / max(3 * count, 1)


NO_SPECKLE = np.zeros(0, np.float32)
NO_SEAM = np.zeros(5)


def redraw(cam: OcamCamera, scene: Scene, real: Realism, shade: np.ndarray, step: int,
           colour: np.ndarray, stray_on: bool, exposure: tuple[float, float],
           rng: np.random.Generator):
    """A redraw's realistic background: (uint8 background, the line's look for
    ``raster.paint_ring``, the auto-exposure's (reference level, gain) after metering it)."""
    bg, gain, level = realistic_background(cam, scene, real, shade, step, colour, stray_on)
    if real.auto_exposure:
        reference, g = exposure
        if reference == 0.0:  # the first frame sets the level the camera holds
            reference = level
        g = rz.exposure_gain(reference, level, g, real.auto_exposure, rng)
        exposure = (reference, g)
        if g != 1.0:
            bg *= np.float32(g)  # every pixel's gain, the line's too
            gain *= np.float32(g)
    speckle = rz.speckle_bank(real.speckle) if real.speckle else NO_SPECKLE
    seam = NO_SEAM
    if real.weld_seam:
        az, half = math.radians(rz.seam_azimuth_deg(real.seed)), math.radians(seam_half_deg(scene))
        seam = np.array([math.cos(az), math.sin(az), math.tan(half), half,
                         real.weld_seam / scene.pipe.radius_mm])
    look = (gain, speckle, 0, rz.BLOOM_SPILL if real.saturation else 0.0, seam)
    return cv2.convertScaleAbs(bg), look, exposure


def wall_inputs(scene: Scene) -> tuple:
    """The wall's description as the kernels take it: the camera's mounting, the section's axes
    and the axis, the semi-axes, the camera in section coordinates, the azimuth axes and
    origin, the pipe's far and near ends."""
    pipe = scene.pipe
    c, axis, e1, e2 = pipe.frame(scene.laser.distance_mm)
    a, b = pipe.semi_axes
    q0 = np.array([-(e1 @ c) / a, -(e2 @ c) / b])
    r_tilt = rot_y(pipe.tilt_deg[1]) @ rot_x(pipe.tilt_deg[0])
    ex, ey_up = r_tilt[:, 0], -r_tilt[:, 1]  # azimuth axes, as Scene.wall_coordinates
    return (np.ascontiguousarray(scene.geometry.cam_to_rig), np.stack([e1, e2, axis]),
            np.array([a, b], float), q0, np.stack([ex, ey_up]), np.array([c @ ex, c @ ey_up]),
            float(pipe.far_end_mm), float(pipe.near_end_mm))


def seam_half_deg(scene: Scene) -> float:
    return math.degrees(rz.SEAM_WIDTH_MM / 2 / scene.pipe.radius_mm)


def _upsample(a: np.ndarray, w: int, h: int) -> np.ndarray:
    if a.shape[1] == w and a.shape[0] == h:
        return a
    return cv2.resize(np.ascontiguousarray(a), (w, h), interpolation=cv2.INTER_LINEAR)


def _stray_layer(cam: OcamCamera, scene: Scene, real: Realism, wall: tuple) -> np.ndarray:
    """Stray laser light (H, W) float32, relative to the line's peak, on a 2 px grid."""
    rays = cam.pixel_rays(2)
    blobs = (rz.stray_light_layout(real.seed, real.reflections) if real.reflections
             else np.zeros((0, 6)))
    seam = np.array([rz.seam_azimuth_deg(real.seed), seam_half_deg(scene),
                     rz.SEAM_GLINT if real.weld_seam else 0.0, rz.SEAM_GLINT_MM])
    laser = scene.laser
    layer = stray_light(np.ascontiguousarray(rays.reshape(-1, 3)), *wall[:-1], laser.normal,
                        float(laser.origin @ laser.normal), blobs, seam)
    return _upsample(layer.reshape(rays.shape[:2]), cam.width, cam.height)


def realistic_background(cam: OcamCamera, scene: Scene, real: Realism, shade: np.ndarray,
                         step: int, colour: np.ndarray, stray_on: bool):
    """The background (float32 (H, W, 3), before the exposure's gain), the line's gain map and
    the background's mean level, from the diffuse ``shade`` on the ``step`` px grid; ``colour``:
    the line's peak (DN per channel), ``stray_on``: draw the stray light."""
    h, w = cam.height, cam.width
    wall = wall_inputs(scene)
    empty2, empty3 = np.zeros((0, 0), np.float32), np.zeros((0, 0, 3), np.float32)
    on_wall, u, sampled = empty2, empty2, empty3
    tex = rz.wall_albedo(math.pi * scene.pipe.diameter_mm)
    th, tw = tex.shape[:2]
    daz, dax = rz.texture_placement(real.seed)
    if real.texture or real.weld_seam:
        coords = wall_texture_coords(np.ascontiguousarray(cam.pixel_rays(step).reshape(-1, 3)),
                                     *wall, np.array([tw, daz, rz.TEXTURE_AXIAL_MM, dax]))
        coords = _upsample(coords.reshape(shade.shape[0], shade.shape[1], 4), w, h)
        u = wrap_columns(coords[..., 0], coords[..., 1], float(tw))
        on_wall = np.ascontiguousarray(coords[..., 3])
        if real.texture:
            sampled = cv2.remap(tex, u, np.ascontiguousarray(coords[..., 2]), cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_WRAP)
    seam_u = (rz.seam_azimuth_deg(real.seed) / 360.0 * tw + daz) % tw
    seam = np.array([seam_u, seam_half_deg(scene) / 360.0 * tw,
                     rz.SEAM_STRIPE if real.weld_seam else 0.0, float(tw)])
    stray = _stray_layer(cam, scene, real, wall) if stray_on else empty2
    vignette = rz.vignetting_map(cam, real.vignetting) if real.vignetting else empty2
    return compose_background(np.ascontiguousarray(_upsample(shade, w, h), np.float32), sampled,
                              float(real.texture), on_wall, u, seam, stray, colour.astype(float),
                              vignette, cam.field_columns())
