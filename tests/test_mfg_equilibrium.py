"""Mean paths, the map F and its fixed points against independent computations and the paper."""

import numpy as np
import pytest
from scipy.integrate import solve_bvp
from scipy.optimize import root

from minlqg_env import AgentType, MinLQGParams, preset
from minlqg_env.mfg import (
    ConvergenceError,
    RiccatiBlowUpError,
    best_response,
    choice_map,
    find_equilibria,
    mean_path,
    solve_equilibrium,
)
from minlqg_env.mfg import equilibrium as equilibrium_module
from minlqg_env.mfg.equilibrium import default_starts
from minlqg_env.mfg.fokker_planck import solve_fokker_planck
from minlqg_env.mfg.particles import simulate_particles
from minlqg_env.mfg.riccati import stacked_matrices

HETERO = preset("hetero-2")

SIGMAS = 4
"""Standard errors allowed to a Monte Carlo estimate (a false alarm once in ~16 000 checks)."""
PARTICLE_BIAS = 3e-3
"""The O(dt) bias of F by particles with 200 zero-order-hold steps (the control held from the step start),
measured against the exact (Gibbs) F: 5e-4 or less on paper(), Q=10, A=-10, sigma=1e-3 (within one SE of
400 000 particles), 2e-3 on planar-3 (100 000 particles)."""
MEAN_BIAS = 0.02
"""The same bias on the particle mean against xbar^Lambda (destinations at +-10, so 1e-3 of the spread)."""
GIBBS_VS_FP = 5e-4
"""The default Fokker-Planck solve (200 steps, 6 cells per width) against the exact (Gibbs) F on smooth games
(measured <= 2.2e-4: paper(), Q=10 sigma=3, hetero-2)."""
FIXED_POINT_SHIFT = 3e-3
"""A fixed point moves by the error of F divided by |1 - G'(r)|: the Q = 25 fixed points by Gibbs and by the
default Fokker-Planck differ by up to 1.3e-3 (measured)."""
GIBBS_VS_FINE_FP = 1e-4
"""Fokker-Planck with 800 steps and 12 cells per width against Gibbs (measured <= 5.5e-5: first order in dt)."""
GIBBS_VS_STEEP_FP = 3e-3
"""sigma = 1e-3 (w nearly a step in x0): the FP grid error is larger (measured 2e-3 at the default, 2.4e-4 at
800 steps and 12 cells per width)."""


@pytest.mark.parametrize(
    "params, cdm", [(MinLQGParams.paper(Q=10.0), [[0.3, 0.7]]), (HETERO, [[0.2, 0.8], [0.7, 0.3]])], ids=["k1", "k2"]
)
def test_mean_path_solves_the_forward_backward_equations(params, cdm):
    """xbar^Lambda (eq: x-lambda def) against a BVP solver on (MF-1)-(MF-2) with q(T) = M(X(T) - (Lambda x I)p)."""
    mats = stacked_matrices(params)
    A, S, QL, M, P1 = mats["A"], mats["S"], mats["Q"] @ mats["L"], mats["M"], mats["P1"]
    d = A.shape[0]
    X0 = np.tile(params.initial_mean, params.k)
    c = (np.asarray(cdm) @ params.destinations).ravel()

    def rhs(_t, y):
        X, q = y[:d], y[d:]
        return np.vstack([A @ X - S @ q, -A.T @ q - QL @ X])

    def bc(ya, yb):
        return np.concatenate([ya[:d] - X0, yb[d:] - M @ (yb[:d] - c)])

    t = np.linspace(0, params.horizon, 400)
    sol = solve_bvp(rhs, bc, t, np.zeros((2 * d, t.size)), tol=1e-8, max_nodes=100_000)
    assert sol.success
    ts = np.linspace(0, params.horizon, 21)
    path = mean_path(params, cdm)
    assert np.allclose(path(ts), (P1 @ sol.sol(ts)[:d]).T, atol=1e-5)
    assert np.allclose(path.per_type(ts), sol.sol(ts)[:d].T.reshape(-1, params.k, params.n), atol=1e-5)


def test_mean_path_is_affine_in_lambda_and_starts_at_the_initial_mean():
    params = MinLQGParams.paper()
    ts = np.linspace(0, 2, 9)
    a, b = mean_path(params, [[1.0, 0.0]])(ts), mean_path(params, [[0.0, 1.0]])(ts)
    assert np.allclose(mean_path(params, [[0.25, 0.75]])(ts), 0.25 * a + 0.75 * b)
    assert np.allclose(a[0], params.initial_mean)
    assert mean_path(params, [0.5, 0.5])(1.0).shape == (1,)


