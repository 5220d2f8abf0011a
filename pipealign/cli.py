"""The ``pipealign`` command line: one verb per job (``pipealign --help`` lists them)."""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence

_NUMBER_PAIR = re.compile(r"^-?\d")


def _numbers(n: int, names: str):
    """An argparse type: ``n`` comma-separated numbers (``names`` shows the form, e.g. 'X,Y')."""
    def parse(text: str) -> tuple[float, ...]:
        values = text.split(",")
        try:
            if len(values) == n:
                return tuple(float(v) for v in values)
        except ValueError:
            pass
        raise argparse.ArgumentTypeError(f"expected {n} numbers '{names}', got {text!r}")
    return parse


_pair, _triple = _numbers(2, "X,Y"), _numbers(3, "A,B,C")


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
        print(json.dumps(m.to_dict()))
    else:
        cx, cy = m.centre_mm
        print(f"valid: {m.valid}{'' if m.valid else '  (' + m.reason + ')'}")
        print(f"centre_mm: {cx:.3f}, {cy:.3f}\ndiameter_mm: {m.diameter_mm:.3f}\n"
              f"residual_rms_mm: {m.residual_rms_mm:.3f}\nn_points: {m.n_points}")
    return 0 if m.valid else 1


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


def cmd_serve(args) -> int:
    import logging

    from pipealign.envs.config import load_env_config
    from pipealign.envs.seed_protocol import SeedServer, SeedSimulator
    from pipealign.envs.world.render import RenderOptions

    logging.basicConfig(level=getattr(logging, args.log_level.upper()),
                        format="%(asctime)s %(levelname)s %(message)s")
    cfg = load_env_config(args.config) if args.config else load_env_config()
    r = cfg.render
    sim = SeedSimulator(cfg.lens, cfg.pipe_diameter_mm, cfg.laser_distance_mm,
                        RenderOptions(noise_sigma=r.noise_sigma, laser_power=r.laser_power,
                                      glare_spots=r.glare_spots, reflection_ring=r.reflection_ring,
                                      far_object=r.far_object),
                        frame_time_s=args.frame_time, noise_seed=args.noise_seed,
                        laser_style=args.laser_style)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        logging.warning("serving on %s: reachable from other machines", args.host)
    try:
        server = SeedServer(sim, args.host, args.port, merge_reads=args.merge_reads,
                            max_side=args.max_side, record=args.record,
                            max_clients=args.max_clients)
    except OSError as exc:
        raise ValueError(f"cannot listen on {args.host}:{args.port} ({exc})") from None
    with server:
        logging.info("serving the seed's protocol on %s:%d (Ctrl-C stops)", *server.server_address[:2])
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
    return 0


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port lies in 0..65535, got {port}")
    return port


def cmd_replay(args) -> int:
    from pipealign.envs.seed_protocol import replay

    n = replay(args.record, args.host, args.port, args.client)
    print(f"replayed {n} commands to {args.host}:{args.port}")
    return 0


def cmd_perf(args) -> int:
    from pipealign.benchmarks.jobs import perf
    results = perf.run(repeats=args.repeats, long=args.long)
    print(json.dumps(results, indent=2) if args.json else perf.format_table(results))
    return 0


def cmd_accuracy(args) -> int:
    from pipealign.benchmarks.jobs import accuracy

    lens = accuracy.parse_truth_lens(args.truth_lens) if args.truth_lens else None
    if args.world == "realistic":
        if lens is not None:
            raise ValueError("--truth-lens: with --world ideal (realism is measured on the sensor's lens)")
        rows = accuracy.realistic_main(args.frames, tuple(args.factor), args.out, args.argv)
        print(json.dumps(rows, indent=2) if args.json else accuracy.format_realistic(rows))
        return 0
    if args.factor:
        raise ValueError("--factor: only with --world realistic")
    results = accuracy.run(frames=args.frames, truth_lens=lens)
    print(json.dumps(results, indent=2) if args.json else accuracy.format_table(results))
    return 0


