"""The base of the framework policy loaders (SB3, TorchRL, RLlib): what their ``predict`` shares.

A loader wraps a trained model of some framework as a population policy with SB3's ``predict``
protocol, in the environment's raw observation layout and action units: it checks the
observations (the one ``predict`` of :class:`minlqg_env.policies.BatchPolicy`), asks the model for its actions
(:meth:`FrameworkPolicy.model_actions`, the one framework-specific step) and maps normalised
actions ``a`` to controls ``u = clip(a, -1, 1) * action_bound``. This module imports no
framework.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from minlqg_env.policies import BatchPolicy

__all__ = ["FrameworkPolicy"]


class FrameworkPolicy(BatchPolicy):
    """Raw observations (N, obs_dim) -> controls (N, m) through a framework's model.

    Subclasses set ``name`` (a label), ``action_bound`` (a float: the model's actions are
    normalised; None: they are controls already) and ``obs_dim`` (the observation length, or
    None), and implement :meth:`model_actions` and :meth:`repr_fields`.
    """

    name: str
    action_bound: float | None
    obs_dim: int | None

    def input_dim(self, observation: Any) -> int:
        """The observation length that ``observation`` must have (default ``obs_dim``)."""
        return self.obs_dim  # type: ignore[return-value]

    def model_actions(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The model's actions (N, m) as float64 for a checked batch ``obs`` (N, obs_dim), and its state."""
        raise NotImplementedError

    def to_controls(self, actions: np.ndarray) -> np.ndarray:
        """Controls in the environment's units: ``clip(a, -1, 1) * action_bound`` (unchanged without a bound)."""
        if self.action_bound is None:
            return actions
        return np.clip(actions, -1.0, 1.0) * self.action_bound

    def batch_predict(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """Controls (N, m) in the environment's units for a checked batch ``obs`` (N, obs_dim).

        ``deterministic`` takes the mode of the policy; ``state`` and ``episode_start`` are passed to
        the model where it uses them (recurrent policies) and the state is returned.
        """
        actions, state = self.model_actions(obs, state, episode_start, deterministic)
        return self.to_controls(actions), state

    def repr_fields(self) -> list[str]:
        """The fields of ``repr`` after the class name."""
        return [repr(self.name)]

    def scaling_fields(self) -> list[str]:
        """``action_bound``, ``state_scale`` and ``mean_scale`` as ``repr`` fields (for a fixed ``obs_scaling``)."""
        s = getattr(self, "obs_scaling", None)
        return [f"action_bound={self.action_bound:g}", f"state_scale={s.state_scale:g}", f"mean_scale={s.mean_scale:g}"]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(self.repr_fields())})"
