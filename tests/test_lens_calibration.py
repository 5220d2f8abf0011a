"""Calibration that absorbs what a real rig gets wrong (issue 16, item 3): the lens's centre and
scale refined from one target image, the target built within its tolerances, and Table 1 in
the realistic world."""

import csv
import json
import math

import numpy as np
import pytest

from pipealign.benchmarks.jobs import table1
from pipealign.cli import main
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.sensing.calibration import (
    CalibrationError,
    calibrate,
    calibration_camera,
    load_calibration,
)
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.lens_fit import LensPrior, corrected_camera, corrected_rays
from pipealign.envs.sensing.target_model import CalibrationTarget
from pipealign.envs.world.lens import TruthLens, truth_camera
from pipealign.envs.world.scenario import Misalignment, Scenario
from pipealign.envs.world.target import BuiltTarget, render_target

# A lens well off the assumed one (6 px and 0.8 % at 1920 px, i.e. 2 px at 640), no affine error.
OFF = TruthLens(kind="perturbed", seed=5, centre_px=6.0, affine=0.0, scale=0.008)


@pytest.fixture(scope="module")
def cam640():
    return OcamCamera.seed_default(640)


@pytest.fixture(scope="module")
def off_image(cam640):
    _, scene = table1.trial_scene(3, 1, 5.0)
    return scene, truth_camera(OFF, cam640), render_target(truth_camera(OFF, cam640), scene, seed=4)


def test_corrected_rays_are_the_corrected_cameras(cam640):
    q = np.array([1.5, -0.7, 0.004])
    rc = np.array([[100.0, 300.0], [320.0, 330.0], [500.0, 120.0]])
    assert np.allclose(corrected_rays(rc, cam640, q), corrected_camera(cam640, q).cam2world(rc),
                       atol=1e-12)


def test_the_refined_lens_recovers_a_perturbed_centre_and_scale(cam640, off_image):
    scene, truth, image = off_image
    fixed = calibrate(image, cam640)
    refined = calibrate(image, cam640, refine_lens=True)
    shift = np.subtract(truth.centre, cam640.centre)
    assert np.hypot(*shift) > 1.0  # a real error to recover
    err_px = math.dist(refined.camera.centre, truth.centre)
    assert err_px < 0.3 * np.hypot(*shift), (err_px, shift)
    scale_true = truth.ss[0] / cam640.ss[0]  # a0 scales by (1 + s)
    assert abs(refined.camera.ss[0] / cam640.ss[0] - scale_true) < 1e-3
    assert refined.rms_px < fixed.rms_px
    assert abs(refined.geometry.laser.distance_mm - 666.0) < abs(fixed.geometry.laser.distance_mm - 666.0)
    assert refined.std["lens_centre_row_px"] > 0 and "lens_scale" in refined.std


def test_without_the_switch_nothing_changes(cam640, off_image):
    _, _, image = off_image
    a, b = calibrate(image, cam640), calibrate(image, cam640, refine_lens=False)
    assert a.camera is None and a.lens_correction is None
    assert np.array_equal(a.parameters, b.parameters) and a.to_dict() == b.to_dict()
    assert "camera" not in a.to_dict()


def test_a_lens_the_target_cannot_pin_down_is_refused(cam640, off_image):
    _, _, image = off_image
    # A prior far tighter than what the image can tell: the data add nothing, so it says so.
    with pytest.raises(CalibrationError, match="does not constrain the lens"):
        calibrate(image, cam640, refine_lens=True,
                  lens_prior=LensPrior(centre_sd_px=1e-4, scale_sd=1e-7))
    # Bounds tighter than the lens's real error: the fit runs into them and says so.
    with pytest.raises(CalibrationError, match="ran into its bounds"):
        calibrate(image, cam640, refine_lens=True,
                  lens_prior=LensPrior(centre_bound_px=0.3, scale_bound=1e-4))


def test_the_calibration_file_keeps_the_refined_lens_and_old_files_still_load(cam640, off_image,
                                                                               tmp_path):
    _, _, image = off_image
    refined = calibrate(image, cam640, refine_lens=True)
    path = tmp_path / "cal.json"
    refined.save(path)
    assert calibration_camera(path) == refined.camera
    assert load_calibration(path) == refined.geometry
    old = tmp_path / "old.json"
    calibrate(image, cam640).save(old)  # as every file written before lens refinement
    assert calibration_camera(old) is None and load_calibration(old) is not None
    data = json.loads(path.read_text())
    data["camera"]["ss"] = "x"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="camera"):
        calibration_camera(path)


def test_the_env_measures_with_a_calibrations_refined_lens(cam640, off_image, tmp_path):
    _, _, image = off_image
    path = tmp_path / "cal.json"
    calibrate(image, cam640, refine_lens=True).save(path)
    env = PipeAlignEnv(resolution=640, sensing="fast", calibration=str(path))
    assert env.sensor_camera == calibration_camera(path) and env.rig_model().camera == env.sensor_camera
    assert env.camera == cam640  # the world renders through its own lens, not this one


