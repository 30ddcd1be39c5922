"""The environment's picture: the agents' states so far, their empirical mean and the destinations.

:func:`draw_population` draws on a given :class:`matplotlib.figure.Figure`; it is what
:meth:`minlqg_env.env.MinLQGEnv.render` shows. In a scalar game (n = 1) the agents' paths
``x_i(t)`` are drawn against time, with the destinations ``p_j`` as dashed lines and stars at
``t = T``; in a planar game (n >= 2) the paths are drawn in the plane of the first two
coordinates, the current states as dots and the destinations as stars. The empirical mean
``xbar(t)`` is the thick black line; each agent type has its own colour.

This module imports nothing heavy: the figure's methods do the drawing.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from minlqg_env.params import MinLQGParams

__all__ = ["draw_population"]


def draw_population(
    fig: Any,
    params: MinLQGParams,
    states: np.ndarray,
    means: np.ndarray,
    times: np.ndarray,
    type_index: np.ndarray,
    *,
    n_agents: int,
    time: float,
) -> Any:
    """Draw the drawn agents' paths, the mean and the destinations on ``fig``; return the axes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        An empty figure (one subplot is added).
    params : MinLQGParams
        The game (destinations, horizon, number of types).
    states : (K + 1, rows, n) array
        The states of the drawn agents at the K + 1 times so far.
    means : (K + 1, n) array
        The empirical mean of *all* agents at those times.
    times : (K + 1,) array
        The times ``0, dt, ..., K dt``.
    type_index : (rows,) int array
        The type of each drawn agent.
    n_agents : int
        N, the population size (for the title).
    time : float
        The current time (for the title).
    """
    ax = fig.add_subplot(1, 1, 1)
    label = "agents" if params.k == 1 else None
    for s in range(params.k):
        cols = type_index == s
        if not cols.any():
            continue
        color, name = f"C{s}", label or f"type {s}"
        if params.n == 1:
            ax.plot(times, states[:, cols, 0], color=color, lw=0.7, alpha=0.5)
            ax.plot([], [], color=color, label=name)
        else:
            ax.plot(states[:, cols, 0], states[:, cols, 1], color=color, lw=0.6, alpha=0.4)
            ax.scatter(states[-1, cols, 0], states[-1, cols, 1], color=color, s=8, label=name)
    if params.n == 1:
        _scalar_frame(ax, params, times, means)
    else:
        _planar_frame(ax, params, means)
    ax.set_title(f"Min-LQG, N = {n_agents}: t = {time:.3g} / T = {params.horizon:g}")
    ax.legend(loc="upper left", fontsize="small")
    return ax


def _scalar_frame(ax: Any, params: MinLQGParams, times: np.ndarray, means: np.ndarray) -> None:
    """The mean path, the destinations (dashed lines, stars at t = T) and the axes of x(t)."""
    ax.plot(times, means[:, 0], color="k", lw=2.0, label="mean")
    for j, p in enumerate(params.destinations[:, 0]):
        ax.axhline(p, color="r", ls="--", lw=1.0)
        ax.plot([params.horizon], [p], "r*", ms=14, clip_on=False, label="destinations" if j == 0 else None)
    ax.set_xlim(0.0, params.horizon)
    ax.set_xlabel("t")
    ax.set_ylabel("x")


def _planar_frame(ax: Any, params: MinLQGParams, means: np.ndarray) -> None:
    """The mean path and the destinations in the plane of the first two coordinates."""
    dest = params.destinations
    ax.plot(means[:, 0], means[:, 1], color="k", lw=2.0, label="mean")
    ax.plot(dest[:, 0], dest[:, 1], "r*", ms=16, ls="none", label="destinations")
    ax.set_xlabel("x[0]")
    ax.set_ylabel("x[1]")
    ax.set_aspect("equal", adjustable="datalim")
