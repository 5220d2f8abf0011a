"""The calibration target's features in one image: sub-pixel edges, laser trace and markers.

Sampled along radial lines from the distortion centre (the box's contours are star-shaped
about it): the black band's inner edge (white to black, outward), the entrance rim (black band
to the brown frame), the laser trace (peak of the laser score) and the blue corner markers
(blob centroids; any may be missing). Each feature keeps its pixel ``(row, col)`` beside its
ray, so a fit that refines the lens can re-evaluate the camera model (:mod:`calibration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .camera import OcamCamera
from .perception import laser_score, polar_samples


def gaussian_filter1d(*args, **kwargs):
    """scipy's, imported on first use (0.15 s an import: every run loads this module, few calibrate)."""
    from scipy.ndimage import gaussian_filter1d as smooth

    return smooth(*args, **kwargs)


class CalibrationError(ValueError):
    """The image cannot be calibrated; the message says why."""


@dataclass
class Features:
    """What the image shows of the target: unit camera-frame rays of each feature."""

    band_edge: np.ndarray  # (n, 3) rays to the band's inner edge (depth band_mm)
    rim: np.ndarray  # (n, 3) rays to the entrance rim (depth 0)
    laser: np.ndarray  # (n, 3) rays to the laser trace
    markers: np.ndarray  # (k, 3) rays to detected marker blobs (unassigned)
    band_rc: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    rim_rc: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    laser_rc: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    marker_rc: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _subpixel_peak(values: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Parabolic refinement of the per-row peak at index k of values (rows, n)."""
    rows = np.arange(len(k))
    k = np.clip(k, 1, values.shape[1] - 2)
    y0, y1, y2 = values[rows, k - 1], values[rows, k], values[rows, k + 1]
    denom = y0 - 2 * y1 + y2
    with np.errstate(invalid="ignore", divide="ignore"):
        off = np.where(denom != 0, 0.5 * (y0 - y2) / denom, 0.0)
    return k + np.clip(off, -0.5, 0.5)


def extract_features(image: np.ndarray, camera: OcamCamera, n_lines: int | None = None,
                     laser_channel: int = 0) -> Features:
    """Edges, laser trace and markers of the target in ``image``. Raises CalibrationError
    naming what is missing when the target is not in view."""
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        raise CalibrationError("the calibration image must be an (H, W, 3) RGB array")
    if image.shape[:2] != (camera.height, camera.width):
        raise CalibrationError(f"image size {image.shape[1]}x{image.shape[0]} does not match the "
                               f"camera's {camera.width}x{camera.height}")
    side = min(camera.width, camera.height)
    n_lines = n_lines or max(240, round(side * 0.375))
    step = 0.5
    # The target lies ahead (its entrance corners ~63 deg off axis): scan to 85 deg, short of
    # the field's rim, whose fall to black would pass for the band's edge.
    rim_px = min(camera.off_axis_radius(min(85.0, math.degrees(camera.half_fov) - 1.0)),
                 0.97 * camera.rho_max)
    radii = np.arange(0.03 * camera.rho_max, rim_px, step, dtype=np.float32)
    samples = polar_samples(image, camera.centre, n_lines, radii[None, :]).astype(np.float32)
    grey = np.maximum(samples[..., 1], samples[..., 2])  # markers are bright, the laser is not
    # Derivative of Gaussian along each line, in DN per pixel. Narrow: an edge between two
    # unevenly shaded sides moves by about sigma^2 * (slope difference) / step.
    sigma_px = max(0.75, 1.5 * side / 1920.0)
    grad = gaussian_filter1d(grey, sigma_px / step, axis=1, order=1, mode="nearest") / step
    w = int(round(4 * sigma_px / step))  # the filter's reach, in samples
    grad[:, :w] = 0
    grad[:, -w:] = 0
    alpha = np.linspace(0, 2 * np.pi, n_lines, endpoint=False)

    def to_rc(idx, pos):
        rho = radii[0] + pos * step
        a = alpha[idx]
        return np.column_stack([camera.centre[0] - rho * np.sin(a), camera.centre[1] + rho * np.cos(a)])

    idx_all = np.arange(n_lines)
    k_band = np.argmin(grad, axis=1)
    # The band's edge: a steep fall from the white side to the black band, both unmistakable.
    bright = grey[idx_all, np.clip(k_band - w, 0, len(radii) - 1)]
    dark = grey[idx_all, np.clip(k_band + w, 0, len(radii) - 1)]
    band_ok = (-grad[idx_all, k_band] > 12.0) & (bright > 90.0) & (dark < 60.0)
    score = laser_score(samples, laser_channel)
    inner = np.arange(len(radii))[None, :] < k_band[:, None] - 2
    laser_s = np.where(inner, score, -np.inf)
    k_laser = np.argmax(laser_s, axis=1)
    laser_ok = band_ok & (laser_s[idx_all, k_laser] > 25.0)
    # The rim: the black band ends at the brown frame, the first rise outward of the band.
    j = np.arange(len(radii))[None, :]
    rising = (j > k_band[:, None] + w) & (grey >= 45.0)
    first = np.where(rising.any(axis=1), np.argmax(rising, axis=1), 0)
    rim_g = np.where(np.abs(j - first[:, None]) <= w, grad, -np.inf)
    k_rim = np.argmax(rim_g, axis=1)
    band_side = grey[idx_all, np.clip(k_rim - w, 0, len(radii) - 1)]
    frame_side = grey[idx_all, np.clip(k_rim + w, 0, len(radii) - 1)]
    rim_ok = (band_ok & (first > 0) & (rim_g[idx_all, k_rim] > 6.0) & (band_side < 60.0)
              & (frame_side > band_side + 25.0))
    if band_ok.sum() < 0.4 * n_lines:
        raise CalibrationError(
            f"calibration target not found: the black band's edge shows on only {band_ok.sum()} "
            f"of {n_lines} radial lines (is the target in view and lit?)")
    if laser_ok.sum() < 0.25 * n_lines:
        raise CalibrationError(
            f"laser trace not found on the target: {laser_ok.sum()} of {n_lines} radial lines "
            "show it (is the laser on?)")
    band_rc = to_rc(idx_all[band_ok], _subpixel_peak(-grad, k_band)[band_ok])
    laser_pos = _laser_centroid(score, k_laser)
    bloomed = _bloomed_centroid(samples, k_laser, laser_channel, round(6 / step))
    laser_pos = np.where(np.isfinite(bloomed), bloomed, laser_pos)
    laser_rc = to_rc(idx_all[laser_ok], laser_pos[laser_ok])
    rim_rc = to_rc(idx_all[rim_ok], _subpixel_peak(grad, k_rim)[rim_ok])
    marker_rc = _marker_blobs(image, camera)
    rays = camera.cam2world
    return Features(rays(band_rc), rays(rim_rc) if len(rim_rc) else np.zeros((0, 3)),
                    rays(laser_rc), rays(marker_rc) if len(marker_rc) else np.zeros((0, 3)),
                    band_rc, rim_rc, laser_rc, marker_rc)


def _laser_centroid(score: np.ndarray, k: np.ndarray, half: int = 6) -> np.ndarray:
    """Score-weighted centroid (samples) about each row's peak, weights above 30 % of the peak."""
    rows = np.arange(len(k))
    offs = np.arange(-half, half + 1)
    idx = np.clip(k[:, None] + offs[None, :], 0, score.shape[1] - 1)
    win = score[rows[:, None], idx]
    w = np.maximum(win - 0.3 * win[:, half:half + 1], 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return k + (w @ offs) / w.sum(axis=1)


def _bloomed_centroid(samples: np.ndarray, k: np.ndarray, channel: int, half: int) -> np.ndarray:
    """Where a trace brighter than full well has bloomed (its laser channel clipped and the
    other two raised in its core, so the colour score dips where the line is brightest), the
    centroid of the laser channel's upper half about the peak ``k``: the clipped top is
    symmetric. NaN on lines without bloom (their score centroid stands)."""
    rows = np.arange(len(k))
    offs = np.arange(-half, half + 1)
    idx = np.clip(k[:, None] + offs[None, :], 0, samples.shape[1] - 1)
    win = samples[rows[:, None], idx]
    laser = win[..., channel]
    others = np.delete(win, channel, axis=2).max(axis=2)
    edge = np.minimum(laser[:, :3].mean(axis=1), laser[:, -3:].mean(axis=1))
    other_edge = np.minimum(others[:, :3].mean(axis=1), others[:, -3:].mean(axis=1))
    bloom = (laser.max(axis=1) >= 250.0) & (others.max(axis=1) - other_edge > 45.0)
    w = np.maximum(laser - (edge + 0.5 * (255.0 - edge))[:, None], 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = k + (w @ offs) / w.sum(axis=1)
    return np.where(bloom, pos, np.nan)


def _marker_blobs(image: np.ndarray, camera: OcamCamera) -> np.ndarray:
    """Sub-pixel centroids (row, col) of blue blobs, weighted by their blueness."""
    img = image.astype(np.int16)
    blue = img[..., 2] - np.maximum(img[..., 0], img[..., 1])
    mask = ((blue > 60) & camera.field_mask()).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    min_area = max(2, round(4 * (min(camera.width, camera.height) / 1920) ** 2))
    out = []
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < min_area:
            continue
        x0, y0, w, h = (stats[i, j] for j in (0, 1, 2, 3))
        sub = labels[y0:y0 + h, x0:x0 + w] == i
        wgt = blue[y0:y0 + h, x0:x0 + w] * sub
        rr, cc = np.mgrid[y0:y0 + h, x0:x0 + w]
        out.append((float((wgt * rr).sum() / wgt.sum()), float((wgt * cc).sum() / wgt.sum())))
    return np.array(out, float).reshape(-1, 2)
