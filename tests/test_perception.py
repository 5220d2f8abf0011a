import math

import numpy as np
import pytest

from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.geometry import LaserPlane
from pipealign.envs.sensing.imageio import load_image
from pipealign.envs.sensing.perception import PerceptionOptions, RingSensor, find_fisheye_disc, measure
from pipealign.envs.world.render import RenderOptions, render_frame
from pipealign.envs.world.scene import Pipe, Scene


def measured(camera, scene, options=None, render=None, seed=0):
    m, _ = measure(render_frame(camera, scene, render, seed=seed), camera, scene.geometry,
                   options)
    return m


@pytest.mark.parametrize("offset", [(0, 0), (-300, -250), (200, -150), (0, 340), (-330, 90)])
def test_known_offsets_at_640(camera640, offset):
    scene = Scene(pipe=Pipe(centre_mm=offset))
    m = measured(camera640, scene)
    assert m.valid, m.reason
    assert math.dist(m.centre_mm, scene.true_centre_mm()) < 0.5
    assert m.diameter_mm == pytest.approx(1220, abs=0.8)


def test_known_offset_at_1920(seed_camera):
    scene = Scene(pipe=Pipe(centre_mm=(-250, 180)))
    m = measured(seed_camera, scene)
    assert m.valid
    assert math.dist(m.centre_mm, scene.true_centre_mm()) < 0.2
    assert m.diameter_mm == pytest.approx(1220, abs=0.3)
    assert m.n_points > 600


def test_tilted_pipe_and_rotated_rig(camera640):
    scene = Scene(pipe=Pipe(centre_mm=(80, -60), tilt_deg=(1.5, -2.0)),
                  laser=LaserPlane(pitch_deg=1.0, roll_deg=0.5), camera_rotation_deg=(2.0, -1.0, 30.0))
    m = measured(camera640, scene)
    assert m.valid
    assert math.dist(m.centre_mm, scene.true_centre_mm()) < 0.6
    # The section of a tilted cylinder is an ellipse; its mean diameter is a little larger.
    assert 1220 <= m.diameter_mm < 1222


def test_uncalibrated_geometry_is_wrong_calibrated_is_right(camera640):
    """The camera rotated against the rig: measuring with the nominal geometry misplaces the pipe."""
    scene = Scene(pipe=Pipe(centre_mm=(0, 0)), camera_rotation_deg=(3.0, -2.0, 0.0))
    image = render_frame(camera640, scene)
    right, _ = measure(image, camera640, scene.geometry)
    wrong, _ = measure(image, camera640)
    assert math.dist(right.centre_mm, (0, 0)) < 0.5
    assert math.dist(wrong.centre_mm, (0, 0)) > 20


def test_partial_ring_behind_a_roller(camera640):
    scene = Scene(pipe=Pipe(centre_mm=(150, 100)), occluded_arcs_deg=((200.0, 340.0),))
    m = measured(camera640, scene)
    assert m.valid
    assert math.dist(m.centre_mm, scene.true_centre_mm()) < 1.0
    assert m.diameter_mm == pytest.approx(1220, abs=1.5)
    # No inlier lies on the hidden arc.
    az = np.degrees(np.arctan2(m.points_mm[:, 1] - m.centre_mm[1], m.points_mm[:, 0] - m.centre_mm[0]))
    assert not np.any(((az % 360) > 205) & ((az % 360) < 335))


def test_a_too_short_arc_is_invalid(camera640):
    scene = Scene(occluded_arcs_deg=((60.0, 20.0),))  # only 40 degrees left
    m = measured(camera640, scene)
    assert not m.valid and ("arc" in m.reason or "found" in m.reason or "circle" in m.reason)


def test_distractors_are_rejected(camera640):
    scene = Scene(pipe=Pipe(centre_mm=(-120, 60)))
    render = RenderOptions(glare_spots=6, reflection_ring=0.2, far_object=True)
    m = measured(camera640, scene, render=render, seed=4)
    assert m.valid
    assert math.dist(m.centre_mm, scene.true_centre_mm()) < 0.5


def test_other_laser_colour(camera640):
    scene = Scene(pipe=Pipe(centre_mm=(40, 40)))
    m = measured(camera640, scene, PerceptionOptions(laser_channel=1),
                 RenderOptions(laser_colour=(0.0, 1.0, 0.0)))
    assert m.valid and math.dist(m.centre_mm, (40, 40)) < 0.5
    # A red-laser pipeline sees nothing in the green frame.
    assert not measured(camera640, scene, render=RenderOptions(laser_colour=(0.0, 1.0, 0.0))).valid


