"""``minlqg-learn`` (or ``python -m minlqg_env.learning``): learn the equilibrium by fictitious play.

Examples::

    python -m minlqg_env.learning --best-response exact --iterations 10 --Q 10 --out runs/fp-q10
    minlqg-learn --preset paper-q10 --scheme best-response        # plain best-response iteration
    minlqg-learn --Q 25 --initial destination-1                   # start from everyone steering to p_2
    minlqg-learn --best-response ppo --timesteps 200000 --iterations 5

It runs :func:`minlqg_env.learning.fictitious_play` and writes into ``--out``:
``history.csv`` (one row per iteration: exploitability, CDM, cost, ...), ``report.json`` (the
game, the configuration, the history and the last evaluation), ``curves.png``
(:func:`minlqg_env.plots.learning.plot_learning`, when matplotlib is installed) and ``policy/``
(the final population policy; :func:`minlqg_env.learning.load_policy` reads it back); with
``--distill`` also ``distilled/``, the final mixture distilled into one network
(:func:`minlqg_env.learning.distill.distill`), scored on the last iteration's episodes.

Every option is checked before any work (one ``error:`` line, exit code 2); a folder that holds a
finished run is replaced only with ``--overwrite``; the run is built in a hidden sibling folder
and renamed into place when complete, each file written atomically; Ctrl-C writes nothing and
exits with code 130.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import inspect
import io
import json
import sys
import time
from pathlib import Path
from typing import Any

from minlqg_env.commands.arguments import (
    ArgType,
    command_parser,
    int_list,
    interruptible,
    positive_float,
    positive_int,
    seed,
    unit_interval,
)
from minlqg_env.commands.game_options import add_game_arguments, game_error, game_from_args, game_tag
from minlqg_env.io import atomic_write_json, atomic_write_text, one_line
from minlqg_env.training.defaults import ALGOS
from minlqg_env.training.folders import StagedRun, run_folder_problem
from minlqg_env.validation import real_number

__all__ = ["build_parser", "main"]

PROG = ("minlqg-learn", "python -m minlqg_env.learning")
RL_TIMESTEPS = 200_000
"""The default of ``--timesteps``: :class:`minlqg_env.learning.rl.RLOracle`'s (a test checks they agree)."""
LR_SCHEDULES = ("continued", "restarted")
"""The choices of ``--lr-schedule``: :data:`minlqg_env.learning.rl.LR_SCHEDULES` (a test checks they agree;
not imported, the RL module needs stable-baselines3), the first the default."""


def _at_least_one(value: float) -> float:
    value = real_number("value", value)  # finite
    if value < 1.0:
        raise ValueError("value must be >= 1")
    return value


growth_factor = ArgType("FLOAT>=1", "a finite number >= 1", float, _at_least_one)
_RL = ", ".join(ALGOS)  # the RL oracles (minlqg_env.learning.oracles.RL_ALGOS)
_LAZY = {
    "ORACLE_CHOICES": ("minlqg_env.learning.oracles", "ORACLES"),
    "SCHEME_CHOICES": ("minlqg_env.learning", "SCHEMES"),
}


