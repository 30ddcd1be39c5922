"""``minlqg_env.testing``: the assertions pass for the exact expert, fail with a readable message for
the heuristics, their thresholds match a direct ``evaluate``, and the documented example test file
runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from minlqg_env import mfg
from minlqg_env import policies as baselines
from minlqg_env.evaluation import evaluate
from minlqg_env.params import MinLQGParams, preset
from minlqg_env.testing import assert_near_equilibrium, assert_not_worse

ROOT = Path(__file__).resolve().parents[1]
PAPER = MinLQGParams.paper()
SMALL = {"n_agents": 600, "episodes": 3, "seed": 0}


@pytest.mark.parametrize("name", ["paper", "paper-q10", "hetero-2"])
def test_the_expert_passes_and_its_report_is_returned(name):
    params = preset(name)
    report = assert_near_equilibrium(baselines.MFGExpert(params), params, max_cost_gap=0.01)
    direct = evaluate(baselines.MFGExpert(params), params, n_agents=2000, episodes=3, seed=0)
    assert report.exploitability == direct.exploitability and report.cdm_error == direct.cdm_error
    assert report.n_agents == 2000 and report.episodes == 3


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


def test_the_bound_is_the_upper_end_of_the_confidence_interval():
    policy = baselines.make_baseline("lqr-commit", PAPER)
    eq = mfg.solve_equilibrium(PAPER)
    r = evaluate(policy, PAPER, equilibrium=eq, **SMALL)
    expert = evaluate(baselines.MFGExpert(PAPER), PAPER, equilibrium=eq, **SMALL)
    point = r.exploitability / expert.cost_mean
    upper = (r.exploitability + r.exploitability_ci95) / expert.cost_mean
    assert 0 < point < upper
    loose = {"max_cdm_error": 1.0, **SMALL}
    assert_near_equilibrium(policy, PAPER, max_exploitability=upper * 1.001, **loose)
    with pytest.raises(AssertionError, match="95% upper bound"):
        assert_near_equilibrium(policy, PAPER, max_exploitability=upper * 0.999, **loose)  # above the point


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
