"""Single-snapshot calibration: recovering known rigs from renders of the target."""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pipealign.cli import main
from pipealign.envs.config import load_env_config
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.sensing.calibration import (
    CalibrationError,
    calibrate,
    extract_features,
    load_calibration,
)
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.geometry import LaserPlane, SensorGeometry
from pipealign.envs.sensing.imageio import save_image
from pipealign.envs.sensing.target_model import CalibrationTarget
from pipealign.envs.world.render import RenderOptions, render_frame
from pipealign.envs.world.scenario import Misalignment, Scenario
from pipealign.envs.world.scene import Pipe, Scene
from pipealign.envs.world.target import render_target

ROOT = Path(__file__).resolve().parents[1]
RIGS = [  # camera (a, b, c), laser (pitch, roll), pipe centre
    ((2.0, -3.0, 1.0), (3.0, -2.0), (20.0, -10.0)),
    ((-4.5, 1.5, -3.0), (-1.0, 4.5), (-15.0, 25.0)),
]


def scene_of(rig, distance=666.0):
    cam, (lp, lr), centre = rig
    return Scene(pipe=Pipe(centre_mm=centre), laser=LaserPlane(distance, lp, lr),
                 camera_rotation_deg=cam)


def angle_errors(g: SensorGeometry, scene: Scene) -> np.ndarray:
    est = [*g.camera_rotation_deg, g.laser.pitch_deg, g.laser.roll_deg]
    true = [*scene.camera_rotation_deg, scene.laser.pitch_deg, scene.laser.roll_deg]
    return np.abs(np.subtract(est, true))


@pytest.fixture(scope="module")
def cam640():
    return OcamCamera.seed_default(640)


@pytest.mark.parametrize("rig", RIGS)
def test_recovers_known_rotations_and_laser_pose(cam640, rig):
    scene = scene_of(rig, distance=680.0)
    result = calibrate(render_target(cam640, scene, seed=3), cam640)
    err = angle_errors(result.geometry, scene)
    assert err[:3].max() < 0.03, err  # camera angles, deg
    assert err[3:].max() < 0.08, err  # laser pitch and roll, deg
    assert abs(result.geometry.laser.distance_mm - 680.0) < 0.5
    x, y, depth = result.target_offset_mm
    assert math.dist((x, y), scene.pipe.centre_mm) < 0.5 and abs(depth - 250.0) < 0.3
    assert result.rms_px < 0.5
    # Standard deviations from the Jacobian: positive, and of the size of the errors.
    sd = np.array([result.std[k] for k in ("camera_pitch_deg", "camera_yaw_deg",
                                           "camera_roll_deg", "laser_pitch_deg", "laser_roll_deg")])
    assert np.all(sd > 0) and np.all(sd < 0.05)
    assert np.all(err < 10 * sd + 0.01)


def test_joint_refinement_beats_the_one_dimensional_start(cam640):
    # The authors' method, one 1-D search per parameter in turn, leaves each angle's error in
    # the next condition; the joint fit of every feature does not.
    for rig in RIGS:
        scene = scene_of(rig)
        result = calibrate(render_target(cam640, scene, seed=5), cam640)
        joint = angle_errors(result.geometry, scene).max()
        start = angle_errors(result.start, scene).max()
        assert joint < start, (joint, start)
        true_xy = np.array([scene.pipe.centre_mm[0], -scene.pipe.centre_mm[1]])  # rig frame
        joint_xy = np.linalg.norm(result.parameters[3:5] - true_xy)
        start_xy = np.linalg.norm(result.start_parameters[3:5] - true_xy)
        assert joint_xy < 0.5 * start_xy, (joint_xy, start_xy)


def test_a_missing_marker_is_tolerated(cam640):
    scene = scene_of(RIGS[0])
    image = render_target(cam640, scene, seed=3)
    full = calibrate(image, cam640)
    f = extract_features(image, cam640)
    r, c = np.round(f.marker_rc[0]).astype(int)
    image[r - 6:r + 7, c - 6:c + 7] = image[r - 6:r + 7, c - 20:c - 7]  # paint it out
    result = calibrate(image, cam640)
    assert result.n_features["markers"] == full.n_features["markers"] - 1
    assert angle_errors(result.geometry, scene).max() < 0.08


