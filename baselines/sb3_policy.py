"""Deprecated: the SB3 policy loader, now in :mod:`minlqg_env.integrations.sb3` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.sb3` instead.
"""

from minlqg_env.deprecation import reexport

reexport(
    globals(),
    "minlqg_env.integrations.sb3",
    ["SB3Policy", "ALGORITHMS", "MODEL_FILE", "CONFIG_FILE", "VECNORMALIZE_FILE"],
)
