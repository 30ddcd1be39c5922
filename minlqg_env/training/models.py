"""The SB3 pieces of a training run: the environment, the model, the learning-rate schedule and the time budget.

Everything here imports stable-baselines3 and torch inside the functions (importing the module is light).

* :func:`make_venv` -- the reward-normalised vectorised population of a :class:`~.config.TrainConfig`;
* :func:`make_model` -- the SB3 model of an algorithm and its hyperparameters;
* :class:`PlannedLinearSchedule`, :func:`training_callback` -- the learning rate, linear over the
  agent-steps planned, and the optional wall-clock budget that may shorten the plan;
* :func:`device_problem` -- why a torch device is not usable here.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = [
    "PlannedLinearSchedule",
    "device_problem",
    "make_model",
    "make_venv",
    "minibatch_size",
    "sac_ent_coef",
    "start_log_std",
    "training_callback",
]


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


def minibatch_size(buffer_size: int, requested: int) -> int:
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
        batch_size = minibatch_size(rollout * venv.num_envs, hp["batch_size"])
        ppo = {key: hp[key] for key in ("n_epochs", "gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm")}
        return PPO(
            "MlpPolicy", venv, n_steps=rollout, batch_size=batch_size, policy_kwargs=policy_kwargs, **ppo, **common
        )
    if algo == "sac":
        policy_kwargs = dict(net_arch=arch, activation_fn=activation)
        sac = SAC(
            "MlpPolicy",
            venv,
            ent_coef=sac_ent_coef(hp["ent_coef"], hp["ent_coef_init"]),
            target_entropy=hp["target_entropy"],
            policy_kwargs=policy_kwargs,
            **_off_policy_kwargs(hp),
            **common,
        )
        start_log_std(sac.actor.log_std, hp["log_std_init"])
        return sac
    m = venv.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(m), hp["action_noise"] * np.ones(m))
    policy_kwargs = dict(net_arch=arch, activation_fn=activation)
    td3 = {key: hp[key] for key in ("target_policy_noise", "target_noise_clip")}
    return TD3(
        "MlpPolicy", venv, action_noise=noise, policy_kwargs=policy_kwargs, **td3, **_off_policy_kwargs(hp), **common
    )


def sac_ent_coef(ent_coef: Any, initial: float) -> Any:
    """SB3's ``ent_coef`` of SAC: a learned coefficient ``"auto"`` starts at ``initial`` (``"auto_<initial>"``);
    a number is a fixed coefficient (``initial`` unused)."""
    if ent_coef == "auto":
        return f"auto_{float(initial)!r}"
    return ent_coef


def start_log_std(layer: Any, log_std_init: float) -> None:
    """Make SAC's log-std head output ``log_std_init`` at every state when training starts.

    SB3's SAC actor (without gSDE) computes the pre-tanh log std with a linear layer of the last hidden
    features and ignores its ``log_std_init``: its initial std is what a randomly initialised layer gives,
    about 1 in normalised units (a control std of 64 at the bound 100, 16% of the actions beyond 0.9).
    Zero weights and a bias of ``log_std_init`` start it at ``log_std_init`` everywhere; the weights
    then learn a state-dependent std as before.
    """
    from minlqg_env.integrations.sb3 import torch

    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.fill_(float(log_std_init))


def make_venv(config: Any, hp: dict[str, Any]) -> Any:
    """The training environment of ``config``: :func:`minlqg_env.integrations.sb3.vec_env`, rewards normalised
    (``VecNormalize``)."""
    from minlqg_env.integrations.sb3 import VecNormalize, vec_env
    from minlqg_env.wrappers import ObservationScaling

    scaling = ObservationScaling.from_params(config.game)
    if config.state_scale is not None:
        scaling = dataclasses.replace(scaling, state_scale=config.state_scale)
    if config.mean_scale is not None:
        scaling = dataclasses.replace(scaling, mean_scale=config.mean_scale)
    venv = vec_env(
        config.game,
        n_agents=config.n_agents,
        n_steps=config.n_steps,
        copies=config.copies,
        seed=config.seed,
        action_bound=config.action_bound,
        obs_scaling=scaling,
        shaping=hp["shaping"],
    )
    return VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=hp["gamma"])


def device_problem(device: str) -> str | None:
    """Why ``device`` is not a usable torch device here (``None`` if it is; ``auto`` is SB3's choice)."""
    if device == "auto":
        return None
    from minlqg_env.integrations.sb3 import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError, TypeError):
        return f"--device {device}: not a torch device (e.g. cpu, cuda, cuda:0, mps, auto)"
    if dev.type == "cuda" and not torch.cuda.is_available():
        return f"--device {device}: CUDA is not available on this machine"
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        return f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s)"
    if dev.type == "mps" and not torch.backends.mps.is_available():
        return f"--device {device}: MPS is not available on this machine"
    if dev.type not in ("cpu", "cuda", "mps"):
        return f"--device {device}: unsupported device type {dev.type!r} (use cpu, cuda, mps or auto)"
    return None
