"""Argument flow: every option of a public numeric entry point reaches what uses it.

The planted-bug audits (docs/testing.md, rounds 1-6) keep finding "an argument not passed on": a wrapper's
keyword dropped (``solve_game``'s keywords), a value copied into the wrong field, a ``0`` / ``False`` taken as
missing. This is tests/test_seed_flow.py's check for every other option (its seeds stay there).

For each entry of :data:`CASES` (``"module.qualname:parameter"``; a ``**kwargs`` parameter is
``"module.qualname:**kwargs[key]"``, one entry per forwarded key; a ``[...]`` suffix also names a second code
path of one parameter), a small run of the callable is made at the base value and at another valid one (``0``,
``False``, ``None`` or an empty value where valid, to catch a falsy value taken as missing), every other
argument fixed:

* changing that argument alone must change the output (an argument dropped, ignored, or copied into another
  field gives the same output);
* where the callable forwards the argument to a lower-level call, its output at the other value must equal
  the lower level called with that value directly (the ``oracle``: a value that reaches the wrong place, or a
  default that replaces it, differs).

An output is what the call returns (an exception's type when it raises: a budget of ``max_memory=1e3`` must
raise), and for the equilibrium searches also the number of evaluations of F (``choice_map``) they made, so
the options that do not move the equilibrium found (the starts, the tolerance, the iterations) still show.

The runs use the asymmetric games of tests/games.py (two types with unequal fractions, three unequally spaced
destinations, the planar game) or a random game of the suite, so an argument cannot hide behind a symmetry.

Completeness: :func:`test_every_option_is_covered_or_exempt` parses the modules of :data:`MODULES` (``ast``, no
imports) and lists every parameter with a default value or keyword-only (the options; required positional
parameters are the call's inputs), every ``**kwargs`` and every dataclass field with a default, of every
public function and method; each must be in :data:`CASES` or in :data:`EXEMPT` with a one-line reason.
Skipped by rule: ``self``, ``params`` (the game), seed parameters (tests/test_seed_flow.py), ``progress``
(display only) and private parameters. To cover another module, add it to :data:`MODULES` and its options to
:data:`CASES` or :data:`EXEMPT` (the commands of ``minlqg_env/commands`` are not covered here yet).
"""

from __future__ import annotations

import ast
import dataclasses
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest
from games import moving_path, planar, three_destinations, two_types
from helpers import public_modules, same

PACKAGE = Path(__file__).resolve().parents[1] / "minlqg_env"
MODULES = (
    "minlqg_env.evaluation",
    "minlqg_env.learning.fictitious_play",
    "minlqg_env.learning.oracles",
    "minlqg_env.mfg",
    "minlqg_env.suite",
    "minlqg_env.shaping",
    "minlqg_env.training.defaults",
    "minlqg_env.training.config",
    "minlqg_env.best_response_env",
    "minlqg_env.env",
)
"""The modules (and packages) whose options are checked; extend it with their cases."""
SEED_PARAMETERS = {"seed", "rng", "evaluation_seed", "eval_seed", "np_random", "generator"}
SKIPPED = {"self", "cls", "params", "progress", *SEED_PARAMETERS}

TWO = two_types()
THREE = three_destinations()
PLANAR = planar()


def _or_error(fn: Callable[[], Any]) -> Any:
    """``fn()``, or the name of the exception it raised (a budget exceeded is an output too)."""
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - the error is the output compared
        return ("raised", type(exc).__name__)


def _actions(n: int, m: int, steps: int) -> np.ndarray:
    return np.linspace(-2.0, 2.0, steps * n * m).reshape(steps, n, m)


@functools.cache
def _random_game(seed: int = 3, **kw):
    from minlqg_env.suite.random_games import random_game

    return random_game(seed, **kw)


def _stand_in(cdm):
    """An :class:`Equilibrium` of TWO at ``cdm``, not solved (a reference the callers must use as given; solving
    TWO would take seconds, and which CDM it is does not matter here)."""
    from minlqg_env.mfg import Equilibrium

    return Equilibrium(params=TWO, cdm=np.array(cdm), residual=0.0, method="fokker-planck")


@functools.cache
def _two_equilibrium():
    return _stand_in([[0.3, 0.4, 0.3], [0.5, 0.2, 0.3]])


@functools.cache
def _other_equilibrium():
    return _stand_in([[0.2, 0.5, 0.3], [0.6, 0.1, 0.3]])


def _zero_path(t):
    return np.zeros(1)


@functools.cache
def _two_policy(name: str):
    """A baseline of TWO, made once (greedy-lqr solves the equilibrium when made)."""
    from minlqg_env.policies import make_baseline

    if name == "mfg-expert":
        return make_baseline(name, TWO, equilibrium=_two_equilibrium())
    if name in ("greedy-lqr", "lqr-commit"):
        return make_baseline(name, TWO, mean_path=_two_equilibrium().mean_path)
    return make_baseline(name, TWO)


# ------------------------------------------------------------------------------------------ evaluation
def _report_dict(report) -> dict:
    return {k: v for k, v in report.to_dict().items() if k != "timings"}


def _evaluate(**kw):
    from minlqg_env.evaluation import evaluate

    base = {"n_agents": 4, "n_steps": 3, "episodes": 2, "equilibrium": _two_equilibrium(), **kw}
    return _report_dict(evaluate(_two_policy("greedy-lqr"), TWO, **base))


def _evaluate_with_cost(equilibrium_cost):
    from minlqg_env.evaluation import evaluate

    report = evaluate(_two_policy("greedy-lqr"), TWO, n_agents=4, n_steps=3, episodes=2, equilibrium=_two_equilibrium())
    return _report_dict(report.with_equilibrium_cost(equilibrium_cost))


def _expert_cost(**kw):
    from minlqg_env.evaluation import expert_cost

    base = {"n_agents": 4, "n_steps": 3, "episodes": 2, "equilibrium": _two_equilibrium(), **kw}
    return expert_cost(TWO, **base)


