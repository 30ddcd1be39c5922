"""A training run: :func:`train` a :class:`~.config.TrainConfig` into its run folder, score it, report.

``train(config)`` checks what depends on the machine (the torch device, the output folder: one that
holds a finished run is refused unless ``overwrite``), builds the run in a hidden sibling folder
(:class:`~.folders.StagedRun`), trains, saves ``model.zip``, ``vecnormalize.pkl``, ``config.json``,
``game.toml`` and the learning curve, renames the folder into place, then scores the saved model
(reloaded as users load it) with every baseline and writes ``report.json`` (and the plots).

Ctrl-C: :class:`TrainingInterrupted` (a ``KeyboardInterrupt``), raised once the run folder is
consistent -- a checkpoint marked ``"interrupted": true`` in ``config.json`` when training was cut
short (never in place of a previous run), the trained run when scoring was -- with one line saying
what was kept in its ``message``. ``train.py`` prints that line and exits with code 130.

``resume=True`` (``train.py --resume``) continues such a checkpoint, with the same config: its model
and optimiser state (``model.zip``), reward statistics (``vecnormalize.pkl``), replay buffer (SAC,
TD3: ``replay_buffer.pkl``), learning curve and TensorBoard logs, for the agent-steps left
(``reset_num_timesteps=False``; the environment is re-seeded from the seed and the steps done).
The resumed run is staged like a new one and replaces the checkpoint when it ends (or when it is
interrupted in turn, as a later checkpoint); ``config.json`` lists ``resumed_from``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.io import atomic_write_json, prog_name, to_jsonable
from minlqg_env.training.config import TrainConfig
from minlqg_env.training.defaults import CURVES_FILE, GAME_FILE
from minlqg_env.training.folders import REPLAY_BUFFER_FILE, StagedRun, read_run_config, run_folder_problem, run_status
from minlqg_env.training.models import (
    PlannedLinearSchedule,
    device_problem,
    make_model,
    make_venv,
    training_callback,
)
from minlqg_env.training.scoring import score_and_report

__all__ = [
    "NOT_THE_RUN",
    "PROG",
    "TrainResult",
    "TrainingInterrupted",
    "check",
    "curve_callback",
    "folder_problem",
    "read_curves",
    "resume_problem",
    "train",
    "versions",
    "write_curves",
]

PROG = ("minlqg-train", "train.py")
"""The training command's names (console entry, script), for its messages."""


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """What :func:`train` returns.

    Attributes
    ----------
    path : Path
        The run folder (``model.zip``, ``config.json``, ... and ``report.json``); load it with
        ``minlqg_env.integrations.sb3.SB3Policy.load(path)``.
    report : dict
        The report written to ``report.json`` (``config``, ``summary``, ``table``, ``reports``, ...).
    curves : tuple of dict
        The learning curve, one row per evaluation (the keys of ``minlqg_env.integrations.sb3.CURVE_KEYS``).
    """

    path: Path
    report: dict[str, Any]
    curves: tuple[dict[str, float], ...] = ()


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`train`, raised after the run folder was left consistent.

    ``message`` is one line saying what was kept; ``path`` the folder that holds it (``None`` when
    nothing was kept).
    """

    def __init__(self, message: str, path: Path | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = path


NOT_THE_RUN = ("out", "name", "command", "overwrite", "resume", "verbose", "threads", "plot")
"""The :class:`TrainConfig` fields that do not change what is trained: ``resume`` ignores them."""


def _trained_as(config: TrainConfig) -> dict[str, Any]:
    """What ``config`` trains, as JSON values: its fields but :data:`NOT_THE_RUN`, the hyperparameters resolved."""
    out = {k: v for k, v in config.to_dict().items() if k not in (*NOT_THE_RUN, "hyperparameters", "timesteps")}
    return _leaves(to_jsonable({**out, **config.resolved_hyperparameters()}))


def _leaves(value: Any, path: str = "") -> dict[str, Any]:
    """``{"game.types[0].Q[0][0]": 0.1, ...}``: the scalars of nested dicts and lists, by path."""
    if isinstance(value, dict):
        items = [(f"{path}.{k}" if path else str(k), v) for k, v in value.items()]
    elif isinstance(value, list) and value:
        items = [(f"{path}[{i}]", v) for i, v in enumerate(value)]
    else:
        return {path: value}
    return {k: v for name, item in items for k, v in _leaves(item, name).items()}


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def resume_problem(config: TrainConfig) -> str | None:
    """Why ``config`` cannot resume the run in its folder (``None`` if it can): the folder holds no
    run, a finished one, or one made with another config."""
    out = config.run_folder
    saved = read_run_config(out)
    if saved is None or not (out / "model.zip").is_file() or not (out / "vecnormalize.pkl").is_file():
        return f"--resume: {out} holds no run to resume (model.zip, vecnormalize.pkl and config.json)"
    status = run_status(saved)
    if not status["partial"]:
        return f"--resume: the run in {out} is complete, nothing to resume (--overwrite trains it again)"
    try:
        theirs = _trained_as(TrainConfig.from_dict(saved["train_config"]))
    except (KeyError, TypeError, ValueError) as exc:
        return f"--resume: the run in {out} cannot be resumed (its config.json: {exc})"
    mine = _trained_as(config)
    differ = sorted(k for k in {*mine, *theirs} if mine.get(k) != theirs.get(k))
    if differ:
        shown = "; ".join(f"{k} {_shown(theirs.get(k))} there, {_shown(mine.get(k))} here" for k in differ[:3])
        more = f" and {len(differ) - 3} more" if len(differ) > 3 else ""
        return f"--resume: the run in {out} was made with other options ({shown}{more}); resume it with its own"
    return None


def folder_problem(config: TrainConfig) -> str | None:
    """Why the run folder of ``config`` must not receive its run (:func:`resume_problem` when resuming,
    else :func:`~minlqg_env.training.folders.run_folder_problem`); ``None`` if it may."""
    if config.resume:
        return resume_problem(config)
    return run_folder_problem(config.run_folder, config.overwrite, "--out" if config.out else "run folder")


def check(config: TrainConfig) -> None:
    """The checks that depend on the machine: the torch device and the run folder (``ValueError``)."""
    problem = device_problem(config.device) or folder_problem(config)
    if problem:
        raise ValueError(problem)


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


def _run_config(config: TrainConfig, hp: dict[str, Any], base: Any) -> dict[str, Any]:
    """The run's ``config.json`` (before training; :func:`_train_into` adds how it went).

    ``train_config`` is :meth:`TrainConfig.to_dict` without ``out``, ``command`` and ``resume`` (the folder
    is the one that holds the file, the command line is ``command``): ``TrainConfig.from_dict`` of it
    re-makes the run (in ``runs/<name>`` unless given another ``out``).
    """
    return {
        "name": config.run_folder.name,
        "algo": config.algorithm,
        "params": config.game.to_dict(),
        "game": config.game_name,
        "n_agents": base.n_agents,
        "copies": base.copies,
        "n_steps": base.n_steps,
        "action_bound": base.action_bound,
        "obs_scaling": base.obs_scaling.to_dict(),
        "normalisation": {"observations": "fixed scaling (obs_scaling)", "rewards": "VecNormalize"},
        "seed": config.seed,
        "device": config.device,
        "threads": config.threads,
        "hyperparameters": hp,
        "max_train_minutes": config.max_train_minutes,
        "game_file": GAME_FILE,
        "versions": versions(),
        "command": list(config.command),
        "train_config": {k: v for k, v in config.to_dict().items() if k not in ("out", "command", "resume")},
    }


def curve_callback(config: TrainConfig, callback: Callable[[dict[str, float]], Any] | None = None) -> Any:
    """The learning-curve callback (``None`` when ``config.curve_freq`` is 0), scored on ``eval_seed``.

    ``callback``, if given, is called with each learning-curve row as it is recorded.
    """
    from minlqg_env.integrations.sb3 import ExploitabilityCallback

    freq = config.curve_freq
    if freq == 0:
        return None
    curve = ExploitabilityCallback(
        config.game,
        eval_freq=freq,
        n_agents=config.curve_agents,
        episodes=config.curve_episodes,
        seed=config.eval_seed,
        n_steps=config.n_steps,
    )
    if callback is not None:
        record = curve.record

        def record_and_call() -> dict[str, float]:
            row = record()
            callback(dict(row))
            return row

        curve.record = record_and_call
    return curve


def write_curves(curve: Any, folder: Path, plot: bool, title: str = "") -> None:
    """``curves.csv`` (one row per evaluation, :data:`minlqg_env.integrations.sb3.CURVE_KEYS` and the training's
    clocks :data:`~minlqg_env.progress.CLOCK_KEYS`) and ``curves.png``."""
    import csv
    import io

    from minlqg_env.integrations.sb3 import CURVE_KEYS
    from minlqg_env.io import atomic_write_text
    from minlqg_env.progress import CLOCK_KEYS

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=(*CURVE_KEYS, *CLOCK_KEYS), lineterminator="\n")
    writer.writeheader()
    writer.writerows(curve.history)
    atomic_write_text(folder / CURVES_FILE, buf.getvalue())
    if plot and curve.history:
        from minlqg_env.plots.training import plot_learning_curve

        plot_learning_curve(curve.history, title=title or folder.name).savefig(folder / "curves.png", format="png")


def read_curves(path: Path) -> list[dict[str, float]]:
    """The rows of a ``curves.csv`` (:func:`write_curves`), as numbers (``timesteps`` an integer; an empty
    cell, a column that an earlier release did not write, NaN)."""
    import csv

    def number(key: str, value: str) -> float:
        return int(value) if key == "timesteps" else float(value) if value != "" else float("nan")

    with open(path, newline="", encoding="utf-8") as f:
        return [{k: number(k, v) for k, v in row.items()} for row in csv.DictReader(f)]


def _close_progress_bar(bar: Any) -> None:
    """Stop a progress bar left running by an interrupted ``learn`` (its display thread would
    otherwise die noisily at interpreter exit)."""
    if bar is not None and getattr(bar, "pbar", None) is not None:
        try:
            bar.on_training_end()
        except Exception:  # noqa: BLE001 - cosmetic: the bar is gone either way
            pass


def _progress_callback() -> Any:
    """SB3's rich progress bar on a terminal; in a log (stdout piped or redirected, or no rich),
    a plain line per tenth of the training at most every 5 s (:class:`minlqg_env.progress.LineProgress`)."""
    from minlqg_env.integrations.sb3 import BaseCallback, ProgressBarCallback
    from minlqg_env.progress import LineProgress, is_interactive

    if is_interactive(sys.stdout) and all(importlib.util.find_spec(m) for m in ("tqdm", "rich")):
        return ProgressBarCallback()

    class LineProgressCallback(BaseCallback):
        def _on_training_start(self) -> None:
            total = self.locals["total_timesteps"] - self.model.num_timesteps
            self.line = LineProgress(total, "training", unit="agent-steps", file=sys.stdout, min_seconds=5.0)

        def _on_step(self) -> bool:
            self.line.update(self.training_env.num_envs)
            return True

    return LineProgressCallback()


def _learn(
    model: Any,
    config: TrainConfig,
    hp: dict[str, Any],
    schedule: PlannedLinearSchedule,
    num_envs: int,
    curve: Any,
    progress: bool,
) -> tuple[Any, bool]:
    """Run ``model.learn`` (with the learning-curve callback ``curve``, if any); return the schedule
    callback and whether Ctrl-C interrupted it."""
    from minlqg_env.integrations.sb3 import CallbackList

    minutes = config.max_train_minutes
    budget = training_callback(schedule, 60.0 * minutes if minutes > 0 else None)
    bar = _progress_callback() if progress else None
    # Off-policy algorithms count log_interval in episodes, and a population ends num_envs at once.
    log_interval = 1 if config.algorithm == "ppo" else 4 * num_envs
    left = int(hp["timesteps"]) - (model.num_timesteps if config.resume else 0)
    try:
        model.learn(
            total_timesteps=max(left, 0),
            callback=CallbackList([budget, *([curve] if curve else []), *([bar] if bar else [])]),
            tb_log_name=config.algorithm,
            log_interval=log_interval,
            reset_num_timesteps=not config.resume,
        )
    except KeyboardInterrupt:
        _close_progress_bar(bar)
        return budget, True
    return budget, False


def _curve_record(curve: Any, train_seconds: float) -> dict[str, Any]:
    """``config.json``'s ``"curve"``: the curve's settings, its evaluations' wall time and their share of the rest,
    and the training's CPU and wall seconds without them (``train_cpu_seconds``, ``train_wall_seconds``: what
    ``--resume`` continues the curve's ``cpu_seconds`` and ``wall_seconds`` from)."""
    eval_s = curve.eval_seconds
    cpu, wall = curve.clock.read()
    return {
        "eval_freq": curve.eval_freq,
        "n_agents": curve.n_agents,
        "episodes": curve.episodes,
        "seed": curve.seed,
        "points": len(curve.history),
        "eval_seconds": round(eval_s, 1),
        "overhead": round(eval_s / max(train_seconds - eval_s, 1e-9), 3),
        "train_cpu_seconds": cpu,
        "train_wall_seconds": wall,
    }


