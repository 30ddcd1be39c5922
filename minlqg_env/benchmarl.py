"""Deprecated: the BenchMARL tasks, now in :mod:`minlqg_env.integrations.benchmarl` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.benchmarl` instead.
"""

from minlqg_env.deprecation import reexport

reexport(
    globals(),
    "minlqg_env.integrations.benchmarl",
    ["ENV_NAME", "MinLQGClass", "MinLQGTask", "TaskConfig", "default_reward_scale", "task"],
)
