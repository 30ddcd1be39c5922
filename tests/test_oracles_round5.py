"""Class tests from the fifth planted-bug audit: each class of bug the suite missed, against an independent oracle.

The fifth audit (``benchmarks/planted_bugs.py --round 5``, bugs #145-174) planted 30 bugs written from the source
alone, after the round-4 class tests. The bugs the suite missed fall into the classes below; each test checks one
class across the modules it concerns, on asymmetric games (``tests/games.py``), against something computed
another way:

* **nothing returned is the producer's own, nothing passed in is modified**: every policy's ``predict`` leaves
  its observations, state and ``episode_start`` as they were; every array, list or dict an environment, a mean
  path or a learning loop returns can be edited without changing what it returns next;
* **every argument reaches what uses it**: a seed, a flag, a keyword of a wrapper (a progress bar, a command,
  an SB3 policy, a sweep's trial) arrives where it is used -- seen by a recording stub or replayed by hand;
* **a given value is a given value, and a bound is where the docs put it**: 0, ``False`` and the last index are
  values, not "missing"; each documented interval refuses its ends exactly when it is open;
* **a weighted mean weighs by the documented weights**: the population's realised type mix where the report
  says so, the game's fractions for the mean-field cost -- recomputed by hand with a quadrature of our own;
* **documented derivations by hand**: a trial's name, a sweep's per-iteration budget, a partial run's suggested
  command, a random game's law, a game list without repeats, JSON for every numpy scalar, a scaling's round trip;
* **numeric oracles**: the distilled network by a per-layer loop, the distillation's samples against the policy
  on each recorded observation, the snapshot steps as the nearest grid steps, ``B R^-1 B'`` by an explicit
  product for a non-symmetric B, the shaped rewards of the SB3 adapters telescoping per agent.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from games import moving_path, planar, three_destinations, two_types

from minlqg_env import mfg
from minlqg_env.params import MinLQGParams


def _gauss_hermite_value(br, params, nodes=60):
    """``E[V(0, x0)]``, ``x0 ~ N(m0, S0)``, by a tensor Gauss-Hermite rule of our own (n = 1, 2)."""
    z, w = np.polynomial.hermite_e.hermegauss(nodes)
    w = w / w.sum()
    L = np.linalg.cholesky(np.asarray(params.initial_cov, dtype=float).reshape(params.n, params.n))
    grids = np.meshgrid(*([z] * params.n), indexing="ij")
    pts = np.stack([g.ravel() for g in grids], axis=1)
    weights = np.prod(np.stack(np.meshgrid(*([w] * params.n), indexing="ij")), axis=0).ravel()
    x0 = np.asarray(params.initial_mean, dtype=float) + pts @ L.T
    return float(weights @ br.value(0.0, x0))


# ---------------------------------------------------------------- 1. nothing returned is the producer's own
def _policies(params):
    from minlqg_env.policies import (
        BestResponsePolicy,
        DestinationPolicy,
        GreedyLQR,
        LQRCommit,
        MFGExpert,
        MixturePolicy,
        RandomPolicy,
        ZeroControl,
    )

    eq = mfg.solve_equilibrium(params)
    path = eq.mean_path(np.linspace(0.0, params.horizon, 11))
    commit = LQRCommit(params, equilibrium=eq)
    return {
        "lqr-commit": commit,
        "greedy-lqr": GreedyLQR(params, equilibrium=eq),
        "mfg-expert": MFGExpert(params, equilibrium=eq),
        "best-response": BestResponsePolicy(params, path),
        "destination": DestinationPolicy(params, params.l - 1),
        "random": RandomPolicy(params, seed=3),
        "zero": ZeroControl(params),
        "mixture": MixturePolicy(params, [commit, ZeroControl(params)], [0.6, 0.4]),
    }


@pytest.mark.parametrize("make", [two_types, planar])
def test_no_policy_modifies_its_observations_state_or_episode_start(make):
    """``predict`` reads its arguments and never writes them: the observations, the ``state`` it was given (also
    when some agents start a new episode and choose again) and ``episode_start`` are unchanged afterwards."""
    from minlqg_env.env import MinLQGEnv

    params = make()
    env = MinLQGEnv(params, n_agents=12, n_steps=6)
    obs0 = env.reset_arrays(seed=4)
    obs1, *_ = env.step_arrays(np.zeros((12, params.m)))
    for name, policy in _policies(params).items():
        _, state = policy.predict(obs0.copy(), state=None, episode_start=np.ones(12, bool))
        obs = obs1.copy()
        start = np.zeros(12, bool)
        start[::3] = True
        given_state = None if state is None else np.array(state, copy=True)
        kept_state = None if state is None else np.array(state, copy=True)
        policy.predict(obs, state=given_state, episode_start=start)
        np.testing.assert_array_equal(obs, obs1, err_msg=name)
        assert start.tolist() == [i % 3 == 0 for i in range(12)], name
        if kept_state is not None:
            np.testing.assert_array_equal(given_state, kept_state, err_msg=f"{name}: the state passed in changed")
        assert obs.flags.writeable and start.flags.writeable, name


def test_a_policy_built_from_an_array_keeps_its_own_copy():
    """``BestResponsePolicy(params, path)``: the caller's array is neither frozen nor shared -- editing it
    afterwards changes no action (the policy answers the path it was given)."""
    from minlqg_env.policies import BestResponsePolicy

    params = two_types()
    path = np.linspace(0.4, -0.6, 11)[:, None]
    policy = BestResponsePolicy(params, path)
    obs = np.zeros((3, policy.layout.dim))
    obs[:, policy.layout.type] = np.eye(2)[[0, 1, 1]]
    before, _ = policy.predict(obs)
    assert path.flags.writeable
    path[:] = 50.0
    np.testing.assert_array_equal(policy.predict(obs)[0], before)


def _edit(value):
    """Overwrite what a returned value holds (arrays filled with 1e6, dicts and lists emptied)."""
    if isinstance(value, np.ndarray) and value.flags.writeable:
        value[...] = 1e6
    elif isinstance(value, dict):
        for key in list(value):
            if isinstance(value[key], np.ndarray) and value[key].flags.writeable:
                value[key][...] = 1e6
            elif isinstance(value[key], (bool, np.bool_)):
                value[key] = not value[key]
            else:
                value[key] = None
    elif isinstance(value, list):
        value.clear()


def test_mean_paths_on_the_grid_are_new_arrays():
    """``MeanPath.on_grid`` (documented: a new array) of a sampled, a CDM and a callable path: editing the
    result changes neither the next ``on_grid`` nor ``path(t)``."""
    from minlqg_env.mean_field import mean_path_on_grid
    from minlqg_env.mfg.mean_path import as_mean_path

    params = two_types()
    n_steps = 8
    values = np.linspace(0.4, -0.6, n_steps + 1)[:, None]
    for population in (values, np.array([[0.2, 0.5, 0.3], [0.6, 0.1, 0.3]]), moving_path(params)):
        path = as_mean_path(params, population, n_steps=n_steps)
        first = path.on_grid(n_steps)
        expect = first.copy()
        at = path(np.linspace(0.0, params.horizon, n_steps + 1))
        _edit(first)
        np.testing.assert_array_equal(path.on_grid(n_steps), expect)
        np.testing.assert_allclose(path(np.linspace(0.0, params.horizon, n_steps + 1)), at)
        grid = mean_path_on_grid(population, params, n_steps)
        _edit(grid)
        np.testing.assert_array_equal(mean_path_on_grid(population, params, n_steps), expect)


def test_environment_step_dicts_are_fresh_every_step():
    """``MinLQGEnv.step``'s five dicts: a wrapper that edits them (sets a truncation, rewrites an info) changes
    nothing the environment returns at the next step, nor how the episode ends."""
    from minlqg_env.env import MinLQGEnv

    params = two_types()
    env, ref = MinLQGEnv(params, n_agents=4, n_steps=3), MinLQGEnv(params, n_agents=4, n_steps=3)
    env.reset(seed=1)
    ref.reset(seed=1)
    zero = {a: np.zeros(params.m) for a in env.possible_agents}
    for _ in range(3):
        out, expect = env.step(zero), ref.step(zero)
        for got, want in zip(out, expect, strict=True):
            assert got.keys() == want.keys()
            for a in got:
                np.testing.assert_equal(got[a], want[a])
        for part in out:  # what a wrapper may do: scale the observations, rewrite infos, set flags
            for a in list(part):
                if isinstance(part[a], (dict, np.ndarray)):
                    _edit(part[a])
                else:
                    part[a] = True


def test_a_finite_populations_observations_are_copies():
    """``BestResponseEnv`` with a finite population: the learner's observation at reset and at each step is its
    own copy -- scaling it in place (as a wrapper may) changes neither what the others' policy reads nor the
    next observations (a run that edits them equals one that does not)."""
    from minlqg_env import BestResponseEnv
    from minlqg_env.policies import MFGExpert

    params = two_types()
    expert = MFGExpert(params)

    def run(edit):
        env = BestResponseEnv(params, population=expert, n_agents=6, n_steps=4, type_index=1)
        obs, _ = env.reset(seed=9)
        rows = [obs.copy()]
        if edit:
            obs *= 100.0
        for _ in range(4):
            obs, reward, *_ = env.step(np.zeros(params.m))
            rows.append(np.append(obs, reward))
            if edit:
                obs *= 100.0
        return rows

    for a, b in zip(run(False), run(True), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_learning_result_is_a_snapshot():
    """``FictitiousPlay.result()`` is what the loop had then: running the loop on does not change its history or
    config, and editing them does not change the loop's."""
    from minlqg_env.learning import FictitiousPlay

    params = three_destinations()
    fp = FictitiousPlay(params, n_agents=30, n_steps=6, episodes=1, seed=1, gap_copies=10)
    fp.iteration()
    result = fp.result()
    rows = [dict(r) for r in result.history]
    fp.iteration()
    assert len(result.history) == len(rows) == 2 and result.history == rows
    result.history.clear()
    result.config["iterations"] = 99
    assert len(fp.history) == 3 and fp.result().config["iterations"] == 2


