"""Class tests from the third planted-bug audit: every documented number against an independent oracle.

The third audit (``benchmarks/planted_bugs.py --round 3``) planted bugs written from the source alone; the ones
the suite missed were of a few *classes*, not single bugs. Each test below checks one class on asymmetric games
(``tests/games.py``: unequal types and fractions, three destinations, a correlated planar game, R != 1) against
an oracle that does not share the code under test:

* a reported max is the max of the raw arrays (not their mean);
* a CI is scipy's Student-t interval; a bootstrap resamples like a brute-force loop;
* the shadow ghosts replay a per-agent loop of the documented recursion;
* the potential of the shaping is the closed form of its Riccati equation, solved here by ``solve_ivp``;
* the optimal control is ``-R^-1 B' grad V`` (finite differences of the value), and ``g_j`` the Monte Carlo
  frequency of the linear feedback ``u^(j)``;
* ``Sigma_t`` is the integral of ``Psi sigma sigma' Psi'`` (``quad_vec``);
* environments agree with ``MinLQGEnv`` (torchrl, after partial unseeded resets) and their infos are minus
  their returns, for every type;
* files round-trip exactly and get the mode ``open()`` gives; random games keep their documented properties;
* command-line values at their bounds (0, the lower limit, seed 0) are kept; documented formulas (budgets,
  update steps, goals) hold at several points.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import stat

import numpy as np
import pytest
from games import planar, three_destinations, two_types
from scipy import stats
from scipy.integrate import quad_vec, solve_ivp

from minlqg_env import mfg
from minlqg_env.params import AgentType, MinLQGParams, preset

# ----------------------------------------------------------------------------------------- helpers


def _small_eval(params, policy=None, **kw):
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import MFGExpert

    eq = mfg.solve_equilibrium(params)
    policy = MFGExpert(params, equilibrium=eq) if policy is None else policy
    settings = {"n_agents": 30, "n_steps": 20, "episodes": 4, "seed": 3, **kw}
    return evaluate(policy, params, equilibrium=eq, **settings), eq


# ------------------------------------------------------------------------------- reported maxima, CIs
@pytest.mark.parametrize("make", [two_types, three_destinations])
def test_report_errors_are_maxima_and_its_ci_is_scipy_s_student_t(make):
    """``mean_path_error`` and ``cdm_error`` are maxima of the raw differences; ``cost_ci95`` the t interval."""
    from minlqg_env.policies import ZeroControl

    params = make()
    report, eq = _small_eval(params, ZeroControl(params), episodes=3)
    times = np.linspace(0.0, params.horizon, 21)
    eq_path = np.asarray(mfg.mean_path(params, eq.cdm)(times)).reshape(21, params.n)
    diff = np.abs(np.asarray(report.mean_path) - eq_path)
    assert report.mean_path_error == pytest.approx(diff.max(), rel=1e-9, abs=1e-12)
    assert report.mean_path_error > 1.05 * diff.mean()  # the path moves: max and mean differ here
    assert report.cdm_error == pytest.approx(np.abs(report.cdm - eq.cdm).max(), rel=1e-12)
    costs = np.asarray(report.episode_costs)
    low, high = stats.t.interval(0.95, costs.size - 1, loc=costs.mean(), scale=stats.sem(costs))
    assert report.cost_ci95 == pytest.approx(0.5 * (high - low), rel=1e-9)


def test_fictitious_play_history_errors_are_maxima_of_exact_cdms_whose_rows_are_distributions():
    """``cdm_exact`` (one row per type, each a distribution: the Gibbs rows) and its max error, on k = 2."""
    from minlqg_env.learning import FictitiousPlay
    from minlqg_env.learning.oracles import exact_cdm
    from minlqg_env.mfg.gibbs import gibbs_row

    params = two_types()
    fp = FictitiousPlay(params, "exact", n_agents=40, n_steps=20, episodes=1, seed=1, initial="destination-0")
    row = fp.iteration()
    exact = np.asarray(row["cdm_exact"])
    assert exact.shape == (params.k, params.l)
    np.testing.assert_allclose(exact.sum(axis=1), 1.0, atol=1e-9)
    policy = fp.components[-1]
    direct = np.array([gibbs_row(br)[0] for br in policy.responses])
    np.testing.assert_allclose(exact_cdm(policy), direct / direct.sum(axis=1, keepdims=True), atol=1e-9)
    err = np.abs(exact - fp.equilibrium.cdm)
    assert row["cdm_error_exact"] == pytest.approx(err.max(), rel=1e-12)
    assert err.max() > 1.05 * err.mean()


# ------------------------------------------------------------------------------------- shadow ghosts
@pytest.mark.parametrize("make", [two_types, planar])
def test_shadow_ghosts_replay_a_per_agent_loop_of_the_documented_recursion(make):
    """``x_{k+1} = Ad x_k + Bd clip(u*(t_k, x_k)) + xi_k``, the cost ``dt sum_k (|x_k - xbar_k|^2_Q + |u_k|^2_R)``
    plus the terminal cost, per agent in a Python loop."""
    from minlqg_env.dynamics import PopulationDynamics, discretise
    from minlqg_env.evaluation import shadow_best_response_costs

    params = make()
    n_steps, N, E, bound = 6, 5, 2, 3.0
    dt = params.horizon / n_steps
    rng = np.random.default_rng(0)
    path = np.array([params.initial_mean + 0.4 * k * np.ones(params.n) for k in range(n_steps + 1)])  # it moves
    responses = [mfg.best_response(params, path, s) for s in range(params.k)]
    dyn = PopulationDynamics(params, N, dt)
    initial = rng.normal(size=(E, N, params.n)) * 1.5
    realised = path[None] + rng.normal(size=(E, n_steps + 1, params.n)) * 0.1
    increments = rng.normal(size=(E, n_steps, N, params.n)) * 0.3
    got = shadow_best_response_costs(dyn, responses, initial, realised, increments, bound)
    times = np.linspace(0.0, params.horizon, n_steps + 1)
    for e in range(E):
        for i in range(N):
            s = int(dyn.type_index[i])
            t, d = params.types[s], discretise(params.types[s], dt)
            x, cost = initial[e, i].copy(), 0.0
            for k in range(n_steps):
                u = np.clip(responses[s].control(times[k], x[None])[0], -bound, bound)
                dx = x - realised[e, k]
                cost += dt * (0.5 * dx @ t.Q @ dx + 0.5 * u @ t.R @ u)
                x = d.Ad @ x + d.Bd @ u + increments[e, k, i]
            cost += min(0.5 * (x - p) @ t.M @ (x - p) for p in params.destinations)
            assert got[e, i] == pytest.approx(cost, rel=1e-9), (e, i)


# ------------------------------------------------------------------------------------------ shaping
def _potential_gains_by_ode(agent: AgentType, horizon: float, times: np.ndarray) -> np.ndarray:
    """``P(t)`` of ``-P' = -P S P``, ``P(T) = M`` (``S = B R^-1 B'``), integrated backward by ``solve_ivp``."""
    n = agent.A.shape[0]
    S = agent.B @ np.linalg.inv(agent.R) @ agent.B.T
    sol = solve_ivp(
        lambda _t, y: (y.reshape(n, n) @ S @ y.reshape(n, n)).ravel(),
        (horizon, 0.0),
        agent.M.ravel(),
        rtol=1e-11,
        atol=1e-11,
        dense_output=True,
    )
    return np.stack([sol.sol(t).reshape(n, n) for t in times])


@pytest.mark.parametrize("make", [two_types, planar, three_destinations])
def test_potential_is_minus_the_nearest_destination_in_the_riccati_gain(make):
    """``Phi_k(x) = -min_j 1/2 (x - p_j)' P(t_k) (x - p_j)``, P from its ODE; an int type and a type array."""
    from minlqg_env.shaping import TerminalPotential

    params, n_steps = make(), 5
    times = np.linspace(0.0, params.horizon, n_steps + 1)
    rng = np.random.default_rng(2)
    x = rng.normal(scale=3.0, size=(40, params.n))
    types = np.arange(40) % params.k
    gains = {s: _potential_gains_by_ode(params.types[s], params.horizon, times) for s in range(params.k)}
    per_type = {s: TerminalPotential(params, n_steps, s) for s in range(params.k)}
    mixed = TerminalPotential(params, n_steps, types)
    p = params.destinations
    for step in range(n_steps + 1):
        for s in range(params.k):
            P = gains[s][step]
            d = x[:, None, :] - p[None]
            want = -np.min(0.5 * np.einsum("nji,ik,njk->nj", d, P, d), axis=1) if step < n_steps else 0.0 * x[:, 0]
            np.testing.assert_allclose(per_type[s](x, step), want, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(mixed(x, step)[types == s], want[types == s], rtol=1e-7, atol=1e-9)


# ------------------------------------------------------------------------------- the best response
def _fd_gradient(br, t: float, x: np.ndarray, h: float = 1e-5) -> np.ndarray:
    grad = np.empty_like(x)
    for i in range(x.shape[1]):
        e = np.zeros(x.shape[1])
        e[i] = h
        grad[:, i] = (br.value(t, x + e) - br.value(t, x - e)) / (2.0 * h)
    return grad


def _two_destinations_planar() -> MinLQGParams:
    g = planar()
    return g.replace(destinations=g.destinations[:2])


@pytest.mark.parametrize(
    "make", [two_types, three_destinations, planar, _two_destinations_planar, lambda: preset("hetero-2")]
)
def test_optimal_control_is_minus_r_inverse_b_transpose_grad_value(make):
    """`(optimal-crt-exp)` against the HJB: ``u*(t, x) = -R^-1 B' V_x(t, x)``, V_x by central differences."""
    params = make()
    path = np.array([params.initial_mean + 0.3 * np.sin(k) * np.ones(params.n) for k in range(11)])
    rng = np.random.default_rng(5)
    for s in range(params.k):
        br = mfg.best_response(params, path, s)
        t = params.types[s]
        for time in (0.0, 0.37 * params.horizon, 0.8 * params.horizon):
            x = params.initial_mean + rng.normal(scale=1.5, size=(12, params.n))
            want = -(np.linalg.solve(t.R, t.B.T) @ _fd_gradient(br, time, x).T).T
            np.testing.assert_allclose(br.control(time, x), want, rtol=1e-4, atol=1e-4 * (1 + np.abs(want).max()))


def _noisy_planar() -> MinLQGParams:
    """:func:`planar` with a small M, a large noise (eta = 0.1) and a strongly non-normal A: every ``g_j`` is
    uncertain (in planar each is ~1, so no ``g_j`` sees its terminal law's mean)."""
    g, B = planar(), np.array([[1.0, 0.3], [0.0, 0.8]])
    t = AgentType(
        A=np.array([[0.3, 1.0], [-0.6, 0.2]]),
        B=B,
        sigma=B / np.sqrt(0.2),
        Q=np.array([[1.0, 0.2], [0.2, 0.5]]),
        R=2.0 * np.eye(2),
        M=np.array([[2.0, 0.5], [0.5, 1.5]]),
    )
    return g.replace(types=(t,))


@pytest.mark.parametrize("make", [_noisy_planar, two_types])
def test_choice_probabilities_are_the_monte_carlo_frequencies_of_the_linear_feedback(make):
    """``g_j(t, x) = P(x^(j)(T) in W_j)`` for the state steered by ``u^(j)`` from (t, x): 10 000 Euler paths."""
    params = make()
    path = np.array([params.initial_mean + 0.2 * k * np.ones(params.n) for k in range(11)])
    br = mfg.best_response(params, path, params.k - 1)
    agent = params.types[params.k - 1]
    rng = np.random.default_rng(7)
    t0, paths, steps = 0.3 * params.horizon, 10_000, 100
    dt = (params.horizon - t0) / steps
    for x0 in (params.initial_mean + np.array([1.5, -1.0][: params.n]), params.initial_mean - 1.0):
        for j in range(params.l):
            x = np.tile(x0, (paths, 1))
            for k in range(steps):
                u = br.controls_single(t0 + k * dt, x)[:, j, :]
                noise = rng.standard_normal((paths, params.n)) @ agent.sigma.T
                x = x + (x @ agent.A.T + u @ agent.B.T) * dt + math.sqrt(dt) * noise
            d = x[:, None, :] - params.destinations[None]
            inside = np.argmin(np.einsum("nji,ik,njk->nj", d, agent.M, d), axis=1) == j
            freq, g = inside.mean(), float(br.choice_probabilities(t0, x0[None])[0, j])
            se = math.sqrt(max(g * (1 - g), 1e-4) / paths)
            assert abs(freq - g) < 5 * se + 0.01, (x0, j, freq, g)


@pytest.mark.parametrize("make", [planar, two_types, three_destinations])
def test_terminal_covariance_is_the_integral_of_psi_sigma_sigma_psi(make):
    """``Sigma_t = int_t^T Psi(tau) sigma sigma' Psi(tau)' dtau`` with ``Psi(tau) = alpha(T, tau)`` (quad_vec)."""
    from minlqg_env.mfg.riccati import tracking_riccati

    params = make()
    for agent in params.types:
        ric = tracking_riccati(agent, params.horizon)
        SS = agent.sigma @ agent.sigma.T

        def integrand(tau, ric=ric, SS=SS):
            Psi = ric(tau)[1]
            return Psi @ SS @ Psi.T

        for t in (0.0, 0.5 * params.horizon):
            want, _ = quad_vec(integrand, t, params.horizon, epsabs=1e-11, epsrel=1e-10)
            np.testing.assert_allclose(ric(t)[2], want, rtol=1e-7, atol=1e-10)


# ------------------------------------------------------------------------------------- environments
@pytest.mark.parametrize("make", [two_types, planar])
def test_torchrl_matches_minlqgenv_through_partial_unseeded_resets(make):
    """A population reset mid-episode without a seed continues its generator as ``MinLQGEnv.reset_arrays()`` does."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from minlqg_env import MinLQGEnv
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv, population_seeds

    params, N, steps, E = make(), 5, 4, 2
    env = MinLQGTorchEnv(params, n_agents=N, n_steps=steps, num_envs=E, seed=4)
    refs = [MinLQGEnv(params, n_agents=N, n_steps=steps) for _ in range(E)]
    for ref, seed in zip(refs, population_seeds(4, E), strict=True):
        ref.reset_arrays(seed=seed)
    rng = np.random.default_rng(0)
    td = env.reset()
    # population 0: 2 steps, reset unseeded, 4 steps; population 1: 4 steps, reset unseeded, 2 steps
    plan = [None, None, [True, False], None, None, [False, True], None, None]
    for what in plan:
        if what is not None:
            td = env.reset(td.set("_reset", torch.tensor(what)[:, None]))
            for c in np.flatnonzero(what):
                obs = refs[c].reset_arrays()
                assert np.array_equal(td["agents", "observation"][c].numpy(), obs)
            continue
        u = rng.uniform(-2, 2, size=(E, N, params.m))
        td["agents", "action"] = torch.tensor(u, dtype=torch.float32)
        td = env.step(td)["next"]
        for c, ref in enumerate(refs):
            obs, rewards, _, infos = ref.step_arrays(u[c].astype(np.float32).astype(np.float64))
            np.testing.assert_allclose(td["agents", "observation"][c].numpy(), obs, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(td["agents", "reward"][c, :, 0].numpy(), rewards, rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(td["agents", "info", "cost"][c, :, 0].numpy(), infos["cost"], rtol=1e-9)


@pytest.mark.parametrize("finite", [False, True])
def test_best_response_env_info_cost_is_minus_the_return_for_every_type(finite):
    """For each learner type (k = 2, unequal types): ``info["cost"] = -sum rewards``, the one-hot names the type,
    and the first running cost is ``dt 1/2 Q_s (x0 - xbar0)^2`` of the learner's own type."""
    from minlqg_env import BestResponseEnv
    from minlqg_env.policies import ZeroControl

    params, n_steps = two_types(), 6
    dt = params.horizon / n_steps
    for s in range(params.k):
        path = np.linspace(0.4, -0.6, n_steps + 1)[:, None]  # a path that moves
        kw = {"population": ZeroControl(params), "n_agents": 7} if finite else {"population": path}
        env = BestResponseEnv(params, n_steps=n_steps, type_index=s, **kw)
        obs, _ = env.reset(seed=11)
        assert obs[2 * params.n + 1 + s] == 1.0 and obs[2 * params.n + 1 :].sum() == 1.0
        x0, xbar0 = float(obs[0]), float(obs[params.n + 1])
        total, first = 0.0, None
        for k in range(n_steps):
            obs, reward, terminated, _, info = env.step(np.array([0.7]))
            if k == 0:
                first = reward
            total += reward
            assert info["cost"] == pytest.approx(-total, rel=1e-9, abs=1e-9)
        assert terminated and info["destination"] >= 0
        Q, R = params.types[s].Q[0, 0], params.types[s].R[0, 0]
        want = -dt * (0.5 * Q * (x0 - xbar0) ** 2 + 0.5 * R * 0.7**2)
        assert first == pytest.approx(want, rel=1e-4, abs=1e-6)  # obs are float32


def test_lqr_commit_rechooses_exactly_the_rows_that_start_an_episode():
    """A partial ``episode_start``: those rows act as a fresh policy would, the others keep their commitment."""
    from minlqg_env.core import ObservationLayout
    from minlqg_env.policies import LQRCommit

    params = two_types()
    policy = LQRCommit(params, mean_path=np.linspace(0.4, 1.0, 11)[:, None])
    layout = ObservationLayout.from_params(params)
    rng = np.random.default_rng(3)
    N = 12

    def observations(x: np.ndarray, t_over_T: float) -> np.ndarray:
        obs = np.zeros((N, layout.dim), dtype=np.float32)
        obs[:, 0], obs[:, 1], obs[:, 2] = x, t_over_T, 0.1
        obs[np.arange(N), 3 + np.arange(N) % 2] = 1.0
        return obs

    first = observations(rng.normal(scale=3.0, size=N), 0.0)
    _, state = policy.predict(first, state=None, episode_start=np.ones(N, bool))
    later = observations(-np.asarray(first[:, 0], dtype=float), 0.5)
    start = np.arange(N) % 3 == 0
    u, new_state = policy.predict(later, state=state, episode_start=start)
    fresh_u, fresh_state = policy.predict(later, state=None, episode_start=np.ones(N, bool))
    kept_u, _ = policy.predict(later, state=state, episode_start=np.zeros(N, bool))
    np.testing.assert_array_equal(np.asarray(new_state)[start], np.asarray(fresh_state)[start])
    np.testing.assert_array_equal(np.asarray(new_state)[~start], np.asarray(state)[~start])
    np.testing.assert_allclose(u[start], fresh_u[start])
    np.testing.assert_allclose(u[~start], kept_u[~start])
    assert np.any(np.asarray(fresh_state)[start] != np.asarray(state)[start])  # the test can see a re-choice


# ------------------------------------------------------------------------------------ files, games
def test_game_files_round_trip_full_precision_floats_exactly(tmp_path):
    """TOML and JSON game files give back the same floats, to the last bit (1/3, pi, 1e-7, 12345.678901234)."""
    t1 = AgentType(A=1 / 3, B=math.pi / 7, sigma=1.0, Q=1e-7 + 0.1, R=2.0, M=12345.678901234)
    t2 = AgentType(A=-0.3, B=1.0, sigma=0.8, Q=0.5, R=4.0, M=30.0 + 1 / 3)
    params = MinLQGParams(
        types=(t1, t2),
        fractions=(1 / 3, 2 / 3),
        destinations=[-3.0 - 1 / 7, 0.5, math.e],
        horizon=1.0 + 1 / 3,
        initial_mean=0.4 + 1 / 11,
        initial_cov=2.0 / 3.0,
    )
    for suffix in (".toml", ".json"):
        back = MinLQGParams.from_file(params.to_file(tmp_path / f"game{suffix}"))
        assert back == params, suffix
        assert back.to_dict() == params.to_dict(), suffix


def test_atomic_writes_give_the_mode_open_gives(tmp_path):
    from minlqg_env.io import atomic_write_json, atomic_write_text

    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    atomic_write_text(tmp_path / "a.txt", "x")
    atomic_write_json(tmp_path / "b.json", {"a": 1})
    mode = stat.S_IMODE(plain.stat().st_mode)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "b.json").stat().st_mode) == mode
    assert json.loads((tmp_path / "b.json").read_text()) == {"a": 1}


