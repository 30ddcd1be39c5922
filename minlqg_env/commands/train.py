"""``minlqg-train`` (or ``python train.py``): train an RL population policy with stable-baselines3
and score it against the exact equilibrium -- the command-line shell of :mod:`minlqg_env.training`.

It parses the options, builds a :class:`~minlqg_env.training.TrainConfig` and calls
:func:`minlqg_env.training.train` (which trains PPO with parameter sharing on the paper's game by
default, about ten minutes on a 2-core CPU, reproducibly; see that package for the run folder's
files). Every option is checked before any work or file write (one ``error:`` line, exit code 2);
a folder that holds a finished run is never replaced without ``--overwrite``; Ctrl-C keeps a
consistent checkpoint, prints one line saying what was kept and exits with code 130, and the same
command with ``--resume`` continues it (every report of a checkpoint says it is partial).

Examples::

    python train.py                                  # PPO on the paper's game, Q = 0.1
    python train.py --Q 10 --algo sac                # the strongly coupled game, SAC
    python train.py --game runs/ppo-paper-seed0/game.toml --seed 1   # re-train on exactly a run's game
    python train.py --eval-only --model runs/ppo-paper-seed0 --out runs/ppo-paper-seed0-rescored  # its own settings
    python train.py --Q 10 --algo sac --resume       # continue that run after a Ctrl-C

The names this module exported before 0.2.0 (``ALGOS``, ``DEFAULTS``, ``make_model``, ...) still
resolve, with a ``DeprecationWarning``, until 0.3.0: import them from :mod:`minlqg_env.training`.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from minlqg_env import training
from minlqg_env.commands import game_options
from minlqg_env.commands.arguments import command_parser, device_problem, given_options, interruptible, prog_name
from minlqg_env.commands.train_options import (
    add_algorithm_arguments,
    add_environment_arguments,
    add_output_arguments,
    show_algorithm_defaults,
)
from minlqg_env.io import one_line
from minlqg_env.training.defaults import OVERRIDABLE
from minlqg_env.training.folders import report_problem
from minlqg_env.training.run import PROG, folder_problem

__all__ = ["build_parser", "config_from_args", "hyperparameter_overrides", "main", "run"]


def build_parser() -> argparse.ArgumentParser:
    p = command_parser(
        PROG,
        "Train an SB3 population policy (parameter sharing) on the Min-LQG game and score it, with "
        "every baseline, against the exact mean-field equilibrium. Every option is checked before any work; a "
        "finished run is never replaced without --overwrite; Ctrl-C keeps a consistent checkpoint (exit 130), which "
        "the same command with --resume continues.",
    )
    add_algorithm_arguments(p)
    game_options.add_game_arguments(p)
    add_environment_arguments(p)
    add_output_arguments(p)
    show_algorithm_defaults(p)
    return p


def hyperparameter_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The hyperparameters given on the command line (``--learning-rate`` ...), budget included, by key."""
    return {key: getattr(args, key) for key in OVERRIDABLE if getattr(args, key, None) is not None}


_SAME_NAME = (
    *("seed", "n_agents", "copies", "n_steps", "state_scale", "mean_scale", "action_bound", "max_train_minutes"),
    *("eval_episodes", "eval_agents", "eval_seed", "eval_freq", "curve_agents", "curve_episodes", "out", "name"),
    *("overwrite", "resume", "device", "threads", "verbose"),
)
"""The options whose :class:`~minlqg_env.training.TrainConfig` field has the same name."""


def config_from_args(args: argparse.Namespace, params: Any, argv: list[str], **fields: Any) -> training.TrainConfig:
    """The :class:`~minlqg_env.training.TrainConfig` of parsed options (the game ``params`` already built)."""
    hp = hyperparameter_overrides(args)
    values = {key: getattr(args, key) for key in _SAME_NAME}
    values.update(
        algorithm=args.algo, game=params, game_name=game_options.game_tag(args), timesteps=hp.pop("timesteps", None)
    )
    values.update(hyperparameters=hp, baselines=not args.no_baselines, plot=not args.no_plot)
    values.update(command=(prog_name(*PROG), *argv))
    return training.TrainConfig(**{**values, **fields})


def _interrupted(message: str) -> None:
    """Ctrl-C: one line on stderr saying what was kept, exit code 130."""
    print(f"{prog_name(*PROG)}: {message}", file=sys.stderr, flush=True)
    raise SystemExit(130)


def _plan_eval_only(parser: argparse.ArgumentParser, args: argparse.Namespace, argv: list[str]) -> tuple:
    """``--eval-only --model RUN``: the run's game and own evaluation settings (as ``minlqg-evaluate --model``)."""
    from minlqg_env.integrations.sb3 import SB3Policy
    from minlqg_env.training.scoring import SETTING_FIELDS, run_settings

    given = given_options(parser, argv, SETTING_FIELDS.values())
    try:
        policy = SB3Policy.load(args.model, device=args.device)
    except (OSError, ValueError) as exc:
        parser.error(f"--model: {one_line(exc)}")
    try:
        params, note = game_options.scoring_game(args, policy.params)
    except ValueError as exc:
        parser.error(game_options.game_error(exc))
    problem = game_options.policy_game_problem(policy, params)
    if problem:
        parser.error(problem)
    out = Path(args.out or (args.model if Path(args.model).is_dir() else Path(args.model).parent))
    problem = report_problem(out, args.overwrite, "--out" if args.out else "the model's folder")
    if problem:
        parser.error(problem)
    algo = policy.config.get("algo")
    own, line = run_settings(args.model, {key: given[field] for key, field in SETTING_FIELDS.items()})
    fields = {SETTING_FIELDS[key]: value for key, value in own.items()}
    fields.update(algorithm=algo if algo in training.ALGOS else "ppo", out=str(out))
    config = config_from_args(args, params, argv, **fields)
    if line:
        print(line, flush=True)
    return config, policy, note


