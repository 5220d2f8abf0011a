"""The paper's Table 1, reproduced: ``pipealign table1``.

For each trial (seeded, ``SeedSequence([seed, trial])``) the camera's three mounting angles and
the laser plane's pitch and roll are drawn uniformly in ``[-max_angle_deg, max_angle_deg]``,
the pipe's centre (and the target's, which the plungers centre in it) uniformly in a disc of
``max_offset_mm``. The rig then

1. images the calibration target and calibrates from that one snapshot (:mod:`calibration`);
2. images the 1220 mm pipe (target removed) and measures it twice: with the ideal geometry
   assumed (uncalibrated: camera straight, laser plane square to the axis at its nominal
   distance) and with the calibrated one.

Errors are against the scene's truth: the absolute diameter error, the centre error, and the
recovered angles' errors (the 1-D start's too, to show what the joint refinement adds).

Two worlds (``world``). ``ideal``: the world renders with the sensor's own lens and the target
exactly as drawn, the paper's experiment without a real rig's imperfections (its inverse crime:
the same model makes and measures the images). ``realistic``: each trial's world is richer than
the sensor's model, from streams of its own seed: a truth lens (the seed lens perturbed by
:class:`TruthLens`: distortion centre +-2 px, affine terms +-2e-4, polynomial scale +-0.5 %),
a target built within its tolerances (each inner width +-1 mm, each side's band edge
+-0.5 mm, :class:`BuiltTarget`), and the render options of :func:`world_render_options`. The
calibration there assumes the nominal lens and target and refines the lens
(``refine_lens=True``); the same calibration with the lens kept as assumed is reported beside
it, to show what the refinement buys.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from pipealign.envs.files import atomic_write, strict_json
from pipealign.envs.sensing.calibration import CalibrationError, calibrate
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.circlefit import algebraic_fit
from pipealign.envs.sensing.geometry import LaserPlane, SensorGeometry
from pipealign.envs.sensing.perception import PerceptionOptions, measure, reconstruct
from pipealign.envs.sensing.target_model import CalibrationTarget
from pipealign.envs.world.lens import TruthLens, perturbation, truth_camera
from pipealign.envs.world.realism import Realism
from pipealign.envs.world.render import RenderOptions, render_frame
from pipealign.envs.world.scene import Pipe, Scene
from pipealign.envs.world.target import BuiltTarget, render_target

ANGLES = ("camera_pitch", "camera_yaw", "camera_roll", "laser_pitch", "laser_roll")
WORLDS = ("ideal", "realistic")
#: How well the rig's engineer measures the built box's inner widths at commissioning (mm: a
#: class I steel tape over 700 mm). The drawing alone (+-1 mm) would leave up to 0.14 % of scale.
MEASURED_WIDTH_MM = 0.2


def world_render_options(world: str, seed: int = 0) -> RenderOptions:
    """How the world draws both of a trial's frames, the target's and the pipe's: the realistic
    world with every realism factor on (``envs/world/realism.py``; the pipe stands still, so no
    motion blur), placed by ``seed``."""
    check_world(world)
    if world == "ideal":
        return RenderOptions()
    return RenderOptions(realism=Realism.model_validate("all").with_seed(seed))


def check_world(world: str) -> None:
    if world not in WORLDS:
        raise ValueError(f"world must be one of {', '.join(WORLDS)}, got {world!r}")


def trial_world(k: int, seed: int, world: str, camera: OcamCamera):
    """Trial ``k``'s lens and target as the world has them: (truth camera, built target, their
    draws for the table). Ideal: the sensor's camera and the drawing. Realistic: a perturbed
    truth lens from ``SeedSequence([seed, k, 1])``, a built target from ``[seed, k, 2]``
    (streams apart from the rig's, so both worlds share each trial's rig)."""
    check_world(world)
    if world == "ideal":
        return camera, BuiltTarget(CalibrationTarget()), CalibrationTarget(), {}
    lens = TruthLens(kind="perturbed",
                     seed=int(np.random.SeedSequence([seed, k, 1]).generate_state(1)[0]))
    drawing = CalibrationTarget(width_tolerance_mm=1.0, band_tolerance_mm=0.5)
    built = BuiltTarget.draw(drawing, np.random.SeedSequence([seed, k, 2]))
    # Commissioning: the box's inner widths measured with a tape, within MEASURED_WIDTH_MM.
    tape = np.random.default_rng(np.random.SeedSequence([seed, k, 4])).uniform(
        -MEASURED_WIDTH_MM, MEASURED_WIDTH_MM, 2)
    measured = CalibrationTarget(width_tolerance_mm=MEASURED_WIDTH_MM, band_tolerance_mm=0.5,
                                 measured_width_offsets_mm=tuple(np.add(built.width_error_mm, tape)))
    shift, affine, scale = perturbation(lens)
    draws = {"lens_seed": lens.seed,
             "true_lens_shift_row_px": float(shift[0]) * camera.width / 1920,
             "true_lens_shift_col_px": float(shift[1]) * camera.width / 1920,
             **{f"true_lens_affine_{n}": float(v)
                for n, v in zip("cde", affine - [1, 0, 0], strict=True)},
             "true_lens_scale": scale - 1.0,
             **{f"target_{n}": v for n, v in built.to_dict().items()},
             "target_tape_error_x_mm": float(tape[0]), "target_tape_error_y_mm": float(tape[1])}
    return truth_camera(lens, camera), built, measured, draws


def _angles(g: SensorGeometry) -> np.ndarray:
    return np.array([*g.camera_rotation_deg, g.laser.pitch_deg, g.laser.roll_deg])


def trial_scene(k: int, seed: int, max_angle_deg: float, max_offset_mm: float = 30.0,
                pipe_diameter_mm: float = 1220.0, laser_distance_mm: float = 666.0):
    """Trial ``k``'s true rig, drawn from ``SeedSequence([seed, k])``: (the five angles, scene)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, k]))
    a = rng.uniform(-max_angle_deg, max_angle_deg, 5)
    r, phi = max_offset_mm * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
    scene = Scene(pipe=Pipe(pipe_diameter_mm, (r * math.cos(phi), r * math.sin(phi))),
                  laser=LaserPlane(laser_distance_mm, a[3], a[4]),
                  camera_rotation_deg=tuple(a[:3]))
    return a, scene


