"""The exact Min-LQG best response of one agent type to any posited mean path (Section III).

Given ``xbar(t)``, with ``S = B R^{-1} B'`` and the tracking Riccati ``Pi`` (:mod:`.riccati`), the
affine and constant terms of the single-destination costs solve, backward from T,
`(pi-beta-delta)`:

.. math::

    \\dot\\beta_j = -(A - S\\Pi)'\\beta_j + Q\\bar x,\\quad \\beta_j(T) = -Mp_j,\\qquad
    \\dot\\delta_j = \\tfrac12\\beta_j'S\\beta_j - \\tfrac12\\mathrm{Tr}(\\sigma'\\Pi\\sigma)
                    - \\tfrac12\\bar x'Q\\bar x,\\quad \\delta_j(T) = \\tfrac12 p_j'Mp_j,

together with the mean shift of `(g1_g2 bis)`, ``h_j(t) = -int_t^T alpha(T, tau) S beta_j(tau) dtau``.
Then

* ``V_j = 1/2 x'Pi x + x'beta_j + delta_j`` and ``u^(j) = -R^{-1}B'(Pi x + beta_j)``
  (`(aux_cost)`, `(aux_ctr)`);
* ``x^(j)(T) | x^(j)(t) = x  ~  N(Psi(t) x + h_j(t), Sigma_t)``, so ``g_j`` (`(g1_g2)`) is a
  Gaussian probability of the Voronoi cell ``W_j`` (:mod:`.voronoi`);
* under Assumption 1 (``S = eta sigma sigma'``), `(sol_hjb)`
  ``V = -(1/eta) log sum_j exp(-eta V_j) g_j`` and `(optimal-crt-exp)`
  ``u* = sum_j w_j u^(j)``, ``w = softmax_j(-eta V_j + log g_j)``, ``u*(T, .) = 0``.

Everything is evaluated in log space (log-sum-exp, log CDFs).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import logsumexp, softmax

from minlqg_env.mfg.errors import AssumptionError
from minlqg_env.mfg.mean_path import MeanPath, as_mean_path
from minlqg_env.mfg.riccati import ODE_ATOL, ODE_RTOL, tracking_riccati
from minlqg_env.mfg.voronoi import VoronoiCells
from minlqg_env.params import AgentType, MinLQGParams

__all__ = ["BestResponse", "best_response", "require_assumption1"]


def require_assumption1(agent_type: AgentType, type_index: int = 0) -> float:
    """``eta`` of Assumption 1 for this type, or an :class:`AssumptionError` saying why not."""
    eta = agent_type.assumption1_eta()
    if eta is None:
        brb = np.array2string(agent_type.BRinvBt, precision=4)
        ss = np.array2string(agent_type.sigma @ agent_type.sigma.T, precision=4)
        raise AssumptionError(
            f"type {type_index} breaks Assumption 1 (assumption_linear): B R^-1 B' = {brb} is not a positive "
            f"multiple eta * sigma sigma' of sigma sigma' = {ss}. The closed-form best response needs it; it "
            "holds when R = (1/eta) B'(sigma sigma')^-1 B for some eta > 0 (so B must have rank n), and always "
            "when n = m = 1."
        )
    return eta


class BestResponse:
    """The Min-LQG best response of agent type ``type_index`` to the path ``mean_path``.

    Use :func:`best_response` to build one. Methods take a time ``t`` in [0, T] (a scalar, or an
    array of one time per agent) and states ``x`` of shape (N, n) (or (N,) when n = 1).
    """

    def __init__(self, params: MinLQGParams, mean_path: object, type_index: int = 0) -> None:
        if not (isinstance(type_index, (int, np.integer)) and 0 <= type_index < params.k):
            raise ValueError(f"type_index must be an integer in [0, k) = [0, {params.k}), got {type_index!r}")
        self.params = params
        self.type_index = int(type_index)
        self.agent_type = t = params.types[self.type_index]
        self.eta = require_assumption1(t, self.type_index)
        self.mean_path: MeanPath = as_mean_path(params, mean_path)
        self.horizon = params.horizon
        self.riccati = tracking_riccati(t, params.horizon)
        self.cells = VoronoiCells(params.destinations, t.M)
        n, l = params.n, params.l
        self.n, self.l = n, l
        A, Q, M = t.A, t.Q, t.M
        S = t.BRinvBt
        self._gain = np.linalg.solve(t.R, t.B.T)  # R^{-1} B', (m, n)
        sig = t.sigma
        p = params.destinations
        xbar = self.mean_path
        ric = self.riccati

        def rhs(s: float, y: np.ndarray) -> np.ndarray:
            Pi, Psi, _ = ric(s)
            beta = y[: l * n].reshape(l, n)
            xb = xbar(s)
            Qx = Q @ xb
            dbeta = -beta @ (A - S @ Pi) + Qx[None, :]  # rows beta_j': -(A - S Pi)' beta_j + Q xbar
            dh = beta @ (Psi @ S).T  # d/dt h_j = Psi S beta_j
            ddelta = 0.5 * np.einsum("ij,jk,ik->i", beta, S, beta) - 0.5 * np.trace(sig.T @ Pi @ sig) - 0.5 * xb @ Qx
            return np.concatenate([dbeta.ravel(), dh.ravel(), ddelta])

        beta_T = -(p @ M.T)  # rows -M p_j
        delta_T = 0.5 * np.einsum("ij,jk,ik->i", p, M, p)
        y_T = np.concatenate([beta_T.ravel(), np.zeros(l * n), delta_T])
        scale = max(1.0, float(np.abs(y_T).max()))
        sol = solve_ivp(
            rhs, (self.horizon, 0.0), y_T, method="DOP853", dense_output=True,
            rtol=ODE_RTOL, atol=ODE_ATOL * scale, max_step=self.mean_path.max_step,
        )
        if not sol.success:
            raise RuntimeError(f"integration of beta_j, delta_j (pi-beta-delta) failed: {sol.message}")
        self._sol = sol.sol

    # --------------------------------------------------------------- internals
    def _coefficients(self, t: float) -> dict[str, np.ndarray]:
        Pi, Psi, Sigma = self.riccati(t)
        y = self._sol(t)
        l, n = self.l, self.n
        return {
            "Pi": Pi, "Psi": Psi, "Sigma": Sigma,
            "beta": y[: l * n].reshape(l, n),
            "h": y[l * n : 2 * l * n].reshape(l, n),
            "delta": y[2 * l * n :],
        }

    def _check(self, t: object, x: object) -> tuple[np.ndarray, np.ndarray]:
        xa = np.asarray(x, dtype=float)
        if xa.ndim == 1 and self.n == 1:
            xa = xa[:, None]
        if xa.ndim != 2 or xa.shape[1] != self.n:
            raise ValueError(f"x must have shape (N, n) = (N, {self.n}), got {np.shape(x)}")
        if not np.all(np.isfinite(xa)):
            raise ValueError("x must be finite")
        ta = np.asarray(t, dtype=float)
        if ta.ndim > 1 or (ta.ndim == 1 and ta.shape[0] != xa.shape[0]):
            raise ValueError(f"t must be a scalar or one time per agent, shape ({xa.shape[0]},), got {ta.shape}")
        T = self.horizon
        if not np.all(np.isfinite(ta)) or np.any(ta < -1e-9 * T) or np.any(ta > T * (1 + 1e-9)):
            raise ValueError(f"t must lie in [0, T] = [0, {T:g}]")
        return np.clip(ta, 0.0, T), xa

    def _per_time(self, t: np.ndarray, x: np.ndarray, fn) -> np.ndarray:
        """Apply ``fn(scalar t, x)`` to each group of agents that share a time."""
        if t.ndim == 0:
            return fn(float(t), x)
        times, inverse = np.unique(t, return_inverse=True)
        first = fn(float(times[0]), x[inverse == 0])
        out = np.empty((x.shape[0],) + first.shape[1:])
        out[inverse == 0] = first
        for i in range(1, times.size):
            sel = inverse == i
            out[sel] = fn(float(times[i]), x[sel])
        return out

    def _parts(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """``V_j`` (N, l), ``log g_j`` (N, l) and the coefficients at a scalar t."""
        c = self._coefficients(t)
        Pi, beta = c["Pi"], c["beta"]
        if self.n == 1:
            quad = 0.5 * Pi[0, 0] * x[:, 0] ** 2
        else:
            quad = 0.5 * np.einsum("ij,jk,ik->i", x, Pi, x)
        Vj = quad[:, None] + x @ beta.T + c["delta"][None, :]  # (aux_cost)
        means = (x @ c["Psi"].T)[:, None, :] + c["h"][None, :, :]  # (g1_g2 bis)
        log_g = self.cells.log_probabilities(means, c["Sigma"])
        return Vj, log_g, c

    def _terminal(self, x: np.ndarray) -> np.ndarray:
        d = x[:, None, :] - self.params.destinations[None, :, :]
        return 0.5 * np.einsum("ijk,kl,ijl->ij", d, self.agent_type.M, d)

    def _logits(self, t: float, x: np.ndarray) -> tuple[np.ndarray, dict]:
        Vj, log_g, c = self._parts(t, x)
        return -self.eta * Vj + log_g, c

    # ------------------------------------------------------------------ public
    def cost_to_go_single(self, t: object, x: object) -> np.ndarray:
        """``V_j(t, x)`` of `(aux_cost)` for every destination: (N, l)."""
        ta, xa = self._check(t, x)
        return self._per_time(ta, xa, lambda s, z: self._parts(s, z)[0])

    def controls_single(self, t: object, x: object) -> np.ndarray:
        """``u^(j)(t, x) = -R^{-1}B'(Pi x + beta_j)`` of `(aux_ctr)` for every j: (N, l, m)."""
        ta, xa = self._check(t, x)

        def fn(s: float, z: np.ndarray) -> np.ndarray:
            c = self._coefficients(s)
            K = self._gain
            return -((z @ (K @ c["Pi"]).T)[:, None, :] + (c["beta"] @ K.T)[None, :, :])

        return self._per_time(ta, xa, fn)

    def choice_probabilities(self, t: object, x: object) -> np.ndarray:
        """``g_j(t, x)`` of `(g1_g2)`: the probability that ``u^(j)`` from (t, x) ends in ``W_j``; (N, l)."""
        return np.exp(self.log_choice_probabilities(t, x))

    def log_choice_probabilities(self, t: object, x: object) -> np.ndarray:
        """``log g_j(t, x)``, (N, l), accurate where ``g_j`` underflows."""
        ta, xa = self._check(t, x)
        return self._per_time(ta, xa, lambda s, z: self._parts(s, z)[1])

    def weights(self, t: object, x: object) -> np.ndarray:
        """The Gibbs weights ``w_j = softmax_j(-eta V_j + log g_j)`` of `(optimal-crt-exp)`; (N, l).

        At t = T: the indicator of the Voronoi cell of x.
        """
        ta, xa = self._check(t, x)

        def fn(s: float, z: np.ndarray) -> np.ndarray:
            if s >= self.horizon:
                return np.eye(self.l)[self.cells.cell_of(z)]
            return softmax(self._logits(s, z)[0], axis=1)

        return self._per_time(ta, xa, fn)

    def value(self, t: object, x: object) -> np.ndarray:
        """The optimal cost-to-go ``V(t, x) = -(1/eta) log sum_j exp(-eta V_j) g_j`` of `(sol_hjb)`; (N,).

        At t = T: ``min_j 1/2 (x - p_j)'M(x - p_j)``.
        """
        ta, xa = self._check(t, x)

        def fn(s: float, z: np.ndarray) -> np.ndarray:
            if s >= self.horizon:
                return self._terminal(z).min(axis=1)
            return -logsumexp(self._logits(s, z)[0], axis=1) / self.eta

        return self._per_time(ta, xa, fn)

    def control(self, t: object, x: object) -> np.ndarray:
        """The optimal control ``u*(t, x) = sum_j w_j u^(j)(t, x)`` of `(optimal-crt-exp)`; (N, m).

        ``u*(T, x) = 0`` `(optimal_ctr)`.
        """
        ta, xa = self._check(t, x)

        def fn(s: float, z: np.ndarray) -> np.ndarray:
            if s >= self.horizon:
                return np.zeros((z.shape[0], self.agent_type.m))
            logits, c = self._logits(s, z)
            w = softmax(logits, axis=1)
            K = self._gain
            # sum_j w_j u^(j) = -R^{-1}B'(Pi x + sum_j w_j beta_j)
            return -(z @ (K @ c["Pi"]).T + w @ (c["beta"] @ K.T))

        return self._per_time(ta, xa, fn)


def best_response(params: MinLQGParams, mean_path: object, type_index: int = 0) -> BestResponse:
    """The exact Min-LQG best response of type ``type_index`` to a posited mean path.

    Parameters
    ----------
    params : MinLQGParams
    mean_path : MeanPath, callable ``t -> (n,)``, ``(times, values)`` or (K + 1, n) samples on
        ``linspace(0, T, K + 1)`` (see :func:`~minlqg_env.mfg.mean_path.as_mean_path`).
    type_index : int

    Raises
    ------
    AssumptionError
        If the type breaks Assumption 1 (``B R^{-1}B' = eta sigma sigma'``).
    """
    return BestResponse(params, mean_path, type_index)
