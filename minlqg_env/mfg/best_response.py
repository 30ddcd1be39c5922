"""The exact Min-LQG best response of one agent type to any posited mean path (Section III).

Given ``xbar(t)``, with ``S = B R^{-1} B'``, the tracking Riccati ``Pi`` and the closed-loop
transition ``Psi(t) = alpha(T, t)`` (:mod:`.riccati`), the affine and constant terms of the
single-destination costs solve, backward from T, `(pi-beta-delta)`:

.. math::

    \\dot\\beta_j = -(A - S\\Pi)'\\beta_j + Q\\bar x,\\quad \\beta_j(T) = -Mp_j,\\qquad
    \\dot\\delta_j = \\tfrac12\\beta_j'S\\beta_j - \\tfrac12\\mathrm{Tr}(\\sigma'\\Pi\\sigma)
                    - \\tfrac12\\bar x'Q\\bar x,\\quad \\delta_j(T) = \\tfrac12 p_j'Mp_j.

Because ``Psi'`` is the transition matrix of ``-(A - S Pi)'`` backward from T, these are
quadratures, computed on one time grid (:mod:`.tables`) with cumulative Simpson:

.. math::

    \\beta_j(t) = -\\Psi(t)'\\Big(Mp_j + \\int_t^T \\Psi(\\tau)^{-T} Q\\bar x(\\tau)\\,d\\tau\\Big),\\quad
    h_j(t) = -\\int_t^T \\Psi(\\tau) S \\beta_j(\\tau)\\,d\\tau,\\quad
    \\delta_j(t) = \\tfrac12 p_j'Mp_j - \\int_t^T \\dot\\delta_j\\,d\\tau,

with ``h_j`` the mean shift of `(g1_g2 bis)`. Then

* ``V_j = 1/2 x'Pi x + x'beta_j + delta_j`` and ``u^(j) = -R^{-1}B'(Pi x + beta_j)``
  (`(aux_cost)`, `(aux_ctr)`);
* ``x^(j)(T) | x^(j)(t) = x  ~  N(Psi(t) x + h_j(t), Sigma_t)``, so ``g_j`` (`(g1_g2)`) is a
  Gaussian probability of the Voronoi cell ``W_j`` (:mod:`.voronoi`);
* under Assumption 1 (``S = eta sigma sigma'``), `(sol_hjb)`
  ``V = -(1/eta) log sum_j exp(-eta V_j) g_j`` and `(optimal-crt-exp)`
  ``u* = sum_j w_j u^(j)``, ``w = softmax_j(-eta V_j + log g_j)``, ``u*(T, .) = 0``.

Everything is evaluated in log space (log-sum-exp, log CDFs). All coefficients live in one
:class:`~.tables.HermiteTable`, so an evaluation at any t costs one table lookup, and
:meth:`BestResponse.control_table` evaluates many times at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.special import expit, logsumexp

from minlqg_env.dynamics import destination_distances
from minlqg_env.mfg.errors import AssumptionError
from minlqg_env.mfg.mean_path import MeanPath, as_mean_path
from minlqg_env.mfg.riccati import tracking_riccati
from minlqg_env.mfg.tables import HermiteTable, integral_to_horizon, with_knots
from minlqg_env.mfg.voronoi import QMC_POINTS, VoronoiCells
from minlqg_env.params import AgentType, MinLQGParams

__all__ = ["BestResponse", "best_response", "require_assumption1"]


def require_assumption1(agent_type: AgentType, type_index: int = 0) -> float:
    """``eta`` of Assumption 1 for this type, or an :class:`AssumptionError` saying why not."""
    eta = agent_type.assumption1_eta()
    if eta is None:
        brb = np.round(agent_type.BRinvBt, 6).tolist()
        ss = np.round(agent_type.sigma @ agent_type.sigma.T, 6).tolist()
        raise AssumptionError(
            f"type {type_index} breaks Assumption 1 (assumption_linear): B R^-1 B' = {brb} is not a positive "
            f"multiple eta * sigma sigma' of sigma sigma' = {ss}. The closed-form best response needs it; it "
            "holds when R = (1/eta) B'(sigma sigma')^-1 B for some eta > 0 (so B must have rank n), and always "
            "when n = m = 1."
        )
    return eta


_FLOAT_MAX = float(np.finfo(np.float64).max)


def _half_quadratic(v: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``1/2 v_i'W v_i`` for every row of ``v`` (N, n) without intermediate overflow: ``r (r q(v / r))``.

    ``r = max|v_i|``, so ``v / r`` has entries in [-1, 1].

    Inf only when the result itself overflows. (Rounds differently from the direct formula: used
    only where that overflowed.)
    """
    r = np.max(np.abs(v), axis=1)
    u = v / np.where(r > 0, r, 1.0)[:, None]
    return r * (r * (0.5 * np.einsum("ni,ij,nj->n", u, W, u)))


