"""What a BenchMARL evaluation of a Min-LQG task logs beyond BenchMARL's scaled returns.

BenchMARL's evaluation logs only ``eval/<group>/reward/...``, the returns in the task's scaled
units (``reward_scale``); :meth:`~.task.MinLQGClass.log_info`'s episode costs are called on the
collected batches only. :class:`EvaluationMetrics`, a BenchMARL ``Callback``, logs at the end of
every evaluation, with the same logger and step as BenchMARL's own ``eval/`` entries:

* ``eval/agents/episode_cost`` and its parts ``eval/agents/episode_state_cost``,
  ``..._control_cost``, ``..._terminal_cost``: the mean realised cost ``J_i`` per agent over the
  evaluation episodes, in the game's units (the environment's infos: never scaled nor shaped);
* ``eval/agents/choice_<j>``: the fraction of the agents whose nearest destination at T (in the
  M-norm, the environment's ``destination`` info) is ``j``, for ``j = 0 .. l-1`` (and, when the
  game has k > 1 types, ``eval/agents/choice_type<s>_<j>`` within type ``s``);
* with ``exploitability=True``: ``eval/agents/exploitability`` (and ``..._pct``, in % of J*, the MFG
  expert's cost on the same episodes, and ``eval/agents/cdm_error``), the exact exploitability of the current policy as
  :func:`minlqg_env.evaluation.evaluate` measures it (the policy's cost minus that of the exact
  best response to the mean path it induces), on ``evaluate``'s own episodes. It solves the
  game's equilibrium once (at the first evaluation) and simulates ``episodes`` episodes of
  ``n_agents`` agents each time: seconds, not milliseconds.

>>> from minlqg_env.integrations.benchmarl import EvaluationMetrics
>>> experiment = Experiment(task=task, ..., callbacks=[EvaluationMetrics(exploitability=True)])  # doctest: +SKIP

:func:`evaluation_metrics` computes the first two groups from rollouts (no experiment needed).
:class:`ExploitabilityCurve` records the learning curve of ``train.py``'s runs (the exact exploitability every
``eval_freq`` agent-steps, after a policy update) without BenchMARL's evaluation; the benchmark's BenchMARL
trials use it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from benchmarl.experiment.callback import Callback
from tensordict import TensorDictBase

from minlqg_env.integrations.torchrl.env import COST_KEYS, GROUP
from minlqg_env.params import MinLQGParams
from minlqg_env.progress import WorkClock
from minlqg_env.validation import nonnegative_int, positive_int, real_number

__all__ = ["EvaluationMetrics", "ExploitabilityCurve", "evaluation_metrics"]


def _episode_ends(rollout: TensorDictBase) -> Any:
    """The (T,) bool mask of the steps of ``rollout`` (batch ``[T]``) that end an episode (root flag)."""
    done = rollout.get(("next", "done"))
    return done.reshape(done.shape[0], -1).any(-1)


def evaluation_metrics(rollouts: Sequence[TensorDictBase], params: MinLQGParams, prefix: str = "eval") -> dict:
    """The episode costs (game units) and the choice distribution of the episodes in ``rollouts``.

    Parameters
    ----------
    rollouts : sequence of TensorDict
        BenchMARL's evaluation rollouts of a Min-LQG task, each of batch size ``[T]`` (one
        population; a batched rollout ``[E, T]`` unbound over E), with the environment's infos
        ``("next", "agents", "info", key)`` of shape ``[T, N, 1]``.
    params : MinLQGParams
        The game (its number of destinations l and types k, and the type of each agent).
    prefix : str
        The first part of every name (``"eval"``).

    Returns
    -------
    dict
        ``{name: float}`` (see the module docstring); empty when no rollout holds an episode end.
    """
    finals = []
    for rollout in rollouts:
        ends = _episode_ends(rollout)
        if bool(ends.any()):
            finals.append(rollout.get(("next", GROUP, "info"))[ends])  # [episodes, N]
    if not finals:
        return {}
    info = {
        key: np.concatenate([f.get(key).reshape(f.shape[0], -1).cpu().numpy() for f in finals])
        for key in finals[0].keys()
    }
    out = {f"{prefix}/{GROUP}/episode_{key}": float(info[key].mean()) for key in COST_KEYS}
    choices = info["destination"]  # [episodes, N]
    for j in range(params.l):
        out[f"{prefix}/{GROUP}/choice_{j}"] = float((choices == j).mean())
    if params.k > 1:
        types = np.repeat(np.arange(params.k), params.type_counts(choices.shape[1]))
        for s in range(params.k):
            of_type = choices[:, types == s]
            for j in range(params.l):
                share = float((of_type == j).mean()) if of_type.size else float("nan")
                out[f"{prefix}/{GROUP}/choice_type{s}_{j}"] = share
    return out


class EvaluationMetrics(Callback):
    """A BenchMARL callback: log the costs, the choice distribution and (optionally) the exploitability at evaluation.

    Pass it to the experiment, ``Experiment(..., callbacks=[EvaluationMetrics()])``; the names it
    logs are in the module docstring. The task must be a Min-LQG task
    (:class:`~minlqg_env.integrations.benchmarl.MinLQGClass`).

    Parameters
    ----------
    exploitability : bool
        Also log the exact exploitability (:func:`minlqg_env.evaluation.evaluate`) at every
        evaluation.
    n_agents : int, optional
        The population of that evaluation (default: the task's ``n_agents``).
    episodes : int
        Its episodes.
    seed : int
        Its seed (the same episodes at every evaluation, so successive values are comparable).
    """

    def __init__(self, exploitability: bool = False, n_agents: int | None = None, episodes: int = 2, seed: int = 0):
        super().__init__()
        if not isinstance(exploitability, (bool, np.bool_)):
            raise ValueError(f"exploitability must be True or False, got {exploitability!r}")
        self.exploitability = bool(exploitability)
        self.n_agents = None if n_agents is None else positive_int("n_agents", n_agents)
        self.episodes = positive_int("episodes", episodes)
        self.seed = nonnegative_int("seed", seed)
        self._equilibrium = None
        self._equilibrium_cost = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the experiment and the solved equilibrium (BenchMARL pickles its callbacks)."""
        return {**self.__dict__, "experiment": None, "_equilibrium": None, "_equilibrium_cost": None}

    def _task_config(self) -> Any:
        from minlqg_env.integrations.benchmarl.task import MinLQGClass, TaskConfig

        task = self.experiment.task
        if not isinstance(task, MinLQGClass):
            raise TypeError(f"EvaluationMetrics needs a Min-LQG task, got {task!r}")
        return TaskConfig(**task.config)

    def on_evaluation_end(self, rollouts: list[TensorDictBase]) -> None:
        """Log :func:`evaluation_metrics` (and the exploitability) at BenchMARL's evaluation step."""
        cfg = self._task_config()
        params = cfg.game_params
        to_log = evaluation_metrics(rollouts, params)
        if self.exploitability:
            to_log.update(self._exploitability(params, cfg.n_agents, cfg.n_steps))
        if to_log:
            self.experiment.logger.log(to_log, step=self.experiment.n_iters_performed)

    def _exploitability(self, params: MinLQGParams, n_agents: int, n_steps: int) -> dict[str, float]:
        from minlqg_env import mfg
        from minlqg_env.evaluation import evaluate, expert_cost
        from minlqg_env.integrations.torchrl import TorchRLPolicy

        settings = {
            "n_agents": self.n_agents or n_agents,
            "n_steps": n_steps,
            "episodes": self.episodes,
            "seed": self.seed,
        }
        if self._equilibrium is None:
            self._equilibrium = mfg.solve_equilibrium(params)
            self._equilibrium_cost = expert_cost(params, equilibrium=self._equilibrium, **settings)
        policy = TorchRLPolicy.from_benchmarl(self.experiment)
        report = evaluate(
            policy, params, equilibrium=self._equilibrium, equilibrium_cost=self._equilibrium_cost, **settings
        )
        return {
            f"eval/{GROUP}/exploitability": report.exploitability,
            f"eval/{GROUP}/exploitability_pct": report.exploitability_pct,
            f"eval/{GROUP}/cdm_error": report.cdm_error,
        }


class ExploitabilityCurve(Callback):
    """A BenchMARL callback: the learning curve of ``train.py``'s runs, every ``eval_freq`` agent-steps.

    The same points as :class:`minlqg_env.integrations.sb3.ExploitabilityCallback`: after the first
    policy update (the end of a BenchMARL iteration's training, ``on_train_end``) at or past each
    multiple of ``eval_freq`` agent-steps, and after the last one (never twice for the same
    parameters), each scored by :func:`minlqg_env.evaluation.evaluate` on the same ``n_agents``,
    ``episodes`` and ``seed`` against J*, the MFG expert's cost on those seeds (scored once, at
    the first point). The agent-steps of a point are ``experiment.total_frames x`` the task's
    ``n_agents`` (a frame is one step of one population, :func:`~.experiment.frames`). It needs
    no BenchMARL evaluation (``ExperimentConfig.evaluation`` may be off).

    Parameters
    ----------
    params : MinLQGParams
        The game the experiment trains on.
    eval_freq : int
        Agent-steps between points.
    n_agents, episodes, seed, n_steps : int
        The population, episodes, seed and episode length of every evaluation.
    action_bound : float, optional
        The evaluation environment's action bound (default :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`).

    Attributes
    ----------
    history : list of dict
        One row per point with the keys :data:`minlqg_env.evaluation.CURVE_KEYS` and the training's
        clocks, ``cpu_seconds`` and ``wall_seconds`` (:data:`minlqg_env.progress.CLOCK_KEYS`).
    clock : WorkClock
        The training's CPU and wall seconds, from BenchMARL's setup of the callback (``on_setup``),
        the curve's own evaluations (and the equilibrium's solve) left out.
    """

    def __init__(
        self,
        params: MinLQGParams,
        eval_freq: int,
        n_agents: int = 1000,
        episodes: int = 2,
        seed: int = 0,
        *,
        n_steps: int = 100,
        action_bound: float | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
        self.params = params
        self.eval_freq = positive_int("eval_freq", eval_freq)
        self.settings = {
            "n_agents": positive_int("n_agents", n_agents),
            "episodes": positive_int("episodes", episodes),
            "seed": nonnegative_int("seed", seed),
            "n_steps": positive_int("n_steps", n_steps),
        }
        self.action_bound = None if action_bound is None else real_number("action_bound", action_bound, positive=True)
        self.history: list[dict[str, float]] = []
        self._next = self.eval_freq
        self._equilibrium = None
        self._expert_cost: float | None = None
        self.clock = WorkClock()

    def on_setup(self) -> None:
        """Start the training's clocks."""
        self.clock.start()

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the experiment and the solved equilibrium (BenchMARL pickles its callbacks)."""
        return {**self.__dict__, "experiment": None, "_equilibrium": None}

    def agent_steps(self) -> int:
        """The agent-steps the experiment has collected: its frames times the task's ``n_agents``."""
        from minlqg_env.integrations.benchmarl.task import TaskConfig

        return int(self.experiment.total_frames) * TaskConfig(**self.experiment.task.config).n_agents

    def on_train_end(self, training_td: TensorDictBase, group: str) -> None:
        """Record a point when the iteration's update reached the next multiple of ``eval_freq``, or was the last."""
        experiment = self.experiment
        last = experiment.n_iters_performed + 1 >= experiment.config.get_max_n_iters(experiment.on_policy)
        steps = self.agent_steps()
        if steps >= self._next or last:
            self._next = (steps // self.eval_freq + 1) * self.eval_freq
            self.record()

    def record(self) -> dict[str, float]:
        """Score the experiment's current policy now; append its row (:func:`minlqg_env.evaluation.curve_row`,
        with the training's clocks); return it."""
        clock = self.clock.row()
        with self.clock.paused():  # the evaluation is not the training's
            return self._record(clock)

    def _record(self, clock: dict[str, float]) -> dict[str, float]:
        import time

        from minlqg_env import mfg
        from minlqg_env.evaluation import curve_row, evaluate, expert_cost
        from minlqg_env.integrations.torchrl import TorchRLPolicy

        if self._equilibrium is None:
            self._equilibrium = mfg.solve_equilibrium(self.params)
        if self._expert_cost is None:
            self._expert_cost = expert_cost(
                self.params, equilibrium=self._equilibrium, action_bound=self.action_bound, **self.settings
            )
        t0 = time.perf_counter()
        policy = TorchRLPolicy.from_benchmarl(self.experiment, name="training")
        report = evaluate(
            policy,
            self.params,
            equilibrium=self._equilibrium,
            action_bound=self.action_bound,
            name="training",
            **self.settings,
        )
        row = {**curve_row(self.agent_steps(), report, self._expert_cost, time.perf_counter() - t0), **clock}
        self.history.append(row)
        return row
