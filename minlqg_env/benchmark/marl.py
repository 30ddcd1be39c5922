"""BenchMARL trials of a sweep: ``mappo``, ``ippo``, ``masac`` and ``iddpg`` (:data:`MARL_ALGOS`).

A BenchMARL trial trains BenchMARL's own algorithm (``<Algo>Config.get_from_yaml()``, its default
MLP ``MlpConfig.get_from_yaml()``, parameters shared within the group) on the trial's game, as a
task of :mod:`minlqg_env.integrations.benchmarl` on the native TorchRL environment, with the trial's
seed and a population of the sweep's ``n_agents`` and ``n_steps`` (``copies`` populations at a
time), then scores the learned policy with :func:`minlqg_env.training.score` -- the evaluation,
seeds, expert row and baselines of a ``train.py`` run -- into the same row of ``results.csv``.

Budget, in agent-steps like every trial (the environment steps of one agent, summed over agents and
episodes): the sweep's ``--timesteps``, by default that of the SB3 counterpart of the algorithm
(:data:`MARL_ALGOS`: ``ppo``'s for ``mappo`` and ``ippo``, ``sac``'s for ``masac``, ``td3``'s for
``iddpg``). BenchMARL counts frames, one step of one population, so ``max_n_frames =
ceil(timesteps / n_agents)`` (:func:`minlqg_env.integrations.benchmarl.frames`); an iteration
collects one episode of every population (``n_steps x n_agents x copies`` agent-steps, SB3 PPO's
rollout), and the run ends after whole iterations, so ``timesteps`` in the row (BenchMARL's
``total_frames x n_agents``) is the budget rounded up to an iteration.
:func:`minlqg_env.integrations.benchmarl.experiment_config` lists the other settings (BenchMARL's
defaults, ``gamma = 1``); the sweep's ``--benchmarl FIELD=VALUE`` sets any other field of BenchMARL's
experiment, algorithm or model config, or an option of the Min-LQG task (``shaping``, ``reward_scale``,
``normalize``: :class:`minlqg_env.integrations.benchmarl.TaskConfig`;
:func:`minlqg_env.integrations.benchmarl.checked_overrides`); ``--benchmarl scale_mapping='"game"'`` gives the
stochastic actors (``mappo``, ``ippo``, ``masac``) the initial exploration of ``train.py``'s PPO on each trial's game,
:func:`exploration_scale_mapping` (BenchMARL's own ``biased_softplus_1.0`` by default). The
``train.py`` hyperparameter options (``--learning-rate``, ...) apply to the SB3 trials only.

Curve: :class:`minlqg_env.integrations.benchmarl.ExploitabilityCurve`, the points of a ``train.py`` run
(after the first update at or past each multiple of the config's :attr:`~minlqg_env.training.TrainConfig.
eval_freq`, by default ``timesteps / 10``, and after the last update; ``--eval-freq 0``: none) on the
``curve_agents``, ``curve_episodes`` and ``eval_seed`` of ``train.py``'s curve. The trial's folder holds
BenchMARL's experiment (``config.pkl`` and its final checkpoint, which
:meth:`minlqg_env.integrations.torchrl.TorchRLPolicy.load_benchmarl` reloads), ``report.json`` and
``curves.csv``.

This module imports nothing heavy; :func:`run_benchmarl` imports BenchMARL (the ``torchrl`` extra).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from minlqg_env.training.defaults import CURVE_POINTS, DEFAULTS, EXPLORATION, exploration_log_std

__all__ = ["MARL_ALGOS", "curve_freq", "exploration_scale_mapping", "marl_timesteps", "run_benchmarl", "scored"]

MARL_ALGOS = {"mappo": "ppo", "ippo": "ppo", "masac": "sac", "iddpg": "td3"}
"""The sweep's BenchMARL algorithms (BenchMARL's names) and their SB3 counterparts, whose default budget they get."""


def marl_timesteps(algo: str, timesteps: int | None) -> int:
    """The budget in agent-steps of a BenchMARL trial: ``timesteps``, else its SB3 counterpart's default."""
    return timesteps if timesteps is not None else int(DEFAULTS[MARL_ALGOS[algo]]["timesteps"])