@pytest.mark.parametrize(
    "Q, sigma, reported",
    [(0.1, 1.5, 0.39), (10.0, 1.5, 0.2), (20.0, 1.5, 0.02), (20.0, 3.0, 0.28), (20.0, 5.0, 0.46)],
)
def test_paper_section_v_numbers(Q, sigma, reported):
    eq = solve_equilibrium(MinLQGParams.paper(Q=Q, sigma=sigma))
    assert eq.cdm[0, 0] == pytest.approx(reported, abs=0.01)
    assert eq.residual < 1e-5
    assert np.allclose(eq.cdm.sum(axis=1), 1.0)


def test_three_equilibria_for_strong_coupling():
    eqs = find_equilibria(MinLQGParams.paper(Q=25.0))
    r = [e.cdm[0, 0] for e in eqs]
    assert len(eqs) == 3 and r == sorted(r)
    assert r[0] < 0.1 and r[2] > 0.9 and 0.2 < r[1] < 0.8  # two near consensus, one split
    assert all(e.residual < 1e-5 for e in eqs)
    assert len(find_equilibria(MinLQGParams.paper(Q=0.1))) == 1


def test_fokker_planck_conserves_mass_and_stays_non_negative():
    for params in (MinLQGParams.paper(Q=20.0), MinLQGParams.paper(M=1e4, sigma=0.5)):
        br = best_response(params, mean_path(params, [[0.4, 0.6]]))
        fp = solve_fokker_planck(br, n_steps=100, snapshot_times=(0.5, 1.9))
        assert np.allclose(fp.masses.sum(axis=1), 1.0, atol=1e-12)
        assert fp.masses.min() >= 0.0
        assert np.allclose(fp.times, [0.0, 0.5, 1.0, 1.9, 2.0])


def test_fokker_planck_matches_particles_within_sampling_error():
    params = MinLQGParams.paper(Q=10.0)
    br = best_response(params, mean_path(params, [[0.35, 0.65]]))
    fp = solve_fokker_planck(br).interval_probabilities(br.cells.lower, br.cells.upper)
    n = 40_000
    ps = simulate_particles(br, n_particles=n, n_steps=200, seed=5)
    frac = ps.cell_fractions(br)
    se = np.sqrt(frac[0] * (1 - frac[0]) / n)
    assert abs(fp[0] - frac[0]) < SIGMAS * se + PARTICLE_BIAS  # sampling error plus the O(dt) bias of 200 steps
    # and the two methods of choice_map agree the same way
    F_fp = choice_map(params, [[0.35, 0.65]])
    assert F_fp[0, 0] == pytest.approx(fp[0], abs=1e-12)


def test_equilibrium_mean_path_is_reproduced_by_best_responding_particles():
    eq = solve_equilibrium(MinLQGParams.paper())
    ps = simulate_particles(eq.best_response(0), n_particles=20_000, n_steps=200, seed=1, snapshot_times=(0.5, 1.0))
    se = ps.states.std(axis=1)[:, 0] / np.sqrt(20_000)
    assert np.all(np.abs(ps.states.mean(axis=1)[:, 0] - eq.mean_path(ps.times)[:, 0]) < SIGMAS * se + MEAN_BIAS)
    err = abs(ps.cell_fractions(eq.best_response(0))[0] - eq.cdm[0, 0])
    assert err < SIGMAS * np.sqrt(0.25 / 20_000) + PARTICLE_BIAS


def test_heterogeneous_equilibrium_by_damped_iteration():
    eq = solve_equilibrium(HETERO)
    assert eq.cdm.shape == (2, 2) and eq.residual < 1e-5
    assert np.allclose(choice_map(HETERO, eq.cdm), eq.cdm, atol=1e-5)
    u = eq.control(0.5, np.array([[0.0], [1.0]]), type_index=1)
    assert u.shape == (2, 1) and np.all(np.isfinite(u))


def test_particle_method_in_two_dimensions_is_seeded_and_row_stochastic():
    params = preset("planar-3")
    cdm = np.full((1, 3), 1 / 3)
    F1 = choice_map(params, cdm, "particles", n_particles=2000, n_steps=40, seed=3)
    F2 = choice_map(params, cdm, "particles", n_particles=2000, n_steps=40, seed=3)
    assert np.array_equal(F1, F2) and F1.shape == (1, 3) and F1.sum() == pytest.approx(1.0)
    assert not np.array_equal(F1, choice_map(params, cdm, "particles", n_particles=2000, n_steps=40, seed=4))


