"""Sensing and calibration: render a frame, measure a frame, calibrate from the target's
image, the paper's Table 1, the measurement's accuracy."""

from __future__ import annotations

import argparse
import re

from pipealign.cli.arguments import Verb, count, length_mm, output_file, pair, triple
from pipealign.envs.files import strict_json

GROUP = "sensing and calibration"


def _lens(name: str, resolution: int):
    from pipealign.envs.sensing.camera import OcamCamera

    if name == "seed":
        return OcamCamera.seed_default(resolution)
    match = re.fullmatch(r"equidistant-(\d+)", name)
    if match:
        return OcamCamera.equidistant(float(match.group(1)), resolution)
    raise ValueError(f"--lens must be 'seed' or 'equidistant-DEG' (e.g. equidistant-210), got {name!r}")


def cmd_render(args) -> int:
    from pipealign.envs.sensing.geometry import LaserPlane
    from pipealign.envs.sensing.imageio import save_image
    from pipealign.envs.world.render import RenderOptions, render_frame
    from pipealign.envs.world.scene import Pipe, Scene

    camera = _lens(args.lens, args.resolution)
    scene = Scene(pipe=Pipe(diameter_mm=args.pipe_diameter, centre_mm=args.offset,
                            tilt_deg=args.tilt, ovality=args.ovality),
                  laser=LaserPlane(args.laser_distance, *args.laser_tilt),
                  camera_rotation_deg=args.camera_rotation)
    if args.target:
        from pipealign.envs.world.target import render_target

        save_image(args.out, render_target(camera, scene, seed=args.seed))
        print(f"wrote {args.out} ({camera.width}x{camera.height}, calibration target)")
        return 0
    options = RenderOptions(glare_spots=3 if args.distractors else 0,
                            reflection_ring=0.15 if args.distractors else 0.0,
                            far_object=args.distractors)
    save_image(args.out, render_frame(camera, scene, options, seed=args.seed))
    print(f"wrote {args.out} ({camera.width}x{camera.height}, true centre "
          f"{scene.true_centre_mm()[0]:.2f}, {scene.true_centre_mm()[1]:.2f} mm)")
    return 0


def render_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--offset", type=pair, default=(0.0, 0.0), metavar="X,Y",
                   help="pipe centre in mm, x right, y up (default 0,0)")
    p.add_argument("--resolution", type=count(64, 4096, "pixels a side"), default=1920,
                   help="image side in px, 64 to 4096 (default 1920)")
    p.add_argument("--lens", default="seed", help="seed | equidistant-180 | -210 | -240")
    p.add_argument("--pipe-diameter", type=float, default=1220.0, metavar="MM")
    p.add_argument("--laser-distance", type=float, default=666.0, metavar="MM")
    p.add_argument("--tilt", type=pair, default=(0.0, 0.0), metavar="PITCH,YAW",
                   help="pipe axis tilt, degrees")
    p.add_argument("--ovality", type=float, default=0.0)
    p.add_argument("--camera-rotation", type=triple, default=(0.0, 0.0, 0.0), metavar="A,B,C",
                   help="camera mounting rotation, R = Rz(C) Ry(B) Rx(A), degrees")
    p.add_argument("--laser-tilt", type=pair, default=(0.0, 0.0), metavar="PITCH,ROLL",
                   help="laser plane pitch and roll, degrees")
    p.add_argument("--target", action="store_true",
                   help="image the calibration target (the paper's Fig. 4) instead of the bare pipe")
    p.add_argument("--distractors", action="store_true",
                   help="add glare spots, a reflected ring and a red object beyond the pipe")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--out", required=True, help="output image (PNG)")


