"""Scoring: the expert reproduces the equilibrium and is unexploitable; every other baseline is exploitable."""

import json
import math

import numpy as np
import pytest

import baselines as B
from baselines.evaluate import main as evaluate_main
from minlqg_env import MinLQGParams
from minlqg_env.evaluation import comparison_table, evaluate, finite_n_study
from minlqg_env.mfg import solve_equilibrium

GAMES = {q: MinLQGParams.paper(Q=q) for q in (0.1, 10.0)}
EQS = {q: solve_equilibrium(p) for q, p in GAMES.items()}
CDM_TIME_BIAS = 0.005  # FP (continuous time) vs the 100-step discrete game, measured with particles


@pytest.fixture(scope="module")
def reports():
    """Every baseline on both games, N = 10 000, 5 episodes, the same seed (paired)."""
    out = {}
    for q, params in GAMES.items():
        eq = EQS[q]
        pols = {"mfg-expert": B.MFGExpert(params, eq), "lqr-commit": B.LQRCommit(params, equilibrium=eq),
                "greedy-lqr": B.GreedyLQR(params, equilibrium=eq), "zero": B.ZeroControl(params),
                "random": B.RandomPolicy(params)}
        out[q] = {name: evaluate(p, params, n_agents=10_000, episodes=5, seed=1, equilibrium=eq)
                  for name, p in pols.items()}
    return out


@pytest.mark.parametrize("q", list(GAMES))
def test_expert_reproduces_the_equilibrium_cdm_and_mean_path(reports, q):
    r = reports[q]["mfg-expert"]
    lam = EQS[q].cdm[0, 0]
    se = math.sqrt(lam * (1 - lam) / (r.n_agents * r.episodes))
    assert abs(r.cdm[0, 0] - lam) < 4 * se + CDM_TIME_BIAS
    spread = 11.0  # the population's state spread is at most ~|p_j| + noise
    assert r.mean_path_error < 4 * spread / math.sqrt(r.n_agents * r.episodes)


@pytest.mark.parametrize("q", list(GAMES))
def test_expert_is_unexploitable(reports, q):
    r = reports[q]["mfg-expert"]
    assert abs(r.exploitability) <= r.exploitability_ci95 + 1e-4 * r.cost_mean
    assert r.exploitability < 0.005 * r.cost_mean
    # the continuous-time cross-check: the discretisation gap is small and the two costs agree
    assert abs(r.best_response_gap) < r.best_response_gap_ci95 + 0.01 * r.cost_mean
    assert abs(r.exploitability_analytic - r.best_response_gap - r.exploitability) < 1e-6 * r.cost_mean


@pytest.mark.parametrize("q", list(GAMES))
@pytest.mark.parametrize("name", ["lqr-commit", "greedy-lqr", "zero", "random"])
def test_other_baselines_are_exploitable_and_cost_more(reports, q, name):
    r, ex = reports[q][name], reports[q]["mfg-expert"]
    assert r.exploitability - r.exploitability_ci95 > 0
    paired = r.episode_costs - ex.episode_costs  # same seed: same initial states and noise
    assert paired.mean() - 2.776 * paired.std(ddof=1) / math.sqrt(paired.size) > 0


def test_analytic_and_simulated_best_response_costs_agree(reports):
    for q in GAMES:
        for r in reports[q].values():
            assert abs(r.best_response_cost - r.best_response_cost_analytic) < r.cost_ci95 + 0.01 * r.best_response_cost


def test_reports_are_identical_for_identical_seeds():
    params = GAMES[0.1]
    pol = B.GreedyLQR(params, equilibrium=EQS[0.1])
    a = evaluate(pol, params, n_agents=300, episodes=2, seed=7, equilibrium=EQS[0.1]).to_dict()
    b = evaluate(pol, params, n_agents=300, episodes=2, seed=7, equilibrium=EQS[0.1]).to_dict()
    c = evaluate(pol, params, n_agents=300, episodes=2, seed=8, equilibrium=EQS[0.1]).to_dict()
    for d in (a, b, c):
        d.pop("timings")
    assert a == b and a != c
    json.dumps(a)  # JSON-safe


class _Broken:
    name = "broken"

    def __init__(self, actions):
        self.actions = actions

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.actions(obs.shape[0]), state


@pytest.mark.parametrize(
    "actions, message",
    [(lambda n: np.zeros((n, 2)), r"policy 'broken' returned actions of shape \(20, 2\); expected"),
     (lambda n: np.full((n, 1), np.nan), r"policy 'broken' returned non-finite actions"),
     (lambda n: np.zeros(n + 1), r"policy 'broken' returned actions of shape \(21,\)")],
)
def test_bad_policies_get_clear_errors(actions, message):
    with pytest.raises(ValueError, match=message):
        evaluate(_Broken(actions), GAMES[0.1], n_agents=20, episodes=1, equilibrium=EQS[0.1])


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_agents must be a positive integer"):
        evaluate(B.ZeroControl(GAMES[0.1]), GAMES[0.1], n_agents=0, equilibrium=EQS[0.1])
    with pytest.raises(TypeError, match="policy must have a predict"):
        evaluate(object(), GAMES[0.1], equilibrium=EQS[0.1])


def test_single_episode_and_strings():
    r = evaluate(B.ZeroControl(GAMES[0.1]), GAMES[0.1], n_agents=200, episodes=1, equilibrium=EQS[0.1])
    assert np.isfinite(r.cost_ci95) and r.cost_ci95 > 0
    assert "exploitability" in str(r)
    table = comparison_table({"mfg-expert": r, "zero": r})
    assert table.count("\n") == 3 and "+0.00%" in table
    with pytest.raises(ValueError, match="reference 'x' is not among"):
        comparison_table({"zero": r}, reference="x")


def test_finite_n_study_table():
    params = GAMES[0.1]
    study = finite_n_study(B.MFGExpert(params, EQS[0.1]), params, (2, 20, 200), agents_per_size=60,
                           min_episodes=2, n_steps=20)
    assert list(study.n_agents) == [2, 20, 200] and list(study.episodes) == [30, 3, 2]
    assert study.mean_field_cost == pytest.approx(2171.3, rel=1e-3)
    assert str(study).count("\n") == 5
    json.dumps(study.to_dict())


def test_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert evaluate_main(["--policy", "zero", "--n-agents", "50", "--episodes", "2", "--no-progress",
                          "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["policy"] == "zero" and data["n_agents"] == 50
    assert "exploitability" in capsys.readouterr().out


@pytest.mark.slow
def test_expert_discretisation_gap_shrinks_with_the_step():
    """The analytic (continuous-time) gap of the expert is O(dt): clearly larger at 20 steps than at 200."""
    params, eq = GAMES[0.1], EQS[0.1]
    pol = B.MFGExpert(params, eq)
    coarse = evaluate(pol, params, n_agents=10_000, n_steps=20, episodes=8, seed=2, equilibrium=eq)
    fine = evaluate(pol, params, n_agents=10_000, n_steps=200, episodes=8, seed=3, equilibrium=eq)
    assert coarse.best_response_gap - fine.best_response_gap > 2 * math.hypot(
        coarse.best_response_gap_ci95, fine.best_response_gap_ci95) / 1.96
    assert abs(fine.exploitability) < 0.001 * fine.cost_mean