def _save(config: TrainConfig, model: Any, venv: Any, curve: Any, folder: Path, run_config: dict[str, Any]) -> None:
    from minlqg_env.integrations.sb3 import CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE

    try:
        model.logger.close()  # flush the TensorBoard events before the folder is moved
    except Exception:  # noqa: BLE001 - no logger was set up (interrupted early)
        pass
    model.save(folder / MODEL_FILE)
    venv.save(str(folder / VECNORMALIZE_FILE))
    if run_config["interrupted"] and config.algorithm != "ppo":  # for --resume
        model.save_replay_buffer(folder / REPLAY_BUFFER_FILE)
    config.game.to_file(folder / GAME_FILE)
    if curve is not None:
        plot = config.plot and importlib.util.find_spec("matplotlib") is not None
        title = f"{config.algorithm} on {config.game_name}, seed {config.seed}"
        write_curves(curve, folder, plot=plot, title=title)
    atomic_write_json(folder / CONFIG_FILE, run_config)


def _resumed_model(config: TrainConfig, hp: dict[str, Any], schedule: Any, folder: Path, **common: Any) -> tuple:
    """``(venv, model)`` of the interrupted run in ``config.run_folder``, to continue in ``folder``.

    The model with its optimiser state, the reward statistics, the replay buffer (SAC, TD3) and the
    TensorBoard logs (copied into ``folder``); the environment and the model re-seeded from
    ``(seed, agent-steps done)``, so that the episodes after the resume are new ones.
    """
    import shutil

    from minlqg_env.integrations.sb3 import MODEL_FILE, PPO, SAC, TD3, VECNORMALIZE_FILE, VecNormalize

    out = config.run_folder
    done = int(read_run_config(out)["timesteps_done"])
    seed = int(np.random.SeedSequence([config.seed, done]).generate_state(1)[0] >> 1)
    fresh = make_venv(dataclasses.replace(config, seed=seed), hp)
    venv = VecNormalize.load(str(out / VECNORMALIZE_FILE), fresh.venv)
    venv.training = True
    if (out / "tb").is_dir() and common.get("tensorboard_log"):
        shutil.copytree(out / "tb", folder / "tb")
    algo = {"ppo": PPO, "sac": SAC, "td3": TD3}[config.algorithm]
    schedules = {"learning_rate": schedule, "lr_schedule": schedule}  # the pickled ones are not this run's
    common = {k: v for k, v in common.items() if k != "seed"}
    model = algo.load(out / MODEL_FILE, env=venv, custom_objects=schedules, **common)
    model.set_random_seed(seed)
    if config.algorithm != "ppo":
        if (out / REPLAY_BUFFER_FILE).is_file():
            model.load_replay_buffer(out / REPLAY_BUFFER_FILE)
        else:
            print(f"{prog_name(*PROG)}: {out} has no {REPLAY_BUFFER_FILE}: the replay buffer starts empty", flush=True)
    return venv, model


