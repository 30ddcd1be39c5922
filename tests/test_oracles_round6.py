"""Class tests from the sixth planted-bug audit: each class of bug the suite missed, against an independent oracle.

The sixth audit (``benchmarks/planted_bugs.py --round 6``, bugs #175-204) planted 30 bugs written from the source
alone, after the round-5 class tests and the systematic tests. The bugs the suite missed fall into the classes
below; each test checks one class across the modules it concerns, on asymmetric games (``tests/games.py``) where
the class is numeric, against something computed another way:

* **a documented seed stream is the one used, and distinct streams stay distinct**: the particles of each type,
  the oracle gap of fictitious play, each call of the RL oracle;
* **what was handed out stays the caller's**: an info dict already looked up keeps its identity and edits when the
  rest are built; the hyperparameters returned are copies all the way down;
* **every argument reaches its own field**: a solver's keywords, each of the two observation scales;
* **each type keeps its own parameters**: overrides of a k = 2 game, the weakest type's gain, SAC's entropy
  target over all m coordinates;
* **counts, offsets and ranges by hand**: a resumed sweep's numbering and results, the time budget's plan after
  steps already done, the distillation's minibatches per epoch, both ends of a documented range, an absent value
  that is not 0 and an option documented at 0 that takes 0;
* **aggregates by their documented axes and quantifiers**: ``cost_by_type`` per type (the realised mix recombines
  it), a game certified only when every residual is;
* **numeric oracles**: the simplex projection against bisection, the root finder's starts on the simplices, the
  Fokker-Planck mean against its documented time steps by hand.
"""

from __future__ import annotations

import copy
import io
import math
from types import SimpleNamespace

import numpy as np
import pytest
from games import planar, two_types

from minlqg_env import mfg
from minlqg_env.params import MinLQGParams


# ---------------------------------------------------------------- 1. documented seed streams
def test_each_types_particles_are_drawn_from_its_own_seed():
    """``choice_map(method="particles", seed=s)``: row s of F is the particles of type s simulated with seed + s
    (the documented stream), so the rows of a k = 2 game do not share their noise."""
    from minlqg_env.mfg.particles import simulate_particles

    params = two_types()
    cdm = np.array([[0.5, 0.3, 0.2], [0.2, 0.2, 0.6]])
    F = mfg.choice_map(params, cdm, "particles", n_particles=3000, n_steps=40, seed=5)
    path = mfg.mean_path(params, cdm)
    for s in range(params.k):
        br = mfg.best_response(params, path, s)
        row = simulate_particles(br, n_particles=3000, n_steps=40, seed=5 + s).cell_fractions(br)
        np.testing.assert_allclose(F[s], row / row.sum(), atol=1e-12)


def test_fictitious_plays_oracle_gap_has_its_own_seed_stream(monkeypatch):
    """The oracle gap of iteration k is measured on ``SeedSequence([seed, k, 1])``, never on an evaluation's seed
    ``SeedSequence([seed, k])`` (the population's episodes)."""
    import importlib

    from minlqg_env.learning.oracles import exact_oracle

    fp_module = importlib.import_module("minlqg_env.learning.fictitious_play")  # the module, not the function

    gap_seeds = []

    def recording_gap(policy, params, path, *, copies, n_steps, seed):
        gap_seeds.append(seed)
        return 0.0

    monkeypatch.setattr(fp_module, "oracle_gap", recording_gap)

    def oracle(params, path, previous):  # not "exact" by name: the loop measures its gap
        return exact_oracle(params, path)

    algo = fp_module.FictitiousPlay(
        MinLQGParams.paper(), oracle, n_agents=12, n_steps=8, episodes=1, seed=7, gap_copies=4
    )
    for _ in range(2):
        algo.iteration()

    def stream(*key):
        return int(np.random.SeedSequence(list(key)).generate_state(1)[0])

    assert gap_seeds == [stream(7, 0, 1), stream(7, 1, 1)]
    assert not set(gap_seeds) & {stream(7, k) for k in range(3)}


