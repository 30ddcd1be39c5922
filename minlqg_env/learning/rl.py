"""RL best responses: stable-baselines3 trained against a mean path (imports stable-baselines3).

:class:`RLOracle` is the oracle ``"ppo"`` / ``"sac"`` / ``"td3"`` of
:func:`minlqg_env.learning.fictitious_play`: for each type it trains an SB3 model on
:class:`~minlqg_env.learning.vec_env.BestResponseVecEnv` (``copies`` learners against the
measured mean path, normalised actions, fixed observation scaling, rewards normalised by
``VecNormalize``, by default shaped by the potential of
:mod:`minlqg_env.shaping`) for ``timesteps`` agent-steps,
warm-started from a copy of the previous best response's model when that is one of its own (the
previous component is never modified). PPO uses the settings of ``train.py``
(:func:`ppo_defaults`).

Against the fixed equilibrium path of ``paper-q10`` (2.5 M agent-steps, 256 learners, seed 0; the
exact best response costs 2444 there), PPO lands 6.3% above the exact best response with the
costs as rewards, and 2.4% above with the shaping, which moves the terminal cost into the steps
that cause it (its choice split: 0.149 without, 0.218 with, the exact best response's 0.215).
:class:`SB3BestResponse` wraps the models as a population policy (``predict`` protocol, raw
observations in, controls out) that saves to and loads from a folder.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.integrations.sb3 import PPO, SAC, TD3, BestResponseVecEnv, LinearSchedule, VecNormalize, torch
from minlqg_env.io import atomic_write_json
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import flag, positive_int
from minlqg_env.validation import seed as check_seed
from minlqg_env.wrappers import ObservationScaling, controls

__all__ = ["RLOracle", "SB3BestResponse", "ppo_defaults"]


def _algorithm(name: str) -> type:
    return {"ppo": PPO, "sac": SAC, "td3": TD3}[name]


class SB3BestResponse:
    """One SB3 model per type as a population policy: ``u = action_bound * model(scaled observation)``."""

    writes_policy_json = True

    def __init__(
        self, params: MinLQGParams, algo: str, models: list[Any], obs_scaling: ObservationScaling, action_bound: float
    ) -> None:
        from minlqg_env.env import ObservationLayout

        self.params, self.algo, self.models = params, algo, list(models)
        self.obs_scaling, self.action_bound = obs_scaling, float(action_bound)
        self.layout = ObservationLayout.from_params(params)
        self.name = f"{algo}-best-response"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        _, _, _, type_index = self.layout.split(obs)
        scaled = self.obs_scaling.apply(obs)
        u = np.zeros((obs.shape[0], self.params.m))
        for s, model in enumerate(self.models):
            rows = type_index == s
            if np.any(rows):
                a, _ = model.predict(scaled[rows], deterministic=True)
                u[rows] = controls(np.clip(a, -1.0, 1.0), self.action_bound).reshape(-1, self.params.m)
        return (u[0] if np.ndim(observation) == 1 else u), state

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names = [f"model_type{s}.zip" for s in range(len(self.models))]
        for model, name in zip(self.models, names, strict=True):
            model.save(folder / name)
        manifest = {
            "format": "minlqg-learning-policy",
            "kind": "sb3",
            "algo": self.algo,
            "params": self.params.to_dict(),
            "obs_scaling": self.obs_scaling.to_dict(),
            "action_bound": self.action_bound,
            "models": names,
        }
        atomic_write_json(folder / "policy.json", manifest)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> SB3BestResponse:
        folder = Path(folder)
        manifest = json.loads((folder / "policy.json").read_text(encoding="utf-8"))
        algo = manifest["algo"]
        models = [_algorithm(algo).load(folder / name, device="cpu") for name in manifest["models"]]
        params = MinLQGParams.from_dict(manifest["params"])
        scaling = ObservationScaling.from_dict(manifest["obs_scaling"])
        return cls(params, algo, models, scaling, manifest["action_bound"])


def ppo_defaults(rollout: int) -> dict[str, Any]:
    """The PPO settings of ``train.py`` (which train the population game), for a rollout of ``rollout`` agent-steps.

    Read from the one table of defaults, :data:`minlqg_env.training.defaults.DEFAULTS` ``["ppo"]``:
    learning rate 5e-4 decaying linearly to 0 over the model's training, 10 epochs of minibatches
    of 6400 (at most a quarter of the rollout, at least 64), GAE lambda 0.98, clip range 0.2, no
    entropy bonus, two tanh layers of 128 for the actor and the critic, initial exploration
    ``exp(-1.5) = 0.22`` of the action bound.
    """
    from minlqg_env.training.defaults import DEFAULTS

    ppo = DEFAULTS["ppo"]
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[ppo["activation"]]
    return {
        "learning_rate": LinearSchedule(ppo["learning_rate"], ppo["learning_rate_final"], 1.0),
        "batch_size": max(64, min(ppo["batch_size"], rollout // 4)),
        **{key: ppo[key] for key in ("n_epochs", "gae_lambda", "clip_range", "ent_coef")},
        "policy_kwargs": {
            "net_arch": {"pi": list(ppo["net_arch"]), "vf": list(ppo["net_arch"])},
            "activation_fn": activation,
            "log_std_init": ppo["log_std_init"],
        },
    }


def _copy(model: Any, env: Any) -> Any:
    """A fresh copy of an SB3 model (through its saved bytes), attached to ``env``."""
    buffer = io.BytesIO()
    model.save(buffer)
    buffer.seek(0)
    return type(model).load(buffer, env=env, device="cpu")


class RLOracle:
    """SB3 best responses to a mean path (see the module docstring).

    Parameters
    ----------
    algo : "ppo", "sac" or "td3"
    timesteps : agent-steps of training per type and call
    copies : learners per vectorised environment
    seed : seed of the models and environments (call c uses ``seed + c``)
    hyperparameters : extra keyword arguments of the SB3 constructor (PPO's default: :func:`ppo_defaults`)
    warm_start : whether a call starts from a copy of the previous best response's model (when it is
        one of its own) rather than from a new one
    shaping : whether the learners' rewards carry the potential-based shaping of
        :mod:`minlqg_env.shaping` (default; the best response is unchanged)
    observe_mean : whether the learned policies see the mean ``xbar`` (default True, the
        environment's observation). A best response to a fixed path is a function of ``(t, x)``
        only; with False the ``xbar`` columns are multiplied by 0
        (:class:`~minlqg_env.wrappers.ObservationScaling`), in training and in ``predict``, so a
        warm-started model does not carry a dependence on the previous path's ``xbar``.
    """

    def __init__(
        self,
        algo: str,
        timesteps: int = 200_000,
        copies: int = 256,
        seed: int = 0,
        hyperparameters: dict[str, Any] | None = None,
        shaping: bool = True,
        warm_start: bool = True,
        observe_mean: bool = True,
    ) -> None:
        if algo not in ("ppo", "sac", "td3"):
            raise ValueError(f"algo must be one of ['ppo', 'sac', 'td3'], got {algo!r}")
        self.algo = algo
        self.timesteps = positive_int("timesteps", timesteps)
        self.copies = positive_int("copies", copies)
        self.seed = check_seed(seed)
        self.hyperparameters = dict(hyperparameters or {})
        self.shaping = flag("shaping", shaping)
        self.warm_start = flag("warm_start", warm_start)
        self.observe_mean = flag("observe_mean", observe_mean)
        self.agent_steps = 0
        self.calls = 0
        self.__name__ = algo

    def _model(self, venv: Any, previous: Any, s: int, n_steps: int) -> Any:
        own = isinstance(previous, SB3BestResponse) and previous.algo == self.algo and len(previous.models) > s
        if self.warm_start and own:
            return _copy(previous.models[s], venv)
        kwargs: dict[str, Any] = {"gamma": 1.0, "seed": self.seed + self.calls, "device": "cpu", "verbose": 0}
        if self.algo == "ppo":
            kwargs.update(ppo_defaults(self.copies * n_steps))
            kwargs.update(n_steps=n_steps)
        else:
            kwargs.update(learning_starts=min(10 * self.copies, self.timesteps // 2), train_freq=1, gradient_steps=1)
        kwargs.update(self.hyperparameters)
        return _algorithm(self.algo)("MlpPolicy", venv, **kwargs)

    def __call__(self, params: MinLQGParams, mean_path: np.ndarray, previous_policy: Any = None) -> SB3BestResponse:
        n_steps = int(np.shape(mean_path)[0]) - 1
        models = []
        scaling = None
        obs_scaling = dataclasses.replace(ObservationScaling.from_params(params), observe_mean=self.observe_mean)
        for s in range(params.k):
            raw = BestResponseVecEnv(
                params,
                mean_path,
                copies=self.copies,
                n_steps=n_steps,
                type_index=s,
                seed=self.seed + self.calls,
                shaping=self.shaping,
                obs_scaling=obs_scaling,
            )
            scaling, bound = raw.obs_scaling, raw.action_bound
            venv = VecNormalize(raw, norm_obs=False, norm_reward=True, gamma=1.0)
            model = self._model(venv, previous_policy, s, n_steps)
            # a warm start continues the model's learning-rate schedule (5e-4 -> 0 for PPO) over all its
            # calls: call c starts at 1 / (c + 1) of it. Restarting it every call (reset_num_timesteps)
            # was worse in fictitious play on paper-q10 (exploitability 5.2% instead of 2.4% after 8 calls)
            before = model.num_timesteps
            model.learn(self.timesteps, reset_num_timesteps=False)
            models.append(model)
            self.agent_steps += model.num_timesteps - before  # whole rollouts: at least timesteps
        self.calls += 1
        return SB3BestResponse(params, self.algo, models, scaling, bound)
