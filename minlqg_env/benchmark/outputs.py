"""The outputs of a sweep: ``results.csv``, ``marl_eval.json``, ``leaderboard.md``, ``curves.png`` and
``performance_profile.png``.

* ``results.csv`` -- one row per trial (:data:`~.trials.RESULT_COLUMNS`), failed ones included.
* ``marl_eval.json`` -- the finished trials as BenchMARL writes them for marl-eval
  (:mod:`~.marl_eval`: environment -> task -> algorithm -> seed -> step -> metrics);
* ``leaderboard.md`` -- per game and algorithm, over the seeds that finished (their number and the budget
  in agent-steps in every cell): the IQM of the
  exploitability and of the cost gap (``exploitability_pct`` and ``cost_gap_pct``, both in % of J*,
  the MFG expert's cost on the same evaluation seeds) with 95% bootstrap CIs
  (:func:`~.stats.stratified_bootstrap_ci`), the probability of
  improvement over the reference algorithm (lower exploitability is better,
  :func:`~.stats.probability_of_improvement`), the CDM error and wall time; then the baselines'
  rows for scale (scored on the same seeds in every trial) and an all-games aggregate (the IQM over
  every run) whose bootstrap is stratified by game; last, the time to threshold: per game and algorithm,
  the median agent-steps and CPU-seconds until the learning curve first fell below 5%, 2% and 1%, and how
  many seeds got there (:func:`~.thresholds.threshold_table`).
* ``curves.png`` -- exploitability against agent-steps per game, IQM across seeds with CI bands,
  one line per algorithm, log y (:func:`minlqg_env.plots.training.plot_sweep_curves`);
* ``performance_profile.png`` -- per algorithm, the fraction of its runs (every game and seed) whose
  exploitability is below tau, against tau on a log axis (:func:`~.stats.performance_profile`,
  :func:`minlqg_env.plots.training.plot_performance_profile`).

Every file is written atomically.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.benchmark.marl_eval import write_marl_eval_json
from minlqg_env.benchmark.stats import (
    iqm,
    performance_profile,
    probability_of_improvement,
    profile_thresholds,
    stratified_bootstrap_ci,
)
from minlqg_env.benchmark.thresholds import threshold_table
from minlqg_env.benchmark.trials import RESULT_COLUMNS
from minlqg_env.io import atomic_write_text

__all__ = [
    "MARL_EVAL_FILE",
    "PROFILE_FILE",
    "curve_bands",
    "leaderboard",
    "performance_profiles",
    "write_curves_png",
    "write_outputs",
    "write_performance_profile_png",
    "write_results_csv",
]

BASELINE_ROWS = ("mfg-expert", "greedy-lqr", "lqr-commit", "zero", "random")
MARL_EVAL_FILE = "marl_eval.json"
PROFILE_FILE = "performance_profile.png"


def write_results_csv(results: Sequence[dict[str, Any]], path: Path) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=RESULT_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(r["row"] for r in results)
    atomic_write_text(path, buf.getvalue())


def _ok(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in results if r["row"]["status"] == "ok"]


def _by(results: Sequence[dict[str, Any]], *keys: str) -> dict[tuple, list[dict[str, Any]]]:
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault(tuple(r["row"][k] for k in keys), []).append(r)
    return groups


def _ci_cell(scores: Sequence[Sequence[float]], seed: int) -> str:
    point, low, high = stratified_bootstrap_ci(scores, iqm, seed=seed)
    return f"{point:.2f} [{low:.2f}, {high:.2f}]"


def _scores(group: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([float(r["row"][key]) for r in group])


def _budget(group: Sequence[dict[str, Any]]) -> str:
    """The runs' budget in agent-steps: ``400`` when they share it, else ``300-400``."""
    steps = sorted({int(r["row"]["timesteps"]) for r in group})
    return f"{steps[0]:,}" if len(steps) == 1 else f"{steps[0]:,}-{steps[-1]:,}"


