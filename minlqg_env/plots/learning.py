"""Learning curves of :mod:`minlqg_env.learning` (needs matplotlib): the ``curves.png`` of a run.

:func:`plot_learning` draws three panels from a :class:`~minlqg_env.learning.LearningResult`:
``exploitability_pct`` (the population's cost minus the exact best response's to its own mean path,
in % of J*, the expert's cost on the same seeds, with its 95% CI) on a log axis against the iteration
and against the agent-steps the oracles used, and every entry of the measured choice distribution
against the equilibrium CDM.

Exploitabilities at or below zero (the measurement noise of a converged population) have no place
on the log axis: a CI band whose lower end is <= 0 runs to the bottom of the axes, and an estimate
<= 0 is a ``v`` on the bottom edge (:func:`minlqg_env.plots.training.draw_log_band`). The axis'
bottom is half a decade below the smallest positive value (0.01% of J* when none is positive).

The figure is a :class:`matplotlib.figure.Figure` built without pyplot.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.plots.training import draw_log_band, log_axis_bottom

__all__ = ["plot_learning"]


def _exploitability(ax: Any, x: np.ndarray, e: np.ndarray, ci: np.ndarray, floor: float, label: str) -> None:
    ax.set_yscale("log")
    bottom = log_axis_bottom(e, e - ci, e + ci, fallback=floor)
    draw_log_band(ax, x, e, e - ci, e + ci, bottom, color="C0", marker="o", ms=3, label="exploitability (95% CI)")
    ax.set_ylim(bottom=bottom)
    ax.set_xlabel(label)
    ax.set_ylabel("exploitability % (of J*, the expert's cost)")
    ax.grid(True, which="both", alpha=0.3)


def _cdm(ax: Any, it: np.ndarray, cdm: np.ndarray, eq: np.ndarray, exact: np.ndarray) -> None:
    """The measured CDM (markers), the exact one of the mixture (thin lines; NaN where unknown), Lambda (dashed)."""
    k, l = eq.shape
    for s in range(k):
        for j in range(l):
            c = f"C{(s * l + j) % 10}"
            name = f"type {s}, p_{j + 1}" if k > 1 else f"p_{j + 1}"
            ax.plot(it, cdm[:, s, j], color=c, marker="o", ms=3, ls="none", label=f"{name}")
            ax.plot(it, exact[:, s, j], color=c, lw=1.0)
            ax.axhline(eq[s, j], color=c, ls="--", lw=0.8)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("iteration")
    ax.set_ylabel("fraction choosing the destination")
    ax.set_title("choice distribution\n(dots: measured, lines: exact, dashed: equilibrium)", fontsize="medium")
    ax.legend(fontsize="small")


def plot_learning(result: Any, path: str | Path | None = None) -> Any:
    """Exploitability against iteration and agent-steps, and the CDM against the equilibrium's.

    Parameters
    ----------
    result : LearningResult
    path : str or Path, optional
        Where to save the figure (a PNG for a ``.png`` name).

    Returns
    -------
    The matplotlib Figure.
    """
    from matplotlib.figure import Figure

    h = result.history
    if not h:
        raise ValueError("the result has no history to draw")
    it = np.array([row["iteration"] for row in h], dtype=float)
    e = np.array([row["exploitability_pct"] for row in h], dtype=float)
    ci = 100.0 * np.array([row["exploitability_ci95"] / row["equilibrium_cost"] for row in h], dtype=float)
    steps = np.array([row["agent_steps"] for row in h], dtype=float)
    floor = 1e-2  # % of J*
    fig = Figure(figsize=(15, 4.2), dpi=100, layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    _exploitability(ax1, it, e, ci, floor, "iteration")
    ax1.set_title("exploitability against iteration")
    if steps[-1] > 0:
        _exploitability(ax2, steps, e, ci, floor, "agent-steps of the oracle")
        ax2.set_title("exploitability against samples")
    else:
        ax2.text(0.5, 0.5, "exact best responses:\nno samples used", ha="center", va="center", transform=ax2.transAxes)
        ax2.set_axis_off()
    eq = np.asarray(result.equilibrium_cdm, dtype=float)
    exact = np.array([np.full(eq.shape, np.nan) if row.get("cdm_exact") is None else row["cdm_exact"] for row in h])
    _cdm(ax3, it, np.array([row["cdm"] for row in h], dtype=float), eq, exact.astype(float))
    cfg = result.config
    fig.suptitle(f"{cfg.get('scheme')} with {cfg.get('best_response')} best responses")
    if path is not None:
        fig.savefig(path)
    return fig
