"""An example test file for a project that trains or refactors Min-LQG policies.

Run it with ``python -m pytest docs/testing_example.py``. Each test scores a policy against the
exact mean-field equilibrium with :mod:`minlqg_env.testing`; replace the baselines with your own
policy (anything with ``predict(observations) -> (actions, state)``, e.g. a trained model behind
``minlqg_env.integrations.sb3.SB3Policy.load("runs/my-run")``).
"""

import pytest

from minlqg_env import policies
from minlqg_env.params import MinLQGParams
from minlqg_env.testing import assert_near_equilibrium, assert_not_worse

GAME = MinLQGParams.paper()  # or MinLQGParams.from_file("my_game.toml")


def test_my_policy_is_near_the_equilibrium():
    # "my algorithm still converges": at 95% confidence, exploitability <= 1% of the expert's cost,
    # cost within 1% of the expert's, and the choice distribution within 0.02 of the equilibrium CDM
    policy = policies.MFGExpert(GAME)  # your trained policy here
    report = assert_near_equilibrium(policy, GAME, max_exploitability=0.01, max_cost_gap=0.01)
    print(report)  # the full evaluation, if you want to log it


def test_the_refactor_did_not_make_it_worse():
    # a paired comparison on the same seeds: fails only if the new policy is worse beyond the noise
    old = policies.make_baseline("lqr-commit", GAME)  # e.g. the policy of the last release
    new = policies.MFGExpert(GAME)  # e.g. the policy after the change
    assert_not_worse(new, old, GAME, margin=0.0)


def test_a_heuristic_is_not_the_equilibrium():
    # the helpers fail with a readable message: which bound failed, by how much, and the table row
    with pytest.raises(AssertionError, match="exploitability .* exceeds max_exploitability"):
        assert_near_equilibrium(policies.make_baseline("zero", GAME), GAME)
