import math

import control as ct
import numpy as np
import pytest

from pipealign.benchmarks.analysis import aggregate as A
from pipealign.benchmarks.analysis import metrics as M
from pipealign.benchmarks.analysis import stats as S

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


def test_settling_needs_the_dwell():
    """Back in the band 0.4 s before the segment ends: not shown to stay, censored."""
    e = np.where(T < 9.6, 5.0, 0.5)
    assert math.isnan(M.settling_time(T, e, 0.0, 10.01, 1.0, dwell_s=1.0))
    assert M.settling_time(T, e, 0.0, 10.01, 1.0, dwell_s=0.0) == pytest.approx(9.6)
    e = np.where(T < 9.0, 5.0, 0.5)  # exactly the dwell (to the segment's end) settles
    assert M.settling_time(T, e, 0.0, 10.0, 1.0, dwell_s=1.0) == pytest.approx(9.0)
    assert math.isnan(M.settling_time(T, e, 0.0, 10.0, 1.0, dwell_s=1.1))


def test_tracking_saturation_and_travel_margin():
    e = 0.5 + 0.5 * np.sin(2 * np.pi * T)  # a vibration between 0 and 1 mm
    rms, peak, share = M.tracking(T, e, [(2.0, 10.01)], band=0.5)
    inside = e[T >= 2.0]
    assert rms == pytest.approx(np.sqrt(np.mean(inside**2))) and peak == pytest.approx(inside.max())
    assert share == pytest.approx(np.mean(inside <= 0.5))
    assert all(math.isnan(v) for v in M.tracking(T, e, [(20.0, 30.0)], 1.0))
    u = np.zeros((10, 2))
    u[:3, 0] = 100.0
    u[3, 1] = -99.5  # within 1 % of the limit: at it (an MPC lands a solver's tolerance short)
    u[4, 0] = 98.9  # not
    assert M.saturation_share(u, 100.0) == pytest.approx(0.4)
    assert math.isnan(M.saturation_share(u, None))
    assert M.travel_margin_mm(np.array([[10.0, -400.0], [0.0, 0.0]]), 450.0) == pytest.approx(50.0)
    assert math.isnan(M.travel_margin_mm(np.zeros((3, 2)), None))


def test_censored_values_count_as_never_settling():
    x = S.censored([1.0, 2.0, np.nan, np.nan, np.nan])
    assert S.median(x) == math.inf  # more than half censored: not settled
    # The lower median: half censored is still a finite median (Kaplan-Meier's reading).
    assert S.median(S.censored([1.0, 2.0, 3.0, np.nan])) == pytest.approx(2.0)
    assert S.median(S.censored([1.0, 2.0, np.nan, np.nan])) == pytest.approx(2.0)
    assert S.median(np.array([np.inf, -np.inf, 1.0, 2.0])) == pytest.approx(1.0)  # never NaN
    assert math.isnan(S.median([1.0, np.nan])) and math.isnan(S.iqm([1.0, 2.0, 3.0, np.nan]))
    assert S.iqm(S.censored([1, 2, 3, 4, 5, 6, 7, np.nan])) == pytest.approx(4.5)
    assert S.iqm(S.censored([1, 2, np.nan, np.nan, np.nan, np.nan, 3, 4])) == math.inf
    assert S.settled_share(x) == pytest.approx(0.4)
    assert S.iqm([1, 2, 3, 4, 100, -100, 2.5, 3.5]) == pytest.approx(2.75)


