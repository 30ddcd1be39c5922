"""The shaped rewards of the native TorchRL environment (``MinLQGTorchEnv(shaping=True)``) and of the BenchMARL task."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from games import game  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from minlqg_env import preset  # noqa: E402
from minlqg_env.integrations.torchrl import MinLQGTorchEnv, population_seeds  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:torchrl.*")


def _hand_potential(params, x, step, n_steps):
    """``Phi_k(x) = -min_j 1/2 P(t_k) (x - p_j)^2`` of a scalar one-type game, by hand (not minlqg_env.shaping):
    ``P(t) = M / (1 + M B^2 / R (T - t))``, the solution of ``-P' = -P B R^-1 B P``, ``P(T) = M``; 0 at the end."""
    if step == n_steps:
        return np.zeros(x.shape[:-1])
    (agent,) = params.types
    M, B, R = float(agent.M[0, 0]), float(agent.B[0, 0]), float(agent.R[0, 0])
    P = M / (1.0 + M * B * B / R * params.horizon * (1.0 - step / n_steps))
    p = params.destinations[:, 0]
    return -np.min(0.5 * P * (x[..., :1] - p) ** 2, axis=-1)


def _pair(params, **kwargs):
    """The same populations without and with shaping."""
    return MinLQGTorchEnv(params, **kwargs), MinLQGTorchEnv(params, shaping=True, **kwargs)


def test_each_shaped_reward_adds_the_change_of_the_potential_also_across_automatic_and_partial_resets():
    """By hand on the paper's game: ``r~ - r = Phi_{k+1}(x_{k+1}) - Phi_k(x_k)`` with each population's own step k,
    through ``step_and_maybe_reset`` (the collectors' automatic reset) and a partial reset of population 0
    mid-episode (the populations then are at different steps)."""
    params, E, N, n_steps = preset("paper"), 3, 5, 4
    plain, shaped = _pair(params, n_agents=N, n_steps=n_steps, num_envs=E, seed=7)
    rng = np.random.default_rng(0)
    tds = [plain.reset(), shaped.reset()]
    steps = np.zeros(E, dtype=int)
    checked_ends = 0
    for k in range(11):
        if k == 5:  # reset population 0 only
            mask = torch.tensor([[True], [False], [False]])
            tds = [env.reset(td.set("_reset", mask)) for env, td in zip((plain, shaped), tds, strict=True)]
            steps[0] = 0
        x_before = shaped.states.numpy().copy()
        assert np.array_equal(x_before, plain.states.numpy())
        action = torch.from_numpy(rng.uniform(-60, 60, size=(E, N, 1)).astype(np.float32))
        outs = []
        for i, env in enumerate((plain, shaped)):
            tds[i]["agents", "action"] = action.clone()
            out, tds[i] = env.step_and_maybe_reset(tds[i])
            outs.append(out["next"])
        steps += 1
        ended = steps == n_steps
        for e in range(E):
            before = _hand_potential(params, x_before[e], steps[e] - 1, n_steps)
            if ended[e]:
                after = np.zeros(N)  # Phi_{n_steps} = 0
                checked_ends += 1
            else:
                after = _hand_potential(params, shaped.states.numpy()[e], steps[e], n_steps)  # not reset
            rewards = [o["agents", "reward"][e, :, 0].double().numpy() for o in outs]
            diff = rewards[1] - rewards[0]
            np.testing.assert_allclose(diff, after - before, rtol=1e-5, atol=1e-2)
            assert np.abs(after - before).max() > 1.0  # the test can see a missing term
        steps[ended] = 0
        # the infos are never shaped
        torch.testing.assert_close(outs[1]["agents", "info"], outs[0]["agents", "info"], rtol=0, atol=0)
    assert checked_ends >= 4


@pytest.mark.parametrize("name", ["paper", "two-types", "planar"])  # types with different M, B, R; n = 2
def test_the_shaped_rewards_of_an_episode_sum_to_the_return_minus_the_first_potential(name):
    """Three episodes of rollout's automatic resets: per agent, ``sum r~ = sum r - Phi_0(x_0)`` in every episode,
    with ``Phi_0`` from :class:`minlqg_env.shaping.TerminalPotential` on the states of each reset."""
    from minlqg_env.shaping import TerminalPotential

    params, E, N, n_steps = game(name), 2, 6, 5
    plain, shaped = _pair(params, n_agents=N, n_steps=n_steps, num_envs=E, seed=3)
    starts = []
    original = shaped._reset

    def recording_reset(tensordict=None, **kwargs):
        out = original(tensordict, **kwargs)
        starts.append(shaped.states.numpy().copy())
        return out

    shaped._reset = recording_reset
    torch.manual_seed(0)
    a = plain.rollout(3 * n_steps, break_when_any_done=False)
    torch.manual_seed(0)
    b = shaped.rollout(3 * n_steps, break_when_any_done=False)
    assert len(starts) == 3  # the first reset and two automatic ones
    phi = TerminalPotential(params, n_steps, plain.populations[0].type_index)
    r_plain = a["next", "agents", "reward"][..., 0].double().numpy()  # (E, T, N)
    r_shaped = b["next", "agents", "reward"][..., 0].double().numpy()
    for episode, x0 in enumerate(starts):
        window = slice(episode * n_steps, (episode + 1) * n_steps)
        phi0 = np.stack([phi(x0[e], 0) for e in range(E)])
        expected = r_plain[:, window].sum(axis=1) - phi0
        np.testing.assert_allclose(r_shaped[:, window].sum(axis=1), expected, rtol=1e-5)
        assert np.abs(phi0).mean() > 0.1  # the test can see a missing Phi_0


@pytest.mark.parametrize("name", ["paper", "two-types", "planar"])
def test_the_shaped_rewards_equal_those_of_the_sb3_vecenv_over_two_episodes(name):
    """An independent integration of :mod:`minlqg_env.shaping`: SB3's ``MinLQGVecEnv(shaping=True)`` on the same seed,
    normalised actions and automatic reset (numpy dynamics), its rewards equal to float32 rounding."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    params, N, n_steps, seed = game(name), 6, 4, 5
    env = MinLQGTorchEnv(params, n_agents=N, n_steps=n_steps, num_envs=1, normalize=True, shaping=True, seed=seed)
    vec = MinLQGVecEnv(params, n_agents=N, n_steps=n_steps, seed=population_seeds(seed, 1)[0], shaping=True)
    vec.reset()
    td = env.reset()
    rng = np.random.default_rng(2)
    for _ in range(2 * n_steps):
        a = rng.uniform(-0.5, 0.5, size=(N, params.m)).astype(np.float32)
        _, expected, _, _ = vec.step(a)
        td["agents", "action"] = torch.from_numpy(a)[None]
        out, td = env.step_and_maybe_reset(td)
        got = out["next", "agents", "reward"][0, :, 0].numpy()
        np.testing.assert_allclose(got, expected, rtol=2e-6, atol=1e-3)


def test_shaping_is_off_by_default_and_a_bad_value_is_refused():
    env = MinLQGTorchEnv(n_agents=2, n_steps=2)
    assert env.shaping is False and "shaping" not in repr(env)
    shaped = MinLQGTorchEnv(preset("planar-3"), n_agents=3, n_steps=2, num_envs=2, shaping=True, seed=0)
    assert "shaping=True" in repr(shaped)
    check_env_specs(shaped)  # the same specs
    for bad in ("yes", 1, None):
        with pytest.raises(TypeError, match="shaping must be True or False"):
            MinLQGTorchEnv(n_agents=2, n_steps=2, shaping=bad)
