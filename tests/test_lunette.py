import math

import numpy as np
import pytest

from pipealign.envs.world.lunette import PRESETS, Lunette, LunetteConfig, lag_step


def run(cfg: LunetteConfig, commands, dt):
    plant = Lunette(cfg)
    plant.reset((0.0, 0.0), np.random.default_rng(0))
    out = []
    for c in commands:
        plant.step(c, dt)
        out.append(plant.output.copy())
    return np.array(out), plant


QUIET = dict(speed_noise_mm_s=0.0, travel_limit_mm=None)


def test_lag_matches_the_closed_form():
    cfg = LunetteConfig(tau_s=0.05, accel_limit_mm_s2=None, speed_limit_mm_s=None, **QUIET)
    pos, _ = run(cfg, [(40.0, -20.0)] * 50, 0.01)
    t = 0.5
    expected = 40.0 * (t - 0.05 * (1 - math.exp(-t / 0.05)))
    assert pos[-1, 0] == pytest.approx(expected, rel=1e-12)
    assert pos[-1, 1] == pytest.approx(-expected / 2, rel=1e-12)


@pytest.mark.parametrize("accel", [None, 500.0, 80.0])
def test_result_does_not_depend_on_the_control_period(accel):
    cfg = LunetteConfig(accel_limit_mm_s2=accel, **QUIET)
    coarse, _ = run(cfg, [(100.0, 60.0)] * 25, 0.04)
    fine, _ = run(cfg, [(100.0, 60.0)] * 200, 0.005)
    np.testing.assert_allclose(coarse[-1], fine[-1], rtol=1e-9)


def test_speed_and_acceleration_limits_hold():
    cfg = LunetteConfig(**QUIET)  # 100 mm/s, 500 mm/s^2
    plant = Lunette(cfg)
    plant.reset((0, 0), np.random.default_rng(0))
    speeds = []
    for _ in range(100):
        plant.step((1000.0, -1000.0), 0.01)
        speeds.append(plant.speed.copy())
    speeds = np.array(speeds)
    assert np.abs(speeds).max() <= 100.0 + 1e-9
    assert np.abs(np.diff(speeds, axis=0)).max() <= 500.0 * 0.01 + 1e-9
    assert speeds[-1, 0] == pytest.approx(100.0, abs=1e-3)


def test_travel_limit_stops_the_axis():
    cfg = LunetteConfig(travel_limit_mm=50.0, speed_noise_mm_s=0.0)
    pos, plant = run(cfg, [(100.0, 0.0)] * 100, 0.02)
    assert pos[:, 0].max() == pytest.approx(50.0)
    assert plant.at_travel_limit


def test_deadband_and_backlash():
    cfg = LunetteConfig(tau_s=0.0, accel_limit_mm_s2=None, deadband_mm_s=2.0, backlash_mm=1.0,
                        **QUIET)
    pos, _ = run(cfg, [(1.5, 0.0)] * 10, 0.1)
    assert np.all(pos == 0.0)  # inside the deadband
    pos, plant = run(cfg, [(10.0, 0.0)] * 10 + [(-10.0, 0.0)] * 1, 0.1)
    # Motor at 10 mm; the pipe lags by half the play. Reversing 1 mm first closes the play.
    assert pos[9, 0] == pytest.approx(9.5)
    assert plant.position[0] == pytest.approx(9.0) and pos[10, 0] == pytest.approx(9.5)


def test_seed_preset_is_a_delayed_pure_integrator_moving_for_the_servers_frame():
    cfg = LunetteConfig(**PRESETS["seed"]["lunette"])
    pos, _ = run(cfg, [(10.0, -5.0), (0.0, 0.0), (0.0, 0.0)], 0.01)
    np.testing.assert_allclose(pos[0], [0, 0])  # applied one sample late
    # A command moves the rig for one frame of the seed's server, 1/60 s, not the 0.01 s period.
    np.testing.assert_allclose(pos[1], [10 / 60, -5 / 60])
    np.testing.assert_allclose(pos[2], [10 / 60, -5 / 60])
    without = LunetteConfig(**{**PRESETS["seed"]["lunette"], "move_time_s": None})
    pos, _ = run(without, [(10.0, -5.0), (0.0, 0.0)], 0.01)
    np.testing.assert_allclose(pos[1], [0.1, -0.05])


def test_a_fixed_move_time_needs_an_ideal_speed_loop():
    with pytest.raises(ValueError, match="move_time_s: .* needs tau_s = 0, got 0.05"):
        LunetteConfig(move_time_s=1 / 60)


def test_motor_noise_comes_from_the_given_stream():
    cfg = LunetteConfig(speed_noise_mm_s=1.0)
    a, b = Lunette(cfg), Lunette(cfg)
    for p in (a, b):
        p.reset((0, 0), np.random.default_rng(5))
        for _ in range(20):
            p.step((3.0, 3.0), 0.02)
    np.testing.assert_array_equal(a.position, b.position)


def test_rate_limited_lag_phase():
    v, d = lag_step(0.0, 100.0, 0.05, 500.0, 0.1)
    assert v == pytest.approx(50.0) and d == pytest.approx(2.5)  # still ramping at 500 mm/s^2


def test_bad_lunette_config_names_the_field():
    with pytest.raises(ValueError, match="speed_limit_mm_s"):
        LunetteConfig(speed_limit_mm_s=-1)
    with pytest.raises(ValueError, match="tau_s"):
        LunetteConfig(tau_s=0.0)