def _expert_evaluated(**kw):
    """The lower level of expert_cost: evaluate's cost of the MFG expert on the same settings."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import MFGExpert

    base = {"n_agents": 4, "n_steps": 3, "episodes": 2, "equilibrium": _two_equilibrium(), **kw}
    return evaluate(MFGExpert(TWO, equilibrium=base["equilibrium"]), TWO, **base).cost_mean


@functools.cache
def _two_reports():
    from minlqg_env.evaluation import evaluate

    eq = _two_equilibrium()
    return {
        name: evaluate(_two_policy(name), TWO, n_agents=4, n_steps=3, episodes=2, equilibrium=eq)
        for name in ("mfg-expert", "zero")
    }


def _relative_to(**kw):
    from minlqg_env.evaluation import relative_to

    return {k: _report_dict(v) for k, v in relative_to(_two_reports(), **kw).items()}


def _comparison_table(**kw):
    from minlqg_env.evaluation import comparison_table

    return comparison_table(_two_reports(), **kw)


def _curve_row(**kw):
    from minlqg_env.evaluation import curve_row

    return curve_row(400, _two_reports()["zero"], 2.0, **kw)


def _finite_n_study(**kw):
    from minlqg_env.evaluation import finite_n_study

    base = {
        "n_agents": (2, 3),
        "n_steps": 3,
        "agents_per_size": 6,
        "min_episodes": 2,
        "equilibrium": _two_equilibrium(),
        **kw,
    }
    return finite_n_study(_two_policy("greedy-lqr"), TWO, **base).to_dict()


# ------------------------------------------------------------------------------------------ learning
FPM = "minlqg_env.learning.fictitious_play"
FP_BASE = {"n_agents": 6, "n_steps": 3, "episodes": 1, "gap_copies": 4}


def _history(result) -> list:
    return [{k: v for k, v in row.items() if "seconds" not in k} for row in result.history]


def _greedy_oracle(params, mean_path, previous_policy):
    """A callable oracle that is not a best response (its oracle gap is measured, and not 0)."""
    from minlqg_env.policies import make_baseline

    return make_baseline("lqr-commit", params)


def _fictitious_play(**kw):
    from minlqg_env.learning import fictitious_play

    game = _random_game()
    iterations = kw.pop("iterations", 2)
    oracle = kw.pop("best_response", "exact")
    return _history(fictitious_play(game, oracle, iterations, progress=False, **{**FP_BASE, **kw}))


def _fictitious_play_callback(callback):
    from minlqg_env.learning import fictitious_play

    rows: list = []
    cb = None if callback is None else rows.append
    fictitious_play(_random_game(), "exact", 2, progress=False, callback=cb, **FP_BASE)
    return [{k: v for k, v in row.items() if "seconds" not in k} for row in rows]


def _fictitious_play_class(**kw):
    """FictitiousPlay run by hand for 2 iterations: fictitious_play's lower level."""
    from minlqg_env.learning import FictitiousPlay

    oracle = kw.pop("best_response", "exact")
    algo = FictitiousPlay(_random_game(), oracle, **{**FP_BASE, **kw})
    for _ in range(2):
        algo.iteration()
    return _history(algo.result())


def _greedy(params):
    return _two_policy("greedy-lqr")


def _mean_field_costs(**kw):
    from minlqg_env.learning.oracles import mean_field_costs

    base = {"copies": 4, "n_steps": 3, **kw}
    return mean_field_costs(_greedy(TWO), TWO, moving_path(TWO), **base)


def _oracle_gap(**kw):
    from minlqg_env.learning.oracles import oracle_gap

    base = {"copies": 4, "n_steps": 3, **kw}
    return oracle_gap(_greedy(TWO), TWO, moving_path(TWO), **base)


# ------------------------------------------------------------------------------------------ mfg
def _qmc_game():
    return _random_game(1, n=2, destinations=4)


def _planar_path(t):
    return np.array([0.1, -0.1])


_POINTS = np.array([[0.3, -0.2], [1.0, 0.5], [-1.5, 2.0]])


def _best_response_of(make: Callable, **kw):
    """The value, control and choice probabilities at t = 0.2 of ``make(game, path, **kw)``."""
    game = TWO if "type_index" in kw else _qmc_game()
    path = moving_path(TWO) if game is TWO else _planar_path
    br = make(game, path, **kw)
    x = np.array([[0.3], [-1.0]]) if game is TWO else _POINTS
    return [br.value(0.2, x), br.control(0.2, x), br.choice_probabilities(0.2, x)]


def _best_response(**kw):
    from minlqg_env.mfg import best_response

    return _best_response_of(best_response, **kw)


def _best_response_class(**kw):
    from minlqg_env.mfg.best_response import BestResponse

    return _best_response_of(BestResponse, **kw)


def _voronoi(**kw):
    from minlqg_env.mfg.voronoi import VoronoiCells

    game = _qmc_game()
    cells = VoronoiCells(game.destinations, game.types[0].M, **kw)
    base = np.array([[[0.3, -0.2], [1.0, 0.5]]])
    return cells.log_probabilities(base, np.zeros((1, game.l, 2)), np.eye(2)[None])


UNIFORM3 = np.full((1, 3), 1 / 3)


def _choice_map(**kw):
    from minlqg_env.mfg import choice_map

    return _or_error(lambda: choice_map(THREE, UNIFORM3, **kw))


def _equilibrium_method(name):
    def run(type_index=None):
        eq = _other_equilibrium()
        kw = {} if type_index is None else {"type_index": type_index}
        x = np.array([[0.3], [-1.0]])
        if name == "best_response":
            br = eq.best_response(**kw)
            return [br.value(0.2, x), br.control(0.2, x)]
        return getattr(eq, name)(0.2, x, **kw)

    return run


def _equilibria(eqs) -> list:
    return [(e.cdm, e.residual, e.method) for e in eqs]


def _counting_map(fn: Callable[[], Any]) -> Any:
    """``fn()`` (or its error) and the number of evaluations of F (``choice_map``) it made: the work of a search
    shows options that do not move the equilibrium found (the starts, the tolerance, the iterations)."""
    from minlqg_env.mfg import equilibrium

    calls = []
    real = equilibrium.choice_map

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    with mock.patch.object(equilibrium, "choice_map", counted):
        out = _or_error(fn)
    return [out, len(calls)]


COARSE = {"cells_per_width": 3.0, "n_steps": 10}  # a coarse Fokker-Planck F (fast)
FIND_BASE = {"n_scan": 3, "n_random": 1, "n_starts": 2, **COARSE}
PARTICLE_BASE = {"method": "particles", "n_particles": 200, "n_steps": 5}


