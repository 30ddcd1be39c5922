"""minlqg_env.learning: fictitious play with exact best responses, mixtures, saving, the command."""

from __future__ import annotations

import csv
import json
from itertools import pairwise

import numpy as np
import pytest
from games import game, two_types

from minlqg_env import preset
from minlqg_env.commands import learning as command
from minlqg_env.learning import (
    HISTORY_KEYS,
    BestResponsePolicy,
    DestinationPolicy,
    FictitiousPlay,
    MixturePolicy,
    ZeroPolicy,
    fictitious_play,
    load_policy,
    stratified_assignment,
)
from minlqg_env.learning.oracles import make_oracle
from minlqg_env.params import MinLQGParams

SMALL = {"n_agents": 300, "n_steps": 40, "episodes": 2, "progress": False}


class Constant:
    """A test policy: every agent plays the same control."""

    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((np.atleast_2d(obs).shape[0], 1), self.value), state


# --------------------------------------------------------------------------- mixtures
def test_the_assignment_is_stratified_per_type_and_reproducible():
    type_index = np.repeat([0, 1, 0], [400, 250, 351])  # the types need not be contiguous
    weights = np.array([0.5, 0.3, 0.2])
    which = stratified_assignment(type_index, weights, 2)
    for s in range(2):
        counts = np.bincount(which[type_index == s], minlength=3)
        np.testing.assert_allclose(counts, weights * (type_index == s).sum(), atol=1.0)
    np.testing.assert_array_equal(which, stratified_assignment(type_index, weights, 2))


def test_a_mixture_plays_each_component_on_its_agents():
    params = preset("paper")
    mix = MixturePolicy(params, [Constant(1.0), Constant(2.0), Constant(5.0)], [0.25, 0.0, 0.75])
    assert len(mix.components) == 2  # a component of weight 0 is dropped
    obs = np.zeros((8, 3), dtype=np.float32)
    u, _ = mix.predict(obs)
    np.testing.assert_array_equal(u[:, 0], [1, 1, 5, 5, 5, 5, 5, 5])
    with pytest.raises(ValueError, match="one per component"):
        MixturePolicy(params, [Constant(1.0)], [1.0, 2.0])


def test_a_mixture_of_two_types_assigns_each_type_at_its_own_quantiles():
    """k = 2 (7 and 3 agents), weights (0.3, 0.7): agent i of a type of c agents sits at (i + 1/2) / c, so
    type 0 gives components 0 0 1 1 1 1 1 and type 1 gives 0 1 1 (worked by hand)."""
    from minlqg_env.env import MinLQGEnv

    params = two_types()
    obs = MinLQGEnv(params, n_agents=10, n_steps=5).reset_arrays(seed=0)
    mix = MixturePolicy(params, [Constant(1.0), Constant(5.0)], [0.3, 0.7])
    u, _ = mix.predict(obs)
    np.testing.assert_array_equal(u[:, 0], [1, 1, 5, 5, 5, 5, 5, 1, 5, 5])


@pytest.mark.parametrize("name", ["paper", pytest.param("two-types", marks=pytest.mark.slow)])  # ~5 s idle
def test_the_mixture_population_has_the_mixture_law(name):
    """Everyone of component j steers to p_j, so every type's row of the CDM is the mixture's weights
    (two-types: k = 2 unequal types, l = 3, 350 and 150 agents)."""
    from minlqg_env.evaluation import evaluate

    params = game(name)
    weights = [0.3, 0.7] if params.l == 2 else [0.2, 0.3, 0.5]
    parts = [DestinationPolicy(params, j) for j in range(params.l)]
    report = evaluate(MixturePolicy(params, parts, weights), params, n_agents=500, n_steps=40, episodes=2)
    np.testing.assert_allclose(report.cdm, np.tile(weights, (params.k, 1)), atol=0.01)