def trial(k: int, seed: int = 1, resolution: int = 1920, max_angle_deg: float = 5.0,
          max_offset_mm: float = 30.0, pipe_diameter_mm: float = 1220.0,
          laser_distance_mm: float = 666.0, world: str = "ideal") -> dict:
    """One calibration and measurement; a dict of its truth and errors (``ok`` False + reason
    when the calibration failed)."""
    a, scene = trial_scene(k, seed, max_angle_deg, max_offset_mm, pipe_diameter_mm,
                           laser_distance_mm)
    centre = scene.pipe.centre_mm
    camera = OcamCamera.seed_default(resolution)
    lens, built, assumed, draws = trial_world(k, seed, world, camera)
    options = world_render_options(world, int(np.random.SeedSequence([seed, k, 3]).generate_state(1)[0]))
    row: dict = {"trial": k, **{f"true_{n}_deg": float(v) for n, v in zip(ANGLES, a, strict=True)},
                 "true_centre_x_mm": centre[0], "true_centre_y_mm": centre[1], **draws}
    image = render_target(lens, scene, built, options, seed=2 * k)
    refine = world == "realistic"  # a real rig's lens is not its camera file
    try:
        cal = calibrate(image, camera, assumed, refine_lens=refine)
    except CalibrationError as exc:
        return {**row, "ok": False, "reason": str(exc)}
    frame = render_frame(lens, scene, options, seed=2 * k + 1)
    nominal = SensorGeometry(LaserPlane(laser_distance_mm))
    m, _ = measure(frame, camera, nominal, PerceptionOptions(max_residual_fraction=0.1))
    if not m.valid:
        return {**row, "ok": False, "reason": f"pipe not measured: {m.reason}"}
    true_c = scene.true_centre_mm()

    def errors(cal, name):
        if world == "ideal":
            # The same laser pixels through the calibrated geometry (and lens): the only thing
            # calibration changes.
            _, _, uv = reconstruct(m.ring_rc, cal.camera or camera, cal.geometry)
            fit = algebraic_fit(uv)
            diameter, centre = 2 * fit.radius, tuple(fit.centre)
        else:
            # A calibrated rig measures its frame with its calibration: with reflections beside
            # the line, the search itself needs the right laser plane to tell the ring apart.
            mc, _ = measure(frame, cal.camera or camera, cal.geometry, PerceptionOptions())
            if not mc.valid:  # a failure, never a dropped number: the trial fails with it
                raise CalibrationError(f"{name}: the calibrated rig did not measure the pipe: "
                                       f"{mc.reason}")
            diameter, centre = mc.diameter_mm, mc.centre_mm
        return {f"{name}_diameter_error_mm": abs(diameter - pipe_diameter_mm),
                f"{name}_centre_error_mm": math.dist(centre, true_c)}

    extra = {}
    if refine:
        q = cal.lens_correction
        extra = {"est_lens_shift_row_px": q[0], "est_lens_shift_col_px": q[1],
                 "est_lens_scale": q[2],
                 "lens_centre_error_px": math.dist(cal.camera.centre, lens.centre),
                 "lens_scale_error": abs((1 + q[2]) / (1 + draws["true_lens_scale"]) - 1)}
        try:  # the same image, the lens kept as assumed: what the refinement buys
            extra.update(errors(calibrate(image, camera, assumed), "fixed_lens"))
        except CalibrationError as exc:
            extra.update({"fixed_lens_diameter_error_mm": math.nan,
                          "fixed_lens_centre_error_mm": math.nan, "fixed_lens_reason": str(exc)})
    try:
        cal_err = errors(cal, "cal")
    except CalibrationError as exc:
        return {**row, "ok": False, "reason": str(exc)}
    err = _angles(cal.geometry) - a
    err0 = _angles(cal.start) - a
    return {
        **row, "ok": True, "reason": "",
        "uncal_diameter_error_mm": abs(m.diameter_mm - pipe_diameter_mm),
        "cal_diameter_error_mm": cal_err["cal_diameter_error_mm"],
        "uncal_centre_error_mm": math.dist(m.centre_mm, true_c),
        "cal_centre_error_mm": cal_err["cal_centre_error_mm"],
        **extra,
        **{f"err_{n}_deg": float(e) for n, e in zip(ANGLES, err, strict=True)},
        "max_angle_error_deg": float(np.abs(err).max()),
        "start_max_angle_error_deg": float(np.abs(err0).max()),
        "laser_distance_error_mm": cal.geometry.laser.distance_mm - laser_distance_mm,
        "rms_px": cal.rms_px,
        **{f"std_{n}_deg": cal.std[f"{n}_deg"] for n in ANGLES},
    }


