"""Seed flow: every public callable that takes a seed (``seed``, ``rng``, ``eval_seed``...) is reproducible from it.

For each callable of :data:`RUNNERS` (a small run of it, returning what it produced):

* the same seed gives the same output, bit for bit, whatever the global random state: the run is repeated with
  numpy's legacy global generator, Python's ``random`` and torch's default generator set to another state, so a
  generator drawn from the global state (or from fresh entropy) instead of from the seed fails;
* a different seed gives a different output (a seed that is ignored, a recorded seed that is not the one used,
  a generator built from a constant);
* the global random states are the same after the call as before it (the call neither reads nor moves them).

The environments' runners reset twice, first with a fixed seed and then with the seed under test, so a
``reset(seed=s)`` that is ignored after a first reset shows as "different seeds gave the same output", and they
play two episodes after it, which must differ (a seed reused at every reset).

Completeness: :func:`test_every_public_callable_with_a_seed_has_a_runner` finds, by parsing the package's
source (no imports), every public function and method with such a parameter; each must be in :data:`RUNNERS`
or in :data:`EXEMPT` with the reason.
"""

from __future__ import annotations

import ast
import random
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from games import planar, three_destinations, two_types
from helpers import public_modules, same

from minlqg_env.params import MinLQGParams

SEED_PARAMETERS = {"seed", "rng", "evaluation_seed", "eval_seed", "np_random", "generator"}
PACKAGE = Path(__file__).resolve().parents[1] / "minlqg_env"
TWO = two_types()
PAPER = MinLQGParams.paper()


def _zero_path(t):
    return np.zeros(1)


def _actions(n: int, m: int, steps: int) -> np.ndarray:
    """Fixed actions (not random: only the environment's seed may move the output)."""
    return np.linspace(-1.0, 1.0, steps * n * m).reshape(steps, n, m)


# ------------------------------------------------------------------------------------------ the runners
def _env_reset_arrays(seed):
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(TWO, n_agents=4, n_steps=3)
    env.reset_arrays(seed=123)
    env.step_arrays(_actions(4, 1, 1)[0])
    out = [env.reset_arrays(seed=seed)]
    for episode in range(2):
        if episode:
            out.append(env.reset_arrays())
        for u in _actions(4, 1, 3):
            obs, rew, _, info = env.step_arrays(u)
            out += [obs, rew, info["cost"]]
    return out


def _env_reset(seed):
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(TWO, n_agents=3, n_steps=2)
    env.reset(seed=7)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for u in _actions(3, 1, 2):
        out.append(env.step({a: u[i] for i, a in enumerate(env.possible_agents)})[:2])
    out.append(env.reset()[0])
    return out


def _normalized_env_reset(seed):
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.wrappers import normalize

    env = normalize(MinLQGEnv(TWO, n_agents=3, n_steps=2))
    env.reset(seed=7)
    first = env.reset(seed=seed)[0]
    return [first, env.reset()[0]]


def _br_env(seed):
    from minlqg_env.best_response_env import BestResponseEnv
    from minlqg_env.policies import make_baseline

    env = BestResponseEnv(TWO, make_baseline("random", TWO), n_agents=4, n_steps=3, type_index=1)
    env.reset(seed=5)
    out = [env.reset(seed=seed)[0]]
    for episode in range(2):
        if episode:
            out.append(env.reset()[0])
        for u in np.linspace(-1, 1, 3):
            obs, r, *_ = env.step(np.array([u]))
            out += [obs, r]
    return out


def _vec_rollout(env, steps: int = 4) -> list:
    """An SB3 vector env's reset and ``steps`` steps of fixed actions (past an automatic reset)."""
    out = [env.reset()]
    for u in _actions(env.num_envs, 1, steps):
        env.step_async(u)
        out.append(env.step_wait()[:2])
    return out


def _reseeded(env, seed) -> list:
    """The first observations after ``env.seed(seed)``, once the env has run a first episode on another seed."""
    env.reset()
    env.seed(seed)
    return [env.reset()]


def _vec_env(seed):
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    return _vec_rollout(MinLQGVecEnv(TWO, n_agents=3, n_steps=2, copies=2, seed=seed))


