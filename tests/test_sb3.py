"""The SB3 adapter :mod:`minlqg_env.integrations.sb3` and its :class:`~minlqg_env.integrations.sb3.SB3Policy`.

The adapter is checked against the raw environment stepped by hand (same seed, same controls):
shapes, dtypes, the fixed observation scaling, action rescaling, auto-reset with terminal
observations and Monitor-style episode infos, seeding, copies, attribute access, and that SB3's
algorithms run on it. SB3Policy must reproduce the saved model's actions exactly.
"""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch  # noqa: E402
from stable_baselines3 import A2C, PPO, SAC, TD3  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from minlqg_env.env import INFO_KEYS, MinLQGEnv, parallel_env  # noqa: E402
from minlqg_env.integrations.sb3 import MinLQGVecEnv, SB3Policy, SeedableVecEnv, vec_env  # noqa: E402
from minlqg_env.params import PRESETS, MinLQGParams, preset  # noqa: E402
from minlqg_env.wrappers import ObservationScaling, normalize  # noqa: E402

torch.set_num_threads(1)

N, STEPS = 6, 4


def random_actions(rng: np.random.Generator, num_envs: int, m: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(num_envs, m)).astype(np.float32)


# ----------------------------------------------------------------------------- params
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_params_round_trip_through_json(name):
    params = preset(name)
    assert MinLQGParams.from_dict(json.loads(json.dumps(params.to_dict()))) == params


# ------------------------------------------------------------------ the VecEnv adapter
@pytest.mark.parametrize("name", ["paper", "planar-3", "hetero-2"])
@pytest.mark.parametrize("copies", [1, 3])
def test_spaces_shapes_dtypes(name, copies):
    params = preset(name)
    venv = vec_env(params, n_agents=N, n_steps=STEPS, copies=copies, seed=0)
    raw_dim = MinLQGEnv(params, n_agents=N, n_steps=STEPS).observation_layout.dim
    assert venv.num_envs == N * copies
    assert venv.action_space == gymnasium.spaces.Box(-1.0, 1.0, (params.m,), np.float32)
    assert venv.observation_space.shape == (raw_dim,) and venv.observation_space.dtype == np.float32
    obs = venv.reset()
    assert obs.shape == (N * copies, raw_dim) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs[0])
    rng = np.random.default_rng(0)
    obs, rew, done, infos = venv.step(random_actions(rng, venv.num_envs, params.m))
    assert obs.shape == (N * copies, raw_dim) and obs.dtype == np.float32
    assert rew.shape == (N * copies,) and rew.dtype == np.float32
    assert done.shape == (N * copies,) and done.dtype == np.bool_ and not done.any()
    assert isinstance(infos, list) and len(infos) == N * copies
    assert all(list(i) == list(INFO_KEYS) and i["destination"] == -1 for i in infos)  # the env's infos
    assert len({id(i) for i in infos}) == N * copies


def test_matches_raw_env_with_rescaled_actions_and_auto_reset():
    """Slot i of the adapter is agent i of a raw env seeded alike and driven by a * bound."""
    params = MinLQGParams.paper()
    bound = 40.0
    scale = ObservationScaling(n=1, k=1, state_scale=4.0, mean_scale=2.0)  # to see it applied
    venv = vec_env(params, n_agents=N, n_steps=STEPS, seed=7, action_bound=bound, obs_scaling=scale)
    raw = MinLQGEnv(params, n_agents=N, n_steps=STEPS, action_bound=bound)
    assert venv.obs_scaling is scale
    obs = venv.reset()
    assert np.allclose(obs, scale.apply(raw.reset_arrays(seed=7)))
    rng = np.random.default_rng(1)
    total = np.zeros(N)
    for step in range(STEPS):
        a = random_actions(rng, N, 1)
        a[0] = 1.7  # out of [-1, 1]: applied as the clipped bound
        obs, rew, done, infos = venv.step(a)
        raw_obs, raw_rew, terminated, raw_info = raw.step_arrays(np.clip(a.astype(np.float64) * bound, -bound, bound))
        total += raw_rew
        assert np.allclose(rew, raw_rew, rtol=1e-6)
        assert np.all(done == terminated) and terminated == (step == STEPS - 1)
    # the last step: terminal observations, episode infos, then the reset population
    for i, info in enumerate(infos):
        assert np.allclose(info["terminal_observation"], scale.apply(raw_obs[i]))
        assert info["terminal_observation"].dtype == np.float32
        assert info["TimeLimit.truncated"] is False
        assert info["episode"]["l"] == STEPS
        assert info["episode"]["r"] == pytest.approx(total[i])
        assert info["episode"]["r"] == pytest.approx(-raw_info["cost"][i])
        for key in ("destination", "state_cost", "control_cost", "terminal_cost", "cost"):
            assert info[key] == pytest.approx(raw_info[key][i])
    assert np.all(obs[:, 1] == 0.0)  # t/T of the new episode
    assert not np.allclose(obs, infos[0]["terminal_observation"])
    # the next episode continues the generator, like raw.reset_arrays() without a seed
    assert np.allclose(obs, scale.apply(raw.reset_arrays()))
    obs2, *_ = venv.step(np.zeros((N, 1), np.float32))
    assert np.allclose(obs2, scale.apply(raw.step_arrays(np.zeros((N, 1)))[0]))
    # the second episode's returns start from 0 at the automatic reset: each is that episode's own cost
    for _ in range(STEPS - 1):
        a = random_actions(rng, N, 1)
        obs, rew, done, infos = venv.step(a)
        raw_obs, raw_rew, terminated, raw_info = raw.step_arrays(np.clip(a.astype(np.float64) * bound, -bound, bound))
    assert done.all() and terminated
    returns = np.array([info["episode"]["r"] for info in infos])
    np.testing.assert_allclose(returns, -raw_info["cost"], rtol=1e-5)