def _softmax(z: np.ndarray) -> np.ndarray:
    if z.shape[-1] == 2:
        w = np.empty_like(z)
        w[..., 0] = expit(z[..., 0] - z[..., 1])
        np.subtract(1.0, w[..., 0], out=w[..., 1])
        return w
    top = z[..., 0].copy()
    for j in range(1, z.shape[-1]):  # a loop over the few destinations beats a reduction over a short axis
        np.maximum(top, z[..., j], out=top)
    e = np.exp(z - top[..., None])  # the max-shift: no overflow, and the largest term is 1
    total = e[..., 0].copy()
    for j in range(1, z.shape[-1]):
        total += e[..., j]
    return e / total[..., None]


_BLOCK_LOG_RANGE = 300.0
"""Largest range of ``log Psi`` within one block of :func:`_tracking_offset` (``e^300`` ~ 1e130)."""


def _tracking_offset(grid: np.ndarray, ell: np.ndarray, Psi_hat: np.ndarray, Qx: np.ndarray) -> np.ndarray:
    """``b(t) = -int_t^T alpha(tau, t)' Q xbar(tau) dtau`` on ``grid``: the part of ``beta_j`` shared by all j.

    With ``Psi = e^ell Psi_hat`` and ``alpha(tau, t) = Psi(tau)^{-1} Psi(t)``, on a block ``[t_s, t_r]``
    of the grid where ``ell`` varies by at most ``_BLOCK_LOG_RANGE``,

    .. math:: b(t) = e^{\\ell(t) - \\ell(t_r)}\\hat\\Psi(t)'\\Big(\\hat\\Psi(t_r)^{-T} b(t_r)
              - \\int_t^{t_r} e^{\\ell(t_r) - \\ell(\\tau)}\\hat\\Psi(\\tau)^{-T} Q\\bar x(\\tau)\\,d\\tau\\Big),

    every exponential within ``e^{+-300}`` (cumulative Simpson inside the block). The blocks run back
    from ``t_r = T`` (``b(T) = 0``); when ``ell`` varies little (the usual case) there is one block and
    this is the quadrature ``-Psi(t)' int_t^T Psi^{-T} Q xbar`` -- without the inverse of a ``Psi`` that
    underflows.
    """
    K, n = Qx.shape
    forcing = Qx if n == 1 else np.einsum("kji,kj->ki", np.linalg.inv(Psi_hat), Qx)  # Psi_hat^{-T} Q xbar
    out = np.empty((K, n))
    top, b_top = K - 1, np.zeros(n)
    while True:
        rev = ell[top::-1]
        span = np.maximum.accumulate(rev) - np.minimum.accumulate(rev)
        first = top - max(int(np.searchsorted(span, _BLOCK_LOG_RANGE, side="right")) - 1, 1)
        first = max(first, 0)
        blk = slice(first, top + 1)
        rel = ell[blk] - ell[top]
        inner = integral_to_horizon(np.exp(-rel)[:, None] * forcing[blk], grid[blk])
        if n == 1:
            b = np.exp(rel)[:, None] * (b_top - inner)
        else:
            start = np.linalg.solve(Psi_hat[top].T, b_top)  # Psi_hat(t_r)^{-T} b(t_r)
            b = np.exp(rel)[:, None] * np.einsum("kji,kj->ki", Psi_hat[blk], start[None, :] - inner)
        out[blk] = b
        if first == 0:
            return out
        top, b_top = first, b[0]


