"""``minlqg-evaluate`` (or ``python -m baselines.evaluate``): score baselines, a saved SB3 model or
a saved policy of ``minlqg-learn`` against the exact mean-field equilibrium.

Examples::

    python -m baselines.evaluate --policy mfg-expert --n-agents 2000 --episodes 5 --json report.json
    python -m baselines.evaluate --policy all --Q 10
    python -m baselines.evaluate --model runs/ppo-paper-seed0/ --episodes 10
    python -m baselines.evaluate --finite-n 2,5,10,50,200,1000
    minlqg-evaluate --model runs/learn/distilled    # minlqg-learn --distill's network (a policy.json folder)

A saved model is scored on the game it was trained on (its ``config.json`` records it), with its
action bound and, by default, with the run's own evaluation settings (episodes, agents, steps and
seed, from its ``report.json``, else its ``config.json``), beside the MFG expert on the same seeds:
it reproduces the run's report. Options on the command line override them; game options score it
on another game, and the printed output and the JSON (``"scored_game"``) say so. Every policy is
scored beside the expert, whose cost is J*: exploitability % and cost gap % are in % of J*
(docs/model.md). Every option is checked before any work.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from minlqg_env.commands.arguments import (
    command_parser,
    int_list,
    interruptible,
    positive_int,
    seed,
    writable_file_problem,
)
from minlqg_env.commands.game_options import (
    add_game_arguments,
    game_error,
    game_from_args,
    policy_game_problem,
    scoring_game,
)
from minlqg_env.commands.runs import one_line
from minlqg_env.io import atomic_write_json
from minlqg_env.training.folders import partial_notice, report_status

__all__ = ["build_parser", "main"]

PROG = ("minlqg-evaluate", "python -m baselines.evaluate")
DEFAULTS = {"n_agents": 2000, "n_steps": 100, "episodes": 5, "seed": 0}
"""The evaluation settings without a ``--model`` run (or a run that records none)."""
REFERENCE = "mfg-expert"


def build_parser() -> argparse.ArgumentParser:
    from minlqg_env.policies import BASELINES

    p = command_parser(
        PROG,
        "Score population policies on the Min-LQG game: cost with a 95% CI, choice distribution "
        "against the equilibrium CDM, and exact exploitability (the cost gap to the best response to the mean "
        "path the policy induces).",
    )
    who = p.add_mutually_exclusive_group()
    who.add_argument(
        "--policy",
        default="mfg-expert",
        choices=[*sorted(BASELINES), "all"],
        help="a baseline, or 'all' for every baseline in one table",
    )
    who.add_argument(
        "--model",
        type=Path,
        help="a saved model: a run directory of train.py or its model.zip, or a policy folder of minlqg-learn "
        "(its policy.json, e.g. OUT/distilled); scored on its own game unless game options are given",
    )
    add_game_arguments(p)
    e = p.add_argument_group("evaluation")
    run = " (default: a --model run's own, else %s)"
    e.add_argument("--n-agents", type=positive_int, help="population size N" + run % DEFAULTS["n_agents"])
    e.add_argument(
        "--n-steps", type=positive_int, help="steps per episode, dt = T / n_steps" + run % DEFAULTS["n_steps"]
    )
    e.add_argument(
        "--episodes", type=positive_int, help="episodes; the CI is over episodes" + run % DEFAULTS["episodes"]
    )
    e.add_argument("--seed", type=seed, help="seed of everything random" + run % DEFAULTS["seed"])
    e.add_argument("--eval-seed", type=seed, help="the same as --seed (train.py's name for it; default: --seed's)")
    e.add_argument(
        "--finite-n", type=int_list(), help="instead: the finite-N study of the policy for these population sizes"
    )
    e.add_argument("--json", type=Path, metavar="OUT", help="also write the report(s) as JSON")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _policies(parser: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[dict[str, Any], Any, dict]:
    """``(policies by label, game, note on the game)``, every problem a ``parser.error``."""
    from minlqg_env.policies import all_baselines, make_baseline

    if args.model is None:
        try:
            params = game_from_args(args)
        except ValueError as exc:
            parser.error(game_error(exc))
        _require_solvable(parser, params)
        if args.policy == "all":
            return all_baselines(params), params, {}
        return {args.policy: make_baseline(args.policy, params)}, params, {}
    try:
        policy = _load_model(args.model)
    except (OSError, ValueError) as exc:
        parser.error(f"--model: {one_line(exc)}")
    try:
        params, note = scoring_game(args, getattr(policy, "params", None))
    except ValueError as exc:
        parser.error(game_error(exc))
    problem = policy_game_problem(policy, params)
    if problem:
        parser.error(problem)
    _require_solvable(parser, params)
    return {"model": policy}, params, note


def _require_solvable(parser: argparse.ArgumentParser, params: Any) -> None:
    """Every report scores against the exact equilibrium: a game breaking Assumption 1 is a ``parser.error``."""
    from minlqg_env.mfg.best_response import require_assumption1

    try:
        for s, agent_type in enumerate(params.types):
            require_assumption1(agent_type, s)
    except ValueError as exc:
        parser.error(game_error(exc))


def _load_model(path: Path) -> Any:
    """The policy saved at ``path``: a folder holding a ``policy.json`` of this package (a policy of
    ``minlqg-learn``, e.g. its ``distilled/`` network, loaded by :func:`minlqg_env.policies.load_policy`),
    else an SB3 run (a run folder of ``train.py`` or its ``model.zip``)."""
    from minlqg_env.policies.files import POLICY_FILE

    if (path / POLICY_FILE).is_file():
        from minlqg_env.policies import load_policy

        return load_policy(path)
    from minlqg_env.integrations.sb3 import SB3Policy

    return SB3Policy.load(path)


def _settings(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, int]:
    """``evaluate``'s ``n_agents``, ``n_steps``, ``episodes`` and ``seed``: the command line's, else the
    ``--model`` run's own (:func:`~minlqg_env.training.scoring.run_settings`, announced), else :data:`DEFAULTS`."""
    from minlqg_env.training.scoring import run_settings

    if args.finite_n:  # the study sets each size's population and episodes itself
        import inspect

        from minlqg_env.evaluation import finite_n_study

        study = {k: v.default for k, v in inspect.signature(finite_n_study).parameters.items()}
        for name in ("n_agents", "episodes"):
            if getattr(args, name) is not None:
                parser.error(
                    f"--{name.replace('_', '-')}: not with --finite-n (the population sizes are --finite-n's, and "
                    f"each size N runs max({study['min_episodes']}, {study['agents_per_size']} // N) episodes)"
                )
    if None not in (args.seed, args.eval_seed) and args.seed != args.eval_seed:
        parser.error(f"--seed {args.seed} and --eval-seed {args.eval_seed} contradict each other: give one")
    given = {"n_agents": args.n_agents, "n_steps": args.n_steps, "episodes": args.episodes}
    given["seed"] = args.eval_seed if args.seed is None else args.seed
    used, line = run_settings(args.model, given) if args.model is not None else ({}, "")
    if line:
        print(line, flush=True)
    return {k: v if v is not None else used.get(k, DEFAULTS[k]) for k, v in given.items()}


