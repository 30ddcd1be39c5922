"""BestResponseEnv: one agent against a mean path or a finite population, and its batched VecEnv."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from games import game, moving_path
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env

import minlqg_env
from minlqg_env import BestResponseEnv, MinLQGParams, preset
from minlqg_env.core import INFO_KEYS
from minlqg_env.dynamics import discretise
from minlqg_env.evaluation import expected_value
from minlqg_env.learning import BestResponsePolicy, DestinationPolicy, ZeroPolicy, mean_field_costs
from minlqg_env.mean_field import MeanFieldAgents, mean_path_on_grid

# check_env recommends a normalised action space and finite observation bounds (warnings, which the
# test configuration turns into errors); the environment keeps the PettingZoo environment's spaces
# on purpose (the VecEnv normalises), so those two recommendations are ignored below.
PRESET_NAMES = sorted(minlqg_env.PRESETS)


def _uniform_cdm(params: MinLQGParams) -> np.ndarray:
    return np.full((params.k, params.l), 1.0 / params.l)


# ------------------------------------------------------------------------- env checker
@pytest.mark.parametrize("name", PRESET_NAMES)
@pytest.mark.parametrize("kind", ["mean-field", "finite"])
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized.*:UserWarning")
@pytest.mark.filterwarnings("ignore:.*infinity.*:UserWarning")
def test_check_env_passes_for_every_preset_and_both_kinds_of_population(name, kind):
    params = preset(name)
    if kind == "finite":
        env = BestResponseEnv(params, population=ZeroPolicy(params), n_agents=5, n_steps=10, type_index=params.k - 1)
    else:
        population = "equilibrium" if name.startswith("paper") else _uniform_cdm(params)
        env = BestResponseEnv(params, population=population, n_steps=10, type_index=params.k - 1)
    check_env(env, skip_render_check=True)


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized.*:UserWarning")
@pytest.mark.filterwarnings("ignore:.*infinity.*:UserWarning")
def test_gymnasium_make_builds_it_and_render_works():
    env = gymnasium.make("minlqg/BestResponse-v0", population=[[0.5, 0.5]], n_steps=5, render_mode="rgb_array")
    assert isinstance(env.unwrapped, BestResponseEnv)
    check_env(env.unwrapped)
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    image = env.render()
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8


# ---------------------------------------------------------------------- the episode
def _rollout(env: BestResponseEnv, seed: int, actions: list) -> tuple[np.ndarray, np.ndarray, list]:
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
    return np.array(observations), np.array(rewards), infos


@pytest.mark.parametrize("kind", ["mean-field", "finite"])
def test_seeds_reproduce_and_different_seeds_differ(kind):
    params = preset("paper")
    population = ZeroPolicy(params) if kind == "finite" else [[0.3, 0.7]]
    kwargs = {"n_agents": 20} if kind == "finite" else {}
    a, b = (BestResponseEnv(params, population=population, n_steps=8, **kwargs) for _ in range(2))
    acts = [np.array([3.0 * i], dtype=np.float32) for i in range(8)]
    oa, ra, ia = _rollout(a, 7, acts)
    ob, rb, ib = _rollout(b, 7, acts)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ra, rb)
    assert ia == ib
    oc, _, _ = _rollout(b, 8, acts)
    assert not np.array_equal(oa, oc)


def test_the_episode_follows_the_pettingzoo_environment_conventions():
    params = preset("paper")
    env = BestResponseEnv(params, population=[[0.2, 0.8]], n_steps=6)
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == (3,) and obs[1] == 0.0
    assert tuple(info) == INFO_KEYS and info["destination"] == -1 and info["cost"] == 0.0
    total = 0.0
    for k in range(6):
        obs, r, terminated, truncated, info = env.step(np.array([10.0], dtype=np.float32))
        total += r
        assert tuple(info) == INFO_KEYS and truncated is False and terminated == (k == 5)
        assert info["cost"] == pytest.approx(-total, rel=1e-12)
        assert r <= 0.0
    assert info["destination"] in (0, 1) and info["terminal_cost"] > 0
    assert info["cost"] == pytest.approx(info["state_cost"] + info["control_cost"] + info["terminal_cost"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, dtype=np.float32))


def test_the_mean_field_path_is_exogenous_and_on_the_grid():
    params = preset("paper")
    path = np.linspace(-1.0, 2.0, 11)
    env = BestResponseEnv(params, population=path, n_steps=10)
    for action in (-100.0, 100.0):
        obs, _ = env.reset(seed=0)
        means = [obs[2]]
        for _ in range(10):
            obs, *_ = env.step(np.array([action], dtype=np.float32))
            means.append(obs[2])
        np.testing.assert_allclose(means, path, rtol=1e-6)


def test_the_finite_population_mean_includes_the_learner():
    """A deviation of the learner moves the observed empirical mean by exactly 1/N of its own move."""
    params = preset("paper")
    N = 4
    env = BestResponseEnv(params, population=ZeroPolicy(params), n_agents=N, n_steps=5)
    Bd = discretise(params.types[0], env.dt).Bd[0, 0]
    obs0, _ = env.reset(seed=3)
    still, *_ = env.step(np.array([0.0], dtype=np.float32))
    env.reset(seed=3)
    moved, *_ = env.step(np.array([50.0], dtype=np.float32))
    assert moved[0] - still[0] == pytest.approx(Bd * 50.0, rel=1e-5)  # the learner's own state
    assert moved[2] - still[2] == pytest.approx(Bd * 50.0 / N, rel=1e-4)  # the mean: 1/N of it


def test_the_learners_action_is_not_written_into_the_populations_own_array():
    """A population policy that returns one cached float64 array (no conversion copies it) keeps it as it was:
    the learner's action replaces its row in a copy (round 8's #252)."""
    params = preset("paper")

    class Cached:
        def __init__(self) -> None:
            self.u = np.full((4, 1), 2.0)

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return self.u, state

    population = Cached()
    env = BestResponseEnv(params, population=population, n_agents=4, n_steps=5)
    env.reset(seed=3)
    for _ in range(2):
        obs, *_ = env.step(np.array([50.0], dtype=np.float32))
    np.testing.assert_array_equal(population.u, np.full((4, 1), 2.0))


