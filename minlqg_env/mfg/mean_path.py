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

:func:`as_mean_path` is the one converter of a mean path given in any accepted form (a callable,
samples on a time grid, a CDM, ``"equilibrium"``) to a :class:`MeanPath`, for the solver and for
the environments alike; :meth:`MeanPath.on_grid` gives its values on the environments' grid
``t_k = k T / n_steps``.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from minlqg_env.mfg.riccati import aux_riccati, dop853
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import positive_int

__all__ = ["MeanPath", "mean_path", "as_mean_path", "grid_times", "validate_cdm"]


def grid_times(horizon: float, n_steps: int) -> np.ndarray:
    """The environments' grid ``t_k = k T / n_steps``, k = 0..n_steps: (n_steps + 1,) float64.

    Computed as ``T * (k / n_steps)``, so that ``t_{n_steps}`` is exactly T.
    """
    return horizon * (np.arange(n_steps + 1) / n_steps)


class MeanPath:
    """A path ``xbar: [0, T] -> R^n``; ``path(t)`` is (n,) for scalar t, (len(t), n) for an array.

    Build one with :func:`mean_path` (the mean-field path of a CDM), or with :func:`as_mean_path`
    from a callable, from samples on a time grid (linearly interpolated), from a CDM or from
    ``"equilibrium"``. :meth:`on_grid` gives the values on the environments' grid.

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
        grid: np.ndarray | None = None,
    ) -> None:
        self._fn = fn
        self.horizon = float(horizon)
        self.n = int(n)
        self.knots = knots
        self.per_type = per_type
        self.cdm = cdm
        self._grid = None if grid is None else np.array(grid, dtype=float)  # (K + 1, n) on grid_times(T, K)

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        t_arr = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t_arr)):
            raise ValueError("t must be finite")
        if np.any(t_arr < -1e-9 * self.horizon) or np.any(t_arr > self.horizon * (1 + 1e-9)):
            raise ValueError(f"t must lie in [0, T] = [0, {self.horizon:g}], got {t_arr.min():g}..{t_arr.max():g}")
        flat = np.clip(t_arr.ravel(), 0.0, self.horizon)
        out = np.asarray(self._fn(flat), dtype=float).reshape(flat.size, self.n)
        return out[0] if t_arr.ndim == 0 else out.reshape(*t_arr.shape, self.n)

    def on_grid(self, n_steps: int) -> np.ndarray:
        """The path at ``t_k = k T / n_steps`` (:func:`grid_times`): a new (n_steps + 1, n) float64 array.

        For a path given by its values on that grid (K + 1 = n_steps + 1 samples on
        ``linspace(0, T, K + 1)``, or a path converted with ``as_mean_path(..., n_steps=n_steps)``),
        exactly those values; otherwise the path evaluated at the grid times.
        """
        n_steps = positive_int("n_steps", n_steps)
        if self._grid is not None and self._grid.shape[0] == n_steps + 1:
            return self._grid.copy()
        return self(grid_times(self.horizon, n_steps))

    def _with_grid(self, grid: np.ndarray) -> MeanPath:
        """The same path, remembering its values ``grid`` on the grid of ``len(grid) - 1`` steps."""
        return MeanPath(self._fn, self.horizon, self.n, self.knots, self.per_type, self.cdm, grid=grid)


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
        sol = dop853(rhs, (0.0, params.horizon), y0, M)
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


def as_mean_path(params: MinLQGParams, path: object, *, n_steps: int | None = None) -> MeanPath:
    """The one converter of a mean path, in any accepted form, to a :class:`MeanPath`.

    Without ``n_steps`` (the solver's reading, e.g. :func:`~minlqg_env.mfg.best_response`), accepted:

    * a :class:`MeanPath` of the game's n and T;
    * ``"equilibrium"``: the path ``xbar^Lambda`` of :func:`~minlqg_env.mfg.solve_equilibrium`;
    * a callable ``t -> (n,)`` (evaluated one scalar t at a time);
    * samples ``(times, values)`` with increasing times covering [0, T] and values (len(times), n);
    * a (k, l) CDM ``Lambda``, its path ``xbar^Lambda`` (:func:`mean_path`), when the array is a
      distribution and cannot be read as the samples below;
    * an array of values (K + 1, n) taken on the uniform grid ``linspace(0, T, K + 1)``.

    Samples are interpolated linearly, as the piecewise-linear path of a discrete-time mean.

    With ``n_steps`` (the environments' reading of a ``population``,
    :class:`minlqg_env.BestResponseEnv`): ``"equilibrium"``, a callable ``t -> (n,)`` (a
    :class:`MeanPath` too) evaluated at each grid time, an (n_steps + 1, n) array on the grid
    ``t_k = k T / n_steps`` (:func:`grid_times`), or a (k, l) CDM. The path is checked on that
    grid (n finite numbers per time), its ``on_grid(n_steps)`` gives exactly those values, and
    the errors name ``population``.

    Raises
    ------
    ValueError
        Saying what is wrong (a wrong shape, NaN, times that do not cover [0, T], a CDM that is
        not a distribution, a callable that fails).
    TypeError
        With ``n_steps``, for an object that is no mean path.
    """
    if n_steps is None:
        return _posited_path(params, path)
    return _population_path(params, path, positive_int("n_steps", n_steps))


# ------------------------------------------------------------------ the solver's reading
def _posited_path(params: MinLQGParams, path: object) -> MeanPath:
    """:func:`as_mean_path` without ``n_steps``."""
    if isinstance(path, MeanPath):
        return _checked_mean_path(params, path)
    if isinstance(path, str) and path == "equilibrium":
        return _equilibrium_path(params)
    if callable(path):
        return _callable_path(params, path)
    if isinstance(path, tuple) and len(path) == 2:
        return _sampled_path(params, np.asarray(path[0], dtype=float).ravel(), np.asarray(path[1], dtype=float))
    values = np.asarray(path, dtype=float)
    cdm = _distribution(params, values)
    if cdm is not None:
        return mean_path(params, cdm)
    return _sampled_path(params, *_uniform_samples(params, values))


def _checked_mean_path(params: MinLQGParams, path: MeanPath) -> MeanPath:
    """``path`` itself, if it has the game's n and T."""
    T, n = params.horizon, params.n
    if path.n != n or abs(path.horizon - T) > 1e-12 * T:
        raise ValueError(f"mean path has (n, T) = ({path.n}, {path.horizon}), the game has ({n}, {T})")
    return path


def _equilibrium_path(params: MinLQGParams) -> MeanPath:
    """``xbar^Lambda`` of the game's equilibrium (imported here: the equilibrium module imports this one)."""
    from minlqg_env.mfg.equilibrium import solve_equilibrium

    return solve_equilibrium(params).mean_path


def _callable_path(params: MinLQGParams, path: Callable) -> MeanPath:
    """A callable ``t -> (n,)``, checked at t = 0 (a wrong shape or a NaN fails here, not deep in a solver)."""
    n = params.n
    _callable_values(path, np.zeros(1), n)

    def fn(t: np.ndarray) -> np.ndarray:
        return _callable_values(path, t, n)

    return MeanPath(fn, params.horizon, n)


def _distribution(params: MinLQGParams, values: np.ndarray) -> np.ndarray | None:
    """``values`` as a CDM if it is a (k, l) distribution that is no (K + 1, n) sample array, else None."""
    k, l, n = params.k, params.l, params.n
    if values.shape != (k, l) or (k >= 2 and l == n):
        return None
    try:
        return validate_cdm(params, values)
    except ValueError:
        return None  # not a distribution: the samples' message says what is wrong


def _uniform_samples(params: MinLQGParams, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(times, values)`` of an array of values on ``linspace(0, T, K + 1)``."""
    if values.ndim == 1 and params.n == 1:
        values = values[:, None]
    if values.ndim != 2 or values.shape[0] < 2:
        raise ValueError(
            "mean path samples must be a (K + 1, n) array on linspace(0, T, K + 1) or a (times, values) "
            f"pair; got an array of shape {values.shape}"
        )
    return np.linspace(0.0, params.horizon, values.shape[0]), values


def _sampled_path(params: MinLQGParams, times: np.ndarray, values: np.ndarray) -> MeanPath:
    """The piecewise-linear path through checked samples; it remembers samples taken on a uniform grid."""
    T, n = params.horizon, params.n
    if values.ndim == 1 and n == 1:
        values = values[:, None]
    if values.shape != (times.size, n):
        raise ValueError(f"mean path values must have shape (len(times), n) = ({times.size}, {n}), got {values.shape}")
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(times))):
        raise ValueError("mean path samples must be finite")
    if np.any(np.diff(times) <= 0) or times[0] > 1e-12 * T or times[-1] < T * (1 - 1e-12):
        raise ValueError(f"sample times must increase strictly and cover [0, T] = [0, {T:g}]")
    uniform = np.array_equal(times, np.linspace(0.0, T, times.size))
    return _interpolated(times, values, T, n, grid=values if uniform else None)


def _interpolated(times: np.ndarray, values: np.ndarray, T: float, n: int, grid: np.ndarray | None) -> MeanPath:
    """The path that interpolates ``values`` (len(times), n) linearly between ``times`` (copies of both: the
    caller's arrays are not the path's)."""
    times, values = times.copy(), values.copy()

    def interp(t: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, times, values[:, i]) for i in range(n)], axis=-1)

    return MeanPath(interp, T, n, knots=times, grid=grid)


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


# ----------------------------------------------------------- the environments' reading
_POPULATION_HELP = (
    'population must be "equilibrium", a mean path (a callable t -> (n,) or an (n_steps + 1, n) array on the '
    "grid), a CDM (a (k, l) row-stochastic array), or a policy with predict(observations, state, episode_start, "
    "deterministic) played by the other agents"
)


def _population_path(params: MinLQGParams, population: object, n_steps: int) -> MeanPath:
    """:func:`as_mean_path` with ``n_steps``: the path, remembering its checked values on the grid."""
    times = grid_times(params.horizon, n_steps)
    if isinstance(population, str):
        if population != "equilibrium":
            raise ValueError(f'{_POPULATION_HELP}; got the string {population!r} (the only name is "equilibrium")')
        path = _equilibrium_path(params)
        return path._with_grid(_path_values(path(times), params, n_steps, "the equilibrium path"))
    if callable(population):
        return _population_callable(params, population, times)
    arr = _population_array(population)
    if _is_cdm_shaped(arr, params, n_steps):
        return _population_cdm(params, arr, times)
    values = _path_values(arr, params, n_steps, "a mean path array")
    return _interpolated(times, values, params.horizon, params.n, grid=values)


def _population_cdm(params: MinLQGParams, arr: np.ndarray, times: np.ndarray) -> MeanPath:
    """The path ``xbar^Lambda`` of a (k, l) population array, a CDM; the errors name ``population``."""
    try:
        cdm = validate_cdm(params, arr)
    except ValueError as exc:
        raise ValueError(f"population: a (k, l) array is a CDM, but not a distribution: {exc}") from None
    path = mean_path(params, cdm)
    return path._with_grid(_path_values(path(times), params, times.size - 1, "the CDM's path"))


def _population_callable(params: MinLQGParams, population: Callable, times: np.ndarray) -> MeanPath:
    """A callable ``t -> (n,)`` evaluated at each grid time; the errors name ``population``."""
    n = params.n
    try:
        values = [np.asarray(population(float(t)), dtype=np.float64).reshape(-1) for t in times]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"population: the mean-path callable failed or returned non-numbers: {exc}") from None
    if any(v.shape != (n,) for v in values):
        raise ValueError(f"population: a mean-path callable must return {n} number(s) for a scalar t")
    grid = _path_values(np.stack(values), params, times.size - 1, "the mean path the callable returns")
    if isinstance(population, MeanPath) and population.horizon == params.horizon:
        return population._with_grid(grid)

    def fn(t: np.ndarray) -> np.ndarray:
        return _callable_values(population, t, n)

    return MeanPath(fn, params.horizon, n, grid=grid)


def _population_array(population: object) -> np.ndarray:
    """``population`` as a float array of at least one dimension, or a TypeError (no mean path)."""
    if population is None or isinstance(population, (bool, bytes, dict, set)):
        raise TypeError(f"{_POPULATION_HELP}; got {population!r}")
    try:
        arr = np.asarray(population, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{_POPULATION_HELP}; got {type(population).__name__}") from None
    if arr.ndim == 0:
        raise TypeError(f"{_POPULATION_HELP}; got the number {population!r}")
    return arr


def _path_values(values: Any, params: MinLQGParams, n_steps: int, what: str) -> np.ndarray:
    """``values`` as a finite (n_steps + 1, n) float array, or a ValueError saying what is wrong."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"population: {what} must be real numbers, got {type(values).__name__}") from None
    if arr.ndim == 1 and params.n == 1:
        arr = arr[:, None]
    shape = (n_steps + 1, params.n)
    if arr.shape != shape:
        raise ValueError(
            f"population: {what} must have shape (n_steps + 1, n) = {shape} (one mean per grid time "
            f"t_k = k T / n_steps), got shape {np.shape(values)}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
        raise ValueError(f"population: {what} must be finite; it is NaN or inf at grid step(s) {bad[:5].tolist()}")
    return arr


def _is_cdm_shaped(arr: np.ndarray, params: MinLQGParams, n_steps: int) -> bool:
    """Whether a population array is a (k, l) CDM; a ValueError if it is also a path on the grid."""
    if arr.shape != (params.k, params.l):
        return False
    if arr.shape == (n_steps + 1, params.n):
        raise ValueError(
            f"population: an array of shape {arr.shape} is both a CDM (k, l) and a path (n_steps + 1, n) here; "
            "pass the path as a callable, or the CDM's path minlqg_env.mfg.mean_path(params, cdm)"
        )
    return True
