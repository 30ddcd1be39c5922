"""What framework users asked for (issue 21, "Framework users").

* the dict API builds no per-agent info dict until one is read (and keeps the info convention);
* RLlib: one default ``reward_scale`` for ``env_config`` and ``ppo_config``;
* TorchRL: ``MinLQGTorchEnv(done_keys="root")`` works under ``StepCounter(max_steps=k)``;
* BenchMARL: ``EvaluationMetrics`` logs the costs, the choice distribution and the exploitability
  at evaluation.

The RLlib tests run in the RLlib virtualenv only, the others where torchrl and benchmarl are.
"""

import copy
import json
import pickle

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import minlqg_env.core
from minlqg_env import preset
from minlqg_env.core import INFO_KEYS, info_dicts
from minlqg_env.env import MinLQGEnv


# ------------------------------------------------------------------------------ the dict API
def _twin_steps(n_agents=5, n_steps=3, seed=4):
    """The dict API's infos of each step, and the array path's of a twin environment (same seed and actions)."""
    lazy, eager = MinLQGEnv(n_agents=n_agents, n_steps=n_steps), MinLQGEnv(n_agents=n_agents, n_steps=n_steps)
    _, infos = lazy.reset(seed=seed)
    eager.reset_arrays(seed=seed)
    u = np.random.default_rng(0).uniform(-20, 20, (n_steps, n_agents, 1))
    steps = []
    for k in range(n_steps):
        infos = lazy.step(dict(zip(lazy.possible_agents, u[k], strict=True)))[4]
        arrays = eager.step_arrays(u[k])[3]
        steps.append((infos, dict(zip(eager.possible_agents, info_dicts(arrays), strict=True))))
    return lazy, steps


def test_the_dict_api_builds_no_info_dict_until_one_is_read(monkeypatch):
    calls = []
    eager = minlqg_env.core.info_dicts
    monkeypatch.setattr(minlqg_env.core, "info_dicts", lambda infos: calls.append(1) or eager(infos))
    e = MinLQGEnv(n_agents=1000, n_steps=4)
    _, infos = e.reset(seed=0)
    actions = dict.fromkeys(e.possible_agents, np.ones(1, dtype=np.float32))
    for _ in range(3):
        *_, infos = e.step(actions)
    assert calls == []  # no step built the 1000 dicts
    assert len(infos) == 1000 and "agent_999" in infos and list(infos)[-1] == "agent_999"
    info = infos["agent_7"]
    assert type(info) is dict and list(info) == list(INFO_KEYS) and calls == []
    assert dict.__len__(infos) <= 2  # agent_0 (built at once) and agent_7
    values = list(infos.values())  # every info, built in one go
    assert calls == [1] and values[7] is info and len(values) == 1000


def test_lazy_infos_keep_the_info_convention():
    e, steps = _twin_steps()
    for infos, expected in steps:
        assert isinstance(infos, dict) and list(infos) == e.possible_agents and len(infos) == 5
        first = infos["agent_3"]
        assert first is infos["agent_3"] is infos.get("agent_3") and infos.get("agent_9", 0) == 0
        assert infos == expected and expected == infos and not infos != expected
        assert all(type(v) is dict and list(v) == list(INFO_KEYS) for v in infos.values())
        assert type(first["destination"]) is int and type(first["cost"]) is float
        assert json.loads(json.dumps(infos)) == expected and json.loads(json.dumps(infos, indent=1)) == expected
        for clone in (copy.copy(infos), copy.deepcopy(infos), pickle.loads(pickle.dumps(infos)), infos.copy()):
            assert type(clone) is dict and clone == expected
        assert dict(infos) == {**infos} == expected and (infos | {}) == expected
        assert infos["agent_3"] is first  # building the others kept this one
    # fresh, never shared, mutable dicts
    all_infos = [info for infos, _ in steps for info in infos.values()]
    assert len({id(info) for info in all_infos}) == len(all_infos)
    infos = steps[-1][0]
    infos["agent_0"]["episode"] = 1
    assert "episode" not in infos["agent_1"] and "episode" not in steps[0][0]["agent_0"]


