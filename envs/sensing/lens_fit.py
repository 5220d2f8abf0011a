"""The lens correction a snapshot calibration may refine: distortion centre and image scale.

A real lens is not exactly the camera file it came with: its distortion centre sits a pixel or
two off (the sensor's mounting), and its focal length, hence the whole polynomial's scale,
differs by a fraction of a per cent. The correction ``q = (d_row, d_col, s)`` moves the assumed
camera's distortion centre by ``(d_row, d_col)`` pixels and scales the image by ``1 + s`` about
it (every ray lands ``1 + s`` times farther from the centre: ``a_i -> a_i (1 + s)^(1 - i)``,
the law :mod:`pipealign.envs.world.lens` perturbs a lens with). The affine terms and the
polynomial's shape stay as assumed: one image of the target does not constrain them (see
:func:`pipealign.envs.sensing.calibration.calibrate`).

The fit keeps the correction inside bounds and pulls it towards zero with a Gaussian prior
(``LensPrior``), both in pixels of the seed's 1920 px sensor, scaled with the image's size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import OcamCamera

LENS_PARAMETERS = ("lens_centre_row_px", "lens_centre_col_px", "lens_scale")


@dataclass(frozen=True)
class LensPrior:
    """How far the lens may be from the assumed one: prior standard deviations and hard bounds
    of the correction (centre in px at 1920 px, scale as a fraction)."""

    centre_sd_px: float = 5.0
    centre_bound_px: float = 20.0
    scale_sd: float = 0.01
    scale_bound: float = 0.05

    def __post_init__(self) -> None:
        for name in ("centre_sd_px", "centre_bound_px", "scale_sd", "scale_bound"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"lens_prior.{name} must be positive, got {v}")
        if self.scale_bound >= 0.5:
            raise ValueError(f"lens_prior.scale_bound must be below 0.5, got {self.scale_bound}")

    def sd(self, camera: OcamCamera) -> np.ndarray:
        """Prior standard deviations of ``q`` for ``camera``'s image size."""
        k = min(camera.width, camera.height) / 1920.0
        return np.array([self.centre_sd_px * k, self.centre_sd_px * k, self.scale_sd])

    def bounds(self, camera: OcamCamera) -> tuple[np.ndarray, np.ndarray]:
        k = min(camera.width, camera.height) / 1920.0
        b = np.array([self.centre_bound_px * k, self.centre_bound_px * k, self.scale_bound])
        return -b, b


def corrected_rays(rc: np.ndarray, camera: OcamCamera, q: np.ndarray) -> np.ndarray:
    """(N, 3) unit camera-frame rays of pixels ``rc`` through ``camera`` corrected by ``q``:
    the same rays as ``corrected_camera(camera, q).cam2world(rc)`` inside the field, without
    building a camera (the fit evaluates this hundreds of times)."""
    k = 1.0 + float(q[2])
    xy = (rc - (np.asarray(camera.centre) + q[:2])) @ camera.affine_inverse_t
    rho = np.hypot(xy[:, 0], xy[:, 1])
    # k f(rho / k) is the scaled polynomial; dividing the ray by k keeps its direction.
    z = np.polynomial.polynomial.polyval(rho / k, camera.ss_array)
    rays = np.column_stack([xy / k, z])
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def corrected_camera(camera: OcamCamera, q: np.ndarray) -> OcamCamera:
    """``camera`` with its distortion centre moved by ``q[:2]`` px and its image scaled by
    ``1 + q[2]``."""
    k = 1.0 + float(q[2])
    ss = tuple(float(a) * k ** (1 - i) for i, a in enumerate(camera.ss))
    centre = (camera.centre[0] + float(q[0]), camera.centre[1] + float(q[1]))
    return OcamCamera(ss=ss, centre=centre, affine=camera.affine, width=camera.width,
                      height=camera.height, fov_deg=camera.fov_deg)
