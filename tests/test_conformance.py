"""PettingZoo conformance of the environment and its wrappers, and the recipes of docs/ecosystem.md.

* PettingZoo's API and seed tests on every preset game, raw and normalised;
* the conventions wrappers rely on: infos with the same keys at every step, in fresh mutable dicts;
  ``step({})`` after the end returns empty dicts; the observation bounds that are known;
* PettingZoo's conversions and wrappers (round trips, ``turn_based_aec_to_parallel``,
  ``BlackDeathParallelV4``) and SuperSuit's (``black_death_v3``, ``clip_actions_v0``); the wrappers
  that need finite bounds (``RescaleObservationV1``, ``normalize_obs_v0``) refuse, with the
  documented alternative :func:`minlqg_env.wrappers.normalize`;
* :mod:`minlqg_env.wrappers` (the normalisation shared by every client), :mod:`minlqg_env.minlqg_v0`
  and the registry ids;
* every code block of docs/ecosystem.md, run as it is written there (a test checks the copies agree).
"""

from __future__ import annotations

import ast
import inspect
import json
import re
import textwrap
from pathlib import Path

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test
from pettingzoo.utils import conversions
from pettingzoo.utils.wrappers import BlackDeathParallelV4, RescaleObservationParallelV1, RescaleObservationV1

from minlqg_env import minlqg_v0
from minlqg_env.env import INFO_KEYS, MinLQGEnv, ObservationLayout, env, parallel_env, raw_env
from minlqg_env.params import PRESETS, MinLQGParams, preset
from minlqg_env.wrappers import (
    NormalizedParallelEnv,
    ObservationScaling,
    controls,
    normalize,
    normalized_action_space,
)

ROOT = Path(__file__).resolve().parents[1]
PRESET_NAMES = sorted(PRESETS)
# The default game with every default (N = 100, 100 steps); the other presets with fewer agents.
API_KWARGS = {name: {} if name == "paper" else {"n_agents": 25} for name in PRESET_NAMES}
PLACEHOLDER = {"destination": -1, "state_cost": 0.0, "control_cost": 0.0, "terminal_cost": 0.0, "cost": 0.0}


def _zeros(e):
    return {a: np.zeros(e.action_space(a).shape, dtype=np.float32) for a in e.agents}


# ------------------------------------------------------------------- PettingZoo API tests
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_parallel_api(name):
    e = parallel_env(params=preset(name), **API_KWARGS[name])
    parallel_api_test(e, num_cycles=1000)
    # parallel_api_test assigns env.max_cycles; the episode length is still n_steps.
    assert e.n_steps == 100
    e.reset(seed=0)
    for _ in range(100):
        *_, terminations, _, _ = e.step({a: e.action_space(a).sample() for a in e.agents})
    assert all(terminations.values()) and e.agents == []


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_parallel_seed(name):
    parallel_seed_test(lambda: parallel_env(params=preset(name), n_agents=20, n_steps=30))


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_aec_api(name):
    api_test(env(params=preset(name), **API_KWARGS[name]), num_cycles=1000)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_aec_seed(name):
    seed_test(lambda: env(params=preset(name), n_agents=10, n_steps=20))


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_normalised_envs_pass_the_api_and_seed_tests(name):
    p = preset(name)
    parallel_api_test(normalize(parallel_env(params=p, n_agents=12, n_steps=30)), num_cycles=100)
    api_test(normalize(env(params=p, n_agents=8, n_steps=20)), num_cycles=100)
    parallel_seed_test(lambda: normalize(parallel_env(params=p, n_agents=10, n_steps=15)))
    seed_test(lambda: normalize(env(params=p, n_agents=6, n_steps=10)))


# -------------------------------------------------------------------- the conventions
def test_infos_have_the_same_keys_at_every_step_in_fresh_dicts():
    e = parallel_env(n_agents=4, n_steps=5)
    _, infos = e.reset(seed=0)
    assert infos == dict.fromkeys(e.possible_agents, PLACEHOLDER)
    seen = [infos]
    while e.agents:
        *_, terminations, _, infos = e.step({a: e.action_space(a).sample() for a in e.agents})
        seen.append(infos)
        assert set(infos) == set(e.possible_agents)
        for info in infos.values():
            assert list(info) == list(INFO_KEYS)
            assert (info["destination"] >= 0) == all(terminations.values())
    assert len({id(info) for infos in seen for info in infos.values()}) == 4 * 6  # never shared
    for infos in seen:
        infos["agent_0"]["active_agent"] = "agent_0"  # what turn_based_aec_to_parallel writes
        assert "active_agent" not in infos["agent_1"]