def test_bad_input_errors():
    params = MinLQGParams.paper()
    with pytest.raises(ValueError, match=r"cdm must have shape \(k, l\) = \(1, 2\)"):
        choice_map(params, [[0.2, 0.3, 0.5]])
    with pytest.raises(ValueError, match="each row of the cdm must sum to 1"):
        mean_path(params, [[0.2, 0.3]])
    with pytest.raises(ValueError, match="cdm entries must be non-negative"):
        choice_map(params, [[-0.5, 1.5]])
    with pytest.raises(ValueError, match="cdm must be finite"):
        choice_map(params, [[np.nan, 1.0]])
    with pytest.raises(ValueError, match="method must be one of"):
        choice_map(params, [[0.5, 0.5]], method="galerkin")
    with pytest.raises(ValueError, match="needs scalar states.*method='gibbs'"):
        choice_map(preset("planar-3"), np.full((1, 3), 1 / 3), method="fokker-planck")
    with pytest.raises(ConvergenceError, match=r"did not converge.*residual max\|F\(L\) - L\| = ") as info:
        solve_equilibrium(HETERO, max_iter=1)
    assert info.value.residual > 0
    # pi grows like exp(2 A (T - t)) when B is negligible: past the detector's limit 1e8 (1 + |M|) at t = 2.107
    t1 = AgentType(A=10.0, B=1e-6, sigma=1.5, Q=100.0, R=5.0, M=1.0)
    t2 = AgentType(A=10.0, B=1e-6, sigma=1.5, Q=0.0, R=5.0, M=1.0)
    blow = MinLQGParams(types=(t1, t2), destinations=[-10.0, 10.0], horizon=3.0, initial_mean=0.3)
    with pytest.raises(RiccatiBlowUpError, match="blows up at t ="):
        find_equilibria(blow)


def test_snapshot_times_are_the_grid_times_actually_used():
    params = MinLQGParams.paper()
    br = best_response(params, mean_path(params, [[0.5, 0.5]]))
    fp = solve_fokker_planck(br, n_steps=3)
    assert np.allclose(fp.times, [0.0, 4 / 3, 2.0])  # T/2 = 1 rounds to step 2 of 3
    ps = simulate_particles(br, n_particles=5, n_steps=200, snapshot_times=(0.004, 1.237))
    assert np.allclose(ps.times, [0.0, 1.24, 2.0])  # 0.004 rounds to step 0, 1.237 to step 124
    assert ps.states.shape == (3, 5, 1)
    with pytest.raises(ValueError, match=r"snapshot times must lie in \[0, T\]"):
        simulate_particles(br, n_particles=5, n_steps=10, snapshot_times=(3.0,))


def test_hetero2_mean_path_against_a_hand_written_forward_backward_system():
    """k = 2, n = 1, spelled out without the solver's matrices: for each type s
    X_s' = a_s X_s - (b_s^2 / r_s) q_s,  q_s' = -a_s q_s + Q_s (X_s - xbar),  xbar = theta_1 X_1 + theta_2 X_2,
    X_s(0) = x0,  q_s(T) = M_s (X_s(T) - sum_j Lambda_sj p_j)   (MF-1)-(MF-2); solved by scipy's solve_bvp."""
    params, cdm = HETERO, np.array([[0.2, 0.8], [0.7, 0.3]])
    a = [float(t.A[0, 0]) for t in params.types]
    s = [float(t.B[0, 0] ** 2 / t.R[0, 0]) for t in params.types]
    Q = [float(t.Q[0, 0]) for t in params.types]
    M = [float(t.M[0, 0]) for t in params.types]
    theta = [float(f) for f in params.fractions]
    assert theta[0] != theta[1]  # unequal fractions: weighting the types equally would show
    x0 = float(params.initial_mean[0])
    target = cdm @ params.destinations[:, 0]

    def rhs(_t, y):
        X1, X2, q1, q2 = y
        xbar = theta[0] * X1 + theta[1] * X2
        return np.vstack(
            [
                a[0] * X1 - s[0] * q1,
                a[1] * X2 - s[1] * q2,
                -a[0] * q1 - Q[0] * (X1 - xbar),
                -a[1] * q2 - Q[1] * (X2 - xbar),
            ]
        )

    def bc(ya, yb):
        ends = [yb[2] - M[0] * (yb[0] - target[0]), yb[3] - M[1] * (yb[1] - target[1])]
        return np.array([ya[0] - x0, ya[1] - x0, *ends])

    t = np.linspace(0, params.horizon, 400)
    sol = solve_bvp(rhs, bc, t, np.zeros((4, t.size)), tol=1e-9, max_nodes=100_000)
    assert sol.success
    ts = np.linspace(0, params.horizon, 21)
    X = sol.sol(ts)[:2].T  # (21, 2)
    path = mean_path(params, cdm)
    assert np.allclose(path.per_type(ts)[:, :, 0], X, atol=1e-5)
    assert np.allclose(path(ts)[:, 0], X @ np.array(theta), atol=1e-5)
    assert np.allclose(path(ts)[:, 0], np.einsum("tk,k->t", path.per_type(ts)[:, :, 0], theta), atol=1e-12)


