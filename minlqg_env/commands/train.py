"""``minlqg-train`` (or ``python train.py``): train an RL population policy with stable-baselines3
and score it against the exact equilibrium.

It trains PPO with parameter sharing (one policy, every agent a slot of the vectorised
environment :func:`minlqg_env.sb3.vec_env`) on the default game (the paper's Section V, Q = 0.1),
then scores the trained policy and every baseline with :func:`minlqg_env.evaluation.evaluate` on
the same seeds and prints one table: cost ± CI, gap to the expert, exploitability, choice
distribution vs the equilibrium CDM. The defaults finish in about ten minutes on a 2-core CPU.

Reproducible by default: training runs the fixed schedule of ``--timesteps`` agent-steps, so the
same seed, machine and versions give the same weights and the same report. The wall-clock budget
``--max-train-minutes`` (which fits the run into a time on a slow or busy machine, and so depends
on its speed) is opt-in.

Everything goes to ``runs/<name>/`` (``--out`` to choose): ``model.zip``, ``vecnormalize.pkl``
(the reward normalisation statistics), ``config.json`` (game, action bound, observation
scaling, hyperparameters, the versions of Python, numpy, torch, SB3 and this package, and the
exact command), ``game.toml`` (the game, re-playable with ``--game``), ``curves.csv`` and
``curves.png`` (the learning curve of ``--eval-freq``: exploitability, cost gap, CDM and mean-path
errors during training, :class:`minlqg_env.callbacks.ExploitabilityCallback`), ``report.json``
(every evaluation report and a summary) and ``comparison.png``
(:func:`minlqg_env.plots.training.plot_comparison`), plus TensorBoard logs in ``tb/`` (with the
curve under ``eval/``) when tensorboard is installed.

Nothing is lost:

* every option is checked before any work or file write (one ``error:`` line, exit code 2);
* a folder that holds a finished run is never replaced unless ``--overwrite`` is given;
* the run is built in a hidden sibling folder and renamed into place once ``model.zip``,
  ``vecnormalize.pkl`` and ``config.json`` are consistent (then scored, the report written
  atomically);
* Ctrl-C during training keeps a consistent checkpoint (its ``config.json`` has
  ``"interrupted": true``; never in place of a previous run), prints one line saying what was
  kept, and exits with code 130.

Examples::

    python train.py                                  # PPO on the paper's game, Q = 0.1
    python train.py --Q 10                           # the strongly coupled game
    python train.py --algo sac
    python train.py --game my_game.toml              # a game file (TOML or JSON, MinLQGParams.from_file)
    python train.py --game runs/ppo-paper-seed0/game.toml --seed 1   # re-train on exactly a run's game
    python train.py --eval-only --model runs/ppo-paper-seed0 --out runs/ppo-paper-seed0-rescored
    python train.py --help
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import importlib.util
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.commands.arguments import (
    HelpFormatter,
    device_problem,
    finite_float,
    int_list,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
    prog_name,
    seed,
    unit_interval,
)
from minlqg_env.commands.game_options import (
    add_game_arguments,
    game_error,
    game_from_args,
    game_overrides,
    game_tag,
    policy_game_problem,
    scoring_game,
)
from minlqg_env.commands.runs import StagedRun, one_line, report_problem, run_folder_problem
from minlqg_env.io import atomic_write_json, to_jsonable
from minlqg_env.params import MinLQGParams

__all__ = [
    "ALGOS",
    "DEFAULTS",
    "GOAL",
    "REFERENCE",
    "PlannedLinearSchedule",
    "build_parser",
    "game_from_args",
    "game_overrides",
    "game_tag",
    "hyperparameters",
    "main",
    "make_model",
    "run",
    "training_callback",
]

ALGOS = ("ppo", "sac", "td3")

# Hyperparameters, per algorithm (docs/results.md, "How the training defaults were chosen", says how they were
# chosen). ``n_steps`` of PPO is one episode: every rollout is one whole episode of the population. ``shaping``:
# the rewards carry minlqg_env.shaping's potential, on for every algorithm (PPO's exploitability on the paper's
# game went from 2.46% to 1.97% of the expert's cost with it, at Q = 10 from 2.97% to 1.88%; SAC's from 28.8%
# at best to 11.5%).
_SHARED: dict[str, Any] = {"learning_rate": 5e-4, "net_arch": [128, 128], "gamma": 1.0, "shaping": True}
_OFF_POLICY: dict[str, Any] = {
    **_SHARED,
    "timesteps": 1_500_000,
    "learning_rate_final": 5e-5,
    "activation": "relu",
    "batch_size": 1024,
    "buffer_size": 500_000,
    "learning_starts": 25_600,
    "gradient_steps": 8,
    "train_freq": 1,
    "tau": 0.01,
    "n_step_return": 20,
}
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        **_SHARED,
        "timesteps": 6_000_000,
        "learning_rate_final": 0.0,
        "activation": "tanh",
        "batch_size": 6400,
        "n_epochs": 10,
        "gae_lambda": 0.98,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "log_std_init": -1.5,
    },
    "sac": {**_OFF_POLICY, "ent_coef": "auto", "log_std_init": -1.5},
    "td3": {**_OFF_POLICY, "action_noise": 0.05},
}
_OVERRIDABLE = (
    "timesteps",
    "learning_rate",
    "learning_rate_final",
    "batch_size",
    "n_epochs",
    "gae_lambda",
    "gradient_steps",
    "log_std_init",
    "n_step_return",
    "buffer_size",
    "net_arch",
    "shaping",
)

REFERENCE = "mfg-expert"
CURVES_FILE = "curves.csv"
CURVE_POINTS = 10  # learning-curve evaluations per run by default (--eval-freq)
GAME_FILE = "game.toml"  # the run's game, re-playable with --game
GOAL = 0.05  # cost within 5% of the expert's, exploitability under 5% of the expert's cost
PROG = ("minlqg-train", "train.py")


# ---------------------------------------------------------------------------- arguments
def _algorithm_arguments(p: argparse.ArgumentParser) -> None:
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
        "--log-std-init", type=finite_float, help="initial log std of the Gaussian policy (normalised action units)"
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


def _environment_arguments(p: argparse.ArgumentParser) -> None:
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


def _output_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("evaluation and output")
    g.add_argument("--eval-episodes", type=positive_int, default=5, help="evaluation episodes per policy")
    g.add_argument("--eval-agents", type=positive_int, default=2000, help="agents per evaluation episode")
    g.add_argument("--eval-seed", type=seed, default=12345, help="seed of the evaluation (the same for all)")
    g.add_argument("--no-baselines", action="store_true", help="score only the trained policy and the expert")
    g.add_argument(
        "--eval-freq",
        type=nonnegative_int,
        help="learning curve: score the policy every K agent-steps during training (exploitability, cost gap, "
        "CDM and mean-path errors; curves.csv, curves.png, TensorBoard eval/*). Default: timesteps / "
        f"{CURVE_POINTS}; 0 = no curve",
    )
    g.add_argument(
        "--curve-agents", type=positive_int, default=1000, help="agents per learning-curve evaluation episode"
    )
    g.add_argument("--curve-episodes", type=positive_int, default=2, help="episodes per learning-curve evaluation")
    g.add_argument(
        "--eval-only",
        action="store_true",
        help="do not train: score --model on the game it was trained on (or on the game the game options "
        "name, said in the report)",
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
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--no-plot", action="store_true", help="do not write comparison.png")
    g.add_argument("--verbose", type=nonnegative_int, default=0, help="SB3 verbosity")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog_name(*PROG),
        description="Train an SB3 population policy (parameter sharing) on the Min-LQG game and score it, with "
        "every baseline, against the exact mean-field equilibrium. Every option is checked before any work; a "
        "finished run is never replaced without --overwrite; Ctrl-C keeps a consistent checkpoint (exit 130).",
        formatter_class=HelpFormatter,
    )
    _algorithm_arguments(p)
    add_game_arguments(p)
    _environment_arguments(p)
    _output_arguments(p)
    return p


def hyperparameters(args: argparse.Namespace) -> dict[str, Any]:
    """The algorithm's defaults with the command line's overrides (``ValueError`` for one that does not apply)."""
    hp = copy.deepcopy(DEFAULTS[args.algo])
    for key in _OVERRIDABLE:
        value = getattr(args, key, None)
        if value is not None:
            if key not in hp:
                raise ValueError(f"--{key.replace('_', '-')} does not apply to {args.algo}")
            hp[key] = list(value) if key == "net_arch" else value
    return hp


# ----------------------------------------------------------------------------- training
class PlannedLinearSchedule:
    """The learning rate, linear from ``start`` to ``end`` over the ``planned`` agent-steps.

    SB3 calls it with its ``progress_remaining``; the value is computed instead from ``done``
    and ``planned``, which :func:`training_callback` keeps up to date (public API only), so that
    a time budget that shortens the run also shortens the decay.
    """

    def __init__(self, start: float, end: float, planned: int) -> None:
        self.start, self.end = float(start), float(end)
        self.planned = int(planned)
        self.done = 0

    def __call__(self, progress_remaining: float) -> float:
        frac = min(1.0, self.done / self.planned) if self.planned > 0 else 1.0
        return self.start + frac * (self.end - self.start)


def training_callback(
    schedule: PlannedLinearSchedule, seconds: float | None, clock: Callable[[], float] = time.perf_counter
) -> Any:
    """An SB3 callback that feeds ``schedule`` and, given ``seconds``, fits training into that wall time.

    Once 10% of the time has passed, it projects how many agent-steps fit at the average
    throughput so far and, if fewer than requested, plans for that many (re-estimated at every
    step, never above the request): the learning-rate schedule then decays over the run that
    fits, not over steps that would never be taken. It stops training at the plan's end or at the
    deadline. ``triggered`` says whether the budget shortened the run.
    """
    from minlqg_env.integrations.sb3 import BaseCallback

    class TrainingSchedule(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.triggered = False
            self.requested = schedule.planned
            self._start = 0.0
            self._start_steps = 0

        def _on_training_start(self) -> None:
            self._start = clock()
            self._start_steps = self.num_timesteps
            schedule.done = self.num_timesteps

        def _on_step(self) -> bool:
            schedule.done = self.num_timesteps
            if seconds is None:
                return True
            elapsed = clock() - self._start
            if elapsed > seconds:  # the deadline: the run that fitted is the plan
                self.triggered = True
                schedule.planned = min(schedule.planned, self.num_timesteps)
                return False
            if elapsed > 0.1 * seconds:
                done = self.num_timesteps - self._start_steps
                schedule.planned = min(self.requested, self._start_steps + int(done * seconds / elapsed))
                self.triggered = schedule.planned < self.requested
            return self.num_timesteps < schedule.planned

    return TrainingSchedule()


def _minibatch_size(buffer_size: int, requested: int) -> int:
    """The divisor of ``buffer_size`` closest to ``requested`` (so no minibatch is truncated)."""
    if requested >= buffer_size:
        return buffer_size
    n_batches = [d for d in range(1, buffer_size + 1) if buffer_size % d == 0]
    return min((buffer_size // d for d in n_batches), key=lambda b: (abs(math.log(b / requested)), -b))


def _off_policy_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    kwargs = {key: hp[key] for key in ("buffer_size", "learning_starts", "batch_size", "tau", "train_freq")}
    kwargs["gradient_steps"] = hp["gradient_steps"]
    if hp["n_step_return"] > 1:  # configured explicitly, so that loading the model does not warn
        from minlqg_env.integrations.sb3 import NStepReplayBuffer

        kwargs.update(
            replay_buffer_class=NStepReplayBuffer,
            replay_buffer_kwargs={"n_steps": hp["n_step_return"], "gamma": hp["gamma"]},
        )
    return kwargs


def make_model(algo: str, venv: Any, hp: dict[str, Any], schedule: Any, **common: Any) -> Any:
    """An SB3 model for the vectorised environment ``venv`` (already reward-normalised).

    ``schedule`` is the learning rate (a number or an SB3 schedule); ``common`` holds the
    keyword arguments of every algorithm (``seed``, ``device``, ``tensorboard_log``, ``verbose``).
    """
    from minlqg_env.integrations.sb3 import PPO, SAC, TD3, NormalActionNoise, torch

    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[hp["activation"]]
    common = dict(common, learning_rate=schedule, gamma=hp["gamma"])
    arch = list(hp["net_arch"])
    if algo == "ppo":
        policy_kwargs = dict(net_arch=dict(pi=arch, vf=arch), activation_fn=activation, log_std_init=hp["log_std_init"])
        rollout = venv.unwrapped.n_steps  # one episode per rollout
        batch_size = _minibatch_size(rollout * venv.num_envs, hp["batch_size"])
        ppo = {key: hp[key] for key in ("n_epochs", "gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm")}
        return PPO(
            "MlpPolicy", venv, n_steps=rollout, batch_size=batch_size, policy_kwargs=policy_kwargs, **ppo, **common
        )
    if algo == "sac":
        policy_kwargs = dict(net_arch=arch, activation_fn=activation, log_std_init=hp["log_std_init"])
        return SAC(
            "MlpPolicy", venv, ent_coef=hp["ent_coef"], policy_kwargs=policy_kwargs, **_off_policy_kwargs(hp), **common
        )
    m = venv.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(m), hp["action_noise"] * np.ones(m))
    policy_kwargs = dict(net_arch=arch, activation_fn=activation)
    return TD3("MlpPolicy", venv, action_noise=noise, policy_kwargs=policy_kwargs, **_off_policy_kwargs(hp), **common)


@dataclasses.dataclass
class _Plan:
    """Everything checked before any work: the options, the game, the output folder."""

    args: argparse.Namespace
    params: MinLQGParams
    out: Path
    hp: dict[str, Any] = dataclasses.field(default_factory=dict)
    policy: Any = None  # --eval-only: the loaded model
    game_note: dict[str, Any] = dataclasses.field(default_factory=dict)
    started: float = dataclasses.field(default_factory=time.perf_counter)
    argv: list[str] = dataclasses.field(default_factory=list)  # the exact command line (for config.json)


def _make_venv(plan: _Plan) -> Any:
    from minlqg_env.integrations.sb3 import VecNormalize, vec_env
    from minlqg_env.wrappers import ObservationScaling

    args = plan.args
    scaling = ObservationScaling.from_params(plan.params)
    if args.state_scale is not None:
        scaling = dataclasses.replace(scaling, state_scale=args.state_scale)
    if args.mean_scale is not None:
        scaling = dataclasses.replace(scaling, mean_scale=args.mean_scale)
    venv = vec_env(
        plan.params,
        n_agents=args.n_agents,
        n_steps=args.n_steps,
        copies=args.copies,
        seed=args.seed,
        action_bound=args.action_bound,
        obs_scaling=scaling,
        shaping=plan.hp["shaping"],
    )
    return VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=plan.hp["gamma"])


def _run_config(plan: _Plan, base: Any) -> dict[str, Any]:
    args = plan.args
    return {
        "name": plan.out.name,
        "algo": args.algo,
        "params": plan.params.to_dict(),
        "game": game_tag(args),
        "n_agents": base.n_agents,
        "copies": base.copies,
        "n_steps": base.n_steps,
        "action_bound": base.action_bound,
        "obs_scaling": base.obs_scaling.to_dict(),
        "normalisation": {"observations": "fixed scaling (obs_scaling)", "rewards": "VecNormalize"},
        "seed": args.seed,
        "device": args.device,
        "threads": args.threads,
        "hyperparameters": plan.hp,
        "max_train_minutes": args.max_train_minutes,
        "game_file": GAME_FILE,
        "versions": versions(),
        "command": [prog_name(*PROG), *plan.argv],
    }


def versions() -> dict[str, str]:
    """The versions a run depends on: this package, Python, numpy, torch, stable-baselines3, gymnasium."""
    import platform
    from importlib import metadata

    import minlqg_env

    out = {"minlqg_env": minlqg_env.__version__, "python": platform.python_version(), "numpy": np.__version__}
    for name in ("torch", "stable_baselines3", "gymnasium"):
        try:
            out[name] = metadata.version(name.replace("_", "-"))
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def curve_callback(plan: _Plan) -> Any:
    """The learning-curve callback of ``--eval-freq`` (``None`` when it is 0), scored on ``--eval-seed``."""
    from minlqg_env.integrations.sb3 import ExploitabilityCallback

    args = plan.args
    freq = args.eval_freq if args.eval_freq is not None else math.ceil(plan.hp["timesteps"] / CURVE_POINTS)
    if freq == 0:
        return None
    return ExploitabilityCallback(
        plan.params,
        eval_freq=freq,
        n_agents=args.curve_agents,
        episodes=args.curve_episodes,
        seed=args.eval_seed,
        n_steps=args.n_steps,
    )


def write_curves(curve: Any, folder: Path, plot: bool, title: str = "") -> None:
    """``curves.csv`` (one row per evaluation, :data:`minlqg_env.callbacks.CURVE_KEYS`) and ``curves.png``."""
    import csv
    import io

    from minlqg_env.integrations.sb3 import CURVE_KEYS
    from minlqg_env.io import atomic_write_text

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CURVE_KEYS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(curve.history)
    atomic_write_text(folder / CURVES_FILE, buf.getvalue())
    if plot and curve.history:
        from minlqg_env.plots.training import plot_learning_curve

        plot_learning_curve(curve.history, title=title or folder.name).savefig(folder / "curves.png", format="png")


def _close_progress_bar(bar: Any) -> None:
    """Stop a progress bar left running by an interrupted ``learn`` (its display thread would
    otherwise die noisily at interpreter exit)."""
    if bar is not None and getattr(bar, "pbar", None) is not None:
        try:
            bar.on_training_end()
        except Exception:  # noqa: BLE001 - cosmetic: the bar is gone either way
            pass


def _learn(
    model: Any, plan: _Plan, schedule: PlannedLinearSchedule, num_envs: int, curve: Any = None
) -> tuple[Any, bool]:
    """Run ``model.learn`` (with the learning-curve callback ``curve``, if any); return the schedule
    callback and whether Ctrl-C interrupted it."""
    from minlqg_env.integrations.sb3 import CallbackList, ProgressBarCallback

    args = plan.args
    budget = training_callback(schedule, 60.0 * args.max_train_minutes if args.max_train_minutes > 0 else None)
    show = not args.no_progress and all(importlib.util.find_spec(m) for m in ("tqdm", "rich"))
    bar = ProgressBarCallback() if show else None
    # Off-policy algorithms count log_interval in episodes, and a population ends num_envs at once.
    log_interval = 1 if args.algo == "ppo" else 4 * num_envs
    try:
        model.learn(
            total_timesteps=int(plan.hp["timesteps"]),
            callback=CallbackList([budget, *([curve] if curve else []), *([bar] if bar else [])]),
            tb_log_name=args.algo,
            log_interval=log_interval,
        )
    except KeyboardInterrupt:
        _close_progress_bar(bar)
        return budget, True
    return budget, False


def train(plan: _Plan, folder: Path) -> dict[str, Any]:
    """Train; save ``model.zip``, ``vecnormalize.pkl`` and ``config.json`` in ``folder``; return the config.

    Ctrl-C during ``learn`` ends training early: the files are saved all the same, with
    ``"interrupted": true`` in the config.
    """
    from minlqg_env.integrations.sb3 import CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE

    args, hp = plan.args, plan.hp
    venv = _make_venv(plan)
    tb = str(folder / "tb") if importlib.util.find_spec("tensorboard") is not None else None
    schedule = PlannedLinearSchedule(hp["learning_rate"], hp["learning_rate_final"], hp["timesteps"])
    model = make_model(
        args.algo, venv, hp, schedule, seed=args.seed, device=args.device, tensorboard_log=tb, verbose=args.verbose
    )
    base = venv.venv
    config = _run_config(plan, base)
    curve = curve_callback(plan)
    print(
        f"training {args.algo.upper()} for {hp['timesteps']:,} agent-steps: {base.n_agents} agents x "
        f"{base.copies} population(s), {base.n_steps} steps per episode -> {plan.out}",
        flush=True,
    )
    t0 = time.perf_counter()
    budget, interrupted = _learn(model, plan, schedule, venv.num_envs, curve)
    config["train_seconds"] = round(time.perf_counter() - t0, 1)
    if curve is not None:
        eval_s = curve.eval_seconds
        config["curve"] = {
            "eval_freq": curve.eval_freq,
            "n_agents": curve.n_agents,
            "episodes": curve.episodes,
            "seed": curve.seed,
            "points": len(curve.history),
            "eval_seconds": round(eval_s, 1),
            "overhead": round(eval_s / max(config["train_seconds"] - eval_s, 1e-9), 3),
        }
    config["timesteps_done"] = int(model.num_timesteps)
    config["timesteps_planned"] = int(schedule.planned)  # < requested if the time budget bound
    config["stopped_by_time_limit"] = bool(budget.triggered)
    config["interrupted"] = interrupted
    if budget.triggered and not interrupted:
        print(
            f"{prog_name(*PROG)}: fitted into the {args.max_train_minutes:g}-minute budget: "
            f"{model.num_timesteps:,} of {int(hp['timesteps']):,} agent-steps (a busy machine?)",
            flush=True,
        )
    try:
        model.logger.close()  # flush the TensorBoard events before the folder is moved
    except Exception:  # noqa: BLE001 - no logger was set up (interrupted early)
        pass
    model.save(folder / MODEL_FILE)
    venv.save(str(folder / VECNORMALIZE_FILE))
    plan.params.to_file(folder / GAME_FILE)
    if curve is not None:
        plot = not args.no_plot and importlib.util.find_spec("matplotlib") is not None
        write_curves(curve, folder, plot=plot, title=f"{args.algo} on {game_tag(args)}, seed {args.seed}")
    atomic_write_json(folder / CONFIG_FILE, config)
    venv.close()
    if not interrupted:
        print(f"trained in {config['train_seconds']:.0f} s; saved {plan.out / MODEL_FILE}", flush=True)
    return config


# ------------------------------------------------------------------------------ scoring
def score(
    policy: Any, label: str, params: MinLQGParams, args: argparse.Namespace, action_bound: float | None
) -> dict[str, Any]:
    """Evaluation reports of the trained policy and every baseline, on the same seeds."""
    import baselines
    from minlqg_env import mfg
    from minlqg_env.evaluation import evaluate

    equilibrium = mfg.solve_equilibrium(params)
    expert = baselines.MFGExpert(params, equilibrium=equilibrium)
    policies: dict[str, Any] = {label: policy, REFERENCE: expert}
    if not args.no_baselines:
        for name in ("lqr-commit", "greedy-lqr", "zero", "random"):
            policies[name] = baselines.make_baseline(name, params)
    reports = {}
    for name, pol in policies.items():
        reports[name] = evaluate(
            pol,
            params=params,
            n_agents=args.eval_agents,
            n_steps=args.n_steps,
            episodes=args.eval_episodes,
            seed=args.eval_seed,
            equilibrium=equilibrium,
            action_bound=action_bound,
            name=name,
            progress=not args.no_progress,
        )
    return reports


def summary(reports: dict[str, Any], label: str) -> dict[str, Any]:
    """The headline numbers of ``reports[label]`` relative to the expert, and whether the goal is met."""
    r, ref = reports[label], reports[REFERENCE]
    gap = r.cost_mean / ref.cost_mean - 1.0
    expl = r.exploitability / ref.cost_mean
    return {
        "policy": label,
        "cost": r.cost_mean,
        "cost_ci95": r.cost_ci95,
        "expert_cost": ref.cost_mean,
        "cost_ratio": r.cost_mean / ref.cost_mean,
        "gap_to_expert": gap,
        "exploitability": r.exploitability,
        "exploitability_over_expert_cost": expl,
        "expert_exploitability": ref.exploitability,
        "cdm": r.cdm.tolist(),
        "equilibrium_cdm": r.equilibrium_cdm.tolist(),
        "cdm_error": r.cdm_error,
        "goal": {"cost_within_5pct": bool(gap <= GOAL), "exploitability_under_5pct": bool(expl < GOAL)},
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


def _score_and_report(plan: _Plan, config: dict[str, Any], policy: Any, label: str) -> dict[str, Any]:
    """Score, print the table, write ``report.json`` (and ``comparison.png``) into ``plan.out``; return it."""
    from minlqg_env.evaluation import comparison_table

    args, out = plan.args, plan.out
    t_start = time.perf_counter()
    policy.name = label
    if plan.policy is not None:  # --eval-only: say which game it is scored on
        print(f"{label}: {plan.game_note['message']}", flush=True)
    print(
        f"scoring {label} and the baselines: {args.eval_episodes} episodes of {args.eval_agents} agents, "
        f"seed {args.eval_seed}",
        flush=True,
    )
    reports = score(policy, label, plan.params, args, action_bound=config.get("action_bound"))
    eval_seconds = time.perf_counter() - t_start
    table = comparison_table(reports, reference=REFERENCE)
    summ = summary(reports, label)
    met = "met" if all(summ["goal"].values()) else "not met"
    print(f"\n{table}\n")
    print(
        f"{label}: cost {summ['cost_ratio']:.4f} x the expert's ({100 * summ['gap_to_expert']:+.2f}%), "
        f"exploitability {100 * summ['exploitability_over_expert_cost']:.2f}% of the expert's cost "
        f"(goal: both within {100 * GOAL:.0f}%: {met})"
    )
    evaluation = {"episodes": args.eval_episodes, "n_agents": args.eval_agents, "seed": args.eval_seed}
    evaluation.update(n_steps=args.n_steps, seconds=round(eval_seconds, 1))
    report = {
        "config": config,
        "scored_game": {**plan.game_note, "params": plan.params.to_dict()},
        "summary": summ,
        "table": table,
        "evaluation": evaluation,
        "total_seconds": round(time.perf_counter() - plan.started, 1),
        "reports": {k: r.to_dict() for k, r in reports.items()},
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "report.json", report)
    plotted = not args.no_plot and importlib.util.find_spec("matplotlib") is not None
    if plotted:
        _write_plot(reports, label, plan.params, out / "comparison.png")
    print(f"wrote {out / 'report.json'}" + (f" and {out / 'comparison.png'}" if plotted else ""))
    return to_jsonable(report)


# --------------------------------------------------------------------------------- main
def _interrupted(message: str) -> None:
    """Ctrl-C: one line on stderr saying what was kept, exit code 130."""
    print(f"{prog_name(*PROG)}: {message}", file=sys.stderr, flush=True)
    raise SystemExit(130)


def _plan_eval_only(parser: argparse.ArgumentParser, args: argparse.Namespace) -> _Plan:
    from minlqg_env.integrations.sb3 import SB3Policy

    try:
        policy = SB3Policy.load(args.model, device=args.device)
    except (OSError, ValueError) as exc:
        parser.error(f"--model: {one_line(exc)}")
    try:
        params, note = scoring_game(args, policy.params)
    except ValueError as exc:
        parser.error(game_error(exc))
    problem = policy_game_problem(policy, params)
    if problem:
        parser.error(problem)
    model_dir = Path(args.model) if Path(args.model).is_dir() else Path(args.model).parent
    out = Path(args.out) if args.out else model_dir
    problem = report_problem(out, args.overwrite, "--out" if args.out else "the model's folder")
    if problem:
        parser.error(problem)
    return _Plan(args, params, out, policy=policy, game_note=note)


def _plan(parser: argparse.ArgumentParser, args: argparse.Namespace) -> _Plan:
    """Every check, before any work or file write: a problem is one ``parser.error`` line (exit 2)."""
    if args.eval_only and args.model is None:
        parser.error("--eval-only needs --model PATH (a run directory or its model.zip)")
    if args.model is not None and not args.eval_only:
        parser.error("--model is only used with --eval-only")
    problem = device_problem(args.device)
    if problem:
        parser.error(problem)
    if args.eval_only:
        return _plan_eval_only(parser, args)
    try:
        hp = hyperparameters(args)
    except ValueError as exc:
        parser.error(str(exc))
    try:
        params = game_from_args(args)
    except ValueError as exc:
        parser.error(game_error(exc))
    out = Path(args.out) if args.out else Path("runs") / (args.name or f"{args.algo}-{game_tag(args)}-seed{args.seed}")
    problem = run_folder_problem(out, args.overwrite, "--out" if args.out else "run folder")
    if problem:
        parser.error(problem)
    note = {"source": "run", "same_as_trained": True, "message": "scoring on the game it was trained on"}
    return _Plan(args, params, out, hp=hp, game_note=note)


def _train_then_score(plan: _Plan) -> dict[str, Any]:
    """Train in a staged folder, move it into place, then score (see the module doc for Ctrl-C)."""
    from minlqg_env.integrations.sb3 import SB3Policy

    staged = StagedRun(plan.out)
    previous = f" ({plan.out} still holds the previous run)" if staged.replaces_a_run else ""
    try:
        config = train(plan, staged.path)
        if config["interrupted"] and previous:
            staged.discard()
            _interrupted(f"interrupted after {config['timesteps_done']:,} agent-steps; nothing new was kept{previous}")
        staged.commit()
    except KeyboardInterrupt:
        staged.discard()
        _interrupted(f"interrupted; nothing was kept{previous}")
    finally:
        staged.discard()  # an error: nothing half-written is left behind (no-op once committed)
    if config["interrupted"]:
        _interrupted(
            f"interrupted after {config['timesteps_done']:,} of {config['timesteps_planned']:,} agent-steps: kept "
            f"a checkpoint in {plan.out} (model.zip, vecnormalize.pkl, config.json marked interrupted; not scored)"
        )
    try:
        policy = SB3Policy.load(plan.out, device=plan.args.device)  # what users load: round-trips the save
        return _score_and_report(plan, config, policy, f"{plan.args.algo} (trained)")
    except KeyboardInterrupt:
        _interrupted(f"interrupted while scoring: kept the trained run in {plan.out} (no report written)")
        raise  # unreachable


def run(argv: list[str] | None = None) -> dict[str, Any]:
    """Check every option, train (unless ``--eval-only``), score, print the table, write ``report.json``; return it.

    A bad option exits with code 2 (``SystemExit``), Ctrl-C with code 130.
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    try:
        plan = _plan(parser, args)
        plan.argv = argv
        from minlqg_env.integrations.sb3 import torch

        torch.set_num_threads(args.threads)
    except KeyboardInterrupt:
        _interrupted("interrupted before anything was written")
    if not args.eval_only:
        return _train_then_score(plan)
    label = f"{plan.policy.config.get('algo', 'sb3')} (trained)"
    try:
        return _score_and_report(plan, plan.policy.config, plan.policy, label)
    except KeyboardInterrupt:
        _interrupted("interrupted while scoring; nothing was written")
        raise  # unreachable


def main(argv: list[str] | None = None) -> int:
    """The command: :func:`run`, then exit code 0 (the console entry ``minlqg-train``)."""
    run(argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
