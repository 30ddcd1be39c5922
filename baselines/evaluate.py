"""Score baselines or a saved SB3 model against the exact mean-field equilibrium.

Examples::

    python -m baselines.evaluate --policy mfg-expert --n-agents 2000 --episodes 5 --json report.json
    python -m baselines.evaluate --policy all --Q 10
    python -m baselines.evaluate --model runs/ppo-paper/ --episodes 10
    python -m baselines.evaluate --finite-n 2,5,10,50,200,1000
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from baselines import BASELINES, all_baselines, make_baseline
from minlqg_env.cli import add_game_arguments, game_from_args
from minlqg_env.evaluation import comparison_table, evaluate, finite_n_study


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.evaluate",
        description="Score population policies on the Min-LQG game: cost with a 95%% CI, choice distribution "
                    "against the equilibrium CDM, and exact exploitability (the cost gap to the best response "
                    "to the mean path the policy induces).",
    )
    who = p.add_mutually_exclusive_group()
    who.add_argument("--policy", default="mfg-expert", choices=[*sorted(BASELINES), "all"],
                     help="a baseline, or 'all' for every baseline in one table (default: %(default)s)")
    who.add_argument("--model", type=Path, default=None,
                     help="a saved stable-baselines3 model: a run directory of train.py or its model.zip")
    add_game_arguments(p)
    e = p.add_argument_group("evaluation")
    e.add_argument("--n-agents", type=int, default=2000, help="population size N (default: %(default)s)")
    e.add_argument("--n-steps", type=int, default=100,
                   help="steps per episode, dt = T / n_steps (default: %(default)s)")
    e.add_argument("--episodes", type=int, default=5, help="episodes; the CI is over episodes (default: %(default)s)")
    e.add_argument("--seed", type=int, default=0, help="seed of everything random (default: %(default)s)")
    e.add_argument("--finite-n", default=None, metavar="N1,N2,...",
                   help="instead: the finite-N study of the policy for these population sizes")
    e.add_argument("--json", type=Path, default=None, metavar="OUT", help="also write the report(s) as JSON")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        params = game_from_args(args)
    except ValueError as exc:
        parser.error(str(exc))
    if args.model is not None:
        from baselines import SB3Policy

        policies = {"model": SB3Policy.load(args.model)}
    elif args.policy == "all":
        policies = all_baselines(params)
    else:
        policies = {args.policy: make_baseline(args.policy, params)}
    progress = not args.no_progress
    if args.finite_n:
        try:
            sizes = [int(v) for v in args.finite_n.split(",")]
        except ValueError:
            parser.error(f"--finite-n takes comma-separated integers, got {args.finite_n!r}")
        out = {}
        for label, pol in policies.items():
            study = finite_n_study(pol, params, sizes, n_steps=args.n_steps, seed=args.seed, progress=progress)
            print(f"finite-N study of {label!r}\n{study}\n")
            out[label] = study.to_dict()
    else:
        reports = {}
        for label, pol in policies.items():
            reports[label] = evaluate(pol, params, n_agents=args.n_agents, n_steps=args.n_steps,
                                      episodes=args.episodes, seed=args.seed, name=label, progress=progress)
            print(reports[label], end="\n\n")
        if len(reports) > 1 and "mfg-expert" in reports:
            print(comparison_table(reports))
        out = {label: r.to_dict() for label, r in reports.items()}
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out if len(out) > 1 else next(iter(out.values())), indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