def test_lazy_infos_mutate_like_a_dict():
    _, steps = _twin_steps()
    infos, expected = steps[0]
    kept = infos["agent_2"]
    infos["extra"] = {"common": 1}  # what a wrapper may add
    assert infos["agent_2"] is kept and len(infos) == 6 and infos["extra"] == {"common": 1}
    del infos["agent_4"]
    assert "agent_4" not in infos and list(infos) == ["agent_0", "agent_1", "agent_2", "agent_3", "extra"]
    with pytest.raises(KeyError):
        infos["agent_4"]
    infos2, _ = steps[1]
    assert infos2.pop("agent_1") == steps[1][1]["agent_1"] and "agent_1" not in infos2
    infos2.clear()
    assert infos2 == {} and len(infos2) == 0 and list(infos2) == []


def test_two_environments_seeded_alike_give_equivalent_infos():
    _, a = _twin_steps(seed=9)
    _, b = _twin_steps(seed=9)
    _, c = _twin_steps(seed=10)
    assert all(data_equivalence(x[0], y[0]) for x, y in zip(a, b, strict=True))
    assert not data_equivalence(a[0][0], c[0][0])


# -------------------------------------------------------------------------------- RLlib
def test_rllib_env_config_and_ppo_config_share_one_reward_scale():
    pytest.importorskip("ray.rllib")
    from minlqg_env.integrations import rllib

    assert rllib.DEFAULT_REWARD_SCALE == 1e-3
    assert rllib.env_config()["reward_scale"] == rllib.DEFAULT_REWARD_SCALE
    assert rllib.ppo_config(n_agents=4, n_steps=5).env_config["reward_scale"] == rllib.DEFAULT_REWARD_SCALE
    assert rllib.MinLQGMultiAgentEnv({"n_agents": 4, "n_steps": 5}).reward_scale == rllib.DEFAULT_REWARD_SCALE
    # the unit: minus the return, divided by the scale, is the cost J_i in the game's units
    env = rllib.make_env({"n_agents": 4, "n_steps": 5})
    env.reset(seed=0)
    returns = np.zeros(4)
    for _ in range(5):
        _, rewards, terminated, _, infos = env.step(dict.fromkeys(env.possible_agents, np.full(1, 0.2)))
        returns += [rewards[a] for a in env.possible_agents]
    assert terminated["__all__"]
    costs = [infos[a]["cost"] for a in env.possible_agents]
    np.testing.assert_allclose(-returns / 1e-3, costs, rtol=1e-9)


# ------------------------------------------------------------------------------- TorchRL
def test_torchrl_root_done_keys_work_with_step_counter():
    pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from torchrl.envs import StepCounter, TransformedEnv
    from torchrl.envs.utils import check_env_specs

    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    base = MinLQGTorchEnv(n_agents=4, n_steps=10, num_envs=2, seed=0, done_keys="root")
    check_env_specs(base)
    env = TransformedEnv(base, StepCounter(max_steps=3))
    check_env_specs(env)
    td = env.rollout(7, break_when_any_done=False)
    assert td.shape == (2, 7)
    assert td["next", "step_count"][0].flatten().tolist() == [1, 2, 3, 1, 2, 3, 1]
    assert td["next", "truncated"][0].flatten().tolist() == [False, False, True] * 2 + [False]
    assert not td["next", "terminated"].any()  # truncated by the counter, before t = T
    assert ("agents", "done") not in td.keys(True) and "root" in repr(base)


def test_torchrl_root_done_keys_give_the_same_rollouts():
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    rollouts = {}
    for mode in ("all", "root"):
        torch.manual_seed(0)
        env = MinLQGTorchEnv(n_agents=4, n_steps=5, num_envs=3, seed=1, done_keys=mode)
        rollouts[mode] = env.rollout(12, break_when_any_done=False)
    every, root = rollouts["all"], rollouts["root"]
    per_agent = {(g, "agents", k) for g in ("", "next") for k in ("done", "terminated")}
    per_agent = {tuple(p for p in key if p) for key in per_agent}
    assert set(every.keys(True, True)) - set(root.keys(True, True)) == per_agent
    assert set(root.keys(True, True)) < set(every.keys(True, True))
    for key in root.keys(True, True):
        assert torch.equal(root[key], every[key]), key
    with pytest.raises(ValueError, match="done_keys must be one of"):
        MinLQGTorchEnv(n_agents=2, n_steps=2, done_keys="agents")


