import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipealign.envs.sensing.camera import OcamCamera

LENSES = {
    "seed": lambda: OcamCamera.seed_default(),
    "seed640": lambda: OcamCamera.seed_default(640),
    "equi180": lambda: OcamCamera.equidistant(180, 960),
    "equi210": lambda: OcamCamera.equidistant(210, 960),
    "equi240": lambda: OcamCamera.equidistant(240, 960),
}


def field_pixels(cam: OcamCamera, n: int = 20000, seed: int = 0) -> np.ndarray:
    """Random pixels inside the field of view (and inside the image)."""
    rng = np.random.default_rng(seed)
    rc = np.column_stack([rng.uniform(0, cam.height - 1, n), rng.uniform(0, cam.width - 1, n)])
    return rc[np.isfinite(cam.cam2world(rc)[:, 0])]


def test_seed_checks_from_the_seed_docs(seed_camera):
    cam = seed_camera
    centre = cam.cam2world(np.array([cam.centre]))
    np.testing.assert_allclose(centre[0], [0, 0, -1], atol=1e-12)
    # 1-based (960.546, 1921.231) maps to (0, 1, 0): the 90-degree ray.
    edge = cam.cam2world(np.array([[960.546 - 1, 1921.231 - 1]]))[0]
    np.testing.assert_allclose(edge, [0, 1, 0], atol=2e-5)
    assert cam.rho_max == pytest.approx(960.59, abs=0.01)
    # Centred 1220 mm pipe, laser 666 mm ahead: ring at 42.487 deg, 453.18 px from the centre.
    angle = math.atan(610 / 666)
    assert math.degrees(angle) == pytest.approx(42.487, abs=1e-3)
    rc = cam.world2cam(np.array([[math.sin(angle), 0, -math.cos(angle)]]))[0]
    assert rc[0] - cam.centre[0] == pytest.approx(453.18, abs=0.05)


@pytest.mark.parametrize("name", LENSES)
def test_round_trip_pixels_over_the_whole_field(name):
    cam = LENSES[name]()
    rc = field_pixels(cam)
    rays = cam.cam2world(rc)
    for method in ("invpol", "exact"):
        back = cam.world2cam(rays, method=method)
        assert np.max(np.abs(back - rc)) < 0.01, method


@pytest.mark.parametrize("name", LENSES)
def test_round_trip_rays_to_a_microradian(name):
    cam = LENSES[name]()
    rng = np.random.default_rng(1)
    off_axis = rng.uniform(0, cam.half_fov, 5000)
    az = rng.uniform(0, 2 * np.pi, 5000)
    rays = np.column_stack([np.sin(off_axis) * np.cos(az), np.sin(off_axis) * np.sin(az),
                            -np.cos(off_axis)])
    back = cam.cam2world(cam.world2cam(rays, method="exact"))
    err = np.arccos(np.clip(np.sum(back * rays, axis=1), -1, 1))
    assert np.nanmax(err) < 1e-6 and np.isfinite(err).all()


def test_inverse_polynomial_is_fitted_below_a_hundredth_of_a_pixel(seed_camera):
    cam = seed_camera
    rho = np.linspace(0, cam.rho_max, 3000)
    theta = np.arctan2(np.polyval(cam.ss[::-1], rho), rho)
    theta[0] = -np.pi / 2
    fitted = np.polyval(cam.invpol[::-1], theta)
    assert np.max(np.abs(fitted - rho)) < 0.01
    # The degree is chosen automatically: the smallest that meets the tolerance.
    assert 3 <= len(cam.invpol) - 1 <= 12


@pytest.mark.parametrize("fov", [180, 210, 240])
def test_equidistant_lenses_follow_their_law(fov):
    cam = OcamCamera.equidistant(fov, 1920)
    k = 960 / math.radians(fov / 2)
    rho = np.linspace(1, cam.rho_max, 500)
    assert np.max(np.abs(cam.off_axis_angle_of_rho(rho) * k - rho)) < 0.01
    assert cam.rho_max == pytest.approx(960, abs=0.01)
    # Beyond 180 degrees: a ray pointing backwards of the image plane still images.
    back = np.array([[0.0, math.sin(math.radians(fov / 2 - 1)), -math.cos(math.radians(fov / 2 - 1))]])
    assert np.isfinite(cam.world2cam(back)).all()


def test_scaled_lens_keeps_every_ray(seed_camera):
    small = seed_camera.scaled(1 / 3)
    assert (small.width, small.height) == (640, 640)
    rc_big = field_pixels(seed_camera, 2000)
    rc_small = (rc_big + 0.5) / 3 - 0.5
    np.testing.assert_allclose(small.cam2world(rc_small), seed_camera.cam2world(rc_big), atol=1e-12)


