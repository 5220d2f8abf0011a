"""The realism factors: switchable, seeded, physically sensible, and the sensor survives them."""

import math

import numpy as np
import pytest

from pipealign.benchmarks.jobs.accuracy import random_offsets, realistic_run
from pipealign.envs.config import load_env_config
from pipealign.envs.sensing.camera import OcamCamera
from pipealign.envs.sensing.geometry import SensorGeometry
from pipealign.envs.sensing.perception import PerceptionOptions, extract_ring, measure, measure_ring
from pipealign.envs.world import jpeg
from pipealign.envs.world import realism as rz
from pipealign.envs.world.realism import FACTORS, Realism
from pipealign.envs.world.render import FrameRenderer, RenderOptions, render_frame
from pipealign.envs.world.scene import Pipe, Scene


@pytest.fixture(scope="module")
def cam():
    return OcamCamera.seed_default(640)


SCENE = Scene(pipe=Pipe(centre_mm=(40.0, -25.0)))


def frame(cam, realism, seed=1, velocity=(0.0, 0.0), scene=SCENE):
    return render_frame(cam, scene, RenderOptions(realism=realism), seed=seed,
                        velocity_mm_s=velocity)


def test_realism_is_named_in_configs_and_bad_names_are_refused():
    assert Realism.model_validate("all").active == FACTORS
    assert Realism.model_validate("speckle").active == ("speckle",)
    assert Realism.model_validate(["texture", "jpeg_quality"]).jpeg_quality == rz.STANDARD["jpeg_quality"]
    assert Realism.model_validate({"vignetting": 0.2}).vignetting == 0.2
    with pytest.raises(ValueError, match="unknown realism factor.*'rust'"):
        Realism.model_validate(["rust"])
    cfg = load_env_config({"render": {"realism": "all"}, "resolution": 640})
    assert cfg.render.realism.active == FACTORS
    with pytest.raises(ValueError, match="render.realism"):
        load_env_config({"render": {"realism": "all"}, "sensing": "fast"})
    with pytest.raises(ValueError, match="render.realism.jpeg_quality"):
        load_env_config({"render": {"realism": {"jpeg_quality": 101}}})


def test_all_off_is_the_plain_frame(cam):
    plain = render_frame(cam, SCENE, RenderOptions(), seed=3)
    assert np.array_equal(render_frame(cam, SCENE, RenderOptions(realism=Realism()), seed=3), plain)


@pytest.mark.parametrize("name", FACTORS)
def test_each_factor_changes_the_frame_deterministically(cam, name):
    r = Realism.model_validate(name).with_seed(4)
    a = frame(cam, r, velocity=(90.0, 0.0))
    assert np.array_equal(a, frame(cam, r, velocity=(90.0, 0.0)))
    plain = FrameRenderer(cam).render(SCENE, RenderOptions(), 1)  # the same renderer, no factor
    assert not np.array_equal(a, plain)


def test_the_scenario_seed_places_the_texture_and_the_seam(cam):
    r = Realism.model_validate(["texture", "weld_seam"])
    assert not np.array_equal(frame(cam, r.with_seed(1)), frame(cam, r.with_seed(2)))
    assert rz.seam_azimuth_deg(1) != rz.seam_azimuth_deg(2)


def test_vignetting_darkens_the_field_edge_by_its_fall_off(cam):
    plain = frame(cam, None, seed=2).astype(float)
    dark = frame(cam, Realism(vignetting=0.4), seed=2).astype(float)
    rr, cc = np.mgrid[0:640, 0:640]
    rho = np.hypot(rr - cam.centre[0], cc - cam.centre[1]) / cam.rho_max
    edge = (rho > 0.85) & (rho < 0.95)
    ratio = dark[edge].mean() / plain[edge].mean()
    assert ratio == pytest.approx(1 - 0.4 * 0.9**2, abs=0.05)
    centre = rho < 0.1
    assert dark[centre].mean() / plain[centre].mean() > 0.98


