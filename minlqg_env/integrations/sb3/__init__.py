"""stable-baselines3 support: the env adapters, the policy loader and the learning-curve callback.

* :class:`MinLQGVecEnv` (also :func:`vec_env`) -- the population game as a native SB3 ``VecEnv``
  (parameter sharing: one slot per agent), and :class:`SeedableVecEnv` for SuperSuit's vector env;
* :class:`BestResponseVecEnv` -- many independent learners against one mean path;
* :class:`SB3Policy` -- a saved run (``model.zip``, ``config.json``) as a population policy;
* :class:`ExploitabilityCallback` -- learning curves with the exact exploitability;
* the SB3 and torch names the package's own code uses (:mod:`~minlqg_env.integrations.sb3.framework`).

Needs stable-baselines3 and torch: without them, importing this package raises
:class:`minlqg_env.integrations.MissingDependency` naming ``pip install "minlqg_env[train]"``.
"""

from minlqg_env.integrations import require

require("sb3", "torch", "stable_baselines3")

from minlqg_env.integrations.sb3.best_response import BestResponseVecEnv  # noqa: E402
from minlqg_env.integrations.sb3.best_response_policy import SB3BestResponse  # noqa: E402
from minlqg_env.integrations.sb3.callbacks import CLOCK_KEYS, CURVE_KEYS, ExploitabilityCallback  # noqa: E402
from minlqg_env.integrations.sb3.env import MinLQGVecEnv, SeedableVecEnv, slot_infos, vec_env  # noqa: E402
from minlqg_env.integrations.sb3.framework import (  # noqa: E402
    A2C,
    ALGORITHM_CLASSES,
    DDPG,
    PPO,
    SAC,
    TD3,
    BaseCallback,
    CallbackList,
    LinearSchedule,
    NormalActionNoise,
    NStepReplayBuffer,
    ProgressBarCallback,
    VecEnvWrapper,
    VecNormalize,
    torch,
)
from minlqg_env.integrations.sb3.policy import (  # noqa: E402
    ALGORITHMS,
    CONFIG_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    SB3Policy,
)

__all__ = [
    "A2C",
    "ALGORITHMS",
    "ALGORITHM_CLASSES",
    "CONFIG_FILE",
    "CLOCK_KEYS",
    "CURVE_KEYS",
    "DDPG",
    "MODEL_FILE",
    "PPO",
    "SAC",
    "TD3",
    "VECNORMALIZE_FILE",
    "BaseCallback",
    "BestResponseVecEnv",
    "CallbackList",
    "ExploitabilityCallback",
    "LinearSchedule",
    "MinLQGVecEnv",
    "NStepReplayBuffer",
    "NormalActionNoise",
    "ProgressBarCallback",
    "SB3BestResponse",
    "SB3Policy",
    "SeedableVecEnv",
    "VecEnvWrapper",
    "VecNormalize",
    "slot_infos",
    "torch",
    "vec_env",
]
