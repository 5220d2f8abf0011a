"""Accuracy of the sensing pipeline against known geometry: ``pipealign accuracy``.

Random pipe offsets, uniform over a disc of ``max_offset_mm`` (seeded), are rendered with the
default noise and measured from scratch (full search, no tracking). Errors are against the
scene's truth: the centre where the pipe's axis crosses the laser plane and the diameter.

``truth_lens`` renders the frames through another lens than the one the measurement assumes
(``envs/world/lens.py``; the sensor keeps the seed lens, uncalibrated): the error a lens the
sensor does not know costs. The targets apply to the sensor's own lens only.
"""

from __future__ import annotations

import math

import numpy as np

from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.perception import measure
from pipealign.envs.world.lens import TruthLens, truth_camera
from pipealign.envs.world.render import render_frame
from pipealign.envs.world.scene import Pipe, Scene

#: Targets of issue #2 (centre error RMS, diameter error RMS), mm.
TARGETS = {1920: (0.2, 0.3), 640: (0.5, 0.8)}


def random_offsets(n: int, max_offset_mm: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    r = max_offset_mm * np.sqrt(rng.uniform(size=n))
    a = rng.uniform(0, 2 * math.pi, size=n)
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def accuracy_benchmark(resolution: int, frames: int = 40, max_offset_mm: float = 350.0,
                       seed: int = 2026, truth_lens: TruthLens | None = None) -> dict:
    camera = OcamCamera.seed_default(resolution)
    world = truth_camera(truth_lens, camera)
    centre_err, diam_err, invalid = [], [], 0
    for k, off in enumerate(random_offsets(frames, max_offset_mm, seed)):
        scene = Scene(pipe=Pipe(centre_mm=tuple(off)))
        m, _ = measure(render_frame(world, scene, seed=seed + k), camera)
        if not m.valid:
            invalid += 1
            continue
        centre_err.append(math.dist(m.centre_mm, scene.true_centre_mm()))
        diam_err.append(m.diameter_mm - scene.pipe.diameter_mm)
    ce, de = np.asarray(centre_err), np.asarray(diam_err)
    target = TARGETS.get(resolution, (math.nan, math.nan)) if truth_lens is None else (math.nan,) * 2
    if not ce.size:
        raise ValueError(f"accuracy: no valid measurement in {frames} frames at {resolution} px")
    return {
        "truth_lens": truth_lens.model_dump() if truth_lens else None,
        "frames": frames, "invalid": invalid, "max_offset_mm": max_offset_mm,
        "centre_error_rms_mm": round(float(np.sqrt(np.mean(ce**2))), 4),
        "centre_error_max_mm": round(float(ce.max()), 4),
        "diameter_error_rms_mm": round(float(np.sqrt(np.mean(de**2))), 4),
        "diameter_error_max_mm": round(float(np.abs(de).max()), 4),
        "target_centre_rms_mm": target[0], "target_diameter_rms_mm": target[1],
    }


def run(resolutions=(1920, 640), frames: int = 40, truth_lens: TruthLens | None = None) -> dict:
    return {f"{r}x{r}": accuracy_benchmark(r, frames, truth_lens=truth_lens) for r in resolutions}


def format_table(results: dict) -> str:
    lines = [f"{'resolution':<12}{'frames':>7}{'invalid':>8}{'centre rms':>12}{'(target)':>9}"
             f"{'centre max':>12}{'diam rms':>10}{'(target)':>9}{'diam max':>10}"]
    for key, r in results.items():
        lines.append(f"{key:<12}{r['frames']:>7}{r['invalid']:>8}{r['centre_error_rms_mm']:>12.4f}"
                     f"{r['target_centre_rms_mm']:>9}{r['centre_error_max_mm']:>12.4f}"
                     f"{r['diameter_error_rms_mm']:>10.4f}{r['target_diameter_rms_mm']:>9}"
                     f"{r['diameter_error_max_mm']:>10.4f}")
    return "\n".join(lines) + "\n(errors in mm)"