def _find_equilibria(game="three", **kw):
    """find_equilibria on THREE (k = 1, l = 3: the root search from the starts), on the random game (l = 2: the
    scan) or with particles (the damped particle search)."""
    from minlqg_env.mfg import find_equilibria

    params = THREE if game == "three" else _random_game()
    base = {**(PARTICLE_BASE if game == "particles" else FIND_BASE), **kw}
    return _counting_map(lambda: _equilibria(find_equilibria(params, **base)))


def _solve_equilibrium(**kw):
    from minlqg_env.mfg import solve_equilibrium

    game = _random_game(3, destinations=3)
    return _counting_map(lambda: _equilibria([solve_equilibrium(game, **{**COARSE, **kw})]))


@functools.cache
def _three_br():
    from minlqg_env.mfg import best_response

    return best_response(THREE, _zero_path)


def _fp_domain(**kw):
    from minlqg_env.mfg.fokker_planck import fokker_planck_domain

    return dataclasses.asdict(fokker_planck_domain(_three_br(), **kw))


def _fp_grid(**kw):
    from minlqg_env.mfg.fokker_planck import fokker_planck_grid

    return fokker_planck_grid(_three_br(), **kw)


def _fp_cost(**kw):
    from minlqg_env.mfg.fokker_planck import fokker_planck_cost

    return _or_error(lambda: dataclasses.asdict(fokker_planck_cost(_three_br(), **{"n_steps": 20, **kw})))


def _solve_fp(**kw):
    from minlqg_env.mfg.fokker_planck import solve_fokker_planck

    base = {"n_steps": 20, "cells_per_width": 4.0, **kw}
    return _or_error(lambda: dataclasses.asdict(solve_fokker_planck(_three_br(), **base)))


def _interval_probabilities(**kw):
    from minlqg_env.mfg.fokker_planck import solve_fokker_planck

    sol = solve_fokker_planck(_three_br(), 20, 4.0, snapshot_times=(0.25,))
    return sol.interval_probabilities(np.array([-1.0, 0.5]), np.array([0.5, 2.0]), **kw)


def _gibbs_row(**kw):
    from minlqg_env.mfg import best_response
    from minlqg_env.mfg.gibbs import gibbs_row

    br = best_response(PLANAR, _planar_path)  # l = 3: exact cell probabilities (no QMC floor on tol)
    return _or_error(lambda: gibbs_row(br, **{"tol": 1e-3, **kw}))


def _mean_path_grid(grid=None):
    from minlqg_env.mfg.mean_path import MeanPath

    path = MeanPath(lambda t: np.zeros((np.size(t), 1)), 1.0, 1, grid=grid)
    return path.on_grid(3)


def _as_mean_path(**kw):
    from minlqg_env.mfg.mean_path import as_mean_path

    def run():  # 4 values: a grid of 3 steps for the solver; with n_steps = 2 a wrong shape (an error)
        path = as_mean_path(THREE, np.array([[0.0], [1.0], [0.5], [2.0]]), **kw)
        return [path(np.array([0.1, 0.55])), path.on_grid(3)]

    return _or_error(run)


def _particle_cost(**kw):
    from minlqg_env.mfg.particles import particle_cost

    return _or_error(lambda: dataclasses.asdict(particle_cost(_three_br(), **{"n_particles": 50, **kw})))


def _stable_steps(**kw):
    from minlqg_env.mfg.particles import stable_steps

    return _or_error(lambda: stable_steps(_three_br(), **{"n_particles": 50, **kw}))


def _simulate_particles(**kw):
    from minlqg_env.mfg.particles import simulate_particles

    base = {"n_particles": 50, "n_steps": 5, **kw}
    return _or_error(lambda: dataclasses.asdict(simulate_particles(_three_br(), progress=False, **base)))


def _dop853(events=None):
    from minlqg_env.mfg.riccati import dop853

    sol = dop853(lambda t, y: -y, (0.0, 1.0), np.array([1.0]), np.array([[2.0]]), events=events)
    return [sol.t_events, sol.y[:, -1]]


def _solve_ivp(events=None):
    from scipy.integrate import solve_ivp

    from minlqg_env.mfg.riccati import ODE_ATOL, ODE_RTOL

    sol = solve_ivp(
        lambda t, y: -y,
        (0.0, 1.0),
        np.array([1.0]),
        method="DOP853",
        dense_output=True,
        events=events,
        rtol=ODE_RTOL,
        atol=ODE_ATOL * 2.0,
    )
    return [sol.t_events, sol.y[:, -1]]


def _half(t, y):
    return y[0] - 0.5


def _time_grid(**kw):
    from minlqg_env.mfg.tables import time_grid

    return time_grid(1.5, **kw)


def _refined_grid(**kw):
    from minlqg_env.mfg.tables import refined_grid

    grid = np.linspace(0.0, 1.0, 5)
    return refined_grid(grid, np.array([1.0, 50.0, 400.0, 2.0, 1.0]), **kw)


# ------------------------------------------------------------------------------------------ shaping, suite
def _terminal_potential(**kw):
    from minlqg_env.shaping import TerminalPotential

    potential = TerminalPotential(TWO, 3, **kw)
    x = np.array([[0.3], [-1.0], [2.0]])
    return [potential(x, step) for step in range(4)]


def _solve_game_params(game):
    return THREE if game == "three" else PAPER_LIKE()


def _solve_game(game="paper", **kw):
    """solve_game's records and its evaluations of F (the work shows the search's options)."""
    from minlqg_env.suite.catalog import solve_game

    def run():
        records, _ = solve_game(_solve_game_params(game), **kw)
        return [(np.array(r.cdm), r.residual) for r in records]

    return _counting_map(run)


def _solve_game_oracle(game="paper", **kw):
    """The lower level: find_equilibria with the catalogue's method and tolerance and these keywords, then
    solve_equilibrium (whose evaluations solve_game also makes)."""
    from minlqg_env import mfg
    from minlqg_env.suite.catalog import METHOD, SOLVE_TOL

    params = _solve_game_params(game)

    def run():
        eqs = mfg.find_equilibria(params, method=METHOD, tol=SOLVE_TOL, **kw)
        mfg.solve_equilibrium(params, method=METHOD, tol=SOLVE_TOL)
        return [(np.array(e.cdm, dtype=float), float(e.residual)) for e in eqs]

    return _counting_map(run)


