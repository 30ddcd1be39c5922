"""No input aliasing: a public call never keeps, nor writes into, an array its caller passed in.

The output side is ``tests/test_aliasing.py`` (what a call returns never shares memory with the library's
state); this is the input side. Each consumer of :data:`CONSUMERS` is a short, deterministic session: it
builds its input arrays with ``inputs(...)`` (numpy arrays of the dtype the callee keeps without a conversion,
float64 or int64, so that a missing ``.copy()`` really aliases), makes the public call(s), calls ``handoff()``
and goes on using what the call returned (a policy's ``predict``, a path at some times, an environment's
steps, the fields of a dataclass); it returns what it computed. The session runs twice:

* once as the reference: at each ``handoff()`` the caller's arrays must still equal the copies taken before
  the call, and still be writable (the callee did not write into them, nor freeze them);
* once scribbling: at each ``handoff()`` garbage is written into every input array (``_scribble`` of
  ``tests/test_aliasing.py``); everything the session computes afterwards must equal the reference's (the
  callee kept a private copy). An exception of the later calls is recorded as a value, so that it shows as
  a difference.

A consumer marked ``xfail(strict=True)`` in :data:`KNOWN` is a real aliasing of the library today, kept so
that the test says when it is fixed. :func:`test_every_array_constructor_is_a_consumer_or_exempt` lists (by
``ast``) the public constructors that take an array (a parameter or dataclass field annotated ``np.ndarray``)
and requires each to be a consumer here or to have a reason in :data:`EXEMPT`.
"""

from __future__ import annotations

import ast
import copy
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from games import planar, three_destinations, two_types
from helpers import public_modules, same
from test_aliasing import _scribble, _untimed

TWO = two_types()
PLANAR = planar()
THREE = three_destinations()
CDM_TWO = [[0.2, 0.5, 0.3], [0.6, 0.1, 0.3]]  # (k, l) = (2, 3) of two_types


def _times(params, count: int = 7) -> np.ndarray:
    return np.linspace(0.0, params.horizon, count)


class _Inputs:
    """The caller's side: ``inputs(*arrays)`` registers arrays (their copies are taken now); ``handoff()``
    checks that the call(s) since left them untouched and writable, then (scribbling) writes garbage in them."""

    def __init__(self, scribble: bool) -> None:
        self.scribble = scribble
        self.pending: list[tuple[np.ndarray, np.ndarray]] = []

    def __call__(self, *arrays: np.ndarray) -> Any:
        for a in arrays:
            assert isinstance(a, np.ndarray) and a.flags.writeable
            self.pending.append((a, a.copy()))
        return arrays[0] if len(arrays) == 1 else arrays

    def handoff(self) -> None:
        for i, (a, before) in enumerate(self.pending):
            assert same(a, before), f"input array {i} was written into by the call: {before} became {a}"
            assert a.flags.writeable, f"input array {i} was made read-only by the call (the callee keeps it)"
        if self.scribble:
            _scribble([a for a, _ in self.pending])
        self.pending = []


def _value(fn: Callable[[], Any]) -> Any:
    """``fn()``, or the exception it raises as a value (so that a kept, scribbled input shows as a difference)."""
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - any failure after scribbling is a difference
        return ("raised", type(exc).__name__, str(exc))


def _obs(params, n_agents: int = 5) -> np.ndarray:
    from minlqg_env.env import MinLQGEnv

    return MinLQGEnv(params, n_agents=n_agents, n_steps=3).reset_arrays(seed=0)


# ------------------------------------------------------------------------------------------ consumers
def _sampled_path(inputs, times_array: bool = False):
    from minlqg_env.mfg.mean_path import as_mean_path

    out = []
    for times in ([0.0, 0.3, 0.9, 1.5], [0.0, 0.5, 1.0, 1.5]):  # non-uniform, then uniform (the path keeps a grid)
        v = inputs(np.array([[0.4], [-1.0], [2.0], [0.5]]))
        t = inputs(np.array(times)) if times_array else tuple(times)  # a tuple of floats: converted, a copy
        path = as_mean_path(TWO, (t, v))
        inputs.handoff()
        out += [_value(lambda p=path: p(_times(TWO))), path.knots, path.on_grid(3), path.on_grid(5)]
    return out


def _grid_values_path(inputs):
    from minlqg_env.mfg.mean_path import as_mean_path

    values = inputs(np.array([[0.3, -0.2], [1.0, 0.5], [2.0, -1.0], [0.0, 1.5], [-1.0, 2.0]]))
    path = as_mean_path(PLANAR, values)
    inputs.handoff()
    return [path(_times(PLANAR)), path.on_grid(4), path.on_grid(3), path.knots]


