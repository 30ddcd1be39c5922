"""What a training run is: :class:`TrainConfig`, checked when it is made.

A config names the algorithm, the game, the seed, the budget in agent-steps, the hyperparameters
(overrides of :data:`~minlqg_env.training.defaults.DEFAULTS`), the environment, the evaluation and
the output folder. Every value is checked in ``__post_init__`` (``TypeError`` for a value of the
wrong kind, ``ValueError`` for one out of range, with the messages ``train.py`` gives); the checks
that depend on the machine (the torch device, the output folder) are made by
:func:`minlqg_env.training.train` before any work. :meth:`TrainConfig.to_dict` /
:meth:`TrainConfig.from_dict` round-trip it through JSON (it is saved in every run's
``config.json`` under ``"train_config"``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from minlqg_env import validation
from minlqg_env.core import DEFAULT_ACTION_BOUND
from minlqg_env.params import MinLQGParams
from minlqg_env.training.defaults import CURVE_POINTS, DEFAULTS, game_scaled, hyperparameters

__all__ = ["TrainConfig"]


def _paper() -> MinLQGParams:
    return MinLQGParams.paper()


def _positive_float(name: str, value: Any) -> float:
    return validation.real_number(name, value, positive=True)


def _unit(name: str, value: Any) -> float:
    v = validation.real_number(name, value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return v


def _target_entropy(name: str, value: Any) -> float | str:
    return value if value == "auto" else validation.real_number(name, value)


def _net_arch(name: str, value: Any) -> list[int]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{name} must be a list of positive integers, got {value!r}")
    sizes = [validation.positive_int(name, v) for v in value]
    if not sizes:
        raise ValueError(f"{name} must hold at least one layer size, got {value!r}")
    return sizes


_HP_RULES = {
    "timesteps": validation.positive_int,
    "learning_rate": _positive_float,
    "learning_rate_final": lambda n, v: validation.real_number(n, v, nonnegative=True),
    "batch_size": validation.positive_int,
    "n_epochs": validation.positive_int,
    "gae_lambda": _unit,
    "gradient_steps": validation.positive_int,
    "log_std_init": validation.real_number,
    "n_step_return": validation.positive_int,
    "buffer_size": validation.positive_int,
    "net_arch": _net_arch,
    "shaping": validation.flag,
    "ent_coef_init": _positive_float,
    "target_entropy": _target_entropy,
    "action_noise": lambda n, v: validation.real_number(n, v, nonnegative=True),
    "target_policy_noise": lambda n, v: validation.real_number(n, v, nonnegative=True),
    "target_noise_clip": lambda n, v: validation.real_number(n, v, nonnegative=True),
}


def _optional(check: Any, name: str, value: Any) -> Any:
    return None if value is None else check(name, value)


def _text(name: str, value: Any, *, optional: bool = False) -> str | None:
    if value is None and optional:
        return None
    if isinstance(value, Path):
        return str(value)
    if not isinstance(value, str) or not value:
        raise TypeError(f"{name} must be a non-empty string, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run of :func:`minlqg_env.training.train` (frozen; checked when made).

    Parameters
    ----------
    algorithm : str
        One of :data:`~minlqg_env.training.defaults.ALGOS` (``"ppo"``, ``"sac"``, ``"td3"``).
    game : MinLQGParams
        The game (default: the paper's Section V game).
    game_name : str
        Its short name, for the run's name and ``config.json`` (``"paper"``, ``"paper-Q10"``).
    seed : int
        Seed of the training.
    timesteps : int, optional
        The budget in agent-steps (default: the algorithm's, ``DEFAULTS[algorithm]["timesteps"]``).
    hyperparameters : mapping
        Overrides of ``DEFAULTS[algorithm]`` (``learning_rate``, ``net_arch``, ``n_epochs``, ...);
        a key the algorithm does not have is refused.
    n_agents, copies, n_steps : int
        Agents per training population, populations, steps per episode.
    state_scale, mean_scale, action_bound : float, optional
        Observation scaling and the action bound (default: the game's, 100).
    max_train_minutes : float
        Opt-in wall-clock budget of the training (0: none, the fixed schedule, reproducible).
    eval_episodes, eval_agents, eval_seed : int
        The scoring of the trained policy and the baselines.
    baselines : bool
        Score the baselines too (else only the trained policy and the expert).
    eval_freq : int, optional
        Learning curve every ``eval_freq`` agent-steps (default timesteps / 10; 0: no curve), rounded
        up to one policy update (:attr:`curve_freq`).
    curve_agents, curve_episodes : int
        Agents and episodes of each learning-curve evaluation.
    out, name : str, optional
        The run folder (default ``runs/<name>``, ``name`` default ``<algorithm>-<game_name>-seed<seed>``).
    overwrite : bool
        Replace a finished run in ``out`` (else such a folder is refused).
    resume : bool
        Continue the interrupted run in ``out`` (``train.py --resume``): its saved model, optimiser
        state, reward statistics and (SAC, TD3) replay buffer, for the agent-steps left of
        ``timesteps``; the run must have been made with the same config (the fields that do not change
        what is trained aside: :data:`~minlqg_env.training.run.NOT_THE_RUN`). Excludes ``overwrite``.
    plot : bool
        Write ``curves.png`` and ``comparison.png`` (when matplotlib is installed).
    device : str
        Torch device (``cpu``, ``cuda``, ``cuda:0``, ``mps`` or ``auto``).
    threads : int
        Torch threads.
    verbose : int
        SB3 verbosity.
    command : tuple of str
        The command line that made this config (recorded in ``config.json``; empty for a library call).
    """

    algorithm: str = "ppo"
    game: MinLQGParams = dataclasses.field(default_factory=_paper)
    game_name: str = "paper"
    seed: int = 0
    timesteps: int | None = None
    hyperparameters: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    n_agents: int = 256
    copies: int = 1
    n_steps: int = 100
    state_scale: float | None = None
    mean_scale: float | None = None
    action_bound: float | None = None
    max_train_minutes: float = 0.0
    eval_episodes: int = 5
    eval_agents: int = 2000
    eval_seed: int = 12345
    baselines: bool = True
    eval_freq: int | None = None
    curve_agents: int = 1000
    curve_episodes: int = 2
    out: str | None = None
    name: str | None = None
    overwrite: bool = False
    resume: bool = False
    plot: bool = True
    device: str = "cpu"
    threads: int = 1
    verbose: int = 0
    command: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.game, MinLQGParams):
            raise TypeError(f"game must be a MinLQGParams, got {type(self.game).__name__}")
        if not isinstance(self.algorithm, str) or self.algorithm not in DEFAULTS:
            raise ValueError(f"algorithm must be one of {list(DEFAULTS)}, got {self.algorithm!r}")
        if not isinstance(self.hyperparameters, Mapping):
            raise TypeError(f"hyperparameters must be a mapping, got {type(self.hyperparameters).__name__}")
        if "timesteps" in self.hyperparameters:
            raise ValueError("hyperparameters: give the budget as TrainConfig.timesteps, not a hyperparameter")
        hp = {k: _HP_RULES[k](k, v) if k in _HP_RULES else v for k, v in self.hyperparameters.items()}
        hyperparameters(self.algorithm, hp)  # a key the algorithm does not have: ValueError
        self._set("hyperparameters", hp)
        self._set("timesteps", _optional(validation.positive_int, "timesteps", self.timesteps))
        self._check_numbers()
        self._set("game_name", _text("game_name", self.game_name))
        self._set("out", _text("out", self.out, optional=True))
        self._set("name", _text("name", self.name, optional=True))
        self._set("device", _text("device", self.device))
        self._set("command", tuple(str(c) for c in self.command))

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def _check_numbers(self) -> None:
        for name in ("n_agents", "copies", "n_steps", "eval_episodes", "eval_agents", "curve_agents"):
            self._set(name, validation.positive_int(name, getattr(self, name)))
        self._set("curve_episodes", validation.positive_int("curve_episodes", self.curve_episodes))
        self._set("threads", validation.positive_int("threads", self.threads))
        self._set("verbose", validation.nonnegative_int("verbose", self.verbose))
        self._set("seed", validation.seed(self.seed))
        self._set("eval_seed", validation.seed(self.eval_seed, "eval_seed"))
        self._set("eval_freq", _optional(validation.nonnegative_int, "eval_freq", self.eval_freq))
        for name in ("state_scale", "mean_scale", "action_bound"):
            self._set(name, _optional(_positive_float, name, getattr(self, name)))
        minutes = validation.real_number("max_train_minutes", self.max_train_minutes, nonnegative=True)
        self._set("max_train_minutes", minutes)
        for name in ("baselines", "overwrite", "resume", "plot"):
            self._set(name, validation.flag(name, getattr(self, name)))
        if self.resume and self.overwrite:
            raise ValueError("resume and overwrite exclude each other (resume continues the run in the folder)")

    # ------------------------------------------------------------------------------- derived
    def resolved_hyperparameters(self) -> dict[str, Any]:
        """``DEFAULTS[algorithm]`` with the overrides and the budget (a fresh dict); a game-scaled setting left
        ``None`` (PPO's and SAC's ``log_std_init``, SAC's entropy target, TD3's noises, ...) is the game's,
        :func:`~minlqg_env.training.defaults.game_scaled` at the run's action bound and ``n_steps``."""
        hp = hyperparameters(self.algorithm, {"timesteps": self.timesteps, **self.hyperparameters})
        bound = DEFAULT_ACTION_BOUND if self.action_bound is None else self.action_bound
        return game_scaled(self.algorithm, hp, self.game, bound, self.n_steps)

    @property
    def run_name(self) -> str:
        """``name``, or ``<algorithm>-<game_name>-seed<seed>`` (e.g. ``ppo-paper-seed0``)."""
        return self.name or f"{self.algorithm}-{self.game_name}-seed{self.seed}"

    @property
    def run_folder(self) -> Path:
        """``out``, or ``runs/<run_name>``."""
        return Path(self.out) if self.out else Path("runs") / self.run_name

    @property
    def update_steps(self) -> int:
        """Agent-steps between two policy updates: one rollout, ``n_steps x n_agents x copies`` for PPO,
        one vector step of ``n_agents x copies`` (``train_freq`` of them) for SAC and TD3."""
        population = self.n_agents * self.copies
        if self.algorithm == "ppo":
            return self.n_steps * population
        return int(self.resolved_hyperparameters()["train_freq"]) * population

    @property
    def curve_freq(self) -> int:
        """The learning curve's period in agent-steps (0: no curve): ``eval_freq``, by default
        ``ceil(timesteps / CURVE_POINTS)``, rounded up to :attr:`update_steps` (the policy changes only
        at an update). The curve then has at most ``timesteps / curve_freq + 1`` points, so at most
        ``CURVE_POINTS + 1`` by default, whatever ``timesteps``."""
        if self.eval_freq == 0:
            return 0
        freq = self.eval_freq or math.ceil(self.resolved_hyperparameters()["timesteps"] / CURVE_POINTS)
        return max(freq, self.update_steps)

    # --------------------------------------------------------------------------------- JSON
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (the game as :meth:`MinLQGParams.to_dict`); :meth:`from_dict` inverts it."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["game"] = self.game.to_dict()
        out["hyperparameters"] = {k: list(v) if k == "net_arch" else v for k, v in self.hyperparameters.items()}
        out["command"] = list(self.command)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """The config of :meth:`to_dict` (``ValueError`` for a key that is not a field)."""
        if not isinstance(data, Mapping):
            raise TypeError(f"a TrainConfig dict must be a mapping, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown TrainConfig key(s): {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        values = dict(data)
        if "game" in values and not isinstance(values["game"], MinLQGParams):
            values["game"] = MinLQGParams.from_dict(values["game"])
        if "command" in values:
            values["command"] = tuple(values["command"])
        return cls(**values)