def cmd_bench(args) -> int:
    from pathlib import Path

    from pipealign.benchmarks.analysis.summary import markdown_table, replicates_of_one_scenario
    from pipealign.benchmarks.reports import report
    from pipealign.benchmarks.reports.html_report import write_index
    from pipealign.benchmarks.running import runner
    from pipealign.benchmarks.running.provenance import provenance
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.envs.world.scenario import ScenarioSet

    overrides = list(args.set or []) + ([f"run.workers={args.workers}"] if args.workers else [])
    cfg = load_bench_config(args.config, overrides)  # every error before any episode
    out = Path(args.out or Path("results") / cfg.name)
    workers = args.workers or cfg.run.workers
    origin = provenance(["pipealign", *args.argv])  # before any output is written
    results = runner.run(cfg, Path(args.store), workers, progress=not args.no_progress,
                         backend=args.backend, address=args.address)
    bounds = runner.oracle_bounds(cfg, workers)
    sset = ScenarioSet(name=cfg.name, scenarios=tuple(runner.scenarios(cfg)))
    _, summary = report.write_outputs(out, cfg, results, bounds, sset.content_hash, origin)
    print(markdown_table(summary, replicates_of_one_scenario(cfg)))
    failed = sum(not r["ok"] for r in results.values())
    # The index ranks every results folder: rebuilt only for a run written into results/.
    index = write_index(out.parent) if out.parent.resolve() == Path("results").resolve() else None
    print(f"\nwrote {out}/ ({len(results)} episodes, {failed} failed; report.html)"
          + (f", {index}" if index else ""))
    return 0


def cmd_index(args) -> int:
    from pathlib import Path

    from pipealign.benchmarks.reports.html_report import write_index

    index = write_index(Path(args.results))
    if index is None:
        raise ValueError(f"{args.results}: no results folder with an aggregate.csv in it")
    print(f"wrote {index}")
    return 0


def cmd_compare(args) -> int:
    from pathlib import Path

    from pipealign.benchmarks.analysis.summary import compare_table
    from pipealign.benchmarks.running.provenance import numerics_warnings

    text = compare_table(args.dirs, args.metric)
    print(text)
    for line in numerics_warnings(args.dirs):
        print(line, file=sys.stderr)
    if args.out:
        Path(args.out).write_text(text)
    return 0