def test_snapshot_lens_calibration_absorbs_the_truth_lens():
    mis = Misalignment(camera_rotation_deg=(2.0, -1.5, 1.0), laser_pitch_deg=3.0,
                       laser_roll_deg=-2.0)
    out = {}
    for mode in ("snapshot", "snapshot-lens"):
        sc = Scenario(id="m", initial_offset_mm=(40.0, -30.0), faults=(mis,), truth_lens=OFF)
        env = PipeAlignEnv(resolution=640, sensing="image", calibration=mode)
        obs, info = env.reset(options={"scenario": sc})
        out[mode] = math.dist(obs["centre_mm"], info["true_centre_mm"])
        if mode == "snapshot-lens":
            assert env.rig_model().camera != env.camera
            assert math.dist(env.rig_model().camera.centre, env.world.camera.centre) < 1.0
    assert out["snapshot-lens"] < 0.5 < out["snapshot"], out


def test_the_built_target_is_drawn_from_its_seed_within_its_tolerances():
    drawing = CalibrationTarget(width_tolerance_mm=1.0, band_tolerance_mm=0.5)
    a = BuiltTarget.draw(drawing, np.random.SeedSequence([1, 0, 2]))
    assert a == BuiltTarget.draw(drawing, np.random.SeedSequence([1, 0, 2]))
    assert a != BuiltTarget.draw(drawing, np.random.SeedSequence([1, 1, 2]))
    assert max(np.abs(a.width_error_mm)) <= 1.0 and max(np.abs(a.band_error_mm)) <= 0.5
    assert BuiltTarget.draw(CalibrationTarget(), 3) == BuiltTarget(CalibrationTarget())
    cam = OcamCamera.seed_default(640)
    l1, t1, _, d1 = table1.trial_world(2, 1, "realistic", cam)
    l2, t2, _, d2 = table1.trial_world(2, 1, "realistic", cam)
    assert l1 == l2 and t1 == t2 and d1 == d2 and l1 != cam
    assert table1.trial_world(2, 1, "ideal", cam)[0] is cam


@pytest.mark.parametrize("make, field", [
    (lambda: LensPrior(centre_sd_px=-1.0), "lens_prior.centre_sd_px"),
    (lambda: LensPrior(scale_bound=0.7), "lens_prior.scale_bound"),
    (lambda: CalibrationTarget(width_tolerance_mm=-1.0), "target.width_tolerance_mm"),
    (lambda: CalibrationTarget(band_tolerance_mm=float("nan")), "target.band_tolerance_mm"),
    (lambda: BuiltTarget(width_error_mm=(1.0,)), "target.width_error_mm"),
    (lambda: BuiltTarget(band_error_mm=(0.0, 0.0, 0.0, 90.0)), "band_error_mm"),
    (lambda: table1.world_render_options("real"), "world"),
    (lambda: PipeAlignEnv(resolution=640, sensing="fast", calibration="snapshot-lenses"),
     "calibration"),
])
def test_bad_input_names_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_table1_realistic_on_one_trial(tmp_path, capsys):
    out = tmp_path / "cal"
    assert main(["table1", "--world", "realistic", "--trials", "1", "--resolution", "640",
                 "--max-angle", "3", "--out", str(out)]) == 0
    assert not (out / "table1.md").exists() and not (out / "fig5.png").exists()
    text = (out / "table1_realistic.md").read_text()
    assert "realistic world" in text and "lens as assumed" in text
    rows = list(csv.DictReader((out / "table1_realistic.csv").open()))
    assert len(rows) == 1 and rows[0]["ok"] == "True", rows
    for col in ("true_lens_shift_row_px", "true_lens_scale", "target_width_error_x_mm",
                "target_band_error_my_mm", "est_lens_shift_row_px", "fixed_lens_centre_error_mm"):
        assert col in rows[0], col
    assert float(rows[0]["cal_diameter_error_mm"]) < 2.0
    doc = json.loads((out / "table1_realistic.json").read_text())
    assert doc["provenance"]["command_line"][:2] == ["pipealign", "table1"]
    assert doc["tables"][0]["world"] == "realistic"
    assert main(["table1", "--world", "unreal", "--trials", "1"]) == 2
    assert "--world must be one of ideal, realistic" in capsys.readouterr().err


def test_cli_measure_uses_the_calibrations_refined_lens(cam640, off_image, tmp_path, capsys):
    from pipealign.envs.sensing.imageio import save_image
    from pipealign.envs.world.render import render_frame

    scene, truth, image = off_image
    save_image(tmp_path / "target.png", image)
    assert main(["calibrate", str(tmp_path / "target.png"), "--refine-lens",
                 "--out", str(tmp_path / "cal.json")]) == 0
    assert "lens: centre moved by" in capsys.readouterr().out
    save_image(tmp_path / "frame.png", render_frame(truth, scene, seed=9))
    assert main(["measure", str(tmp_path / "frame.png"), "--calibration",
                 str(tmp_path / "cal.json"), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert math.dist(m["centre_mm"], scene.true_centre_mm()) < 0.5
    assert abs(m["diameter_mm"] - 1220.0) < 1.0