# ----------------------------------------------------------------- 2. every argument reaches what uses it
def test_progress_helpers_pass_every_argument_to_their_bar(monkeypatch):
    """``progress_bar`` and ``track`` in a log: the label, unit, file, initial count and ``min_seconds`` reach the
    :class:`LineProgress` (``min_seconds=0``: a line at every tenth), with and without tqdm."""
    from minlqg_env import progress

    for tqdm in (True, False):
        if not tqdm:
            monkeypatch.setattr(progress, "_tqdm", lambda: None)
        out = io.StringIO()
        assert list(progress.track(list(range(20)), "games", unit="game", file=out, min_seconds=0.0)) == list(range(20))
        lines = out.getvalue().splitlines()
        assert len(lines) == 10 and all(line.startswith("games: ") and " game, " in line for line in lines), lines
        if tqdm:
            bar = progress.progress_bar(50, "work", unit="agent", file=out, initial=5, min_seconds=0.25)
            assert isinstance(bar, progress.LineProgress)
            assert (bar.total, bar.desc, bar.unit, bar.file, bar.n, bar.min_seconds) == (
                50,
                "work",
                "agent",
                out,
                5,
                0.25,
            )


def test_sb3_vec_env_populations_are_seeded_from_their_first_slot():
    """``MinLQGVecEnv(copies=C, seed=S)``: population c's first episode is ``MinLQGEnv.reset_arrays(seed=S + c N)``
    (SB3's ``seed + idx`` for its first slot idx = c N), for every c; and each later reset continues them."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    params, N, C, seed = two_types(), 5, 3, 11
    venv = MinLQGVecEnv(params, n_agents=N, n_steps=2, copies=C, seed=seed)
    obs = venv.reset()
    refs = [MinLQGEnv(params, n_agents=N, n_steps=2) for _ in range(C)]
    for c, ref in enumerate(refs):
        np.testing.assert_allclose(obs[c * N : (c + 1) * N], ref.reset_arrays(seed=seed + c * N) * venv._obs_mult)
    assert venv.seed(seed)[::N] == [seed + c * N for c in range(C)]


def test_sb3_policy_passes_state_episode_start_and_deterministic_to_the_model():
    """``SB3Policy.predict``: the model gets the scaled observations and exactly the caller's ``state``,
    ``episode_start`` and ``deterministic`` (a recording stub model)."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import SB3Policy
    from minlqg_env.wrappers import ObservationScaling

    params = two_types()
    calls = []

    class Model:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            calls.append((np.array(obs), state, episode_start, deterministic))
            return np.full((obs.shape[0], params.m), 0.5), "next"

    scaling = ObservationScaling.from_params(params)
    policy = SB3Policy(Model(), obs_scaling=scaling, action_bound=3.0, params=params)
    obs = np.ones((4, scaling.layout.dim))
    for deterministic in (False, True):
        start = np.array([True, False, True, False])
        u, state = policy.predict(obs, state="mine", episode_start=start, deterministic=deterministic)
        seen, got_state, got_start, got_det = calls[-1]
        assert got_state == "mine" and got_start is start and got_det is deterministic and state == "next"
        np.testing.assert_allclose(seen, scaling.apply(obs))
        np.testing.assert_allclose(u, 1.5)


