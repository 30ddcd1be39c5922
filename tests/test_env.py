"""The PettingZoo environment :mod:`minlqg_env.env`: API conformance, exact dynamics, cost
accounting, validation messages, seeding, rendering and property-based checks."""

from __future__ import annotations

import importlib
import math
import re
import subprocess
import sys

import gymnasium
import numpy as np
import pettingzoo
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats

import minlqg_env
from minlqg_env.env import (
    DEFAULT_ACTION_BOUND,
    ENV_ID,
    INFO_KEYS,
    MinLQGEnv,
    ObservationLayout,
    env,
    parallel_env,
    raw_env,
)
from minlqg_env.params import AgentType, MinLQGParams, preset

PRESET_NAMES = ["paper", "planar-3", "hetero-2"]
Z = float(stats.norm.isf(0.5e-6))  # Monte Carlo z-score: a correct env fails a check w.p. 1e-6


def run_episode_arrays(e: MinLQGEnv, seed: int, actions_fn):
    """Run one episode on the array path; return the visited states, rewards and final infos."""
    obs = e.reset_arrays(seed=seed)
    xs, rewards, infos, observations = [e.x.copy()], [], {}, [obs]
    for k in range(e.n_steps):
        obs, r, terminated, infos = e.step_arrays(actions_fn(k))
        xs.append(e.x.copy())
        rewards.append(r)
        observations.append(obs)
        assert terminated == (k == e.n_steps - 1)
    return np.stack(xs), np.stack(rewards), infos, np.stack(observations)


# ------------------------------------------------------------------------- the factories
# PettingZoo's API and seed tests run on every preset in tests/test_conformance.py.
def test_default_game():
    e = parallel_env()
    assert e.params == MinLQGParams.paper()
    assert (e.n_agents, e.n_steps, e.action_bound, e.render_mode) == (100, 100, DEFAULT_ACTION_BOUND, None)
    assert e.dt == pytest.approx(0.02)
    assert e.possible_agents == [f"agent_{i}" for i in range(100)]
    assert e.metadata["name"] == "minlqg_v0" and e.metadata["is_parallelizable"]
    assert str(e) == "minlqg_v0"


def test_aec_factories():
    a = env(n_agents=3, n_steps=2)
    assert isinstance(a, pettingzoo.AECEnv)
    assert isinstance(a, pettingzoo.utils.wrappers.OrderEnforcingWrapper)
    assert isinstance(a.unwrapped, MinLQGEnv) and a.unwrapped.n_agents == 3
    assert isinstance(raw_env(n_agents=3), pettingzoo.AECEnv)
    # Round trip: PettingZoo's aec_to_parallel recognises the conversion and returns the env itself.
    assert isinstance(pettingzoo.utils.conversions.aec_to_parallel(a), MinLQGEnv)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_shapes_match_spaces(name):
    p = preset(name)
    e = parallel_env(params=p, n_agents=13, n_steps=4)
    obs, infos = e.reset(seed=0)
    layout = e.observation_layout
    expected_dim = 2 * p.n + 1 + (p.k if p.k > 1 else 0)
    for agent in e.possible_agents:
        osp, asp = e.observation_space(agent), e.action_space(agent)
        assert osp is e.observation_space(agent) and asp is e.action_space(agent)
        assert osp.shape == (expected_dim,) == (layout.dim,) and osp.dtype == np.float32
        assert asp.shape == (p.m,) and asp.dtype == np.float32
        np.testing.assert_array_equal(asp.low, -DEFAULT_ACTION_BOUND)
        np.testing.assert_array_equal(asp.high, DEFAULT_ACTION_BOUND)
    while e.agents:
        for agent, o in obs.items():
            assert o.shape == (layout.dim,) and o.dtype == np.float32
            assert e.observation_space(agent).contains(o)
        obs, rewards, *_ = e.step({a: e.action_space(a).sample() for a in e.agents})
        assert all(isinstance(r, float) for r in rewards.values())
    arr = e.reset_arrays(seed=1)
    assert arr.shape == (13, layout.dim) and arr.dtype == np.float32
    out, r, term, info = e.step_arrays(np.zeros((13, p.m)))
    assert out.shape == (13, layout.dim) and r.shape == (13,) and r.dtype == np.float64
    assert term is False and set(info) == set(INFO_KEYS)
    assert all(v.shape == (13,) for v in info.values()) and (info["destination"] == -1).all()


# --------------------------------------------------------------------------- registry
def test_registry_make():
    par = pettingzoo.make("parallel", ENV_ID, n_agents=4)
    assert isinstance(par, MinLQGEnv) and par.n_agents == 4
    aec = pettingzoo.make("aec", ENV_ID, n_agents=4, max_cycles=7)
    assert isinstance(aec, pettingzoo.AECEnv) and aec.unwrapped.n_steps == 7
    assert ENV_ID in pettingzoo.parallel_registry and ENV_ID in pettingzoo.aec_registry


def test_max_cycles_is_an_alias_of_n_steps():
    assert parallel_env(max_cycles=12).n_steps == 12
    assert parallel_env(max_cycles=12, n_steps=12).n_steps == 12
    msg = "max_cycles is an alias of n_steps; got n_steps=10 and max_cycles=12"
    with pytest.raises(ValueError, match=msg):
        parallel_env(max_cycles=12, n_steps=10)


def test_registering_twice_is_silent():
    env_module = importlib.import_module("minlqg_env.env")
    env_module._register()  # would warn "Overriding environment" (an error here) if it registered again


def test_package_exports():
    for name in ("MinLQGEnv", "ObservationLayout", "parallel_env", "env", "raw_env"):
        assert name in minlqg_env.__all__ and hasattr(minlqg_env, name)


def _fresh_python(code: str) -> None:
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_env_module_is_the_package_attribute():
    # issue 17: ``import minlqg_env.env as m`` gave the function env, so m.MinLQGEnv raised AttributeError
    _fresh_python(
        "import types, minlqg_env.env as m, minlqg_env; "
        "assert isinstance(m, types.ModuleType) and m is minlqg_env.env; "
        "assert m.MinLQGEnv is minlqg_env.MinLQGEnv and m.ObservationLayout is minlqg_env.ObservationLayout"
    )


