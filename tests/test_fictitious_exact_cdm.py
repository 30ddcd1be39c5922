"""The exact population CDM of fictitious play (``cdm_exact``, ``cdm_error_exact``), each against a second
computation: a large Monte Carlo population of the environment's dynamics (a binomial interval), the
equilibrium's CDM at a fixed point, and the mixture weights recomputed from the run's components."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from games import planar, two_types

from minlqg_env import preset
from minlqg_env.commands import learning as command
from minlqg_env.learning import BestResponsePolicy, MixturePolicy, fictitious_play
from minlqg_env.learning.oracles import exact_cdm, exact_oracle
from minlqg_env.mean_field import MeanFieldAgents, mean_path_on_grid
from minlqg_env.mfg import solve_equilibrium

SMALL = {"n_agents": 200, "n_steps": 20, "episodes": 1, "progress": False}


def steer_to_the_ends(params, n_steps: int, weights=(0.2, 0.8)) -> MixturePolicy:
    """Two exact best responses, to a mean path resting at the first and at the last destination (their
    choice probabilities differ by 0.1-0.4), mixed with unequal weights."""
    ends = (params.destinations[0], params.destinations[-1])
    paths = [np.tile(np.asarray(p, dtype=float).reshape(1, -1), (n_steps + 1, 1)) for p in ends]
    return MixturePolicy(params, [BestResponsePolicy(params, p) for p in paths], list(weights))


def population_frequencies(params, policy, n_steps: int, copies: int, seed: int) -> np.ndarray:
    """The fraction of ``copies`` agents of each type ending in each cell W_j, simulated (k, l)."""
    out = []
    for s in range(params.k):
        core = MeanFieldAgents(params, np.zeros((n_steps + 1, params.n)), s, copies, n_steps, 100.0)
        rng = np.random.default_rng([seed, s])
        obs = core.reset(rng)
        for _ in range(n_steps):
            actions, _ = policy.predict(obs)
            obs, _, _, infos = core.step(np.asarray(actions).reshape(copies, -1), rng)
        out.append(np.bincount(infos["destination"], minlength=params.l) / copies)
    return np.array(out)


@pytest.mark.parametrize("game", [two_types, planar], ids=["k2-unequal-types-l3", "n2-correlated-initial-law"])
def test_the_exact_cdm_of_a_mixture_is_a_large_populations_choice_frequencies(game):
    """10 000 agents per type: within 4 binomial standard deviations (a stratified mixture's frequencies vary
    less than binomial ones) plus 0.005 for the 40 piecewise-constant control steps (the simulated CDM
    converges to the continuous-time one as the step shrinks: measured 0.0045 at 25 steps, 0.002 at 100 with
    200 000 agents on the n = 2 game). Uniform weights, swapped types or an uncorrelated initial law are off
    by 0.08-0.34 here."""
    params, n_steps, copies = game(), 40, 10_000
    policy = steer_to_the_ends(params, n_steps)
    exact = exact_cdm(policy)
    parts = [exact_cdm(c) for c in policy.components]
    assert np.abs(parts[0] - parts[1]).max() > 0.1  # the weights matter
    np.testing.assert_allclose(exact.sum(axis=1), 1.0, rtol=1e-12)
    got = population_frequencies(params, policy, n_steps, copies, seed=11)
    bound = 4 * np.sqrt(exact * (1 - exact) / copies) + 0.005
    assert np.all(np.abs(got - exact) <= bound), (got, exact, bound)


def test_at_a_fixed_point_the_exact_cdm_is_the_equilibriums():
    """The best response to the equilibrium's path ``xbar^Lambda`` chooses ``F(Lambda) = Lambda``; in a run whose
    oracle always returns it, every row's ``cdm_exact`` is Lambda (the Gibbs solve, tolerance 1e-10 on F) and
    ``cdm_error_exact`` its distance to the run's reference equilibrium."""
    params = two_types()
    eq = solve_equilibrium(params, method="gibbs", tol=1e-10)
    fixed = BestResponsePolicy(params, mean_path_on_grid(eq.cdm, params, 200))
    np.testing.assert_allclose(exact_cdm(fixed), eq.cdm, atol=1e-7)

    result = fictitious_play(params, lambda p, path, previous: fixed, iterations=2, **SMALL)
    for row in result.history[1:]:
        np.testing.assert_allclose(row["cdm_exact"], eq.cdm, atol=1e-7)
        expected = np.abs(np.asarray(row["cdm_exact"]) - result.equilibrium_cdm).max()
        assert row["cdm_error_exact"] == pytest.approx(expected, abs=1e-15)
        assert row["cdm_error_exact"] < 2e-3  # the run's reference is the default (Fokker-Planck) solve


