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
    [
        np.array([[0.0, 0.0], [3.0, 1.0]]),  # l = 2: normal CDF
        np.array([[0.0, 0.0], [3.0, 1.0], [-1.0, 2.5]]),  # l = 3: Owen's T
        np.array([[0.0, 0.0], [3.0, 1.0], [-1.0, 2.5], [1.0, -2.0]]),
    ],  # l = 4: QMC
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


DEST3 = np.array([[4.0, 0.0, 0.0], [-2.0, 3.5, 0.0], [-2.0, -3.5, 0.0], [0.0, 0.0, 4.0], [0.5, 0.5, -4.0]])
M3 = np.array([[1.0, 0.2, 0.0], [0.2, 1.5, 0.1], [0.0, 0.1, 0.8]])


@pytest.mark.parametrize("scale", [0.3, 1.0, 2.5], ids=["tight", "unit", "wide"])
def test_l5_n3_cell_probabilities_match_monte_carlo(scale):
    """n = 3, l = 5: exact branches (one or two active faces) and the conditional RQMC (three or more)
    against plain Monte Carlo, which decides the cell of each sample by the M-distances (cell_of)."""
    cells = VoronoiCells(DEST3, M3, seed=2)
    cov = scale**2 * np.array([[1.0, 0.3, -0.2], [0.3, 0.8, 0.1], [-0.2, 0.1, 1.2]])
    # deep inside, near one face, near an edge, near a vertex and far outside
    base = np.array([[3.0, 0.2, 0.1], [1.0, 1.5, 0.0], [0.3, 0.4, 2.0], [0.2, 0.1, 0.3], [-6.0, 8.0, 9.0]])
    rng = np.random.default_rng(5)
    shifts = rng.normal(0.0, 0.3, size=(5, 3))
    logp = cells.log_probabilities(base[None], shifts[None], cov[None])[0]
    assert np.all(np.isfinite(logp)) and np.all(logp <= 1e-12)
    n = 200_000
    y = rng.multivariate_normal(np.zeros(3), cov, size=n)
    for i, b in enumerate(base):
        for j in range(5):
            frac = np.mean(cells.cell_of(y + b + shifts[j]) == j)
            se = np.sqrt(max(frac * (1 - frac), 1e-6) / n)
            assert abs(np.exp(logp[i, j]) - frac) <= 5 * se + 2e-3, (scale, i, j, np.exp(logp[i, j]), frac)


def test_l5_n3_branches_are_all_exercised_and_the_rqmc_one_is_seeded():
    cells = VoronoiCells(DEST3, M3, seed=0)
    L = np.linalg.cholesky(np.eye(3))
    j = 0
    G = cells.normals[j] @ L
    unit = G / np.linalg.norm(G, axis=1)[:, None]
    a = np.array(
        [
            [9.0, 9.0, 9.0, 9.0],
            [0.5, 9.0, 9.0, 9.0],
            [0.5, -0.2, 9.0, 9.0],
            [0.5, 0.1, 0.3, 9.0],
            [0.5, 0.1, 0.3, 0.2],
            [-40.0, 0.1, 0.3, 0.2],
        ]
    )
    out = cells._log_polyhedron(a.T, unit)
    assert out[0] == 0.0
    assert out[1] == pytest.approx(norm.logcdf(0.5), rel=1e-12)
    rho = unit[0] @ unit[1]
    ref2 = multivariate_normal(mean=[0, 0], cov=[[1, rho], [rho, 1]]).cdf([0.5, -0.2])
    assert np.exp(out[2]) == pytest.approx(ref2, abs=2e-6)
    z = np.random.default_rng(1).standard_normal((400_000, 3))
    for i in (3, 4):
        frac = np.mean(np.all(z @ unit.T <= a[i], axis=1))
        assert abs(np.exp(out[i]) - frac) < 5 * np.sqrt(frac * (1 - frac) / z.shape[0]) + 2e-3
    assert np.isfinite(out[5]) and out[5] < norm.logcdf(-40.0) + 1e-9  # far tail: finite, below one face's bound
    other = VoronoiCells(DEST3, M3, seed=1)._log_polyhedron(a.T, unit)
    assert np.array_equal(out, cells._log_polyhedron(a.T, unit))
    assert np.array_equal(out[:3], other[:3]) and not np.array_equal(out[3:5], other[3:5])


def test_l5_n3_zero_covariance_gives_the_indicator():
    cells = VoronoiCells(DEST3, M3)
    base = np.array([[3.0, 0.2, 0.1], [-1.5, 2.5, 0.2], [0.1, 0.0, 3.0]])
    logp = cells.log_probabilities(base[None], np.zeros((1, 5, 3)), np.zeros((1, 3, 3)))[0]
    assert np.array_equal(np.exp(logp), np.eye(5)[cells.cell_of(base)])


