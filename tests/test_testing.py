"""``minlqg_env.testing``: the assertions pass for the exact expert, fail with a readable message for
the heuristics, their thresholds match a direct ``evaluate``, and the documented example test file
runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from games import two_types

from minlqg_env import mfg
from minlqg_env import policies as baselines
from minlqg_env.evaluation import evaluate
from minlqg_env.params import MinLQGParams, preset
from minlqg_env.testing import InconclusiveError, assert_near_equilibrium, assert_not_worse

ROOT = Path(__file__).resolve().parents[1]
PAPER = MinLQGParams.paper()
SMALL = {"n_agents": 600, "episodes": 3, "seed": 0}


@pytest.mark.parametrize("name", ["paper", "paper-q10", pytest.param("hetero-2", marks=pytest.mark.slow)])
def test_the_expert_passes_and_its_report_is_returned(name):
    params = preset(name)
    report = assert_near_equilibrium(baselines.MFGExpert(params), params, max_cost_gap=0.01)
    assert report.n_agents == 2000 and report.episodes in (3, 6, 12)  # the sequential test may add episodes
    direct = evaluate(baselines.MFGExpert(params), params, n_agents=2000, episodes=report.episodes, seed=0)
    assert report.exploitability == direct.exploitability and report.cdm_error == direct.cdm_error


def test_lqr_commit_fails_at_a_tight_threshold_with_a_readable_message():
    policy = baselines.make_baseline("lqr-commit", PAPER)
    with pytest.raises(AssertionError) as exc:
        assert_near_equilibrium(policy, PAPER, max_exploitability=0.001, **SMALL)
    message = str(exc.value)
    lines = message.splitlines()
    assert lines[0] == "lqr-commit is not near the equilibrium:"
    assert "exceeds max_exploitability = 0.100%" in lines[1]
    assert lines[-3].startswith("| policy | cost ± 95% CI |") and lines[-1].startswith("| lqr-commit | ")
    assert "CDM error" not in message  # only the bound that failed is named
    # a loose bound passes the same policy
    assert_near_equilibrium(policy, PAPER, max_exploitability=0.5, max_cdm_error=0.2, **SMALL)


def test_zero_control_fails_every_bound():
    with pytest.raises(AssertionError) as exc:
        assert_near_equilibrium(baselines.make_baseline("zero", PAPER), PAPER, max_cost_gap=0.05, **SMALL)
    message = str(exc.value)
    for bound in ("max_exploitability = 1.000%", "max_cdm_error = 0.0200", "max_cost_gap = 5.000%"):
        assert f"exceeds {bound}" in message, message
    assert "| zero | " in message


def _interval(policy, eq):
    r = evaluate(policy, PAPER, equilibrium=eq, **SMALL)
    expert = evaluate(baselines.MFGExpert(PAPER), PAPER, equilibrium=eq, **SMALL)
    return r.exploitability / expert.cost_mean, r.exploitability_ci95 / expert.cost_mean


def test_each_bound_is_decided_by_its_interval():
    """Within the 95% interval: holds; beyond it: fails; containing it at max_episodes: inconclusive."""
    eq = mfg.solve_equilibrium(PAPER)
    once = {"max_cdm_error": 1.0, "max_episodes": SMALL["episodes"], **SMALL}  # no extension
    zero = baselines.make_baseline("zero", PAPER)
    point, half = _interval(zero, eq)
    assert 0 < point - half
    with pytest.raises(AssertionError, match="95% lower bound"):
        assert_near_equilibrium(zero, PAPER, max_exploitability=(point - half) * 0.999, **once)
    assert_near_equilibrium(zero, PAPER, max_exploitability=(point + half) * 1.001, **once)
    policy = baselines.make_baseline("lqr-commit", PAPER)
    point, half = _interval(policy, eq)
    assert 0 < point < point + half
    with pytest.raises(InconclusiveError) as exc:
        assert_near_equilibrium(policy, PAPER, max_exploitability=point, **once)  # inside the interval
    assert not isinstance(exc.value, AssertionError)
    lines = str(exc.value).splitlines()
    assert lines[0].startswith("lqr-commit is inconclusive: raise n_agents or episodes (at 600 agents x 3 episodes")
    assert "95% interval [" in lines[1] and "contains max_exploitability" in lines[1]
    assert lines[-1].startswith("| lqr-commit | ")


# A scalar game whose exact expert costs about 63 and whose exploitability interval at 1000 agents x 2 episodes is
# several times the 1% default (benchmarks/testing_helpers.py measures the rates on it).
NOISY = MinLQGParams.paper(Q=20.0, sigma=0.5, M=500.0, destinations=(-1.0, 1.0), horizon=2.0, initial_mean=0.0)


def test_the_exact_expert_is_not_failed_for_a_small_sample():
    """Issue 21: at 2 episodes the expert's 95% upper bound is 3.2% > 1%; the old rule failed it."""
    expert = baselines.MFGExpert(NOISY)
    first = evaluate(expert, NOISY, n_agents=1000, episodes=2, seed=3)
    upper = (first.exploitability + first.exploitability_ci95) / first.cost_mean
    assert 60 < first.cost_mean < 70 and upper > 0.03  # the false failure of the issue
    report = assert_near_equilibrium(expert, NOISY, n_agents=1000, episodes=2, seed=3)
    assert report.episodes == 8  # two doublings: 2 -> 4 -> 8
    first_two = evaluate(expert, NOISY, n_agents=1000, episodes=8, seed=3).episode_costs[:2]
    assert (first_two == first.episode_costs).all()  # the same seed keeps the first episodes
    with pytest.raises(InconclusiveError, match="inconclusive: raise n_agents or episodes"):
        assert_near_equilibrium(expert, NOISY, n_agents=1000, episodes=2, seed=3, max_episodes=2)


