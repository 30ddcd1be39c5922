"""Type relabelling: a game is the same game whatever order its agent types are listed in.

Listing the k types (and their fractions) of a game in another order -- type ``j`` of the relabelled game is type
``perm[j]`` of the original -- changes nothing but the names. So every entry point that takes a game must give,
on the relabelled game with its inputs relabelled too (a CDM's rows, a ``type_index``, the one-hot type columns of
observations, a per-agent type array, the agents of a population in the relabelled game's block order), every
per-type output permuted the same way and every aggregate output (costs, J*, exploitability, the mean path, ...)
unchanged, to rounding. That single oracle kills the class of bugs "a type's value taken from type 0" (type 0 is
another type after the relabelling), "every row from the first type's row", "the learner's type ignored". It cannot
see a bug that treats the types symmetrically (equal weights for the fractions, a max for a min over the types, a
CDM normalised by columns): those give the same wrong answer in every labelling. Beside it,
:func:`test_the_suite_stores_the_equilibria_of_every_labelling_of_types_3` compares a relabelled solve with the
suite's stored answer, which does see those.

For each case of :data:`CASES` a *runner* ``(Relabelling) -> outputs`` runs the entry points on
``relabelling.params`` with inputs written in the original labels and converted by the relabelling, and returns
the outputs converted back to the original labels. The test runs it with the identity and with a permutation that
moves every type (a swap for k = 2, a 3-cycle for k = 3) and compares the two. The games: two-types (k = 2, l = 3,
:mod:`games`), the suite's ``types-3`` (k = 3) and a random planar game (n = 2, k = 2, l = 3); the equilibrium
search (:func:`~minlqg_env.suite.catalog.solve_game`) also runs on the suite's ``mixed-2`` (three equilibria, so
the search's list is compared as a set).

Monte Carlo outputs are compared exactly, not in law: the relabelled population is the original one with its
agents reordered into the relabelled game's type blocks (``params.type_counts``: agents of one type are
contiguous), and :func:`agents_relabelled` makes the environments' generators give every agent the same initial
state and noise as its original (each draw of one row per agent is reordered the same way). Only the order of a
sum over agents changes, so the tolerance is a few ulps, not a confidence interval.

The solver's default method for n = 1 (Fokker-Planck, ~2 s a solve) is replaced by the exact Gibbs quadrature where
an entry point solves an equilibrium internally (:func:`fast_solver`), to keep the file fast; the relabelling
oracle holds for either. Completeness: :func:`test_every_public_callable_taking_a_game_has_a_case` parses the
package (no imports) for every public function and method with a ``params`` argument or one annotated
``MinLQGParams``; each must be in :data:`COVERED` or in :data:`EXEMPT` with the reason.
"""

from __future__ import annotations

import ast
import functools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from games import moving_path, two_types
from gymnasium.utils import seeding
from helpers import public_modules

from minlqg_env import mfg
from minlqg_env.core import ObservationLayout
from minlqg_env.params import MinLQGParams

PACKAGE = Path(__file__).resolve().parents[1] / "minlqg_env"
N_AGENTS = 10
"""The finite populations' size: ``alpha_s N`` is an integer or far from a rounding tie in every game, so the type
counts of the relabelled game are the original's, permuted (checked by :meth:`Relabelling.agent_rows`)."""
N_STEPS = 5


def _types_3() -> MinLQGParams:
    from minlqg_env import suite

    return suite.load("types-3")


def _planar_two_types() -> MinLQGParams:
    from minlqg_env.suite.random_games import random_game

    return random_game(1, n=2, destinations=3, types=2)


def _mixed_2() -> MinLQGParams:
    from minlqg_env import suite

    return suite.load("mixed-2")


GAMES: dict[str, Callable[[], MinLQGParams]] = {
    "two-types": two_types,
    "types-3": _types_3,
    "planar-two-types": _planar_two_types,
}
"""The games of every case: k = 2, l = 3 (tests/games.py); k = 3, l = 3 (the suite); n = 2, k = 2, l = 3."""
PERMUTATIONS = {2: (1, 0), 3: (2, 0, 1)}
"""Type ``j`` of the relabelled game is type ``perm[j]`` of the original: every type moves."""


@functools.cache
def game(name: str) -> MinLQGParams:
    return {**GAMES, "mixed-2": _mixed_2}[name]()