def PAPER_LIKE():  # noqa: N802 - a game constant, built lazily
    from minlqg_env.params import MinLQGParams

    return MinLQGParams.paper()


def _random_game_dict(**kw):
    from minlqg_env.suite.random_games import random_game

    return random_game(5, **kw).to_dict()


def _random_game_name(**kw):
    from minlqg_env.suite.random_games import random_game_name

    return random_game_name(5, **kw)


def _random_game_info(**kw):
    from minlqg_env.suite.random_games import random_game_info

    info = random_game_info(5, **kw)
    return [info.name, info.game_hash]


def _random_game_info_oracle(**kw):
    from minlqg_env.suite.catalog import game_hash
    from minlqg_env.suite.random_games import random_game, random_game_name

    return [random_game_name(5, **kw), game_hash(random_game(5, **kw))]


# ------------------------------------------------------------------------------------------ training
def _hyperparameters(overrides=None):
    from minlqg_env.training.defaults import hyperparameters

    return hyperparameters("ppo", overrides)


def _overridden(overrides):
    """The lower level: DEFAULTS with the overrides (a 0 is a value, not a missing one)."""
    from minlqg_env.training.defaults import DEFAULTS

    return {**DEFAULTS["ppo"], **overrides}


def _exploration_log_std(**kw):
    from minlqg_env.training.defaults import exploration_log_std

    return exploration_log_std(TWO, 100.0, **kw)


def _train_config(**kw):
    from minlqg_env.training.config import TrainConfig

    cfg = TrainConfig(**kw)
    return _config_fingerprint(cfg)


def _config_fingerprint(cfg) -> dict:
    return {
        "dict": cfg.to_dict(),
        "run_name": cfg.run_name,
        "run_folder": str(cfg.run_folder),
        "update_steps": cfg.update_steps,
        "curve_freq": cfg.curve_freq,
        "hp": cfg.resolved_hyperparameters(),
    }


def _train_config_round_trip(**kw):
    """The lower level: the config read back from its dict (``from_dict`` must give every field back)."""
    from minlqg_env.training.config import TrainConfig

    return _config_fingerprint(TrainConfig.from_dict(TrainConfig(**kw).to_dict()))


CONFIG_VALUES: dict[str, tuple[Any, Any]] = {
    "algorithm": ("ppo", "sac"),
    "game": (None, "three"),  # None: the default game; "three": three_destinations (built in the runner)
    "game_name": ("paper", "other"),
    "timesteps": (None, 1000),
    "hyperparameters": ({}, {"n_epochs": 1, "log_std_init": 0.0, "gae_lambda": 0.0}),
    "n_agents": (256, 8),
    "copies": (1, 3),
    "n_steps": (100, 10),
    "state_scale": (None, 5.0),
    "mean_scale": (None, 7.0),
    "action_bound": (None, 3.0),
    "max_train_minutes": (0.0, 1.5),
    "eval_episodes": (5, 1),
    "eval_agents": (2000, 10),
    "baselines": (True, False),
    "eval_freq": (None, 0),
    "curve_agents": (1000, 10),
    "curve_episodes": (2, 1),
    "out": (None, "elsewhere/run"),
    "name": (None, "mine"),
    "overwrite": (False, True),
    "resume": (False, True),
    "plot": (True, False),
    "device": ("cpu", "auto"),
    "threads": (1, 2),
    "verbose": (0, 1),
    "command": ((), ("train.py", "--seed", "1")),
}
#: the derived properties that a field must move (its value reaching them)
CONFIG_DERIVED = {
    "algorithm": "update_steps",
    "timesteps": "curve_freq",
    "hyperparameters": "hp",
    "n_agents": "update_steps",
    "copies": "update_steps",
    "n_steps": "update_steps",
    "action_bound": "hp",
    "game": "hp",
    "eval_freq": "curve_freq",
    "out": "run_folder",
    "name": "run_name",
    "game_name": "run_name",
}


def _config_value(name, value):
    if name == "game":
        return three_destinations() if value == "three" else PAPER_LIKE()
    return value


def _config_case(name):
    def run(value):
        return _train_config(**{name: _config_value(name, value)})

    def oracle(value):
        return _train_config_round_trip(**{name: _config_value(name, value)})

    return run, oracle


# ------------------------------------------------------------------------------------------ environments
def _env(**kw):
    from minlqg_env.env import MinLQGEnv

    base = {"n_agents": 3, "n_steps": 2, **kw}
    env = MinLQGEnv(TWO, **base)
    out = [env.reset_arrays(seed=1)]
    for u in _actions(env.n_agents, 1, env.n_steps):
        obs, rew, _, info = env.step_arrays(u)
        out += [obs, rew, info["cost"]]
    out.append(_or_error(lambda: None if env.render() is None else "frame"))
    env.close()
    return out


def _pz_parallel(**kw):
    from minlqg_env.env import parallel_env

    return _rollout_parallel(parallel_env(params=TWO, **{"n_agents": 3, "n_steps": 2, **kw}))


def _pz_direct(**kw):
    from minlqg_env.env import MinLQGEnv

    return _rollout_parallel(MinLQGEnv(params=TWO, **{"n_agents": 3, "n_steps": 2, **kw}))


def _rollout_parallel(env) -> list:
    obs, _ = env.reset(seed=1)
    out = [obs]
    while env.agents:
        actions = {a: np.array([1.5 - i], dtype=np.float32) for i, a in enumerate(env.agents)}
        out.append(env.step(actions)[:2])
    return out


def _aec_episode(aec) -> list:
    """``(agent, observation, reward)`` of every turn of one episode of ``aec`` (seed 1, action 0.7)."""
    aec.reset(seed=1)
    out = []
    for agent in aec.agent_iter():
        obs, reward, term, trunc, _ = aec.last()
        out.append((agent, obs, reward))
        aec.step(None if term or trunc else np.array([0.7], dtype=np.float32))
    return out


