"""RL best responses: stable-baselines3 trained against a mean path (imports stable-baselines3).

:class:`RLOracle` is the oracle ``"ppo"`` / ``"sac"`` / ``"td3"`` of
:func:`minlqg_env.learning.fictitious_play`: for each type it trains an SB3 model on
:class:`~minlqg_env.integrations.sb3.BestResponseVecEnv` (``copies`` learners against the
measured mean path, normalised actions, fixed observation scaling, rewards normalised by
``VecNormalize``, by default shaped by the potential of
:mod:`minlqg_env.shaping`) for ``timesteps`` agent-steps (times ``budget_growth ** c`` in call c),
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
from typing import Any

import numpy as np

from minlqg_env.integrations.sb3 import (
    ALGORITHM_CLASSES,
    BestResponseVecEnv,
    LinearSchedule,
    SB3BestResponse,
    VecNormalize,
    torch,
)
from minlqg_env.params import MinLQGParams
from minlqg_env.training.defaults import ALGOS, DEFAULTS
from minlqg_env.validation import flag, positive_int, real_number
from minlqg_env.validation import seed as check_seed
from minlqg_env.wrappers import ObservationScaling

__all__ = ["LR_SCHEDULES", "RLOracle", "SB3BestResponse", "ppo_defaults"]

LR_SCHEDULES = ("continued", "restarted")
"""How a call's learning rate runs (:class:`RLOracle`'s ``lr_schedule``): ``"continued"`` (a warm start goes on
with the model's one schedule over all its calls) or ``"restarted"`` (every call runs the whole schedule)."""


ORACLE_LOG_STD_INIT = -1.5
"""The RL oracle's initial log std of PPO (normalised actions). ``train.py``'s PPO explores on the game's scale
(:func:`minlqg_env.training.defaults.exploration_log_std`); the oracle keeps the fixed value its measurements in
``docs/results.md`` were made with."""


def ppo_defaults(rollout: int) -> dict[str, Any]:
    """The PPO settings of ``train.py`` (which train the population game), for a rollout of ``rollout`` agent-steps.

    Read from the one table of defaults, :data:`minlqg_env.training.defaults.DEFAULTS` ``["ppo"]``:
    learning rate 5e-4 decaying linearly to 0 over the model's training, 10 epochs of minibatches
    of 6400 (at most a quarter of the rollout, at least 64), GAE lambda 0.98, clip range 0.2, no
    entropy bonus, two tanh layers of 128 for the actor and the critic; but the initial exploration is the
    oracle's own, :data:`ORACLE_LOG_STD_INIT` (``exp(-1.5) = 0.22`` of the action bound).
    """
    ppo = DEFAULTS["ppo"]
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[ppo["activation"]]
    return {
        "learning_rate": LinearSchedule(ppo["learning_rate"], ppo["learning_rate_final"], 1.0),
        "batch_size": max(64, min(ppo["batch_size"], rollout // 4)),
        **{key: ppo[key] for key in ("n_epochs", "gae_lambda", "clip_range", "ent_coef")},
        "policy_kwargs": {
            "net_arch": {"pi": list(ppo["net_arch"]), "vf": list(ppo["net_arch"])},
            "activation_fn": activation,
            "log_std_init": ORACLE_LOG_STD_INIT,
        },
    }


class ScaledSchedule:
    """The learning rate ``factor * base(progress_remaining)`` (``base`` a schedule or a constant): the model's
    own schedule started at ``factor * base(1)`` -- PPO's ``5e-4 -> 0`` becomes ``peak -> 0`` with
    ``factor = peak / 5e-4``."""

    def __init__(self, base: Any, factor: float) -> None:
        self.base, self.factor = base, float(factor)

    def __call__(self, progress_remaining: float) -> float:
        value = self.base(progress_remaining) if callable(self.base) else self.base
        return self.factor * float(value)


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
    timesteps : agent-steps of training per type in each call (default 200 000; call c: see ``budget_growth``)
    copies : learners per vectorised environment (default 256)
    seed : seed of the models and environments (default 0; call c uses ``seed + c``, a warm start too)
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
    lr_schedule : ``"continued"`` (default) or ``"restarted"`` (:data:`LR_SCHEDULES`). Continued: a warm
        start goes on with the model's schedule, which spans all its calls (SB3's progress is
        ``1 - n / sum_{i <= c} b_i`` over the ``n`` agent-steps so far, so PPO's ``5e-4 -> 0`` starts call
        c at ``5e-4 (1 - sum_{i < c} b_i / sum_{i <= c} b_i)``, ``5e-4 / (c + 1)`` for equal budgets).
        Restarted: every call runs the whole schedule over its own budget (``reset_num_timesteps``:
        progress ``1 - n_c / b_c``, the environment reset), PPO's linear ``peak -> 0`` per call.
    later_peak : with ``"restarted"``, the learning rate at the start of calls ``c >= 1``: the model's
        schedule scaled by ``later_peak / lr(1)`` (:class:`ScaledSchedule`); default None: the model's
        own peak in every call (PPO: 5e-4). Call 0 always runs the model's own schedule.
    budget_growth : the agent-steps of call c are ``b_c = round(timesteps * budget_growth ** c)``
        (default 1.0: ``timesteps`` every call; at least 1), rounded up by SB3 to whole rollouts --
        :meth:`call_agent_steps`. ``n`` calls cost ``timesteps (g^n - 1) / (g - 1)`` in all.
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
        lr_schedule: str = "continued",
        later_peak: float | None = None,
        budget_growth: float = 1.0,
    ) -> None:
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
        self.algo = algo
        self.timesteps = positive_int("timesteps", timesteps)
        self.copies = positive_int("copies", copies)
        self.seed = check_seed(seed)
        self.hyperparameters = dict(hyperparameters or {})
        self.shaping = flag("shaping", shaping)
        self.warm_start = flag("warm_start", warm_start)
        self.observe_mean = flag("observe_mean", observe_mean)
        if lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {list(LR_SCHEDULES)}, got {lr_schedule!r}")
        self.lr_schedule = lr_schedule
        if later_peak is not None:
            if lr_schedule != "restarted":
                raise ValueError(f'later_peak is for lr_schedule="restarted", got lr_schedule={lr_schedule!r}')
            later_peak = real_number("later_peak", later_peak, positive=True)
        self.later_peak = later_peak
        self.budget_growth = real_number("budget_growth", budget_growth)
        if self.budget_growth < 1.0:
            raise ValueError(f"budget_growth must be a finite number >= 1, got {budget_growth!r}")
        self.agent_steps = 0
        self.calls = 0
        self.__name__ = algo

    def call_budget(self, call: int) -> int:
        """The agent-steps asked of call ``call`` (0-based): ``max(1, round(timesteps * budget_growth ** call))``."""
        return max(1, round(self.timesteps * self.budget_growth ** int(call)))

    def call_agent_steps(self, call: int, n_steps: int) -> int:
        """The agent-steps call ``call`` trains per type on a path of ``n_steps`` steps: its budget rounded up to
        whole rollouts of ``copies * n_steps`` (PPO) or whole vectorised steps of ``copies`` (SAC, TD3)."""
        unit = self.copies * (n_steps if self.algo == "ppo" else 1)
        return -(-self.call_budget(call) // unit) * unit

    def _restart_schedule(self, model: Any) -> None:
        """Call ``self.calls``'s learning rate for ``"restarted"``: the model's own schedule (its constructor's
        ``learning_rate``), scaled to start at ``later_peak`` in calls ``c >= 1`` when that is given."""
        base = model.learning_rate
        factor = 1.0
        if self.later_peak is not None and self.calls > 0:
            factor = self.later_peak / float(base(1.0) if callable(base) else base)
        model.lr_schedule = ScaledSchedule(base, factor)

    def _model(self, venv: Any, previous: Any, s: int, n_steps: int) -> Any:
        own = isinstance(previous, SB3BestResponse) and previous.algo == self.algo and len(previous.models) > s
        if self.warm_start and own:
            # SB3's load re-seeds torch and the env with the saved model's seed (call 0's): this call's instead
            model = _copy(previous.models[s], venv)
            model.seed = self.seed + self.calls
            model.set_random_seed(model.seed)
            return model
        kwargs: dict[str, Any] = {"gamma": 1.0, "seed": self.seed + self.calls, "device": "cpu", "verbose": 0}
        if self.algo == "ppo":
            kwargs.update(ppo_defaults(self.copies * n_steps))
            kwargs.update(n_steps=n_steps)
        else:
            kwargs.update(learning_starts=min(10 * self.copies, self.timesteps // 2), train_freq=1, gradient_steps=1)
        kwargs.update(self.hyperparameters)
        return ALGORITHM_CLASSES[self.algo]("MlpPolicy", venv, **kwargs)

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
            # "continued": a warm start goes on with the model's learning-rate schedule (5e-4 -> 0 for PPO)
            # over all its calls: call c starts at 1 / (c + 1) of it (equal budgets). "restarted": the whole
            # schedule every call (reset_num_timesteps), from later_peak in calls c >= 1 if given. Measured before
            # call c was seeded seed + c: restarted was worse on paper-q10 (5.2% against 2.4% after 8 calls)
            restart = self.lr_schedule == "restarted"
            if restart:
                self._restart_schedule(model)
            before = 0 if restart else model.num_timesteps
            model.learn(self.call_budget(self.calls), reset_num_timesteps=restart)
            models.append(model)
            self.agent_steps += model.num_timesteps - before  # whole rollouts: call_agent_steps
        self.calls += 1
        return SB3BestResponse(params, self.algo, models, scaling, bound)
