"""``minlqg_v0``: the versioned module of the Min-LQG environment, as PettingZoo's families have.

>>> from minlqg_env import minlqg_v0
>>> par = minlqg_v0.parallel_env(n_agents=10)    # the ParallelEnv (MinLQGEnv)
>>> aec = minlqg_v0.env(n_agents=10)             # the AEC env (OrderEnforcingWrapper)
>>> raw = minlqg_v0.raw_env(n_agents=10)         # the AEC env without the order check

The name is ``metadata["name"]`` of every instance, and an id of PettingZoo's registry:
``pettingzoo.make("parallel", "minlqg_v0")`` is :func:`parallel_env` (``"minlqg/MinLQG-v0"`` is
the same environment). A new version of the environment, one whose observations, rewards or
dynamics differ, gets a new module (``minlqg_v1``); this one keeps its behaviour.
"""

from minlqg_env.env import MinLQGEnv, env, parallel_env, raw_env

__all__ = ["MinLQGEnv", "env", "parallel_env", "raw_env"]
