"""Scoring a trained policy: every baseline on the same seeds, the headline numbers, ``report.json``.

* :func:`score` -- the evaluation reports of the policy, the MFG expert and the baselines, all with
  the same :func:`evaluation_settings`;
* :func:`summary` -- the policy's headline numbers (:data:`~minlqg_env.evaluation.METRIC_KEYS`: cost gap %
  and exploitability % of J*, the expert's cost on the same seeds) and whether the goal is met;
* :func:`score_and_report` -- both, the printed table, ``report.json`` and ``comparison.png``;
* :func:`run_settings` -- a saved run's own evaluation settings, with which ``minlqg-evaluate --model``
  and ``train.py --eval-only`` score it by default (and so reproduce its report).
"""

from __future__ import annotations

import importlib.util
import json
import os
import time
from pathlib import Path
from typing import Any

from minlqg_env.io import atomic_write_json, to_jsonable
from minlqg_env.params import MinLQGParams
from minlqg_env.training.config import TrainConfig
from minlqg_env.training.defaults import BASELINES, GOAL, REFERENCE
from minlqg_env.training.folders import partial_notice, report_status

__all__ = ["SETTING_FIELDS", "evaluation_settings", "run_settings", "score", "score_and_report", "summary"]


def score(
    policy: Any, label: str, config: TrainConfig, action_bound: float | None, *, progress: bool = True
) -> dict[str, Any]:
    """Evaluation reports of the trained policy and every baseline, on the same seeds (``config``'s), each
    relative to J* = the expert's cost (:func:`~minlqg_env.evaluation.relative_to`)."""
    from minlqg_env import mfg
    from minlqg_env.evaluation import evaluate, relative_to
    from minlqg_env.policies import MFGExpert, make_baseline

    params = config.game
    equilibrium = mfg.solve_equilibrium(params)
    expert = MFGExpert(params, equilibrium=equilibrium)
    policies: dict[str, Any] = {label: policy, REFERENCE: expert}
    if config.baselines:
        for name in BASELINES:
            policies[name] = make_baseline(name, params)
    settings = evaluation_settings(config)
    reports = {}
    for name, pol in policies.items():
        reports[name] = evaluate(
            pol,
            params=params,
            equilibrium=equilibrium,
            action_bound=action_bound,
            name=name,
            progress=progress,
            **settings,
        )
    return relative_to(reports, REFERENCE)


SETTING_FIELDS = {"episodes": "eval_episodes", "n_agents": "eval_agents", "seed": "eval_seed", "n_steps": "n_steps"}
""":func:`~minlqg_env.evaluation.evaluate`'s settings and the :class:`TrainConfig` field that holds each."""


def evaluation_settings(config: TrainConfig) -> dict[str, int]:
    """The settings every policy is scored with: :func:`~minlqg_env.evaluation.evaluate`'s ``episodes``,
    ``n_agents``, ``seed`` and ``n_steps`` (also the ``evaluation`` of ``report.json``)."""
    return {key: getattr(config, field) for key, field in SETTING_FIELDS.items()}


def _recorded_settings(folder: Path) -> tuple[dict[str, int], str]:
    """The evaluation settings a run recorded (``report.json``'s ``evaluation``, else ``config.json``'s
    ``train_config``; valid values only) and the file's name; ``({}, "")`` if it recorded none."""
    in_report = {k: k for k in SETTING_FIELDS}
    sources = {"report.json": ("evaluation", in_report), "config.json": ("train_config", SETTING_FIELDS)}
    for name, (section, names) in sources.items():
        try:
            recorded = json.loads((folder / name).read_text(encoding="utf-8")).get(section)
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(recorded, dict):
            valid = {k: f for k, f in names.items() if type(recorded.get(f)) is int}  # counts >= 1, a seed >= 0
            found = {k: recorded[f] for k, f in valid.items() if recorded[f] >= (0 if k == "seed" else 1)}
            if found:
                return found, name
    return {}, ""


def run_settings(model: str | Path, given: dict[str, int | None]) -> tuple[dict[str, int], str]:
    """The evaluation settings of the run ``model`` (a run folder or its ``model.zip``) for those of
    ``given`` (keys of :data:`SETTING_FIELDS`) that are ``None`` (not given on the command line), and
    the line that announces them (``""`` when none is used): the run's own settings, from its
    ``report.json`` (the settings its report was scored with), else its ``config.json``. Scored with
    them, on the same game and action bound, the run's report is reproduced digit for digit."""
    folder = Path(model) if Path(model).is_dir() else Path(model).parent
    recorded, source = _recorded_settings(folder)
    used = {k: v for k, v in recorded.items() if given.get(k) is None}
    if not used:
        return {}, ""
    order = ("n_agents", "n_steps", "episodes", "seed")
    listed = ", ".join(f"{k.replace('_', ' ')} {used[k]}" for k in order if k in used)
    return used, f"model {model}: the run's own evaluation settings ({source}): {listed}"


