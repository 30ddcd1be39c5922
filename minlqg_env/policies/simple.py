"""Reference points with no model of the game: zero control and uniform random actions."""

from __future__ import annotations

import numpy as np

from minlqg_env import validation
from minlqg_env.env import DEFAULT_ACTION_BOUND
from minlqg_env.params import MinLQGParams
from minlqg_env.policy import ObservationPolicy

__all__ = ["ZeroControl", "RandomPolicy"]


class ZeroControl(ObservationPolicy):
    """``u = 0``: agents drift with ``dx = A x dt + sigma dw``."""

    name = "zero"

    def _act(self, t, x, xbar, type_index, state, episode_start):
        return np.zeros((x.shape[0], self.params.m)), state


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
