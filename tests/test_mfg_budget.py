"""Budgets of the solver of F: the Fokker-Planck grid from the closed-loop envelope, estimates before
allocating, the fallback to particles, stable particle steps, knob validation (issue 8, part 1)."""

import re
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp, trapezoid

from minlqg_env import MinLQGParams, preset
from minlqg_env.mfg import (
    AssumptionError,
    BudgetError,
    BudgetWarning,
    ConvergenceError,
    RiccatiBlowUpError,
    as_mean_path,
    best_response,
    choice_map,
    find_equilibria,
    mean_path,
    solve_equilibrium,
)
from minlqg_env.mfg import fokker_planck as fp_module
from minlqg_env.mfg.budget import MAX_MEMORY, MAX_TIME
from minlqg_env.mfg.fokker_planck import (
    FP_STEPS,
    _linear_envelope,
    fokker_planck_cost,
    fokker_planck_domain,
    solve_fokker_planck,
)
from minlqg_env.mfg.particles import (
    MIN_EIGENVALUE,
    PARTICLE_STEPS,
    particle_cost,
    simulate_particles,
    stable_steps,
    step_eigenvalues,
)
from minlqg_env.mfg.riccati import tracking_riccati
from minlqg_env.mfg.tables import time_grid

# the games of issue 8 whose old e^{|A|T} grid took gigabytes or minutes
FP_GAMES = {
    "A=-4": dict(A=-4.0),
    "A=-10": dict(A=-10.0),
    "A=5": dict(A=5.0),
    "A=-3": dict(A=-3.0),
    "sigma=1e-3": dict(sigma=1e-3),
    "sigma=1e-6": dict(sigma=1e-6),
    "horizon=100": dict(horizon=100.0),
}
FALLBACK_GAMES = {"R=1e-6": dict(R=1e-6), "destinations=+-1e6": dict(destinations=(-1e6, 1e6))}
KNOWN_ERRORS = (BudgetError, AssumptionError, ConvergenceError, RiccatiBlowUpError)

SIGMAS = 4
"""Standard errors allowed to a Monte Carlo estimate (a false alarm once in ~16 000 checks)."""
PARTICLE_BIAS = 3e-3
"""The O(dt) bias of F by particles with 200 zero-order-hold steps: measured against the exact (Gibbs) F at
5e-4 or less (within one SE of 400 000 particles: paper(), Q=10, A=-10, sigma=1e-3) and 2e-3 (planar-3)."""
GIBBS_VS_FP = 5e-4
"""The default Fokker-Planck solve (200 steps, 6 cells per width) against the exact (Gibbs) F: its time-step
and grid errors (measured 1.1e-4 in the long unstable game, <= 2.2e-4 on the smooth games of Section V)."""


def _br(params, cdm=(0.5, 0.5)):
    return best_response(params, mean_path(params, [list(cdm)]))


def _particle_check(params, cdm, n=20_000, seed=7):
    """|F_particles(Lambda) - Lambda|_1 against four standard errors plus the O(dt) bias of 200 steps."""
    F = choice_map(params, cdm, method="particles", n_particles=n, seed=seed)
    r = float(cdm[0, 0])
    return abs(F[0, 0] - r), SIGMAS * np.sqrt(max(r * (1 - r), 1e-4) / n) + PARTICLE_BIAS


# ------------------------------------------------------------------ the grid
@pytest.mark.parametrize("name", sorted(FP_GAMES))
def test_the_examples_get_small_grids_within_the_default_budget(name):
    br = _br(MinLQGParams.paper(**FP_GAMES[name]))
    d = fokker_planck_domain(br)
    assert d.n_cells < 2_000  # the old rule: 1.7e5 (A=-3) to 2e11 (A=-10) cells
    assert fokker_planck_cost(br).excess(MAX_MEMORY, MAX_TIME) is None


@pytest.mark.parametrize("name", sorted(FALLBACK_GAMES))
def test_the_fp_of_the_fallback_examples_is_over_the_default_budget(name):
    cost = fokker_planck_cost(_br(MinLQGParams.paper(**FALLBACK_GAMES[name])))
    assert "max_" in cost.excess(MAX_MEMORY, MAX_TIME)