def _start(config: TrainConfig, folder: Path, callback: Callable | None) -> tuple:
    """``(hp, schedule, venv, model, run_config, curve)`` of a new run, or of the resumed one."""
    hp = config.resolved_hyperparameters()
    tb = str(folder / "tb") if importlib.util.find_spec("tensorboard") is not None else None
    schedule = PlannedLinearSchedule(hp["learning_rate"], hp["learning_rate_final"], hp["timesteps"])
    common = dict(seed=config.seed, device=config.device, tensorboard_log=tb, verbose=config.verbose)
    if config.resume:
        venv, model = _resumed_model(config, hp, schedule, folder, **common)
    else:
        venv = make_venv(config, hp)
        model = make_model(config.algorithm, venv, hp, schedule, **common)
    run_config = _run_config(config, hp, venv.venv)
    curve = curve_callback(config, callback)
    if config.resume:
        before = read_run_config(config.run_folder)
        run_config["resumed_from"] = [*before.get("resumed_from", []), int(model.num_timesteps)]
        run_config["train_seconds_before"] = float(before["train_seconds"])  # already counts the parts before it
        if curve is not None and (config.run_folder / CURVES_FILE).is_file():
            curve.history.extend(read_curves(config.run_folder / CURVES_FILE))
        if curve is not None:  # the clocks go on (NaN: a checkpoint of a release that did not count them)
            counted = before.get("curve") or {}
            cpu, wall = (counted.get(f"train_{k}_seconds") for k in ("cpu", "wall"))
            curve.clock.offset = tuple(float("nan") if v is None else float(v) for v in (cpu, wall))
    return hp, schedule, venv, model, run_config, curve


