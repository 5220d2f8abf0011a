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

import numpy as np

from ..files import atomic_write, strict_json
from .camera import OcamCamera
from .geometry import OCAM_TO_RIG, LaserPlane, SensorGeometry, rotation_zyx
from .lens_fit import LENS_PARAMETERS, LensPrior, corrected_camera, corrected_rays
from .target_features import CalibrationError, Features, extract_features
from .target_model import CalibrationTarget, wall_hits


# scipy.optimize on first use: every run imports this module, few calibrate (0.3 s an import).
def least_squares(*args, **kwargs):
    from scipy.optimize import least_squares as solve

    return solve(*args, **kwargs)


def minimize_scalar(*args, **kwargs):
    from scipy.optimize import minimize_scalar as solve

    return solve(*args, **kwargs)


PARAMETERS = ("camera_pitch_deg", "camera_yaw_deg", "camera_roll_deg", "target_x_mm",
              "target_y_mm", "target_depth_mm", "laser_pitch_deg", "laser_roll_deg",
              "laser_distance_mm")

#: The box as built, when the target has tolerances: widths (x, y) and band edges (+x, -x, +y, -y)
#: minus the drawing's.
TARGET_PARAMETERS = ("target_width_x_mm", "target_width_y_mm", "target_band_px_mm",
                     "target_band_mx_mm", "target_band_py_mm", "target_band_my_mm")

__all__ = ["PARAMETERS", "CalibrationError", "CalibrationResult", "Features", "LensPrior",
           "calibrate", "calibration_camera", "extract_features", "initial_estimate",
           "load_calibration"]


# ------------------------------------------------------------------ the model
def _unpack(p: np.ndarray):
    r = rotation_zyx(p[0], p[1], p[2]) @ OCAM_TO_RIG
    t = np.array([p[3], p[4], p[5]])
    laser = LaserPlane(float(p[8]), float(p[6]), float(p[7]))
    return r, t, laser


