"""Tests that kill the survivors of benchmarks/mutation.py on evaluation.py and learning/.

Named after their module (``test_evaluation_*``, ``test_fictitious_play_*``, ``test_oracles_*``,
``test_learning_rl_*``) so that the script's ``-k`` selects them. Each number is checked against
something computed another way (a Monte Carlo mean, a brute-force loop), on the asymmetric games
of tests/games.py.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from games import moving_path, planar

from minlqg_env import mfg
from minlqg_env.evaluation import evaluate, expected_value
from minlqg_env.params import MinLQGParams


def _monte_carlo(br: mfg.BestResponse, mean: np.ndarray, cov: np.ndarray, draws: int, seed: int) -> tuple[float, float]:
    """Mean and standard error of ``V(0, x0)``, ``x0 ~ N(mean, cov)`` drawn by numpy's multivariate normal."""
    x0 = np.random.default_rng(seed).multivariate_normal(mean, cov, size=draws)
    v = br.value(0.0, x0)
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(draws))


def test_evaluation_expected_value_for_n_2_with_a_correlated_initial_covariance_is_a_monte_carlo_mean():
    cov = np.array([[4.0, 3.0], [3.0, 2.5]])  # strongly correlated and non-isotropic: the law matters here
    params = MinLQGParams.from_dict({**planar().to_dict(), "initial_cov": cov.tolist()})
    mean0 = np.asarray(params.initial_mean, dtype=float)
    br = mfg.best_response(params, moving_path(params), 0)
    mean, se = _monte_carlo(br, mean0, cov, 200_000, seed=12345)
    (value,) = expected_value([br], params, seed=5)
    tol = 4 * np.sqrt(1 + 10) * se  # the package's 20 000 draws have ~ sqrt(10) times this error
    assert abs(value - mean) < tol, (value, mean, se)
    # the uncorrelated law and the law of the transposed Cholesky factor are told apart
    chol = np.linalg.cholesky(cov)
    for wrong in (np.diag(np.diag(cov)), chol.T @ chol):
        assert abs(_monte_carlo(br, mean0, wrong, 200_000, seed=7)[0] - mean) > 2 * tol


def test_evaluation_report_text_shows_every_number_with_its_sign_and_scale():
    from games import three_destinations

    from minlqg_env.policies.simple import ZeroControl

    params = three_destinations()
    eq = _three_destinations_equilibrium()
    report = evaluate(ZeroControl(params), params, n_agents=10, n_steps=5, episodes=3, seed=2, equilibrium=eq)
    assert report.exploitability > 0
    assert "(% of J*: the expert not scored on these seeds; analytic" in str(report)
    report = report.with_equilibrium_cost(20.0)  # J*, the one basis of every percentage
    text = str(report)
    percent = 100 * report.exploitability / 20.0  # computed here, not by the report
    assert f"({percent:.2f}% of J* = 20.00, the expert's cost; analytic {report.exploitability_analytic:.2f}" in text
    assert f"exploitability            {report.exploitability:12.2f} +- {report.exploitability_ci95:.2f}" in text
    assert "cost by type" not in text  # one type: no per-type line
    assert f"(max error {report.cdm_error:.3f})" in text
    assert "N = 10, 5 steps, 3 episodes, seed 2" in text


def test_evaluation_report_text_shows_both_choice_distributions_to_three_decimals():
    """The numbers printed on the CDM line, read back, are the report's CDM and the equilibrium's to
    within the half-unit of the third decimal (not rounded to whole numbers)."""
    import re

    from games import three_destinations

    from minlqg_env.policies.simple import ZeroControl

    params = three_destinations()
    eq = _three_destinations_equilibrium()
    report = evaluate(ZeroControl(params), params, n_agents=40, n_steps=5, episodes=2, seed=2, equilibrium=eq)
    for cdm in (report.cdm, report.equilibrium_cdm):
        assert np.any((cdm > 0.01) & (cdm < 0.99))  # not all 0 or 1: a rounding to 0 decimals shows
    (line,) = [row for row in str(report).splitlines() if "choice distribution" in row]
    shown, equilibrium = line.split("(max error")[0].split("vs equilibrium")
    for text, cdm in ((shown, report.cdm), (equilibrium, report.equilibrium_cdm)):
        numbers = [float(v) for v in re.findall(r"-?\d+\.\d*(?:e-?\d+)?", text)]
        np.testing.assert_allclose(numbers, cdm.ravel(), atol=5e-4 + 1e-12)