#: What the realistic world's table adds: the lens's refinement and what it buys.
REALISTIC_STATS = ("fixed_lens_diameter_error_mm", "fixed_lens_centre_error_mm",
                   "lens_centre_error_px", "lens_scale_error")


def run(n: int = 40, seed: int = 1, resolution: int = 1920, max_angle_deg: float = 5.0,
        world: str = "ideal") -> dict:
    """``n`` trials at one angle range: {"summary": statistics, "rows": one dict per trial}."""
    check_world(world)
    rows = [{"max_angle_deg": max_angle_deg,
             **trial(k, seed, resolution, max_angle_deg, world=world)} for k in range(n)]
    ok = [r for r in rows if r["ok"]]

    def stat(key):
        v = np.abs([r[key] for r in ok if math.isfinite(r.get(key, math.nan))])
        return {"median": float(np.median(v)), "mean": float(v.mean()),
                "p95": float(np.percentile(v, 95)), "max": float(v.max())} if len(v) else {}

    summary = {
        "trials": n, "calibrated": len(ok), "seed": seed, "resolution": resolution,
        "max_angle_deg": max_angle_deg,
        "failures": [f"trial {r['trial']}: {r['reason']}" for r in rows if not r["ok"]]
        + [f"trial {r['trial']} (lens as assumed only): {r['fixed_lens_reason']}"
           for r in ok if r.get("fixed_lens_reason")],
        **{k: stat(k) for k in ("uncal_diameter_error_mm", "cal_diameter_error_mm",
                                "uncal_centre_error_mm", "cal_centre_error_mm",
                                "max_angle_error_deg", "start_max_angle_error_deg",
                                "laser_distance_error_mm",
                                *(f"err_{a}_deg" for a in ANGLES))},
        # How honest the Jacobian's standard deviations are: the share of trials whose error
        # lies within two of them (0.95 if they were exact and the errors Gaussian).
        "within_2sd": {a: float(np.mean([abs(r[f"err_{a}_deg"]) <= 2 * r[f"std_{a}_deg"]
                                         for r in ok])) if ok else math.nan for a in ANGLES},
    }
    if world != "ideal":  # the ideal table's summary stays as it always was
        summary = {"world": world, **summary, **{k: stat(k) for k in REALISTIC_STATS}}
    return {"summary": summary, "rows": rows}