def test_equilibrium_best_response_is_that_of_the_requested_type():
    eq = solve_equilibrium(HETERO)
    ts = [0.0, 0.7, 1.5, 1.99]
    x = np.linspace(-12.0, 12.0, 9)[:, None]
    u = {s: [eq.control(t, x, type_index=s) for t in ts] for s in range(2)}
    for s in range(2):
        br = best_response(HETERO, eq.mean_path, s)
        assert eq.best_response(s).type_index == s
        for t, us in zip(ts, u[s], strict=True):
            assert np.allclose(us, br.control(t, x), rtol=1e-12, atol=1e-12)
            assert np.allclose(eq.value(t, x, type_index=s), br.value(t, x), rtol=1e-12)
    assert not np.allclose(u[0][1], u[1][1])  # the types differ, so type 1 playing type 0's control would show


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tol=np.nan), "tol must be a positive finite real number"),
        (dict(tol=-1e-3), "tol must be a positive finite real number"),
        (dict(damping=np.nan), "damping must be a positive finite real number"),
        (dict(damping=1.5), r"damping must lie in \(0, 1\]"),
        (dict(max_iter=0), "max_iter must be a positive integer"),
        (dict(max_iter=2.5), "max_iter must be a positive integer"),
        (dict(n_scan=1), "n_scan must be an integer >= 2"),
        (dict(n_random=-1), "n_random must be a non-negative integer"),
        (dict(n_starts=-1), "n_starts must be a non-negative integer"),
        (dict(n_starts=1.5), "n_starts must be a non-negative integer"),
        (dict(seed=-3), "seed must be a non-negative integer"),
    ],
)
def test_search_knobs_are_validated_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        find_equilibria(HETERO, **kwargs)
    solve_kwargs = {k: v for k, v in kwargs.items() if k in ("tol", "damping", "max_iter")}
    if solve_kwargs:
        with pytest.raises(ValueError, match=match):
            solve_equilibrium(MinLQGParams.paper(), **solve_kwargs)


def _closed_form_map(params, cdm, nodes=40):
    """F(Lambda)_sj = E[w_sj(0, x0)], x0 ~ N(m0, Sigma0): under the optimal control the Gibbs weight w_j(t, x)
    is the probability of ending in W_j (an h-transform: w_j = e^{-eta V_j} g_j / e^{-eta V}), so F needs no
    simulation -- a tensor Gauss-Hermite quadrature of the weights at t = 0, a code path independent of the
    particle method."""
    z, wq = np.polynomial.hermite_e.hermegauss(nodes)
    wq = wq / wq.sum()
    grid = np.stack([g.ravel() for g in np.meshgrid(*([z] * params.n), indexing="ij")], axis=1)
    weight = np.prod(np.stack(np.meshgrid(*([wq] * params.n), indexing="ij")), axis=0).ravel()
    x0 = params.initial_mean + grid @ np.linalg.cholesky(params.initial_cov).T
    path = mean_path(params, cdm)
    return np.array([weight @ best_response(params, path, s).weights(0.0, x0) for s in range(params.k)])


def _closed_form_fixed_point(params, n_iter=200):
    lam = np.full((params.k, params.l), 1.0 / params.l)
    for _ in range(n_iter):
        lam = 0.5 * lam + 0.5 * _closed_form_map(params, lam)
    return lam


