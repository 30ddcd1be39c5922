"""BenchMARL support: the Min-LQG tasks on the native TorchRL environment.

* :class:`MinLQGTask` -- the named games as BenchMARL tasks, :class:`MinLQGClass` (BenchMARL's
  ``TaskClass``), :class:`TaskConfig`, :func:`task` for any game and :func:`default_reward_scale`;
* :class:`EvaluationMetrics` -- a BenchMARL callback that logs the episode costs (game units), the
  choice distribution and, optionally, the exact exploitability at every evaluation;
  :func:`evaluation_metrics` computes them from rollouts;
* :class:`ExploitabilityCurve` -- a BenchMARL callback recording ``train.py``'s learning curve (the
  exact exploitability every ``eval_freq`` agent-steps);
* :func:`algorithm_config`, :func:`experiment_config` and :func:`frames` -- BenchMARL's own algorithm
  configuration, and its experiment configuration for a budget in agent-steps (the benchmark's trials);
  :func:`checked_overrides` and :func:`with_overrides` set other fields of them (and the task's options);
  :func:`tanh_normal_scale_mapping` -- the actors' ``scale_mapping`` for a given initial exploration;
* :func:`independent_agents` -- whether an experiment's actors act on each agent's own input
  (used by :meth:`minlqg_env.integrations.torchrl.TorchRLPolicy.from_benchmarl`).

Needs benchmarl, torchrl and tensordict: without them, importing this package raises
:class:`minlqg_env.integrations.MissingDependency` naming ``pip install "minlqg_env[torchrl]"``.
"""

from minlqg_env.integrations import require

require("benchmarl", "torch", "tensordict", "torchrl", "benchmarl")

from minlqg_env.integrations.benchmarl.callbacks import (  # noqa: E402
    EvaluationMetrics,
    ExploitabilityCurve,
    evaluation_metrics,
)
from minlqg_env.integrations.benchmarl.experiment import (  # noqa: E402
    FIXED,
    GAME_EXPLORATION,
    TASK_FIXED,
    Experiment,
    algorithm_config,
    checked_overrides,
    experiment_config,
    frames,
    independent_agents,
    model_config,
    tanh_normal_scale_mapping,
    torch,
    with_overrides,
)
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
    "FIXED",
    "GAME_EXPLORATION",
    "TASK_FIXED",
    "EvaluationMetrics",
    "Experiment",
    "ExploitabilityCurve",
    "MinLQGClass",
    "MinLQGTask",
    "TaskConfig",
    "algorithm_config",
    "checked_overrides",
    "default_reward_scale",
    "evaluation_metrics",
    "experiment_config",
    "frames",
    "independent_agents",
    "model_config",
    "tanh_normal_scale_mapping",
    "task",
    "torch",
    "with_overrides",
]
