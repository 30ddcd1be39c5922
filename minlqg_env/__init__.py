"""minlqg_env: the Min-LQG game as a PettingZoo environment, with its exact equilibrium.

>>> import minlqg_env
>>> env = minlqg_env.parallel_env()          # PettingZoo ParallelEnv, the paper's Section V game
>>> from minlqg_env import mfg               # the analytic solver (never imported by the env)

The solver subpackage :mod:`minlqg_env.mfg` and :mod:`minlqg_env.evaluation` are imported on
demand; importing this package imports neither torch nor matplotlib.
"""

# ruff: noqa: E402 - the Ctrl-C guard of `python -m` comes before the imports
import sys

if getattr(sys, "argv", [])[:1] == ["-m"]:  # runpy importing the package for `python -m minlqg_env.<module>`
    from minlqg_launch import guard_python_m

    guard_python_m(__name__)  # Ctrl-C from here on: one line and exit code 130, not a traceback
    del guard_python_m
del sys

# `env` is the module minlqg_env.env, not its function env: the module is callable, so
# minlqg_env.env(**kwargs) is the AEC factory (PettingZoo's convention), and
# `import minlqg_env.env as m; m.MinLQGEnv` gives the module.
from minlqg_env import env
from minlqg_env.best_response_env import BestResponseEnv  # registers "minlqg/BestResponse-v0" in Gymnasium
from minlqg_env.env import MinLQGEnv, ObservationLayout, parallel_env, raw_env
from minlqg_env.params import PRESETS, AgentType, MinLQGParams, preset

__version__ = "0.1.0"

__all__ = [
    "AgentType",
    "MinLQGParams",
    "PRESETS",
    "preset",
    "__version__",
    "MinLQGEnv",
    "BestResponseEnv",
    "ObservationLayout",
    "parallel_env",
    "env",
    "raw_env",
]