def test_aec_infos_have_the_same_keys_at_every_step():
    e = env(n_agents=3, n_steps=4)
    e.reset(seed=0)
    for agent in e.agent_iter():
        *_, termination, truncation, info = e.last()
        assert list(info) == list(INFO_KEYS) and info is e.infos[agent]
        e.step(None if termination or truncation else e.action_space(agent).sample())
    assert e.agents == []


def test_step_with_no_agent_left_returns_empty_dicts():
    e = parallel_env(n_agents=3, n_steps=2)
    with pytest.raises(RuntimeError, match="Call reset before using step method"):
        e.step({})
    e.reset(seed=0)
    with pytest.raises(ValueError, match=r"missing actions for 3 agent\(s\)"):
        e.step({})  # agents are alive: {} is not an action for them
    e.step(_zeros(e))
    actions = _zeros(e)
    e.step(actions)
    assert e.agents == []
    for _ in range(2):
        assert e.step({}) == ({}, {}, {}, {}, {})
    with pytest.raises(RuntimeError, match="The episode has ended"):
        e.step(actions)
    with pytest.raises(RuntimeError, match="The episode has ended"):
        e.step_arrays(np.zeros(3))
    e.reset(seed=0)
    assert e.agents == e.possible_agents


def test_step_with_no_agent_left_after_a_stopped_episode():
    e = parallel_env(params=MinLQGParams.paper(A=50.0, horizon=100.0), n_agents=2)  # explodes at step 2
    e.reset(seed=0)
    e.step(_zeros(e))
    with pytest.raises(FloatingPointError, match="at step 2 of 100"):
        e.step(_zeros(e))
    assert e.agents == [] and e.step({}) == ({}, {}, {}, {}, {})
    with pytest.raises(RuntimeError, match="The episode was stopped"):
        e.step({"agent_0": 0.0, "agent_1": 0.0})


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_observation_bounds_are_finite_where_they_are_known(name):
    p = preset(name)
    e = parallel_env(params=p, n_agents=7, n_steps=3)
    space, layout = e.observation_space("agent_0"), e.observation_layout
    bounded = np.zeros(layout.dim, dtype=bool)
    bounded[layout.time] = bounded[layout.type] = True
    np.testing.assert_array_equal(space.low[bounded], 0.0)
    np.testing.assert_array_equal(space.high[bounded], 1.0)
    assert np.isneginf(space.low[~bounded]).all() and np.isposinf(space.high[~bounded]).all()
    assert bounded.sum() == 1 + (p.k if p.k > 1 else 0)
    assert space == layout.observation_space()


# -------------------------------------------------------------- conversions and wrappers
def test_conversion_round_trips_give_back_the_environment():
    par = parallel_env(n_agents=3, n_steps=4)
    aec = conversions.parallel_to_aec(par)
    assert isinstance(aec, pettingzoo.AECEnv) and conversions.aec_to_parallel(aec) is par
    assert isinstance(conversions.aec_to_parallel(env(n_agents=3)), MinLQGEnv)
    assert isinstance(conversions.turn_based_aec_to_parallel(raw_env(n_agents=3)), MinLQGEnv)


def _run(par, seed, actions):
    """Observations, rewards and final infos of one episode of a parallel env (agent order of ``actions``)."""
    obs, _ = par.reset(seed=seed)
    out = [obs]
    for step in actions:
        obs, rewards, *_, infos = par.step(step)
        out += [obs, rewards]
    return out, infos