# ------------------------------------------------------------------------------------------ the relabelling
@dataclass(frozen=True)
class Relabelling:
    """The game with its types listed in the order ``perm`` and the conversions of inputs and outputs.

    ``to_*`` converts from the original labels to the relabelled game's, ``back*`` from the relabelled game's
    outputs to the original labels. The identity (``perm = (0, .., k - 1)``) converts nothing.
    """

    game: MinLQGParams
    perm: tuple[int, ...]

    @cached_property
    def params(self) -> MinLQGParams:
        if self.perm == tuple(range(self.game.k)):
            return self.game
        g = self.game
        return g.replace(types=tuple(g.types[p] for p in self.perm), fractions=tuple(g.fractions[p] for p in self.perm))

    @cached_property
    def inv(self) -> np.ndarray:
        return np.argsort(self.perm)

    @property
    def k(self) -> int:
        return self.game.k

    @property
    def n(self) -> int:
        return self.game.n

    def label(self, s: int) -> int:
        """The relabelled game's index of the original type ``s``."""
        return int(self.inv[s])

    def labels(self, types: np.ndarray) -> np.ndarray:
        """A per-agent array of original type indices in the relabelled game's indices."""
        return self.inv[np.asarray(types, dtype=np.int64)]

    def to_types(self, per_type: Any, axis: int = 0) -> np.ndarray:
        """A per-type array (a CDM, ...) in the original order, in the relabelled order."""
        return np.take(np.asarray(per_type), self.perm, axis=axis)

    def back(self, per_type: Any, axis: int = 0) -> np.ndarray:
        """A per-type output of the relabelled game, in the original order."""
        return np.take(np.asarray(per_type), self.inv, axis=axis)

    def back_blocks(self, mat: Any, axes: tuple[int, ...]) -> np.ndarray:
        """A matrix whose ``axes`` are stacked by type (k blocks of n), its blocks in the original order."""
        out = np.asarray(mat)
        for axis in axes:
            shape = out.shape
            blocks = out.reshape(*shape[:axis], self.k, self.n, *shape[axis + 1 :])
            out = np.take(blocks, self.inv, axis=axis).reshape(shape)
        return out

    def agent_rows(self, n_agents: int) -> np.ndarray:
        """``rows[a]``: the original agent that agent ``a`` of the relabelled population is (same type, same rank
        within its type)."""
        counts = self.game.type_counts(n_agents)
        assert self.params.type_counts(n_agents).tolist() == counts[list(self.perm)].tolist(), "a rounding tie"
        starts = np.concatenate([[0], np.cumsum(counts)])
        return np.concatenate([np.arange(starts[p], starts[p + 1]) for p in self.perm]).astype(np.int64)

    def to_agents(self, per_agent: Any, axis: int = 0) -> np.ndarray:
        rows = self.agent_rows(np.shape(per_agent)[axis])
        return np.take(np.asarray(per_agent), rows, axis=axis)

    def back_agents(self, per_agent: Any, axis: int = 0) -> np.ndarray:
        rows = self.agent_rows(np.shape(per_agent)[axis])
        return np.take(np.asarray(per_agent), np.argsort(rows), axis=axis)

    def _one_hot(self, obs: Any, order: Any) -> np.ndarray:
        out = np.array(obs, copy=True)
        block = ObservationLayout.from_params(self.game).type
        if block.stop > block.start:
            out[..., block] = out[..., block][..., order]
        return out

    def to_obs(self, obs: Any) -> np.ndarray:
        """Observations of the original game with their one-hot type columns relabelled."""
        return self._one_hot(obs, self.perm)

    def back_obs(self, obs: Any) -> np.ndarray:
        return self._one_hot(obs, self.inv)


@dataclass(frozen=True)
class _Mislabelled(Relabelling):
    """The relabelled game ``wrong`` with the identity's conversions: a run whose inputs are not relabelled."""

    wrong: MinLQGParams | None = None

    @property
    def params(self) -> MinLQGParams:
        return self.wrong


class _AgentRows:
    """A generator whose draws of one row per agent (``standard_normal`` of (N, n)) come reordered to
    ``relabelling.agent_rows(N)``: agent ``a`` of the relabelled population gets its original's numbers."""

    def __init__(self, rng: np.random.Generator, relabelling: Relabelling) -> None:
        self._rng, self._relabelling = rng, relabelling

    def standard_normal(self, size: Any = None, dtype: Any = np.float64, out: np.ndarray | None = None) -> Any:
        z = self._rng.standard_normal(size, dtype=dtype, out=out)
        if np.ndim(z) >= 1:
            z[...] = self._relabelling.to_agents(z)
        return z

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rng, name)


@pytest.fixture
def agents_relabelled(monkeypatch):
    """``use(relabelling)``: from then on every generator Gymnasium seeds (``MinLQGEnv.reset``,
    ``BestResponseEnv.reset``) gives the relabelled population its original agents' numbers."""
    original = seeding.np_random

    def use(relabelling: Relabelling) -> None:
        def np_random(seed: int | None = None) -> tuple[Any, Any]:
            rng, used = original(seed)
            return _AgentRows(rng, relabelling), used

        monkeypatch.setattr(seeding, "np_random", np_random)

    return use


@functools.cache
def gibbs_equilibrium(params: MinLQGParams) -> mfg.Equilibrium:
    return mfg.solve_equilibrium(params, method="gibbs")


@pytest.fixture
def fast_solver(monkeypatch):
    """``solve_equilibrium(params)`` (the MFG expert's, fictitious play's, evaluate's default) by the Gibbs
    quadrature, cached per game: the same equilibrium as Fokker-Planck to ~1e-3, in 0.1 s instead of 2 s."""
    import minlqg_env.policies.expert as expert

    def solve(params: MinLQGParams, method: str | None = None, **kw: Any) -> mfg.Equilibrium:
        if method is None and not kw:
            return gibbs_equilibrium(params)
        return mfg.equilibrium.solve_equilibrium(params, method, **kw)

    monkeypatch.setattr(mfg, "solve_equilibrium", solve)
    monkeypatch.setattr(expert, "solve_equilibrium", solve)


# ------------------------------------------------------------------------------------------ fixed inputs
def _cdm(params: MinLQGParams) -> np.ndarray:
    """An interior (k, l) CDM whose rows differ (in the original labels)."""
    return np.random.default_rng(7).dirichlet(np.full(params.l, 2.0), size=params.k)


def _states(params: MinLQGParams, rows: int, seed: int = 11) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return params.initial_mean + 2.0 * rng.standard_normal((rows, params.n))


def _grid_path(params: MinLQGParams, n_steps: int = N_STEPS) -> np.ndarray:
    path = moving_path(params)
    return np.stack([path(t) for t in np.linspace(0.0, params.horizon, n_steps + 1)])


