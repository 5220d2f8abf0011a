"""The OCamCalib lens for one point at a time, compiled (numba), for the per-frame kernels.

The same formulas as :meth:`OcamCamera.world2cam` (inverse polynomial) and
:meth:`OcamCamera.cam2world`, packed as flat vectors so that compiled loops can call them:

- ``w2c``: centre row, centre col, affine c, d, e, half field of view plus its edge tolerance
  (rad); see :func:`world2cam_vector`.
- ``c2w``: centre row, centre col, the inverse affine matrix's transpose (4 values), the field's
  edge radius plus its tolerance (px); see :func:`cam2world_vector`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .camera import RHO_TOLERANCE_PX, OcamCamera


def world2cam_vector(cam: OcamCamera) -> np.ndarray:
    c, d, e = cam.affine
    return np.array([cam.centre[0], cam.centre[1], c, d, e, cam.half_fov + cam.edge_tolerance])


def cam2world_vector(cam: OcamCamera) -> np.ndarray:
    ai = cam.affine_inverse_t
    return np.array([cam.centre[0], cam.centre[1], ai[0, 0], ai[0, 1], ai[1, 0], ai[1, 1],
                     cam.rho_max + RHO_TOLERANCE_PX])


@njit(cache=True, inline="always")
def world2cam_point(x, y, z, w2c, invpol):
    """Camera-frame ray (any length) -> (row, col); NaN out of the field."""
    norm = math.sqrt(x * x + y * y)
    theta = math.atan2(z, norm)
    if not theta + math.pi / 2 <= w2c[5] or (norm == 0.0 and z >= 0.0):
        return np.nan, np.nan
    rho = invpol[invpol.shape[0] - 1]
    for j in range(invpol.shape[0] - 2, -1, -1):
        rho = rho * theta + invpol[j]
    safe = norm if norm > 0.0 else 1.0
    xp, yp = rho * (x / safe), rho * (y / safe)
    return w2c[2] * xp + w2c[3] * yp + w2c[0], w2c[4] * xp + yp + w2c[1]


@njit(cache=True, inline="always")
def cam2world_point(row, col, c2w, ss):
    """(row, col) -> unit camera-frame ray; NaN beyond the field's edge."""
    dr, dc = row - c2w[0], col - c2w[1]
    x, y = dr * c2w[2] + dc * c2w[4], dr * c2w[3] + dc * c2w[5]
    rho = math.sqrt(x * x + y * y)
    if rho > c2w[6]:
        return np.nan, np.nan, np.nan
    z = ss[ss.shape[0] - 1]
    for j in range(ss.shape[0] - 2, -1, -1):
        z = z * rho + ss[j]
    length = math.sqrt(x * x + y * y + z * z)
    return x / length, y / length, z / length