def test_the_generic_aec_to_parallel_wrapper_steps_the_same_game():
    """Through a wrapper, aec_to_parallel cannot unwrap: it steps the AEC env agent by agent."""
    ss = pytest.importorskip("supersuit")
    u = np.random.default_rng(0).uniform(-150, 150, (4, 3, 1)).astype(np.float32)  # some beyond the bound
    actions = [{f"agent_{i}": u[k, i] for i in range(3)} for k in range(4)]
    wrapped = conversions.aec_to_parallel(ss.clip_actions_v0(env(n_agents=3, n_steps=4)))
    assert isinstance(wrapped, conversions.aec_to_parallel_wrapper)
    parallel_api_test(conversions.aec_to_parallel(ss.clip_actions_v0(env(n_agents=3, n_steps=4))), num_cycles=10)
    got, got_infos = _run(wrapped, 3, actions)
    want, want_infos = _run(parallel_env(n_agents=3, n_steps=4), 3, actions)
    for a, b in zip(got, want, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert got_infos == want_infos


def test_clip_actions_v0_is_the_environment_s_own_clipping():
    ss = pytest.importorskip("supersuit")
    parallel_api_test(ss.clip_actions_v0(parallel_env(n_agents=5, n_steps=10)), num_cycles=20)
    u = np.random.default_rng(1).uniform(-300, 300, (3, 4, 1)).astype(np.float32)
    actions = [{f"agent_{i}": u[k, i] for i in range(4)} for k in range(3)]
    got, _ = _run(ss.clip_actions_v0(parallel_env(n_agents=4, n_steps=3)), 5, actions)
    want, _ = _run(parallel_env(n_agents=4, n_steps=3), 5, actions)
    for a, b in zip(got, want, strict=True):
        assert all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("wrapper", ["supersuit.black_death_v3", "pettingzoo.BlackDeathParallelV4"])
def test_black_death_runs_past_the_end(wrapper):
    if wrapper.startswith("supersuit"):
        wrap = pytest.importorskip("supersuit").black_death_v3
    else:
        wrap = BlackDeathParallelV4
    e = wrap(parallel_env(n_agents=3, n_steps=3))
    obs, infos = e.reset(seed=0)
    assert set(infos) == set(obs) == {"agent_0", "agent_1", "agent_2"}
    for _ in range(3):
        obs, rewards, terminations, truncations, infos = e.step(_zeros(e))
    assert e.unwrapped.agents == [] and set(infos["agent_0"]) >= set(INFO_KEYS)
    if e.agents:  # black_death_v3 keeps the agents (its end test needs truncations too): zeros after the end
        obs, rewards, *_ = e.step(_zeros(e))
        assert all(not o.any() for o in obs.values()) and set(rewards.values()) == {0.0}
    else:
        assert all(terminations.values()) and not any(truncations.values())


def test_black_death_v4_passes_the_parallel_api_test():
    parallel_api_test(BlackDeathParallelV4(parallel_env(n_agents=6, n_steps=10)), num_cycles=30)


def test_turn_based_aec_to_parallel_runs_an_episode():
    par = conversions.turn_based_aec_to_parallel(env(n_agents=3, n_steps=2))
    obs, infos = par.reset(seed=0)
    steps = 0
    while par.agents:
        obs, rewards, terminations, truncations, infos = par.step({a: par.action_space(a).sample() for a in par.agents})
        steps += 1
        assert all(set(INFO_KEYS) <= set(info) for info in infos.values())
        assert all(("active_agent" in info) == bool(par.agents) for info in infos.values())  # written while live
    assert steps == 3 * 2  # one agent acts per parallel step
    assert all(infos[a]["destination"] >= 0 for a in infos)


@pytest.mark.parametrize("aec", [False, True])
def test_wrappers_that_need_finite_bounds_refuse_with_an_explanation(aec):
    """Rescaling [low, high] onto a range needs finite bounds; normalize is the documented alternative."""
    if aec:
        with pytest.raises(AssertionError, match="infinite bounds"):
            RescaleObservationV1(env(n_agents=3))
    else:
        with pytest.raises(AssertionError, match="infinite bounds"):
            RescaleObservationParallelV1(parallel_env(n_agents=3))
    ss = pytest.importorskip("supersuit")
    with pytest.raises(AssertionError, match="infinite bounds"):
        ss.normalize_obs_v0(env(n_agents=3) if aec else parallel_env(n_agents=3)).reset(seed=0)
    doc = (ROOT / "docs" / "ecosystem.md").read_text()
    for name in ("RescaleObservationV1", "normalize_obs_v0", "minlqg_env.wrappers.normalize"):
        assert name in doc


# -------------------------------------------------------------------- the wrappers module
def test_normalised_env_is_the_raw_env_with_scaled_actions_and_observations():
    p, bound = preset("hetero-2"), 40.0
    scaling = ObservationScaling(n=p.n, k=p.k, state_scale=4.0, mean_scale=2.0)  # to see it applied
    norm = normalize(parallel_env(params=p, n_agents=5, n_steps=3, action_bound=bound), obs_scaling=scaling)
    raw = parallel_env(params=p, n_agents=5, n_steps=3, action_bound=bound)
    assert isinstance(norm, NormalizedParallelEnv) and norm.unwrapped is not raw
    assert norm.action_space("agent_0") == gymnasium.spaces.Box(-1.0, 1.0, (p.m,), np.float32)
    assert norm.observation_space("agent_3") is norm.observation_space("agent_0")
    assert norm.observation_space("agent_0") == scaling.observation_space()
    obs_n, info_n = norm.reset(seed=4)
    obs_r, info_r = raw.reset(seed=4)
    a = np.random.default_rng(2).uniform(-1.5, 1.5, (3, 5, p.m)).astype(np.float32)  # some beyond [-1, 1]
    for k in range(3):
        for agent in raw.possible_agents:
            np.testing.assert_allclose(obs_n[agent], scaling.apply(obs_r[agent]), rtol=1e-6)
            assert norm.observation_space(agent).contains(obs_n[agent])
        assert info_n == info_r
        step = dict(zip(raw.possible_agents, a[k], strict=True))
        obs_n, rew_n, term_n, trunc_n, info_n = norm.step(step)
        obs_r, rew_r, term_r, trunc_r, info_r = raw.step(
            {g: np.clip(v.astype(np.float64) * bound, -bound, bound) for g, v in step.items()}
        )
        assert rew_n == rew_r and term_n == term_r and trunc_n == trunc_r
    assert info_n == info_r and norm.agents == [] and norm.step({}) == ({}, {}, {}, {}, {})
    np.testing.assert_array_equal(norm.state(), raw.state())


@pytest.mark.parametrize("dtype", [np.int64, np.int8, np.uint8, np.float32])
def test_normalised_env_scales_integer_actions_as_it_scales_floats(dtype):
    """``{agent: 1}`` in integers is the normalised action 1, the control ``action_bound`` (round 8's #260: passed on
    unscaled, as the control 1)."""
    p, bound = preset("paper"), 40.0
    norm = normalize(parallel_env(params=p, n_agents=3, n_steps=3, action_bound=bound))
    raw = parallel_env(params=p, n_agents=3, n_steps=3, action_bound=bound)
    norm.reset(seed=4)
    raw.reset(seed=4)
    ones = {agent: np.ones(p.m, dtype=dtype) for agent in raw.possible_agents}
    _, rew_n, *_ = norm.step(ones)
    _, rew_r, *_ = raw.step({agent: np.full(p.m, bound) for agent in raw.possible_agents})
    assert rew_n == rew_r
    np.testing.assert_array_equal(norm.state(), raw.state())


def test_normalised_aec_env_is_the_raw_aec_env_with_scaled_observations():
    norm, raw = normalize(env(n_agents=3, n_steps=2)), env(n_agents=3, n_steps=2)
    assert isinstance(norm, pettingzoo.utils.wrappers.OrderEnforcingWrapper)
    norm.reset(seed=1)
    raw.reset(seed=1)
    mult = ObservationScaling.from_params(MinLQGParams.paper()).multipliers
    for _agent in norm.agent_iter():
        obs, reward, termination, truncation, info = norm.last()
        raw_obs, raw_reward, *_, raw_info = raw.last()
        np.testing.assert_allclose(obs, raw_obs * mult, rtol=1e-6)
        assert (reward, info) == (raw_reward, raw_info)
        action = None if termination or truncation else np.array([0.25], np.float32)
        norm.step(action)
        raw.step(None if action is None else action * 100.0)


def test_normalised_env_leaves_the_action_checks_to_the_environment():
    norm = normalize(parallel_env(n_agents=3, n_steps=2))
    norm.reset(seed=0)
    good = {a: np.zeros(1, np.float32) for a in norm.possible_agents}
    with pytest.raises(ValueError, match="agent_1: 'left'"):
        norm.step({**good, "agent_1": "left"})
    with pytest.raises(ValueError, match="finite; 1 agent"):
        norm.step({**good, "agent_2": np.array([np.nan])})
    with pytest.raises(ValueError, match=r"missing actions for 1 agent\(s\): \['agent_0'\]"):
        norm.step({a: v for a, v in good.items() if a != "agent_0"})
    with pytest.raises(TypeError, match="actions must be a dict"):
        norm.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="unknown agent 'agent_9'"):
        norm.action_space("agent_9")
    with pytest.raises(ValueError, match="unknown agent 'agent_9'"):
        norm.observation_space("agent_9")