def run_all(trials: int, seed: int, resolution: int, max_angles, world: str = "ideal") -> list[dict]:
    """:func:`run` at each angle range, the arguments checked first (errors name them)."""
    if trials < 1:
        raise ValueError(f"--trials must be at least 1, got {trials}")
    bad = [a for a in max_angles if not 0 < a <= 15]  # NaN fails too
    if bad:
        raise ValueError(f"--max-angle must lie in (0, 15] degrees (the target must stay in "
                         f"view), got {bad[0]}")
    if world not in WORLDS:
        raise ValueError(f"--world must be one of {', '.join(WORLDS)}, got {world!r}")
    return [run(trials, seed, resolution, a, world) for a in max_angles]


REALISTIC_INTRO = (
    "The world is richer than the sensor's model here: per trial a truth lens (the seed lens "
    "with its distortion centre up to 2 px off, affine terms up to 2e-4, polynomial scale up to "
    "0.5 %), a target built within its tolerances (each inner width +-1 mm, each side's band "
    "edge +-0.5 mm), and every realism factor of the renderer (steel texture, weld seam, laser "
    "reflections, speckle, vignetting, auto-exposure, JPEG, saturation and bloom; the target, "
    "a painted box, gets the camera's), drawn from the trial's seed. The calibration assumes "
    "the seed lens, the target's band edges as drawn and its inner widths as measured at "
    "commissioning (a tape, within 0.2 mm: the calibration's scale rests on them), and refines "
    "the lens's centre and scale; 'lens as assumed' is the same calibration without that "
    "refinement. The calibrated rig measures the pipe's frame with its calibration. The "
    "paper's 1.9 mm comes from a real rig, so this table, not the ideal one, is the "
    "like-for-like comparison. Regenerate: `pipealign table1 --world realistic`.")


def markdown(results: list[dict]) -> str:
    world = results[0]["summary"].get("world", "ideal")
    if world == "ideal":
        lines = ["# Table 1, reproduced: pipe diameter 1220 mm, camera and laser rotated", "",
                 "The paper reports 1.9 mm calibrated and 66.4 mm uncalibrated (one trial, "
                 "rotations not given). Regenerate: `pipealign table1`.", ""]
    else:
        lines = [f"# Table 1 in the {world} world: pipe diameter 1220 mm, camera and laser rotated",
                 "", "The paper reports 1.9 mm calibrated and 66.4 mm uncalibrated (one trial, "
                 "rotations not given, a real rig). " + REALISTIC_INTRO, ""]
    for r in results:
        lines += _section(r["summary"])
    return "\n".join(lines) + "\n"


def _section(s: dict) -> list[str]:
    f = lambda d: f"{d['median']:.2f} | {d['p95']:.2f} | {d['max']:.2f}" if d else "- | - | -"  # noqa: E731
    g = lambda d: f"{d['median']:.3f} | {d['p95']:.3f} | {d['max']:.3f}" if d else "- | - | -"  # noqa: E731
    lines = [
        f"## Rotations up to {s['max_angle_deg']:g} degrees",
        "",
        f"{s['trials']} trials (seed {s['seed']}, {s['resolution']} px), camera pitch/yaw/roll and "
        f"laser pitch/roll uniform in +-{s['max_angle_deg']:g} deg, pipe centre within 30 mm; "
        f"{s['calibrated']} calibrated.",
        "",
        "| quantity | median | p95 | max |", "|---|---|---|---|",
        f"| diameter error, calibrated (mm) | {f(s['cal_diameter_error_mm'])} |",
        f"| diameter error, uncalibrated (mm) | {f(s['uncal_diameter_error_mm'])} |",
        f"| centre error, calibrated (mm) | {f(s['cal_centre_error_mm'])} |",
        f"| centre error, uncalibrated (mm) | {f(s['uncal_centre_error_mm'])} |",
        f"| largest angle error, joint refinement (deg) | {g(s['max_angle_error_deg'])} |",
        f"| largest angle error, 1-D start (deg) | {g(s['start_max_angle_error_deg'])} |",
        *(f"| {a.replace('_', ' ')} error (deg) | {g(s[f'err_{a}_deg'])} |" for a in ANGLES),
        f"| laser distance error (mm) | {f(s['laser_distance_error_mm'])} |",
        *([f"| diameter error, calibrated, lens as assumed (mm) | "
           f"{f(s['fixed_lens_diameter_error_mm'])} |",
           f"| centre error, calibrated, lens as assumed (mm) | "
           f"{f(s['fixed_lens_centre_error_mm'])} |",
           f"| refined lens: distortion centre error (px) | {f(s['lens_centre_error_px'])} |",
           f"| refined lens: scale error (%) | {f(_percent(s['lens_scale_error']))} |"]
          if "world" in s else []),
        "",
        "Share of trials whose angle error lies within two of the reported standard deviations: "
        + ", ".join(f"{a.replace('_', ' ')} {v:.2f}" for a, v in s["within_2sd"].items())
        + " (the laser's are optimistic: the trace's centroid carries a small bias the "
        "residuals do not show as noise).",
        "",
    ]
    if s["failures"]:
        lines += ["Failed trials:", *(f"- {x}" for x in s["failures"]), ""]
    return lines