def test_seeding_reproducible_and_copies_independent():
    def rollout(venv):
        rng = np.random.default_rng(3)
        out = [venv.reset()]
        for _ in range(2 * STEPS):
            out.append(venv.step(random_actions(rng, venv.num_envs, 1))[0])
        return np.stack(out)

    a = rollout(vec_env(n_agents=N, n_steps=STEPS, copies=2, seed=11))
    b = rollout(vec_env(n_agents=N, n_steps=STEPS, copies=2, seed=11))
    c = rollout(vec_env(n_agents=N, n_steps=STEPS, copies=2, seed=12))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert not np.allclose(a[:, :N], a[:, N:])  # the two populations differ
    # seed() then reset() replays the first episode; the seeds follow SB3's seed + idx
    venv = vec_env(n_agents=N, n_steps=STEPS, copies=2)
    assert venv.seed(11) == [11 + i for i in range(2 * N)]
    assert np.array_equal(rollout(venv), a)
    # population c is seeded with the seed of its first slot
    raw = MinLQGEnv(n_agents=N, n_steps=STEPS)
    assert np.allclose(a[0, N:], ObservationScaling.from_params(raw.params).apply(raw.reset_arrays(seed=11 + N)))


def test_step_validation():
    venv = vec_env(n_agents=N, n_steps=STEPS, seed=0)
    venv.reset()
    msg = r"actions \(num_envs = 6\) must have shape \(n_agents, m\) = \(6, 1\) or \(6,\), got shape \(7, 1\)"
    with pytest.raises(ValueError, match=msg):
        venv.step(np.zeros((N + 1, 1)))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    with pytest.raises(ValueError, match="copies"):
        vec_env(n_agents=N, copies=0)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.full((N, 1), "0.5"), "got strings"),
        (np.ones((N, 1), dtype=bool), "got booleans"),
        (np.ones((N, 1), dtype=complex), "got complex numbers"),
        (None, "got objects"),
        (np.array([[np.nan]] + [[0.0]] * (N - 1)), r"must be finite; 1 agent\(s\) have NaN or inf: agent_0"),
    ],
)
def test_step_actions_must_be_real_numbers(actions, message):
    venv = vec_env(n_agents=N, n_steps=STEPS, seed=0)
    venv.reset()
    with pytest.raises(ValueError, match=r"actions \(num_envs = 6\) .*" + message):
        venv.step(actions)


@pytest.mark.parametrize("copies", [0, True, 1.5, "2"])
def test_copies_must_be_a_positive_integer(copies):
    with pytest.raises(ValueError, match=f"copies must be a positive integer, got {copies!r}"):
        vec_env(n_agents=N, copies=copies)


def test_obs_scaling_must_be_a_scaling():
    with pytest.raises(
        TypeError, match=r"obs_scaling must be an ObservationScaling, its to_dict\(\), or None, got str"
    ):
        vec_env(n_agents=N, obs_scaling="unit")
    with pytest.raises(ValueError, match=r"obs_scaling is for a game with \(n, k\) = \(2, 1\)"):
        vec_env(n_agents=N, obs_scaling=ObservationScaling(n=2, k=1, state_scale=1.0))
    as_dict = {"n": 1, "k": 1, "state_scale": 2.0, "mean_scale": 4.0}
    assert vec_env(n_agents=N, obs_scaling=as_dict).obs_scaling == ObservationScaling(**as_dict)


