"""Circle fitting on 2-D points: algebraic starts, geometric refinement, a robust combination.

Pure functions on ``(N, 2)`` arrays. Written here rather than taken from scipy because the
sensing loop runs it every frame on a few hundred points, where a vectorised Gauss-Newton takes
tens of microseconds and ``scipy.optimize.least_squares`` about a millisecond of overhead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CircleFit:
    centre: np.ndarray  # (2,)
    radius: float
    residual_rms: float  # geometric residual RMS over the inliers
    inliers: np.ndarray  # (N,) bool


def kasa(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Kasa's algebraic fit: least squares on ``x^2 + y^2 + D x + E y + F = 0``.

    Fast and exact on noiseless data, biased towards small circles on short noisy arcs.
    """
    p = np.asarray(points, float)
    m = p.mean(axis=0)
    q = p - m
    a = np.column_stack([q, np.ones(len(q))])
    b = -(q**2).sum(axis=1)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    c = np.array([-d / 2, -e / 2])
    return c + m, float(np.sqrt(max(c @ c - f, 0.0)))


def taubin(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Taubin's algebraic fit (gradient-weighted), solved by Newton on its characteristic cubic.

    Nearly unbiased on partial arcs; the usual start for a geometric fit.
    """
    p = np.asarray(points, float)
    m = p.mean(axis=0)
    x, y = (p - m).T
    z = x * x + y * y
    mxx, myy, mxy = (x * x).mean(), (y * y).mean(), (x * y).mean()
    mxz, myz, mzz = (x * z).mean(), (y * z).mean(), (z * z).mean()
    mz = mxx + myy
    cov_xy = mxx * myy - mxy * mxy
    var_z = mzz - mz * mz
    a3, a2 = 4.0 * mz, -3.0 * mz * mz - mzz
    a1 = var_z * mz + 4.0 * cov_xy * mz - mxz * mxz - myz * myz
    a0 = mxz * (mxz * myy - myz * mxy) + myz * (myz * mxx - mxz * mxy) - var_z * cov_xy
    root, value = 0.0, np.inf
    for _ in range(50):  # Newton from 0 finds the smallest positive root of the cubic
        new_value = a0 + root * (a1 + root * (a2 + root * a3))
        if abs(new_value) > abs(value):
            break
        value = new_value
        slope = a1 + root * (2 * a2 + 3 * a3 * root)
        if slope == 0:
            break
        step = value / slope
        root -= step
        if abs(step) <= 1e-12 * max(abs(root), 1e-300):
            break
    det = root * root - root * mz + cov_xy
    if det == 0:
        return kasa(points)
    cx = (mxz * (myy - root) - myz * mxy) / det / 2.0
    cy = (myz * (mxx - root) - mxz * mxy) / det / 2.0
    return np.array([cx, cy]) + m, float(np.sqrt(cx * cx + cy * cy + mz))


def circle_through(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circles through point triples (arrays of shape (K, 2)): centres (K, 2), radii (K,).

    Collinear triples give NaN.
    """
    ax, ay = p1.T
    bx, by = p2.T
    cx, cy = p3.T
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
        uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    centres = np.column_stack([ux, uy])
    return centres, np.hypot(ax - ux, ay - uy)


def geometric(points: np.ndarray, centre: np.ndarray, radius: float,
              weights: np.ndarray | None = None, iterations: int = 10) -> tuple[np.ndarray, float]:
    """Weighted geometric least squares, ``min sum w (|p - c| - r)^2``, by Gauss-Newton."""
    p = np.asarray(points, float)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, float)
    c, r = np.asarray(centre, float).copy(), float(radius)
    for _ in range(iterations):
        d = p - c
        dist = np.hypot(d[:, 0], d[:, 1])
        dist = np.where(dist > 0, dist, 1e-12)
        res = dist - r
        jac = np.column_stack([-d / dist[:, None], -np.ones(len(p))])
        jw = jac * w[:, None]
        try:
            step = np.linalg.solve(jw.T @ jac, -(jw.T @ res))
        except np.linalg.LinAlgError:
            break
        c += step[:2]
        r += step[2]
        if np.abs(step).max() < 1e-9 * max(r, 1.0):
            break
    return c, r


def robust_fit(points: np.ndarray, min_points: int = 5, noise_floor: float = 0.05,
               ransac_tolerance: float = 5.0) -> CircleFit | None:
    """Robust circle fit for a ring with outliers and missing arcs.

    1. Hypotheses from triples spaced a third of the way round the point list (deterministic,
       no random stream needed); keep the one with most points within ``ransac_tolerance``.
    2. Taubin on that consensus set, then geometric refinement with Tukey biweights, the scale
       from the median absolute deviation (not below ``noise_floor``).
    3. Inliers are points within 3.5 scales; a final unweighted geometric fit on them.

    Returns None when fewer than ``min_points`` points remain.
    """
    p = np.asarray(points, float)
    p = p[np.all(np.isfinite(p), axis=1)]
    n = len(p)
    if n < max(min_points, 3):
        return None
    idx = np.unique(np.linspace(0, n, 32, endpoint=False).astype(int))
    third = n // 3
    centres, radii = circle_through(p[idx], p[(idx + third) % n], p[(idx + 2 * third) % n])
    ok = np.isfinite(radii)
    if not ok.any():
        return None
    centres, radii = centres[ok], radii[ok]
    res = np.abs(np.hypot(p[None, :, 0] - centres[:, None, 0], p[None, :, 1] - centres[:, None, 1])
                 - radii[:, None])
    tol = np.maximum(ransac_tolerance, 0.01 * radii)[:, None]
    best = int(np.argmax((res < tol).sum(axis=1)))
    consensus = res[best] < tol[best, 0]
    if consensus.sum() < max(min_points, 3):
        return None
    c, r = taubin(p[consensus])
    scale = noise_floor
    for _ in range(4):
        resid = np.hypot(*(p - c).T) - r
        scale = max(1.4826 * np.median(np.abs(resid - np.median(resid))), noise_floor)
        u = resid / (4.685 * scale)
        w = np.where(np.abs(u) < 1, (1 - u * u) ** 2, 0.0)
        if (w > 0).sum() < 3:
            break
        c, r = geometric(p, c, r, w, iterations=4)
    resid = np.hypot(*(p - c).T) - r
    inliers = np.abs(resid) < 3.5 * scale
    if inliers.sum() < max(min_points, 3):
        return None
    c, r = geometric(p[inliers], c, r)
    resid = np.hypot(*(p[inliers] - c).T) - r
    mask = np.zeros(len(points), bool)
    finite = np.all(np.isfinite(np.asarray(points, float)), axis=1)
    mask[np.nonzero(finite)[0][inliers]] = True
    return CircleFit(centre=c, radius=float(r), residual_rms=float(np.sqrt(np.mean(resid**2))),
                     inliers=mask)