def test_the_learning_curve_scores_with_the_configs_curve_settings():
    """``curve_callback(config)``: the curve is scored on ``eval_seed`` (not the training seed) with the curve's
    own agents and episodes and the training's steps."""
    from minlqg_env.training import TrainConfig
    from minlqg_env.training.run import curve_callback

    config = TrainConfig(
        game=two_types(), seed=3, eval_seed=7, timesteps=2000, n_steps=10, curve_agents=33, curve_episodes=3
    )
    curve = curve_callback(config)
    assert (curve.seed, curve.n_agents, curve.episodes, curve.n_steps) == (7, 33, 3, 10)
    assert curve.eval_freq == config.curve_freq and curve.params == config.game


class _Stop(Exception):
    """Raised by :func:`_recorder`'s stub once it has seen its call."""


def _recorder():
    """``(seen, stub)``: a stub that records the keywords of its call in ``seen`` and stops the caller."""
    seen = []

    def record(*args, **kwargs):
        seen.append(kwargs)
        raise _Stop

    return seen, record


@pytest.mark.parametrize("finite_n", [False, True])
def test_evaluate_command_forwards_its_settings(finite_n, monkeypatch, capsys):
    """``minlqg-evaluate``: ``--seed``, ``--n-steps`` (and, without ``--finite-n``, ``--n-agents`` and
    ``--episodes``) reach the evaluation or the finite-N study (a recording stub)."""
    from minlqg_env import evaluation
    from minlqg_env.commands import evaluate as command

    seen, record = _recorder()

    monkeypatch.setattr(evaluation, "finite_n_study" if finite_n else "evaluate", record)
    argv = ["--policy", "zero", "--Q", "1", "--seed", "17", "--n-steps", "9", "--no-progress"]
    argv += ["--finite-n", "2,3"] if finite_n else ["--n-agents", "7", "--episodes", "2"]
    with pytest.raises(_Stop):
        command.main(argv)
    assert seen[0]["seed"] == 17 and seen[0]["n_steps"] == 9, seen[0]
    if not finite_n:
        assert (seen[0]["n_agents"], seen[0]["episodes"]) == (7, 2)