def test_the_fast_normal_cdf_of_the_qmc_rule_matches_scipy_in_both_tails():
    from scipy.special import ndtr

    from minlqg_env.mfg.voronoi import _fast_ndtr

    h = np.concatenate([np.linspace(-37.5, 9.0, 200_001), [-np.inf, np.inf, 0.0]])
    ref, got = ndtr(h), _fast_ndtr(h)
    np.testing.assert_allclose(got, ref, rtol=3e-6, atol=0)  # relative, so the lower tail is right too
    np.testing.assert_allclose(got, ref, atol=3.5e-7)
    assert got[-3] == 0.0 and got[-2] == 1.0 and np.all(np.diff(got[:-3]) >= -2.3e-16)  # monotone up to rounding


def test_the_single_precision_qmc_agrees_with_double_and_redoes_the_far_tail(monkeypatch):
    import minlqg_env.mfg.voronoi as voronoi

    cells = VoronoiCells(DEST3, M3, seed=0)
    G = cells.normals[0]
    unit = G / np.linalg.norm(G, axis=1)[:, None]
    rng = np.random.default_rng(3)
    a = rng.uniform(-1.0, 2.0, size=(400, 4))  # every face active: the QMC rule
    a[:50, 0] = rng.uniform(-14.0, -12.0, size=50)  # probabilities ~1e-33..1e-44: below single precision's range
    mixed = cells._log_qmc(a, unit)
    monkeypatch.setattr(voronoi, "_SINGLE_FLOOR", np.inf)  # everything in double precision
    double = cells._log_qmc(a, unit)
    np.testing.assert_allclose(mixed[50:], double[50:], rtol=0, atol=2e-5)  # log: relative 2e-5
    np.testing.assert_array_equal(mixed[:50], double[:50])  # the far tail was redone in double
    assert np.all(double[:50] < np.log(1e-30)) and np.all(np.isfinite(double[:50]))
    monkeypatch.setattr(voronoi, "_SINGLE_FLOOR", 0.0)  # never redone: single precision alone loses them
    assert not np.allclose(cells._log_qmc(a, unit)[:50], double[:50], rtol=0, atol=1e-3)


def test_the_fast_normal_cdf_in_single_precision_is_clipped_where_it_would_go_subnormal():
    from scipy.special import ndtr

    from minlqg_env.mfg.voronoi import _fast_ndtr

    h = np.linspace(-20.0, 20.0, 40_001)
    got = _fast_ndtr(h.astype(np.float32))
    assert got.dtype == np.float32
    inside = np.abs(h) <= 12.5
    np.testing.assert_allclose(got[inside], ndtr(h[inside]), rtol=3e-5, atol=0)  # float32: h^2 / 2 rounds
    below = h < -12.5
    assert np.all(got[below] == got[np.argmin(np.abs(h + 12.5))]) and np.all(got[below] < 4e-36)
    assert np.all(got[h > 12.5] == 1.0)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("neg_rows", [0, 1, 2])
def test_the_qmc_kernel_matches_a_direct_broadcast_evaluation(dtype, neg_rows):
    from scipy.special import ndtr

    from minlqg_env.mfg.voronoi import _qmc_mean

    rng = np.random.default_rng(7)
    d, N, P = 4, 700, 64  # 700 agents: several blocks of the kernel, the last one partial
    alpha = rng.uniform(-2.0, 3.0, size=(d, N))
    alpha[rng.integers(d, size=N // 3), np.arange(N // 3)] = np.inf  # dropped faces
    omega = rng.standard_normal((d, P))
    neg, pos = np.arange(neg_rows), np.arange(neg_rows, d)
    if neg_rows:
        alpha[neg] = -np.abs(alpha[neg])  # lower ends: dropped ones are -inf
    diff = alpha[:, :, None] - omega[:, None, :]  # (d, N, P)
    hi = diff[pos].min(axis=0)
    lo = diff[neg].max(axis=0) if neg_rows else np.full_like(hi, -np.inf)
    ref = np.clip(ndtr(hi) - ndtr(lo), 0.0, None).mean(axis=1)
    got = _qmc_mean(alpha.astype(dtype), omega.astype(dtype), pos, neg)
    assert got.dtype == np.float64
    tol = 3e-6 if dtype == np.float64 else 3e-5
    np.testing.assert_allclose(got, ref, rtol=tol, atol=1e-7)