def test_evaluation_prints_progress_only_when_asked(capsys):
    """``progress=False`` (the default) prints nothing; ``progress=True`` prints the bar's lines (in a
    log, not a terminal: plain lines on stderr)."""
    from games import three_destinations

    from minlqg_env.policies.simple import ZeroControl

    params = three_destinations()
    eq = _three_destinations_equilibrium()
    kw = {"n_agents": 10, "n_steps": 5, "episodes": 2, "seed": 0, "equilibrium": eq}
    evaluate(ZeroControl(params), params, **kw)
    evaluate(ZeroControl(params), params, progress=False, **kw)
    assert capsys.readouterr() == ("", "")
    evaluate(ZeroControl(params), params, progress=True, **kw)
    out, err = capsys.readouterr()
    assert out == "" and "evaluate" in err


_SOLVE = mfg.solve_equilibrium


@functools.cache
def _three_destinations_equilibrium():
    from games import three_destinations

    return _SOLVE(three_destinations())


# ------------------------------------------------------------------------------ learning/oracles.py
class _Constant:
    """A policy that plays the same action ``u`` (m,) for every agent."""

    def __init__(self, u) -> None:
        self.u = np.asarray(u, dtype=float)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(self.u, (np.shape(obs)[0], 1)), state


def _constant_control_cost(params, s: int, u: np.ndarray, path, n_steps: int, rng) -> tuple[float, float]:
    """E[J] of type ``s`` playing the constant ``u`` against ``path``: the running part by propagating
    the mean and covariance of the exact ZOH steps, the terminal part by a Monte Carlo mean over the
    law at T (drawn here). Returns (expected cost, standard error of its Monte Carlo part)."""
    from minlqg_env.dynamics import discretise

    t = params.types[s]
    dt = params.horizon / n_steps
    d = discretise(t, dt)
    m, S = np.asarray(params.initial_mean, dtype=float), np.asarray(params.initial_cov, dtype=float)
    running = 0.0
    for k in range(n_steps):
        e = m - path(k * dt)
        running += dt * 0.5 * (np.trace(t.Q @ S) + e @ t.Q @ e + u @ t.R @ u)
        m, S = d.Ad @ m + d.Bd @ u, d.Ad @ S @ d.Ad.T + d.noise_cov
    xT = rng.multivariate_normal(m, S, size=200_000)
    diff = xT[:, None, :] - params.destinations[None, :, :]  # (draws, l, n)
    terminal = 0.5 * np.einsum("dli,ij,dlj->dl", diff, t.M, diff).min(axis=1)
    return running + float(terminal.mean()), float(terminal.std() / np.sqrt(terminal.size))


@pytest.mark.parametrize(("name", "s"), [("two-types", 1), ("planar", 0)])
def test_oracles_mean_field_costs_of_a_constant_control_match_the_propagated_moments(name, s):
    from games import game

    from minlqg_env.learning.oracles import mean_field_costs

    params = game(name)
    path = moving_path(params)
    u = np.linspace(0.4, -0.3, params.m)
    cost = mean_field_costs(_Constant(u), params, path, type_index=s, copies=4000, n_steps=40, seed=1)
    expected, se_terminal = _constant_control_cost(params, s, u, path, 40, np.random.default_rng(0))
    se = cost.std() / np.sqrt(cost.size)
    assert abs(cost.mean() - expected) < 4 * (se + se_terminal), (cost.mean(), expected, se)


def test_oracles_mean_field_costs_clip_to_the_action_bound_and_default_to_2000_copies_100_steps_seed_0():
    from games import two_types

    from minlqg_env.core import DEFAULT_ACTION_BOUND
    from minlqg_env.learning.oracles import mean_field_costs

    params = two_types()
    path = moving_path(params)
    huge = mean_field_costs(_Constant([1e6]), params, path, copies=50, n_steps=10, seed=4)
    at_bound = mean_field_costs(_Constant([DEFAULT_ACTION_BOUND]), params, path, copies=50, n_steps=10, seed=4)
    np.testing.assert_array_equal(huge, at_bound)
    low = mean_field_costs(_Constant([1e6]), params, path, copies=50, n_steps=10, seed=4, action_bound=0.5)
    np.testing.assert_array_equal(low, mean_field_costs(_Constant([0.5]), params, path, copies=50, n_steps=10, seed=4))
    default = mean_field_costs(_Constant([0.2]), params, path)
    assert default.shape == (2000,)
    np.testing.assert_array_equal(
        default, mean_field_costs(_Constant([0.2]), params, path, type_index=0, copies=2000, n_steps=100, seed=0)
    )


