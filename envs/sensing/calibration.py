"""Single-snapshot calibration of the rig on the calibration target (:mod:`target`).

From one fisheye image of the target this recovers the camera's mounting rotation relative to
the pipe's axis (``R = Rz(c) Ry(b) Rx(a)``, the seed's convention, as in :class:`SensorGeometry`)
and the laser plane's pitch, roll and distance, plus the target's (= the pipe's) position.

1. Features, all sub-pixel, sampled along radial lines from the distortion centre (the box's
   contours are star-shaped about it): the band's inner edge (white to black, outward), the
   entrance rim (black band to the brown frame), the laser trace (peak of the laser score),
   and the blue corner markers (blob centroids; any may be missing).
2. A start from the authors' geometric conditions (Kholodilin et al. 2020), each angle by its own
   1-D bounded search: the band's edge, back-projected on a plane across the axis, must have its
   opposite sides parallel (camera pitch and yaw) and be level (roll); its size against the
   box's known width gives the depth, and the laser points on the sides give the laser plane.
3. A joint nonlinear least-squares refinement of all nine parameters (scipy ``least_squares``)
   on the reprojection of both edges and the laser trace, every residual in pixels, robust
   loss, then one trimmed plain pass whose Jacobian gives the standard deviations. Edge points
   near the box's corners are left out (the edges fold there).
4. The markers check the result: their reprojection must agree within a few pixels (a marker
   folds over two sides at a corner, so its blob centre is not exactly the corner's image and
   it is not used in the fit). The far end's edge is not used either: what is seen through
   the far opening is not flat, and it shifts that edge by about 0.1 px.

The result is the *estimate* of the geometry (``CalibrationResult.geometry``) that the
measurement pipeline, the environment's sensor model and the controllers use; the truth stays
in the scenario.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import least_squares, minimize_scalar

from ..files import atomic_write
from .camera import OcamCamera
from .geometry import OCAM_TO_RIG, LaserPlane, SensorGeometry, rotation_zyx
from .perception import laser_score, polar_samples
from .target_model import CalibrationTarget, wall_hits

PARAMETERS = ("camera_pitch_deg", "camera_yaw_deg", "camera_roll_deg", "target_x_mm",
              "target_y_mm", "target_depth_mm", "laser_pitch_deg", "laser_roll_deg",
              "laser_distance_mm")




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


# ------------------------------------------------------------------ the model
def _unpack(p: np.ndarray):
    r = rotation_zyx(p[0], p[1], p[2]) @ OCAM_TO_RIG
    t = np.array([p[3], p[4], p[5]])
    laser = LaserPlane(float(p[8]), float(p[6]), float(p[7]))
    return r, t, laser


def _wall_residual(rays_cam, cam_to_rig, t, half, depth, px_per_rad):
    """Reprojection error (px, along the image) of edge rays against the box's edge at ``depth``."""
    rays = rays_cam @ cam_to_rig.T
    s, hit, _ = wall_hits(rays, -t, half)
    return (hit[:, 2] - depth) * np.sqrt(np.maximum(1 - rays[:, 2] ** 2, 0)) / s * px_per_rad


def _laser_residual(rays_cam, cam_to_rig, t, half, laser: LaserPlane, px_per_rad):
    rays = rays_cam @ cam_to_rig.T
    s, hit, _ = wall_hits(rays, -t, half)
    n = laser.normal
    delta = (hit + t) @ n - laser.distance_mm * n[2]
    return delta / n[2] * np.sqrt(np.maximum(1 - rays[:, 2] ** 2, 0)) / s * px_per_rad


def _marker_residual(rays_cam, model_pts, cam_to_rig, t, px_per_rad):
    rays = rays_cam @ cam_to_rig.T
    pred = model_pts + t
    pred = pred / np.linalg.norm(pred, axis=1, keepdims=True)
    d = pred - rays
    return (d * px_per_rad).ravel()


