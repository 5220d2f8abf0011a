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

from .camera import OcamCamera
from .circlefit import circle_through
from .geometry import SensorGeometry


def line_candidates(score: np.ndarray, min_contrast: float, half_window: int,
                     k: int = 3) -> np.ndarray:
    """Up to ``k`` sub-pixel peaks per row of a score array (n, k; NaN where fewer), strongest
    first: :func:`perception.line_peaks` again with each found peak's neighbourhood suppressed."""
    s = score.copy()
    out = np.full((len(s), k), np.nan)
    base = np.median(score, axis=1, keepdims=True)
    from .perception import line_peaks  # perception calls this module: import when called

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


#: The coarse pass's consensus: a candidate is on the ring within this share of its radius.
CANDIDATE_TOLERANCE = 0.02


def ring_among_candidates(cands: np.ndarray, r0: float, camera: OcamCamera,
                           geometry: SensorGeometry, alpha: np.ndarray) -> np.ndarray:
    """Per radial line, the candidate peak (in samples from ``r0``) on the circle most lines
    agree on, NaN where none is: RANSAC over triples of lines a third of the way round each
    other (a seeded, fixed draw: the same frame gives the same answer), each with a random one
    of its candidates, all reconstructed on the assumed laser plane."""
    from .perception import reconstruct  # perception calls this module: import when called

    n, k = cands.shape
    rho = r0 + cands
    sin, cos = np.sin(alpha)[:, None], np.cos(alpha)[:, None]
    rc = np.stack([camera.centre[0] - rho * sin, camera.centre[1] + rho * cos], axis=-1)
    ok = np.isfinite(rho)
    uv = np.full((n, k, 2), np.nan)
    if ok.sum() < 3:
        return np.full(n, np.nan)
    uv[ok] = reconstruct(rc[ok], camera, geometry)[2]
    rng = np.random.default_rng(0x21C6)
    lines = rng.integers(0, n, 400)
    tri = np.stack([lines, (lines + n // 3) % n, (lines + 2 * n // 3) % n], axis=1)
    pick = rng.integers(0, k, tri.shape)
    centres, radii = circle_through(*(uv[tri[:, i], pick[:, i]] for i in range(3)))
    good = np.isfinite(radii)
    if not good.any():
        return cands[:, 0]
    centres, radii = centres[good], radii[good]
    dist = np.abs(np.hypot(uv[None, ..., 0] - centres[:, None, None, 0],
                           uv[None, ..., 1] - centres[:, None, None, 1]) - radii[:, None, None])
    dist = np.where(np.isnan(dist), np.inf, dist)
    tol = CANDIDATE_TOLERANCE * radii[:, None]
    votes = (dist.min(axis=2) < tol).sum(axis=1)
    best = int(np.argmax(votes))
    d = dist[best]
    choice = np.argmin(d, axis=1)
    pos = cands[np.arange(n), choice]
    pos[d[np.arange(n), choice] >= tol[best, 0]] = np.nan
    return pos