# ------------------------------------------------------------------- the learning loop
def test_the_history_has_every_key_and_one_row_per_update():
    result = fictitious_play(preset("paper"), iterations=2, **SMALL)
    assert [row["iteration"] for row in result.history] == [0, 1, 2]
    for row in result.history:
        assert tuple(row) == HISTORY_KEYS
        assert row["agent_steps"] == 0 and row["oracle_gap"] == 0.0
    assert result.history[0]["exploitability"] > 100 * result.history[-1]["exploitability"]  # zero control first
    d = result.to_dict()
    json.dumps(d)
    assert d["config"]["scheme"] == "adaptive" and len(d["history"]) == 3  # the default scheme


def test_the_schemes_weigh_the_components():
    params = preset("paper")
    fp = FictitiousPlay(params, n_agents=100, n_steps=20, episodes=1, scheme="fictitious-play")
    br = FictitiousPlay(params, n_agents=100, n_steps=20, episodes=1, scheme="best-response")
    dp = FictitiousPlay(params, n_agents=100, n_steps=20, episodes=1, scheme="damped", damping=0.25)
    kept = FictitiousPlay(params, n_agents=100, n_steps=20, episodes=1, scheme="fictitious-play", keep_initial=True)
    for algo in (fp, br, dp, kept):
        algo.iteration()
        algo.iteration()
    np.testing.assert_allclose(fp.get_policy().weights, [0.5, 0.5])
    np.testing.assert_allclose(kept.get_policy().weights, [1 / 3, 1 / 3, 1 / 3])
    assert len(br.get_policy().components) == 1
    np.testing.assert_allclose(dp.weights, [0.0, 0.75, 0.25])  # pi_0 dropped, then damped


@pytest.mark.parametrize("game", ["paper", "two-types"])
def test_the_adaptive_step_is_kestens_rule_on_the_measured_paths(game):
    """Iteration k + 1 gives the new best response the weight a = 1 / (1 + s), s the sign changes of
    <P_j - P_{j-1}, P_{j-1} - P_{j-2}> over the paths P_0..P_k measured so far -- recomputed here from
    the paths the oracle was handed."""
    params = preset("paper") if game == "paper" else two_types()
    exact, _ = make_oracle("exact")
    handed = []

    def oracle(p, path, previous):
        handed.append(np.asarray(path, dtype=float).ravel())
        return exact(p, path, previous)

    algo = FictitiousPlay(params, oracle, n_agents=200, n_steps=20, episodes=1, scheme="adaptive", seed=4)
    changes = 0
    for k in range(10):
        algo.iteration()
        moves = [b - a for a, b in pairwise(handed)]
        changes = sum(float(later @ earlier) < 0.0 for earlier, later in pairwise(moves))
        expected = 1.0 if k == 0 else 1.0 / (1.0 + changes)
        np.testing.assert_allclose(algo.weights[-1], expected, rtol=1e-12)
        np.testing.assert_allclose(algo.weights.sum(), 1.0, rtol=1e-12)
    assert changes >= 1  # the noise of 200 agents makes the moves oscillate: the step did fall


def test_a_callable_oracle_is_used_and_checked():
    calls = []

    def oracle(params, mean_path, previous):
        calls.append((mean_path.shape, previous))
        return BestResponsePolicy(params, mean_path)

    result = fictitious_play(preset("paper"), best_response=oracle, iterations=2, scheme="fictitious-play", **SMALL)
    assert len(calls) == 2 and calls[0][0] == (41, 1) and isinstance(calls[0][1], ZeroPolicy)
    assert calls[1][1] is result.policy.components[0]
    assert np.isfinite(result.history[-1]["oracle_gap"])
    with pytest.raises(TypeError, match="has no predict"):
        fictitious_play(preset("paper"), best_response=lambda p, m, q: 3, iterations=1, **SMALL)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"best_response": "dqn"}, ValueError, "best_response must be one of"),
        ({"best_response": 3}, TypeError, "best_response must be one of"),
        ({"scheme": "anderson"}, ValueError, "scheme must be one of"),
        ({"scheme": "damped", "damping": 1.5}, ValueError, "damping"),
        ({"iterations": 0}, ValueError, "iterations"),
        ({"initial": "everyone-left"}, ValueError, "initial must be"),
        ({"initial": object()}, TypeError, "initial must be"),
        ({"best_response": "exact", "timesteps": 10}, ValueError, "no RL options"),
    ],
)
def test_bad_arguments_raise_before_any_work(kwargs, error, match):
    with pytest.raises(error, match=match):
        fictitious_play(preset("paper"), **{**SMALL, "iterations": 1, **kwargs})


