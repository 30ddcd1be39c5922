"""RLlib: the MultiAgentEnv adapter, its registration, the shared-policy PPO config, and scoring a checkpoint.

Needs ``ray[rllib]`` (the second lock, ``constraints-rllib.txt``); skipped where it is not installed.
"""

import gymnasium
import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")

from ray.rllib.utils.pre_checks.env import check_multiagent_environments  # noqa: E402
from ray.tune.registry import ENV_CREATOR, _global_registry  # noqa: E402

from minlqg_env import MinLQGEnv, MinLQGParams  # noqa: E402
from minlqg_env.env import INFO_KEYS  # noqa: E402
from minlqg_env.evaluation import evaluate  # noqa: E402
from minlqg_env.integrations import rllib  # noqa: E402
from minlqg_env.integrations.rllib import MODULE_DIR, RLlibPolicy  # noqa: E402
from minlqg_env.wrappers import ObservationScaling  # noqa: E402

N, STEPS = 4, 10


def _agents(n):
    return [f"agent_{i}" for i in range(n)]


# ------------------------------------------------------------------------ environment
def test_registered_env_passes_rllib_check():
    assert rllib.register() == rllib.ENV_NAME
    creator = _global_registry.get(ENV_CREATOR, rllib.ENV_NAME)
    env = creator({"n_agents": N, "n_steps": STEPS})
    assert isinstance(env, rllib.MinLQGMultiAgentEnv)
    check_multiagent_environments(env)  # RLlib's own env check (reset, sampled step, dict keys)
    obs, infos = env.reset(seed=0)
    assert list(obs) == list(infos) == _agents(N)
    nothing_yet = {key: -1 if key == "destination" else 0.0 for key in INFO_KEYS}  # no choice, nothing paid
    assert all(info == nothing_yet for info in infos.values())
    for agent, o in obs.items():
        assert env.get_observation_space(agent).contains(o)
        assert env.get_action_space(agent) == gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)


def test_env_is_the_scaled_pettingzoo_env():
    """Same seed and controls: observations x scaling, rewards x reward_scale, u = clip(a) * bound."""
    params = MinLQGParams.paper()
    scale = ObservationScaling.from_params(params)
    env = rllib.MinLQGMultiAgentEnv({"n_agents": N, "n_steps": STEPS, "reward_scale": 0.01, "action_bound": 50.0})
    ref = MinLQGEnv(params, n_agents=N, n_steps=STEPS, action_bound=50.0)
    obs, info = env.reset(seed=3)
    raw, raw_info = ref.reset(seed=3)
    assert info == raw_info
    rng = np.random.default_rng(0)
    returns = np.zeros(N)
    for k in range(STEPS):
        for agent in _agents(N):
            np.testing.assert_allclose(obs[agent], raw[agent] * scale.multipliers, rtol=1e-6)
        a = rng.uniform(-1.5, 1.5, size=(N, 1)).astype(np.float32)  # some outside [-1, 1]
        obs, rew, term, trunc, info = env.step(dict(zip(_agents(N), a, strict=True)))
        u = {agent: np.clip(row.astype(float), -1, 1) * 50.0 for agent, row in zip(_agents(N), a, strict=True)}
        raw, raw_rew, raw_term, _, raw_info = ref.step(u)
        np.testing.assert_allclose([rew[i] for i in _agents(N)], [0.01 * raw_rew[i] for i in _agents(N)], rtol=1e-9)
        returns += [rew[i] for i in _agents(N)]
        assert info == raw_info  # the environment's infos (unscaled costs so far), at every step
        assert info["agent_0"] is not info["agent_1"] and set(info["agent_0"]) == set(INFO_KEYS)
        assert term["__all__"] is (k == STEPS - 1) and trunc["__all__"] is False
    assert all(term.values()) and env.agents == []
    costs = np.array([info[i]["cost"] for i in _agents(N)])
    np.testing.assert_allclose(costs, [raw_info[i]["cost"] for i in _agents(N)])
    np.testing.assert_allclose(costs, -returns / 0.01, rtol=1e-9)  # J_i = -sum of unscaled rewards
    with pytest.raises(RuntimeError, match="reset"):
        env.step(dict.fromkeys(_agents(N), np.zeros(1)))


