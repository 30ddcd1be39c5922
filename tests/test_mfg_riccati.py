"""Riccati solutions against their ODE residuals, the CARE, and each other."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_are

from minlqg_env import AgentType, MinLQGParams
from minlqg_env.mfg import RiccatiBlowUpError
from minlqg_env.mfg.riccati import AuxRiccati, TrackingRiccati
from minlqg_env.mfg.tables import MAX_STEP_RATE, time_grid

SCALAR = AgentType(A=0.1, B=0.2, sigma=1.5, Q=10.0, R=5.0, M=500.0)
PLANAR = AgentType(
    A=[[0.1, 0.3], [-0.2, 0.05]],
    B=[[1.0, 0.2], [0.0, 0.8]],
    sigma=[[1.0, 0.0], [0.3, 0.7]],
    Q=[[2.0, 0.5], [0.5, 1.0]],
    R=[[1.0, 0.1], [0.1, 2.0]],
    M=[[30.0, 5.0], [5.0, 20.0]],
)


@pytest.mark.parametrize("agent_type", [SCALAR, PLANAR], ids=["scalar", "planar"])
def test_tracking_riccati_satisfies_its_odes(agent_type):
    T = 2.0
    ric = TrackingRiccati(agent_type, T)
    A, S, Q, sig = agent_type.A, agent_type.BRinvBt, agent_type.Q, agent_type.sigma
    h = 1e-5
    for t in (0.1, 0.9, 1.7, 1.99):
        Pi, Psi, Sig = ric(t)
        dPi = (ric(t + h)[0] - ric(t - h)[0]) / (2 * h)
        resid = dPi - (Pi @ S @ Pi - A.T @ Pi - Pi @ A - Q)  # (pi-beta-delta)
        assert np.abs(resid).max() < 1e-5 * max(1.0, np.abs(dPi).max())
        dPsi = (ric(t + h)[1] - ric(t - h)[1]) / (2 * h)
        assert np.allclose(dPsi, -Psi @ (A - S @ Pi), atol=1e-6)
        dSig = (ric(t + h)[2] - ric(t - h)[2]) / (2 * h)
        assert np.allclose(dSig, -Psi @ sig @ sig.T @ Psi.T, atol=1e-6)
    Pi_T, Psi_T, Sig_T = ric(T)
    assert np.allclose(Pi_T, agent_type.M) and np.allclose(Psi_T, np.eye(agent_type.n))
    assert np.allclose(Sig_T, 0.0)


@pytest.mark.parametrize("agent_type", [SCALAR, PLANAR], ids=["scalar", "planar"])
def test_tracking_riccati_tends_to_the_care_solution_on_long_horizons(agent_type):
    ric = TrackingRiccati(agent_type, 40.0)
    care = solve_continuous_are(agent_type.A, agent_type.B, agent_type.Q, agent_type.R)
    assert np.allclose(ric.Pi(0.0), care, rtol=1e-7, atol=1e-8)
    assert np.allclose(ric.Pi(np.array([0.0, 5.0])), care, rtol=1e-7, atol=1e-8)


def test_aux_riccati_for_one_type_is_the_riccati_without_q():
    """For k = 1, L = 0: pi solves the symmetric Riccati with Q replaced by 0 (it is not Pi)."""
    params = MinLQGParams.paper(Q=10.0)
    pi0 = AuxRiccati(params)(0.0)[0]
    t = params.types[0]
    no_q = AgentType(A=t.A, B=t.B, sigma=t.sigma, Q=0.0, R=t.R, M=t.M)
    assert np.allclose(pi0, TrackingRiccati(no_q, params.horizon)(0.0)[0], rtol=1e-8)
    assert not np.allclose(pi0, TrackingRiccati(t, params.horizon)(0.0)[0], rtol=1e-2)


def test_aux_riccati_residual_two_types():
    params = MinLQGParams(
        types=(
            AgentType(A=0.1, B=0.2, sigma=1.5, Q=5.0, R=5.0, M=500.0),
            AgentType(A=-0.2, B=0.3, sigma=1.0, Q=1.0, R=2.0, M=300.0),
        ),
        fractions=(0.3, 0.7),
        destinations=[-10.0, 10.0],
        horizon=2.0,
        initial_mean=0.3,
        initial_cov=1.0,
    )
    aux = AuxRiccati(params)
    mats = aux.mats
    A, S, QL = mats["A"], mats["S"], mats["Q"] @ mats["L"]
    h = 1e-5
    for t in (0.2, 1.0, 1.9):
        pi = aux(t)[0]
        dpi = (aux(t + h)[0] - aux(t - h)[0]) / (2 * h)
        resid = dpi - (-A.T @ pi - pi @ A + pi @ S @ pi - QL)  # (aux_riccati)
        assert np.abs(resid).max() < 1e-5 * max(1.0, np.abs(dpi).max())
    assert not np.allclose(aux(0.5)[0], aux(0.5)[0].T)  # nonsymmetric for k > 1


def test_aux_riccati_blow_up_is_reported_with_its_time():
    # With the costate's sign (-Q L), no game of a wide random search blew up; pi of a nearly uncontrolled
    # unstable game grows like exp(2 A (T - t)) and passes the detector's limit 1e8 (1 + |M|) at t = 2.107.
    t1 = AgentType(A=10.0, B=1e-6, sigma=1.5, Q=100.0, R=5.0, M=1.0)
    t2 = AgentType(A=10.0, B=1e-6, sigma=1.5, Q=0.0, R=5.0, M=1.0)
    params = MinLQGParams(types=(t1, t2), destinations=[-10.0, 10.0], horizon=3.0, initial_mean=0.3, initial_cov=1.0)
    with pytest.raises(RiccatiBlowUpError, match=r"blows up at t = 2\.10\d+.*Assumption 2") as info:
        AuxRiccati(params)
    assert 0.0 < info.value.blow_up_time < 3.0


@pytest.mark.parametrize(
    "kw, refined",
    [
        (dict(), False),
        (dict(A=-10.0), False),
        (dict(R=1e-6), True),
        (dict(A=-10.0, R=1e-4, Q=30.0, horizon=50.0), True),
    ],
    ids=["paper", "A=-10", "R=1e-6", "long-stiff"],
)
def test_the_table_grid_resolves_the_closed_loop(kw, refined):
    """Every step h of the grid has h (|A - S Pi| + |A|) <= MAX_STEP_RATE; the default games keep time_grid(T)."""
    params = MinLQGParams.paper(**kw)
    t = params.types[0]
    ric = TrackingRiccati(t, params.horizon)
    grid = ric.grid
    assert grid[0] == 0.0 and grid[-1] == params.horizon and np.all(np.diff(grid) > 0)
    assert (grid.size > time_grid(params.horizon).size) == refined
    assert refined or np.array_equal(grid, time_grid(params.horizon))
    rate = np.abs(t.A[0, 0] - t.BRinvBt[0, 0] * ric.Pi(grid)[:, 0, 0]) + abs(t.A[0, 0])
    assert np.max(np.diff(grid) * np.maximum(rate[1:], rate[:-1])) <= MAX_STEP_RATE * (1 + 1e-6)


def test_psi_scaled_form_matches_the_transition_matrix():
    """Psi = exp(ell) Psi_hat (det Psi_hat = 1) against the transition matrix of A - S Pi integrated directly."""
    ric = TrackingRiccati(PLANAR, 2.0)
    r = ric.sample(np.array([0.0, 0.7, 1.5, 2.0]))
    assert np.allclose(np.linalg.det(r["Psi_hat"]), 1.0, atol=1e-9)
    S = PLANAR.BRinvBt

    def rhs(t, y):
        return (-y.reshape(2, 2) @ (PLANAR.A - S @ ric.Pi(t))).ravel()

    sol = solve_ivp(rhs, (2.0, 0.0), np.eye(2).ravel(), rtol=1e-11, atol=1e-13, dense_output=True)
    for i, t in enumerate([0.0, 0.7, 1.5, 2.0]):
        assert np.allclose(r["Psi"][i], sol.sol(t).reshape(2, 2), rtol=1e-7, atol=1e-10)
