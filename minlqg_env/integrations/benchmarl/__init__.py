"""BenchMARL support: the Min-LQG tasks on the native TorchRL environment.

* :class:`MinLQGTask` -- the named games as BenchMARL tasks, :class:`MinLQGClass` (BenchMARL's
  ``TaskClass``), :class:`TaskConfig`, :func:`task` for any game and :func:`default_reward_scale`;
* :class:`EvaluationMetrics` -- a BenchMARL callback that logs the episode costs (game units), the
  choice distribution and, optionally, the exact exploitability at every evaluation;
  :func:`evaluation_metrics` computes them from rollouts;
* :func:`independent_agents` -- whether an experiment's actors act on each agent's own input
  (used by :meth:`minlqg_env.integrations.torchrl.TorchRLPolicy.from_benchmarl`).

Needs benchmarl, torchrl and tensordict: without them, importing this package raises
:class:`minlqg_env.integrations.MissingDependency` naming ``pip install "minlqg_env[torchrl]"``.
"""

from minlqg_env.integrations import require

require("benchmarl", "torch", "tensordict", "torchrl", "benchmarl")

from minlqg_env.integrations.benchmarl.callbacks import EvaluationMetrics, evaluation_metrics  # noqa: E402
from minlqg_env.integrations.benchmarl.experiment import Experiment, independent_agents  # noqa: E402
from minlqg_env.integrations.benchmarl.task import (  # noqa: E402
    ENV_NAME,
    MinLQGClass,
    MinLQGTask,
    TaskConfig,
    default_reward_scale,
    task,
)

__all__ = [
    "ENV_NAME",
    "EvaluationMetrics",
    "Experiment",
    "MinLQGClass",
    "MinLQGTask",
    "TaskConfig",
    "default_reward_scale",
    "evaluation_metrics",
    "independent_agents",
    "task",
]