def test_agent_types_and_games_that_differ_in_one_field_are_unequal():
    """Equality (and so every cache keyed by a game) sees each field of a type and of a game."""
    base = {"A": 0.2, "B": 0.5, "sigma": 1.0, "Q": 2.0, "R": 2.0, "M": 60.0}
    t = AgentType(**base)
    for name in base:
        other = AgentType(**{**base, name: base[name] * 1.5})
        assert other != t, name
        assert AgentType(**base) == t and hash(AgentType(**base)) == hash(t)
    params = two_types()
    changed = {
        "types": (params.types[1], params.types[0]),
        "fractions": (0.6, 0.4),
        "destinations": [-3.0, 0.5, 3.6],
        "horizon": 1.6,
        "initial_mean": 0.5,
        "initial_cov": 2.0,
    }
    for name, value in changed.items():
        assert params.replace(**{name: value}) != params, name
    # M alone changes the solution: the solver's caches must not mix the two games
    heavy = params.replace(types=(dataclasses.replace(params.types[0], M=200.0), params.types[1]))
    path = np.linspace(0.4, 1.0, 11)[:, None]
    a, b = mfg.best_response(params, path, 0), mfg.best_response(heavy, path, 0)
    assert not np.allclose(a.value(0.0, np.array([[1.0]])), b.value(0.0, np.array([[1.0]])))