def _train_into(
    config: TrainConfig, folder: Path, progress: bool, callback: Callable | None
) -> tuple[dict[str, Any], tuple[dict[str, float], ...]]:
    """Train (or resume); save the run into ``folder``; return its ``config.json`` and the learning curve.

    Ctrl-C during ``learn`` ends training early: the files are saved all the same, with
    ``"interrupted": true`` in the config.
    """
    from minlqg_env.integrations.sb3 import MODEL_FILE

    hp, schedule, venv, model, run_config, curve = _start(config, folder, callback)
    base = venv.venv
    what = f"resuming {config.algorithm.upper()} at {model.num_timesteps:,} of" if config.resume else "training"
    algo = "" if config.resume else f" {config.algorithm.upper()} for"
    print(
        f"{what}{algo} {hp['timesteps']:,} agent-steps: {base.n_agents} agents x "
        f"{base.copies} population(s), {base.n_steps} steps per episode -> {config.run_folder}",
        flush=True,
    )
    t0 = time.perf_counter()
    budget, interrupted = _learn(model, config, hp, schedule, venv.num_envs, curve, progress)
    seconds = time.perf_counter() - t0
    run_config["train_seconds"] = round(run_config.get("train_seconds_before", 0.0) + seconds, 1)
    if curve is not None:
        run_config["curve"] = _curve_record(curve, run_config["train_seconds"])
    run_config["timesteps_done"] = int(model.num_timesteps)
    run_config["timesteps_planned"] = int(schedule.planned)  # < requested if the time budget bound
    run_config["stopped_by_time_limit"] = bool(budget.triggered)
    run_config["interrupted"] = interrupted
    if budget.triggered and not interrupted:
        print(
            f"{prog_name(*PROG)}: fitted into the {config.max_train_minutes:g}-minute budget: "
            f"{model.num_timesteps:,} of {int(hp['timesteps']):,} agent-steps (a busy machine?)",
            flush=True,
        )
    _save(config, model, venv, curve, folder, run_config)
    venv.close()
    if not interrupted:
        print(f"trained in {run_config['train_seconds']:.0f} s; saved {config.run_folder / MODEL_FILE}", flush=True)
    return run_config, tuple(dict(row) for row in (curve.history if curve is not None else ()))