def test_env_config_round_trip_and_defaults():
    cfg = rllib.env_config(MinLQGParams.paper(Q=10.0), n_agents=3, n_steps=7)
    assert set(cfg) == set(rllib.ENV_CONFIG_KEYS)
    env = rllib.MinLQGMultiAgentEnv(cfg)
    assert env.params == MinLQGParams.paper(Q=10.0) and env.n_agents == 3 and env.n_steps == 7
    assert env.obs_scaling == ObservationScaling.from_params(env.params)
    assert env.action_bound == 100.0 and env.reward_scale == rllib.DEFAULT_REWARD_SCALE == 1e-3
    assert rllib.env_config(cfg["params"], 3, 7) == cfg  # params as its to_dict()


@pytest.mark.parametrize(
    ("config", "error", "match"),
    [
        ({"n_agent": 3}, ValueError, "unknown env_config keys"),
        ({"n_agents": 0}, ValueError, "n_agents"),
        ({"n_steps": 2.5}, ValueError, "n_steps"),
        ({"reward_scale": 0.0}, ValueError, "reward_scale"),
        ({"action_bound": -1.0}, ValueError, "action_bound"),
        ({"params": "paper"}, TypeError, "params"),
        ({"obs_scaling": {"n": 2, "k": 1, "state_scale": 1.0, "mean_scale": 1.0}}, ValueError, "obs_scaling"),
        ([("n_agents", 3)], TypeError, "env_config must be a mapping"),
    ],
)
def test_env_rejects_bad_config(config, error, match):
    with pytest.raises(error, match=match):
        rllib.MinLQGMultiAgentEnv(config)


def test_env_rejects_bad_actions():
    env = rllib.MinLQGMultiAgentEnv({"n_agents": N, "n_steps": STEPS})
    env.reset(seed=0)
    good = dict.fromkeys(_agents(N), np.zeros(1, np.float32))
    with pytest.raises(ValueError, match="missing .*agent_3"):
        env.step({k: v for k, v in good.items() if k != "agent_3"})
    with pytest.raises(ValueError, match="unknown .*agent_9"):
        env.step({**good, "agent_9": np.zeros(1)})
    with pytest.raises(ValueError, match="actions"):
        env.step({**good, "agent_0": np.array([np.nan])})
    with pytest.raises(TypeError, match="dict"):
        env.step([np.zeros(1)] * N)


# ---------------------------------------------------------------------------- config
def test_ppo_config_shares_one_policy():
    config = rllib.ppo_config(n_agents=N, n_steps=STEPS, episodes_per_iteration=3, seed=1, lr=1e-4)
    assert config.env == rllib.ENV_NAME and config.env_config["n_agents"] == N
    assert set(config.policies) == {rllib.POLICY_ID}
    assert {config.policy_mapping_fn(a, None) for a in _agents(N)} == {rllib.POLICY_ID}
    assert config.train_batch_size_per_learner == 3 * STEPS * N and config.count_steps_by == "agent_steps"
    assert config.num_env_runners == 0 and config.gamma == 1.0 and config.seed == 1
    assert config.lr == 1e-4  # the override wins


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"no_such_option": 1}, "unknown PPOConfig overrides"),
        ({"episodes_per_iteration": 0}, "episodes_per_iteration"),
        ({"hidden": []}, "hidden"),
        ({"hidden": [64, 0]}, r"hidden\[1\]"),
        ({"seed": -1}, "seed"),
        ({"n_agents": -1}, "n_agents"),
        ({"reward_scale": float("nan")}, "reward_scale"),
    ],
)
def test_ppo_config_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rllib.ppo_config(**{"n_agents": N, "n_steps": STEPS, **kwargs})


