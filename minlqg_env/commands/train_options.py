"""The options of ``train.py`` (:mod:`minlqg_env.commands.train`), by group: the algorithm, the
environment, the evaluation and output (the game's are :mod:`~minlqg_env.commands.game_options`').

The defaults shown in ``--help`` come from :data:`minlqg_env.training.defaults.DEFAULTS`.
"""

from __future__ import annotations

import argparse

from minlqg_env.commands.arguments import (
    finite_float,
    int_list,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
    seed,
    shown_default,
    unit_interval,
)
from minlqg_env.training.defaults import ALGOS, CURVE_POINTS, DEFAULTS, OVERRIDABLE

__all__ = [
    "add_algorithm_arguments",
    "add_environment_arguments",
    "add_output_arguments",
    "algorithm_default",
    "show_algorithm_defaults",
]


def algorithm_default(key: str) -> str:
    """The defaults of hyperparameter ``key`` in words, e.g. ``default: ppo 6400, sac and td3 1024``
    (from :data:`~minlqg_env.training.defaults.DEFAULTS`; only the algorithms that have it)."""
    by_value: dict[str, list[str]] = {}
    for algo in ALGOS:
        if key in DEFAULTS[algo]:
            by_value.setdefault(shown_default(DEFAULTS[algo][key]), []).append(algo)
    if len(by_value) == 1 and len(next(iter(by_value.values()))) == len(ALGOS):
        return f"default: {next(iter(by_value))}"
    return "default: " + ", ".join(f"{' and '.join(algos)} {value}" for value, algos in by_value.items())


def show_algorithm_defaults(p: argparse.ArgumentParser) -> None:
    """Append its per-algorithm default (:func:`algorithm_default`) to the help of every hyperparameter
    option of ``p`` whose help does not state one (their default ``None`` means: the algorithm's)."""
    for action in p._actions:
        if action.dest in OVERRIDABLE and action.help and "default" not in action.help.lower():
            action.help = f"{action.help} ({algorithm_default(action.dest)})"


def add_algorithm_arguments(p: argparse.ArgumentParser) -> None:
    """The algorithm, its hyperparameters, the seed and the device."""
    g = p.add_argument_group("algorithm")
    g.add_argument("--algo", choices=ALGOS, default="ppo", help="SB3 algorithm")
    per_algo = ", ".join(f"{a} {DEFAULTS[a]['timesteps']:,}" for a in ALGOS)
    g.add_argument("--timesteps", type=positive_int, help=f"total agent-steps of training (default: {per_algo})")
    g.add_argument(
        "--learning-rate", type=positive_float, help="initial learning rate, decayed linearly to --learning-rate-final"
    )
    g.add_argument("--learning-rate-final", type=nonnegative_float, help="final learning rate")
    g.add_argument("--net-arch", type=int_list("N1,N2,..."), help="hidden layer sizes, e.g. 128,128")
    g.add_argument("--batch-size", type=positive_int, help="minibatch size")
    g.add_argument("--n-epochs", type=positive_int, help="PPO epochs per rollout")
    g.add_argument("--gae-lambda", type=unit_interval, help="PPO GAE lambda")
    g.add_argument("--gradient-steps", type=positive_int, help="SAC/TD3 gradient steps per vector step")
    g.add_argument("--buffer-size", type=positive_int, help="SAC/TD3 replay buffer size")
    g.add_argument(
        "--n-step-return", type=positive_int, help="SAC/TD3 n-step returns in the critic targets (1 = plain TD)"
    )
    g.add_argument(
        "--shaping",
        action=argparse.BooleanOptionalAction,
        help="potential-based shaping of the rewards (default: on; minlqg_env.shaping: the terminal cost spread "
        "over the steps that cause it; the game's equilibria are unchanged)",
    )
    g.add_argument(
        "--log-std-init",
        type=finite_float,
        help="initial log std of the Gaussian policy (normalised action units) (default: the game's, "
        "log(c d / (T |B| bound)), d half the destinations' diameter: ppo c = 3 crossing controls, sac c = 1 "
        "(before the tanh; SAC then holds an entropy target of 0.35 crossing controls))",
    )
    g.add_argument(
        "--max-train-minutes",
        type=nonnegative_float,
        default=0.0,
        help="opt-in time budget of the training in minutes: if --timesteps do not fit at the measured speed, "
        "train fewer (the learning-rate schedule follows) and stop at the budget (a guard for a busy machine; "
        "the run then depends on the machine's speed). Default 0: no budget, the fixed schedule of --timesteps, "
        "reproducible",
    )
    g.add_argument("--seed", type=seed, default=0, help="seed of the training run")
    g.add_argument("--device", default="cpu", help="torch device (cpu, cuda, cuda:0, mps or auto)")
    g.add_argument("--threads", type=positive_int, default=1, help="torch threads (1 is the fastest on a small CPU)")