def _cdm_path(inputs):
    from minlqg_env.mfg.mean_path import as_mean_path

    cdm = inputs(np.array(CDM_TWO))
    path = as_mean_path(TWO, cdm)
    inputs.handoff()
    return [path(_times(TWO)), path.cdm, path.per_type(_times(TWO))]


def _population_array_path(inputs):
    from minlqg_env.mfg.mean_path import as_mean_path

    values = inputs(np.array([[0.3, -0.2], [1.0, 0.5], [2.0, -1.0], [0.0, 1.5], [-1.0, 2.0]]))
    path = as_mean_path(PLANAR, values, n_steps=4)
    inputs.handoff()
    return [path.on_grid(4), path(_times(PLANAR)), path.on_grid(2)]


def _population_cdm_path(inputs):
    from minlqg_env.mfg.mean_path import as_mean_path

    cdm = inputs(np.array(CDM_TWO))
    path = as_mean_path(TWO, cdm, n_steps=3)
    inputs.handoff()
    return [path.on_grid(3), path(_times(TWO)), path.cdm]


def _mean_path(inputs):
    from minlqg_env import mfg

    cdm = inputs(np.array([0.2, 0.3, 0.5]))  # k = 1: a flat vector of l probabilities
    path = mfg.mean_path(THREE, cdm)
    inputs.handoff()
    return [path(_times(THREE)), path.cdm, path.per_type(0.5)]


def _planar_matrices() -> dict[str, np.ndarray]:
    t = PLANAR.types[0]
    return {name: np.array(getattr(t, name)) for name in ("A", "B", "sigma", "Q", "R", "M")}


def _agent_type(inputs):
    from minlqg_env.params import AgentType

    mats = _planar_matrices()
    inputs(*mats.values())
    t = AgentType(**mats)
    inputs.handoff()
    return [t.A, t.B, t.sigma, t.Q, t.R, t.M, t.BRinvBt, t.assumption1_eta(), t == PLANAR.types[0], hash(t)]


def _params(inputs):
    from minlqg_env.params import AgentType, MinLQGParams

    dest, mean, cov, fractions = inputs(
        np.array([[3.0, 0.5], [-2.0, 2.5], [-1.0, -3.0]]), np.array([0.3, -0.2]), np.array([[1.5, 0.6], [0.6, 0.7]]),
        np.array([1.0]),
    )  # fmt: skip
    p = MinLQGParams(
        types=(AgentType(**_planar_matrices()),),
        fractions=fractions,
        destinations=dest,
        initial_mean=mean,
        initial_cov=cov,
        horizon=1.0,
    )
    inputs.handoff()
    dest1, fr = inputs(np.array([-3.0, 0.5, 3.5]), np.array([0.7, 0.3]))  # n = 1: a flat list of destinations
    q = TWO.replace(destinations=dest1, fractions=fr)
    inputs.handoff()
    return [p.to_dict(), p == PLANAR, hash(p) == hash(PLANAR), p.type_counts(7), q.to_dict(), q == TWO]


def _best_response_policy(inputs):
    from minlqg_env.policies import BestResponsePolicy

    path = inputs(np.array([[0.4], [0.0], [-0.5], [1.0], [2.0]]))
    policy = BestResponsePolicy(TWO, path)
    inputs.handoff()
    flat = inputs(np.array([0.4, 0.0, -0.5, 1.0, 2.0]))  # n = 1: a flat path
    policy_flat = BestResponsePolicy(TWO, flat)
    inputs.handoff()
    obs = _obs(TWO)
    return [policy.mean_path, policy.predict(obs)[0], policy_flat.mean_path, policy_flat.predict(obs)[0]]


def _exact_oracle(inputs):
    from minlqg_env.learning.oracles import exact_oracle

    path = inputs(np.array([[0.3, -0.2], [1.0, 0.5], [2.0, -1.0]]))
    policy = exact_oracle(PLANAR, path)
    inputs.handoff()
    return [policy.mean_path, policy.predict(_obs(PLANAR))[0]]


def _mixture(inputs):
    from minlqg_env.policies import DestinationPolicy, MixturePolicy, make_baseline

    components = [make_baseline("zero", TWO), DestinationPolicy(TWO, 0), DestinationPolicy(TWO, 2)]
    out = []
    for w in ([2.0, 3.0, 0.0], [1.0, 1.0, 2.0]):  # unnormalised; with a dropped component, then all kept
        weights = inputs(np.array(w))
        policy = MixturePolicy(TWO, components, weights)
        inputs.handoff()
        obs = _obs(TWO, 6)
        out += [policy.weights, policy.predict(obs)[0], policy.assignment(np.array([0, 0, 0, 1, 1, 1]))]
    return out