# -------------------------------------------------------------- train, save, load, score
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Two PPO iterations on N = 4 agents, saved; (checkpoint path, algorithm results, module)."""
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        algo = rllib.ppo_config(n_agents=N, n_steps=STEPS, episodes_per_iteration=2, seed=0).build_algo()
        before = {k: v.clone() for k, v in algo.get_module(rllib.POLICY_ID).state_dict().items()}
        results = [algo.train() for _ in range(2)]
        path = algo.save_to_path(str(tmp_path_factory.mktemp("rllib") / "checkpoint"))
        module = algo.get_module(rllib.POLICY_ID)
        yield path, results, before, module
        algo.stop()
    finally:
        ray.shutdown()


def test_training_samples_whole_episodes_and_updates_the_policy(trained):
    _, results, before, module = trained
    last = results[-1]
    assert last["num_env_steps_sampled_lifetime"] == 2 * 2 * STEPS  # 2 iterations x 2 episodes
    assert last["learners"][rllib.POLICY_ID]["num_module_steps_trained"] > 0
    after = module.state_dict()
    assert any(not np.allclose(before[k].numpy(), after[k].numpy()) for k in before)


def test_loaded_policy_is_the_trained_module(trained):
    path, _, _, module = trained
    policy = RLlibPolicy.load(path)
    assert policy.name == "rllib-ppo"
    assert policy.params == MinLQGParams.paper() and policy.action_bound == 100.0
    env = MinLQGEnv(n_agents=16, n_steps=STEPS)
    raw = env.reset_arrays(seed=0)
    u, state = policy.predict(raw)
    assert u.shape == (16, 1) and state is None
    # The same action computed another way: the in-memory module on the scaled observations.
    import torch

    scaled = torch.from_numpy(raw * ObservationScaling.from_params(env.params).multipliers)
    with torch.no_grad():
        mean = module.forward_inference({"obs": scaled})["action_dist_inputs"][:, :1].numpy()
    np.testing.assert_allclose(u, np.clip(mean, -1, 1) * 100.0, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(policy.predict(raw[0])[0], u[0], rtol=1e-5)
    draws = [RLlibPolicy.load(path, seed=5).predict(raw, deterministic=False)[0] for _ in range(2)]
    np.testing.assert_array_equal(draws[0], draws[1])  # seeded draws
    assert not np.allclose(draws[0], u)


def test_loaded_policy_is_scored_by_evaluate(trained):
    path, *_ = trained
    policy = RLlibPolicy.load(path)
    report = evaluate(policy, policy.params, n_agents=16, n_steps=STEPS, episodes=2, seed=0)
    assert report.policy == "rllib-ppo" and report.n_agents == 16
    values = [report.cost_mean, report.cost_ci95, report.exploitability, report.best_response_cost]
    assert np.all(np.isfinite(values)) and report.cost_mean > 0
    assert np.isfinite(report.cdm).all() and abs(report.cdm.sum() - 1.0) < 1e-9


def test_load_rejects_what_is_not_a_minlqg_checkpoint(trained, tmp_path):
    path, *_ = trained
    with pytest.raises(FileNotFoundError, match="no RLlib checkpoint"):
        RLlibPolicy.load(tmp_path / "missing")
    with pytest.raises(ValueError, match="not an RLlib Algorithm checkpoint"):
        RLlibPolicy.load(tmp_path)
    with pytest.raises(ValueError, match="has no RLModule 'other'.*shared"):
        RLlibPolicy.load(path, policy_id="other")
    with pytest.raises(ValueError, match="not an RLlib Algorithm checkpoint"):
        RLlibPolicy.load(f"{path}/{MODULE_DIR}/{rllib.POLICY_ID}")  # an RLModule checkpoint
    with pytest.raises(TypeError, match="checkpoint must be a path"):
        RLlibPolicy.load(3)
    policy = RLlibPolicy.load(path)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        policy.predict(np.zeros((4, 5)))
