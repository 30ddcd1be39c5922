"""The one table of per-algorithm training defaults (imports nothing heavy).

:data:`DEFAULTS` holds the hyperparameters of every algorithm (docs/results.md, "How the training
defaults were chosen", says how they were chosen); :data:`ALGOS` are its keys. ``train.py``
(:mod:`minlqg_env.training`), the RL oracles of :mod:`minlqg_env.learning` (PPO's settings,
:func:`minlqg_env.learning.rl.ppo_defaults`) and the benchmark read them from here.

``n_steps`` of PPO is one episode: every rollout is one whole episode of the population.
``log_std_init`` of PPO is ``None``: the game's own, :func:`exploration_log_std` (3 crossing controls, chosen
on the suite; the fixed -1.5 of before explored 0.9 crossing controls on the paper's game and 11 on ``planar-3``).
SAC's and TD3's exploration settings are ``None`` too, on the game's scale (:func:`game_scaled`,
:data:`OFF_POLICY_SCALES`): SAC starts at 1 crossing control and holds an entropy target of 0.35, its entropy
coefficient starts at ``1 / n_steps``; TD3 explores with 0.5 crossing controls and smooths its targets with
0.2 (clipped at 0.5). Both use one-step TD targets (``n_step_return = 1``): with the shaping, the terminal cost
is already paid at the steps that cause it, and a 20-step target only adds the noise of 20 steps
(docs/results.md, "SAC and TD3 on the game's scale").
``shaping``: the rewards carry :mod:`minlqg_env.shaping`'s potential, on for every algorithm (PPO's
exploitability on the paper's game went from 2.46% to 1.97% of the expert's cost with it, at Q = 10
from 2.97% to 1.88%; SAC's from 28.8% at best to 11.5%).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from minlqg_env.params import MinLQGParams

__all__ = [
    "ALGOS",
    "BASELINES",
    "CURVE_POINTS",
    "CURVES_FILE",
    "DEFAULTS",
    "EXPLORATION",
    "GAME_FILE",
    "GOAL",
    "OFF_POLICY_SCALES",
    "OVERRIDABLE",
    "REFERENCE",
    "hyperparameters",
    "entropy_target",
    "exploration_log_std",
    "game_scaled",
    "noise_std",
    "option_name",
]

_SHARED: dict[str, Any] = {"learning_rate": 5e-4, "net_arch": [128, 128], "gamma": 1.0, "shaping": True}
_OFF_POLICY: dict[str, Any] = {
    **_SHARED,
    "timesteps": 500_000,
    "learning_rate_final": 5e-5,
    "activation": "relu",
    "batch_size": 1024,
    "buffer_size": 500_000,
    "learning_starts": 25_600,
    "gradient_steps": 8,
    "train_freq": 1,
    "tau": 0.01,
    "n_step_return": 1,
}
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        **_SHARED,
        "timesteps": 6_000_000,
        "learning_rate_final": 0.0,
        "activation": "tanh",
        "batch_size": 6400,
        "n_epochs": 10,
        "gae_lambda": 0.98,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "log_std_init": None,
    },
    "sac": {**_OFF_POLICY, "ent_coef": "auto", "ent_coef_init": None, "log_std_init": None, "target_entropy": None},
    "td3": {**_OFF_POLICY, "action_noise": None, "target_policy_noise": None, "target_noise_clip": None},
}
"""Hyperparameters per algorithm (read-only by convention: :func:`hyperparameters` returns a copy)."""

ALGOS: tuple[str, ...] = tuple(DEFAULTS)
"""The algorithms ``train.py`` trains (stable-baselines3's PPO, SAC and TD3): the keys of :data:`DEFAULTS`."""

OVERRIDABLE = (
    "timesteps",
    "learning_rate",
    "learning_rate_final",
    "batch_size",
    "n_epochs",
    "gae_lambda",
    "gradient_steps",
    "log_std_init",
    "n_step_return",
    "buffer_size",
    "net_arch",
    "shaping",
)
"""The hyperparameters ``train.py`` has an option for (``--learning-rate``, ...)."""

REFERENCE = "mfg-expert"
"""The policy every other is compared with (the exact equilibrium's)."""
BASELINES = ("lqr-commit", "greedy-lqr", "zero", "random")
"""The baselines scored next to a trained policy (unless ``baselines`` is off)."""
CURVES_FILE = "curves.csv"
CURVE_POINTS = 10
"""Learning-curve evaluations per run by default (``eval_freq`` = timesteps / CURVE_POINTS)."""
GAME_FILE = "game.toml"
"""The run's game, re-playable with ``--game``."""
GOAL = 0.05
"""Cost within 5% of the expert's, exploitability under 5% of the expert's cost."""


def option_name(key: str) -> str:
    """The command-line option of a hyperparameter: ``"n_epochs"`` -> ``"--n-epochs"``."""
    return f"--{key.replace('_', '-')}"


def hyperparameters(algo: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A copy of ``DEFAULTS[algo]`` with ``overrides`` (``ValueError`` for one that does not apply).

    ``None`` values are ignored (an option not given); ``net_arch`` is copied into a list.
    """
    if algo not in DEFAULTS:
        raise ValueError(f"algorithm must be one of {list(ALGOS)}, got {algo!r}")
    hp = copy.deepcopy(DEFAULTS[algo])
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        if key not in hp:
            raise ValueError(f"{option_name(key)} does not apply to {algo}")
        hp[key] = list(value) if key == "net_arch" else value
    return hp


EXPLORATION = 3.0
"""The initial exploration of the policies trained by ``train.py`` (PPO), in crossing controls
(:func:`exploration_log_std`)."""


def exploration_log_std(params: MinLQGParams, action_bound: float, scale: float = EXPLORATION) -> float:
    """The initial log std of a Gaussian policy of normalised actions that explores on the game's own scale.

    The control std is ``scale`` crossing controls, ``scale * d / (T * b)``: ``d`` is half the diameter
    of the destinations and the initial mean (the largest distance between two of these points, halved),
    and ``b = min_s ||B_s||_2`` the weakest type's gain (over the types with ``B != 0``), so ``d / (T b)``
    is the control that moves that type's agent from the middle of the points to one of them over the
    horizon. In normalised actions (``u = a * action_bound``) the log std is
    ``log(scale * d / (T * b * action_bound))``. When the points coincide, ``d`` is the initial law's
    standard deviation (1 if it is a point); when no type has a ``B != 0``, ``b = 1`` (no action acts).

    It replaces a fixed ``log_std_init = -1.5``, a control std of 22 at the default bound 100, tuned on
    the paper's game: that is 0.9 crossing controls there and on ``noisy``, 4.7 on ``types-3`` and 11 on
    ``planar-3``. ``docs/results.md`` ("Exploration on the game's scale") has the runs that chose
    ``scale``. The paper's game (d = 10, T = 2, b = 0.2) gets ``log(0.75) = -0.29``.
    """
    from minlqg_env.params import MinLQGParams
    from minlqg_env.validation import real_number

    if not isinstance(params, MinLQGParams):
        raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
    action_bound = real_number("action_bound", action_bound, positive=True)
    scale = real_number("scale", scale, positive=True)
    points = np.vstack([params.destinations, params.initial_mean[None, :]])
    half_diameter = 0.5 * float(np.max(np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)))
    if half_diameter == 0.0:
        half_diameter = float(np.sqrt(np.max(np.diag(params.initial_cov)))) or 1.0
    gains = [float(np.linalg.norm(agent.B, 2)) for agent in params.types]
    gain = min((g for g in gains if g > 0.0), default=1.0)
    return float(np.log(scale * half_diameter / (params.horizon * gain * action_bound)))


OFF_POLICY_SCALES: dict[str, dict[str, float]] = {
    "sac": {"log_std_init": 1.0, "target_entropy": 0.35},
    "td3": {"action_noise": 0.5, "target_policy_noise": 0.2, "target_noise_clip": 0.5},
}
"""The game-scaled settings of SAC and TD3, in crossing controls (:func:`game_scaled` resolves a ``None``)."""


def noise_std(params: MinLQGParams, action_bound: float, scale: float) -> float:
    """``scale`` crossing controls in normalised action units, ``scale * d / (T * b * action_bound)``
    (``exp`` of :func:`exploration_log_std`)."""
    return float(np.exp(exploration_log_std(params, action_bound, scale)))


def entropy_target(params: MinLQGParams, action_bound: float, scale: float) -> float:
    """The entropy of a Gaussian policy of normalised actions whose std is ``scale`` crossing controls in every
    action coordinate: ``m * (log sigma + log(2 pi e) / 2)``, ``sigma`` = :func:`noise_std`.

    SAC's learned entropy coefficient holds the policy's entropy at this target (SB3's default, ``-m``, is the
    entropy of ``sigma = 0.089`` in normalised units, a control std of 8.9 at the bound 100 whatever the game:
    0.36 crossing controls on the paper's game, 5 on ``planar-3``). The tanh squashing lowers the entropy of
    a small std only by ``E log(1 - tanh(z)^2)``, about ``-mu^2`` at the mean ``mu``.
    """
    log_std = exploration_log_std(params, action_bound, scale)  # checks the arguments
    return float(params.m * (log_std + 0.5 * np.log(2 * np.pi * np.e)))


def game_scaled(algo: str, hp: Mapping[str, Any], params: MinLQGParams, action_bound: float, n_steps: int) -> dict:
    """``hp`` with every game-scaled setting left ``None`` resolved on ``params``, ``action_bound`` and ``n_steps``.

    * ``log_std_init``: :func:`exploration_log_std` (PPO: :data:`EXPLORATION` crossing controls; SAC:
      ``OFF_POLICY_SCALES["sac"]["log_std_init"]``);
    * ``target_entropy`` (SAC): :func:`entropy_target` of ``OFF_POLICY_SCALES["sac"]["target_entropy"]``;
    * ``ent_coef_init`` (SAC): ``1 / n_steps``, so that the entropy bonus of a whole episode starts at
      about one standard deviation of the normalised return (SB3's 1 makes it ``n_steps`` times that);
    * ``action_noise``, ``target_policy_noise``, ``target_noise_clip`` (TD3): :func:`noise_std` of
      ``OFF_POLICY_SCALES["td3"]``.
    """
    from minlqg_env.validation import positive_int

    n_steps = positive_int("n_steps", n_steps)
    out = dict(hp)
    scales = {"ppo": {"log_std_init": EXPLORATION}, **OFF_POLICY_SCALES}.get(algo, {})
    for key, value in hp.items():
        if value is not None or key not in (*scales, "ent_coef_init"):
            continue
        if key == "log_std_init":
            out[key] = exploration_log_std(params, action_bound, scales[key])
        elif key == "target_entropy":
            out[key] = entropy_target(params, action_bound, scales[key])
        elif key == "ent_coef_init":
            out[key] = 1.0 / n_steps
        else:
            out[key] = noise_std(params, action_bound, scales[key])
    return out