def _pz_aec(factory):
    def run(**kw):
        from minlqg_env import env as env_module

        return _aec_episode(getattr(env_module, factory)(params=TWO, **{"n_agents": 3, "n_steps": 2, **kw}))

    return run


def _pz_aec_oracle(**kw):
    """The AEC factories' lower level: the parallel env converted by PettingZoo."""
    from pettingzoo.utils.conversions import parallel_to_aec

    from minlqg_env.env import MinLQGEnv

    return _aec_episode(parallel_to_aec(MinLQGEnv(params=TWO, **{"n_agents": 3, "n_steps": 2, **kw})))


def _br_env(**kw):
    from minlqg_env.best_response_env import BestResponseEnv

    base = {"population": moving_path(TWO), "n_steps": 3, **kw}
    env = BestResponseEnv(TWO, **base)
    out = [env.reset(seed=2)[0]]
    for u in (2.0, -0.5, 1.0)[: env.n_steps]:
        obs, r, *_ = env.step(np.array([u]))
        out += [obs, r]
    out.append(_or_error(lambda: None if env.render() is None else "frame"))
    env.close()
    return out


def _br_env_population(population):
    if population == "zero-path":
        population = _zero_path
    else:
        population = moving_path(TWO)
    return _br_env(population=population)


def _br_env_agents(n_agents):
    return _br_env(population=_two_policy("zero"), n_agents=n_agents)


def _br_env_finite(**kw):
    """The learner against a finite population (the other code path: an inner MinLQGEnv)."""
    return _br_env(population=_two_policy("greedy-lqr"), n_agents=4, **kw)


# ------------------------------------------------------------------------------------------ the table
@dataclasses.dataclass(frozen=True)
class Case:
    """A small run of a callable at one value of the argument (``run(value)`` or ``run(**{param: value})``)."""

    run: Callable[..., Any]
    base: Any
    other: Any
    oracle: Callable[..., Any] | None = None
    keyword: str | None = None  # run(**{keyword: value}); None: run(value)


def _kw(run, keyword, base, other, oracle=None) -> Case:
    return Case(run, base, other, oracle, keyword)


def _fp_cases() -> dict[str, Case]:
    values = {
        "n_agents": (6, 5),
        "n_steps": (3, 2),
        "episodes": (1, 2),
        "initial": (None, "destination-1"),
        "scheme": ("adaptive", "fictitious-play"),
        "damping": (0.5, 0.2),
        "keep_initial": (False, True),
        "gap_copies": (4, 3),
    }
    cases = {}
    for key, (a, b) in values.items():
        extra = {"damping": {"scheme": "damped"}, "keep_initial": {"scheme": "fictitious-play"}}.get(key, {})
        if key == "gap_copies":  # measured for an oracle other than the exact one
            extra = {"best_response": _greedy_oracle}
        run = functools.partial(_fictitious_play_class, **extra)
        wrapper = functools.partial(_fictitious_play, **extra)
        cases[f"minlqg_env.learning.fictitious_play.FictitiousPlay.__init__:{key}"] = _kw(run, key, a, b)
        cases[f"minlqg_env.learning.fictitious_play.fictitious_play:**settings[{key}]"] = _kw(wrapper, key, a, b, run)
    key = "best_response"
    cases[f"{FPM}.FictitiousPlay.__init__:{key}"] = _kw(_fictitious_play_class, key, "exact", _greedy_oracle)
    cases[f"{FPM}.fictitious_play:{key}"] = _kw(_fictitious_play, key, "exact", _greedy_oracle, _fictitious_play_class)
    return cases


def _config_cases() -> dict[str, Case]:
    cases = {}
    for name, (a, b) in CONFIG_VALUES.items():
        run, oracle = _config_case(name)
        cases[f"minlqg_env.training.config.TrainConfig.__init__:{name}"] = Case(run, a, b, oracle)
    return cases


def _env_cases() -> dict[str, Case]:
    values = {"n_agents": (3, 4), "n_steps": (2, 3), "action_bound": (None, 0.5)}
    cases = {}
    for key, (a, b) in values.items():
        cases[f"minlqg_env.env.MinLQGEnv.__init__:{key}"] = _kw(_env, key, a, b)
        cases[f"minlqg_env.env.parallel_env:**kwargs[{key}]"] = _kw(_pz_parallel, key, a, b, _pz_direct)
        for factory in ("raw_env", "env"):
            cases[f"minlqg_env.env.{factory}:**kwargs[{key}]"] = _kw(_pz_aec(factory), key, a, b, _pz_aec_oracle)
    cases["minlqg_env.env.MinLQGEnv.__init__:render_mode"] = _kw(_env, "render_mode", None, "rgb_array")
    return cases


EV = "minlqg_env.evaluation"
OR = "minlqg_env.learning.oracles"
EQ = "minlqg_env.mfg.equilibrium"
FPK = "minlqg_env.mfg.fokker_planck"
PA = "minlqg_env.mfg.particles"
BR = "minlqg_env.mfg.best_response"
RG = "minlqg_env.suite.random_games"
BRE = "minlqg_env.best_response_env.BestResponseEnv.__init__"

