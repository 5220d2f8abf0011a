"""Fast sensing, compiled (numba): the ring projected instead of rasterised, then measured.

The same model as :func:`project_ring` followed by ``perception.measure_ring(robust=False)``
and ``perception.ring_harmonics``, in one pass over the ring's points: visibility (the lens's
field, occluded arcs), projection through the true rig (inverse polynomial), radial pixel noise,
back-projection through the *assumed* geometry onto the laser plane, Taubin's circle, the arc the
points cover, and the IBVS feature. RL training spends most of its time here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..sensing.camera import RHO_TOLERANCE_PX, OcamCamera
from ..sensing.circlefit import taubin_uv
from ..sensing.geometry import SensorGeometry, rot_x, rot_y
from ..sensing.radial_scan import harmonics
from .scene import Pipe, Scene

#: How many ring points fast sensing projects.
FAST_POINTS = 64


@njit(cache=True)
def measure_projected_ring(ring, true_cam_to_rig, wall, arcs, lens, invpol, assumed_lens, ss,
                           noise, sigma_px, assumed_cam_to_rig, plane):
    """Project, perturb and measure the ring's points; returns ``(rc, summary)``.

    ring: (n, 3) ring points, rig frame. wall: azimuth origin (3), azimuth x axis (3) and y-up
    axis (3) of the pipe's section, for ``arcs`` ((m, 2) start and span, degrees). lens (the
    world's, with its inverse polynomial ``invpol``) and assumed_lens (the sensor's, with its
    polynomial ``ss``): centre row and col, affine (c, d, e), the inverse affine's transpose
    (4), half field of view plus its edge tolerance (rad), the field's edge radius (px),
    height, width. noise: n standard normals (one per visible point, in ring order). plane:
    origin (3), normal (3), u (3), v (3) of the assumed laser plane.

    summary: [points, centre u, centre v, radius, residual RMS, arc covered (deg), a, b,
    theta0, features ok] on the plane (mm) and in radians; NaN where undefined.
    """
    n = ring.shape[0]
    cr, cc, ac, ad, ae = lens[0], lens[1], lens[2], lens[3], lens[4]
    edge, height, width = lens[9], lens[11], lens[12]
    sr, sc = assumed_lens[0], assumed_lens[1]
    bi00, bi01, bi10, bi11 = assumed_lens[5], assumed_lens[6], assumed_lens[7], assumed_lens[8]
    rho_lim = assumed_lens[10]
    rc = np.empty((n, 2))
    u, v = np.empty(n), np.empty(n)
    theta, phi = np.empty(n), np.empty(n)
    k = 0  # visible points projected so far (the noise index)
    m = 0  # points measured
    for i in range(n):
        px, py, pz = ring[i, 0], ring[i, 1], ring[i, 2]
        if arcs.shape[0]:
            rx, ry, rz = px - wall[0], py - wall[1], pz - wall[2]
            az = math.degrees(math.atan2(rx * wall[6] + ry * wall[7] + rz * wall[8],
                                         rx * wall[3] + ry * wall[4] + rz * wall[5])) % 360.0
            hidden = False
            for a in range(arcs.shape[0]):
                if (az - arcs[a, 0]) % 360.0 <= arcs[a, 1]:
                    hidden = True
            if hidden:
                continue
        # rig -> camera: the transpose of cam_to_rig
        x = px * true_cam_to_rig[0, 0] + py * true_cam_to_rig[1, 0] + pz * true_cam_to_rig[2, 0]
        y = px * true_cam_to_rig[0, 1] + py * true_cam_to_rig[1, 1] + pz * true_cam_to_rig[2, 1]
        z = px * true_cam_to_rig[0, 2] + py * true_cam_to_rig[1, 2] + pz * true_cam_to_rig[2, 2]
        norm = math.sqrt(x * x + y * y)
        t = math.atan2(z, norm)
        if t + math.pi / 2 > edge or norm == 0.0:
            continue
        rho = invpol[invpol.shape[0] - 1]
        for j in range(invpol.shape[0] - 2, -1, -1):
            rho = rho * t + invpol[j]
        xp, yp = rho * x / norm, rho * y / norm
        row, col = ac * xp + ad * yp + cr, ae * xp + yp + cc
        if not (-0.5 <= row <= height - 0.5 and -0.5 <= col <= width - 0.5):
            continue
        # The extraction's error lies along its scan line: radial about the sensor's centre.
        dr, dc = row - sr, col - sc
        r_img = math.sqrt(dr * dr + dc * dc)
        scale = (r_img + sigma_px * noise[k]) / max(r_img, 1e-9)
        k += 1
        row, col = sr + dr * scale, sc + dc * scale
        # Back through the sensor's camera and assumed geometry: pixel -> ray -> rig -> plane.
        dr, dc = row - sr, col - sc
        x, y = dr * bi00 + dc * bi10, dr * bi01 + dc * bi11
        rho = math.sqrt(x * x + y * y)
        if rho > rho_lim:
            continue
        z = ss[ss.shape[0] - 1]
        for j in range(ss.shape[0] - 2, -1, -1):
            z = z * rho + ss[j]
        length = math.sqrt(x * x + y * y + z * z)
        x, y, z = x / length, y / length, z / length
        gx = assumed_cam_to_rig[0, 0] * x + assumed_cam_to_rig[0, 1] * y + assumed_cam_to_rig[0, 2] * z
        gy = assumed_cam_to_rig[1, 0] * x + assumed_cam_to_rig[1, 1] * y + assumed_cam_to_rig[1, 2] * z
        gz = assumed_cam_to_rig[2, 0] * x + assumed_cam_to_rig[2, 1] * y + assumed_cam_to_rig[2, 2] * z
        denom = gx * plane[3] + gy * plane[4] + gz * plane[5]
        s = (plane[0] * plane[3] + plane[1] * plane[4] + plane[2] * plane[5]) / denom
        if not s > 0.0:
            continue
        qx, qy, qz = s * gx - plane[0], s * gy - plane[1], s * gz - plane[2]
        rc[m, 0], rc[m, 1] = row, col
        u[m] = qx * plane[6] + qy * plane[7] + qz * plane[8]
        v[m] = qx * plane[9] + qy * plane[10] + qz * plane[11]
        theta[m] = math.acos(min(max(-z, -1.0), 1.0))
        phi[m] = math.atan2(-x, y)
        m += 1
    out = np.full(10, np.nan)
    out[0] = m
    if m < 3:
        return rc[:m].copy(), out
    cu, cv, r = taubin_uv(u[:m], v[:m])
    ss_res = 0.0
    ang = np.empty(m)
    for i in range(m):
        res = math.sqrt((u[i] - cu) ** 2 + (v[i] - cv) ** 2) - r
        ss_res += res * res
        ang[i] = math.atan2(v[i] - cv, u[i] - cu)
    ang.sort()
    gap = ang[0] + 2 * math.pi - ang[m - 1]
    for i in range(1, m):
        gap = max(gap, ang[i] - ang[i - 1])
    out[1], out[2], out[3], out[4] = cu, cv, r, math.sqrt(ss_res / m)
    out[5] = 360.0 - math.degrees(gap)
    # IBVS feature: least squares theta = theta0 + a cos(phi) + b sin(phi).
    out[6], out[7], out[8], out[9] = harmonics(theta[:m], phi[:m])
    return rc[:m].copy(), out


@njit(cache=True)
def ring_at(x: float, y: float, distance: float, shape, normal, offset, along: float, axis,
            wall_axes, ring, wall) -> None:
    """The true ring's points (rig frame) with the pipe's centre at ``(x, y)`` (mm, y up) into
    ``ring`` (n, 3), and the wall's frame for the occlusion test into ``wall`` (9): the
    ring's shape about the centre (``kernel_inputs``'s "ring") slid along the axis onto the
    true laser plane."""
    c = np.empty(3)
    c[0], c[1], c[2] = x, -y, distance  # as Pipe.frame
    cn = np.dot(c, normal)  # numpy's dot, as the readable model computes it
    for i in range(shape.shape[0]):
        s = (offset[i] - cn) / along
        for j in range(3):
            ring[i, j] = c[j] + shape[i, j] + s * axis[j]
    for j in range(3):
        wall[j] = c[j]
    for j in range(6):
        wall[3 + j] = wall_axes[j]


@njit(cache=True)
def fit_is_valid(n: int, arc_deg: float, rms: float, radius: float, min_points: int,
                 min_arc_deg: float, max_residual_fraction: float) -> bool:
    """``perception.validity_reason(...) == ""`` for a fit without an expected diameter."""
    return (n >= min_points and arc_deg >= min_arc_deg and math.isfinite(radius)
            and rms <= max_residual_fraction * radius)


def _lens_array(cam: OcamCamera) -> np.ndarray:
    ai = cam.affine_inverse_t
    return np.array([*cam.centre, *cam.affine, ai[0, 0], ai[0, 1], ai[1, 0], ai[1, 1],
                     cam.half_fov, cam.rho_max + RHO_TOLERANCE_PX, cam.height, cam.width], float)


def kernel_inputs(camera: OcamCamera, pipe_diameter_mm: float, truth: SensorGeometry,
                  assumed: SensorGeometry, sensor_camera: OcamCamera | None = None) -> dict:
    """What :func:`measure_projected_ring` needs that stays fixed while only the pipe's centre
    moves: the ring's shape about the centre (as ``Scene.ring`` builds it), the world's lens
    (``camera``) and the sensor's (``sensor_camera``, default the same), the true and the
    assumed rig, the assumed laser plane."""
    sensor_camera = sensor_camera or camera
    scene = Scene(pipe=Pipe(pipe_diameter_mm), laser=truth.laser,
                  camera_rotation_deg=truth.camera_rotation_deg)
    pipe = scene.pipe
    c, axis, e1, e2 = pipe.frame(scene.laser.distance_mm)
    a, b = pipe.semi_axes
    t = np.linspace(0.0, 2 * math.pi, FAST_POINTS, endpoint=False)
    shape = a * np.cos(t)[:, None] * e1 + b * np.sin(t)[:, None] * e2  # as Scene.ring
    normal = scene.laser.normal
    offset = float(scene.laser.origin @ normal) - shape @ normal
    r_tilt = rot_y(pipe.tilt_deg[1]) @ rot_x(pipe.tilt_deg[0])
    laser = assumed.laser
    u, v = laser.basis()
    return {
        "ring": (shape, normal, offset, float(axis @ normal), axis),
        "wall_axes": np.concatenate([r_tilt[:, 0], -r_tilt[:, 1]]),
        "true_cam_to_rig": np.ascontiguousarray(scene.geometry.cam_to_rig),
        "assumed_cam_to_rig": np.ascontiguousarray(assumed.cam_to_rig),
        "lens": _lens_array(camera),
        "invpol": np.asarray(camera.invpol, float),
        "assumed_lens": _lens_array(sensor_camera),
        "ss": sensor_camera.ss_array,
        "plane": np.concatenate([laser.origin, laser.normal, u, v]),
        "u": u, "v": v,
    }


def project_ring(camera: OcamCamera, scene: Scene, n_points: int, rng: np.random.Generator,
                 pixel_noise: float, sensor_camera: OcamCamera | None = None):
    """Fast sensing: the visible ring's pixels, projected instead of rasterised and extracted.

    The readable reference of the model that :func:`measure_projected_ring` (what the
    environment runs) compiles; the tests hold the two to 1e-9.

    Returns ``(rc, index, rho)`` shaped like the image extraction's output: ``n_points`` ring
    points sampled round the section, each moved by Gaussian noise of ``pixel_noise`` px along
    its radial line (the direction the extraction measures in), the nearest of ``n_points``
    radial lines it lies on, and its image radius. ``camera`` is the world's lens; the radial
    lines are the sensor's (``sensor_camera``, default the same), about its centre.
    """
    sensor_camera = sensor_camera or camera
    pts, visible = scene.visible_ring(camera, n_points)
    rc = camera.world2cam(pts[visible] @ scene.geometry.cam_to_rig)
    rc = rc[np.isfinite(rc[:, 0]) & camera.in_image(rc)]
    centre = np.asarray(sensor_camera.centre)
    d = rc - centre
    rho = np.hypot(d[:, 0], d[:, 1])
    noisy = rho + pixel_noise * rng.standard_normal(len(rho))
    rc = centre + d * (noisy / np.maximum(rho, 1e-9))[:, None]
    alpha = np.arctan2(-d[:, 0], d[:, 1]) % (2 * np.pi)
    index = np.round(alpha * (n_points / (2 * np.pi))).astype(int) % n_points
    order = np.argsort(alpha)
    return rc[order], index[order], noisy[order]