def _evaluate_all(
    args: argparse.Namespace, policies: dict[str, Any], params: Any, note: dict, settings: dict[str, int]
) -> dict[str, Any]:
    from minlqg_env.evaluation import comparison_table, evaluate, finite_n_study, relative_to
    from minlqg_env.policies import make_baseline

    progress = not args.no_progress
    out: dict[str, Any] = {}
    bound = getattr(policies["model"], "action_bound", None) if "model" in policies else None  # as train.py scores
    if args.finite_n:
        for label, pol in policies.items():
            out[label] = finite_n_study(
                pol,
                params,
                args.finite_n,
                n_steps=settings["n_steps"],
                seed=settings["seed"],
                action_bound=bound,
                progress=progress,
            )
            print(f"finite-N study of {label!r}\n{out[label]}\n")
        return {label: r.to_dict() for label, r in out.items()}
    scored = dict(policies) if REFERENCE in policies else {**policies, REFERENCE: make_baseline(REFERENCE, params)}
    for label, pol in scored.items():
        out[label] = evaluate(pol, params, action_bound=bound, name=label, progress=progress, **settings)
    out = relative_to(out, REFERENCE)  # J* = the expert's cost on the same seeds
    for report in out.values():
        print(report, end="\n\n")
    print(comparison_table(out, REFERENCE))
    result = {label: out[label].to_dict() for label in policies}
    if note:
        result["model"]["scored_game"] = {**note, "params": params.to_dict()}
    return result


@interruptible(PROG)
def main(argv: list[str] | None = None) -> int:
    """Check every option, score, print, write ``--json``; return the exit code (0; 130 on Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.json is not None:
        problem = writable_file_problem(args.json, "--json")
        if problem:
            parser.error(problem)
    try:
        settings = _settings(parser, args)
        policies, params, note = _policies(parser, args)
        if note:
            print(f"model {args.model}: {note['message']}", flush=True)
        out = _evaluate_all(args, policies, params, note, settings)
        if hasattr(policies.get("model"), "config"):  # an SB3 run's interrupted checkpoint: the report says so
            out["model"].update(report_status(policies["model"].config))
            if partial_notice(policies["model"].config):
                print(f"model {args.model}: {partial_notice(policies['model'].config)}", flush=True)
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; nothing was written", file=sys.stderr, flush=True)
        return 130
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(args.json, out if len(out) > 1 else next(iter(out.values())))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":  # python -m minlqg_env.commands.evaluate: Ctrl-C handed back to main (minlqg_launch)
    import minlqg_launch  # not `from ... import run`: the module may have its own run

    sys.exit(minlqg_launch.run(main, "python -m minlqg_env.commands.evaluate"))
