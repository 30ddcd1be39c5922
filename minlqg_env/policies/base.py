"""The one policy protocol: SB3's ``predict``, which every baseline, every trained model and every learned
population policy satisfies, and the one base class that decodes the environment's observations for them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from minlqg_env.core import ObservationLayout
from minlqg_env.params import MinLQGParams

__all__ = ["BatchPolicy", "ObservationPolicy", "Policy", "observation_batch"]


@runtime_checkable
class Policy(Protocol):
    """Anything with SB3's ``predict``: batched observations (N, obs_dim) -> actions (N, m).

    Observations are in the environment's raw layout
    (:class:`minlqg_env.core.ObservationLayout`) and actions in its units, so an SB3 model
    (through :class:`minlqg_env.integrations.sb3.SB3Policy`) and the baselines are scored by the same code.
    """

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


def observation_batch(observation: Any, obs_dim: int, who: str) -> tuple[np.ndarray, bool]:
    """The one input check of ``predict``: observations as an (N, obs_dim) array of real numbers.

    Returns the array and whether a single observation (obs_dim,) was given (then N = 1). A wrong
    shape or non-numeric entries give a ``ValueError`` that starts with ``who`` (the policy's name).
    """
    expected = f"{who}: observations must have shape (N, {obs_dim}) for this game"
    try:
        obs = np.asarray(observation)
    except (TypeError, ValueError):
        raise ValueError(f"{expected} (a regular, non-ragged array), got {type(observation).__name__}") from None
    shape, single = obs.shape, obs.ndim == 1
    if single:
        obs = obs[None, :]
    if obs.ndim != 2 or obs.shape[1] != obs_dim:
        raise ValueError(f"{expected}, got {shape}")
    if obs.dtype.kind not in "iuf":
        raise ValueError(f"{who}: observations must be real numbers, got an array of dtype {obs.dtype}")
    return obs, single


class BatchPolicy:
    """The one ``predict`` of the package's policies: check the observations, act on the batch, unbatch.

    A subclass sets ``name`` (its label in messages) and implements :meth:`input_dim` and
    :meth:`batch_predict`; ``predict`` checks the observations with :func:`observation_batch`, so
    every policy refuses a bad batch with the same message, and gives a single action (m,) for a
    single observation (obs_dim,).
    """

    name: str

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions (N, m) for observations (N, obs_dim); (m,) for a single observation (obs_dim,)."""
        obs, single = observation_batch(observation, self.input_dim(observation), self.name)
        u, state = self.batch_predict(obs, state, episode_start, deterministic)
        return (u[0] if single else u), state

    def input_dim(self, observation: Any) -> int:  # pragma: no cover - abstract
        """The observation length that ``observation`` must have."""
        raise NotImplementedError

    def batch_predict(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:  # pragma: no cover - abstract
        """Actions (N, m) and the new state for a checked batch ``obs`` (N, obs_dim)."""
        raise NotImplementedError


class ObservationPolicy(BatchPolicy):
    """Base class of the reference policies: decodes observations into ``(t, x, xbar, type)``.

    A subclass implements one of two hooks:

    * ``_act(t, x, xbar, type_index, state, episode_start) -> (u (N, m), state)`` for the whole
      batch (``t`` a scalar when all agents share the time: always, in the environment);
    * or ``_act_type(s, t, x) -> u (count, m)`` for the agents of type ``s`` only (``t`` a scalar
      or their times); the default ``_act`` assembles these per type and passes ``state`` through.
    """

    name = "policy"

    def __init__(self, params: MinLQGParams) -> None:
        if not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
        self.params = params
        self.layout = ObservationLayout.from_params(params)

    def input_dim(self, observation: Any) -> int:
        """The length of the game's observations."""
        return self.layout.dim

    def batch_predict(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """Decodes ``obs`` into ``(t, x, xbar, type)`` and asks :meth:`_act` (``deterministic`` is unused)."""
        x, t_over_T, xbar, type_index = self.layout.split(obs)
        t = np.clip(t_over_T * self.params.horizon, 0.0, self.params.horizon)
        if np.all(t == t[0]):
            t = float(t[0])
        if episode_start is None:
            episode_start = np.zeros(obs.shape[0], dtype=bool) if state is not None else np.ones(obs.shape[0], bool)
        return self._act(t, x, xbar, type_index, state, np.asarray(episode_start, dtype=bool))

    def _act(self, t, x, xbar, type_index, state, episode_start):
        return self._by_type(
            type_index, lambda s, rows: self._act_type(s, t if np.ndim(t) == 0 else t[rows], x[rows])
        ), state

    def _act_type(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _by_type(self, type_index: np.ndarray, fn: Callable[[int, Any], np.ndarray]) -> np.ndarray:
        """``fn(s, rows) -> (count, m)`` for every type present, assembled into a new (N, m) array."""
        u = np.zeros((type_index.shape[0], self.params.m))
        for s in range(self.params.k):
            rows = slice(None) if self.params.k == 1 else type_index == s
            if self.params.k == 1 or np.any(rows):
                u[rows] = fn(s, rows)
        return u

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