def _job(module: str, function: str):
    """A verb whose job lives in ``pipealign.benchmarks.<module>`` (imported when it runs)."""
    def run(args) -> int:
        from importlib import import_module

        return getattr(import_module(f"pipealign.benchmarks.{module}"), function)(args)
    return run


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pipealign",
        description="Benchmark suite for vision-based pipe alignment (fisheye camera + laser ring).")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    p = sub.add_parser("render", help="render a fisheye frame of the pipe and its laser ring")
    p.add_argument("--offset", type=_pair, default=(0.0, 0.0), metavar="X,Y",
                   help="pipe centre in mm, x right, y up (default 0,0)")
    p.add_argument("--resolution", type=int, default=1920, help="image side in px (default 1920)")
    p.add_argument("--lens", default="seed", help="seed | equidistant-180 | -210 | -240")
    p.add_argument("--pipe-diameter", type=float, default=1220.0, metavar="MM")
    p.add_argument("--laser-distance", type=float, default=666.0, metavar="MM")
    p.add_argument("--tilt", type=_pair, default=(0.0, 0.0), metavar="PITCH,YAW",
                   help="pipe axis tilt, degrees")
    p.add_argument("--ovality", type=float, default=0.0)
    p.add_argument("--camera-rotation", type=_triple, default=(0.0, 0.0, 0.0), metavar="A,B,C",
                   help="camera mounting rotation, R = Rz(C) Ry(B) Rx(A), degrees")
    p.add_argument("--laser-tilt", type=_pair, default=(0.0, 0.0), metavar="PITCH,ROLL",
                   help="laser plane pitch and roll, degrees")
    p.add_argument("--target", action="store_true",
                   help="image the calibration target (the paper's Fig. 4) instead of the bare pipe")
    p.add_argument("--distractors", action="store_true",
                   help="add glare spots, a reflected ring and a red object beyond the pipe")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--out", required=True, help="output image (PNG)")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("measure", help="measure the pipe's centre and diameter in an image")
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
    p.set_defaults(func=cmd_measure)

    p = sub.add_parser("calibrate", help="calibrate camera rotation and laser plane from one "
                       "image of the calibration target")
    p.add_argument("image")
    p.add_argument("--camera", help="camera file: JSON/YAML, or OCamCalib calib_results.txt "
                   "(default: the seed lens scaled to the image)")
    p.add_argument("--fit-disc", action="store_true",
                   help="without --camera: fit the seed lens to the image's fisheye disc")
    p.add_argument("--target-width", type=float, default=700.0, metavar="MM",
                   help="the box's inner width (default 700)")
    p.add_argument("--target-length", type=float, default=1000.0, metavar="MM")
    p.add_argument("--target-band", type=float, default=120.0, metavar="MM",
                   help="depth of the black band at the entrance (default 120)")
    p.add_argument("--refine-lens", action="store_true", help="also fit lens centre and scale")
    p.add_argument("--out", required=True, help="calibration file to write (JSON)")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("table1", help="reproduce the paper's Table 1: diameter error with and "
                       "without calibration over random rig rotations")
    p.add_argument("--out", default="results/calibration", help="output folder")
    p.add_argument("--trials", type=int, default=40, help="trials per angle range (default 40)")
    p.add_argument("--max-angle", type=float, nargs="+", default=[5.0, 10.0], metavar="DEG",
                   help="angle ranges: rotations uniform in +-DEG (default 5 10)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--resolution", type=int, default=1920)
    p.add_argument("--world", default="ideal", help="ideal | realistic (table1_realistic.*)")
    p.set_defaults(func=cmd_table1)

    p = sub.add_parser("bench", help="run a benchmark config: every controller on every scenario")
    _config_arguments(p, "a YAML config, e.g. configs/paper.yaml")
    p.add_argument("--out", default=None, help="output folder (default results/<config name>)")
    _run_arguments(p, "runs/episodes", "finished episodes")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("tune", help="tune a controller's parameters on a config's tuning split (Optuna)")
    _config_arguments(p, "a YAML config with a tuning split, e.g. configs/tune.yaml")
    p.add_argument("--controller", required=True, help="the controller to tune: pid_pbvs, ibvs, mpc")
    p.add_argument("--trials", type=int, default=None, help="trials (default: the config's tuning.trials)")
    p.add_argument("--out", default=None, help="output (default tuned/<controller>.yaml beside CONFIG)")
    _run_arguments(p, "runs/tune", "studies (sqlite, by name)")
    p.set_defaults(func=_job("tune", "tune_command"))

    p = sub.add_parser("reproduce", help="list, check (within the stated tolerances) or rebuild the "
                       "committed artefacts of results/manifest.yaml")
    p.add_argument("names", nargs="*", help="artefacts (default: all; see --list)")
    for flag, what in (("--list", "each artefact and whether it is stale"),
                       ("--check", "regenerate into a temporary folder, compare with the committed"),
                       ("--stale", "rebuild what is stale, in dependency order")):
        p.add_argument(flag, action="store_true", help=what)
    p.add_argument("--keep", default=None, help="with --check: regenerate into this folder instead")
    p.add_argument("--manifest", default=None, help="default results/manifest.yaml")
    p.set_defaults(func=_job("reproduce", "command"))

    p = sub.add_parser("train", help="train the PPO baseline (stable-baselines3) from a config")
    _config_arguments(p, "a training config, e.g. configs/ppo.yaml")
    p.add_argument("--out", default=None,
                   help="run folder (default runs/train/<config name>); each seed in seed<N>/")
    p.add_argument("--seed", type=int, action="append", default=None,
                   help="training seed (repeatable; default: the config's train.seeds)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel environments (default: the config's)")
    p.add_argument("--resume", default=None, metavar="CHECKPOINT",
                   help="continue from a checkpoint (checkpoints/ppo_<N>_steps.zip), one seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_job("training", "train_command"))

    p = sub.add_parser("compare", help="side-by-side table of benchmark output folders")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--metric", default="settling_median_s", help="a summary.csv column")
    p.add_argument("--out", default=None, help="also write the table to this file")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("index", help="results/index.html: controllers ranked across every results folder")
    p.add_argument("results", nargs="?", default="results", help="the folder of results folders")
    p.set_defaults(func=cmd_index)

    p = sub.add_parser("serve", help="serve this simulator over the seed's Unity TCP protocol")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default loopback only; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=_port, default=55001)
    p.add_argument("--config", default=None, help="env config (YAML): lens, pipe, laser, render")
    p.add_argument("--frame-time", type=float, default=1 / 60, metavar="S",
                   help="how long a move command (ops 6, 7) lasts (default 1/60 s)")
    p.add_argument("--noise-seed", type=int, default=0, help="sensor noise seed")
    p.add_argument("--laser-style", choices=("unlit", "physical"), default="unlit",
                   help="unlit: pure red like Unity's (the seed client's threshold needs it); "
                   "physical: this project's frames unchanged")
    p.add_argument("--merge-reads", action="store_true",
                   help="emulate the original: 28-byte reads every 3 ms, one command per read")
    p.add_argument("--max-side", type=int, default=4096, help="largest image side served (px)")
    p.add_argument("--max-clients", type=int, default=8, help="connections served at once")
    p.add_argument("--record", default=None, metavar="FILE",
                   help="append every command to FILE (JSON lines) for pipealign replay")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warning"))
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("replay", help="send a recorded session (serve --record) to a server")
    p.add_argument("record")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=_port, default=55001)
    p.add_argument("--client", type=int, default=None, help="only this client's commands")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("perf", help="benchmark the sensing pipeline's speed, stage by stage")
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeats", type=int, default=300, help="timed frames per stage")
    p.add_argument("--long", action="store_true", help="also time paper.yaml and a PPO seed")
    p.set_defaults(func=cmd_perf)

    p = sub.add_parser("accuracy", help="benchmark the measurement's accuracy on known geometry")
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--truth-lens", default=None, metavar="KIND[:ARG]",
                   help="render through a lens the sensor does not assume: seed, equidistant:DEG "
                        "or perturbed:SEED (envs/world/lens.py)")
    p.add_argument("--world", choices=("ideal", "realistic"), default="ideal", help="realistic: "
                   "each realism factor (envs/world/realism.py) alone and all together")
    p.add_argument("--factor", action="append", default=[], help="realistic: this one only")
    p.add_argument("--out", default=None, help="realistic: write accuracy_realistic.md/.json here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_accuracy)
    return parser


def _config_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """A config path and its ``--set`` overrides (bench and train)."""
    p.add_argument("config", help=what)
    p.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a config value (parsed as YAML); repeatable")


def _run_arguments(p: argparse.ArgumentParser, store: str, kept: str) -> None:
    """Workers, the store a rerun resumes from, the backend, the progress bar (bench, tune)."""
    p.add_argument("--workers", type=int, default=None, help="processes (default: the config's)")
    p.add_argument("--store", default=store, help=f"where {kept} are kept: a rerun resumes ({store})")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool, or Ray (pip install 'pipealign[distributed]')")
    p.add_argument("--address", default=None, help="with --backend ray: the cluster's address")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--offset -300,-250`` through: argparse would take the value for an option."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and "," in tok \
                and _NUMBER_PAIR.match(tok) and tok.startswith("-"):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(_join_negative_values(argv))
    args.argv = argv  # recorded in run.json as given
    try:
        return args.func(args)
    except ValueError as exc:  # bad input: one clear line, no traceback
        print(f"pipealign {args.verb}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
