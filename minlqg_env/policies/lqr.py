"""Single-destination LQG strategies: commit once (the noiseless-optimal rule) or greedily re-choose."""

from __future__ import annotations

import numpy as np

from minlqg_env.mfg import BestResponse, Equilibrium, best_response, solve_equilibrium
from minlqg_env.params import MinLQGParams
from minlqg_env.policies.base import ObservationPolicy

__all__ = ["LQRCommit", "GreedyLQR"]


class _TrackingPolicy(ObservationPolicy):
    """Common part: ``V_j`` `(aux_cost)` and ``u^(j)`` `(aux_ctr)` against a posited mean path.

    The path is the equilibrium's ``xbar^Lambda`` unless ``mean_path`` is given (anything
    :func:`minlqg_env.mfg.best_response` accepts).
    """

    def __init__(self, params: MinLQGParams, mean_path: object = None, equilibrium: Equilibrium | None = None) -> None:
        super().__init__(params)
        if mean_path is None:
            mean_path = (equilibrium or solve_equilibrium(params)).mean_path
        self.responses: list[BestResponse] = [best_response(params, mean_path, s) for s in range(params.k)]

    def _tracking_control(self, t, x, type_index, choice) -> np.ndarray:
        def fn(s, sel):
            ts = t if np.ndim(t) == 0 else t[sel]
            u_all = self.responses[s].controls_single(ts, x[sel])  # (count, l, m)
            return np.take_along_axis(u_all, choice[sel][:, None, None], axis=1)[:, 0, :]

        return self._by_type(type_index, fn)

    def _cheapest(self, t, x, type_index) -> np.ndarray:
        choice = np.zeros(x.shape[0], dtype=np.int64)
        for s in range(self.params.k):
            sel = type_index == s
            if np.any(sel):
                ts = t if np.ndim(t) == 0 else t[sel]
                choice[sel] = np.argmin(self.responses[s].cost_to_go_single(ts, x[sel]), axis=1)
        return choice


class LQRCommit(_TrackingPolicy):
    """Commit at t = 0 to the destination of least LQG cost ``V_j(0, x_0)`` and play ``u^(j)`` to the end.

    The "decisive" strategy, optimal when sigma = 0. Its per-agent memory (the committed
    destination) is the ``state`` of ``predict``; agents whose ``episode_start`` is True choose again.
    """

    name = "lqr-commit"

    def _act(self, t, x, xbar, type_index, state, episode_start):
        if state is None or np.shape(state) != (x.shape[0],):
            state = self._cheapest(t, x, type_index)
        elif np.any(episode_start):
            state = np.array(state, dtype=np.int64)
            sel = np.asarray(episode_start, dtype=bool)
            state[sel] = self._cheapest(t if np.ndim(t) == 0 else t[sel], x[sel], type_index[sel])
        return self._tracking_control(t, x, type_index, state), state


class GreedyLQR(_TrackingPolicy):
    """Re-choose at every step the destination of least ``V_j(t, x)`` and play its ``u^(j)``.

    It ignores the risk term ``-(1/eta) log g_j`` of `(sol_hjb)`: the gap to the expert is what
    that term is worth.
    """

    name = "greedy-lqr"

    def _act(self, t, x, xbar, type_index, state, episode_start):
        return self._tracking_control(t, x, type_index, self._cheapest(t, x, type_index)), state
