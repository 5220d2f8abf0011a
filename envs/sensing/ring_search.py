"""The full search's defence against bright impostors: the ring among several peaks per line.

The coarse pass of a full search (``perception.extract_ring`` without a band) looks along 180
radial lines for the laser. On a clean frame the strongest peak on each line is the ring; on a
real one it may be a secondary reflection of the laser, a weld seam's glint or a bloomed
distractor, and a ring band built through those would lead the fine pass astray. So each line
keeps up to three peaks, every peak is reconstructed on the assumed laser plane, and the
circle most lines agree on picks one peak per line (or none).
"""

from __future__ import annotations

import numpy as np

from .circlefit import circle_through


def line_candidates(score: np.ndarray, min_contrast: float, half_window: int,
                     k: int = 3) -> np.ndarray:
    """Up to ``k`` sub-pixel peaks per row of a score array (n, k; NaN where fewer), strongest
    first: :func:`line_peaks` again with each found peak's neighbourhood suppressed."""
    s = score.copy()
    out = np.full((len(s), k), np.nan)
    base = np.median(score, axis=1, keepdims=True)
    for j in range(k):
        pos, _ = line_peaks(s, min_contrast, half_window)
        out[:, j] = pos
        hit = np.isfinite(pos)
        if not hit.any():
            break
        cols = np.arange(s.shape[1])[None, :]
        near = hit[:, None] & (np.abs(cols - np.nan_to_num(pos)[:, None]) <= 3 * half_window)
        s = np.where(near, base, s)
    return out


def line_peaks(score: np.ndarray, min_contrast: float, half_window: int, ends: int = 0):
    """Sub-pixel peak (in sample units) and strength per row of a score array; NaN where none.

    The background level and noise come from the row's median and MAD, or, with ``ends > 0``,
    from that many samples at each end of the row (cheaper; used in the narrow tracking band).
    """
    if ends:
        tails = np.concatenate([score[:, :ends], score[:, -ends:]], axis=1)
        n_tails = tails.shape[1]
        base = tails.sum(axis=1, keepdims=True) / n_tails  # mean and std, spelled out: cheaper
        dev = tails - base
        noise = np.sqrt((dev * dev).sum(axis=1) / n_tails)
        s = score - base
    else:
        base = np.median(score, axis=1, keepdims=True)
        s = score - base
        noise = 1.4826 * np.median(np.abs(s), axis=1)
    m, n = s.shape
    rows = np.arange(m)
    k = np.argmax(s, axis=1)
    peak = s[rows, k]
    found = peak > np.maximum(min_contrast, 6.0 * noise)
    # Score-weighted centroid over a window about the line's width (weights above 30 % of peak);
    # zero padding keeps windows at the row's ends in range.
    padded = np.zeros((m, n + 2 * half_window), s.dtype)
    padded[:, half_window:half_window + n] = s
    win = padded[rows[:, None], k[:, None] + np.arange(2 * half_window + 1)]
    w = np.maximum(win - 0.3 * peak[:, None], 0.0)
    offs = np.arange(-half_window, half_window + 1, dtype=s.dtype)
    wsum = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = k + (w @ offs) / wsum
    pos[~found | (wsum <= 0)] = np.nan
    return pos, peak


#: The coarse pass's consensus: a candidate is on the ring within this share of its radius.
CANDIDATE_TOLERANCE = 0.02


def candidate_brightness(samples: np.ndarray, cands: np.ndarray) -> np.ndarray:
    """Each candidate's vote (n, k): 1, plus its brightness (the sum of its three channels
    above the line's median, at the nearest sample) per 100 DN; 0 where no candidate. The
    laser's own line is the brightest of its light even where it has bloomed white and its
    colour score dipped; its reflections are not. (On a bright wall the laser may be no
    brighter than the wall: then each line counts once.)"""
    lum = samples.astype(np.float32).sum(axis=-1)
    lum = lum - np.median(lum, axis=1, keepdims=True)
    idx = np.clip(np.rint(np.nan_to_num(cands, nan=0.0)).astype(int), 0, lum.shape[1] - 1)
    out = np.take_along_axis(lum, idx, axis=1)
    return np.where(np.isfinite(cands), 1.0 + np.maximum(out, 0.0) / 100.0, 0.0)


def ring_among_candidates(cands: np.ndarray, uv: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Per radial line, the candidate peak (of ``cands``, n x k) on the circle the lines' light
    agrees on, NaN where none is; ``uv`` (n, k, 2): the candidates' points on the assumed laser
    plane; ``weight`` (n, k): each candidate's vote (its brightness). RANSAC over triples of
    lines a third of the way round each other (a seeded, fixed draw: the same frame gives the
    same answer), each with a random one of its candidates; a circle's support is the summed
    weight of the nearest candidate within tolerance on each line."""
    n, k = cands.shape
    if np.isfinite(uv[..., 0]).sum() < 3:
        return np.full(n, np.nan)
    rng = np.random.default_rng(0x21C6)
    lines = rng.integers(0, n, 400)
    tri = np.stack([lines, (lines + n // 3) % n, (lines + 2 * n // 3) % n], axis=1)
    pick = rng.integers(0, k, tri.shape)
    centres, radii = circle_through(*(uv[tri[:, i], pick[:, i]] for i in range(3)))
    # The ring's scale: how far the strongest peaks lie from the plane's origin. Circles far
    # larger or smaller are no ring (a huge one would hold every peak within its tolerance).
    scale = float(np.nanmedian(np.hypot(uv[:, 0, 0], uv[:, 0, 1])))
    good = np.isfinite(radii) & (radii > 0.25 * scale) & (radii < 4.0 * scale)
    if not good.any():
        return cands[:, 0]
    centres, radii = centres[good], radii[good]
    dist = np.abs(np.hypot(uv[None, ..., 0] - centres[:, None, None, 0],
                           uv[None, ..., 1] - centres[:, None, None, 1]) - radii[:, None, None])
    dist = np.where(np.isnan(dist), np.inf, dist)
    tol = CANDIDATE_TOLERANCE * np.minimum(radii, 2.0 * scale)[:, None]
    nearest = dist.argmin(axis=2)
    lines_ = np.arange(n)[None, :]
    close = np.take_along_axis(dist, nearest[..., None], axis=2)[..., 0] < tol
    votes = (close * weight[lines_, nearest]).sum(axis=1)
    best = int(np.argmax(votes))
    d = dist[best]
    choice = np.argmin(d, axis=1)
    pos = cands[np.arange(n), choice]
    pos[d[np.arange(n), choice] >= tol[best, 0]] = np.nan
    return pos