def test_normalize_checks_its_arguments():
    with pytest.raises(TypeError, match="env must be a Min-LQG ParallelEnv"):
        NormalizedParallelEnv(env(n_agents=2))
    with pytest.raises(TypeError, match="env must be a Min-LQG ParallelEnv"):
        normalize(object())
    with pytest.raises(ValueError, match=r"obs_scaling is for a game with \(n, k\) = \(2, 1\)"):
        normalize(parallel_env(n_agents=2), obs_scaling=ObservationScaling(n=2, k=1, state_scale=1.0))
    with pytest.raises(TypeError, match=r"obs_scaling must be an ObservationScaling, its to_dict\(\), or None"):
        normalize(parallel_env(n_agents=2), obs_scaling=2.0)
    as_dict = {"n": 1, "k": 1, "state_scale": 2.0, "mean_scale": 5.0}
    assert normalize(parallel_env(n_agents=2), obs_scaling=as_dict).obs_scaling == ObservationScaling(**as_dict)


def test_controls_and_the_normalised_action_space():
    assert normalized_action_space(2) == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    a = np.array([[0.5, -1.0], [2.0, 0.0]], dtype=np.float32)
    u = controls(a, 30.0)
    assert u.dtype == np.float64 and np.array_equal(u, [[15.0, -30.0], [60.0, 0.0]])
    e = MinLQGEnv(preset("planar-3"), n_agents=2, n_steps=2, action_bound=30.0)
    f = MinLQGEnv(preset("planar-3"), n_agents=2, n_steps=2, action_bound=30.0)
    e.reset_arrays(seed=0)
    f.reset_arrays(seed=0)
    # beyond [-1, 1] acts as clip(a, -1, 1): the environment clips the control
    np.testing.assert_array_equal(e.step_arrays(u)[1], f.step_arrays(np.clip(a, -1, 1) * 30.0)[1])
    with pytest.raises(ValueError, match="m must be a positive integer"):
        normalized_action_space(0)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_the_scaled_space_is_the_raw_space_scaled(name):
    p = preset(name)
    s = ObservationScaling.from_params(p)
    raw, scaled, mult = ObservationLayout.from_params(p).observation_space(), s.observation_space(), s.multipliers
    np.testing.assert_array_equal(scaled.low, raw.low * mult)
    np.testing.assert_array_equal(scaled.high, raw.high * mult)
    obs = MinLQGEnv(p, n_agents=9, n_steps=2).reset_arrays(seed=0)
    assert all(scaled.contains(o) for o in s.apply(obs))


