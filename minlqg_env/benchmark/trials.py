"""One trial of a sweep: one training run (algorithm x game x seed), and its result file.

A :class:`Trial` holds the sweep's shared :class:`~minlqg_env.training.TrainConfig`; its
:meth:`Trial.train_config` is that config with the trial's algorithm, game, seed and folder.
:func:`run_trial` is the function every backend runs (in a worker process or a Ray task): it calls
:func:`minlqg_env.training.train` -- the same code path as ``python train.py`` -- writing the run
into ``OUT/<trial>/``, its output into ``OUT/logs/<trial>.log``, and then the trial's result (the
row of ``results.csv``, the baselines' numbers and the learning curve) atomically into
``OUT/trials/<trial>.json``. A trial whose result file says ``"status": "ok"`` is complete and is
skipped on a rerun; any error (a game file that does not load, an exception during training) is
caught and its message recorded in the result file with ``"status": "failed"``, and the trial is
retried on a rerun.

Fictitious play (:data:`FP_ALGOS`): a trial of ``fp-exact`` (exact best responses, the reference) or
``fp-ppo`` (PPO best responses) runs :func:`minlqg_env.learning.fictitious_play` for
:attr:`Trial.fp_iterations` iterations with the trial's seed, a population of the config's ``n_agents``
and ``n_steps``, and scores its final population policy with :func:`minlqg_env.training.score` -- the
same evaluation, seeds and baselines as a ``train.py`` run -- into the same row. Its budget in
agent-steps counts what the loop simulated: ``iterations x n_agents x n_steps x episodes`` for the mean
paths its best responses answered, plus the RL oracle's training steps (``fp-ppo`` gets
``timesteps / iterations`` of them per iteration when the sweep sets ``--timesteps``). Its curve is
one point per iteration (the iteration's own measurement, with the loop's CPU and wall seconds so far,
``cpu_seconds`` and ``wall_seconds``: its measurements included), its folder holds ``report.json`` and
``learning.json`` (:meth:`~minlqg_env.learning.LearningResult.to_dict`).

BenchMARL (:data:`~minlqg_env.benchmark.marl.MARL_ALGOS`): a trial of ``mappo``, ``ippo``, ``masac`` or ``iddpg``
trains BenchMARL's own algorithm on the trial's game for the budget in agent-steps and is scored the same way
(:mod:`minlqg_env.benchmark.marl`, which says how the budget maps to BenchMARL's frames); ``rllib-ppo``
(:data:`~minlqg_env.benchmark.rllib_ppo.RLLIB_ALGOS`) trains RLlib's PPO, in RLlib's own virtualenv
(:mod:`minlqg_env.benchmark.rllib_ppo`).

Identity: a trial is named ``<algo>-<game>-seed<seed>`` (:attr:`Trial.name`), where ``<game>`` is the suite
game's name (``paper``, ``random-7``) when the game is exactly that game, else the game's label and its
short hash (:func:`minlqg_env.suite.short_hash`): ``ppo-paper-Q10-1a2b3c4d-seed0`` for ``--Q 10`` on the
paper's game, ``ppo-my_game-5e6f7a8b-seed0`` for a game file. Every row of ``results.csv`` carries the
identity columns :data:`IDENTITY_COLUMNS`: the full game hash, the suite's version, the package's version
and :func:`lock_hash`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import time
import traceback
from pathlib import Path
from typing import Any

import minlqg_env
from minlqg_env import suite, validation
from minlqg_env.benchmark.marl import MARL_ALGOS
from minlqg_env.benchmark.rllib_ppo import RLLIB_ALGOS
from minlqg_env.benchmark.thresholds import THRESHOLD_COLUMNS, time_to_threshold
from minlqg_env.io import atomic_write_json, one_line
from minlqg_env.params import MinLQGParams
from minlqg_env.training.config import TrainConfig
from minlqg_env.training.defaults import ALGOS, CURVES_FILE
from minlqg_env.training.games import game_name, load_game, names_a_file

__all__ = [
    "FP_ALGOS",
    "IDENTITY_COLUMNS",
    "LOCK_FILES",
    "RESULT_COLUMNS",
    "Trial",
    "is_complete",
    "lock_hash",
    "read_result",
    "record_failure",
    "run_fictitious_play",
    "run_trial",
]

FP_ALGOS = {"fp-exact": "exact", "fp-ppo": "ppo"}
"""The sweep's fictitious-play algorithms and their best-response oracles (``minlqg_env.learning.fictitious_play``)."""
FP_EPISODES = 4
"""Episodes of each measurement of a fictitious-play trial's population (``fictitious_play``'s default)."""