def test_each_call_of_the_rl_oracle_seeds_its_environment_anew(monkeypatch):
    """Call c of an RL oracle trains on ``BestResponseVecEnv(seed=seed + c)`` (documented), not on the same episodes
    at every call: the seed each call passes, recorded by a stub that stops before any training."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.learning import rl

    class Stop(Exception):
        pass

    seen = []

    def recording_env(*args, **kwargs):
        seen.append(kwargs["seed"])
        raise Stop

    monkeypatch.setattr(rl, "BestResponseVecEnv", recording_env)
    params = MinLQGParams.paper()
    path = np.zeros((11, 1))
    oracle = rl.RLOracle("ppo", timesteps=64, copies=4, seed=3)
    for calls in (0, 1, 4):
        oracle.calls = calls
        with pytest.raises(Stop):
            oracle(params, path)
    assert seen == [3, 4, 7]


# ---------------------------------------------------------------- 2. what was handed out stays the caller's
def test_an_info_already_looked_up_survives_the_rest_being_built():
    """The dict API's infos build each agent's dict on first look-up; building the others (``values``, ``items``,
    ``==``, a copy) keeps the dicts already handed out: the same objects, with the caller's edits."""
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(two_types(), n_agents=5, n_steps=4)
    _, reset_infos = env.reset(seed=0)
    _, _, _, _, step_infos = env.step({a: np.array([0.5]) for a in env.agents})
    for infos, complete in [
        (reset_infos, lambda d: list(d.values())),
        (step_infos, lambda d: [v for _, v in d.items()]),
    ]:
        first, last = infos["agent_0"], infos["agent_4"]
        first["note"], last["note"] = "mine", "also mine"
        values = complete(infos)
        assert values[0] is first and values[4] is last
        assert values[0]["note"] == "mine" and values[4]["note"] == "also mine"
        assert infos.copy()["agent_4"]["note"] == "also mine"
        assert "note" not in values[2]


def test_hyperparameters_are_copies_all_the_way_down():
    """Editing anything :func:`hyperparameters` returns (a list, a nested value) or an override passed in never
    changes ``DEFAULTS``, nor a later call."""
    from minlqg_env.training.defaults import ALGOS, DEFAULTS, hyperparameters

    before = copy.deepcopy(DEFAULTS)
    for algo in ALGOS:
        hp = hyperparameters(algo)
        for value in hp.values():
            if isinstance(value, list):
                value.append(7)
            elif isinstance(value, dict):
                value["edited"] = True
        hp["learning_rate"] = -1.0
        arch = [3, 3]
        hp2 = hyperparameters(algo, {"net_arch": arch})
        arch.append(9)
        assert hp2["net_arch"] == [3, 3]
    assert DEFAULTS == before
    assert all(hyperparameters(a) == before[a] for a in ALGOS)


