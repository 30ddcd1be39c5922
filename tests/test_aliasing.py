"""No aliasing: what a public call returns never shares memory with state the library keeps.

Each producer of :data:`PRODUCERS` is a short, deterministic session of calls (seeded) that passes every value
a call returns to ``record``. The session runs twice:

* once as the reference: ``record`` keeps a deep copy of each value as it is returned, and at the end the
  values themselves must still equal those copies (a later call must not rewrite an array returned earlier:
  a reused buffer);
* once scribbling: ``record`` writes garbage into every writable array (and tensor) of the value, at any depth
  of its dicts, lists, tuples and dataclass fields, and gives the session a pristine copy to go on with; every
  value returned afterwards must equal the reference's (an output that is a view of the environment's state,
  of a cache or of a buffer changes what comes later).

Read-only arrays (the game's parameters, a cached equilibrium's CDM) cannot be scribbled and pass. The
environments of ``tests/test_properties.py`` (the batched and dict APIs, ``BestResponseEnv``, TorchRL) are not
repeated here; these are the vectorised environments, the scores, the solver's objects and the policies.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from games import two_types
from helpers import same

from minlqg_env.params import MinLQGParams

TWO = two_types()
PAPER = MinLQGParams.paper()


def _zero_path(t):
    return np.zeros(1)


def _actions(n: int, steps: int) -> np.ndarray:
    return np.linspace(-2.0, 2.0, steps * n).reshape(steps, n, 1)


def _scribble(value: Any, depth: int = 0) -> None:
    """Write garbage into every writable array or tensor of ``value`` (dicts, sequences, dataclass fields)."""
    if depth > 4 or value is None or isinstance(value, (str, bytes, int, float, bool)):
        return
    if isinstance(value, np.ndarray):
        if value.flags.writeable and value.size:
            value[...] = 7 if value.dtype.kind in "iub" else -123.25
        return
    if hasattr(value, "fill_") and hasattr(value, "is_floating_point"):  # a torch tensor
        value.fill_(-123.25 if value.is_floating_point() else 7)
        return
    if isinstance(value, dict):
        for v in value.values():
            _scribble(v, depth + 1)
    elif isinstance(value, (list, tuple)):
        for v in value:
            _scribble(v, depth + 1)
    elif dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            _scribble(getattr(value, f.name), depth + 1)


_TIMING_KEYS = {"t", "timings"}  # wall-clock times (SB3's episode info, a report's timings): never reproducible


def _untimed(value: Any) -> Any:
    """``value`` without its wall-clock times: new containers around the same arrays (so aliasing is kept)."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in _TIMING_KEYS and "seconds" not in str(k)}
    if isinstance(value, (list, tuple)):
        return type(value)(_untimed(v) for v in value) if type(value) in (list, tuple) else value
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and hasattr(value, "timings"):
        return dataclasses.replace(value, timings={})
    return value


def _session(producer: Callable[[Callable[[Any], Any]], None], scribble: bool) -> tuple[list, list]:
    copies, live = [], []

    def record(value: Any) -> Any:
        value = _untimed(value)
        copies.append(copy.deepcopy(value))
        live.append(value)
        if scribble:
            _scribble(value)
            return copy.deepcopy(copies[-1])
        return value

    producer(record)
    return copies, live


# ------------------------------------------------------------------------------------------ producers
def _vec_env(record):
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    env = MinLQGVecEnv(TWO, n_agents=3, n_steps=2, copies=2, seed=3)
    record(env.reset())
    for u in _actions(6, 5):  # past an automatic reset: the terminal observations
        env.step_async(u)
        record(env.step_wait())


def _br_vec_env(record):
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    env = BestResponseVecEnv(TWO, _zero_path, copies=3, n_steps=2, type_index=1, seed=3, step_infos=True)
    record(env.reset())
    for u in _actions(3, 5):
        env.step_async(u)
        record(env.step_wait())


def _br_vec_env_shaped(record):
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    env = BestResponseVecEnv(TWO, _zero_path, copies=2, n_steps=2, seed=4, shaping=True)
    record(env.reset())
    for u in _actions(2, 5):
        env.step_async(u)
        record(env.step_wait())


def _mean_field_agents(record):
    from minlqg_env.mean_field import MeanFieldAgents

    agents = MeanFieldAgents(TWO, np.zeros((3, 1)), 1, 4, 2, 100.0)
    rng = np.random.default_rng(2)
    record(agents.reset(rng))
    for u in _actions(4, 2):
        record(agents.step(u, rng))


def _env_state(record):
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(TWO, n_agents=4, n_steps=3)
    record(env.reset_arrays(seed=1))
    record(env.x)
    record(env.state())
    for u in _actions(4, 3):
        record(env.step_arrays(u))
        record(env.x)
        record(env.state())


