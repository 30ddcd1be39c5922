"""Train an RL population policy with stable-baselines3 and score it against the exact equilibrium.

``python train.py`` trains PPO with parameter sharing (one policy, every agent a slot of the
vectorised environment :func:`minlqg_env.sb3.vec_env`) on the default game (the paper's
Section V, Q = 0.1), then scores the trained policy and every baseline with
:func:`minlqg_env.evaluation.evaluate` on the same seeds and prints one table: cost ± CI, gap to
the expert, exploitability, choice distribution vs the equilibrium CDM. The defaults finish in
about ten minutes on a 2-core CPU.

Everything goes to ``runs/<name>/`` (``--out`` to choose): ``model.zip``, ``vecnormalize.pkl``
(the reward normalisation statistics), ``config.json`` (game, action bound, observation
scaling, hyperparameters), ``report.json`` (every evaluation report and a summary) and
``comparison.png`` (mean paths, final distributions, cost bars), plus TensorBoard logs in
``tb/`` when tensorboard is installed.

Examples::

    python train.py                                  # PPO on the paper's game, Q = 0.1
    python train.py --Q 10                           # the strongly coupled game
    python train.py --algo sac
    python train.py --eval-only --model runs/ppo-paper-seed0
    python train.py --help
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.cli import add_game_arguments, game_from_args, game_overrides, game_tag
from minlqg_env.params import MinLQGParams

ALGOS = ("ppo", "sac", "td3")

# Hyperparameters, per algorithm (see the README section "Training RL agents" for how they were
# chosen). ``n_steps`` of PPO is one episode: every rollout is one whole episode of the population.
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        "timesteps": 6_000_000,
        "learning_rate": 5e-4,
        "learning_rate_final": 0.0,
        "net_arch": [128, 128],
        "activation": "tanh",
        "batch_size": 6400,
        "n_epochs": 10,
        "gamma": 1.0,
        "gae_lambda": 0.98,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "log_std_init": -1.5,
    },
    "sac": {
        "timesteps": 1_500_000,
        "learning_rate": 5e-4,
        "learning_rate_final": 5e-5,
        "net_arch": [128, 128],
        "activation": "relu",
        "batch_size": 1024,
        "gamma": 1.0,
        "buffer_size": 500_000,
        "learning_starts": 25_600,
        "gradient_steps": 8,
        "train_freq": 1,
        "tau": 0.01,
        "ent_coef": "auto",
        "log_std_init": -1.5,
        "n_step_return": 20,
    },
    "td3": {
        "timesteps": 1_500_000,
        "learning_rate": 5e-4,
        "learning_rate_final": 5e-5,
        "net_arch": [128, 128],
        "activation": "relu",
        "batch_size": 1024,
        "gamma": 1.0,
        "buffer_size": 500_000,
        "learning_starts": 25_600,
        "gradient_steps": 8,
        "train_freq": 1,
        "tau": 0.01,
        "action_noise": 0.05,
        "n_step_return": 20,
    },
}

REFERENCE = "mfg-expert"
GOAL = 0.05  # cost within 5% of the expert's, exploitability under 5% of the expert's cost


# ---------------------------------------------------------------------------- arguments
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py",
        description=(
            "Train an SB3 population policy (parameter sharing) on the Min-LQG game and score it, "
            "with every baseline, against the exact mean-field equilibrium."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    g = p.add_argument_group("algorithm")
    g.add_argument("--algo", choices=ALGOS, default="ppo", help="SB3 algorithm")
    g.add_argument("--timesteps", type=int, default=None,
                   help="total agent-steps of training (default per algorithm: "
                        + ", ".join(f"{a} {DEFAULTS[a]['timesteps']:,}" for a in ALGOS) + ")")
    g.add_argument("--learning-rate", type=float, default=None,
                   help="initial learning rate, decayed linearly to --learning-rate-final")
    g.add_argument("--learning-rate-final", type=float, default=None, help="final learning rate")
    g.add_argument("--net-arch", type=str, default=None, help="hidden layer sizes, e.g. 128,128")
    g.add_argument("--batch-size", type=int, default=None, help="minibatch size")
    g.add_argument("--n-epochs", type=int, default=None, help="PPO epochs per rollout")
    g.add_argument("--gae-lambda", type=float, default=None, help="PPO GAE lambda")
    g.add_argument("--gradient-steps", type=int, default=None, help="SAC/TD3 gradient steps per vector step")
    g.add_argument("--buffer-size", type=int, default=None, help="SAC/TD3 replay buffer size")
    g.add_argument("--n-step-return", type=int, default=None,
                   help="SAC/TD3 n-step returns in the critic targets (1 = plain TD)")
    g.add_argument("--log-std-init", type=float, default=None,
                   help="initial log std of the Gaussian policy (in normalised action units)")
    g.add_argument("--max-train-minutes", type=float, default=9.0,
                   help="time budget of the training: if --timesteps do not fit at the measured speed, "
                        "train fewer (the learning-rate schedule follows) and stop at the budget "
                        "(a guard for a busy machine; 0 = no budget, fully reproducible)")
    g.add_argument("--seed", type=int, default=0, help="seed of the training run")
    g.add_argument("--device", default="cpu", help="torch device")
    g.add_argument("--threads", type=int, default=1,
                   help="torch threads (1 is the fastest on a small shared CPU)")

    add_game_arguments(p)
    g = p.add_argument_group("environment")
    g.add_argument("--n-agents", type=int, default=256, help="agents per training population")
    g.add_argument("--copies", type=int, default=1, help="independent training populations")
    g.add_argument("--n-steps", type=int, default=100, help="steps per episode (dt = T / n_steps)")
    g.add_argument("--state-scale", type=float, default=None,
                   help="length dividing the own-state observation (default: the initial law's standard "
                        "deviation; see minlqg_env.sb3.ObservationScaling.from_params)")
    g.add_argument("--mean-scale", type=float, default=None,
                   help="length dividing the population-mean observation (default: max |p_j|)")
    g.add_argument("--action-bound", type=float, default=None,
                   help="environment action bound (default 100); the policy acts in [-1, 1] times it")

    g = p.add_argument_group("evaluation and output")
    g.add_argument("--eval-episodes", type=int, default=5, help="evaluation episodes per policy")
    g.add_argument("--eval-agents", type=int, default=2000, help="agents per evaluation episode")
    g.add_argument("--eval-seed", type=int, default=12345, help="seed of the evaluation (the same for all)")
    g.add_argument("--no-baselines", action="store_true",
                   help="score only the trained policy and the expert")
    g.add_argument("--eval-only", action="store_true", help="do not train: score --model")
    g.add_argument("--model", type=str, default=None,
                   help="run directory (or its model.zip) to score with --eval-only")
    g.add_argument("--out", type=str, default=None, help="output directory (default runs/<name>)")
    g.add_argument("--name", type=str, default=None,
                   help="run name (default <algo>-<game>-seed<seed>, e.g. ppo-paper-seed0)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--no-plot", action="store_true", help="do not write comparison.png")
    g.add_argument("--verbose", type=int, default=0, help="SB3 verbosity")
    return p


def hyperparameters(args: argparse.Namespace) -> dict[str, Any]:
    """The algorithm's defaults with the command line's overrides."""
    hp = dict(DEFAULTS[args.algo])
    for key in ("timesteps", "learning_rate", "learning_rate_final", "batch_size", "n_epochs",
                "gae_lambda", "gradient_steps", "log_std_init", "n_step_return", "buffer_size"):
        value = getattr(args, key)
        if value is not None:
            if key not in hp:
                raise SystemExit(f"train.py: --{key.replace('_', '-')} does not apply to {args.algo}")
            hp[key] = value
    if args.net_arch is not None:
        try:
            hp["net_arch"] = [int(s) for s in args.net_arch.split(",") if s.strip()]
        except ValueError:
            raise SystemExit(
                f"train.py: --net-arch must be comma-separated integers, got {args.net_arch!r}"
            ) from None
    return hp


# ----------------------------------------------------------------------------- training
def _minibatch_size(buffer_size: int, requested: int) -> int:
    """The divisor of ``buffer_size`` closest to ``requested`` (so no minibatch is truncated)."""
    if requested >= buffer_size:
        return buffer_size
    n_batches = [d for d in range(1, buffer_size + 1) if buffer_size % d == 0]
    return min((buffer_size // d for d in n_batches), key=lambda b: (abs(math.log(b / requested)), -b))


def make_model(algo: str, venv: Any, hp: dict[str, Any], seed: int, device: str,
               tensorboard_log: str | None, verbose: int) -> Any:
    """An SB3 model for the vectorised environment ``venv`` (already reward-normalised)."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.utils import LinearSchedule

    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[hp["activation"]]
    lr = LinearSchedule(hp["learning_rate"], hp["learning_rate_final"], 1.0)
    common = dict(learning_rate=lr, gamma=hp["gamma"], seed=seed, device=device,
                  tensorboard_log=tensorboard_log, verbose=verbose)
    if algo == "ppo":
        policy_kwargs = dict(net_arch=dict(pi=list(hp["net_arch"]), vf=list(hp["net_arch"])),
                             activation_fn=activation, log_std_init=hp["log_std_init"])
        rollout = venv.unwrapped.n_steps  # one episode per rollout
        batch_size = _minibatch_size(rollout * venv.num_envs, hp["batch_size"])
        return PPO("MlpPolicy", venv, n_steps=rollout, batch_size=batch_size,
                   n_epochs=hp["n_epochs"], gae_lambda=hp["gae_lambda"], clip_range=hp["clip_range"],
                   ent_coef=hp["ent_coef"], vf_coef=hp["vf_coef"], max_grad_norm=hp["max_grad_norm"],
                   policy_kwargs=policy_kwargs, **common)
    off_policy = dict(buffer_size=hp["buffer_size"], learning_starts=hp["learning_starts"],
                      batch_size=hp["batch_size"], tau=hp["tau"], train_freq=hp["train_freq"],
                      gradient_steps=hp["gradient_steps"])
    if hp["n_step_return"] > 1:  # configured explicitly, so that loading the model does not warn
        from stable_baselines3.common.buffers import NStepReplayBuffer

        off_policy.update(replay_buffer_class=NStepReplayBuffer,
                          replay_buffer_kwargs={"n_steps": hp["n_step_return"], "gamma": hp["gamma"]})
    if algo == "sac":
        policy_kwargs = dict(net_arch=list(hp["net_arch"]), activation_fn=activation,
                             log_std_init=hp["log_std_init"])
        return SAC("MlpPolicy", venv, ent_coef=hp["ent_coef"], policy_kwargs=policy_kwargs,
                   **off_policy, **common)
    m = venv.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(m), hp["action_noise"] * np.ones(m))
    policy_kwargs = dict(net_arch=list(hp["net_arch"]), activation_fn=activation)
    return TD3("MlpPolicy", venv, action_noise=noise, policy_kwargs=policy_kwargs, **off_policy, **common)