@pytest.mark.parametrize(("n", "l", "k"), [(1, 2, 1), (1, 3, 2), (1, 8, 1), (2, 3, 1), (2, 4, 2)])
def test_random_games_keep_their_documented_properties(n, l, k):  # noqa: E741
    """Destinations at least MIN_SEPARATION apart, k types with fractions summing to 1, sizes as asked."""
    from minlqg_env.suite.random_games import MIN_SEPARATION, random_game

    for seed in range(4):
        g = random_game(seed, n=n, destinations=l, types=k)
        assert (g.n, g.l, g.k) == (n, l, k)
        d = g.destinations
        gaps = np.linalg.norm(d[:, None, :] - d[None, :, :], axis=-1) + np.eye(l) * 1e9
        assert gaps.min() >= MIN_SEPARATION - 1e-9, (seed, gaps.min())
        assert sum(g.fractions) == pytest.approx(1.0)


def test_random_game_arguments_accept_their_documented_bounds():
    from minlqg_env.suite.random_games import MAX_DESTINATIONS, MAX_TYPES, random_game, random_game_name

    assert random_game_name(0, n=3, destinations=MAX_DESTINATIONS, types=MAX_TYPES).endswith(
        f"n3-l{MAX_DESTINATIONS}-k{MAX_TYPES}"
    )
    assert random_game(1, destinations=MAX_DESTINATIONS).l == MAX_DESTINATIONS
    assert random_game(1, destinations=2, types=MAX_TYPES).k == MAX_TYPES
    for bad in ({"destinations": MAX_DESTINATIONS + 1}, {"destinations": 1}, {"types": MAX_TYPES + 1}, {"n": 4}):
        with pytest.raises(ValueError):
            random_game_name(0, **bad)