def test_the_closed_form_reference_map_agrees_with_fokker_planck():
    params = MinLQGParams.paper(Q=10.0, sigma=3.0)
    F_fp = choice_map(params, [[0.3, 0.7]], n_steps=800, cells_per_width=12)
    assert np.allclose(_closed_form_map(params, [[0.3, 0.7]], nodes=200), F_fp, atol=1e-4)


def _planar(Q):
    t = preset("planar-3").types[0]
    return preset("planar-3").replace(types=(AgentType(A=t.A, B=t.B, sigma=t.sigma, Q=Q, R=t.R, M=t.M),))


def test_planar3_equilibrium_by_the_default_method_is_the_closed_form_fixed_point():
    """n >= 2 defaults to Gibbs: exact (to the search's tol 1e-6), deterministic, no particles."""
    params = preset("planar-3")
    eq = solve_equilibrium(params)
    ref = _closed_form_fixed_point(params)
    assert eq.method == "gibbs" and eq.certified and eq.residual_se == 0.0 and eq.n_particles is None
    assert eq.residual < 1e-6 and np.abs(eq.cdm - ref).max() < 1e-5
    assert np.abs(_closed_form_map(params, eq.cdm) - eq.cdm).max() < 1e-6  # the true residual


@pytest.mark.slow  # the default method's test below checks the same fixed point
def test_planar3_equilibrium_by_particles_is_certified_and_matches_the_closed_form_fixed_point():
    params = preset("planar-3")
    eq = solve_equilibrium(params, method="particles")
    ref = _closed_form_fixed_point(params)
    assert np.abs(_closed_form_map(params, ref) - ref).max() < 1e-9
    assert eq.method == "particles" and eq.certified and eq.n_particles >= 4000
    assert 0 < eq.residual_se and eq.residual + 2 * eq.residual_se <= 2e-3
    assert np.abs(eq.cdm - ref).max() <= 2e-3
    assert np.abs(_closed_form_map(params, eq.cdm) - eq.cdm).max() <= 2e-3  # the true residual


@pytest.mark.slow
def test_particle_search_grows_the_particles_until_an_interior_equilibrium_is_certified():
    """planar-3 with Q = 0.1: an interior equilibrium (about (0.566, 0.217, 0.217)), so F(1 - F) ~ 0.25 and
    certifying tol = 5e-3 needs ~5e4 particles: the stages must grow and the result must hold for the exact F."""
    params = _planar(0.1)
    eq = solve_equilibrium(params, "particles", tol=5e-3, max_time=120.0, progress=False)
    ref = _closed_form_fixed_point(params)
    assert 0.5 < ref[0, 0] < 0.65
    assert eq.certified and eq.n_particles > 30_000 and eq.residual + 2 * eq.residual_se <= 5e-3
    assert np.abs(_closed_form_map(params, eq.cdm) - eq.cdm).max() <= 5e-3
    assert np.abs(eq.cdm - ref).max() <= 5e-3 / (1 - 0.4)  # |L - L*| <= residual / (1 - Lipschitz), slope ~0.4 here


def test_particle_search_reports_an_uncertified_tolerance_honestly():
    params = _planar(0.1)
    eq = solve_equilibrium(params, "particles", tol=5e-3, n_particles=2000, n_steps=50, progress=False)
    assert eq.n_particles == 2000 and not eq.certified and eq.residual <= 5e-3
    assert eq.residual_se == pytest.approx(np.sqrt(eq.cdm.max() * (1 - eq.cdm.max()) / 2000), rel=0.2)


# ------------------------------------------------------------------ method="gibbs"
@pytest.mark.parametrize(
    "params, cdm, default_err, fine_err",
    [
        (MinLQGParams.paper(), [[0.39, 0.61]], GIBBS_VS_FP, GIBBS_VS_FINE_FP),
        (MinLQGParams.paper(Q=10.0, sigma=3.0), [[0.3, 0.7]], GIBBS_VS_FP, GIBBS_VS_FINE_FP),
        (HETERO, [[0.2, 0.8], [0.7, 0.3]], GIBBS_VS_FP, GIBBS_VS_FINE_FP),
        (MinLQGParams.paper(sigma=1e-3), [[0.3, 0.7]], GIBBS_VS_STEEP_FP, GIBBS_VS_STEEP_FP / 3),
    ],
    ids=["paper", "Q10-sigma3", "hetero-2", "sigma1e-3"],
)
def test_gibbs_map_agrees_with_fokker_planck(params, cdm, default_err, fine_err):
    """n = 1: E[w_j(0, x0)] against the Fokker-Planck solve of the same best responses, which converges to it."""
    F = choice_map(params, cdm, method="gibbs")
    assert F.shape == (params.k, 2) and np.allclose(F.sum(axis=1), 1.0)
    assert np.abs(choice_map(params, cdm) - F).max() < default_err
    fine = choice_map(params, cdm, n_steps=800, cells_per_width=12, max_time=np.inf, progress=False)
    assert np.abs(fine - F).max() < fine_err