def test_an_fp_trial_splits_the_sweeps_budget_over_its_iterations(monkeypatch):
    """A sweep's ``fp-ppo`` trial with ``--timesteps T`` gives each of its I iterations ``T // I`` agent-steps
    (the module docstring), so the trial's oracle trains T in all; ``fp-exact`` gets no RL budget."""
    from minlqg_env import learning
    from minlqg_env.benchmark.trials import Trial, run_fictitious_play
    from minlqg_env.training import TrainConfig

    seen, record = _recorder()

    monkeypatch.setattr(learning, "fictitious_play", record)
    for algo, iterations, budget, expect in (
        ("fp-ppo", 3, 900, 300),
        ("fp-ppo", 4, 1001, 250),
        ("fp-exact", 3, 900, None),
    ):
        trial = Trial(algo, "paper", 0, config=TrainConfig(timesteps=budget), fp_iterations=iterations)
        with pytest.raises(_Stop):
            run_fictitious_play(trial, __import__("pathlib").Path("unused"))
        assert seen[-1]["iterations"] == iterations and seen[-1].get("timesteps") == expect, seen[-1]


# -------------------------------------------- 3. a given value is a given value; bounds where the docs put them
def test_falsy_hyperparameters_on_the_command_line_are_kept():
    """``minlqg-train``: ``--no-shaping``, ``--learning-rate-final 0``, ``--log-std-init 0`` and ``--gae-lambda 0``
    are overrides (0 and False are values), and reach the run's hyperparameters."""
    from minlqg_env import training
    from minlqg_env.commands.train import build_parser, hyperparameter_overrides

    argv = ["--no-shaping", "--learning-rate-final", "0", "--log-std-init", "0", "--gae-lambda", "0"]
    args = build_parser().parse_args(argv)
    over = hyperparameter_overrides(args)
    assert over == {"shaping": False, "learning_rate_final": 0.0, "log_std_init": 0.0, "gae_lambda": 0.0}
    hp = training.hyperparameters("ppo", over)
    assert (hp["shaping"], hp["learning_rate_final"], hp["log_std_init"], hp["gae_lambda"]) == (False, 0.0, 0.0, 0.0)
    assert hyperparameter_overrides(build_parser().parse_args([])) == {}


