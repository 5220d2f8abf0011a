import math

import control as ct
import numpy as np
import pytest

from pipealign.benchmarks import metrics as M
from pipealign.benchmarks.stats import bootstrap_ci, iqm, paired_comparison

DT = 0.02
T = np.arange(1, 501) * DT


def test_settling_time_on_hand_made_signals():
    e = np.where(T < 2.0, 10.0, 0.5)
    assert M.settling_time(T, e, 0.0, 10.0, band=1.0) == pytest.approx(2.0)
    # A late excursion resets it; the band's edge counts as inside.
    e2 = e.copy()
    e2[(T > 5.0) & (T < 5.5)] = 1.5
    assert M.settling_time(T, e2, 0.0, 10.0) == pytest.approx(5.5)
    e3 = e.copy()
    e3[T > 6] = 1.0
    assert M.settling_time(T, e3, 0.0, 10.0) == pytest.approx(2.0)
    # Never settles: censored.
    assert math.isnan(M.settling_time(T, np.full_like(T, 3.0), 0.0, 10.0))
    assert math.isnan(M.settling_time(T, e, 20.0, 30.0))  # an empty segment
    # A segment starting at a disturbance's onset is measured from there.
    e4 = np.where((T >= 6.0) & (T < 7.0), 50.0, 0.2)
    assert M.settling_time(T, e4, 6.0, 10.01) == pytest.approx(1.0)
    assert M.settling_time(T, e4, 0.0, 6.0) == pytest.approx(T[0])


def test_two_percent_settling_matches_python_control():
    sys = ct.tf([1.0], [0.4, 1.0]) * ct.tf([1.0], [0.05, 1.0])  # lag + lag
    t = np.arange(0, 5, 0.001)
    _, y = ct.step_response(sys, t)
    info = ct.step_info(y, t, SettlingTimeThreshold=0.02)
    error = np.abs(1.0 - y)  # the error to the final value
    ours = M.settling_time_2pct(t, error, 0.0, 5.0)
    assert ours == pytest.approx(info["SettlingTime"], abs=2e-3)
    assert M.rise_time(t, error, 0.0, 5.0) == pytest.approx(info["RiseTime"], abs=2e-3)


def test_overshoot_iae_effort_and_travel():
    xy = np.column_stack([np.linspace(-10, 2, 7), np.zeros(7)])
    t = np.arange(1, 8) * 0.1
    assert M.overshoot_mm(t, xy, 0.0, 1.0) == pytest.approx(2.0)
    assert M.overshoot_mm(t[:5], xy[:5], 0.0, 1.0) == pytest.approx(0.0)
    e = np.ones(10)
    tt = np.arange(10) * 0.1
    assert M.iae(tt, e, 0.0, 1.0, 0.1) == pytest.approx(1.0)
    assert M.itae(tt, e, 0.0, 1.0, 0.1) == pytest.approx(0.45)
    assert M.rmse(tt, 2 * e, 0.0, 1.0) == pytest.approx(2.0)
    assert M.control_effort(np.full((10, 2), 3.0), 0.1) == pytest.approx(18.0)
    assert M.actuator_travel_mm(np.array([[0, 0], [3, 4], [3, 4]])) == pytest.approx(5.0)
    mean, peak = M.steady_state(T, np.where(T > 9.0, 0.3, 5.0), 0.0, 10.01, 1.0)
    assert mean == pytest.approx(0.3) and peak == pytest.approx(0.3)
    bias = M.measurement_bias_mm(T, np.full((500, 2), 1.0), np.zeros((500, 2)), np.ones(500),
                                 0.0, 10.01, 1.0)
    assert bias == pytest.approx(math.sqrt(2))


def test_statistics_are_seeded_and_sane():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 0.5, 40)
    a = bootstrap_ci(x, np.median, 1000, seed=5)
    b = bootstrap_ci(x, np.median, 1000, seed=5)
    assert a == b and a[0] < np.median(x) < a[1]
    assert iqm([1, 2, 3, 4, 100, -100, 2.5, 3.5]) == pytest.approx(2.75)
    cmp = paired_comparison(x + 0.5, x, 1000, seed=1)
    assert cmp["median_difference"] == pytest.approx(0.5)
    assert cmp["pairs"] == 40
    cmp = paired_comparison(x + rng.normal(0.4, 0.1, 40), x, 1000, seed=1)
    assert cmp["wilcoxon_p"] < 1e-6