def _percent(d: dict) -> dict:
    return {k: 100 * v for k, v in d.items()}


def write(results: list[dict], out: Path, provenance: dict | None = None) -> list[Path]:
    """table1.md, table1.csv (every trial), table1.json (the summaries with the run's
    ``provenance``) and fig5.png (the first calibrated trial) under ``out``, each written
    atomically; the written paths. Another world than the ideal one writes table1_<world>.md,
    .csv and .json, no figure."""
    world = results[0]["summary"].get("world", "ideal")
    if world != "ideal":
        return _write_world(results, out, world, provenance)
    out.mkdir(parents=True, exist_ok=True)
    rows = [row for r in results for row in r["rows"]]
    paths = [out / "table1.md", out / "table1.csv", out / "table1.json", out / "fig5.png"]
    first = results[0]["summary"]
    atomic_write(paths[0], markdown(results))
    atomic_write(paths[1], _csv(results))
    atomic_write(paths[2], _json(results, provenance))
    shown = next((r for r in rows if r["ok"]), None)
    if shown is None:  # nothing calibrated: no figure to draw
        paths[3].unlink(missing_ok=True)
        return paths[:3]
    atomic_write(paths[3], figure5(first["resolution"], first["seed"], shown["max_angle_deg"],
                              shown["trial"]))
    return paths


def _json(results: list[dict], provenance: dict | None) -> str:
    return strict_json({"provenance": provenance, "tables": [r["summary"] for r in results]})


def _csv(results: list[dict]) -> str:
    rows = [row for r in results for row in r["rows"]]
    cols = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _write_world(results: list[dict], out: Path, world: str, provenance: dict | None) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"table1_{world}.{ext}" for ext in ("md", "csv", "json")]
    atomic_write(paths[0], markdown(results))
    atomic_write(paths[1], _csv(results))
    atomic_write(paths[2], _json(results, provenance))
    return paths


def figure5(resolution: int, seed: int, max_angle_deg: float, k: int = 0) -> bytes:
    """The paper's Fig. 5 for trial ``k``: input image, extracted laser points, and the laser
    points projected into space with the calibrated (blue) and uncalibrated (magenta) geometry."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, scene = trial_scene(k, seed, max_angle_deg)
    camera = OcamCamera.seed_default(resolution)
    cal = calibrate(render_target(camera, scene, seed=2 * k), camera)
    frame = render_frame(camera, scene, seed=2 * k + 1)
    m, _ = measure(frame, camera, SensorGeometry(), PerceptionOptions(max_residual_fraction=0.1))
    _, _, uv_cal = reconstruct(m.ring_rc, camera, cal.geometry)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.4))
    ax[0].imshow(frame)
    ax[0].set_title("input image")
    ax[1].imshow(np.zeros_like(frame))
    ax[1].plot(m.ring_rc[:, 1], m.ring_rc[:, 0], "r.", ms=1)
    ax[1].set_title("extracted laser points")
    for x in ax[:2]:
        x.set_axis_off()
    t = np.linspace(0, 2 * np.pi, 400)
    tc = scene.true_centre_mm()
    ax[2].plot(tc[0] + 610 * np.cos(t), tc[1] + 610 * np.sin(t), "k-", lw=0.8, label="true wall")
    ax[2].plot(uv_cal[:, 0], uv_cal[:, 1], ".", color="tab:blue", ms=2, label="calibrated")
    ax[2].plot(m.points_mm[:, 0], m.points_mm[:, 1], ".", color="magenta", ms=2,
               label="uncalibrated")
    ax[2].plot([0], [0], "k+", ms=10)
    ax[2].set_aspect("equal")
    ax[2].set_xlabel("x (mm)")
    ax[2].set_ylabel("y (mm)")
    ax[2].legend(loc="upper right", fontsize=8)
    ax[2].set_title("laser points in space")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()