def _br_env_session(env, inputs, steps: int = 3) -> list:
    out = [env.reset(seed=2), env.mean_path]
    for a in np.linspace(-150.0, 150.0, steps):  # past the action bound: the clip matters
        action = inputs(np.array([a]))
        out.append(env.step(action))
        inputs.handoff()
    return out + [env.x, env.mean_path]


def _br_env_array(inputs):
    from minlqg_env import BestResponseEnv

    path = inputs(np.array([[0.4], [-1.0], [2.0], [0.5]]))
    env = BestResponseEnv(TWO, population=path, n_steps=3, type_index=1)
    inputs.handoff()
    return _br_env_session(env, inputs)


def _br_env_cdm(inputs):
    from minlqg_env import BestResponseEnv

    cdm = inputs(np.array(CDM_TWO))
    env = BestResponseEnv(TWO, population=cdm, n_steps=3)
    inputs.handoff()
    return _br_env_session(env, inputs)


def _br_env_population_attribute(inputs):
    from minlqg_env import BestResponseEnv

    path = inputs(np.array([[0.4], [-1.0], [2.0], [0.5]]))
    env = BestResponseEnv(TWO, population=path, n_steps=3)
    inputs.handoff()
    return [env.population]


def _mean_field_agents(inputs):
    from minlqg_env.mean_field import MeanFieldAgents

    path = inputs(np.array([[0.4], [-1.0], [2.0], [0.5]]))
    agents = MeanFieldAgents(TWO, path, 1, 3, 3, 100.0)
    inputs.handoff()
    rng = np.random.default_rng(2)
    out = [agents.reset(rng), agents.path]
    for a in (-150.0, 20.0, 150.0):
        u = inputs(np.full((3, 1), a) + np.arange(3.0)[:, None])
        out.append(agents.step(u, rng))
        inputs.handoff()
    return out


def _step_arrays(inputs):
    from minlqg_env.env import MinLQGEnv

    out = []
    for params in (TWO, PLANAR):
        env = MinLQGEnv(params, n_agents=4, n_steps=3)
        out.append(env.reset_arrays(seed=1))
        for a in (-300.0, 5.0, 300.0):  # past the action bound: the clip matters
            u = inputs(np.linspace(-1.0, 1.0, 4 * params.m).reshape(4, params.m) * a)
            out.append(env.step_arrays(u))
            inputs.handoff()
            out += [env.x, env.state()]
    return out


def _best_response(inputs, times_array: bool = False):
    from minlqg_env import mfg

    x = np.array([[-1.0], [0.5], [2.0]])
    v = inputs(np.array([[0.4], [-1.0], [2.0], [0.5]]))
    t = inputs(np.array([0.0, 0.3, 0.9, 1.5])) if times_array else (0.0, 0.3, 0.9, 1.5)
    br = mfg.best_response(TWO, (t, v), 1)
    inputs.handoff()
    grid = inputs(np.array([[0.3, -0.2], [1.0, 0.5], [2.0, -1.0]]))
    br2 = mfg.best_response(PLANAR, grid)
    inputs.handoff()
    x2 = np.array([[-1.0, 0.5], [2.0, 0.0]])
    return [
        br.coefficients(0.4), br.control(0.4, x), br.value(0.4, x), br.choice_probabilities(0.4, x),
        br.mean_path(_times(TWO)), br2.control(0.2, x2), br2.value(0.2, x2), br2.mean_path(_times(PLANAR)),
    ]  # fmt: skip


def _choice_map(inputs):
    from minlqg_env import mfg

    cdm = inputs(np.array(CDM_TWO))
    F = mfg.choice_map(TWO, cdm, "gibbs")
    inputs.handoff()
    return [F]


def _equilibrium(inputs):
    from minlqg_env.evaluation import evaluate
    from minlqg_env.mfg import Equilibrium
    from minlqg_env.policies import make_baseline

    cdm = inputs(np.array(CDM_TWO))
    eq = Equilibrium(params=TWO, cdm=cdm, residual=0.0, method="gibbs")
    inputs.handoff()
    x = np.array([[-1.0], [0.5]])

    def report():
        r = evaluate(make_baseline("zero", TWO), TWO, n_agents=4, n_steps=3, episodes=1, seed=1, equilibrium=eq)
        return [r.equilibrium_cdm, r.cdm_error, r.equilibrium_mean_path]

    return [eq.cdm, _value(lambda: eq.mean_path(_times(TWO))), _value(lambda: eq.control(0.3, x)), _value(report)]


