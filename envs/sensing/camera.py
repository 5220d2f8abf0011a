"""The Scaramuzza / OCamCalib omnidirectional camera model, ray-first.

Conventions are OCamCalib's, with 0-based pixels inside this project:

* a pixel is ``(row, col)``; ``centre`` is the 0-based ``(row, col)`` of the distortion centre
  (MATLAB's ``xc, yc`` minus one, exactly what the toolbox's C export writes);
* affine: ``[row - xc, col - yc] = [[c, d], [e, 1]] @ [x', y']``;
* ``cam2world``: ``ray = [x', y', f(rho)]`` normalised, ``rho = hypot(x', y')``,
  ``f(rho) = a0 + a1 rho + a2 rho^2 + ...`` (``ss``, ascending);
* camera frame: X along +rows (down), Y along +cols (right), Z = X x Y points *backwards*, so
  rays into the scene have Z < 0 (a0 < 0);
* ``world2cam``: ``theta = atan2(z, hypot(x, y))`` (OCamCalib's ``atan(z / norm)``), then either the
  exact root of ``norm * f(rho) - z * rho = 0`` or the fitted inverse polynomial ``rho = invpol(theta)``.

Out-of-field rule: the lens has a field of view ``fov_deg`` (full angle). A ray more than
``fov_deg / 2`` off the forward axis (-Z) maps to NaN pixels, and a pixel farther from the centre
than the field's edge maps to a NaN ray. Pixels inside the field but outside the image are
returned as they are; bounds are the caller's business (``in_image``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np
import yaml

from ..files import atomic_write, strict_json
from .camera_files import calib_results_text, read_calib_results

#: The seed simulator's 1920 x 1920 lens (``docs/seed.md``), OCamCalib's MATLAB values.
SEED_SS = (
    -613.5313575065034,
    0.0,
    6.074792332342159e-04,
    -1.755490735537311e-07,
    2.449842232995912e-10,
)
SEED_CENTRE_1BASED = (960.5462213569594, 960.6391421585625)
SEED_AFFINE = (0.999956539600431, 2.132336434678594e-06, -8.627881999764250e-06)
SEED_SIZE = 1920

INVPOL_TOLERANCE_PX = 0.01
#: Pixels up to this far beyond the field's edge still map to rays (published values are rounded).
RHO_TOLERANCE_PX = 0.01
_ANGLE_TOL = 1e-9


def _polyval(coeffs: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Ascending-coefficient polynomial, Horner's rule."""
    out = np.full_like(x, coeffs[-1], dtype=float)
    for a in coeffs[-2::-1]:
        out = out * x + a
    return out


