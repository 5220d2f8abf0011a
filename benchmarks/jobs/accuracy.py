"""Accuracy of the sensing pipeline against known geometry: ``pipealign accuracy``.

Random pipe offsets, uniform over a disc of ``max_offset_mm`` (seeded), are rendered with the
default noise and measured from scratch (full search, no tracking). Errors are against the
scene's truth: the centre where the pipe's axis crosses the laser plane and the diameter.

``truth_lens`` renders the frames through another lens than the one the measurement assumes
(``envs/world/lens.py``; the sensor keeps the seed lens, uncalibrated): the error a lens the
sensor does not know costs. The targets apply to the sensor's own lens only.

``realism`` renders the frames with realism factors (``envs/world/realism.py``), each frame's
placement from its own seed and a pipe speed up to 100 mm/s in a random direction (for motion
blur; the truth is the centre at mid-exposure). :func:`realistic_run` measures each factor
alone and all together: ``pipealign accuracy --world realistic``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipealign.envs.files import atomic_write, strict_json
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.perception import measure
from pipealign.envs.world.lens import TruthLens, truth_camera
from pipealign.envs.world.realism import FACTORS, Realism
from pipealign.envs.world.render import RenderOptions, render_frame
from pipealign.envs.world.scene import Pipe, Scene

#: Targets of issue #2 (centre error RMS, diameter error RMS), mm.
TARGETS = {1920: (0.2, 0.3), 640: (0.5, 0.8)}
#: Centre error RMS targets under realism at 1920 px (issue #16): each factor alone, all.
REALISM_TARGETS = {"factor": 0.3, "all": 0.5}
MAX_SPEED_MM_S = 100.0


def random_offsets(n: int, max_offset_mm: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    r = max_offset_mm * np.sqrt(rng.uniform(size=n))
    a = rng.uniform(0, 2 * math.pi, size=n)
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def accuracy_benchmark(resolution: int, frames: int = 40, max_offset_mm: float = 350.0,
                       seed: int = 2026, truth_lens: TruthLens | None = None,
                       realism: Realism | None = None) -> dict:
    camera = OcamCamera.seed_default(resolution)
    world = truth_camera(truth_lens, camera)
    centre_err, diam_err, invalid, reasons = [], [], 0, {}
    for k, off in enumerate(random_offsets(frames, max_offset_mm, seed)):
        scene = Scene(pipe=Pipe(centre_mm=tuple(off)))
        if realism is None:
            frame = render_frame(world, scene, seed=seed + k)
        else:
            rng = np.random.default_rng([seed, k, 0xB1])
            speed, heading = MAX_SPEED_MM_S * rng.uniform(), rng.uniform(0, 2 * math.pi)
            frame = render_frame(world, scene, RenderOptions(realism=realism.with_seed(seed + k)),
                                 seed=seed + k, velocity_mm_s=(speed * math.cos(heading),
                                                               speed * math.sin(heading)))
        m, _ = measure(frame, camera)
        if not m.valid:
            invalid += 1
            reasons[m.reason] = reasons.get(m.reason, 0) + 1
            continue
        centre_err.append(math.dist(m.centre_mm, scene.true_centre_mm()))
        diam_err.append(m.diameter_mm - scene.pipe.diameter_mm)
    ce, de = np.asarray(centre_err), np.asarray(diam_err)
    target = TARGETS.get(resolution, (math.nan, math.nan)) if truth_lens is None else (math.nan,) * 2
    if not ce.size:
        raise ValueError(f"accuracy: no valid measurement in {frames} frames at {resolution} px")
    return {
        "truth_lens": truth_lens.model_dump() if truth_lens else None,
        "frames": frames, "invalid": invalid, "invalid_reasons": reasons,
        "max_offset_mm": max_offset_mm,
        "centre_error_rms_mm": round(float(np.sqrt(np.mean(ce**2))), 4),
        "centre_error_max_mm": round(float(ce.max()), 4),
        "diameter_error_rms_mm": round(float(np.sqrt(np.mean(de**2))), 4),
        "diameter_error_max_mm": round(float(np.abs(de).max()), 4),
        "target_centre_rms_mm": target[0], "target_diameter_rms_mm": target[1],
        **({} if not math.isnan(target[0]) else {"target_reason": (
            "no target: the frames are rendered through a lens the sensor does not assume"
            if truth_lens is not None else f"no target is set at {resolution} px")}),
    }


def parse_truth_lens(text: str) -> TruthLens:
    """``--truth-lens KIND[:ARG]``: seed, equidistant:DEG or perturbed:SEED."""
    from pydantic import ValidationError

    kind, _, arg = text.partition(":")
    fields = {"kind": kind}
    if arg:
        fields["fov_deg" if kind == "equidistant" else "seed"] = arg
    try:
        return TruthLens.model_validate(fields)
    except ValidationError as exc:
        raise ValueError(f"--truth-lens {text!r}: "
                         + "; ".join(e["msg"] for e in exc.errors())) from None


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


def realistic_run(resolutions=(1920, 640), frames: int = 20,
                  factors: tuple[str, ...] | None = None) -> list[dict]:
    """The measurement under each realism factor alone (standard strength) and all together,
    at each resolution: a row per (factor, resolution), with the target where there is one."""
    names = list(factors or FACTORS) + ([] if factors else ["all"])
    try:
        realisms = [Realism.model_validate(name) for name in names]
    except ValueError as exc:
        raise ValueError(f"--factor: {exc.errors()[0]['msg'] if hasattr(exc, 'errors') else exc}"
                         ) from None
    rows = []
    for name, realism in zip(names, realisms, strict=True):
        for res in resolutions:
            r = accuracy_benchmark(res, frames, realism=realism)
            target = (REALISM_TARGETS["all" if name == "all" else "factor"] if res == 1920
                      else math.nan)
            rows.append({"factor": name, "resolution": res, "frames": frames,
                         "invalid": r["invalid"], "centre_error_rms_mm": r["centre_error_rms_mm"],
                         "centre_error_max_mm": r["centre_error_max_mm"],
                         "diameter_error_rms_mm": r["diameter_error_rms_mm"],
                         "target_centre_rms_mm": target,
                         "met": (bool(r["invalid"] == 0 and r["centre_error_rms_mm"] <= target)
                                 if res == 1920 else None),
                         "invalid_reasons": r["invalid_reasons"]})
    return rows


def format_realistic(rows: list[dict]) -> str:
    lines = ["| factor | px | frames | invalid | centre RMS (mm) | centre max | diameter RMS "
             "| target (1920 px) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        target = "" if math.isnan(r["target_centre_rms_mm"]) else (
            f"<= {r['target_centre_rms_mm']} ({'met' if r['met'] else 'MISSED'})")
        lines.append(f"| {r['factor']} | {r['resolution']} | {r['frames']} | {r['invalid']} "
                     f"| {r['centre_error_rms_mm']:.3f} | {r['centre_error_max_mm']:.3f} "
                     f"| {r['diameter_error_rms_mm']:.3f} | {target} |")
    return "\n".join(lines)


def write_realistic(rows: list[dict], out, provenance: dict | None = None) -> None:
    """``accuracy_realistic.md`` and ``.json`` (the rows and the run's provenance; strict JSON,
    an undefined number null) under ``out``, atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "accuracy_realistic.json", strict_json({"provenance": provenance, "rows": rows}))
    atomic_write(out / "accuracy_realistic.md",
                 "# The measurement under the realism factors\n\n"
                 "`pipealign accuracy --world realistic --out results/accuracy` (nominal geometry, "
                 "the sensor's own lens, random offsets up to 350 mm, pipe speed up to 100 mm/s).\n\n"
                 + format_realistic(rows) + "\n")


def realistic_main(frames: int, factors: tuple[str, ...], out, argv: list[str]) -> list[dict]:
    """``pipealign accuracy --world realistic``: run, and write under ``out`` when given, with
    the provenance taken before the run."""
    from pipealign.benchmarks.running.provenance import provenance

    prov = provenance(["pipealign", *argv])
    rows = realistic_run(frames=frames, factors=factors or None)
    if out:
        write_realistic(rows, out, prov)
    return rows