def _mean_field_cost(inputs):
    from minlqg_env.suite.catalog import mean_field_cost

    cdm = inputs(np.array(CDM_TWO))
    cost = mean_field_cost(TWO, cdm)
    inputs.handoff()
    return [cost]


def _terminal_potential(inputs):
    from minlqg_env.shaping import TerminalPotential

    types = inputs(np.array([0, 1, 1, 0], dtype=np.int64))
    pot = TerminalPotential(TWO, 3, types)
    inputs.handoff()
    x = np.array([[-1.0], [0.5], [2.0], [3.0]])
    return [pot(x, 0), pot(x, 2), pot(x, 3)]


def _terminal_potential_attribute(inputs):
    from minlqg_env.shaping import TerminalPotential

    types = inputs(np.array([0, 1, 1, 0], dtype=np.int64))
    pot = TerminalPotential(TWO, 3, types)
    inputs.handoff()
    return [pot.type_index]


def _observation_scaling(inputs):
    from minlqg_env.wrappers import ObservationScaling

    scaling = ObservationScaling.from_params(TWO)
    obs = inputs(_obs(TWO).astype(np.float32))  # float32: apply and invert convert nothing
    scaled = scaling.apply(obs)
    back = scaling.invert(scaled)
    inputs.handoff()
    return [scaled, back]


def _vec_env(inputs):
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    env = MinLQGVecEnv(TWO, n_agents=3, n_steps=2, copies=2, seed=3)
    out = [env.reset()]
    for a in (-0.5, 0.25, 2.0, -1.0):  # past an automatic reset
        env.step_async(inputs(np.linspace(-1.0, 1.0, 6).reshape(6, 1) * a))
        inputs.handoff()  # between step_async and step_wait: the vector env must hold its own copy
        out.append(env.step_wait())
    return out


def _br_vec_env(inputs):
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    env = BestResponseVecEnv(TWO, np.array([[0.4], [-1.0], [2.0]]), copies=3, n_steps=2, type_index=1, seed=3)
    out = [env.reset()]
    for a in (-0.5, 0.25, 2.0, -1.0):
        env.step_async(inputs(np.linspace(-1.0, 1.0, 3).reshape(3, 1) * a))
        inputs.handoff()
        out.append(env.step_wait())
    return out


def _torchrl_env(inputs):
    pytest.importorskip("torchrl")
    import torch

    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    E, N = 2, 3
    env = MinLQGTorchEnv(TWO, n_agents=N, n_steps=2, num_envs=E, seed=1)
    td, out = env.reset(), []
    for a in (-150.0, 0.5, 150.0):  # past the end: an automatic reset
        action = inputs(np.linspace(-1.0, 1.0, E * N).reshape(E, N, 1).astype(np.float32) * a)  # the spec's dtype
        step = env.step(td.set(("agents", "action"), torch.from_numpy(action)))
        inputs.handoff()
        nxt = step["next"]
        out.append({str(key): nxt[key].clone().numpy() for key in nxt.keys(True, True)})
        td = env.reset() if bool(nxt["done"].all()) else nxt.clone()
    return out


CONSUMERS: dict[str, Callable[[_Inputs], list]] = {
    "as_mean_path (times, values)": _sampled_path,
    "as_mean_path (times, values), times an array": functools.partial(_sampled_path, times_array=True),
    "as_mean_path (values on the grid)": _grid_values_path,
    "as_mean_path (cdm)": _cdm_path,
    "as_mean_path (population array, n_steps)": _population_array_path,
    "as_mean_path (population cdm, n_steps)": _population_cdm_path,
    "mean_path": _mean_path,
    "AgentType": _agent_type,
    "MinLQGParams": _params,
    "BestResponsePolicy": _best_response_policy,
    "exact_oracle": _exact_oracle,
    "MixturePolicy": _mixture,
    "BestResponseEnv (array population) and its step": _br_env_array,
    "BestResponseEnv (cdm population)": _br_env_cdm,
    "BestResponseEnv.population": _br_env_population_attribute,
    "MeanFieldAgents and its step": _mean_field_agents,
    "MinLQGEnv.step_arrays": _step_arrays,
    "best_response": _best_response,
    "best_response (times, values), times an array": functools.partial(_best_response, times_array=True),
    "choice_map": _choice_map,
    "Equilibrium and evaluate(equilibrium=)": _equilibrium,
    "mean_field_cost": _mean_field_cost,
    "TerminalPotential": _terminal_potential,
    "TerminalPotential.type_index": _terminal_potential_attribute,
    "ObservationScaling.apply and invert": _observation_scaling,
    "MinLQGVecEnv.step_async": _vec_env,
    "BestResponseVecEnv.step_async": _br_vec_env,
    "MinLQGTorchEnv.step (numpy actions)": _torchrl_env,
}

