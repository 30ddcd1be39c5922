"""The baselines by command-line name: :data:`BASELINES`, :func:`make_baseline`, :func:`all_baselines`."""

from __future__ import annotations

from typing import Any

from minlqg_env.params import MinLQGParams
from minlqg_env.policies.expert import MFGExpert
from minlqg_env.policies.lqr import GreedyLQR, LQRCommit
from minlqg_env.policies.simple import RandomPolicy, ZeroControl

__all__ = ["BASELINES", "all_baselines", "make_baseline"]

BASELINES = {
    "mfg-expert": MFGExpert,
    "lqr-commit": LQRCommit,
    "greedy-lqr": GreedyLQR,
    "zero": ZeroControl,
    "random": RandomPolicy,
}
"""The baselines by command-line name."""


def make_baseline(name: str, params: MinLQGParams, **kwargs: Any) -> Any:
    """The baseline called ``name`` (a key of :data:`BASELINES`) for the game ``params``."""
    try:
        cls = BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(BASELINES)}") from None
    return cls(params, **kwargs)


def all_baselines(params: MinLQGParams) -> dict[str, Any]:
    """Every baseline for ``params``, keyed by name, sharing one solved equilibrium."""
    expert = MFGExpert(params)
    eq = expert.equilibrium
    return {
        "mfg-expert": expert,
        "lqr-commit": LQRCommit(params, equilibrium=eq),
        "greedy-lqr": GreedyLQR(params, equilibrium=eq),
        "zero": ZeroControl(params),
        "random": RandomPolicy(params),
    }