IDENTITY_COLUMNS = ("game_hash", "suite_version", "package_version", "lock_hash")
"""What a row is a result of, besides algorithm, game and seed: :func:`minlqg_env.suite.game_hash` of the game
played, :data:`minlqg_env.suite.VERSION`, ``minlqg_env.__version__`` and :func:`lock_hash`."""

RESULT_COLUMNS = (
    "trial",
    "algorithm",
    "game",
    "seed",
    *IDENTITY_COLUMNS,
    "timesteps",
    "wall_seconds",
    "cost_gap_pct",
    "exploitability_pct",
    "exploitability",
    "equilibrium_cost",
    "cdm_error",
    "mean_path_error",
    *THRESHOLD_COLUMNS,
    "status",
    "error",
)
"""The columns of ``results.csv``: the metrics of :data:`minlqg_env.evaluation.METRIC_KEYS` (``cost_gap_pct`` and
``exploitability_pct`` in % of ``equilibrium_cost`` J*, the MFG expert's cost on the same seeds; ``exploitability``
in cost units); :data:`~.thresholds.THRESHOLD_COLUMNS` the agent-steps and CPU-seconds until the learning curve's
exploitability first fell below 5%, 2% and 1% (:func:`~.thresholds.time_to_threshold`; empty: never)."""


LOCK_FILES = ("constraints.txt", "constraints-rllib.txt")
"""The locks beside the package's source folder: the main one, and RLlib's (its own virtualenv, ``.venv-rllib``)."""


def _pins(text: str) -> dict[str, str]:
    """``{name: version}`` of the ``name==version`` lines of a lock file (comments and markers dropped)."""
    pins = {}
    for line in text.splitlines():
        name, sep, version = line.split("#", 1)[0].split(";", 1)[0].strip().partition("==")
        if sep:
            pins[name.strip()] = version.strip()
    return pins


def _matches(pins: dict[str, str]) -> bool:
    """Whether no package of ``pins`` is installed here at another version (a local tag such as ``+cpu`` aside)."""
    from importlib import metadata

    for name, version in pins.items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
        if installed.split("+", 1)[0] != version.split("+", 1)[0]:
            return False
    return True


@functools.cache
def lock_hash() -> str:
    """The sha256 (hex) of the lock this environment was installed from: of :data:`LOCK_FILES` beside the package's
    source folder (a source checkout or an editable install), the first none of whose pins is installed at another
    version (``importlib.metadata``), so a trial run in RLlib's virtualenv records ``constraints-rllib.txt``; the
    main lock's when none matches; ``"unknown"`` when there is no lock there (an installed wheel)."""
    folder = Path(minlqg_env.__file__).resolve().parent.parent
    locks = {}
    for name in LOCK_FILES:
        try:
            locks[name] = (folder / name).read_bytes()
        except OSError:
            continue
    if not locks:
        return "unknown"
    chosen = next(
        (data for data in locks.values() if _matches(_pins(data.decode("utf-8")))), next(iter(locks.values()))
    )
    return hashlib.sha256(chosen).hexdigest()


