"""Mean paths: the mean-field path ``xbar^Lambda`` of a CDM, and any posited path ``xbar(t)``.

For a choice distribution matrix (CDM) ``Lambda`` (k x l, rows summing to one),
`(eq: x-lambda def)`:

.. math::

    \\bar x^\\Lambda(t) = P_1\\big(R_1(t, 0)\\bar X(0) + R_2(t)(\\Lambda\\otimes I_n)p\\big),

with `(eq:r1r2)`

.. math::

    \\tfrac{d}{dt}R_1(t,0) = (A - S\\pi(t))R_1(t,0),\\ R_1(0,0) = I;\\qquad
    \\tfrac{d}{dt}R_2(t) = (A - S\\pi(t))R_2(t) + S R_1(T,t)'M,\\ R_2(0) = 0,

``pi`` the solution of `(aux_riccati)` (:class:`~minlqg_env.mfg.riccati.AuxRiccati`).
``R_1`` and ``R_2`` do not depend on ``Lambda``: they are solved once per game (cached), and
``xbar^Lambda`` for any ``Lambda`` is a linear combination of them.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from minlqg_env.mfg.riccati import ODE_ATOL, ODE_RTOL, aux_riccati
from minlqg_env.params import MinLQGParams

__all__ = ["MeanPath", "mean_path", "as_mean_path", "validate_cdm"]


class MeanPath:
    """A path ``xbar: [0, T] -> R^n``; ``path(t)`` is (n,) for scalar t, (len(t), n) for an array.

    Build one with :func:`mean_path` (the mean-field path of a CDM), or with :func:`as_mean_path`
    from a callable or from samples on a time grid (linearly interpolated).

    Attributes
    ----------
    horizon : float
    n : int
    knots : array or None
        Times where the path may have kinks (the sample times of a sampled path); solvers put
        grid points there.
    per_type : callable or None
        ``t -> (.., k, n)`` per-type means ``xbar^s`` (only for :func:`mean_path`).
    cdm : (k, l) array or None
    """

    def __init__(
        self,
        fn: Callable[[np.ndarray], np.ndarray],
        horizon: float,
        n: int,
        knots: np.ndarray | None = None,
        per_type: Callable[[np.ndarray], np.ndarray] | None = None,
        cdm: np.ndarray | None = None,
    ) -> None:
        self._fn = fn
        self.horizon = float(horizon)
        self.n = int(n)
        self.knots = knots
        self.per_type = per_type
        self.cdm = cdm

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        t_arr = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t_arr)):
            raise ValueError("t must be finite")
        if np.any(t_arr < -1e-9 * self.horizon) or np.any(t_arr > self.horizon * (1 + 1e-9)):
            raise ValueError(f"t must lie in [0, T] = [0, {self.horizon:g}], got {t_arr.min():g}..{t_arr.max():g}")
        flat = np.clip(t_arr.ravel(), 0.0, self.horizon)
        out = np.asarray(self._fn(flat), dtype=float).reshape(flat.size, self.n)
        return out[0] if t_arr.ndim == 0 else out.reshape(*t_arr.shape, self.n)


def validate_cdm(params: MinLQGParams, cdm: object) -> np.ndarray:
    """A (k, l) row-stochastic float array, or a ValueError that says what is wrong.

    For k = 1 a flat vector of l probabilities is accepted.
    """
    k, l = params.k, params.l
    try:
        lam = np.asarray(cdm, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"cdm must be a (k, l) = ({k}, {l}) array of probabilities, got {cdm!r}") from exc
    if lam.ndim == 1 and k == 1:
        lam = lam[None, :]
    if lam.shape != (k, l):
        raise ValueError(f"cdm must have shape (k, l) = ({k}, {l}) (one row per type), got {lam.shape}")
    if not np.all(np.isfinite(lam)):
        raise ValueError("cdm must be finite")
    if np.any(lam < -1e-12):
        raise ValueError(f"cdm entries must be non-negative, got {lam.tolist()}")
    sums = lam.sum(axis=1)
    if np.any(np.abs(sums - 1.0) > 1e-9):
        raise ValueError(f"each row of the cdm must sum to 1 (row-stochastic), got row sums {sums.tolist()}")
    return np.clip(lam, 0.0, None)


class _MeanFieldOperators:
    """``R_1(t, 0) Xbar(0)`` and ``R_2(t)`` of `(eq:r1r2)`, solved forward with dense output."""

    def __init__(self, params: MinLQGParams) -> None:
        aux = aux_riccati(params)
        mats = aux.mats
        A, S, M = mats["A"], mats["S"], mats["M"]
        d = A.shape[0]
        X0 = np.tile(params.initial_mean, params.k)  # E X(0): every type starts from the same law

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            pi, Xi = aux(t)
            closed = A - S @ pi
            r1x0 = y[:d]
            R2 = y[d:].reshape(d, d)
            return np.concatenate([closed @ r1x0, (closed @ R2 + S @ Xi @ M).ravel()])

        y0 = np.concatenate([X0, np.zeros(d * d)])
        sol = solve_ivp(
            rhs,
            (0.0, params.horizon),
            y0,
            method="DOP853",
            dense_output=True,
            rtol=ODE_RTOL,
            atol=ODE_ATOL * max(1.0, float(np.abs(M).max())),
        )
        if not sol.success:
            raise RuntimeError(f"integration of R_1, R_2 (eq:r1r2) failed: {sol.message}")
        self._sol = sol.sol
        self.d = d
        self.P1 = mats["P1"]
        self.destinations = params.destinations
        self.k, self.n = params.k, params.n

    def stacked(self, t: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """``Xbar^Lambda(t) = R_1(t,0)Xbar(0) + R_2(t)(Lambda (x) I_n)p`` for t (T_,) -> (T_, k n)."""
        y = self._sol(t)  # (d + d*d, T_)
        d = self.d
        c = (lam @ self.destinations).ravel()  # (Lambda (x) I_n) p, stacked by type
        R2 = y[d:].reshape(d, d, -1)
        return (y[:d] + np.einsum("ijt,j->it", R2, c)).T


@lru_cache(maxsize=64)
def _operators(params: MinLQGParams) -> _MeanFieldOperators:
    return _MeanFieldOperators(params)


def mean_path(params: MinLQGParams, cdm: object) -> MeanPath:
    """The mean-field path ``xbar^Lambda`` of `(eq: x-lambda def)` for the CDM ``cdm``.

    Raises
    ------
    ValueError
        If ``cdm`` is not a (k, l) row-stochastic matrix.
    RiccatiBlowUpError
        If `(aux_riccati)` has no solution on [0, T] (Assumption 2).
    """
    lam = validate_cdm(params, cdm)
    ops = _operators(params)
    P1 = ops.P1
    k, n = params.k, params.n

    def per_type(t: np.ndarray) -> np.ndarray:
        t_arr = np.asarray(t, dtype=float)
        out = ops.stacked(np.atleast_1d(t_arr).ravel(), lam).reshape(-1, k, n)
        return out[0] if t_arr.ndim == 0 else out.reshape(*t_arr.shape, k, n)

    lam.setflags(write=False)
    return MeanPath(
        lambda t: ops.stacked(t, lam) @ P1.T,
        params.horizon,
        n,
        per_type=per_type,
        cdm=lam,
    )


def as_mean_path(params: MinLQGParams, path: object) -> MeanPath:
    """Normalise a posited path to a :class:`MeanPath`.

    Accepted: a :class:`MeanPath`; a callable ``t -> (n,)`` (evaluated one scalar t at a time);
    samples ``(times, values)`` with increasing times covering [0, T] and values (len(times), n);
    or an array of values (K + 1, n) taken on the uniform grid ``linspace(0, T, K + 1)``.
    Samples are interpolated linearly, as the piecewise-linear path of a discrete-time mean.
    """
    T, n = params.horizon, params.n
    if isinstance(path, MeanPath):
        if path.n != n or abs(path.horizon - T) > 1e-12 * T:
            raise ValueError(f"mean path has (n, T) = ({path.n}, {path.horizon}), the game has ({n}, {T})")
        return path
    if callable(path):
        _callable_values(path, np.zeros(1), n)  # a wrong shape or a NaN fails here, not deep in a solver

        def fn(t: np.ndarray) -> np.ndarray:
            return _callable_values(path, t, n)

        return MeanPath(fn, T, n)
    if isinstance(path, tuple) and len(path) == 2:
        times = np.asarray(path[0], dtype=float).ravel()
        values = np.asarray(path[1], dtype=float)
    else:
        values = np.asarray(path, dtype=float)
        if values.ndim == 1 and n == 1:
            values = values[:, None]
        if values.ndim != 2 or values.shape[0] < 2:
            raise ValueError(
                "mean path samples must be a (K + 1, n) array on linspace(0, T, K + 1) or a (times, values) "
                f"pair; got an array of shape {values.shape}"
            )
        times = np.linspace(0.0, T, values.shape[0])
    if values.ndim == 1 and n == 1:
        values = values[:, None]
    if values.shape != (times.size, n):
        raise ValueError(f"mean path values must have shape (len(times), n) = ({times.size}, {n}), got {values.shape}")
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(times))):
        raise ValueError("mean path samples must be finite")
    if np.any(np.diff(times) <= 0) or times[0] > 1e-12 * T or times[-1] < T * (1 - 1e-12):
        raise ValueError(f"sample times must increase strictly and cover [0, T] = [0, {T:g}]")
    values = values.copy()

    def interp(t: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, times, values[:, i]) for i in range(n)], axis=-1)

    return MeanPath(interp, T, n, knots=times.copy())


def _callable_values(path: Callable, t: np.ndarray, n: int) -> np.ndarray:
    """``path(t_i)`` for each scalar time, (len(t), n), or a ValueError saying what the callable returned."""
    out = np.empty((len(t), n))
    for i, s in enumerate(t):
        v = np.asarray(path(float(s)), dtype=float)
        if v.size != n:
            raise ValueError(
                f"a mean-path callable must return {n} numbers for a scalar t, got shape {v.shape} at t = {s:g}"
            )
        out[i] = v.reshape(n)
    bad = ~np.all(np.isfinite(out), axis=1)
    if np.any(bad):
        raise ValueError(
            f"a mean-path callable must return finite numbers; it returned {out[bad][0].tolist()} at t = {t[bad][0]:g}"
        )
    return out