KNOWN: dict[str, str] = {}
"""Consumers that alias their caller's array today (real bugs, reported): ``xfail(strict=True)``."""


def _session(consumer: Callable[[_Inputs], list], scribble: bool) -> list:
    inputs = _Inputs(scribble)
    out = consumer(inputs)
    assert not inputs.pending, "the session registered inputs after its last handoff()"
    return copy.deepcopy(_untimed(out))  # wall-clock times (SB3's episode infos) are not compared


def _cases():
    for name in sorted(CONSUMERS):
        marks = [pytest.mark.xfail(strict=True, reason=KNOWN[name])] if name in KNOWN else []
        yield pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", list(_cases()))
def test_a_call_neither_writes_into_nor_keeps_its_callers_arrays(name):
    reference = _session(CONSUMERS[name], scribble=False)
    scribbled = _session(CONSUMERS[name], scribble=True)
    assert len(reference) == len(scribbled)
    changed = [i for i, (a, b) in enumerate(zip(reference, scribbled, strict=True)) if not same(a, b)]
    assert not changed, f"{name}: after writing into the caller's input arrays, values {changed} changed"


# ------------------------------------------------------------------------------------------ completeness
COVERED = {
    "minlqg_env.params.AgentType": "AgentType",
    "minlqg_env.params.MinLQGParams": "MinLQGParams",
    "minlqg_env.mean_field.MeanFieldAgents": "MeanFieldAgents and its step",
    "minlqg_env.mfg.equilibrium.Equilibrium": "Equilibrium and evaluate(equilibrium=)",
    "minlqg_env.shaping.TerminalPotential": "TerminalPotential",
}
"""The constructors the ``ast`` scan finds, by the consumer that covers each."""

EXEMPT = {
    "minlqg_env.core.AgentInfos": "built by the environments from the fresh info arrays of one step",
    "minlqg_env.dynamics.Discretisation": "built by the library from the game's read-only matrices",
    "minlqg_env.evaluation.EvaluationReport": "an output: built by evaluate from its own arrays",
    "minlqg_env.evaluation.FiniteNStudy": "an output: built by finite_n_study from its own arrays",
    "minlqg_env.learning.fictitious_play.LearningResult": "an output: built by fictitious_play",
    "minlqg_env.mfg.fokker_planck.FokkerPlanckSolution": "an output of the Fokker-Planck solver",
    "minlqg_env.mfg.particles.ParticleSolution": "an output of the particle solver",
    "minlqg_env.mfg.mean_path.MeanPath": "built by as_mean_path and mean_path (covered), not by callers",
    "minlqg_env.mfg.tables.HermiteTable": "a solver table, built from the solver's own arrays",
    "minlqg_env.mfg.voronoi.VoronoiCells": "a solver piece, built from the game's read-only arrays",
    "minlqg_env.plots.paper.FixedPointSweep": "an output of the figure sweep",
}
"""Constructors that take arrays only from the library itself (outputs, solver pieces), with the reason."""


def _array_constructors() -> set[str]:
    """``module.Class`` of every public class whose ``__init__`` has a parameter, or whose dataclass fields
    have a field, annotated with ``np.ndarray``."""
    found = set()
    for module, tree in public_modules(Path(__file__).resolve().parents[1] / "minlqg_env"):
        for node in tree.body:
            if not isinstance(node, ast.ClassDef) or node.name.startswith("_"):
                continue
            annotations = [s.annotation for s in node.body if isinstance(s, ast.AnnAssign)]
            for f in node.body:
                if isinstance(f, ast.FunctionDef) and f.name == "__init__":
                    annotations += [a.annotation for a in f.args.args + f.args.kwonlyargs if a.annotation]
            if any("ndarray" in ast.unparse(a) for a in annotations):
                found.add(f"{module}.{node.name}")
    return found


def test_every_array_constructor_is_a_consumer_or_exempt():
    found = _array_constructors()
    known = set(COVERED) | set(EXEMPT)
    assert not set(COVERED) & set(EXEMPT)
    assert not found - known, f"constructors taking arrays with no consumer (nor a reason in EXEMPT): {found - known}"
    assert not known - found, f"COVERED/EXEMPT name constructors that are not (or no longer) there: {known - found}"
    assert set(COVERED.values()) <= set(CONSUMERS)
