"""The ring tracker's inner loop, compiled (numba): scan a narrow band along each radial line.

``perception.extract_ring`` in tracking mode samples every fine azimuth's radial line in a band
round the last frame's ring, scores each sample for laser light and takes a sub-pixel centroid
of the line. Done with OpenCV and numpy this is a dozen passes over small arrays; here it is
one pass per line, with the same rules (see ``perception.laser_score`` and
``perception._line_peaks`` with ``ends``) and exact bilinear interpolation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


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
