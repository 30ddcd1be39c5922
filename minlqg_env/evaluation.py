"""Scoring any population policy against the exact mean-field equilibrium.

What the numbers mean and why they are computed this way is written down in docs/model.md,
section "Scoring a population policy: exploitability". :func:`evaluate` reports, reproducibly
from one seed:

* the realised cost per agent ``J_i`` (`(agents_cost)`, the environment's quadrature) with a 95%
  confidence interval over **episodes** (the agents of one episode are correlated through the
  empirical mean, so the episode means are the independent samples: Student t with E - 1 degrees
  of freedom), per type and split into state, control and terminal parts;
* the empirical choice distribution (k x l) and its distance to the equilibrium CDM;
* the empirical mean path on the time grid and its distance to ``xbar^Lambda``;
* the **exploitability**: the policy's cost minus the cost of the exact best response (the
  solution of `(sol_hjb)`, :func:`minlqg_env.mfg.best_response`) to the mean path ``xbar^pi`` the
  policy induces (the episode-averaged empirical mean on the grid, linearly interpolated), scored

  - *simulated* (the headline number), by shadow ghosts that share every random number with the
    agents they shadow (:func:`shadow_best_response_costs`);
  - *analytic*: ``E[V(0, x_0; xbar^pi)]`` over the initial law (:func:`expected_value`), the
    continuous-time cross-check. The analytic exploitability is the mean of ``J_i - V(0, x_i(0))``
    (``V`` at each agent's own initial state is an exact control variate: same expectation, far
    less variance), and so is the time-discretisation gap ``best_response_gap`` = mean of
    ``J^ghost_i - V(0, x_i(0))``, which shrinks with ``dt``.

  Both are >= 0 up to sampling and time-discretisation error, and ~ 0 at the equilibrium.

:func:`evaluate` runs in three parts: the rollout of the policy in the batched environment (no
dict API in the hot loop), recording initial states, realised means, noise increments, cost parts
and choices (:func:`_rollout`); the shadow ghosts (:func:`shadow_best_response_costs`); and the
report, statistics and confidence intervals (:func:`_report`). Every argument is checked before
any simulation.

:func:`finite_n_study` repeats this for one population policy as N grows (Theorem
`epsilon-Nash`), and :func:`comparison_table` prints several reports side by side.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.stats import t as student_t

from minlqg_env import validation
from minlqg_env.dynamics import PopulationDynamics
from minlqg_env.env import MinLQGEnv
from minlqg_env.io import to_jsonable
from minlqg_env.params import MinLQGParams

if TYPE_CHECKING:  # the solver is imported lazily: only the evaluation depends on both sides
    from minlqg_env.mfg import BestResponse, Equilibrium

__all__ = [
    "CURVE_KEYS",
    "METRIC_KEYS",
    "EvaluationReport",
    "evaluate",
    "expert_cost",
    "relative_to",
    "FiniteNStudy",
    "finite_n_study",
    "comparison_table",
    "curve_row",
    "expected_value",
    "shadow_best_response_costs",
]

METRIC_KEYS = (
    "cost",
    "cost_ci95",
    "equilibrium_cost",
    "cost_gap",
    "cost_gap_pct",
    "exploitability",
    "exploitability_ci95",
    "exploitability_pct",
)
"""The names of the headline numbers on every surface (docs/model.md, "One metric definition").

