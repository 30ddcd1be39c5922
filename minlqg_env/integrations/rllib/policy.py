"""A trained RLlib policy behind the baselines' ``predict`` protocol.

``RLlibPolicy.load(checkpoint)`` reads an algorithm checkpoint written by RLlib's
``algo.save_to_path(path)`` for an algorithm configured on :class:`minlqg_env.integrations.rllib.MinLQGMultiAgentEnv`
(e.g. by :func:`minlqg_env.integrations.rllib.ppo_config`)::

    <checkpoint>/class_and_ctor_args.pkl                       the algorithm config (env_config)
    <checkpoint>/learner_group/learner/rl_module/<policy_id>/  the trained RLModule

The policy takes observations in the *environment's* raw layout and returns actions in the
environment's units, like every baseline: it applies the run's fixed observation scaling
(:class:`minlqg_env.wrappers.ObservationScaling`, read from the checkpoint's ``env_config``), runs the
RLModule's ``forward_inference``, and maps its action ``a`` (clipped to [-1, 1], as RLlib's env
runner does) to the control ``u = a * action_bound``. So an RLlib policy is scored by
:func:`minlqg_env.evaluation.evaluate` exactly like an SB3 model
(:class:`minlqg_env.integrations.sb3.SB3Policy`).

This module imports ray and torch (through :mod:`minlqg_env.integrations.rllib`); :mod:`minlqg_env`
itself never imports them.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch
from ray.rllib.core.distribution.torch.torch_distribution import TorchDiagGaussian
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.checkpoints import get_checkpoint_info

from minlqg_env.integrations.policy_base import FrameworkPolicy
from minlqg_env.integrations.rllib.config import POLICY_ID
from minlqg_env.integrations.rllib.env import env_config
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import optional_seed, real_number
from minlqg_env.wrappers import ObservationScaling

__all__ = ["RLlibPolicy", "MODULE_DIR"]

MODULE_DIR = Path("learner_group", "learner", "rl_module")
"""Where an algorithm checkpoint keeps its RLModules (one folder per policy id)."""


def _checkpoint_dir(checkpoint: Any) -> Path:
    """The directory of ``checkpoint``: a path, or an object with a ``path`` (``ray.tune.Checkpoint``)."""
    path = getattr(checkpoint, "path", checkpoint)
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"checkpoint must be a path or a ray.tune.Checkpoint, got {type(checkpoint).__name__}")
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"no RLlib checkpoint directory at {path}: pass the folder of algo.save_to_path(...)")
    return path


def _stored_config(path: Path) -> dict[str, Any]:
    """The algorithm config stored in the checkpoint at ``path``, as a dict."""
    try:
        info = get_checkpoint_info(path)
    except (ValueError, FileNotFoundError) as exc:
        raise ValueError(
            f"{path} is not an RLlib Algorithm checkpoint (the folder of algo.save_to_path(...)): {exc}"
        ) from None
    ctor_file = info.get("class_and_ctor_args_file")
    if info.get("type") != "Algorithm" or not ctor_file:
        raise ValueError(
            f"{path} is an RLlib {info.get('type')!r} checkpoint; RLlibPolicy.load needs the folder of an "
            "Algorithm checkpoint (algo.save_to_path(...)), which holds the env_config"
        )
    with (path / ctor_file).open("rb") as fh:
        ctor = pickle.load(fh)  # noqa: S301 - a checkpoint the user trained
    args, kwargs = ctor["ctor_args_and_kwargs"]
    config = args[0] if args else kwargs.get("config")
    if hasattr(config, "to_dict"):
        config = config.to_dict()
    if not isinstance(config, dict):
        raise ValueError(f"{path}: could not read the algorithm config from {ctor_file}")
    return config


class RLlibPolicy(FrameworkPolicy):
    """An RLlib RLModule as a population policy: raw observations (N, obs_dim) -> controls (N, m).

    Parameters
    ----------
    module : ray.rllib RLModule (torch)
        Trained on :class:`minlqg_env.integrations.rllib.MinLQGMultiAgentEnv` (scaled observations,
        normalised actions), with a diagonal Gaussian (or any RLlib) action distribution.
    obs_scaling : ObservationScaling
        The fixed observation scaling the module was trained with.
    action_bound : float
        The environment action bound: a module action ``a`` in [-1, 1] is the control ``a * bound``.
    params : MinLQGParams, optional
        The game the module was trained on (informational; checked against the observation size).
    name : str
        Label used in tables.
    config : dict, optional
        The run's ``env_config``.
    seed : int, optional
        Seeds the draws of ``predict(..., deterministic=False)`` for a diagonal Gaussian.
    """

    def __init__(
        self,
        module: Any,
        obs_scaling: ObservationScaling,
        action_bound: float,
        params: MinLQGParams | None = None,
        name: str = "rllib-ppo",
        config: dict | None = None,
        seed: int | None = None,
    ) -> None:
        if not isinstance(obs_scaling, ObservationScaling):
            raise TypeError(f"obs_scaling must be an ObservationScaling, got {type(obs_scaling).__name__}")
        self.action_bound = real_number("action_bound", action_bound, positive=True)
        obs_scaling.require_game(params)
        self.module = module
        self.obs_scaling = obs_scaling
        self.params = params
        self.name = name
        self.config = dict(config or {})
        self.obs_dim = obs_scaling.layout.dim
        self._dist_cls = module.get_inference_action_dist_cls()
        self._rng = np.random.default_rng(optional_seed(seed))

    @classmethod
    def load(cls, checkpoint: Any, policy_id: str = POLICY_ID, seed: int | None = None) -> RLlibPolicy:
        """Load the policy ``policy_id`` of an algorithm checkpoint (``algo.save_to_path(path)``).

        Parameters
        ----------
        checkpoint : str, Path or ray.tune.Checkpoint
            The checkpoint folder.
        policy_id : str
            The RLModule to load (default :data:`minlqg_env.integrations.rllib.POLICY_ID`, the shared policy
            of :func:`minlqg_env.integrations.rllib.ppo_config`).
        seed : int, optional
            See the class.

        Raises
        ------
        FileNotFoundError
            If ``checkpoint`` is not a directory.
        ValueError
            If it is not an Algorithm checkpoint of the Min-LQG environment, or has no ``policy_id``.
        """
        path = _checkpoint_dir(checkpoint)
        stored = _stored_config(path)
        raw_env_config = stored.get("env_config")
        try:
            cfg = env_config(**dict(raw_env_config or {}))
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{path}: the checkpoint's env_config is not one of minlqg_env.rllib.MinLQGMultiAgentEnv "
                f"(env {stored.get('env')!r}): {exc}"
            ) from None
        module_dir = path / MODULE_DIR / policy_id
        if not module_dir.is_dir():
            present = sorted(p.name for p in (path / MODULE_DIR).glob("*") if p.is_dir())
            raise ValueError(f"{path} has no RLModule {policy_id!r}; it has {present}")
        module = RLModule.from_checkpoint(module_dir)
        algo = str(getattr(stored.get("class"), "__name__", "ppo")).lower().removesuffix("config")
        return cls._of_env_config(module, cfg, f"rllib-{algo}", seed)

    @classmethod
    def from_algorithm(cls, algo: Any, policy_id: str = POLICY_ID, name: str = "rllib-ppo") -> RLlibPolicy:
        """The current policy ``policy_id`` of a live RLlib ``Algorithm`` built on the Min-LQG environment (its
        ``env_config`` read from ``algo.config``), e.g. to score it during training."""
        cfg = env_config(**dict(algo.config.env_config or {}))
        return cls._of_env_config(algo.get_module(policy_id), cfg, name, None)

    @classmethod
    def _of_env_config(cls, module: Any, cfg: dict[str, Any], name: str, seed: int | None) -> RLlibPolicy:
        return cls(
            module,
            obs_scaling=ObservationScaling.from_dict(cfg["obs_scaling"]),
            action_bound=cfg["action_bound"],
            params=MinLQGParams.from_dict(cfg["params"]),
            name=name,
            config=cfg,
            seed=seed,
        )

    # ------------------------------------------------------------------------ predicting
    def scale_observation(self, observation: np.ndarray) -> np.ndarray:
        """What the RLModule sees for raw observations: the fixed scaling."""
        return self.obs_scaling.apply(observation)

    def normalized_actions(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The module's actions in [-1, 1] (clipped), (N, m), for raw observations (N, obs_dim)."""
        obs = torch.from_numpy(np.ascontiguousarray(self.scale_observation(observation)))
        with torch.no_grad():
            logits = self.module.forward_inference({"obs": obs})["action_dist_inputs"]
        if deterministic:
            a = self._dist_cls.from_logits(logits).to_deterministic().sample().numpy()
        elif issubclass(self._dist_cls, TorchDiagGaussian):
            mean, log_std = np.split(logits.numpy().astype(np.float64), 2, axis=-1)
            a = mean + np.exp(log_std) * self._rng.standard_normal(mean.shape)
        else:
            a = self._dist_cls.from_logits(logits).sample().numpy()
        return np.clip(np.asarray(a, dtype=np.float64).reshape(obs.shape[0], -1), -1.0, 1.0)

    def model_actions(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """:meth:`normalized_actions` of a checked batch; ``state`` is returned unchanged (not recurrent).

        ``deterministic`` takes the mode of the action distribution (the Gaussian's mean); otherwise
        a draw from it.
        """
        return self.normalized_actions(obs, deterministic=deterministic), state

    def repr_fields(self) -> list[str]:
        """The name, then the action bound and the observation scales."""
        return [str(self.name), *self.scaling_fields()]
