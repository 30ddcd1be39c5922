"""The stable-baselines3 and torch names the rest of the package uses, from one place.

The training command, the RL oracles of :mod:`minlqg_env.learning` and the benchmark import
the SB3 algorithm classes, schedules, wrappers, callbacks and torch from here, so that
stable-baselines3 and torch are imported only inside :mod:`minlqg_env.integrations`.
"""

from __future__ import annotations

import torch
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ProgressBarCallback
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

__all__ = [
    "A2C",
    "ALGORITHM_CLASSES",
    "DDPG",
    "PPO",
    "SAC",
    "TD3",
    "BaseCallback",
    "CallbackList",
    "LinearSchedule",
    "NStepReplayBuffer",
    "NormalActionNoise",
    "ProgressBarCallback",
    "VecEnvWrapper",
    "VecNormalize",
    "torch",
]

ALGORITHM_CLASSES: dict[str, type] = {"ppo": PPO, "sac": SAC, "td3": TD3, "a2c": A2C, "ddpg": DDPG}
"""The SB3 algorithm class of each name a run's ``config.json`` may give (``"algo"``)."""