# ---------------------------------------------------------------- 3. every argument reaches its own field
def test_each_observation_scale_reaches_its_own_field():
    """``make_venv``: ``state_scale`` alone sets the own-state scale, ``mean_scale`` alone the mean's; the other
    keeps the game's default (:meth:`ObservationScaling.from_params`)."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.training.models import make_venv
    from minlqg_env.wrappers import ObservationScaling

    params = two_types()
    default = ObservationScaling.from_params(params)
    hp = {"shaping": False, "gamma": 1.0}
    for state_scale, mean_scale in [(None, 7.0), (3.0, None), (3.0, 7.0)]:
        config = SimpleNamespace(
            game=params, n_agents=4, n_steps=5, copies=1, seed=0, action_bound=100.0,
            state_scale=state_scale, mean_scale=mean_scale,
        )  # fmt: skip
        scaling = make_venv(config, hp).venv.obs_scaling
        assert scaling.state_scale == (default.state_scale if state_scale is None else state_scale)
        assert scaling.mean_scale == (default.mean_scale if mean_scale is None else mean_scale)


def test_solve_game_passes_its_keywords_to_the_search(monkeypatch):
    """``solve_game(params, **find_kwargs)`` hands every keyword to ``find_equilibria`` (a recording stub)."""
    from minlqg_env.suite import catalog

    calls = {}
    eq = SimpleNamespace(cdm=np.array([[1.0, 0.0]]), residual=0.0)

    def find(params, **kwargs):
        calls.update(kwargs)
        return [eq]

    monkeypatch.setattr(mfg, "find_equilibria", find)
    monkeypatch.setattr(mfg, "solve_equilibrium", lambda params, **kw: eq)
    monkeypatch.setattr(catalog, "mean_field_cost", lambda params, cdm: 1.0)
    catalog.solve_game(MinLQGParams.paper(), n_starts=3, seed=5, n_random=0)
    assert calls == {"method": catalog.METHOD, "tol": catalog.SOLVE_TOL, "n_starts": 3, "seed": 5, "n_random": 0}


# ---------------------------------------------------------------- 4. each type keeps its own parameters
def test_overrides_and_exploration_keep_each_types_parameters():
    """An override of a k = 2 game changes that field of every type and nothing else of either; the exploration
    scale uses the weakest type's gain ``min_s ||B_s||`` and SAC's entropy target all m coordinates (by hand)."""
    import dataclasses

    from minlqg_env.training.defaults import entropy_target, exploration_log_std, noise_std
    from minlqg_env.training.games import load_game

    base = two_types()
    game = load_game(overrides={"Q": 10.0, "horizon": 2.5}, base=base)
    assert game.types == tuple(dataclasses.replace(t, Q=10.0) for t in base.types)
    assert game.horizon == 2.5 and game.fractions == base.fractions

    # destinations (-3, 0.5, 3.5), initial mean 0.4: half-diameter 3.25; gains 0.5 and 1.0; T = 1.5
    assert exploration_log_std(base, 100.0, 3.0) == pytest.approx(math.log(3.0 * 3.25 / (1.5 * 0.5 * 100.0)))
    p = planar()  # m = 2
    sigma = noise_std(p, 100.0, 0.35)
    assert entropy_target(p, 100.0, 0.35) == pytest.approx(2 * (math.log(sigma) + 0.5 * math.log(2 * math.pi * math.e)))


# ---------------------------------------------------------------- 5. counts, offsets and schedules by hand
def test_an_absent_period_is_the_default_and_zero_is_none():
    """``curve_freq(None, ...)`` is ``ceil(timesteps / 10)`` (at least an update); only 0 means no curve."""
    from minlqg_env.benchmark.marl import curve_freq

    assert curve_freq(None, 1000, 7) == 100
    assert curve_freq(None, 1001, 7) == 101
    assert curve_freq(None, 1000, 300) == 300
    assert curve_freq(0, 1000, 7) == 0
    assert curve_freq(50, 1000, 7) == 50


def test_a_resumed_sweep_numbers_after_the_skipped_and_returns_every_trial(monkeypatch):
    """Two of four trials complete: the two run are numbered [3/4] and [4/4], and the result list holds all
    four, in the order of the trials (stubs for the trials, the worker pool and the result files)."""
    from minlqg_env.benchmark import sweep

    trials = [SimpleNamespace(name=n, result_path=lambda out, n=n: out / n) for n in "abcd"]
    monkeypatch.setattr(sweep, "is_complete", lambda t, out: t.name in "ab")
    monkeypatch.setattr(sweep, "read_result", lambda path: {"path": path.name})

    def run_local(todo, out, workers, done):
        for t in todo:
            done({"row": {"trial": t.name, "status": "failed", "wall_seconds": 1.0, "error": "stub"}})

    monkeypatch.setattr(sweep, "_run_local", run_local)
    stream = io.StringIO()
    results = sweep.run_sweep(trials, "unused-out", progress=False, stream=stream)
    assert results == [{"path": n} for n in "abcd"]
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("2 of 4 trial(s) already complete")
    assert [line.split(" ", 1)[0] for line in lines[1:]] == ["[3/4]", "[4/4]"]


@pytest.mark.parametrize("command", ["train", "benchmark", "learning", "evaluate", "figures"])
def test_every_option_that_documents_zero_takes_zero(command):
    """An option whose help gives 0 a meaning (``0 = no curve``, ``Default 0: no budget``) parses ``0`` as 0."""
    import importlib
    import re

    parser = importlib.import_module(f"minlqg_env.commands.{command}").build_parser()
    documented = [
        a for a in parser._actions if a.option_strings and re.search(r"\b0 = |\b0: |[Dd]efault 0\b", a.help or "")
    ]
    if command == "train":
        assert {a.dest for a in documented} >= {"eval_freq", "max_train_minutes"}
    for action in documented:
        assert getattr(parser.parse_args([action.option_strings[-1], "0"]), action.dest) == 0


def test_the_time_budget_plans_from_the_steps_already_done():
    """``training_callback`` with a fake clock: 500 agent-steps in half of a 10 s budget, after 4000 done before
    this training started, project 4000 + 500 x 2 = 5000 (by hand), not 1000."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.training.models import PlannedLinearSchedule, training_callback

    now = [0.0]
    schedule = PlannedLinearSchedule(1.0, 0.0, planned=10_000)
    cb = training_callback(schedule, 10.0, clock=lambda: now[0])
    cb.num_timesteps = 4000
    cb._on_training_start()
    now[0], cb.num_timesteps = 5.0, 4500
    assert cb._on_step() is True
    assert schedule.planned == 5000 and cb.triggered


