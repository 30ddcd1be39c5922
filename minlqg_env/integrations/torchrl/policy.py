"""A TorchRL / BenchMARL policy module as a population policy with SB3's ``predict``.

:class:`TorchRLPolicy` wraps a module that reads ``("agents", "observation")`` and writes
``("agents", "action")`` (a ``TensorDictModule``, a BenchMARL experiment's ``policy``), so that
:func:`minlqg_env.evaluation.evaluate` scores it like any baseline or SB3 model: raw observations
(N, obs_dim) in, controls (N, m) in the environment's units out. The wrapper applies the
normalisation the module was trained with (:class:`minlqg_env.wrappers.ObservationScaling` on the
observations, actions in [-1, 1] times the action bound).

>>> from minlqg_env.integrations.torchrl import TorchRLPolicy
>>> policy = TorchRLPolicy.load_benchmarl("run/checkpoints/checkpoint_4000.pt")   # doctest: +SKIP
>>> from minlqg_env.evaluation import evaluate
>>> print(evaluate(policy, policy.params, n_agents=1000))                          # doctest: +SKIP

Population size. A BenchMARL model checks that its input has exactly the training group size
``n_agents``. When every agent's action depends on its own observation only, with shared weights
(BenchMARL's decentralised actors with ``share_policy_params=True``: ``agent_independent``), a
population of any size is split into groups of ``n_agents`` (the last one padded), which changes
nothing. Otherwise the policy can only be scored on populations of ``n_agents``.

This module imports torch, tensordict and torchrl (and BenchMARL for loading checkpoints).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from minlqg_env.core import DEFAULT_ACTION_BOUND
from minlqg_env.integrations.policy_base import FrameworkPolicy
from minlqg_env.integrations.torchrl.env import GROUP
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import positive_int, real_number

__all__ = ["GROUP", "TorchRLPolicy"]


class TorchRLPolicy(FrameworkPolicy):
    """A TorchRL policy module as a population policy: raw observations (N, obs_dim) -> controls (N, m).

    Parameters
    ----------
    module : callable TensorDict -> TensorDict
        Reads ``(group, "observation")`` of shape ``(B, n, obs_dim)`` and writes
        ``(group, "action")`` of shape ``(B, n, m)``.
    n_agents : int, optional
        The group size the module needs (None: any; the whole population is one group).
    agent_independent : bool
        Whether an agent's action depends on its own observation only, with weights shared by
        all agents: then a population of any size is split into groups of ``n_agents``.
    obs_scaling : ObservationScaling, optional
        The fixed observation scaling the module was trained with (None: raw observations).
    action_bound : float, optional
        If given, the module's actions are normalised: clipped to [-1, 1] and multiplied by it.
        None: they are controls in the environment's units.
    params : MinLQGParams, optional
        The game (checks the observation size; :func:`~minlqg_env.evaluation.evaluate` needs it).
    name : str
        Label used in tables.
    group : str
        The agent group's key (``"agents"``).
    device : torch device
        Where the module runs.
    """

    def __init__(
        self,
        module: Any,
        *,
        n_agents: int | None = None,
        agent_independent: bool = False,
        obs_scaling: Any = None,
        action_bound: float | None = None,
        params: MinLQGParams | None = None,
        name: str = "torchrl",
        group: str = GROUP,
        device: Any = "cpu",
    ) -> None:
        if not callable(module):
            raise TypeError(f"module must be a callable TensorDict -> TensorDict (a TensorDictModule), got {module!r}")
        if params is not None and not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
        if obs_scaling is not None:
            obs_scaling.require_game(params)
        self.module = module
        self.n_agents = None if n_agents is None else positive_int("n_agents", n_agents)
        self.agent_independent = bool(agent_independent)
        self.obs_scaling = obs_scaling
        self.action_bound = None if action_bound is None else real_number("action_bound", action_bound, positive=True)
        self.params = params
        self.name = name
        self.group = group
        self.device = torch.device(device)
        if obs_scaling is not None:
            self.obs_dim: int | None = obs_scaling.layout.dim
        elif params is not None:
            self.obs_dim = 2 * params.n + 1 + (params.k if params.k > 1 else 0)
        else:
            self.obs_dim = None

    # -------------------------------------------------------------------------- builders
    @classmethod
    def from_env(cls, module: Any, env: Any, name: str = "torchrl", agent_independent: bool = False) -> TorchRLPolicy:
        """The wrapper of a module trained on ``env`` (a :class:`~minlqg_env.integrations.torchrl.MinLQGTorchEnv`,
        possibly inside a ``TransformedEnv``): its group size, game and normalisation."""
        base = getattr(env, "base_env", env)
        for attr in ("params", "n_agents", "normalize", "action_bound"):
            if not hasattr(base, attr):
                raise TypeError(f"env must be a MinLQGTorchEnv (or a TransformedEnv of one), got {type(env).__name__}")
        return cls(
            module,
            n_agents=base.n_agents,
            agent_independent=agent_independent,
            obs_scaling=base.obs_scaling,
            action_bound=base.action_bound if base.normalize else None,
            params=base.params,
            name=name,
        )

    @classmethod
    def from_benchmarl(cls, experiment: Any, name: str | None = None) -> TorchRLPolicy:
        """The policy of a BenchMARL ``Experiment`` on a Min-LQG task (:mod:`minlqg_env.integrations.benchmarl`)."""
        from minlqg_env.integrations.benchmarl import MinLQGClass, TaskConfig, independent_agents
        from minlqg_env.wrappers import ObservationScaling

        if not isinstance(experiment.task, MinLQGClass):
            raise TypeError(f"the experiment's task must be a Min-LQG task, got {experiment.task!r}")
        cfg = TaskConfig(**experiment.task.config)
        params = cfg.game_params
        bound = DEFAULT_ACTION_BOUND if cfg.action_bound is None else cfg.action_bound
        return cls(
            experiment.policy,
            n_agents=cfg.n_agents,
            agent_independent=independent_agents(experiment),
            obs_scaling=ObservationScaling.from_params(params) if cfg.normalize else None,
            action_bound=bound if cfg.normalize else None,
            params=params,
            name=name or f"{experiment.algorithm_name}",
            device=experiment.config.sampling_device,
        )

    @classmethod
    def load_benchmarl(cls, checkpoint: str | Path, name: str | None = None) -> TorchRLPolicy:
        """Load the policy of a BenchMARL checkpoint ``<run>/checkpoints/checkpoint_<frames>.pt``.

        The experiment is rebuilt from ``<run>/config.pkl`` (BenchMARL's
        ``Experiment.reload_from_file``) with no loggers and a temporary folder, so the run's
        own folder is left untouched.
        """
        from minlqg_env.integrations.benchmarl import Experiment

        path = Path(checkpoint)
        if not path.is_file():
            raise FileNotFoundError(f"no BenchMARL checkpoint at {path}: pass <run>/checkpoints/checkpoint_<frames>.pt")
        if not (path.parent.parent / "config.pkl").is_file():
            raise FileNotFoundError(
                f"{path.parent.parent / 'config.pkl'} not found (BenchMARL writes it beside checkpoints/)"
            )
        with tempfile.TemporaryDirectory(prefix="minlqg-benchmarl-") as tmp:
            patch = {"save_folder": tmp, "loggers": [], "create_json": False, "checkpoint_at_end": False}
            experiment = Experiment.reload_from_file(str(path), experiment_patch=patch)
            return cls.from_benchmarl(experiment, name=name)

    # ------------------------------------------------------------------------ predicting
    def input_dim(self, observation: Any) -> int:
        """The observation length to check: the game's, or (no game given) the input's own."""
        if self.obs_dim is not None:
            return self.obs_dim
        try:
            shape = np.shape(observation)
        except ValueError:  # ragged: observation_batch names the problem
            return 0
        return shape[-1] if len(shape) in (1, 2) else 0

    def _grouped(self, obs: np.ndarray) -> np.ndarray:
        """(N, d) -> (B, n, d): one group, or groups of ``n_agents`` (the last padded) when allowed."""
        N = obs.shape[0]
        n = self.n_agents
        if n is None or N == n:
            return obs[None]
        if not self.agent_independent:
            raise ValueError(
                f"{self.name}: this policy acts on groups of exactly {n} agents (it is not agent-independent), "
                f"got {N}; evaluate it with n_agents={n}"
            )
        groups = math.ceil(N / n)
        padded = np.concatenate([obs, np.repeat(obs[-1:], groups * n - N, axis=0)])
        return padded.reshape(groups, n, obs.shape[1])

    def model_actions(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The module's actions (N, m) as float64 for raw observations (N, obs_dim), and ``state``.

        ``deterministic`` runs the module under TorchRL's deterministic exploration type (the mode
        of a stochastic policy).
        """
        obs = obs.astype(np.float32)
        if self.obs_scaling is not None:
            obs = self.obs_scaling.apply(obs)
        batch = self._grouped(obs)
        B, n = batch.shape[:2]
        inputs = TensorDict(
            {self.group: TensorDict({"observation": torch.from_numpy(batch)}, batch_size=(B, n))}, batch_size=(B,)
        ).to(self.device)
        mode = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
        with torch.no_grad(), set_exploration_type(mode):
            out = self.module(inputs)
        actions = out.get((self.group, "action")).to(device="cpu", dtype=torch.float64).numpy()
        return actions.reshape(B * n, -1)[: obs.shape[0]], state

    def repr_fields(self) -> list[str]:
        """The name, the group size, whether agent-independent, the action bound and whether scaled."""
        return [
            repr(self.name),
            f"n_agents={self.n_agents}",
            f"agent_independent={self.agent_independent}",
            f"action_bound={self.action_bound}",
            f"scaled={self.obs_scaling is not None}",
        ]
