import math

import numpy as np
import pytest

from pipealign.benchmarks.analysis.metrics import settling_time
from pipealign.controllers import REGISTRY, make_controller
from pipealign.controllers.ibvs import analytic_interaction, model_features, numeric_interaction
from pipealign.controllers.oracle import min_settling_steps
from pipealign.controllers.pid_pbvs import PIDPBVS
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.sensing.geometry import LaserPlane
from pipealign.envs.sensing.perception import measure, ring_harmonics
from pipealign.envs.world.render import render_frame
from pipealign.envs.world.scenario import Misalignment, Scenario, paper_scenario, random_scenarios
from pipealign.envs.world.scene import Pipe, Scene

FAST = dict(resolution=640, sensing="fast")
CLASSICAL = [("pid_pbvs", {}), ("ibvs", {"interaction": "analytic"}),
             ("ibvs", {"interaction": "numeric"}), ("ibvs", {"interaction": "broyden"}),
             ("mpc", {})]


def episode(name, config=None, scenario=None, env=None, **env_kw):
    env = env or PipeAlignEnv(**{**FAST, **env_kw})
    ctl = make_controller(name, env.rig_model(), config)
    obs, info = env.reset(seed=0, options={"scenario": scenario} if scenario else None)
    ctl.reset()
    t, err, xy, cmds = [], [], [], []
    while True:
        u = ctl.act(obs, info) if ctl.uses_ground_truth else ctl.act(obs)
        cmds.append(u)
        obs, _, term, trunc, info = env.step(u)
        t.append(info["t_s"])
        err.append(info["true_error_mm"])
        xy.append(info["true_centre_mm"])
        if term or trunc:
            break
    return np.array(t), np.array(err), np.array(xy), np.array(cmds), info, ctl


def segments(t, err, onset):
    end = t[-1] + 1e-9
    return settling_time(t, err, 0.0, onset), settling_time(t, err, onset, end)


@pytest.fixture(scope="module")
def paper_bound():
    rig = PipeAlignEnv(**FAST).rig_model()
    n1, _ = min_settling_steps((-300, -250), rig.lunette, rig.dt_s, 300, 1.0)
    n2, _ = min_settling_steps((200, -150), rig.lunette, rig.dt_s, 300, 1.0, lunette0_mm=(0, 0))
    return n1 * rig.dt_s, n2 * rig.dt_s


def test_registry_and_config_errors():
    rig = PipeAlignEnv(**FAST).rig_model()
    for name in ("pid_pbvs", "ibvs", "mpc", "time_optimal_oracle"):
        assert make_controller(name, rig).name == name
    assert set(REGISTRY) >= {"pid_pbvs", "ibvs", "mpc", "time_optimal_oracle"}
    with pytest.raises(ValueError, match="unknown 'pid'.*ibvs.*mpc.*pid_pbvs"):
        make_controller("pid", rig)
    with pytest.raises(ValueError, match=r"ibvs\.interaction"):
        make_controller("ibvs", rig, {"interaction": "magic"})
    with pytest.raises(ValueError, match=r"mpc\.horizont"):
        make_controller("mpc", rig, {"horizont": 3})


@pytest.mark.parametrize("name, config", CLASSICAL + [("time_optimal_oracle", {})])
def test_reset_gives_an_identical_second_episode(name, config):
    env = PipeAlignEnv(**FAST)
    ctl = make_controller(name, env.rig_model(), config)
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=0)
        ctl.reset()
        cmds = []
        for _ in range(60):
            u = ctl.act(obs, info) if ctl.uses_ground_truth else ctl.act(obs)
            cmds.append(u)
            obs, _, _, _, info = env.step(u)
        runs.append(np.array(cmds))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_pid_design_margins():
    rig = PipeAlignEnv(**FAST).rig_model()
    d = PIDPBVS.design(rig)
    assert d["phase_margin_deg"] == pytest.approx(60, abs=0.5)
    assert d["gain_margin_db"] > 10 and d["crossover_rad_s"] > 3
    assert 3 < d["kp"] < 10