def _vec_env_seed(seed):
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    return _reseeded(MinLQGVecEnv(TWO, n_agents=3, n_steps=2, copies=2, seed=1), seed)


def _br_vec_env(seed):
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    return _vec_rollout(BestResponseVecEnv(TWO, _zero_path, copies=3, n_steps=2, type_index=1, seed=seed))


def _br_vec_env_seed(seed):
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    return _reseeded(BestResponseVecEnv(TWO, _zero_path, copies=3, n_steps=2, seed=1), seed)


def _torchrl_env(seed):
    pytest.importorskip("torchrl")
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    env = MinLQGTorchEnv(TWO, n_agents=3, n_steps=2, num_envs=2, seed=seed)
    td = env.reset()
    out = [td["agents", "observation"].numpy().copy()]
    for u in _actions(6, 1, 2):
        td["agents", "action"] = __import__("torch").as_tensor(
            u.reshape(2, 3, 1), dtype=td["agents", "observation"].dtype
        )
        td = env.step(td)["next"]
        out.append(td["agents", "reward"].numpy().copy())
    return out


def _population_seeds(seed):
    from minlqg_env.integrations.torchrl.env import population_seeds

    return population_seeds(seed, 3)


def _sample_initial(seed):
    from minlqg_env.dynamics import PopulationDynamics

    dyn = PopulationDynamics(planar(), 5, 2)
    return dyn.sample_initial(np.random.default_rng(seed))


def _mean_field_agents(seed):
    from minlqg_env.mean_field import MeanFieldAgents

    agents = MeanFieldAgents(TWO, np.zeros((3, 1)), 1, 4, 2, 100.0)
    rng = np.random.default_rng(seed)
    out = [agents.reset(rng)]
    for u in _actions(4, 1, 2):
        out.append(agents.step(u, rng)[:2])
    return out


def _evaluate(seed):
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import make_baseline

    r = evaluate(make_baseline("random", PAPER), PAPER, n_agents=4, n_steps=3, episodes=2, seed=seed)
    return [r.episode_costs, r.terminal_states, r.mean_path, r.exploitability, r.seed]


def _finite_n_study(seed):
    from minlqg_env.evaluation import finite_n_study
    from minlqg_env.policies import make_baseline

    study = finite_n_study(
        make_baseline("zero", PAPER), PAPER, (2, 3), n_steps=3, agents_per_size=6, min_episodes=2, seed=seed
    )
    return study.to_dict()


def _expected_value(seed):
    from minlqg_env.evaluation import expected_value
    from minlqg_env.mfg import best_response

    game = planar()
    path = np.zeros((game.n,))
    return expected_value([best_response(game, lambda t: path, qmc_points=16)], game, seed=seed)


def _mean_field_costs(seed):
    from minlqg_env.learning.oracles import mean_field_costs
    from minlqg_env.policies import make_baseline

    return mean_field_costs(make_baseline("zero", TWO), TWO, _zero_path, type_index=1, copies=4, n_steps=3, seed=seed)


def _oracle_gap(seed):
    from minlqg_env.learning import oracle_gap
    from minlqg_env.policies import make_baseline

    return oracle_gap(make_baseline("zero", TWO), TWO, _zero_path, copies=4, n_steps=3, seed=seed)


def _fictitious_play(seed):
    from minlqg_env.learning import fictitious_play

    result = fictitious_play(
        PAPER, "exact", 2, progress=False, n_agents=6, n_steps=3, episodes=1, gap_copies=4, seed=seed
    )
    return [{k: v for k, v in row.items() if "seconds" not in k} for row in result.history]


def _random_policy(seed):
    from minlqg_env.policies.simple import RandomPolicy

    policy = RandomPolicy(TWO, seed=seed)
    obs = np.zeros((4, 3 + TWO.k), dtype=np.float32)
    return [policy.predict(obs)[0], policy.predict(obs)[0]]


def _bootstrap(seed):
    from minlqg_env.benchmark.stats import stratified_bootstrap_ci

    return stratified_bootstrap_ci([[1.0, 2.0, 4.0, 8.0], [0.5, 3.0, 3.5]], n_resamples=50, seed=seed)