def _normalized_env(record):
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.wrappers import normalize

    env = normalize(MinLQGEnv(TWO, n_agents=3, n_steps=2))
    record(env.reset(seed=2))
    for u in _actions(3, 2):
        record(env.step({a: u[i] for i, a in enumerate(env.possible_agents)}))


def _evaluate(record):
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import make_baseline

    for name in ("lqr-commit", "lqr-commit"):  # the second with the equilibrium from the cache
        record(evaluate(make_baseline(name, PAPER), PAPER, n_agents=4, n_steps=3, episodes=2, seed=1))


def _finite_n(record):
    from minlqg_env.evaluation import finite_n_study
    from minlqg_env.policies import make_baseline

    for _ in range(2):
        record(finite_n_study(make_baseline("zero", PAPER), PAPER, (2, 3), n_steps=3, agents_per_size=6, seed=1))


def _equilibrium(record):
    from minlqg_env import mfg

    for _ in range(2):  # the second from the cache
        eq = mfg.solve_equilibrium(PAPER)
        record(eq.cdm)
        x = np.array([[-1.0], [0.5]])
        record(eq.control(0.3, x))
        record(eq.value(0.3, x))
        record(eq.best_response(0).coefficients(0.7))
        record(eq.mean_path(np.array([0.0, 0.7])))


def _best_response(record):
    from minlqg_env.mfg import best_response

    x = np.array([[-1.0], [0.5], [2.0]])
    for _ in range(2):
        br = best_response(TWO, _zero_path, type_index=1)
        record(br.coefficients(0.4))
        record(br.control(0.4, x))
        record(br.value(0.4, x))
        record(br.choice_probabilities(0.4, x))
        record(br.weights(0.4, x))
        record(br.control_table(np.array([0.0, 0.5]), x))


def _policies(record):
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.policies import make_baseline

    obs = MinLQGEnv(PAPER, n_agents=5, n_steps=3).reset_arrays(seed=0)
    for name in ("mfg-expert", "lqr-commit", "greedy-lqr", "random", "zero"):
        policy = make_baseline(name, PAPER)
        for _ in range(2):
            record(policy.predict(obs.copy(), deterministic=True))


def _mixture(record):
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.policies import MixturePolicy, make_baseline

    obs = MinLQGEnv(PAPER, n_agents=6, n_steps=3).reset_arrays(seed=0)
    components = [make_baseline("zero", PAPER), make_baseline("lqr-commit", PAPER)]
    policy = MixturePolicy(PAPER, components, np.array([0.4, 0.6]))
    for start in (True, False, False):
        record(policy.predict(obs.copy(), episode_start=np.full(6, start)))
    record(policy.weights)


def _fictitious_play(record):
    from minlqg_env.learning import fictitious_play

    result = fictitious_play(
        PAPER, "exact", 2, progress=False, callback=record, n_agents=6, n_steps=3, episodes=1, gap_copies=4, seed=2
    )
    record(result.history)
    record(result.policy.weights)


def _params(record):
    for _ in range(2):
        record(TWO.type_counts(7))
        record(TWO.to_dict())
        record([t.BRinvBt for t in TWO.types])


PRODUCERS = {
    "MinLQGVecEnv": _vec_env,
    "BestResponseVecEnv": _br_vec_env,
    "BestResponseVecEnv (shaped)": _br_vec_env_shaped,
    "MeanFieldAgents": _mean_field_agents,
    "MinLQGEnv.x and state()": _env_state,
    "NormalizedParallelEnv": _normalized_env,
    "evaluate": _evaluate,
    "finite_n_study": _finite_n,
    "solve_equilibrium": _equilibrium,
    "best_response": _best_response,
    "policies": _policies,
    "MixturePolicy": _mixture,
    "fictitious_play": _fictitious_play,
    "MinLQGParams": _params,
}


@pytest.mark.parametrize("name", sorted(PRODUCERS))
def test_a_returned_value_is_never_rewritten_and_writing_into_it_changes_nothing_later(name):
    reference, live = _session(PRODUCERS[name], scribble=False)
    changed = [i for i, (c, v) in enumerate(zip(reference, live, strict=True)) if not same(c, v)]
    assert not changed, f"{name}: values {changed} (in call order) were changed by a later call"
    scribbled, _ = _session(PRODUCERS[name], scribble=True)
    assert len(reference) == len(scribbled)
    changed = [i for i, (a, b) in enumerate(zip(reference, scribbled, strict=True)) if not same(a, b)]
    assert not changed, f"{name}: after writing into what earlier calls returned, values {changed} changed"