def test_oracles_make_oracle_names_labels_and_refusals():
    from minlqg_env.learning.oracles import ORACLES, RL_ALGOS, exact_oracle, make_oracle

    assert ORACLES == ("exact", *RL_ALGOS) and "ppo" in RL_ALGOS
    assert make_oracle("exact") == (exact_oracle, "exact")

    def my_oracle(params, mean_path, previous_policy):
        return None

    assert make_oracle(my_oracle) == (my_oracle, "my_oracle")
    with pytest.raises(ValueError, match="the exact oracle takes no RL options"):
        make_oracle("exact", total_steps=10)
    with pytest.raises(ValueError, match="RL options are for the named RL oracles"):
        make_oracle(my_oracle, total_steps=10)
    with pytest.raises(ValueError, match="best_response must be one of"):
        make_oracle("exactly")
    with pytest.raises(TypeError, match="best_response must be one of"):
        make_oracle(3)
    params = planar()
    policy = exact_oracle(params, np.zeros((11, 2)), previous_policy=object())
    assert len(policy.responses) == params.k


def test_oracles_oracle_gap_of_the_exact_response_is_zero_and_its_defaults_are_2000_copies_100_steps_seed_0():
    from games import two_types

    from minlqg_env.learning.oracles import oracle_gap

    params = two_types()
    grid = np.array([moving_path(params)(t) for t in np.linspace(0, params.horizon, 101)])
    from minlqg_env.learning.oracles import exact_oracle

    assert oracle_gap(exact_oracle(params, grid), params, grid, copies=30, n_steps=100, seed=1) == 0.0
    zero = _Constant([0.0])
    assert oracle_gap(zero, params, grid) == oracle_gap(zero, params, grid, copies=2000, n_steps=100, seed=0)


# ------------------------------------------------------------------------ learning/fictitious_play.py
def _brute_force_weights(scheme: str, keep_initial: bool, damping: float, iterations: int) -> np.ndarray:
    """The mixture weights by their recurrences, with the components as a list of (index, weight)."""
    w = {0: 1.0}
    for k in range(1, iterations + 1):
        if scheme == "fictitious-play":  # the running average of the best responses (and pi_0 if kept)
            count = k + 1 if keep_initial else k
            w = {i: (1.0 / count if (i > 0 or keep_initial) else 0.0) for i in range(k + 1)}
        elif scheme == "damped":  # pi_k = (1 - d) pi_{k-1} + d BR_k, pi_0 dropped unless kept
            w = {i: (1.0 - damping) * v for i, v in w.items()} | {k: damping}
            if not keep_initial:
                w[0] = 0.0
        else:  # the last best response only
            w = {i: float(i == k) for i in range(k + 1)}
        total = sum(w.values())
        w = {i: v / total for i, v in w.items()}
    return np.array([w[i] for i in range(iterations + 1)])


@pytest.mark.parametrize(
    ("scheme", "keep_initial"),
    [("fictitious-play", True), ("damped", True), ("best-response", True)],  # without pi_0: test_learning
)
def test_fictitious_play_weights_follow_the_schemes_recurrences(scheme, keep_initial, monkeypatch):
    from games import three_destinations

    from minlqg_env.learning import FictitiousPlay, ZeroPolicy

    params = three_destinations()
    monkeypatch.setattr(mfg, "solve_equilibrium", lambda p: _three_destinations_equilibrium())  # solved once
    calls = []

    def oracle(params, mean_path, previous_policy):
        calls.append(previous_policy)
        return ZeroPolicy(params)

    fp = FictitiousPlay(
        params,
        oracle,
        n_agents=12,
        n_steps=4,
        episodes=1,
        scheme=scheme,
        damping=0.3,
        keep_initial=keep_initial,
        gap_copies=5,
    )
    for k in range(1, 4):
        row = fp.iteration()
        assert row["iteration"] == k == fp.k == len(fp.history) - 1
        np.testing.assert_allclose(fp.weights, _brute_force_weights(scheme, keep_initial, 0.3, k), rtol=1e-12)
        assert calls[-1] is fp.components[-2]  # the oracle is handed the previous best response
    assert fp.result().config["damping"] == (0.3 if scheme == "damped" else None)
    assert fp.result().config["iterations"] == 3 and fp.result().config["keep_initial"] is keep_initial