def __getattr__(name: str) -> Any:
    """``ORACLE_CHOICES`` ("exact" and the RL oracles) and ``SCHEME_CHOICES``, imported when asked: the
    learning library is imported inside :func:`main`, where Ctrl-C is one line (:func:`interruptible`)."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    module, attribute = _LAZY[name]
    return getattr(importlib.import_module(module), attribute)


def _add_rl_oracle_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the RL best-response oracles (``--best-response ppo|sac|td3``), and ``--threads``."""
    r = p.add_argument_group("RL best responses")
    r.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        help=f"RL oracles: agent-steps per iteration (default: {RL_TIMESTEPS:,}, RLOracle's)",
    )
    r.add_argument(
        "--no-warm-start",
        action="store_true",
        help="RL oracles: train every best response from a new model, not from a copy of the previous one",
    )
    r.add_argument(
        "--lr-schedule",
        choices=LR_SCHEDULES,
        default=None,
        help="RL oracles: continued (default: a warm start goes on with the model's learning-rate decay, which "
        "spans all its calls) or restarted (every call its own linear decay from the peak, PPO 5e-4 -> 0)",
    )
    r.add_argument(
        "--later-peak",
        type=positive_float,
        default=None,
        help="--lr-schedule restarted: the learning rate at the start of every call after the first (default: its "
        "peak, PPO 5e-4)",
    )
    r.add_argument(
        "--budget-growth",
        type=growth_factor,
        default=None,
        help="RL oracles: call c (0-based) trains round(timesteps * G**c) agent-steps, rounded up to whole "
        "rollouts (default 1: timesteps every call)",
    )
    r.add_argument(
        "--observe-mean",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="RL oracles: whether the learned policies see the mean xbar (default yes; --no-observe-mean: "
        "policies of (t, x) only, the input of a best response to a fixed mean path)",
    )
    r.add_argument(
        "--threads",
        type=positive_int,
        default=1,
        help="torch threads of the RL oracles and --distill (1 is the fastest on a small CPU)",
    )


