"""What the TorchRL policy loader needs from a BenchMARL experiment.

:class:`~minlqg_env.integrations.torchrl.TorchRLPolicy` rebuilds experiments with BenchMARL's
``Experiment`` (re-exported here) and asks :func:`independent_agents` whether their actors may
score a population of any size. The benchmark's BenchMARL trials (:mod:`minlqg_env.benchmark.marl`)
build their experiments from :func:`algorithm_config` (BenchMARL's own) and :func:`experiment_config`
(a budget in agent-steps, converted to BenchMARL's frames by :func:`frames`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models import Mlp, MlpConfig
from benchmarl.models.common import Model

from minlqg_env.validation import positive_int, real_number

__all__ = [
    "FIXED",
    "TASK_FIXED",
    "Experiment",
    "algorithm_config",
    "checked_overrides",
    "experiment_config",
    "frames",
    "independent_agents",
    "model_config",
    "tanh_normal_scale_mapping",
    "torch",
    "with_overrides",
]


def independent_agents(experiment: Any) -> bool:
    """Whether the experiment's actors are decentralised with parameters shared by the group.

    Parameters
    ----------
    experiment : benchmarl.experiment.Experiment
        A BenchMARL experiment (its ``config`` and ``policy`` are read).

    Returns
    -------
    bool
        True when every model of the policy is a shared-parameter, decentralised MLP.
    """
    if not getattr(experiment.config, "share_policy_params", False):
        return False
    models = [m for m in experiment.policy.modules() if isinstance(m, Model)]
    # Only MLPs are known to act on each agent's own input (GNNs and deep sets mix the agents).
    return bool(models) and all(isinstance(m, Mlp) and m.share_params and not m.centralised for m in models)


def frames(agent_steps: int, n_agents: int) -> int:
    """BenchMARL frames of ``agent_steps``: ``ceil(agent_steps / n_agents)``.

    BenchMARL counts a frame per step of one environment of the batch (``batch.numel()`` of the
    collected ``[num_envs, T]`` batch); an environment of a Min-LQG task is one population of
    ``n_agents`` agents, so one frame is ``n_agents`` agent-steps.
    """
    return -(-positive_int("agent_steps", agent_steps) // positive_int("n_agents", n_agents))


def algorithm_config(name: str) -> Any:
    """BenchMARL's own configuration of the algorithm ``name`` (its YAML defaults, ``<Algo>Config.get_from_yaml()``;
    ``name`` a key of BenchMARL's ``algorithm_config_registry``: ``mappo``, ``ippo``, ``masac``, ``iddpg``, ...)."""
    from benchmarl.algorithms import algorithm_config_registry

    if name not in algorithm_config_registry:
        raise ValueError(f"BenchMARL has no algorithm {name!r}; it has {', '.join(sorted(algorithm_config_registry))}")
    return algorithm_config_registry[name].get_from_yaml()


GAME_EXPLORATION = "game"
"""The value of ``--benchmarl scale_mapping=...`` that a sweep replaces, per trial, by the trial's game's
exploration (:func:`minlqg_env.benchmark.marl.exploration_scale_mapping`)."""


def tanh_normal_scale_mapping(initial_scale: float) -> str:
    """BenchMARL's ``scale_mapping`` under which a stochastic actor starts with the pre-tanh scale ``initial_scale``.

    BenchMARL's stochastic actors (MAPPO, IPPO, MASAC, ... with ``use_tanh_normal``) draw normalised actions
    ``a = tanh(loc + c Z)`` (``Z ~ N(0, 1)``), with ``c = softplus(logit + beta) + c_min`` and ``beta`` such that
    ``c = c_0`` at ``logit = 0``: the mapping ``"biased_softplus_{c_0}_{c_min}"``. BenchMARL's default,
    ``biased_softplus_1.0``, starts every game at ``c_0 = 1`` (an action std ``std tanh(Z) = 0.63`` of the bound,
    a control std of 63 at the default bound 100). This returns ``c_0 = initial_scale`` and
    ``c_min = min(0.01, c_0 / 10)`` (BenchMARL's floor, lowered below a small ``c_0``).
    """
    initial = real_number("initial_scale", initial_scale, positive=True)
    return f"biased_softplus_{initial:.6g}_{min(0.01, initial / 10):.6g}"