@pytest.mark.parametrize("seed", [np.int64(11), np.uint32(11)])
def test_numpy_integer_seeds(seed):
    expected = vec_env(n_agents=N, n_steps=STEPS, seed=11).reset()
    np.testing.assert_array_equal(vec_env(n_agents=N, n_steps=STEPS, seed=seed).reset(), expected)
    venv = vec_env(n_agents=N, n_steps=STEPS)
    assert venv.seed(seed) == list(range(11, 11 + N)) and all(type(s) is int for s in venv._seeds)
    np.testing.assert_array_equal(venv.reset(), expected)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_seeds(seed):
    msg = f"seed must be a non-negative integer, got {seed!r}"
    with pytest.raises(ValueError, match=msg):
        vec_env(n_agents=N, seed=seed)
    with pytest.raises(ValueError, match=msg):
        vec_env(n_agents=N).seed(seed)


def test_get_set_attr_and_env_method():
    venv = vec_env(n_agents=N, n_steps=STEPS, copies=2, seed=0)
    venv.reset()
    assert venv.get_attr("n_agents") == [N] * (2 * N)
    assert venv.get_attr("step_index", [0, N]) == [0, 0]
    assert venv.has_attr("dt") and not venv.has_attr("no_such_attribute")
    venv.set_attr("marker", "x", indices=[N + 1])
    assert venv.get_attr("marker", N) == ["x"] and not hasattr(venv.envs[0], "marker")
    # one call per population, the result repeated per slot
    states = venv.env_method("state", indices=[0, 1, N])
    assert len(states) == 3 and states[0] is states[1] and states[0] is not states[2]
    assert venv.env_is_wrapped(gymnasium.Wrapper) == [False] * (2 * N)
    with pytest.raises(IndexError):
        venv.get_attr("dt", 2 * N)
    assert venv.render_mode is None


def test_render_images_per_population():
    pytest.importorskip("matplotlib")
    venv = vec_env(n_agents=N, n_steps=STEPS, copies=2, seed=0, render_mode="rgb_array")
    venv.reset()
    images = venv.get_images()
    assert len(images) == 2 and images[0].ndim == 3 and images[0].dtype == np.uint8


def test_vecnormalize_passes_terminal_observation():
    venv = VecNormalize(vec_env(n_agents=N, n_steps=STEPS, seed=0), norm_obs=False, norm_reward=True, gamma=1.0)
    obs = venv.reset()
    for _ in range(STEPS):
        obs, rew, done, infos = venv.step(np.zeros((N, 1), np.float32))
    assert done.all() and all("terminal_observation" in i for i in infos)
    assert np.all(np.isfinite(rew))


@pytest.mark.parametrize("algo", [PPO, A2C, SAC, TD3])
def test_sb3_algorithms_accept_it(algo):
    venv = vec_env(n_agents=N, n_steps=STEPS, seed=0)
    kwargs = {"n_steps": STEPS} if algo in (PPO, A2C) else {"learning_starts": 8, "batch_size": 16}
    if algo is PPO:
        kwargs["batch_size"] = N * STEPS
    model = algo("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [8]}, **kwargs)
    model.learn(total_timesteps=3 * N * STEPS)
    assert model.num_timesteps >= 3 * N * STEPS
    assert len(model.ep_info_buffer) > 0  # the Monitor-style episode infos were read
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (N, 1) and np.all(np.abs(actions) <= 1.0)


def test_ppo_seed_is_reproducible():
    def run():
        venv = vec_env(n_agents=N, n_steps=STEPS)
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=STEPS,
            batch_size=N * STEPS,
            seed=0,
            device="cpu",
            policy_kwargs={"net_arch": [8]},
        )
        model.learn(total_timesteps=2 * N * STEPS)
        return model.predict(venv.reset(), deterministic=True)[0]

    assert np.array_equal(run(), run())


def _supersuit_venv(ss, copies, **kwargs):
    venv = ss.pettingzoo_env_to_vec_env_v1(normalize(parallel_env(n_agents=4, n_steps=STEPS, **kwargs)))
    return ss.concat_vec_envs_v1(venv, copies, num_cpus=0, base_class="stable_baselines3")


