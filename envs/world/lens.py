"""The world's lens: the camera that *renders* the frames, which may differ from the one the
sensor assumes (its nominal model, a ``calib_results.txt`` or a calibration).

A sensing pipeline tested only on frames made by its own camera model proves consistency, not
accuracy. A scenario may therefore carry a :class:`TruthLens`:

* ``seed``: the seed's OCamCalib polynomial at the sensor's size;
* ``equidistant``: an ideal equidistant lens of ``fov_deg`` (the model the seed's Unity
  simulator renders with, per its documentation; within about half a pixel of the seed
  polynomial);
* ``perturbed``: the assumed lens with a seeded manufacturing and mounting error: the
  distortion centre moved by up to ``centre_px`` in row and column (pixels of the seed's
  1920 px sensor, scaled with the sensor's size: the same lens at any resolution), the affine terms
  ``(c, d, e)`` off the assumed ones by up to ``affine``, and the image scaled by ``1 + s`` with
  ``|s| <= scale`` (the polynomial rescaled so that every ray lands ``1 + s`` times farther
  from the centre: ``a_i -> a_i (1 + s)^(1 - i)``). Draws are uniform, from the lens's own
  ``seed``.

The truth lens keeps the sensor's size (the frame the sensor receives). ``None``: the world
renders with the sensor's own camera, as before.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..sensing.camera import OcamCamera


class TruthLens(BaseModel):
    """Which lens renders the frames (see the module's docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["seed", "equidistant", "perturbed"]
    fov_deg: float | None = Field(None, gt=90.0, le=300.0, description="equidistant: full field")
    seed: int = Field(0, ge=0, description="perturbed: the draw's own stream")
    centre_px: float = Field(2.0, ge=0.0, le=50.0, description="perturbed: at 1920 px")
    affine: float = Field(2e-4, ge=0.0, le=0.05)
    scale: float = Field(0.005, ge=0.0, le=0.1)

    @model_validator(mode="after")
    def _fields_of_its_kind(self):
        if (self.kind == "equidistant") != (self.fov_deg is not None):
            raise ValueError("fov_deg: an equidistant truth lens needs one, and only it has one")
        return self


def perturbation(lens: TruthLens) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre shift (row, col) px at 1920 px, affine (c, d, e) about (1, 0, 0), image scale) of a
    perturbed lens; ``truth_camera`` applies the affine's offsets to the assumed lens's."""
    rng = np.random.default_rng(lens.seed)
    shift = rng.uniform(-lens.centre_px, lens.centre_px, 2)
    affine = np.array([1.0, 0.0, 0.0]) + rng.uniform(-lens.affine, lens.affine, 3)
    scale = 1.0 + float(rng.uniform(-lens.scale, lens.scale))
    return shift, affine, scale


def truth_camera(lens: TruthLens | None, assumed: OcamCamera) -> OcamCamera:
    """The camera that renders a scenario's frames, for a sensor that assumes ``assumed``
    (``assumed`` itself without a truth lens: the same object, so its pixel caches serve both)."""
    return assumed if lens is None else _truth_camera(lens, assumed)


@lru_cache(maxsize=64)
def _truth_camera(lens: TruthLens, assumed: OcamCamera) -> OcamCamera:
    if assumed.width != assumed.height:
        raise ValueError("truth_lens: needs a square sensor")
    if lens.kind == "seed":
        return OcamCamera.seed_default(assumed.width)
    if lens.kind == "equidistant":
        return OcamCamera.equidistant(lens.fov_deg, assumed.width)
    shift, affine, k = perturbation(lens)
    shift = shift * (assumed.width / 1920.0)
    ss = tuple(float(a) * k ** (1 - i) for i, a in enumerate(assumed.ss))
    centre = (assumed.centre[0] + float(shift[0]), assumed.centre[1] + float(shift[1]))
    affine = np.asarray(assumed.affine, float) + (affine - [1.0, 0.0, 0.0])  # off the assumed ones
    return OcamCamera(ss=ss, centre=centre, affine=tuple(float(a) for a in affine),
                      width=assumed.width, height=assumed.height, fov_deg=assumed.fov_deg)