def _image_camera(args, image):
    """The image's camera: --camera FILE, the seed lens fitted to its disc, or scaled to it."""
    from pipealign.envs.sensing.camera import OcamCamera
    from pipealign.envs.sensing.perception import find_fisheye_disc

    h, w = image.shape[:2]
    if args.camera:
        camera = OcamCamera.load(args.camera)
    elif getattr(args, "fit_disc", False):
        centre, radius = find_fisheye_disc(image)
        camera = OcamCamera.seed_for_disc(centre, radius, w, h)
    else:
        base = OcamCamera.seed_default()
        camera = OcamCamera.seed_for_disc(((h - 1) / 2, (w - 1) / 2),
                                          base.off_axis_radius(90.0) * min(h, w) / base.width, w, h)
    return camera


def cmd_measure(args) -> int:
    from pipealign.envs.sensing.calibration import calibration_camera, load_calibration
    from pipealign.envs.sensing.geometry import LaserPlane, SensorGeometry
    from pipealign.envs.sensing.imageio import load_image
    from pipealign.envs.sensing.perception import PerceptionOptions, measure

    image = load_image(args.image)  # a calibration's refined lens is the camera to measure with
    camera = (args.calibration and calibration_camera(args.calibration)) or _image_camera(args, image)
    geometry = (load_calibration(args.calibration) if args.calibration
                else SensorGeometry(laser=LaserPlane(distance_mm=args.laser_distance)))
    options = PerceptionOptions(expected_diameter_mm=args.pipe_diameter)
    m, _ = measure(image, camera, geometry, options)
    if args.json:
        print(strict_json(m.to_dict(), indent=None), end="")
    else:
        cx, cy = m.centre_mm
        print(f"valid: {m.valid}{'' if m.valid else '  (' + m.reason + ')'}")
        print(f"centre_mm: {cx:.3f}, {cy:.3f}\ndiameter_mm: {m.diameter_mm:.3f}\n"
              f"residual_rms_mm: {m.residual_rms_mm:.3f}\nn_points: {m.n_points}")
    return 0 if m.valid else 1


def measure_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("image")
    p.add_argument("--camera", help="camera file: JSON/YAML, or OCamCalib calib_results.txt")
    p.add_argument("--fit-disc", action="store_true",
                   help="without --camera: fit the seed lens to the image's fisheye disc")
    p.add_argument("--laser-distance", type=float, default=666.0, metavar="MM")
    p.add_argument("--calibration", default=None, metavar="FILE",
                   help="calibration file (pipealign calibrate): the geometry to assume")
    p.add_argument("--pipe-diameter", type=float, default=None, metavar="MM",
                   help="expected diameter: a measurement more than 10%% off it is invalid")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def cmd_calibrate(args) -> int:
    from pipealign.envs.sensing.calibration import calibrate
    from pipealign.envs.sensing.imageio import load_image
    from pipealign.envs.sensing.target_model import CalibrationTarget

    image = load_image(args.image)
    camera = _image_camera(args, image)
    target = CalibrationTarget(width_mm=args.target_width, length_mm=args.target_length,
                               band_mm=args.target_band)
    result = calibrate(image, camera, target, refine_lens=args.refine_lens)
    result.save(args.out)
    if result.camera is not None:
        print("lens: centre moved by {:.2f}, {:.2f} px, scale {:+.4%}".format(*result.lens_correction))
    g, sd = result.geometry, result.std
    print(f"camera rotation (a, b, c): {', '.join(f'{v:.3f}' for v in g.camera_rotation_deg)} deg"
          f"  (sd {sd['camera_pitch_deg']:.3f}, {sd['camera_yaw_deg']:.3f}, "
          f"{sd['camera_roll_deg']:.3f})")
    print(f"laser plane: pitch {g.laser.pitch_deg:.3f} deg (sd {sd['laser_pitch_deg']:.3f}), "
          f"roll {g.laser.roll_deg:.3f} deg (sd {sd['laser_roll_deg']:.3f}), "
          f"distance {g.laser.distance_mm:.2f} mm (sd {sd['laser_distance_mm']:.2f})")
    print(f"target centre {result.target_offset_mm[0]:.2f}, {result.target_offset_mm[1]:.2f} mm, "
          f"entrance {result.target_offset_mm[2]:.1f} mm ahead; RMS {result.rms_px:.3f} px "
          f"over {sum(result.n_features.values())} features")
    print(f"wrote {args.out}")
    return 0