def test_the_policy_saves_and_loads(tmp_path):
    result = fictitious_play(preset("hetero-2"), iterations=2, **SMALL)
    result.policy.save(tmp_path / "policy")
    loaded = load_policy(tmp_path / "policy")
    rng = np.random.default_rng(0)
    obs = np.column_stack([rng.normal(size=60), np.full(60, 0.25), np.full(60, 0.3), np.repeat(np.eye(2), 30, axis=0)])
    np.testing.assert_array_equal(loaded.predict(obs)[0], result.policy.predict(obs)[0])
    np.testing.assert_allclose(loaded.weights, result.policy.weights)


@pytest.mark.slow
def test_fictitious_play_learns_the_equilibrium_on_paper_q10():
    """Exploitability below 0.5% of the cost, and the CDM approaches Lambda; plain iteration reaches it.

    Fictitious play's CDM error decays like k^-(1 - g), g ~ 0.55 the slope of the choice map at the
    fixed point (see minlqg_env.learning.fictitious_play), so after 12 iterations it has shrunk,
    not vanished; plain best-response iteration contracts like g^k and is within 0.01.
    """
    params = preset("paper-q10")
    kw = {"n_agents": 2000, "n_steps": 100, "episodes": 4, "progress": False, "seed": 1}
    fp = fictitious_play(params, iterations=12, scheme="fictitious-play", **kw)
    last = fp.history[-1]
    late = fp.history[-6:]  # one measurement is noisy (+- 10-30 here): average the last six
    assert np.mean([row["exploitability"] for row in late]) < 0.005 * last["cost"]
    assert last["cdm_error"] < 0.5 * fp.history[1]["cdm_error"]
    plain = fictitious_play(params, iterations=10, scheme="best-response", **kw)
    assert plain.history[-1]["cdm_error"] < 0.01 + 3 * np.sqrt(0.25 / 8000)


@pytest.mark.slow
def test_the_default_scheme_reaches_an_equilibrium_of_two_strongly_coupled_types():
    """mixed-2: two consensus equilibria and an unstable mixed one next to the start. Uniform averaging
    leaves the mixed one like k^-(1 - g) with g > 1 near it (CDM error 0.25 from every equilibrium after
    30 iterations, measured); the adaptive default reaches a consensus within 15 (0.003 measured at 10), and
    its exact CDM is within 0.01 of one from iteration 9 on (0.0007 at 14, benchmarks/learning.py --part suite)."""
    from minlqg_env import suite

    params, info = suite.load("mixed-2"), suite.info("mixed-2")
    result = fictitious_play(params, iterations=14, n_agents=2000, n_steps=100, episodes=4, progress=False)
    last = result.history[-1]
    noise = 3 * np.sqrt(0.25 / 8000)  # 3 sd of one measured CDM entry (8000 agent-episodes)
    nearest = min(np.max(np.abs(np.asarray(last["cdm"]) - e.array)) for e in info.equilibria)
    assert nearest < 0.01 + noise
    exact = [
        min(np.max(np.abs(np.asarray(row["cdm_exact"]) - e.array)) for e in info.equilibria)
        for row in result.history[9:]
    ]
    assert max(exact) < 0.01  # no sampling noise: the goal itself
    assert np.mean([row["exploitability_pct"] for row in result.history[-5:]]) < 0.5


