"""Deprecated since 0.2.0, removed in 0.3.0: the reference policies are in :mod:`minlqg_env.policies`.

Every name this package exported still resolves, with a ``DeprecationWarning`` on first use of a name
(``from baselines import GreedyLQR``, ``baselines.make_baseline``): :class:`MFGExpert`,
:class:`LQRCommit`, :class:`GreedyLQR`, :class:`ZeroControl`, :class:`RandomPolicy`, :class:`Policy`,
:class:`ObservationPolicy`, :data:`BASELINES`, :func:`make_baseline` and :func:`all_baselines` are
those of :mod:`minlqg_env.policies`. The loaders of trained models are imported on first use, as before:
:class:`SB3Policy` (needs torch), :class:`TorchRLPolicy` (needs torchrl), :class:`RLlibPolicy` (needs ray).
"""

import importlib
import warnings

__all__ = [
    "BASELINES",
    "GreedyLQR",
    "LQRCommit",
    "MFGExpert",
    "ObservationPolicy",
    "Policy",
    "RandomPolicy",
    "SB3Policy",
    "TorchRLPolicy",
    "ZeroControl",
    "all_baselines",
    "make_baseline",
]

MOVED = frozenset(__all__) - {"SB3Policy", "TorchRLPolicy"}
"""The names that moved to :mod:`minlqg_env.policies`."""

LOADERS = {"SB3Policy": "sb3_policy", "RLlibPolicy": "rllib_policy", "TorchRLPolicy": "torchrl_policy"}
"""The loaders of trained models, by name: the module of this package each is imported from on first use."""


def __getattr__(name: str):
    if name in MOVED:
        warnings.warn(
            f"baselines is deprecated since 0.2.0 and will be removed in 0.3.0; import {name} from "
            "minlqg_env.policies instead",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module("minlqg_env.policies"), name)
    if name in LOADERS:
        return getattr(importlib.import_module(f"baselines.{LOADERS[name]}"), name)
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__, *LOADERS})
