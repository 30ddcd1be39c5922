"""Mean paths, the map F and its fixed points against independent computations and the paper."""

import numpy as np
import pytest
from scipy.integrate import solve_bvp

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
from minlqg_env.mfg.fokker_planck import solve_fokker_planck
from minlqg_env.mfg.particles import simulate_particles
from minlqg_env.mfg.riccati import stacked_matrices

HETERO = preset("hetero-2")


@pytest.mark.parametrize("params, cdm", [(MinLQGParams.paper(Q=10.0), [[0.3, 0.7]]),
                                         (HETERO, [[0.2, 0.8], [0.7, 0.3]])], ids=["k1", "k2"])
def test_mean_path_solves_the_forward_backward_equations(params, cdm):
    """xbar^Lambda (eq: x-lambda def) against a BVP solver on (MF-1)-(MF-2) with q(T) = M(X(T) - (Lambda x I)p)."""
    mats = stacked_matrices(params)
    A, S, QL, M, P1 = mats["A"], mats["S"], mats["Q"] @ mats["L"], mats["M"], mats["P1"]
    d = A.shape[0]
    X0 = np.tile(params.initial_mean, params.k)
    c = (np.asarray(cdm) @ params.destinations).ravel()

    def rhs(_t, y):
        X, q = y[:d], y[d:]
        return np.vstack([A @ X - S @ q, -A.T @ q + QL @ X])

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
    assert abs(fp[0] - frac[0]) < 4 * se + 2e-3  # sampling error plus the O(dt) bias of 200 particle steps
    # and the two methods of choice_map agree the same way
    F_fp = choice_map(params, [[0.35, 0.65]])
    assert F_fp[0, 0] == pytest.approx(fp[0], abs=1e-12)


def test_equilibrium_mean_path_is_reproduced_by_best_responding_particles():
    eq = solve_equilibrium(MinLQGParams.paper())
    ps = simulate_particles(eq.best_response(0), n_particles=20_000, n_steps=200, seed=1, snapshot_times=(0.5, 1.0))
    se = ps.states.std(axis=1)[:, 0] / np.sqrt(20_000)
    assert np.all(np.abs(ps.states.mean(axis=1)[:, 0] - eq.mean_path(ps.times)[:, 0]) < 4 * se + 0.02)
    assert abs(ps.cell_fractions(eq.best_response(0))[0] - eq.cdm[0, 0]) < 4 * np.sqrt(0.25 / 20_000) + 3e-3


def test_heterogeneous_equilibrium_by_damped_iteration():
    eq = solve_equilibrium(HETERO)
    assert eq.cdm.shape == (2, 2) and eq.residual < 1e-5
    assert np.allclose(choice_map(HETERO, eq.cdm), eq.cdm, atol=1e-5)
    u = eq.control(0.5, np.array([[0.0], [1.0]]), type_index=1)
    assert u.shape == (2, 1) and np.all(np.isfinite(u))


def test_particle_method_in_two_dimensions_is_seeded_and_row_stochastic():
    params = preset("planar-3")
    cdm = np.full((1, 3), 1 / 3)
    F1 = choice_map(params, cdm, n_particles=2000, n_steps=40, seed=3)
    F2 = choice_map(params, cdm, n_particles=2000, n_steps=40, seed=3)
    assert np.array_equal(F1, F2) and F1.shape == (1, 3) and F1.sum() == pytest.approx(1.0)
    assert not np.array_equal(F1, choice_map(params, cdm, n_particles=2000, n_steps=40, seed=4))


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
    with pytest.raises(ValueError, match="needs scalar states"):
        choice_map(preset("planar-3"), np.full((1, 3), 1 / 3), method="fokker-planck")
    with pytest.raises(ConvergenceError, match=r"did not converge.*residual max\|F\(L\) - L\| = ") as info:
        solve_equilibrium(HETERO, max_iter=1)
    assert info.value.residual > 0
    t1 = AgentType(A=0.1, B=0.2, sigma=1.5, Q=100.0, R=5.0, M=1.0)
    t2 = AgentType(A=0.1, B=0.2, sigma=1.5, Q=0.0, R=5.0, M=1.0)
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
