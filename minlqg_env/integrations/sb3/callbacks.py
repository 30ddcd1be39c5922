"""Learning curves with the exact exploitability: a stable-baselines3 callback.

:class:`ExploitabilityCallback` scores the policy being trained every ``eval_freq`` agent-steps
with :func:`minlqg_env.evaluation.evaluate` against the exact mean-field equilibrium, only right
after a policy update (at the start of a rollout, and at the end of training): the parameters
change only there, so a curve never holds two points of the same parameters, and it has at most
one point per update whatever ``eval_freq`` is (an ``eval_freq`` below one rollout acts as one
rollout). Each
evaluation gives the exploitability ``J_i(pi) - inf_u J_i(u, xbar^pi)`` (the policy's cost minus
the exact best response to the mean path it produces) and the cost gap ``J(pi) - J*``, each also in
% of J* = ``J(pi_MFG)`` (the MFG expert is scored once, at training start, on the same seeds),
the CDM error ``max |P_pi - Lambda|`` against the equilibrium choice distribution `(FP-eq)` and
the mean-path error ``max_t |xbar^pi(t) - xbar^Lambda(t)|``. They go to SB3's logger under
``eval/`` (so TensorBoard shows them) and to :attr:`ExploitabilityCallback.history`.

Each history row also says what the training had cost when its policy was reached
(:data:`~minlqg_env.progress.CLOCK_KEYS`): ``cpu_seconds`` (``time.process_time()`` of the training
process, every thread summed) and ``wall_seconds``, counted from the start of training (after the
equilibrium solve and the expert's scoring), the curve's own evaluations left out
(:attr:`ExploitabilityCallback.clock`, a :class:`~minlqg_env.progress.WorkClock`; a resumed run
gives it the counts so far as offsets).

The policy is seen through :class:`~minlqg_env.integrations.sb3.SB3Policy`
(:meth:`~minlqg_env.integrations.sb3.SB3Policy.from_model`):
the same observation scaling and action mapping as a saved run, so a curve's last point and a
later ``evaluate`` of the saved model agree. Needs stable-baselines3 (the ``train`` extra).
"""

from __future__ import annotations

import time
from typing import Any

from minlqg_env import mfg, validation
from minlqg_env.evaluation import CURVE_KEYS, curve_row, evaluate
from minlqg_env.integrations.sb3.framework import BaseCallback, VecEnvWrapper, VecNormalize
from minlqg_env.integrations.sb3.policy import SB3Policy
from minlqg_env.params import MinLQGParams
from minlqg_env.policies import MFGExpert
from minlqg_env.progress import CLOCK_KEYS, WorkClock

__all__ = ["CLOCK_KEYS", "CURVE_KEYS", "ExploitabilityCallback"]


def _training_config(env: Any) -> tuple[dict[str, Any], Any]:
    """``(config, obs_normalizer)`` of a :func:`minlqg_env.integrations.sb3.vec_env` training env (maybe wrapped)."""
    normalizer, base = None, env
    while isinstance(base, VecEnvWrapper):
        if isinstance(base, VecNormalize):
            normalizer = base
        base = base.venv
    if not hasattr(base, "obs_scaling") or not hasattr(base, "action_bound"):
        raise ValueError("ExploitabilityCallback needs a minlqg_env.sb3.vec_env training environment (or pass config=)")
    return {"obs_scaling": base.obs_scaling.to_dict(), "action_bound": base.action_bound}, normalizer


