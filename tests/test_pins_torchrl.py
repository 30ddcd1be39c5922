"""Pins for MinLQGTorchEnv: seeding of the next reset only, no aliased buffers, terminal observations kept.

The reference is a plain :class:`MinLQGEnv` per population, reset with
``population_seeds(seed, num_envs)[c]`` and stepped with the same actions.
"""

from __future__ import annotations

import numpy as np
import pytest
from games import planar, three_destinations

pytest.importorskip("torchrl")

import torch  # noqa: E402

from minlqg_env.env import MinLQGEnv  # noqa: E402
from minlqg_env.integrations.torchrl import MinLQGTorchEnv  # noqa: E402
from minlqg_env.integrations.torchrl.env import population_seeds  # noqa: E402

E, N, STEPS = 2, 4, 3


def references(params, seed: int) -> tuple[list[MinLQGEnv], list[np.ndarray]]:
    """One MinLQGEnv per population, reset with its seed, and their first observations."""
    envs = [MinLQGEnv(params, n_agents=N, n_steps=STEPS) for _ in range(E)]
    first = [env.reset_arrays(seed=s) for env, s in zip(envs, population_seeds(seed, E), strict=True)]
    return envs, first


def action_td(env: MinLQGTorchEnv, td, rng: np.random.Generator):
    u = rng.uniform(-2.0, 2.0, size=(E, N, env.params.m)).astype(np.float32)
    td.set(("agents", "action"), torch.from_numpy(u))
    return td


def test_a_set_seed_seeds_only_the_next_reset():
    params = three_destinations()
    env = MinLQGTorchEnv(params, n_agents=N, n_steps=STEPS, num_envs=E)
    env.set_seed(7)
    first = env.reset()["agents", "observation"].clone()
    second = env.reset()["agents", "observation"].clone()
    refs, ref_first = references(params, 7)
    for c in range(E):
        np.testing.assert_array_equal(first[c].numpy(), ref_first[c])
    # the reset after is a continuation of the same generators: neither the same draw nor a fresh seed
    assert not torch.equal(first, second)
    for c, ref in enumerate(refs):
        np.testing.assert_array_equal(second[c].numpy(), ref.reset_arrays())
    # seeding again replays the first reset
    env.set_seed(7)
    torch.testing.assert_close(env.reset()["agents", "observation"], first, rtol=0, atol=0)


def test_returned_tensordicts_never_change_afterwards():
    env = MinLQGTorchEnv(planar(), n_agents=N, n_steps=STEPS, num_envs=E, seed=3)
    rng = np.random.default_rng(0)
    kept = []
    td = env.reset()
    kept.append((td, td.clone()))
    for _ in range(2):  # two full episodes: steps, then resets (full and partial)
        for _ in range(STEPS):
            out = env.step(action_td(env, td.clone(), rng))
            kept.append((out, out.clone()))
            td = out["next"].clone()
        mask = torch.tensor([[True], [False]])
        partial = env.reset(td.set("_reset", mask))
        kept.append((partial, partial.clone()))
        td = env.reset()
        kept.append((td, td.clone()))
    for i, (returned, snapshot) in enumerate(kept):
        assert set(returned.keys(True, True)) == set(snapshot.keys(True, True))
        for key in snapshot.keys(include_nested=True, leaves_only=True):
            assert torch.equal(returned[key], snapshot[key]), f"TensorDict {i} changed at {key} after a later call"


def test_a_rollouts_terminal_observation_survives_the_following_reset():
    params = three_destinations()
    env = MinLQGTorchEnv(params, n_agents=N, n_steps=STEPS, num_envs=E, seed=5)
    rollout = env.rollout(2 * STEPS, break_when_any_done=False)
    assert rollout["next", "done"][:, STEPS - 1].all()
    actions = rollout["agents", "action"].double().numpy()  # (E, 2 * STEPS, N, m)
    for c, ref in enumerate(references(params, 5)[0]):
        for k in range(STEPS):
            obs, rewards, done, _ = ref.step_arrays(actions[c, k])
            np.testing.assert_array_equal(rollout["next", "agents", "observation"][c, k].numpy(), obs)
            np.testing.assert_array_equal(
                rollout["next", "agents", "reward"][c, k, :, 0].numpy(), rewards.astype(np.float32)
            )
        assert done
        terminal = obs
        # the next root observation is the new episode's first, from the same generator
        np.testing.assert_array_equal(rollout["agents", "observation"][c, STEPS].numpy(), ref.reset_arrays())
        assert not np.array_equal(terminal, rollout["agents", "observation"][c, STEPS].numpy())