def test_every_client_uses_the_one_scaling():
    """The SB3 VecEnv and the PettingZoo wrapper give the same spaces and observations."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import env as sb3

    assert sb3.ObservationScaling is ObservationScaling
    p = preset("planar-3")
    venv = sb3.vec_env(p, n_agents=4, n_steps=3, seed=8)
    norm = normalize(parallel_env(params=p, n_agents=4, n_steps=3))
    assert venv.observation_space == norm.observation_space("agent_0")
    assert venv.action_space == norm.action_space("agent_0")
    obs, _ = norm.reset(seed=8)
    np.testing.assert_array_equal(venv.reset(), np.stack(list(obs.values())))


def test_resolve_accepts_a_scaling_its_dict_or_none():
    p = preset("hetero-2")
    s = ObservationScaling(n=1, k=2, state_scale=3.0)
    assert ObservationScaling.resolve(None, p) == ObservationScaling.from_params(p)
    assert ObservationScaling.resolve(s, p) is s
    assert ObservationScaling.resolve(s.to_dict(), p) == s


def test_default_scales_are_initial_spread_and_destinations():
    s = ObservationScaling.from_params(MinLQGParams.paper())
    assert (s.state_scale, s.mean_scale) == (1.0, 10.0)
    assert np.allclose(s.multipliers, [1.0, 1.0, 0.1])
    p = MinLQGParams.paper(initial_cov=4.0, destinations=(-2.0, 5.0))
    assert np.allclose(ObservationScaling.from_params(p).multipliers, [0.5, 1.0, 0.2])


def test_scales_fall_back_to_destinations_and_one():
    p = MinLQGParams.paper(destinations=(-0.5, 3.0), initial_cov=0.0)
    assert ObservationScaling.from_params(p).state_scale == 3.0
    p0 = MinLQGParams.paper(destinations=(0.0,), initial_mean=0.0, initial_cov=0.0)
    s0 = ObservationScaling.from_params(p0)
    assert (s0.state_scale, s0.mean_scale) == (1.0, 1.0)
    assert ObservationScaling(n=1, k=1, state_scale=2.0).mean_scale == 2.0


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_scaling_matches_layout_and_inverts(name):
    params = preset(name)
    s = ObservationScaling(n=params.n, k=params.k, state_scale=2.5, mean_scale=7.0)
    assert ObservationScaling.from_params(params).layout == ObservationLayout.from_params(params)
    env = MinLQGEnv(params, n_agents=5, n_steps=3)
    raw = env.reset_arrays(seed=1)
    scaled = s.apply(raw)
    layout = env.observation_layout
    assert scaled.dtype == np.float32 and scaled.shape == raw.shape
    assert np.allclose(scaled[:, layout.state], raw[:, layout.state] / 2.5)
    assert np.allclose(scaled[:, layout.mean], raw[:, layout.mean] / 7.0)
    assert np.array_equal(scaled[:, layout.time], raw[:, layout.time])
    assert np.array_equal(scaled[:, layout.type], raw[:, layout.type])
    assert np.allclose(s.invert(scaled), raw, rtol=1e-6)
    assert ObservationScaling.from_dict(json.loads(json.dumps(s.to_dict()))) == s


@pytest.mark.parametrize(
    "d",
    [
        {"n": 1, "k": 1, "scale": 3.0},
        {"n": 1, "k": 1, "state_scale": 3.0},
        [1, 1, 3.0, 3.0],
        {"n": 1, "k": 1, "state_scale": 1.0, "mean_scale": 1.0, "extra": 0},
    ],
)
def test_scaling_from_dict_needs_exactly_its_keys(d):
    msg = (
        r"an observation scaling must be a dict with the keys \['n', 'k', 'state_scale', 'mean_scale'\] "
        r"\(and optionally 'observe_mean'\), got "
    )
    with pytest.raises(ValueError, match=msg):
        ObservationScaling.from_dict(d)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(n=True), "n must be a positive integer, got True"),
        (dict(k=1.5), "k must be a positive integer, got 1.5"),
        (dict(n=0), "n must be a positive integer, got 0"),
        (dict(state_scale="2.0"), "state_scale must be a positive finite real number, got '2.0'"),
        (dict(state_scale=True), "state_scale must be a positive finite real number, got True"),
        (dict(mean_scale=2j), r"mean_scale must be a positive finite real number, got 2j"),
        (dict(mean_scale=-1.0), "mean_scale must be a positive finite real number, got -1.0"),
    ],
)
def test_scaling_rejects_what_is_not_a_scale(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ObservationScaling(**{"n": 1, "k": 1, "state_scale": 1.0, **kwargs})


def test_scaling_validation():
    with pytest.raises(ValueError, match="state_scale must be a positive finite"):
        ObservationScaling(n=1, k=1, state_scale=0.0)
    with pytest.raises(ValueError, match="mean_scale must be a positive finite"):
        ObservationScaling(n=1, k=1, state_scale=1.0, mean_scale=float("inf"))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        ObservationScaling(n=1, k=1, state_scale=1.0).apply(np.zeros((2, 4)))


# ----------------------------------------------------------------- versioned module, registry
def test_versioned_module_exposes_the_factories():
    assert (minlqg_v0.env, minlqg_v0.parallel_env, minlqg_v0.raw_env) == (env, parallel_env, raw_env)
    assert set(minlqg_v0.__all__) >= {"env", "parallel_env", "raw_env"}
    assert isinstance(minlqg_v0.parallel_env(n_agents=2), MinLQGEnv)
    assert isinstance(minlqg_v0.raw_env(n_agents=2), conversions.parallel_to_aec_wrapper)
    assert minlqg_v0.env(n_agents=2).metadata["name"] == "minlqg_v0" == str(minlqg_v0.parallel_env(n_agents=2))


@pytest.mark.parametrize("kind", ["parallel", "aec"])
def test_the_registry_resolves_the_metadata_name(kind):
    name = minlqg_v0.parallel_env(n_agents=2).metadata["name"]
    for env_id in (name, "minlqg-v0", "minlqg/MinLQG-v0"):
        made = pettingzoo.make(kind, env_id, n_agents=3, max_cycles=4)
        assert isinstance(made.unwrapped, MinLQGEnv) and made.unwrapped.n_steps == 4
        assert made.metadata["name"] == name
    assert pettingzoo.spec(kind, name).entry_point.startswith("minlqg_env.")
    assert isinstance(pettingzoo.make(kind, name), pettingzoo.ParallelEnv if kind == "parallel" else pettingzoo.AECEnv)


# ------------------------------------------------------------- the recipes of docs/ecosystem.md
# Each recipe_* function's body, up to its `return` line, is one ```python block of
# docs/ecosystem.md, the block marked with the function's name (in this order);
# test_the_recipes_are_the_doc_s_code_blocks checks that the copies agree.
def recipe_registry():
    # docs/ecosystem.md, "PettingZoo" / "Importing and registry ids"
    import pettingzoo

    from minlqg_env import minlqg_v0  # the versioned module, as PettingZoo's own families have

    par = minlqg_v0.parallel_env(n_agents=10)  # the ParallelEnv (MinLQGEnv)
    aec = minlqg_v0.env(n_agents=10)  # the AEC env, in PettingZoo's OrderEnforcingWrapper
    assert par.metadata["name"] == "minlqg_v0"
    # Importing minlqg_env registers it, under its metadata name and as minlqg/MinLQG-v0:
    par = pettingzoo.make("parallel", par.metadata["name"], n_agents=10)
    aec = pettingzoo.make("aec", "minlqg/MinLQG-v0", n_agents=10, max_cycles=50)  # max_cycles = n_steps
    return par, aec


def recipe_normalised_parallel():
    # docs/ecosystem.md, "PettingZoo" / "Normalised actions and observations", first block
    from minlqg_env import minlqg_v0
    from minlqg_env.wrappers import normalize

    env = normalize(minlqg_v0.parallel_env(n_agents=50, n_steps=100))
    observations, infos = env.reset(seed=0)
    paid = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        for agent, reward in rewards.items():
            paid[agent] -= reward
    # paid[agent] is infos[agent]["cost"], the agent's realised cost J_i
    return env, paid, infos


def recipe_normalised_aec():
    # docs/ecosystem.md, "PettingZoo" / "Normalised actions and observations", second block
    from minlqg_env import minlqg_v0
    from minlqg_env.wrappers import normalize

    env = normalize(minlqg_v0.env(n_agents=10, n_steps=20))
    env.reset(seed=0)
    for agent in env.agent_iter():
        observation, reward, termination, truncation, info = env.last()
        action = None if termination or truncation else env.action_space(agent).sample()
        env.step(action)
    env.close()
    return env


def recipe_supersuit_sb3():
    # docs/ecosystem.md, "SuperSuit and Stable-Baselines3"
    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from minlqg_env import minlqg_v0
    from minlqg_env.integrations.sb3 import SeedableVecEnv
    from minlqg_env.wrappers import normalize

    env = normalize(minlqg_v0.parallel_env(n_agents=16, n_steps=20))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)  # one slot per agent
    venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=0, base_class="stable_baselines3")  # 2 populations
    venv = VecMonitor(SeedableVecEnv(venv))
    model = PPO("MlpPolicy", venv, n_steps=20, batch_size=160, gamma=1.0, seed=0, device="cpu")
    model.learn(total_timesteps=1_280)
    return model


def recipe_native_sb3():
    # docs/ecosystem.md, "The native Stable-Baselines3 VecEnv"
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from minlqg_env.integrations.sb3 import vec_env

    venv = vec_env(n_agents=64, n_steps=20, copies=2, seed=0)  # num_envs = 128, one slot per agent
    venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=1.0)
    model = PPO("MlpPolicy", venv, n_steps=20, batch_size=640, gamma=1.0, seed=0, device="cpu")
    model.learn(total_timesteps=5_120)
    return model


RECIPES = [recipe_registry, recipe_normalised_parallel, recipe_normalised_aec, recipe_supersuit_sb3, recipe_native_sb3]


def _recipe_code(fn) -> str:
    """The body of a recipe_* function without its doc comment and its ``return`` line, dedented."""
    return _recipe_body(inspect.getsource(fn))


def _recipe_body(source: str) -> str:
    """:func:`_recipe_code` of a function's source text."""
    lines = source.splitlines()[2:]  # drop the def line and the docs/ecosystem.md comment
    assert lines[-1].lstrip().startswith("return ")
    return textwrap.dedent("\n".join(lines[:-1])).strip()