def _results() -> list[dict]:
    from minlqg_env.benchmark.outputs import RESULT_COLUMNS

    out = []
    for s, expl in enumerate([5.0, 1.0, 3.0, 9.0, 2.0]):
        row = {c: "" for c in RESULT_COLUMNS}
        row.update(trial=f"ppo-paper-seed{s}", algorithm="ppo", game="paper", seed=s, status="ok", timesteps=400)
        row.update(wall_seconds=1.0, exploitability_pct=expl, cdm_error=0.01, mean_path_error=0.1, cost_gap_pct=expl)
        curve = [{"timesteps": t, "exploitability_pct": expl * (1 + s) / t} for t in (100, 400)]
        out.append({"row": row, "baselines": {}, "curve": curve})
    return out


def _leaderboard(seed):
    from minlqg_env.benchmark.outputs import leaderboard

    return leaderboard(_results(), "ppo", seed=seed)


def _curve_bands(seed):
    from minlqg_env.benchmark.outputs import curve_bands

    return curve_bands(_results(), seed=seed)


def _trial(seed):
    from pathlib import Path

    from minlqg_env.benchmark.trials import Trial

    return Trial("ppo", "paper", seed).argv(Path("out"))


def _command_trial(seed):
    from pathlib import Path

    from minlqg_env.commands.benchmark import trial

    return trial("fp-exact", "paper", seed, fp_iterations=2).argv(Path("out"))


def _qmc_game() -> MinLQGParams:
    """n = 2, l = 4: the Voronoi cells' probabilities (and the Gibbs rows through them) are seeded QMC estimates."""
    from minlqg_env.suite.random_games import random_game

    return random_game(1, n=2, destinations=4)


def _planar_path(t):
    return np.array([0.1, -0.1])


def _best_response(seed):
    from minlqg_env.mfg import best_response

    br = best_response(_qmc_game(), _planar_path, qmc_points=16, seed=seed)
    return br.choice_probabilities(0.0, np.array([[0.3, -0.2], [1.0, 0.5]]))


def _voronoi(seed):
    from minlqg_env.mfg.voronoi import VoronoiCells

    game = _qmc_game()
    cells = VoronoiCells(game.destinations, game.types[0].M, qmc_points=16, seed=seed)
    base = np.array([[[0.3, -0.2], [1.0, 0.5]]])
    return cells.log_probabilities(base, np.zeros((1, game.l, 2)), np.eye(2)[None])


def _simulate_particles(seed):
    from minlqg_env.mfg import best_response
    from minlqg_env.mfg.particles import simulate_particles

    br = best_response(three_destinations(), _zero_path)
    sol = simulate_particles(br, n_particles=50, n_steps=5, seed=seed, progress=False)
    return [np.asarray(v) for v in vars(sol).values() if isinstance(v, np.ndarray)]


def _gibbs_row(seed):
    from minlqg_env.mfg import best_response
    from minlqg_env.mfg.gibbs import gibbs_row

    return gibbs_row(best_response(_qmc_game(), _planar_path, qmc_points=16, seed=seed), seed=seed, tol=1e-3)


def _choice_map(seed):
    from minlqg_env.mfg.equilibrium import choice_map

    return choice_map(three_destinations(), np.full((1, 3), 1 / 3), "particles", n_particles=200, n_steps=5, seed=seed)


def _random_game(seed):
    from minlqg_env.suite.random_games import random_game

    return random_game(seed, n=2, destinations=3, types=2).to_dict()


def _random_game_name(seed):
    from minlqg_env.suite.random_games import random_game_name

    return random_game_name(seed)


def _random_game_info(seed):
    from minlqg_env.suite.random_games import random_game_info

    return repr(random_game_info(seed))


def _population_samples(seed):
    from minlqg_env.learning.distill import population_samples
    from minlqg_env.policies import make_baseline

    return population_samples(make_baseline("random", TWO), TWO, n_agents=4, n_steps=2, episodes=2, seed=seed)