def _assign_markers(f: Features, target: CalibrationTarget, p: np.ndarray, camera: OcamCamera,
                    max_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Detected blobs matched to model markers predicted by ``p``: (rays, model points)."""
    if not len(f.marker_rc):
        return np.zeros((0, 3)), np.zeros((0, 3))
    cam_to_rig, t, _ = _unpack(p)
    model = target.markers()
    pred_rc = camera.world2cam((model + t) @ cam_to_rig)  # rig -> camera is the transpose
    d = np.linalg.norm(f.marker_rc[:, None, :] - pred_rc[None, :, :], axis=2)
    rays, pts = [], []
    for j in range(len(model)):
        if not np.isfinite(d[:, j]).any():
            continue
        i = int(np.nanargmin(d[:, j]))
        if d[i, j] <= max_px and int(np.nanargmin(d[i])) == j:
            rays.append(f.markers[i])
            pts.append(model[j])
    return np.array(rays).reshape(-1, 3), np.array(pts).reshape(-1, 3)


def _away_from_corners(rays_cam: np.ndarray, p: np.ndarray, target: CalibrationTarget,
                       margin: float = 0.08) -> np.ndarray:
    """Mask of edge rays that meet a side further than ``margin * width`` from its corners."""
    cam_to_rig, t, _ = _unpack(p)
    _, hit, side = wall_hits(rays_cam @ cam_to_rig.T, -t, target.half)
    along = np.where(side < 2, hit[:, 1], hit[:, 0])  # the coordinate along the side
    return np.abs(along) < target.half - margin * target.width_mm


# ------------------------------------------------------------------ the 1-D start
def _side_lines(q: np.ndarray):
    """Lines through the four sides of a square-ish point set on a plane across the axis:
    {side: (slope, intercept)}, x = m y + k for the +-x sides, y = m x + k for the +-y sides."""
    c = np.median(q, axis=0)
    d = q - c
    lines = {}
    for name, sel, (u, v) in [("+x", (d[:, 0] > np.abs(d[:, 1])), (0, 1)),
                              ("-x", (-d[:, 0] > np.abs(d[:, 1])), (0, 1)),
                              ("+y", (d[:, 1] > np.abs(d[:, 0])), (1, 0)),
                              ("-y", (-d[:, 1] > np.abs(d[:, 0])), (1, 0))]:
        pts = q[sel]
        # Keep the middle of each side: corners and markers bend the ends.
        along = pts[:, v]
        lo, hi = np.percentile(along, [15, 85]) if len(pts) else (0, 0)
        pts = pts[(along >= lo) & (along <= hi)]
        if len(pts) < 5:
            raise CalibrationError(f"the band's edge shows too little of the target's {name} side "
                                   f"({len(pts)} points)")
        m, k = np.polyfit(pts[:, v], pts[:, u], 1)
        lines[name] = (m, k)
    return lines


def _plane_points(rays_cam: np.ndarray, angles) -> np.ndarray:
    rays = rays_cam @ (rotation_zyx(*angles) @ OCAM_TO_RIG).T
    return rays[:, :2] / rays[:, 2:3]


def _search_each(values: np.ndarray, conditions, lines_of, centre: float = 0.0,
                 half_width: float = 15.0) -> np.ndarray:
    """The authors' way: each listed coordinate in turn by its own bounded 1-D search, driving
    its condition on the side lines ``lines_of(values)`` to zero."""
    for i, cond in conditions:
        def cost(v, i=i, cond=cond):
            trial = values.copy()
            trial[i] = v
            try:
                return cond(lines_of(trial)) ** 2
            except CalibrationError:
                return 1e12
        values[i] = minimize_scalar(cost, bounds=(centre - half_width, centre + half_width),
                                    method="bounded", options={"xatol": 1e-6}).x
    return values


def _mean_width(lines) -> float:
    """Mean distance between opposite side lines."""
    return 0.5 * ((lines["+x"][1] - lines["-x"][1]) + (lines["+y"][1] - lines["-y"][1]))


def initial_estimate(f: Features, target: CalibrationTarget) -> np.ndarray:
    """The authors' method: each angle by its own bounded 1-D search on a geometric condition,
    one pass, in turn; the box's known width gives the scale.

    Camera: the band's edge, back-projected on a plane across the axis, must have its left and
    right sides parallel (pitch), then its top and bottom sides (yaw), then be level (roll).
    Laser: the trace, back-projected on the assumed laser plane and seen along the axis, must
    have its left and right sides parallel (pitch), then its top and bottom (roll), then be as
    wide as the box (distance).
    """
    ang = _search_each(np.zeros(3), [
        (0, lambda L: L["+x"][0] - L["-x"][0]),  # pitch: left and right sides parallel
        (1, lambda L: L["+y"][0] - L["-y"][0]),  # yaw: top and bottom sides parallel
        (2, lambda L: (L["+x"][0] + L["-x"][0]) - (L["+y"][0] + L["-y"][0])),  # roll: level
    ], lambda a: _side_lines(_plane_points(f.band_edge, a)))
    lines = _side_lines(_plane_points(f.band_edge, ang))
    depth = target.width_mm / _mean_width(lines)  # of the band's edge, along the axis
    tx = 0.5 * (lines["+x"][1] + lines["-x"][1]) * depth
    ty = 0.5 * (lines["+y"][1] + lines["-y"][1]) * depth
    p = np.array([*ang, tx, ty, depth - target.band_mm, 0.0, 0.0, 666.0])
    rays = f.laser @ (rotation_zyx(*ang) @ OCAM_TO_RIG).T

    def trace(q):  # the trace on the plane (pitch, roll, distance), seen along the axis
        pts = LaserPlane(q[2], q[0], q[1]).intersect(rays)
        return _side_lines(pts[np.isfinite(pts[:, 0]), :2])

    q = _search_each(np.array([0.0, 0.0, 666.0]), [
        (0, lambda L: L["+x"][0] - L["-x"][0]),  # pitch
        (1, lambda L: L["+y"][0] - L["-y"][0]),  # roll
    ], trace)
    near, far = depth, depth - target.band_mm + target.length_mm  # band's edge, far end
    q[2] = _search_each(q, [(2, lambda L: _mean_width(L) - target.width_mm)], trace,
                        centre=0.5 * (near + far), half_width=0.5 * (far - near))[2]
    p[6:9] = q
    return p


# ------------------------------------------------------------------ joint refinement
@dataclass
class CalibrationResult:
    geometry: SensorGeometry
    target_offset_mm: tuple[float, float, float]  # (x right, y up, entrance depth)
    std: dict[str, float]
    rms_px: float
    n_features: dict[str, int]
    start: SensorGeometry  # the 1-D start, for comparison
    marker_rms_px: float = math.nan  # the markers' reprojection: a check, not fitted
    parameters: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(9))  # PARAMETERS
    start_parameters: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(9))

    def to_dict(self) -> dict:
        g = self.geometry
        return {
            "camera_rotation_deg": list(g.camera_rotation_deg),
            "laser": {"distance_mm": g.laser.distance_mm, "pitch_deg": g.laser.pitch_deg,
                      "roll_deg": g.laser.roll_deg},
            "target_offset_mm": list(self.target_offset_mm),
            "std": self.std, "rms_px": self.rms_px, "n_features": self.n_features,
            "marker_rms_px": None if math.isnan(self.marker_rms_px) else self.marker_rms_px,
            "start": {"camera_rotation_deg": list(self.start.camera_rotation_deg),
                      "laser": {"distance_mm": self.start.laser.distance_mm,
                                "pitch_deg": self.start.laser.pitch_deg,
                                "roll_deg": self.start.laser.roll_deg}},
        }

    def save(self, path: str | Path) -> None:
        """Write the calibration file (JSON) atomically."""
        atomic_write(Path(path), json.dumps(self.to_dict(), indent=2) + "\n")


def _geometry(p: np.ndarray) -> SensorGeometry:
    return SensorGeometry(LaserPlane(float(p[8]), float(p[6]), float(p[7])),
                          (float(p[0]), float(p[1]), float(p[2])))


def calibrate(image: np.ndarray, camera: OcamCamera, target: CalibrationTarget | None = None,
              ) -> CalibrationResult:
    """Calibrate the rig from one image of the target. Raises CalibrationError with the reason."""
    target = target or CalibrationTarget()
    f = extract_features(image, camera)
    p0 = initial_estimate(f, target)
    ppr = camera.rho_max / camera.half_fov  # px per radian, near enough for weighting
    half = target.half
    band = f.band_edge[_away_from_corners(f.band_edge, p0, target)]
    rim = f.rim[_away_from_corners(f.rim, p0, target)]

    def residuals(p, band, rim, laser):
        cam_to_rig, t, lp = _unpack(p)
        return np.concatenate([_wall_residual(band, cam_to_rig, t, half, target.band_mm, ppr),
                               _wall_residual(rim, cam_to_rig, t, half, 0.0, ppr),
                               _laser_residual(laser, cam_to_rig, t, half, lp, ppr)])

    data = [band, rim, f.laser]
    fit = least_squares(residuals, p0, args=data, loss="soft_l1", f_scale=1.0, x_scale="jac",
                        method="trf")
    # Drop outliers, then one plain pass whose Jacobian gives the covariance.
    r = residuals(fit.x, *data)
    limit = max(5 * 1.4826 * np.median(np.abs(r)), 0.5)
    sizes = np.cumsum([0, *(len(d) for d in data)])
    data = [d[np.abs(r[a:b]) <= limit] for d, a, b in zip(data, sizes[:-1], sizes[1:], strict=True)]
    if len(data[0]) < 12 or len(data[2]) < 12:
        raise CalibrationError("too few consistent target features after outlier rejection "
                               f"(band's edge {len(data[0])}, laser {len(data[2])}): do the "
                               "target's dimensions (width, length, band) match the image's?")
    fit = least_squares(residuals, fit.x, args=data, x_scale="jac", method="lm")
    r = fit.fun
    dof = max(len(r) - len(fit.x), 1)
    try:
        cov = np.linalg.inv(fit.jac.T @ fit.jac) * (float(r @ r) / dof)
        std = np.sqrt(np.maximum(np.diag(cov), 0))
    except np.linalg.LinAlgError:
        std = np.full(len(fit.x), np.nan)
    rms = math.sqrt(float(r @ r) / len(r))
    if rms > 1.0:  # sub-pixel features: a pixel of misfit is a wrong model, not noise
        raise CalibrationError(f"the target model does not fit the image (RMS {rms:.2f} px): "
                               "wrong target dimensions or camera model?")
    m_rays, m_pts = _assign_markers(f, target, fit.x, camera, max_px=0.03 * camera.rho_max)
    cam_to_rig, t, _ = _unpack(fit.x)
    marker_err = _marker_residual(m_rays, m_pts, cam_to_rig, t, ppr).reshape(-1, 3)
    marker_rms = float(np.sqrt(np.mean(np.sum(marker_err**2, axis=1)))) if len(m_rays) else math.nan
    limit = max(2.0, 3.5 * min(camera.width, camera.height) / 1920.0)
    if marker_rms > limit:
        raise CalibrationError(f"the corner markers are {marker_rms:.1f} px from where the fit puts "
                               f"the corners (more than {limit:.1f} px): wrong target dimensions?")
    if len(f.markers) >= 2 and len(m_rays) < 2:
        raise CalibrationError(f"the corner markers are not where the fit puts the corners "
                               f"({len(m_rays)} of {len(f.markers)} blobs match): wrong target "
                               "dimensions?")
    p = fit.x
    return CalibrationResult(
        geometry=_geometry(p), target_offset_mm=(float(p[3]), float(-p[4]), float(p[5])),
        std={k: float(v) for k, v in zip(PARAMETERS, std, strict=True)}, rms_px=rms,
        n_features={"band_edge": len(data[0]), "rim": len(data[1]), "laser": len(data[2]),
                    "markers": len(m_rays)}, marker_rms_px=marker_rms,
        start=_geometry(p0), parameters=p.copy(), start_parameters=p0.copy())


def load_calibration(path: str | Path) -> SensorGeometry:
    """The sensor geometry of a calibration file written by :meth:`CalibrationResult.save`."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        laser = data["laser"]
        rot = tuple(float(v) for v in data["camera_rotation_deg"])
        if len(rot) != 3:
            raise ValueError("camera_rotation_deg must hold three angles")
        return SensorGeometry(LaserPlane(float(laser["distance_mm"]), float(laser["pitch_deg"]),
                                         float(laser["roll_deg"])), rot)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read calibration file ({exc})") from exc
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a pipealign calibration file ({exc!r})") from exc
