"""Pins of fictitious play (issue 20), each against a second computation: the evaluation seed of
iteration k, the mixture's stratified assignment by type (a brute-force loop), and the oracle gap's
weighing of the types by their fractions (by hand, on a policy that is exact for one type)."""

from __future__ import annotations

import numpy as np
import pytest
from games import two_types

from minlqg_env.core import ObservationLayout
from minlqg_env.env import MinLQGEnv
from minlqg_env.evaluation import evaluate
from minlqg_env.learning.fictitious_play import FictitiousPlay
from minlqg_env.learning.oracles import exact_oracle, mean_field_costs, oracle_gap
from minlqg_env.mfg import solve_equilibrium
from minlqg_env.policies import MixturePolicy, ZeroPolicy, stratified_assignment


class Constant:
    """Every agent plays ``u = value`` (to read off which component an agent was given)."""

    def __init__(self, params, value: float) -> None:
        self.params, self.value = params, value

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        return np.full((obs.shape[0], self.params.m), self.value), state


def brute_force_assignment(type_index, weights):
    """Agent by agent: the r-th of the c agents of its type sits at (r + 1/2) / c and plays the first
    component whose cumulative weight exceeds it."""
    cumulative = np.cumsum(weights) / np.sum(weights)
    out = []
    for i, s in enumerate(type_index):
        same = [j for j in range(len(type_index)) if type_index[j] == s]
        q = (same.index(i) + 0.5) / len(same)
        out.append(next((c for c, edge in enumerate(cumulative) if q < edge), len(weights) - 1))
    return np.array(out)


# --------------------------------------------------------------------------- the evaluation seeds
def test_iteration_k_is_measured_on_episodes_seeded_from_seed_and_k():
    params = two_types()
    fixed = ZeroPolicy(params)
    kw = {"n_agents": 30, "n_steps": 8, "episodes": 2}
    algo = FictitiousPlay(params, lambda p, path, previous: fixed, scheme="best-response", seed=5, gap_copies=10, **kw)
    rows = [algo.iteration() for _ in range(2)]
    # the population is the same policy at iterations 1 and 2: only the episodes can differ
    assert rows[0]["cost"] != rows[1]["cost"]
    equilibrium = algo.equilibrium  # the cost checked does not depend on it (solved once, by the loop: 2 s)
    for k, row in zip((1, 2), rows, strict=True):
        seed = int(np.random.SeedSequence([5, k]).generate_state(1)[0])
        report = evaluate(MixturePolicy(params, [fixed], [1.0]), params, seed=seed, equilibrium=equilibrium, **kw)
        assert row["iteration"] == k and row["cost"] == pytest.approx(report.cost_mean, rel=1e-12)
    # and another run seed gives other episodes at the same iteration
    other = FictitiousPlay(params, lambda p, path, previous: fixed, scheme="best-response", seed=6, gap_copies=10, **kw)
    assert other.iteration()["cost"] != rows[0]["cost"]


# ----------------------------------------------------------------------- the stratified assignment
@pytest.mark.parametrize(
    ("type_index", "weights"),
    [
        (np.repeat([0, 1], [7, 3]), [0.5, 0.5]),
        (np.repeat([0, 1], [7, 3]), [0.2, 0.3, 0.5]),
        (np.array([1, 0, 0, 1, 0, 1, 1, 0, 0, 0, 1]), [0.25, 0.75]),
        (np.array([0, 0, 0, 0, 1]), [0.6, 0.4]),
    ],
)
def test_the_stratified_assignment_is_the_brute_force_per_type(type_index, weights):
    got = stratified_assignment(type_index, np.asarray(weights), 2)
    np.testing.assert_array_equal(got, brute_force_assignment(type_index, weights))
    for s in (0, 1):  # every component gets its share of every type, up to one agent
        rows = type_index == s
        counts = np.bincount(got[rows], minlength=len(weights))
        assert np.all(np.abs(counts - rows.sum() * np.asarray(weights)) <= 1)


def test_a_mixture_assigns_by_the_agents_types_not_only_their_number():
    params = two_types()
    env = MinLQGEnv(params, n_agents=10, n_steps=4)
    obs = env.reset_arrays(seed=0)
    weights = [0.5, 0.5]
    mix = MixturePolicy(params, [Constant(params, 0.0), Constant(params, 1.0)], weights)
    layout = ObservationLayout.from_params(params)
    type_index = layout.split(obs)[3]
    np.testing.assert_array_equal(type_index, np.repeat([0, 1], [7, 3]))
    actions, _ = mix.predict(obs)
    np.testing.assert_array_equal(actions[:, 0], brute_force_assignment(type_index, weights))
    # the same number of rows with the types in another order: another assignment (not a cached one)
    shuffled = obs[::-1].copy()
    actions, _ = mix.predict(shuffled)
    np.testing.assert_array_equal(actions[:, 0], brute_force_assignment(type_index[::-1], weights))


# ------------------------------------------------------------------------------ the oracle gap
class ExactForTypeZero:
    """The exact best response for type-0 rows, zero control for the others."""

    def __init__(self, params, path) -> None:
        self.params = params
        self.exact = exact_oracle(params, path)
        self.layout = ObservationLayout.from_params(params)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        u, _ = self.exact.predict(obs, deterministic=True)
        u = np.array(u, dtype=float).reshape(obs.shape[0], self.params.m)
        u[self.layout.split(obs)[3] != 0] = 0.0
        return u, state


def test_the_oracle_gap_weighs_the_types_by_their_fractions():
    params = two_types()
    assert params.fractions == pytest.approx((0.7, 0.3))
    n_steps, copies, seed = 20, 200, 3
    path = solve_equilibrium(params).mean_path.on_grid(n_steps)
    policy = ExactForTypeZero(params, path)
    exact = exact_oracle(params, path)
    kw = {"copies": copies, "n_steps": n_steps, "seed": seed}
    by_type = [
        float(np.mean(mean_field_costs(policy, params, exact.mean_path, type_index=s, **kw)))
        - float(np.mean(mean_field_costs(exact, params, exact.mean_path, type_index=s, **kw)))
        for s in (0, 1)
    ]
    assert by_type[0] == 0.0 and by_type[1] > 0  # paired: type 0 plays the exact response
    assert oracle_gap(policy, params, path, **kw) == pytest.approx(0.3 * by_type[1], rel=1e-12)
