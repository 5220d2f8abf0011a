"""The compiled kernels agree with the numpy reference code they replace."""

import math

import numpy as np
import pytest

from pipealign.envs.sensing.geometry import LaserPlane
from pipealign.envs.sensing.perception import PerceptionOptions, laser_score, line_peaks, polar_samples
from pipealign.envs.sensing.radial_scan import scan_band
from pipealign.envs.world import band_bytes, raster, render
from pipealign.envs.world.render import FrameRenderer, RenderOptions, _laser_light, kernel_inputs
from pipealign.envs.world.scene import Pipe, Scene

SCENES = [
    Scene(pipe=Pipe(centre_mm=(-120.0, 80.0))),
    Scene(pipe=Pipe(centre_mm=(40.0, -10.0), ovality=0.02, tilt_deg=(1.0, -0.5)),
          laser=LaserPlane(666.0, 1.5, -1.0), camera_rotation_deg=(0.5, -0.8, 2.0)),
    Scene(pipe=Pipe(centre_mm=(10.0, 30.0)), occluded_arcs_deg=((30.0, 75.0), (300.0, 20.0))),
]


def _sheet(camera, scene, options, sigma):
    """proj, params and lens of ``raster.laser_irradiance`` for ``scene`` and a sheet ``sigma``."""
    k = kernel_inputs(camera, scene, options)
    centre = np.asarray(scene.pipe.centre_mm, float)
    return k["proj"], raster.sheet_params(k["params"], k["scene"], centre, sigma), k["lens"]


@pytest.mark.parametrize("scene", SCENES)
def test_kernel_irradiance_matches_the_reference(camera640, scene):
    opts = RenderOptions(reflection_ring=0.3)
    rng = np.random.default_rng(1)
    rc = np.column_stack([rng.uniform(0, 640, 5000), rng.uniform(0, 640, 5000)])
    sigma = 3.1
    proj, params, lens = _sheet(camera640, scene, opts, sigma)
    arcs = np.array([(s, (e - s) % 360.0) for s, e in scene.occluded_arcs_deg], float).reshape(-1, 2)
    got = raster.laser_irradiance(rc[:, 0].copy(), rc[:, 1].copy(), lens,
                                  camera640.ss_array, proj, params, arcs, np.zeros(5))
    rays = camera640.cam2world(rc)
    inside = np.isfinite(rays[:, 0])
    want = _laser_light(scene, opts, rays[inside][:, None, :].astype(np.float32), sigma)
    assert np.all(np.isnan(got[~inside]))
    assert np.max(np.abs(got[inside] - want)) < 2e-4  # float32 reference, table exp
    assert want.max() > 0.9  # the sample does cross the ring


@pytest.mark.parametrize("scene", SCENES[:2])
def test_band_holds_all_the_light(camera640, scene):
    renderer = FrameRenderer(camera640)
    renderer.render(scene, RenderOptions(noise_sigma=0.0), seed=0)
    inside = np.zeros((640, 640), bool)
    for r, c0, c1 in renderer._spans:
        inside[r, c0:c1] = True
    rr, cc = np.nonzero(~inside & camera640.field_mask())
    rays = camera640.cam2world(np.column_stack([rr, cc]))
    light = _laser_light(scene, RenderOptions(), rays[:, None, :].astype(np.float32), 2.5)
    assert light.max() < 0.01  # outside the band the line is below 1 % of its peak
    assert inside.sum() < 0.05 * inside.size


def test_field_edge_is_black_in_the_band(camera640):
    frame = np.full((640, 640, 3), 7, np.uint8)
    spans = np.array([[40, 0, 640]], np.int32)  # a row across the whole image
    proj, params, lens = _sheet(camera640, SCENES[0], RenderOptions(), 3.0)
    raster.paint_spans(frame, np.full_like(frame, 50), spans, lens,
                       camera640.ss_array, 1, proj, params[None, :], np.zeros((0, 2)), np.ones(3),
                       np.zeros(16, np.float32), 0, 0.0, render._PLAIN_LOOK)
    outside = ~camera640.field_mask()[40]
    assert outside.any() and np.all(frame[40][outside] == 0)
    assert np.all(frame[40][~outside] >= 50)
    assert np.all(frame[39] == 7)  # nothing outside the spans is touched


