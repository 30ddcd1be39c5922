"""Deprecated: the RLlib policy loader, now in :mod:`minlqg_env.integrations.rllib` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.rllib` instead.
"""

import warnings

warnings.warn(
    "baselines.rllib_policy is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.integrations.rllib instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.rllib import MODULE_DIR, RLlibPolicy  # noqa: E402

__all__ = ["RLlibPolicy", "MODULE_DIR"]
