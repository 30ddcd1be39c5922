"""Deprecated since 0.2.0, removed in 0.3.0: the policy protocol and base class are in :mod:`minlqg_env.policies`."""

import warnings

from minlqg_env.policies.base import ObservationPolicy, Policy, observation_batch

__all__ = ["ObservationPolicy", "Policy", "observation_batch"]

warnings.warn(
    "minlqg_env.policy is deprecated since 0.2.0 and will be removed in 0.3.0; import minlqg_env.policies instead",
    DeprecationWarning,
    stacklevel=2,
)