class BestResponse:
    """The Min-LQG best response of agent type ``type_index`` to the path ``mean_path``.

    Use :func:`best_response` to build one. Methods take a time ``t`` in [0, T] (a scalar, or an
    array of one time per agent) and states ``x`` of shape (N, n) (or (N,) when n = 1).
    """

    def __init__(
        self,
        params: MinLQGParams,
        mean_path: object,
        type_index: int = 0,
        *,
        qmc_points: int = QMC_POINTS,
        seed: int = 0,
    ) -> None:
        if not (isinstance(type_index, (int, np.integer)) and 0 <= type_index < params.k):
            raise ValueError(f"type_index must be an integer in [0, k) = [0, {params.k}), got {type_index!r}")
        self.params = params
        self.type_index = int(type_index)
        self.agent_type = t = params.types[self.type_index]
        self.eta = require_assumption1(t, self.type_index)
        self.mean_path: MeanPath = as_mean_path(params, mean_path)
        self.horizon = T = params.horizon
        self.riccati = tracking_riccati(t, T)
        self.cells = VoronoiCells(params.destinations, t.M, qmc_points=qmc_points, seed=seed)
        n, l = params.n, params.l
        self.n, self.l, self.m = n, l, t.m
        self._gain = np.linalg.solve(t.R, t.B.T)  # R^{-1} B', (m, n)
        self._table = self._build_table()

    def _build_table(self) -> HermiteTable:
        t, n, l = self.agent_type, self.n, self.l
        grid = with_knots(self.riccati.grid, self.mean_path.knots)
        r = self.riccati.sample(grid)
        Pi, Psi, Sig, closed = r["Pi"], r["Psi"], r["Sigma"], r["closed"]
        S, Q, M, sig = t.BRinvBt, t.Q, t.M, t.sigma
        p = self.params.destinations
        xb = self.mean_path(grid)  # (K, n)
        Qx = xb @ Q.T
        # beta_j(t) = -Psi(t)' M p_j - int_t^T alpha(tau, t)' Q xbar            (pi-beta-delta)
        Mp = p @ M.T  # rows M p_j
        offset = _tracking_offset(grid, r["log_scale"], r["Psi_hat"], Qx)  # (K, n)
        beta = offset[:, None, :] - np.einsum("kji,lj->kli", Psi, Mp)  # (K, l, n)
        dbeta = -np.einsum("kli,kij->klj", beta, closed) + Qx[:, None, :]
        # h_j(t) = -int_t^T Psi S beta_j                                    (g1_g2 bis)
        dh = np.einsum("kab,bc,klc->kla", Psi, S, beta)
        h = -integral_to_horizon(dh, grid)
        # delta_j(t) = 1/2 p_j'M p_j - int_t^T ddelta                        (pi-beta-delta)
        trace = np.einsum("ab,kbc,ca->k", sig.T, Pi, sig)
        ddelta = (
            0.5 * np.einsum("kli,ij,klj->kl", beta, S, beta)
            - 0.5 * trace[:, None]
            - 0.5 * np.einsum("ki,ki->k", xb, Qx)[:, None]
        )
        delta = 0.5 * np.einsum("li,li->l", p, Mp)[None, :] - integral_to_horizon(ddelta, grid)
        K = grid.size
        values = np.concatenate([a.reshape(K, -1) for a in (Pi, Psi, Sig, beta, h, delta)], axis=1)
        derivs = np.concatenate(
            [a.reshape(K, -1) for a in (r["dPi"], r["dPsi"], r["dSigma"], dbeta, dh, ddelta)], axis=1
        )
        nn, ln = n * n, l * n
        self._slices = {
            "Pi": (slice(0, nn), (n, n)),
            "Psi": (slice(nn, 2 * nn), (n, n)),
            "Sigma": (slice(2 * nn, 3 * nn), (n, n)),
            "beta": (slice(3 * nn, 3 * nn + ln), (l, n)),
            "h": (slice(3 * nn + ln, 3 * nn + 2 * ln), (l, n)),
            "delta": (slice(3 * nn + 2 * ln, None), (l,)),
        }
        return HermiteTable(grid, values, derivs)

    # --------------------------------------------------------------- internals
    def coefficients(self, t: float | np.ndarray) -> dict[str, np.ndarray]:
        """``Pi, Psi, Sigma, beta (l, n), h (l, n), delta (l,)`` at the times t (leading axis len(t))."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        row = self._table(tt)
        out = {name: row[:, sl].reshape(tt.size, *shape) for name, (sl, shape) in self._slices.items()}
        sig = out["Sigma"]
        out["Sigma"] = np.where((tt >= self.horizon)[:, None, None], 0.0, 0.5 * (sig + np.swapaxes(sig, 1, 2)))
        return out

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

    def _evaluate(self, t: object, x: object, fn: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
        """Apply the batched ``fn(times (T_,), x (N, n)) -> (T_, N, ...)`` to a scalar t, or to each group
        of agents that share a time."""
        ta, xa = self._check(t, x)
        if ta.ndim == 0:
            return fn(ta[None], xa)[0]
        times, inverse = np.unique(ta, return_inverse=True)
        out = None
        for i, s in enumerate(times):
            sel = inverse == i
            part = fn(np.array([s]), xa[sel])[0]
            if out is None:
                out = np.empty((xa.shape[0],) + part.shape[1:])
            out[sel] = part
        return out

    def _single_costs(self, c: dict, x: np.ndarray, quadratic: bool = True) -> np.ndarray:
        """``V_j`` (T_, N, l) of `(aux_cost)`; without the ``1/2 x'Pi x`` term common to all j
        when ``quadratic`` is False (the weights do not depend on it)."""
        Pi, beta, delta = c["Pi"], c["beta"], c["delta"]
        if self.n == 1:
            x0 = x[:, 0]
            out = x0[None, :, None] * beta[:, None, :, 0] + delta[:, None, :]
            if quadratic:
                out += (0.5 * Pi[:, 0, 0, None] * (x0 * x0)[None, :])[:, :, None]
            return out
        out = np.einsum("ni,tli->tnl", x, beta) + delta[:, None, :]
        if quadratic:
            out += 0.5 * np.einsum("ni,tij,nj->tn", x, Pi, x)[:, :, None]
        return out

    def _log_g(self, c: dict, x: np.ndarray) -> np.ndarray:
        """``log g_j`` (T_, N, l) of `(g1_g2)`: ``x^(j)(T) ~ N(Psi x + h_j, Sigma_t)`` `(g1_g2 bis)`."""
        if self.n == 1:
            base = c["Psi"][:, None, 0, :] * x[None, :, :]
        else:
            base = np.einsum("ni,tji->tnj", x, c["Psi"])
        return self.cells.log_probabilities(base, c["h"], c["Sigma"])

    def _logits(self, times: np.ndarray, x: np.ndarray, quadratic: bool = True) -> tuple[np.ndarray, dict]:
        c = self.coefficients(times)
        return -self.eta * self._single_costs(c, x, quadratic) + self._log_g(c, x), c

    def _terminal_costs(self, x: np.ndarray) -> np.ndarray:
        return destination_distances(x, self.params.destinations, self.agent_type.M)

    def _at_horizon(self, times: np.ndarray) -> np.ndarray:
        return times >= self.horizon

    def _weights_batch(self, times: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, dict]:
        logits, c = self._logits(times, x, quadratic=False)
        w = _softmax(logits)
        end = self._at_horizon(times)
        if np.any(end):
            w[end] = np.eye(self.l)[self.cells.cell_of(x)][None]
        return w, c

    def _control_batch(self, times: np.ndarray, x: np.ndarray) -> np.ndarray:
        w, c = self._weights_batch(times, x)
        K = self._gain
        # sum_j w_j u^(j) = -R^{-1}B'(Pi x + sum_j w_j beta_j)                   (optimal-crt-exp)
        beta = c["beta"]
        if self.l == 2:  # w_1 beta_1 + (1 - w_1) beta_2
            wb = beta[:, None, 1, :] + w[..., 0, None] * (beta[:, 0, :] - beta[:, 1, :])[:, None, :]
        else:
            wb = np.einsum("tnl,tli->tni", w, beta)
        if self.n == 1 and self.m == 1:
            u = -K[0, 0] * (c["Pi"][:, 0, 0, None] * x[None, :, 0] + wb[..., 0])
            u = u[..., None]
        else:
            u = -np.einsum("mi,tni->tnm", K, np.einsum("tij,nj->tni", c["Pi"], x) + wb)
        u[self._at_horizon(times)] = 0.0  # (optimal_ctr): u*(T, .) = 0
        return u

    # ------------------------------------------------------------------ public
    def cost_to_go_single(self, t: object, x: object) -> np.ndarray:
        """``V_j(t, x)`` of `(aux_cost)` for every destination: (N, l)."""
        return self._evaluate(t, x, lambda s, z: self._single_costs(self.coefficients(s), z))

    def controls_single(self, t: object, x: object) -> np.ndarray:
        """``u^(j)(t, x) = -R^{-1}B'(Pi x + beta_j)`` of `(aux_ctr)` for every j: (N, l, m)."""

        def fn(s: np.ndarray, z: np.ndarray) -> np.ndarray:
            c = self.coefficients(s)
            K = self._gain
            return -(
                np.einsum("mi,tij,nj->tnm", K, c["Pi"], z)[:, :, None, :]
                + np.einsum("mi,tli->tlm", K, c["beta"])[:, None, :, :]
            )

        return self._evaluate(t, x, fn)

    def choice_probabilities(self, t: object, x: object) -> np.ndarray:
        """``g_j(t, x)`` of `(g1_g2)`: the probability that ``u^(j)`` from (t, x) ends in ``W_j``; (N, l)."""
        return np.exp(self.log_choice_probabilities(t, x))

    def log_choice_probabilities(self, t: object, x: object) -> np.ndarray:
        """``log g_j(t, x)``, (N, l), accurate where ``g_j`` underflows."""
        return self._evaluate(t, x, lambda s, z: self._log_g(self.coefficients(s), z))

    def weights(self, t: object, x: object) -> np.ndarray:
        """The Gibbs weights ``w_j = softmax_j(-eta V_j + log g_j)`` of `(optimal-crt-exp)`; (N, l).

        At t = T: the indicator of the Voronoi cell of x.
        """
        return self._evaluate(t, x, lambda s, z: self._weights_batch(s, z)[0])

    def value(self, t: object, x: object) -> np.ndarray:
        """The optimal cost-to-go ``V(t, x) = -(1/eta) log sum_j exp(-eta V_j) g_j`` of `(sol_hjb)`; (N,).

        At t = T: ``min_j 1/2 (x - p_j)'M(x - p_j)``.

        Raises
        ------
        OverflowError
            When ``V(t, x)`` itself exceeds the largest float64 (it grows like ``1/2 x'Pi(t)x``;
            the message names the state, the time and the largest representable ``|x|``). A state
            where only an intermediate of the formula overflows is evaluated again in a rescaled
            form (:meth:`_rescued_values`), so every finite value is returned; ordinary states
            take the formula above unchanged.
        """

        def fn(s: np.ndarray, z: np.ndarray) -> np.ndarray:
            with np.errstate(over="ignore", invalid="ignore"):  # huge states are handled below
                if s[0] >= self.horizon:
                    out = self._terminal_costs(z).min(axis=1)[None]
                else:
                    out = -logsumexp(self._logits(s, z)[0], axis=-1) / self.eta
                bad = ~np.isfinite(out[0])
                if np.any(bad):
                    out[0, bad] = self._rescued_values(s, z[bad])
            if not np.all(np.isfinite(out)):
                raise OverflowError(self._overflow_message(float(s[0]), z[~np.isfinite(out[0])]))
            return out

        return self._evaluate(t, x, fn)

    def _rescued_values(self, s: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``V(s, z)`` without intermediate overflow: quadratic forms as ``r (r (1/2 u'W u))``, ``u = z / r``,
        and ``V = c_min - (1/eta) log sum_j exp(-eta (c_j - c_min))`` with ``c_j = V_j - (1/eta) log g_j``
        (the same value as :meth:`value`'s formula, in another order). Inf where ``V`` itself overflows."""
        p, M = self.params.destinations, self.agent_type.M
        if s[0] >= self.horizon:
            return np.min(np.stack([_half_quadratic(z - p[j], M) for j in range(self.l)], axis=1), axis=1)
        c = self.coefficients(s)
        costs = self._single_costs(c, z, quadratic=False)[0] + _half_quadratic(z, c["Pi"][0])[:, None]  # (N, l)
        total = costs - self._log_g(c, z)[0] / self.eta
        low = total.min(axis=1)
        spread = np.where(np.isfinite(low)[:, None], total - low[:, None], 0.0)
        return low - logsumexp(-self.eta * spread, axis=1) / self.eta

    def _overflow_message(self, s: float, z: np.ndarray) -> str:
        Pi = self.agent_type.M if s >= self.horizon else self.coefficients(s)["Pi"][0]
        top = float(np.max(np.linalg.eigvalsh(0.5 * (Pi + Pi.T))))
        limit = math.sqrt(2.0 / top) * math.sqrt(_FLOAT_MAX) if top > 0 else math.inf
        x0 = z[0].tolist() if self.n > 1 else float(z[0, 0])
        return (
            f"BestResponse.value: V(t, x) exceeds the largest float64 ({_FLOAT_MAX:.3g}) at t = {s:g} for "
            f"{len(z)} state(s), e.g. x = {x0!r}: the value grows like 1/2 x'Pi(t)x (largest eigenvalue of "
            f"Pi(t) = {top:.4g}), so it is representable only for |x| up to about {limit:.3g}"
        )

    def control(self, t: object, x: object) -> np.ndarray:
        """The optimal control ``u*(t, x) = sum_j w_j u^(j)(t, x)`` of `(optimal-crt-exp)`; (N, m).

        ``u*(T, x) = 0`` `(optimal_ctr)`.
        """
        return self._evaluate(t, x, self._control_batch)

    def control_table(self, times: object, x: object) -> np.ndarray:
        """``u*(t, x)`` for every pair of ``times`` (T_,) and states ``x`` (N, n): (T_, N, m)."""
        ta = np.atleast_1d(np.asarray(times, dtype=float))
        _, xa = self._check(0.0, x)
        T = self.horizon
        if ta.ndim != 1 or not np.all(np.isfinite(ta)) or np.any(ta < -1e-9 * T) or np.any(ta > T * (1 + 1e-9)):
            raise ValueError(f"times must be a 1-D array in [0, T] = [0, {T:g}]")
        return self._control_batch(np.clip(ta, 0.0, T), xa)


def best_response(
    params: MinLQGParams, mean_path: object, type_index: int = 0, *, qmc_points: int = QMC_POINTS, seed: int = 0
) -> BestResponse:
    """The exact Min-LQG best response of type ``type_index`` to a posited mean path.

    Parameters
    ----------
    params : MinLQGParams
    mean_path : MeanPath, callable ``t -> (n,)``, ``(times, values)`` or (K + 1, n) samples on
        ``linspace(0, T, K + 1)`` (see :func:`~minlqg_env.mfg.mean_path.as_mean_path`).
    type_index : int
    qmc_points, seed : the quasi-Monte-Carlo rule of the choice probabilities when l >= 4 and n >= 2
        (scrambled Sobol points, default 256; the same seed gives the same numbers; see
        :mod:`.voronoi`). Unused otherwise: there the probabilities are exact.

    Raises
    ------
    AssumptionError
        If the type breaks Assumption 1 (``B R^{-1}B' = eta sigma sigma'``).
    """
    return BestResponse(params, mean_path, type_index, qmc_points=qmc_points, seed=seed)
