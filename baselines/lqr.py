"""Deprecated since 0.2.0, removed in 0.3.0: use :mod:`minlqg_env.policies` (this is :mod:`minlqg_env.policies.lqr`).

Kept so that old imports and old pickled policies (saved mixture components) still load.
"""

import warnings

from minlqg_env.policies.lqr import GreedyLQR, LQRCommit

__all__ = ["GreedyLQR", "LQRCommit"]

warnings.warn(
    "baselines.lqr is deprecated since 0.2.0 and will be removed in 0.3.0; import minlqg_env.policies instead",
    DeprecationWarning,
    stacklevel=2,
)
