"""``benchmarks/policy_gap.py``'s control error, against what a known offset must give.

A policy that plays a reference's control (here the greedy LQR, so that no equilibrium is
solved) plus a constant offset c has, at every step, an error of
exactly c for every agent: RMS ``‖c‖ / sqrt(m)``, mean ``mean(c)``, and a cost of
``Σ_s α_s ½ c′R_s c · Δt`` per step, α_s the share of type s in the population. On ``two_types``
(unequal fractions and R) and ``planar`` (m = 2) a per-type R, a missing ½ or Δt, or the wrong
axis breaks one of those.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from games import planar, two_types

from minlqg_env.env import MinLQGEnv
from minlqg_env.policies import GreedyLQR

_SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "policy_gap.py"
_spec = importlib.util.spec_from_file_location("policy_gap", _SCRIPT)
policy_gap = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(policy_gap)


class _Offset:
    def __init__(self, reference, offset):
        self.expert = reference
        self.offset = np.asarray(offset, dtype=float)

    def predict(self, obs, deterministic=True):
        u, state = self.expert.predict(obs)
        return u + self.offset, state


@pytest.mark.parametrize(("make", "offset"), [(two_types, [1.5]), (planar, [0.7, -0.4])])
def test_a_constant_offset_costs_its_half_quadratic_form_weighted_by_the_types(make, offset):
    params = make()
    n_agents, n_steps = 50, 8
    reference = GreedyLQR(params)  # any reference: the error is the offset whatever u* is (the solve is skipped)
    policy = _Offset(reference, offset)
    gap = policy_gap.control_gap(policy, params, n_agents, n_steps, episodes=2, seed=3, reference=reference)
    c = np.asarray(offset)
    env = MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps)
    share = np.bincount(env.type_index, minlength=params.k) / n_agents
    per_step = sum(share[s] * 0.5 * c @ np.asarray(t.R) @ c for s, t in enumerate(params.types)) * env.dt
    np.testing.assert_allclose(gap["cost"], per_step, rtol=1e-12)
    np.testing.assert_allclose(gap["rms_error"], np.sqrt(np.mean(c**2)), rtol=1e-12)
    np.testing.assert_allclose(gap["mean_error"], c.mean(), rtol=1e-12, atol=1e-12)
    assert gap["expert_cost"] > 0 and np.all(gap["rms_expert"] > 0)


def test_with_the_policy_moving_the_population_its_own_paths_and_cost_are_scored():
    """``mover="policy"``: the population moves with the policy's clipped controls, so the reported cost is the
    policy's own cost on those episodes (a rollout of the policy in ``MinLQGEnv`` on the same seeds, by hand), and
    the error is still the offset at every step. With ``mover="reference"`` the cost is the reference's."""
    params = two_types()
    n_agents, n_steps, episodes, seed = 40, 6, 2, 11
    reference = GreedyLQR(params)
    offset = np.array([2.5])
    policy = _Offset(reference, offset)
    gaps = {
        mover: policy_gap.control_gap(policy, params, n_agents, n_steps, episodes, seed, reference, mover=mover)
        for mover in ("policy", "reference")
    }
    env = MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps)
    by_hand = {}
    for name, player in (("policy", policy), ("reference", reference)):
        costs = []
        for e in range(episodes):
            obs, info = env.reset_arrays(seed=seed + e), {}
            for _ in range(n_steps):
                u = np.clip(player.predict(obs)[0], -env.action_bound, env.action_bound)
                obs, _, _, info = env.step_arrays(np.asarray(u).reshape(n_agents, params.m))
            costs.append(np.mean(info["cost"]))
        by_hand[name] = np.mean(costs)
    for mover in ("policy", "reference"):
        np.testing.assert_allclose(gaps[mover]["expert_cost"], by_hand[mover], rtol=1e-12)
        np.testing.assert_allclose(gaps[mover]["mean_error"], offset.mean(), rtol=1e-12)
    assert by_hand["policy"] != pytest.approx(by_hand["reference"], rel=1e-3)
    with pytest.raises(ValueError, match="mover must be"):
        policy_gap.control_gap(policy, params, n_agents, n_steps, episodes, seed, reference, mover="expert")
