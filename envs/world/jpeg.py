"""Baseline JPEG's lossy steps, compiled (numba), on chosen 16 x 16 blocks of a frame.

A camera that sends JPEG frames loses what baseline JPEG loses: the colour is converted to
YCbCr (JFIF), the chroma is averaged over 2 x 2 pixels (4:2:0), each 8 x 8 block's DCT is
quantised with the standard tables scaled to the quality (IJG's rule), and decoding inverts
the steps (chroma replicated back). The entropy coding is lossless and is skipped. Blocks are
independent, so the renderer compresses the whole frame at a redraw and, every frame, only the
16 x 16 blocks (MCUs) the laser band touched: the result is the same as compressing the whole
frame each time.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

_LUMA = np.array([
    16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55,
    14, 13, 16, 24, 40, 57, 69, 56, 14, 17, 22, 29, 51, 87, 80, 62,
    18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113, 92,
    49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99], float).reshape(8, 8)
_CHROMA = np.array([
    17, 18, 24, 47, 99, 99, 99, 99, 18, 21, 26, 66, 99, 99, 99, 99,
    24, 26, 56, 99, 99, 99, 99, 99, 47, 66, 99, 99, 99, 99, 99, 99,
    99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
    99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99], float).reshape(8, 8)


@lru_cache(maxsize=8)
def quant_tables(quality: int) -> np.ndarray:
    """(2, 8, 8) float32 luma and chroma quantisers at ``quality`` (1-100, IJG's scaling of the
    standard tables)."""
    if not 1 <= quality <= 100:
        raise ValueError(f"jpeg quality must lie in 1..100, got {quality}")
    scale = 5000 / quality if quality < 50 else 200 - 2 * quality
    q = np.clip(np.floor((np.stack([_LUMA, _CHROMA]) * scale + 50) / 100), 1, 255).astype(np.float32)
    q.flags.writeable = False  # cached
    return q


def _dct_matrix() -> np.ndarray:
    k, n = np.mgrid[0:8, 0:8]
    c = np.cos((2 * n + 1) * k * math.pi / 16) * np.sqrt(2 / 8)
    c[0] /= np.sqrt(2)
    return c.astype(np.float32)


DCT = _dct_matrix()  # orthonormal: X = C^T F C
DCT_T = np.ascontiguousarray(DCT.T)


#: Blocks transformed side by side: a tile's (64, TILE) float32 and its buffer stay in L1.
TILE = 64


@njit(cache=True, inline="always")
def _left(a, x, out):
    """out = a @ x for a tile of 8 x 8 float32 blocks laid out (64, blocks): each sum over k in
    order from 0, the blocks side by side (views indexed from 0: the loop vectorises). Rows
    8 i .. 8 i + 7 of a tile are contiguous, so each (i, k) is one pass."""
    span = 8 * x.shape[1]
    xf, of = x.reshape(-1), out.reshape(-1)
    for i in range(8):
        o = of[i * span:(i + 1) * span]
        o[:] = np.float32(0.0)
        for k in range(8):
            f, r = a[i, k], xf[k * span:(k + 1) * span]
            for q in range(span):
                o[q] += f * r[q]


@njit(cache=True, inline="always")
def _right(x, a, out):
    """out = x @ a for a batch of blocks laid out as in :func:`_left`."""
    for i in range(8):
        for j in range(8):
            o = out[8 * i + j]
            o[:] = np.float32(0.0)
            for k in range(8):
                f, r = a[k, j], x[8 * i + k]
                for b in range(o.shape[0]):
                    o[b] += f * r[b]


@njit(cache=True)
def _quantise_blocks(x, c, ct, q, tmp):
    """Each block of ``x`` ((64, blocks), level-shifted) -> DCT (C x C^T) -> quantised with
    ``q`` -> inverse DCT (C^T F C), in place; ``ct`` is C^T, ``tmp`` a buffer like ``x``."""
    qinv = (np.float32(1.0) / q).astype(np.float32)
    _left(c, x, tmp)
    _right(tmp, ct, x)
    for i in range(8):
        for j in range(8):  # round half up, without floor's call (|coefficient / q| < 2048)
            o, qi, qq = x[8 * i + j], qinv[i, j], q[i, j]
            for b in range(o.shape[0]):
                o[b] = np.float32(np.int32(o[b] * qi + np.float32(4096.5)) - 4096) * qq
    _left(ct, x, tmp)
    _right(tmp, c, x)


@njit(cache=True, inline="always")
def _put(dst, r, c, ch, val):
    dst[r, c, ch] = 0 if val <= 0.0 else (255 if val >= 255.0 else np.uint8(val))


@njit(cache=True)
def compress_mcus(src, dst, flags, quant, c, ct):
    """JPEG-compress (and decode) every 16 x 16 block ``(i, j)`` with ``flags[i, j]`` of the RGB
    uint8 ``src`` into ``dst``; ``quant``: :func:`quant_tables`, ``c``, ``ct``: the DCT matrix
    and its transpose. Blocks past the frame's edge are padded by replication, as encoders do.
    The flagged blocks' 8 x 8 DCTs are taken side by side (the loop over blocks vectorises)."""
    h, w = src.shape[0], src.shape[1]
    where = np.argwhere(flags)
    n = where.shape[0]
    # Block g sits in tile g // TILE, lane g % TILE: luma block 4 m + 2 by + bx of MCU m,
    # chroma Cb of MCU m at m and its Cr at n + m. Zeros: the last tile's unused lanes.
    luma = np.zeros(((4 * n + TILE - 1) // TILE, 64, TILE), np.float32)
    chroma = np.zeros(((2 * n + TILE - 1) // TILE, 64, TILE), np.float32)
    ycc = np.empty((3, 16, 16), np.float32)
    for m in range(n):
        r0, c0 = where[m, 0] * 16, where[m, 1] * 16
        for y in range(16):
            rr = min(r0 + y, h - 1)
            for x in range(16):
                cc = min(c0 + x, w - 1)
                R = np.float32(src[rr, cc, 0])
                G = np.float32(src[rr, cc, 1])
                B = np.float32(src[rr, cc, 2])
                ycc[0, y, x] = (np.float32(0.299) * R + np.float32(0.587) * G
                                + np.float32(0.114) * B - np.float32(128.0))
                ycc[1, y, x] = (np.float32(-0.168736) * R - np.float32(0.331264) * G
                                + np.float32(0.5) * B)
                ycc[2, y, x] = (np.float32(0.5) * R - np.float32(0.418688) * G
                                - np.float32(0.081312) * B)
        for by in range(2):
            for bx in range(2):
                g = 4 * m + 2 * by + bx
                tile, lane = luma[g // TILE], g % TILE
                for y in range(8):
                    for x in range(8):
                        tile[8 * y + x, lane] = ycc[0, 8 * by + y, 8 * bx + x]
        for ch in range(1, 3):
            g = m if ch == 1 else n + m
            tile, lane = chroma[g // TILE], g % TILE
            for y in range(8):
                for x in range(8):
                    tile[8 * y + x, lane] = np.float32(0.25) * (
                        ycc[ch, 2 * y, 2 * x] + ycc[ch, 2 * y, 2 * x + 1]
                        + ycc[ch, 2 * y + 1, 2 * x] + ycc[ch, 2 * y + 1, 2 * x + 1])
    tmp = np.empty((64, TILE), np.float32)
    for t in range(luma.shape[0]):
        _quantise_blocks(luma[t], c, ct, quant[0], tmp)
    for t in range(chroma.shape[0]):
        _quantise_blocks(chroma[t], c, ct, quant[1], tmp)
    for m in range(n):
        r0, c0 = where[m, 0] * 16, where[m, 1] * 16
        cb, cb_lane = chroma[m // TILE], m % TILE
        cr, cr_lane = chroma[(n + m) // TILE], (n + m) % TILE
        for by in range(2):
            for bx in range(2):
                g = 4 * m + 2 * by + bx
                tile, lane = luma[g // TILE], g % TILE
                for y in range(min(8, h - r0 - 8 * by)):
                    for x in range(min(8, w - c0 - 8 * bx)):
                        yy = tile[8 * y + x, lane] + np.float32(128.5)  # + 0.5: rounding
                        p = 8 * (4 * by + y // 2) + 4 * bx + x // 2
                        u, v = cb[p, cb_lane], cr[p, cr_lane]
                        r, c = r0 + 8 * by + y, c0 + 8 * bx + x
                        _put(dst, r, c, 0, yy + np.float32(1.402) * v)
                        _put(dst, r, c, 1, yy - np.float32(0.344136) * u - np.float32(0.714136) * v)
                        _put(dst, r, c, 2, yy + np.float32(1.772) * u)


@njit(cache=True)
def flag_spans(flags, spans):
    """Mark the 16 x 16 blocks any of the row ``spans`` (row, first col, last col + 1) touch."""
    for i in range(spans.shape[0]):
        bi = spans[i, 0] // 16
        for bj in range(spans[i, 1] // 16, (spans[i, 2] - 1) // 16 + 1):
            flags[bi, bj] = True


def compress(image: np.ndarray, quality: int) -> np.ndarray:
    """The whole frame through JPEG at ``quality`` (a new uint8 array)."""
    h, w = image.shape[:2]
    out = np.empty_like(image)
    flags = np.ones(((h + 15) // 16, (w + 15) // 16), np.bool_)
    compress_mcus(np.ascontiguousarray(image), out, flags, quant_tables(quality), DCT, DCT_T)
    return out