def test_linear_envelope_is_exact_for_constant_coefficients():
    grid = np.sort(np.concatenate([[0.0, 3.0], np.random.default_rng(0).uniform(0, 3, 50)]))
    a, c, sig, m0, s0 = -1.7, 0.6, 0.8, 2.0, 0.3
    m_lo, m_hi, v = _linear_envelope(
        grid, np.full(grid.size, a), np.full(grid.size, c), np.full(grid.size, 2 * c), sig, m0, s0
    )
    e = np.exp(a * grid)
    np.testing.assert_allclose(m_lo, e * m0 + c * (e - 1) / a, rtol=1e-12)
    np.testing.assert_allclose(m_hi, e * m0 + 2 * c * (e - 1) / a, rtol=1e-12)
    np.testing.assert_allclose(v, e**2 * s0**2 + sig**2 * (e**2 - 1) / (2 * a), rtol=1e-12)


def test_linear_envelope_matches_an_ode_solver_for_varying_coefficients():
    grid = time_grid(2.0)

    def a(t):
        return -1.0 - 3.0 * t + 0.5 * np.sin(5 * t)

    def c(t):
        return np.cos(3 * t)

    m_lo, _, v = _linear_envelope(grid, a(grid), c(grid), c(grid), 0.7, 0.4, 1.1)
    sol = solve_ivp(
        lambda t, y: [a(t) * y[0] + c(t), 2 * a(t) * y[1] + 0.49],
        (0, 2),
        [0.4, 1.21],
        t_eval=grid,
        rtol=1e-11,
        atol=1e-12,
    )
    np.testing.assert_allclose(m_lo, sol.y[0], atol=1e-6)
    np.testing.assert_allclose(v, sol.y[1], atol=1e-6)


@pytest.mark.parametrize("kw", [dict(A=-4.0), dict(A=5.0, Q=10.0), dict(sigma=1e-3)], ids=str)
def test_the_envelope_holds_every_particle_and_is_not_loose(kw):
    params = MinLQGParams.paper(**kw)
    T = params.horizon
    # a posited path that is not a mean-field path: the envelope is the path's own
    path = as_mean_path(params, (np.linspace(0, T, 41), 4.0 * np.sin(np.linspace(0, 3, 41))[:, None]))
    br = best_response(params, path)
    d = fokker_planck_domain(br)
    ps = simulate_particles(br, n_particles=20_000, seed=2, snapshot_times=tuple(np.linspace(0, T, 21)))
    assert d.lower < ps.states.min() and ps.states.max() < d.upper
    assert d.upper - d.lower < 4 * (ps.states.max() - ps.states.min())
    assert d.narrowest <= ps.states.std(axis=1).min() * 1.05


@pytest.mark.parametrize("params", [MinLQGParams.paper(Q=20.0), preset("hetero-2")], ids=["k1", "k2"])
def test_the_grid_of_a_mean_field_path_covers_every_cdm(params):
    """The CDM envelope (vertices of the simplices) contains the own envelope of any Lambda's path."""
    rng = np.random.default_rng(1)
    T = params.horizon
    times = np.linspace(0, T, 201)
    for s in range(params.k):
        cdm_domain = fokker_planck_domain(best_response(params, mean_path(params, rng.dirichlet([1, 1], params.k)), s))
        for _ in range(4):
            lam = rng.dirichlet([0.3, 0.3], params.k)
            own = as_mean_path(params, (times, mean_path(params, lam)(times)))  # the same path, not marked as a CDM's
            d = fokker_planck_domain(best_response(params, own, s))
            assert cdm_domain.lower <= d.lower + 1e-6 and d.upper <= cdm_domain.upper + 1e-6
            assert d.h == pytest.approx(cdm_domain.h, rel=1e-12)  # the spacing does not depend on the path


def test_fp_conserves_mass_and_stays_non_negative_on_an_extreme_game():
    for kw in (dict(sigma=1e-6), dict(R=1e-4, Q=30.0), dict(A=-10.0)):
        br = _br(MinLQGParams.paper(**kw), (0.3, 0.7))
        fp = solve_fokker_planck(br, snapshot_times=tuple(np.linspace(0, 2, 11)))
        assert np.abs(fp.masses.sum(axis=1) - 1).max() < 1e-10
        assert fp.masses.min() >= 0.0
        assert fp.masses[:, :3].sum(axis=1).max() < 1e-4 and fp.masses[:, -3:].sum(axis=1).max() < 1e-4