def test_band_spans_cover_an_annulus():
    centre = np.array([100.0, 100.0])
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = centre + 50.0 * np.column_stack([-np.sin(t), np.cos(t)])
    spans = raster.band_spans(ring, np.full(400, 5.0), centre, 200, 200)
    mask = np.zeros((200, 200), bool)
    for r, c0, c1 in spans:
        mask[r, c0:c1] = True
    rr, cc = np.mgrid[:200, :200]
    rho = np.hypot(rr - 100.0, cc - 100.0)
    assert np.all(mask[(rho > 45.3) & (rho < 54.7)])
    assert not np.any(mask[(rho < 44.7) | (rho > 55.3)])


def test_scan_band_matches_the_numpy_scan(camera640):
    from pipealign.envs.sensing.perception import _sin_cos
    renderer = FrameRenderer(camera640)
    frame = renderer.render(Scene(pipe=Pipe(centre_mm=(-30.0, 20.0))), RenderOptions(), seed=3)
    opts = PerceptionOptions()
    n = 240
    ring = renderer._spans  # any band near the ring will do: take the spans' mean radius
    rho = np.hypot(ring[:, 0] - camera640.centre[0], (ring[:, 1] + ring[:, 2]) / 2 - camera640.centre[1])
    band = np.full(n, float(np.median(rho)))
    offsets = np.arange(-30, 30.5, 0.5)
    sin, cos = _sin_cos(n)
    got = scan_band(frame, np.asarray(camera640.centre, float), sin, cos, band, offsets, 0,
                    float(opts.min_contrast), 6, 3)
    radii = band[:, None] + offsets[None, :]
    score = laser_score(polar_samples(frame, camera640.centre, n, radii), 0)
    want, _ = line_peaks(score, opts.min_contrast, 6, ends=3)
    both = np.isfinite(got) & np.isfinite(want)
    assert both.mean() > 0.9
    # OpenCV's remap rounds samples to uint8 and positions to 1/32 px: within a tenth of a sample.
    assert np.max(np.abs(got[both] - want[both])) < 0.1
    assert not math.isnan(np.median(got))


@pytest.mark.parametrize("faults", [(), ({"kind": "occlusion", "arc_deg": [200.0, 290.0]},),
                                    ({"kind": "misalignment", "camera_rotation_deg": [0.8, -0.5, 1.0],
                                      "laser_pitch_deg": 1.5},)])
def test_fast_sensing_kernel_matches_the_reference_pipeline(faults):
    from pipealign.envs.pipe_align_env import PipeAlignEnv
    from pipealign.envs.sensing.perception import RingPixels, measure_ring, ring_harmonics
    from pipealign.envs.world.fast_sensor import FAST_POINTS, project_ring
    from pipealign.envs.world.scenario import Scenario

    env = PipeAlignEnv(resolution=640, sensing="fast")
    sc = Scenario.model_validate({"id": "k", "initial_offset_mm": [-140.0, 95.0], "faults": list(faults)})
    env.reset(options={"scenario": sc})
    scene = env.state.scene()
    sensing = env.sensing
    got = sensing.project_and_fit(env.state, np.random.default_rng(5).standard_normal(FAST_POINTS))
    rc, index, rho = project_ring(env.camera, scene, FAST_POINTS, np.random.default_rng(5),
                                  sensing.noise_px)
    want, _ = measure_ring(RingPixels(rc, index, rho), env.camera, env.nominal, sensing.options_fit,
                           robust=False)
    assert got.valid == want.valid and got.n_points == want.n_points
    assert np.allclose(got.centre_mm, want.centre_mm, atol=1e-9)
    assert got.diameter_mm == pytest.approx(want.diameter_mm, abs=1e-9)
    assert got.residual_rms_mm == pytest.approx(want.residual_rms_mm, abs=1e-9)
    assert np.allclose(got.features, ring_harmonics(want.theta, want.phi), atol=1e-12)
    assert np.allclose(np.sort(got.ring_rc, axis=0), np.sort(want.ring_rc, axis=0), atol=1e-9)


