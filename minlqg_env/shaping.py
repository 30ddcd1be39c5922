"""Potential-based reward shaping that moves the terminal cost into the steps that cause it.

An RL learner of the Min-LQG game sees most of its cost at the last step: the terminal cost
``min_j 1/2 (x(T) - p_j)'M(x(T) - p_j)`` with a large ``M``, to be credited back over the whole
episode. The shaping of Ng, Harada and Russell (1999) adds ``Phi_{k+1}(x_{k+1}) - Phi_k(x_k)`` to
the reward of step k, with the potential

    Phi_k(x) = -min_j 1/2 (x - p_j)' P(t_k) (x - p_j),     Phi_{n_steps} = 0,

where ``P(t) = (I + M B R^{-1} B' (T - t))^{-1} M`` solves ``-P' = -P B R^{-1} B' P``,
``P(T) = M``: ``-Phi`` is the value of a simpler problem (steer ``dx = B u dt`` to the nearest
destination, no drift, noise or running cost). The shaped rewards of an episode sum to the
return minus ``Phi_0(x_0)``, which no action changes; with undiscounted returns every policy's
ranking, and so every best response and every Nash equilibrium of the game, is unchanged. The
rewards in the infos' ``episode`` entries and the costs reported by the evaluation are never
shaped.
"""

from __future__ import annotations

import numpy as np

from minlqg_env.dynamics import destination_distances
from minlqg_env.params import MinLQGParams

__all__ = ["TerminalPotential", "terminal_potential"]


def terminal_potential(params: MinLQGParams, type_index: int, n_steps: int) -> np.ndarray:
    """The gains ``P(t_k)`` of the potential of type ``type_index``, (n_steps + 1, n, n); the last is 0.

    ``P(t) = (I + M B R^{-1} B' (T - t))^{-1} M`` at ``t_k = k T / n_steps`` (the module doc).
    """
    agent = params.types[type_index]
    eye = np.eye(params.n)
    to_go = params.horizon * (1.0 - np.arange(n_steps + 1) / n_steps)
    gains = np.stack([np.linalg.solve(eye + agent.M @ agent.BRinvBt * tau, agent.M) for tau in to_go])
    gains = 0.5 * (gains + np.swapaxes(gains, 1, 2))
    gains[-1] = 0.0
    return gains


class TerminalPotential:
    """``Phi_k(x_i)`` for agents of the given types: ``potential(x, k)`` with ``x`` (N, n) -> (N,).

    ``type_index`` is an int (every agent of that type) or an (N,) array of type indices.
    """

    def __init__(self, params: MinLQGParams, n_steps: int, type_index: int | np.ndarray = 0) -> None:
        self.params, self.n_steps = params, n_steps
        self.type_index = np.array(type_index, dtype=np.int64)  # a copy: not the caller's array
        types = np.unique(self.type_index)
        if types.size and (types[0] < 0 or types[-1] >= params.k):
            raise ValueError(f"type_index must be in 0..{params.k - 1}, got {types.tolist()}")
        self.gains = {int(s): terminal_potential(params, int(s), n_steps) for s in types}
        self._rows = {s: np.flatnonzero(self.type_index == s) for s in self.gains} if self.type_index.ndim else None

    def __call__(self, x: np.ndarray, step: int) -> np.ndarray:
        if step >= self.n_steps:
            return np.zeros(x.shape[0])
        destinations = self.params.destinations
        if self._rows is None:
            gains = self.gains[int(self.type_index)][step]
            return -np.min(destination_distances(x, destinations, gains), axis=1)
        out = np.empty(x.shape[0])
        for s, rows in self._rows.items():  # a loop over the k types, not over agents
            out[rows] = -np.min(destination_distances(x[rows], destinations, self.gains[s][step]), axis=1)
        return out