def exploration_scale_mapping(params: Any, action_bound: float | None = None, scale: float = EXPLORATION) -> str:
    """BenchMARL's ``scale_mapping`` whose initial exploration is that of ``train.py``'s PPO on the game ``params``.

    :func:`minlqg_env.integrations.benchmarl.tanh_normal_scale_mapping` of ``c_0 = exp(exploration_log_std(params,
    action_bound, scale))`` (:func:`minlqg_env.training.defaults.exploration_log_std`): a pre-tanh std of ``scale``
    crossing controls ``scale d / (T b)`` in units of the bound (default
    :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`), that of PPO's initial Gaussian policy. The paper's game gets
    ``biased_softplus_0.75_0.01``, ``planar-3`` ``biased_softplus_0.0519615_0.00519615``.
    """
    from minlqg_env.core import DEFAULT_ACTION_BOUND

    bound = DEFAULT_ACTION_BOUND if action_bound is None else action_bound
    initial = math.exp(exploration_log_std(params, bound, scale))  # checks the arguments
    from minlqg_env.integrations.benchmarl import tanh_normal_scale_mapping

    return tanh_normal_scale_mapping(initial)


def curve_freq(eval_freq: int | None, timesteps: int, update: int) -> int:
    """The curve's period in agent-steps (0: none), as :attr:`minlqg_env.training.TrainConfig.curve_freq`:
    ``eval_freq``, by default ``ceil(timesteps / CURVE_POINTS)``, at least one update (an iteration)."""
    if eval_freq == 0:
        return 0
    return max(eval_freq or math.ceil(timesteps / CURVE_POINTS), update)


def run_benchmarl(trial: Any, out: Path) -> tuple[dict[str, Any], Path, list[dict[str, float]]]:
    """Run the BenchMARL trial ``trial`` (a :class:`~minlqg_env.benchmark.Trial`) into ``out / trial.name``; return
    its report (the keys of a ``train.py`` ``report.json`` that the row reads), its folder and its curve."""
    from minlqg_env.integrations.torchrl import TorchRLPolicy

    config = trial.train_config(out)
    timesteps = marl_timesteps(trial.algo, config.timesteps)
    experiment, curve = _experiment(trial, config, timesteps)
    experiment.run()
    run = {
        "framework": "benchmarl",
        "timesteps_planned": timesteps,
        "timesteps_done": int(experiment.total_frames) * config.n_agents,
        "max_n_frames": experiment.config.max_n_frames,
        "frames_done": int(experiment.total_frames),
        "iterations": int(experiment.n_iters_performed),
        "experiment_folder": str(experiment.folder_name),
        "experiment": _plain(experiment.config),
        "algorithm_config": _plain(experiment.algorithm_config),
        "task": dict(experiment.task.config),
    }
    return scored(trial, config, TorchRLPolicy.from_benchmarl(experiment, name=trial.algo), run, curve)


def scored(trial: Any, config: Any, policy: Any, run: dict[str, Any], curve: Any) -> tuple[dict, Path, list]:
    """Score the trained ``policy`` of ``trial`` as a ``train.py`` run is scored (:func:`minlqg_env.training.score`
    with ``config``'s evaluation), write ``report.json`` (``run`` its ``config``, with the algorithm) and the curve
    (``curve.history``; ``None``: no curve) into ``config.run_folder``; return the report, the folder, the curve."""
    from minlqg_env.io import atomic_write_json
    from minlqg_env.training import write_curves
    from minlqg_env.training.scoring import evaluation_settings, score, summary

    reports = score(policy, trial.algo, config, action_bound=config.action_bound, progress=False)
    report = {
        "config": {"algorithm": trial.algo, **run},
        "summary": summary(reports, trial.algo),
        "evaluation": evaluation_settings(config),
        "reports": {name: r.to_dict() for name, r in reports.items()},
    }
    folder = config.run_folder
    atomic_write_json(folder / "report.json", report)
    rows = [dict(row) for row in curve.history] if curve is not None else []
    if rows:
        write_curves(curve, folder, plot=config.plot, title=trial.name)
    return report, folder, rows


