"""Deprecated: the BenchMARL tasks, now in :mod:`minlqg_env.integrations.benchmarl` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.benchmarl` instead.
"""

import warnings

warnings.warn(
    "minlqg_env.benchmarl is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.integrations.benchmarl instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.benchmarl import (  # noqa: E402
    ENV_NAME,
    MinLQGClass,
    MinLQGTask,
    TaskConfig,
    default_reward_scale,
    task,
)

__all__ = ["ENV_NAME", "MinLQGClass", "MinLQGTask", "TaskConfig", "default_reward_scale", "task"]