def test_calling_minlqg_env_env_is_the_aec_factory_as_before():
    _fresh_python(
        "import types, minlqg_env; from pettingzoo.utils.wrappers import OrderEnforcingWrapper; "
        "e = minlqg_env.env(n_agents=3, max_cycles=4); "
        "assert type(e) is OrderEnforcingWrapper and e.unwrapped.n_agents == 3 and e.unwrapped.n_steps == 4; "
        "from minlqg_env import env; assert env is minlqg_env.env and type(env(n_agents=2)) is OrderEnforcingWrapper; "
        "from minlqg_env.env import env as factory; assert isinstance(factory, types.FunctionType); "
        "assert type(factory(n_agents=2)) is OrderEnforcingWrapper; "
        "import minlqg_env.env as m; assert type(m(n_agents=2)) is OrderEnforcingWrapper"
    )
    # the same episode, the same errors
    a, b = minlqg_env.env(n_agents=3, n_steps=2), env(n_agents=3, n_steps=2)
    a.reset(seed=1), b.reset(seed=1)
    np.testing.assert_array_equal(a.observe("agent_1"), b.observe("agent_1"))
    for call in (minlqg_env.env, env):
        with pytest.raises(TypeError, match=re.escape("env() takes 0 positional arguments but 1 was given")):
            call(3)
        with pytest.raises(ValueError, match="n_agents must be a positive integer"):
            call(n_agents=0)


def test_the_shared_names_are_reexported_without_a_warning():
    import warnings

    from minlqg_env import core

    env_module = importlib.import_module("minlqg_env.env")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in env_module.__all__:
            assert getattr(env_module, name) is not None
    for name in ("DEFAULT_ACTION_BOUND", "INFO_KEYS", "ObservationLayout", "final_infos", "info_dicts"):
        assert getattr(env_module, name) is getattr(core, name)
    assert env_module.write_observations is core.write_observations


