"""``F`` without simulation: the Gibbs weights at t = 0 averaged over the initial law (any n).

Under Assumption 1 (``S = B R^{-1} B' = eta sigma sigma'``) the Gibbs weight of `(optimal-crt-exp)`,

.. math:: w_j(t, x) = \\frac{e^{-\\eta V_j(t, x)} g_j(t, x)}{\\sum_k e^{-\\eta V_k(t, x)} g_k(t, x)},

is the probability that the optimally controlled state ends in ``W_j``:
``w_j(t, x) = P(x_*(T) in W_j | x_*(t) = x)``. With ``phi = e^{-eta V} = sum_j phi_j``,
``phi_j = e^{-eta V_j} g_j`` `(sol_hjb)`, each ``phi_j`` solves the linear (Hopf-Cole) equation
``(d_t + L - c) phi_j = 0``, ``L`` the generator of the uncontrolled ``dx = A x dt + sigma dw``,
``c = eta ||x - xbar||^2_Q``, ``phi_j(T) = e^{-eta ||x - p_j||^2_M} 1_{W_j}``; and the optimal drift
``A x - S V_x = A x + sigma sigma' grad log phi`` (this is where Assumption 1 enters) is Doob's
h-transform of ``L - c`` by ``phi``. Then ``(d_t + L^phi) f = phi^{-1} (d_t + L - c)(phi f)``, so
``f = phi_j / phi`` solves the backward equation of the controlled state with ``f(T) = 1_{W_j}``:
``f = w_j``. Averaging over ``x(0) ~ N(m_0, Sigma_0)`` gives `(finit_ope)`:

.. math:: F(\\Lambda)_{sj} = E\\big[w^{s,\\Lambda}_j(0, x_0)\\big],\\qquad x_0 \\sim N(m_0, \\Sigma_0),

a quadrature over the initial law -- no time steps, no sampling noise (docs/model.md, "3. The best
response" and "4. The mean-field equilibrium"). The rules:

* n = 1: adaptive Gauss-Kronrod (7-15) in ``u = Phi((x_0 - m_0)/s_0)`` on (0, 1), panels bisected until
  each error estimate is below ``GIBBS_TOL`` times its width (weights that are nearly a step in
  ``x_0``, e.g. a tiny noise, are resolved where they jump);
* n = 2, 3: tensor Gauss-Hermite, 16 nodes per axis, doubled until two rules agree to ``GIBBS_TOL``
  (at most ``MAX_NODES[n]`` per axis; beyond, the last difference is the reported error);
* n >= 4: ``GIBBS_QMC_POINTS`` scrambled Sobol points (seeded) mapped to the initial law -- a
  randomised QMC estimate whose error is of order 1e-4 for smooth weights.

For l >= 4 and n >= 2 the ``g_j`` inside ``w_j`` are themselves the seeded QMC estimates of
:mod:`.voronoi`, and their error passes to ``F``. Measured on a game where every cell probability is
uncertain (n = 3, l = 5, sigma = 2, M = 0.5; 3 seeds against the mean of 3 seeds at 16 384 points): max
error of ``F`` 1.0e-4 with 256 Sobol points, 2.6e-5 with 1024, 9e-6 with 4096, at 0.6 s, 2.5 s and 8.6 s
per row. This method builds its best responses with ``GIBBS_G_POINTS = 1024``; where agents are far
from the faces (M = 20) the QMC rule is rarely used and the error is below 1e-15.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from minlqg_env.dynamics import psd_factor
from minlqg_env.mfg.best_response import BestResponse

__all__ = ["gibbs_row", "GIBBS_TOL", "GIBBS_QMC_POINTS", "GIBBS_G_POINTS", "MAX_NODES"]

GIBBS_TOL = 1e-10
"""Target error of the quadrature of each entry of F (n <= 3)."""
GIBBS_QMC_POINTS = 2**14
"""Sobol points over the initial law for n >= 4."""
GIBBS_G_POINTS = 2**10
"""Sobol points of the l >= 4, n >= 2 cell probabilities in the best responses of this method."""
QMC_G_TOL = 1e-5
"""The quadrature tolerance when the ``g_j`` are QMC estimates (l >= 4, n >= 2), whose own error is larger."""
MAX_NODES = {2: 256, 3: 64}
"""Largest Gauss-Hermite rule per axis (n = 2: 65 536 points; n = 3: 262 144)."""
_MAX_PANELS = 4096

_XK = np.array([0.991455371120813, 0.949107912342759, 0.864864423359769, 0.741531185599394,
                0.586087235467691, 0.405845151377397, 0.207784955007898, 0.0])  # fmt: skip
_WK = np.array([0.022935322010529, 0.063092092629979, 0.104790010322250, 0.140653259715525,
                0.169004726639267, 0.190350578064785, 0.204432940075298, 0.209482141084728])  # fmt: skip
_WG = np.array([0.129484966168870, 0.279705391489277, 0.381830050505119, 0.417959183673469])
_NODES = np.concatenate([-_XK[:-1], _XK[::-1]])  # the 15 Kronrod nodes on [-1, 1]
_W15 = np.concatenate([_WK[:-1], _WK[::-1]])
_W7 = np.zeros(15)
_W7[1::2] = np.concatenate([_WG[:-1], _WG[::-1]])  # the 7 Gauss nodes are the odd Kronrod ones


def _weights(br: BestResponse, x0: np.ndarray) -> np.ndarray:
    """``w_j(0, x0)`` for the rows of x0 (N, n) -> (N, l)."""
    return br.weights(0.0, x0)


def _row_1d(br: BestResponse, tol: float) -> tuple[np.ndarray, float]:
    """n = 1: adaptive Gauss-Kronrod in ``u = Phi(z)``, ``x0 = m0 + s0 z``."""
    p = br.params
    m0, s0 = float(p.initial_mean[0]), float(np.sqrt(p.initial_cov[0, 0]))
    if s0 == 0.0:
        return _weights(br, np.array([[m0]]))[0], 0.0
    lo = np.linspace(0.0, 1.0, 17)[:-1]
    width = np.full(lo.size, 1.0 / 16)
    total, err = np.zeros(br.l), 0.0
    while lo.size:
        u = lo[:, None] + 0.5 * width[:, None] * (_NODES[None, :] + 1.0)  # (P, 15)
        w = _weights(br, (m0 + s0 * ndtri(u)).reshape(-1, 1)).reshape(lo.size, 15, br.l)
        k15 = 0.5 * width[:, None] * np.einsum("q,pqj->pj", _W15, w)
        g7 = 0.5 * width[:, None] * np.einsum("q,pqj->pj", _W7, w)
        e = np.abs(k15 - g7).max(axis=1)
        done = (e <= tol * width) | (width < 1e-12) | (lo.size * 2 > _MAX_PANELS)
        total += k15[done].sum(axis=0)
        err += float(e[done].sum())
        lo, width = lo[~done], width[~done]
        lo, width = np.concatenate([lo, lo + 0.5 * width]), np.concatenate([0.5 * width, 0.5 * width])
    return total, err


def _tensor_hermite(br: BestResponse, nodes: int) -> np.ndarray:
    p = br.params
    z, wq = np.polynomial.hermite_e.hermegauss(nodes)
    wq = wq / wq.sum()
    n = p.n
    grid = np.stack([g.ravel() for g in np.meshgrid(*([z] * n), indexing="ij")], axis=1)
    weight = np.prod(np.stack(np.meshgrid(*([wq] * n), indexing="ij")), axis=0).ravel()
    x0 = p.initial_mean + grid @ psd_factor(p.initial_cov).T
    return weight @ _weights(br, x0)


def _row_hermite(br: BestResponse, tol: float) -> tuple[np.ndarray, float]:
    """n = 2, 3: tensor Gauss-Hermite, doubled until two rules agree to ``tol``."""
    nodes = 16
    prev = _tensor_hermite(br, nodes)
    while True:
        nodes *= 2
        cur = _tensor_hermite(br, nodes)
        err = float(np.abs(cur - prev).max())
        if err <= tol or 2 * nodes > MAX_NODES[br.n]:
            return cur, err
        prev = cur


def _row_qmc(br: BestResponse, seed: int) -> tuple[np.ndarray, float]:
    """n >= 4: scrambled Sobol points over the initial law (error not estimated: reported as nan)."""
    p = br.params
    u = qmc.Sobol(d=p.n, scramble=True, seed=seed).random(GIBBS_QMC_POINTS)
    x0 = p.initial_mean + ndtri(u) @ psd_factor(p.initial_cov).T
    return _weights(br, x0).mean(axis=0), float("nan")


def gibbs_row(br: BestResponse, seed: int = 0, tol: float = GIBBS_TOL) -> tuple[np.ndarray, float]:
    """``F(Lambda)_s = E[w(0, x0)]`` for the type of ``br`` (l,), and the estimated quadrature error.

    ``br`` is the best response of the type to ``xbar^Lambda``; ``seed`` seeds the Sobol points of
    n >= 4 (unused otherwise). See the module docstring for the rules.
    """
    if br.n == 1:
        return _row_1d(br, tol)
    if br.n <= 3:  # with QMC cell probabilities (error ~1e-4) a finer quadrature than 1e-5 buys nothing
        return _row_hermite(br, max(tol, QMC_G_TOL) if br.cells.method == "qmc" else tol)
    return _row_qmc(br, seed)