def test_no_target_no_laser_and_bad_images_fail_with_their_reason(cam640):
    scene = scene_of(RIGS[0])
    with pytest.raises(CalibrationError, match="calibration target not found"):
        calibrate(render_frame(cam640, scene), cam640)
    dark = render_target(cam640, scene, options=RenderOptions(laser_on=False))
    with pytest.raises(CalibrationError, match="laser trace not found"):
        calibrate(dark, cam640)
    with pytest.raises(CalibrationError, match="does not match the camera"):
        calibrate(np.zeros((100, 100, 3), np.uint8), cam640)
    with pytest.raises(CalibrationError, match="target not found"):
        calibrate(np.zeros((640, 640, 3), np.uint8), cam640)


@pytest.mark.parametrize("wrong", [dict(band_mm=60.0), dict(width_mm=500.0)])
def test_wrong_target_dimensions_are_refused(cam640, wrong):
    image = render_target(cam640, scene_of(RIGS[0]), seed=1)
    with pytest.raises(CalibrationError, match="does not fit|consistent|markers"):
        calibrate(image, cam640, CalibrationTarget(**wrong))


def test_calibration_file_round_trip_and_bad_files(cam640, tmp_path):
    scene = scene_of(RIGS[1])
    result = calibrate(render_target(cam640, scene, seed=2), cam640)
    path = tmp_path / "calib.json"
    result.save(path)
    g = load_calibration(path)
    assert g == result.geometry
    data = json.loads(path.read_text())
    assert set(data["std"]) >= {"camera_pitch_deg", "laser_distance_mm"}
    bad = tmp_path / "bad.json"
    bad.write_text('{"laser": {}}')
    with pytest.raises(ValueError, match="not a pipealign calibration file"):
        load_calibration(bad)
    with pytest.raises(ValueError, match="calibration"):
        load_env_config({"calibration": str(tmp_path / "missing.json")})


