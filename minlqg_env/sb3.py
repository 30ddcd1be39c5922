"""Deprecated: the stable-baselines3 adapter, now in :mod:`minlqg_env.integrations.sb3` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.sb3` instead.
"""

import warnings

warnings.warn(
    "minlqg_env.sb3 is deprecated since 0.2.0 and will be removed in 0.3.0; import minlqg_env.integrations.sb3 instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.sb3 import MinLQGVecEnv, SeedableVecEnv, vec_env  # noqa: E402
from minlqg_env.wrappers import ObservationScaling  # noqa: E402 - the old module re-exported it

__all__ = ["MinLQGVecEnv", "SeedableVecEnv", "vec_env", "ObservationScaling"]