def _train_staged(
    config: TrainConfig, progress: bool, callback: Callable | None
) -> tuple[dict[str, Any], tuple[dict[str, float], ...]]:
    """Train in a staged folder and move it into place (see the module doc for Ctrl-C)."""
    out = config.run_folder
    staged = StagedRun(out)
    held = "the interrupted run it resumed" if config.resume else "the previous run"
    previous = f" ({out} still holds {held})" if staged.replaces_a_run else ""
    try:
        run_config, curves = _train_into(config, staged.path, progress, callback)
        if run_config["interrupted"] and previous and not config.resume:  # a later checkpoint replaces its own
            staged.discard()
            done = run_config["timesteps_done"]
            raise TrainingInterrupted(f"interrupted after {done:,} agent-steps; nothing new was kept{previous}")
        staged.commit()
    except TrainingInterrupted:
        raise
    except KeyboardInterrupt:
        staged.discard()
        raise TrainingInterrupted(f"interrupted; nothing was kept{previous}") from None
    finally:
        staged.discard()  # an error: nothing half-written is left behind (no-op once committed)
    if run_config["interrupted"]:
        raise TrainingInterrupted(
            f"interrupted after {run_config['timesteps_done']:,} of {run_config['timesteps_planned']:,} agent-steps: "
            f"kept a checkpoint in {out} (model.zip, vecnormalize.pkl, config.json marked interrupted; not scored; "
            "the same command with --resume continues it)",
            out,
        )
    return run_config, curves