@pytest.mark.parametrize("scene", SCENES)
def test_tracking_kernel_matches_the_reference_pipeline(camera640, scene):
    """``track_ring`` (one compiled call) measures as extract_ring + measure_ring with a track."""
    from pipealign.envs.sensing.geometry import SensorGeometry
    from pipealign.envs.sensing.perception import (
        _measure_tracked,
        extract_ring,
        measure,
        measure_ring,
        ring_harmonics,
    )

    geometry, opts = SensorGeometry(scene.laser, scene.camera_rotation_deg), PerceptionOptions()
    renderer = FrameRenderer(camera640)
    first = renderer.render(scene, RenderOptions(), seed=1).copy()
    _, track = measure(first, camera640, geometry, opts)
    moved = Scene(pipe=Pipe(scene.pipe.diameter_mm, (scene.pipe.centre_mm[0] + 1.5,
                                                     scene.pipe.centre_mm[1] - 1.0),
                            scene.pipe.tilt_deg, scene.pipe.ovality),
                  laser=scene.laser, camera_rotation_deg=scene.camera_rotation_deg,
                  occluded_arcs_deg=scene.occluded_arcs_deg)
    frame = renderer.render(moved, RenderOptions(), seed=2)
    got, got_track = _measure_tracked(frame, camera640, geometry, opts, track)
    want, want_track = measure_ring(extract_ring(frame, camera640, opts, track.band), camera640,
                                    geometry, opts, track)
    assert got.valid and want.valid and got.n_points == want.n_points
    assert np.allclose(got.centre_mm, want.centre_mm, atol=1e-9)
    assert got.diameter_mm == pytest.approx(want.diameter_mm, abs=1e-9)
    assert got.residual_rms_mm == pytest.approx(want.residual_rms_mm, abs=1e-9)
    assert np.allclose(got.ring_rc, want.ring_rc, atol=1e-9)
    assert np.allclose(got.features, ring_harmonics(want.theta, want.phi), atol=1e-12)
    assert np.allclose(got_track.band, want_track.band, atol=1e-9)
    assert got_track.n_points == want_track.n_points == got.n_points
    assert np.hypot(*(np.asarray(got.centre_mm) - moved.true_centre_mm())) < 1.0  # tilt, ovality


def test_tracking_does_not_fit_the_crossings_of_a_jumped_ring(seed_camera):
    """After a disturbance step the old band meets the new ring only where the two cross; the
    tracker must give up on that frame (and the sensor search afresh), not fit the crossings."""
    from pipealign.envs.sensing.perception import RingSensor, measure

    sensor = RingSensor(seed_camera)
    renderer = FrameRenderer(seed_camera)
    for seed in range(4):
        sensor.reset()
        sensor.measure(renderer.render(Scene(pipe=Pipe(centre_mm=(0.003, -0.01))),
                                       RenderOptions(), seed).copy())
        jumped = Scene(pipe=Pipe(centre_mm=(199.99, -150.01)))
        frame = renderer.render(jumped, RenderOptions(), seed + 100)
        tracked, _ = measure(frame, seed_camera, sensor.geometry, sensor.options, sensor._track)
        assert not tracked.valid
        m = sensor.measure(frame)  # falls back to the full search
        assert m.valid and np.hypot(m.centre_mm[0] - 199.99, m.centre_mm[1] + 150.01) < 0.5


def test_periodic_interpolation_matches_numpy():
    from pipealign.envs.sensing.radial_scan import _periodic_interp

    rng = np.random.default_rng(4)
    for n, k in ((240, 200), (720, 30), (64, 3)):
        alpha = np.linspace(0, 2 * np.pi, n, endpoint=False)
        idx = np.sort(rng.choice(n, k, replace=False))
        y = rng.normal(300.0, 5.0, k)
        want = np.interp(alpha, alpha[idx], y, period=2 * np.pi)
        assert np.allclose(_periodic_interp(n, alpha[idx], y), want, atol=1e-9)