def test_gibbs_map_agrees_with_the_independent_tensor_hermite_reference():
    """planar-3 (n = 2, l = 3): the doubled rules of the method against the fixed rule of the test, which
    converges to it (40 nodes: 7e-7, 64: 2e-8, 128: 4e-11)."""
    params = _planar(0.1)
    cdm = [[0.5, 0.3, 0.2]]
    assert np.abs(choice_map(params, cdm, method="gibbs") - _closed_form_map(params, cdm, nodes=128)).max() < 1e-9


def test_gibbs_map_agrees_with_particles_in_two_dimensions():
    params = _planar(0.1)
    cdm = np.array([[0.5, 0.3, 0.2]])
    F = choice_map(params, cdm, method="gibbs")
    n = 40_000
    P = choice_map(params, cdm, method="particles", n_particles=n, seed=2)
    se = np.sqrt(F * (1 - F) / n)
    assert np.all(np.abs(P - F) < SIGMAS * se + PARTICLE_BIAS)
    assert 0.1 < F.min() and F.max() < 0.9  # an interior point: the check is not trivial


def test_gibbs_equilibria():
    eq = solve_equilibrium(MinLQGParams.paper(), method="gibbs")
    assert eq.method == "gibbs" and eq.residual < 1e-6 and eq.residual_se == 0.0 and eq.certified
    assert eq.cdm[0, 0] == pytest.approx(solve_equilibrium(MinLQGParams.paper()).cdm[0, 0], abs=GIBBS_VS_FP)
    r = [e.cdm[0, 0] for e in find_equilibria(MinLQGParams.paper(Q=25.0), method="gibbs")]
    r_fp = [e.cdm[0, 0] for e in find_equilibria(MinLQGParams.paper(Q=25.0))]
    assert len(r) == 3 and np.allclose(r, r_fp, atol=FIXED_POINT_SHIFT)
    planar = _planar(0.1)  # interior: particles need ~3e5 particles to certify 2e-3
    # A residual of tol leaves the fixed point up to tol / (1 - contraction) away (1.8e-6 at the
    # default tol on one machine), so the closed form is checked at a tight tol: what is left is
    # the choice map's quadrature error (5e-7).
    eq = solve_equilibrium(planar, method="gibbs", tol=1e-9)
    assert eq.residual < 1e-9 and np.abs(eq.cdm - _closed_form_fixed_point(planar)).max() < 1e-6


QMC_G_SPREAD = 1e-4
"""Two seeds of the QMC cell probabilities (1024 Sobol points) in the Gibbs F, n = 3, l = 5 with every cell
uncertain: measured max error 2.6e-5 against 16 384 points."""


def test_gibbs_with_qmc_cell_probabilities_is_seeded_and_close_to_particles():
    """n = 3, l = 5: the g_j in w_j are QMC estimates (1024 Sobol points); seeds move F by ~1e-5 only."""
    dest = np.array([[4.0, 0, 0], [-2, 3.5, 0], [-2, -3.5, 0], [0, 0, 4.0], [0.5, 0.5, -4.0]])
    t = AgentType(A=np.zeros((3, 3)), B=np.eye(3), sigma=2.0 * np.eye(3), Q=1.0, R=0.25, M=0.5)  # eta = 1
    params = MinLQGParams(types=(t,), destinations=dest, horizon=2.0, initial_mean=[0.5, 0.0, 0.0], initial_cov=1.0)
    cdm = np.full((1, 5), 0.2)
    F = [choice_map(params, cdm, method="gibbs", seed=s) for s in (0, 0, 1)]
    assert np.array_equal(F[0], F[1]) and not np.array_equal(F[0], F[2])
    assert np.abs(F[0] - F[2]).max() < QMC_G_SPREAD
    n = 4000
    P = choice_map(params, cdm, method="particles", n_particles=n, n_steps=50, seed=3, max_time=np.inf)
    assert np.all(np.abs(P - F[0]) < SIGMAS * np.sqrt(F[0] * (1 - F[0]) / n) + 4 * PARTICLE_BIAS)  # 50 steps


