"""Deprecated since 0.2.0, removed in 0.3.0: the population policies are in :mod:`minlqg_env.policies`
(and re-exported by :mod:`minlqg_env.learning`)."""

from minlqg_env.deprecation import reexport

reexport(
    globals(),
    "minlqg_env.policies",
    [
        "POLICY_FILE",
        "BestResponsePolicy",
        "DestinationPolicy",
        "MixturePolicy",
        "ZeroPolicy",
        "load_policy",
        "stratified_assignment",
    ],
)