def test_no_adapter_imports_a_private_name_of_another_module():
    import ast
    from pathlib import Path

    package = Path(minlqg_env.__file__).parent
    names = ["core.py", "env.py", "best_response_env.py", "mean_field.py", "wrappers.py", "minlqg_v0.py"]
    names += ["mfg/mean_path.py", "learning/vec_env.py", "learning/oracles.py"]
    bad = []
    for name in names:
        for node in ast.walk(ast.parse((package / name).read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("minlqg_env"):
                bad += [f"{name}: {node.module}.{a.name}" for a in node.names if a.name.startswith("_")]
    # sb3's _slot_infos goes with the move of the SB3 adapter (issue 17, part 2), not here
    assert set(bad) <= {"learning/vec_env.py: minlqg_env.sb3._slot_infos"}, bad


def test_env_module_imports_neither_solver_nor_torch_nor_matplotlib():
    code = (
        "import sys, minlqg_env; minlqg_env.parallel_env().reset(seed=0); "
        "bad = [m for m in sys.modules if m.startswith(('torch', 'matplotlib', 'minlqg_env.mfg'))]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


# ------------------------------------------------------------------ observation layout
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_observation_layout_decodes_observations(name):
    p = preset(name)
    e = MinLQGEnv(p, n_agents=11, n_steps=5)
    layout = e.observation_layout
    assert layout == ObservationLayout.from_params(p) == ObservationLayout(n=p.n, k=p.k)
    n = p.n
    assert (layout.state, layout.time, layout.mean) == (slice(0, n), slice(n, n + 1), slice(n + 1, 2 * n + 1))
    assert layout.type == slice(2 * n + 1, 2 * n + 1 + (p.k if p.k > 1 else 0))
    obs = e.reset_arrays(seed=2)
    e.step_arrays(np.ones((11, p.m)))
    obs = e.step_arrays(np.ones((11, p.m)))[0]
    x, t_over_T, xbar, type_index = layout.split(obs)
    np.testing.assert_array_equal(x, e.x.astype(np.float32))
    np.testing.assert_array_equal(t_over_T, np.full(11, 2 / 5, dtype=np.float32))
    np.testing.assert_allclose(xbar, np.tile(e.x.mean(axis=0), (11, 1)), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(type_index, e.type_index)
    if p.k > 1:
        np.testing.assert_array_equal(obs[:, layout.type], np.eye(p.k)[e.type_index])
    # A single observation (leading shape ()) decodes too.
    x0, t0, xbar0, s0 = layout.split(obs[-1])
    assert x0.shape == (n,) and t0.shape == () and s0 == e.type_index[-1]


def test_observation_layout_errors():
    layout = ObservationLayout(n=2, k=3)
    assert layout.dim == 8
    with pytest.raises(ValueError, match=r"observations must have shape \(\.\.\., 8\) .* got shape \(4, 5\)"):
        layout.split(np.zeros((4, 5)))
    with pytest.raises(ValueError, match="n must be a positive integer"):
        ObservationLayout(n=0, k=1)
    with pytest.raises(ValueError, match="k must be a positive integer"):
        ObservationLayout(n=1, k=1.5)


def test_types_assigned_deterministically_in_proportion():
    e = MinLQGEnv(preset("hetero-2"), n_agents=10)
    np.testing.assert_array_equal(e.type_index, [0] * 6 + [1] * 4)
    with pytest.raises(ValueError, match="read-only"):
        e.type_index[0] = 1
    obs, _ = e.reset(seed=0)
    assert obs["agent_5"][3:].tolist() == [1.0, 0.0] and obs["agent_6"][3:].tolist() == [0.0, 1.0]


# ------------------------------------------------------------------ exact discretisation
def closed_form(agent_type: AgentType, dt: float):
    """Ad, Bd and the noise covariance of the presets, written out by hand (not via expm)."""
    A = agent_type.A
    B, S = agent_type.B, agent_type.sigma @ agent_type.sigma.T
    if agent_type.n == 1:
        a = A[0, 0]
        Ad = np.array([[math.exp(a * dt)]])
        Bd = math.expm1(a * dt) / a * B
        cov = S * math.expm1(2 * a * dt) / (2 * a)
        return Ad, Bd, cov
    assert np.all(A == 0)  # planar-3: A = 0
    return np.eye(agent_type.n), dt * B, dt * S


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_one_step_mean_and_covariance_match_closed_form(name):
    p = preset(name)
    N = 60_000
    e = MinLQGEnv(p, n_agents=N, n_steps=4)  # dt = T / 4 = 0.5: far from the Euler regime
    e.reset_arrays(seed=7)
    x0 = e.x.copy()
    u = np.linspace(-3.0, 5.0, p.m)
    e.step_arrays(np.tile(u, (N, 1)))
    for s, agent_type in enumerate(p.types):
        rows = e.type_index == s
        Ad, Bd, cov = closed_form(agent_type, e.dt)
        resid = e.x[rows] - x0[rows] @ Ad.T - Bd @ u  # should be i.i.d. N(0, cov)
        M = resid.shape[0]
        d = np.diag(cov)
        np.testing.assert_array_less(np.abs(resid.mean(axis=0)), Z * np.sqrt(d / M))
        sample_cov = np.cov(resid, rowvar=False).reshape(cov.shape)
        np.testing.assert_array_less(np.abs(sample_cov - cov), Z * np.sqrt((np.outer(d, d) + cov**2) / M))


def test_one_step_tolerance_detects_an_euler_scheme():
    """The tolerance above is tight enough to tell the exact variance from Euler's at dt = 0.5."""
    t, dt, N = preset("paper").types[0], 0.5, 60_000
    _, _, cov = closed_form(t, dt)
    euler_var = t.sigma[0, 0] ** 2 * dt
    assert abs(euler_var - cov[0, 0]) > Z * np.sqrt(2 * cov[0, 0] ** 2 / N)


# ---------------------------------------------------------------------- cost accounting
def independent_costs(p: MinLQGParams, type_index: np.ndarray, xs: np.ndarray, us: np.ndarray, dt: float):
    """J_i from the states visited and the controls applied, written out in plain numpy.

    xs (K + 1, N, n), us (K, N, m). Running cost at the step start, left-point rule; xbar is the
    mean of all N agents; quadratic forms carry the 1/2.
    """
    K, N = us.shape[0], xs.shape[1]
    state = np.zeros(N)
    control = np.zeros(N)
    terminal = np.zeros(N)
    destination = np.zeros(N, dtype=int)
    for i in range(N):
        t = p.types[type_index[i]]
        for k in range(K):
            d = xs[k, i] - xs[k].mean(axis=0)
            state[i] += dt * 0.5 * d @ t.Q @ d
            control[i] += dt * 0.5 * us[k, i] @ t.R @ us[k, i]
        ends = [0.5 * (xs[K, i] - pj) @ t.M @ (xs[K, i] - pj) for pj in p.destinations]
        destination[i] = int(np.argmin(ends))
        terminal[i] = ends[destination[i]]
    return state, control, terminal, destination


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_rewards_sum_to_minus_realised_cost(name):
    p = preset(name)
    N, K = 23, 9
    e = MinLQGEnv(p, n_agents=N, n_steps=K, action_bound=30.0)
    rng = np.random.default_rng(11)
    # A fixed action sequence; some entries exceed the bound and must be clipped.
    raw = rng.uniform(-45.0, 45.0, (K, N, p.m))
    xs, rewards, infos, _ = run_episode_arrays(e, 5, lambda k: raw[k])
    applied = np.clip(raw, -30.0, 30.0)
    assert np.any(raw != applied)
    state, control, terminal, destination = independent_costs(p, e.type_index, xs, applied, e.dt)
    J = state + control + terminal
    np.testing.assert_allclose(-rewards.sum(axis=0), J, rtol=1e-10)
    np.testing.assert_allclose(infos["cost"], J, rtol=1e-10)
    np.testing.assert_allclose(infos["state_cost"], state, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(infos["control_cost"], control, rtol=1e-10)
    np.testing.assert_allclose(infos["terminal_cost"], terminal, rtol=1e-10)
    np.testing.assert_array_equal(infos["destination"], destination)
    assert infos["destination"].dtype.kind == "i"
    # Per step: r = -dt * running cost at the step start (plus -terminal at the last step).
    s0, c0, _, _ = independent_costs(p, e.type_index, xs[:2], applied[:1], e.dt)
    np.testing.assert_allclose(rewards[0], -(s0 + c0), rtol=1e-10)
    assert np.all(rewards <= 0.0)


def test_clipping_applies_the_bound():
    e1, e2 = MinLQGEnv(n_agents=5, action_bound=2.0), MinLQGEnv(n_agents=5, action_bound=2.0)
    e1.reset_arrays(seed=0)
    e2.reset_arrays(seed=0)
    big = np.array([1e6, -1e6, 1.5, -1.5, 3.0])
    _, r1, *_ = e1.step_arrays(big)
    _, r2, *_ = e2.step_arrays(np.clip(big, -2.0, 2.0))
    np.testing.assert_array_equal(e1.x, e2.x)
    np.testing.assert_array_equal(r1, r2)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_dict_api_is_the_array_path(name):
    p = preset(name)
    N, K = 9, 6
    a, b = MinLQGEnv(p, n_agents=N, n_steps=K), MinLQGEnv(p, n_agents=N, n_steps=K)
    raw = np.random.default_rng(3).uniform(-5, 5, (K, N, p.m)).astype(np.float32)
    obs_a, infos_a = a.reset(seed=9)
    obs_b = b.reset_arrays(seed=9)
    assert all(info == {**dict.fromkeys(INFO_KEYS, 0.0), "destination": -1} for info in infos_a.values())
    for k in range(K):
        np.testing.assert_array_equal(np.stack([obs_a[ag] for ag in a.possible_agents]), obs_b)
        obs_a, rew_a, term_a, trunc_a, infos_a = a.step(dict(zip(a.possible_agents, raw[k], strict=True)))
        obs_b, rew_b, term_b, infos_b = b.step_arrays(raw[k])
        np.testing.assert_array_equal([rew_a[ag] for ag in a.possible_agents], rew_b)
        assert set(term_a.values()) == {term_b} and set(trunc_a.values()) == {False}
        for i, ag in enumerate(a.possible_agents):  # the same infos, at every step
            assert set(infos_a[ag]) == set(INFO_KEYS) == set(infos_b)
            for key, value in infos_a[ag].items():
                assert value == infos_b[key][i]
            assert type(infos_a[ag]["destination"]) is int and type(infos_a[ag]["cost"]) is float
    assert a.agents == [] and b.agents == []
    assert (infos_b["destination"] >= 0).all()


def test_scalar_actions_accepted_when_m_is_1():
    a, b = MinLQGEnv(n_agents=3, n_steps=2), MinLQGEnv(n_agents=3, n_steps=2)
    a.reset(seed=0)
    b.reset(seed=0)
    a.step({"agent_0": 1.0, "agent_1": -2, "agent_2": np.float32(0.5)})
    b.step_arrays(np.array([1.0, -2.0, 0.5]))
    np.testing.assert_array_equal(a.x, b.x)


# ------------------------------------------------------------------------ episode end
def test_episode_end_and_step_after_end():
    e = MinLQGEnv(n_agents=4, n_steps=3)
    obs, _ = e.reset(seed=1)
    actions = {a: np.zeros(1, dtype=np.float32) for a in e.possible_agents}
    for k in range(3):
        assert e.step_index == k and e.time == pytest.approx(k * e.dt)
        obs, rewards, terminations, truncations, infos = e.step(actions)
    assert e.step_index == 3 and e.time == e.params.horizon
    assert terminations == dict.fromkeys(e.possible_agents, True)
    assert truncations == dict.fromkeys(e.possible_agents, False)
    assert set(obs) == set(rewards) == set(infos) == set(e.possible_agents)
    assert all(o[1] == 1.0 for o in obs.values())  # t / T = 1 in the final observation
    assert e.agents == []
    msg = "The episode has ended .* call reset before using step method again"
    with pytest.raises(RuntimeError, match=msg):
        e.step(actions)
    with pytest.raises(RuntimeError, match="The episode has ended"):
        e.step_arrays(np.zeros(4))
    e.reset()
    assert e.agents == e.possible_agents and e.agents is not e.possible_agents


def test_returned_dicts_are_independent_of_later_steps():
    e = MinLQGEnv(n_agents=3, n_steps=3)
    e.reset(seed=0)
    actions = dict.fromkeys(e.possible_agents, np.zeros(1, dtype=np.float32))
    obs1, _, term1, trunc1, _ = e.step(actions)
    saved = {a: o.copy() for a, o in obs1.items()}
    term1["agent_0"] = "mutated"
    trunc1["agent_0"] = "mutated"
    x_before = e.x
    x_saved = x_before.copy()
    obs2, _, term2, trunc2, _ = e.step(actions)
    assert term2["agent_0"] is False and trunc2["agent_0"] is False
    for a in e.possible_agents:
        np.testing.assert_array_equal(obs1[a], saved[a])
    np.testing.assert_array_equal(x_before, x_saved)  # env.x is a new array after every step


def test_infos_hold_the_cost_so_far_in_fresh_dicts():
    e = MinLQGEnv(n_agents=3, n_steps=4)
    _, infos = e.reset(seed=0)
    seen, paid = [infos], np.zeros(3)
    u = np.random.default_rng(1).uniform(-30, 30, (4, 3, 1))
    for k in range(4):
        _, rewards, *_, infos = e.step(dict(zip(e.possible_agents, u[k], strict=True)))
        seen.append(infos)
        paid -= [rewards[a] for a in e.possible_agents]
        last = k == 3
        for i, info in enumerate(infos.values()):
            assert list(info) == list(INFO_KEYS)
            assert info["cost"] == pytest.approx(paid[i], rel=1e-12) and info["cost"] > 0
            parts = info["state_cost"] + info["control_cost"] + info["terminal_cost"]
            assert parts == pytest.approx(info["cost"], rel=1e-12)
            assert (info["destination"] >= 0, info["terminal_cost"] > 0) == (last, last)
    assert len({id(info) for infos in seen for info in infos.values()}) == 3 * 5  # no dict is shared
    infos["agent_0"]["episode"] = 1
    assert "episode" not in infos["agent_1"] and "episode" not in seen[0]["agent_0"]


def test_array_path_infos_are_fresh_arrays():
    e = MinLQGEnv(n_agents=3, n_steps=3)
    e.reset_arrays(seed=0)
    *_, first = e.step_arrays(np.ones(3))
    saved = {key: value.copy() for key, value in first.items()}
    *_, second = e.step_arrays(np.ones(3))
    for key in INFO_KEYS:
        np.testing.assert_array_equal(first[key], saved[key])
    assert (second["cost"] > first["cost"]).all()
    # the five arrays share one block but no memory: writing one leaves the others (and the env) alone
    for key in INFO_KEYS:
        assert not any(np.shares_memory(second[key], second[other]) for other in INFO_KEYS if other != key)
        assert not any(np.shares_memory(second[key], first[other]) for other in INFO_KEYS)
    assert second["destination"].dtype == np.int64 and second["destination"].tolist() == [-1, -1, -1]
    second["cost"][:] = -7.0
    *_, last = e.step_arrays(np.ones(3))
    np.testing.assert_allclose(last["cost"], last["state_cost"] + last["control_cost"] + last["terminal_cost"])
    assert last["destination"].dtype == np.int64 and set(last["destination"].tolist()) <= {0, 1}


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_state(name):
    p = preset(name)
    e = MinLQGEnv(p, n_agents=6, n_steps=4)
    with pytest.raises(RuntimeError, match="Call reset before using state method"):
        e.state()
    e.reset(seed=0)
    e.step_arrays(np.zeros((6, p.m)))
    s = e.state()
    assert s.shape == (6 * p.n + 1,) == e.state_space.shape and s.dtype == np.float32
    np.testing.assert_array_equal(s[:-1], e.x.ravel().astype(np.float32))
    assert s[-1] == np.float32(e.dt)
    assert e.state_space.contains(s)


# ------------------------------------------------------------------------------ seeding
def test_seeding():
    def trajectory(e, seed):
        e.reset_arrays(seed=seed)
        out = [e.x.copy()]
        while e.agents:
            e.step_arrays(np.ones(e.n_agents))
            out.append(e.x.copy())
        return np.stack(out)

    e1, e2 = MinLQGEnv(n_agents=7, n_steps=5), MinLQGEnv(n_agents=7, n_steps=5)
    first = trajectory(e1, 3)
    np.testing.assert_array_equal(first, trajectory(e2, 3))
    assert e1.np_random_seed == 3
    assert not np.array_equal(first, trajectory(e1, 4))
    # seed=None after a seeded reset continues the generator (Gymnasium semantics) ...
    trajectory(e1, 3)
    trajectory(e2, 3)
    cont1, cont2 = trajectory(e1, None), trajectory(e2, None)
    np.testing.assert_array_equal(cont1, cont2)
    assert not np.array_equal(cont1, first)
    # ... and an unseeded first reset is random.
    assert not np.array_equal(
        trajectory(MinLQGEnv(n_agents=7, n_steps=5), None), trajectory(MinLQGEnv(n_agents=7, n_steps=5), None)
    )


def test_reset_accepts_options():
    e = MinLQGEnv(n_agents=2)
    obs, infos = e.reset(seed=0, options={"anything": 1})
    assert set(obs) == set(infos) == {"agent_0", "agent_1"}


# ---------------------------------------------------------------------- validation errors
@pytest.mark.parametrize("value", [0, -1, 2.5, "a", True, None])
@pytest.mark.parametrize("name", ["n_agents", "n_steps"])
def test_constructor_rejects_bad_counts(name, value):
    with pytest.raises(ValueError, match=f"{name} must be a positive integer, got {value!r}"):
        MinLQGEnv(**{name: value})


def test_constructor_accepts_numpy_integers():
    assert MinLQGEnv(n_agents=np.int64(3), n_steps=np.int32(4)).n_agents == 3


@pytest.mark.parametrize("value", [0.0, -1.0, np.inf, np.nan, "x", "3.0", [1.0, 2.0], True, 3 + 0j])
def test_constructor_rejects_bad_action_bound(value):
    msg = f"action_bound must be a positive finite real number, got {re.escape(repr(value))}"
    with pytest.raises(ValueError, match=msg):
        MinLQGEnv(action_bound=value)


def test_custom_action_bound():
    e = MinLQGEnv(action_bound=3)
    assert e.action_bound == 3.0 and e.action_space("agent_0").high.tolist() == [3.0]


def test_constructor_rejects_bad_render_mode():
    msg = r"render_mode must be None or one of \['human', 'rgb_array'\], got 'ansi'"
    with pytest.raises(ValueError, match=msg):
        MinLQGEnv(render_mode="ansi")


def test_constructor_rejects_bad_params():
    with pytest.raises(TypeError, match="params must be a MinLQGParams"):
        MinLQGEnv(params={"A": 1.0})


@pytest.mark.parametrize("method", ["observation_space", "action_space"])
@pytest.mark.parametrize("agent", ["agent_5", "player_0", 0])
def test_unknown_agent_spaces(method, agent):
    e = MinLQGEnv(n_agents=5)
    msg = r"unknown agent .*: this environment has agents 'agent_0' \.\.\. 'agent_4'"
    with pytest.raises(ValueError, match=msg):
        getattr(e, method)(agent)


def test_step_before_reset():
    e = MinLQGEnv(n_agents=2)
    with pytest.raises(RuntimeError, match="Call reset before using step method."):
        e.step({"agent_0": np.zeros(1), "agent_1": np.zeros(1)})
    with pytest.raises(RuntimeError, match="Call reset before using step method."):
        e.step_arrays(np.zeros((2, 1)))


def test_aec_step_before_reset():
    a = env(n_agents=2)
    with pytest.raises(AssertionError, match="reset"):
        a.step(np.zeros(1))


@pytest.fixture
def started():
    e = MinLQGEnv(n_agents=4, n_steps=5)
    e.reset(seed=0)
    return e


def ok_actions(e):
    return {a: np.zeros(e.params.m, dtype=np.float32) for a in e.possible_agents}


def test_missing_agents(started):
    actions = ok_actions(started)
    del actions["agent_2"]
    with pytest.raises(ValueError, match=r"missing actions for 1 agent\(s\): \['agent_2'\]"):
        started.step(actions)


def test_unknown_agents(started):
    actions = ok_actions(started)
    actions["agent_9"] = np.zeros(1)
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['agent_9'\]"):
        started.step(actions)


def test_missing_and_unknown_agents(started):
    actions = ok_actions(started)
    actions["bob"] = actions.pop("agent_0")
    msg = r"missing actions for 1 agent\(s\): \['agent_0'\]; unknown agent\(s\) \['bob'\]"
    with pytest.raises(ValueError, match=msg):
        started.step(actions)


def test_actions_not_a_dict(started):
    msg = r"actions must be a dict \{agent name: action\}; for an \(N, m\) array use step_arrays"
    with pytest.raises(TypeError, match=msg):
        started.step(np.zeros((4, 1)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions(started, bad):
    actions = ok_actions(started)
    actions["agent_3"] = np.array([bad], dtype=np.float32)
    with pytest.raises(ValueError, match=r"actions must be finite; 1 agent\(s\) have NaN or inf: agent_3"):
        started.step(actions)
    u = np.zeros((4, 1))
    u[1, 0] = bad
    with pytest.raises(ValueError, match="actions must be finite; 1 agent.* agent_1"):
        started.step_arrays(u)
    assert started.step_index == 0  # nothing happened


def test_huge_finite_actions_are_not_mistaken_for_non_finite(started):
    # Their sum overflows to inf, the entries are finite: they are clipped, not rejected.
    started.step_arrays(np.full(4, 1e308))
    assert np.all(np.isfinite(started.x))


def test_non_numeric_action(started):
    actions = ok_actions(started)
    actions["agent_1"] = "fast"
    msg = r"each agent's action must be a real array of shape \(1,\) or a real number .*; got agent_1: 'fast' \(str\)"
    with pytest.raises(ValueError, match=msg):
        started.step(actions)


@pytest.mark.parametrize("shape", [(2,), (1, 1), (0,)])
def test_wrong_action_shape_in_dict(started, shape):
    actions = ok_actions(started)
    actions["agent_2"] = np.zeros(shape)
    with pytest.raises(ValueError, match=rf"real array of shape \(1,\).*agent_2: {re_shape(shape)}"):
        started.step(actions)


def test_wrong_action_shape_in_dict_all_agents(started):
    actions = {a: np.zeros(3) for a in started.possible_agents}
    with pytest.raises(ValueError, match=r"agent_0: \(3,\), agent_1: \(3,\)"):
        started.step(actions)


def re_shape(shape):
    return str(shape).replace("(", r"\(").replace(")", r"\)")


@pytest.mark.parametrize("shape", [(4, 2), (3, 1), (4, 1, 1), (5,), ()])
def test_wrong_action_array_shape(started, shape):
    msg = r"actions must have shape \(n_agents, m\) = \(4, 1\) or \(4,\), got shape " + re_shape(shape)
    with pytest.raises(ValueError, match=msg):
        started.step_arrays(np.zeros(shape))


def test_wrong_action_array_shape_planar():
    e = MinLQGEnv(preset("planar-3"), n_agents=4)
    e.reset(seed=0)
    msg = r"actions must have shape \(n_agents, m\) = \(4, 2\), got shape \(4,\)"
    with pytest.raises(ValueError, match=msg):
        e.step_arrays(np.zeros(4))
    actions = {a: 0.0 for a in e.possible_agents}
    with pytest.raises(ValueError, match=r"real array of shape \(2,\) \(no strings.*\); got agent_0: \(\)"):
        e.step(actions)


def test_non_numeric_action_array(started):
    with pytest.raises(ValueError, match=r"actions must be real numbers of shape \(4, 1\) or \(4,\); got strings"):
        started.step_arrays(np.array(["a", "b", "c", "d"]))


# Actions are real numbers: (agent_1's action, expected message fragment) for the dict path.
BAD_DICT_ACTIONS = [
    ("1.0", r"got agent_1: '1.0' \(str\)"),
    (True, r"got agent_1: True \(bool\)"),
    (np.bool_(True), r"got agent_1: np.True_ \(bool\)"),
    (np.array([True]), r"got agent_1: a bool array of shape \(1,\)"),
    (1 + 2j, r"got agent_1: \(1\+2j\) \(complex\)"),
    (np.array([1.0 + 0j]), r"got agent_1: a complex array of shape \(1,\)"),
    (None, r"got agent_1: None \(NoneType\)"),
    (object(), r"got agent_1: <object object at .*> \(object\)"),
    ([1.0, [2.0]], r"got agent_1: list, not a regular array"),
    (
        np.zeros(1),
        r"each agent's action must be a real array of shape \(1,\) or a real number, all alike; got mixed "
        r"shapes \(\), \(1,\)",
    ),
]


@pytest.mark.parametrize(("value", "message"), BAD_DICT_ACTIONS, ids=[repr(v)[:20] for v, _ in BAD_DICT_ACTIONS])
def test_dict_actions_must_be_real_numbers(started, value, message):
    actions = {a: 0.0 for a in started.possible_agents}
    actions["agent_1"] = value
    with pytest.raises(ValueError, match=message):
        started.step(actions)
    assert started.step_index == 0  # nothing happened


@pytest.mark.parametrize(
    ("others", "good"),
    [
        (0.0, np.float32(0.5)),
        (0.0, np.int64(2)),
        (0.0, 3),
        (np.zeros(1), np.array([1.5], dtype=np.float16)),
        (np.zeros(1), np.array([2], dtype=np.uint8)),
    ],
)
def test_dict_actions_accept_real_scalars_and_arrays(started, others, good):
    actions = dict.fromkeys(started.possible_agents, others)
    actions["agent_1"] = good
    started.step(actions)
    assert started.step_index == 1


# (actions for 4 agents, m = 1, expected message fragment) for the array path.
BAD_ARRAY_ACTIONS = [
    (np.array(["1.0"] * 4), r"actions must be real numbers of shape \(4, 1\) or \(4,\); got strings"),
    (np.ones(4, dtype=bool), "got booleans"),
    (np.ones(4, dtype=complex), "got complex numbers"),
    ([True, False, True, True], "got booleans"),
    ([1.0, 2.0, 3.0, 1j], "got complex numbers"),
    (None, r"got objects \(NoneType\)"),
    ([object()] * 4, "got objects"),
    ([[1.0], [2.0, 3.0], [1.0], [1.0]], r"\(a regular, non-ragged array\)"),
    (np.zeros((4, 2)), r"must have shape \(n_agents, m\) = \(4, 1\) or \(4,\), got shape \(4, 2\)"),
]


@pytest.mark.parametrize(("actions", "message"), BAD_ARRAY_ACTIONS, ids=[repr(a)[:20] for a, _ in BAD_ARRAY_ACTIONS])
def test_array_actions_must_be_real_numbers(started, actions, message):
    with pytest.raises(ValueError, match=message):
        started.step_arrays(actions)
    assert started.step_index == 0


# ----------------------------------------------------------------------- integral seeds
@pytest.mark.parametrize("seed", [np.int64(5), np.uint32(5), np.int8(5)])
def test_numpy_integer_seeds(seed):
    a, b = MinLQGEnv(n_agents=4, n_steps=2), MinLQGEnv(n_agents=4, n_steps=2)
    obs_a, _ = a.reset(seed=seed)
    obs_b, _ = b.reset(seed=5)
    assert a.np_random_seed == 5 and type(a.np_random_seed) is int
    for agent in a.possible_agents:
        np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
    np.testing.assert_array_equal(a.reset_arrays(seed=seed), b.reset_arrays(seed=5))


@pytest.mark.parametrize("seed", [-1, 1.5, 5.0, "3", True, [1]])
@pytest.mark.parametrize("method", ["reset", "reset_arrays"])
def test_bad_seeds(method, seed):
    e = MinLQGEnv(n_agents=2)
    with pytest.raises(ValueError, match=f"seed must be a non-negative integer, got {re.escape(repr(seed))}"):
        getattr(e, method)(seed=seed)


def test_aec_env_accepts_numpy_seeds():
    a = env(n_agents=3, n_steps=2)
    a.reset(seed=np.int64(3))
    assert a.unwrapped.np_random_seed == 3


# ------------------------------------------------------------------- no silent NaN or inf
@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(A=1e300), r"step dt = 0.02: e\^\(A dt\) is not finite \(max \|A\| = 1e\+300\); use a smaller A"),
        (dict(sigma=1e300), r"step dt = 0.02: the noise covariance .* is not finite \(max \|sigma\| = 1e\+300\)"),
        (
            dict(horizon=1e300),
            r"step dt = 1e\+298: e\^\(A dt\) is not finite .*\(dt = horizon / n_steps = 1e\+300 / 100\)",
        ),
    ],
)
def test_non_finite_discretisation_is_rejected(changes, message):
    with pytest.raises(ValueError, match="the game cannot be simulated with the " + message):
        MinLQGEnv(MinLQGParams.paper(**changes), n_agents=3)


def test_exploding_episode_names_the_step():
    # dt = 1: each step multiplies the states by e^50 ~ 5e21; after two steps they leave float32's range.
    e = MinLQGEnv(MinLQGParams.paper(A=50.0, horizon=100.0), n_agents=5)
    e.reset(seed=0)
    e.step_arrays(np.zeros(5))
    x1 = e.x.copy()
    msg = (
        r"the episode cannot continue at step 2 of 100 \(t = 2\): the states exceed the float32 range of the "
        r"observations .* for 5 agent\(s\) \(agent_0, agent_1, agent_2, agent_3, agent_4\)\. The game explodes"
    )
    with pytest.raises(FloatingPointError, match=msg):
        e.step_arrays(np.zeros(5))
    np.testing.assert_array_equal(e.x, x1)  # the last finite states are kept
    assert e.step_index == 1 and e.agents == []
    with pytest.raises(
        RuntimeError,
        match=r"The episode was stopped \(the values became non-finite at step 2\); "
        "call reset",
    ):
        e.step_arrays(np.zeros(5))
    obs, _ = e.reset(seed=1)  # a new episode starts
    assert e.step_index == 0 and all(np.all(np.isfinite(o)) for o in obs.values())
    e.step({a: 0.0 for a in e.agents})
    with pytest.raises(FloatingPointError, match="at step 2 of 100"):
        e.step({a: 0.0 for a in e.agents})  # the dict API too


def test_states_that_overflow_float64_are_reported():
    # Bd ~ 2e298 times u = 1e10 is beyond float64: the states themselves are inf.
    e = MinLQGEnv(MinLQGParams.paper(B=1e300), n_agents=3, action_bound=1e10)
    e.reset(seed=0)
    with pytest.raises(FloatingPointError, match=r"at step 1 of 100 \(t = 0.02\): the states are NaN or inf for 3"):
        e.step_arrays(np.full(3, 1e10))


def test_huge_B_fails_at_the_first_step():
    e = MinLQGEnv(MinLQGParams.paper(B=1e300), n_agents=3)  # the discretisation is finite (Bd ~ 2e298)
    e.reset(seed=0)
    with pytest.raises(FloatingPointError, match=r"at step 1 of 100 \(t = 0.02\): the states"):
        e.step_arrays(np.ones(3))


def test_overflowing_rewards_are_reported():
    e = MinLQGEnv(MinLQGParams.paper(Q=1e300, initial_cov=1e10), n_agents=3)
    e.reset(seed=0)
    with pytest.raises(FloatingPointError, match=r"at step 1 of 100 \(t = 0.02\): the rewards overflow"):
        e.step_arrays(np.zeros(3))


def test_overflowing_terminal_cost_is_reported():
    e = MinLQGEnv(MinLQGParams.paper(M=1e306, destinations=(-1e3, 1e3)), n_agents=3, n_steps=2)
    e.reset(seed=0)
    e.step_arrays(np.zeros(3))
    with pytest.raises(FloatingPointError, match=r"at step 2 of 2 \(t = 2\): the rewards overflow"):
        e.step_arrays(np.zeros(3))


def test_episode_costs_that_overflow_while_the_rewards_stay_finite_are_reported():
    # Each step pays dt * 1/2 R u^2 = 0.02 * 5e307 = 1e306 (finite); the summed control part passes 1.8e308
    # at the fourth step, so the cost of the infos is inf there while that step's rewards are finite.
    e = MinLQGEnv(MinLQGParams.paper(R=1e308, initial_cov=0.0), n_agents=3, action_bound=1.0)
    e.reset(seed=0)
    for _ in range(3):
        _, rewards, _, infos = e.step_arrays(np.ones(3))
        assert np.all(np.isfinite(rewards)) and np.all(np.isfinite(infos["cost"]))
    with pytest.raises(FloatingPointError, match=r"at step 4 of 100 \(t = 0.08\): the episode costs overflow"):
        e.step_arrays(np.ones(3))


def test_finite_rewards_and_costs_whose_product_overflows_are_accepted():
    # rewards ~ -2e200 and costs ~ 2e200: the fast test's product overflows, every entry is finite.
    e = MinLQGEnv(MinLQGParams.paper(R=2e202, initial_cov=0.0), n_agents=3, action_bound=1.0)
    e.reset(seed=0)
    _, rewards, _, infos = e.step_arrays(np.ones(3))
    with np.errstate(over="ignore"):
        assert not np.isfinite(rewards @ infos["cost"])
    assert np.all(np.isfinite(rewards)) and np.all(np.isfinite(infos["cost"])) and e.step_index == 1


def test_initial_states_out_of_float32_range_are_reported_at_reset():
    e = MinLQGEnv(MinLQGParams.paper(initial_mean=1e39), n_agents=3)
    with pytest.raises(FloatingPointError, match=r"at reset \(step 0\): the states exceed the float32 range"):
        e.reset(seed=0)
    with pytest.raises(RuntimeError, match="Call reset before using step method"):
        e.step_arrays(np.zeros(3))


def test_huge_finite_values_whose_sum_overflows_are_accepted():
    # 100 agents at 3e37 (float32 holds 3.4e38): the float32 sum of the observations overflows,
    # every entry is finite, and the episode goes on.
    e = MinLQGEnv(MinLQGParams.paper(initial_mean=3e37, initial_cov=0.0, Q=0.0), n_agents=100, n_steps=2)
    obs = e.reset_arrays(seed=0)
    with np.errstate(over="ignore"):
        assert not np.isfinite(obs.sum()) and np.all(np.isfinite(obs))
    obs, rewards, *_ = e.step_arrays(np.zeros(100))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))


# ----------------------------------------------------------------------------- render
def run_rendered(render_mode, name="paper", steps=3):
    e = MinLQGEnv(preset(name), n_agents=150, n_steps=steps, render_mode=render_mode)
    e.reset(seed=0)
    while e.agents:
        e.step_arrays(np.ones((150, e.params.m)))
    return e


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_render_rgb_array(name):
    pytest.importorskip("matplotlib")
    e = MinLQGEnv(preset(name), n_agents=150, n_steps=4, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="Call reset before using render method"):
        e.render()
    e.reset(seed=0)
    first = e.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    assert first.std() > 0
    e.step_arrays(np.full((150, e.params.m), 50.0))
    second = e.render()
    assert second.shape == first.shape and not np.array_equal(first, second)
    assert len(e._history) == 2 and e._history[0].shape == (100, e.params.n)  # at most 100 agents drawn
    e.close()


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_render_is_the_plots_modules_picture(name):
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    e = run_rendered("rgb_array", name=name, steps=2)
    image = e.render()
    assert image.shape == (384, 512, 3) and image.dtype == np.uint8  # 6.4 x 4.8 inches at 80 dpi
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10  # not blank: lines in several colours
    fig = Figure(figsize=(6.4, 4.8), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = e._draw(fig)  # the drawing render() shows, on a fresh figure
    canvas.draw()
    np.testing.assert_array_equal(np.asarray(canvas.buffer_rgba())[..., :3], image)
    assert ax.get_title() == f"Min-LQG, N = 150: t = {e.params.horizon:g} / T = {e.params.horizon:g}"
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {"mean", "destinations"} <= labels
    assert {"type 0", "type 1"} <= labels if e.params.k > 1 else "agents" in labels


def test_no_history_without_render_mode():
    e = MinLQGEnv(n_agents=5, n_steps=3)
    e.reset(seed=0)
    e.step_arrays(np.zeros(5))
    assert e._history == []


@pytest.mark.filterwarnings("ignore:.*non-interactive.*:UserWarning")
def test_render_human():
    plt = pytest.importorskip("matplotlib.pyplot")
    plt.switch_backend("Agg")
    e = run_rendered("human", steps=2)
    assert e.render() is None
    assert e._human_fig is not None
    e.close()
    assert e._human_fig is None


def test_render_without_mode_warns():
    e = MinLQGEnv(n_agents=2)
    e.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert e.render() is None


def test_render_needs_matplotlib(monkeypatch):
    e = MinLQGEnv(n_agents=2, render_mode="rgb_array") if _has_matplotlib() else None
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ImportError, match=r'pip install "minlqg_env\[plot\]"'):
        MinLQGEnv(n_agents=2, render_mode="rgb_array")
    if e is not None:
        e.reset(seed=0)
        with pytest.raises(ImportError, match=r'pip install "minlqg_env\[plot\]"'):
            e.render()


def _has_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


# ------------------------------------------------------------------- property-based tests
@st.composite
def games(draw) -> MinLQGParams:
    n = draw(st.integers(1, 2))
    m = draw(st.integers(1, 2))
    k = draw(st.integers(1, 2))
    n_dest = draw(st.integers(1, 3))
    unit = st.floats(-1.0, 1.0, allow_nan=False)

    def mat(rows, cols):
        return np.array(draw(st.lists(unit, min_size=rows * cols, max_size=rows * cols))).reshape(rows, cols)

    def psd(size, eps):
        G = mat(size, size)
        S = G @ G.T
        return 0.5 * (S + S.T) + eps * np.eye(size)

    types = []
    for _ in range(k):
        sigma = np.triu(mat(n, n), 1) + np.diag(draw(st.lists(st.floats(0.2, 2.0), min_size=n, max_size=n)))
        types.append(
            AgentType(
                A=mat(n, n),
                B=mat(n, m),
                sigma=sigma,
                Q=psd(n, 0.0),
                R=psd(m, 0.1),
                M=psd(n, 0.1) * draw(st.floats(1.0, 100.0)),
            )
        )
    weights = np.array(draw(st.lists(st.floats(0.1, 1.0), min_size=k, max_size=k)))
    destinations = mat(1, n) * 5.0 + np.arange(n_dest)[:, None] * 2.0  # distinct points
    return MinLQGParams(
        types=tuple(types),
        fractions=tuple(weights / weights.sum()),
        destinations=destinations,
        horizon=draw(st.floats(0.1, 3.0)),
        initial_mean=mat(1, n)[0] * 3.0,
        initial_cov=psd(n, 0.0),
    )


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    p=games(),
    n_agents=st.integers(1, 12),
    n_steps=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    scale=st.sampled_from([0.0, 1.0, 150.0]),
)
def test_property_random_games(p, n_agents, n_steps, seed, scale):
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-scale, scale, (n_steps, n_agents, p.m))
    e1 = MinLQGEnv(p, n_agents=n_agents, n_steps=n_steps)
    e2 = MinLQGEnv(p, n_agents=n_agents, n_steps=n_steps)
    xs1, r1, info1, obs1 = run_episode_arrays(e1, seed, lambda k: actions[k])
    xs2, r2, info2, obs2 = run_episode_arrays(e2, seed, lambda k: actions[k])
    dim = e1.observation_layout.dim
    assert dim == 2 * p.n + 1 + (p.k if p.k > 1 else 0)
    assert obs1.shape == (n_steps + 1, n_agents, dim) and obs1.dtype == np.float32
    assert r1.shape == (n_steps, n_agents) and xs1.shape == (n_steps + 1, n_agents, p.n)
    for arr in (xs1, r1, obs1, *info1.values()):
        assert np.all(np.isfinite(arr))
    assert np.all(r1 <= 0.0)
    # Seeds reproduce, bit for bit.
    np.testing.assert_array_equal(obs1, obs2)
    np.testing.assert_array_equal(r1, r2)
    for key in info1:
        np.testing.assert_array_equal(info1[key], info2[key])
    # Rewards add up to minus the realised cost; the cost components add up to the cost.
    np.testing.assert_allclose(-r1.sum(axis=0), info1["cost"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        info1["state_cost"] + info1["control_cost"] + info1["terminal_cost"], info1["cost"], rtol=1e-12, atol=1e-12
    )
    assert np.all((0 <= info1["destination"]) & (info1["destination"] < p.l))
    # Every observation lies in the observation space.
    space = e1.observation_space("agent_0")
    assert all(space.contains(o) for o in obs1.reshape(-1, dim))


@settings(max_examples=15, deadline=None)
@given(p=games(), n_agents=st.integers(1, 6), seed=st.integers(0, 1000))
def test_property_dict_api_matches_spaces(p, n_agents, seed):
    e = MinLQGEnv(p, n_agents=n_agents, n_steps=2)
    obs, _ = e.reset(seed=seed)
    e.action_space("agent_0").seed(seed)
    while e.agents:
        for agent, o in obs.items():
            assert e.observation_space(agent).contains(o)
        obs, rewards, *_ = e.step({a: e.action_space(a).sample() for a in e.agents})
        assert all(math.isfinite(r) for r in rewards.values())
    assert isinstance(e.action_space("agent_0"), gymnasium.spaces.Box)