def test_the_learner_is_of_the_type_asked_for():
    params = preset("hetero-2")
    for s in range(2):
        env = BestResponseEnv(params, population=_uniform_cdm(params), n_steps=4, type_index=s)
        obs, _ = env.reset(seed=0)
        np.testing.assert_array_equal(obs[3:], np.eye(2)[s])
        finite = BestResponseEnv(params, population=ZeroPolicy(params), n_agents=10, n_steps=4, type_index=s)
        obs, _ = finite.reset(seed=0)
        np.testing.assert_array_equal(obs[3:], np.eye(2)[s])


# --------------------------------------------------------- the exact best response's cost
@pytest.mark.parametrize("name", ["paper", "paper-q10"])
def test_the_exact_best_response_costs_its_value_up_to_the_known_dt_gap(name):
    """The exact best response's mean cost in this env is E V(0, x_0) `(sol_hjb)` over the initial law
    (Gauss-Hermite, :func:`expected_value`) up to sampling error and the time-discretisation gap,
    which the evaluation measures at about 0.6% of the cost with 100 steps."""
    params = preset(name)
    path = mean_path_on_grid("equilibrium", params, 100)
    policy = BestResponsePolicy(params, path)
    cost = mean_field_costs(policy, params, path, copies=20_000, n_steps=100, seed=1)
    value = expected_value(policy.responses, params)[0]
    se = cost.std() / np.sqrt(cost.size)
    assert abs(cost.mean() - value) < 3 * se + 0.01 * value
    assert se < 0.005 * value  # the check has teeth: the sampling error is below the allowed gap