def test_supersuit_vec_env_cannot_be_seeded_without_the_adapter():
    ss = pytest.importorskip("supersuit")
    with pytest.raises(AttributeError, match="'ConcatVecEnv' object has no attribute 'seed'"):
        PPO("MlpPolicy", _supersuit_venv(ss, 1), seed=0, device="cpu")


def test_seedable_vec_env_seeds_copy_c_with_seed_plus_c():
    ss = pytest.importorskip("supersuit")
    venv = SeedableVecEnv(_supersuit_venv(ss, 2))
    assert venv.num_envs == 8 and venv.action_space == gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert venv.seed(np.int64(5)) == list(range(5, 13))
    obs = venv.reset()
    assert len(venv.reset_infos) == 8 and all(info["destination"] == -1 for info in venv.reset_infos)
    scaling = ObservationScaling.from_params(MinLQGParams.paper())
    for c in range(2):  # copy c is the environment reset with seed 5 + c
        raw = MinLQGEnv(n_agents=4, n_steps=STEPS).reset_arrays(seed=5 + c)
        np.testing.assert_allclose(obs[4 * c : 4 * c + 4], scaling.apply(raw), rtol=1e-6)
    assert not np.array_equal(venv.reset(), obs)  # a seed is used once; later resets continue
    venv.seed(5)
    np.testing.assert_array_equal(venv.reset(), obs)
    *_, dones, infos = venv.step(np.zeros((8, 1), np.float32))
    assert not dones.any() and all(set(INFO_KEYS) <= set(info) for info in infos)


def test_seedable_vec_env_checks_what_it_wraps():
    with pytest.raises(TypeError, match="venv must be SuperSuit's SB3 vector env"):
        SeedableVecEnv(vec_env(n_agents=N))
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got -1"):
        SeedableVecEnv(_supersuit_venv(pytest.importorskip("supersuit"), 1)).seed(-1)