def _assert_not_worse(seed):
    from minlqg_env.policies import make_baseline
    from minlqg_env.testing import assert_not_worse

    policy = make_baseline("zero", PAPER)
    report = assert_not_worse(policy, policy, PAPER, n_agents=4, n_steps=3, episodes=2, seed=seed)
    return [report.episode_costs, report.seed]


#: ``{"module:qualname": (runner, different seeds must differ)}``
RUNNERS: dict[str, tuple[Callable[[int], Any], bool]] = {
    "minlqg_env.env:MinLQGEnv.reset_arrays": (_env_reset_arrays, True),
    "minlqg_env.env:MinLQGEnv.reset": (_env_reset, True),
    "minlqg_env.wrappers:NormalizedParallelEnv.reset": (_normalized_env_reset, True),
    "minlqg_env.best_response_env:BestResponseEnv.reset": (_br_env, True),
    "minlqg_env.integrations.sb3.env:MinLQGVecEnv.__init__": (_vec_env, True),
    "minlqg_env.integrations.sb3.env:MinLQGVecEnv.seed": (_vec_env_seed, True),
    "minlqg_env.integrations.sb3.best_response:BestResponseVecEnv.__init__": (_br_vec_env, True),
    "minlqg_env.integrations.sb3.best_response:BestResponseVecEnv.seed": (_br_vec_env_seed, True),
    "minlqg_env.integrations.torchrl.env:MinLQGTorchEnv.__init__": (_torchrl_env, True),
    "minlqg_env.integrations.torchrl.env:population_seeds": (_population_seeds, True),
    "minlqg_env.dynamics:PopulationDynamics.sample_initial": (_sample_initial, True),
    "minlqg_env.mean_field:MeanFieldAgents.reset": (_mean_field_agents, True),
    "minlqg_env.mean_field:MeanFieldAgents.step": (_mean_field_agents, True),
    "minlqg_env.evaluation:evaluate": (_evaluate, True),
    "minlqg_env.evaluation:finite_n_study": (_finite_n_study, True),
    "minlqg_env.evaluation:expected_value": (_expected_value, True),
    "minlqg_env.learning.oracles:mean_field_costs": (_mean_field_costs, True),
    "minlqg_env.learning.oracles:oracle_gap": (_oracle_gap, True),
    "minlqg_env.learning.fictitious_play:FictitiousPlay.__init__": (_fictitious_play, True),
    "minlqg_env.policies.simple:RandomPolicy.__init__": (_random_policy, True),
    "minlqg_env.benchmark.stats:stratified_bootstrap_ci": (_bootstrap, True),
    "minlqg_env.benchmark.outputs:leaderboard": (_leaderboard, True),
    "minlqg_env.benchmark.outputs:curve_bands": (_curve_bands, True),
    "minlqg_env.benchmark.trials:Trial.__init__": (_trial, True),
    "minlqg_env.commands.benchmark:trial": (_command_trial, True),
    "minlqg_env.mfg.best_response:best_response": (_best_response, True),
    "minlqg_env.mfg.best_response:BestResponse.__init__": (_best_response, True),
    "minlqg_env.mfg.voronoi:VoronoiCells.__init__": (_voronoi, True),
    "minlqg_env.mfg.particles:simulate_particles": (_simulate_particles, True),
    "minlqg_env.mfg.gibbs:gibbs_row": (_gibbs_row, True),
    "minlqg_env.mfg.equilibrium:choice_map": (_choice_map, True),
    "minlqg_env.suite.random_games:random_game": (_random_game, True),
    "minlqg_env.suite.random_games:random_game_name": (_random_game_name, True),
    "minlqg_env.suite.random_games:random_game_info": (_random_game_info, True),
    "minlqg_env.learning.distill:population_samples": (_population_samples, True),
    "minlqg_env.testing:assert_not_worse": (_assert_not_worse, True),
}

