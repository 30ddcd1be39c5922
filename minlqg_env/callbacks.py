"""Deprecated: the SB3 learning-curve callback, now in :mod:`minlqg_env.integrations.sb3` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.sb3` instead.
"""

from minlqg_env.deprecation import reexport

reexport(globals(), "minlqg_env.integrations.sb3", ["CURVE_KEYS", "ExploitabilityCallback"])