# ----------------------------------------------------------------------- commands, training settings
def test_game_overrides_keep_zero_and_int_at_least_accepts_its_bound():
    """Values at the edge of their range are values: ``--A 0 --Q 0`` override, ``int_at_least(2)`` takes 2."""
    from minlqg_env.commands.arguments import int_at_least
    from minlqg_env.commands.game_options import add_game_arguments, game_from_args, game_overrides

    parser = argparse.ArgumentParser()
    add_game_arguments(parser)
    args = parser.parse_args(["--A", "0", "--Q", "0", "--R", "3"])
    assert game_overrides(args) == {"A": 0.0, "Q": 0.0, "R": 3.0}
    game = game_from_args(args)
    assert float(game.types[0].A[0, 0]) == 0.0 and float(game.types[0].Q[0, 0]) == 0.0
    for low in (0, 1, 2, 5):
        check = int_at_least(low)
        assert check(str(low)) == low and check(str(low + 3)) == low + 3
        with pytest.raises((ValueError, argparse.ArgumentTypeError)):
            check(str(low - 1))


@pytest.mark.parametrize("seed", [0, 1, 777])
def test_run_settings_gives_back_every_recorded_valid_setting(tmp_path, seed):
    """A run's recorded evaluation settings come back whole, seed 0 included (seeds start at 0, counts at 1)."""
    from minlqg_env.training.scoring import run_settings

    recorded = {"episodes": 3, "n_agents": 50, "seed": seed, "n_steps": 40}
    (tmp_path / "report.json").write_text(json.dumps({"evaluation": {**recorded, "seconds": 1.0}}))
    used, line = run_settings(tmp_path, dict.fromkeys(recorded))
    assert used == recorded and f"seed {seed}" in line
    used, _ = run_settings(tmp_path, {"episodes": None, "n_agents": 9, "seed": 5, "n_steps": None})
    assert used == {"episodes": 3, "n_steps": 40}