def _replayed_zero_control(params, n_agents: int, n_steps: int, episodes: int, seed: int):
    """Replay :func:`evaluate`'s rollout of zero control: episode e seeded with
    ``SeedSequence(seed).generate_state(episodes + 1)[e]``; the initial states, the empirical mean
    on the grid and the costs of every agent, by a plain loop."""
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps)
    initial, means, costs = [], [], []
    for episode_seed in np.random.SeedSequence(seed).generate_state(episodes + 1)[:episodes]:
        env.reset_arrays(seed=int(episode_seed))
        initial.append(env.x.copy())
        path = [env.x.mean(axis=0)]
        for _ in range(n_steps):
            _, _, _, info = env.step_arrays(np.zeros((n_agents, params.m)))
            path.append(env.x.mean(axis=0))
        means.append(path)
        costs.append(info["cost"])
    return np.array(initial), np.array(means), np.array(costs)


def test_evaluation_mean_path_error_and_the_analytic_ci_are_recomputed_from_a_replayed_rollout():
    from games import three_destinations
    from scipy.stats import t as student_t

    from minlqg_env.policies.simple import ZeroControl

    params, eq = three_destinations(), _three_destinations_equilibrium()
    N, K, E, seed = 9, 6, 4, 11
    report = evaluate(ZeroControl(params), params, n_agents=N, n_steps=K, episodes=E, seed=seed, equilibrium=eq)
    initial, means, costs = _replayed_zero_control(params, N, K, E, seed)
    path = means.mean(axis=0)  # (K + 1, n), the episode-averaged empirical mean
    np.testing.assert_allclose(report.mean_path, path, rtol=0, atol=1e-12)
    gaps = np.abs(path - eq.mean_path(np.linspace(0.0, params.horizon, K + 1)))
    assert report.mean_path_error == pytest.approx(gaps.max(), abs=1e-12) and gaps.max() > gaps.min() + 1e-3
    # the analytic exploitability: J_i - V(0, x_i(0)), its CI over the E episode means (Student t)
    br = mfg.best_response(params, path, 0)
    cv = costs - br.value(0.0, initial.reshape(-1, params.n)).reshape(E, N)
    assert report.exploitability_analytic == pytest.approx(cv.mean(), rel=1e-9)
    by_episode = cv.mean(axis=1)
    half = student_t.ppf(0.975, E - 1) * by_episode.std(ddof=1) / np.sqrt(E)
    assert report.exploitability_analytic_ci95 == pytest.approx(half, rel=1e-9)


def test_evaluation_a_single_episode_ci_is_1_96_agent_level_standard_errors_recomputed_from_a_replay():
    """With one episode the CIs are ``1.96 s / sqrt(N)``, s the agents' sample standard deviation
    (divisor N - 1), of the costs and of the analytic gaps ``J_i - V(0, x_i(0))``, here summed by
    hand from a replayed rollout; with one agent they are NaN."""
    from games import three_destinations

    from minlqg_env.policies.simple import ZeroControl

    params, eq = three_destinations(), _three_destinations_equilibrium()
    N, K, seed = 7, 5, 3
    report = evaluate(ZeroControl(params), params, n_agents=N, n_steps=K, episodes=1, seed=seed, equilibrium=eq)
    initial, means, costs = _replayed_zero_control(params, N, K, 1, seed)
    br = mfg.best_response(params, means.mean(axis=0), 0)
    gaps = costs[0] - br.value(0.0, initial.reshape(-1, params.n))

    def half_width(x):
        s = np.sqrt(sum((v - sum(x) / N) ** 2 for v in x) / (N - 1))
        return 1.96 * s / np.sqrt(N)

    assert report.cost_ci95 == pytest.approx(half_width(costs[0]), rel=1e-9)
    assert report.exploitability_analytic_ci95 == pytest.approx(half_width(gaps), rel=1e-9)
    one = evaluate(ZeroControl(params), params, n_agents=1, n_steps=K, episodes=1, seed=seed, equilibrium=eq)
    assert np.isnan(one.cost_ci95) and np.isnan(one.exploitability_analytic_ci95)


