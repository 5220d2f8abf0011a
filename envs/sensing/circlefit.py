"""Circle fitting on 2-D points: algebraic starts, geometric refinement, a robust combination.

Pure functions on ``(N, 2)`` arrays. Written here rather than taken from scipy because the
sensing loop runs it every frame on a few hundred points, where a vectorised Gauss-Newton takes
tens of microseconds and ``scipy.optimize.least_squares`` about a millisecond of overhead.
Taubin's fit is compiled (numba) so that the fast sensing kernel can call it too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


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
    cu, cv, r = taubin_uv(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]))
    if not np.isfinite(r):
        return kasa(points)
    return np.array([cu, cv]), float(r)


@njit(cache=True)
def taubin_uv(u, v):
    """Taubin's circle (centre u, centre v, radius) through points given as coordinate arrays
    (compiled: fast sensing calls it from its own kernel); NaN when the cubic degenerates."""
    n = u.shape[0]
    mu, mv = u.mean(), v.mean()
    mxx = myy = mxy = mxz = myz = mzz = 0.0
    for i in range(n):
        x, y = u[i] - mu, v[i] - mv
        z = x * x + y * y
        mxx += x * x
        myy += y * y
        mxy += x * y
        mxz += x * z
        myz += y * z
        mzz += z * z
    mxx, myy, mxy, mxz, myz, mzz = mxx / n, myy / n, mxy / n, mxz / n, myz / n, mzz / n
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
        return np.nan, np.nan, np.nan
    cx = (mxz * (myy - root) - myz * mxy) / det / 2.0
    cy = (myz * (mxx - root) - mxz * mxy) / det / 2.0
    return cx + mu, cy + mv, math.sqrt(cx * cx + cy * cy + mz)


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
    c = np.asarray(centre, float)
    cx, cy, r = _gauss_newton(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                              np.ascontiguousarray(w), float(c[0]), float(c[1]), float(radius),
                              iterations)
    return np.array([cx, cy]), r


@njit(cache=True)
def _gauss_newton(x, y, w, cx, cy, r, iterations):
    sw = w.sum()
    for _ in range(iterations):
        # Normal equations (J^T W J) step = -J^T W res, J's rows (-ux, -uy, -1), in closed form.
        a11 = a12 = a22 = a13 = a23 = g1 = g2 = g3 = 0.0
        for i in range(x.shape[0]):
            dx, dy = x[i] - cx, y[i] - cy
            dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
            ux, uy = dx / dist, dy / dist
            res = dist - r
            wx, wy = w[i] * ux, w[i] * uy
            a11 += wx * ux
            a12 += wx * uy
            a22 += wy * uy
            a13 += wx
            a23 += wy
            g1 += wx * res
            g2 += wy * res
            g3 += w[i] * res
        m11 = a22 * sw - a23 * a23
        m12 = a13 * a23 - a12 * sw
        m13 = a12 * a23 - a13 * a22
        det = a11 * m11 + a12 * m12 + a13 * m13
        if det == 0 or not math.isfinite(det):
            break
        m22 = a11 * sw - a13 * a13
        m23 = a12 * a13 - a11 * a23
        m33 = a11 * a22 - a12 * a12
        s1 = (m11 * g1 + m12 * g2 + m13 * g3) / det
        s2 = (m12 * g1 + m22 * g2 + m23 * g3) / det
        s3 = (m13 * g1 + m23 * g2 + m33 * g3) / det
        cx, cy, r = cx + s1, cy + s2, r + s3
        if max(abs(s1), abs(s2), abs(s3)) < 1e-7 * max(r, 1.0):
            break
    return cx, cy, r


def robust_fit(points: np.ndarray, min_points: int = 5, noise_floor: float = 0.05,
               ransac_tolerance: float = 5.0,
               prior: tuple[np.ndarray, float] | None = None) -> CircleFit | None:
    """Robust circle fit for a ring with outliers and missing arcs.

    1. Start: ``prior`` (centre, radius) when tracking; otherwise hypotheses from triples spaced a
       third of the way round the point list (deterministic, no random stream needed), keeping
       the one with most points within ``ransac_tolerance``, and Taubin on its consensus set.
    2. and 3.: :func:`refine_robust` (one round of two Gauss-Newton steps from a prior, three
       of three from a RANSAC start).

    Returns None when fewer than ``min_points`` points remain.
    """
    pts = np.asarray(points, float)
    finite = np.all(np.isfinite(pts), axis=1)
    p = pts[finite]
    need = max(min_points, 3)
    if len(p) < need:
        return None
    if prior is None:
        start = _ransac_start(p, ransac_tolerance, need)
        if start is None:
            return None
        (cx, cy), r = start
    else:
        (cx, cy), r = prior
    rounds = 1 if prior is not None else 3
    out, inliers = refine_robust(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                                 float(cx), float(cy), float(r), rounds, 2 if rounds == 1 else 3,
                                 noise_floor, need)
    if not out[4]:
        return None
    mask = np.zeros(len(pts), bool)
    mask[np.nonzero(finite)[0][inliers]] = True
    return CircleFit(centre=out[:2].copy(), radius=float(out[2]), residual_rms=float(out[3]),
                     inliers=mask)


@njit(cache=True)
def refine_robust(x, y, cx, cy, r, rounds, iterations, noise_floor, need):
    """The robust refinement of a circle from a start (compiled: the tracker calls it too).

    ``rounds`` times: residuals, a scale from their median absolute deviation (not below
    ``noise_floor``), Tukey biweights, ``iterations`` weighted Gauss-Newton steps. Inliers are
    the points within 3.5 scales; a final unweighted fit on them.

    Returns ``([cx, cy, r, rms, ok], inliers)``; ok is 0 with fewer than ``need`` inliers.
    """
    n = x.shape[0]
    resid = np.empty(n)
    w = np.empty(n)
    scale = noise_floor
    for _ in range(rounds):
        for i in range(n):
            resid[i] = math.sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2) - r
        mid = np.median(resid)
        scale = max(1.4826 * np.median(np.abs(resid - mid)), noise_floor)
        kept = 0
        for i in range(n):
            u = resid[i] / (4.685 * scale)
            w[i] = (1.0 - u * u) ** 2 if abs(u) < 1.0 else 0.0
            kept += w[i] > 0.0
        if kept < 3:
            break
        cx, cy, r = _gauss_newton(x, y, w, cx, cy, r, iterations)
    inliers = np.empty(n, np.bool_)
    for i in range(n):
        inliers[i] = abs(math.sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2) - r) < 3.5 * scale
    out = np.zeros(5)
    k = inliers.sum()
    if k < need:
        return out, inliers
    xi, yi = x[inliers], y[inliers]
    cx, cy, r = _gauss_newton(xi, yi, np.ones(k), cx, cy, r, iterations)
    total = 0.0
    for i in range(k):
        d = math.sqrt((xi[i] - cx) ** 2 + (yi[i] - cy) ** 2) - r
        total += d * d
    out[0], out[1], out[2], out[3], out[4] = cx, cy, r, math.sqrt(total / k), 1.0
    return out, inliers


def algebraic_fit(points: np.ndarray) -> CircleFit | None:
    """Taubin's circle through all (finite) points, as a :class:`CircleFit`; None under 3 points."""
    p = np.asarray(points, float)
    ok = np.all(np.isfinite(p), axis=1)
    if ok.sum() < 3:
        return None
    c, r = taubin(p[ok])
    resid = np.hypot(p[ok, 0] - c[0], p[ok, 1] - c[1]) - r
    return CircleFit(centre=c, radius=r, residual_rms=float(np.sqrt(np.mean(resid**2))), inliers=ok)


def _ransac_start(p: np.ndarray, tolerance: float, need: int) -> tuple[np.ndarray, float] | None:
    n = len(p)
    idx = np.unique(np.linspace(0, n, 16, endpoint=False).astype(int))
    third = n // 3
    centres, radii = circle_through(p[idx], p[(idx + third) % n], p[(idx + 2 * third) % n])
    ok = np.isfinite(radii)
    if not ok.any():
        return None
    centres, radii = centres[ok], radii[ok]
    res = np.abs(np.hypot(p[None, :, 0] - centres[:, None, 0], p[None, :, 1] - centres[:, None, 1])
                 - radii[:, None])
    tol = np.maximum(tolerance, 0.01 * radii)[:, None]
    best = int(np.argmax((res < tol).sum(axis=1)))
    consensus = res[best] < tol[best, 0]
    if consensus.sum() < need:
        return None
    return taubin(p[consensus])
