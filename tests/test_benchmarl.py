"""BenchMARL tasks on the native TorchRL environment (minlqg_env.integrations.benchmarl), and a tiny MAPPO run."""

import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")
pytest.importorskip("benchmarl")

from torchrl.envs import Compose, TransformedEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from minlqg_env import MinLQGParams, preset  # noqa: E402
from minlqg_env.integrations.benchmarl import MinLQGClass, MinLQGTask, TaskConfig, default_reward_scale, task  # noqa: E402
from minlqg_env.integrations.torchrl import COST_KEYS, INFO_KEYS, MinLQGTorchEnv  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:torchrl.*")

PRESET_OF = {
    MinLQGTask.PAPER: "paper",
    MinLQGTask.PAPER_Q10: "paper-q10",
    MinLQGTask.PAPER_Q20: "paper-q20",
    MinLQGTask.PLANAR_3: "planar-3",
    MinLQGTask.HETERO_2: "hetero-2",
}


def _env(t, num_envs=2, seed=0):
    return t.get_env_fun(num_envs=num_envs, continuous_actions=True, seed=seed, device="cpu")()


@pytest.mark.parametrize("member", list(MinLQGTask), ids=lambda m: m.name)
def test_every_named_task_builds_its_game(member):
    t = member.get_task({"n_agents": 5, "n_steps": 3})
    assert isinstance(t, MinLQGClass) and t.env_name() == "minlqg"
    env = _env(t)
    check_env_specs(env)
    params = preset(PRESET_OF[member])
    assert env.params == params and env.num_envs == 2 and env.normalize
    dim, m = env.observation_layout.dim, params.m
    assert t.group_map(env) == {"agents": [f"agent_{i}" for i in range(5)]}
    obs_spec = t.observation_spec(env)
    assert list(obs_spec["agents"].keys()) == ["observation"]
    assert obs_spec["agents", "observation"].shape == (5, dim)
    assert set(t.info_spec(env)["agents", "info"].keys()) == set(INFO_KEYS)
    assert t.action_spec(env)["agents", "action"].shape == (5, m)
    assert t.state_spec(env) is None and t.action_mask_spec(env) is None
    assert t.max_steps(env) == 3
    assert t.supports_continuous_actions() and not t.supports_discrete_actions()


def test_the_default_task_config_and_yaml(tmp_path):
    t = MinLQGTask.PAPER_Q10.get_from_yaml()
    assert t.config == {**vars(TaskConfig()), "game": "paper-q10"}
    path = tmp_path / "task.yaml"
    path.write_text("n_agents: 6\nn_steps: 7\nnormalize: false\nreward_scale: 0.5\n")
    t = MinLQGTask.HETERO_2.get_from_yaml(str(path))
    env = _env(t)
    assert (env.n_agents, env.n_steps, env.normalize) == (6, 7, False)
    assert env.params == preset("hetero-2")


def test_a_task_for_any_game_pickles():
    params = MinLQGParams.paper(Q=3.0)
    t = task(params, n_agents=4, n_steps=2)
    assert t.name == "CUSTOM"
    assert _env(t).params == params
    again = pickle.loads(pickle.dumps(t))  # BenchMARL pickles the task into config.pkl
    assert again == t and _env(again).params == params
    assert task("planar-3").name == "PLANAR_3"


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_a_task_from_a_game_file(tmp_path, suffix):
    params = preset("hetero-2").replace(horizon=1.5)
    path = params.to_file(tmp_path / f"my-game{suffix}")
    t = task(path, n_agents=4, n_steps=2)
    assert t.name == "MY_GAME"
    assert _env(t).params == params
    assert task(str(path)).name == "MY_GAME"
    with pytest.raises(ValueError, match="game file"):
        (tmp_path / "bad.toml").write_text("horizon = -1\n", encoding="utf-8")
        task(tmp_path / "bad.toml")


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"n_agent": 3}, r"unknown Min-LQG task option\(s\) \['n_agent'\]"),
        ({"n_agents": 0}, "n_agents must be a positive integer"),
        ({"game": "nope"}, "game must be one of"),
        ({"params": [1, 2]}, "params must be a dict"),
        ({"reward_scale": -1.0}, "reward_scale must be a positive"),
        ({"normalize": "yes"}, "normalize must be True or False"),
        ({"shaping": "yes"}, "shaping must be True or False"),
    ],
)
def test_bad_task_options_raise_clear_errors(options, match):
    with pytest.raises(ValueError, match=match):
        MinLQGTask.PAPER.get_task(options)


