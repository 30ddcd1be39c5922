"""Deprecated since 0.2.0, removed in 0.3.0: the policy protocol and base class are in :mod:`minlqg_env.policies`."""

from minlqg_env.deprecation import reexport

reexport(
    globals(),
    "minlqg_env.policies",
    {"minlqg_env.policies.base": ["ObservationPolicy", "Policy", "observation_batch"]},
)