def calibrate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("image")
    p.add_argument("--camera", help="camera file: JSON/YAML, or OCamCalib calib_results.txt "
                   "(default: the seed lens scaled to the image)")
    p.add_argument("--fit-disc", action="store_true",
                   help="without --camera: fit the seed lens to the image's fisheye disc")
    p.add_argument("--target-width", type=length_mm, default=700.0, metavar="MM",
                   help="the box's inner width (default 700)")
    p.add_argument("--target-length", type=length_mm, default=1000.0, metavar="MM")
    p.add_argument("--target-band", type=length_mm, default=120.0, metavar="MM",
                   help="depth of the black band at the entrance (default 120)")
    p.add_argument("--refine-lens", action="store_true", help="also fit lens centre and scale")
    p.add_argument("--out", required=True, type=output_file,
                   help="calibration file to write (JSON)")


def cmd_table1(args) -> int:
    from pathlib import Path

    from pipealign.benchmarks.jobs import table1
    from pipealign.benchmarks.running.provenance import provenance

    prov = provenance(["pipealign", *args.argv])  # before the run writes anything
    results = table1.run_all(args.trials, args.seed, args.resolution, args.max_angle, args.world)
    paths = table1.write(results, Path(args.out), prov)
    print(table1.markdown(results))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def table1_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="results/calibration", help="output folder")
    p.add_argument("--trials", type=int, default=40, help="trials per angle range (default 40)")
    p.add_argument("--max-angle", type=float, nargs="+", default=[5.0, 10.0], metavar="DEG",
                   help="angle ranges: rotations uniform in +-DEG (default 5 10)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--resolution", type=int, default=1920)
    p.add_argument("--world", default="ideal", help="ideal | realistic (table1_realistic.*)")


def cmd_accuracy(args) -> int:
    from pipealign.benchmarks.jobs import accuracy

    lens = accuracy.parse_truth_lens(args.truth_lens) if args.truth_lens else None
    if args.world == "realistic":
        if lens is not None:
            raise ValueError("--truth-lens: with --world ideal (realism is measured on the sensor's lens)")
        rows = accuracy.realistic_main(args.frames, tuple(args.factor), args.out, args.argv)
        print(strict_json(rows) if args.json else accuracy.format_realistic(rows) + "\n", end="")
        return 0
    if args.factor:
        raise ValueError("--factor: only with --world realistic")
    results = accuracy.run(frames=args.frames, truth_lens=lens)
    print(strict_json(results) if args.json else accuracy.format_table(results) + "\n", end="")
    return 0


def accuracy_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--truth-lens", default=None, metavar="KIND[:ARG]",
                   help="render through a lens the sensor does not assume: seed, equidistant:DEG "
                        "or perturbed:SEED (envs/world/lens.py)")
    p.add_argument("--world", choices=("ideal", "realistic"), default="ideal", help="realistic: "
                   "each realism factor (envs/world/realism.py) alone and all together")
    p.add_argument("--factor", action="append", default=[], help="realistic: this one only")
    p.add_argument("--out", default=None, help="realistic: write accuracy_realistic.md/.json here")
    p.add_argument("--json", action="store_true")


VERBS = (
    Verb('render', "render a fisheye frame of the pipe and its laser ring",
         render_arguments, cmd_render),
    Verb('measure', "measure the pipe's centre and diameter in an image",
         measure_arguments, cmd_measure),
    Verb('calibrate', "calibrate camera rotation and laser plane from one "
                       "image of the calibration target",
         calibrate_arguments, cmd_calibrate),
    Verb('table1', "reproduce the paper's Table 1: diameter error with and "
                       "without calibration over random rig rotations",
         table1_arguments, cmd_table1),
    Verb('accuracy', "benchmark the measurement's accuracy on known geometry",
         accuracy_arguments, cmd_accuracy),
)
