"""Pins for the terminal potential (minlqg_env.shaping) and the shaping of BestResponseVecEnv.

Each test checks a behaviour against a value computed another way: ``P(t)`` against
``scipy.integrate.solve_ivp`` of its Riccati equation, the potential of each agent against a
hand computation with its own type's scalar solution, and the shaped rewards of every episode
(those after an automatic reset too) against the unshaped return minus ``Phi_0(x_0)``.
"""

from __future__ import annotations

import numpy as np
import pytest
from games import moving_path, planar, three_destinations, two_types
from scipy.integrate import solve_ivp

from minlqg_env.shaping import TerminalPotential, terminal_potential


def riccati_by_ode(M: np.ndarray, S: np.ndarray, T: float, times: np.ndarray) -> np.ndarray:
    """``P(t)`` solving ``dP/dt = P S P``, ``P(T) = M`` (the module docstring's ``-P' = -P S P``), by solve_ivp."""
    n = M.shape[0]

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        P = y.reshape(n, n)
        return (P @ S @ P).ravel()

    sol = solve_ivp(rhs, (T, 0.0), M.ravel(), t_eval=times[::-1], rtol=1e-11, atol=1e-12, method="DOP853")
    assert sol.success
    return sol.y.T[::-1].reshape(len(times), n, n)


def hand_potential(params, type_index: np.ndarray, x: np.ndarray, step: int, n_steps: int) -> np.ndarray:
    """``Phi_step(x_i)`` agent by agent, with the scalar solution ``P = M / (1 + M S (T - t))`` of its type."""
    T = params.horizon
    tau = T - step * T / n_steps
    out = np.empty(len(x))
    for i, (xi, s) in enumerate(zip(x[:, 0], type_index, strict=True)):
        t = params.types[s]
        M, S = float(t.M[0, 0]), float(t.B[0, 0] ** 2 / t.R[0, 0])
        P = M / (1.0 + M * S * tau)
        out[i] = -min(0.5 * P * (xi - float(p[0])) ** 2 for p in params.destinations)
    return out


def _one_episode(shaped, plain, rng, n_steps: int, slots: int):
    """One episode of the same random actions in a shaped and an unshaped VecEnv: the sums of their
    rewards, the sum of the rewards' sizes (for the float32 tolerance) and the last infos of each."""
    shaped_sum, plain_sum, size = np.zeros(slots), np.zeros(slots), np.zeros(slots)
    for _ in range(n_steps):
        actions = rng.uniform(-1.0, 1.0, size=(slots, 1))
        _, r_shaped, done, infos = shaped.step(actions)
        _, r_plain, _, plain_infos = plain.step(actions)
        shaped_sum += r_shaped
        plain_sum += r_plain
        size += np.abs(r_shaped) + np.abs(r_plain)
    assert done.all()
    return shaped_sum, plain_sum, size, infos, plain_infos


def test_gains_solve_the_riccati_equation_when_M_and_S_do_not_commute():
    params = planar()
    agent = params.types[0]
    S = agent.BRinvBt
    assert not np.allclose(agent.M @ S, S @ agent.M)  # the case the closed form must get right
    n_steps = 8
    times = np.linspace(0.0, params.horizon, n_steps + 1)
    gains = terminal_potential(params, 0, n_steps)
    expected = riccati_by_ode(np.asarray(agent.M, dtype=float), S, params.horizon, times)
    np.testing.assert_allclose(gains[:-1], expected[:-1], rtol=1e-8, atol=1e-9)
    assert np.all(gains[-1] == 0.0)  # Phi_{n_steps} = 0


def test_potential_of_a_type_array_uses_each_agents_own_type():
    params = two_types()  # the types differ in A, B, sigma, Q, R and M
    n_steps = 6
    type_index = np.array([1, 0, 1, 1, 0, 0, 1])
    x = np.random.default_rng(3).normal(0.5, 2.0, size=(len(type_index), 1))
    potential = TerminalPotential(params, n_steps, type_index)
    for step in (0, 2, 5):
        np.testing.assert_allclose(
            potential(x, step), hand_potential(params, type_index, x, step, n_steps), rtol=1e-12, atol=1e-12
        )
    np.testing.assert_array_equal(potential(x, n_steps), 0.0)
    # an int type_index: every agent of that type
    for s in (0, 1):
        np.testing.assert_allclose(
            TerminalPotential(params, n_steps, s)(x, 1), hand_potential(params, np.full(len(x), s), x, 1, n_steps)
        )


@pytest.mark.parametrize("game, type_index", [(three_destinations, 0), (two_types, 1)])
def test_shaped_rewards_telescope_in_every_episode(game, type_index):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    params = game()
    n_steps, copies, episodes = 5, 6, 3
    path = moving_path(params)

    def venv(shaping: bool) -> BestResponseVecEnv:
        return BestResponseVecEnv(
            params,
            population=path,
            copies=copies,
            n_steps=n_steps,
            type_index=type_index,
            seed=11,
            action_bound=4.0,
            shaping=shaping,
        )

    shaped, plain = venv(True), venv(False)
    shaped.reset()
    plain.reset()
    rng = np.random.default_rng(0)
    index = np.full(copies, type_index)
    for _ in range(episodes):
        x0 = shaped.core.x.copy()
        np.testing.assert_array_equal(x0, plain.core.x)
        phi0 = hand_potential(params, index, x0, 0, n_steps)
        shaped_sum, plain_sum, size, infos, plain_infos = _one_episode(shaped, plain, rng, n_steps, copies)
        returns = np.array([info["episode"]["r"] for info in infos])
        np.testing.assert_allclose(returns, [info["episode"]["r"] for info in plain_infos])
        np.testing.assert_allclose(returns, plain_sum, rtol=1e-5, atol=1e-4)  # the episode return is unshaped
        assert np.abs(phi0).max() > 0.1  # the potential is not negligible here
        # the float32 rewards' rounding is the only error: a few ulps of each reward
        np.testing.assert_array_less(np.abs(shaped_sum - (returns - phi0)), 1e-6 * (size + np.abs(returns)) + 1e-6)


def test_population_vec_env_shaping_telescopes_with_each_agents_type():
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    params = two_types()  # the potential's (N,) type array: agents 0-6 of type 0, 7-9 of type 1
    n_agents, n_steps, copies = 10, 4, 2
    shaped, plain = (
        MinLQGVecEnv(params, n_agents=n_agents, n_steps=n_steps, copies=copies, seed=5, action_bound=4.0, shaping=s)
        for s in (True, False)
    )
    shaped.reset()
    plain.reset()
    type_index = np.tile(shaped.envs[0].type_index, copies)
    rng = np.random.default_rng(1)
    for _ in range(2):  # the second episode starts from an automatic reset
        x0 = np.concatenate([env.x for env in shaped.envs])
        phi0 = hand_potential(params, type_index, x0, 0, n_steps)
        shaped_sum, plain_sum, size, infos, _ = _one_episode(shaped, plain, rng, n_steps, copies * n_agents)
        returns = np.array([info["episode"]["r"] for info in infos])
        np.testing.assert_allclose(returns, plain_sum, rtol=1e-5, atol=1e-4)
        np.testing.assert_array_less(np.abs(shaped_sum - (returns - phi0)), 1e-6 * (size + np.abs(returns)) + 1e-6)