# ------------------------------------------------------------------ every equilibrium, unstable ones too
SMALL_FP = {"n_steps": 50, "cells_per_width": 3}
"""A coarse Fokker-Planck F (about 20 ms a row): the searches and their independent checks use the same F."""


def _coupled_two_types():
    """Two types (unequal fractions, different Q and noise), strong coupling, two destinations: two consensus
    equilibria and, between them, a mixed one that is unstable for the damped iteration (each type splits
    about 0.54 / 0.46)."""
    t1 = AgentType(A=0.1, B=0.2, sigma=1.5, Q=25.0, R=5.0, M=500.0)
    t2 = AgentType(A=0.1, B=0.2, sigma=2.0, Q=20.0, R=5.0, M=500.0)
    return MinLQGParams(
        types=(t1, t2), fractions=(0.6, 0.4), destinations=[-10.0, 10.0], horizon=2.0, initial_mean=0.05
    )


def _square(a, b):
    """The chart of the (2, 2) CDMs: type 1 chooses p_1 with probability a, type 2 with probability b."""
    a, b = np.clip([a, b], 0.0, 1.0)
    return np.array([[a, 1.0 - a], [b, 1.0 - b]])


def _triangle(a, b):
    """The chart of the (1, 3) CDMs ``(a, b, 1 - a - b)`` (clipped to the triangle)."""
    a, b = np.clip([a, b], 0.0, None)
    a, b = (a, b) if a + b <= 1.0 else (a / (a + b), b / (a + b))
    return np.array([[a, b, 1.0 - a - b]])


def _brute_force_fixed_points(params, chart, n_grid, method=None, **kw):
    """Every fixed point of choice_map, found without the search: ``F - Lambda`` on a grid of step 1 / n_grid of
    the chart, then scipy's root finder (hybr, its default options) on ``choice_map`` directly from every grid
    point that is a local minimum of ``max |F - Lambda|`` among its grid neighbours. Returns the (k, l) CDMs."""

    def G(x):
        lam = chart(*x)
        return choice_map(params, lam, method, **kw)[:, :-1].ravel() - x

    nodes = [(i, j) for i in range(n_grid + 1) for j in range(n_grid + 1) if chart is _square or i + j <= n_grid]
    res = {ij: np.abs(G(np.array(ij) / n_grid)).max() for ij in nodes}
    minima = [
        ij
        for ij in nodes
        if all(res[ij] <= res.get((ij[0] + di, ij[1] + dj), np.inf) for di in (-1, 0, 1) for dj in (-1, 0, 1))
    ]
    out = []
    for ij in minima:
        sol = root(G, np.array(ij) / n_grid, method="hybr")
        lam = chart(*sol.x)
        if np.abs(choice_map(params, lam, method, **kw) - lam).max() < 1e-9:
            if all(np.abs(lam - o).max() > 1e-4 for o in out):
                out.append(lam)
    return out


def _same_sets(found, reference, atol):
    """Each found CDM matches one reference CDM and the other way round."""
    assert len(found) == len(reference), (found, reference)
    for lam in reference:
        assert sum(np.abs(lam - f).max() < atol for f in found) == 1, (lam, found)


def _largest_eigenvalue(params, lam, method=None, h=1e-4, **kw):
    """The largest real part of the eigenvalues of the Jacobian of F at ``lam`` (free coordinates, central
    differences): above 1 the damped iteration moves away from the fixed point whatever its step."""
    k, l = lam.shape
    x = lam[:, :-1].ravel()

    def F(y):
        head = y.reshape(k, l - 1)
        return choice_map(params, np.hstack([head, 1 - head.sum(axis=1, keepdims=True)]), method, **kw)[:, :-1].ravel()

    J = np.array([(F(x + h * e) - F(x - h * e)) / (2 * h) for e in np.eye(x.size)]).T
    return float(np.linalg.eigvals(J).real.max())


SEARCH_EVALUATIONS = 200
"""F evaluations allowed to find_equilibria on the two coupled types (measured: 129; the damped iteration alone
took 235 and missed the mixed equilibrium)."""


