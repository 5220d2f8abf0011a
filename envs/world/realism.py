"""What a real rig's frames have that a clean render does not: the realism factors.

Each factor is seeded, switchable alone, and has a physical cause:

* ``texture``: the wall is not uniform grey steel. Mill scale (the blue-grey oxide left by hot
  rolling) flakes in patches, rust grows reddish-brown where the scale broke, and dirt specks
  lie on it; the diffuse background *and the laser line* (same surface) follow its albedo.
* ``weld_seam``: a longitudinal seamed pipe has a weld bead along its length, standing
  ``weld_seam`` mm proud of the wall. The laser line bumps inward where it crosses the bead,
  the polished bead shows as a bright stripe, and its curved metal throws a red glint along the
  seam on both sides of the ring.
* ``reflections``: steel is partly specular; laser light reflected off the wall lands elsewhere
  on it (more so where the sheet is not square to the axis): secondary arcs some way along the
  pipe and glint spots near the line (strength relative to the line's peak).
* ``speckle``: coherent light on a rough surface interferes; the line's brightness is
  multiplied by a granular pattern (contrast = std / mean), frozen while the pipe stands still.
* ``vignetting``: the lens passes less light at the field's edge (cos^4 law, oblique aperture);
  relative fall-off at the field's edge.
* ``exposure_s``: the frame integrates over the exposure while the pipe moves: the line is
  smeared over the distance travelled (motion blur).
* ``auto_exposure``: the camera's automatic exposure re-meters as the view changes and sets
  the gain in 1/8-stop steps; its metering error (std, stops) makes the whole frame, line
  included, jump in brightness now and then.
* ``jpeg_quality``: frames compressed as JPEG (4:2:0) for transport: block artefacts, and the
  red line's colour smeared by chroma subsampling.
* ``saturation``: the laser is set brighter than the sensor's full well (gain on its power):
  the core clips at 255 and the excess charge blooms into the neighbouring green and blue
  photosites, whitening the core, where the laser's colour score dips.

The incremental renderer (``render.FrameRenderer``) draws the full-frame factors (texture,
stray light, vignetting, exposure gain, JPEG) at each background redraw, and the line's factors
(texture under the line, seam, speckle, vignetting, blur, gain, saturation) and the JPEG blocks
the line touches every frame.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

#: Each factor's standard strength: what "on" means in ``realism: all`` or a factor's name.
STANDARD = {
    "texture": 1.0, "weld_seam": 2.5, "reflections": 0.3, "speckle": 0.3, "vignetting": 0.45,
    "exposure_s": 0.008, "auto_exposure": 0.15, "jpeg_quality": 85, "saturation": 1.0,
}
FACTORS = tuple(STANDARD)


class Realism(BaseModel):
    """The realism factors (see the module's docstring); 0 is off for each.

    In a config: ``realism: all`` (every factor at its standard strength), a factor's name or a
    list of names (those at standard strength), or a mapping of factors to strengths. ``seed``
    places the texture, the seam and the stray light; the environment draws it per scenario.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    seed: int = Field(0, ge=0)
    texture: float = Field(0.0, ge=0, le=2)
    weld_seam: float = Field(0.0, ge=0, le=10, description="bead height, mm")
    reflections: float = Field(0.0, ge=0, le=1, description="stray light / the line's peak")
    speckle: float = Field(0.0, ge=0, le=1, description="speckle contrast")
    vignetting: float = Field(0.0, ge=0, lt=1, description="fall-off at the field's edge")
    exposure_s: float = Field(0.0, ge=0, le=0.05, description="exposure time (motion blur)")
    auto_exposure: float = Field(0.0, ge=0, le=1, description="metering error, stops (std)")
    jpeg_quality: int = Field(0, ge=0, le=100, description="0: no JPEG; else the quality")
    saturation: float = Field(0.0, ge=0, le=10, description="laser power gain past full well")

    @model_validator(mode="before")
    @classmethod
    def _named(cls, data):
        if isinstance(data, str):
            data = list(FACTORS) if data == "all" else [data]
        if isinstance(data, (list, tuple)):
            unknown = [n for n in data if not isinstance(n, str) or n not in STANDARD]
            if unknown:
                raise ValueError(f"unknown realism factor(s) {unknown}: choose from "
                                 f"{', '.join(FACTORS)} or 'all'")
            data = {n: STANDARD[n] for n in data}
        return data

    @property
    def active(self) -> tuple[str, ...]:
        return tuple(n for n in FACTORS if getattr(self, n))

    @property
    def any(self) -> bool:
        return bool(self.active)

    @property
    def saturation_gain(self) -> float:
        return 1.0 + self.saturation if self.saturation else 1.0

    def with_seed(self, seed: int) -> Realism:
        return self.model_copy(update={"seed": int(seed)})


#: Fraction of the excess over full well that blooms into each of the other channels.
BLOOM_SPILL = 0.12

# ------------------------------------------------------------------ the wall's albedo
TEXTURE_SHAPE = (1600, 1536)  # (axial texels, azimuth texels), periodic in both
TEXTURE_AXIAL_MM = 3.0  # axial texel size; the azimuth texel is the circumference / 1536


def _blur_periodic(field: np.ndarray, sigma_texels: tuple[float, float]) -> np.ndarray:
    """Gaussian blur of a periodic field (FFT: the texture tiles without seams)."""
    fy = np.fft.fftfreq(field.shape[0])[:, None]
    fx = np.fft.rfftfreq(field.shape[1])[None, :]
    kernel = np.exp(-2 * math.pi**2 * ((fy * sigma_texels[0]) ** 2 + (fx * sigma_texels[1]) ** 2))
    return np.fft.irfft2(np.fft.rfft2(field) * kernel, s=field.shape)


def _smooth_field(rng: np.random.Generator, shape, sigma_texels: tuple[float, float]) -> np.ndarray:
    """Periodic Gaussian-filtered white noise, standardised."""
    f = _blur_periodic(rng.standard_normal(shape), sigma_texels)
    return (f - f.mean()) / f.std()


@lru_cache(maxsize=2)
def wall_albedo(circumference_mm: float) -> np.ndarray:
    """The pipe wall's RGB albedo (mean about 1), ``TEXTURE_SHAPE`` texels, periodic: mill scale,
    rust and dirt specks on steel. One fixed texture per pipe size; a scenario's ``seed`` picks
    where on it the camera looks (``texture_placement``)."""
    rng = np.random.default_rng(0x57EE1)
    shape = TEXTURE_SHAPE
    az_mm = circumference_mm / shape[1]
    to_texels = lambda mm: (mm / TEXTURE_AXIAL_MM, mm / az_mm)  # noqa: E731
    albedo = np.ones(shape + (3,), np.float32)
    albedo *= (1.0 + 0.07 * _smooth_field(rng, shape, to_texels(150.0)))[..., None]  # uneven
    scale = _smooth_field(rng, shape, to_texels(25.0))
    m = np.clip((scale - 0.3) / 0.4, 0.0, 1.0)[..., None]  # mill scale: ~35 % of the wall
    albedo *= 1.0 - m * (1.0 - np.array([0.72, 0.76, 0.84], np.float32))
    rust = _smooth_field(rng, shape, to_texels(45.0)) + 0.5 * _smooth_field(rng, shape, to_texels(8.0))
    r = np.clip((rust - 1.2) / 0.5, 0.0, 1.0)[..., None]  # rust: ~10 %
    albedo *= 1.0 - r * (1.0 - np.array([0.78, 0.50, 0.34], np.float32))
    specks = (rng.uniform(size=shape) < 0.004).astype(float)  # dirt: a few per 100 cm^2
    dirt = _blur_periodic(specks, (1.0, 1.0)) * 2 * math.pi  # about 1 at a speck's centre
    albedo *= (1.0 - np.clip(dirt * 0.7, 0.0, 0.7))[..., None].astype(np.float32)
    albedo = np.ascontiguousarray(albedo, np.float32)
    albedo.flags.writeable = False  # cached
    return albedo


def texture_placement(seed: int) -> tuple[float, float]:
    """Where on the fixed texture a scenario's wall lies: (azimuth offset in texels, axial
    offset in texels), uniform, from ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7E47]))
    return float(rng.uniform(0, TEXTURE_SHAPE[1])), float(rng.uniform(0, TEXTURE_SHAPE[0]))


# ------------------------------------------------------------------ seam and stray light
def seam_azimuth_deg(seed: int) -> float:
    """The weld seam's azimuth on the pipe (deg, from x towards y-up), uniform from ``seed``."""
    return float(np.random.default_rng(np.random.SeedSequence([seed, 0x5EA3])).uniform(0, 360))


SEAM_WIDTH_MM = 14.0
SEAM_STRIPE = 0.45  # the polished bead's extra albedo at its crown
SEAM_GLINT = 0.6  # the seam's glint at the ring, relative to the line's peak
SEAM_GLINT_MM = 30.0  # how far along the seam the glint reaches (Gaussian sigma, axial)


def stray_light_layout(seed: int, strength: float) -> np.ndarray:
    """The stray laser light's blobs, (n, 6): azimuth centre (deg), azimuth half-span (deg),
    axial offset from the sheet (mm), axial sigma (mm), azimuth sigma (deg; 0 = a flat-topped
    arc), peak (relative to the line's). Three secondary arcs 40-200 mm along the pipe and five
    glint spots 15-80 mm from the line (5-10 mm across), from ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5724]))
    rows = []
    for _ in range(3):
        rows.append([rng.uniform(0, 360), rng.uniform(20, 70), rng.choice([-1, 1]) * rng.uniform(40, 200),
                     rng.uniform(8, 16), 0.0, strength * rng.uniform(0.3, 1.0)])
    for _ in range(5):
        rows.append([rng.uniform(0, 360), 0.0, rng.choice([-1, 1]) * rng.uniform(15, 80),
                     rng.uniform(5, 10), rng.uniform(0.5, 1.0), strength * rng.uniform(0.5, 1.5)])
    return np.array(rows, float)


# ------------------------------------------------------------------ the camera
def _radius_map(height: int, width: int, centre: tuple[float, float], rho_max: float) -> np.ndarray:
    r, c = np.mgrid[0:height, 0:width].astype(np.float32)
    return np.hypot(r - centre[0], c - centre[1]) / np.float32(rho_max)


def vignetting_map(camera, fall_off: float) -> np.ndarray:
    """Relative illumination (H, W) float32: ``1 - fall_off (rho / rho_max)^2``, at least 0.05
    (cached: do not write to it)."""
    return _vignetting(camera.height, camera.width, tuple(camera.centre), float(camera.rho_max),
                       float(fall_off))


@lru_cache(maxsize=4)
def _vignetting(height: int, width: int, centre, rho_max: float, fall_off: float) -> np.ndarray:
    u = _radius_map(height, width, centre, rho_max)
    v = np.maximum(1.0 - np.float32(fall_off) * u * u, 0.05).astype(np.float32)
    v.flags.writeable = False
    return v


AE_STEP_STOPS = 1.0 / 8
AE_HYSTERESIS_STOPS = 1.0 / 16


def exposure_gain(reference_level: float, level: float, gain: float, error_stops: float,
                  rng: np.random.Generator) -> float:
    """The auto-exposure's gain after metering a background of mean ``level`` (DN at gain 1):
    it aims to keep the frame at ``reference_level`` (the first frame's), misjudged by a normal
    error of ``error_stops``, and moves in whole 1/8-stop steps, only when off by more than the
    hysteresis."""
    if level <= 0 or reference_level <= 0:
        return gain
    want = math.log2(reference_level / level) + error_stops * float(rng.standard_normal())
    have = math.log2(gain)
    if abs(want - have) <= AE_HYSTERESIS_STOPS:
        return gain
    return 2.0 ** (round(want / AE_STEP_STOPS) * AE_STEP_STOPS)


SPECKLE_BANK_SIZE = 1 << 18


@lru_cache(maxsize=4)
def speckle_bank(contrast: float) -> np.ndarray:
    """Multiplicative speckle factors minus 1 (float32): Gamma-distributed intensity of mean 1
    and std ``contrast`` (fully developed speckle averaged over a pixel and the sheet)."""
    k = 1.0 / contrast**2
    g = np.random.default_rng(0x59EC).gamma(k, 1.0 / k, SPECKLE_BANK_SIZE)
    bank = (g - 1.0).astype(np.float32)
    bank.flags.writeable = False  # cached
    return bank


def speckle_key(centre_mm, grain_mm: float = 0.5) -> int:
    """Where in the speckle bank a frame reads: a hash of the pipe's position to ``grain_mm``
    (the pattern stays while the pipe stands, and decorrelates as it moves)."""
    i, j = (int(math.floor(v / grain_mm)) for v in centre_mm[:2])
    h = (i * 0x9E3779B1 + j * 0x85EBCA77) & 0xFFFFFFFF
    h = ((h ^ (h >> 15)) * 0x2C1B3C6D) & 0xFFFFFFFF
    return (h ^ (h >> 12)) & (SPECKLE_BANK_SIZE - 1)