def test_incremental_jpeg_is_the_whole_frame_compressed(cam):
    """Recompressing only the blocks the band touched gives the frame JPEG would give."""
    r = Realism(jpeg_quality=70)
    renderer = FrameRenderer(cam)
    for k, x in enumerate((0.0, 1.5, 3.0, 4.5)):
        out = renderer.render(Scene(pipe=Pipe(centre_mm=(x, 0.0))), RenderOptions(realism=r), k)
        assert np.array_equal(out, jpeg.compress(renderer._frame, 70))
    assert renderer.redraws == 1


def test_jpeg_loses_about_what_libjpeg_loses(cam):
    import cv2

    img = frame(cam, None)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 85])
    ref = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    psnr = lambda a: 10 * math.log10(255**2 / np.mean((a.astype(float) - img) ** 2))  # noqa: E731
    assert abs(psnr(jpeg.compress(img, 85)) - psnr(ref)) < 1.0


def _jpeg_reference(img: np.ndarray, quality: int) -> np.ndarray:
    """JPEG's lossy steps in float32 numpy, one rounding per operation in the documented order
    (each matrix product summed over k from 0), blocks side by side along axis 0."""
    f = np.float32
    q, c, ct = jpeg.quant_tables(quality), jpeg.DCT, jpeg.DCT_T
    h, w = img.shape[:2]
    pad = np.pad(img, ((0, -h % 16), (0, -w % 16), (0, 0)), mode="edge").astype(f)
    R, G, B = pad[..., 0], pad[..., 1], pad[..., 2]
    y = f(0.299) * R + f(0.587) * G + f(0.114) * B - f(128.0)
    cb = f(-0.168736) * R - f(0.331264) * G + f(0.5) * B
    cr = f(0.5) * R - f(0.418688) * G - f(0.081312) * B
    half = [f(0.25) * (((p[0::2, 0::2] + p[0::2, 1::2]) + p[1::2, 0::2]) + p[1::2, 1::2])
            for p in (cb, cr)]

    def mul(a, b):  # a, b: (8, 8) or (n, 8, 8)
        out = np.zeros(np.broadcast_shapes(np.shape(a), np.shape(b)), f)
        for i in range(8):
            for j in range(8):
                acc = np.zeros(out.shape[:-2], f)
                for k in range(8):
                    acc = acc + a[..., i, k] * b[..., k, j]
                out[..., i, j] = acc
        return out

    def lossy(plane, table):
        H, W = plane.shape
        blocks = plane.reshape(H // 8, 8, W // 8, 8).swapaxes(1, 2).reshape(-1, 8, 8)
        coef = mul(mul(c, blocks), ct)
        coef = (np.trunc(coef * (f(1.0) / table).astype(f) + f(4096.5)).astype(np.int32)
                - 4096).astype(f) * table
        back = mul(mul(ct, coef), c)
        return back.reshape(H // 8, W // 8, 8, 8).swapaxes(1, 2).reshape(H, W)

    yy = lossy(y, q[0]) + f(128.5)
    u, v = (np.repeat(np.repeat(lossy(p, q[1]), 2, 0), 2, 1) for p in half)
    rgb = np.stack([yy + f(1.402) * v, yy - f(0.344136) * u - f(0.714136) * v, yy + f(1.772) * u], -1)
    return np.where(rgb <= 0, 0, np.where(rgb >= 255, 255, np.trunc(rgb))).astype(np.uint8)[:h, :w]


@pytest.mark.parametrize("quality", [30, 85])
def test_jpeg_is_its_steps_to_the_byte(quality):
    """The compiled JPEG (blocks transformed side by side, in tiles) gives the bytes of its
    steps taken one by one in float32, past a tile's worth of blocks and at a ragged edge."""
    rng = np.random.default_rng(quality)
    img = np.clip(rng.normal(120, 60, (72, 90, 3)), 0, 255).astype(np.uint8)
    img[:, 40:] = np.linspace(0, 255, 50)[None, :, None].astype(np.uint8)  # smooth part
    assert np.array_equal(jpeg.compress(img, quality), _jpeg_reference(img, quality))


def test_saturation_clips_the_core_and_blooms_into_the_other_colours(cam):
    plain = FrameRenderer(cam).render(SCENE, RenderOptions(), 1).astype(int)  # the same renderer
    hot = frame(cam, Realism(saturation=2.0)).astype(int)
    core = plain[..., 0] - plain[..., 1] > 120  # the line's brightest pixels
    assert (hot[..., 0][core] == 255).mean() > 0.9
    assert hot[..., 1][core].mean() > plain[..., 1][core].mean() + 10


def test_motion_blur_widens_the_line(cam):
    still = frame(cam, Realism(exposure_s=0.02), velocity=(0.0, 0.0)).astype(float)
    moving = frame(cam, Realism(exposure_s=0.02), velocity=(1000.0, 0.0)).astype(float)  # 20 mm
    # Where the motion runs across the line (its left and right, rows near the centre's), the
    # line is wider; and it is dimmer at its peak (the same light spread over more pixels).
    rows = slice(int(cam.centre[0]) - 40, int(cam.centre[0]) + 40)
    lit = lambda f: ((f[rows, :, 0] - f[rows, :, 1]) > 40).sum()  # noqa: E731
    peak = lambda f: (f[rows, :, 0] - f[rows, :, 1]).max()  # noqa: E731
    assert lit(moving) > 1.3 * lit(still)
    assert peak(moving) < peak(still)


def test_auto_exposure_moves_in_eighth_stops_with_hysteresis():
    rng = np.random.default_rng(0)
    assert rz.exposure_gain(100.0, 99.0, 1.0, 0.0, rng) == 1.0  # within the hysteresis
    g = rz.exposure_gain(100.0, 80.0, 1.0, 0.0, rng)
    assert math.log2(g) * 8 == pytest.approx(round(math.log2(g) * 8))
    assert g == pytest.approx(2 ** 0.375)  # log2(100 / 80) = 0.32 stops -> 3 eighths


def test_speckle_stays_while_the_pipe_stands_and_changes_when_it_moves():
    assert rz.speckle_key((10.1, 3.0)) == rz.speckle_key((10.2, 3.1))
    assert rz.speckle_key((10.1, 3.0)) != rz.speckle_key((11.0, 3.0))
    bank = rz.speckle_bank(0.3)
    assert abs(bank.mean()) < 0.01 and bank.std() == pytest.approx(0.3, rel=0.05)


def test_the_full_search_finds_the_ring_among_brighter_reflections(cam):
    """Saturated, bloomed line and stray reflections: the strongest peak per radial line is
    often a reflection; the candidate consensus on the laser plane still finds the ring."""
    r = Realism(saturation=1.0, reflections=0.3).with_seed(7)
    off = random_offsets(10, 350.0, 2026)[7]
    scene = Scene(pipe=Pipe(centre_mm=tuple(off)))
    img = frame(cam, r, seed=2033, scene=scene)
    m, _ = measure(img, cam)
    assert m.valid and math.dist(m.centre_mm, scene.true_centre_mm()) < 1.0
    # The single-peak search of before, on the same frame, strays from the ring.
    options = PerceptionOptions()
    naive, _ = measure_ring(extract_ring(img, cam, options), cam, SensorGeometry(), options)
    assert not naive.valid or math.dist(naive.centre_mm, scene.true_centre_mm()) > 5.0


def test_the_sensor_measures_under_each_factor(cam):
    rows = realistic_run(resolutions=(640,), frames=3)
    by = {r["factor"]: r for r in rows}
    assert set(by) == set(FACTORS) | {"all"}
    for name, r in by.items():
        assert r["invalid"] == 0, (name, r["invalid_reasons"])
        assert r["centre_error_rms_mm"] < (1.0 if name in ("all", "jpeg_quality") else 0.5), name


def test_the_env_runs_with_every_factor_and_repeats_itself():
    import gymnasium as gym

    def episode():
        env = gym.make("PipeAlign-v0", resolution=640, render={"realism": "all"}, horizon_steps=40)
        obs, _ = env.reset(seed=3)
        out = []
        for _ in range(40):
            obs, *_ = env.step(-3.0 * obs["centre_mm"])
            out.append(obs["centre_mm"].copy())
        return np.array(out)

    a = episode()
    assert np.array_equal(a, episode())
    assert np.all(np.isfinite(a))


def _saturated_trial(monkeypatch, k):
    from pipealign.benchmarks.jobs import table1

    monkeypatch.setattr(table1, "world_render_options",
                        lambda world, seed=0: RenderOptions(realism=Realism(saturation=1.0)))
    return table1.trial(k, world="realistic", resolution=960, max_angle_deg=10.0)


def test_a_bloomed_trace_still_calibrates(monkeypatch):
    """A trace past full well blooms white at its core (the colour score dips there); its
    centroid is then taken on the laser channel's clipped top, not on one red flank."""
    from pipealign.envs.sensing import target_features

    good = [_saturated_trial(monkeypatch, k) for k in (0, 2)]
    assert all(r["ok"] and r["max_angle_error_deg"] < 0.12 for r in good), good
    monkeypatch.setattr(target_features, "_bloomed_centroid",
                        lambda samples, k, *a: np.full(len(k), np.nan))
    flank = [_saturated_trial(monkeypatch, k) for k in (0, 2)]
    assert max(r["max_angle_error_deg"] for r in flank) > 2 * max(r["max_angle_error_deg"] for r in good)


def test_the_measured_box_sets_the_calibrations_scale():
    from pipealign.benchmarks.jobs import table1
    from pipealign.envs.sensing.target_model import CalibrationTarget

    cam = OcamCamera.seed_default(640)
    _, built, assumed, draws = table1.trial_world(3, 1, "realistic", cam)
    tape = np.array([draws["target_tape_error_x_mm"], draws["target_tape_error_y_mm"]])
    assert np.allclose(np.subtract(assumed.measured_width_offsets_mm, built.width_error_mm), tape)
    assert np.all(np.abs(tape) <= table1.MEASURED_WIDTH_MM)
    with pytest.raises(ValueError, match="measured_width_offsets_mm"):
        CalibrationTarget(measured_width_offsets_mm=(1.0,))


def test_the_texture_column_is_right_across_the_azimuths_wrap(cam):
    """The upsampled texture column against the per-pixel one: no streak along the wrap."""
    from pipealign.envs.world import realistic
    from pipealign.envs.world.render import shading_cell_px

    tw = float(rz.TEXTURE_SHAPE[1])
    daz, dax = rz.texture_placement(1)
    wall = realistic.wall_inputs(SCENE)
    texels = np.array([tw, daz, rz.TEXTURE_AXIAL_MM, dax])
    exact = realistic.wall_texture_coords(cam.pixel_rays(1).reshape(-1, 3), *wall, texels)
    exact = exact.reshape(640, 640, 4)
    step = shading_cell_px(640, 640)
    coarse = realistic.wall_texture_coords(cam.pixel_rays(step).reshape(-1, 3), *wall, texels)
    coarse = realistic._upsample(coarse.reshape(640 // step, 640 // step, 4), 640, 640)
    u = realistic.wrap_columns(coarse[..., 0], coarse[..., 1], tw)
    on = (exact[..., 3] > 0) & (coarse[..., 3] > 0.99)
    err = np.abs(u - exact[..., 0])[on]
    err = np.minimum(err, tw - err)
    assert on.sum() > 100_000 and err.max() < 1.0


def test_incremental_jpeg_holds_through_redraws_and_the_laser_switching(cam):
    r = Realism.model_validate(["jpeg_quality", "reflections"])
    renderer = FrameRenderer(cam)
    plan = [(0, 1.0, True), (3, 1.0, True), (30, 1.0, True), (31, 0.4, True), (32, 1.0, False),
            (33, 1.0, True), (70, 1.0, True)]
    for k, (x, power, on) in enumerate(plan):
        options = RenderOptions(realism=r, laser_power_scale=power, laser_on=on)
        out = renderer.render(Scene(pipe=Pipe(centre_mm=(x, 0.0))), options, k)
        assert np.array_equal(out, jpeg.compress(renderer._frame, r.jpeg_quality)), k
    assert renderer.redraws >= 4


def test_a_bad_realism_list_names_the_field():
    with pytest.raises(ValueError, match="render.realism"):
        load_env_config({"render": {"realism": [{"x": 1}]}})