def test_core_import_does_not_import_torch_or_sb3():
    code = (
        "import sys, minlqg_env, minlqg_env.evaluation, baselines; "
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------- SB3Policy
def _save_run(tmp_path, algo_cls, algo_name, params, bound, copies=1):
    from minlqg_env.integrations.sb3 import CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE

    scaling = ObservationScaling(n=params.n, k=params.k, state_scale=3.0, mean_scale=0.5)
    venv = VecNormalize(
        vec_env(params, n_agents=N, n_steps=STEPS, copies=copies, seed=0, action_bound=bound, obs_scaling=scaling),
        norm_obs=False,
        norm_reward=True,
        gamma=1.0,
    )
    kwargs = {"n_steps": STEPS, "batch_size": N * STEPS * copies} if algo_cls is PPO else {"learning_starts": 8}
    model = algo_cls("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [16]}, **kwargs)
    model.learn(total_timesteps=2 * N * STEPS * copies)
    base = venv.venv
    config = {
        "algo": algo_name,
        "params": params.to_dict(),
        "action_bound": base.action_bound,
        "obs_scaling": base.obs_scaling.to_dict(),
        "name": "test-run",
    }
    model.save(tmp_path / MODEL_FILE)
    venv.save(str(tmp_path / VECNORMALIZE_FILE))
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    return model, base


@pytest.mark.parametrize(
    ("algo_cls", "algo_name", "name"), [(PPO, "ppo", "paper"), (SAC, "sac", "hetero-2"), (PPO, "ppo", "planar-3")]
)
def test_sb3policy_round_trip(tmp_path, algo_cls, algo_name, name):
    params = preset(name)
    bound = 30.0
    model, base = _save_run(tmp_path, algo_cls, algo_name, params, bound)
    raw = MinLQGEnv(params, n_agents=N, n_steps=STEPS, action_bound=bound).reset_arrays(seed=5)
    expected = model.predict(base.obs_scaling.apply(raw), deterministic=True)[0].astype(np.float64) * bound
    for path in (tmp_path, tmp_path / "model.zip", tmp_path / "model"):
        policy = SB3Policy.load(path)
        u, state = policy.predict(raw, deterministic=True)
        assert u.shape == (N, params.m) and u.dtype == np.float64 and state is None
        assert np.array_equal(u, expected)
        assert np.all(np.abs(u) <= bound)
        assert policy.params == params and policy.action_bound == bound and policy.name == "test-run"
        assert (policy.obs_scaling.state_scale, policy.obs_scaling.mean_scale) == (3.0, 0.5)
    single, _ = policy.predict(raw[0])
    assert single.shape == (params.m,) and np.allclose(single, expected[0])


def test_sb3policy_protocol_and_errors(tmp_path):
    from minlqg_env.policies import Policy

    _save_run(tmp_path, PPO, "ppo", MinLQGParams.paper(), 100.0)
    policy = SB3Policy.load(tmp_path)
    assert isinstance(policy, Policy)
    assert "SB3Policy(ppo" in repr(policy)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        policy.predict(np.zeros((2, 4)))
    with pytest.raises(FileNotFoundError, match="no SB3 model"):
        SB3Policy.load(tmp_path / "missing")
    (tmp_path / "config.json").unlink()
    with pytest.raises(FileNotFoundError, match="config.json"):
        SB3Policy.load(tmp_path)


def test_sb3policy_scores_with_evaluate(tmp_path):
    from minlqg_env.evaluation import evaluate

    _save_run(tmp_path, PPO, "ppo", MinLQGParams.paper(), 100.0)
    report = evaluate(SB3Policy.load(tmp_path), n_agents=20, n_steps=STEPS, episodes=2, seed=0)
    assert report.policy == "test-run" and np.isfinite(report.cost_mean)


def test_vec_env_is_the_class():
    assert vec_env is MinLQGVecEnv
    assert isinstance(vec_env(n_agents=2, n_steps=1), MinLQGVecEnv)


@pytest.mark.parametrize("name", ["paper", "hetero-2", "planar-3"])
def test_shaped_rewards_sum_to_the_return_minus_each_agents_first_potential(name):
    from minlqg_env.shaping import terminal_potential

    params, n_agents, n_steps, copies = preset(name), 12, 8, 2
    kw = {"n_agents": n_agents, "n_steps": n_steps, "copies": copies, "seed": 5}
    plain, shaped = vec_env(params, **kw), vec_env(params, shaping=True, **kw)
    np.testing.assert_array_equal(plain.reset(), shaped.reset())
    gains = [terminal_potential(params, s, n_steps)[0] for s in range(params.k)]
    first = []  # Phi_0 of each slot, one agent at a time
    for env in shaped.envs:
        for x, s in zip(env.x, env.type_index, strict=True):
            d = x - params.destinations
            first.append(-min(0.5 * dj @ gains[s] @ dj for dj in d))
    rng = np.random.default_rng(1)
    total, total_shaped = np.zeros(plain.num_envs), np.zeros(plain.num_envs)
    for _ in range(n_steps):
        a = rng.uniform(-0.5, 0.5, size=(plain.num_envs, params.m))
        _, r, done, infos = plain.step(a)
        _, r_shaped, done_shaped, infos_shaped = shaped.step(a)
        total, total_shaped = total + r, total_shaped + r_shaped
        np.testing.assert_array_equal(done, done_shaped)
    assert done.all() and np.all(np.abs(r_shaped - r) > 0)
    np.testing.assert_allclose(total_shaped, total - np.array(first), rtol=1e-4, atol=1e-3)
    np.testing.assert_array_equal([i["episode"]["r"] for i in infos], [i["episode"]["r"] for i in infos_shaped])


def test_observe_mean_is_a_checked_bool_and_round_trips():
    hidden = ObservationScaling(n=1, k=1, state_scale=1.0, observe_mean=False)
    assert hidden.multipliers.tolist() == [1.0, 1.0, 0.0]
    assert ObservationScaling.from_dict(hidden.to_dict()) == hidden
    assert "observe_mean" not in ObservationScaling(n=1, k=1, state_scale=1.0).to_dict()
    with pytest.raises(TypeError, match="observe_mean must be True or False"):
        ObservationScaling(n=1, k=1, state_scale=1.0, observe_mean="no")
    with pytest.raises(ValueError, match="optionally 'observe_mean'"):
        ObservationScaling.from_dict({**hidden.to_dict(), "extra": 1})


@pytest.mark.parametrize("value", ["no", 1, None])
def test_shaping_and_observe_mean_are_checked_booleans(value):
    from minlqg_env.integrations.sb3 import BestResponseVecEnv
    from minlqg_env.learning.rl import RLOracle

    with pytest.raises(TypeError, match="shaping must be True or False"):
        vec_env(n_agents=4, n_steps=5, shaping=value)
    with pytest.raises(TypeError, match="shaping must be True or False"):
        BestResponseVecEnv(copies=4, n_steps=5, shaping=value)
    with pytest.raises(TypeError, match="observe_mean must be True or False"):
        RLOracle("ppo", observe_mean=value)
