"""The renderer's sensor noise: fixed banks of Gaussian samples, read at random offsets.

Drawing millions of fresh normals per frame would cost more than the rest of the frame, so a
frame reads a randomly shifted, sign-flipped window of a fixed bank (full frames) or the band's
pixels in order from a random offset of a 1-D bank (the laser band, ``raster.paint_ring``).
"""

from __future__ import annotations

import cv2
import numpy as np

from . import raster

NOISE_PAD = 64
NOISE_BANKS: dict[tuple[int, int], np.ndarray] = {}


def noise_bank(h: int, w: int) -> np.ndarray:
    """A fixed (h + pad, w + pad, 3) bank of standard-normal samples, one per image size."""
    bank = NOISE_BANKS.get((h, w))
    if bank is None:
        if len(NOISE_BANKS) >= 3:
            NOISE_BANKS.pop(next(iter(NOISE_BANKS)))
        bank = np.random.default_rng(0x5EED).standard_normal(
            (h + NOISE_PAD, w + NOISE_PAD, 3), dtype=np.float32)
        NOISE_BANKS[(h, w)] = bank
    return bank


def add_noise(img: np.ndarray, sigma: float, rng: np.random.Generator) -> None:
    """Add ``sigma`` times a standard-normal field, a random window of the bank, maybe negated."""
    h, w = img.shape[:2]
    bank = noise_bank(h, w)
    dr, flip = rng.integers(0, NOISE_PAD, 2), rng.integers(0, 2)
    window = bank[dr[0]:dr[0] + h, dr[1]:dr[1] + w]
    cv2.scaleAdd(window, -sigma if flip else sigma, img, dst=img)


BAND_BANK: list[np.ndarray] = []


def band_noise_bank() -> np.ndarray:
    """The fixed standard normals the laser band's noise is read from (``raster.NOISE_BANK_SIZE``)."""
    if not BAND_BANK:
        BAND_BANK.append(np.random.default_rng(0xBA5D).standard_normal(
            raster.NOISE_BANK_SIZE).astype(np.float32))
    return BAND_BANK[0]


INT_NOISE_BANKS: dict[tuple[int, int, float], np.ndarray] = {}


def noise_window_int(h: int, w: int, sigma: float, rng: np.random.Generator):
    """The noise bank scaled by ``sigma`` and rounded to integers (cached; int8 while it fits, so
    that a redraw reads half the bytes), and a random window (row and column offset) and sign of
    it, for adding to a uint8 frame in one saturating pass."""
    key = (h, w, float(sigma))
    bank = INT_NOISE_BANKS.get(key)
    if bank is None:
        if len(INT_NOISE_BANKS) >= 3:
            INT_NOISE_BANKS.pop(next(iter(INT_NOISE_BANKS)))
        values = np.rint(noise_bank(h, w) * sigma)
        small = np.abs(values).max() <= 127
        bank = values.astype(np.int8 if small else np.int16)
        INT_NOISE_BANKS[key] = bank
    dr, flip = rng.integers(0, NOISE_PAD, 2), rng.integers(0, 2)
    return bank, int(dr[0]), int(dr[1]), (-1 if flip else 1)