def test_index_arguments_accept_the_last_index_and_refuse_the_next():
    """Every 0-based index is checked against its range at both ends: a destination (``--initial destination-J``,
    ``DestinationPolicy``), an equilibrium (``MFGExpert(equilibrium=i)``, negative from the end too)."""
    from minlqg_env.commands import learning as learn
    from minlqg_env.policies import DestinationPolicy, MFGExpert

    params = three_destinations()
    DestinationPolicy(params, params.l - 1)
    with pytest.raises(ValueError, match="destination"):
        DestinationPolicy(params, params.l)
    paper = MinLQGParams.paper()  # one equilibrium: indices 0 and -1
    eqs = mfg.find_equilibria(paper)
    for i in (len(eqs) - 1, -len(eqs)):
        np.testing.assert_array_equal(MFGExpert(paper, equilibrium=i).equilibrium.cdm, eqs[i].cdm)
    for i in (len(eqs), -len(eqs) - 1):
        with pytest.raises(ValueError, match="out of range"):
            MFGExpert(paper, equilibrium=i)
    parser = learn.build_parser()
    base = ["--Q", "1", "--iterations", "1"]  # the paper's game: l = 2
    args = parser.parse_args([*base, "--initial", "destination-1"])
    learn._checked(parser, args)
    with pytest.raises(SystemExit) as exc:
        learn._checked(parser, parser.parse_args([*base, "--initial", "destination-2"]))
    assert exc.value.code == 2


def test_open_intervals_refuse_their_ends():
    """``real_number(positive=True)`` refuses 0 (and -0.0), ``nonnegative`` accepts 0; the bootstrap's
    ``confidence`` lies in the open (0, 1): 0 and 1 are refused, their neighbours accepted; the entry points
    that take a positive number (an action bound, a scale) refuse 0 with a message naming it."""
    from minlqg_env.benchmark.stats import stratified_bootstrap_ci
    from minlqg_env.policies import RandomPolicy
    from minlqg_env.validation import real_number
    from minlqg_env.wrappers import ObservationScaling

    for zero in (0, 0.0, -0.0, np.float32(0.0)):
        with pytest.raises(ValueError, match="x must be a positive"):
            real_number("x", zero, positive=True)
        assert real_number("x", zero, nonnegative=True) == 0.0
    assert real_number("x", 5e-324, positive=True) == 5e-324
    with pytest.raises(ValueError, match="action_bound"):
        RandomPolicy(two_types(), action_bound=0.0)
    with pytest.raises(ValueError, match="state_scale"):
        ObservationScaling(n=1, k=1, state_scale=0.0)
    scores = [[1.0, 2.0, 4.0], [3.0, 5.0]]
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="confidence"):
            stratified_bootstrap_ci(scores, confidence=bad, n_resamples=20)
    for good in (1e-9, 0.999999):
        stratified_bootstrap_ci(scores, confidence=good, n_resamples=20)


# ------------------------------------------------------- 4. weighted means weigh by the documented weights
def test_analytic_best_response_cost_weighs_the_realised_type_mix():
    """``evaluate`` with N = 3 agents of two-types (fractions 0.7 / 0.3: counts 2 / 1, a mix of 2/3 and 1/3):
    ``best_response_cost_analytic`` is ``sum_s (c_s / N) E[V_s(0, x0)]`` with the realised
    counts (each type's value by our own Gauss-Hermite rule), and the CDM error the max over the present types."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import ZeroControl

    params = two_types()
    n_agents = 3
    report = evaluate(ZeroControl(params), params, n_agents=n_agents, n_steps=6, episodes=2, seed=5)
    path = report.mean_path
    brs = [mfg.best_response(params, path, s) for s in range(params.k)]
    values = np.array([_gauss_hermite_value(br, params) for br in brs])
    counts = params.type_counts(n_agents)
    assert report.best_response_cost_analytic == pytest.approx(counts @ values / n_agents, rel=1e-6)
    present = counts > 0
    expect = np.abs(report.cdm - report.equilibrium_cdm)[present].max()
    assert report.cdm_error == pytest.approx(expect, abs=1e-15)


def test_finite_n_mean_field_cost_weighs_the_types_by_their_fractions():
    """``finite_n_study``'s mean-field cost is ``sum_s alpha_s E[V_s(0, x0; xbar^Lambda)]`` (fractions 0.7 / 0.3),
    each value by our own Gauss-Hermite rule, and the suite's ``mean_field_cost`` of the same CDM agrees."""
    from minlqg_env.evaluation import finite_n_study
    from minlqg_env.policies import MFGExpert
    from minlqg_env.suite.catalog import mean_field_cost

    params = two_types()
    eq = mfg.solve_equilibrium(params)
    study = finite_n_study(
        MFGExpert(params, equilibrium=eq), params, (3,), n_steps=4, agents_per_size=3, min_episodes=1
    )
    values = [_gauss_hermite_value(mfg.best_response(params, eq.mean_path, s), params) for s in range(params.k)]
    expect = float(np.asarray(params.fractions) @ values)
    assert study.mean_field_cost == pytest.approx(expect, rel=1e-6)
    assert mean_field_cost(params, eq.cdm) == pytest.approx(expect, rel=1e-6)