def test_time_chunks_do_not_change_the_solution_and_bound_the_memory(monkeypatch):
    import tracemalloc

    br = _br(MinLQGParams.paper(Q=10.0), (0.35, 0.65))
    ref = solve_fokker_planck(br, cells_per_width=60.0)
    tracemalloc.start()
    small = solve_fokker_planck(br, cells_per_width=60.0, max_memory=8e6)  # unchunked: ~48 MB of u* values
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    np.testing.assert_allclose(small.masses, ref.masses, rtol=1e-12, atol=1e-300)
    assert peak < 8e6
    monkeypatch.setattr(fp_module, "CHUNK_POINTS", 1)  # one time step per chunk
    np.testing.assert_allclose(
        solve_fokker_planck(br, cells_per_width=60.0).masses, ref.masses, rtol=1e-12, atol=1e-300
    )


@pytest.mark.parametrize("dest", [(-10.0, 10.0), (-10.0, 0.0, 10.0)], ids=["l2", "l3"])
def test_the_memory_estimates_bound_the_measured_peak(dest):
    import tracemalloc

    params = MinLQGParams.paper(destinations=dest)
    br = _br(params, np.full(len(dest), 1 / len(dest)))
    fokker_planck_domain(br)  # warm the caches
    for est, run in (
        (fokker_planck_cost(br, cells_per_width=40.0).memory, lambda: solve_fokker_planck(br, cells_per_width=40.0)),
        (particle_cost(br, 20_000).memory, lambda: simulate_particles(br, 20_000)),
    ):
        tracemalloc.start()
        run()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < est < 4 * peak + 2**20


# ------------------------------------------------------------ the examples
@pytest.mark.parametrize("name", sorted(FP_GAMES))
def test_example_equilibria_by_fokker_planck_agree_with_particles(name):
    params = MinLQGParams.paper(**FP_GAMES[name])
    eq = solve_equilibrium(params)  # no BudgetWarning (the suite turns warnings into errors)
    assert eq.method == "fokker-planck" and eq.residual < 1e-5
    err, bound = _particle_check(params, eq.cdm)
    assert err < bound


def test_destinations_far_away_fall_back_to_particles():
    """The FP cost does not depend on Lambda: the search decides once, warns once and says what it used."""
    params = MinLQGParams.paper(destinations=(-1e6, 1e6))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        eq = solve_equilibrium(params)
    messages = [str(w.message) for w in caught if issubclass(w.category, BudgetWarning)]
    assert len(messages) == 1 and len(caught) == 1
    assert re.search(r"needs about .* GiB of memory > max_memory=.*search computes F by the particle", messages[0])
    assert eq.method == "particles" and eq.n_particles >= 4000 and eq.certified
    assert "method='particles'" in repr(eq)
    assert np.all(np.isfinite(eq.cdm)) and eq.cdm.sum() == pytest.approx(1.0)
    err, bound = _particle_check(params, eq.cdm, seed=11)
    assert err < bound


@pytest.mark.slow
def test_a_cheap_control_falls_back_to_particles_and_agrees_with_an_unbudgeted_fp():
    params = MinLQGParams.paper(R=1e-6)
    with pytest.warns(BudgetWarning, match=r"needs about .* s > max_time=10 s"):
        eq = solve_equilibrium(params)
    assert eq.method == "particles"
    br = best_response(params, eq.mean_path)
    F = solve_fokker_planck(br, max_time=np.inf).interval_probabilities(br.cells.lower, br.cells.upper)
    assert abs(F[0] - eq.cdm[0, 0]) < eq.residual + SIGMAS * eq.residual_se + PARTICLE_BIAS


def test_a_fallback_gives_the_particle_result_with_a_warning_that_says_why():
    params = MinLQGParams.paper()
    with pytest.warns(BudgetWarning, match=r"needs about .* s > max_time=2 s, so F .*particle method instead"):
        F = choice_map(params, [0.4, 0.6], cells_per_width=2000.0, max_time=2.0, seed=3)
    assert np.array_equal(F, choice_map(params, [0.4, 0.6], method="particles", seed=3))