def _plan(parser: argparse.ArgumentParser, args: argparse.Namespace, argv: list[str]) -> tuple:
    """Every check, before any work or file write: a problem is one ``parser.error`` line (exit 2)."""
    if args.eval_only and args.model is None:
        parser.error("--eval-only needs --model PATH (a run directory or its model.zip)")
    if args.model is not None and not args.eval_only:
        parser.error("--model is only used with --eval-only")
    if args.resume and (args.eval_only or args.overwrite):
        parser.error(
            f"--resume continues an interrupted training: not with {'--eval-only' if args.eval_only else '--overwrite'}"
        )
    problem = device_problem(args.device)
    if problem:
        parser.error(problem)
    if args.eval_only:
        return _plan_eval_only(parser, args, argv)
    try:
        training.hyperparameters(args.algo, hyperparameter_overrides(args))
    except ValueError as exc:
        parser.error(str(exc))
    try:
        params = game_options.game_from_args(args)
    except ValueError as exc:
        parser.error(game_options.game_error(exc))
    try:
        config = config_from_args(args, params, argv)
    except (TypeError, ValueError) as exc:
        parser.error(one_line(exc))
    problem = folder_problem(config)
    if problem:
        parser.error(problem)
    return config, None, None


def _score_only(
    config: training.TrainConfig, policy: Any, note: dict[str, Any], started: float, progress: bool
) -> dict:
    from minlqg_env.training.scoring import score_and_report

    label = f"{policy.config.get('algo', 'sb3')} (trained)"
    try:
        return score_and_report(
            config, policy.config, policy, label, game_note=note, started=started, progress=progress, announce_game=True
        )
    except KeyboardInterrupt:
        _interrupted("interrupted while scoring; nothing was written")
        raise  # unreachable


def run(argv: list[str] | None = None) -> dict[str, Any]:
    """Check every option, train (unless ``--eval-only``), score, print the table, write ``report.json``; return it.

    A bad option exits with code 2 (``SystemExit``), Ctrl-C with code 130.
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    try:
        config, policy, note = _plan(parser, args, argv)
        from minlqg_env.integrations.sb3 import torch

        torch.set_num_threads(args.threads)
    except KeyboardInterrupt:
        _interrupted("interrupted before anything was written")
    if policy is not None:
        return _score_only(config, policy, note, started, not args.no_progress)
    try:
        return training.train(config, progress=not args.no_progress).report
    except KeyboardInterrupt as exc:
        _interrupted(getattr(exc, "message", None) or "interrupted; nothing was kept")
        raise  # unreachable


@interruptible(PROG, "interrupted before anything was written")
def main(argv: list[str] | None = None) -> int:
    """The command: :func:`run`, then exit code 0 (the console entry ``minlqg-train``); 130 on Ctrl-C."""
    run(argv)
    return 0


_MOVED = {
    "ALGOS": "minlqg_env.training.defaults",
    "DEFAULTS": "minlqg_env.training.defaults",
    "GOAL": "minlqg_env.training.defaults",
    "REFERENCE": "minlqg_env.training.defaults",
    "PlannedLinearSchedule": "minlqg_env.training.models",
    "make_model": "minlqg_env.training.models",
    "training_callback": "minlqg_env.training.models",
    "game_from_args": "minlqg_env.commands.game_options",
    "game_overrides": "minlqg_env.commands.game_options",
    "game_tag": "minlqg_env.commands.game_options",
}


def _old_hyperparameters(args: argparse.Namespace) -> dict[str, Any]:
    """The algorithm's defaults with the command line's overrides (the pre-0.2.0 ``hyperparameters(args)``)."""
    return training.hyperparameters(args.algo, hyperparameter_overrides(args))


def __getattr__(name: str) -> Any:
    """The names moved to :mod:`minlqg_env.training` in 0.2.0, with a ``DeprecationWarning`` (removed in 0.3.0)."""
    import importlib

    if name == "hyperparameters":
        home, value = "minlqg_env.training (hyperparameters(algo, overrides))", _old_hyperparameters
    elif name in _MOVED:
        home = _MOVED[name]
        value = getattr(importlib.import_module(home), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"minlqg_env.commands.train.{name} is deprecated since 0.2.0 and will be removed in 0.3.0; "
        f"import it from {home} instead",
        DeprecationWarning,
        stacklevel=2,
    )
    return value


if __name__ == "__main__":  # python -m: Ctrl-C handed back to main (not `from minlqg_launch import run`: see run)
    import minlqg_launch

    sys.exit(minlqg_launch.run(main, "python -m minlqg_env.commands.train"))