@dataclass(frozen=True)
class OcamCamera:
    """A calibrated omnidirectional camera (Scaramuzza model).

    Parameters
    ----------
    ss: ascending coefficients of ``f(rho)``; ``ss[0]`` must be negative.
    centre: 0-based ``(row, col)`` of the distortion centre.
    affine: ``(c, d, e)``.
    width, height: image size in pixels.
    fov_deg: full field of view of the lens. Rays beyond half of it are out of field.

    Raises ``ValueError`` if the off-axis angle is not strictly increasing in ``rho`` over the
    field (a non-monotonic polynomial would make world2cam ambiguous).
    """

    ss: tuple[float, ...]
    centre: tuple[float, float]
    affine: tuple[float, float, float] = (1.0, 0.0, 0.0)
    width: int = SEED_SIZE
    height: int = SEED_SIZE
    fov_deg: float = 180.0
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ss = tuple(float(a) for a in self.ss)
        object.__setattr__(self, "ss", ss)
        object.__setattr__(self, "centre", tuple(float(v) for v in self.centre))
        object.__setattr__(self, "affine", tuple(float(v) for v in self.affine))
        if len(ss) < 2 or not all(math.isfinite(a) for a in ss):
            raise ValueError(f"ss must hold at least 2 finite coefficients, got {ss}")
        if ss[0] >= 0:
            raise ValueError(f"ss[0] (a0) must be negative for a forward-looking lens, got {ss[0]}")
        if len(self.centre) != 2 or not all(math.isfinite(v) for v in self.centre):
            raise ValueError(f"centre must be 2 finite numbers (row, col), got {self.centre}")
        if len(self.affine) != 3 or not all(math.isfinite(v) for v in self.affine):
            raise ValueError(f"affine must be 3 finite numbers (c, d, e), got {self.affine}")
        c, d, e = self.affine
        if abs(c - d * e) < 1e-9:
            raise ValueError(f"affine matrix [[c, d], [e, 1]] is singular: {self.affine}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"width and height must be positive, got {self.width} x {self.height}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        if not (0.0 < float(self.fov_deg) < 360.0):
            raise ValueError(f"fov_deg must lie in (0, 360), got {self.fov_deg}")
        _ = self.rho_max  # validates monotonicity over the field

    # ----------------------------------------------------------------- presets
    @classmethod
    def seed_default(cls, resolution: int = SEED_SIZE) -> OcamCamera:
        """The seed's 1920 x 1920 lens, optionally scaled to ``resolution`` x ``resolution``."""
        cam = cls(
            ss=SEED_SS,
            centre=(SEED_CENTRE_1BASED[0] - 1.0, SEED_CENTRE_1BASED[1] - 1.0),
            affine=SEED_AFFINE,
            width=SEED_SIZE,
            height=SEED_SIZE,
            fov_deg=180.0,
        )
        if resolution != SEED_SIZE:
            cam = cam.scaled(resolution / SEED_SIZE)
        return cam

    @classmethod
    def equidistant(cls, fov_deg: float, resolution: int = SEED_SIZE) -> OcamCamera:
        """An ideal equidistant fisheye (``rho = k * angle``) whose field fills the image's width.

        The angle-to-radius law is expressed as an OCamCalib polynomial (a1 = 0), fitted to
        better than 0.01 px; used for the 180, 210 and 240 degree lenses.
        """
        half = math.radians(fov_deg) / 2.0
        radius = resolution / 2.0
        k = radius / half
        rho = np.linspace(1e-6, radius * 1.01, 2000)
        target = -rho / np.tan(rho / k)  # f(rho) such that atan2(rho, -f) = rho / k
        for degree in range(4, 16):
            powers = [0] + list(range(2, degree + 1))
            vander = np.stack([(rho / radius) ** p for p in powers], axis=1)
            coef, *_ = np.linalg.lstsq(vander, target, rcond=None)
            ss = np.zeros(degree + 1)
            for p, cval in zip(powers, coef, strict=True):
                ss[p] = cval / radius**p
            angle = np.arctan2(rho, -_polyval(ss, rho))
            if np.max(np.abs(angle * k - rho)) < INVPOL_TOLERANCE_PX / 2:
                break
        centre = (resolution - 1) / 2.0
        return cls(ss=tuple(ss), centre=(centre, centre), width=resolution, height=resolution,
                   fov_deg=fov_deg)

    @classmethod
    def seed_for_disc(cls, centre_rc: tuple[float, float], radius_px: float, width: int,
                      height: int) -> OcamCamera:
        """The seed's lens scaled so its 90-degree circle has ``radius_px`` and sits at ``centre_rc``.

        For images cropped or resized from the seed simulator (the paper's figures).
        """
        base = cls.seed_default()
        lens = base.scaled(radius_px / base.off_axis_radius(90.0))
        return replace(lens, centre=tuple(centre_rc), width=width, height=height)

    def off_axis_radius(self, angle_deg: float) -> float:
        """Sensor radius (px) of the rays ``angle_deg`` off the forward axis (inside the field)."""
        theta = math.radians(angle_deg) - math.pi / 2
        return float(_polyval(np.asarray(self.invpol), np.array([theta]))[0])

    def scaled(self, factor: float) -> OcamCamera:
        """The same lens on a sensor scaled by ``factor`` (pixel-centre convention).

        Pixel coordinates scale about the image's corner (``p' = (p + 0.5) s - 0.5``), and
        ``a_i' = a_i s^(1 - i)``, so every ray keeps its direction.
        """
        s = float(factor)
        if not s > 0:
            raise ValueError(f"scale factor must be positive, got {factor}")
        ss = tuple(a * s ** (1 - i) for i, a in enumerate(self.ss))
        centre = tuple((v + 0.5) * s - 0.5 for v in self.centre)
        return OcamCamera(ss=ss, centre=centre, affine=self.affine,
                          width=round(self.width * s), height=round(self.height * s),
                          fov_deg=self.fov_deg)

    # ---------------------------------------------------------------- geometry
    @property
    def half_fov(self) -> float:
        return math.radians(self.fov_deg) / 2.0

    def off_axis_angle_of_rho(self, rho: np.ndarray) -> np.ndarray:
        """Angle between the ray at sensor radius ``rho`` and the forward axis (-Z)."""
        rho = np.asarray(rho, dtype=float)
        return np.arctan2(rho, -_polyval(np.asarray(self.ss), rho))

    @cached_property
    def rho_max(self) -> float:
        """Sensor radius of the field's edge; checks that the angle grows monotonically up to it."""
        far = 4.0 * max(self.width, self.height)
        rho = np.linspace(0.0, far, 40001)
        ang = self.off_axis_angle_of_rho(rho)
        beyond = np.nonzero(ang >= self.half_fov)[0]
        if beyond.size == 0:
            raise ValueError(
                f"the polynomial never reaches the field's edge ({self.fov_deg / 2:.1f} deg off axis) "
                f"within rho <= {far:.0f} px: fov_deg does not fit this lens")
        j = int(beyond[0])
        if np.any(np.diff(ang[: j + 1]) <= 0):
            bad = rho[int(np.nonzero(np.diff(ang[: j + 1]) <= 0)[0][0])]
            raise ValueError(
                f"the off-axis angle is not monotonic in rho (it stops growing at rho = {bad:.1f} px "
                f"before the field's edge): the polynomial ss is not a valid lens over "
                f"fov_deg = {self.fov_deg}")
        lo, hi = rho[j - 1], rho[j]
        for _ in range(60):  # bisection to machine precision
            mid = 0.5 * (lo + hi)
            if self.off_axis_angle_of_rho(mid) < self.half_fov:
                lo = mid
            else:
                hi = mid
        return float(hi)

    @cached_property
    def invpol(self) -> tuple[float, ...]:
        """OCamCalib's inverse polynomial ``rho = invpol(theta)``, ascending, fitted over the field.

        The degree is raised until the largest error over the field is below 0.01 px.
        """
        theta_lo = -math.pi / 2
        theta_hi = self.half_fov - math.pi / 2
        rho = np.linspace(0.0, self.rho_max, 4000)
        theta = np.arctan2(_polyval(np.asarray(self.ss), rho), rho)
        theta[0] = theta_lo
        dense = np.linspace(theta_lo, theta_hi, 6000)
        rho_dense = np.interp(dense, theta, rho)
        for degree in range(2, 31):
            fit = np.polynomial.Polynomial.fit(dense, rho_dense, degree)
            coeffs = fit.convert().coef
            err = np.max(np.abs(_polyval(coeffs, theta) - rho))
            if err < INVPOL_TOLERANCE_PX:
                return tuple(float(c) for c in coeffs)
        raise ValueError(f"no inverse polynomial up to degree 30 fits this lens to "
                         f"{INVPOL_TOLERANCE_PX} px (last error {err:.3g} px)")

    @cached_property
    def affine_inverse_t(self) -> np.ndarray:
        c, d, e = self.affine
        return np.linalg.inv(np.array([[c, d], [e, 1.0]])).T

    @cached_property
    def edge_tolerance(self) -> float:
        """Angle that the RHO_TOLERANCE_PX margin beyond the field's edge spans (same rule both ways)."""
        edge = self.off_axis_angle_of_rho(self.rho_max + RHO_TOLERANCE_PX)
        return float(edge - self.half_fov) + _ANGLE_TOL

    @cached_property
    def ss_array(self) -> np.ndarray:
        return np.asarray(self.ss)

    def cam2world(self, rc: np.ndarray) -> np.ndarray:
        """(N, 2) 0-based (row, col) pixels -> (N, 3) unit rays; NaN beyond the field's edge."""
        rc = np.asarray(rc, dtype=float)
        if rc.ndim != 2 or rc.shape[1] != 2:
            raise ValueError(f"cam2world expects an (N, 2) array of (row, col), got shape {rc.shape}")
        d = rc - np.asarray(self.centre)
        xy = d @ self.affine_inverse_t
        rho = np.hypot(xy[:, 0], xy[:, 1])
        z = _polyval(self.ss_array, rho)
        rays = np.column_stack([xy, z])
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        rays[rho > self.rho_max + RHO_TOLERANCE_PX] = np.nan
        return rays

    def world2cam(self, rays: np.ndarray, method: str = "invpol") -> np.ndarray:
        """(N, 3) rays (any length > 0) -> (N, 2) 0-based (row, col); NaN for out-of-field rays.

        ``method="invpol"`` uses the fitted inverse polynomial (fast, < 0.01 px);
        ``method="exact"`` solves ``norm * f(rho) - z * rho = 0`` for its root in the field.
        """
        rays = np.asarray(rays, dtype=float)
        if rays.ndim != 2 or rays.shape[1] != 3:
            raise ValueError(f"world2cam expects an (N, 3) array of rays, got shape {rays.shape}")
        x, y, z = rays[:, 0], rays[:, 1], rays[:, 2]
        norm = np.hypot(x, y)
        theta = np.arctan2(z, norm)
        out_of_field = (theta + math.pi / 2 > self.half_fov + self.edge_tolerance) | ~np.isfinite(theta)
        out_of_field |= (norm == 0) & (z >= 0)
        if method == "invpol":
            rho = _polyval(np.asarray(self.invpol), theta)
        elif method == "exact":
            rho = self._exact_rho(norm, z)
        else:
            raise ValueError(f"method must be 'invpol' or 'exact', got {method!r}")
        safe = np.where(norm > 0, norm, 1.0)
        xp, yp = rho * (x / safe), rho * (y / safe)  # direction first: norm may be denormal
        c, d, e = self.affine
        rc = np.column_stack([c * xp + d * yp + self.centre[0], e * xp + yp + self.centre[1]])
        rc[out_of_field] = np.nan
        return rc

    def _exact_rho(self, norm: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Root of ``norm f(rho) - z rho`` in [0, rho_max], batched through companion matrices."""
        ss = np.asarray(self.ss)
        n = len(ss) - 1
        rho = np.zeros_like(norm)
        active = norm > 1e-12 * np.maximum(np.abs(z), 1.0)
        if not np.any(active):
            return rho
        nv, zv = norm[active], z[active]
        coeffs = nv[:, None] * ss[None, :]  # ascending, per ray
        coeffs[:, 1] -= zv
        if n == 1 or np.all(ss[2:] == 0):
            roots = -coeffs[:, 0] / coeffs[:, 1]
            rho[active] = roots
            return rho
        lead = coeffs[:, n]
        comp = np.zeros((nv.size, n, n))
        comp[:, 1:, :-1] = np.eye(n - 1)
        comp[:, :, -1] = -coeffs[:, :n] / lead[:, None]
        eig = np.linalg.eigvals(comp)
        real = np.abs(eig.imag) <= 1e-6 * np.maximum(np.abs(eig.real), 1.0)
        cand = np.where(real & (eig.real >= -1e-9) & (eig.real <= self.rho_max + 2 * RHO_TOLERANCE_PX),
                        eig.real, np.inf)
        root = cand.min(axis=1)
        # Polish with Newton steps: the companion eigenvalues lose digits when lead is tiny.
        dcoeffs = coeffs[:, 1:] * np.arange(1, n + 1)[None, :]
        for _ in range(3):
            ok = np.isfinite(root)
            r = np.where(ok, root, 0.0)
            p = sum(coeffs[:, i] * r**i for i in range(n + 1))
            dp = sum(dcoeffs[:, i] * r**i for i in range(n))
            root = np.where(ok & (dp != 0), r - p / np.where(dp != 0, dp, 1.0), root)
        rho[active] = np.where(np.isfinite(root), root, np.nan)
        return rho

    def in_image(self, rc: np.ndarray) -> np.ndarray:
        """Boolean mask of 0-based pixels that fall inside the image (finite and within bounds)."""
        rc = np.asarray(rc, dtype=float)
        with np.errstate(invalid="ignore"):
            return ((rc[:, 0] >= -0.5) & (rc[:, 0] <= self.height - 0.5)
                    & (rc[:, 1] >= -0.5) & (rc[:, 1] <= self.width - 0.5))

    def field_mask(self) -> np.ndarray:
        """(H, W) bool: pixels whose ray lies inside the lens's field (cached)."""
        if "field_mask" not in self._cache:
            rr, cc = np.meshgrid(np.arange(self.height) - self.centre[0],
                                 np.arange(self.width) - self.centre[1], indexing="ij")
            ai = self.affine_inverse_t  # same rule as cam2world: rho beyond the edge is out
            x = rr * ai[0, 0] + cc * ai[1, 0]
            y = rr * ai[0, 1] + cc * ai[1, 1]
            self._cache["field_mask"] = np.hypot(x, y) <= self.rho_max + RHO_TOLERANCE_PX
        return self._cache["field_mask"]

    def field_mask_u8(self) -> np.ndarray:
        """(H, W) uint8 version of :meth:`field_mask` (255 inside), for OpenCV masking (cached)."""
        if "field_mask_u8" not in self._cache:
            self._cache["field_mask_u8"] = self.field_mask().astype(np.uint8) * 255
        return self._cache["field_mask_u8"]

    def field_columns(self) -> np.ndarray:
        """(H, 2) int64: each row's first and one-past-last column inside the field (cached;
        the field is convex, so each row's part of it is one run)."""
        if "field_columns" not in self._cache:
            mask = self.field_mask()
            any_ = mask.any(axis=1)
            first = np.where(any_, mask.argmax(axis=1), 0)
            last = np.where(any_, mask.shape[1] - mask[:, ::-1].argmax(axis=1), 0)
            if not np.array_equal(mask.sum(axis=1), last - first):
                raise ValueError("the lens's field is not convex row by row")
            self._cache["field_columns"] = np.column_stack([first, last]).astype(np.int64)
        return self._cache["field_columns"]

    def subpixel_rays(self, k: int) -> np.ndarray:
        """(H, W, k*k, 3) float32 unit rays through a k x k grid inside each pixel (cached)."""
        key = ("subrays", k)
        if key not in self._cache:
            offs = (np.arange(k) + 0.5) / k - 0.5
            dr, dc = np.meshgrid(offs, offs, indexing="ij")
            rows = np.arange(self.height)[:, None, None] + dr.ravel()[None, None, :]
            cols = np.arange(self.width)[None, :, None] + dc.ravel()[None, None, :]
            rr, cc = np.broadcast_arrays(rows, cols)
            rays = self.cam2world(np.column_stack([rr.ravel(), cc.ravel()]))
            self._cache[key] = rays.reshape(self.height, self.width, k * k, 3).astype(np.float32)
        return self._cache[key]

    def pixel_rays(self, step: int = 1) -> np.ndarray:
        """(H/step, W/step, 3) unit rays through pixel centres of a grid with the given stride.

        Cached per stride: the renderer reuses it every frame. NaN outside the field.
        """
        key = ("rays", step)
        if key not in self._cache:
            rows = np.arange(self.height // step) * step + (step - 1) / 2.0
            cols = np.arange(self.width // step) * step + (step - 1) / 2.0
            rr, cc = np.meshgrid(rows, cols, indexing="ij")
            rays = self.cam2world(np.column_stack([rr.ravel(), cc.ravel()]))
            self._cache[key] = rays.reshape(rr.shape + (3,)).astype(np.float32)
        return self._cache[key]

    # ---------------------------------------------------------------- file I/O
    @classmethod
    def from_calib_results(cls, path: str | Path, fov_deg: float | None = None) -> OcamCamera:
        """Load OCamCalib's C export (``calib_results.txt``: ss, invpol, 0-based centre, affine, size).

        The file's own inverse polynomial is not trusted blindly: it is refitted from ``ss``
        (it is derived data). ``fov_deg`` defaults to the largest field the polynomial supports
        inside the image's corners.
        """
        path = Path(path)
        ss_line, _, centre, affine, size = read_calib_results(path)
        height, width = int(size[0]), int(size[1])
        ss = tuple(ss_line[1:])
        if fov_deg is None:
            fov_deg = _largest_field(ss, centre[:2], width, height)
        return cls(ss=ss, centre=(centre[0], centre[1]), affine=tuple(affine[:3]),
                   width=width, height=height, fov_deg=fov_deg)

    def to_calib_results(self, path: str | Path) -> None:
        """Write OCamCalib's C export format (readable by the toolbox's ``get_ocam_model``)."""
        text = calib_results_text(self.ss, self.invpol, self.centre, self.affine, self.height,
                                  self.width)
        atomic_write(Path(path), text)

    def to_dict(self) -> dict:
        return {"model": "ocam", "ss": list(self.ss), "centre_rc": list(self.centre),
                "affine": list(self.affine), "width": self.width, "height": self.height,
                "fov_deg": self.fov_deg}

    @classmethod
    def from_dict(cls, data: dict, source: str = "camera") -> OcamCamera:
        if not isinstance(data, dict):
            raise ValueError(f"{source}: a camera description must be a mapping, got {type(data).__name__}")
        if data.get("model", "ocam") != "ocam":
            raise ValueError(f"{source}: model must be 'ocam', got {data.get('model')!r}")
        required = ["ss", "centre_rc", "width", "height"]
        missing = [k for k in required if k not in data]
        if missing:
            raise ValueError(f"{source}: missing field(s) {', '.join(missing)}")
        unknown = set(data) - {"model", "ss", "centre_rc", "affine", "width", "height", "fov_deg"}
        if unknown:
            raise ValueError(f"{source}: unknown field(s) {', '.join(sorted(unknown))}")
        try:
            return cls(ss=tuple(data["ss"]), centre=tuple(data["centre_rc"]),
                       affine=tuple(data.get("affine", (1.0, 0.0, 0.0))),
                       width=data["width"], height=data["height"],
                       fov_deg=data.get("fov_deg", 180.0))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from exc

    def save(self, path: str | Path) -> None:
        """Write the small JSON (``.json``) or YAML (``.yaml``/``.yml``) camera file."""
        path = Path(path)
        if path.suffix.lower() in (".yaml", ".yml"):
            text = yaml.safe_dump(self.to_dict(), sort_keys=False)
        else:
            text = strict_json(self.to_dict())
        atomic_write(path, text)

    @classmethod
    def load(cls, path: str | Path) -> OcamCamera:
        """Load a camera from a JSON/YAML camera file or an OCamCalib ``calib_results.txt``."""
        path = Path(path)
        if path.suffix.lower() == ".txt":
            return cls.from_calib_results(path)
        try:
            data = yaml.safe_load(path.read_text())  # YAML is a superset of JSON
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"{path}: cannot read camera file ({exc})") from exc
        return cls.from_dict(data, source=str(path))


def _largest_field(ss, centre, width, height) -> float:
    """Largest full field (deg) that a polynomial keeps monotonic out to the image's corners."""
    corners = np.array([[0, 0], [0, width - 1], [height - 1, 0], [height - 1, width - 1]], float)
    rho_corner = np.max(np.hypot(*(corners - np.asarray(centre)).T))
    rho = np.linspace(0, rho_corner, 20001)
    ang = np.arctan2(rho, -_polyval(np.asarray(ss, float), rho))
    bad = np.nonzero(np.diff(ang) <= 0)[0]
    last = int(bad[0]) if bad.size else len(rho) - 1
    return float(np.degrees(2 * ang[last]) * (1 - 1e-9))


@lru_cache(maxsize=8)
def camera_for_lens(lens: str, resolution: int) -> OcamCamera:
    """The camera of a named lens (``seed`` or ``equidistant-DEG``) on a square sensor: one
    object per lens and size, so its cached pixel grids serve every user."""
    if lens == "seed":
        return OcamCamera.seed_default(resolution)
    return OcamCamera.equidistant(float(lens.split("-", 1)[1]), resolution)