CASES: dict[str, Case] = {
    # evaluation
    f"{EV}.evaluate:n_agents": _kw(_evaluate, "n_agents", 4, 3),
    f"{EV}.evaluate:n_steps": _kw(_evaluate, "n_steps", 3, 2),
    f"{EV}.evaluate:episodes": _kw(_evaluate, "episodes", 2, 1),
    f"{EV}.evaluate:equilibrium": Case(lambda eq: _evaluate(equilibrium=eq()), _two_equilibrium, _other_equilibrium),
    f"{EV}.evaluate:action_bound": _kw(_evaluate, "action_bound", None, 0.05),
    f"{EV}.evaluate:name": _kw(_evaluate, "name", None, "mine"),
    f"{EV}.evaluate:equilibrium_cost": _kw(_evaluate, "equilibrium_cost", None, 3.0, _evaluate_with_cost),
    f"{EV}.expert_cost:equilibrium": Case(
        lambda eq: _expert_cost(equilibrium=eq()),
        _two_equilibrium,
        _other_equilibrium,
        lambda eq: _expert_evaluated(equilibrium=eq()),
    ),
    f"{EV}.expert_cost:action_bound": _kw(_expert_cost, "action_bound", None, 0.05, _expert_evaluated),
    f"{EV}.expert_cost:**settings[n_agents]": _kw(_expert_cost, "n_agents", 4, 3, _expert_evaluated),
    f"{EV}.expert_cost:**settings[n_steps]": _kw(_expert_cost, "n_steps", 3, 2, _expert_evaluated),
    f"{EV}.expert_cost:**settings[episodes]": _kw(_expert_cost, "episodes", 2, 1, _expert_evaluated),
    f"{EV}.relative_to:reference": _kw(_relative_to, "reference", "mfg-expert", "zero"),
    f"{EV}.comparison_table:reference": _kw(_comparison_table, "reference", "mfg-expert", "zero"),
    f"{EV}.curve_row:seconds": _kw(_curve_row, "seconds", 0.0, 2.5),
    f"{EV}.finite_n_study:n_agents": _kw(_finite_n_study, "n_agents", (2, 3), (2, 4)),
    f"{EV}.finite_n_study:n_steps": _kw(_finite_n_study, "n_steps", 3, 2),
    f"{EV}.finite_n_study:agents_per_size": _kw(_finite_n_study, "agents_per_size", 6, 12),
    f"{EV}.finite_n_study:min_episodes": _kw(_finite_n_study, "min_episodes", 2, 5),
    f"{EV}.finite_n_study:action_bound": _kw(_finite_n_study, "action_bound", None, 0.5),
    f"{EV}.finite_n_study:equilibrium": Case(
        lambda eq: _finite_n_study(equilibrium=eq()), _two_equilibrium, _other_equilibrium
    ),
    # learning
    **_fp_cases(),
    f"{FPM}.fictitious_play:iterations": _kw(_fictitious_play, "iterations", 2, 1),
    f"{FPM}.fictitious_play:callback": Case(_fictitious_play_callback, None, "append"),
    f"{OR}.mean_field_costs:type_index": _kw(_mean_field_costs, "type_index", 0, 1),
    f"{OR}.mean_field_costs:copies": _kw(_mean_field_costs, "copies", 4, 3),
    f"{OR}.mean_field_costs:n_steps": _kw(_mean_field_costs, "n_steps", 3, 2),
    f"{OR}.mean_field_costs:action_bound": _kw(_mean_field_costs, "action_bound", None, 0.05),
    f"{OR}.oracle_gap:copies": _kw(_oracle_gap, "copies", 4, 3),
    f"{OR}.oracle_gap:n_steps": _kw(_oracle_gap, "n_steps", 3, 2),
    # mfg
    f"{BR}.best_response:type_index": _kw(_best_response, "type_index", 0, 1, _best_response_class),
    f"{BR}.best_response:qmc_points": _kw(_best_response, "qmc_points", 16, 32, _best_response_class),
    f"{BR}.BestResponse.__init__:type_index": _kw(_best_response_class, "type_index", 0, 1),
    f"{BR}.BestResponse.__init__:qmc_points": _kw(_best_response_class, "qmc_points", 16, 32),
    "minlqg_env.mfg.voronoi.VoronoiCells.__init__:qmc_points": _kw(_voronoi, "qmc_points", 16, 32),
    f"{EQ}.choice_map:method": _kw(_choice_map, "method", None, "particles"),
    f"{EQ}.choice_map:n_steps": _kw(
        functools.partial(_choice_map, method="particles", n_particles=200), "n_steps", None, 5
    ),
    f"{EQ}.choice_map:cells_per_width": _kw(
        functools.partial(_choice_map, method="fokker-planck", n_steps=20), "cells_per_width", 8.0, 4.0
    ),
    f"{EQ}.choice_map:n_particles": _kw(
        functools.partial(_choice_map, method="particles", n_steps=5), "n_particles", 200, 100
    ),
    f"{EQ}.choice_map:max_memory": _kw(_choice_map, "max_memory", 4e9, 1e3),
    f"{EQ}.choice_map:max_time": _kw(_choice_map, "max_time", 600.0, 1e-9),
    f"{EQ}.Equilibrium.best_response:type_index": Case(_equilibrium_method("best_response"), None, 1),
    f"{EQ}.Equilibrium.control:type_index": Case(_equilibrium_method("control"), None, 1),
    f"{EQ}.Equilibrium.value:type_index": Case(_equilibrium_method("value"), None, 1),
    f"{EQ}.find_equilibria:method": _kw(
        functools.partial(_find_equilibria, n_particles=200), "method", None, "particles"
    ),
    f"{EQ}.find_equilibria:n_scan": _kw(functools.partial(_find_equilibria, "scan"), "n_scan", 3, 4),
    f"{EQ}.find_equilibria:tol": _kw(_find_equilibria, "tol", None, 1e-3),
    f"{EQ}.find_equilibria:n_random": _kw(_find_equilibria, "n_random", 1, 0),
    f"{EQ}.find_equilibria:n_starts": _kw(_find_equilibria, "n_starts", 2, 0),
    f"{EQ}.find_equilibria:damping": _kw(functools.partial(_find_equilibria, "particles"), "damping", 0.5, 0.9),
    f"{EQ}.find_equilibria:max_iter": _kw(functools.partial(_find_equilibria, "particles"), "max_iter", 200, 1),
    f"{EQ}.find_equilibria:**map_kwargs[cells_per_width]": _kw(_find_equilibria, "cells_per_width", 3.0, 2.0),
    f"{EQ}.find_equilibria:**map_kwargs[n_steps]": _kw(_find_equilibria, "n_steps", 10, 12),
    f"{EQ}.find_equilibria:**map_kwargs[n_particles]": _kw(
        functools.partial(_find_equilibria, "particles"), "n_particles", 200, 300
    ),
    f"{EQ}.solve_equilibrium:method": _kw(
        functools.partial(_solve_equilibrium, n_particles=200), "method", None, "particles"
    ),
    f"{EQ}.solve_equilibrium:tol": _kw(_solve_equilibrium, "tol", None, 1e-2),
    f"{EQ}.solve_equilibrium:damping": _kw(_solve_equilibrium, "damping", 0.5, 0.9),
    f"{EQ}.solve_equilibrium:max_iter": _kw(_solve_equilibrium, "max_iter", 200, 2),
    f"{EQ}.solve_equilibrium:**map_kwargs[cells_per_width]": _kw(_solve_equilibrium, "cells_per_width", 3.0, 2.0),
    f"{FPK}.fokker_planck_domain:cells_per_width": _kw(_fp_domain, "cells_per_width", 8.0, 4.0),
    f"{FPK}.fokker_planck_grid:cells_per_width": _kw(_fp_grid, "cells_per_width", 8.0, 4.0),
    f"{FPK}.fokker_planck_cost:n_steps": _kw(_fp_cost, "n_steps", 20, 40),
    f"{FPK}.fokker_planck_cost:cells_per_width": _kw(_fp_cost, "cells_per_width", 8.0, 4.0),
    f"{FPK}.fokker_planck_cost:snapshot_times": _kw(_fp_cost, "snapshot_times", (), (0.25, 0.5)),
    f"{FPK}.fokker_planck_cost:max_memory": _kw(_fp_cost, "max_memory", 4e9, 1e3),
    f"{FPK}.solve_fokker_planck:n_steps": _kw(_solve_fp, "n_steps", 20, 30),
    f"{FPK}.solve_fokker_planck:cells_per_width": _kw(_solve_fp, "cells_per_width", 4.0, 3.0),
    f"{FPK}.solve_fokker_planck:snapshot_times": _kw(_solve_fp, "snapshot_times", (), (0.25,)),
    f"{FPK}.solve_fokker_planck:max_memory": _kw(_solve_fp, "max_memory", 4e9, 1e3),
    f"{FPK}.solve_fokker_planck:max_time": _kw(_solve_fp, "max_time", 600.0, 1e-9),
    f"{FPK}.FokkerPlanckSolution.interval_probabilities:i": _kw(_interval_probabilities, "i", -1, 0),
    "minlqg_env.mfg.gibbs.gibbs_row:tol": _kw(_gibbs_row, "tol", 1e-3, 1e-6),
    "minlqg_env.mfg.gibbs.gibbs_row:max_memory": _kw(_gibbs_row, "max_memory", 4e9, 1e3),
    "minlqg_env.mfg.gibbs.gibbs_row:max_time": _kw(_gibbs_row, "max_time", 600.0, 1e-9),
    "minlqg_env.mfg.mean_path.MeanPath.__init__:grid": Case(_mean_path_grid, None, np.array([[0.0], [1], [2], [3]])),
    "minlqg_env.mfg.mean_path.as_mean_path:n_steps": _kw(_as_mean_path, "n_steps", None, 2),
    f"{PA}.particle_cost:n_particles": _kw(_particle_cost, "n_particles", 50, 80),
    f"{PA}.particle_cost:n_steps": _kw(_particle_cost, "n_steps", 100, 20),
    f"{PA}.particle_cost:n_snapshots": _kw(_particle_cost, "n_snapshots", 2, 5),
    f"{PA}.stable_steps:n_particles": _kw(_stable_steps, "n_particles", 50, 10**6),
    f"{PA}.stable_steps:max_memory": _kw(_stable_steps, "max_memory", 4e9, 1e3),
    f"{PA}.stable_steps:max_time": _kw(_stable_steps, "max_time", 600.0, 1e-9),
    f"{PA}.stable_steps:n_snapshots": _kw(functools.partial(_stable_steps, n_particles=1000), "n_snapshots", 2, 10**6),
    f"{PA}.simulate_particles:n_particles": _kw(_simulate_particles, "n_particles", 50, 40),
    f"{PA}.simulate_particles:n_steps": _kw(_simulate_particles, "n_steps", 5, 4),
    f"{PA}.simulate_particles:snapshot_times": _kw(_simulate_particles, "snapshot_times", (), (0.25,)),
    f"{PA}.simulate_particles:max_memory": _kw(_simulate_particles, "max_memory", 4e9, 1e3),
    f"{PA}.simulate_particles:max_time": _kw(_simulate_particles, "max_time", 600.0, 1e-9),
    "minlqg_env.mfg.riccati.dop853:events": Case(_dop853, None, _half, _solve_ivp),
    "minlqg_env.mfg.tables.time_grid:n_points": _kw(_time_grid, "n_points", 101, 7),
    "minlqg_env.mfg.tables.time_grid:extra": _kw(_time_grid, "extra", None, np.array([0.37])),
    "minlqg_env.mfg.tables.refined_grid:max_step_rate": _kw(_refined_grid, "max_step_rate", 0.5, 0.05),
    # shaping, suite, training
    "minlqg_env.shaping.TerminalPotential.__init__:type_index": _kw(_terminal_potential, "type_index", 0, 1),
    **{
        f"minlqg_env.suite.catalog.solve_game:**find_kwargs[{key}]": _kw(_solve_game, key, a, b, _solve_game_oracle)
        for key, (a, b) in {"n_scan": (11, 5)}.items()
    },
    **{
        f"minlqg_env.suite.catalog.solve_game:**find_kwargs[{key}]": _kw(
            functools.partial(_solve_game, "three"), key, a, b, functools.partial(_solve_game_oracle, "three")
        )
        for key, (a, b) in {"n_random": (4, 1), "n_starts": (None, 0)}.items()
    },
    **{
        f"{RG}.{fn.__name__.removeprefix('_').removesuffix('_dict')}:{key}": _kw(fn, key, a, b, oracle)
        for fn, oracle in (
            (_random_game_dict, None),
            (_random_game_name, None),
            (_random_game_info, _random_game_info_oracle),
        )
        for key, (a, b) in {"n": (1, 2), "destinations": (2, 3), "types": (1, 2)}.items()
    },
    "minlqg_env.training.defaults.hyperparameters:overrides": Case(
        _hyperparameters, None, {"log_std_init": 0.0, "gae_lambda": 0.0, "n_epochs": 1}, _overridden
    ),
    "minlqg_env.training.defaults.exploration_log_std:scale": _kw(_exploration_log_std, "scale", 1.0, 0.3),
    **_config_cases(),
    # environments
    **_env_cases(),
    f"{BRE}:population": Case(_br_env_population, "moving-path", "zero-path"),
    f"{BRE}:n_agents": Case(_br_env_agents, 4, 3),
    **{
        f"{BRE}:{key}{where}": _kw(run, key, a, b)
        for where, run in (("", _br_env), ("[finite population]", _br_env_finite))
        for key, (a, b) in {
            "n_steps": (3, 2),
            "type_index": (0, 1),
            "action_bound": (None, 0.5),
            "render_mode": (None, "rgb_array"),
        }.items()
    },
}