def test_cli_calibrate_then_measure(cam640, tmp_path, capsys):
    scene = scene_of(RIGS[0])
    save_image(tmp_path / "target.png", render_target(cam640, scene, seed=4))
    save_image(tmp_path / "pipe.png", render_frame(cam640, scene, seed=4))
    out = tmp_path / "calib.json"
    assert main(["calibrate", str(tmp_path / "target.png"), "--out", str(out)]) == 0
    assert out.is_file()
    capsys.readouterr()
    assert main(["measure", str(tmp_path / "pipe.png"), "--calibration", str(out), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert math.dist(m["centre_mm"], scene.true_centre_mm()) < 0.6
    assert abs(m["diameter_mm"] - 1220.0) < 1.0
    assert main(["calibrate", str(tmp_path / "pipe.png"), "--out", str(out)]) == 2
    assert "calibration target not found" in capsys.readouterr().err


def test_snapshot_calibration_in_the_env_measures_against_the_true_axis():
    mis = Misalignment(camera_rotation_deg=(2.0, -1.5, 1.0), laser_pitch_deg=3.0,
                       laser_roll_deg=-2.0)
    sc = Scenario(id="m", initial_offset_mm=(40.0, -30.0), faults=(mis,))
    out = {}
    for mode in (None, "snapshot"):
        env = PipeAlignEnv(resolution=640, sensing="image", calibration=mode)
        obs, info = env.reset(options={"scenario": sc})
        out[mode] = math.dist(obs["centre_mm"], info["true_centre_mm"])
        if mode == "snapshot":
            assert env.rig_model().geometry != env.ideal
            assert angle_errors(env.rig_model().geometry, env.world.truth).max() < 0.08
    assert out[None] > 10.0 and out["snapshot"] < 0.6, out


def test_table1_regenerates_its_committed_first_trial():
    from pipealign.benchmarks.jobs import table1

    path = ROOT / "results" / "calibration" / "table1.csv"
    rows = list(csv.DictReader(path.open()))
    first = rows[0]
    row = table1.trial(0, seed=1, resolution=1920, max_angle_deg=float(first["max_angle_deg"]))
    # Cell for cell as the csv writes them: the ideal world is what it was before the lens
    # refinement and the built target arrived.
    # Within benchmarks/analysis/tolerances.py's calibration tolerances: the least squares reach the same
    # optimum along a path that depends on the BLAS kernel.
    from pipealign.benchmarks.analysis.tolerances import compare_calibration, format_deviations

    row = {"max_angle_deg": float(first["max_angle_deg"]), **row}
    got = {k: (f"{v:.6g}" if isinstance(v, float) else str(v)) for k, v in row.items()}
    deviations = compare_calibration(got, first, "table1.csv[0]")
    assert got.keys() == first.keys() and all(d.ok for d in deviations), format_deviations(deviations)
    doc = json.loads((ROOT / "results" / "calibration" / "table1.json").read_text())
    assert doc["provenance"]["git_commit"] and doc["provenance"]["git_dirty"] is False
    summary = doc["tables"][0]
    assert summary["cal_diameter_error_mm"]["median"] <= 0.5
    assert summary["uncal_diameter_error_mm"]["median"] > 10 * summary["cal_diameter_error_mm"]["median"]


def test_cli_calibrates_a_user_image_with_a_calib_results_camera(cam640, tmp_path, capsys):
    cam_file = tmp_path / "calib_results.txt"
    cam640.to_calib_results(cam_file)
    scene = scene_of(RIGS[1])
    image = render_target(cam640, scene, seed=6)
    save_image(tmp_path / "target.png", image)
    save_image(tmp_path / "target.jpg", image)  # lossy, as photos are
    out = tmp_path / "calib.json"
    # The file's camera reaches 247 degrees (the polynomial's own limit): the scan must stop
    # short of the lens's rim.
    assert main(["calibrate", str(tmp_path / "target.png"), "--camera", str(cam_file),
                 "--out", str(out)]) == 0
    assert "laser plane: pitch" in capsys.readouterr().out
    assert angle_errors(load_calibration(out), scene).max() < 0.05
    # JPEG's chroma subsampling smears the red trace: still calibrated, less precisely.
    assert main(["calibrate", str(tmp_path / "target.jpg"), "--camera", str(cam_file),
                 "--out", str(out)]) == 0
    assert angle_errors(load_calibration(out), scene).max() < 0.5


def test_cli_table1_writes_its_table(tmp_path, capsys):
    out = tmp_path / "cal"
    assert main(["table1", "--trials", "1", "--resolution", "640", "--max-angle", "3",
                 "--out", str(out)]) == 0
    text = (out / "table1.md").read_text()
    assert "Rotations up to 3 degrees" in text and "diameter error, calibrated" in text
    rows = list(csv.DictReader((out / "table1.csv").open()))
    assert len(rows) == 1 and rows[0]["ok"] == "True"
    assert float(rows[0]["cal_diameter_error_mm"]) < 1.0
    assert (out / "fig5.png").stat().st_size > 10_000
    assert main(["table1", "--trials", "0"]) == 2
    assert main(["table1", "--max-angle", "nan"]) == 2
    assert "--max-angle must lie in (0, 15]" in capsys.readouterr().err


def test_snapshot_calibration_scales_the_target_to_the_pipe():
    mis = Misalignment(camera_rotation_deg=(1.5, -2.0, 0.5), laser_pitch_deg=-2.0)
    sc = Scenario(id="m", initial_offset_mm=(20.0, 10.0), faults=(mis,))
    env = PipeAlignEnv(resolution=640, sensing="fast", calibration="snapshot",
                       pipe_diameter_mm=600.0, laser_distance_mm=400.0)
    obs, info = env.reset(options={"scenario": sc})
    assert angle_errors(env.rig_model().geometry, env.world.truth).max() < 0.1
    assert math.dist(obs["centre_mm"], info["true_centre_mm"]) < 0.5