@pytest.mark.slow
def test_fictitious_play_learns_the_equilibrium_on_the_paper_game():
    result = fictitious_play(MinLQGParams.paper(), iterations=8, n_agents=2000, n_steps=100, progress=False)
    assert result.history[-1]["cdm_error"] < 0.01 + 3 * np.sqrt(0.25 / 8000)
    assert result.history[-1]["exploitability"] < 0.005 * result.history[-1]["cost"]


# --------------------------------------------------------------------------- the command
def test_the_command_writes_a_run_and_refuses_to_overwrite_it(tmp_path, capsys):
    out = tmp_path / "fp"
    argv = ["--iterations", "2", "--n-agents", "200", "--n-steps", "20", "--episodes", "1", "--no-progress"]
    assert command.main([*argv, "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"history.csv", "report.json", "policy"} <= names
    rows = list(csv.DictReader((out / "history.csv").read_text().splitlines()))
    assert [r["iteration"] for r in rows] == ["0", "1", "2"] and list(rows[0]) == list(HISTORY_KEYS)
    report = json.loads((out / "report.json").read_text())
    assert report["config"]["iterations"] == 2 and len(report["history"]) == 3
    load_policy(out / "policy")
    with pytest.raises(SystemExit) as exc:
        command.main([*argv, "--out", str(out)])
    assert exc.value.code == 2 and "--overwrite" in capsys.readouterr().err
    assert command.main([*argv, "--out", str(out), "--overwrite"]) == 0


def test_every_option_of_the_command_reaches_the_learning(tmp_path):
    """Each option given with a value other than its default shows in the run's recorded configuration."""
    out = tmp_path / "fp"
    argv = ["--iterations", "1", "--n-agents", "150", "--n-steps", "15", "--episodes", "2", "--seed", "3"]
    argv += ["--initial", "destination-1", "--scheme", "damped", "--damping", "0.25", "--keep-initial"]
    assert command.main([*argv, "--no-progress", "--out", str(out)]) == 0
    config = json.loads((out / "report.json").read_text())["config"]
    expected = {"iterations": 1, "n_agents": 150, "n_steps": 15, "episodes": 2, "seed": 3, "scheme": "damped"}
    assert {key: config[key] for key in expected} == expected
    assert config["damping"] == 0.25 and config["keep_initial"] is True and config["best_response"] == "exact"
    assert "destination" in config["initial"]


@pytest.mark.parametrize(
    "bad",
    [
        ["--iterations", "0"],
        ["--best-response", "dqn"],
        ["--initial", "destination-2"],
        ["--damping", "0"],
        ["--Q", "nan"],
        ["--timesteps", "100"],
        ["--no-warm-start"],
        ["--no-observe-mean"],
        ["--threads", "0"],
        ["--scheme", "newton"],
        ["--lr-schedule", "restarted"],
        ["--budget-growth", "2"],
        ["--best-response", "ppo", "--lr-schedule", "cosine"],
        ["--best-response", "ppo", "--later-peak", "1e-4"],
        ["--best-response", "ppo", "--lr-schedule", "restarted", "--later-peak", "0"],
        ["--best-response", "ppo", "--budget-growth", "0.5"],
        ["--best-response", "ppo", "--budget-growth", "inf"],
        ["--best-response", "ppo", "--budget-growth", "nan"],
    ],
)
def test_bad_options_give_one_error_line_and_exit_code_2(bad, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        command.main([*bad, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.strip().splitlines()[-1].count("error:") == 1
    assert not (tmp_path / "x").exists()


# ------------------------------------------------------------------------ an RL oracle
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_tiny_rl_run_goes_through_the_whole_loop(algo, tmp_path):
    pytest.importorskip("stable_baselines3")
    params = preset("paper")
    timesteps = 2_000 if algo == "ppo" else 640  # SAC's time is its gradient updates, one per vector step
    budget = {"timesteps": timesteps, "copies": 32}
    result = fictitious_play(params, best_response=algo, iterations=2, scheme="fictitious-play", **SMALL, **budget)
    rows = result.history
    assert [row["agent_steps"] for row in rows][0] == 0 and rows[1]["agent_steps"] >= timesteps
    assert rows[2]["agent_steps"] >= rows[1]["agent_steps"] + timesteps
    assert all(np.isfinite(row["oracle_gap"]) for row in rows[1:])
    assert rows[1]["oracle_gap"] > -3 * 50  # an RL best response is no better than the exact one (noise aside)
    result.policy.save(tmp_path / "policy")
    loaded = load_policy(tmp_path / "policy")
    obs = np.column_stack([np.linspace(-2, 2, 9), np.full(9, 0.5), np.full(9, 0.3)]).astype(np.float32)
    np.testing.assert_allclose(loaded.predict(obs)[0], result.policy.predict(obs)[0], rtol=1e-6)
    second = result.policy.components[-1]
    assert second.models[0] is not result.policy.components[-2].models[0]  # warm start copies the model


# ------------------------------------------------------------ the RL oracle's features
@pytest.mark.parametrize(
    ("name", "s"), [("paper", 0), ("planar-3", 0), ("planar", 0), ("two-types", 0), ("two-types", 1)]
)
def test_the_shaping_potential_solves_the_terminal_riccati_equation(name, s):
    """Also where M and B R^-1 B' do not commute (planar) and for each of two unequal types."""
    pytest.importorskip("stable_baselines3")
    from scipy.integrate import solve_ivp

    from minlqg_env.shaping import terminal_potential

    params = game(name)
    agent, n, n_steps = params.types[s], params.n, 20
    gains = terminal_potential(params, s, n_steps)
    G = agent.B @ np.linalg.inv(agent.R) @ agent.B.T

    def rhs(t, p):  # dP/dt = P G P, integrated backwards from P(T) = M
        P = p.reshape(n, n)
        return (P @ G @ P).ravel()

    times = np.linspace(0.0, params.horizon, n_steps + 1)
    sol = solve_ivp(rhs, (params.horizon, 0.0), agent.M.ravel(), t_eval=times[::-1][1:], rtol=1e-10, atol=1e-8)
    expected = sol.y.T.reshape(-1, n, n)[::-1]
    np.testing.assert_allclose(gains[:-1], expected, rtol=1e-6)
    np.testing.assert_array_equal(gains[-1], 0.0)


def test_the_shaped_rewards_sum_to_the_return_minus_the_first_potential():
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    kw = {"population": [[0.3, 0.7]], "copies": 16, "n_steps": 10, "seed": 3}
    plain, shaped = BestResponseVecEnv(preset("paper"), **kw), BestResponseVecEnv(preset("paper"), shaping=True, **kw)
    obs, obs_shaped = plain.reset(), shaped.reset()
    np.testing.assert_array_equal(obs, obs_shaped)
    first = shaped.potential(shaped.core.x, 0)
    x0 = shaped.core.x[:, 0]
    np.testing.assert_allclose(
        first, -0.5 * 500 / (1 + 500 * 0.04 / 5 * 2.0) * np.minimum((x0 + 10) ** 2, (x0 - 10) ** 2)
    )
    rng = np.random.default_rng(0)
    total, total_shaped = np.zeros(16), np.zeros(16)
    for _ in range(10):
        a = rng.uniform(-0.3, 0.3, size=(16, 1))
        _, r, _, infos = plain.step(a)
        _, r_shaped, _, infos_shaped = shaped.step(a)
        total, total_shaped = total + r, total_shaped + r_shaped
    assert np.all(np.abs(r_shaped - r) > 0)  # the last step's reward differs: the shaping is not a no-op
    np.testing.assert_allclose(total_shaped, total - first, rtol=1e-4)
    costs = np.array([info["cost"] for info in infos_shaped])
    np.testing.assert_allclose(-costs, [info["episode"]["r"] for info in infos], rtol=1e-5)


def test_the_shaped_rewards_telescope_for_the_second_type_in_every_episode():
    """two-types, type 1 (M = 30, B R^-1 B' = 1/4, T = 1.5): Phi_0(x) = -min_j 1/2 P0 (x - p_j)^2 with
    P0 = M / (1 + M S T) by hand, and each of two episodes (the second after the automatic reset) sums
    to its return minus its own Phi_0."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    params = two_types()
    kw = {"population": [[0.2, 0.3, 0.5], [0.5, 0.25, 0.25]], "copies": 8, "n_steps": 6, "seed": 4, "type_index": 1}
    plain, shaped = BestResponseVecEnv(params, **kw), BestResponseVecEnv(params, shaping=True, **kw)
    plain.reset(), shaped.reset()
    P0 = 30.0 / (1.0 + 30.0 * 0.25 * 1.5)
    rng = np.random.default_rng(1)
    for _ in range(2):
        x0 = shaped.core.x[:, 0].copy()
        first = -0.5 * P0 * np.min((x0[:, None] - np.array([-3.0, 0.5, 3.5])[None, :]) ** 2, axis=1)
        total, total_shaped = np.zeros(8), np.zeros(8)
        for _ in range(6):
            a = rng.uniform(-0.5, 0.5, size=(8, 1))
            total += plain.step(a)[1]
            total_shaped += shaped.step(a)[1]
        np.testing.assert_allclose(total_shaped, total - first, rtol=1e-4)


def test_the_ppo_oracle_uses_the_settings_of_train_py():
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning.rl import ORACLE_LOG_STD_INIT, RLOracle
    from minlqg_env.training import DEFAULTS

    hp = DEFAULTS["ppo"]
    oracle = RLOracle("ppo", timesteps=64, copies=64)
    path = np.zeros((11, 1))
    model = oracle(preset("paper"), path).models[0]
    assert model.n_epochs == hp["n_epochs"] and model.gae_lambda == hp["gae_lambda"] and model.gamma == hp["gamma"]
    assert model.clip_range(1.0) == hp["clip_range"] and model.ent_coef == hp["ent_coef"]
    assert model.learning_rate(1.0) == hp["learning_rate"] and model.learning_rate(0.0) == hp["learning_rate_final"]
    assert model.batch_size == min(hp["batch_size"], 64 * 10 // 4)
    # the oracle's own exploration: the fixed -1.5 its measurements were made with, not train.py's game-scaled one
    assert hp["log_std_init"] is None
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), ORACLE_LOG_STD_INIT, atol=0.05)
    assert ORACLE_LOG_STD_INIT == -1.5
    assert [
        layer.out_features for layer in model.policy.mlp_extractor.policy_net if hasattr(layer, "out_features")
    ] == hp["net_arch"]


def test_without_warm_starts_every_best_response_is_a_new_model():
    pytest.importorskip("stable_baselines3")
    import torch

    from minlqg_env.learning.rl import RLOracle

    params, path = preset("paper"), np.zeros((11, 1))
    weights = []
    for warm in (True, False):
        oracle = RLOracle("ppo", timesteps=64, copies=64, seed=1, warm_start=warm)
        first = oracle(params, path)
        second = oracle(params, path, first)
        weights.append([torch.nn.utils.parameters_to_vector(p.models[0].policy.parameters()) for p in (first, second)])
    fresh = RLOracle("ppo", timesteps=64, copies=64, seed=2)(params, path)  # what call 1 trains from scratch
    fresh_weights = torch.nn.utils.parameters_to_vector(fresh.models[0].policy.parameters())
    (warm_first, warm_second), (cold_first, cold_second) = weights
    assert torch.equal(warm_first, cold_first)  # call 0 is the same either way
    assert torch.equal(cold_second, fresh_weights)  # a cold call 1 is a new model seeded seed + 1
    assert not torch.equal(warm_second, fresh_weights)  # a warm one continues from the first


def _learning_rates(monkeypatch):
    """The PPO optimiser's learning rate after each update (``train``), read from the SB3 model."""
    from stable_baselines3 import PPO

    seen = []
    original = PPO.train

    def train(self):
        original(self)
        seen.append(self.policy.optimizer.param_groups[0]["lr"])

    monkeypatch.setattr(PPO, "train", train)
    return seen


@pytest.mark.parametrize("warm", [True, False])
def test_a_restarted_learning_rate_starts_every_call_at_its_peak(warm, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning.rl import RLOracle

    params, path, rollouts = preset("paper"), np.zeros((11, 1)), 2  # 64 copies x 10 steps = 640 per rollout
    peak = 5e-4  # train.py's PPO peak, decaying linearly to 0

    def calls(**options):
        seen = _learning_rates(monkeypatch)
        oracle = RLOracle("ppo", timesteps=640 * rollouts, copies=64, seed=1, warm_start=warm, **options)
        policy, per_call = None, []
        for _ in range(3):
            policy = oracle(params, path, policy)
            per_call.append(list(seen))
            seen.clear()
        return per_call, policy

    # after update i of R in a call, a schedule restarted at `start` is at start * (1 - i / R): at the peak when i = 0
    def decay(start):
        return [start * (1 - i / rollouts) for i in range(1, rollouts + 1)]

    restarted, policy = calls(lr_schedule="restarted")
    for lrs in restarted:
        np.testing.assert_allclose(lrs, decay(peak), rtol=1e-9, atol=1e-15)
    assert policy.models[0].lr_schedule(1.0) == pytest.approx(peak)
    lower, policy = calls(lr_schedule="restarted", later_peak=1e-4)
    np.testing.assert_allclose(lower[0], decay(peak), rtol=1e-9, atol=1e-15)
    for lrs in lower[1:]:
        np.testing.assert_allclose(lrs, decay(1e-4), rtol=1e-9, atol=1e-15)
    assert policy.models[0].lr_schedule(1.0) == pytest.approx(1e-4)
    continued, _ = calls()
    if warm:  # the default goes on with one decay over all calls: call c covers (c R, (c + 1) R] of (c + 1) R
        for c, lrs in enumerate(continued):
            total = (c + 1) * rollouts
            np.testing.assert_allclose(lrs, [peak * (1 - (c * rollouts + i) / total) for i in range(1, rollouts + 1)])
    else:  # a new model every call: its own decay anyway
        for lrs in continued:
            np.testing.assert_allclose(lrs, decay(peak), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize(
    ("algo", "warm", "expected"),
    [
        ("ppo", False, [1280, 1920, 2560, 3840]),  # round(1000 * 1.5**c) = 1000, 1500, 2250, 3375, rollouts of 640
        ("ppo", True, [1280, 1920, 2560, 3840]),
        ("sac", False, [200, 304]),  # from 200: 200, 300 in steps of 8 learners (SAC's updates are its time)
    ],
)
def test_a_growing_budget_trains_the_documented_agent_steps_per_call(algo, warm, expected):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning.rl import RLOracle

    params, path = preset("paper"), np.zeros((11, 1))
    copies, timesteps = (64, 1000) if algo == "ppo" else (8, 200)
    oracle = RLOracle(algo, timesteps=timesteps, copies=copies, budget_growth=1.5, warm_start=warm)
    policy, steps = None, []
    for c in range(len(expected)):
        before = oracle.agent_steps
        policy = oracle(params, path, policy)
        steps.append(oracle.agent_steps - before)
        assert oracle.call_agent_steps(c, 10) == expected[c]
    assert steps == expected
    if not warm:
        assert policy.models[0].num_timesteps == expected[-1]  # a new model trained that many
    flat = RLOracle("ppo", timesteps=1000, copies=64)
    assert [flat.call_agent_steps(c, 10) for c in range(3)] == [1280, 1280, 1280]  # the default: no growth


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"lr_schedule": "cosine"}, "lr_schedule must be one of"),
        ({"later_peak": 1e-4}, "later_peak is for"),
        ({"lr_schedule": "restarted", "later_peak": 0.0}, "later_peak"),
        ({"lr_schedule": "restarted", "later_peak": float("nan")}, "later_peak"),
        ({"budget_growth": 0.99}, "budget_growth must be"),
        ({"budget_growth": float("inf")}, "budget_growth"),
        ({"budget_growth": "2"}, "budget_growth"),
    ],
)
def test_bad_schedules_and_budgets_are_refused(options, match):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning.rl import RLOracle

    with pytest.raises((ValueError, TypeError), match=match):
        RLOracle("ppo", **options)


def test_the_command_hands_the_schedule_and_the_budget_to_the_oracle(monkeypatch, tmp_path):
    import minlqg_env.learning
    from minlqg_env.learning import rl

    assert command.LR_SCHEDULES == rl.LR_SCHEDULES and rl.LR_SCHEDULES[0] == "continued"
    seen = {}

    def fake(params, **settings):
        seen.update(settings)
        raise KeyboardInterrupt  # nothing written, exit code 130

    monkeypatch.setattr(minlqg_env.learning, "fictitious_play", fake)
    argv = ["--best-response", "ppo", "--lr-schedule", "restarted", "--later-peak", "2e-4", "--budget-growth", "1.25"]
    assert command.main([*argv, "--no-progress", "--out", str(tmp_path / "x")]) == 130
    assert seen["lr_schedule"] == "restarted" and seen["later_peak"] == 2e-4 and seen["budget_growth"] == 1.25
    seen.clear()
    assert command.main(["--best-response", "ppo", "--no-progress", "--out", str(tmp_path / "y")]) == 130
    assert not {"lr_schedule", "later_peak", "budget_growth"} & set(seen)  # RLOracle's defaults


def test_an_oracle_that_does_not_observe_the_mean_sees_zeros_there_and_saves_that(tmp_path):
    pytest.importorskip("stable_baselines3")
    import dataclasses

    from minlqg_env.env import ObservationLayout
    from minlqg_env.integrations.sb3 import BestResponseVecEnv
    from minlqg_env.learning.rl import RLOracle, SB3BestResponse
    from minlqg_env.wrappers import ObservationScaling

    params = preset("planar-3")
    hidden = dataclasses.replace(ObservationScaling.from_params(params), observe_mean=False)
    assert hidden.to_dict()["observe_mean"] is False and ObservationScaling.from_dict(hidden.to_dict()) == hidden
    layout = ObservationLayout.from_params(params)
    venv = BestResponseVecEnv(params, [[0.2, 0.3, 0.5]], copies=8, n_steps=10, seed=0, obs_scaling=hidden)
    obs = venv.reset()
    assert np.all(obs[:, layout.mean] == 0) and np.any(obs[:, layout.state] != 0)
    assert all(venv.observation_space.contains(row) for row in obs)
    policy = RLOracle("ppo", timesteps=640, copies=64, observe_mean=False)(params, venv.mean_path)
    assert policy.obs_scaling == hidden
    raw = np.zeros((5, layout.dim), dtype=np.float32)
    moved = raw.copy()
    moved[:, layout.mean] = 7.0  # any xbar: the same controls
    np.testing.assert_array_equal(policy.predict(raw)[0], policy.predict(moved)[0])
    loaded = SB3BestResponse.load(policy.save(tmp_path / "p"))
    assert loaded.obs_scaling == hidden
    np.testing.assert_array_equal(loaded.predict(moved)[0], policy.predict(raw)[0])


def test_the_callback_gets_every_new_row_and_the_cli_prints_one_line_each(tmp_path, capsys):
    seen = []
    result = fictitious_play(preset("paper"), iterations=2, callback=seen.append, **SMALL)
    assert seen == result.history[1:]
    with pytest.raises(TypeError, match="callback must be callable"):
        fictitious_play(preset("paper"), iterations=1, callback=5, **SMALL)
    argv = ["--iterations", "2", "--n-agents", "64", "--n-steps", "10", "--episodes", "1", "--no-progress"]
    assert command.main([*argv, "--out", str(tmp_path / "run")]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("iteration ")]
    assert [line.split(":")[0] for line in lines] == ["iteration 1", "iteration 2"]
