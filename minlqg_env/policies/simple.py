"""Reference points with no model of the game: zero control and uniform random actions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env import validation
from minlqg_env.core import DEFAULT_ACTION_BOUND
from minlqg_env.params import MinLQGParams
from minlqg_env.policies.base import ObservationPolicy
from minlqg_env.policies.files import SavablePolicy

__all__ = ["RandomPolicy", "ZeroControl", "ZeroPolicy"]


class ZeroControl(SavablePolicy):
    """``u = 0``: agents drift with ``dx = A x dt + sigma dw``.

    The baseline ``"zero"`` and the default first population of fictitious play; saved as the
    kind ``"zero"``.
    """

    name = "zero"

    def _act(self, t, x, xbar, type_index, state, episode_start):
        return np.zeros((x.shape[0], self.params.m)), state

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {"kind": "zero"}


ZeroPolicy = ZeroControl
"""The name of :class:`ZeroControl` in :mod:`minlqg_env.learning` (the same class)."""


class RandomPolicy(ObservationPolicy):
    """Actions uniform in ``[-action_bound, action_bound]^m``, from a seeded generator.

    ``reset_seed()`` (or a new instance) replays the same sequence.
    """

    name = "random"

    def __init__(self, params: MinLQGParams, seed: int = 0, action_bound: float = DEFAULT_ACTION_BOUND) -> None:
        super().__init__(params)
        self.seed = validation.seed(seed)
        self.action_bound = validation.real_number("action_bound", action_bound, positive=True)
        self.reset_seed()

    def reset_seed(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def _act(self, t, x, xbar, type_index, state, episode_start):
        return self.rng.uniform(-self.action_bound, self.action_bound, size=(x.shape[0], self.params.m)), state