def add_environment_arguments(p: argparse.ArgumentParser) -> None:
    """The training environment."""
    g = p.add_argument_group("environment")
    g.add_argument("--n-agents", type=positive_int, default=256, help="agents per training population")
    g.add_argument("--copies", type=positive_int, default=1, help="independent training populations")
    g.add_argument("--n-steps", type=positive_int, default=100, help="steps per episode (dt = T / n_steps)")
    g.add_argument(
        "--state-scale",
        type=positive_float,
        help="length dividing the own-state observation (default: the initial law's standard deviation; see "
        "minlqg_env.sb3.ObservationScaling.from_params)",
    )
    g.add_argument(
        "--mean-scale", type=positive_float, help="length dividing the population-mean observation (default: max |p_j|)"
    )
    g.add_argument(
        "--action-bound",
        type=positive_float,
        help="environment action bound (default 100); the policy acts in [-1, 1] times it",
    )


def add_output_arguments(p: argparse.ArgumentParser) -> None:
    """The evaluation, the learning curve and the output."""
    g = p.add_argument_group("evaluation and output")
    g.add_argument("--eval-episodes", type=positive_int, default=5, help="evaluation episodes per policy")
    g.add_argument("--eval-agents", type=positive_int, default=2000, help="agents per evaluation episode")
    g.add_argument("--eval-seed", type=seed, default=12345, help="seed of the evaluation (the same for all)")
    g.add_argument("--no-baselines", action="store_true", help="score only the trained policy and the expert")
    g.add_argument(
        "--eval-freq",
        type=nonnegative_int,
        help="learning curve: score the policy every K agent-steps during training (exploitability, cost gap, "
        "CDM and mean-path errors; curves.csv, curves.png, TensorBoard eval/*), right after a policy update; "
        "a K below one update (PPO: one rollout, n-steps x n-agents x copies; SAC/TD3: one vector step, "
        f"n-agents x copies) is rounded up to one. Default: timesteps / {CURVE_POINTS} (at most "
        f"{CURVE_POINTS + 1} points); 0 = no curve",
    )
    g.add_argument(
        "--curve-agents", type=positive_int, default=1000, help="agents per learning-curve evaluation episode"
    )
    g.add_argument("--curve-episodes", type=positive_int, default=2, help="episodes per learning-curve evaluation")
    g.add_argument(
        "--eval-only",
        action="store_true",
        help="do not train: score --model on the game it was trained on (or on the game the game options "
        "name, said in the report) with the run's own evaluation settings (--eval-episodes, --eval-agents, "
        "--eval-seed, --n-steps: those of its report.json, else its config.json; those given override them), "
        "as minlqg-evaluate --model does",
    )
    g.add_argument("--model", type=str, help="run directory (or its model.zip) to score with --eval-only")
    g.add_argument("--out", type=str, help="output directory (default runs/<name>; with --eval-only the model's)")
    g.add_argument("--name", type=str, help="run name (default <algo>-<game>-seed<seed>, e.g. ppo-paper-seed0)")
    g.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a finished run (or, with --eval-only, a report) already in the output directory; "
        "without it such a folder is refused",
    )
    g.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted run (Ctrl-C) in the output directory, with the same options: from its saved "
        "model, optimiser state, reward statistics and (SAC/TD3) replay buffer, for the agent-steps left; refused "
        "for a folder that holds no run, a finished one or one made with other options",
    )
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--no-plot", action="store_true", help="do not write comparison.png")
    g.add_argument("--verbose", type=nonnegative_int, default=0, help="SB3 verbosity")
