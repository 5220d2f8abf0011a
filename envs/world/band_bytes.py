"""The laser band's bytes, compiled (numba): a frame's band put back, and a plain line's band
written, in loops the compiler vectorises (see ``raster`` for the band and its light).

Every loop runs over views indexed from 0 (``a[o:o + n]``, then ``a[q]`` for ``q`` in
``range(n)``): numba tests any index it cannot prove non-negative, and that test stops the
vectoriser (3x slower here).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def restore_spans(frame, saved, spans):
    """Put the pixels of ``spans`` back to the values ``raster.paint_spans`` found there
    (``frame`` C-contiguous, as the renderer's is)."""
    width = frame.shape[1]
    dst, src = frame.reshape(-1), saved.reshape(-1)
    o = 0
    for i in range(spans.shape[0]):  # flat views indexed from 0: a copy the compiler vectorises
        a = 3 * (spans[i, 0] * width + spans[i, 1])
        n = 3 * (spans[i, 2] - spans[i, 1])
        d, b = dst[a:a + n], src[o:o + n]
        for q in range(n):
            d[q] = b[q]
        o += n


@njit(cache=True, inline="always")
def _to_bytes(light, bg, noise, noise_gain) -> None:
    """Background + light (+ noise), rounded and saturated into ``bg``, as in
    ``raster.paint_spans``."""
    if noise_gain != 0.0:
        for q in range(light.shape[0]):
            v = abs((bg[q] + light[q]) + noise_gain * noise[q]) + 0.5  # as cv2.convertScaleAbs
            bg[q] = 255 if v >= 255.0 else np.uint8(v)
    else:
        for q in range(light.shape[0]):
            v = abs(bg[q] + light[q]) + 0.5
            bg[q] = 255 if v >= 255.0 else np.uint8(v)


@njit(cache=True)
def paint_plain_band(frame, clean, spans, light, sub, k0, k1, k2, noise, noise_key, noise_gain,
                     saved) -> bool:
    """``raster.paint_spans``' pixel loop for a plain line (no speckle, gain map or bloom), as
    long passes over the band's bytes gathered from its spans: the same arithmetic in the same
    order, hence the same bytes, 2-3x faster. ``False``, nothing written, where a pixel lies
    outside the lens's field or the band needs more noise than the bank holds: the general
    loop paints that band. The frame and background must be C-contiguous (the renderer's are)."""
    n_px = saved.shape[0]
    if 3 * n_px > noise.shape[0]:  # the band reads the bank round more than once
        return False
    lit = np.empty(3 * n_px)
    totals = light if sub == 1 else np.empty(n_px)
    if sub > 1:
        for p in range(n_px):
            px, total = light[p * sub:(p + 1) * sub], 0.0
            for k in range(sub):
                total += px[k]
            totals[p] = total / sub
    outside = False
    for p in range(n_px):
        outside |= not totals[p] == totals[p]
    if outside:
        return False
    for p in range(n_px):  # 0.0 + x and x / 1 are x: the general loop's sum and mean
        total = totals[p]
        lit[3 * p], lit[3 * p + 1], lit[3 * p + 2] = total * k0, total * k1, total * k2
    width = frame.shape[1]
    src, dst, keep = clean.reshape(-1), frame.reshape(-1), saved.reshape(-1)
    bg = np.empty(3 * n_px, np.uint8)
    o = 0
    for i in range(spans.shape[0]):  # gather the background, save the frame's pixels
        a = 3 * (spans[i, 0] * width + spans[i, 1])
        n = 3 * (spans[i, 2] - spans[i, 1])
        d, s, k, b = dst[a:a + n], src[a:a + n], keep[o:o + n], bg[o:o + n]
        for q in range(n):
            k[q], b[q] = d[q], s[q]
        o += n
    # The bank is read in order from noise_key, round its end.
    size = noise.shape[0]
    start = noise_key & (size - 1)
    head = min(3 * n_px, size - start)
    _to_bytes(lit[:head], bg[:head], noise[start:start + head], noise_gain)
    _to_bytes(lit[head:], bg[head:], noise[:3 * n_px - head], noise_gain)
    restore_spans(frame, bg.reshape((n_px, 3)), spans)  # scattered back: the same copy
    return True