def train(
    config: TrainConfig, *, progress: bool = True, callback: Callable[[dict[str, float]], Any] | None = None
) -> TrainResult:
    """Train, save and score the run of ``config``; return its folder, report and learning curve.

    Parameters
    ----------
    config : TrainConfig
        The run (checked when made; the device and the output folder are checked here, before
        any work or file write: ``ValueError`` with the message ``train.py`` prints).
    progress : bool
        Show the progress bars of training and scoring.
    callback : callable, optional
        Called with each learning-curve row (a dict with the keys of ``minlqg_env.integrations.sb3.CURVE_KEYS``:
        ``timesteps``, ``exploitability``, ``exploitability_pct``, ``cost_gap``, ...) as soon as it is
        measured, during training; its return value is ignored.

    Raises
    ------
    TrainingInterrupted
        On Ctrl-C (a ``KeyboardInterrupt``), once the folder holds a consistent checkpoint or nothing.
    """
    if not isinstance(config, TrainConfig):
        raise TypeError(f"config must be a TrainConfig, got {type(config).__name__}")
    started = time.perf_counter()
    try:
        check(config)
        from minlqg_env.integrations.sb3 import torch

        torch.set_num_threads(config.threads)
    except KeyboardInterrupt:
        raise TrainingInterrupted("interrupted before anything was written") from None
    run_config, curves = _train_staged(config, progress, callback)
    from minlqg_env.integrations.sb3 import SB3Policy

    out = config.run_folder
    note = {"source": "run", "same_as_trained": True, "message": "scoring on the game it was trained on"}
    try:
        policy = SB3Policy.load(out, device=config.device)  # what users load: round-trips the save
        label = f"{config.algorithm} (trained)"
        report = score_and_report(config, run_config, policy, label, game_note=note, started=started, progress=progress)
    except KeyboardInterrupt:
        message = f"interrupted while scoring: kept the trained run in {out} (no report written)"
        raise TrainingInterrupted(message, out) from None
    return TrainResult(out, report, curves)