def build_parser() -> argparse.ArgumentParser:
    from minlqg_env.learning.distill import distill
    from minlqg_env.learning.fictitious_play import SCHEMES
    from minlqg_env.learning.oracles import ORACLES

    p = command_parser(
        PROG,
        "Learn the Min-LQG mean-field equilibrium by fictitious play (or plain / damped best-response "
        "iteration) with exact or RL best responses, measuring the exploitability of the population every iteration.",
    )
    add_game_arguments(p)
    g = p.add_argument_group("learning")
    g.add_argument("--best-response", choices=ORACLES, default="exact", help="the best-response oracle")
    g.add_argument(
        "--scheme",
        choices=SCHEMES,
        default="adaptive",
        help="how the population is updated: adaptive (Kesten's step: best-response iteration until the mean "
        "path oscillates, then averaging), fictitious-play (the uniform average), best-response, damped",
    )
    g.add_argument("--damping", type=unit_interval, default=0.5, help="weight of the new best response (damped)")
    g.add_argument("--iterations", type=positive_int, default=30, help="best responses to compute")
    g.add_argument(
        "--initial",
        default="zero",
        metavar="zero|destination-J",
        help="the first population: zero control, or everyone steering to destination J (0-based)",
    )
    g.add_argument(
        "--keep-initial",
        action="store_true",
        help="fictitious play averages the initial population too, with weight 1/(k+2) (OpenSpiel's convention)",
    )
    _add_rl_oracle_arguments(p)
    d = p.add_argument_group("distillation")
    d.add_argument(
        "--distill",
        action="store_true",
        help="also distil the final mixture into one network (needs torch), saved in distilled/ and scored",
    )
    fit = {name: value.default for name, value in inspect.signature(distill).parameters.items()}
    d.add_argument("--distill-epochs", type=positive_int, help=f"--distill: epochs (default {fit['epochs']})")
    arch = ",".join(map(str, fit["net_arch"]))
    d.add_argument("--distill-net-arch", type=int_list("N1,N2,..."), help=f"--distill: hidden sizes (default {arch})")
    e = p.add_argument_group("measurement")
    e.add_argument("--n-agents", type=positive_int, default=2000, help="population size N that plays each iteration")
    e.add_argument("--n-steps", type=positive_int, default=100, help="steps per episode, dt = T / n_steps")
    e.add_argument("--episodes", type=positive_int, default=4, help="episodes per measurement")
    e.add_argument("--seed", type=seed, default=0, help="seed of everything random")
    o = p.add_argument_group("output")
    o.add_argument(
        "--out", type=Path, default=None, help="run folder (default runs/learn-<oracle>-<game>-<scheme>-seed<seed>)"
    )
    o.add_argument("--overwrite", action="store_true", help="replace a finished run in --out")
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _checked(parser: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[Any, Path]:
    """The game and the output folder, every problem a ``parser.error`` (before any work)."""
    try:
        params = game_from_args(args)
    except ValueError as exc:
        parser.error(game_error(exc))
    initial = args.initial
    prefix = "destination-"
    if initial != "zero":
        index = initial[len(prefix) :] if initial.startswith(prefix) else ""
        if not index.isdigit() or int(index) >= params.l:
            parser.error(
                f"argument --initial: expected zero or destination-J with J in 0..{params.l - 1}, got {initial!r}"
            )
    if args.damping <= 0:
        parser.error(f"argument --damping: expected a number in (0, 1], got {args.damping:g}")
    if args.timesteps is not None and args.best_response == "exact":
        parser.error(f"argument --timesteps: only for the RL oracles ({_RL}), not for --best-response exact")
    if args.no_warm_start and args.best_response == "exact":
        parser.error(f"argument --no-warm-start: only for the RL oracles ({_RL}), not for --best-response exact")
    for name in ("observe_mean", "lr_schedule", "later_peak", "budget_growth"):
        if getattr(args, name) is not None and args.best_response == "exact":
            flag = f"--{name.replace('_', '-')}"
            parser.error(f"argument {flag}: only for the RL oracles ({_RL}), not for --best-response exact")
    if args.later_peak is not None and args.lr_schedule != "restarted":
        parser.error("argument --later-peak: only with --lr-schedule restarted")
    for name in ("distill_epochs", "distill_net_arch"):
        if getattr(args, name) is not None and not args.distill:
            parser.error(f"argument --{name.replace('_', '-')}: only with --distill")
    if args.distill and importlib.util.find_spec("torch") is None:
        parser.error('--distill needs torch: pip install "minlqg_env[train]"')
    out = args.out or Path("runs") / f"learn-{args.best_response}-{game_tag(args)}-{args.scheme}-seed{args.seed}"
    problem = run_folder_problem(out, args.overwrite)
    if problem:
        parser.error(problem)
    if args.best_response != "exact" and importlib.util.find_spec("stable_baselines3") is None:
        parser.error(f'--best-response {args.best_response} needs stable-baselines3: pip install "minlqg_env[train]"')
    return params, out


def history_csv(history: list[dict[str, Any]]) -> str:
    """The history as CSV text: one row per iteration, the CDMs as JSON lists (``cdm_exact`` null when unknown)."""
    from minlqg_env.learning import HISTORY_KEYS

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(HISTORY_KEYS)
    for row in history:
        writer.writerow([json.dumps(row[key]) if key in ("cdm", "cdm_exact") else row[key] for key in HISTORY_KEYS])
    return buf.getvalue()


def _distilled(result: Any, args: argparse.Namespace) -> tuple[Any, Any]:
    """The final mixture distilled into one network (on the run's population and seed) and its evaluation on
    the last iteration's episodes (the same J*), so it is paired with the mixture's last history row."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.learning.distill import distill

    options = {"epochs": args.distill_epochs, "net_arch": args.distill_net_arch}
    settings = {"n_agents": args.n_agents, "n_steps": args.n_steps, "episodes": args.episodes}
    options = {key: value for key, value in options.items() if value is not None}
    net = distill(result.policy, result.params, seed=args.seed, threads=args.threads, **settings, **options)
    j_star = result.history[-1]["equilibrium_cost"]
    report = evaluate(net, result.params, seed=result.final_report.seed, equilibrium_cost=j_star, **settings)
    return net, report


def _write(result: Any, folder: Path, args: argparse.Namespace, seconds: float, distilled: Any = None) -> list[str]:
    """Write the run's files into ``folder``; return their names."""
    atomic_write_text(folder / "history.csv", history_csv(result.history))
    report = {
        **result.to_dict(),
        "final_evaluation": result.final_report.to_dict(),
        "seconds": seconds,
        "command": sys.argv[1:] if sys.argv else [],
    }
    if distilled is not None:
        report["distilled"] = {"config": distilled[0].config, "evaluation": distilled[1].to_dict()}
    atomic_write_json(folder / "report.json", report)
    result.policy.save(folder / "policy")
    files = ["history.csv", "report.json", "policy/"]
    if distilled is not None:
        distilled[0].save(folder / "distilled")
        files.append("distilled/")
    if importlib.util.find_spec("matplotlib") is not None:
        result.plot(folder / "curves.png")
        files.insert(2, "curves.png")
    return files


_SAME_NAME = ("best_response", "iterations", "n_agents", "n_steps", "seed", "initial", "scheme", "episodes")
_SAME_NAME += ("damping", "keep_initial")
"""The options that go to :func:`~minlqg_env.learning.fictitious_play` under their own names."""


def _summary(result: Any) -> str:
    last = result.history[-1]
    cdm = "; ".join(" ".join(f"{v:.4f}" for v in row) for row in last["cdm"])
    eq = "; ".join(" ".join(f"{v:.4f}" for v in row) for row in result.equilibrium_cdm)
    return (
        f"after {last['iteration']} iterations: exploitability {last['exploitability_pct']:.3f}% of J* = "
        f"{last['equilibrium_cost']:.1f}, the expert's cost ({last['exploitability']:.3g} +- "
        f"{last['exploitability_ci95']:.2g}), cost gap {last['cost_gap_pct']:+.3f}% of J*; "
        f"CDM {cdm} vs equilibrium {eq} (error {last['cdm_error']:.4f}; exact CDM error {last['cdm_error_exact']:.4f})"
    )


def _iteration_line(row: dict[str, Any]) -> None:
    """One line per iteration when there is no progress bar (long RL runs in the background)."""
    print(
        f"iteration {row['iteration']}: exploitability {row['exploitability_pct']:.3f}% of J* "
        f"({row['exploitability']:.4g} +- {row['exploitability_ci95']:.2g}), "
        f"cost gap {row['cost_gap_pct']:+.3f}% of J*, "
        f"CDM error {row['cdm_error']:.4f} (exact {row['cdm_error_exact']:.4f}), oracle gap {row['oracle_gap']:.4g}, "
        f"{row['agent_steps']:,} agent-steps, "
        f"{row['seconds']:.0f} s",
        flush=True,
    )


@interruptible(PROG)
def main(argv: list[str] | None = None) -> int:
    """Check every option, learn, write the run; return the exit code (0; 130 on Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    params, out = _checked(parser, args)
    from minlqg_env.learning import fictitious_play

    rl_options: dict[str, Any] = {} if args.timesteps is None else {"timesteps": args.timesteps}
    if args.no_warm_start:
        rl_options["warm_start"] = False
    for name in ("observe_mean", "lr_schedule", "later_peak", "budget_growth"):
        if getattr(args, name) is not None:
            rl_options[name] = getattr(args, name)
    if args.best_response != "exact":
        from minlqg_env.integrations.sb3 import torch

        torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    try:
        settings = {name: getattr(args, name) for name in _SAME_NAME}
        callback = _iteration_line if args.no_progress else None
        result = fictitious_play(params, progress=not args.no_progress, callback=callback, **settings, **rl_options)
        distilled = _distilled(result, args) if args.distill else None
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; nothing was written", file=sys.stderr, flush=True)
        return 130
    except (ValueError, ArithmeticError) as exc:
        print(f"{parser.prog}: error: {one_line(exc)}", file=sys.stderr, flush=True)
        return 1
    print(_summary(result), flush=True)
    if distilled is not None:
        r = distilled[1]
        print(
            f"distilled into one network ({distilled[0].config['rmse']:.3g} RMS control error on its training "
            f"samples): exploitability {r.exploitability_pct:.3f}% of J*, CDM error {r.cdm_error:.4f}",
            flush=True,
        )
    staged = StagedRun(out)
    try:
        files = _write(result, staged.path, args, time.perf_counter() - t0, distilled)
        staged.commit()
    except BaseException:
        staged.discard()
        raise
    print(f"wrote {out}/: {', '.join(files)}")
    return 0


if __name__ == "__main__":  # python -m minlqg_env.commands.learning: Ctrl-C handed back to main (minlqg_launch)
    import minlqg_launch  # not `from ... import run`: the module may have its own run

    sys.exit(minlqg_launch.run(main, "python -m minlqg_env.commands.learning"))