def test_over_budget_everywhere_raises_a_budget_error_naming_the_knobs():
    params = MinLQGParams.paper(destinations=(-1e6, 1e6))
    with pytest.warns(BudgetWarning), pytest.raises(BudgetError, match=r"particle method too.*n_particles=") as info:
        choice_map(params, [0.5, 0.5], n_particles=10**9)
    assert "max_memory=" in str(info.value) and "max_time=" in str(info.value)
    with pytest.raises(BudgetError, match=r'cells_per_width=.*method="particles"') as info:
        solve_fokker_planck(_br(params))
    assert "GiB of memory > max_memory=" in str(info.value) and "n_steps=" in str(info.value)
    with pytest.raises(BudgetError, match=r"max_time=0.001 s\. Raise max_time="):
        choice_map(MinLQGParams.paper(), [0.5, 0.5], method="particles", max_time=1e-3)


# ------------------------------------------------------------- particles
def test_particles_replicate_a_hand_written_loop():
    """Same generator, same draws in the same order; the control held from the step *start*."""
    params = MinLQGParams.paper(Q=10.0, A=0.3)
    br = _br(params, (0.4, 0.6))
    N, K, T = 7, 13, params.horizon
    dt = T / K
    ps = simulate_particles(br, n_particles=N, n_steps=K, seed=42, snapshot_times=tuple(np.arange(K + 1) * dt))
    a, b, sig = 0.3, 0.2, 1.5
    ad = np.exp(a * dt)
    bd = (ad - 1) / a * b
    sd = sig * np.sqrt((ad**2 - 1) / (2 * a))
    rng = np.random.default_rng(42)
    x = 0.3 + 1.0 * rng.standard_normal((N, 1))
    states = [x]
    for k in range(K):
        x = ad * x + bd * br.control(k * dt, x) + sd * rng.standard_normal((N, 1))
        states.append(x)
    assert ps.states.shape == (K + 1, N, 1)
    np.testing.assert_allclose(ps.states, np.array(states), rtol=1e-12, atol=0)