@dataclasses.dataclass(frozen=True)
class Trial:
    """One run of a sweep: ``algo`` on ``game`` (a suite game, ``random:SEED`` or a game file) with ``seed``.

    ``config`` holds the settings every trial of the sweep shares (its algorithm, game, seed and
    output folder are replaced by the trial's, :meth:`train_config`); ``overrides`` are the game's
    scalar overrides (``{"Q": 10.0}``), applied to every game; ``train_args`` are the same settings as
    ``train.py`` options, recorded in the result (the trial's command line, :meth:`argv`);
    ``fp_iterations`` the iterations of a fictitious-play trial (:data:`FP_ALGOS`); ``benchmarl`` the settings of a
    BenchMARL trial's configs (``(field, JSON value)`` pairs, ``--benchmarl FIELD=VALUE``; :data:`MARL_ALGOS`).
    """

    algo: str
    game: str
    seed: int
    config: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    overrides: tuple[tuple[str, float], ...] = ()
    train_args: tuple[str, ...] = ()
    fp_iterations: int = 30
    benchmarl: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", validation.seed(self.seed))
        object.__setattr__(self, "fp_iterations", validation.positive_int("fp_iterations", self.fp_iterations))

    @property
    def is_file(self) -> bool:
        """Whether :attr:`game` is a game file (else a named game; :func:`~minlqg_env.training.games.names_a_file`)."""
        return names_a_file(self.game)

    @property
    def game_label(self) -> str:
        """The game's label: the suite game (``random-7`` for ``random:7``) or the game file's stem, and the
        overrides (``paper-Q10``; :func:`~minlqg_env.training.games.game_name`)."""
        return game_name(self.game, None, dict(self.overrides))

    @functools.cached_property
    def params(self) -> MinLQGParams | None:
        """The game played (``None`` if it does not load: the trial then fails with the reason)."""
        try:
            return load_game(self.game, None, dict(self.overrides))
        except ValueError:
            return None

    @property
    def game_hash(self) -> str:
        """:func:`minlqg_env.suite.game_hash` of the game played (empty if it does not load)."""
        return "" if self.params is None else suite.game_hash(self.params)

    @property
    def name(self) -> str:
        """The trial's folder name: ``ppo-paper-seed0`` for a suite game, ``ppo-paper-Q10-1a2b3c4d-seed0`` for an
        ad-hoc one (its label and short hash; see the module docstring)."""
        ident = self.game_label
        if (self.is_file or self.overrides) and self.params is not None:
            ident += f"-{self.game_hash[:8]}"
        return f"{self.algo}-{ident}-seed{self.seed}"

    def identity(self) -> dict[str, str]:
        """The identity columns of the trial's row (:data:`IDENTITY_COLUMNS`)."""
        values = (self.game_hash, suite.VERSION, minlqg_env.__version__, lock_hash())
        return dict(zip(IDENTITY_COLUMNS, values, strict=True))

    def argv(self, out: Path) -> list[str]:
        """The ``train.py`` command line equivalent to this trial, writing into ``out / name`` (a record); for a
        fictitious-play trial the ``train.py`` options it shares and its ``minlqg-learn`` options."""
        game = ["--preset", self.game] if self.game in suite.names() else ["--game", self.game]
        if self.algo in MARL_ALGOS or self.algo in RLLIB_ALGOS:  # no train.py equivalent: the one-trial sweep
            one = ["--algos", self.algo, "--games", self.game, "--seeds", str(self.seed), "--out", str(out)]
            one += [f"--benchmarl={key}={value}" for key, value in self.benchmarl]
            return [*self.train_args, *one]
        if self.algo in FP_ALGOS:
            learn = ["--best-response", FP_ALGOS[self.algo], "--iterations", str(self.fp_iterations)]
            return [*self.train_args, *game, "--seed", str(self.seed), *learn, "--out", str(Path(out) / self.name)]
        run = ["--algo", self.algo, *game, "--seed", str(self.seed), "--out", str(Path(out) / self.name)]
        return [*self.train_args, *run, "--no-progress", "--overwrite"]

    def train_config(self, out: Path) -> TrainConfig:
        """The trial's :class:`~minlqg_env.training.TrainConfig`, writing into ``out / name`` (for a
        fictitious-play or BenchMARL trial: the game, seed, population and scoring; its algorithm is the shared one's).

        Raises ``ValueError`` for a game that does not load (the message names the file and the field).
        """
        try:
            params = load_game(self.game, None, dict(self.overrides))
        except ValueError as exc:
            raise ValueError(f"invalid game: {exc}") from None
        return dataclasses.replace(
            self.config,
            algorithm=self.algo if self.algo in ALGOS else self.config.algorithm,
            game=params,
            game_name=self.game_label,
            seed=self.seed,
            out=str(Path(out) / self.name),
            name=None,
            overwrite=True,
            command=("train.py", *self.argv(out)),
        )

    def result_path(self, out: Path) -> Path:
        return Path(out) / "trials" / f"{self.name}.json"


def read_result(path: Path) -> dict[str, Any] | None:
    """The result file at ``path`` (``None`` if absent or unreadable: the trial is then rerun). A finished
    trial's row of an earlier release gets its time-to-threshold cells from its stored curve."""
    try:
        result = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(result, dict):
        return None
    row = result.get("row")
    if isinstance(row, dict) and row.get("status") == "ok" and not set(THRESHOLD_COLUMNS) <= set(row):
        row.update({k: v for k, v in time_to_threshold(result.get("curve") or []).items() if k not in row})
    return result


def is_complete(trial: Trial, out: Path) -> bool:
    """Whether ``trial`` has a complete result in ``out`` (``"status": "ok"``)."""
    result = read_result(trial.result_path(out))
    return result is not None and result.get("row", {}).get("status") == "ok"


def _curve(folder: Path) -> list[dict[str, float]]:
    from minlqg_env.training.run import read_curves

    path = folder / CURVES_FILE
    return read_curves(path) if path.is_file() else []


def _ok_result(
    trial: Trial, report: dict[str, Any], folder: Path, seconds: float, curve: list | None = None
) -> dict[str, Any]:
    summ, reports = report["summary"], report["reports"]
    label = summ["policy"]
    curve = _curve(folder) if curve is None else curve
    row = {
        "trial": trial.name,
        "algorithm": trial.algo,
        "game": trial.game_label,
        "seed": trial.seed,
        **trial.identity(),
        "timesteps": report["config"]["timesteps_done"],
        "wall_seconds": round(seconds, 1),
        **{key: summ[key] for key in ("cost_gap_pct", "exploitability_pct", "exploitability", "equilibrium_cost")},
        "cdm_error": summ["cdm_error"],
        "mean_path_error": reports[label]["mean_path_error"],
        **time_to_threshold(curve),
        "status": "ok",
        "error": "",
    }
    baselines = {
        name: {key: r[key] for key in ("cost_gap_pct", "exploitability_pct", "exploitability", "cdm_error")}
        for name, r in reports.items()
        if name != label
    }
    return {"row": row, "cost": summ["cost"], "baselines": baselines, "curve": curve, "argv": trial.argv(folder.parent)}


