"""Gaussian probabilities of the M-norm Voronoi cells of the destinations.

The choice probability `(g1_g2)` is ``g_j(t, x) = P(Y_j in W_j)`` for a Gaussian
``Y_j ~ N(mu_j(t, x), Sigma_t)`` (`(g1_g2 bis)`), where

.. math::

    \\mathcal W_j = \\{y : \\|y - p_j\\|_M \\le \\|y - p_k\\|_M \\ \\forall k\\}
                 = \\{y : (p_k - p_j)' M y \\le \\tfrac12 (p_k'Mp_k - p_j'Mp_j)\\ \\forall k \\ne j\\},

an intersection of l - 1 half-spaces. So ``g_j`` is an (l-1)-variate normal orthant probability:

* l = 1: 1;  l = 2: one normal CDF;  n = 1 (any l): an interval probability -- all exact;
* l = 3, n >= 2: the bivariate normal CDF, exact through Owen's T function
  (``scipy.special.owens_t``), with a log-space Gauss-Legendre quadrature of
  ``P(Z_1 <= h) E[Phi((k - rho Z_1)/sqrt(1 - rho^2)) | Z_1 <= h]`` in the far tail, where the
  Owen's-T difference would cancel;
* l >= 4, n >= 2: randomised quasi-Monte-Carlo, ``qmc_points`` scrambled Sobol points
  (seeded by ``seed``) mapped to ``N(mu, Sigma)``; the fraction that lands in the cell. Its error
  is about ``1/qmc_points``; probabilities below ``1/(2 qmc_points)`` are floored there (so the
  log-weights stay finite).

Everything is returned as a **log** probability, computed with ``log_ndtr``-style log CDFs, because
the weights of `(optimal-crt-exp)` combine them with ``-eta V_j`` (hundreds) in log space.
"""

from __future__ import annotations

import numpy as np
from scipy.special import log_ndtr, logsumexp, ndtri, ndtri_exp, owens_t
from scipy.stats import qmc

from minlqg_env.dynamics import psd_factor

__all__ = ["VoronoiCells", "log_diff_ndtr", "log_bivariate_ndtr"]

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(48)
_GL_V = 0.5 * (_GL_NODES + 1.0)  # nodes on (0, 1)
_GL_LOGW = np.log(0.5 * _GL_WEIGHTS)