RECORD = "a record's field, stored as given (the callable that fills it is covered)"
EXEMPT: dict[str, str] = {
    **{
        f"{EV}.EvaluationReport.__init__:{f}": RECORD + "; with_equilibrium_cost via evaluate:equilibrium_cost"
        for f in ("terminal_states", "timings", "equilibrium_cost")
    },
    **{f"{EQ}.Equilibrium.__init__:{f}": RECORD for f in ("residual_se", "certified", "n_particles")},
    f"{FPM}.LearningResult.__init__:final_report": RECORD,
    "minlqg_env.suite.catalog.GameInfo.__init__:certified": RECORD,
    f"{FPM}.LearningResult.plot:path": "a figure file (tests/test_learning.py)",
    f"{FPM}.FictitiousPlay.__init__:**rl_options": "the RL oracle's SB3 options (a training per call; "
    "tests/test_learning.py)",
    f"{OR}.exact_oracle:previous_policy": "not used by the exact oracle (its docstring: part of the oracle interface)",
    f"{OR}.make_oracle:**rl_options": "the RL oracle's SB3 options (a training per call; tests/test_learning.py)",
    f"{BR}.require_assumption1:type_index": "names the type in the error message only",
    "minlqg_env.mfg.mean_path.MeanPath.__init__:knots": "a record of the path's kinks for the solvers' grids "
    "(tests/test_mfg_mean_path.py)",
    "minlqg_env.mfg.mean_path.MeanPath.__init__:per_type": RECORD + " (mean_path fills it per type)",
    "minlqg_env.mfg.mean_path.MeanPath.__init__:cdm": RECORD + " (mean_path records its CDM)",
    "minlqg_env.env.MinLQGEnv.reset:options": "accepted for the Gymnasium API, not used (docstring)",
    "minlqg_env.env.MinLQGEnv.reset_arrays:options": "accepted for the Gymnasium API, not used (docstring)",
    "minlqg_env.best_response_env.BestResponseEnv.reset:options": "accepted for the Gymnasium API, not used",
}


