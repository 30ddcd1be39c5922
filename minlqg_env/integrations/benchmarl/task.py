"""BenchMARL tasks for the Min-LQG game, on the native TorchRL environment.

>>> from benchmarl.algorithms import MappoConfig
>>> from benchmarl.experiment import Experiment, ExperimentConfig
>>> from benchmarl.models import MlpConfig
>>> from minlqg_env.integrations.benchmarl import MinLQGTask
>>> task = MinLQGTask.PAPER.get_task()                        # or get_from_yaml("my_task.yaml")
>>> experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
...                         model_config=MlpConfig.get_from_yaml(), seed=0,
...                         config=ExperimentConfig.get_from_yaml())   # doctest: +SKIP
>>> experiment.run()                                           # doctest: +SKIP

The tasks follow BenchMARL's own pattern (its ``vmas`` and ``pettingzoo`` modules): an enum
:class:`MinLQGTask` of the named games (``PAPER``, ``PAPER_Q10``, ``PAPER_Q20``, ``PLANAR_3``,
``HETERO_2``, the presets :data:`minlqg_env.params.PRESETS`) and a :class:`MinLQGClass`
(BenchMARL's ``TaskClass``) that builds a :class:`minlqg_env.integrations.torchrl.MinLQGTorchEnv` of
``num_envs`` populations. Any other game is a task too: :func:`task` takes a
:class:`~minlqg_env.params.MinLQGParams` (stored in the config as ``MinLQGParams.to_dict()``, so
the experiment's ``config.pkl`` and logs hold plain values).

The configuration is the dataclass :class:`TaskConfig` (BenchMARL type-checks task configs with
such a dataclass); ``MinLQGTask.X.get_task()`` uses its defaults, ``get_from_yaml(path)`` reads a
YAML file with the same keys, and ``get_task(config={...})`` takes a dict.

Units. By default the task trains on normalised spaces (actions in [-1, 1] times the action
bound, observations scaled as :class:`minlqg_env.wrappers.ObservationScaling` does) and on rewards
multiplied by ``reward_scale`` (default :func:`default_reward_scale`, about 1 / the cost of an
agent that never moves): BenchMARL's PPO does not normalise advantages, and the raw costs of the
default game are ~10^4. They also carry the terminal shaping of :mod:`minlqg_env.shaping` (``shaping``,
default on: each step pays the change of the terminal potential, ``r + Phi_{k+1}(x_{k+1}) - Phi_k(x_k)``;
MAPPO's exploitability on the paper's game went from 143% to 10% of J* with it, docs/results.md). BenchMARL's
logged returns are therefore in scaled, shaped units (an episode's: ``reward_scale`` times its return minus
``Phi_0(x_0)``); the exact
per-agent costs of each episode are logged by :meth:`MinLQGClass.log_info` as
``collection/agents/episode_cost`` (and its parts; BenchMARL's own
``collection/agents/info/<key>`` is the mean over all steps of the costs paid so far). BenchMARL's
evaluation calls no task hook: the callback :class:`~.callbacks.EvaluationMetrics` logs the
evaluation episodes' costs (``eval/agents/episode_cost``), the choice distribution and, optionally,
the exact exploitability; :class:`minlqg_env.integrations.torchrl.TorchRLPolicy` scores a trained
policy in the environment's units.

This module imports benchmarl (and so torch and torchrl); :mod:`minlqg_env` never imports it.
"""

from __future__ import annotations

import copy
import functools
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase, RewardScaling, Transform

from minlqg_env.dynamics import quadratic_form
from minlqg_env.integrations.torchrl.env import COST_KEYS, GROUP, MinLQGTorchEnv
from minlqg_env.params import PRESETS, MinLQGParams, preset
from minlqg_env.validation import positive_int, real_number

__all__ = ["ENV_NAME", "MinLQGClass", "MinLQGTask", "TaskConfig", "default_reward_scale", "task"]

ENV_NAME = "minlqg"
"""The environment name BenchMARL uses in experiment names and logs."""