def test_the_distillation_trains_on_every_minibatch_of_each_epoch(monkeypatch):
    """21 samples in minibatches of 4: ``ceil(21 / 4) = 6`` optimiser steps per epoch (the last minibatch has one
    sample), counted on Adam itself."""
    torch = pytest.importorskip("torch")
    from minlqg_env.learning.distill import distill
    from minlqg_env.policies import ZeroControl

    steps = []
    original = torch.optim.Adam.step

    def counting_step(self, *args, **kwargs):
        steps.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", counting_step)
    params = MinLQGParams.paper()
    distill(ZeroControl(params), params, n_agents=7, n_steps=3, episodes=1, net_arch=(4,), epochs=2, batch_size=4)
    assert len(steps) == 2 * math.ceil(21 / 4)


def test_a_documented_range_includes_its_end():
    """``minlqg-figures``' Fig. 4 couplings are 0 to ``--q-max`` by ``--q-step``, both ends included."""
    from minlqg_env.commands.figures import _couplings

    assert _couplings(SimpleNamespace(qs=None, q_max=2.0, q_step=0.5)) == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert _couplings(SimpleNamespace(qs=None, q_max=0.3, q_step=0.1)) == [0.0, 0.1, 0.2, 0.3]
    assert _couplings(SimpleNamespace(qs=None, q_max=0.0, q_step=1.0)) == [0.0]