def test_hierarchical_bootstrap_resamples_scenarios_then_seeds():
    rng = np.random.default_rng(0)
    g = rng.normal(3.0, 0.5, (30, 3))
    a = S.hierarchical_bootstrap([g], S.median, 1000, seed=5)
    assert a == S.hierarchical_bootstrap([g], S.median, 1000, seed=5)  # seeded
    assert a[1] < a[0] < a[2]
    # Seeds that agree within a scenario add no information: the interval is as wide as with
    # one seed per scenario, not sqrt(3) narrower as independent episodes would make it.
    tied = np.repeat(g[:, :1], 3, axis=1)
    one = S.hierarchical_bootstrap([g[:, :1]], np.mean, 2000, seed=1)
    three = S.hierarchical_bootstrap([tied], np.mean, 2000, seed=1)
    assert (three[2] - three[1]) == pytest.approx(one[2] - one[1], rel=0.25)
    # A censored tail reaches +inf without turning into NaN.
    c = S.censored(np.where(rng.random((10, 1)) < 0.45, np.nan, 2.0))
    est, lo, hi = S.hierarchical_bootstrap([c], S.median, 500, seed=2)
    assert not any(math.isnan(v) for v in (est, lo, hi)) and hi == math.inf


def test_paired_comparison_has_one_pair_per_scenario():
    rng = np.random.default_rng(3)
    base = rng.normal(3.0, 0.5, (100, 1))
    ppo = base + rng.normal(0.4, 0.1, (100, 3))  # three training seeds
    cmp = S.paired_comparison(ppo, base, 1000, seed=1)
    assert cmp["pairs"] == 100
    assert cmp["median_difference"] == pytest.approx(0.4, abs=0.05)
    assert cmp["wilcoxon_p"] < 1e-6
    # Censoring: one censored side is a loss of +inf, both censored a tie.
    d = S.paired_differences(np.array([np.inf, np.nan, 1.0]), np.array([2.0, np.inf, np.nan]))
    assert d[0] == math.inf and d[1] == 0.0 and d[2] == -math.inf
    assert math.isnan(S.paired_comparison(ppo, base, 200, seed=1, test=False)["wilcoxon_p"])
    # A settles where B does not and the reverse: the interval stays defined.
    mixed = S.paired_comparison(np.array([[np.inf], [1.0], [2.0], [3.0]]),
                                np.array([[1.0], [np.inf], [2.5], [2.9]]), 500, seed=0)
    assert not any(math.isnan(v) for v in mixed["median_difference_ci"])
    # One seed of three never settling does not censor the scenario (the median over seeds).
    one_bad = np.column_stack([base[:, 0] - 0.3, base[:, 0] - 0.3, np.full(100, np.nan)])
    assert S.paired_comparison(one_bad, base, 200, seed=1)["median_difference"] == pytest.approx(-0.3)


def test_holm_correction():
    adj = S.holm([0.01, 0.04, 0.03, np.nan])
    assert adj[:3] == pytest.approx([0.03, 0.06, 0.06]) and math.isnan(adj[3])


def test_normalized_scores_and_probability_of_improvement():
    assert A.segment_score(4.0, 3.0) == pytest.approx(0.75)
    assert A.segment_score(math.nan, 3.0) == 0.0 and A.segment_score(math.inf, 3.0) == 0.0
    assert A.segment_score(2.9, 3.0) == 1.0  # capped at the bound
    a = [np.full((20, 1), 0.9)]
    b = [np.full((20, 1), 0.5)]
    p, lo, hi = A.probability_of_improvement(a, b, 500, seed=0)
    assert p == 1.0 and lo == 1.0
    assert A.probability_of_improvement(b, b, 200, seed=0)[0] == 0.5
    prof = A.performance_profile(a + b, np.array([0.0, 0.6, 0.95]))
    assert prof == pytest.approx([1.0, 0.5, 0.0])


def test_wilcoxon_p_is_given_only_where_it_can_reach_five_percent():
    # 5 pairs all one way: the exact test's least p (2 / 32) is above 0.05, so none is given;
    # 6 such pairs reach 2 / 64 = 0.031.
    five = S.paired_comparison(np.arange(1.0, 6.0)[:, None] + 1.0, np.arange(1.0, 6.0)[:, None], 100, seed=1)
    assert five["pairs"] == 5 and math.isnan(five["wilcoxon_p"])
    six = S.paired_comparison(np.arange(1.0, 7.0)[:, None] * 1.5, np.arange(1.0, 7.0)[:, None], 100, seed=1)
    assert six["wilcoxon_p"] == pytest.approx(2 / 64)
