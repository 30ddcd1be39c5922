"""The one table of per-algorithm training defaults (imports nothing heavy).

:data:`DEFAULTS` holds the hyperparameters of every algorithm (docs/results.md, "How the training
defaults were chosen", says how they were chosen); :data:`ALGOS` are its keys. ``train.py``
(:mod:`minlqg_env.training`), the RL oracles of :mod:`minlqg_env.learning` (PPO's settings,
:func:`minlqg_env.learning.rl.ppo_defaults`) and the benchmark read them from here.

``n_steps`` of PPO is one episode: every rollout is one whole episode of the population.
``shaping``: the rewards carry :mod:`minlqg_env.shaping`'s potential, on for every algorithm (PPO's
exploitability on the paper's game went from 2.46% to 1.97% of the expert's cost with it, at Q = 10
from 2.97% to 1.88%; SAC's from 28.8% at best to 11.5%).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

__all__ = [
    "ALGOS",
    "BASELINES",
    "CURVE_POINTS",
    "CURVES_FILE",
    "DEFAULTS",
    "GAME_FILE",
    "GOAL",
    "OVERRIDABLE",
    "REFERENCE",
    "hyperparameters",
    "option_name",
]

_SHARED: dict[str, Any] = {"learning_rate": 5e-4, "net_arch": [128, 128], "gamma": 1.0, "shaping": True}
_OFF_POLICY: dict[str, Any] = {
    **_SHARED,
    "timesteps": 1_500_000,
    "learning_rate_final": 5e-5,
    "activation": "relu",
    "batch_size": 1024,
    "buffer_size": 500_000,
    "learning_starts": 25_600,
    "gradient_steps": 8,
    "train_freq": 1,
    "tau": 0.01,
    "n_step_return": 20,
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
        "log_std_init": -1.5,
    },
    "sac": {**_OFF_POLICY, "ent_coef": "auto", "log_std_init": -1.5},
    "td3": {**_OFF_POLICY, "action_noise": 0.05},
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