@pytest.mark.parametrize("fov", [180, 210, 240])
def test_wide_lenses(fov):
    cam = OcamCamera.equidistant(fov, 720)
    scene = Scene(pipe=Pipe(centre_mm=(100, -200)), laser=LaserPlane(distance_mm=250))
    m = measured(cam, scene)
    # The ring lies 57-73 degrees off axis here, seen at grazing incidence on a 720 px sensor:
    # the line's image profile is asymmetric and a centroid is biased by up to ~1 mm.
    assert m.valid and math.dist(m.centre_mm, scene.true_centre_mm()) < 1.5


def test_ring_features_for_ibvs(camera640):
    m = measured(camera640, Scene())
    assert m.theta.shape == m.phi.shape == (m.n_points,)
    assert np.degrees(m.theta).mean() == pytest.approx(42.487, abs=0.01)
    assert np.abs(np.degrees(m.theta) - 42.487).max() < 0.15
    assert np.ptp(m.phi) > 6.0  # all round


@pytest.mark.parametrize("image, reason", [
    (np.zeros((640, 640, 3), np.uint8), "not found"),
    (np.zeros((480, 640, 3), np.uint8), "does not match"),
    (np.zeros((640, 640), np.uint8), r"\(H, W, 3\)"),
    (np.zeros((640, 640, 3), np.float32), "uint8"),
    ("frame.png", "not an image"),
])
def test_bad_frames_are_invalid_with_a_reason(camera640, image, reason):
    m, track = measure(image, camera640)
    assert not m.valid and track is None
    assert pytest.importorskip("re").search(reason, m.reason), m.reason


def test_laser_off_is_invalid(camera640):
    m = measured(camera640, Scene(), render=RenderOptions(laser_on=False))
    assert not m.valid and "not found" in m.reason


def test_expected_diameter_check(camera640):
    m = measured(camera640, Scene(), PerceptionOptions(expected_diameter_mm=1000))
    assert not m.valid and "expected" in m.reason


def test_tracking_follows_a_moving_pipe_and_recovers(camera640):
    sensor = RingSensor(camera640)
    for k in range(8):
        scene = Scene(pipe=Pipe(centre_mm=(-100 + 3 * k, 50 - 2 * k)))
        frame = render_frame(camera640, scene, seed=k)
        tracked = sensor.measure(frame)
        fresh, _ = measure(frame, camera640)
        assert tracked.valid
        assert math.dist(tracked.centre_mm, fresh.centre_mm) < 0.05
    assert not sensor.measure(np.zeros_like(frame)).valid  # a dropped frame loses the track
    far = Scene(pipe=Pipe(centre_mm=(250, 250)))  # a jump far out of the tracking band
    m = sensor.measure(render_frame(camera640, far))
    assert m.valid and math.dist(m.centre_mm, (250, 250)) < 0.5


def test_render_is_deterministic(camera640):
    scene = Scene(pipe=Pipe(centre_mm=(10, 20)))
    opts = RenderOptions(glare_spots=3)
    a = render_frame(camera640, scene, opts, seed=7)
    b = render_frame(camera640, scene, opts, seed=7)
    c = render_frame(camera640, scene, opts, seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.dtype == np.uint8 and a.shape == (640, 640, 3)
    assert (a[~camera640.field_mask()] == 0).all()  # black outside the disc


def test_the_seed_snapshot(seed_figures):
    """The seed's real Unity frame: a valid ring, the orange object rejected, centre near (0, 0)."""
    image = load_image(seed_figures / "seed_fig2_fisheye_snapshot.png")
    centre, radius = find_fisheye_disc(image)
    assert radius == pytest.approx(371, abs=4)
    cam = OcamCamera.seed_for_disc(centre, radius, image.shape[1], image.shape[0])
    m, _ = measure(image, cam)
    assert m.valid, m.reason
    assert math.hypot(*m.centre_mm) < 20
    assert m.residual_rms_mm < 0.01 * m.diameter_mm / 2
    assert m.n_points > 200
    # The ring is at ~0.58 of the disc's radius, not where the nominal geometry would put it.
    ring_r = np.hypot(*(m.ring_rc - np.asarray(centre)).T) / radius
    assert np.median(ring_r) == pytest.approx(0.58, abs=0.03)
    # No inlier on the orange object near the centre.
    assert ring_r.min() > 0.5


def test_find_fisheye_disc_rejects_a_black_image():
    with pytest.raises(ValueError, match="no fisheye disc"):
        find_fisheye_disc(np.zeros((100, 100, 3), np.uint8))