def default_reward_scale(params: MinLQGParams) -> float:
    """``1 / max_{s, j} ||p_j||^2_{M_s}``: one over the terminal cost of an agent at the origin.

    For the paper's game (M = 500, p = +-10) that is 1 / 25 000, so the return of an agent that
    does not move is about -1.
    """
    costs = [quadratic_form(params.destinations, t.M).max() for t in params.types]
    worst = float(max(costs))
    return 1.0 / worst if worst > 0 else 1.0


@dataclass
class TaskConfig:
    """The configuration of a Min-LQG task (BenchMARL type-checks task configs with it).

    Attributes
    ----------
    game : str
        A preset name of :data:`minlqg_env.params.PRESETS` (ignored when ``params`` is set).
    params : dict or None
        A game as ``MinLQGParams.to_dict()``.
    n_agents : int
        Agents per population (the BenchMARL group size).
    n_steps : int
        Steps per episode (BenchMARL's ``max_steps``).
    action_bound : float or None
        The action bound (None: :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`).
    normalize : bool
        Normalised actions and scaled observations (see :class:`~minlqg_env.integrations.torchrl.MinLQGTorchEnv`).
    reward_scale : float or None
        Factor on the rewards the algorithm sees (None: :func:`default_reward_scale`).
    shaping : bool
        Whether the rewards the algorithm sees carry the potential-based terminal shaping of
        :mod:`minlqg_env.shaping` (``MinLQGTorchEnv(shaping=True)``: each agent's shaped return is its
        return minus ``Phi_0(x_0)``, so the game's equilibria are unchanged; the infos, the logged
        episode costs and every evaluation stay unshaped).
    """

    game: str = "paper"
    params: dict | None = None
    n_agents: int = 20
    n_steps: int = 100
    action_bound: float | None = None
    normalize: bool = True
    reward_scale: float | None = None
    shaping: bool = True

    def __post_init__(self) -> None:
        if self.params is None and self.game not in PRESETS:
            raise ValueError(f"game must be one of {sorted(PRESETS)} (or give params), got {self.game!r}")
        if self.params is not None and not isinstance(self.params, dict):
            raise ValueError(f"params must be a dict of MinLQGParams.to_dict(), got {type(self.params).__name__}")
        self.n_agents = positive_int("n_agents", self.n_agents)
        self.n_steps = positive_int("n_steps", self.n_steps)
        if self.action_bound is not None:
            self.action_bound = real_number("action_bound", self.action_bound, positive=True)
        for name in ("normalize", "shaping"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.reward_scale is not None:
            self.reward_scale = real_number("reward_scale", self.reward_scale, positive=True)

    @property
    def game_params(self) -> MinLQGParams:
        """The game: ``params`` if given, else the preset ``game``."""
        return MinLQGParams.from_dict(self.params) if self.params is not None else preset(self.game)


def _config(config: dict[str, Any] | None) -> TaskConfig:
    """The task's config dict as a checked :class:`TaskConfig`."""
    config = dict(config or {})
    names = [f.name for f in fields(TaskConfig)]
    unknown = sorted(set(config) - set(names))
    if unknown:
        raise ValueError(f"unknown Min-LQG task option(s) {unknown}; the options are {names}")
    return TaskConfig(**config)


class MinLQGClass(TaskClass):
    """A Min-LQG task for BenchMARL: ``num_envs`` populations of ``n_agents``, one group ``"agents"``."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any):
        """A picklable function building the :class:`~minlqg_env.integrations.torchrl.MinLQGTorchEnv`.

        Continuous actions only.
        """
        if not continuous_actions:
            raise ValueError("the Min-LQG game has continuous actions only (continuous_actions=False was asked)")
        cfg = _config(self.config)
        return functools.partial(
            MinLQGTorchEnv,
            cfg.game_params,
            n_agents=cfg.n_agents,
            n_steps=cfg.n_steps,
            num_envs=num_envs,
            action_bound=cfg.action_bound,
            normalize=cfg.normalize,
            device=device,
            seed=seed,
            shaping=bool(cfg.shaping),
        )

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return _config(self.config).n_steps

    def has_render(self, env: EnvBase) -> bool:
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        del spec[(GROUP, "info")]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        spec = env.full_observation_spec_unbatched.clone()
        del spec[(GROUP, "observation")]
        return spec

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def get_env_transforms(self, env: EnvBase) -> list[Transform]:
        """The reward scaling (``reward_scale``) on ``("agents", "reward")``."""
        cfg = _config(self.config)
        scale = cfg.reward_scale if cfg.reward_scale is not None else default_reward_scale(cfg.game_params)
        return [RewardScaling(loc=0.0, scale=scale, in_keys=[(GROUP, "reward")])]

    @staticmethod
    def log_info(batch) -> dict[str, float]:
        """Mean per-agent cost parts of the episodes that ended in ``batch`` (environment units).

        The infos of the step that ends an episode (``("next", "agents", "done")``) hold the
        episode's ``J_i`` and its parts; at the other steps they hold the costs paid so far, which
        BenchMARL's generic logger averages into ``collection/agents/info/<key>``.
        """
        info = batch.get(("next", GROUP, "info"), None)
        done = batch.get(("next", GROUP, "done"), None)
        if info is None or done is None:
            return {}
        ended = done.expand(info.get("cost").shape)
        if not ended.any():
            return {}
        return {f"collection/{GROUP}/episode_{key}": info.get(key)[ended].mean().item() for key in COST_KEYS}

    @staticmethod
    def env_name() -> str:
        return ENV_NAME


def _preset_of(member_name: str) -> str:
    """``PAPER_Q10`` -> ``paper-q10``."""
    return member_name.lower().replace("_", "-")


class MinLQGTask(Task):
    """The named Min-LQG games as BenchMARL tasks (the presets of :data:`minlqg_env.params.PRESETS`)."""

    PAPER = None
    PAPER_Q10 = None
    PAPER_Q20 = None
    PLANAR_3 = None
    HETERO_2 = None

    @staticmethod
    def associated_class():
        return MinLQGClass

    def get_task(self, config: dict[str, Any] | None = None) -> MinLQGClass:
        """The task with ``config`` (a dict of :class:`TaskConfig` options; missing ones take defaults)."""
        base = asdict(TaskConfig(game=_preset_of(self.name)))
        base.update(config or {})
        return MinLQGClass(name=self.name, config=asdict(_config(base)))

    def get_from_yaml(self, path: str | None = None) -> MinLQGClass:
        """The task with the defaults of :class:`TaskConfig`, or the options of the YAML file ``path``."""
        if path is None:
            return self.get_task()
        from benchmarl.utils import _read_yaml_config

        return self.get_task(dict(_read_yaml_config(str(path))))


def task(game: MinLQGParams | str | os.PathLike = "paper", name: str | None = None, **options: Any) -> MinLQGClass:
    """A BenchMARL task for any game: a :class:`MinLQGParams`, a preset name, or a game file.

    Parameters
    ----------
    game : MinLQGParams, str or path
        The game, the name of a preset, or the path of a game file (``.toml`` or ``.json``, as
        :meth:`MinLQGParams.from_file` reads).
    name : str, optional
        The task name in BenchMARL's experiment names (default: the preset's, the file's stem, or
        ``"custom"``).
    **options
        The other :class:`TaskConfig` options (``n_agents``, ``n_steps``, ``normalize``, ...).
    """
    if isinstance(game, (str, os.PathLike)) and Path(game).suffix.lower() in (".toml", ".json"):
        name = name or Path(game).stem.upper().replace("-", "_")
        game = MinLQGParams.from_file(game)
    if isinstance(game, MinLQGParams):
        config = dict(options, params=game.to_dict())
        name = name or "CUSTOM"
    elif isinstance(game, str):
        config = dict(options, game=game)
        name = name or game.upper().replace("-", "_")
    else:
        raise TypeError(f"game must be a MinLQGParams, a preset name or a game file, got {type(game).__name__}")
    return MinLQGClass(name=name, config=asdict(_config(copy.deepcopy(config))))