def _failed_result(trial: Trial, out: Path, error: str, seconds: float) -> dict[str, Any]:
    row = {key: "" for key in RESULT_COLUMNS}
    row.update(trial=trial.name, algorithm=trial.algo, game=trial.game_label, seed=trial.seed, **trial.identity())
    row.update(wall_seconds=round(seconds, 1), status="failed", error=one_line(error))
    return {"row": row, "baselines": {}, "curve": [], "argv": trial.argv(out)}


def record_failure(trial: Trial, out: str | Path, error: str) -> dict[str, Any]:
    """Write and return a failed result for ``trial`` (e.g. its worker process died)."""
    result = _failed_result(trial, Path(out), one_line(error), 0.0)
    trial.result_path(Path(out)).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(trial.result_path(Path(out)), result)
    return result


def run_trial(trial: Trial, out: str | Path) -> dict[str, Any]:
    """Run ``trial`` (one :func:`minlqg_env.training.train`) into ``out``; write and return its result
    (never raises for a failing trial: the exception's message is in the result, its traceback in the log)."""
    from minlqg_env import training
    from minlqg_env.benchmark.marl import run_benchmarl
    from minlqg_env.benchmark.rllib_ppo import run_rllib

    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    (out / "trials").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with (out / "logs" / f"{trial.name}.log").open("w", encoding="utf-8") as log:
        try:
            with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
                if trial.algo in FP_ALGOS:
                    report, folder, curve = run_fictitious_play(trial, out)
                elif trial.algo in MARL_ALGOS:
                    report, folder, curve = run_benchmarl(trial, out)
                elif trial.algo in RLLIB_ALGOS:
                    report, folder, curve = run_rllib(trial, out)
                else:
                    done = training.train(trial.train_config(out), progress=False)
                    report, folder, curve = done.report, done.path, None
            result = _ok_result(trial, report, folder, time.perf_counter() - t0, curve)
        except Exception as exc:  # noqa: BLE001 - a failing trial must not stop the sweep
            traceback.print_exc(file=log)
            result = _failed_result(trial, out, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    atomic_write_json(trial.result_path(out), result)
    return result


def _fp_options(trial: Trial, config: TrainConfig) -> dict[str, Any]:
    """``fictitious_play``'s RL-oracle options of ``trial`` (none for the exact oracle)."""
    if FP_ALGOS[trial.algo] == "exact" or config.timesteps is None:
        return {}
    return {"timesteps": max(config.timesteps // trial.fp_iterations, 1)}


def run_fictitious_play(trial: Trial, out: Path) -> tuple[dict[str, Any], Path, list[dict[str, float]]]:
    """Run a fictitious-play trial (see the module docstring) into ``out / trial.name``; return its report
    (the keys of a ``train.py`` ``report.json`` that the row reads), its folder and its curve."""
    from minlqg_env.evaluation import METRIC_KEYS
    from minlqg_env.learning import fictitious_play
    from minlqg_env.training.scoring import evaluation_settings, score, summary

    config = trial.train_config(out)
    learned = fictitious_play(
        config.game,
        FP_ALGOS[trial.algo],
        iterations=trial.fp_iterations,
        n_agents=config.n_agents,
        n_steps=config.n_steps,
        episodes=FP_EPISODES,
        seed=trial.seed,
        progress=False,
        **_fp_options(trial, config),
    )
    per_measure = config.n_agents * config.n_steps * FP_EPISODES
    curve = [
        {
            "timesteps": row["iteration"] * per_measure + row["agent_steps"],
            **{k: row[k] for k in METRIC_KEYS},
            "cpu_seconds": row["cpu_seconds"],
            "wall_seconds": row["seconds"],
        }
        for row in learned.history
    ]
    label = trial.algo
    reports = score(learned.policy, label, config, action_bound=None, progress=False)
    report = {
        "config": {"algorithm": trial.algo, "timesteps_done": curve[-1]["timesteps"], **learned.config},
        "summary": summary(reports, label),
        "evaluation": evaluation_settings(config),
        "reports": {name: r.to_dict() for name, r in reports.items()},
    }
    folder = config.run_folder
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_json(folder / "report.json", report)
    atomic_write_json(folder / "learning.json", learned.to_dict())
    return report, folder, curve
