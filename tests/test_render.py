import math

import numpy as np

from pipealign.envs.sensing.perception import laser_score, measure
from pipealign.envs.world.fast_sensor import project_ring
from pipealign.envs.world.render import FrameRenderer, RenderOptions, render_frame
from pipealign.envs.world.scene import Pipe, Scene


def test_incremental_frames_measure_like_full_frames(camera640):
    renderer = FrameRenderer(camera640)
    opts = RenderOptions()
    for k in range(6):
        scene = Scene(pipe=Pipe(centre_mm=(-60 + 4.0 * k, 30 - 3.0 * k)))
        inc, _ = measure(renderer.render(scene, opts, seed=k).copy(), camera640)
        full, _ = measure(render_frame(camera640, scene, opts, seed=k), camera640)
        assert inc.valid and full.valid
        assert math.dist(inc.centre_mm, scene.true_centre_mm()) < 0.5
        assert math.dist(inc.centre_mm, full.centre_mm) < 0.3
        assert abs(inc.diameter_mm - full.diameter_mm) < 0.5
    assert renderer.redraws == 2  # moved 30 mm in all: one redraw after 20 mm


def test_no_trace_of_the_previous_ring(camera640):
    renderer = FrameRenderer(camera640)
    opts = RenderOptions()
    renderer.render(Scene(pipe=Pipe(centre_mm=(0, 0))), opts, seed=0)
    frame = renderer.render(Scene(pipe=Pipe(centre_mm=(12, 0))), opts, seed=1)
    assert renderer.redraws == 1
    score = laser_score(frame, 0)
    ys, xs = np.nonzero(score > 60)
    # Every strong laser pixel lies on the new ring: the old one (12 mm away, ~6 px) is gone.
    radius = np.hypot(ys - camera640.centre[0], xs - camera640.centre[1])
    new = measure(frame, camera640)[0]
    assert new.valid and math.dist(new.centre_mm, (12, 0)) < 0.5
    assert np.ptp(radius) < 2 * 12 / 2.0 + 10


def test_incremental_renderer_is_deterministic(camera640):
    frames = []
    for _ in range(2):
        r = FrameRenderer(camera640)
        for k in range(4):
            f = r.render(Scene(pipe=Pipe(centre_mm=(5.0 * k, 0))), RenderOptions(), seed=k)
        frames.append(f.copy())
    assert np.array_equal(*frames)


def test_project_ring_matches_the_extraction(camera640):
    scene = Scene(pipe=Pipe(centre_mm=(80, -40)))
    rc, index, rho = project_ring(camera640, scene, 240, np.random.default_rng(0), 0.0)
    assert len(rc) == 240
    d = rc - np.asarray(camera640.centre)
    assert np.allclose(np.hypot(d[:, 0], d[:, 1]), rho)
    rays = camera640.cam2world(rc) @ scene.geometry.cam_to_rig.T
    pts = scene.laser.intersect(rays)
    # rig y is down; world2cam's inverse polynomial is within 0.01 px
    assert np.allclose(np.hypot(pts[:, 0] - 80, pts[:, 1] - 40), 610, atol=0.02)