EXEMPT = {
    **{
        f"minlqg_env.integrations.rllib.{name}": "RLlib (tests/test_rllib.py; not installed in the dev environment)"
        for name in ("config:ppo_config", "env:MinLQGMultiAgentEnv.reset", "policy:RLlibPolicy.__init__")
        + ("policy:RLlibPolicy.load",)
    },
    "minlqg_env.mfg.equilibrium:find_equilibria": "its seed picks random starting CDMs; every start converges to the "
    "same equilibria (tests/test_mfg_equilibrium.py), so different seeds need not differ",
    "minlqg_env.testing:assert_near_equilibrium": "scores through evaluate (a runner here) on its seed; its "
    "re-runs at twice the episodes keep the seed (tests/test_testing.py)",
    "minlqg_env.learning.rl:RLOracle.__init__": "an SB3 training per call; its seeds are tests/test_kills.py's "
    "(each call's model seed and first states against a BestResponseVecEnv seeded seed + c)",
    "minlqg_env.learning.distill:distill": "a torch training; its samples are population_samples' (a runner here)",
    "minlqg_env.training.config:TrainConfig.__init__": "records seed and eval_seed; an SB3 training uses them "
    "(tests/test_train.py -k seed)",
    "minlqg_env.evaluation:EvaluationReport.__init__": "a record of the seed evaluate used (evaluate's runner "
    "returns it)",
    "minlqg_env.benchmark.outputs:write_curves_png": "a figure of curve_bands (a runner here)",
    "minlqg_env.plots.paper:plot_distribution": "a figure",
    "minlqg_env.integrations.sb3.env:SeedableVecEnv.seed": "SuperSuit's vector env (tests/test_sb3.py)",
    "minlqg_env.integrations.sb3.callbacks:ExploitabilityCallback.__init__": "scores through evaluate during an "
    "SB3 training (tests/test_callbacks.py)",
    "minlqg_env.integrations.benchmarl.callbacks:EvaluationMetrics.__init__": "BenchMARL (tests/test_benchmarl.py)",
    "minlqg_env.integrations.benchmarl.callbacks:ExploitabilityCurve.__init__": "BenchMARL (tests/test_benchmarl.py)",
    "minlqg_env.integrations.benchmarl.task:MinLQGClass.get_env_fun": "BenchMARL (tests/test_benchmarl.py)",
}


# ------------------------------------------------------------------------------------------ discovery
def _public_callables_with_a_seed() -> set[str]:
    """``module:qualname`` of every public function and method (``__init__`` included) with a seed parameter,
    read from the source with ``ast`` (nothing is imported)."""
    found = set()
    for module, tree in public_modules(PACKAGE):
        for node in tree.body:
            items = [(node.name, node)] if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else []
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                items += [
                    (f"{node.name}.{f.name}", f)
                    for f in node.body
                    if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                    and (not f.name.startswith("_") or f.name == "__init__")
                ]
                fields = [
                    s.target.id for s in node.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)
                ]
                if SEED_PARAMETERS & set(fields) and not any(name == f"{node.name}.__init__" for name, _ in items):
                    found.add(f"{module}:{node.name}.__init__")  # a dataclass field
            for name, fn in items:
                if name.split(".")[0].startswith("_"):
                    continue
                args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
                if SEED_PARAMETERS & {a.arg for a in args}:
                    found.add(f"{module}:{name}")
    return found


def test_every_public_callable_with_a_seed_has_a_runner():
    found = _public_callables_with_a_seed()
    assert len(found) > 30, sorted(found)
    missing = found - set(RUNNERS) - set(EXEMPT)
    assert not missing, (
        f"public callables with a seed and no runner in RUNNERS (or reason in EXEMPT): {sorted(missing)}"
    )
    stale = (set(RUNNERS) | set(EXEMPT)) - found
    assert not stale, f"RUNNERS/EXEMPT name callables that no longer take a seed: {sorted(stale)}"


# ------------------------------------------------------------------------------------------ the checks
def _torch():
    try:
        import torch
    except ImportError:  # pragma: no cover - the dev install has torch
        return None
    return torch


def _set_global_state(k: int) -> None:
    np.random.seed(1000 + k)  # noqa: NPY002 - the legacy global state is what must stay untouched
    random.seed(1000 + k)
    torch = _torch()
    if torch is not None:
        torch.manual_seed(1000 + k)