def test_summary_goal_compares_percentages_with_five_percent():
    """``cost_within_5pct`` is ``cost_gap_pct <= 5`` and ``exploitability_under_5pct`` is ``< 5``, on both sides."""
    from minlqg_env.training.scoring import summary

    report, _ = _small_eval(preset("paper"), n_agents=10, n_steps=10, episodes=2)
    expert = dataclasses.replace(report, cost_mean=1000.0)
    for pct in (-1.0, 0.04, 3.0, 4.99, 5.5, 20.0):
        mine = dataclasses.replace(report, cost_mean=1000.0 * (1 + pct / 100), exploitability=10.0 * pct)
        goal = summary({"mine": mine, "mfg-expert": expert}, "mine")["goal"]
        assert goal["cost_within_5pct"] == (pct <= 5.0), pct
        assert goal["exploitability_under_5pct"] == (pct < 5.0), pct


def test_update_steps_and_rl_budgets_follow_their_documented_formulas():
    """PPO: one rollout ``n_steps x n_agents x copies``; SAC/TD3: ``train_freq x n_agents x copies``; the RL
    oracle's call c: ``round(timesteps g^c)``, rounded up to whole rollouts."""
    from minlqg_env.training import TrainConfig

    for algo in ("ppo", "sac", "td3"):
        cfg = TrainConfig(algorithm=algo, n_agents=4, copies=3, n_steps=10)
        unit = 10 if algo == "ppo" else int(cfg.resolved_hyperparameters()["train_freq"])
        assert cfg.update_steps == unit * 4 * 3, algo
    rl = pytest.importorskip("minlqg_env.learning.rl")
    oracle = rl.RLOracle("ppo", timesteps=1000, copies=8, budget_growth=1.5)
    for c in range(4):
        budget = round(1000 * 1.5**c)
        assert oracle.call_budget(c) == budget
        assert oracle.call_agent_steps(c, 20) == math.ceil(budget / 160) * 160