@pytest.mark.parametrize(
    ("name", "s"), [("two-types", 0), ("two-types", 1), ("planar", 0)], ids=["two-types-0", "two-types-1", "planar"]
)
def test_on_asymmetric_games_each_types_best_response_costs_its_value_on_a_moving_path(name, s):
    """As above, per type, with each type's own A, B, sigma, Q, R, M, ``initial_cov != 1`` (or correlated,
    n = 2) and a mean path that moves: the realised cost of type ``s`` is E V_s(0, x_0)."""
    params = game(name)
    path = mean_path_on_grid(moving_path(params), params, 100)
    policy = BestResponsePolicy(params, path)
    cost = mean_field_costs(policy, params, path, type_index=s, copies=3000, n_steps=100, seed=3)
    value = expected_value(policy.responses, params)
    se = cost.std() / np.sqrt(cost.size)
    assert abs(cost.mean() - value[s]) < 4 * se + 0.01 * value[s], (cost.mean(), value, se)
    if params.k > 1:  # the other type's value is told apart: the costs are of type s
        assert abs(cost.mean() - value[1 - s]) > 4 * se + 0.01 * value[s]


def test_every_other_policy_costs_more_than_the_exact_best_response():
    params = preset("paper-q10")
    path = mean_path_on_grid("equilibrium", params, 100)
    br = BestResponsePolicy(params, path)
    others = {
        "zero": ZeroPolicy(params),
        "destination-0": DestinationPolicy(params, 0),
        "best response to another path": BestResponsePolicy(params, path + 5.0),
    }
    base = mean_field_costs(br, params, path, copies=4000, seed=2)
    for label, policy in others.items():
        d = mean_field_costs(policy, params, path, copies=4000, seed=2) - base  # paired
        assert d.mean() > 3 * d.std() / np.sqrt(d.size), label


# ---------------------------------------------------------------------- bad populations
@pytest.mark.parametrize(
    ("population", "error", "match"),
    [
        (np.zeros((7, 1)), ValueError, r"shape \(n_steps \+ 1, n\) = \(11, 1\)"),
        (np.r_[np.zeros(10), np.nan], ValueError, "finite"),
        ([[0.7, 0.7]], ValueError, "not a distribution"),
        ([[1.2, -0.2]], ValueError, "not a distribution"),
        ("nash", ValueError, "equilibrium"),
        (object(), TypeError, "predict"),
        (None, TypeError, "predict"),
        (3.0, TypeError, "population must be"),
        (lambda t: [np.nan], ValueError, "finite"),
        (lambda t: [0.0, 1.0], ValueError, "1 number"),
    ],
    ids=[
        "wrong-shape",
        "nan-path",
        "rows-not-1",
        "negative",
        "unknown-name",
        "object",
        "none",
        "number",
        "nan-callable",
        "wrong-size-callable",
    ],
)
def test_bad_populations_raise_clear_errors(population, error, match):
    with pytest.raises(error, match=match):
        BestResponseEnv(preset("paper"), population=population, n_steps=10)


def test_bad_arguments_raise_clear_errors():
    params = preset("hetero-2")
    with pytest.raises(ValueError, match="n_agents is the size of a finite population"):
        BestResponseEnv(params, population=_uniform_cdm(params), n_agents=10)
    with pytest.raises(ValueError, match=r"type_index must be an integer in \[0, k\)"):
        BestResponseEnv(params, population=_uniform_cdm(params), type_index=2)
    with pytest.raises(ValueError, match="no agent of type 1"):
        BestResponseEnv(params, population=ZeroPolicy(params), n_agents=1, type_index=1)
    with pytest.raises(ValueError, match="n_steps"):
        BestResponseEnv(params, population=_uniform_cdm(params), n_steps=0)
    env = BestResponseEnv(params, population=_uniform_cdm(params), n_steps=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan]))


def test_a_population_whose_predict_misbehaves_is_named():
    class Broken:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((3, 1))  # not the pair (actions, state)

    env = BestResponseEnv(preset("paper"), population=Broken(), n_agents=3, n_steps=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"population: predict must return \(actions, state\)"):
        env.step(np.zeros(1, dtype=np.float32))


