"""The TorchRL, BenchMARL, RLlib and CleanRL-style recipes of docs/ecosystem.md, run as written there.

Each ``recipe_*`` function's body, up to its ``return`` line, is one ```python block of
docs/ecosystem.md, the block marked with the function's name (in this order);
``tests/test_conformance.py::test_the_recipes_are_the_doc_s_code_blocks`` checks that the copies
agree (without importing this file). The RLlib recipe needs the second lock
(``constraints-rllib.txt``, the ``.venv-rllib`` virtualenv) and is skipped elsewhere. The page's
table of tested versions is checked against the two locks.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning"),
    pytest.mark.filterwarnings("ignore::UserWarning"),
]


# ------------------------------------------------------------- the recipes of docs/ecosystem.md
def recipe_torchrl():
    # docs/ecosystem.md, "TorchRL"
    import torch
    from tensordict.nn import TensorDictModule
    from torchrl.envs.utils import check_env_specs

    from minlqg_env.evaluation import evaluate
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv, TorchRLPolicy

    env = MinLQGTorchEnv(n_agents=100, n_steps=20, num_envs=4, normalize=True, seed=0)  # 4 populations of 100
    check_env_specs(env)
    td = env.rollout(20)  # random actions in [-1, 1]; batch size [4, 20]
    paid = td["next", "agents", "info", "cost"]  # (4, 20, 100, 1): the cost paid so far, J_i at the last step
    # A policy is any module from ("agents", "observation") to ("agents", "action"), here one MLP for all agents
    dim, m = env.observation_layout.dim, env.params.m  # 3 and 1 in the default game
    net = torch.nn.Sequential(torch.nn.Linear(dim, 32), torch.nn.Tanh(), torch.nn.Linear(32, m), torch.nn.Tanh())
    actor = TensorDictModule(net, in_keys=[("agents", "observation")], out_keys=[("agents", "action")])
    td = env.rollout(20, policy=actor)
    # Score it like a baseline: raw observations in, controls out (the env's normalisation applied)
    policy = TorchRLPolicy.from_env(actor, env, agent_independent=True)
    report = evaluate(policy, env.params, n_agents=100, n_steps=20, episodes=2, seed=0)
    return env, paid, td, policy, report


def recipe_benchmarl():
    # docs/ecosystem.md, "BenchMARL"
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    from minlqg_env.evaluation import evaluate
    from minlqg_env.integrations.benchmarl import MinLQGTask
    from minlqg_env.integrations.torchrl import TorchRLPolicy

    task = MinLQGTask.PAPER.get_task({"n_agents": 8, "n_steps": 10})  # any game: integrations.benchmarl.task(params)
    config = ExperimentConfig.get_from_yaml()  # BenchMARL's defaults, made tiny:
    config.max_n_frames = 1_600  # 4 iterations of 40 populations x 10 steps
    config.on_policy_collected_frames_per_batch = 400
    config.on_policy_n_envs_per_worker = 40
    config.on_policy_n_minibatch_iters = 4
    config.on_policy_minibatch_size = 100
    config.evaluation = False
    config.loggers = ["csv"]
    config.checkpoint_at_end = True
    algorithm, model = MappoConfig.get_from_yaml(), MlpConfig.get_from_yaml()
    experiment = Experiment(task=task, algorithm_config=algorithm, model_config=model, seed=0, config=config)
    experiment.run()  # writes ./<experiment name>/ (config.pkl, scalars/, checkpoints/)
    # Score the trained policy in the environment's units; a shared MLP acts on any population size
    policy = TorchRLPolicy.from_benchmarl(experiment)
    report = evaluate(policy, policy.params, n_agents=100, n_steps=10, episodes=2, seed=0)
    checkpoint = experiment.folder_name / "checkpoints" / f"checkpoint_{experiment.total_frames}.pt"
    loaded = TorchRLPolicy.load_benchmarl(checkpoint)  # the same policy, from the run's folder
    return experiment, policy, report, loaded


def recipe_rllib():
    # docs/ecosystem.md, "RLlib"
    import os

    import ray

    from minlqg_env.evaluation import evaluate
    from minlqg_env.integrations import rllib
    from minlqg_env.integrations.rllib import RLlibPolicy

    name = rllib.register()  # "minlqg_v0" with Ray Tune; ppo_config registers it too
    env = rllib.make_env({"n_agents": 16, "n_steps": 10})  # what RLlib builds from name and env_config
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    config = rllib.ppo_config(n_agents=16, n_steps=10, episodes_per_iteration=2, seed=0)  # one shared policy
    algo = config.build_algo()
    result = algo.train()  # one PPO iteration: 2 episodes of 16 agents x 10 steps
    path = algo.save_to_path(os.path.abspath("rllib-ppo"))
    algo.stop()
    ray.shutdown()
    policy = RLlibPolicy.load(path)
    report = evaluate(policy, policy.params, n_agents=100, n_steps=10, episodes=2, seed=0)
    return name, env, config, result, path, policy, report


def recipe_cleanrl():
    # docs/ecosystem.md, "A CleanRL-style loop on the batched path"
    import torch

    from minlqg_env import MinLQGEnv
    from minlqg_env.wrappers import ObservationScaling, controls

    torch.manual_seed(0)
    env = MinLQGEnv(n_agents=256, n_steps=20)  # one population, stepped through its array path
    scaling = ObservationScaling.from_params(env.params)  # the fixed scaling every adapter trains with
    obs_dim, m = env.observation_layout.dim, env.params.m
    actor = torch.nn.Sequential(torch.nn.Linear(obs_dim, 64), torch.nn.Tanh(), torch.nn.Linear(64, m))
    torch.nn.init.zeros_(actor[-1].weight)  # start from zero control
    torch.nn.init.zeros_(actor[-1].bias)
    log_std = torch.nn.Parameter(torch.full((m,), -2.0))
    optimizer = torch.optim.Adam([*actor.parameters(), log_std], lr=3e-3)
    costs = []
    for iteration in range(20):
        obs, terminated = env.reset_arrays(seed=iteration), False
        log_probs, rewards = [], []
        while not terminated:  # one episode: n_steps steps of all N agents at once
            dist = torch.distributions.Normal(actor(torch.from_numpy(scaling.apply(obs))), log_std.exp())
            a = dist.sample()  # (N, m) normalised actions; the control is a * action_bound
            obs, r, terminated, infos = env.step_arrays(controls(a.numpy(), env.action_bound))
            log_probs.append(dist.log_prob(a).sum(-1))
            rewards.append(torch.from_numpy(r))
        returns = torch.stack(rewards).flip(0).cumsum(0).flip(0)  # (n_steps, N) rewards-to-go, gamma = 1
        # REINFORCE, with the mean over the agents at the same step as the baseline
        advantages = (returns - returns.mean(1, keepdim=True)) / (returns.std(1, keepdim=True) + 1e-8)
        loss = -(torch.stack(log_probs) * advantages).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        costs.append(float(infos["cost"].mean()))  # the population's mean realised cost J_i
    return env, actor, costs, returns, infos


RECIPES = [recipe_torchrl, recipe_benchmarl, recipe_rllib, recipe_cleanrl]


# ------------------------------------------------------------------------------ the tests
def test_recipe_torchrl():
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    torch.set_num_threads(1)
    env, paid, td, policy, report = recipe_torchrl()
    assert paid.shape == (4, 20, 100, 1) and td.batch_size == (4, 20)
    # the infos hold the cost paid so far at every step: minus the running sum of the rewards
    returns = td["next", "agents", "reward"].double().cumsum(dim=1)
    torch.testing.assert_close(td["next", "agents", "info", "cost"], -returns, rtol=1e-5, atol=1e-3)
    assert (td["next", "agents", "info", "destination"][:, -1] >= 0).all()
    assert policy.n_agents == 100 and policy.action_bound == env.action_bound == 100.0
    assert report.n_agents == 100 and np.isfinite(report.cost_mean) and report.cost_mean > 0


def test_recipe_benchmarl(tmp_path, monkeypatch):
    torch = pytest.importorskip("torch")
    pytest.importorskip("benchmarl")
    torch.set_num_threads(1)
    monkeypatch.chdir(tmp_path)
    experiment, policy, report, loaded = recipe_benchmarl()
    assert experiment.total_frames == 1_600 and experiment.folder_name.parent == tmp_path
    assert policy.n_agents == 8 and policy.agent_independent
    obs = np.random.default_rng(0).normal(size=(100, 3)).astype(np.float32)
    assert np.array_equal(loaded.predict(obs)[0], policy.predict(obs)[0])
    assert report.n_agents == 100 and np.isfinite(report.cost_mean) and report.cost_mean > 0
    (costs,) = experiment.folder_name.glob("*/scalars/collection_agents_episode_cost.csv")
    assert len(costs.read_text().splitlines()) == 4  # one line per iteration, real numbers
    assert all(np.isfinite(float(line.split(",")[1])) for line in costs.read_text().splitlines())


def test_recipe_rllib(tmp_path, monkeypatch):
    pytest.importorskip("ray.rllib")
    monkeypatch.chdir(tmp_path)
    name, env, config, result, path, policy, report = recipe_rllib()
    assert name == "minlqg_v0" and env.n_agents == 16 and config.env == name
    assert result["num_env_steps_sampled_lifetime"] == 2 * 10  # 2 episodes of 10 steps
    assert Path(path).resolve() == (tmp_path / "rllib-ppo").resolve() and Path(path).is_dir()
    assert policy.name == "rllib-ppo" and policy.config["n_agents"] == 16
    assert report.n_agents == 100 and np.isfinite(report.cost_mean) and report.cost_mean > 0


def test_recipe_cleanrl():
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    env, actor, costs, returns, infos = recipe_cleanrl()
    assert len(costs) == 20 and returns.shape == (20, 256)
    # the return of the whole episode is minus each agent's realised cost J_i
    np.testing.assert_allclose(returns[0].numpy(), -infos["cost"], rtol=1e-9)
    assert (infos["destination"] >= 0).all()
    # it learns: zero control costs ~1.6e4 per agent here; 20 iterations bring it below half of that
    assert costs[-1] < 0.5 * costs[0]


# --------------------------------------------------------------------- the versions table
def _pins(lock: str) -> dict[str, str]:
    pins = {}
    for line in (ROOT / lock).read_text().splitlines():
        match = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([^\s;#]+).*", line.strip())
        if match:
            pins[match[1].lower().replace("_", "-")] = match[2]
    return pins


def test_the_tested_versions_are_the_locks_pins():
    doc = (ROOT / "docs" / "ecosystem.md").read_text()
    section = doc.split("## Tested versions", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([^`]+)` \| ([^|]+) \| ([^|]+) \|$", section, re.M)
    assert len(rows) >= 10
    locks = {"main": _pins("constraints.txt"), "rllib": _pins("constraints-rllib.txt")}
    for package, main, second in rows:
        key = package.lower().replace("_", "-")
        for lock, cell in (("main", main.strip()), ("rllib", second.strip())):
            expected = locks[lock].get(key, "–")
            assert cell == expected, f"docs/ecosystem.md lists {package} {cell} for the {lock} lock; it pins {expected}"
