"""Deprecated: the best-response SB3 VecEnv, now in :mod:`minlqg_env.integrations.sb3` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.sb3` instead.
"""

import warnings

warnings.warn(
    "minlqg_env.learning.vec_env is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.integrations.sb3 instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.sb3 import BestResponseVecEnv  # noqa: E402

__all__ = ["BestResponseVecEnv"]