# ---------------------------------------------------------------------- batched learners
def test_the_mean_field_names_are_still_importable_from_the_env_module():
    import minlqg_env.best_response_env as bre
    import minlqg_env.mean_field as mf

    for name in ("MeanFieldAgents", "mean_path_on_grid", "single_type_game"):
        assert getattr(bre, name) is getattr(mf, name) and name in bre.__all__ and name in mf.__all__
    assert MeanFieldAgents.__module__ == "minlqg_env.mean_field"


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_mean_path_on_grid_is_the_one_converter_on_the_grid(name):
    from minlqg_env.mfg.mean_path import as_mean_path

    params = preset(name)
    for population in ("equilibrium", _uniform_cdm(params), lambda t: np.full(params.n, np.sin(t))):
        path = as_mean_path(params, population, n_steps=6)
        grid = mean_path_on_grid(population, params, 6)
        assert grid.shape == (7, params.n)
        np.testing.assert_array_equal(path.on_grid(6), grid)
        np.testing.assert_array_equal(BestResponseEnv(params, population=population, n_steps=6).mean_path, grid)


def test_the_batched_core_is_the_single_env_copy_by_copy():
    """With one copy and the same generator, MeanFieldAgents and BestResponseEnv give the same episode."""
    params = preset("paper")
    path = mean_path_on_grid([[0.4, 0.6]], params, 5)
    env = BestResponseEnv(params, population=path, n_steps=5)
    core = MeanFieldAgents(params, path, 0, 1, 5, env.action_bound)
    obs, _ = env.reset(seed=11)
    rng, _ = seeding.np_random(11)  # the generator env.reset(seed=11) made
    core_obs = core.reset(rng)
    np.testing.assert_array_equal(core_obs[0], obs)
    for k in range(5):
        u = np.array([[5.0 * k]])
        o1, r1, *_ = env.step(u[0].astype(np.float32))
        o2, r2, _, _ = core.step(u, rng)
        np.testing.assert_array_equal(o1, o2[0])
        assert r1 == r2[0]


def test_the_vec_env_runs_episodes_with_sb3_conventions():
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    venv = BestResponseVecEnv(preset("paper"), population=[[0.5, 0.5]], copies=64, n_steps=4, seed=5)
    obs = venv.reset()
    assert obs.shape == (64, 3) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[:, 2], mean_path_on_grid([[0.5, 0.5]], preset("paper"), 4)[0, 0] / 10.0, rtol=1e-6)
    returns = np.zeros(64)
    for k in range(4):
        obs, rewards, dones, infos = venv.step(np.full((64, 1), 0.1, dtype=np.float32))
        returns += rewards
        assert dones.all() == (k == 3) and len(infos) == 64
    assert set(INFO_KEYS) <= set(infos[0]) and "terminal_observation" in infos[0]
    costs = np.array([info["cost"] for info in infos])
    np.testing.assert_allclose(-returns, costs, rtol=1e-5)  # float32 rewards
    assert obs[:, 1].max() == 0.0  # auto-reset
    again = BestResponseVecEnv(preset("paper"), population=[[0.5, 0.5]], copies=64, n_steps=4, seed=5)
    np.testing.assert_array_equal(
        again.reset(),
        BestResponseVecEnv(preset("paper"), population=[[0.5, 0.5]], copies=64, n_steps=4, seed=5).reset(),
    )


def test_an_episode_cost_that_overflows_stops_the_best_response_episode():
    # dt * 1/2 R u^2 = 1e306 per step (finite rewards); the summed cost passes 1.8e308 at step 4.
    env = BestResponseEnv(MinLQGParams.paper(R=1e308, initial_cov=0.0), population=[[0.5, 0.5]], n_steps=100)
    env.reset(seed=0)
    for _ in range(3):
        _, reward, _, _, info = env.step(np.ones(1))
        assert np.isfinite(reward) and np.isfinite(info["cost"])
    with pytest.raises(FloatingPointError, match="at step 4 of 100: the states, rewards or costs are not finite"):
        env.step(np.ones(1))


def test_an_exploding_best_response_episode_names_the_step():
    env = BestResponseEnv(MinLQGParams.paper(A=50.0, horizon=100.0), population=[[0.5, 0.5]], n_steps=100)
    env.reset(seed=0)
    env.step(np.zeros(1))
    with pytest.raises(FloatingPointError, match="at step 2 of 100"):
        env.step(np.zeros(1))