@pytest.mark.parametrize("name, config", CLASSICAL)
def test_paper_scenario_settles_near_the_bound(name, config, paper_bound):
    t, err, _, cmds, info, _ = episode(name, config)
    assert not info["failure"]
    s1, s2 = segments(t, err, 6.0)
    assert np.isfinite(s1) and np.isfinite(s2), (s1, s2)
    assert err[(t > 5.5) & (t < 6.0)].mean() <= 0.3 and err[t > 11.5].mean() <= 0.3
    assert s1 <= 1.3 * paper_bound[0] and s2 <= 1.3 * paper_bound[1]
    assert np.all(np.isfinite(cmds))


def test_the_best_controller_is_within_ten_percent_of_the_bound(paper_bound):
    best = min(max(r / b for r, b in zip(segments(*episode("mpc")[:2], 6.0), paper_bound,
                                         strict=True)),
               max(r / b for r, b in zip(segments(*episode("ibvs")[:2], 6.0), paper_bound,
                                         strict=True)))
    assert best <= 1.1


@pytest.mark.parametrize("roll", [0.0, 30.0, 100.0])
def test_interaction_matrices_agree_with_finite_differences(roll):
    rig = PipeAlignEnv(**FAST).rig_model()
    np.testing.assert_allclose(analytic_interaction(rig, roll), numeric_interaction(rig, roll_deg=roll),
                               rtol=0.01, atol=2e-6)


def test_interaction_matches_the_measured_features(camera640):
    """Finite differences of features measured on rendered frames, through perception."""
    rig = PipeAlignEnv(**FAST).rig_model()
    cols = []
    for axis in range(2):
        f = []
        for sign in (1, -1):
            off = np.zeros(2)
            off[axis] = 4.0 * sign
            m, _ = measure(render_frame(camera640, Scene(pipe=Pipe(centre_mm=tuple(off))),
                                        seed=axis), camera640)
            f.append(ring_harmonics(m.theta, m.phi)[:2])
        cols.append((f[0] - f[1]) / 8.0)
    np.testing.assert_allclose(np.column_stack(cols), analytic_interaction(rig), atol=4e-5)


def rolled(roll):
    return paper_scenario(12.0).model_copy(
        update={"faults": (Misalignment(camera_rotation_deg=(0.0, 0.0, roll)),)})


def test_broyden_converges_where_a_fixed_matrix_diverges():
    t, err, _, _, info, ctl = episode("ibvs", {"interaction": "broyden"}, rolled(100.0))
    assert np.isfinite(segments(t, err, 6.0)).all()
    # The estimate has learnt the roll (its size is off: dq is taken from the commands).
    angle = math.degrees(math.atan2(ctl.L[1, 0] - ctl.L[0, 1], ctl.L[0, 0] + ctl.L[1, 1]))
    assert angle == pytest.approx(100.0, abs=15.0)
    t, err, _, _, info, _ = episode("ibvs", {"interaction": "analytic"}, rolled(100.0))
    assert info["failure"] or err[-1] > 100


def test_a_fixed_matrix_spirals_at_sixty_degrees():
    t, err, xy, _, _, _ = episode("ibvs", {"interaction": "analytic"}, rolled(60.0))
    first = xy[t < 6.0]
    path = np.sum(np.linalg.norm(np.diff(first, axis=0), axis=1))
    assert path > 1.3 * np.hypot(300, 250)  # a spiral, not a straight line
    t, err, _, _, _, _ = episode("ibvs", {"interaction": "broyden"}, rolled(60.0))
    assert np.isfinite(segments(t, err, 6.0)).all()


