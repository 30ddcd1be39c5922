"""Pins for the scoring (minlqg_env.evaluation) and the solver's "gibbs" choice map, on asymmetric games.

Each number is recomputed another way: the CDM and its error by a brute-force loop over the agents
of a replayed rollout, the expected values by a Monte Carlo mean over the initial law (drawn here,
not by the package), and the Gibbs choice map by simulating the best responses' closed loop.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from games import planar, three_destinations, two_types

from minlqg_env import mfg
from minlqg_env.env import MinLQGEnv
from minlqg_env.evaluation import evaluate, expected_value
from minlqg_env.params import AgentType, MinLQGParams
from minlqg_env.policies.simple import ZeroControl

N_AGENTS, N_STEPS, EPISODES, SEED = 10, 5, 4, 3


@functools.cache
def equilibrium(name: str) -> mfg.Equilibrium:
    return mfg.solve_equilibrium({"two_types": two_types, "three_destinations": three_destinations}[name]())


@functools.cache
def zero_report(name: str):
    eq = equilibrium(name)
    params = eq.params
    return evaluate(
        ZeroControl(params), params, n_agents=N_AGENTS, n_steps=N_STEPS, episodes=EPISODES, seed=SEED, equilibrium=eq
    )


def monte_carlo_value(br: mfg.BestResponse, params: MinLQGParams, draws: int, seed: int) -> tuple[float, float]:
    """Mean and standard error of ``V(0, x0)``, ``x0 ~ N(m0, S0)`` drawn here with a Cholesky factor."""
    rng = np.random.default_rng(seed)
    x0 = params.initial_mean + rng.standard_normal((draws, params.n)) @ np.linalg.cholesky(params.initial_cov).T
    v = br.value(0.0, x0)
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(draws))


# ------------------------------------------------------------------------------- cdm_error
def test_cdm_error_is_the_max_over_types_and_destinations():
    report = zero_report("two_types")
    params = equilibrium("two_types").params
    assert params.k == 2 and params.l == 3
    # replay the rollout: episode e is seeded with SeedSequence(seed).generate_state(episodes + 1)[e]
    env = MinLQGEnv(params, n_agents=N_AGENTS, n_steps=N_STEPS)
    policy = ZeroControl(params)
    counts = np.zeros((params.k, params.l))
    for episode_seed in np.random.SeedSequence(SEED).generate_state(EPISODES + 1)[:EPISODES]:
        obs = env.reset_arrays(seed=int(episode_seed))
        for step in range(N_STEPS):
            obs, _, _, info = env.step_arrays(policy.predict(obs, episode_start=np.full(N_AGENTS, step == 0))[0])
        for i in range(N_AGENTS):
            counts[env.type_index[i], info["destination"][i]] += 1
    cdm = counts / counts.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(report.cdm, cdm, rtol=0, atol=1e-12)
    errors = [abs(cdm[s, j] - report.equilibrium_cdm[s, j]) for s in range(params.k) for j in range(params.l)]
    assert report.cdm_error == pytest.approx(max(errors), abs=1e-12)
    assert max(errors) > np.mean(errors) + 0.01  # here the max is not the mean, nor a single row's max
    assert max(errors) > min(max(errors[: params.l]), max(errors[params.l :])) + 0.01


# ------------------------------------------------------------------------- expected values
def test_expected_value_matches_a_monte_carlo_mean_when_initial_cov_is_not_one():
    params = three_destinations()
    assert params.initial_cov[0, 0] != 1.0
    br = mfg.best_response(params, equilibrium("three_destinations").mean_path, 0)
    mean, se = monte_carlo_value(br, params, 200_000, seed=0)
    (value,) = expected_value([br], params)
    assert abs(value - mean) < 4 * se, (value, mean, se)


def test_analytic_best_response_cost_matches_a_monte_carlo_mean():
    params = three_destinations()
    report = zero_report("three_destinations")
    br = mfg.best_response(params, report.mean_path, 0)  # the response to the induced path xbar^pi
    mean, se = monte_carlo_value(br, params, 200_000, seed=2)
    assert abs(report.best_response_cost_analytic - mean) < 4 * se, (report.best_response_cost_analytic, mean, se)


def test_analytic_best_response_cost_weighs_the_types_by_the_population_mix():
    params = two_types()
    report = zero_report("two_types")
    share = params.type_counts(N_AGENTS) / N_AGENTS
    np.testing.assert_allclose(share, [0.7, 0.3])
    by_type = [monte_carlo_value(mfg.best_response(params, report.mean_path, s), params, 100_000, s) for s in (0, 1)]
    means, ses = np.array(by_type).T
    expected, se = float(share @ means), float(np.sqrt(share**2 @ ses**2))
    assert abs(report.best_response_cost_analytic - expected) < 4 * se
    assert abs(means.mean() - expected) > 20 * se  # equal weights would be told apart


# ------------------------------------------------------------------------- the gibbs choice map
def spatial() -> MinLQGParams:
    """n = 3 with Assumption 1 (sigma = B, R = 2 I, eta = 1/2), non-commuting A, B, M, a correlated initial law."""
    B = np.array([[1.0, 0.3, 0.0], [0.0, 0.8, 0.2], [0.1, 0.0, 0.9]])
    agent = AgentType(
        A=np.array([[0.1, 0.3, 0.0], [-0.2, 0.0, 0.1], [0.0, 0.1, -0.1]]),
        B=B,
        sigma=B,  # B R^-1 B' = B B' / 2 = eta sigma sigma'
        Q=np.diag([1.0, 0.5, 0.8]),
        R=2.0 * np.eye(3),
        M=np.array([[30.0, 5.0, 0.0], [5.0, 20.0, 3.0], [0.0, 3.0, 25.0]]),
    )
    return MinLQGParams(
        types=(agent,),
        destinations=[[2.0, 0.5, 0.0], [-1.5, 1.5, 0.5], [0.0, -2.0, -0.5]],
        horizon=1.0,
        initial_mean=[0.2, -0.1, 0.1],
        initial_cov=[[1.2, 0.5, 0.2], [0.5, 0.8, -0.1], [0.2, -0.1, 0.6]],
    )


def closed_loop_choices(params: MinLQGParams, cdm, n_paths: int, n_steps: int, seed: int) -> np.ndarray:
    """The fraction of Euler-Maruyama paths of the best response to ``xbar^cdm`` ending in each M-norm cell."""
    br = mfg.best_response(params, mfg.mean_path(params, cdm), 0)
    agent = params.types[0]
    A, B, sigma, M = (np.asarray(a, dtype=float) for a in (agent.A, agent.B, agent.sigma, agent.M))
    rng = np.random.default_rng(seed)
    x = params.initial_mean + rng.standard_normal((n_paths, params.n)) @ np.linalg.cholesky(params.initial_cov).T
    dt = params.horizon / n_steps
    for k in range(n_steps):
        u = br.control(k * dt, x)
        x = x + (x @ A.T + u @ B.T) * dt + np.sqrt(dt) * rng.standard_normal((n_paths, sigma.shape[1])) @ sigma.T
    d = x[:, None, :] - params.destinations[None]
    return np.bincount(np.einsum("ijk,kl,ijl->ij", d, M, d).argmin(axis=1), minlength=params.l) / n_paths


@pytest.mark.parametrize("game", [planar, pytest.param(spatial, marks=pytest.mark.slow)], ids=["n=2", "n=3"])
def test_gibbs_choice_map_matches_the_closed_loop_choices(game):
    params = game()
    cov = params.initial_cov
    assert cov[0, 1] != 0 and cov[0, 0] != cov[1, 1]  # correlated and not isotropic
    cdm = [[0.5, 0.3, 0.2]]
    F = mfg.choice_map(params, cdm, method="gibbs")[0]
    n_paths = 20_000
    simulated = closed_loop_choices(params, cdm, n_paths, 100, seed=1)
    se = np.sqrt(F * (1 - F) / n_paths)
    assert np.all(np.abs(simulated - F) < 4 * se + 2e-3), (F, simulated, se)  # + the Euler bias (measured < 1e-3)
