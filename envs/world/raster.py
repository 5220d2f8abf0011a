"""The renderer's compiled per-pixel kernels (numba): the laser band, the background, a redraw.

Each frame of an episode differs from the last only in a thin band round the laser ring (the
background is redrawn rarely, see ``render.FrameRenderer``). This module finds that band and
paints it in one compiled pass, so a 1920 px frame costs well under a millisecond:

1. The band is the annulus between the ring's projection pushed out and pulled in along each
   image radius by that point's half-width. The ring is star-shaped about the principal point
   (every image azimuth meets it once: the camera is inside the pipe and the sheet crosses the
   optical axis ahead of it), so these two closed polygons bound it, and an even-odd scanline
   fill turns them into row spans.
2. Every band pixel gets the background it had at the last redraw, plus the laser's irradiance
   (the same formula as ``render._laser_light``: wall hit along the pixel's rays, Gaussian in
   the hit's distance to the sheet, reflected ring, far opening, occluded arcs), plus fresh
   noise read from a random offset of a noise bank; then it is rounded and saturated to uint8.
3. The previous frame's band is first put back to the redraw's pixels, from a copy of them
   taken before it was painted (so the redraw's frame need not be kept whole).

Numbers stay float64 inside the loop; no fast-math, so results are reproducible bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..sensing.lens_kernels import world2cam_point
from .band_bytes import paint_plain_band, restore_spans

#: At most this many polygon crossings per image row (an annulus has 4).
MAX_CROSSINGS = 16

#: Light below exp(-EXP_CUTOFF) of the sheet's peak (1e-13) is taken as none.
EXP_CUTOFF = 30.0
#: exp(-x) on [0, EXP_CUTOFF] is read from a table with linear interpolation (relative error
#: under 1e-5, i.e. < 0.003 DN at full power: four times cheaper than libm's exp here).
EXP_TABLE_SIZE = 4096
_EXP_STEP = EXP_CUTOFF / EXP_TABLE_SIZE
EXP_TABLE = np.exp(-np.arange(EXP_TABLE_SIZE + 2) * _EXP_STEP)


@njit(cache=True, inline="always")
def exp_neg(x, table):
    """exp(-x) for x >= 0 from ``table`` (0 beyond EXP_CUTOFF)."""
    if x >= EXP_CUTOFF:
        return 0.0
    u = x * (EXP_TABLE_SIZE / EXP_CUTOFF)
    i = int(u)
    return table[i] + (u - i) * (table[i + 1] - table[i])


@njit(cache=True)
def band_spans(ring_rc, half_width, centre_rc, height, width):
    """Row spans ``(row, first col, last col + 1)`` (int32, n x 3) of the pixels whose centres
    lie within ``half_width[i]`` of the ring along the image radius.

    ``ring_rc`` (n x 2) are ring points in image order round the principal ``centre_rc``.
    """
    n = ring_rc.shape[0]
    empty = np.zeros((0, 3), np.int32)
    if n < 3:
        return empty
    outer = np.empty((n, 2))
    inner = np.empty((n, 2))
    rmin, rmax = 1e18, -1e18
    for i in range(n):
        dr, dc = ring_rc[i, 0] - centre_rc[0], ring_rc[i, 1] - centre_rc[1]
        rho = math.sqrt(dr * dr + dc * dc)
        if rho < 1e-9:
            return empty
        grow, shrink = (rho + half_width[i]) / rho, max(rho - half_width[i], 0.0) / rho
        outer[i, 0], outer[i, 1] = centre_rc[0] + dr * grow, centre_rc[1] + dc * grow
        inner[i, 0], inner[i, 1] = centre_rc[0] + dr * shrink, centre_rc[1] + dc * shrink
        rmin, rmax = min(rmin, outer[i, 0]), max(rmax, outer[i, 0])
    r0 = max(int(math.ceil(rmin)), 0)
    r1 = min(int(math.ceil(rmax)), height)  # rows r0 .. r1 - 1
    if r1 <= r0:
        return empty
    cross = np.empty((r1 - r0, MAX_CROSSINGS))
    count = np.zeros(r1 - r0, np.int64)
    for poly in (outer, inner):
        for i in range(n):
            y0, x0 = poly[i, 0], poly[i, 1]
            y1, x1 = poly[(i + 1) % n, 0], poly[(i + 1) % n, 1]
            if y0 == y1:
                continue
            lo, hi = min(y0, y1), max(y0, y1)
            slope = (x1 - x0) / (y1 - y0)
            for r in range(max(int(math.ceil(lo)), r0), min(int(math.ceil(hi)), r1)):
                k = count[r - r0]
                if k < MAX_CROSSINGS:
                    cross[r - r0, k] = x0 + (r - y0) * slope
                    count[r - r0] = k + 1
    spans = np.empty(((r1 - r0) * MAX_CROSSINGS // 2, 3), np.int32)
    m = 0
    for j in range(r1 - r0):
        k = count[j]
        for p in range(1, k):  # insertion sort: a row has a handful of crossings
            v, q = cross[j, p], p - 1
            while q >= 0 and cross[j, q] > v:
                cross[j, q + 1] = cross[j, q]
                q -= 1
            cross[j, q + 1] = v
        for p in range(0, k - 1, 2):
            c0 = max(int(math.ceil(cross[j, p])), 0)
            c1 = min(int(math.ceil(cross[j, p + 1])), width)
            if c1 > c0:
                spans[m, 0], spans[m, 1], spans[m, 2] = r0 + j, c0, c1
                m += 1
    return spans[:m].copy()


@njit(cache=True)
def shade_background(rays, rotation, frame_vectors, semi_axes, q0, far, near, far_object):
    """Diffuse radiance (float32 RGB, DN) along rays (n, 3, any dtype) turned into the rig frame
    by ``rotation``: the pipe's wall lit by a headlamp at the camera, light spilling in from the
    far opening and a floor lit from above; the hangar (bright, warm, striped, with an optional
    red object) beyond the far opening, darkness behind the near one, and 0 for NaN rays
    (outside the lens's field) and wherever the shading is undefined.

    frame_vectors: rows e1, e2 (the section's axes) and the pipe's axis; q0 the camera's centre
    in the section's (e1 / a, e2 / b) coordinates.
    """
    n = rays.shape[0]
    out = np.zeros((n, 3), np.float32)
    e1, e2, axis = frame_vectors[0], frame_vectors[1], frame_vectors[2]
    a, b = semi_axes[0], semi_axes[1]
    qc = q0[0] * q0[0] + q0[1] * q0[1] - 1.0
    for i in range(n):
        rx, ry, rz = float(rays[i, 0]), float(rays[i, 1]), float(rays[i, 2])
        if not (rx == rx and ry == ry and rz == rz):
            continue
        x = rotation[0, 0] * rx + rotation[0, 1] * ry + rotation[0, 2] * rz
        y = rotation[1, 0] * rx + rotation[1, 1] * ry + rotation[1, 2] * rz
        z = rotation[2, 0] * rx + rotation[2, 1] * ry + rotation[2, 2] * rz
        q1x = (x * e1[0] + y * e1[1] + z * e1[2]) / a
        q1y = (x * e2[0] + y * e2[1] + z * e2[2]) / b
        qa = q1x * q1x + q1y * q1y
        qb = q1x * q0[0] + q1y * q0[1]
        s = (math.sqrt(max(qb * qb - qa * qc, 0.0)) - qb) / qa if qa > 0.0 else 1e12
        axial = s * (x * axis[0] + y * axis[1] + z * axis[2])
        if axial > far:  # the hangar seen through the far opening
            elev = y / max(z, 1e-6)
            level = 200.0 + 30.0 * math.cos(elev * 40.0)
            u = x / max(z, 1e-6)
            if far_object and abs(u - 0.10) < 0.06 and abs(elev - 0.08) < 0.05:
                out[i, 0], out[i, 1], out[i, 2] = 235.0, 35.0, 25.0
            else:
                out[i, 0], out[i, 1], out[i, 2] = level, level * 0.97, level * 0.85
            continue
        if axial < -near:
            out[i, 0] = out[i, 1] = out[i, 2] = 12.0
            continue
        qx, qy = q0[0] + s * q1x, q0[1] + s * q1y
        nx = qx / a * e1[0] + qy / b * e2[0]
        ny = qx / a * e1[1] + qy / b * e2[1]
        nz = qx / a * e1[2] + qy / b * e2[2]
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        length = math.sqrt(x * x + y * y + z * z)
        cos_i = abs(nx * x + ny * y + nz * z) / (norm * length)
        level = (30.0 + 120.0 * cos_i * min(700.0 / max(s * length, 1.0), 1.5)
                 + 70.0 * exp_neg(max(far - axial, 0.0) / 600.0, EXP_TABLE)
                 + 25.0 * min(max(-ny / norm, 0.0), 1.0))
        if level == level:
            out[i, 0], out[i, 1], out[i, 2] = level * 0.92, level * 0.95, level
    return out


@njit(cache=True)
def compose_frame(clean, noise, dr, dc, sign, field_cols, frame):
    """A redraw's frame: ``clean`` plus ``sign`` times the (dr, dc) window of the integer noise
    field, saturated to uint8, inside the lens's field (row r's columns ``field_cols[r, 0]`` to
    ``field_cols[r, 1] - 1``: the field is convex), 0 outside; written to ``frame``."""
    h, w = clean.shape[0], clean.shape[1]
    src, out = clean.reshape(h * w * 3), frame.reshape(h * w * 3)
    row = noise.shape[1] * 3
    bank = noise.reshape(noise.shape[0] * row)
    for r in range(h):
        j0, j1 = 3 * field_cols[r, 0], 3 * field_cols[r, 1]
        o, q = 3 * w * r, (r + dr) * row + 3 * dc
        out[o:o + j0] = 0
        out[o + j1:o + 3 * w] = 0
        # Slices indexed from 0: the loop then vectorises (3x faster than one select per byte).
        a, b, z = src[o + j0:o + j1], out[o + j0:o + j1], bank[q + j0:q + j1]
        if sign > 0:
            for j in range(j1 - j0):
                b[j] = min(max(np.int32(a[j]) + np.int32(z[j]), 0), 255)
        else:
            for j in range(j1 - j0):
                b[j] = min(max(np.int32(a[j]) - np.int32(z[j]), 0), 255)


#: Size of the Gaussian bank the band's noise is read from (4 MiB of float32): each frame reads
#: it from its own random offset, pixel after pixel, as the full frame reads its noise bank.
NOISE_BANK_SIZE = 1 << 20


@njit(cache=True)
def _sample_points(spans, sub, centre_rc):
    """Image (row, col) of every sub-sample of every span pixel: ``sub`` points per pixel, spread
    across it along the image radius (the direction in which the line's profile varies)."""
    n = 0
    for i in range(spans.shape[0]):
        n += spans[i, 2] - spans[i, 1]
    rows, cols = np.empty(n * sub), np.empty(n * sub)
    m = 0
    if sub == 1:  # views indexed from 0, which the compiler vectorises
        for i in range(spans.shape[0]):
            first, k = spans[i, 1], spans[i, 2] - spans[i, 1]
            rv, cv = rows[m:m + k], cols[m:m + k]
            for j in range(k):
                rv[j], cv[j] = spans[i, 0], first + j
            m += k
        return rows, cols
    for i in range(spans.shape[0]):
        r = spans[i, 0]
        for c in range(spans[i, 1], spans[i, 2]):
            dr, dc = r - centre_rc[0], c - centre_rc[1]
            norm = math.sqrt(dr * dr + dc * dc)
            ur, uc = (dr / norm, dc / norm) if norm > 0.0 else (0.0, 0.0)
            for k in range(sub):
                off = (k + 0.5) / sub - 0.5
                rows[m], cols[m] = r + off * ur, c + off * uc
                m += 1
    return rows, cols


# error_model="numpy": no zero test on each division (which would raise, and stops the
# vectoriser). The quotients are the same; a ray along the pipe's axis (qa = 0, only the exact
# principal point) now gets no light instead of raising ZeroDivisionError.
@njit(cache=True, error_model="numpy")
def laser_irradiance(rows, cols, lens, ss, proj, params, arcs, seam):
    """Laser irradiance (1 at the sheet's centre) at image points: the pixel's ray through the
    lens, its hit on the pipe's wall, a Gaussian in the hit's distance to the sheet.

    lens: centre row, centre col, the inverse affine matrix's transpose (4 values) and the
    field's edge radius, as ``OcamCamera.cam2world`` uses them; ``ss`` its polynomial. proj:
    (3, 6) maps a camera ray to (q_x, q_y, sheet normal, pipe axis, azimuth x, azimuth y-up)
    components. params: q0_x, q0_y, q_c, sheet offset d, 1 / (2 sigma^2), far end (mm),
    reflection strength, reflection offset (mm), azimuth origin x, azimuth origin y. arcs: (m, 2)
    occluded arcs (start, span) in degrees. seam: a weld bead (cos and sin of its azimuth, tan
    and value (rad) of its half-width, height / the pipe's radius; height 0: none): within it
    the wall stands proud by the height times ``1 - (offset / half-width)^2``. Points beyond the
    field's edge get NaN.

    Written as simple passes over arrays, each optional factor a pass of its own, so that the
    compiler vectorises the common ones.
    """
    n = rows.shape[0]
    q0x, q0y, qc, d, inv, far = params[0], params[1], params[2], params[3], params[4], params[5]
    refl, refl_off, ox, oy = params[6], params[7], params[8], params[9]
    bead = seam[4]
    x, y, rho, z = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        dr, dc = rows[i] - lens[0], cols[i] - lens[1]
        x[i] = dr * lens[2] + dc * lens[4]
        y[i] = dr * lens[3] + dc * lens[5]
        rho[i] = math.sqrt(x[i] * x[i] + y[i] * y[i])
        z[i] = ss[ss.shape[0] - 1]
    for j in range(ss.shape[0] - 2, -1, -1):
        for i in range(n):
            z[i] = z[i] * rho[i] + ss[j]
    # The rays (x, y, z) are not normalised: every quantity below is scale-free.
    qx0, qx1, qx2, qy0, qy1, qy2 = proj[0, 0], proj[1, 0], proj[2, 0], proj[0, 1], proj[1, 1], proj[2, 1]
    s = np.empty(n)
    for i in range(n):
        mx = x[i] * qx0 + y[i] * qx1 + z[i] * qx2
        my = x[i] * qy0 + y[i] * qy1 + z[i] * qy2
        qa = mx * mx + my * my
        qb = mx * q0x + my * q0y
        s[i] = (math.sqrt(max(qb * qb - qa * qc, 0.0)) - qb) / qa
    if bead > 0.0:  # the bead: the same ray meets a wall shrunk by k about the axis
        for i in range(n):
            ax = s[i] * (x[i] * proj[0, 4] + y[i] * proj[1, 4] + z[i] * proj[2, 4]) - ox
            ay = s[i] * (x[i] * proj[0, 5] + y[i] * proj[1, 5] + z[i] * proj[2, 5]) - oy
            along, across = ax * seam[0] + ay * seam[1], ay * seam[0] - ax * seam[1]
            if along > 0.0 and abs(across) < seam[2] * along:  # within the bead: no atan2 else
                mx = x[i] * qx0 + y[i] * qx1 + z[i] * qx2
                my = x[i] * qy0 + y[i] * qy1 + z[i] * qy2
                qa = mx * mx + my * my
                qb = mx * q0x + my * q0y
                f = math.atan2(across, along) / seam[3]
                k = 1.0 - bead * (1.0 - f * f)
                s[i] = (math.sqrt(max(qb * qb - qa * (qc + 1.0 - k * k), 0.0)) - qb) / qa
    delta, e = np.empty(n), np.empty(n)
    for i in range(n):
        delta[i] = s[i] * (x[i] * proj[0, 2] + y[i] * proj[1, 2] + z[i] * proj[2, 2]) - d
        axial = s[i] * (x[i] * proj[0, 3] + y[i] * proj[1, 3] + z[i] * proj[2, 3])
        e[i] = delta[i] * delta[i] * inv if axial <= far else -1.0  # -1: the far opening, no wall
    light = np.empty(n)
    for i in range(n):
        light[i] = exp_neg(e[i], EXP_TABLE) if e[i] >= 0.0 else 0.0
    if refl > 0.0:
        for i in range(n):
            if e[i] >= 0.0:
                dd = delta[i] - refl_off
                light[i] += refl * exp_neg(dd * dd * inv, EXP_TABLE)
    if arcs.shape[0]:
        for i in range(n):
            if e[i] >= 0.0 and light[i] > 0.0:
                ax = s[i] * (x[i] * proj[0, 4] + y[i] * proj[1, 4] + z[i] * proj[2, 4]) - ox
                ay = s[i] * (x[i] * proj[0, 5] + y[i] * proj[1, 5] + z[i] * proj[2, 5]) - oy
                az = math.degrees(math.atan2(ay, ax)) % 360.0
                for a in range(arcs.shape[0]):
                    if (az - arcs[a, 0]) % 360.0 <= arcs[a, 1]:
                        light[i] = 0.0
                        break
    edge = lens[6]
    for i in range(n):
        if rho[i] > edge:
            light[i] = np.nan
    return light


@njit(cache=True)
def paint_spans(frame, clean, spans, lens, ss, sub, proj, params, arcs, colour, noise, noise_key,
                noise_gain, look):
    """Write background + laser + noise, rounded to uint8, into the pixels of ``spans``, and
    return what they held before (n x 3 uint8, in span order: what :func:`restore_spans` puts
    back). The spans must not overlap (:func:`band_spans`' never do): a pixel is saved in the
    pass that paints it.

    Each pixel's irradiance is the mean of ``laser_irradiance`` over ``sub`` points spread
    across it along the image radius (a box filter against aliasing), and over the rows of
    ``params`` (one per sub-exposure: motion blur); see there for ``lens``, ``ss``, ``proj``,
    ``params`` and ``arcs``. colour: DN per channel at full irradiance. Noise: ``noise_gain``
    times ``noise[(noise_key + 3 * p + channel) mod size]`` for the band's p-th pixel (size a
    power of 2). Pixels beyond the lens's field are black, as in the full frame.

    look: the realism factors on the line, (gain map (H, W, 3) or empty, speckle bank or
    empty, its key, bloom spill, seam: see :func:`laser_irradiance`); ``render._PLAIN_LOOK``
    gives the plain line.
    """
    gain_map, speckle, speckle_key, spill, seam = look
    rows, cols = _sample_points(spans, sub, lens[:2])
    light = laser_irradiance(rows, cols, lens, ss, proj, params[0], arcs, seam)
    for k in range(1, params.shape[0]):
        light += laser_irradiance(rows, cols, lens, ss, proj, params[k], arcs, seam)
    if params.shape[0] > 1:
        light /= params.shape[0]
    saved = np.empty((rows.shape[0] // sub, 3), np.uint8)
    mask = noise.shape[0] - 1  # the bank's size is a power of two
    smask = speckle.shape[0] - 1
    mapped = gain_map.shape[0] > 0
    hot = 0 if colour[0] >= colour[1] and colour[0] >= colour[2] else (1 if colour[1] >= colour[2] else 2)
    k0, k1, k2 = colour[0], colour[1], colour[2]
    if (smask < 0 and not mapped and not spill > 0.0
            and paint_plain_band(frame, clean, spans, light, sub, k0, k1, k2, noise, noise_key,
                                 noise_gain, saved)):
        return saved
    m, p = 0, 0
    for i in range(spans.shape[0]):
        r, first, end = spans[i, 0], spans[i, 1], spans[i, 2]
        src, dst, keep = clean[r, first:end], frame[r, first:end], saved[m // sub:]
        for j in range(end - first):  # scalars and row slices from 0: 3x faster than a v[ch]
            keep[j, 0], keep[j, 1], keep[j, 2] = dst[j, 0], dst[j, 1], dst[j, 2]
            total = 0.0
            for k in range(sub):
                total += light[m + k]
            m += sub
            if not total == total:  # NaN: outside the lens's field
                dst[j, 0] = dst[j, 1] = dst[j, 2] = 0
                continue
            total /= sub
            if smask >= 0:  # speckle: the line's brightness times a grain of the pattern
                total *= max(1.0 + speckle[(speckle_key + p) & smask], 0.0)
            at = noise_key + 3 * p  # the bank read in order: the band's pixels, one by one
            p += 1
            l0, l1, l2 = total * k0, total * k1, total * k2
            if mapped:
                l0 *= gain_map[r, first + j, 0]
                l1 *= gain_map[r, first + j, 1]
                l2 *= gain_map[r, first + j, 2]
            v0, v1, v2 = src[j, 0] + l0, src[j, 1] + l1, src[j, 2] + l2
            if spill > 0.0:  # blooming into the other colours' photosites
                over = (v0 if hot == 0 else (v1 if hot == 1 else v2)) - 255.0
                if over > 0.0:
                    v0 += spill * over if hot != 0 else 0.0
                    v1 += spill * over if hot != 1 else 0.0
                    v2 += spill * over if hot != 2 else 0.0
            if noise_gain != 0.0:
                v0 += noise_gain * noise[at & mask]
                v1 += noise_gain * noise[(at + 1) & mask]
                v2 += noise_gain * noise[(at + 2) & mask]
            v0, v1, v2 = abs(v0) + 0.5, abs(v1) + 0.5, abs(v2) + 0.5  # as cv2.convertScaleAbs
            dst[j, 0] = 255 if v0 >= 255.0 else np.uint8(v0)
            dst[j, 1] = 255 if v1 >= 255.0 else np.uint8(v1)
            dst[j, 2] = 255 if v2 >= 255.0 else np.uint8(v2)
    return saved


#: The band holds the line out to this many sheet sigmas (0.2 % of its peak, under 1 DN).
BAND_SIGMAS = 3.5


@njit(cache=True)
def paint_ring(frame, clean, last_spans, last_saved, centre_xy, ring, scene_vec, cam_to_rig,
               w2c, invpol, lens, ss, proj, params, arcs, colour, noise, noise_key, noise_gain,
               supersample, smear_xy, look):
    """One frame's laser band, start to end: put the last band back (``last_spans``,
    ``last_saved``: :func:`restore_spans`), project the ring of a pipe centred at ``centre_xy``
    (mm, x right, y up), find its band, save its pixels and paint it (:func:`paint_spans`).
    Returns the band's spans and saved pixels (empty when under 3 ring points are seen).

    ring: (n, 4) the ring's shape about the section's centre (rig frame, 3) and its component
    along the sheet's normal. scene_vec: the pipe's axis (3), the sheet's normal (3), the
    section's axes e1 / a and e2 / b (3 + 3), the azimuth axes x and y-up (3 + 3), then the
    section's depth, the sheet's offset d, axis . normal, sheet sigma (mm), the optical blur (px).
    cam_to_rig: the camera's true mounting. w2c, invpol: the lens as
    :func:`lens_kernels.world2cam_point` takes it; lens, ss, proj,
    params, arcs: as :func:`paint_spans` (params' entries 0, 1, 2, 4, 8 and 9 are filled here,
    they depend on the centre and the line's width). colour: DN per channel at the sheet's
    peak for the unblurred sheet; the blur spreads it. smear_xy: how far the pipe moves over
    the exposure (mm; the frame is taken at its middle); look: as :func:`paint_spans`.
    """
    restore_spans(frame, last_saved, last_spans)
    n = ring.shape[0]
    axis, normal = scene_vec[0:3], scene_vec[3:6]
    depth, d, along, sheet, blur = scene_vec[18], scene_vec[19], scene_vec[20], scene_vec[21], scene_vec[22]
    cx, cy, cz = centre_xy[0], -centre_xy[1], depth
    c_n = cx * normal[0] + cy * normal[1] + cz * normal[2]
    shift = BAND_SIGMAS * sheet
    rc = np.empty((n, 2))
    spread = np.empty(n)
    m, widest = 0, 0.0
    for i in range(n):
        s = (d - (c_n + ring[i, 3])) / along
        px = cx + ring[i, 0] + s * axis[0]
        py = cy + ring[i, 1] + s * axis[1]
        pz = cz + ring[i, 2] + s * axis[2]
        row0, col0, far, seen = 0.0, 0.0, 0.0, True
        for k in range(3):  # the ring, and pushed BAND_SIGMAS sheet sigmas back and ahead
            o = (0.0, -shift, shift)[k]
            qx, qy, qz = px + o * axis[0], py + o * axis[1], pz + o * axis[2]
            # rig -> camera is the transpose of cam_to_rig
            x = qx * cam_to_rig[0, 0] + qy * cam_to_rig[1, 0] + qz * cam_to_rig[2, 0]
            y = qx * cam_to_rig[0, 1] + qy * cam_to_rig[1, 1] + qz * cam_to_rig[2, 1]
            z = qx * cam_to_rig[0, 2] + qy * cam_to_rig[1, 2] + qz * cam_to_rig[2, 2]
            row, col = world2cam_point(x, y, z, w2c, invpol)
            seen = seen and row == row  # out of the field (NaN): the point is dropped
            if k == 0:
                row0, col0 = row, col
            elif seen:
                far = max(far, math.sqrt((row - row0) ** 2 + (col - col0) ** 2))
        if seen:
            rc[m, 0], rc[m, 1], spread[m] = row0, col0, far
            widest = max(widest, far)
            m += 1
    if m < 3:
        return np.zeros((0, 3), np.int32), np.zeros((0, 3), np.uint8)
    # The optical blur is folded into the sheet's width at the ring's image scale.
    px_per_mm = max(widest / shift, 1e-6)
    sigma = math.sqrt(sheet * sheet + (blur / px_per_mm) ** 2)
    # px_per_mm is the sheet's (axial) scale; the ring's image moves about twice as far per mm
    # of lateral motion (1.6-1.9 measured), and a bead's inward step about 1.1 times as far.
    smear_px = 2.0 * math.hypot(smear_xy[0], smear_xy[1]) * px_per_mm
    e1a = scene_vec[6:9]
    bead_px = 1.5 * look[4][4] / math.sqrt(e1a[0] ** 2 + e1a[1] ** 2 + e1a[2] ** 2) * px_per_mm
    half_width = np.empty(m)
    for i in range(m):  # + half a pixel centre; and room for the smear and the bead
        half_width[i] = spread[i] * (sigma / sheet) + 0.5 + smear_px + bead_px
    spans = band_spans(rc[:m], half_width, lens[:2], frame.shape[0], frame.shape[1])
    # Point samples of a line narrower than ~1 px alias (sub-pixel bias): supersample those.
    sub = supersample if supersample > 0 else (2 if widest / BAND_SIGMAS < 1.0 else 1)
    # Sub-exposures along the motion, about a third of a pixel apart (1 when still).
    n_sub = min(int(math.ceil(smear_px / 0.3)) + 1, 8) if smear_px > 0.05 else 1
    rows = np.empty((n_sub, params.shape[0]))
    at = np.empty(2)
    for k in range(n_sub):
        f = (k + 0.5) / n_sub - 0.5 if n_sub > 1 else 0.0
        at[0], at[1] = centre_xy[0] + f * smear_xy[0], centre_xy[1] + f * smear_xy[1]
        rows[k] = sheet_params(params, scene_vec, at, sigma)
    saved = paint_spans(frame, clean, spans, lens, ss, sub, proj, rows, arcs,
                        colour * (sheet / sigma), noise, noise_key, noise_gain, look)
    return spans, saved


@njit(cache=True)
def sheet_params(params, scene_vec, centre_xy, sigma):
    """A copy of ``params`` (see :func:`laser_irradiance`) with the entries that depend on the
    pipe's centre (q0, q_c, the azimuth origin) and the line's width ``sigma`` (mm) filled in;
    ``scene_vec`` as :func:`paint_ring` takes it."""
    cx, cy, cz = centre_xy[0], -centre_xy[1], scene_vec[18]
    e1a, e2b, ex, ey = scene_vec[6:9], scene_vec[9:12], scene_vec[12:15], scene_vec[15:18]
    q0x = -(e1a[0] * cx + e1a[1] * cy + e1a[2] * cz)
    q0y = -(e2b[0] * cx + e2b[1] * cy + e2b[2] * cz)
    p = params.copy()
    p[0], p[1], p[2] = q0x, q0y, q0x * q0x + q0y * q0y - 1.0
    p[4] = 0.5 / (sigma * sigma)
    p[8] = cx * ex[0] + cy * ex[1] + cz * ex[2]
    p[9] = cx * ey[0] + cy * ey[1] + cz * ey[2]
    return p