def test_teach_by_showing_beats_a_wrong_model():
    """Laser plane pitched by 3 degrees, unknown to the controller: the model's s* is wrong."""
    sc = paper_scenario(12.0).model_copy(
        update={"faults": (Misalignment(laser_pitch_deg=3.0),), "disturbances": ()})
    env = PipeAlignEnv(**FAST)
    taught = make_controller("ibvs", env.rig_model(), {"desired": "taught"})
    obs, info = env.reset(seed=0, options={"scenario": sc})
    taught.teach(env.aligned_observation())
    for _ in range(500):
        obs, _, _, _, info = env.step(taught.act(obs))
    _, err_model, *_ = episode("ibvs", {}, sc)
    assert info["true_error_mm"] < 0.5 < err_model[-1]


@pytest.mark.parametrize("name", ["pid_pbvs", "mpc"])
def test_a_taught_setpoint_cancels_a_rotated_rigs_bias(name):
    """The same information IBVS's taught s* gets: the centre measured at the aligned pose."""
    sc = paper_scenario(12.0).model_copy(
        update={"faults": (Misalignment(laser_pitch_deg=3.0),), "disturbances": ()})
    env = PipeAlignEnv(**FAST)
    taught = make_controller(name, env.rig_model(), {"setpoint": "taught"})
    assert taught.wants_teaching
    obs, info = env.reset(seed=0, options={"scenario": sc})
    taught.teach(env.aligned_observation())
    taught.reset()  # teaching survives a reset, as IBVS's s* does
    assert np.linalg.norm(taught.setpoint_mm) > 5  # the bias a 3-degree pitch puts on the centre
    for _ in range(500):
        obs, _, _, _, info = env.step(taught.act(obs))
    _, err_axis, *_ = episode(name, {}, sc)
    assert info["true_error_mm"] < 0.5 < err_axis[-1]
    with pytest.raises(ValueError, match="no valid ring"):
        taught.teach({**env.aligned_observation(), "valid": np.array([0], np.int8)})


@pytest.mark.parametrize("name, config", CLASSICAL)
def test_bad_observations_never_give_non_finite_commands(name, config):
    env = PipeAlignEnv(**FAST)
    ctl = make_controller(name, env.rig_model(), config)
    obs, _ = env.reset(seed=0)
    ctl.act(obs)
    bad = [
        {**obs, "valid": np.array([0], np.int8)},
        {**obs, "ring_features": np.full(3, np.nan, np.float32), "centre_mm": np.full(2, np.nan)},
        {**obs, "centre_mm": np.array([np.inf, 0.0]), "valid": np.array([1], np.int8)},
    ]
    for o in bad * 30:
        assert np.all(np.isfinite(ctl.act(o)))


def test_mpc_falls_back_safely_and_flags_it():
    env = PipeAlignEnv(**FAST)
    ctl = make_controller("mpc", env.rig_model(), {"max_iterations": 1})
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        u = ctl.act(obs)
        obs, *_ = env.step(u)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 100.0)
    assert any(f.startswith("fallback") for f in ctl.flags())


def test_mpc_is_offset_free_under_a_ramp_disturbance():
    from pipealign.envs.world.scenario import Ramp
    sc = Scenario(id="ramp", initial_offset_mm=(20, 10),
                  disturbances=(Ramp(t_s=2.0, duration_s=8.0, delta_mm=(30.0, -20.0)),))
    t, err, *_ = episode("mpc", None, sc)
    assert err[(t > 10.5)].max() < 0.3  # the ramp has ended: no steady-state error


def test_oracle_bound_is_below_every_controller():
    rig = PipeAlignEnv(**FAST).rig_model()
    sset = random_scenarios(3, master_seed=11, horizon_s=12.0)
    for sc in sset.scenarios:
        onset = sc.disturbances[0].t_s
        n1, _ = min_settling_steps(sc.initial_offset_mm, rig.lunette, rig.dt_s,
                                   int(onset / rig.dt_s), 1.0)
        for name, config in CLASSICAL + [("time_optimal_oracle", {})]:
            t, err, *_ = episode(name, config, sc)
            s1 = settling_time(t, err, 0.0, onset)
            assert s1 >= n1 * rig.dt_s - 1e-9, (sc.id, name, s1, n1)


