"""Deprecated: the TorchRL environment, now in :mod:`minlqg_env.integrations.torchrl` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.torchrl` instead.
"""

import warnings

warnings.warn(
    "minlqg_env.torchrl is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.integrations.torchrl instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.torchrl import COST_KEYS, GROUP, INFO_KEYS, MinLQGTorchEnv, population_seeds  # noqa: E402

__all__ = ["COST_KEYS", "GROUP", "INFO_KEYS", "MinLQGTorchEnv", "population_seeds"]