def test_an_unstable_particle_step_is_refused_or_refined_never_nan():
    params = MinLQGParams.paper(R=2e-5, Q=30.0)  # gain B R^-1 B' Pi ~ 245: dt = T/200 overshoots
    br = _br(params)
    assert step_eigenvalues(br, 200).real.min() < -1  # really unstable: a hand-written loop explodes
    ad, bd = np.exp(0.1 * 0.01), (np.exp(0.1 * 0.01) - 1) / 0.1 * 0.2
    x = np.array([[0.3], [1.0]])
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(200):
            x = ad * x + bd * br.control(k * 0.01, x)
    assert not np.all(np.abs(x) < 1e20)
    with pytest.raises(BudgetError, match=r"n_steps=200 gives an unstable particle step.*Use more n_steps="):
        simulate_particles(br, n_particles=10, n_steps=200)
    n = stable_steps(br, 2000)
    assert n > PARTICLE_STEPS and step_eigenvalues(br, n).real.min() >= MIN_EIGENVALUE
    assert step_eigenvalues(br, n // 2).real.min() < MIN_EIGENVALUE  # the smallest doubling that is stable
    ps = simulate_particles(br, n_particles=2000, seed=1)
    assert np.all(np.isfinite(ps.states)) and ps.times[-1] == pytest.approx(params.horizon)
    F = choice_map(params, [0.5, 0.5], method="particles", n_particles=2000)
    assert np.all(np.isfinite(F)) and F.sum() == pytest.approx(1.0)


def test_particles_and_the_map_share_one_default_step_count():
    params = MinLQGParams.paper(Q=10.0)
    br = _br(params, (0.3, 0.7))
    assert PARTICLE_STEPS == FP_STEPS == 200
    default = simulate_particles(br, n_particles=500, seed=4)
    assert np.array_equal(default.states, simulate_particles(br, n_particles=500, n_steps=200, seed=4).states)
    F = choice_map(params, [0.3, 0.7], method="particles", n_particles=500, seed=4)
    assert np.array_equal(F[0], default.cell_fractions(br))


# ------------------------------------------------------------- the knobs
BAD_KNOBS = [
    ("cells_per_width", 0, "cells_per_width must be a positive finite real number"),
    ("cells_per_width", -1.0, "cells_per_width must be a positive finite real number"),
    ("cells_per_width", float("nan"), "cells_per_width must be a positive finite real number"),
    ("n_steps", 0, "n_steps must be a positive integer"),
    ("n_steps", 2.5, "n_steps must be a positive integer"),
    ("n_particles", 0, "n_particles must be a positive integer"),
    ("max_memory", 0, "max_memory must be a positive real number"),
    ("max_memory", float("nan"), "max_memory must be a positive real number"),
    ("max_time", -1.0, "max_time must be a positive real number"),
    ("progress", "yes", "progress must be True, False or None"),
    ("seed", -1, "seed must be a non-negative integer"),
]


@pytest.mark.parametrize("knob, value, message", BAD_KNOBS, ids=lambda v: repr(v)[:20])
def test_bad_solver_knobs_are_clear_value_errors(knob, value, message):
    params = MinLQGParams.paper()
    calls = [
        lambda: choice_map(params, [0.5, 0.5], **{knob: value}),
        lambda: solve_equilibrium(params, **{knob: value}),
    ]
    if knob != "seed":  # find_equilibria's own seed is that of its random starts
        calls.append(lambda: find_equilibria(params, **{knob: value}))
    for call in calls:
        with pytest.raises(ValueError, match=message):
            call()


@pytest.mark.parametrize("knob, value, message", [k for k in BAD_KNOBS if k[0] != "seed"], ids=lambda v: repr(v)[:20])
def test_bad_knobs_of_the_two_methods(knob, value, message):
    br = _br(MinLQGParams.paper())
    fp_knobs = {"cells_per_width", "n_steps", "max_memory", "max_time", "progress"}
    if knob in fp_knobs:
        with pytest.raises(ValueError, match=message):
            solve_fokker_planck(br, **{knob: value})
    if knob != "cells_per_width":
        with pytest.raises(ValueError, match=message):
            simulate_particles(br, **{knob: value})


def test_progress_bar_is_optional(capsys, monkeypatch):
    br = _br(MinLQGParams.paper())
    a = solve_fokker_planck(br, n_steps=20, progress=True)
    assert "Fokker-Planck" in capsys.readouterr().err
    solve_fokker_planck(br, n_steps=20)  # None: a short solve shows no bar
    simulate_particles(br, n_particles=10, n_steps=5, progress=False)
    assert capsys.readouterr().err == ""
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # tqdm absent: no bar, same numbers
    b = solve_fokker_planck(br, n_steps=20, progress=True)
    assert capsys.readouterr().err == "" and np.array_equal(a.masses, b.masses)


# ------------------------------------------------------ property-based
def _log_psi0(params):
    """``log Psi(0) = int_0^T (A - S Pi)``: below about -745, Psi(0) underflows."""
    t = params.types[0]
    grid = time_grid(params.horizon, 401)
    a = float(t.A[0, 0]) - float(t.BRinvBt[0, 0]) * tracking_riccati(t, params.horizon).Pi(grid)[:, 0, 0]
    return trapezoid(a, grid)


GAMES = st.builds(
    lambda A, ls, lr, lt, Q, lp, ratio: MinLQGParams.paper(
        A=A, sigma=10**ls, R=10**lr, horizon=10**lt, Q=Q, destinations=(-(10**lp), ratio * 10**lp)
    ),
    st.floats(-10, 5),
    st.floats(-3, np.log10(3)),
    st.floats(-4, 1),
    st.floats(-1, np.log10(50)),
    st.floats(0, 30),
    st.floats(0, 6),
    st.floats(0.1, 1.0),
)
SMALL = dict(max_memory=50e6, max_time=0.5, n_particles=2000)


def _answers_or_raises_known(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BudgetWarning)
        try:
            F = fn()
        except KNOWN_ERRORS:
            return
    assert np.all(np.isfinite(F)) and np.all(F >= 0) and np.allclose(F.sum(axis=1), 1.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(params=GAMES, r=st.floats(0, 1))
def test_choice_map_on_random_scalar_games_answers_or_raises_quickly(params, r):
    _answers_or_raises_known(lambda: choice_map(params, [r, 1 - r], **SMALL))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(params=GAMES)
def test_solve_equilibrium_on_random_scalar_games_answers_or_raises_quickly(params):
    _answers_or_raises_known(lambda: solve_equilibrium(params, max_memory=50e6, max_time=0.2, n_particles=1000).cdm)


LONG_STABLE = dict(A=-10.0, R=1e-4, Q=30.0, horizon=50.0)  # int_0^T |A - S Pi| ~ 5500: Psi(0) = e^-5500


@pytest.mark.slow  # about 20 s alone
def test_a_long_strongly_stable_game_is_solved():
    """Psi(t) = alpha(T, t) underflows (it was inverted: LinAlgError); beta_j must still solve its ODE."""
    params = MinLQGParams.paper(**LONG_STABLE)
    assert _log_psi0(params) < -745
    path = mean_path(params, [[0.3, 0.7]])
    br = best_response(params, path)
    t_ = params.types[0]
    a = float(t_.A[0, 0])
    S, Q = float(t_.BRinvBt[0, 0]), float(t_.Q[0, 0])
    # d beta_j / dt = -(A - S Pi) beta_j + Q xbar, beta_j(T) = -M p_j (pi-beta-delta), by an implicit solver
    sol = solve_ivp(
        lambda t, y: -(a - S * br.riccati.Pi(t)[0, 0]) * y + Q * path(t)[0],
        (params.horizon, 0.0),
        -500.0 * params.destinations[:, 0],
        method="Radau",
        rtol=1e-11,
        atol=1e-12,
        max_step=0.01,
        dense_output=True,
    )
    ts = np.array([0.0, 0.01, 0.1, 1.0, 25.0, 49.9, 49.999, 50.0])
    beta = br.coefficients(ts)["beta"][:, :, 0]
    np.testing.assert_allclose(beta, sol.sol(ts).T, rtol=1e-5, atol=1e-8)
    # F is decided in the boundary layer at T (width ~ 1/(S M) = 1e-5), which the uniform steps of
    # Fokker-Planck and particles do not resolve (FP moves 0.46..0.54 with n_steps): check only that they answer
    for method in ("fokker-planck", "gibbs"):
        F = choice_map(params, [0.3, 0.7], method=method)
        assert np.all(np.isfinite(F)) and F.sum() == pytest.approx(1.0)
    _answers_or_raises_known(lambda: choice_map(params, [0.5, 0.5], **SMALL))


def test_psi_stays_positive_and_sigma_psd_in_a_long_unstable_game():
    """A = 5, T = 50: the old Riccati solve gave Psi(0) = -6e-109; the scaled form keeps Psi > 0 (n = 1) and
    Sigma_t is non-negative and grows backward from 0 at T."""
    params = MinLQGParams.paper(A=5.0, horizon=50.0)
    ric = tracking_riccati(params.types[0], params.horizon)
    r = ric.sample(ric.grid)
    assert np.all(r["Psi"][:, 0, 0] > 0) and r["Psi"][0, 0, 0] < 1e-100
    sig = r["Sigma"][:, 0, 0]
    assert sig[-1] == 0.0 and np.all(sig >= 0) and np.all(np.diff(sig) <= 1e-15)
    F = choice_map(params, [0.3, 0.7])
    assert np.all(np.isfinite(F)) and F.sum() == pytest.approx(1.0)
    assert np.abs(F - choice_map(params, [0.3, 0.7], method="gibbs")).max() < GIBBS_VS_FP


def test_a_point_mass_initial_law_keeps_its_mean_and_converges_in_the_cell_width():
    params = MinLQGParams.paper(initial_cov=0.0)
    br = _br(params, (0.22, 0.78))
    fp = solve_fokker_planck(br)
    assert fp.masses[0].sum() == pytest.approx(1.0, abs=1e-15) and fp.masses[0] @ fp.centres == pytest.approx(0.3)
    F = [
        solve_fokker_planck(br, cells_per_width=c).interval_probabilities(br.cells.lower, br.cells.upper)[0]
        for c in (6.0, 24.0)
    ]
    assert abs(F[0] - F[1]) < 1e-3  # with the mass in the one cell holding m0: 7e-3