def test_the_history_holds_the_exact_cdm_of_each_iterations_mixture():
    """Uniform fictitious play: row k's exact CDM is the mean of the first k best responses' choice
    probabilities, recomputed from the run's final components; row 0 (zero control) has none."""
    params = two_types()
    result = fictitious_play(params, iterations=3, scheme="fictitious-play", **SMALL)
    rows, parts = result.history, [exact_cdm(c) for c in result.policy.components]
    assert rows[0]["cdm_exact"] is None and np.isnan(rows[0]["cdm_error_exact"])
    for k in (1, 2, 3):
        np.testing.assert_allclose(rows[k]["cdm_exact"], np.mean(parts[:k], axis=0), rtol=1e-12)
        error = np.abs(np.asarray(rows[k]["cdm_exact"]) - result.equilibrium_cdm).max()
        assert rows[k]["cdm_error_exact"] == pytest.approx(error, rel=1e-12)
    np.testing.assert_allclose(rows[-1]["cdm_exact"], exact_cdm(result.policy), rtol=1e-12)
    # the measured CDM is the same population's, with the noise of 200 agents
    assert np.abs(np.asarray(rows[-1]["cdm"]) - np.asarray(rows[-1]["cdm_exact"])).max() < 0.2


class Constant:
    """Not a best response: no exact choice probabilities."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.atleast_2d(obs).shape[0], 1)), state


def test_without_exact_choice_probabilities_the_column_is_empty():
    """An oracle returning another policy (an RL model's stand-in), or the initial population kept in the
    mixture, leave ``cdm_exact`` None and ``cdm_error_exact`` NaN; a mixture of best responses has it."""
    params = preset("paper")
    other = fictitious_play(params, lambda p, path, previous: Constant(), iterations=1, **SMALL)
    kept = fictitious_play(params, iterations=1, scheme="fictitious-play", keep_initial=True, **SMALL)
    for result in (other, kept):
        assert result.history[-1]["cdm_exact"] is None and np.isnan(result.history[-1]["cdm_error_exact"])
    assert exact_cdm(Constant()) is None
    assert exact_cdm(MixturePolicy(params, [Constant(), exact_oracle(params, np.zeros((21, 1)))], [0.5, 0.5])) is None
    assert exact_cdm(MixturePolicy(params, [Constant(), exact_oracle(params, np.zeros((21, 1)))], [0, 1])) is not None


def test_the_command_writes_and_prints_the_exact_cdm(tmp_path, capsys):
    out = tmp_path / "fp"
    argv = ["--iterations", "2", "--n-agents", "100", "--n-steps", "20", "--episodes", "1", "--no-progress"]
    assert command.main([*argv, "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "history.csv").read_text().splitlines()))
    assert json.loads(rows[0]["cdm_exact"]) is None and rows[0]["cdm_error_exact"] == "nan"
    report = json.loads((out / "report.json").read_text())
    for row, saved in zip(rows[1:], report["history"][1:], strict=True):
        np.testing.assert_allclose(json.loads(row["cdm_exact"]), saved["cdm_exact"], rtol=1e-15)
        assert float(row["cdm_error_exact"]) == pytest.approx(saved["cdm_error_exact"], rel=1e-15)
    printed = capsys.readouterr().out
    assert printed.count("(exact ") == 2 and "exact CDM error" in printed