# ----------------------------------------------------------------------------- BenchMARL
def _tiny_experiment(tmp_path, callbacks):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    from minlqg_env.integrations.benchmarl import MinLQGTask

    cfg = ExperimentConfig.get_from_yaml()
    cfg.loggers = ["csv"]
    cfg.save_folder = str(tmp_path)
    cfg.max_n_frames = 800  # 2 iterations of 40 populations x 10 steps, an evaluation after each
    cfg.on_policy_collected_frames_per_batch = 400
    cfg.on_policy_n_envs_per_worker = 40
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 400
    cfg.evaluation = True
    cfg.evaluation_interval = 400
    cfg.evaluation_episodes = 3
    cfg.render = False
    cfg.create_json = False
    cfg.checkpoint_at_end = False
    t = MinLQGTask.PAPER.get_task({"n_agents": 8, "n_steps": 10, "shaping": False})  # returns = -costs (checked)
    return Experiment(
        task=t,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
        callbacks=callbacks,
    )


def _scalars(run, name):
    """The values of one of BenchMARL's CSV scalars, ``<run>/<run name>/scalars/<name>.csv``."""
    (path,) = run.glob(f"*/scalars/{name}.csv")
    return np.array([float(line.split(",")[1]) for line in path.read_text().splitlines()])


@pytest.mark.filterwarnings("ignore::DeprecationWarning:torchrl.*")
def test_benchmarl_evaluation_logs_the_cost_the_choices_and_the_exploitability(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("benchmarl")
    from minlqg_env.integrations.benchmarl import EvaluationMetrics, default_reward_scale

    torch.set_num_threads(1)
    experiment = _tiny_experiment(tmp_path, [EvaluationMetrics(exploitability=True, n_agents=50, episodes=1)])
    experiment.run()
    run = tmp_path / experiment.name
    cost = _scalars(run, "eval_agents_episode_cost")
    returns = _scalars(run, "eval_agents_reward_episode_reward_mean")
    assert len(cost) == len(returns) == 2
    np.testing.assert_allclose(cost, -returns / default_reward_scale(preset("paper")), rtol=1e-5)
    parts = sum(_scalars(run, f"eval_agents_episode_{key}") for key in ("state_cost", "control_cost", "terminal_cost"))
    np.testing.assert_allclose(parts, cost, rtol=1e-9)
    shares = _scalars(run, "eval_agents_choice_0") + _scalars(run, "eval_agents_choice_1")
    np.testing.assert_allclose(shares, 1.0)
    gap = _scalars(run, "eval_agents_exploitability")
    assert len(gap) == 2 and np.isfinite(gap).all() and np.isfinite(_scalars(run, "eval_agents_cdm_error")).all()
    assert pickle.loads(pickle.dumps(experiment.callbacks[0])).experiment is None


def test_evaluation_metrics_are_the_environment_s_infos_at_the_episode_end():
    torch = pytest.importorskip("torch")
    pytest.importorskip("benchmarl")
    from minlqg_env.integrations.benchmarl import evaluation_metrics
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    params = preset("hetero-2")
    env = MinLQGTorchEnv(params, n_agents=6, n_steps=4, num_envs=2, seed=3)
    torch.manual_seed(0)
    td = env.rollout(4)
    logged = evaluation_metrics(list(td.unbind(0)), params)
    final = td["next", "agents", "info"][:, -1]  # [E, N]
    assert logged["eval/agents/episode_cost"] == pytest.approx(final["cost"].mean().item())
    choices = final["destination"].numpy().reshape(2, 6)
    for j in range(params.l):
        assert logged[f"eval/agents/choice_{j}"] == pytest.approx((choices == j).mean())
    types = env.populations[0].type_index
    for s in range(params.k):
        for j in range(params.l):
            assert logged[f"eval/agents/choice_type{s}_{j}"] == pytest.approx((choices[:, types == s] == j).mean())
    assert evaluation_metrics(list(td[:, :2].unbind(0)), params) == {}  # no episode ended yet