def _experiment(trial: Any, config: Any, timesteps: int) -> tuple[Any, Any]:
    """The BenchMARL ``Experiment`` of ``trial`` (its ``TrainConfig`` ``config``, a budget of ``timesteps``
    agent-steps) in ``config.run_folder``, and its curve callback (``None`` without a curve)."""
    from minlqg_env.integrations.benchmarl import (
        GAME_EXPLORATION,
        Experiment,
        ExploitabilityCurve,
        algorithm_config,
        checked_overrides,
        experiment_config,
        model_config,
        task,
        torch,
        with_overrides,
    )

    _log_to_current_stderr()
    overrides = checked_overrides({key: json.loads(value) for key, value in trial.benchmarl}, list(MARL_ALGOS))
    if overrides["algorithm"].get("scale_mapping") == GAME_EXPLORATION:  # the trial's game's own exploration
        overrides["algorithm"]["scale_mapping"] = exploration_scale_mapping(config.game, config.action_bound)
    folder = config.run_folder
    folder.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.threads)
    experiment_cfg = experiment_config(
        agent_steps=timesteps,
        n_agents=config.n_agents,
        n_steps=config.n_steps,
        populations=config.copies,
        folder=folder,
        gamma=DEFAULTS[MARL_ALGOS[trial.algo]]["gamma"],
        device=config.device,
        overrides=overrides["experiment"],
    )
    the_task = task(
        config.game,
        name=trial.game_label.upper().replace("-", "_"),
        n_agents=config.n_agents,
        n_steps=config.n_steps,
        action_bound=config.action_bound,
        **overrides["task"],
    )
    freq = curve_freq(config.eval_freq, timesteps, config.n_steps * config.n_agents * config.copies)
    curve = None
    if freq:
        curve = ExploitabilityCurve(
            config.game,
            freq,
            n_agents=config.curve_agents,
            episodes=config.curve_episodes,
            seed=config.eval_seed,
            n_steps=config.n_steps,
            action_bound=config.action_bound,
        )
    experiment = Experiment(
        task=the_task,
        algorithm_config=with_overrides(algorithm_config(trial.algo), overrides["algorithm"]),
        model_config=with_overrides(model_config(), overrides["model"]),
        seed=trial.seed,
        config=experiment_cfg,
        callbacks=[] if curve is None else [curve],
    )
    return experiment, curve


class _CurrentStderr:
    """A stream that writes to ``sys.stderr`` as it is at each write: a handler on it never holds a file that a
    trial has closed since (``logging.lastResort`` follows ``sys.stderr`` the same way)."""

    def write(self, text: str) -> int:
        import sys

        return sys.stderr.write(text)

    def flush(self) -> None:
        import sys

        sys.stderr.flush()


_CURRENT_STDERR = _CurrentStderr()
_FRAMEWORK_LOGGERS = ("torchrl", "tensordict", "benchmarl")


def _log_to_current_stderr(names: tuple[str, ...] = _FRAMEWORK_LOGGERS) -> None:
    """Make the stream handlers of the loggers ``names`` write to the current ``sys.stderr`` at every record.

    torchrl's and tensordict's handlers hold the stream of the process when they were imported, which in a
    sweep's worker is the first trial's log file, closed when that trial ends: the next BenchMARL trial of the
    worker failed ("I/O operation on closed file", from ``setStream``'s flush of the closed file). The stream is
    replaced without a flush of the old one, so a closed file is simply dropped."""
    import logging

    for name in names:
        for handler in logging.getLogger(name).handlers:
            if type(handler) is logging.StreamHandler:  # the frameworks' own, not a file or a capture of pytest's
                handler.acquire()
                try:
                    handler.stream = _CURRENT_STDERR
                finally:
                    handler.release()


def _plain(config: Any) -> dict[str, Any]:
    """A BenchMARL config dataclass as JSON values (classes and other objects by name)."""
    import dataclasses

    out = {}
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if isinstance(value, type):
            value = value.__name__
        elif not isinstance(value, (str, int, float, bool, type(None), list, dict)):
            value = repr(value)
        out[field.name] = value
    return out