# ------------------------------------------------------------------------- 5. documented derivations by hand
def test_trial_names_carry_the_short_hash_of_every_ad_hoc_game(tmp_path):
    """``<algo>-<game>-seed<seed>``: a suite game by name alone; an overridden suite game and a game file with
    their label and the short hash of the game played -- so two overrides with one label never share a name."""
    from minlqg_env.benchmark.trials import Trial
    from minlqg_env.suite import game_hash, load

    assert Trial("ppo", "paper", 2).name == "ppo-paper-seed2"
    for q in (10.0, 10.00001):
        trial = Trial("sac", "paper", 0, overrides=(("Q", q),))
        played = load("paper").replace(types=tuple(t.__class__(**{**_fields(t), "Q": q}) for t in load("paper").types))
        assert trial.game_hash == game_hash(played)
        assert trial.name == f"sac-{trial.game_label}-{game_hash(played)[:8]}-seed0", trial.name
    path = tmp_path / "mine.toml"
    two_types().to_file(path)
    assert Trial("ppo", str(path), 1).name == f"ppo-mine-{game_hash(two_types())[:8]}-seed1"


def _fields(t):
    return {"A": t.A, "B": t.B, "sigma": t.sigma, "Q": t.Q, "R": t.R, "M": t.M}


def test_a_partial_runs_notice_suggests_a_command_train_accepts():
    """The notice of an interrupted run suggests its command without ``--overwrite`` and ``--resume``, then
    ``--resume`` once: a command ``train.py`` accepts (``--resume`` with ``--overwrite`` is refused)."""
    from minlqg_env.training.folders import partial_notice

    config = {
        "interrupted": True,
        "timesteps_done": 500,
        "hyperparameters": {"timesteps": 2000},
        "command": ["minlqg-train", "--overwrite", "--Q", "10", "--resume", "--seed", "3"],
        "train_config": {},
    }
    notice = partial_notice(config)
    assert "500 of 2,000" in notice
    suggested = notice.split("finish it with: ", 1)[1].split()
    assert suggested == ["minlqg-train", "--Q", "10", "--seed", "3", "--resume"], suggested


@pytest.mark.parametrize(("n", "l", "k"), [(2, 3, 2), (3, 4, 1), (1, 3, 3)])
def test_random_games_follow_their_documented_law(n, l, k):  # noqa: E741
    """``random_game``: destinations at least 2 apart in ``[-2l, 2l]^n``; the initial mean within 1/2 (and the
    3-digit rounding) of the destinations' centroid in every coordinate; ``initial_cov`` diagonal in
    [0.25, 2]; the horizon in [1, 3]; fractions summing to 1 with 3 decimals."""
    from minlqg_env.suite import random_game

    for seed in range(4):
        g = random_game(seed, n=n, destinations=l, types=k)
        d = np.asarray(g.destinations)
        assert d.shape == (l, n) and np.all(np.abs(d) <= 2 * l)
        gaps = np.linalg.norm(d[:, None, :] - d[None, :, :], axis=-1)[np.triu_indices(l, 1)]
        assert np.all(gaps >= 2.0 - 1e-12)
        centre = d.mean(axis=0)
        mean = np.asarray(g.initial_mean)
        assert np.all(np.abs(mean - centre) <= 0.5 + 5e-3 * np.maximum(1.0, np.abs(centre))), (seed, mean, centre)
        cov = np.asarray(g.initial_cov).reshape(n, n)
        assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0 and np.all(
            (np.diag(cov) >= 0.25) & (np.diag(cov) <= 2)
        )
        assert 1.0 <= g.horizon <= 3.0 and math.isclose(sum(g.fractions), 1.0, abs_tol=1e-12)


def test_game_lists_expand_without_repeats():
    """``expand_games``: ranges expanded in order, every game once (the first time it is named)."""
    from minlqg_env.suite import expand_games

    assert expand_games(["paper", "paper", "random:0-2", "random:1", "paper-q10", "random:2-3"]) == [
        "paper",
        "random:0",
        "random:1",
        "random:2",
        "paper-q10",
        "random:3",
    ]


