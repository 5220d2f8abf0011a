import numpy as np
import pytest

from pipealign.envs.sensing.circlefit import geometric, kasa, robust_fit, taubin


def circle_points(n, centre=(12.0, -7.0), r=610.0, arc=(0, 2 * np.pi), noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(*arc, n)
    p = np.column_stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)])
    return p + noise * rng.standard_normal(p.shape)


@pytest.mark.parametrize("fit", [kasa, taubin])
def test_algebraic_fits_are_exact_on_clean_data(fit):
    c, r = fit(circle_points(50))
    assert c == pytest.approx([12.0, -7.0], abs=1e-8) and r == pytest.approx(610.0, abs=1e-8)


def test_taubin_is_less_biased_than_kasa_on_a_short_noisy_arc():
    kasa_r, taubin_r = [], []
    for seed in range(40):
        p = circle_points(60, arc=(0, np.pi / 3), noise=3.0, seed=seed)
        kasa_r.append(kasa(p)[1])
        taubin_r.append(taubin(p)[1])
    assert abs(np.mean(taubin_r) - 610) < abs(np.mean(kasa_r) - 610)


def test_geometric_refinement_converges_from_a_poor_start():
    p = circle_points(200, noise=0.2)
    c, r = geometric(p, np.array([60.0, 40.0]), 500.0)
    assert c == pytest.approx([12.0, -7.0], abs=0.05) and r == pytest.approx(610.0, abs=0.05)


def test_robust_fit_rejects_outliers_and_reports_them():
    p = circle_points(400, noise=0.3)
    rng = np.random.default_rng(3)
    bad = rng.choice(400, 120, replace=False)  # 30 % outliers
    p[bad] = rng.uniform(-300, 300, (120, 2))
    fit = robust_fit(p)
    assert fit.centre == pytest.approx([12.0, -7.0], abs=0.1)
    assert fit.radius == pytest.approx(610.0, abs=0.1)
    assert not fit.inliers[bad].any()
    assert fit.inliers.sum() >= 270
    assert fit.residual_rms == pytest.approx(0.3, rel=0.25)


def test_robust_fit_on_a_partial_ring():
    p = circle_points(150, arc=(0.3, 0.3 + 2 * np.pi / 3), noise=0.3)
    fit = robust_fit(p)
    assert fit.centre == pytest.approx([12.0, -7.0], abs=1.5)
    assert fit.radius == pytest.approx(610.0, abs=1.5)


def test_robust_fit_ignores_nan_points_and_needs_enough_points():
    p = circle_points(30)
    p[5] = np.nan
    fit = robust_fit(p)
    assert not fit.inliers[5] and fit.inliers.sum() == 29
    assert robust_fit(circle_points(4), min_points=5) is None