def test_relaxation_is_below_the_playable_plan_and_grid_independent():
    rig = PipeAlignEnv(**FAST).rig_model()
    relaxed, _ = min_settling_steps((-300, -250), rig.lunette, rig.dt_s, 375)
    exact, plan = min_settling_steps((-300, -250), rig.lunette, rig.dt_s, 375, mode="exact")
    assert relaxed <= exact <= relaxed + 5
    assert min_settling_steps((-300, -250), rig.lunette, rig.dt_s, 375, substeps=2)[0] == relaxed
    assert np.abs(plan).max() <= 100.0 + 1e-6
    with pytest.raises(ValueError, match="mode"):
        min_settling_steps((0, 0), rig.lunette, rig.dt_s, 10, mode="fast")
    assert math.isfinite(relaxed)


def test_model_features_are_zero_when_aligned():
    rig = PipeAlignEnv(**FAST).rig_model()
    np.testing.assert_allclose(model_features(rig)[:2], 0.0, atol=1e-12)
    assert model_features(rig)[2] == pytest.approx(math.atan2(610, 666))
    assert LaserPlane().distance_mm == 666


@pytest.mark.parametrize("name, config, message", [
    ("pid_pbvs", {"kp": 3}, "kp: acts only with gains 'manual', and gains is 'design'"),
    ("pid_pbvs", {"gains": "manual", "phase_margin_deg": 50},
     "phase_margin_deg: acts only with gains 'design'"),
    ("ibvs", {"gain": "design", "gain_zero": 3}, "gain_zero: acts only with gain 'adaptive'"),
    ("ibvs", {"broyden_beta": 0.5}, "broyden_beta: acts only with interaction 'broyden'"),
])
def test_a_field_the_chosen_mode_ignores_is_refused(name, config, message):
    from pipealign.controllers import controller_config

    with pytest.raises(ValueError, match=message):
        controller_config(name, config)


def test_the_exact_plans_search_from_a_guess_finds_what_bisection_from_zero_finds():
    """``min_settling_steps`` in ``exact`` mode starts from a guess near N (4-5 LPs, not 9-13);
    the playable plan's feasibility is monotone in N, so the least N and its plan are those
    of plain bisection over every N, to the bit, on lunettes with and without an acceleration
    limit, a command delay, a speed limit, a travel limit and the seed's move time."""
    from pipealign.controllers import oracle
    from pipealign.envs.rig import PRESETS, LunetteConfig

    nominal = PipeAlignEnv(**FAST).rig_model()
    heavy = nominal.lunette.model_copy(update={"accel_limit_mm_s2": 150.0, "tau_s": 1.5})
    delayed = nominal.lunette.model_copy(update={"command_delay_steps": 2, "speed_limit_mm_s": 80.0})
    lunettes = [(nominal.lunette, nominal.dt_s), (heavy, nominal.dt_s), (delayed, 0.08),
                (LunetteConfig(**PRESETS["seed"]["lunette"]), 0.01)]
    rng = np.random.default_rng(5)
    for lunette, dt in lunettes:
        for offset in [(-300.0, -250.0), (420.0, 0.0), (3.0, -2.0), (0.4, 0.1),
                       *map(tuple, rng.uniform(-400, 400, (2, 2)))]:
            max_steps = 60 if dt == 0.01 else 300
            tried = []

            def solve(n, offset=offset, lunette=lunette, dt=dt, tried=tried):
                tried.append(n)
                return oracle._feasible(offset, lunette, dt, n, 0.5, "exact", (0.0, 0.0), 1)

            lo, hi, best = -1, max_steps, solve(max_steps)  # the reference: no guess
            while best is not None and hi - lo > 1:
                mid = (lo + hi) // 2
                plan = solve(mid)
                lo, hi, best = (mid, hi, best) if plan is None else (lo, mid, plan)
            n, plan = min_settling_steps(offset, lunette, dt, max_steps, 0.5, "exact", (0.0, 0.0))
            assert n == (hi if best is not None else None), (lunette, offset)
            assert (plan is None and best is None) or np.array_equal(plan, best), (lunette, offset)
