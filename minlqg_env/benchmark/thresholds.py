"""Time to threshold: the agent-steps and CPU-seconds a learner took until its exploitability first fell
below 5%, 2% and 1% of J* (:data:`THRESHOLDS_PCT`), read from its learning curve.

A curve is a list of points in the order they were measured, each with ``timesteps`` (agent-steps so
far), ``exploitability_pct`` (% of J*, docs/model.md section 6) and ``cpu_seconds`` (the training's CPU
seconds so far). The crossing of a threshold tau is the **first** point k whose point estimate is
strictly below it,

    k(tau) = min { k : exploitability_pct_k < tau },

and the time to tau is that point's ``(timesteps_k, cpu_seconds_k)``: no interpolation between points,
no confidence interval (a point's CI is ignored), and a later rise above tau does not undo it. A NaN or
missing value is never below. A curve with no such point -- or no curve -- gives ``None`` (an empty cell
of ``results.csv``, "not reached" in the leaderboard). The true crossing lies between point k - 1 and
point k: the times are upper bounds at the curve's resolution (``--eval-freq``; one point per iteration
for fictitious play).

* :func:`time_to_threshold` -- the cells of one curve (:data:`THRESHOLD_COLUMNS` of ``results.csv``);
* :func:`threshold_table` -- the leaderboard's table: per game and algorithm, for each threshold, the
  median over the seeds that reached it of their agent-steps and CPU-seconds, and how many of the seeds
  with a curve reached it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CPU_COLUMNS",
    "STEPS_COLUMNS",
    "THRESHOLDS_PCT",
    "THRESHOLD_COLUMNS",
    "threshold_table",
    "time_to_threshold",
]

THRESHOLDS_PCT = (5.0, 2.0, 1.0)
"""The exploitability levels, in % of J*, whose first crossing is timed."""


def _label(tau: float) -> str:
    return f"{tau:g}pct"


STEPS_COLUMNS = tuple(f"timesteps_to_{_label(t)}" for t in THRESHOLDS_PCT)
"""``timesteps_to_5pct``, ...: the agent-steps of the first curve point below each threshold."""
CPU_COLUMNS = tuple(f"cpu_seconds_to_{_label(t)}" for t in THRESHOLDS_PCT)
"""``cpu_seconds_to_5pct``, ...: the training's CPU-seconds at that point."""
THRESHOLD_COLUMNS = (*STEPS_COLUMNS, *CPU_COLUMNS)
"""The time-to-threshold columns of ``results.csv``."""


def _column(curve: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    """``curve``'s values of ``key`` as floats (NaN where missing, empty or ``None``)."""
    values = [point.get(key) for point in curve]
    return np.array([np.nan if v is None or v == "" else float(v) for v in values], dtype=float)


def time_to_threshold(
    curve: Sequence[Mapping[str, Any]], thresholds: Sequence[float] = THRESHOLDS_PCT
) -> dict[str, int | float | None]:
    """The row cells ``{timesteps_to_<tau>pct: int, cpu_seconds_to_<tau>pct: float}`` of ``curve`` for each
    threshold tau (% of J*): the point k(tau) = min {k : exploitability_pct_k < tau} (see the module docstring);
    ``None`` where no point is below tau, and for the CPU-seconds also where that point has none."""
    taus = np.asarray(thresholds, dtype=float).reshape(-1)
    expl = _column(curve, "exploitability_pct")
    below = expl[None, :] < taus[:, None]  # NaN compares False: never below
    reached = below.any(axis=1)
    first = below.argmax(axis=1) if expl.size else np.zeros(taus.size, dtype=int)  # the first True (0 if none)
    steps, cpu = _column(curve, "timesteps"), _column(curve, "cpu_seconds")
    points = list(zip(taus, reached, first, strict=True))
    to_steps = {f"timesteps_to_{_label(t)}": int(steps[k]) if hit else None for t, hit, k in points}
    to_cpu = {
        f"cpu_seconds_to_{_label(t)}": float(cpu[k]) if hit and np.isfinite(cpu[k]) else None for t, hit, k in points
    }
    return {**to_steps, **to_cpu}


def _cell_value(row: Mapping[str, Any], key: str) -> float:
    value = row.get(key)
    return np.nan if value is None or value == "" else float(value)


def _threshold_cell(group: Sequence[Mapping[str, Any]], tau: float) -> str:
    """``"<median agent-steps> / <median CPU s> (k/m)"`` over the ``m`` runs of ``group`` that have a curve, the
    medians over the ``k`` that reached ``tau``."""
    runs = [r["row"] for r in group if r.get("curve")]
    if not runs:
        return "no curve"
    steps = np.array([_cell_value(row, f"timesteps_to_{_label(tau)}") for row in runs])
    cpu = np.array([_cell_value(row, f"cpu_seconds_to_{_label(tau)}") for row in runs])
    hit = np.isfinite(steps)
    seeds = f"({int(hit.sum())}/{len(runs)})"
    if not hit.any():
        return f"not reached {seeds}"
    cpu_hit = cpu[hit & np.isfinite(cpu)]
    cpu_text = f"{np.median(cpu_hit):,.1f} s" if cpu_hit.size else "n/a"
    return f"{np.median(steps[hit]):,.0f} / {cpu_text} {seeds}"


def threshold_table(
    games: Sequence[str], groups: Mapping[tuple, Sequence[dict[str, Any]]], algos: Sequence[str]
) -> list[str]:
    """The leaderboard's time-to-threshold section: one row per (game, algorithm) with finished runs
    (``groups[(game, algo)]``: their results), one column per threshold of :data:`THRESHOLDS_PCT`."""
    header = " | ".join(f"below {tau:g}%" for tau in THRESHOLDS_PCT)
    lines = [
        "## time to threshold",
        "",
        "Agent-steps / CPU-seconds of training until the exploitability first fell below each level (% of J*): the "
        "first learning-curve point whose exploitability % is below it (the point estimate; no interpolation, so "
        "an upper bound at the curve's resolution), the median over the seeds that reached it; (k/m) = k of the m "
        "seeds with a curve reached it. CPU-seconds: the training process's CPU time, the curve's evaluations "
        "excluded (fictitious play: included, as its own measurements).",
        "",
        f"| game | algorithm | {header} |",
        "|---|---|" + "---:|" * len(THRESHOLDS_PCT),
    ]
    for game in games:
        for algo in algos:
            group = groups.get((game, algo))
            if group:
                cells = " | ".join(_threshold_cell(group, tau) for tau in THRESHOLDS_PCT)
                lines.append(f"| {game} | {algo} | {cells} |")
    return [*lines, ""]