def test_every_numpy_scalar_becomes_plain_json(tmp_path):
    """``to_jsonable`` / ``atomic_write_json``: every numpy scalar kind (booleans, signed and unsigned integers,
    floats of every width, 0-d arrays), inside tuples, lists and dicts, becomes the Python value it holds;
    non-finite floats become null."""
    from minlqg_env.io import atomic_write_json, to_jsonable

    value = {
        "bools": (np.bool_(True), np.bool_(False), np.array(True)),
        "ints": [np.int8(-3), np.uint64(2**63), np.int64(7), np.array(5, dtype=np.int32)],
        "floats": [np.float16(0.5), np.float32(1.25), np.float64(-2.5), np.float32("nan"), np.float64("inf")],
        "nested": {"a": [np.array([np.bool_(True), np.bool_(False)])]},
    }
    out = to_jsonable(value)
    assert out == {
        "bools": [True, False, True],
        "ints": [-3, 2**63, 7, 5],
        "floats": [0.5, 1.25, -2.5, None, None],
        "nested": {"a": [[True, False]]},
    }
    assert all(type(v) is bool for v in out["bools"]) and all(type(v) is int for v in out["ints"])
    atomic_write_json(tmp_path / "r.json", value)
    assert json.loads((tmp_path / "r.json").read_text()) == out


def test_observation_scalings_round_trip_through_their_dict():
    """``ObservationScaling.from_dict(to_dict(s)) == s`` for every field, ``observe_mean`` both ways (a saved
    run's scaling is the one it was trained with), and through JSON."""
    from minlqg_env.wrappers import ObservationScaling

    for observe_mean in (True, False):
        for mean_scale in (None, 7.5):
            s = ObservationScaling(n=2, k=3, state_scale=1.5, mean_scale=mean_scale, observe_mean=observe_mean)
            for d in (s.to_dict(), json.loads(json.dumps(s.to_dict()))):
                back = ObservationScaling.from_dict(d)
                assert back == s
                np.testing.assert_array_equal(back.multipliers, s.multipliers)


# --------------------------------------------------------------------------------------- 6. numeric oracles
def test_distilled_policy_is_its_network_computed_layer_by_layer():
    """``DistilledPolicy``: ``u = mu_u + s_u (W_L h_{L-1} + b_L)``, ``h_i = tanh(W_i h_{i-1} + b_i)`` on the
    standardised features -- a per-row, per-layer loop of our own, with weights that push the output layer
    far beyond [-1, 1] (the last layer is linear)."""
    from minlqg_env.policies import DistilledPolicy
    from minlqg_env.policies.distilled import feature_columns

    params = two_types()
    rng = np.random.default_rng(0)
    cols = feature_columns(params, observe_mean=True)
    sizes = [cols.size, 5, 4, params.m]
    layers = [
        (3 * rng.standard_normal((b, a)), rng.standard_normal(b)) for a, b in zip(sizes[:-1], sizes[1:], strict=True)
    ]
    mu_o, s_o = rng.standard_normal(cols.size), 0.5 + rng.random(cols.size)
    mu_u, s_u = np.array([0.3]), np.array([4.0])
    policy = DistilledPolicy(
        params, layers, input_mean=mu_o, input_scale=s_o, output_mean=mu_u, output_scale=s_u, observe_mean=True
    )
    obs = rng.standard_normal((7, policy.layout.dim))
    got, _ = policy.predict(obs)
    for row, u in zip(obs, got, strict=True):
        h = [(row[c] - mu_o[i]) / s_o[i] for i, c in enumerate(cols)]
        for li, (w, b) in enumerate(layers):
            z = [sum(w[j, i] * h[i] for i in range(len(h))) + b[j] for j in range(w.shape[0])]
            h = z if li == len(layers) - 1 else [math.tanh(v) for v in z]
        np.testing.assert_allclose(u, mu_u + s_u * np.array(h), rtol=1e-12)
    assert np.abs(got - mu_u).max() > s_u.max()  # beyond what a squashed output could reach


@pytest.mark.parametrize("make", [two_types, planar])
def test_distillation_samples_pair_each_control_with_its_own_observation(make):
    """``population_samples``: every recorded control is the policy's action on the recorded observation (a
    deterministic, time-dependent policy), and the recorded times are ``k / n_steps`` in order, every episode."""
    from minlqg_env.core import ObservationLayout
    from minlqg_env.learning.distill import population_samples
    from minlqg_env.policies import MFGExpert

    params = make()
    expert = MFGExpert(params)
    obs, u = population_samples(expert, params, n_agents=6, n_steps=5, episodes=2, seed=3)
    np.testing.assert_allclose(u, expert.predict(obs)[0], rtol=1e-12, atol=1e-12)
    layout = ObservationLayout.from_params(params)
    times = obs[:, layout.time].reshape(2, 5, 6)
    np.testing.assert_allclose(times, np.broadcast_to((np.arange(5) / 5)[None, :, None], (2, 5, 6)), atol=1e-7)


