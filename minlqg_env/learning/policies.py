"""Deprecated since 0.2.0, removed in 0.3.0: the population policies are in :mod:`minlqg_env.policies`
(and re-exported by :mod:`minlqg_env.learning`)."""

import warnings

from minlqg_env.policies import (
    POLICY_FILE,
    BestResponsePolicy,
    DestinationPolicy,
    MixturePolicy,
    ZeroPolicy,
    load_policy,
    stratified_assignment,
)

__all__ = [
    "POLICY_FILE",
    "BestResponsePolicy",
    "DestinationPolicy",
    "MixturePolicy",
    "ZeroPolicy",
    "load_policy",
    "stratified_assignment",
]

warnings.warn(
    "minlqg_env.learning.policies is deprecated since 0.2.0 and will be removed in 0.3.0; "
    "import minlqg_env.policies instead",
    DeprecationWarning,
    stacklevel=2,
)