def test_discrete_actions_are_refused():
    with pytest.raises(ValueError, match="continuous actions only"):
        MinLQGTask.PAPER.get_task().get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")
    with pytest.raises(TypeError, match="game must be a MinLQGParams, a preset name or a game file"):
        task(3)


def test_default_reward_scale_is_one_over_the_cost_of_staying_at_the_origin():
    assert default_reward_scale(preset("paper")) == pytest.approx(1.0 / (0.5 * 500.0 * 10.0**2))
    # planar-3: M = 50 I, destinations at distance 4 from the origin
    assert default_reward_scale(preset("planar-3")) == pytest.approx(1.0 / (0.5 * 50.0 * 4.0**2))


def test_the_default_reward_scale_is_one_over_the_worst_terminal_cost_over_every_type():
    """Planted bug #84 (``benchmarks/planted_bugs.py``): two-types in both type orders (M = 60, 30 and 30, 60),
    destinations (-3, 0.5, 3.5): ``max_{s, j} 1/2 M_s p_j^2 = 1/2 x 60 x 3.5^2 = 367.5``, whichever type has it
    (by hand)."""
    from games import two_types

    params = two_types()
    swapped = params.replace(types=params.types[::-1], fractions=params.fractions[::-1])
    for game in (params, swapped):
        assert default_reward_scale(game) == pytest.approx(1.0 / 367.5, rel=1e-12)


@pytest.mark.parametrize("shaping", [True, False])
def test_the_training_rewards_are_scaled_and_log_info_reports_the_costs(shaping):
    """The default task trains on the shaped rewards (``TaskConfig.shaping``), scaled; the logged costs are unshaped."""
    options = {"n_agents": 6, "n_steps": 4} if shaping else {"n_agents": 6, "n_steps": 4, "shaping": False}
    t = MinLQGTask.PAPER.get_task(options)
    env = _env(t, num_envs=3, seed=2)
    assert env.shaping is shaping
    scaled = TransformedEnv(env, Compose(*t.get_env_transforms(env)))
    raw = MinLQGTorchEnv(preset("paper"), n_agents=6, n_steps=4, num_envs=3, normalize=True, seed=2, shaping=shaping)
    policy = lambda td: td.set(("agents", "action"), torch.full((3, 6, 1), 0.3))  # noqa: E731
    batch = scaled.rollout(4, policy=policy)
    ref = raw.rollout(4, policy=policy)
    scale = default_reward_scale(preset("paper"))
    assert torch.allclose(batch["next", "agents", "reward"], scale * ref["next", "agents", "reward"])
    logged = MinLQGClass.log_info(batch)
    for key in COST_KEYS:
        expected = ref["next", "agents", "info", key][:, -1].mean().item()
        assert logged[f"collection/agents/episode_{key}"] == pytest.approx(expected)
    assert MinLQGClass.log_info(batch[:, :2]) == {}  # no episode ended yet