# ------------------------------------------------------------------------------------------ benchmark
def test_bootstrap_draws_every_score_of_every_stratum():
    """A brute-force view of the resampling: with the max as the statistic the CI's top is the largest score
    (drawn with probability 1 - (1 - 1/n)^n per resample), and the resamples' means centre on the mean."""
    from minlqg_env.benchmark.stats import stratified_bootstrap_ci

    def biggest(a, axis=-1):
        return np.max(a, axis=axis)

    def mean(a, axis=-1):
        return np.mean(a, axis=axis)

    for strata in ([[0.0, 10.0]], [[1.0, 2.0, 9.0], [4.0, 5.0]], [[3.0], [7.0, 8.0, 20.0]]):
        top = max(max(s) for s in strata)
        _, low, high = stratified_bootstrap_ci(strata, biggest, n_resamples=4000, seed=1)
        assert high == top
        _, low, high = stratified_bootstrap_ci(strata, mean, n_resamples=4000, seed=1)
        pooled = np.mean(np.concatenate(strata))
        assert low <= pooled <= high
    _, low, high = stratified_bootstrap_ci([[0.0, 10.0]], mean, n_resamples=4000, seed=1)
    assert (low, high) == (0.0, 10.0)  # each end has probability 1/4 per resample


def _result(game: str, algo: str, seed: int, expl: float, baselines: dict) -> dict:
    from minlqg_env.benchmark.trials import RESULT_COLUMNS

    row = dict.fromkeys(RESULT_COLUMNS, "")
    row.update(
        trial=f"{algo}-{game}-seed{seed}",
        algorithm=algo,
        game=game,
        seed=seed,
        timesteps=1000,
        wall_seconds=1.0,
        cost_gap_pct=expl / 2,
        exploitability_pct=expl,
        exploitability=expl,
        equilibrium_cost=100.0,
        cdm_error=0.01,
        mean_path_error=0.1,
        status="ok",
    )
    return {"row": row, "baselines": baselines, "curve": [], "cost": 1.0}


