"""Pins for BestResponseEnv: the left-point running cost on a moving path, and the finite-population learner.

The rewards are recomputed by hand from the learner's states and the path evaluated at the step's
left point; the finite-population learner is checked against the same agent of a plain
:class:`MinLQGEnv` run with the same seed and the same actions.
"""

from __future__ import annotations

import numpy as np
import pytest
from games import moving_path, planar, three_destinations, two_types

from minlqg_env.best_response_env import BestResponseEnv
from minlqg_env.env import MinLQGEnv


def quad(v: np.ndarray, W: np.ndarray) -> float:
    """``1/2 v'Wv``."""
    return 0.5 * float(v @ np.asarray(W, dtype=float) @ v)


@pytest.mark.parametrize("game", [three_destinations, planar])
def test_running_cost_is_taken_at_the_left_point_of_a_moving_path(game):
    params = game()
    agent = params.types[0]
    n_steps = 5
    path = moving_path(params)
    env = BestResponseEnv(params, population=path, n_steps=n_steps, action_bound=10.0)
    dt = params.horizon / n_steps
    env.reset(seed=4)
    rng = np.random.default_rng(1)
    total = 0.0
    for k in range(n_steps):
        x = env.x
        u = rng.uniform(-2.0, 2.0, size=params.m)
        _, reward, terminated, _, info = env.step(u)
        xbar_left = path(k * dt)
        expected = -dt * (quad(x - xbar_left, agent.Q) + quad(u, agent.R))
        if k == n_steps - 1:
            assert terminated
            expected -= min(quad(env.x - np.asarray(p, dtype=float), agent.M) for p in params.destinations)
        # the right point xbar(t_{k+1}) gives another number on this path
        assert abs(quad(x - path((k + 1) * dt), agent.Q) - quad(x - xbar_left, agent.Q)) * dt > 1e-6
        assert reward == pytest.approx(expected, rel=1e-10, abs=1e-12)
        total += reward
    assert info["cost"] == pytest.approx(-total, rel=1e-10)


class LinearPolicy:
    """A deterministic ``predict`` policy that depends on the whole observation (state, time, mean, type)."""

    def __init__(self, obs_dim: int, m: int) -> None:
        self.gain = np.random.default_rng(0).normal(0.0, 0.5, size=(obs_dim, m))

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.asarray(obs, dtype=float) @ self.gain, state


@pytest.mark.parametrize("type_index", [0, 1])
def test_finite_population_learner_is_the_first_agent_of_its_type(type_index):
    params = two_types()
    N, n_steps, seed = 10, 4, 8
    first_of_type = int(np.cumsum([0, *params.type_counts(N)])[type_index])  # 0 or 7: type counts (7, 3)
    reference = MinLQGEnv(params, n_agents=N, n_steps=n_steps)
    policy = LinearPolicy(reference.observation_layout.dim, params.m)
    env = BestResponseEnv(params, population=policy, n_agents=N, n_steps=n_steps, type_index=type_index)
    obs, _ = env.reset(seed=seed)
    ref_obs = reference.reset_arrays(seed=seed)
    np.testing.assert_array_equal(obs, ref_obs[first_of_type])
    np.testing.assert_array_equal(env.x, reference.x[first_of_type])
    assert reference.type_index[first_of_type] == type_index
    rng = np.random.default_rng(2)
    for _ in range(n_steps):
        u = rng.uniform(-3.0, 3.0, size=params.m)
        actions = policy.predict(ref_obs)[0]
        actions[first_of_type] = u
        obs, reward, terminated, _, info = env.step(u)
        ref_obs, ref_rewards, ref_done, ref_info = reference.step_arrays(actions)
        np.testing.assert_array_equal(obs, ref_obs[first_of_type])
        np.testing.assert_array_equal(env.x, reference.x[first_of_type])
        assert reward == ref_rewards[first_of_type]
        assert terminated == ref_done
    assert info["cost"] == ref_info["cost"][first_of_type]
    assert info["destination"] == ref_info["destination"][first_of_type]


def test_the_global_state_lists_each_agents_coordinates_together_then_the_time():
    """``state()`` is ``[x_0, ..., x_{N-1}, t]`` with each agent's n coordinates side by side (row-major), on the
    planar game (n = 2, where the column-major order differs), after a step that moves the agents apart
    (round 8's #262)."""
    params = planar()
    env = MinLQGEnv(params, n_agents=3, n_steps=4)
    env.reset_arrays(seed=1)
    env.step_arrays(np.array([[1.0, -2.0], [3.0, 0.5], [-1.0, 4.0]]))
    x = env.x
    want = [x[0, 0], x[0, 1], x[1, 0], x[1, 1], x[2, 0], x[2, 1], env.time]
    np.testing.assert_array_equal(env.state(), np.array(want, dtype=np.float32))
    assert env.time == pytest.approx(params.horizon / 4)