class ExploitabilityCallback(BaseCallback):
    """Score the policy being trained every ``eval_freq`` agent-steps against the exact equilibrium.

    Parameters
    ----------
    params : MinLQGParams
        The game the policy is trained on.
    eval_freq : int
        Agent-steps between evaluations (``model.num_timesteps``): the policy is scored after the
        first update at or past each multiple of ``eval_freq``, and once more at the end of training
        if it was updated since the last point (never twice for the same parameters).
    n_agents, episodes, seed : int
        Population size, episodes and seed of each evaluation (the same at every evaluation, so
        the points of a curve are paired; the expert is scored once on the same seeds).
    n_steps : int
        Steps per evaluation episode (the training's, for the same dt).
    config : dict, optional
        ``action_bound`` and ``obs_scaling`` of the policy (see
        :meth:`~minlqg_env.integrations.sb3.SB3Policy.from_model`); default: read from the training environment.
    verbose : int
        1 prints one line per evaluation.

    Attributes
    ----------
    history : list of dict
        One row per evaluation with the keys :data:`CURVE_KEYS` and :data:`~minlqg_env.progress.CLOCK_KEYS`.
    expert : EvaluationReport
        The MFG expert's report (set at training start).
    clock : WorkClock
        The training's CPU and wall seconds, started at training start, paused during the evaluations; its
        ``offset`` the counts of the training before (a resumed run's; ``(0, 0)`` by default).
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
        config: dict[str, Any] | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose=verbose)
        if not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
        self.params = params
        self.eval_freq = validation.positive_int("eval_freq", eval_freq)
        self.n_agents = validation.positive_int("n_agents", n_agents)
        self.episodes = validation.positive_int("episodes", episodes)
        self.n_steps = validation.positive_int("n_steps", n_steps)
        self.seed = validation.seed(seed)
        self.config = dict(config) if config is not None else None
        self.history: list[dict[str, float]] = []
        self.expert: Any = None
        self.equilibrium: Any = None
        self.policy: Any = None
        self._next = self.eval_freq
        self._scored_updates: int | None = None  # the update count of the last point's parameters
        self.clock = WorkClock()

    def _evaluate(self, policy: Any, name: str) -> Any:
        return evaluate(
            policy,
            params=self.params,
            n_agents=self.n_agents,
            n_steps=self.n_steps,
            episodes=self.episodes,
            seed=self.seed,
            equilibrium=self.equilibrium,
            action_bound=getattr(policy, "action_bound", None),
            name=name,
        )

    def _on_training_start(self) -> None:
        config, normalizer = _training_config(self.training_env)
        if self.config is not None:
            config = self.config
        self.policy = SB3Policy.from_model(self.model, config, obs_normalizer=normalizer, name="training")
        if self.equilibrium is None:
            self.equilibrium = mfg.solve_equilibrium(self.params)
        if self.expert is None:
            expert = MFGExpert(self.params, equilibrium=self.equilibrium)
            self.expert = self._evaluate(expert, "mfg-expert")
        self.num_timesteps = self.model.num_timesteps
        self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
        self.clock.start()
        if self.history and self.history[-1]["timesteps"] == self.num_timesteps:
            self._scored_updates = self._updates()  # a resumed run whose last point is this policy's

    def _updates(self) -> int:
        """How many updates the parameters have had (SB3's update counter; else the agent-steps,
        which change at least as often)."""
        return int(getattr(self.model, "_n_updates", self.model.num_timesteps))

    def _on_rollout_start(self) -> None:
        self.num_timesteps = self.model.num_timesteps
        if self.num_timesteps >= self._next and self._updates() != self._scored_updates:
            self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
            self.record()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.num_timesteps = self.model.num_timesteps
        if not self.history or self._updates() != self._scored_updates:
            self.record()

    def row(self, report: Any, seconds: float = 0.0) -> dict[str, float]:
        """The history row of an evaluation report (relative to J* = the cost of :attr:`expert`)."""
        return curve_row(self.num_timesteps, report, self.expert.cost_mean, seconds)

    def record(self) -> dict[str, float]:
        """Evaluate the current policy now; log and append its row (with the training's clocks); return it."""
        clock = self.clock.row()
        with self.clock.paused():  # the evaluation and its logging are not the training's
            return self._record(clock)

    def _record(self, clock: dict[str, float]) -> dict[str, float]:
        t0 = time.perf_counter()
        report = self._evaluate(self.policy, "training")
        row = {**self.row(report, time.perf_counter() - t0), **clock}
        self.history.append(row)
        self._scored_updates = self._updates()
        for key in ("exploitability", "exploitability_pct", "cost_gap_pct", "cdm_error", "mean_path_error"):
            self.logger.record(f"eval/{key}", row[key])
        self.logger.record("eval/seconds", row["seconds"])
        self.logger.dump(self.num_timesteps)
        if self.verbose:
            print(
                f"eval at {row['timesteps']:,} agent-steps: exploitability {row['exploitability_pct']:.2f}% of J* "
                f"(the expert's cost), cost gap {row['cost_gap_pct']:+.2f}% of J*, CDM error {row['cdm_error']:.3f}",
                flush=True,
            )
        return row

    @property
    def eval_seconds(self) -> float:
        """Total wall time of the evaluations (the expert's not included)."""
        return float(sum(r["seconds"] for r in self.history))