def test_leaderboard_shows_each_game_s_own_baselines():
    from minlqg_env.benchmark.outputs import leaderboard

    def zero(v):
        return {"zero": {"exploitability_pct": v, "cost_gap_pct": v / 2, "exploitability": v, "cdm_error": 0.5}}

    results = [
        _result(game, algo, seed, 1.0 + seed + (algo == "sac"), zero(value))
        for game, value in (("paper", 111.0), ("hetero-2", 222.0), ("planar-3", 333.0))
        for algo in ("ppo", "sac")
        for seed in range(2)
    ]
    text = leaderboard(results, "ppo")
    for game, value in (("paper", "111.00"), ("hetero-2", "222.00"), ("planar-3", "333.00")):
        section = text.split(f"## {game}\n", 1)[1].split("\n## ", 1)[0]
        zero_rows = [line for line in section.splitlines() if line.startswith("| *zero*")]
        assert len(zero_rows) == 1 and value in zero_rows[0], (game, zero_rows)


def test_fictitious_play_trial_curve_counts_every_measured_agent_step(tmp_path):
    """The curve of an fp-exact trial: iteration k at ``k N n_steps FP_EPISODES`` agent-steps (exact oracle: 0)."""
    from minlqg_env.benchmark.trials import FP_EPISODES, Trial, run_fictitious_play
    from minlqg_env.training import TrainConfig

    cfg = TrainConfig(n_agents=12, n_steps=10, eval_agents=12, eval_episodes=1, baselines=False, plot=False)
    trial = Trial("fp-exact", "paper", 0, config=cfg, fp_iterations=2)
    _, _, curve = run_fictitious_play(trial, tmp_path)
    assert [p["timesteps"] for p in curve] == [k * 12 * 10 * FP_EPISODES for k in range(3)]