def _mixed_types(k: int, rows: int) -> np.ndarray:
    """Original type indices of ``rows`` agents, every type present and not contiguous."""
    return np.arange(rows) * 2 % k if k % 2 else np.array([(i * (i + 1) // 2) % k for i in range(rows)])


def _observations(r: Relabelling, rows: int = 8, time_fraction: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Observations of ``rows`` agents of mixed types in the original labels, and those types."""
    layout = ObservationLayout.from_params(r.game)
    types = _mixed_types(r.k, rows)
    obs = np.zeros((rows, layout.dim), dtype=np.float32)
    obs[:, layout.state] = _states(r.game, rows)
    obs[:, layout.time] = time_fraction
    obs[:, layout.mean] = r.game.initial_mean + 0.3
    obs[np.arange(rows), layout.type.start + types] = 1.0
    return obs, types


def _per_type(r: Relabelling, fn: Callable[[int], Any]) -> list:
    """``fn(label)`` for each original type ``s``, in the original order."""
    return [fn(r.label(s)) for s in range(r.k)]


def _report(r: Relabelling, report: Any) -> dict[str, Any]:
    """An EvaluationReport's numbers in the original labels (the timings and the name left out)."""
    out = {
        key: getattr(report, key)
        for key in report.__dataclass_fields__
        if key not in ("timings", "policy", "cost_by_type", "cdm", "equilibrium_cdm", "terminal_states")
    }
    out.update(
        cost_by_type=r.back(report.cost_by_type),
        cdm=r.back(report.cdm),
        equilibrium_cdm=r.back(report.equilibrium_cdm),
        terminal_states=r.back_agents(report.terminal_states),
    )
    return out


# ------------------------------------------------------------------------------------------ the runners
def _choice_map(r: Relabelling) -> dict:
    from minlqg_env.mfg.equilibrium import choice_map

    lam = r.to_types(_cdm(r.game))
    out = {"gibbs": r.back(choice_map(r.params, lam, "gibbs"))}
    if r.n == 1 and r.k == 2:
        out["fokker-planck"] = r.back(choice_map(r.params, lam, "fokker-planck", n_steps=40, cells_per_width=4))
    return out


def _mean_path(r: Relabelling) -> dict:
    from minlqg_env.mean_field import mean_path_on_grid
    from minlqg_env.mfg.mean_path import as_mean_path, validate_cdm

    lam = r.to_types(_cdm(r.game))
    times = np.linspace(0.0, r.game.horizon, 7)
    path = mfg.mean_path(r.params, lam)
    return {
        "xbar": path(times),
        "per type": r.back(path.per_type(times), axis=1),
        "cdm": r.back(path.cdm),
        "validate_cdm": r.back(validate_cdm(r.params, lam)),
        "as_mean_path": as_mean_path(r.params, lam, n_steps=6).on_grid(6),
        "mean_path_on_grid": mean_path_on_grid(lam, r.params, 6),
    }


def _riccati(r: Relabelling) -> dict:
    from minlqg_env.mfg.riccati import aux_riccati, stacked_matrices

    mats = stacked_matrices(r.params)
    out = {key: r.back_blocks(mats[key], (0, 1)) for key in ("A", "S", "Q", "M", "L")}
    out["P1"] = r.back_blocks(mats["P1"], (1,))
    aux = aux_riccati(r.params)
    for t in (0.0, 0.5 * r.game.horizon):
        pi, xi = aux(t)
        out[f"pi({t})"], out[f"Xi({t})"] = r.back_blocks(pi, (0, 1)), r.back_blocks(xi, (0, 1))
    return out


def _best_response(r: Relabelling) -> dict:
    path, x = moving_path(r.game), _states(r.game, 5)
    T = r.game.horizon

    def one(s: int) -> dict:
        br = mfg.best_response(r.params, path, s)
        return {
            "V(0)": br.value(0.0, x),
            "V(T/2)": br.value(0.5 * T, x),
            "u(0)": br.control(0.0, x),
            "u(T/2)": br.control(0.5 * T, x),
            "w(0)": br.choice_probabilities(0.0, x),
            "cost to go": br.cost_to_go_single(0.3 * T, x),
        }

    return {"types": _per_type(r, one)}


def _equilibria(r: Relabelling) -> dict:
    from minlqg_env.mfg.equilibrium import default_starts

    eq = mfg.solve_equilibrium(r.params, method="gibbs")
    x, T = _states(r.game, 4), r.game.horizon
    out = {
        "solve_equilibrium": r.back(eq.cdm),
        "mean path": eq.mean_path(np.linspace(0.0, T, 5)),
        "control": _per_type(r, lambda s: eq.control(0.4 * T, x, type_index=s)),
        "value": _per_type(r, lambda s: eq.value(0.0, x, type_index=s)),
        "default_starts": default_starts(r.params),
    }
    return out  # find_equilibria: the suite.solve_game case


def _expected_value(r: Relabelling) -> dict:
    from minlqg_env.evaluation import expected_value
    from minlqg_env.suite.catalog import mean_field_cost

    path = moving_path(r.game)
    brs = [mfg.best_response(r.params, path, s) for s in range(r.k)]
    return {
        "expected_value": r.back(expected_value(brs, r.params, seed=3)),
        "mean_field_cost": mean_field_cost(r.params, r.to_types(_cdm(r.game))),
    }


def _evaluate(r: Relabelling, agents_relabelled) -> dict:
    from minlqg_env.evaluation import evaluate, expert_cost, finite_n_study
    from minlqg_env.policies import MFGExpert

    agents_relabelled(r)
    eq = gibbs_equilibrium(r.params)
    settings = {"n_agents": N_AGENTS, "n_steps": N_STEPS, "episodes": 2, "seed": 1}
    out = {"evaluate": _report(r, evaluate(MFGExpert(r.params, equilibrium=eq), r.params, equilibrium=eq, **settings))}
    out["expert_cost"] = expert_cost(r.params, equilibrium=eq, **settings)
    if r.n == 1:  # its mean-field cost is expected_value's (a case here); n = 2 draws 20 000 initial states
        study = finite_n_study(
            MFGExpert(r.params, equilibrium=eq), r.params, (2 * N_AGENTS,), n_steps=2, agents_per_size=20,
            min_episodes=1, equilibrium=eq,
        )  # fmt: skip
        out["finite_n_study"] = study.to_dict()
    return out


def _oracles(r: Relabelling) -> dict:
    from minlqg_env.learning.oracles import exact_cdm, exact_oracle, mean_field_costs, mixture_cdm, oracle_gap
    from minlqg_env.policies import DestinationPolicy, MixturePolicy

    path = _grid_path(r.game)
    policy = DestinationPolicy(r.params, 1)
    kw = {"copies": 4, "n_steps": N_STEPS, "seed": 2}
    exact = exact_oracle(r.params, path)
    other = exact_oracle(r.params, path[::-1].copy())
    mixture = MixturePolicy(r.params, [exact, other], [0.3, 0.7])
    return {
        "mean_field_costs": _per_type(r, lambda s: mean_field_costs(policy, r.params, path, type_index=s, **kw)),
        "oracle_gap": oracle_gap(policy, r.params, path, **kw),
        "exact_cdm": r.back(exact_cdm(exact)),
        "mixture exact_cdm": r.back(exact_cdm(mixture)),
        "mixture_cdm": r.back(mixture_cdm([0.5, 0.5], [exact_cdm(exact), exact_cdm(other)])),
    }


def _fictitious_play(r: Relabelling, agents_relabelled, fast_solver) -> dict:
    from minlqg_env.learning import fictitious_play

    agents_relabelled(r)
    result = fictitious_play(
        r.params, "exact", 2, progress=False, n_agents=N_AGENTS, n_steps=N_STEPS, episodes=1, gap_copies=4, seed=0
    )
    rows = []
    for row in result.history:
        row = {key: value for key, value in row.items() if "seconds" not in key}
        for key in ("cdm", "cdm_exact"):
            row[key] = None if row[key] is None else r.back(row[key])
        rows.append(row)
    return {"history": rows, "equilibrium_cdm": r.back(result.equilibrium_cdm), "weights": result.policy.weights}


def _shaping(r: Relabelling) -> dict:
    from minlqg_env.shaping import TerminalPotential, terminal_potential

    types = _mixed_types(r.k, N_AGENTS)
    x = _states(r.game, N_AGENTS)
    potential = TerminalPotential(r.params, N_STEPS, r.labels(types))
    return {
        "per agent": [potential(x, step) for step in range(N_STEPS + 1)],
        "one type": _per_type(r, lambda s: TerminalPotential(r.params, N_STEPS, s)(x, 2)),
        "terminal_potential": _per_type(r, lambda s: terminal_potential(r.params, s, N_STEPS)),
    }


def _suite(r: Relabelling) -> dict:
    from minlqg_env.suite.catalog import solve_game

    records, ref = solve_game(r.params, n_starts=0, n_random=0)
    cdms = [r.back(rec.array) for rec in records]
    order = sorted(range(len(records)), key=lambda i: cdms[i].ravel().round(4).tolist())
    return {
        "equilibria": [cdms[i] for i in order],
        "costs": [records[i].cost for i in order],
        "reference": cdms[ref],
    }


def _best_response_env(r: Relabelling, agents_relabelled) -> dict:
    from minlqg_env.best_response_env import BestResponseEnv
    from minlqg_env.mean_field import single_type_game
    from minlqg_env.policies import MFGExpert

    agents_relabelled(r)
    actions = np.linspace(-3.0, 3.0, N_STEPS * r.game.m).reshape(N_STEPS, r.game.m)

    def episode(env: Any) -> list:
        obs, info = env.reset(seed=5)
        out = [r.back_obs(obs), info]
        for u in actions:
            obs, reward, terminated, truncated, info = env.step(u)
            out += [r.back_obs(obs), reward, terminated, info]
        return out + [env.x]

    lam = r.to_types(_cdm(r.game))
    expert = MFGExpert(r.params, equilibrium=gibbs_equilibrium(r.params))
    return {
        "mean field": _per_type(r, lambda s: episode(BestResponseEnv(r.params, lam, n_steps=N_STEPS, type_index=s))),
        "finite": _per_type(
            r, lambda s: episode(BestResponseEnv(r.params, expert, n_agents=N_AGENTS, n_steps=N_STEPS, type_index=s))
        ),
        "single_type_game": _per_type(r, lambda s: single_type_game(r.params, s).to_dict()),
    }


def _sb3_best_response(r: Relabelling) -> dict:
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    path = _grid_path(r.game)

    def run(s: int) -> list:
        env = BestResponseVecEnv(r.params, path, copies=3, n_steps=N_STEPS, type_index=s, seed=1, shaping=True)
        out = [r.back_obs(env.reset())]
        for u in np.linspace(-0.5, 0.5, N_STEPS):
            env.step_async(np.full((3, r.game.m), u))
            obs, rewards, *_ = env.step_wait()
            out += [r.back_obs(obs), rewards]
        return out

    return {"types": _per_type(r, run)}


def _policies(r: Relabelling, fast_solver) -> dict:
    from minlqg_env.learning.fictitious_play import initial_policy
    from minlqg_env.policies import (
        BestResponsePolicy,
        DestinationPolicy,
        GreedyLQR,
        LQRCommit,
        MFGExpert,
        MixturePolicy,
        RandomPolicy,
        ZeroControl,
        all_baselines,
        make_baseline,
    )
    from minlqg_env.policies.distilled import feature_columns

    obs, _ = _observations(r)
    obs = r.to_obs(obs)
    eq = gibbs_equilibrium(r.params)
    br = BestResponsePolicy(r.params, _grid_path(r.game))
    policies = {
        "mfg-expert": MFGExpert(r.params, equilibrium=eq),
        "mfg-expert (solved)": MFGExpert(r.params),
        "lqr-commit": LQRCommit(r.params, equilibrium=eq),
        "greedy-lqr": GreedyLQR(r.params, equilibrium=eq),
        "destination": DestinationPolicy(r.params, 2),
        "best-response": br,
        "zero": ZeroControl(r.params),
        "random": RandomPolicy(r.params, seed=3),
        "mixture": MixturePolicy(r.params, [br, DestinationPolicy(r.params, 0)], [0.45, 0.55]),
        "make_baseline": make_baseline("greedy-lqr", r.params, equilibrium=eq),
        "initial_policy": initial_policy(r.params, "destination-1"),
        **{f"all_baselines {name}": p for name, p in all_baselines(r.params).items()},
    }
    out = {name: list(p.predict(obs, deterministic=True)) for name, p in policies.items()}
    out["feature_columns"] = feature_columns(r.params, True)
    return out


def _dynamics(r: Relabelling, agents_relabelled) -> dict:
    from minlqg_env.core import population_dynamics
    from minlqg_env.dynamics import PopulationDynamics
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.wrappers import ObservationScaling

    agents_relabelled(r)
    N, m = N_AGENTS, r.game.m
    x, z = r.to_agents(_states(r.game, N)), r.to_agents(_states(r.game, N, seed=12))
    u0 = np.linspace(-2.0, 2.0, N * m).reshape(N, m)
    u = r.to_agents(u0)
    xbar = r.game.initial_mean + 0.2
    out: dict[str, Any] = {}
    for name, dyn in (("PopulationDynamics", PopulationDynamics(r.params, N, 0.1)),
                      ("population_dynamics", population_dynamics(r.params, N, N_STEPS))):  # fmt: skip
        out[name] = {
            "types": r.back_agents(np.asarray(r.perm)[dyn.type_index]),
            "step": r.back_agents(dyn.step(x, u, z)),
            "running": [r.back_agents(part) for part in dyn.running_cost_parts(x, xbar, u)],
            "terminal": [r.back_agents(part) for part in dyn.terminal_cost(x)],
            "initial": r.back_agents(dyn.sample_initial(_AgentRows(np.random.default_rng(4), r))),
        }
    try:
        import torch

        from minlqg_env.integrations.torchrl.dynamics import TorchDynamics
    except ImportError:  # pragma: no cover - the dev install has torch
        pass
    else:
        td = TorchDynamics(PopulationDynamics(r.params, N, 0.1))
        tx, tu, tz = (torch.tensor(a[None]) for a in (x, u, z))
        back = lambda t: r.back_agents(t.numpy()[0])  # noqa: E731
        out["TorchDynamics"] = {
            "step": back(td.step(tx, tu, tz)),
            "running": [back(p) for p in td.running_cost_parts(tx, td.mean(tx), tu)],
            "terminal": [back(p) for p in td.terminal_cost(tx)],
        }

    env = MinLQGEnv(r.params, n_agents=N, n_steps=N_STEPS)
    episode = [r.back_agents(r.back_obs(env.reset_arrays(seed=4))), r.back_agents(np.asarray(r.perm)[env.type_index])]
    for step in range(N_STEPS):
        obs, rewards, terminated, infos = env.step_arrays(r.to_agents(np.roll(u0, step, axis=0)))
        episode += [r.back_agents(r.back_obs(obs)), r.back_agents(rewards), terminated]
        episode.append({key: r.back_agents(value) for key, value in infos.items()})
    out["MinLQGEnv"] = episode
    layout = ObservationLayout.from_params(r.params)
    out["ObservationLayout"] = [layout.n, layout.k, layout.dim]
    out["ObservationScaling"] = [
        ObservationScaling.from_params(r.params).to_dict(),
        ObservationScaling.resolve(None, r.params).to_dict(),
    ]
    return out


def _training(r: Relabelling) -> dict:
    from minlqg_env.training.defaults import entropy_target, exploration_log_std, game_scaled, noise_std
    from minlqg_env.training.games import load_game

    hp = {"log_std_init": None, "target_entropy": None, "ent_coef_init": None, "action_noise": None}
    out = {
        "exploration_log_std": exploration_log_std(r.params, 50.0),
        "noise_std": noise_std(r.params, 50.0, 0.5),
        "entropy_target": entropy_target(r.params, 50.0, 0.35),
        **{f"game_scaled {algo}": game_scaled(algo, hp, r.params, 50.0, N_STEPS) for algo in ("ppo", "sac", "td3")},
        "load_game": [
            load_game(overrides={"Q": 3.0, "horizon": 1.2}, base=r.params).types[p].__repr__() for p in r.inv
        ],
    }
    try:
        with warnings.catch_warnings():  # BenchMARL's imports warn of deprecations
            warnings.simplefilter("ignore", DeprecationWarning)
            from minlqg_env.integrations.benchmarl.task import default_reward_scale
    except ImportError:  # pragma: no cover - BenchMARL is optional
        pass
    else:
        out["default_reward_scale"] = default_reward_scale(r.params)
    return out


def _testing(r: Relabelling, agents_relabelled, fast_solver) -> dict:
    from minlqg_env.policies import GreedyLQR, MFGExpert
    from minlqg_env.testing import InconclusiveError, assert_near_equilibrium, assert_not_worse

    agents_relabelled(r)
    eq = gibbs_equilibrium(r.params)
    settings = {"n_agents": N_AGENTS, "n_steps": N_STEPS, "episodes": 2, "seed": 3}
    try:  # bounds that fail (the report of a pass is evaluate's): the verdict lines name aggregate intervals (the
        # exploitability's, the worst CDM entry's with its binomial half-width); the table's CDM row is per type
        assert_near_equilibrium(
            MFGExpert(r.params, equilibrium=eq), r.params, max_exploitability=1e-9, max_cdm_error=1e-9,
            max_episodes=2, **settings,
        )  # fmt: skip
        verdicts = ["passed"]
    except (AssertionError, InconclusiveError) as exc:
        verdicts = [type(exc).__name__, *(line for line in str(exc).splitlines() if line.startswith("  - "))]
    worse = assert_not_worse(MFGExpert(r.params, equilibrium=eq), GreedyLQR(r.params, equilibrium=eq), r.params,
                             **settings)  # fmt: skip
    return {"assert_near_equilibrium": verdicts, "assert_not_worse": _report(r, worse)}


#: ``{case: (runner, fixtures it needs, games, tolerance)}``: the tolerance is ``atol`` and ``rtol = max(atol, 1e-9)``
#: (the searches, which stop at ``max |F(L) - L| <= 1e-6``, 1e-6; the others a few ulps of their sums)
CASES: dict[str, tuple[Callable[..., dict], tuple[str, ...], tuple[str, ...], float]] = {
    "mfg.choice_map": (_choice_map, (), tuple(GAMES), 1e-12),
    "mfg.mean_path": (_mean_path, (), tuple(GAMES), 1e-12),
    "mfg.riccati": (_riccati, (), tuple(GAMES), 1e-12),
    "mfg.best_response": (_best_response, (), tuple(GAMES), 1e-12),
    "mfg.equilibria": (_equilibria, (), tuple(GAMES), 1e-6),
    "evaluation.expected_value": (_expected_value, (), tuple(GAMES), 1e-12),
    "evaluation.evaluate": (_evaluate, ("agents_relabelled",), tuple(GAMES), 1e-9),
    "learning.oracles": (_oracles, (), tuple(GAMES), 1e-9),
    "learning.fictitious_play": (_fictitious_play, ("agents_relabelled", "fast_solver"), ("types-3",), 1e-9),
    "shaping": (_shaping, (), tuple(GAMES), 1e-12),
    "suite.solve_game": (_suite, (), ("mixed-2",), 1e-6),  # (types-3: test_the_suite_stores_the_equilibria_...)
    "best_response_env": (_best_response_env, ("agents_relabelled",), tuple(GAMES), 1e-9),
    "sb3.BestResponseVecEnv": (_sb3_best_response, (), tuple(GAMES), 1e-9),
    "policies": (_policies, ("fast_solver",), tuple(GAMES), 1e-9),
    "dynamics and env": (_dynamics, ("agents_relabelled",), tuple(GAMES), 1e-9),
    "training": (_training, (), tuple(GAMES), 0.0),
    "testing": (_testing, ("agents_relabelled", "fast_solver"), ("types-3",), 1e-9),
}


# ------------------------------------------------------------------------------------------ the comparison
def _differences(a: Any, b: Any, atol: float, where: str = "") -> list[str]:
    """Where ``a`` and ``b`` differ beyond ``atol`` and ``rtol = max(atol, 1e-9)`` (recursively; strings, ints and
    booleans exactly)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{where}: keys {sorted(set(a) ^ set(b))}"]
        return [d for key in a for d in _differences(a[key], b[key], atol, f"{where}.{key}")]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return [f"{where}: lengths {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _differences(x, y, atol, f"{where}[{i}]")]
    if a is None or b is None or isinstance(a, (str, bytes, bool)) or isinstance(b, (str, bytes, bool)):
        return [] if a == b else [f"{where}: {a!r} != {b!r}"]
    x, y = np.asarray(a), np.asarray(b)
    if x.shape != y.shape:
        return [f"{where}: shapes {x.shape} != {y.shape}"]
    if x.dtype.kind in "iub" and y.dtype.kind in "iub":
        return [] if np.array_equal(x, y) else [f"{where}: {x.tolist()} != {y.tolist()}"]
    x, y = x.astype(float), y.astype(float)
    if np.allclose(x, y, rtol=max(atol, 1e-9), atol=atol, equal_nan=True):
        return []
    gap = np.nanmax(np.abs(x - y)) if x.size else 0.0
    return [f"{where}: differ by up to {gap:.3g} (original {np.ravel(x)[:6]} vs relabelled {np.ravel(y)[:6]})"]


def _run(case: str, name: str, perm: tuple[int, ...], request: pytest.FixtureRequest) -> dict:
    runner, fixtures, _, _ = CASES[case]
    return runner(Relabelling(game(name), perm), *(request.getfixturevalue(f) for f in fixtures))


@pytest.mark.parametrize(
    "case, name", [pytest.param(case, name, id=f"{case}-{name}") for case in CASES for name in CASES[case][2]]
)
def test_relabelling_the_types_permutes_every_per_type_output_and_keeps_every_aggregate(case, name, request):
    params = game(name)
    perm = PERMUTATIONS[params.k]
    relabelled = Relabelling(params, perm).params
    assert relabelled != params and sorted(relabelled.fractions) == sorted(params.fractions)
    original = _run(case, name, tuple(range(params.k)), request)
    permuted = _run(case, name, perm, request)
    problems = _differences(original, permuted, CASES[case][3])
    assert not problems, f"{case} on {name} with its types listed as {perm}:\n" + "\n".join(problems[:12])


def test_the_suite_stores_the_equilibria_of_every_labelling_of_types_3():
    """``info("types-3")``: the stored equilibria are those of the game with its types in any order."""
    from minlqg_env.suite import info
    from minlqg_env.suite.catalog import solve_game

    stored = info("types-3")
    for perm in ((2, 0, 1),):
        r = Relabelling(game("types-3"), perm)
        records, ref = solve_game(r.params, n_starts=0, n_random=0)
        assert len(records) == stored.n_equilibria
        assert np.allclose(r.back(records[ref].array), stored.equilibria[stored.reference].array, atol=1e-6)
        assert math.isclose(records[ref].cost, stored.equilibrium_cost, rel_tol=1e-8)


def test_the_relabelling_moves_every_type_and_its_conversions_invert():
    for name in GAMES:
        params = game(name)
        r = Relabelling(params, PERMUTATIONS[params.k])
        assert all(r.params.types[j] == params.types[p] for j, p in enumerate(r.perm))
        assert all(r.params.types[s] != params.types[s] for s in range(params.k)), "a type kept its index"
        cdm = _cdm(params)
        assert np.array_equal(r.back(r.to_types(cdm)), cdm) and not np.array_equal(r.to_types(cdm), cdm)
        x = _states(params, N_AGENTS)
        assert np.array_equal(r.back_agents(r.to_agents(x)), x) and not np.array_equal(r.to_agents(x), x)
        obs, types = _observations(r)
        moved = r.to_obs(obs)
        assert np.array_equal(r.back_obs(moved), obs)
        assert np.array_equal(ObservationLayout.from_params(params).split(moved)[3], r.labels(types))


def test_a_mislabelled_run_differs():
    """The oracle is not vacuous: relabelling the game but not the inputs (the CDM's rows, the learner's
    ``type_index``, the agents' numbers) changes the outputs of the per-type cases."""
    params = game("two-types")
    wrong = _Mislabelled(params, (0, 1), Relabelling(params, (1, 0)).params)
    for runner in (_choice_map, _best_response, _shaping, _oracles, _expected_value):
        assert _differences(runner(Relabelling(params, (0, 1))), runner(wrong), 1e-12), runner.__name__


# ------------------------------------------------------------------------------------------ completeness
#: the public callables (``module:qualname``) each case covers
COVERED: dict[str, str] = {
    "minlqg_env.mfg.equilibrium:choice_map": "mfg.choice_map",
    "minlqg_env.mfg.mean_path:mean_path": "mfg.mean_path",
    "minlqg_env.mfg.mean_path:as_mean_path": "mfg.mean_path",
    "minlqg_env.mfg.mean_path:validate_cdm": "mfg.mean_path",
    "minlqg_env.mean_field:mean_path_on_grid": "mfg.mean_path",
    "minlqg_env.mfg.riccati:stacked_matrices": "mfg.riccati",
    "minlqg_env.mfg.riccati:aux_riccati": "mfg.riccati",
    "minlqg_env.mfg.riccati:AuxRiccati.__init__": "mfg.riccati",
    "minlqg_env.mfg.best_response:best_response": "mfg.best_response",
    "minlqg_env.mfg.best_response:BestResponse.__init__": "mfg.best_response",
    "minlqg_env.mfg.equilibrium:solve_equilibrium": "mfg.equilibria",
    "minlqg_env.mfg.equilibrium:find_equilibria": "suite.solve_game",
    "minlqg_env.mfg.equilibrium:default_starts": "mfg.equilibria",
    "minlqg_env.mfg.equilibrium:Equilibrium.__init__": "mfg.equilibria",
    "minlqg_env.evaluation:expected_value": "evaluation.expected_value",
    "minlqg_env.suite.catalog:mean_field_cost": "evaluation.expected_value",
    "minlqg_env.evaluation:evaluate": "evaluation.evaluate",
    "minlqg_env.evaluation:expert_cost": "evaluation.evaluate",
    "minlqg_env.evaluation:finite_n_study": "evaluation.evaluate",
    "minlqg_env.learning.oracles:mean_field_costs": "learning.oracles",
    "minlqg_env.learning.oracles:oracle_gap": "learning.oracles",
    "minlqg_env.learning.oracles:exact_oracle": "learning.oracles",
    "minlqg_env.mean_field:MeanFieldAgents.__init__": "learning.oracles",
    "minlqg_env.learning.fictitious_play:fictitious_play": "learning.fictitious_play",
    "minlqg_env.learning.fictitious_play:FictitiousPlay.__init__": "learning.fictitious_play",
    "minlqg_env.learning.fictitious_play:initial_policy": "policies",
    "minlqg_env.shaping:TerminalPotential.__init__": "shaping",
    "minlqg_env.shaping:terminal_potential": "shaping",
    "minlqg_env.suite.catalog:solve_game": "suite.solve_game",
    "minlqg_env.best_response_env:BestResponseEnv.__init__": "best_response_env",
    "minlqg_env.mean_field:single_type_game": "best_response_env",
    "minlqg_env.integrations.sb3.best_response:BestResponseVecEnv.__init__": "sb3.BestResponseVecEnv",
    "minlqg_env.policies.base:ObservationPolicy.__init__": "policies",
    "minlqg_env.policies.expert:MFGExpert.__init__": "policies",
    "minlqg_env.policies.best_response:BestResponsePolicy.__init__": "policies",
    "minlqg_env.policies.best_response:DestinationPolicy.__init__": "policies",
    "minlqg_env.policies.mixture:MixturePolicy.__init__": "policies",
    "minlqg_env.policies.registry:make_baseline": "policies",
    "minlqg_env.policies.registry:all_baselines": "policies",
    "minlqg_env.policies.simple:RandomPolicy.__init__": "policies",
    "minlqg_env.policies.distilled:feature_columns": "policies",
    "minlqg_env.dynamics:PopulationDynamics.__init__": "dynamics and env",
    "minlqg_env.core:population_dynamics": "dynamics and env",
    "minlqg_env.core:ObservationLayout.from_params": "dynamics and env",
    "minlqg_env.env:MinLQGEnv.__init__": "dynamics and env",
    "minlqg_env.wrappers:ObservationScaling.from_params": "dynamics and env",
    "minlqg_env.wrappers:ObservationScaling.resolve": "dynamics and env",
    "minlqg_env.training.defaults:exploration_log_std": "training",
    "minlqg_env.training.defaults:noise_std": "training",
    "minlqg_env.training.defaults:entropy_target": "training",
    "minlqg_env.training.defaults:game_scaled": "training",
    "minlqg_env.training.games:load_game": "training",
    "minlqg_env.integrations.benchmarl.task:default_reward_scale": "training",
    "minlqg_env.testing:assert_near_equilibrium": "testing",
    "minlqg_env.testing:assert_not_worse": "testing",
}

EXEMPT = {
    **{
        f"minlqg_env.integrations.rllib.{name}": "RLlib (not installed in the dev environment; tests/test_rllib.py)"
        for name in ("config:ppo_config", "env:env_config", "policy:RLlibPolicy.__init__")
    },
    "minlqg_env.suite.catalog:game_hash": "the hash of the game file: the order of the types is part of the file",
    "minlqg_env.suite.catalog:short_hash": "the hash of the game file (game_hash)",
    "minlqg_env.core:checked_arguments": "argument checks, no per-type output",
    "minlqg_env.core:checked_type_index": "a range check of type_index (every BestResponseEnv case passes through it)",
    "minlqg_env.wrappers:ObservationScaling.require_game": "a check of (n, k), which relabelling keeps",
    "minlqg_env.learning.fictitious_play:LearningResult.__init__": "a record of fictitious_play's run (a case here)",
    "minlqg_env.learning.distill:distill": "a torch training; its samples are population_samples'",
    "minlqg_env.learning.distill:population_samples": "MinLQGEnv's rollout of a policy (both cases here), recorded",
    "minlqg_env.policies.distilled:DistilledPolicy.__init__": "a trained network's weights (tests/test_distill.py)",
    "minlqg_env.policies.distilled:DistilledPolicy.from_manifest": "reads a saved DistilledPolicy",
    "minlqg_env.integrations.sb3.policy:SB3Policy.__init__": "a trained SB3 model's weights",
    "minlqg_env.integrations.sb3.best_response_policy:SB3BestResponse.__init__": "trained SB3 models, one per type",
    "minlqg_env.integrations.sb3.callbacks:ExploitabilityCallback.__init__": "scores through evaluate (a case here) "
    "during an SB3 training",
    "minlqg_env.integrations.sb3.env:MinLQGVecEnv.__init__": "MinLQGEnv (a case here) under SuperSuit's vector "
    "wrapper, whose copies' seeds the agents' relabelling does not reach",
    "minlqg_env.integrations.torchrl.env:MinLQGTorchEnv.__init__": "TorchDynamics (in the 'dynamics and env' case) "
    "with torch's generator, which the agents' relabelling does not reach",
    "minlqg_env.integrations.torchrl.policy:TorchRLPolicy.__init__": "a trained TorchRL model's weights",
    "minlqg_env.integrations.benchmarl.callbacks:ExploitabilityCurve.__init__": "BenchMARL, scores through evaluate",
    "minlqg_env.integrations.benchmarl.callbacks:evaluation_metrics": "BenchMARL, scores through evaluate",
    "minlqg_env.integrations.benchmarl.task:TaskConfig.__init__": "BenchMARL's config record",
    "minlqg_env.benchmark.marl:exploration_scale_mapping": "BenchMARL's name of exploration_log_std (a case here)",
    "minlqg_env.integrations.benchmarl.task:task": "BenchMARL's task of a game (default_reward_scale is a case)",
    "minlqg_env.commands.game_options:policy_game_problem": "a command-line check of a policy's game",
    "minlqg_env.commands.game_options:game_from_args": "command-line parsing into load_game (a case here)",
    "minlqg_env.commands.game_options:scoring_game": "command-line parsing into load_game (a case here)",
    "minlqg_env.commands.train:config_from_args": "command-line parsing into a TrainConfig",
    "minlqg_env.plots.environment:draw_population": "a figure",
    "minlqg_env.plots.paper:figure_distribution": "a figure",
    "minlqg_env.plots.paper:figure_density_evolution": "a figure",
    "minlqg_env.plots.paper:plot_density_evolution": "a figure",
    "minlqg_env.plots.paper:plot_distribution": "a figure",
    "minlqg_env.plots.training:plot_comparison": "a figure",
}


def _takes_a_game(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
    return any(a.arg == "params" or (a.annotation is not None and "MinLQGParams" in ast.unparse(a.annotation))
               for a in args)  # fmt: skip


def _public_callables_taking_a_game() -> set[str]:
    """``module:qualname`` of every public function and method (``__init__`` included) with a ``params`` argument
    or one annotated ``MinLQGParams``, or a dataclass with a ``params`` field, read with ``ast`` (no imports)."""
    found = set()
    for module, tree in public_modules(PACKAGE):
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
                if _takes_a_game(node):
                    found.add(f"{module}:{node.name}")
            if not isinstance(node, ast.ClassDef) or node.name.startswith("_"):
                continue
            methods = [f for f in node.body if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))]
            for f in methods:
                if (not f.name.startswith("_") or f.name == "__init__") and _takes_a_game(f):
                    found.add(f"{module}:{node.name}.{f.name}")
            fields = {s.target.id for s in node.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)}
            if "params" in fields and not any(f.name == "__init__" for f in methods):
                found.add(f"{module}:{node.name}.__init__")  # a dataclass field
    return found


def test_every_public_callable_taking_a_game_has_a_case():
    found = _public_callables_taking_a_game()
    assert len(found) > 60, sorted(found)
    assert set(COVERED.values()) <= set(CASES), sorted(set(COVERED.values()) - set(CASES))
    assert not set(COVERED) & set(EXEMPT), sorted(set(COVERED) & set(EXEMPT))
    missing = found - set(COVERED) - set(EXEMPT)
    assert not missing, (
        f"public callables taking a game with no case in COVERED (or reason in EXEMPT): {sorted(missing)}"
    )
    stale = (set(COVERED) | set(EXEMPT)) - found
    assert not stale, f"COVERED/EXEMPT name callables that no longer take a game: {sorted(stale)}"
