"""The measurement pipeline: image -> laser pixels -> sub-pixel ring points -> rays -> 3-D points
on the laser plane -> centre and diameter.

It takes an image and a camera/laser description, nothing else, so it works on photographs as
well as on this project's renders.

Laser extraction samples the image along radial lines from the distortion centre. The camera
sits inside the pipe and its axis pierces the laser plane inside the ring, so every radial line
crosses the ring exactly once (the ring is star-shaped about the centre). Per line, the laser
score ``L - max(O) - |O1 - O2|`` (L the laser's channel, O the other two) peaks on the line: it
is high for a saturated colour of the laser's hue and low for grey walls, white glare and
colours of another hue (the orange object in the seed's snapshot). The line's centre is the
score-weighted centroid along the radial line (sub-pixel). A first frame is searched over the
whole radius range on a coarse set of azimuths; later frames track the ring in a narrow band
around the last one (:class:`RingSensor`), falling back to the full search when tracking fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from .camera import OcamCamera
from .circlefit import algebraic_fit, robust_fit
from .geometry import SensorGeometry
from .lens_kernels import cam2world_vector
from .radial_scan import scan_band, track_ring
from .ring_search import candidate_brightness, line_candidates, line_peaks, ring_among_candidates


@dataclass(frozen=True)
class PerceptionOptions:
    """Tuning of the measurement; defaults suit the seed's camera at any resolution.

    laser_channel: 0, 1 or 2 (R, G, B) of the laser's colour.
    min_contrast: smallest laser score (DN above the line's median) that counts as a laser pixel.
    azimuths: radial lines in the fine pass (None: 3/8 of the image side, e.g. 720 at 1920 px).
    min_points, min_arc_deg: a measurement needs that many inliers spread over that much arc.
    max_residual_fraction: geometric RMS, as a fraction of the radius, above which the laser
        points are not a circle (invalid). Relative, so it holds at any resolution; 2 % leaves
        room for the smooth distortion of an uncalibrated rig (a 3-degree laser tilt gives 1 %).
    expected_diameter_mm, diameter_tolerance: optional consistency check on the fitted diameter.
    """

    laser_channel: int = 0
    min_contrast: float = 12.0
    azimuths: int | None = None
    coarse_azimuths: int = 180
    min_points: int = 24
    min_arc_deg: float = 90.0
    max_residual_fraction: float = 0.02
    expected_diameter_mm: float | None = None
    diameter_tolerance: float = 0.1


@dataclass
class Measurement:
    """What the sensor reports for one frame. ``centre_mm`` is (x right, y up) on the laser plane."""

    valid: bool
    reason: str = ""
    centre_mm: tuple[float, float] = (math.nan, math.nan)
    diameter_mm: float = math.nan
    residual_rms_mm: float = math.nan
    n_points: int = 0
    ring_rc: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # inlier pixels
    points_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (u, v) across the axis
    theta: np.ndarray = field(default_factory=lambda: np.zeros(0))  # colatitude of each ray, rad
    phi: np.ndarray = field(default_factory=lambda: np.zeros(0))  # azimuth (right -> up), rad
    features: np.ndarray | None = None  # ring_harmonics(theta, phi), where already computed

    def to_dict(self) -> dict:
        def num(v):
            return None if not math.isfinite(v) else round(float(v), 6)
        return {"centre_mm": [num(self.centre_mm[0]), num(self.centre_mm[1])],
                "diameter_mm": num(self.diameter_mm), "residual_rms_mm": num(self.residual_rms_mm),
                "n_points": int(self.n_points), "valid": bool(self.valid), "reason": self.reason}


def laser_score(samples: np.ndarray, channel: int) -> np.ndarray:
    """Per-sample laser score of RGB samples (..., 3): laser channel minus the others' max and spread."""
    s = samples.astype(np.float32, copy=False)
    others = [i for i in range(3) if i != channel]
    o1, o2 = s[..., others[0]], s[..., others[1]]
    return s[..., channel] - np.maximum(o1, o2) - np.abs(o1 - o2)


def polar_samples(image: np.ndarray, centre: tuple[float, float], n_azimuths: int,
                   radii: np.ndarray) -> np.ndarray:
    """Bilinear samples at ``centre + r * (-sin a, cos a)`` (row, col) for each of ``n_azimuths``
    azimuths a (rows) and radius r (columns, 1-D or per azimuth 2-D). Out-of-image samples are 0."""
    sin, cos = _sin_cos(n_azimuths)
    rows = (centre[0] - radii * sin[:, None]).astype(np.float32)
    cols = (centre[1] + radii * cos[:, None]).astype(np.float32)
    return cv2.remap(image, cols, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=(0, 0, 0))


def _fourier_fit(alpha: np.ndarray, rho: np.ndarray, order: int = 4) -> np.ndarray | None:
    """Robust low-order Fourier series rho(alpha): the ring's radius in the image, per azimuth."""
    ok = np.isfinite(rho)
    if ok.sum() < 2 * order + 4:
        return None
    a, r = alpha[ok], rho[ok]
    basis = _fourier_basis(a, order)
    w = np.ones_like(r)
    coef = None
    for _ in range(5):  # IRLS with Tukey weights rejects the far object and reflections
        coef, *_ = np.linalg.lstsq(basis * w[:, None], r * w, rcond=None)
        res = r - basis @ coef
        scale = max(1.4826 * np.median(np.abs(res)), 0.5)
        u = res / (4.685 * scale)
        w = np.where(np.abs(u) < 1, (1 - u * u) ** 2, 0.0)
        if (w > 0).sum() < 2 * order + 2:
            return None
    return coef


def _fourier_basis(alpha: np.ndarray, order: int) -> np.ndarray:
    cols = [np.ones_like(alpha)]
    for m in range(1, order + 1):
        cols += [np.cos(m * alpha), np.sin(m * alpha)]
    return np.stack(cols, axis=1)


@dataclass
class RingPixels:
    rc: np.ndarray  # (N, 2) sub-pixel ring centre pixels, ordered by azimuth
    index: np.ndarray  # (N,) the fine azimuth each was found on
    rho: np.ndarray  # (N,) its image radius


@lru_cache(maxsize=16)
def _azimuths(n: int) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    a.flags.writeable = False
    return a


@lru_cache(maxsize=16)
def _sin_cos(n: int) -> tuple[np.ndarray, np.ndarray]:
    a = _azimuths(n)
    return np.sin(a), np.cos(a)


def fine_azimuths(camera: OcamCamera, options: PerceptionOptions) -> int:
    return options.azimuths or max(180, round(min(camera.width, camera.height) * 0.375))


def extract_ring(image: np.ndarray, camera: OcamCamera, options: PerceptionOptions,
                 band: np.ndarray | None = None, geometry: SensorGeometry | None = None,
                 ) -> RingPixels:
    """Find sub-pixel laser-line centres along radial lines from the distortion centre.

    ``band`` is the ring's expected image radius on each fine azimuth (from the last frame);
    only a narrow band around it is searched. Without it, a coarse pass over the whole radius
    range finds the band first (a robust Fourier series through the coarse peaks). With
    ``geometry``, the coarse pass keeps up to three peaks per radial line and takes, on each,
    the one on the circle that most lines agree on, on the laser plane
    (``ring_search.ring_among_candidates``): the ring, not a brighter reflection or weld glint.
    """
    side = min(camera.width, camera.height)
    scale = side / 1920.0
    centre = camera.centre
    n_az = fine_azimuths(camera, options)
    if band is None:
        n_c = options.coarse_azimuths
        radii = np.arange(0.04 * camera.rho_max, camera.rho_max, 1.0, dtype=np.float32)
        samples = polar_samples(image, centre, n_c, radii[None, :])
        score = laser_score(samples, options.laser_channel)
        half_window = max(2, round(4 * scale))
        if geometry is None:
            pos, _ = line_peaks(score, options.min_contrast, half_window)
        else:
            cands = line_candidates(score, options.min_contrast, half_window)
            pos = ring_among_candidates(
                cands, _candidates_on_plane(radii[0] + cands, camera, geometry, _azimuths(n_c)),
                candidate_brightness(samples, cands))
        coef = _fourier_fit(_azimuths(n_c), radii[0] + pos)
        if coef is None:
            return RingPixels(np.zeros((0, 2)), np.zeros(0, int), np.zeros(0))
        band = _fourier_basis(_azimuths(n_az), (len(coef) - 1) // 2) @ coef
    offsets, step, half_window = _scan_setup(camera, options)
    sin, cos = _sin_cos(n_az)
    pos = scan_band(image, np.asarray(centre, float), sin, cos, np.asarray(band, float),
                    offsets, options.laser_channel, float(options.min_contrast), half_window, 3)
    rho = band + offsets[0] + pos * step
    index = np.flatnonzero(np.isfinite(rho))
    rho = rho[index]
    rc = np.column_stack([centre[0] - rho * sin[index], centre[1] + rho * cos[index]])
    return RingPixels(rc, index, rho)


def _candidates_on_plane(rho: np.ndarray, camera: OcamCamera, geometry: SensorGeometry,
                         alpha: np.ndarray) -> np.ndarray:
    """Candidate image radii (n lines, k) on azimuths ``alpha`` -> their points (u, v) on the
    assumed laser plane (n, k, 2), NaN where no candidate."""
    sin, cos = np.sin(alpha)[:, None], np.cos(alpha)[:, None]
    rc = np.stack([camera.centre[0] - rho * sin, camera.centre[1] + rho * cos], axis=-1)
    ok = np.isfinite(rho)
    uv = np.full(rho.shape + (2,), np.nan)
    if ok.any():
        uv[ok] = reconstruct(rc[ok], camera, geometry)[2]
    return uv


@lru_cache(maxsize=16)
def _scan_setup(camera: OcamCamera, options: PerceptionOptions) -> tuple[np.ndarray, float, int]:
    """The tracking band's sample offsets (px along the radius), their step, the centroid's
    half-window (samples)."""
    scale = min(camera.width, camera.height) / 1920.0
    step = 0.5 if scale < 0.75 else 1.0  # finer sampling where the line is only ~1 px wide
    half_band = math.ceil(6 * scale) + 4
    offsets = np.arange(-half_band, half_band + step, step, dtype=np.float32).astype(float)
    offsets.flags.writeable = False
    return offsets, step, max(3, round(5 * scale / step))


def reconstruct(rc: np.ndarray, camera: OcamCamera, geometry: SensorGeometry):
    """Ring pixels -> camera rays -> 3-D points on the laser plane (rig frame) and their (u, v)
    across the pipe's axis (:meth:`LaserPlane.basis`)."""
    rays_cam = camera.cam2world(rc)
    rays_rig = rays_cam @ geometry.cam_to_rig.T
    pts = geometry.laser.intersect(rays_rig)
    u, v = geometry.laser.basis()
    rel = pts - geometry.laser.origin
    return rays_cam, pts, np.column_stack([rel @ u, rel @ v])


@dataclass(frozen=True)
class Track:
    """What one frame tells the next: where the ring was in the image and on the plane."""

    band: np.ndarray  # expected image radius on each fine azimuth
    centre_uv: np.ndarray
    radius: float
    n_points: int = 0  # the ring's points (inliers) in that frame


def _check_image(image, camera: OcamCamera) -> str:
    if not isinstance(image, np.ndarray):
        return f"frame is not an image array (got {type(image).__name__})"
    if image.ndim != 3 or image.shape[2] != 3:
        return f"frame must be (H, W, 3) RGB, got shape {image.shape}"
    if image.shape[:2] != (camera.height, camera.width):
        return (f"frame size {image.shape[1]}x{image.shape[0]} does not match the camera's "
                f"{camera.width}x{camera.height}")
    if image.dtype != np.uint8:
        return f"frame must be uint8, got {image.dtype}"
    return ""


def measure(image: np.ndarray, camera: OcamCamera, geometry: SensorGeometry | None = None,
            options: PerceptionOptions | None = None, track: Track | None = None,
            ) -> tuple[Measurement, Track | None]:
    """One frame through the whole pipeline. Returns the measurement and the track for the next.

    With ``track`` (from the previous frame) the ring is searched near where it was and the
    circle fit starts from the previous circle; without it, a full search and a robust start.

    Never raises on a bad frame: an empty image, a ring out of view or a frame of the wrong size
    give ``valid=False`` with a reason.
    """
    geometry = geometry or SensorGeometry()
    options = options or PerceptionOptions()
    problem = _check_image(image, camera)
    if problem:
        return Measurement(False, problem), None
    if track is not None:
        return _measure_tracked(image, camera, geometry, options, track)
    return measure_ring(extract_ring(image, camera, options, geometry=geometry), camera, geometry,
                        options)


#: Tracking holds while it finds the laser on at least this fraction of the lines it found it
#: on in the last frame. Below it the ring has jumped (a disturbance step): the band then only
#: meets the new ring where the two cross, and a fit to those crossings would be a valid-looking
#: wrong circle, so the frame is searched afresh.
TRACK_KEEP = 0.5


@lru_cache(maxsize=16)
def _tracking_inputs(camera: OcamCamera, options: PerceptionOptions, laser, n_az: int) -> tuple:
    """What ``track_ring`` takes that stays fixed from frame to frame (cached)."""
    u, v = laser.basis()
    return (np.asarray(camera.centre, float), *_sin_cos(n_az), *_scan_setup(camera, options),
            cam2world_vector(camera), np.concatenate([laser.origin, laser.normal, u, v]))


def _measure_tracked(image: np.ndarray, camera: OcamCamera, geometry: SensorGeometry,
                     options: PerceptionOptions, track: Track) -> tuple[Measurement, Track | None]:
    """A tracking frame in one compiled call (``radial_scan.track_ring``): the same steps as
    ``extract_ring`` with a band and ``measure_ring`` from the track's circle."""
    centre, sin, cos, offsets, step, half_window, c2w, plane = _tracking_inputs(
        camera, options, geometry.laser, len(track.band))
    summary, rc, uv, theta, phi, band = track_ring(
        image, centre, sin, cos, track.band, offsets, step, options.laser_channel,
        float(options.min_contrast), half_window, c2w, camera.ss_array, geometry.cam_to_rig,
        plane, np.array([track.centre_uv[0], track.centre_uv[1], track.radius]),
        max(options.min_points, math.ceil(TRACK_KEEP * track.n_points)), 0.05,
        max(options.min_points, 3))
    status, found, n_inliers = int(summary[0]), int(summary[1]), int(summary[2])
    if status == 1:
        return Measurement(False, f"laser ring not found ({found} laser points)"
                           if found < options.min_points else
                           f"ring left the tracking band ({found} of {track.n_points} points)",
                           n_points=found), None
    if status == 2:
        return Measurement(False, "no circle fits the laser points", n_points=found), None
    cu, cv, radius, rms, arc = summary[3:8].tolist()
    c3 = plane[:3] + cu * plane[6:9] + cv * plane[9:12]  # origin + cu u + cv v
    reason = validity_reason(n_inliers, arc, rms, radius, options)
    m = Measurement(
        valid=not reason, reason=reason, centre_mm=(float(c3[0]), float(-c3[1])),
        diameter_mm=2 * radius, residual_rms_mm=rms, n_points=n_inliers, ring_rc=rc,
        points_mm=uv, theta=theta, phi=phi,
        features=summary[8:11].copy() if summary[11] == 1.0 else None)
    if not m.valid:
        return m, None
    return m, Track(band, np.array([cu, cv]), radius, n_inliers)


def measure_ring(ring: RingPixels, camera: OcamCamera, geometry: SensorGeometry,
                 options: PerceptionOptions, track: Track | None = None, robust: bool = True,
                 ) -> tuple[Measurement, Track | None]:
    """Ring pixels -> rays -> points on the laser plane -> circle -> measurement and next track.

    With ``track`` the robust fit starts from the last frame's circle: what :func:`measure`
    does in one compiled call when tracking (``radial_scan.track_ring``); this is its readable
    reference, and the tests hold the two together. ``robust=False`` fits Taubin's circle to all
    points (no outliers to reject: the environment's fast sensing model) and returns no track.
    """
    if len(ring.rc) < options.min_points:
        return Measurement(False, f"laser ring not found ({len(ring.rc)} laser points)"), None
    rays_cam, pts3, pts2 = reconstruct(ring.rc, camera, geometry)
    if robust:
        fit = robust_fit(pts2, min_points=options.min_points,
                         prior=(track.centre_uv, track.radius) if track else None)
    else:
        fit = algebraic_fit(pts2)
    if fit is None:
        return Measurement(False, "no circle fits the laser points", n_points=len(ring.rc)), None
    inl = fit.inliers
    rel = pts2[inl] - fit.centre
    ang = np.sort(np.arctan2(rel[:, 1], rel[:, 0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    arc = 360.0 - math.degrees(gaps.max())
    u, v = geometry.laser.basis()
    c3 = geometry.laser.origin + fit.centre[0] * u + fit.centre[1] * v
    centre_mm = (float(c3[0]), float(-c3[1]))
    diameter = 2 * fit.radius
    rays = rays_cam[inl]
    reason = validity_reason(int(inl.sum()), arc, fit.residual_rms, fit.radius, options)
    m = Measurement(
        valid=not reason, reason=reason, centre_mm=centre_mm, diameter_mm=diameter,
        residual_rms_mm=fit.residual_rms, n_points=int(inl.sum()), ring_rc=ring.rc[inl],
        points_mm=pts2[inl],
        theta=np.arccos(np.clip(-rays[:, 2], -1, 1)), phi=np.arctan2(-rays[:, 0], rays[:, 1]))
    if not m.valid or not robust:
        return m, None
    # The next frame looks where this one found the ring; gaps (occlusions, outliers) are
    # interpolated round the ring, and a full search picks up whatever tracking then misses.
    alpha = _azimuths(fine_azimuths(camera, options))
    band = np.interp(alpha, alpha[ring.index[inl]], ring.rho[inl], period=2 * np.pi)
    return m, Track(band, fit.centre, fit.radius, m.n_points)


def validity_reason(n_inliers: int, arc_deg: float, residual_rms: float, radius: float,
                    options: PerceptionOptions) -> str:
    """Why a fitted ring is not a valid measurement ("" when it is)."""
    diameter = 2 * radius
    if n_inliers < options.min_points:
        return f"too few inliers ({n_inliers} < {options.min_points})"
    if not arc_deg >= options.min_arc_deg:
        return f"ring arc too short ({arc_deg:.0f} deg < {options.min_arc_deg:.0f} deg)"
    if not residual_rms <= options.max_residual_fraction * radius:
        return f"laser points do not form a circle (residual {residual_rms:.2f} mm)"
    if options.expected_diameter_mm is not None and (
            abs(diameter - options.expected_diameter_mm)
            > options.diameter_tolerance * options.expected_diameter_mm):
        return (f"diameter {diameter:.1f} mm is not the expected "
                f"{options.expected_diameter_mm:.1f} mm")
    return ""


class RingSensor:
    """The measurement pipeline with ring tracking from frame to frame.

    ``measure(image)`` tracks the ring in a band around the last valid ring and falls back to a
    full search when tracking finds too little. ``reset()`` forgets the track.
    """

    def __init__(self, camera: OcamCamera, geometry: SensorGeometry | None = None,
                 options: PerceptionOptions | None = None):
        self.camera = camera
        self.geometry = geometry or SensorGeometry()
        self.options = options or PerceptionOptions()
        self._track: Track | None = None

    def reset(self) -> None:
        self._track = None

    def measure(self, image: np.ndarray) -> Measurement:
        m, track = measure(image, self.camera, self.geometry, self.options, self._track)
        if not m.valid and self._track is not None:
            m, track = measure(image, self.camera, self.geometry, self.options, None)
        self._track = track
        return m


def ring_harmonics(theta: np.ndarray, phi: np.ndarray) -> np.ndarray | None:
    """IBVS feature of a ring: least squares ``theta(phi) = theta0 + a cos(phi) + b sin(phi)``.

    Returns ``(a, b, theta0)`` in radians, or None with fewer than 3 points or azimuths too
    bunched to separate the terms. (a, b) is the ring's first harmonic: how far, and towards
    which azimuth, the ring is pushed off the optical axis; insensitive to ovality (second
    harmonic) and to missing arcs, which only remove rows from the fit.
    """
    if len(theta) < 3:
        return None
    basis = np.column_stack([np.cos(phi), np.sin(phi), np.ones_like(phi)])
    gram = basis.T @ basis
    if abs(np.linalg.det(gram)) < 1e-9 * len(theta) ** 3:  # azimuths too bunched
        return None
    return np.linalg.solve(gram, basis.T @ theta)


def find_fisheye_disc(image: np.ndarray, black_level: int = 12) -> tuple[tuple[float, float], float]:
    """Centre (row, col) and radius (px) of the bright fisheye disc on a black surround.

    Fits a circle to the outer boundary of the largest non-black region. Raises ValueError
    when the image has no such disc.
    """
    if not isinstance(image, np.ndarray) or image.ndim != 3:
        raise ValueError("find_fisheye_disc expects an (H, W, 3) image")
    grey = image.max(axis=2)
    mask = (grey > black_level).astype(np.uint8)
    mask[:3], mask[-3:], mask[:, :3], mask[:, -3:] = 0, 0, 0, 0  # crops often leave a bright frame
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError("no fisheye disc found: the image is black")
    outline = max(contours, key=cv2.contourArea)[:, 0, :].astype(float)  # (x, y) = (col, row)
    if cv2.contourArea(outline.astype(np.float32)) < 0.05 * grey.size:
        raise ValueError("no fisheye disc found: the largest bright region is too small")
    # Drop outline points on the image border (a disc cropped by the frame is not round there).
    h, w = grey.shape
    inside = ((outline[:, 0] > 3) & (outline[:, 0] < w - 4)
              & (outline[:, 1] > 3) & (outline[:, 1] < h - 4))
    fit = robust_fit(outline[inside][:, ::-1], min_points=20, noise_floor=0.5)
    if fit is None:
        raise ValueError("no fisheye disc found: its outline is not a circle")
    return (float(fit.centre[0]), float(fit.centre[1])), fit.radius