def test_find_equilibria_finds_the_unstable_mixed_equilibrium_of_two_coupled_types(monkeypatch):
    """The reported miss: two consensus corners and a mixed one between them, unstable for the damped iteration,
    each checked against a brute-force grid of F - Lambda refined by scipy's root finder on choice_map."""
    params = _coupled_two_types()
    calls = []
    monkeypatch.setattr(equilibrium_module, "choice_map", lambda *a, **kw: calls.append(1) or choice_map(*a, **kw))
    eqs = find_equilibria(params, **SMALL_FP)
    monkeypatch.undo()
    assert len(calls) <= SEARCH_EVALUATIONS
    assert default_starts(params) == 16  # 8 per free coordinate
    reference = _brute_force_fixed_points(params, _square, 8, **SMALL_FP)
    _same_sets([e.cdm for e in eqs], reference, atol=1e-6)
    assert len(eqs) == 3
    low, mixed, high = (e.cdm[:, 0] for e in eqs)
    assert np.all(low < 0.1) and np.all(high > 0.9) and np.all((0.5 < mixed) & (mixed < 0.56))
    for e in eqs:
        assert e.method == "fokker-planck" and e.residual < 1e-6 and e.cdm.shape == (2, 2)
        assert np.abs(choice_map(params, e.cdm, **SMALL_FP) - e.cdm).max() < 1e-6
    assert _largest_eigenvalue(params, eqs[1].cdm, **SMALL_FP) > 1.5  # unstable: the iteration leaves it
    assert _largest_eigenvalue(params, eqs[0].cdm, **SMALL_FP) < 1.0


def test_find_equilibria_of_three_destinations_on_a_line():
    """k = 1, l = 3 (the paper's game with Q = 25 and a third destination at 14): two consensus equilibria and
    the split between them, each a fixed point, and a brute-force search on the triangle finds no other."""
    params = MinLQGParams.paper(Q=25.0, destinations=(-10.0, 10.0, 14.0))
    eqs = find_equilibria(params, **SMALL_FP)
    for e in eqs:
        assert e.residual < 1e-6 and np.abs(choice_map(params, e.cdm, **SMALL_FP) - e.cdm).max() < 1e-6
    _same_sets([e.cdm for e in eqs], _brute_force_fixed_points(params, _triangle, 8, **SMALL_FP), atol=1e-6)
    assert len(eqs) == 3 and all(e.cdm[0, 2] < 0.01 for e in eqs)  # p_3 is a detour: its share is small


@pytest.mark.slow
def test_find_equilibria_by_gibbs_in_two_dimensions_finds_the_splits_too():
    """n = 2, l = 3, method="gibbs" (planar-3): the three consensus equilibria, the three two-way splits and the
    three-way split (an index count: 3 - 3 + 1 = 1, the degree of a map of the simplex), each a fixed point,
    and a brute-force search on the triangle finds no other."""
    params = preset("planar-3")
    eqs = find_equilibria(params, method="gibbs")
    for e in eqs:
        assert e.residual < 1e-6 and np.abs(choice_map(params, e.cdm, method="gibbs") - e.cdm).max() < 1e-6
    _same_sets([e.cdm for e in eqs], _brute_force_fixed_points(params, _triangle, 10, method="gibbs"), atol=1e-6)
    assert len(eqs) == 7
    assert sum(e.cdm.max() > 0.99 for e in eqs) == 3 and sum(e.cdm.min() > 0.1 for e in eqs) == 1


def _planar_two_types():
    """n = 2, k = 2 (unequal fractions, noises and couplings), two destinations: Assumption 1 holds per type."""
    t1 = AgentType(A=np.zeros((2, 2)), B=np.eye(2), sigma=np.eye(2), Q=3.0, R=1.0, M=50.0)
    t2 = AgentType(A=np.zeros((2, 2)), B=np.eye(2), sigma=1.5 * np.eye(2), Q=2.0, R=1.0, M=50.0)
    dest = [[-4.0, 0.0], [4.0, 1.0]]
    return MinLQGParams(types=(t1, t2), fractions=(0.7, 0.3), destinations=dest, horizon=2.0, initial_mean=[0.2, 0.0])


def test_find_equilibria_by_gibbs_of_two_planar_types():
    """n = 2, k = 2, l = 2, method="gibbs": every equilibrium returned is a fixed point and a brute-force search on
    the square finds no other."""
    params = _planar_two_types()
    eqs = find_equilibria(params, method="gibbs")
    for e in eqs:
        assert e.residual < 1e-6 and np.abs(choice_map(params, e.cdm, method="gibbs") - e.cdm).max() < 1e-6
    _same_sets([e.cdm for e in eqs], _brute_force_fixed_points(params, _square, 6, method="gibbs"), atol=1e-6)
    assert len(eqs) == 3
