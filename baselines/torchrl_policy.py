"""Deprecated: the TorchRL policy loader, now in :mod:`minlqg_env.integrations.torchrl` (kept for one release).

Deprecated in 0.2.0, removed in 0.3.0: import :mod:`minlqg_env.integrations.torchrl` instead.
"""

from minlqg_env.deprecation import reexport

reexport(globals(), "minlqg_env.integrations.torchrl", ["TorchRLPolicy", "GROUP"])