# ------------------------------------------------------------------------------------------ discovery
def _module_selected(module: str) -> bool:
    return any(module == m or module.startswith(m + ".") for m in MODULES)


def _public_options() -> set[str]:
    """``module.qualname:parameter`` of every option of the public functions and methods of :data:`MODULES`
    (parameters with a default or keyword-only, ``**kwargs``, dataclass fields with a default), by ``ast``."""
    found = set()
    for module, tree in public_modules(PACKAGE):
        if not _module_selected(module):
            continue
        for node in tree.body:
            items = [(node.name, node)] if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else []
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                methods = [
                    f
                    for f in node.body
                    if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                    and (not f.name.startswith("_") or f.name == "__init__")
                ]
                items += [(f"{node.name}.{f.name}", f) for f in methods]
                if not any(f.name == "__init__" for f in methods):
                    for s in node.body:  # a dataclass's fields with a default
                        if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name) and s.value is not None:
                            if s.target.id not in SKIPPED and not s.target.id.startswith("_"):
                                found.add(f"{module}.{node.name}.__init__:{s.target.id}")
            for name, fn in items:
                if name.split(".")[0].startswith("_"):
                    continue
                a = fn.args
                positional = a.posonlyargs + a.args
                options = positional[len(positional) - len(a.defaults) :] + a.kwonlyargs
                for arg in options:
                    if arg.arg not in SKIPPED and not arg.arg.startswith("_"):
                        found.add(f"{module}.{name}:{arg.arg}")
                if a.kwarg is not None:
                    found.add(f"{module}.{name}:**{a.kwarg.arg}")
    return found


def _covered(key: str) -> str:
    return key.split("[")[0]


def test_every_option_is_covered_or_exempt():
    found = _public_options()
    assert len(found) > 100, sorted(found)
    covered = {_covered(k) for k in CASES} | set(EXEMPT)
    missing = found - covered
    assert not missing, f"options with no case in CASES (nor a reason in EXEMPT): {sorted(missing)}"
    stale = covered - found
    assert not stale, f"CASES/EXEMPT name options that are not (or no longer) there: {sorted(stale)}"
    assert not set(CASES) & set(EXEMPT)


# ------------------------------------------------------------------------------------------ the checks
_RUNS: dict[tuple, Any] = {}


def _run(case: Case, value: Any, fn: Callable | None = None) -> Any:
    fn = fn or case.run
    key = (id(fn), case.keyword, _freeze(value))
    if key not in _RUNS:  # a base run is shared by the cases of one callable
        _RUNS[key] = fn(**{case.keyword: value}) if case.keyword else fn(value)
    return _RUNS[key]


def _freeze(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return ("array", value.tobytes(), value.shape)
    if isinstance(value, dict):
        return ("dict", tuple(sorted((k, _freeze(v)) for k, v in value.items())))
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(_freeze(v) for v in value))
    if callable(value):
        return ("callable", id(value))
    return value


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_argument_changes_the_output(name):
    case = CASES[name]
    base, other = _run(case, case.base), _run(case, case.other)
    assert not same(base, other), f"{name}: {case.other!r} gave the same output as {case.base!r} (not passed on?)"
    if case.oracle is not None:
        expected = _run(case, case.other, case.oracle)
        assert same(other, expected), f"{name}: {case.other!r} did not reach the lower-level call"


@pytest.mark.parametrize("name", sorted(CONFIG_VALUES))
def test_a_train_config_keeps_each_field_and_its_derived_values(name):
    from minlqg_env.training.config import TrainConfig

    base, other = CONFIG_VALUES[name]
    value = _config_value(name, other)
    cfg = TrainConfig(**{name: value})
    assert same(getattr(cfg, name), value) or (name == "game" and cfg.game == value), name
    if name in CONFIG_DERIVED:
        prop = CONFIG_DERIVED[name]
        default = _config_fingerprint(TrainConfig())[prop]
        assert not same(_config_fingerprint(cfg)[prop], default), f"{name} does not reach {prop}"
