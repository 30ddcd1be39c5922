"""RLlib support: the game as an RLlib ``MultiAgentEnv``, a shared-policy PPO configuration, the policy loader.

>>> from minlqg_env.integrations import rllib         # imports ray (``import minlqg_env`` does not)
>>> config = rllib.ppo_config(n_agents=64, n_steps=50, seed=0)     # doctest: +SKIP
>>> path = config.build_algo().save_to_path("runs/rllib-ppo")      # doctest: +SKIP
>>> policy = rllib.RLlibPolicy.load(path)                          # doctest: +SKIP

* :class:`MinLQGMultiAgentEnv`, :func:`env_config`, :func:`make_env`, :func:`register`
  (:mod:`~minlqg_env.integrations.rllib.env`);
* :func:`ppo_config`, :func:`shared_policy`, :data:`POLICY_ID` (:mod:`~minlqg_env.integrations.rllib.config`);
* :class:`RLlibPolicy`, :data:`MODULE_DIR` (:mod:`~minlqg_env.integrations.rllib.policy`);
* :func:`running`, an algorithm built and stopped on a Ray instance (:mod:`~minlqg_env.integrations.rllib.training`).

Needs ray[rllib] and torch: without them, importing this package raises
:class:`minlqg_env.integrations.MissingDependency` naming ``pip install "minlqg_env[rllib]"``.
"""

from minlqg_env.integrations import require

require("rllib", "torch", "ray", "ray.rllib")

from minlqg_env.integrations.rllib.config import DEFAULT_REWARD_SCALE, POLICY_ID, ppo_config, shared_policy  # noqa: E402
from minlqg_env.integrations.rllib.env import (  # noqa: E402
    ENV_CONFIG_KEYS,
    ENV_NAME,
    MinLQGMultiAgentEnv,
    env_config,
    make_env,
    register,
)
from minlqg_env.integrations.rllib.policy import MODULE_DIR, RLlibPolicy  # noqa: E402
from minlqg_env.integrations.rllib.training import running  # noqa: E402

__all__ = [
    "DEFAULT_REWARD_SCALE",
    "ENV_CONFIG_KEYS",
    "ENV_NAME",
    "MODULE_DIR",
    "POLICY_ID",
    "MinLQGMultiAgentEnv",
    "RLlibPolicy",
    "env_config",
    "make_env",
    "ppo_config",
    "register",
    "running",
    "shared_policy",
]