def _global_state() -> list:
    torch = _torch()
    np_state = np.random.get_state()  # noqa: NPY002
    state = [np_state[1].copy(), np_state[2:], random.getstate()]
    if torch is not None:
        state.append(torch.get_rng_state().numpy().copy())
    return state


@pytest.mark.parametrize("name", sorted(RUNNERS))
def test_a_seed_reproduces_different_seeds_differ_and_the_global_state_is_untouched(name):
    runner, differs = RUNNERS[name]
    outputs = []
    for k, seed in enumerate((0, 0, 2**31 + 5)):  # seed 0 (a falsy seed), again, and one beyond 32 bits
        _set_global_state(k)
        before = _global_state()
        outputs.append(runner(seed))
        if k:  # the first call may import a module (SB3 draws from torch's generator when imported)
            assert same(before, _global_state()), f"{name} read or moved a global random state"
    assert same(outputs[0], outputs[1]), f"{name}: the same seed under another global random state gave another output"
    if differs:
        assert not same(outputs[0], outputs[2]), f"{name}: seeds 0 and {2**31 + 5} gave the same output"


# ------------------------------------------------------------------------------------------ no seed reused
def _episodes_of_env():
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(TWO, n_agents=4, n_steps=2)
    return [env.reset_arrays(seed=3), env.reset_arrays(), env.reset_arrays()]


def _episodes_of_br_env():
    from minlqg_env.best_response_env import BestResponseEnv
    from minlqg_env.policies import make_baseline

    env = BestResponseEnv(TWO, make_baseline("zero", TWO), n_agents=4, n_steps=2)
    return [env.reset(seed=3)[0], env.reset()[0], env.reset()[0]]


def _copies_of_vec_env():
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    obs = MinLQGVecEnv(TWO, n_agents=3, n_steps=2, copies=3, seed=3).reset()
    return [obs[3 * c : 3 * c + 3, 0] for c in range(3)]  # each population's own states


def _copies_of_br_vec_env():
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    obs = BestResponseVecEnv(TWO, _zero_path, copies=3, n_steps=2, seed=3).reset()
    return [obs[c, 0] for c in range(3)]


def _populations_of_torchrl_env():
    pytest.importorskip("torchrl")
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    td = MinLQGTorchEnv(TWO, n_agents=3, n_steps=2, num_envs=3, seed=3).reset()
    return list(td["agents", "observation"][..., 0].numpy())


def _episodes_of_evaluate():
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import make_baseline

    return list(evaluate(make_baseline("zero", PAPER), PAPER, n_agents=3, n_steps=2, episodes=3, seed=3).episode_costs)


def _copies_of_mean_field_costs():
    from minlqg_env.learning.oracles import mean_field_costs
    from minlqg_env.policies import make_baseline

    costs = mean_field_costs(make_baseline("zero", TWO), TWO, _zero_path, copies=3, n_steps=2, seed=3)
    return list(np.asarray(costs).reshape(3, -1))


def _populations_of_population_seeds():
    from minlqg_env.integrations.torchrl.env import population_seeds

    return population_seeds(3, 4)


#: ``{what: a call returning parts that one seed must make pairwise different}`` (episodes, copies, populations)
DISTINCT = {
    "MinLQGEnv: the episodes after one seeded reset": _episodes_of_env,
    "BestResponseEnv: the episodes after one seeded reset": _episodes_of_br_env,
    "MinLQGVecEnv: its populations": _copies_of_vec_env,
    "BestResponseVecEnv: its learners": _copies_of_br_vec_env,
    "MinLQGTorchEnv: its populations": _populations_of_torchrl_env,
    "population_seeds": _populations_of_population_seeds,
    "evaluate: its episodes": _episodes_of_evaluate,
    "mean_field_costs: its copies": _copies_of_mean_field_costs,
}


@pytest.mark.parametrize("name", sorted(DISTINCT))
def test_one_seed_never_repeats_an_episode_a_copy_or_a_population(name):
    parts = DISTINCT[name]()
    assert len(parts) >= 2
    repeats = [(i, j) for i in range(len(parts)) for j in range(i) if same(parts[i], parts[j])]
    assert not repeats, f"{name}: parts {repeats} are the same (a seed reused)"
