"""Functions of time stored on a grid: values and exact derivatives, cubic Hermite in between.

Every solution the solver needs at arbitrary t (Riccati, beta_j, h_j, delta_j) is sampled on one
time grid that is dense near T, where the Riccati solutions move fastest, and refined where the
closed loop is stiff (:func:`refined_grid`), together with its derivative from the ODE itself;
:class:`HermiteTable` interpolates with piecewise cubic Hermite polynomials (error O(h^4)) and is
vectorised over t. Backward integrals ``int_t^T f`` use cumulative Simpson quadrature on the same grid.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import cumulative_simpson

__all__ = [
    "HermiteTable",
    "time_grid",
    "with_knots",
    "refined_grid",
    "integral_to_horizon",
    "snapshot_steps",
    "GRID_POINTS",
]

GRID_POINTS = 2001


def time_grid(horizon: float, n_points: int = GRID_POINTS, extra: np.ndarray | None = None) -> np.ndarray:
    """``t_i = T (1 - (1 - i/K)^2)``: uniform in ``sqrt(T - t)``, spacing ``~T/K^2`` at T.

    ``extra`` times (e.g. the knots of a sampled mean path) are merged in.
    """
    s = np.linspace(0.0, 1.0, n_points)
    return with_knots(horizon * (1.0 - (1.0 - s) ** 2), extra)


def with_knots(grid: np.ndarray, extra: np.ndarray | None) -> np.ndarray:
    """``grid`` (on [0, T], ending at T) with the ``extra`` times merged in (none closer than 1e-12 T)."""
    if extra is None or not len(extra):
        return grid
    horizon = float(grid[-1])
    grid = np.unique(np.concatenate([grid, np.clip(np.asarray(extra, dtype=float), 0.0, horizon)]))
    keep = np.concatenate([[True], np.diff(grid) > 1e-12 * horizon])
    grid = grid[keep]
    grid[-1] = horizon
    return grid


MAX_STEP_RATE = 0.1
"""Largest ``h_i rho_i`` of :func:`refined_grid`: cubic Hermite error ~ ``0.1^4 / 384 = 3e-7`` on ``e^{rho t}``."""
MAX_GRID_POINTS = 2**18


def refined_grid(grid: np.ndarray, rates: np.ndarray, max_step_rate: float = MAX_STEP_RATE) -> np.ndarray:
    """``grid`` with every interval split uniformly until ``h_i max(rates_i, rates_{i+1}) <= max_step_rate``.

    ``rates`` (len(grid),) are the local rates of change (e.g. the norm of a closed-loop matrix): stiff
    games get a grid that resolves them. At most ``MAX_GRID_POINTS`` points: beyond, the bound is
    loosened in proportion.
    """
    work = np.diff(grid) * np.maximum(rates[1:], rates[:-1])
    pieces = np.maximum(np.ceil(work / max_step_rate), 1.0)
    if pieces.sum() > MAX_GRID_POINTS:
        pieces = np.maximum(np.ceil(work * (MAX_GRID_POINTS - grid.size) / max(work.sum(), 1e-300)), 1.0)
    if np.all(pieces == 1.0):
        return grid
    counts = pieces.astype(np.int64)
    start = np.repeat(grid[:-1], counts)
    step = np.repeat(np.diff(grid) / pieces, counts)
    offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.concatenate([start + offset * step, grid[-1:]])


def snapshot_steps(times: object, horizon: float, n_steps: int) -> set[int]:
    """The steps of a uniform ``n_steps`` grid nearest to the requested snapshot ``times`` in [0, T].

    Solvers report the grid times ``step * T / n_steps`` of these steps, not the requested ones.
    """
    t = np.atleast_1d(np.asarray(times, dtype=float))
    if not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(t > horizon * (1 + 1e-12)):
        raise ValueError(f"snapshot times must lie in [0, T] = [0, {horizon:g}], got {t.tolist()}")
    return {int(s) for s in np.rint(t / horizon * n_steps)}


def integral_to_horizon(f: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``int_{t_i}^T f(tau) dtau`` for samples ``f`` (K, ...) on ``grid`` (cumulative Simpson).

    Accumulated backward from T, so the integral of a tail is never the difference of two large partial
    sums (the integrands of :mod:`.best_response` may grow by ``e^300`` away from T)."""
    cum = cumulative_simpson(f[::-1], x=-grid[::-1], axis=0, initial=0.0)  # in s = -tau, increasing
    return cum[::-1]


class HermiteTable:
    """Piecewise cubic Hermite interpolation of ``values`` (K, D) with derivatives (K, D)."""

    def __init__(self, grid: np.ndarray, values: np.ndarray, derivatives: np.ndarray) -> None:
        self.grid = np.ascontiguousarray(grid, dtype=float)
        self.values = np.ascontiguousarray(values.reshape(grid.size, -1))
        self.derivatives = np.ascontiguousarray(derivatives.reshape(grid.size, -1))
        self._h = np.diff(self.grid)

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """Values at t: (D,) for a scalar, (len(t), D) for an array."""
        t_arr = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t_arr)
        i = np.clip(np.searchsorted(self.grid, tt, side="right") - 1, 0, self.grid.size - 2)
        h = self._h[i]
        s = ((tt - self.grid[i]) / h)[:, None]
        s2 = s * s
        s3 = s2 * s
        y0, y1 = self.values[i], self.values[i + 1]
        d0, d1 = self.derivatives[i] * h[:, None], self.derivatives[i + 1] * h[:, None]
        out = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * d0 + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * d1
        return out[0] if t_arr.ndim == 0 else out
