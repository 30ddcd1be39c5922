"""Deprecated: the RLlib environment and PPO config, now in :mod:`minlqg_env.integrations.rllib` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.rllib` instead.
"""

import warnings

warnings.warn(
    "minlqg_env.rllib is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.integrations.rllib instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.rllib import (  # noqa: E402
    DEFAULT_REWARD_SCALE,
    ENV_CONFIG_KEYS,
    ENV_NAME,
    POLICY_ID,
    MinLQGMultiAgentEnv,
    env_config,
    make_env,
    ppo_config,
    register,
    shared_policy,
)

__all__ = [
    "DEFAULT_REWARD_SCALE",
    "ENV_CONFIG_KEYS",
    "ENV_NAME",
    "POLICY_ID",
    "MinLQGMultiAgentEnv",
    "env_config",
    "make_env",
    "ppo_config",
    "register",
    "shared_policy",
]