def _game_table(game: str, groups: dict[tuple, list], algos: list[str], reference: str, seed: int) -> list[str]:
    lines = [
        f"## {game}",
        "",
        f"| algorithm | seeds | exploitability % IQM [95% CI] | cost gap % IQM [95% CI] | P(better than {reference}) "
        "| CDM error (mean) | wall time (mean) | agent-steps |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    ref = groups.get((game, reference))
    for algo in algos:
        group = groups.get((game, algo))
        if not group:
            lines.append(f"| {algo} | 0 | (no finished seed) | | | | | |")
            continue
        expl, gap = _scores(group, "exploitability_pct"), _scores(group, "cost_gap_pct")
        poi = "(reference)" if algo == reference else "n/a"
        if ref and algo != reference:
            poi = f"{probability_of_improvement([expl], [_scores(ref, 'exploitability_pct')]):.2f}"
        lines.append(
            f"| {algo} | {len(group)} | {_ci_cell([expl], seed)} | {_ci_cell([gap], seed)} | {poi} "
            f"| {np.mean(_scores(group, 'cdm_error')):.3f} | {np.mean(_scores(group, 'wall_seconds')):.0f} s "
            f"| {_budget(group)} |"
        )
    baselines = next(iter(r["baselines"] for rs in groups.values() for r in rs if r["row"]["game"] == game), {})
    for name in BASELINE_ROWS:
        if name in baselines:
            b = baselines[name]
            lines.append(
                f"| *{name}* (baseline) | - | {b['exploitability_pct']:.2f} | {b['cost_gap_pct']:+.2f} | | "
                f"{b['cdm_error']:.3f} | | |"
            )
    return [*lines, ""]


def _aggregate(games: list[str], groups: dict[tuple, list], algos: list[str], reference: str, seed: int) -> list[str]:
    lines = [
        "## all games",
        "",
        "IQM over every (game, seed) run of the algorithm; the bootstrap resamples seeds within each game. "
        f"The fraction of runs below each exploitability level: {PROFILE_FILE}.",
        "",
        f"| algorithm | games | exploitability % IQM [95% CI] | cost gap % IQM [95% CI] | P(better than {reference}) "
        "| runs | agent-steps |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for algo in algos:
        played = [g for g in games if groups.get((g, algo))]
        if not played:
            continue
        expl = [_scores(groups[(g, algo)], "exploitability_pct") for g in played]
        gap = [_scores(groups[(g, algo)], "cost_gap_pct") for g in played]
        shared = [g for g in played if groups.get((g, reference))]
        poi = "(reference)" if algo == reference else "n/a"
        if algo != reference and shared:
            cand = [_scores(groups[(g, algo)], "exploitability_pct") for g in shared]
            refs = [_scores(groups[(g, reference)], "exploitability_pct") for g in shared]
            poi = f"{probability_of_improvement(cand, refs):.2f}"
        runs = [r for g in played for r in groups[(g, algo)]]
        lines.append(
            f"| {algo} | {len(played)} | {_ci_cell(expl, seed)} | {_ci_cell(gap, seed)} | {poi} | {len(runs)} "
            f"| {_budget(runs)} |"
        )
    return [*lines, ""]


def leaderboard(results: Sequence[dict[str, Any]], reference: str, *, command: str = "", seed: int = 0) -> str:
    """The Markdown leaderboard of ``results`` (see the module docstring)."""
    ok = _ok(results)
    games = list(dict.fromkeys(r["row"]["game"] for r in results))
    algos = list(dict.fromkeys(r["row"]["algorithm"] for r in results))
    groups = _by(ok, "game", "algorithm")
    failed = len(results) - len(ok)
    lines = [
        "# Benchmark leaderboard",
        "",
        f"{len(ok)} of {len(results)} trial(s) finished"
        + (f", {failed} failed (see results.csv)" if failed else "")
        + ". Exploitability % and cost gap % are in % of J*, the equilibrium cost (the MFG expert's cost on the "
        "same evaluation seeds; docs/model.md); IQM = "
        "interquartile mean over seeds (the mean below four seeds); 95% percentile bootstrap CIs over seeds "
        f"(2000 resamples); P(better than {reference}) = probability that a run of the algorithm is less "
        f"exploitable than a run of {reference} (0.5 = a toss-up); seeds = the seeds that finished; agent-steps = "
        "each run's budget (the environment steps of one agent, summed over agents and episodes).",
        "",
    ]
    if command:
        lines += [f"Command: `{command}`", ""]
    for game in games:
        lines += _game_table(game, groups, algos, reference, seed)
    if len(games) > 1:
        lines += _aggregate(games, groups, algos, reference, seed)
    lines += threshold_table(games, groups, algos)
    return "\n".join(lines)


def curve_bands(results: Sequence[dict[str, Any]], seed: int = 0) -> dict[str, dict[str, tuple]]:
    """``{game: {algo: (timesteps, iqm, low, high)}}`` of ``exploitability_pct`` (% of J*, the expert's
    cost) over seeds, at the evaluation points the seeds share (each seed's curve interpolated
    onto the first seed's points)."""
    bands: dict[str, dict[str, tuple]] = {}
    for (game, algo), group in _by(_ok(results), "game", "algorithm").items():
        curves = [r["curve"] for r in group if r["curve"]]
        if not curves:
            continue
        t = np.array([row["timesteps"] for row in curves[0]])
        values = np.array(
            [np.interp(t, [row["timesteps"] for row in c], [row["exploitability_pct"] for row in c]) for c in curves]
        )
        cis = [stratified_bootstrap_ci([values[:, j]], iqm, seed=seed, n_resamples=500) for j in range(t.size)]
        point, low, high = (np.array(col) for col in zip(*cis, strict=True))
        bands.setdefault(game, {})[algo] = (t, point, low, high)
    return bands


def _save_png(figure: Any, path: Path) -> None:
    """Save ``figure`` to ``path`` atomically (a temporary name, then renamed)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        figure.savefig(tmp, format="png")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_curves_png(results: Sequence[dict[str, Any]], path: Path, seed: int = 0) -> bool:
    """``curves.png`` (atomically); ``False`` if no trial has a curve or matplotlib is missing."""
    bands = curve_bands(results, seed=seed)
    if not bands or importlib.util.find_spec("matplotlib") is None:
        return False
    from minlqg_env.plots.training import plot_sweep_curves

    _save_png(plot_sweep_curves(bands), path)
    return True


def performance_profiles(results: Sequence[dict[str, Any]], num: int = 200) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{algo: (taus, P(tau))}``: the fraction of the algorithm's finished runs (every game and seed) whose
    ``exploitability_pct`` is below tau (:func:`~.stats.performance_profile`), on thresholds shared by every
    algorithm, log-spaced over all the runs' values (:func:`~.stats.profile_thresholds`)."""
    groups = _by(_ok(results), "algorithm")
    if not groups:
        return {}
    taus = profile_thresholds(np.concatenate([_scores(g, "exploitability_pct") for g in groups.values()]), num=num)
    return {algo: (taus, performance_profile(_scores(g, "exploitability_pct"), taus)) for (algo,), g in groups.items()}


def write_performance_profile_png(results: Sequence[dict[str, Any]], path: Path) -> bool:
    """``performance_profile.png`` (atomically); ``False`` if no trial finished or matplotlib is missing."""
    profiles = performance_profiles(results)
    if not profiles or importlib.util.find_spec("matplotlib") is None:
        return False
    from minlqg_env.plots.training import plot_performance_profile

    runs = ", ".join(f"{algo}: {len(g)}" for (algo,), g in _by(_ok(results), "algorithm").items())
    _save_png(plot_performance_profile(profiles, title=f"performance profile (runs: {runs})"), path)
    return True


def write_outputs(results: Sequence[dict[str, Any]], out: Path, reference: str, command: str = "") -> list[Path]:
    """Write ``results.csv``, ``marl_eval.json``, ``leaderboard.md``, ``curves.png`` and
    ``performance_profile.png`` into ``out``; return the paths written."""
    out = Path(out)
    write_results_csv(results, out / "results.csv")
    write_marl_eval_json(results, out / MARL_EVAL_FILE)
    atomic_write_text(out / "leaderboard.md", leaderboard(results, reference, command=command) + "\n")
    written = [out / "results.csv", out / MARL_EVAL_FILE, out / "leaderboard.md"]
    if write_curves_png(results, out / "curves.png"):
        written.append(out / "curves.png")
    if write_performance_profile_png(results, out / PROFILE_FILE):
        written.append(out / PROFILE_FILE)
    return written