def test_a_decided_failure_does_not_add_episodes():
    with pytest.raises(AssertionError) as exc:
        assert_near_equilibrium(baselines.make_baseline("zero", PAPER), PAPER, max_episodes=100, **SMALL)
    assert "| zero | " in str(exc.value) and "lower bound" in str(exc.value)


@pytest.mark.parametrize(("value", "message"), [(0, "max_episodes must be a positive integer"), (2, "at least")])
def test_max_episodes_is_checked(value, message):
    with pytest.raises(ValueError, match=message):
        assert_near_equilibrium(baselines.MFGExpert(PAPER), PAPER, max_episodes=value, **SMALL)


def test_the_cdm_bound_is_decided_by_each_types_binomial_interval(monkeypatch):
    """two-types (k = 2 unequal types, l = 3): the CDM's interval is ``[max(err - h), max(err + h)]`` over the
    cells, ``h = 1.96 sqrt(P (1 - P) / (N_s E))`` with ``N_s`` the agents of type s counted in the environment
    and ``E`` the episodes; a bound inside it is inconclusive and the message gives both ends."""
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.policies.lqr import LQRCommit

    params = two_types()
    eq = mfg.solve_equilibrium(params)
    monkeypatch.setattr(mfg, "solve_equilibrium", lambda p, *a, **k: eq)  # solved once (about 2 s)
    kw = {"n_agents": 300, "n_steps": 40, "episodes": 2, "seed": 1}
    policy = LQRCommit(params, equilibrium=eq)
    r = evaluate(policy, params, equilibrium=eq, **kw)
    n_s = np.bincount(MinLQGEnv(params, n_agents=300, n_steps=40).type_index, minlength=params.k)
    assert n_s.tolist() == [210, 90]
    half = 1.959963984540054 * np.sqrt(r.cdm * (1 - r.cdm) / (n_s[:, None] * kw["episodes"]))
    err = np.abs(r.cdm - eq.cdm)
    low, high = np.max(err - half), np.max(err + half)
    assert high > low
    with pytest.raises(InconclusiveError) as exc:
        assert_near_equilibrium(
            policy, params, max_exploitability=1e9, max_cdm_error=0.5 * (low + high), max_episodes=2, **kw
        )
    assert f"95% interval [{low:.4f}, {high:.4f}] contains max_cdm_error" in str(exc.value)


def test_assert_not_worse_is_a_paired_comparison():
    expert, commit = baselines.MFGExpert(PAPER), baselines.make_baseline("lqr-commit", PAPER)
    report = assert_not_worse(expert, commit, PAPER, **SMALL)
    assert report.policy == "mfg-expert"
    assert_not_worse(expert, baselines.MFGExpert(PAPER), PAPER, **SMALL)  # a policy is not worse than itself
    with pytest.raises(AssertionError) as exc:
        assert_not_worse(baselines.make_baseline("zero", PAPER), expert, PAPER, **SMALL)
    assert str(exc.value).startswith("zero is worse than mfg-expert:") and "paired, 95%" in str(exc.value)
    assert_not_worse(baselines.make_baseline("zero", PAPER), expert, PAPER, margin=10.0, **SMALL)  # a wide margin


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_exploitability": -0.1}, "max_exploitability must be"),
        ({"max_cdm_error": float("nan")}, "max_cdm_error must be"),
        ({"n_agents": 0}, "n_agents must be a positive integer"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        assert_near_equilibrium(baselines.MFGExpert(PAPER), PAPER, **kwargs)


@pytest.mark.slow  # runs the docs' example file in a pytest subprocess
def test_the_documented_example_test_file_runs():
    example = ROOT / "docs" / "testing_example.py"
    assert example.is_file() and "testing_example.py" in (ROOT / "docs" / "testing.md").read_text()
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(ROOT), str(example)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "3 passed" in done.stdout