def test_snapshot_steps_are_the_nearest_grid_steps():
    """``snapshot_steps``: each requested time maps to the grid step nearest to it (an argmin over the grid, our
    own), for times on the grid up to rounding (0.29 T with 100 steps is step 29) and between grid points."""
    from minlqg_env.mfg.tables import snapshot_steps

    rng = np.random.default_rng(2)
    for horizon, n_steps in ((1.0, 100), (1.5, 40), (3.0, 7)):
        grid = horizon * np.arange(n_steps + 1) / n_steps
        times = np.concatenate([grid, rng.uniform(0.0, horizon, 50), horizon * np.array([0.29, 0.57, 0.58])])
        times = times[np.min(np.abs(np.abs(times[:, None] - grid[None, :]) - 0.5 * horizon / n_steps), axis=1) > 1e-9]
        for t in times:
            assert snapshot_steps(t, horizon, n_steps) == {int(np.argmin(np.abs(grid - t)))}, (t, horizon, n_steps)


def test_brinvbt_is_the_explicit_product_for_non_symmetric_b():
    """``AgentType.BRinvBt`` is ``B R^-1 B'`` by an explicit product, for the planar game's upper-triangular B
    and for random non-symmetric B and non-diagonal R (n = m = 2, 3), and ``assumption1_eta`` recovers the
    planar game's eta = 0.5 from it."""
    from minlqg_env.params import AgentType

    t = planar().types[0]
    np.testing.assert_allclose(t.BRinvBt, t.B @ np.linalg.inv(t.R) @ t.B.T, rtol=1e-12)
    assert t.assumption1_eta() == pytest.approx(0.5)
    rng = np.random.default_rng(1)
    for n in (2, 3):
        B = rng.standard_normal((n, n)) + 2 * np.eye(n)
        C = rng.standard_normal((n, n))
        R = C @ C.T + n * np.eye(n)
        agent = AgentType(A=np.zeros((n, n)), B=B, sigma=np.eye(n), Q=np.eye(n), R=R, M=np.eye(n))
        explicit = np.einsum("ia,ab,jb->ij", B, np.linalg.inv(R), B)
        np.testing.assert_allclose(agent.BRinvBt, explicit, rtol=1e-10)


@pytest.mark.parametrize("copies", [1, 2])
def test_sb3_shaped_rewards_telescope_per_agent(copies):
    """``MinLQGVecEnv(shaping=True)``: over an episode every agent's shaped rewards minus its unshaped ones sum to
    ``-Phi_0(x_0)`` (the potential of its own type, ``TerminalPotential``), and each step's difference is
    ``Phi_{k+1}(x_{k+1}) - Phi_k(x_k)``; two-types, a moving control."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.integrations.sb3 import MinLQGVecEnv
    from minlqg_env.shaping import TerminalPotential

    params, N, n_steps = two_types(), 6, 4
    shaped = MinLQGVecEnv(params, n_agents=N, n_steps=n_steps, copies=copies, seed=2, shaping=True)
    plain = MinLQGVecEnv(params, n_agents=N, n_steps=n_steps, copies=copies, seed=2)
    shaped.reset()
    plain.reset()
    phi = TerminalPotential(params, n_steps, MinLQGEnv(params, n_agents=N, n_steps=n_steps).type_index)
    phi0 = np.concatenate([phi(env.x, 0) for env in shaped.envs])
    assert np.all(np.abs(phi0) > 1e-3)
    total = np.zeros(N * copies)
    for k in range(n_steps):
        before = np.concatenate([phi(env.x, k) for env in shaped.envs])
        action = np.tile(np.linspace(-0.02, 0.02, N * copies)[:, None], (1, params.m)) * (k + 1)
        _, r_shaped, *_ = shaped.step(action)
        _, r_plain, done, infos = plain.step(action)
        xs = np.concatenate([env.x for env in shaped.envs]) if k < n_steps - 1 else None
        after = np.zeros(N * copies) if xs is None else np.concatenate([phi(env.x, k + 1) for env in shaped.envs])
        np.testing.assert_allclose(r_shaped - r_plain, (after - before).astype(np.float32), rtol=1e-4, atol=1e-3)
        total += r_shaped.astype(float) - r_plain.astype(float)
    np.testing.assert_allclose(total, -phi0, rtol=1e-4, atol=1e-2)