def _time_limit_callback(seconds: float) -> Any:
    """An SB3 callback that fits training into ``seconds`` of wall time.

    Once 10% of the time has passed, it projects how many agent-steps fit at the average
    throughput so far and, if fewer than requested, plans for that many (re-estimated at every
    step, never above the request): the learning-rate schedule then decays over the run that
    fits, not over steps that would never be taken. It stops training at the deadline in any case.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class TimeBudget(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.triggered = False  # the time budget shortened the run
            self._start = 0.0
            self._start_steps = 0
            self._requested = 0

        def _on_training_start(self) -> None:
            self._start = time.perf_counter()
            self._start_steps = self.model.num_timesteps
            self._requested = self.model._total_timesteps

        def _on_step(self) -> bool:
            elapsed = time.perf_counter() - self._start
            if elapsed > seconds:
                self.triggered = True
                return False
            if elapsed > 0.1 * seconds:
                done = self.model.num_timesteps - self._start_steps
                projected = min(self._requested, self._start_steps + int(done * seconds / elapsed))
                # SB3's progress (learning-rate schedule) is num_timesteps / _total_timesteps.
                self.model._total_timesteps = projected
                self.triggered = projected < self._requested
            return self.model.num_timesteps < self.model._total_timesteps

    return TimeBudget()


def train(args: argparse.Namespace, params: MinLQGParams, out: Path) -> dict[str, Any]:
    """Train, save ``model.zip``, ``vecnormalize.pkl`` and ``config.json`` in ``out``; return the config."""
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.sb3_policy import CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE
    from minlqg_env.sb3 import ObservationScaling, vec_env

    hp = hyperparameters(args)
    scaling = ObservationScaling.from_params(params)
    if args.state_scale is not None:
        scaling = dataclasses.replace(scaling, state_scale=args.state_scale)
    if args.mean_scale is not None:
        scaling = dataclasses.replace(scaling, mean_scale=args.mean_scale)
    venv = vec_env(params, n_agents=args.n_agents, n_steps=args.n_steps, copies=args.copies,
                   seed=args.seed, action_bound=args.action_bound, obs_scaling=scaling)
    venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=hp["gamma"])
    tb = str(out / "tb") if importlib.util.find_spec("tensorboard") is not None else None
    progress = not args.no_progress and all(importlib.util.find_spec(m) for m in ("tqdm", "rich"))
    model = make_model(args.algo, venv, hp, args.seed, args.device, tb, args.verbose)
    base = venv.venv
    config = {
        "name": out.name,
        "algo": args.algo,
        "params": params.to_dict(),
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
        "hyperparameters": hp,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(json.dumps(config, indent=2))
    print(f"training {args.algo.upper()} for {hp['timesteps']:,} agent-steps: {base.n_agents} agents x "
          f"{base.copies} population(s), {base.n_steps} steps per episode -> {out}", flush=True)
    t0 = time.perf_counter()
    limit = _time_limit_callback(60.0 * args.max_train_minutes) if args.max_train_minutes > 0 else None
    # Off-policy algorithms count log_interval in episodes, and a population ends num_envs at once.
    log_interval = 1 if args.algo == "ppo" else 4 * venv.num_envs
    model.learn(total_timesteps=int(hp["timesteps"]), progress_bar=progress, tb_log_name=args.algo,
                callback=limit, log_interval=log_interval)
    config["train_seconds"] = round(time.perf_counter() - t0, 1)
    config["timesteps_done"] = int(model.num_timesteps)
    config["timesteps_planned"] = int(model._total_timesteps)  # < requested if the time budget bound
    config["stopped_by_time_limit"] = bool(limit is not None and limit.triggered)
    if config["stopped_by_time_limit"]:
        print(f"train.py: fitted into the {args.max_train_minutes:g}-minute budget: {model.num_timesteps:,} "
              f"of {int(hp['timesteps']):,} agent-steps (a busy machine?)", flush=True)
    model.save(out / MODEL_FILE)
    venv.save(str(out / VECNORMALIZE_FILE))
    (out / CONFIG_FILE).write_text(json.dumps(config, indent=2))
    venv.close()
    print(f"trained in {config['train_seconds']:.0f} s; saved {out / MODEL_FILE}", flush=True)
    return config


# ------------------------------------------------------------------------------ scoring
def score(policy: Any, label: str, params: MinLQGParams, args: argparse.Namespace,
          action_bound: float | None) -> dict[str, Any]:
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
        reports[name] = evaluate(pol, params=params, n_agents=args.eval_agents, n_steps=args.n_steps,
                                 episodes=args.eval_episodes, seed=args.eval_seed, equilibrium=equilibrium,
                                 action_bound=action_bound, name=name, progress=not args.no_progress)
    return reports


def summary(reports: dict[str, Any], label: str) -> dict[str, Any]:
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


def plot(reports: dict[str, Any], label: str, params: MinLQGParams, path: Path) -> None:
    """comparison.png: mean paths, final distributions and cost bars of the policy and the expert."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    r, ref = reports[label], reports[REFERENCE]
    fig = Figure(figsize=(14, 4.2), dpi=100, layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    for d in range(params.n):
        suffix = f"[{d}]" if params.n > 1 else ""
        ax1.plot(r.times, r.mean_path[:, d], color="C0", label=f"{label}{suffix}")
        ax1.plot(ref.times, ref.mean_path[:, d], color="C1", ls="--", label=f"{REFERENCE}{suffix}")
        ax1.plot(ref.times, ref.equilibrium_mean_path[:, d], color="k", lw=0.8, ls=":",
                 label=f"equilibrium xbar{suffix}")
    ax1.set_xlabel("t")
    ax1.set_ylabel("mean state")
    ax1.set_title("mean paths")
    ax1.legend(fontsize="small")
    x_pol, x_ref = r.terminal_states[:, 0], ref.terminal_states[:, 0]
    lo = min(x_pol.min(), x_ref.min(), params.destinations[:, 0].min()) - 1.0
    hi = max(x_pol.max(), x_ref.max(), params.destinations[:, 0].max()) + 1.0
    bins = np.linspace(lo, hi, 81)
    ax2.hist(x_pol, bins=bins, alpha=0.6, color="C0", label=label)
    ax2.hist(x_ref, bins=bins, alpha=0.6, color="C1", label=REFERENCE)
    for p in params.destinations[:, 0]:
        ax2.axvline(p, color="r", ls="--", lw=0.8)
    ax2.set_xlabel("x(T)" if params.n == 1 else "x(T)[0]")
    ax2.set_title("final distribution (last evaluation episode)")
    ax2.legend(fontsize="small")
    names = list(reports)
    top = 1.6 * max(ref.cost_mean, r.cost_mean if r.cost_mean < 3 * ref.cost_mean else 0.0)
    bottoms = np.zeros(len(names))
    for i, part in enumerate(("state", "control", "terminal")):
        vals = np.array([reports[n].cost_parts[part] for n in names])
        ax3.bar(names, vals, bottom=bottoms, color=f"C{i + 2}", label=part)
        bottoms += vals
    costs = np.array([reports[n].cost_mean for n in names])
    ax3.errorbar(names, costs, yerr=[reports[n].cost_ci95 for n in names], fmt="none", ecolor="k", capsize=3)
    for i, c in enumerate(costs):
        ax3.text(i, min(c, top), f"{c:.0f}", ha="center", va="bottom", fontsize="small")
    ax3.axhline(ref.cost_mean, color="k", lw=0.8, ls=":")
    ax3.set_ylim(0.0, top * 1.08)
    ax3.set_ylabel("cost per agent (bars above the frame are cut)")
    ax3.set_title("cost by part")
    ax3.tick_params(axis="x", labelrotation=30)
    ax3.legend(fontsize="small", loc="upper left")
    fig.suptitle(f"{label} vs the mean-field equilibrium")
    fig.savefig(path)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# --------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Train (unless ``--eval-only``), score, print the table, write ``report.json``; return it."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.eval_only and args.model is None:
        parser.error("--eval-only needs --model PATH (a run directory or its model.zip)")
    if args.model is not None and not args.eval_only:
        parser.error("--model is only used with --eval-only")
    import torch

    torch.set_num_threads(max(1, args.threads))
    from baselines.sb3_policy import SB3Policy
    from minlqg_env.evaluation import comparison_table

    t_start = time.perf_counter()
    if args.eval_only:
        policy = SB3Policy.load(args.model, device=args.device)
        config = policy.config
        game_given = args.preset is not None or game_overrides(args)
        params = game_from_args(args) if game_given or policy.params is None else policy.params
        model_dir = Path(args.model) if Path(args.model).is_dir() else Path(args.model).parent
        out = Path(args.out) if args.out else model_dir
        out.mkdir(parents=True, exist_ok=True)
        label = f"{config.get('algo', 'sb3')} (trained)"
    else:
        params = game_from_args(args)
        name = args.name or f"{args.algo}-{game_tag(args)}-seed{args.seed}"
        out = Path(args.out) if args.out else Path("runs") / name
        config = train(args, params, out)
        policy = SB3Policy.load(out, device=args.device)  # what users load: round-trips the save
        label = f"{args.algo} (trained)"
    policy.name = label
    print(f"scoring {label} and the baselines: {args.eval_episodes} episodes of {args.eval_agents} agents, "
          f"seed {args.eval_seed}", flush=True)
    t_eval = time.perf_counter()
    reports = score(policy, label, params, args, action_bound=config.get("action_bound"))
    eval_seconds = time.perf_counter() - t_eval
    table = comparison_table(reports, reference=REFERENCE)
    summ = summary(reports, label)
    print()
    print(table)
    print()
    print(f"{label}: cost {summ['cost_ratio']:.4f} x the expert's ({100 * summ['gap_to_expert']:+.2f}%), "
          f"exploitability {100 * summ['exploitability_over_expert_cost']:.2f}% of the expert's cost "
          f"(goal: both within {100 * GOAL:.0f}%: "
          f"{'met' if all(summ['goal'].values()) else 'not met'})")
    report = {
        "config": config,
        "summary": summ,
        "table": table,
        "evaluation": {"episodes": args.eval_episodes, "n_agents": args.eval_agents, "seed": args.eval_seed,
                       "n_steps": args.n_steps, "seconds": round(eval_seconds, 1)},
        "total_seconds": round(time.perf_counter() - t_start, 1),
        "reports": {k: r.to_dict() for k, r in reports.items()},
    }
    report = _jsonable(report)
    (out / "report.json").write_text(json.dumps(report, indent=2, allow_nan=False))
    if not args.no_plot and importlib.util.find_spec("matplotlib") is not None:
        plot(reports, label, params, out / "comparison.png")
    print(f"wrote {out / 'report.json'}" + ("" if args.no_plot else f" and {out / 'comparison.png'}"))
    return report


if __name__ == "__main__":
    main(sys.argv[1:])