def _wall_residual(rays_cam, cam_to_rig, t, half, depth, px_per_rad):
    """Reprojection error (px, along the image) of edge rays against the box's edge at ``depth``
    (or, (4,), at each side's own depth; ``half``: one half width or the two, x and y)."""
    rays = rays_cam @ cam_to_rig.T
    s, hit, side = wall_hits(rays, -t, half)
    if np.ndim(depth):
        depth = np.asarray(depth)[side]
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
                    max_px: float, marker_rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Detected blobs matched to model markers predicted by ``p`` through ``camera``
    (``marker_rays``: the blobs' rays through it): (rays, model points)."""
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
            rays.append(marker_rays[i])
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
    #: The refined lens (``refine_lens=True``), the camera to measure with; None: the lens was
    #: not refined, the camera given to :func:`calibrate` stays.
    camera: OcamCamera | None = None
    #: The refined correction (d_row px, d_col px, scale - 1) of the given camera, LENS_PARAMETERS.
    lens_correction: tuple[float, float, float] | None = None

    def to_dict(self) -> dict:
        g = self.geometry
        out = {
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
        if self.camera is not None:  # files without it (older, or lens as given) still load
            out["camera"] = self.camera.to_dict()
            out["lens_correction"] = dict(zip(LENS_PARAMETERS, self.lens_correction, strict=True))
        return out

    def save(self, path: str | Path) -> None:
        """Write the calibration file (JSON) atomically."""
        atomic_write(Path(path), strict_json(self.to_dict()))


def _geometry(p: np.ndarray) -> SensorGeometry:
    return SensorGeometry(LaserPlane(float(p[8]), float(p[6]), float(p[7])),
                          (float(p[0]), float(p[1]), float(p[2])))


def calibrate(image: np.ndarray, camera: OcamCamera, target: CalibrationTarget | None = None,
              *, refine_lens: bool = False, lens_prior: LensPrior | None = None,
              ) -> CalibrationResult:
    """Calibrate the rig from one image of the target. Raises CalibrationError with the reason.

    ``refine_lens``: also refine the lens's distortion centre (row, col) and the scale of its
    polynomial (:mod:`lens_fit`), bounded and pulled towards ``camera`` by ``lens_prior``; the
    result's ``camera`` is then the refined lens. What one snapshot identifies: the centre,
    because moving it shifts every feature by the same pixels, where a camera rotation moves
    them by an amount that grows with the off-axis angle (the fisheye's law), and the features
    span 20-65 degrees off axis; the scale, against the target's depth, because the rim, the
    band's edge and the laser trace lie at three known depths along the box, whose perspective
    no change of the image's scale imitates. It does not identify the affine terms or the
    polynomial's shape (its features lie in one band of radii), nor the scene's scale: that
    comes from the target's nominal width and band, so a target built off its drawing biases
    every length in proportion. When the image does not constrain the lens (the data leave it
    as uncertain as the prior), or the fit runs into its bounds, CalibrationError says so:
    calibrate without ``refine_lens`` or with a better camera file.
    """
    target = target or CalibrationTarget()
    f = extract_features(image, camera)
    p0 = initial_estimate(f, target)
    ppr = camera.rho_max / camera.half_fov  # px per radian, near enough for weighting
    half = target.half
    band_keep = _away_from_corners(f.band_edge, p0, target)
    rim_keep = _away_from_corners(f.rim, p0, target)
    if refine_lens or target.width_tolerance_mm > 0 or target.band_tolerance_mm > 0:
        return _calibrate_extended(f, camera, target, p0, ppr, band_keep, rim_keep,
                                   (lens_prior or LensPrior()) if refine_lens else None)
    band = f.band_edge[band_keep]
    rim = f.rim[rim_keep]

    def residuals(p, band, rim, laser):
        cam_to_rig, t, lp = _unpack(p)
        return np.concatenate([_wall_residual(band, cam_to_rig, t, half, target.band_mm, ppr),
                               _wall_residual(rim, cam_to_rig, t, half, 0.0, ppr),
                               _laser_residual(laser, cam_to_rig, t, half, lp, ppr)])

    data = [band, rim, f.laser]
    fit = least_squares(residuals, p0, args=data, loss="soft_l1", f_scale=1.0, x_scale="jac",
                        method="trf")
    # Drop outliers, then one plain pass whose Jacobian gives the covariance.
    data = _trimmed(data, residuals(fit.x, *data))
    fit = least_squares(residuals, fit.x, args=data, x_scale="jac", method="lm")
    return _result(f, camera, target, fit.x, fit.fun, fit.jac, data, p0, ppr, f.markers, None)


def _trimmed(data: list[np.ndarray], r: np.ndarray) -> list[np.ndarray]:
    """Each feature set without its outliers (beyond 5 robust sigmas of ``r``)."""
    limit = max(5 * 1.4826 * np.median(np.abs(r)), 0.5)
    sizes = np.cumsum([0, *(len(d) for d in data)])
    data = [d[np.abs(r[a:b]) <= limit] for d, a, b in zip(data, sizes[:-1], sizes[1:], strict=True)]
    if len(data[0]) < 12 or len(data[2]) < 12:
        raise CalibrationError("too few consistent target features after outlier rejection "
                               f"(band's edge {len(data[0])}, laser {len(data[2])}): do the "
                               "target's dimensions (width, length, band) match the image's?")
    return data


def _calibrate_extended(f: Features, camera: OcamCamera, target: CalibrationTarget,
                        p0: np.ndarray, ppr: float, band_keep: np.ndarray, rim_keep: np.ndarray,
                        prior: LensPrior | None) -> CalibrationResult:
    """The joint fit with, after the nine parameters, the lens correction (``LENS_PARAMETERS``,
    when ``prior`` is given: every feature's ray re-evaluated from its pixel through the
    corrected lens) and the target as built (``TARGET_PARAMETERS``, when the target has
    tolerances), each block pulled towards the assumed values by its prior."""
    lens = prior is not None
    built = target.width_tolerance_mm > 0 or target.band_tolerance_mm > 0
    sd = np.r_[prior.sd(camera) if lens else [],
               # a uniform tolerance's standard deviation; the floor keeps a zero one fixed
               np.repeat(np.maximum([target.width_tolerance_mm, target.band_tolerance_mm],
                                    1e-6) / math.sqrt(3), [2, 4]) if built else []]
    lo, hi = prior.bounds(camera) if lens else (np.zeros(0), np.zeros(0))
    n_lens, n_extra = len(lo), len(sd)
    big = np.full(n_extra - n_lens, np.inf)
    bounds = (np.r_[np.full(9, -np.inf), lo, -big], np.r_[np.full(9, np.inf), hi, big])

    def shape(x):
        """(rays of each feature set, half widths, band depths per side) at ``x``."""
        q = x[9:9 + n_lens]
        rays = ((lambda rc: corrected_rays(rc, camera, q)) if lens else (lambda rays: rays))
        if not built:
            return rays, target.half, target.band_mm
        w = x[9 + n_lens:] + np.r_[target.measured_width_offsets_mm, np.zeros(4)]
        return rays, (target.half + w[0] / 2, target.half + w[1] / 2), target.band_mm + w[2:6]

    def data_residuals(x, band, rim, laser):
        cam_to_rig, t, lp = _unpack(x[:9])
        rays, half, depth = shape(x)
        return np.concatenate([
            _wall_residual(rays(band), cam_to_rig, t, half, depth, ppr),
            _wall_residual(rays(rim), cam_to_rig, t, half, 0.0, ppr),
            _laser_residual(rays(laser), cam_to_rig, t, half, lp, ppr)])

    data = ([f.band_rc[band_keep], f.rim_rc[rim_keep], f.laser_rc] if lens
            else [f.band_edge[band_keep], f.rim[rim_keep], f.laser])
    x0 = np.r_[p0, np.zeros(n_extra)]
    # The prior in the residuals' units: a correction of one prior sd costs as much as one
    # feature off by the features' own noise (their robust spread at the start).
    noise = min(max(1.4826 * float(np.median(np.abs(data_residuals(x0, *data)))), 1e-3), 0.5)

    def residuals(x, *data):
        return np.r_[data_residuals(x, *data), noise * x[9:] / sd]

    fit = least_squares(residuals, x0, args=data, loss="soft_l1", f_scale=1.0, x_scale="jac",
                        method="trf", bounds=bounds)
    data = _trimmed(data, data_residuals(fit.x, *data))
    fit = least_squares(residuals, fit.x, args=data, x_scale="jac", method="trf", bounds=bounds)
    n_data = len(fit.fun) - n_extra
    r_data = fit.fun[:n_data]
    if not lens:
        return _result(f, camera, target, fit.x, r_data, fit.jac, data, p0, ppr, f.markers, None)
    q = fit.x[9:9 + n_lens]
    at_bound = (np.abs(q - lo) < 1e-6 * np.abs(lo)) | (np.abs(q - hi) < 1e-6 * hi)
    if at_bound.any():
        names = ", ".join(n for n, b in zip(LENS_PARAMETERS, at_bound, strict=True) if b)
        raise CalibrationError(f"the lens refinement ran into its bounds ({names}): the camera "
                               "model is farther off than lens_prior allows, or the target does "
                               "not constrain the lens")
    # Identifiable only if the data alone pin the correction down better than the prior does.
    jd = fit.jac[:n_data]
    s2 = float(r_data @ r_data) / max(n_data - len(fit.x), 1)
    try:
        data_sd = np.sqrt(np.maximum(np.diag(np.linalg.pinv(jd.T @ jd))[9:9 + n_lens] * s2, 0))
    except np.linalg.LinAlgError:
        data_sd = np.full(n_lens, np.inf)
    weak = ~(data_sd < sd[:n_lens])
    if weak.any():
        names = ", ".join(f"{n} (sd {v:.3g} from the image, prior {p:.3g})" for n, v, p, w
                          in zip(LENS_PARAMETERS, data_sd, sd, weak, strict=True) if w)
        raise CalibrationError(f"the target does not constrain the lens: {names}; calibrate "
                               "without refine_lens")
    refined = corrected_camera(camera, q)
    return _result(f, refined, target, fit.x, r_data, fit.jac, data, p0, ppr,
                   refined.cam2world(f.marker_rc) if len(f.marker_rc) else f.markers,
                   tuple(float(v) for v in q))


def _result(f: Features, camera: OcamCamera, target: CalibrationTarget, x: np.ndarray,
            r: np.ndarray, jac: np.ndarray, data: list[np.ndarray], p0: np.ndarray, ppr: float,
            marker_rays: np.ndarray, lens: tuple[float, float, float] | None) -> CalibrationResult:
    """Standard deviations, the fit's and the markers' checks, and the result. ``r``: the data's
    residuals; ``jac``: the fit's Jacobian (its prior rows too); ``camera``: the lens fitted."""
    dof = max(len(r) - len(x), 1)
    try:
        cov = np.linalg.inv(jac.T @ jac) * (float(r @ r) / dof)
        std = np.sqrt(np.maximum(np.diag(cov), 0))
    except np.linalg.LinAlgError:
        std = np.full(len(x), np.nan)
    rms = math.sqrt(float(r @ r) / len(r))
    if rms > 1.0:  # sub-pixel features: a pixel of misfit is a wrong model, not noise
        raise CalibrationError(f"the target model does not fit the image (RMS {rms:.2f} px): "
                               "wrong target dimensions or camera model?")
    p = x[:9]
    m_rays, m_pts = _assign_markers(f, target, p, camera, 0.03 * camera.rho_max, marker_rays)
    cam_to_rig, t, _ = _unpack(p)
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
    names = (PARAMETERS + (LENS_PARAMETERS if lens is not None else ())
             + (TARGET_PARAMETERS if len(x) - len(PARAMETERS) in (6, 9) else ()))
    return CalibrationResult(
        geometry=_geometry(p), target_offset_mm=(float(p[3]), float(-p[4]), float(p[5])),
        std={k: float(v) for k, v in zip(names, std, strict=True)}, rms_px=rms,
        n_features={"band_edge": len(data[0]), "rim": len(data[1]), "laser": len(data[2]),
                    "markers": len(m_rays)}, marker_rms_px=marker_rms,
        start=_geometry(p0), parameters=p.copy(), start_parameters=p0.copy(),
        camera=camera if lens is not None else None, lens_correction=lens)


def _read(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read calibration file ({exc})") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a pipealign calibration file ({exc!r})") from exc


def load_calibration(path: str | Path) -> SensorGeometry:
    """The sensor geometry of a calibration file written by :meth:`CalibrationResult.save`."""
    path = Path(path)
    data = _read(path)
    try:
        laser = data["laser"]
        rot = tuple(float(v) for v in data["camera_rotation_deg"])
        if len(rot) != 3:
            raise ValueError("camera_rotation_deg must hold three angles")
        return SensorGeometry(LaserPlane(float(laser["distance_mm"]), float(laser["pitch_deg"]),
                                         float(laser["roll_deg"])), rot)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a pipealign calibration file ({exc!r})") from exc


def calibration_camera(path: str | Path) -> OcamCamera | None:
    """The refined lens of a calibration file (``calibrate(..., refine_lens=True)``); None when
    the file has none (the lens was not refined, or the file predates lens refinement)."""
    path = Path(path)
    data = _read(path)
    if not isinstance(data, dict) or data.get("camera") is None:
        return None
    return OcamCamera.from_dict(data["camera"], source=f"{path}: camera")