``equilibrium_cost`` is J*, the MFG expert's (the exact equilibrium policy's) cost on the same
evaluation seeds; ``cost_gap = cost - J*`` and ``exploitability`` are in cost units, and
``cost_gap_pct = 100 (cost - J*) / J*``, ``exploitability_pct = 100 exploitability / J*`` in % of J*.
"""

CURVE_KEYS = ("timesteps", *METRIC_KEYS, "cdm_error", "mean_path_error", "seconds")
"""The keys of a learning-curve point (:func:`curve_row`; every learner's ``curves.csv``): the agent-steps trained so
far, :data:`METRIC_KEYS` (``exploitability_pct`` and ``cost_gap_pct`` in % of ``equilibrium_cost`` J*, the expert's
cost on the curve's seeds; ``exploitability`` and ``cost_gap`` in cost units), the CDM and mean-path errors and
``seconds``, the evaluation's wall time. Before release 0.2 ``cost_gap`` was the fraction ``cost / J* - 1`` and there
was no ``cost_gap_pct``."""

_ANALYTIC_SAMPLES = 20_000
_GAUSS_HERMITE_NODES = 80
_Z95 = 1.96
"""The normal 97.5% quantile: the CI of a single episode, from the agent-level standard error."""


def _ci95(samples: np.ndarray, fallback_se: float) -> float:
    """Half-width of the 95% confidence interval of the mean of independent ``samples``.

    Student's t with ``len(samples) - 1`` degrees of freedom. With a single episode,
    ``1.96 * fallback_se``: the agent-level standard error, an approximation that ignores the
    correlation of the agents of one episode.
    """
    samples = np.asarray(samples, dtype=float)
    if samples.size >= 2:
        return float(student_t.ppf(0.975, samples.size - 1) * samples.std(ddof=1) / math.sqrt(samples.size))
    return float(_Z95 * fallback_se)


@dataclass(frozen=True)
class EvaluationReport:
    """What :func:`evaluate` measured. Costs are per agent; ``*_ci95`` are half-widths."""

    policy: str
    n_agents: int
    n_steps: int
    episodes: int
    seed: int
    cost_mean: float
    cost_ci95: float
    cost_by_type: np.ndarray
    cost_parts: dict[str, float]
    cdm: np.ndarray
    equilibrium_cdm: np.ndarray
    cdm_error: float
    times: np.ndarray
    mean_path: np.ndarray
    equilibrium_mean_path: np.ndarray
    mean_path_error: float
    exploitability: float
    exploitability_ci95: float
    exploitability_analytic: float
    exploitability_analytic_ci95: float
    best_response_cost: float
    best_response_cost_analytic: float
    best_response_gap: float
    """Simulated minus continuous-time best-response cost (the time-discretisation error)."""
    best_response_gap_ci95: float
    episode_costs: np.ndarray
    """Mean cost of each episode, (E,); the same seed gives the same initial states and noise to
    every policy, so two reports' episode costs are paired."""
    terminal_states: np.ndarray = field(repr=False)
    """States of the agents of the last episode at T, (N, n) (for plots)."""
    timings: dict[str, float] = field(default_factory=dict)
    equilibrium_cost: float = float("nan")
    """J*: the MFG expert's cost on the same evaluation seeds (NaN if not scored; :func:`relative_to`)."""

    @property
    def cost_gap(self) -> float:
        """``cost - J*``, in cost units."""
        return self.cost_mean - self.equilibrium_cost

    @property
    def cost_gap_pct(self) -> float:
        """``100 (cost - J*) / J*``: the cost gap in % of the equilibrium cost."""
        return 100.0 * self.cost_gap / self.equilibrium_cost

    @property
    def exploitability_pct(self) -> float:
        """``100 exploitability / J*``: the exploitability in % of the equilibrium cost."""
        return 100.0 * self.exploitability / self.equilibrium_cost

    def metrics(self) -> dict[str, float]:
        """The headline numbers under their names, :data:`METRIC_KEYS` (the same on every surface)."""
        values = {"cost": self.cost_mean, "cost_ci95": self.cost_ci95}
        return {key: float(values[key] if key in values else getattr(self, key)) for key in METRIC_KEYS}

    def with_equilibrium_cost(self, equilibrium_cost: float) -> EvaluationReport:
        """This report with J* = ``equilibrium_cost`` (the expert's cost on the same seeds)."""
        return dataclasses.replace(self, equilibrium_cost=float(equilibrium_cost))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (arrays as lists, non-finite numbers as None), with the :meth:`metrics`."""
        out = {f.name: getattr(self, f.name) for f in self.__dataclass_fields__.values() if f.name != "terminal_states"}
        out.update(self.metrics())
        return to_jsonable(out)

    def _exploitability_note(self) -> str:
        if not math.isfinite(self.equilibrium_cost):
            return "% of J*: the expert not scored on these seeds"
        return f"{self.exploitability_pct:.2f}% of J* = {self.equilibrium_cost:.2f}, the expert's cost"

    def __str__(self) -> str:
        k = self.cdm.shape[0]
        lines = [
            f"policy {self.policy!r}: N = {self.n_agents}, {self.n_steps} steps, {self.episodes} episodes, "
            f"seed {self.seed}",
            f"  cost per agent            {self.cost_mean:12.2f} +- {self.cost_ci95:.2f} (95% CI over episodes)"
            + (
                f"; cost gap {self.cost_gap:+.2f} ({self.cost_gap_pct:+.2f}% of J*)"
                if math.isfinite(self.equilibrium_cost)
                else ""
            ),
            "  cost parts                " + ", ".join(f"{k_}: {v:.2f}" for k_, v in self.cost_parts.items()),
        ]
        if k > 1:
            lines.append("  cost by type              " + ", ".join(f"{c:.2f}" for c in self.cost_by_type))
        lines += [
            f"  best response cost        {self.best_response_cost:12.2f} (simulated)   "
            f"{self.best_response_cost_analytic:.2f} (analytic, E V(0, x0); discretisation gap "
            f"{self.best_response_gap:.2f} +- {self.best_response_gap_ci95:.2f})",
            f"  exploitability            {self.exploitability:12.2f} +- {self.exploitability_ci95:.2f} "
            f"({self._exploitability_note()}; analytic {self.exploitability_analytic:.2f} "
            f"+- {self.exploitability_analytic_ci95:.2f})",
            f"  choice distribution       {np.array2string(self.cdm, precision=3)}  vs equilibrium "
            f"{np.array2string(self.equilibrium_cdm, precision=3)} (max error {self.cdm_error:.3f})",
            f"  mean path error           {self.mean_path_error:12.4f} (max over the grid of |xbar - xbar^Lambda|)",
        ]
        if self.timings:
            lines.append("  time [s]                  " + ", ".join(f"{k_}: {v:.2f}" for k_, v in self.timings.items()))
        return "\n".join(lines)


# ------------------------------------------------------------------------------ argument checks
def _policy_name(policy: Any, name: str | None) -> str:
    return name or getattr(policy, "name", None) or type(policy).__name__


def _positive_ints(**values: Any) -> list[int]:
    """Each keyword's value checked to be a positive integer (the first bad one named), in order."""
    return [validation.positive_int(name, value) for name, value in values.items()]


def _checked_params(params: Any) -> MinLQGParams:
    params = MinLQGParams.paper() if params is None else params
    if not isinstance(params, MinLQGParams):
        raise TypeError(f"params must be a MinLQGParams (or None for the paper's game), got {type(params).__name__}")
    return params


def _check_policy(policy: Any) -> None:
    if not callable(getattr(policy, "predict", None)):
        raise TypeError(
            f"policy must have a predict(observation, state, episode_start, deterministic) method, got {policy!r}"
        )


def _differing_fields(a: MinLQGParams, b: MinLQGParams) -> list[str]:
    da, db = a.to_dict(), b.to_dict()
    return [key for key in da if da[key] != db.get(key)]


def _checked_equilibrium(equilibrium: Any, params: MinLQGParams) -> Equilibrium | None:
    """``equilibrium`` if it is None or an :class:`~minlqg_env.mfg.Equilibrium` of ``params``."""
    from minlqg_env.mfg import Equilibrium

    if equilibrium is None:
        return None
    if not isinstance(equilibrium, Equilibrium):
        raise TypeError(
            f"equilibrium must be a minlqg_env.mfg.Equilibrium of the game params, or None, "
            f"got {type(equilibrium).__name__}"
        )
    if equilibrium.params != params:
        raise ValueError(
            "equilibrium is the equilibrium of another game: its params differ from the params scored here "
            f"in {', '.join(_differing_fields(equilibrium.params, params)) or 'their values'}; pass "
            "mfg.solve_equilibrium(params) or None"
        )
    return equilibrium


def _resolved_equilibrium(policy: Any, params: MinLQGParams, equilibrium: Equilibrium | None) -> Equilibrium:
    """The checked ``equilibrium``, else the policy's own one if it is of ``params``, else solved."""
    from minlqg_env.mfg import Equilibrium, solve_equilibrium

    if equilibrium is not None:
        return equilibrium
    own = getattr(policy, "equilibrium", None)
    if isinstance(own, Equilibrium) and own.params == params:
        return own
    return solve_equilibrium(params)


def expected_value(br_list: Sequence[BestResponse], params: MinLQGParams, seed: int = 0) -> np.ndarray:
    """``E[V_s(0, x_0)]`` over the initial law for each type's best response, (k,).

    ``V_s`` is the value function `(sol_hjb)` of ``br_list[s]``. Gauss-Hermite quadrature
    (80 nodes) for n = 1; seeded Monte Carlo (20 000 draws) otherwise.
    """
    params = _checked_params(params)
    seed = validation.seed(seed)
    if params.n == 1:
        z, w = np.polynomial.hermite_e.hermegauss(_GAUSS_HERMITE_NODES)
        x0 = (params.initial_mean[0] + math.sqrt(params.initial_cov[0, 0]) * z)[:, None]
        w = w / w.sum()
        return np.array([float(w @ br.value(0.0, x0)) for br in br_list])
    dyn = PopulationDynamics(params, 1, 1.0)
    x0 = dyn.sample_initial(np.random.default_rng(seed), _ANALYTIC_SAMPLES)
    return np.array([float(br.value(0.0, x0).mean()) for br in br_list])


def _progress(total: int, enabled: bool, desc: str):
    """A tqdm bar on a terminal, plain lines in a log (:func:`minlqg_env.progress.progress_bar`), or None."""
    from minlqg_env.progress import progress_bar

    return progress_bar(total, desc, unit="step", leave=False) if enabled else None


# ------------------------------------------------------------------------------- 1. the rollout
@dataclass(frozen=True)
class _Rollout:
    """What the rollout of a policy records, for the ghosts and the report."""

    initial: np.ndarray
    """Initial states, (E, N, n)."""
    realised: np.ndarray
    """The realised empirical mean on the grid, (E, n_steps + 1, n)."""
    increments: np.ndarray
    """The realised noise of every agent and step, ``x_{k+1} - (A_d x_k + B_d u_k)``, (E, n_steps, N, n)."""
    parts: dict[str, np.ndarray]
    """``state_cost``, ``control_cost``, ``terminal_cost`` and ``cost`` of every agent, each (E, N)."""
    choices: np.ndarray
    """The destination cell of every agent at T, (E, N)."""
    terminal_states: np.ndarray
    """The states of the last episode at T, (N, n)."""
    timings: dict[str, float]


def _predicted_actions(policy: Any, label: str, obs: np.ndarray, state: Any, start: np.ndarray) -> tuple[Any, Any]:
    """``policy.predict``, checked to return the pair ``(actions, state)`` of SB3's convention."""
    out = policy.predict(obs, state=state, episode_start=start, deterministic=True)
    if not (isinstance(out, tuple) and len(out) == 2):
        got = f"a tuple of length {len(out)}" if isinstance(out, tuple) else type(out).__name__
        if isinstance(out, np.ndarray):
            got += f" of shape {out.shape}"
        raise ValueError(f"policy {label!r}: predict must return (actions, state), got {got}")
    return out


def _rollout(policy: Any, env: MinLQGEnv, env_seeds: Sequence[int], label: str, bar: Any) -> _Rollout:
    """Run ``policy`` for one episode per seed in ``env`` and record what the ghosts and report need.

    The noise increment of each step is recovered exactly from the control the environment
    actually applied, the policy's action clipped to the action box.
    """
    n_agents, n_steps, dyn = env.n_agents, env.n_steps, env.dynamics
    m, n, episodes = env.params.m, env.params.n, len(env_seeds)
    realised = np.empty((episodes, n_steps + 1, n))
    initial = np.empty((episodes, n_agents, n))
    increments = np.empty((episodes, n_steps, n_agents, n))
    parts = {key: np.empty((episodes, n_agents)) for key in ("state_cost", "control_cost", "terminal_cost", "cost")}
    choices = np.empty((episodes, n_agents), dtype=np.int64)
    zero_noise = np.zeros((n_agents, n))
    start, not_start = np.ones(n_agents, dtype=bool), np.zeros(n_agents, dtype=bool)
    weights = np.full(n_agents, 1.0 / n_agents)
    who = f"policy {label!r} returned actions"
    t_policy = t_env = 0.0
    info: dict = {}
    for e, env_seed in enumerate(env_seeds):
        obs = env.reset_arrays(seed=int(env_seed))
        initial[e] = env.x
        state = None
        if hasattr(policy, "reset_seed"):
            policy.reset_seed()
        for step in range(n_steps):
            realised[e, step] = weights @ env.x
            c0 = time.perf_counter()
            actions, state = _predicted_actions(policy, label, obs, state, start if step == 0 else not_start)
            c1 = time.perf_counter()
            u = validation.action_array(actions, n_agents, m, who=who)
            x_before = env.x
            obs, _, _, info = env.step_arrays(u)
            t_env += time.perf_counter() - c1
            t_policy += c1 - c0
            applied = np.clip(u, -env.action_bound, env.action_bound)
            np.subtract(env.x, dyn.step(x_before, applied, zero_noise), out=increments[e, step])
            if bar is not None:
                bar.update()
        realised[e, n_steps] = weights @ env.x
        for key in parts:
            parts[key][e] = info[key]
        choices[e] = info["destination"]
    return _Rollout(
        initial=initial,
        realised=realised,
        increments=increments,
        parts=parts,
        choices=choices,
        terminal_states=env.x.copy(),
        timings={"policy": t_policy, "environment": t_env},
    )


# -------------------------------------------------------------------------------- 2. the ghosts
def shadow_best_response_costs(
    dynamics: PopulationDynamics,
    responses: Sequence[BestResponse],
    initial: np.ndarray,
    realised: np.ndarray,
    increments: np.ndarray,
    action_bound: float,
) -> np.ndarray:
    """The realised cost of a best-responding "ghost" that shadows each agent of each episode.

    Ghost ``i`` of episode ``e`` starts at the agent's initial state ``initial[e, i]`` and plays
    the best response ``u*_s(t_k, x)`` `(optimal-crt-exp)` of the agent's type ``s`` (to the mean
    path the responses were built for), clipped to ``[-action_bound, action_bound]``, in the same
    discrete game as the agents: the exact zero-order-hold step of ``dynamics``,

    .. math::

        x^g_{k+1} = A_d x^g_k + B_d u^g_k + \\xi_{e,k,i},

    with the agent's own realised noise increment ``xi`` (``increments[e, k, i]``), and the cost
    `(agents_cost)` with the environment's quadrature, ``dt sum_k (||x^g_k - xbar_{e,k}||^2_Q +
    ||u^g_k||^2_R) + min_j ||x^g_K - p_j||^2_M``, against its episode's realised empirical mean
    ``xbar_{e,k}`` = ``realised[e, k]``, which the ghost does not move.

    Why it is unbiased, and why common random numbers: the increments are the exact noise
    ``L z`` of the environment's step, i.i.d. ``N(0, noise_cov)`` and independent of the past, so
    the ghost's path has the law of an agent playing the best response in that episode, and its
    mean cost is an unbiased estimate of the best response's cost in the discrete game. The ghost
    and its agent share the initial state, every noise increment and the realised ``xbar``, so the
    difference of their costs (the exploitability) is far less variable than the difference of two
    independent samples: at the equilibrium its CI is ~ 0.01 of cost ~ 2000, where independent
    ghosts give ~ 40.

    Parameters
    ----------
    dynamics : PopulationDynamics
        The population's dynamics (its ``type_slices`` say which agents are of which type).
    responses : sequence of BestResponse
        One best response per type, ``responses[s]`` for the agents of type ``s``.
    initial : (E, N, n) array
    realised : (E, n_steps + 1, n) array
    increments : (E, n_steps, N, n) array
    action_bound : float
        The environment's action bound.

    Returns
    -------
    (E, N) array
        The cost of every ghost.
    """
    episodes, n_steps, n_agents, n = np.shape(increments)
    if np.shape(initial) != (episodes, n_agents, n) or np.shape(realised) != (episodes, n_steps + 1, n):
        raise ValueError(
            f"initial must have shape (E, N, n) = {(episodes, n_agents, n)} and realised (E, n_steps + 1, n) = "
            f"{(episodes, n_steps + 1, n)} for increments of shape {np.shape(increments)}; got "
            f"{np.shape(initial)} and {np.shape(realised)}"
        )
    if dynamics.n_agents != n_agents or len(responses) != dynamics.params.k:
        raise ValueError(f"dynamics must be of N = {n_agents} agents and responses one per type ({dynamics.params.k})")
    times = np.linspace(0.0, dynamics.params.horizon, n_steps + 1)
    zero_noise = np.zeros((n_agents, n))
    ghost_cost = np.empty((episodes, n_agents))
    for e in range(episodes):
        xg = initial[e].copy()
        running = np.zeros(n_agents)
        for step in range(n_steps):
            u = np.empty((n_agents, dynamics.params.m))
            for s, sl in enumerate(dynamics.type_slices):
                u[sl] = responses[s].control(times[step], xg[sl])
            np.clip(u, -action_bound, action_bound, out=u)
            sp, cp = dynamics.running_cost_parts(xg, realised[e, step], u)
            running += sp + cp
            xg = dynamics.step(xg, u, zero_noise) + increments[e, step]
        ghost_cost[e] = dynamics.dt * running + dynamics.terminal_cost(xg)[0]
    return ghost_cost


def _initial_values(responses: Sequence[BestResponse], dyn: PopulationDynamics, initial: np.ndarray) -> np.ndarray:
    """``V_s(0, x_i(0); xbar^pi)`` of every agent of every episode, (E, N): the control variate."""
    episodes, _, n = initial.shape
    v0 = np.empty(initial.shape[:2])
    for s, sl in enumerate(dyn.type_slices):
        if sl.stop > sl.start:
            v0[:, sl] = responses[s].value(0.0, initial[:, sl].reshape(-1, n)).reshape(episodes, -1)
    return v0


# -------------------------------------------------------------------------------- 3. the report
def _choice_distribution(choices: np.ndarray, type_index: np.ndarray, k: int, l: int) -> np.ndarray:
    """The empirical CDM: the fraction of each type's agent-episodes ending in each cell, (k, l)."""
    cdm = np.zeros((k, l))
    for s in range(k):
        sel = type_index == s
        if np.any(sel):
            cdm[s] = np.bincount(choices[:, sel].ravel(), minlength=l) / choices[:, sel].size
    return cdm


def _report(
    label: str,
    seed: int,
    env: MinLQGEnv,
    run: _Rollout,
    ghost_cost: np.ndarray,
    v0: np.ndarray,
    analytic_by_type: np.ndarray,
    equilibrium: Equilibrium,
    timings: dict[str, float],
) -> EvaluationReport:
    """The statistics of one evaluation: means, 95% CIs over episodes, CDM and mean path."""
    params, (episodes, n_agents) = env.params, ghost_cost.shape
    cost, type_index = run.parts["cost"], env.type_index
    share = np.bincount(type_index, minlength=params.k) / n_agents  # the population's type mix
    present = share > 0
    pop_by_type = np.array(
        [[cost[e, type_index == s].mean() if present[s] else np.nan for s in range(params.k)] for e in range(episodes)]
    )  # (E, k)
    episode_cost = cost.mean(axis=1)
    episode_ghost = ghost_cost.mean(axis=1)  # the same agents, so the same type mix
    episode_gap = episode_cost - episode_ghost
    cdm = _choice_distribution(run.choices, type_index, params.k, params.l)
    times = np.linspace(0.0, params.horizon, env.n_steps + 1)
    path = run.realised.mean(axis=0)
    eq_path = equilibrium.mean_path(times)

    def se_last(values: np.ndarray) -> float:  # agent-level standard error of the last episode
        return float(values[-1].std(ddof=1)) / math.sqrt(n_agents) if n_agents > 1 else float("nan")

    cv_policy, cv_ghost = cost - v0, ghost_cost - v0
    return EvaluationReport(
        policy=label,
        n_agents=n_agents,
        n_steps=env.n_steps,
        episodes=episodes,
        seed=seed,
        cost_mean=float(episode_cost.mean()),
        cost_ci95=_ci95(episode_cost, se_last(cost)),
        cost_by_type=np.nanmean(pop_by_type, axis=0),
        cost_parts={
            key.removesuffix("_cost"): float(run.parts[key].mean())
            for key in ("state_cost", "control_cost", "terminal_cost")
        },
        cdm=cdm,
        equilibrium_cdm=np.asarray(equilibrium.cdm, dtype=float),
        cdm_error=float(np.abs(cdm - equilibrium.cdm)[present].max()),
        times=times,
        mean_path=path,
        equilibrium_mean_path=eq_path,
        mean_path_error=float(np.abs(path - eq_path).max()),
        exploitability=float(episode_gap.mean()),
        exploitability_ci95=_ci95(episode_gap, se_last(cost - ghost_cost)),
        exploitability_analytic=float(cv_policy.mean()),
        exploitability_analytic_ci95=_ci95(cv_policy.mean(axis=1), se_last(cv_policy)),
        best_response_cost=float(episode_ghost.mean()),
        best_response_cost_analytic=float(share[present] @ analytic_by_type[present]),
        best_response_gap=float(cv_ghost.mean()),
        best_response_gap_ci95=_ci95(cv_ghost.mean(axis=1), se_last(cv_ghost)),
        episode_costs=episode_cost,
        terminal_states=run.terminal_states,
        timings=timings,
    )


def evaluate(
    policy: Any,
    params: MinLQGParams | None = None,
    n_agents: int = 1000,
    n_steps: int = 100,
    episodes: int = 5,
    seed: int = 0,
    *,
    equilibrium: Any = None,
    action_bound: float | None = None,
    name: str | None = None,
    progress: bool = False,
    equilibrium_cost: float | None = None,
) -> EvaluationReport:
    """Score ``policy`` (anything with SB3's ``predict``) against the mean-field equilibrium.

    Parameters
    ----------
    policy : object with ``predict(obs (N, obs_dim), state, episode_start, deterministic) -> (actions, state)``
    params : the game (default: the paper's Section V game)
    n_agents, n_steps, episodes : population size, steps per episode (dt = T / n_steps), episodes
    seed : a non-negative integer; everything random derives from it (environment, Monte Carlo)
    equilibrium : the :class:`~minlqg_env.mfg.Equilibrium` of ``params`` to compare with; default
        the policy's own ``equilibrium`` attribute if it is one of ``params``, else
        :func:`~minlqg_env.mfg.solve_equilibrium`
    action_bound : the environment's action bound (default :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`)
    name : the policy's name in the report (default: its ``name`` attribute or class name)
    progress : show a progress bar (needs tqdm)
    equilibrium_cost : J*, the MFG expert's cost on the same settings and seed (:func:`expert_cost`),
        which the report's ``cost_gap_pct`` and ``exploitability_pct`` are relative to (default: not
        known, NaN; :func:`relative_to` sets it for reports scored side by side)

    Raises
    ------
    TypeError
        Before any simulation, if ``params`` is not a MinLQGParams, ``policy`` has no ``predict``,
        ``equilibrium`` is not an Equilibrium or ``name`` not a string.
    ValueError
        Before any simulation, for invalid sizes, seed or action bound, or an equilibrium of another
        game; during the rollout, if ``predict`` does not return ``(actions, state)`` or returns
        actions of the wrong shape or non-finite ones (the message names the policy).
    """
    from minlqg_env import mfg

    params = _checked_params(params)
    n_agents, n_steps, episodes = _positive_ints(n_agents=n_agents, n_steps=n_steps, episodes=episodes)
    seed = validation.seed(seed)
    _check_policy(policy)
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a string or None, got {type(name).__name__}")
    equilibrium = _checked_equilibrium(equilibrium, params)
    j_star = (
        float("nan")
        if equilibrium_cost is None
        else validation.real_number("equilibrium_cost", equilibrium_cost, positive=True)
    )
    env = MinLQGEnv(params=params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound)
    label = _policy_name(policy, name)
    equilibrium = _resolved_equilibrium(policy, params, equilibrium)

    seeds = np.random.SeedSequence(seed).generate_state(episodes + 1)
    bar = _progress(episodes * n_steps, progress, f"evaluate {label}")
    try:
        run = _rollout(policy, env, seeds[:episodes], label, bar)
    finally:
        if bar is not None:
            bar.close()

    c0 = time.perf_counter()
    path = run.realised.mean(axis=0)
    responses = [mfg.best_response(params, path, s) for s in range(params.k)]
    analytic_by_type = expected_value(responses, params, seed=int(seeds[-1]))
    v0 = _initial_values(responses, env.dynamics, run.initial)
    ghost_cost = shadow_best_response_costs(
        env.dynamics, responses, run.initial, run.realised, run.increments, env.action_bound
    )
    timings = {**run.timings, "best_response": time.perf_counter() - c0}
    report = _report(label, seed, env, run, ghost_cost, v0, analytic_by_type, equilibrium, timings)
    return report if equilibrium_cost is None else report.with_equilibrium_cost(j_star)


def expert_cost(
    params: MinLQGParams | None = None, *, equilibrium: Any = None, action_bound: float | None = None, **settings: int
) -> float:
    """J*: the MFG expert's mean cost per agent on :func:`evaluate`'s episodes of the same settings.

    ``settings`` are :func:`evaluate`'s ``n_agents``, ``n_steps``, ``episodes`` and ``seed`` (its
    defaults for those not given). The same number as ``evaluate(MFGExpert(params), params,
    **settings).cost_mean`` (the same environment seeds), from the rollout alone (no best response,
    no ghosts).
    """
    from minlqg_env.policies import MFGExpert

    unknown = sorted(set(settings) - {"n_agents", "n_steps", "episodes", "seed"})
    if unknown:
        raise TypeError(f"expert_cost got unexpected settings {unknown}: give n_agents, n_steps, episodes, seed")
    params = _checked_params(params)
    given = {"n_agents": 1000, "n_steps": 100, "episodes": 5, **settings}
    n_agents, n_steps, episodes = _positive_ints(**{k: given[k] for k in ("n_agents", "n_steps", "episodes")})
    seed = validation.seed(settings.get("seed", 0))
    equilibrium = _checked_equilibrium(equilibrium, params)
    env = MinLQGEnv(params=params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound)
    expert = MFGExpert(params, equilibrium=_resolved_equilibrium(None, params, equilibrium))
    seeds = np.random.SeedSequence(seed).generate_state(episodes + 1)
    run = _rollout(expert, env, seeds[:episodes], "mfg-expert", None)
    return float(run.parts["cost"].mean(axis=1).mean())


def relative_to(reports: dict[str, EvaluationReport], reference: str = "mfg-expert") -> dict[str, EvaluationReport]:
    """The reports with J* = ``reports[reference].cost_mean`` (the expert, scored on the same seeds)."""
    if reference not in reports:
        raise ValueError(f"reference {reference!r} is not among the reports {sorted(reports)}")
    j_star = reports[reference].cost_mean
    return {label: r.with_equilibrium_cost(j_star) for label, r in reports.items()}


def curve_row(timesteps: int, report: EvaluationReport, equilibrium_cost: float, seconds: float = 0.0) -> dict:
    """One learning-curve point (:data:`CURVE_KEYS`) of ``report``, with J* = ``equilibrium_cost`` (the expert's
    cost on the same seeds): ``exploitability_pct = 100 exploitability / J*``,
    ``cost_gap_pct = 100 (cost - J*) / J*``."""
    return {
        "timesteps": int(timesteps),
        **report.with_equilibrium_cost(equilibrium_cost).metrics(),
        "cdm_error": float(report.cdm_error),
        "mean_path_error": float(report.mean_path_error),
        "seconds": float(seconds),
    }


@dataclass(frozen=True)
class FiniteNStudy:
    """Cost and exploitability of one population policy as N grows, beside the mean-field value."""

    policy: str
    n_agents: np.ndarray
    episodes: np.ndarray
    cost_mean: np.ndarray
    cost_ci95: np.ndarray
    exploitability: np.ndarray
    exploitability_ci95: np.ndarray
    mean_field_cost: float
    """``E[V(0, x_0; xbar^Lambda)]``: the equilibrium cost of the continuum of agents."""

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable({f: getattr(self, f) for f in self.__dataclass_fields__})

    def __str__(self) -> str:
        rows = ["| N | episodes | cost per agent | exploitability | cost / mean-field cost |", "|---|---|---|---|---|"]
        for i, N in enumerate(self.n_agents):
            rows.append(
                f"| {N} | {self.episodes[i]} | {self.cost_mean[i]:.1f} ± {self.cost_ci95[i]:.1f} | "
                f"{self.exploitability[i]:.1f} ± {self.exploitability_ci95[i]:.1f} | "
                f"{self.cost_mean[i] / self.mean_field_cost:.4f} |"
            )
        rows.append(f"| ∞ (mean field) | | {self.mean_field_cost:.1f} | 0 | 1 |")
        return "\n".join(rows)


def _population_sizes(n_agents: Any) -> list[int]:
    if isinstance(n_agents, (str, bytes)) or not isinstance(n_agents, (Sequence, np.ndarray)):
        raise ValueError(f"n_agents must be a non-empty sequence of positive integers, got {n_agents!r}")
    if len(n_agents) == 0:
        raise ValueError("n_agents must be a non-empty sequence of positive integers, got an empty one")
    return [validation.positive_int("n_agents entries", N) for N in n_agents]


def finite_n_study(
    policy: Any,
    params: MinLQGParams | None = None,
    n_agents: Sequence[int] = (2, 5, 10, 50, 200, 1000),
    *,
    n_steps: int = 100,
    agents_per_size: int = 10_000,
    min_episodes: int = 5,
    seed: int = 0,
    equilibrium: Any = None,
    action_bound: float | None = None,
    progress: bool = False,
) -> FiniteNStudy:
    """The ε_N of Theorem `epsilon-Nash`: cost and exploitability of ``policy`` for each N.

    Each size runs ``max(min_episodes, agents_per_size // N)`` episodes, so every row averages about
    the same number of agent-episodes; row ``N`` is ``evaluate(policy, params, n_agents=N,
    n_steps=n_steps, episodes=..., seed=seed, equilibrium=..., action_bound=action_bound)``, so each
    size is scored at the same action bound (the environment's default when None). Exploitability is measured as in
    :func:`evaluate`: the deviating ghost agents are best responses to the induced mean path that
    do not move it (at finite N a real deviator moves the mean by 1/N of its own deviation).
    Every argument is checked (as in :func:`evaluate`) before the first simulation.
    """
    from minlqg_env import mfg

    params = _checked_params(params)
    sizes = _population_sizes(n_agents)
    n_steps, agents_per_size, min_episodes = _positive_ints(
        n_steps=n_steps, agents_per_size=agents_per_size, min_episodes=min_episodes
    )
    seed = validation.seed(seed)
    if action_bound is not None:
        action_bound = validation.real_number("action_bound", action_bound, positive=True)
    _check_policy(policy)
    equilibrium = _resolved_equilibrium(policy, params, _checked_equilibrium(equilibrium, params))
    rows = []
    score = functools.partial(
        evaluate, policy, params, n_steps=n_steps, seed=seed, equilibrium=equilibrium, action_bound=action_bound
    )
    for N in sizes:
        eps = max(min_episodes, agents_per_size // N)
        rep = score(n_agents=N, episodes=eps, progress=progress)
        rows.append((N, eps, rep.cost_mean, rep.cost_ci95, rep.exploitability, rep.exploitability_ci95))
    brs = [mfg.best_response(params, equilibrium.mean_path, s) for s in range(params.k)]
    mf = float(np.asarray(params.fractions) @ expected_value(brs, params, seed=seed))
    cols = list(zip(*rows, strict=True))
    return FiniteNStudy(
        policy=_policy_name(policy, None),
        n_agents=np.array(cols[0]),
        episodes=np.array(cols[1]),
        cost_mean=np.array(cols[2]),
        cost_ci95=np.array(cols[3]),
        exploitability=np.array(cols[4]),
        exploitability_ci95=np.array(cols[5]),
        mean_field_cost=mf,
    )


def comparison_table(reports: dict[str, EvaluationReport], reference: str = "mfg-expert") -> str:
    """One Markdown table of several reports: cost ± CI, cost gap % and exploitability %, both in % of
    J* = ``reports[reference].cost_mean`` (the expert's cost on the same seeds, :func:`relative_to`), CDM."""
    rows = [
        "| policy | cost ± 95% CI | cost gap % | exploitability ± CI | exploitability % | CDM (row per type) "
        "| equilibrium CDM |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, r in relative_to(reports, reference).items():
        cdm = "; ".join(" ".join(f"{v:.3f}" for v in row) for row in r.cdm)
        eq = "; ".join(" ".join(f"{v:.3f}" for v in row) for row in r.equilibrium_cdm)
        rows.append(
            f"| {label} | {r.cost_mean:.1f} ± {r.cost_ci95:.1f} | {r.cost_gap_pct:+.2f}% | "
            f"{r.exploitability:.1f} ± {r.exploitability_ci95:.1f} | {r.exploitability_pct:.2f}% "
            f"| {cdm} | {eq} |"
        )
    return "\n".join(rows)