def test_out_of_field_rays_and_pixels_are_nan(seed_camera):
    behind = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.2], [1.0, 0.0, 0.0]])
    rc = seed_camera.world2cam(behind)
    assert np.isnan(rc[0]).all() and np.isnan(rc[1]).all()
    assert np.isfinite(rc[2]).all()  # exactly 90 deg is inside a 180-deg field
    corner = seed_camera.cam2world(np.array([[0.0, 0.0]]))
    assert np.isnan(corner).all()
    assert np.isnan(seed_camera.world2cam(np.array([[np.nan, 0, -1]]))).all()


def test_bad_shapes_raise(seed_camera):
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        seed_camera.cam2world(np.zeros(3))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        seed_camera.world2cam(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="method"):
        seed_camera.world2cam(np.zeros((1, 3)), method="newton")


def test_non_monotonic_polynomial_is_rejected():
    with pytest.raises(ValueError, match="monotonic"):
        # The cubic term bends f(rho) down: the off-axis angle peaks, falls back, then grows again.
        OcamCamera(ss=(-300.0, 0.0, 2e-3, -8e-6, 5e-9), centre=(959.5, 959.5), fov_deg=180)
    with pytest.raises(ValueError, match="never reaches the field's edge"):
        OcamCamera(ss=(-300.0, 0.0, -2e-3), centre=(479.5, 479.5), width=960, height=960)
    with pytest.raises(ValueError, match="a0"):
        OcamCamera(ss=(300.0, 0.0, 1e-3), centre=(479.5, 479.5), width=960, height=960)
    with pytest.raises(ValueError, match="fov_deg"):
        OcamCamera(ss=(-300.0, 0.0, 1e-3), centre=(479.5, 479.5), fov_deg=400)


TOOLBOX_EXPORT = """#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB). These are used by cam2world

5 -6.135314e+02 0.000000e+00 6.074792e-04 -1.755491e-07 2.449842e-10 

#polynomial coefficients for the inverse mapping function (ocam_model.invpol in MATLAB). These are used by world2cam

3 960.0 611.0 0.0 

#center: "row" and "column", starting from 0 (C convention)

959.546221 959.639142

#affine parameters "c", "d", "e"

0.999957 0.000002 -0.000009

#image size: "height" and "width"

1920 1920
"""


def test_reads_the_toolbox_export(tmp_path, seed_camera):
    path = tmp_path / "calib_results.txt"
    path.write_text(TOOLBOX_EXPORT)
    cam = OcamCamera.from_calib_results(path)
    assert cam.centre == pytest.approx(seed_camera.centre, abs=1e-5)  # already 0-based
    assert (cam.width, cam.height) == (1920, 1920)
    assert cam.fov_deg >= 180
    rc = field_pixels(seed_camera, 500)
    np.testing.assert_allclose(cam.cam2world(rc), seed_camera.cam2world(rc), atol=1e-5)


def test_calib_results_round_trip(tmp_path):
    cam = OcamCamera.seed_default(640)
    path = tmp_path / "calib_results.txt"
    cam.to_calib_results(path)
    back = OcamCamera.from_calib_results(path, fov_deg=cam.fov_deg)
    assert back == cam
    rc = field_pixels(cam, 500)
    np.testing.assert_array_equal(back.cam2world(rc), cam.cam2world(rc))


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_camera_file_round_trip(tmp_path, suffix):
    cam = OcamCamera.equidistant(210, 800)
    path = tmp_path / f"cam{suffix}"
    cam.save(path)
    assert OcamCamera.load(path) == cam


@pytest.mark.parametrize("text, message", [
    ("", "expected 5 data lines"),
    (TOOLBOX_EXPORT.replace("5 -6.135314e+02", "4 -6.135314e+02"), "ss .* count"),
    (TOOLBOX_EXPORT.replace("959.546221 959.639142", "959.546221"), r"centre .* expected 2"),
    (TOOLBOX_EXPORT.replace("0.999957", "zero"), "non-numeric"),
])
def test_malformed_calibration_files_name_the_problem(tmp_path, text, message):
    path = tmp_path / "calib_results.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        OcamCamera.from_calib_results(path)
    assert str(path) in str(info.value)


def test_camera_file_errors_name_the_field(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text("ss: [-600, 0, 0.0006]\nwidth: 1920\nheight: 1920\n")
    with pytest.raises(ValueError, match="centre_rc"):
        OcamCamera.load(path)
    path.write_text("ss: [-600, 0, 0.0006]\ncentre_rc: [959, 959]\nwidth: 1920\nheight: 1920\nfocal: 3\n")
    with pytest.raises(ValueError, match="unknown field.*focal"):
        OcamCamera.load(path)


@settings(max_examples=60, deadline=None)
@given(off_axis=st.floats(0, 89.999), az=st.floats(-180, 180), length=st.floats(1e-3, 1e4))
def test_world2cam_methods_agree(off_axis, az, length):
    cam = OcamCamera.seed_default()
    a, b = math.radians(off_axis), math.radians(az)
    ray = length * np.array([[math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), -math.cos(a)]])
    exact = cam.world2cam(ray, method="exact")
    fast = cam.world2cam(ray, method="invpol")
    assert np.max(np.abs(exact - fast)) < 0.01
