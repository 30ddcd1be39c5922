"""Deprecated: the SB3 policy loader, now in :mod:`minlqg_env.integrations.sb3` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.sb3` instead.
"""

import warnings

warnings.warn(
    "baselines.sb3_policy is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.integrations.sb3 instead",
    DeprecationWarning,
    stacklevel=2,
)

from minlqg_env.integrations.sb3 import ALGORITHMS, CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE, SB3Policy  # noqa: E402

__all__ = ["SB3Policy", "ALGORITHMS", "MODEL_FILE", "CONFIG_FILE", "VECNORMALIZE_FILE"]
