"""The ring tracker, compiled (numba): scan a narrow band along each radial line, then measure.

``perception.extract_ring`` in tracking mode samples every fine azimuth's radial line in a band
round the last frame's ring, scores each sample for laser light and takes a sub-pixel centroid
of the line (:func:`scan_band`: one pass per line, with the rules of ``perception.laser_score``
and ``ring_search.line_peaks`` with ``ends``, and exact bilinear interpolation).
:func:`track_ring` is the whole tracking frame in one call: the scan, the rays, their points on
the laser plane, the robust circle from the last frame's, the arc, the IBVS feature and the next
frame's band: the same steps as ``perception.measure_ring``, without a dozen numpy passes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .circlefit import refine_robust
from .lens_kernels import cam2world_point


@njit(cache=True, inline="always")
def _bilinear_rgb(image, row, col, out):
    """Bilinear sample of the three channels at a sub-pixel (row, col) into ``out``; pixels
    outside the image count as 0 (OpenCV's constant border)."""
    h, w = image.shape[0], image.shape[1]
    r0, c0 = int(math.floor(row)), int(math.floor(col))
    fr, fc = row - r0, col - c0
    w00, w01 = (1.0 - fr) * (1.0 - fc), (1.0 - fr) * fc
    w10, w11 = fr * (1.0 - fc), fr * fc
    if 0 <= r0 and r0 + 1 < h and 0 <= c0 and c0 + 1 < w:
        for ch in range(3):
            out[ch] = (w00 * image[r0, c0, ch] + w01 * image[r0, c0 + 1, ch]
                       + w10 * image[r0 + 1, c0, ch] + w11 * image[r0 + 1, c0 + 1, ch])
        return
    for ch in range(3):  # at the border: only the taps inside
        v = 0.0
        if 0 <= r0 < h and 0 <= c0 < w:
            v += w00 * image[r0, c0, ch]
        if 0 <= r0 < h and 0 <= c0 + 1 < w:
            v += w01 * image[r0, c0 + 1, ch]
        if 0 <= r0 + 1 < h and 0 <= c0 < w:
            v += w10 * image[r0 + 1, c0, ch]
        if 0 <= r0 + 1 < h and 0 <= c0 + 1 < w:
            v += w11 * image[r0 + 1, c0 + 1, ch]
        out[ch] = v


@njit(cache=True)
def scan_band(image, centre_rc, sin, cos, band, offsets, channel, min_contrast, half_window,
              ends):
    """Sub-pixel line position (in samples from ``offsets[0]``) on each radial line; NaN where
    no line stands out.

    Line ``i`` is sampled at radii ``band[i] + offsets`` along ``(-sin[i], cos[i])`` (row, col)
    from ``centre_rc``. A sample's score is the laser channel minus the other two's max and
    their difference. The background and its noise are the mean and standard deviation of the
    ``ends`` samples at each end; the line is found where the best score beats both
    ``min_contrast`` and 6 noise sigmas, and placed at the centroid of the scores above 30 % of
    the peak within ``half_window`` samples of it.
    """
    n_lines, n = band.shape[0], offsets.shape[0]
    o1, o2 = (1, 2) if channel == 0 else ((0, 2) if channel == 1 else (0, 1))
    pos = np.full(n_lines, np.nan)
    score = np.empty(n)
    rgb = np.empty(3)
    for i in range(n_lines):
        for j in range(n):
            rad = band[i] + offsets[j]
            _bilinear_rgb(image, centre_rc[0] - rad * sin[i], centre_rc[1] + rad * cos[i], rgb)
            a, b, c = rgb[channel], rgb[o1], rgb[o2]
            score[j] = a - max(b, c) - abs(b - c)
        total = 0.0
        for j in range(ends):
            total += score[j] + score[n - 1 - j]
        base = total / (2 * ends)
        var = 0.0
        for j in range(ends):
            var += (score[j] - base) ** 2 + (score[n - 1 - j] - base) ** 2
        noise = math.sqrt(var / (2 * ends))
        k = 0
        for j in range(1, n):
            if score[j] > score[k]:
                k = j
        peak = score[k] - base
        if not peak > max(min_contrast, 6.0 * noise):
            continue
        wsum, wpos = 0.0, 0.0
        for j in range(max(k - half_window, 0), min(k + half_window + 1, n)):
            wj = score[j] - base - 0.3 * peak
            if wj > 0.0:
                wsum += wj
                wpos += wj * (j - k)
        if wsum > 0.0:
            pos[i] = k + wpos / wsum
    return pos


@njit(cache=True)
def harmonics(theta, phi):
    """``perception.ring_harmonics`` compiled: ``(a, b, theta0, ok)``, ok 0 when the azimuths
    are too bunched (or under 3 points) to separate the terms."""
    m = theta.shape[0]
    if m < 3:
        return 0.0, 0.0, 0.0, 0.0
    g = np.zeros((3, 3))
    h = np.zeros(3)
    f = np.empty(3)
    for i in range(m):
        f[0], f[1], f[2] = math.cos(phi[i]), math.sin(phi[i]), 1.0
        for p in range(3):
            h[p] += f[p] * theta[i]
            for q in range(3):
                g[p, q] += f[p] * f[q]
    if abs(np.linalg.det(g)) < 1e-9 * m**3:
        return 0.0, 0.0, 0.0, 0.0
    sol = np.linalg.solve(g, h)
    return sol[0], sol[1], sol[2], 1.0


@njit(cache=True)
def track_ring(image, centre_rc, sin, cos, band, offsets, step, channel, min_contrast,
               half_window, c2w, ss, cam_to_rig, plane, prior, min_found, noise_floor, need):
    """One tracking frame: :func:`scan_band` (3 samples at each end), then for the lines where
    the laser was found, the ray (``c2w``, ``ss``: see ``lens_kernels``), its point on the plane
    (origin, normal, u, v: 12 values) in (u, v), the robust circle from ``prior`` (cx, cy, r:
    one round of :func:`circlefit.refine_robust`), the arc the inliers cover, the IBVS feature,
    and the next frame's band (the inliers' image radii, interpolated round the ring).

    Returns ``(summary, rc, uv, theta, phi, next_band)``: summary is [status, lines found,
    inliers, cu, cv, radius, rms, arc (deg), a, b, theta0, feature ok]; status 0 (measured),
    1 (under ``min_found`` lines found) or 2 (no circle: under ``need`` inliers). The arrays
    hold the inliers only, in azimuth order.
    """
    n_az = band.shape[0]
    pos = scan_band(image, centre_rc, sin, cos, band, offsets, channel, min_contrast,
                    half_window, 3)
    index = np.empty(n_az, np.int64)
    rho = np.empty(n_az)
    rc = np.empty((n_az, 2))
    u, v = np.empty(n_az), np.empty(n_az)
    rays = np.empty((n_az, 3))
    found, m = 0, 0  # lines with the laser found; of them, points on the plane
    d = plane[0] * plane[3] + plane[1] * plane[4] + plane[2] * plane[5]
    for i in range(n_az):
        if not pos[i] == pos[i]:
            continue
        found += 1
        r_img = band[i] + offsets[0] + pos[i] * step
        row, col = centre_rc[0] - r_img * sin[i], centre_rc[1] + r_img * cos[i]
        x, y, z = cam2world_point(row, col, c2w, ss)
        gx = cam_to_rig[0, 0] * x + cam_to_rig[0, 1] * y + cam_to_rig[0, 2] * z
        gy = cam_to_rig[1, 0] * x + cam_to_rig[1, 1] * y + cam_to_rig[1, 2] * z
        gz = cam_to_rig[2, 0] * x + cam_to_rig[2, 1] * y + cam_to_rig[2, 2] * z
        s = d / (gx * plane[3] + gy * plane[4] + gz * plane[5])
        if not s > 0.0:  # beyond the field (NaN) or a ray that never meets the plane
            continue
        qx, qy, qz = s * gx - plane[0], s * gy - plane[1], s * gz - plane[2]
        index[m], rho[m], rc[m, 0], rc[m, 1] = i, r_img, row, col
        u[m] = qx * plane[6] + qy * plane[7] + qz * plane[8]
        v[m] = qx * plane[9] + qy * plane[10] + qz * plane[11]
        rays[m, 0], rays[m, 1], rays[m, 2] = x, y, z
        m += 1
    summary = np.full(12, np.nan)
    summary[1] = found
    empty = np.zeros((0, 2))
    if found < min_found or m < need:
        summary[0], summary[2] = (1.0 if found < min_found else 2.0), 0.0
        return summary, empty, empty, np.zeros(0), np.zeros(0), band
    fit, inl = refine_robust(u[:m], v[:m], prior[0], prior[1], prior[2], 1, 2, noise_floor, need)
    k = inl.sum()
    summary[2] = k
    if not fit[4]:
        summary[0] = 2.0
        return summary, empty, empty, np.zeros(0), np.zeros(0), band
    cu, cv = fit[0], fit[1]
    rc_in, uv_in = np.empty((k, 2)), np.empty((k, 2))
    theta, phi, ang = np.empty(k), np.empty(k), np.empty(k)
    az, rho_in = np.empty(k), np.empty(k)
    j = 0
    for i in range(m):
        if not inl[i]:
            continue
        rc_in[j, 0], rc_in[j, 1] = rc[i, 0], rc[i, 1]
        uv_in[j, 0], uv_in[j, 1] = u[i], v[i]
        theta[j] = math.acos(min(max(-rays[i, 2], -1.0), 1.0))
        phi[j] = math.atan2(-rays[i, 0], rays[i, 1])
        ang[j] = math.atan2(v[i] - cv, u[i] - cu)
        az[j], rho_in[j] = index[i] * (2.0 * math.pi / n_az), rho[i]
        j += 1
    ang.sort()
    gap = ang[0] + 2.0 * math.pi - ang[k - 1]
    for i in range(1, k):
        gap = max(gap, ang[i] - ang[i - 1])
    a, b, t0, ok = harmonics(theta, phi)
    summary[0] = 0.0
    summary[3], summary[4], summary[5], summary[6] = cu, cv, fit[2], fit[3]
    summary[7] = 360.0 - math.degrees(gap)
    summary[8], summary[9], summary[10], summary[11] = a, b, t0, ok
    return summary, rc_in, uv_in, theta, phi, _periodic_interp(n_az, az, rho_in)


@njit(cache=True)
def _periodic_interp(n, x, y):
    """Linear interpolation of (x, y), x ascending in [0, 2 pi), at the n azimuths
    ``2 pi i / n``, wrapping round (as ``np.interp(..., period=2 pi)``)."""
    out = np.empty(n)
    k = x.shape[0]
    two_pi = 2.0 * math.pi
    j = 0  # x[j - 1] <= a < x[j], modulo the wrap
    for i in range(n):
        a = i * (two_pi / n)
        while j < k and x[j] <= a:
            j += 1
        x0, y0 = (x[j - 1], y[j - 1]) if j > 0 else (x[k - 1] - two_pi, y[k - 1])
        x1, y1 = (x[j], y[j]) if j < k else (x[0] + two_pi, y[0])
        out[i] = y0 if x1 == x0 else y0 + (a - x0) * (y1 - y0) / (x1 - x0)
    return out