def test_evaluation_finite_n_study_runs_10_000_agent_episodes_per_size_and_at_least_5_episodes():
    """The documented defaults: each size N runs ``max(5, 10 000 // N)`` episodes of 100 steps: 136
    for N = 73 (73 x 136 = 9928 <= 10 000 < 73 x 137), 5 for N = 3000 (3 whole episodes fit)."""
    import inspect

    from games import three_destinations

    from minlqg_env.evaluation import finite_n_study
    from minlqg_env.policies.simple import ZeroControl

    params, eq = three_destinations(), _three_destinations_equilibrium()
    study = finite_n_study(ZeroControl(params), params, (73, 3000), n_steps=1, equilibrium=eq)
    assert study.episodes.tolist() == [136, 5]
    assert inspect.signature(finite_n_study).parameters["n_steps"].default == 100
    rows = str(study).splitlines()
    assert rows[2].startswith("| 73 | 136 |") and rows[3].startswith("| 3000 | 5 |")


@pytest.mark.slow
def test_evaluation_the_analytic_monte_carlo_of_n_2_is_seeded_by_the_last_word_of_the_seed_sequence():
    """For n >= 2 the analytic best-response cost is a 20 000-draw Monte Carlo mean; its seed is the word
    after the episodes' seeds, ``SeedSequence(seed).generate_state(episodes + 1)[-1]`` (so the same seed
    gives the same number, and the episodes' noise does not feed it)."""
    from minlqg_env.policies.simple import ZeroControl

    params = planar()
    eq = mfg.solve_equilibrium(params, "gibbs")  # the particle solve may run out of its time budget
    E, seed = 2, 5
    report = evaluate(ZeroControl(params), params, n_agents=6, n_steps=4, episodes=E, seed=seed, equilibrium=eq)
    mc_seed = int(np.random.SeedSequence(seed).generate_state(E + 1)[-1])
    br = mfg.best_response(params, report.mean_path, 0)
    assert report.best_response_cost_analytic == pytest.approx(expected_value([br], params, seed=mc_seed)[0], rel=1e-12)


def test_oracles_make_oracle_builds_each_rl_oracle_with_its_options_and_mean_field_costs_refuse_a_bad_bound():
    from games import two_types

    from minlqg_env.learning.oracles import RL_ALGOS, make_oracle, mean_field_costs
    from minlqg_env.learning.rl import RLOracle

    for algo in RL_ALGOS:
        oracle, label = make_oracle(algo, timesteps=64, copies=3, seed=2)
        assert isinstance(oracle, RLOracle) and label == algo == oracle.algo
        assert (oracle.timesteps, oracle.copies, oracle.seed, oracle.agent_steps) == (64, 3, 2, 0)
    params = two_types()
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="action_bound"):
            mean_field_costs(_Constant([0.0]), params, moving_path(params), copies=5, n_steps=3, action_bound=bad)


