"""Deprecated: the RLlib environment and PPO config, now in :mod:`minlqg_env.integrations.rllib` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.rllib` instead.
"""

from minlqg_env.deprecation import reexport

reexport(
    globals(),
    "minlqg_env.integrations.rllib",
    [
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
    ],
)