def summary(reports: dict[str, Any], label: str) -> dict[str, Any]:
    """The headline numbers of ``reports[label]`` (:data:`~minlqg_env.evaluation.METRIC_KEYS`, relative to
    J* = ``reports[REFERENCE].cost_mean``, the expert's cost on the same seeds) and whether the goal is met.

    The keys of earlier releases, ``expert_cost``, ``gap_to_expert`` and ``exploitability_over_expert_cost``
    (fractions), are now ``equilibrium_cost``, ``cost_gap_pct`` and ``exploitability_pct`` (percentages).
    """
    from minlqg_env.evaluation import relative_to

    r, ref = (relative_to(reports, REFERENCE)[key] for key in (label, REFERENCE))
    metrics = r.metrics()
    return {
        "policy": label,
        **metrics,
        "cost_ratio": r.cost_mean / ref.cost_mean,
        "expert_exploitability": ref.exploitability,
        "cdm": r.cdm.tolist(),
        "equilibrium_cdm": r.equilibrium_cdm.tolist(),
        "cdm_error": r.cdm_error,
        "goal": {
            "cost_within_5pct": bool(metrics["cost_gap_pct"] <= 100 * GOAL),
            "exploitability_under_5pct": bool(metrics["exploitability_pct"] < 100 * GOAL),
        },
    }


def _write_plot(reports: dict[str, Any], label: str, params: MinLQGParams, path: Path) -> None:
    """``comparison.png``, written to a temporary name and renamed (whole or absent)."""
    from minlqg_env.plots.training import plot_comparison

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        plot_comparison(reports, label, params, reference=REFERENCE).savefig(tmp, format="png")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _headline(summ: dict[str, Any], label: str) -> str:
    met = "met" if all(summ["goal"].values()) else "not met"
    return (
        f"{label}: cost {summ['cost_ratio']:.4f} x the expert's (cost gap {summ['cost_gap_pct']:+.2f}%), "
        f"exploitability {summ['exploitability_pct']:.2f}% of J* = {summ['equilibrium_cost']:.1f}, the expert's cost "
        f"(goal: both within {100 * GOAL:.0f}%: {met})"
    )


def score_and_report(
    config: TrainConfig,
    run_config: dict[str, Any],
    policy: Any,
    label: str,
    *,
    game_note: dict[str, Any],
    started: float,
    progress: bool = True,
    announce_game: bool = False,
) -> dict[str, Any]:
    """Score ``policy`` (as ``label``), print the table, write ``report.json`` (and ``comparison.png``) into
    ``config.run_folder``; return the report (JSON values).

    ``run_config`` is the run's ``config.json``; ``game_note`` says which game it is scored on (printed
    first when ``announce_game``); ``started`` is the ``time.perf_counter()`` of the run's start.
    """
    from minlqg_env.evaluation import comparison_table

    out = config.run_folder
    t_start = time.perf_counter()
    policy.name = label
    if announce_game:
        print(f"{label}: {game_note['message']}", flush=True)
    print(
        f"scoring {label} and the baselines: {config.eval_episodes} episodes of {config.eval_agents} agents, "
        f"seed {config.eval_seed}",
        flush=True,
    )
    reports = score(policy, label, config, action_bound=run_config.get("action_bound"), progress=progress)
    eval_seconds = time.perf_counter() - t_start
    table = comparison_table(reports, reference=REFERENCE)
    summ = summary(reports, label)
    print(f"\n{table}\n")
    print(_headline(summ, label))
    notice = partial_notice(run_config)  # an interrupted checkpoint: every report says so
    if notice:
        print(f"{label}: {notice}")
    evaluation = {**evaluation_settings(config), "seconds": round(eval_seconds, 1)}
    report = {
        **report_status(run_config),
        "config": run_config,
        "scored_game": {**game_note, "params": config.game.to_dict()},
        "summary": summ,
        "table": table,
        "evaluation": evaluation,
        "total_seconds": round(time.perf_counter() - started, 1),
        "reports": {k: r.to_dict() for k, r in reports.items()},
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "report.json", report)
    plotted = config.plot and importlib.util.find_spec("matplotlib") is not None
    if plotted:
        _write_plot(reports, label, config.game, out / "comparison.png")
    print(f"wrote {out / 'report.json'}" + (f" and {out / 'comparison.png'}" if plotted else ""))
    return to_jsonable(report)