def _recipe_sources(test_file: str) -> dict[str, str]:
    """``{name: source}`` of the recipe_* functions of tests/<test_file>.py, in file order, read without
    importing it (tests/test_ecosystem.py's recipes need torch, BenchMARL or ray)."""
    source = (ROOT / "tests" / f"{test_file}.py").read_text()
    return {
        node.name: ast.get_source_segment(source, node)
        for node in ast.parse(source).body
        if isinstance(node, ast.FunctionDef) and node.name.startswith("recipe_")
    }


def test_the_recipes_are_the_doc_s_code_blocks():
    doc = (ROOT / "docs" / "ecosystem.md").read_text()
    marked = re.findall(r"<!-- the test tests/(\w+)\.py::(\w+) runs this block -->\n```python\n(.*?)```", doc, re.S)
    assert len(marked) == doc.count("```python")  # every python block is a recipe that a test runs
    assert [name for file, name, _ in marked if file == "test_conformance"] == [fn.__name__ for fn in RECIPES]
    for test_file in ("test_conformance", "test_ecosystem"):
        sources = _recipe_sources(test_file)
        # every recipe of the file is on the page, in the file's order
        assert [name for file, name, _ in marked if file == test_file] == list(sources)
        for file, name, block in marked:
            if file == test_file:
                expected = _recipe_body(sources[name])
                assert block.strip() == expected, f"docs/ecosystem.md's block for {name} differs from {file}.py"
    assert {file for file, _, _ in marked} == {"test_conformance", "test_ecosystem"}


