"""The seed's own rig (issue 19): the plant as the seed's server moves it, the seed's PID as its
MATLAB loop computes it against the paper's Fig. 7 (digitized), every controller designed for
the rig, the metric windows per rig, and the same curve through the seed's protocol."""

import numpy as np
import pytest

from pipealign.benchmarks.analysis.metrics import settling_time, steady_state
from pipealign.benchmarks.reports import fig7
from pipealign.benchmarks.spec.config import RIG_METRICS, BenchConfig, load_bench_config
from pipealign.controllers import make_controller
from pipealign.controllers.oracle import min_settling_steps
from pipealign.controllers.pid_pbvs import PIDPBVS, PIDConfig
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.rig import PRESETS, LunetteConfig

SEED = dict(preset="seed", resolution=640, sensing="fast")
SEED_LOOP = {"gains": "seed", "seed_loop": True}
DWELL = RIG_METRICS["seed"]["dwell_s"]
CONFIGS = fig7.DIGITIZED.parents[1] / "configs"


def episode(name, config=None, env=None, **env_kw):
    """(t, true centre, measured centre, segment starts) of the configured scenario, with the
    reset's sample at t = 0."""
    env = env or PipeAlignEnv(**{**SEED, **env_kw})
    obs, info = env.reset(seed=0)
    ctl = make_controller(name, env.rig_model(), config)
    t, xy, seen = [0.0], [info["true_centre_mm"]], [obs["centre_mm"]]
    while True:
        u = ctl.act(obs, info) if ctl.uses_ground_truth else ctl.act(obs)
        obs, _, term, trunc, info = env.step(u)
        t.append(info["t_s"])
        xy.append(info["true_centre_mm"])
        seen.append(obs["centre_mm"])
        if term or trunc:
            break
    return (np.array(t), np.array(xy), np.array(seen, float),
            env.scenario.segment_starts_s(env.horizon * env.dt))


def against_fig7(t, seen, segments):
    arrays = {"t_s": t[1:], "measured_centre_mm": seen[1:], "segments_s": segments}
    return fig7.compare(arrays, seen[0], [(0.0, 0.04), (0.49, 0.54)])


def test_the_seed_loop_reproduces_fig7_and_the_frame_time_is_why():
    t, _, seen, segments = episode("pid_pbvs", SEED_LOOP)
    assert segments == [0.0, 0.505]  # the step after the frame of iteration 50
    r = against_fig7(t, seen, segments)
    assert r["x_samples"] == 87 and r["y_samples"] == 24  # two misread samples are nan
    assert r["x_mm"] <= 2.0 and r["y_mm"] <= 3.0, r  # about 1 mm in x, 2 in y
    assert r["largest_rebound_mm"] < 0.5 and r["path_deviation_mm"] < 1.0, r
    # The same loop on a plant that integrates over the 0.01 s period is twice as slow.
    lunette = LunetteConfig(**{**PRESETS["seed"]["lunette"], "move_time_s": None})
    t, _, seen, segments = episode("pid_pbvs", SEED_LOOP, lunette=lunette)
    slow = against_fig7(t, seen, segments)
    assert slow["x_mm"] > 25 and slow["y_mm"] > 25, slow


def test_the_seed_loop_is_the_matlab_recurrence():
    """P and D on the previous frame's error (zero before the first), D raw, the integral up to
    the current frame: written out by hand for three frames."""
    rig = PipeAlignEnv(**SEED).rig_model()
    ctl = PIDPBVS(rig, PIDConfig(**SEED_LOOP))
    kp, ki, kd, dt = 10.0, 0.1, 0.1, 0.01
    frames = [np.array([-300.0, -250.0]), np.array([-290.0, -240.0]), np.array([-250.0, -200.0])]
    e = [-f for f in frames]
    got = [ctl.act({"centre_mm": f, "valid": np.array([1])}) for f in frames]
    np.testing.assert_allclose(got[0], ki * e[0] * dt)
    np.testing.assert_allclose(got[1], kp * e[0] + kd * e[0] / dt + ki * (e[0] + e[1]) * dt)
    np.testing.assert_allclose(got[2], kp * e[1] + kd * (e[1] - e[0]) / dt
                               + ki * (e[0] + e[1] + e[2]) * dt)
    with pytest.raises(ValueError, match="seed_loop: .* needs gains 'seed', got 'design'"):
        PIDConfig(seed_loop=True)


def test_designs_are_made_on_the_rigs_model():
    seed = PIDPBVS.design(PipeAlignEnv(**SEED).rig_model())
    # An ideal integrator moved 5/3 of a period per command, 1.5 periods of delay: 60 degrees
    # at wc = (pi / 6) / 0.015 s, Kp = wc / (5/3), and no integral (nothing at the input).
    assert seed["phase_margin_deg"] == pytest.approx(60, abs=0.1)
    assert seed["crossover_rad_s"] == pytest.approx(np.pi / 6 / 0.015, rel=0.01)
    assert seed["kp"] == pytest.approx(seed["crossover_rad_s"] * 0.6, rel=1e-6)
    assert seed["ki"] == 0.0
    lunette = PIDPBVS.design(PipeAlignEnv(resolution=640, sensing="fast").rig_model())
    assert (lunette["kp"], lunette["ki"]) == (5.546824909338668, 2.971930207428262)  # as shipped


CONTROLLERS = [("pid_pbvs", SEED_LOOP), ("pid_pbvs", {}), ("ibvs", {"gain": "design"}),
               ("mpc", {}), ("time_optimal_oracle", {})]


