"""Gaussian probabilities of the M-norm Voronoi cells of the destinations.

The choice probability `(g1_g2)` is ``g_j(t, x) = P(Y_j in W_j)`` for a Gaussian
``Y_j ~ N(mu_j(t, x), Sigma_t)`` (`(g1_g2 bis)`), where

.. math::

    \\mathcal W_j = \\{y : \\|y - p_j\\|_M \\le \\|y - p_k\\|_M \\ \\forall k\\}
                 = \\{y : (p_k - p_j)' M y \\le \\tfrac12 (p_k'Mp_k - p_j'Mp_j)\\ \\forall k \\ne j\\},

an intersection of l - 1 half-spaces. So ``g_j`` is an (l-1)-variate normal orthant probability:

* l = 1: 1;  l = 2: one normal CDF;  n = 1 (any l): an interval probability -- all exact;
* l = 3, n >= 2: the bivariate normal CDF (or one normal CDF where a half-space is dropped, see
  below), exact through Owen's T function
  (``scipy.special.owens_t``), with a log-space Gauss-Legendre quadrature of
  ``P(Z_1 <= h) E[Phi((k - rho Z_1)/sqrt(1 - rho^2)) | Z_1 <= h]`` in the far tail, where the
  Owen's-T difference would cancel;
* l >= 4, n >= 2: in standard coordinates ``Y = mu + L z`` (``L L' = Sigma``) the cell is
  ``{z : c_k' z <= a_k, k != j}`` with unit normals ``c_k`` and standardised slacks ``a_k``.
  Half-spaces with ``a_k > 8.5`` (violated with probability < 1e-17) are dropped; with at most two
  left the probability is exact (``log_ndtr``, or the bivariate CDF above). With three or more,
  conditional randomised quasi-Monte-Carlo: along a direction ``v`` (fixed per cell and time) the
  constraints cut an interval ``[lo(w), hi(w)]`` of ``s`` in ``z = s v + U w``, integrated exactly,
  ``E_w[Phi(hi(w)) - Phi(lo(w))]``, and the remaining ``n - 1`` coordinates ``w`` are averaged over
  ``qmc_points`` scrambled Sobol points (seeded by ``seed``). The integrand is continuous in ``w``,
  so 256 points give a smaller error (measured for n = 3, l = 5: at most 2e-3, rms 5e-4) than the plain
  fraction of 4096 points in the cell. The integrand is evaluated in single precision with a
  fast normal CDF (:func:`_fast_ndtr`; rounding about 1e-6, far below the QMC error), and again in
  double precision for an estimate below 1e-30, where single precision's range ends. An
  estimate that underflows is replaced by the smaller of the smallest double and the one-face
  bound ``Phi(min_k a_k)`` (so the log-weights stay finite).

Everything is returned as a **log** probability, computed with ``log_ndtr``-style log CDFs, because
the weights of `(optimal-crt-exp)` combine them with ``-eta V_j`` (hundreds) in log space.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy.special import log_ndtr, logsumexp, ndtri, ndtri_exp, owens_t
from scipy.stats import qmc

from minlqg_env.dynamics import destination_distances, psd_factor

__all__ = ["VoronoiCells", "log_diff_ndtr", "log_bivariate_ndtr", "QMC_POINTS"]

QMC_POINTS = 256
"""Default number of scrambled Sobol points of the l >= 4, n >= 2 cell probabilities."""
_DROP = 8.5  # standardised slack above which a half-space is dropped: Phi(-8.5) < 1e-17
_CHUNK = 2**15  # (agents x points) per block of the QMC loop: stays in cache

# log(erfcx(z) / t), t = 1 / (1 + z / 2), as a degree-7 polynomial in t (a Chebyshev least-squares fit on
# (0, 1], highest degree first): _fast_ndtr's Phi to a relative error 2.8e-6 (absolute 3.2e-7).
_PHI_POLY = (
    -0.166121611344,
    0.668513244882,
    -0.872901215944,
    0.248288354893,
    0.004036666407,
    0.384089640546,
    0.999604598027,
    -1.26550929772,
)

_INV_SQRT2 = 0.7071067811865476  # 1 / sqrt(2)
_LOG_HALF = -0.6931471805599453
_SINGLE_CLIP = 12.5  # float32 _fast_ndtr clips h here: Phi(-12.5) = 3.7e-36, below _SINGLE_FLOOR's reach
_SINGLE_FLOOR = 1e-30  # QMC estimates below this are redone in double precision (float32 ends near 1e-38)

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(48)
_GL_V = 0.5 * (_GL_NODES + 1.0)  # nodes on (0, 1)
_GL_LOGW = np.log(0.5 * _GL_WEIGHTS)


def _fast_ndtr(h: np.ndarray) -> np.ndarray:
    """``Phi(h)``, the standard normal CDF, from vectorised arithmetic and one ``exp`` (a new array).

    ``q = Phi(-|h|) = (t / 2) exp(P(t) - z^2)`` with ``z = |h| / sqrt(2)``, ``t = 1 / (1 + z / 2)``
    and ``P(t) ~ log(erfcx(z) / t)`` the polynomial ``_PHI_POLY`` (the form of the classical
    Chebyshev ``erfc`` fit, of lower degree); ``Phi(h) = q`` for ``h <= 0`` and ``1 - q`` above.
    Relative error at most 2.8e-6 down to the underflow at ``h ~ -37.5`` (absolute 3.2e-7), checked
    against ``scipy.special.ndtr`` in the tests: far below the QMC error of the cell probabilities
    that use it, at a fraction of ``ndtr``'s cost. In single precision ``h`` is clipped to +-12.5
    (so ``Phi(h) >= 3.7e-36``: the exponential never goes subnormal, which is slow), and the
    rounding of ``h^2 / 2`` in float32 adds up to 3e-5 relative in the tail.
    """
    z = np.multiply(h, _INV_SQRT2)  # float32 stays float32: the constants are Python floats
    if z.dtype == np.float32:  # beyond +-12.5 the exponential would be subnormal (slow): q < 4e-36 there
        np.clip(z, -_SINGLE_CLIP * _INV_SQRT2, _SINGLE_CLIP * _INV_SQRT2, out=z)
    t = np.abs(z)
    t += 2.0
    np.divide(2.0, t, out=t)  # 1 / (1 + |z| / 2)
    acc = t * _PHI_POLY[0]
    acc += _PHI_POLY[1]
    for c in _PHI_POLY[2:-1]:
        acc *= t
        acc += c
    acc *= t
    acc += _PHI_POLY[-1] + _LOG_HALF  # the factor 1/2 inside the exponential
    acc -= np.square(z)
    np.exp(acc, out=acc)
    acc *= t  # q = Phi(-|h|)
    # Phi(h) = max(q, min(1 - q, c z)) with c = 1e30: q for h < 0 (c z < 0 < q: the lower tail keeps
    # its relative accuracy), 1 - q for h > 0 (c z > erf(z) = 1 - 2q for any z > 0 the arithmetic
    # resolves; q ~ 1/2 below that), 1/2 at 0 -- three same-type passes, far cheaper here than a
    # sign, a masked assignment or a product with a boolean array
    np.subtract(1.0, acc, out=t)
    z *= 1e30
    np.minimum(t, z, out=t)
    np.maximum(acc, t, out=acc)
    return acc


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
        Sobol points (in n - 1 dimensions) for the l >= 4, n >= 2 case (a power of two).
    seed : int
        Seed of the scrambled Sobol sequence (the same seed gives the same numbers).
    """

    def __init__(self, destinations: np.ndarray, M: np.ndarray, qmc_points: int = QMC_POINTS, seed: int = 0) -> None:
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
            u = qmc.Sobol(d=n - 1, scramble=True, seed=seed).random(qmc_points)
            self._qmc_normals = ndtri(u)  # (P, n - 1): the coordinates w orthogonal to the line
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
        return np.argmin(destination_distances(x, self.destinations, self.M), axis=1)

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
            out[i] = self._log_probabilities_cells(base[i][:, None, :] + shifts[i][None, :, :], cov[i])
        return out

    def _log_probabilities_cells(self, means: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """n >= 2, l >= 3 at one time, means (N, l, n), cov (n, n) -> (N, l): ``log P(C_k z <= a_k, k != j)``
        per cell (exact with at most two active half-spaces, so always for l = 3; see the module docstring)."""
        L = psd_factor(cov)
        out = np.empty((means.shape[0], self.l))
        for j in range(self.l):
            out[:, j] = self._log_polyhedron(*self._standard_faces(j, means, L))
        return out

    def _standard_faces(self, j: int, means: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell j's half-spaces in standard coordinates ``Y = mu + L z``: slacks ``a`` (l-1, N) and unit normals."""
        G = self.normals[j]
        C = G @ L  # G_k Y = G_k mu + C_k z
        sd = np.linalg.norm(C, axis=1)
        slack = self.offsets[j][:, None] - G @ means[:, j, :].T  # (l-1, N): rows are contiguous
        if np.all(sd > 0):
            return slack / sd[:, None], C / sd[:, None]
        # Sigma = 0 (t = T): a face holds or fails for sure
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(sd[:, None] > 0, slack / sd[:, None], np.where(slack >= 0, np.inf, -np.inf))
            unit = np.where(sd[:, None] > 0, C / sd[:, None], 0.0)
        return a, unit

    def _log_polyhedron(self, a: np.ndarray, unit: np.ndarray) -> np.ndarray:
        """``log P(unit_k' z <= a_k for all k)``, z ~ N(0, I_n), for each column of ``a`` (d, N)."""
        d, N = a.shape
        out = np.zeros(N)
        active = a <= _DROP
        n_active = active.sum(axis=0)
        dead = np.any(a == -np.inf, axis=0)
        one = (n_active == 1) & ~dead
        out[one] = log_ndtr(a[:, one].min(axis=0))
        two = (n_active == 2) & ~dead
        if np.any(two):
            for k1, k2 in combinations(range(d), 2):
                sel = two & active[k1] & active[k2]
                if np.any(sel):
                    rho = float(np.clip(unit[k1] @ unit[k2], -1.0, 1.0))
                    out[sel] = log_bivariate_ndtr(a[k1, sel], a[k2, sel], rho)
        many = (n_active >= 3) & ~dead
        if np.any(many):
            out[many] = self._log_qmc(np.where(active[:, many], a[:, many], np.inf).T, unit)
        out[dead] = -np.inf
        return out

    def _log_qmc(self, a: np.ndarray, unit: np.ndarray) -> np.ndarray:
        """Conditional RQMC estimate of ``log P(unit_k' z <= a_k for all k)``; ``a = inf`` drops a row.

        ``z = s v + U w``: each constraint is ``s c_k <= a_k - (U' unit_k)' w`` with ``c_k = unit_k' v``,
        so ``s`` lies in ``[lo(w), hi(w)]`` and ``P = E_w[Phi(hi) - Phi(lo)]``.
        """
        v = _line_direction(unit)
        c = unit @ v
        basis = np.linalg.svd(v[:, None])[0][:, 1:]  # (n, n-1), orthonormal and orthogonal to v
        omega = np.ascontiguousarray(((self._qmc_normals @ (unit @ basis).T) / c).T)  # (d, P): contiguous rows
        alpha = np.ascontiguousarray((a / c).T)  # (d, N); inf / c keeps a dropped row out of the min or the max
        pos, neg = np.flatnonzero(c > 0), np.flatnonzero(c < 0)
        # single precision first (half the memory traffic; its rounding, ~1e-6, is far below the QMC
        # error), then double precision where the estimate is below _SINGLE_FLOOR (single's range ends)
        mean = _qmc_mean(alpha.astype(np.float32), omega.astype(np.float32), pos, neg)
        small = np.flatnonzero(mean < _SINGLE_FLOOR)
        if small.size:
            mean[small] = _qmc_mean(alpha[:, small], omega, pos, neg)
        # an underflow: the bound of the most violated face, or the smallest double, whichever is smaller
        with np.errstate(divide="ignore"):
            out = np.log(mean)
        under = mean <= 0
        out[under] = np.minimum(np.log(np.finfo(float).tiny), log_ndtr(a[under].min(axis=1)))
        return out


def _qmc_mean(alpha: np.ndarray, omega: np.ndarray, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
    """``E_w[Phi(hi(w)) - Phi(lo(w))]`` per column of ``alpha`` (d, N) over the points ``omega`` (d, P), in their dtype.

    ``pos`` / ``neg`` are the rows with ``c_k > 0`` (upper ends) and ``c_k < 0`` (lower ends); the
    agents go in blocks of ``_CHUNK`` (agents x points). Returns (N,) float64.
    """
    d, P = omega.shape
    dtype = alpha.dtype
    # alpha_k[i] - omega_k[p] as the product [alpha_k[i], 1] @ [1, -omega_k[p]]: exact (one rounding,
    # as the subtraction) and several times faster here than a broadcast subtraction
    left = np.ones((d, alpha.shape[1], 2), dtype=dtype)
    left[:, :, 0] = alpha
    right = np.ones((d, 2, P), dtype=dtype)
    right[:, 1, :] = -omega
    left_pos, right_pos = left[pos], right[pos]
    left_neg, right_neg = left[neg], right[neg]
    ones = np.ones(P, dtype=dtype)
    mean = np.empty(alpha.shape[1])
    step = max(1, _CHUNK // P)
    for s0 in range(0, alpha.shape[1], step):
        hi = _envelope(left_pos[:, s0 : s0 + step], right_pos, np.minimum, np.inf)
        if neg.size:
            lo = _envelope(left_neg[:, s0 : s0 + step], right_neg, np.maximum, -np.inf)
            flip = lo > 0  # Phi(hi) - Phi(lo) = Phi(-lo) - Phi(-hi): keep to the lower tail
            if np.any(flip):
                lo, hi = np.where(flip, -hi, lo), np.where(flip, -lo, hi)
            p = np.maximum(_fast_ndtr(hi) - _fast_ndtr(lo), 0.0)
        else:
            p = _fast_ndtr(hi)
        mean[s0 : s0 + step] = p @ ones  # the row sums (a matrix-vector product: a fraction of a sum's cost)
    return mean / P


def _envelope(left: np.ndarray, right: np.ndarray, op: np.ufunc, empty: float) -> np.ndarray:
    """``op`` over the rows ``k`` of ``alpha[k, i] - omega[k, p]`` = ``left[k] @ right[k]``, (N, P): one end of
    the interval of ``s`` (``left`` (r, N, 2), ``right`` (r, 2, P); no rows gives ``empty``)."""
    if left.shape[0] == 0:
        return np.full((left.shape[1], right.shape[2]), empty, dtype=left.dtype)
    if left.shape[0] == 1:
        return left[0] @ right[0]
    return op.reduce(np.matmul(left, right), axis=0)


def _line_direction(unit: np.ndarray) -> np.ndarray:
    """A unit direction ``v`` to which no constraint normal is nearly orthogonal (``min |c_k|`` large):
    the sum of the unit normals when ``min |c_k| >= 0.2``, else the best of it and 64 fixed
    pseudo-random directions (the same for every call, so the estimate stays seeded)."""
    used = unit[np.linalg.norm(unit, axis=1) > 0]
    cands = np.concatenate([used.sum(axis=0)[None], np.random.default_rng(0).standard_normal((64, unit.shape[1]))])
    norms = np.linalg.norm(cands, axis=1)
    cands, norms = cands[norms > 0], norms[norms > 0]
    cands = cands / norms[:, None]
    score = np.abs(used @ cands.T).min(axis=0) if used.size else np.ones(len(cands))
    return cands[0] if score[0] >= 0.2 else cands[int(np.argmax(score))]