class _NoisyUnlessDeterministic(_Constant):
    """Plays ``u`` when asked for its deterministic action, ``u`` plus noise otherwise."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        actions, state = super().predict(obs, state, episode_start, deterministic)
        return (actions if deterministic else actions + np.random.default_rng().normal(size=actions.shape)), state


def test_oracles_mean_field_costs_score_the_deterministic_action():
    from games import two_types

    from minlqg_env.learning.oracles import mean_field_costs

    params = two_types()
    kw = {"copies": 20, "n_steps": 5, "seed": 3}
    np.testing.assert_array_equal(
        mean_field_costs(_NoisyUnlessDeterministic([0.3]), params, moving_path(params), **kw),
        mean_field_costs(_Constant([0.3]), params, moving_path(params), **kw),
    )


def test_fictitious_play_defaults_are_the_commands_defaults():
    """``fictitious_play``'s defaults (30 iterations, N = 2000, 100 steps, 4 episodes...) are the ones
    ``minlqg-learn`` documents in its ``--help``: a default changed on one side only is caught."""
    import inspect

    from minlqg_env.commands.learning import build_parser
    from minlqg_env.learning import FictitiousPlay, fictitious_play

    parser_defaults = {a.dest: a.default for a in build_parser()._actions}
    # fictitious_play takes the iterations; the other settings, with their defaults, are FictitiousPlay's
    signature = {**inspect.signature(FictitiousPlay).parameters, **inspect.signature(fictitious_play).parameters}
    shared = ["iterations", "n_agents", "n_steps", "seed", "episodes", "damping", "scheme", "keep_initial"]
    for name in shared:
        assert name in parser_defaults, name
        assert signature[name].default == parser_defaults[name], name
    assert signature["iterations"].default == 30 and signature["scheme"].default == "adaptive"


def test_fictitious_play_initial_names_other_than_destination_j_are_refused_with_the_message():
    from games import three_destinations

    from minlqg_env.learning.fictitious_play import initial_policy
    from minlqg_env.policies import DestinationPolicy

    params = three_destinations()
    for bad in ("destination-x", "destination-", "to-the-right0", "Destination-1"):  # 12 letters, then a digit
        with pytest.raises(ValueError, match='initial must be None, "zero", "destination-<j>" or a predict policy'):
            initial_policy(params, bad)
    policy = initial_policy(params, "destination-2")
    assert isinstance(policy, DestinationPolicy)
    assert policy.destination == 2


def _kesten_weights(paths: list[np.ndarray], keep_initial: bool) -> tuple[np.ndarray, int]:
    """The adaptive scheme by hand: before update k the sign changes s among the moves of paths
    0..k-1 (a move against the one before it, a negative inner product), then
    pi_k = (1 - a) pi_{k-1} + a BR_k with a = 1 / (1 + s), pi_0 dropped unless kept."""
    w = [1.0]
    for k in range(1, len(paths)):
        moves = [paths[i] - paths[i - 1] for i in range(1, k)]
        s = sum(1 for i in range(1, len(moves)) if float(np.dot(moves[i].ravel(), moves[i - 1].ravel())) < 0.0)
        a = 1.0 / (1.0 + s)
        w = [(1.0 - a) * v for v in w] + [a]
        if not keep_initial:
            w[0] = 0.0
        w = [v / sum(w) for v in w]
    moves = [paths[i] - paths[i - 1] for i in range(1, len(paths))]
    s = sum(1 for i in range(1, len(moves)) if float(np.dot(moves[i].ravel(), moves[i - 1].ravel())) < 0.0)
    return np.array(w), s


@pytest.mark.parametrize("keep_initial", [True, False])
def test_fictitious_play_adaptive_weights_follow_kestens_rule_on_scripted_mean_paths(keep_initial, monkeypatch):
    """The adaptive scheme on scripted mean paths (the evaluation replaced by a script): the sign
    changes and the mixture weights after every iteration match the rule computed by hand."""
    from types import SimpleNamespace

    from games import three_destinations

    import minlqg_env.evaluation as evaluation
    from minlqg_env.learning import FictitiousPlay, ZeroPolicy

    params = three_destinations()
    monkeypatch.setattr(mfg, "solve_equilibrium", lambda p: _three_destinations_equilibrium())
    # moves: +, +, -, -, +, + (then -): sign changes after the 3rd, 5th and 7th path
    steps = [1.0, 0.5, -0.7, -0.2, 0.9, 0.3, -0.4]
    shape = np.array([1.0, 0.5, 2.0, -0.3])  # on the 4 grid times of 3 steps (n = 1)
    paths = [(0.1 + np.cumsum([0.0, *steps])[i] * shape).reshape(4, 1) for i in range(8)]
    script = iter(paths)

    def scripted(policy, params, **kw):
        return SimpleNamespace(
            mean_path=next(script), metrics=dict, cdm=np.zeros((1, 3)), cdm_error=0.0, mean_path_error=0.0
        )

    monkeypatch.setattr(evaluation, "evaluate", scripted)
    monkeypatch.setattr(evaluation, "expert_cost", lambda params, **kw: 1.0)
    fp = FictitiousPlay(
        params,
        lambda p, path, prev: ZeroPolicy(p),
        n_agents=4,
        n_steps=3,
        episodes=1,
        keep_initial=keep_initial,
        gap_copies=5,
    )
    assert fp.scheme == "adaptive"  # the default
    for k in range(1, len(paths)):
        fp.iteration()
        weights, s = _kesten_weights(paths[: k + 1], keep_initial)
        assert fp.sign_changes == s
        np.testing.assert_allclose(fp.weights, weights, rtol=1e-12)
        assert fp.step_size() == pytest.approx(1.0 / (1.0 + s), rel=1e-15)
    assert fp.sign_changes == 3


# ------------------------------------------------------------ learning/rl.py (the SB3 oracle)
def _grid_path(params: MinLQGParams, n_steps: int = 10) -> np.ndarray:
    from minlqg_env.mean_field import mean_path_on_grid

    return mean_path_on_grid(moving_path(params), params, n_steps)


def _rollout_of(model, copies: int, n_steps: int):
    """The last rollout of a trained PPO model: observations (copies, n_steps, dim), raw actions
    (copies, n_steps, m) and the rewards it learned from (n_steps, copies)."""
    buffer = model.rollout_buffer  # after training, SB3 has flattened all but the rewards env-major
    obs = buffer.observations.reshape(copies, n_steps, -1)
    return obs, buffer.actions.reshape(copies, n_steps, -1), buffer.rewards


@pytest.mark.parametrize("warm", [True, False])
def test_learning_rl_call_c_is_seeded_by_seed_plus_c_counts_its_agent_steps_and_prints_nothing(warm, capsys):
    """Call c's model is seeded ``seed + c`` and its rollout starts from the states of a
    ``BestResponseVecEnv`` seeded ``seed + c``, with or without a warm start (SB3's load re-seeds
    with the saved model's seed); a warm start continues the model's count of steps, and the oracle
    counts each call's whole rollouts once. The default is a warm start."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv
    from minlqg_env.learning.rl import RLOracle
    from minlqg_env.params import preset

    params, copies, seed = preset("paper"), 32, 3
    path = _grid_path(params)
    oracle = RLOracle("ppo", timesteps=64, copies=copies, seed=seed, **({} if warm else {"warm_start": False}))
    policy = None
    for c in range(3):
        policy = oracle(params, path, policy)
        model = policy.models[0]
        assert model.seed == seed + c
        obs, _, _ = _rollout_of(model, copies, 10)
        first = BestResponseVecEnv(params, path, copies=copies, n_steps=10, seed=seed + c, shaping=True).reset()
        np.testing.assert_array_equal(obs[:, 0], first)
        rollout = copies * 10  # 64 agent-steps are one whole rollout of 32 learners x 10 steps
        assert model.num_timesteps == (c + 1 if warm else 1) * rollout
        assert (oracle.calls, oracle.agent_steps) == (c + 1, (c + 1) * rollout)
    assert capsys.readouterr().out == ""  # SB3's verbose 0


def test_learning_rl_an_unseeded_model_still_trains_on_the_episodes_of_seed_plus_c():
    """With the model's own seed overridden to None, the environment is still seeded ``seed + c``."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv
    from minlqg_env.learning.rl import RLOracle
    from minlqg_env.params import preset

    params, copies = preset("paper"), 32
    path = _grid_path(params)
    oracle = RLOracle("ppo", timesteps=64, copies=copies, seed=5, warm_start=False, hyperparameters={"seed": None})
    for c in range(2):
        obs, _, _ = _rollout_of(oracle(params, path).models[0], copies, 10)
        first = BestResponseVecEnv(params, path, copies=copies, n_steps=10, seed=5 + c, shaping=True).reset()
        np.testing.assert_array_equal(obs[:, 0], first)


def _normalised_rewards(raw: np.ndarray) -> np.ndarray:
    """SB3's ``VecNormalize`` rewards for gamma = 1, recomputed in closed form: at step t the raw
    reward over the root of the pooled variance of every return ``R_u = r_0 + ... + r_u`` (u <= t)
    so far, pooled with the running statistics' prior (mean 0, variance 1, count 1e-4), plus 1e-8;
    clipped to +-10. ``raw`` is (n_steps, copies), one episode per learner."""
    returns = np.cumsum(raw.astype(np.float64), axis=0)
    out = np.empty_like(returns)
    c0 = 1e-4
    for t in range(raw.shape[0]):  # a loop over the steps: the pooled moments, not SB3's running update
        pool = returns[: t + 1].ravel()
        n = c0 + pool.size
        mean = pool.sum() / n
        var = (c0 * (1.0 + mean**2) + ((pool - mean) ** 2).sum()) / n
        out[t] = np.clip(raw[t] / np.sqrt(var + 1e-8), -10.0, 10.0)
    return out


def test_learning_rl_learns_from_the_raw_observations_and_the_shaped_rewards_normalised_by_their_returns():
    """Replayed: the rollout a model of type 1 learned from (two unequal types, a moving path) is the
    raw, unnormalised observations of a ``BestResponseVecEnv`` of type 1 with the shaping on and the
    mean observed (the defaults), stepped with the stored actions clipped to [-1, 1]; its rewards
    are that environment's shaped rewards normalised by the variance of their undiscounted returns."""
    pytest.importorskip("stable_baselines3")
    from games import two_types

    from minlqg_env.integrations.sb3 import BestResponseVecEnv
    from minlqg_env.learning.rl import RLOracle

    params, copies, n_steps, seed = two_types(), 32, 10, 4
    path = _grid_path(params, n_steps)
    assert np.ptp(path) > 0.5
    policy = RLOracle("ppo", timesteps=64, copies=copies, seed=seed)(params, path)
    assert len(policy.models) == 2
    obs, actions, rewards = _rollout_of(policy.models[1], copies, n_steps)
    env = BestResponseVecEnv(params, path, copies=copies, n_steps=n_steps, type_index=1, seed=seed, shaping=True)
    replay_obs, raw = [env.reset()], []
    for t in range(n_steps):
        o, r, done, _ = env.step(np.clip(actions[:, t], -1.0, 1.0))
        replay_obs.append(o)
        raw.append(r)
        assert done.all() == (t == n_steps - 1)
    np.testing.assert_array_equal(obs, np.stack(replay_obs[:n_steps], axis=1))
    assert np.any(obs[:, :, 1] != 0)  # the mean column is observed, and moves
    raw = np.array(raw)
    unshaped = BestResponseVecEnv(params, path, copies=copies, n_steps=n_steps, type_index=1, seed=seed)
    unshaped.reset()
    assert not np.allclose(unshaped.step(np.clip(actions[:, 0], -1.0, 1.0))[1], raw[0])  # the shaping matters
    np.testing.assert_allclose(rewards, _normalised_rewards(raw), rtol=2e-6, atol=1e-7)


@pytest.mark.parametrize(
    ("copies", "timesteps", "starts", "steps", "updates"), [(2, 65, 20, 66, 23), (8, 81, 40, 88, 6)]
)
def test_learning_rl_sac_starts_learning_after_ten_rounds_or_half_the_budget_with_one_update_per_step(
    copies, timesteps, starts, steps, updates
):
    """SAC (off-policy): learning starts after min(10 copies, timesteps // 2) agent-steps; then one
    gradient step after every step of the vectorised env. Counted by hand: with 2 learners, 33 env
    steps reach 65 agent-steps, and the 23 from step 11 (22 > 20 agent-steps) on update; with 8,
    11 steps reach 81, and the 6 from step 6 (48 > 40) on update."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning.rl import RLOracle
    from minlqg_env.params import preset

    params = preset("paper")
    model = RLOracle("sac", timesteps=timesteps, copies=copies, seed=0)(params, _grid_path(params)).models[0]
    assert model.learning_starts == starts
    assert model.num_timesteps == steps
    assert model._n_updates == updates
    assert model.gamma == 1.0


def test_learning_rl_a_warm_start_copies_only_the_types_the_previous_policy_has():
    """A previous policy of its own algorithm with a model for type 0 only: type 0 continues from a
    copy of it (twice the steps, the old model untouched), type 1 is a new model."""
    pytest.importorskip("stable_baselines3")
    import torch
    from games import two_types

    from minlqg_env.integrations.sb3 import SB3BestResponse
    from minlqg_env.learning.rl import RLOracle

    params, copies = two_types(), 32
    path = _grid_path(params)
    oracle = RLOracle("ppo", timesteps=64, copies=copies, seed=1)
    first = oracle(params, path)
    before = torch.nn.utils.parameters_to_vector(first.models[0].policy.parameters()).clone()
    partial = SB3BestResponse(params, "ppo", first.models[:1], first.obs_scaling, first.action_bound)
    second = oracle(params, path, partial)
    rollout = copies * 10
    assert [m.num_timesteps for m in second.models] == [2 * rollout, rollout]
    assert second.models[0] is not first.models[0]
    assert torch.equal(torch.nn.utils.parameters_to_vector(first.models[0].policy.parameters()), before)


def test_learning_rl_defaults_are_the_documented_ones():
    """``RLOracle``'s documented defaults: 200 000 agent-steps, 256 learners, seed 0, the shaping,
    warm starts, the mean observed, no extra hyperparameters."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning.rl import RLOracle

    oracle = RLOracle("td3")
    assert (oracle.timesteps, oracle.copies, oracle.seed) == (200_000, 256, 0)
    assert (oracle.shaping, oracle.warm_start, oracle.observe_mean) == (True, True, True)
    assert oracle.hyperparameters == {} and (oracle.calls, oracle.agent_steps) == (0, 0)
    assert oracle.__name__ == "td3"
