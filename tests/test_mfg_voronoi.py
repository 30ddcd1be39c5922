"""Voronoi-cell Gaussian probabilities against SciPy's multivariate normal CDF and Monte Carlo."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal, norm

from minlqg_env.mfg.voronoi import VoronoiCells, log_bivariate_ndtr, log_diff_ndtr


def test_log_diff_ndtr_matches_direct_and_stays_finite_in_tails():
    a = np.array([-1.0, 0.5, 8.0, -40.0, 30.0])
    b = np.array([1.0, 2.0, 9.0, -39.0, np.inf])
    direct = np.log(norm.cdf(b[:2]) - norm.cdf(a[:2]))
    out = log_diff_ndtr(a, b)
    assert np.allclose(out[:2], direct)
    assert np.all(np.isfinite(out))
    # upper tail: P(8 < Z < 9) = sf(8) - sf(9)
    assert out[2] == pytest.approx(np.log(norm.sf(8.0) - norm.sf(9.0)), rel=1e-10)
    # far lower tail, through the asymptotic log-CDF
    assert out[3] == pytest.approx(norm.logcdf(-39.0) + np.log1p(-np.exp(norm.logcdf(-40.0) - norm.logcdf(-39.0))))


@pytest.mark.parametrize("rho", [-0.9, -0.3, 0.0, 0.5, 0.95])
def test_log_bivariate_ndtr_matches_scipy(rho):
    rng = np.random.default_rng(1)
    h, k = rng.normal(0, 1.5, 40), rng.normal(0, 1.5, 40)
    mvn = multivariate_normal(mean=[0, 0], cov=[[1, rho], [rho, 1]])
    ref = np.array([mvn.cdf([a, b]) for a, b in zip(h, k, strict=True)])
    assert np.allclose(np.exp(log_bivariate_ndtr(h, k, rho)), ref, atol=2e-6)


def test_log_bivariate_ndtr_tail_is_finite_and_close_to_product_bound():
    h = np.array([-12.0, -30.0])
    k = np.array([-11.0, 2.0])
    out = log_bivariate_ndtr(h, k, 0.2)
    assert np.all(np.isfinite(out))
    # with h very negative, P ~ Phi(h) * P(Z2 <= k | Z1 <= h); bounded above by log Phi(min)
    assert np.all(out <= np.minimum(norm.logcdf(h), norm.logcdf(k)) + 1e-9)
    assert out[1] == pytest.approx(norm.logcdf(-30.0), abs=1e-6)  # Z2 <= 2 is almost sure there


@pytest.mark.parametrize(
    "dest",
    [np.array([[0.0, 0.0], [3.0, 1.0]]),  # l = 2: normal CDF
     np.array([[0.0, 0.0], [3.0, 1.0], [-1.0, 2.5]]),  # l = 3: Owen's T
     np.array([[0.0, 0.0], [3.0, 1.0], [-1.0, 2.5], [1.0, -2.0]])],  # l = 4: QMC
    ids=["l2", "l3", "l4-qmc"],
)
def test_cell_probabilities_match_monte_carlo(dest):
    M = np.array([[2.0, 0.3], [0.3, 1.0]])
    cells = VoronoiCells(dest, M, qmc_points=8192, seed=3)
    cov = np.array([[1.2, 0.4], [0.4, 0.8]])
    base = np.array([[0.5, 0.5], [1.0, -0.5], [-0.3, 1.5]])
    shifts = np.zeros((dest.shape[0], 2))
    logp = cells.log_probabilities(base[None], shifts[None], cov[None])[0]
    rng = np.random.default_rng(0)
    n = 400_000
    y = rng.multivariate_normal(np.zeros(2), cov, size=n)
    for i, b in enumerate(base):
        frac = np.bincount(cells.cell_of(y + b), minlength=dest.shape[0]) / n
        se = np.sqrt(frac * (1 - frac) / n)
        tol = 5 * se + (3.0 / 8192 if dest.shape[0] >= 4 else 0.0)
        assert np.all(np.abs(np.exp(logp[i]) - frac) <= tol), (np.exp(logp[i]), frac)
        assert np.exp(logp[i]).sum() == pytest.approx(1.0, abs=1e-6 if dest.shape[0] < 4 else 3e-3)


def test_interval_cells_in_one_dimension_any_l():
    dest = np.array([[5.0], [-4.0], [0.0], [9.0]])
    cells = VoronoiCells(dest, np.array([[3.0]]))
    assert cells.method == "interval"
    assert np.allclose(cells.lower, [2.5, -np.inf, -2.0, 7.0]) and np.allclose(cells.upper, [7.0, -2.0, 2.5, np.inf])
    mu, s = 1.0, 2.0
    logp = cells.log_probabilities(np.array([[[mu]]]), np.zeros((1, 4, 1)), np.array([[[s * s]]]))[0, 0]
    ref = norm.cdf((cells.upper - mu) / s) - norm.cdf((cells.lower - mu) / s)
    assert np.allclose(np.exp(logp), ref) and np.exp(logp).sum() == pytest.approx(1.0)


def test_zero_covariance_gives_the_indicator():
    cells = VoronoiCells(np.array([[-1.0], [1.0]]), np.eye(1))
    logp = cells.log_probabilities(np.array([[[-0.2], [0.4]]]), np.zeros((1, 2, 1)), np.zeros((1, 1, 1)))[0]
    assert np.array_equal(np.exp(logp), [[1.0, 0.0], [0.0, 1.0]])