def _tiny_mappo(tmp_path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.loggers = ["csv"]
    cfg.save_folder = str(tmp_path)
    cfg.max_n_frames = 4000  # 10 iterations of 40 populations x 10 steps
    cfg.on_policy_collected_frames_per_batch = 400
    cfg.on_policy_n_envs_per_worker = 40
    cfg.on_policy_n_minibatch_iters = 4
    cfg.on_policy_minibatch_size = 100
    cfg.lr = 3e-4
    cfg.evaluation = False
    cfg.render = False
    cfg.create_json = False
    cfg.checkpoint_at_end = True
    t = MinLQGTask.PAPER.get_task({"n_agents": 8, "n_steps": 10, "shaping": False})  # returns = -costs (logged)
    model = MlpConfig.get_from_yaml()
    return Experiment(task=t, algorithm_config=MappoConfig.get_from_yaml(), model_config=model, seed=0, config=cfg)


def test_a_tiny_mappo_run_trains_and_beats_zero_control(tmp_path):
    from minlqg_env.evaluation import evaluate
    from minlqg_env.integrations.torchrl import TorchRLPolicy
    from minlqg_env.policies import ZeroControl

    torch.set_num_threads(1)
    experiment = _tiny_mappo(tmp_path)
    policy = TorchRLPolicy.from_benchmarl(experiment)
    assert policy.n_agents == 8 and policy.agent_independent and policy.action_bound == 100.0
    params = preset("paper")
    kwargs = {"n_agents": 100, "n_steps": 10, "episodes": 3, "seed": 0}  # 100 agents: groups of 8, padded
    untrained = evaluate(policy, params, **kwargs).cost_mean
    experiment.run()
    trained = evaluate(policy, params, **kwargs)
    zero = evaluate(ZeroControl(params), params, **kwargs)
    assert trained.cost_mean < 0.5 * zero.cost_mean
    assert trained.cost_mean < 0.8 * untrained  # 0.57 on this machine; the untrained MLP already pushes
    # the checkpoint holds the same policy
    (checkpoint,) = (tmp_path / experiment.name / "checkpoints").glob("checkpoint_*.pt")
    loaded = TorchRLPolicy.load_benchmarl(checkpoint)
    obs = np.random.default_rng(0).normal(size=(20, 3)).astype(np.float32)
    obs[:, 1] = 0.5
    assert np.array_equal(loaded.predict(obs)[0], policy.predict(obs)[0])
    assert evaluate(loaded, params, **kwargs).cost_mean == trained.cost_mean
    _check_the_logged_infos(tmp_path / experiment.name, default_reward_scale(params))


def _scalars(run, name):
    """The values of one of BenchMARL's CSV scalars, ``<run>/<run name>/scalars/<name>.csv``."""
    (path,) = run.glob(f"*/scalars/{name}.csv")
    return np.array([float(line.split(",")[1]) for line in path.read_text().splitlines()])


def _check_the_logged_infos(run, scale):
    # BenchMARL's generic logger averages every info entry over the batch: real numbers, no NaN
    for key in INFO_KEYS:
        assert np.isfinite(_scalars(run, f"collection_agents_info_{key}")).all()
    # log_info's episode costs are minus the logged mean episode returns, unscaled
    cost = _scalars(run, "collection_agents_episode_cost")
    returns = _scalars(run, "collection_agents_reward_episode_reward_mean")
    assert len(cost) == len(returns) == 10
    np.testing.assert_allclose(cost, -returns / scale, rtol=1e-5)


def test_the_tanh_normal_scale_mapping_starts_the_actors_at_the_given_scale():
    """BenchMARL's mapping (tensordict's ``mappings``) of ``tanh_normal_scale_mapping(c)`` is ``c`` at zero logits."""
    from tensordict.nn.utils import mappings

    from minlqg_env.integrations.benchmarl import tanh_normal_scale_mapping

    for c in (0.75, 0.052, 3.0):
        assert float(mappings(tanh_normal_scale_mapping(c))(torch.zeros(1))) == pytest.approx(c, rel=1e-5)
    assert tanh_normal_scale_mapping(0.75) == "biased_softplus_0.75_0.01"
    assert float(mappings(tanh_normal_scale_mapping(0.003))(torch.tensor([-50.0]))) == pytest.approx(3e-4)  # the floor
    for bad in (0.0, -1.0, float("nan"), "0.5"):
        with pytest.raises(ValueError, match="initial_scale must be a positive"):
            tanh_normal_scale_mapping(bad)