def test_recipe_registry():
    par, aec = recipe_registry()
    assert isinstance(par, MinLQGEnv) and par.n_agents == 10
    assert isinstance(aec, pettingzoo.AECEnv) and aec.unwrapped.n_steps == 50


def test_recipe_normalised_parallel():
    env, paid, infos = recipe_normalised_parallel()
    assert env.agents == [] and set(paid) == set(infos) == set(env.possible_agents)
    for agent, cost in paid.items():
        assert cost == pytest.approx(infos[agent]["cost"], rel=1e-9)
        assert infos[agent]["destination"] in (0, 1)


def test_recipe_normalised_aec():
    env = recipe_normalised_aec()
    assert env.agents == [] and env.unwrapped.step_index == 20


def test_recipe_supersuit_sb3_is_reproducible():
    pytest.importorskip("supersuit")
    torch = pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    first, second = recipe_supersuit_sb3(), recipe_supersuit_sb3()
    assert first.num_timesteps == 1_280 and len(first.ep_info_buffer) > 0  # VecMonitor saw episodes
    before = type(first.policy)(first.observation_space, first.action_space, lambda _: 0.0).state_dict()
    weights = [first.policy.state_dict(), second.policy.state_dict()]
    assert weights[0].keys() == weights[1].keys()
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])  # same seed, same policy
    assert any(not torch.equal(weights[0][k], before[k]) for k in before)  # and it learned something


def test_recipe_native_sb3():
    pytest.importorskip("stable_baselines3")
    model = recipe_native_sb3()
    assert model.num_timesteps == 5_120 and model.get_env().num_envs == 128
    assert len(model.ep_info_buffer) > 0
