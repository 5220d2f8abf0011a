import math

import numpy as np
import pytest

from pipealign.envs.sensing.geometry import LaserPlane, SensorGeometry, rotation_zyx
from pipealign.envs.world.scene import Pipe, Scene


@pytest.mark.parametrize("pipe, laser", [
    (Pipe(), LaserPlane()),
    (Pipe(centre_mm=(-300, -250), tilt_deg=(2.0, -1.5)), LaserPlane(pitch_deg=1.0, roll_deg=-2.0)),
    (Pipe(centre_mm=(120, 40), ovality=0.02, ovality_angle_deg=30), LaserPlane(distance_mm=900)),
])
def test_ring_lies_on_the_laser_plane_and_the_wall(pipe, laser):
    scene = Scene(pipe=pipe, laser=laser)
    ring = scene.ring(720)
    np.testing.assert_allclose(ring @ laser.normal, laser.origin @ laser.normal, atol=1e-9)
    c, axis, e1, e2 = pipe.frame(laser.distance_mm)
    a, b = pipe.semi_axes
    rel = ring - c
    np.testing.assert_allclose(((rel @ e1) / a) ** 2 + ((rel @ e2) / b) ** 2, 1.0, atol=1e-12)


def test_true_centre_is_the_axis_crossing_the_plane():
    scene = Scene(pipe=Pipe(centre_mm=(100, -50)))
    assert scene.true_centre_mm() == pytest.approx((100, -50))
    # Tilted pipe, pitched laser: the centre moves by distance * tan(angle) off the nominal section.
    scene = Scene(pipe=Pipe(centre_mm=(0, 0), tilt_deg=(0, 3.0)), laser=LaserPlane(roll_deg=0))
    assert scene.true_centre_mm() == pytest.approx((0, 0), abs=1e-9)
    ring = scene.ring(3600)
    x, y = ring[:, 0].mean(), -ring[:, 1].mean()
    assert (x, y) == pytest.approx(scene.true_centre_mm(), abs=1e-6)


def test_reported_y_is_up():
    scene = Scene(pipe=Pipe(centre_mm=(0, 200)))
    ring = scene.ring(360)
    assert -ring[:, 1].mean() == pytest.approx(200)  # rig y points down


def test_seed_rotation_order():
    r = rotation_zyx(10, 20, 30)
    rz, ry, rx = rotation_zyx(0, 0, 30), rotation_zyx(0, 20, 0), rotation_zyx(10, 0, 0)
    np.testing.assert_allclose(r, rz @ ry @ rx)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert SensorGeometry(camera_rotation_deg=(0, 0, 0)).cam_to_rig @ np.array([0, 0, -1]) \
        == pytest.approx([0, 0, 1])


def test_occlusion_arcs_wrap_round():
    scene = Scene(occluded_arcs_deg=((350.0, 10.0),))
    hidden = scene.occluded(np.array([355.0, 5.0, 20.0, 340.0]))
    assert hidden.tolist() == [True, True, False, False]


@pytest.mark.parametrize("make, field", [
    (lambda: Pipe(diameter_mm=-5), "pipe.diameter_mm"),
    (lambda: LaserPlane(distance_mm=-666), "laser.distance_mm"),
    (lambda: Pipe(ovality=0.7), "pipe.ovality"),
    (lambda: Scene(pipe=Pipe(centre_mm=(700, 0))), "pipe.centre_mm"),
])
def test_bad_geometry_names_the_field(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


def test_visible_ring_honours_the_field_of_view(seed_camera):
    # A laser plane just in front of the lens puts the ring far off axis but inside 180 degrees.
    pts, visible = Scene(laser=LaserPlane(distance_mm=50)).visible_ring(seed_camera, 360)
    assert visible.all()
    # Rotating the camera 95 degrees sideways puts half the ring behind the lens's field.
    scene = Scene(camera_rotation_deg=(0, 95, 0))
    _, visible = scene.visible_ring(seed_camera, 360)
    assert 0 < visible.sum() < 360
    assert math.isclose(Pipe().radius_mm, 610)