def model_config() -> MlpConfig:
    """BenchMARL's default MLP (``MlpConfig.get_from_yaml()``: two hidden layers of 256, tanh)."""
    return MlpConfig.get_from_yaml()


def experiment_config(
    *,
    agent_steps: int,
    n_agents: int,
    n_steps: int,
    populations: int = 1,
    folder: str | Path,
    gamma: float = 1.0,
    device: str = "cpu",
    overrides: dict[str, Any] | None = None,
) -> ExperimentConfig:
    """BenchMARL's default ``ExperimentConfig`` (``base_experiment.yaml``) for a budget of ``agent_steps`` on
    ``populations`` populations of ``n_agents`` agents and ``n_steps`` steps per episode.

    * the budget: ``max_n_frames = frames(agent_steps, n_agents)`` (:func:`frames`); BenchMARL then runs
      ``ceil(max_n_frames / frames_per_batch)`` iterations, so the agent-steps done are rounded up to whole
      iterations (as SB3's PPO rounds up to whole rollouts);
    * an iteration collects one episode of every population: ``frames_per_batch = n_steps x populations``
      (on- and off-policy) on ``n_envs_per_worker = populations`` environments, i.e.
      ``n_steps x n_agents x populations`` agent-steps, SB3 PPO's rollout in ``train.py``;
    * the frame-counted sizes of BenchMARL's defaults (written for batches of 6 000 frames) scaled to
      that batch, so each collected frame is trained on as often as with BenchMARL's defaults: on-policy
      minibatches of ``ceil(400 / 6000 x frames_per_batch)`` frames (45 passes over the batch, BenchMARL's
      ``on_policy_n_minibatch_iters``), off-policy ``ceil(1000 / 6000 x frames_per_batch)`` optimizer steps
      per iteration (of BenchMARL's 128-frame batches); the replay memory holds BenchMARL's 10^6 counted in
      agent-steps, ``frames(10^6, n_agents)`` frames (10^6 frames of 256 agents would not fit in memory);
    * ``gamma`` (default 1, the game's undiscounted cost, as ``train.py``'s algorithms), BenchMARL's own
      evaluation and loggers off (the caller scores the policy), a checkpoint at the end, the run in
      ``folder`` (an existing folder: BenchMARL writes ``folder/<experiment name>/``), on ``device``;
    * then ``overrides`` (``{field: value}``, checked by :func:`checked_overrides`; not the :data:`FIXED` ones).
    """
    n_agents, n_steps = positive_int("n_agents", n_agents), positive_int("n_steps", n_steps)
    populations = positive_int("populations", populations)
    config = ExperimentConfig.get_from_yaml()
    batch = n_steps * populations
    default_batch = config.on_policy_collected_frames_per_batch  # 6000, as off_policy_collected_frames_per_batch
    config.max_n_frames, config.max_n_iters = frames(agent_steps, n_agents), None
    config.on_policy_collected_frames_per_batch = config.off_policy_collected_frames_per_batch = batch
    config.on_policy_n_envs_per_worker = config.off_policy_n_envs_per_worker = populations
    config.on_policy_minibatch_size = -(-config.on_policy_minibatch_size * batch // default_batch)
    config.off_policy_n_optimizer_steps = -(-config.off_policy_n_optimizer_steps * batch // default_batch)
    config.off_policy_memory_size = frames(config.off_policy_memory_size, n_agents)
    config.gamma = real_number("gamma", gamma, nonnegative=True)
    config.sampling_device = config.train_device = config.buffer_device = device
    config.evaluation, config.evaluation_episodes, config.render = False, 1, False
    config.loggers, config.create_json = [], False
    config.checkpoint_interval, config.checkpoint_at_end, config.keep_checkpoints_num = 0, True, 1
    config.save_folder = str(Path(folder).absolute())
    return with_overrides(config, overrides or {})


FIXED = (
    "max_n_frames",
    "max_n_iters",
    "save_folder",
    "restore_file",
    "restore_map_location",
    "loggers",
    "create_json",
    "project_name",
    "wandb_extra_kwargs",
    "evaluation",
    "evaluation_interval",
    "evaluation_episodes",
    "render",
    "checkpoint_interval",
    "checkpoint_at_end",
    "keep_checkpoints_num",
    "sampling_device",
    "train_device",
    "buffer_device",
)
"""The ``ExperimentConfig`` fields :func:`experiment_config` sets for the benchmark's protocol (the budget, the
folder, no BenchMARL logging or evaluation, the final checkpoint, the device); :func:`checked_overrides` refuses
them."""
TASK_FIXED = ("game", "params", "n_agents", "n_steps", "action_bound")
"""The :class:`~minlqg_env.integrations.benchmarl.TaskConfig` fields a sweep sets from its own options (``--games``,
``--n-agents``, ``--n-steps``, ``--action-bound``); :func:`checked_overrides` refuses them."""


def _settable(name: str, default: Any, value: Any) -> Any:
    """``value`` for a field whose default is ``default`` (``ValueError`` for another kind of value)."""
    plain = (bool, int, float, str, list, type(None))
    if not isinstance(default, plain):
        raise ValueError(f"{name}: its value is a {type(default).__name__}, which cannot be set here")
    if default is None or value is None:
        return value
    if isinstance(default, bool) or isinstance(value, bool):
        if isinstance(default, bool) and isinstance(value, bool):
            return value
    elif isinstance(default, float) and isinstance(value, (int, float)):
        return float(value)
    elif isinstance(value, type(default)):
        return value
    raise ValueError(f"{name}={value!r}: expected a {type(default).__name__} like the default {default!r}")


def checked_overrides(overrides: dict[str, Any], algorithms: list[str] | tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """``{"experiment": {...}, "algorithm": {...}, "model": {...}, "task": {...}}``: each of ``overrides``
    (``{field: value}``) under the config that has the field (BenchMARL's ``ExperimentConfig``, the config of one of
    ``algorithms``, ``MlpConfig``, then the Min-LQG task's :class:`~minlqg_env.integrations.benchmarl.TaskConfig`,
    e.g. ``shaping`` or ``reward_scale``).

    Raises ``ValueError`` for a field none of them has (with the closest names), one of :data:`FIXED` or
    :data:`TASK_FIXED`, a value of another kind than the default (an int for a float is taken), or task options
    that :class:`~minlqg_env.integrations.benchmarl.TaskConfig` refuses.
    """
    import difflib

    from minlqg_env.integrations.benchmarl.task import TaskConfig

    configs = {
        "experiment": [ExperimentConfig.get_from_yaml()],
        "algorithm": [algorithm_config(a) for a in algorithms],
        "model": [model_config()],
        "task": [TaskConfig()],
    }
    out: dict[str, dict[str, Any]] = {kind: {} for kind in configs}
    for name, value in overrides.items():
        if name in FIXED:
            raise ValueError(f"{name}: set by the benchmark for every trial (the budget is --timesteps)")
        if name in TASK_FIXED:
            raise ValueError(f"{name}: a task option the sweep sets from its own options (--games, --n-agents, ...)")
        owners = [(kind, c) for kind, cs in configs.items() for c in cs if name in _fields(c)]
        if not owners:
            known = sorted({f for cs in configs.values() for c in cs for f in _fields(c)} - set(FIXED + TASK_FIXED))
            close = difflib.get_close_matches(name, known, n=2, cutoff=0.6)
            hint = f"; did you mean {' or '.join(close)}?" if close else ""
            where = f"experiment, model or {'/'.join(algorithms)} config, nor a Min-LQG task option"
            raise ValueError(f"{name}: not a field of BenchMARL's {where}{hint}")
        kind, config = owners[0]
        out[kind][name] = _settable(name, getattr(config, name), value)
    TaskConfig(**out["task"])  # the task's own checks (a positive reward_scale, ...)
    return out


def _fields(config: Any) -> set[str]:
    """The field names of a BenchMARL config dataclass."""
    import dataclasses

    return {f.name for f in dataclasses.fields(config)}


def with_overrides(config: Any, overrides: dict[str, Any]) -> Any:
    """``config`` with the ``overrides`` among its fields set (the others ignored); returned for chaining."""
    names = _fields(config)
    for name, value in overrides.items():
        if name in names:
            setattr(config, name, value)
    return config