@pytest.mark.parametrize("name, config", CONTROLLERS)
def test_every_controller_settles_both_segments_of_the_seed_rig(name, config):
    t, xy, _, segments = episode(name, config)
    e = np.hypot(xy[:, 0], xy[:, 1])
    for s0, s1 in zip(segments, [*segments[1:], t[-1] + 1e-9], strict=True):
        assert np.isfinite(settling_time(t, e, s0, s1, 1.0, DWELL)), (name, s0)
        if not name.endswith("_oracle"):  # the oracle's plan aims at half the band, no closer
            assert steady_state(t, e, s0, s1, RIG_METRICS["seed"]["steady_window_s"])[0] <= 0.5


def test_the_bound_counts_the_move_time():
    lun = LunetteConfig(**PRESETS["seed"]["lunette"])
    n, plan = min_settling_steps((-300.0, -250.0), lun, 0.01, 50, 1.0, "exact")
    slow, _ = min_settling_steps((-300.0, -250.0), lun.model_copy(update={"move_time_s": None}),
                                 0.01, 50, 1.0, "exact")
    assert n < slow
    # The plan's applied commands (the first is the delay's zero), each moving the rig for
    # 1/60 s, bring the centre into the band (its octagon) at step n.
    end = np.array([-300.0, -250.0]) + plan[:n + 1].sum(axis=0) / 60
    assert plan[0].tolist() == [0.0, 0.0] and np.abs(end).max() <= 1.0 + 1e-6


def test_metric_windows_are_the_rigs_unless_given():
    base = {"name": "x", "controllers": [{"name": "pid_pbvs"}]}
    seed = BenchConfig.model_validate({**base, "env": {"preset": "seed"}})
    assert (seed.metrics.dwell_s, seed.metrics.steady_window_s) == (0.1, 0.1)
    mine = BenchConfig.model_validate({**base, "env": {"preset": "seed"}, "metrics": {"dwell_s": 0.2}})
    assert (mine.metrics.dwell_s, mine.metrics.steady_window_s) == (0.2, 0.1)
    lunette = BenchConfig.model_validate(base)
    assert (lunette.metrics.dwell_s, lunette.metrics.steady_window_s,
            lunette.metrics.transient_s) == (1.0, 1.0, 4.0)
    assert "fig7" not in lunette.record()


def test_the_seed_config_and_its_fig7_spec():
    cfg = load_bench_config(CONFIGS / "seed_fig7.yaml")
    assert cfg.env.preset == "seed" and cfg.fig7.controller == "pid_seed"
    assert cfg.metrics.dwell_s == 0.1
    with pytest.raises(ValueError, match="fig7.controller: 'nobody' is not one of"):
        load_bench_config(CONFIGS / "seed_fig7.yaml", ["fig7.controller=nobody"])
    with pytest.raises(ValueError, match="fig7: .* needs scenarios.kind 'paper'"):
        load_bench_config(CONFIGS / "seed_fig7.yaml", ["scenarios.kind=random"])


def test_fig7_differences_on_hand_made_curves(tmp_path):
    dig = {"t_s": np.array([0.0, 0.01, 0.02, 0.03]), "x_mm": np.array([np.nan, -10.0, -5.0, -1.0]),
           "y_mm": np.array([0.0, 0.0, np.nan, 0.0])}
    t = np.array([0.0, 0.01, 0.02, 0.03])
    xy = np.array([[-20.0, 0.0], [-13.0, 4.0], [-5.0, 0.0], [-1.0, 0.0]])
    r = fig7.rms_difference(t, xy, dig, [(0.0, 0.0)])
    assert r == {"x_mm": pytest.approx(np.sqrt(9 / 3)), "x_samples": 3,
                 "y_mm": pytest.approx(np.sqrt(16 / 2)), "y_samples": 2}
    assert fig7.largest_rebound_mm(t, xy, [0.0]) == pytest.approx(4.0)
    assert fig7.path_deviation_mm(t, xy, [0.0]) == pytest.approx(4.0)
    bad = tmp_path / "f.csv"
    bad.write_text("t_s,x_mm\n0,1\n")
    with pytest.raises(ValueError, match="needs the columns t_s, x_mm, y_mm"):
        fig7.load_digitized(bad)
    digitized = fig7.load_digitized()
    assert len(digitized["t_s"]) == 101 and digitized["t_s"][1] == 0.01


def test_the_same_curve_through_the_seeds_protocol():
    """``backend: unity`` against ``pipealign serve`` (its default unlit laser, as Unity draws
    it): the server moves the rig for its frame time per move command, which is what the seed
    rig models, so the seed loop's curve is the in-process one and Fig. 7's."""
    from pipealign.envs.seed_protocol import SeedServer, SeedSimulator

    srv = SeedServer(SeedSimulator(), port=0)
    srv.start()
    try:
        kw = dict(preset="seed", resolution=640, sensing="image")
        t, local, seen_local, segments = episode("pid_pbvs", SEED_LOOP, **kw)
        env = PipeAlignEnv(**kw, backend="unity",
                           unity={"port": srv.server_address[1], "command_pause_s": 0.0})
        t_remote, remote, seen, segments_remote = episode("pid_pbvs", SEED_LOOP, env=env)
        env.close()
    finally:
        srv.shutdown()
        srv.server_close()
    assert segments_remote == segments and np.array_equal(t_remote, t)
    np.testing.assert_allclose(remote, local, atol=0.3)
    np.testing.assert_allclose(seen, seen_local, atol=0.3)
    r = against_fig7(t, seen, segments)
    assert r["x_mm"] <= 2.0 and r["y_mm"] <= 3.0, r
