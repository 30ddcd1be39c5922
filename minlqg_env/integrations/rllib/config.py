"""A shared-policy PPO configuration of RLlib (new API stack) for :class:`~.env.MinLQGMultiAgentEnv`.

:func:`ppo_config` builds a PPO configuration with ONE policy, :data:`POLICY_ID`, shared by all
agents (parameter sharing, as in ``train.py``); :func:`shared_policy` is its policy mapping.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from minlqg_env.integrations.rllib.env import DEFAULT_REWARD_SCALE, env_config, register
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import optional_seed, positive_int
from minlqg_env.wrappers import ObservationScaling

__all__ = ["DEFAULT_REWARD_SCALE", "POLICY_ID", "ppo_config", "shared_policy"]

POLICY_ID = "shared"
"""The id of the one policy (RLModule) that every agent uses."""


# ---------------------------------------------------------------------------- PPO
def shared_policy(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's ``policy_mapping_fn`` of parameter sharing: every agent uses :data:`POLICY_ID`."""
    return POLICY_ID


def ppo_config(
    params: MinLQGParams | Mapping | None = None,
    n_agents: int = 64,
    n_steps: int = 50,
    *,
    action_bound: float | None = None,
    obs_scaling: ObservationScaling | Mapping | None = None,
    reward_scale: float = DEFAULT_REWARD_SCALE,
    episodes_per_iteration: int = 4,
    hidden: Sequence[int] = (128, 128),
    seed: int | None = None,
    **overrides: Any,
) -> PPOConfig:
    """A PPO configuration (RLlib's new API stack) with one policy shared by all agents.

    The hyperparameters follow ``train.py``'s PPO: ``gamma = 1`` (the game is undiscounted),
    ``lambda = 0.98``, learning rate 5 x 10^-4, clip 0.2, 10 epochs, no entropy bonus, gradient
    clip 0.5, separate tanh policy and value networks of ``hidden`` units. One iteration samples
    ``episodes_per_iteration`` whole episodes of the population: ``train_batch_size_per_learner =
    episodes_per_iteration * n_steps * n_agents`` agent steps (``count_steps_by="agent_steps"``),
    in minibatches of ``min(that, 6400)`` agent steps. Sampling and learning run in the driver
    process (``num_env_runners = 0``, ``num_learners = 0``), which suits tests and a small machine.

    Parameters
    ----------
    params, n_agents, n_steps, action_bound, obs_scaling, reward_scale
        The environment, see :func:`env_config`; ``reward_scale`` has the same default,
        :data:`DEFAULT_REWARD_SCALE` = 10^-3 (returns in thousands of cost units: ``-1000 x``
        an agent's return is its cost ``J_i``).
    episodes_per_iteration : int
        Whole episodes per training iteration.
    hidden : sequence of int
        Hidden layer sizes of the policy and of the value network.
    seed : int, optional
        RLlib's ``debugging(seed=...)``: seeds the networks and the environment resets.
    **overrides
        Any attribute of ``PPOConfig`` (e.g. ``lr=1e-4``, ``num_env_runners=2``,
        ``minibatch_size=512``), applied last with ``PPOConfig.update_from_dict``.

    Raises
    ------
    ValueError
        For an invalid environment argument, size, or an override that ``PPOConfig`` does not have.
    """
    cfg = env_config(
        params, n_agents, n_steps, action_bound=action_bound, obs_scaling=obs_scaling, reward_scale=reward_scale
    )
    episodes = positive_int("episodes_per_iteration", episodes_per_iteration)
    hidden = _hidden_sizes(hidden)
    config = _shared_ppo(cfg, episodes * cfg["n_steps"] * cfg["n_agents"], hidden, optional_seed(seed))
    unknown = sorted(key for key in overrides if not hasattr(config, key))
    if unknown:
        raise ValueError(f"unknown PPOConfig overrides {unknown} (see ray.rllib.algorithms.ppo.PPOConfig)")
    if overrides:
        config.update_from_dict(overrides)
    return config


def _shared_ppo(cfg: dict[str, Any], batch: int, hidden: list[int], seed: int | None) -> PPOConfig:
    """:func:`ppo_config` before the overrides: ``batch`` agent steps per iteration."""
    return (
        PPOConfig()
        .environment(register(), env_config=cfg)
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1, batch_mode="complete_episodes")
        .learners(num_learners=0)
        .multi_agent(
            policies={POLICY_ID},
            policy_mapping_fn=shared_policy,
            policies_to_train=[POLICY_ID],
            count_steps_by="agent_steps",
        )
        .rl_module(rl_module_spec=_module_spec(hidden))
        .training(
            gamma=1.0,
            lambda_=0.98,
            lr=5e-4,
            clip_param=0.2,
            entropy_coeff=0.0,
            vf_loss_coeff=0.5,
            grad_clip=0.5,
            num_epochs=10,
            train_batch_size_per_learner=batch,
            minibatch_size=min(batch, 6400),
        )
        .debugging(seed=seed)
    )


def _hidden_sizes(hidden: Any) -> list[int]:
    if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence) or not hidden:
        raise ValueError(f"hidden must be a non-empty sequence of positive integers, got {hidden!r}")
    return [positive_int(f"hidden[{i}]", h) for i, h in enumerate(hidden)]


def _module_spec(hidden: list[int]) -> MultiRLModuleSpec:
    model = DefaultModelConfig(fcnet_hiddens=hidden, fcnet_activation="tanh", vf_share_layers=False)
    return MultiRLModuleSpec(rl_module_specs={POLICY_ID: RLModuleSpec(model_config=model)})
