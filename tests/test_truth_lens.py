"""The world's lens apart from the sensor's (``envs/world/lens.py``): seeded, recorded in the
scenario, used by every renderer and by fast sensing, never by the measurement."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from pipealign.benchmarks.running import runner
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.perception import RingPixels, measure_ring, ring_harmonics
from pipealign.envs.world.fast_sensor import FAST_POINTS, project_ring
from pipealign.envs.world.lens import TruthLens, perturbation, truth_camera
from pipealign.envs.world.scenario import Scenario, ScenarioSet

PERTURBED = TruthLens(kind="perturbed", seed=7)


def test_no_truth_lens_is_the_sensors_own_camera(camera640):
    assert truth_camera(None, camera640) is camera640


def test_a_perturbed_lens_is_seeded_and_within_its_bounds(seed_camera):
    a = truth_camera(PERTURBED, seed_camera)
    b = truth_camera(TruthLens(kind="perturbed", seed=7), seed_camera)
    assert a == b and a != seed_camera
    shift, affine, scale = perturbation(PERTURBED)
    assert np.all(np.abs(shift) <= 2.0) and np.all(np.abs(affine - [1, 0, 0]) <= 2e-4)
    assert abs(scale - 1) <= 0.005
    assert np.allclose(np.subtract(a.centre, seed_camera.centre), shift)
    assert truth_camera(TruthLens(kind="perturbed", seed=8), seed_camera) != a


def test_the_polynomial_scale_moves_every_ray_by_the_same_factor(seed_camera):
    lens = TruthLens(kind="perturbed", seed=3, centre_px=0.0, affine=0.0, scale=0.01)
    cam = truth_camera(lens, seed_camera)
    k = perturbation(lens)[2]
    c = np.asarray(seed_camera.centre)
    pixels = np.array([[959.5, 1500.0], [300.0, 959.6], [1200.0, 1100.0]])
    # The same ray lands k times farther from the centre (the affine map is linear).
    np.testing.assert_allclose(cam.cam2world(c + k * (pixels - c)), seed_camera.cam2world(pixels),
                               atol=1e-12)


def test_named_lenses_and_bad_fields(camera640):
    assert truth_camera(TruthLens(kind="equidistant", fov_deg=180), camera640) == \
        OcamCamera.equidistant(180, 640)
    assert truth_camera(TruthLens(kind="seed"), camera640) == OcamCamera.seed_default(640)
    with pytest.raises(ValidationError, match="fov_deg"):
        TruthLens(kind="seed", fov_deg=200)
    with pytest.raises(ValidationError, match="fov_deg"):
        TruthLens(kind="equidistant")
    with pytest.raises(ValidationError, match="kind"):
        TruthLens(kind="fisheye")


def test_the_lens_is_part_of_the_scenario_and_its_hash():
    plain = Scenario(id="a", initial_offset_mm=(10.0, 5.0))
    lensed = plain.model_copy(update={"truth_lens": PERTURBED})
    assert ScenarioSet(name="s", scenarios=(plain,)).content_hash != \
        ScenarioSet(name="s", scenarios=(lensed,)).content_hash
    assert Scenario.model_validate(lensed.model_dump(mode="json")) == lensed


def test_fast_sensing_projects_through_the_world_lens_and_measures_with_its_own():
    env = PipeAlignEnv(resolution=640, sensing="fast")
    sc = Scenario(id="k", initial_offset_mm=(-140.0, 95.0), truth_lens=PERTURBED)
    env.reset(options={"scenario": sc})
    state, sensing = env.state, env.sensing
    assert state.camera != env.camera
    got = sensing.project_and_fit(state, np.random.default_rng(5).standard_normal(FAST_POINTS))
    rc, index, rho = project_ring(state.camera, state.scene(), FAST_POINTS, np.random.default_rng(5),
                                  sensing.noise_px, sensor_camera=env.camera)
    want, _ = measure_ring(RingPixels(rc, index, rho), env.camera, env.nominal, sensing.options_fit,
                           robust=False)
    assert got.valid == want.valid and got.n_points == want.n_points
    assert np.allclose(got.centre_mm, want.centre_mm, atol=1e-9)
    assert got.diameter_mm == pytest.approx(want.diameter_mm, abs=1e-9)
    assert np.allclose(got.features, ring_harmonics(want.theta, want.phi), atol=1e-12)


@pytest.mark.parametrize("sensing", ["image", "fast"])
def test_an_unknown_lens_biases_the_measurement(sensing):
    env = PipeAlignEnv(resolution=640, sensing=sensing)
    errors = []
    for lens in (None, PERTURBED):
        sc = Scenario(id="b", initial_offset_mm=(60.0, -40.0), noise_scale=0.0, truth_lens=lens)
        obs, info = env.reset(options={"scenario": sc})
        assert obs["valid"][0] == 1
        errors.append(math.dist(obs["centre_mm"], info["true_centre_mm"]))
    assert errors[0] < 0.3 < errors[1] < 20.0  # the 2 px centre error costs millimetres


def test_a_variant_renders_every_scenario_through_its_lens(tmp_path):
    cfg_path = tmp_path / "lens.yaml"
    cfg_path.write_text("""
name: lens
env: {resolution: 320, sensing: fast, horizon_steps: 200}
scenarios: {kind: random, n: 2, master_seed: 4, radius_mm: 100, step_radius_mm: 50}
controllers: [{name: pid_pbvs}]
variants:
  - {label: own-lens}
  - {label: perturbed, truth_lens: {kind: perturbed, seed: 2}}
run: {bootstrap_samples: 200}
""")
    cfg = load_bench_config(cfg_path)
    lenses = {t.variant: t.scenario.truth_lens for t in runner.tasks(cfg)}
    assert lenses == {"own-lens": None, "perturbed": TruthLens(kind="perturbed", seed=2)}
    bad = cfg_path.read_text().replace("kind: perturbed, seed: 2", "kind: wobbly")
    cfg_path.write_text(bad)
    with pytest.raises(ValueError, match=r"variants\.1\.truth_lens\.kind"):
        load_bench_config(cfg_path)