def test_compose_frame_matches_numpy(camera640):
    from pipealign.envs.world.noise import noise_window_int

    rng = np.random.default_rng(2)
    clean = rng.integers(0, 256, (640, 640, 3)).astype(np.uint8)
    noise, dr, dc, sign = noise_window_int(640, 640, 9.0, np.random.default_rng(3))
    frame = np.empty_like(clean)
    raster.compose_frame(clean, noise, dr, dc, sign, camera640.field_columns(), frame)
    want = np.clip(clean.astype(int) + sign * noise[dr:dr + 640, dc:dc + 640].astype(int), 0, 255)
    want[~camera640.field_mask()] = 0
    assert np.array_equal(frame, want.astype(np.uint8))


def test_a_band_is_put_back_exactly(camera640):
    """After a frame's band is painted and the next frame paints none (laser off), the frame
    is the redraw's frame again, pixel for pixel."""
    renderer = FrameRenderer(camera640)
    scene = Scene(pipe=Pipe(centre_mm=(5.0, -3.0)))
    renderer.render(scene, RenderOptions(laser_on=False), seed=0)
    bare = renderer._frame.copy()
    lit = renderer.render(scene, RenderOptions(), seed=1).copy()
    assert np.any(lit != bare)
    again = renderer.render(scene, RenderOptions(laser_on=False), seed=2)
    assert np.array_equal(again, bare)


@pytest.mark.parametrize("sub, key, gain", [(1, 5, 2.5), (2, 1023 * 16, 2.5), (1, 0, 0.0)])
def test_plain_band_pixels_are_the_formula(sub, key, gain):
    """The plain line's vectorised pixel passes write, byte for byte, background + light x
    colour + gain x the bank read in order from ``key`` (here wrapping round its end), rounded
    and saturated, and return the pixels they overwrote; a pixel outside the field hands the
    band back to the general loop untouched."""
    rng = np.random.default_rng(7)
    clean = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    frame = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    spans = np.array([[3, 4, 19], [3, 30, 31], [17, 0, 50], [39, 45, 50]], np.int32)
    rows = np.concatenate([np.full(e - f, r) for r, f, e in spans])
    cols = np.concatenate([np.arange(f, e) for _, f, e in spans])
    light = rng.uniform(0.0, 1.2, len(rows) * sub)
    noise = rng.standard_normal(1 << 14).astype(np.float32)
    colour = (300.0, 40.0, 9.0)
    saved = np.empty((len(rows), 3), np.uint8)
    before = frame.copy()
    assert band_bytes.paint_plain_band(frame, clean, spans, light, sub, *colour, noise, key, gain, saved)
    total = np.zeros(len(rows))
    for k in range(sub):
        total = total + light[k::sub]
    total = total / sub
    at = (key + 3 * np.arange(len(rows))[:, None] + np.arange(3)) & (noise.size - 1)
    v = np.abs((clean[rows, cols] + total[:, None] * np.array(colour)) + gain * noise[at]) + 0.5
    want = np.where(v >= 255.0, 255, np.floor(v)).astype(np.uint8)
    assert np.array_equal(frame[rows, cols], want)
    assert np.array_equal(saved, before[rows, cols])
    untouched = np.ones(frame.shape[:2], bool)
    untouched[rows, cols] = False
    assert np.array_equal(frame[untouched], before[untouched])
    light[5 * sub] = np.nan  # outside the lens's field
    again = frame.copy()
    assert not band_bytes.paint_plain_band(again, clean, spans, light, sub, *colour, noise, key, gain, saved)
    assert np.array_equal(again, frame)
    light[5 * sub] = 0.5  # a band that needs the bank more than once round: the general loop's
    assert not band_bytes.paint_plain_band(again, clean, spans, light, sub, *colour, noise[:64],
                                           key, gain, saved)
    assert np.array_equal(again, frame)