# ---------------------------------------------------------------- 6. aggregates by their strata and axes
def test_cost_by_type_is_per_type_and_the_realised_mix_recombines_it():
    """``cost_by_type`` has one entry per type; weighted by the realised type mix (7 and 3 of 10 agents) it gives
    back ``cost_mean`` exactly, with 3 episodes (so a wrong axis cannot hide in the shapes)."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import ZeroControl

    params = two_types()
    eq = mfg.solve_equilibrium(params)
    r = evaluate(ZeroControl(params), params, n_agents=10, n_steps=10, episodes=3, seed=4, equilibrium=eq)
    assert r.cost_by_type.shape == (2,)
    share = params.type_counts(10) / 10
    assert float(share @ r.cost_by_type) == pytest.approx(r.cost_mean, rel=1e-12)


def test_a_game_is_certified_only_when_every_residual_is(monkeypatch):
    """``random_game_info(...).certified``: every stored equilibrium within the tolerance, not only the reference
    (a stub solver returns two records, the other one above the tolerance)."""
    from minlqg_env.suite import random_games
    from minlqg_env.suite.catalog import SOLVE_TOL, EquilibriumRecord

    def records(residual):
        good = EquilibriumRecord(cdm=((1.0, 0.0),), cost=1.0, residual=0.0)
        other = EquilibriumRecord(cdm=((0.0, 1.0),), cost=2.0, residual=residual)
        return lambda params: ((good, other), 0)

    monkeypatch.setattr(random_games, "solve_game", records(10 * SOLVE_TOL))
    assert random_games.random_game_info(3).certified is False
    monkeypatch.setattr(random_games, "solve_game", records(0.5 * SOLVE_TOL))
    assert random_games.random_game_info(3).certified is True


# ---------------------------------------------------------------- 7. numeric oracles
def _bisection_projection(v: np.ndarray) -> np.ndarray:
    """The Euclidean projection of ``v`` onto the simplex: ``max(v - theta, 0)`` with ``sum = 1``, theta by
    bisection (no sorting)."""
    lo, hi = float(v.min()) - 1.0, float(v.max())
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.maximum(v - mid, 0.0).sum() > 1.0:
            lo = mid
        else:
            hi = mid
    return np.maximum(v - 0.5 * (lo + hi), 0.0)


def test_the_simplex_projection_of_every_row_against_bisection():
    """``_project`` (the root finder's completion onto the simplices) row by row against bisection, on k = 3 rows
    whose supports differ."""
    from minlqg_env.mfg.equilibrium import _full, _project

    rng = np.random.default_rng(6)
    for _ in range(20):
        lam = rng.uniform(-1.0, 2.0, size=(3, 4))
        expected = np.array([_bisection_projection(row) for row in lam])
        np.testing.assert_allclose(_project(lam), expected, atol=1e-9)
        x = rng.uniform(-0.5, 1.0, size=(3, 3))
        head = x.reshape(3, 3)
        full = np.hstack([head, 1.0 - head.sum(axis=1, keepdims=True)])
        np.testing.assert_allclose(_full(x.ravel(), 3, 4), [_bisection_projection(r) for r in full], atol=1e-9)


def test_every_start_of_the_root_finder_lies_on_the_simplices(monkeypatch):
    """``find_equilibria`` (k = 2, l = 3, Gibbs): every start handed to the root finder, the listed ones and the
    Sobol design, is a (k, l) matrix of non-negative rows summing to one (a stub root finder records them)."""
    from minlqg_env.mfg import equilibrium

    starts = []

    def recording_hybr(F_of, lam0, tol, known, radius):
        starts.append(np.array(lam0))
        return None

    monkeypatch.setattr(equilibrium, "_hybr", recording_hybr)
    with pytest.raises(mfg.ConvergenceError):
        mfg.find_equilibria(two_types(), method="gibbs", n_starts=16, n_random=2)
    assert len(starts) == 1 + 3 + 2 + 16
    for lam in starts:
        assert lam.shape == (2, 3)
        assert np.all(lam >= 0.0)
        np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)


def test_the_fokker_planck_mean_follows_its_documented_time_steps():
    """One destination (a drift affine in x, ``mu = a(t) x + c(t)``): the mean of the Fokker-Planck solution obeys
    the implicit Euler recursion with the drift frozen at each step's midpoint, ``m' = (m + dt c) / (1 - dt a)``
    (by hand, ``a`` and ``c`` read off ``u*`` at x = 0 and 1), to the scheme's O(h^2); the left point is 0.07 off."""
    from minlqg_env.mfg.fokker_planck import solve_fokker_planck
    from minlqg_env.params import AgentType

    agent = AgentType(A=0.3, B=1.0, sigma=0.8, Q=1.0, R=1.0, M=30.0)
    params = MinLQGParams(types=(agent,), destinations=[2.0], horizon=1.0, initial_mean=-1.0, initial_cov=2.25)
    br = mfg.best_response(params, mfg.mean_path(params, np.ones((1, 1))), 0)
    n_steps, dt = 20, 1.0 / 20
    fp = solve_fokker_planck(br, n_steps=n_steps)
    centres = 0.5 * (fp.edges[1:] + fp.edges[:-1])
    m = -1.0
    for k in range(n_steps):
        t = (k + 0.5) * dt
        u0, u1 = (float(br.control(t, np.array([[x]]))[0, 0]) for x in (0.0, 1.0))
        m = (m + dt * u0) / (1.0 - dt * (0.3 + u1 - u0))
    assert float(centres @ fp.masses[-1]) == pytest.approx(m, abs=3e-3)