def log_diff_ndtr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``log(Phi(b) - Phi(a))`` for ``a <= b``, accurate in both tails."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    flip = a > 0  # use the lower tail: Phi(b) - Phi(a) = Phi(-a) - Phi(-b)
    lo = np.where(flip, -b, a)
    hi = np.where(flip, -a, b)
    lhi = log_ndtr(hi)
    llo = log_ndtr(lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = lhi + np.log(-np.expm1(llo - lhi))
    return np.where(lo >= hi, -np.inf, out)


def log_bivariate_ndtr(h: np.ndarray, k: np.ndarray, rho: float) -> np.ndarray:
    """``log P(Z_1 <= h, Z_2 <= k)`` for standard normals with correlation ``rho``.

    Owen's formula ``Phi_2 = 1/2 Phi(h) + 1/2 Phi(k) - T(h, a_h) - T(k, a_k) - beta`` where the
    result is not tiny; a 48-node log-space quadrature of the conditional form where it is.
    """
    h, k = np.broadcast_arrays(np.asarray(h, dtype=float), np.asarray(k, dtype=float))
    if rho >= 1.0 - 1e-12:
        return log_ndtr(np.minimum(h, k))
    if rho <= -1.0 + 1e-12:  # Z_2 = -Z_1: P(-k <= Z_1 <= h)
        return log_diff_ndtr(-k, h)
    s = np.sqrt(1.0 - rho * rho)
    hh = np.where(h == 0.0, 1e-300, h)
    kk = np.where(k == 0.0, 1e-300, k)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ah = (k - rho * h) / (hh * s)
        ak = (h - rho * k) / (kk * s)
        beta = np.where((h * k > 0) | ((h * k == 0) & (h + k >= 0)), 0.0, 0.5)
        p = 0.5 * np.exp(log_ndtr(h)) + 0.5 * np.exp(log_ndtr(k)) - owens_t(h, ah) - owens_t(k, ak) - beta
    out = np.empty(h.shape)
    good = p > 1e-7
    out[good] = np.log(p[good])
    bad = ~good
    if np.any(bad):
        # condition on the more restrictive coordinate: h <= k after a swap
        hb, kb = h[bad], k[bad]
        swap = hb > kb
        h1 = np.where(swap, kb, hb)
        k1 = np.where(swap, hb, kb)
        lph = log_ndtr(h1)
        # z_i = Phi^{-1}(v_i Phi(h1)): Gauss-Legendre nodes of Z_1 given Z_1 <= h1
        z = ndtri_exp(np.log(_GL_V)[None, :] + lph[:, None])
        inner = log_ndtr((k1[:, None] - rho * z) / s)
        out[bad] = lph + logsumexp(inner + _GL_LOGW[None, :], axis=1)
    return out


class VoronoiCells:
    """The M-norm Voronoi cells of ``destinations`` (l, n) and their Gaussian probabilities.

    Parameters
    ----------
    destinations : (l, n) array of distinct points
    M : (n, n) symmetric positive definite
    qmc_points : int
        Sobol points for the l >= 4, n >= 2 case (a power of two).
    seed : int
        Seed of the scrambled Sobol sequence (the same seed gives the same numbers).
    """

    def __init__(self, destinations: np.ndarray, M: np.ndarray, qmc_points: int = 4096, seed: int = 0) -> None:
        self.destinations = np.asarray(destinations, dtype=float)
        self.M = np.asarray(M, dtype=float)
        l, n = self.destinations.shape
        self.l, self.n = l, n
        p, Mm = self.destinations, self.M
        sq = np.einsum("ij,jk,ik->i", p, Mm, p)
        # half-space normals and offsets of every cell: normals[j] (l-1, n), offsets[j] (l-1,)
        self.normals = []
        self.offsets = []
        for j in range(l):
            others = [k for k in range(l) if k != j]
            self.normals.append(np.array([Mm @ (p[k] - p[j]) for k in others]).reshape(len(others), n))
            self.offsets.append(np.array([0.5 * (sq[k] - sq[j]) for k in others]))
        if n == 1:
            order = np.argsort(p[:, 0])
            srt = p[order, 0]
            mids = 0.5 * (srt[1:] + srt[:-1])
            lo = np.concatenate([[-np.inf], mids])
            hi = np.concatenate([mids, [np.inf]])
            self.lower = np.empty(l)
            self.upper = np.empty(l)
            self.lower[order] = lo
            self.upper[order] = hi
        if l >= 4 and n >= 2:
            if qmc_points < 2 or qmc_points & (qmc_points - 1):
                raise ValueError(f"qmc_points must be a power of two >= 2, got {qmc_points}")
            u = qmc.Sobol(d=n, scramble=True, seed=seed).random(qmc_points)
            self._qmc_normals = ndtri(u)  # (P, n)
        self.qmc_points = qmc_points

    @property
    def method(self) -> str:
        """How the cell probabilities are computed: 'trivial', 'interval', 'normal-cdf', 'owens-t' or 'qmc'."""
        if self.l == 1:
            return "trivial"
        if self.n == 1:
            return "interval"
        if self.l == 2:
            return "normal-cdf"
        if self.l == 3:
            return "owens-t"
        return "qmc"

    def cell_of(self, x: np.ndarray) -> np.ndarray:
        """Index of the cell holding each row of ``x`` (N, n); ties go to the lowest index."""
        d = x[:, None, :] - self.destinations[None, :, :]
        return np.argmin(np.einsum("ijk,kl,ijl->ij", d, self.M, d), axis=1)

    def log_probabilities(self, base: np.ndarray, shifts: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """``log P(Y_j in W_j)`` for ``Y_j ~ N(base[t, i] + shifts[t, j], cov[t])``.

        ``base`` (T_, N, n), ``shifts`` (T_, l, n) and ``cov`` (T_, n, n) -- one covariance per time,
        shared by the agents and cells: it is ``Sigma_t`` -> (T_, N, l). A zero ``cov`` (t = T)
        gives the indicator of the mean being in ``W_j`` (log 0 = -inf outside).
        """
        nt, N = base.shape[0], base.shape[1]
        if self.l == 1:
            return np.zeros((nt, N, 1))
        if self.l == 2:
            out = np.empty((nt, N, 2))
            for j in range(2):
                G, b = self.normals[j][0], self.offsets[j][0]
                sd = np.sqrt(np.clip(np.einsum("i,tij,j->t", G, cov, G), 0.0, None))  # (T_,)
                slack = b - shifts[:, j, :] @ G  # (T_,)
                z = base @ G if self.n > 1 else base[..., 0] * G[0]  # (T_, N)
                if np.all(sd > 0):
                    out[:, :, j] = log_ndtr((slack[:, None] - z) / sd[:, None])
                else:
                    with np.errstate(divide="ignore", invalid="ignore"):
                        hh = (slack[:, None] - z) / sd[:, None]
                    hh = np.where(sd[:, None] > 0, hh, np.where(z <= slack[:, None], np.inf, -np.inf))
                    out[:, :, j] = log_ndtr(hh)
            return out
        if self.n == 1:
            mu = base[:, :, None, 0] + shifts[:, None, :, 0]  # (T_, N, l)
            s = np.sqrt(np.clip(cov[:, 0, 0], 0.0, None))[:, None, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                out = log_diff_ndtr((self.lower - mu) / s, (self.upper - mu) / s)
            if np.all(s > 0):
                return out
            inside = np.where((mu >= self.lower) & (mu <= self.upper), 0.0, -np.inf)
            return np.where(s > 0, out, inside)
        out = np.empty((nt, N, self.l))
        for i in range(nt):
            out[i] = self._log_probabilities_one(base[i][:, None, :] + shifts[i][None, :, :], cov[i])
        return out

    def _log_probabilities_one(self, means: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """n >= 2, l >= 3 at one time: means (N, l, n), cov (n, n) -> (N, l)."""
        if self.method == "qmc":
            return self._log_probabilities_qmc(means, cov)
        N = means.shape[0]
        out = np.empty((N, self.l))
        for j in range(self.l):
            G, b = self.normals[j], self.offsets[j]
            z_mean = means[:, j, :] @ G.T  # (N, 2)
            z_cov = G @ cov @ G.T
            sd = np.sqrt(np.clip(np.diag(z_cov), 0.0, None))
            if np.any(sd == 0.0):
                out[:, j] = np.where(np.all(z_mean <= b, axis=1), 0.0, -np.inf)
                continue
            h = (b - z_mean) / sd
            rho = float(np.clip(z_cov[0, 1] / (sd[0] * sd[1]), -1.0, 1.0))
            out[:, j] = log_bivariate_ndtr(h[:, 0], h[:, 1], rho)
        return out

    def _log_probabilities_qmc(self, means: np.ndarray, cov: np.ndarray) -> np.ndarray:
        L = psd_factor(cov)
        offsets = self._qmc_normals @ L.T  # (P, n)
        N = means.shape[0]
        out = np.empty((N, self.l))
        floor = 0.5 / self.qmc_points
        chunk = max(1, 2**20 // (self.qmc_points * self.n))
        for j in range(self.l):
            G, b = self.normals[j], self.offsets[j]
            shifted = offsets @ G.T  # (P, l-1)
            for start in range(0, N, chunk):
                zm = means[start : start + chunk, j, :] @ G.T  # (c, l-1)
                inside = np.all(zm[:, None, :] + shifted[None, :, :] <= b, axis=2)
                out[start : start + chunk, j] = np.log(np.maximum(inside.mean(axis=1), floor))
        return out
