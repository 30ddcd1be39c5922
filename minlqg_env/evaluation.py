"""Scoring any population policy against the exact mean-field equilibrium (SPEC section 5).

:func:`evaluate` runs a policy in the batched environment (no dict API in the hot loop) and
reports, reproducibly from one seed:

* the realised cost per agent ``J_i`` (`(agents_cost)`, the environment's quadrature) with a 95%
  confidence interval over **episodes** (the agents of one episode are correlated through the
  empirical mean, so the episode means are the independent samples: Student t with E - 1 degrees
  of freedom), per type and split into state, control and terminal parts;
* the empirical choice distribution (k x l) and its distance to the equilibrium CDM;
* the empirical mean path on the time grid and its distance to ``xbar^Lambda``;
* the **exploitability**: the policy's cost minus the cost of the exact best response to the
  mean path ``xbar^pi`` the policy induces (``xbar^pi`` = the episode-averaged empirical mean on the
  grid, linearly interpolated). The best response (:func:`minlqg_env.mfg.best_response`) is scored
  two ways:

  - *simulated* (the headline number): one "ghost" agent shadows each agent: it starts from the
    agent's initial state, receives the agent's realised noise increments (recovered exactly as
    ``x_{k+1} - (A_d x_k + B_d u_k)``), and plays ``u*(t, x; xbar^pi)`` in the same discrete game --
    the same step, the same cost quadrature, the same action bound, and its episode's realised
    ``xbar`` in the running cost -- without moving that ``xbar``. Common random numbers: both costs
    are unbiased and their difference has a far smaller variance than two independent samples.
    (The increments of every episode are kept: ``8 episodes n_steps N n`` bytes.)
  - *analytic*: ``E[V(0, x_0; xbar^pi)]`` over the initial law (Gauss-Hermite for n = 1,
    seeded Monte Carlo otherwise), the continuous-time cross-check. The analytic exploitability is
    estimated as the mean of ``J_i - V(0, x_i(0))`` over the agents (``V`` at each agent's own
    initial state is an exact control variate: same expectation, far less variance), and so is the
    time-discretisation gap ``best_response_gap`` = mean of ``J^ghost_i - V(0, x_i(0))``, which
    shrinks with ``dt``.

  Both are >= 0 up to sampling and time-discretisation error, and ~ 0 at the equilibrium.

:func:`finite_n_study` repeats this for the expert population as N grows (Theorem
`epsilon-Nash`), and :func:`comparison_table` prints several reports side by side.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import t as student_t

from minlqg_env.dynamics import PopulationDynamics
from minlqg_env.env import MinLQGEnv
from minlqg_env.params import MinLQGParams

__all__ = ["EvaluationReport", "evaluate", "FiniteNStudy", "finite_n_study", "comparison_table", "expected_value"]

_ANALYTIC_SAMPLES = 20_000
_GAUSS_HERMITE_NODES = 80


def _ci95(samples: np.ndarray, fallback_se: float) -> float:
    """Half-width of the 95% confidence interval of the mean of independent ``samples``.

    With a single episode, ``1.96 * fallback_se``: the agent-level standard error, an
    approximation that ignores the correlation of the agents of one episode.
    """
    samples = np.asarray(samples, dtype=float)
    if samples.size >= 2:
        return float(student_t.ppf(0.975, samples.size - 1) * samples.std(ddof=1) / math.sqrt(samples.size))
    return float(1.96 * fallback_se)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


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

    @property
    def exploitability_relative(self) -> float:
        """Exploitability as a fraction of the policy's cost."""
        return self.exploitability / self.cost_mean if self.cost_mean else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (arrays as lists, non-finite numbers as None)."""
        out = {f.name: getattr(self, f.name) for f in self.__dataclass_fields__.values() if f.name != "terminal_states"}
        out["exploitability_relative"] = self.exploitability_relative
        return _jsonable(out)

    def __str__(self) -> str:
        k = self.cdm.shape[0]
        lines = [
            f"policy {self.policy!r}: N = {self.n_agents}, {self.n_steps} steps, {self.episodes} episodes, "
            f"seed {self.seed}",
            f"  cost per agent            {self.cost_mean:12.2f} +- {self.cost_ci95:.2f} (95% CI over episodes)",
            "  cost parts                " + ", ".join(f"{k_}: {v:.2f}" for k_, v in self.cost_parts.items()),
        ]
        if k > 1:
            lines.append("  cost by type              " + ", ".join(f"{c:.2f}" for c in self.cost_by_type))
        lines += [
            f"  best response cost        {self.best_response_cost:12.2f} (simulated)   "
            f"{self.best_response_cost_analytic:.2f} (analytic, E V(0, x0); discretisation gap "
            f"{self.best_response_gap:.2f} +- {self.best_response_gap_ci95:.2f})",
            f"  exploitability            {self.exploitability:12.2f} +- {self.exploitability_ci95:.2f} "
            f"({100 * self.exploitability_relative:.2f}% of cost; analytic {self.exploitability_analytic:.2f} "
            f"+- {self.exploitability_analytic_ci95:.2f})",
            f"  choice distribution       {np.array2string(self.cdm, precision=3)}  vs equilibrium "
            f"{np.array2string(self.equilibrium_cdm, precision=3)} (max error {self.cdm_error:.3f})",
            f"  mean path error           {self.mean_path_error:12.4f} (max over the grid of |xbar - xbar^Lambda|)",
        ]
        if self.timings:
            lines.append("  time [s]                  " + ", ".join(f"{k_}: {v:.2f}" for k_, v in self.timings.items()))
        return "\n".join(lines)


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _policy_name(policy: Any, name: str | None) -> str:
    return name or getattr(policy, "name", None) or type(policy).__name__


def _checked_actions(actions: Any, policy_name: str, n_agents: int, m: int) -> np.ndarray:
    try:
        u = np.asarray(actions, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"policy {policy_name!r} returned actions that are not numeric: {type(actions).__name__}"
        ) from None
    if u.shape != (n_agents, m) and not (m == 1 and u.shape == (n_agents,)):
        raise ValueError(
            f"policy {policy_name!r} returned actions of shape {u.shape}; expected (n_agents, m) = ({n_agents}, {m})"
        )
    if not np.all(np.isfinite(u)):
        raise ValueError(f"policy {policy_name!r} returned non-finite actions (NaN or inf)")
    return u.reshape(n_agents, m)


def expected_value(br_list: Sequence[Any], params: MinLQGParams, seed: int = 0) -> np.ndarray:
    """``E[V_s(0, x_0)]`` over the initial law for each type's best response, (k,).

    Gauss-Hermite quadrature (80 nodes) for n = 1; seeded Monte Carlo (20 000 draws) otherwise.
    """
    if params.n == 1:
        z, w = np.polynomial.hermite_e.hermegauss(_GAUSS_HERMITE_NODES)
        x0 = (params.initial_mean[0] + math.sqrt(params.initial_cov[0, 0]) * z)[:, None]
        w = w / w.sum()
        return np.array([float(w @ br.value(0.0, x0)) for br in br_list])
    dyn = PopulationDynamics(params, 1, 1.0)
    x0 = dyn.sample_initial(np.random.default_rng(seed), _ANALYTIC_SAMPLES)
    return np.array([float(br.value(0.0, x0).mean()) for br in br_list])


def _progress(total: int, enabled: bool, desc: str):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # the progress bar is a nicety of the [train] extra
        return None
    return tqdm(total=total, desc=desc, unit="step", leave=False)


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
) -> EvaluationReport:
    """Score ``policy`` (anything with SB3's ``predict``) against the mean-field equilibrium.

    Parameters
    ----------
    policy : object with ``predict(obs (N, obs_dim), state, episode_start, deterministic) -> (actions, state)``
    params : the game (default: the paper's Section V game)
    n_agents, n_steps, episodes : population size, steps per episode (dt = T / n_steps), episodes
    seed : everything random derives from it (environment, ghost agents, Monte Carlo)
    equilibrium : the :class:`~minlqg_env.mfg.Equilibrium` to compare with; default the policy's
        own ``equilibrium`` attribute if it has one, else :func:`~minlqg_env.mfg.solve_equilibrium`
    action_bound : the environment's action bound (default :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`)
    name : the policy's name in the report (default: its ``name`` attribute or class name)
    progress : show a progress bar (needs tqdm)

    Raises
    ------
    ValueError
        For invalid sizes, or if the policy returns actions of the wrong shape or non-finite ones
        (the message names the policy).
    """
    from minlqg_env import mfg  # the solver: only the evaluation depends on both sides

    params = MinLQGParams.paper() if params is None else params
    if not isinstance(params, MinLQGParams):
        raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
    n_agents = _positive_int("n_agents", n_agents)
    n_steps = _positive_int("n_steps", n_steps)
    episodes = _positive_int("episodes", episodes)
    if not callable(getattr(policy, "predict", None)):
        raise TypeError(
            f"policy must have a predict(observation, state, episode_start, deterministic) method, got {policy!r}"
        )
    label = _policy_name(policy, name)
    if equilibrium is None:
        equilibrium = getattr(policy, "equilibrium", None)
        if equilibrium is None or getattr(equilibrium, "params", None) != params:
            equilibrium = mfg.solve_equilibrium(params)

    env = MinLQGEnv(params=params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound)
    m, n, k, l = params.m, params.n, params.k, params.l
    seeds = np.random.SeedSequence(seed).generate_state(episodes + 1)
    env_seeds, analytic_seed = seeds[:episodes], int(seeds[-1])
    realised = np.empty((episodes, n_steps + 1, n))
    initial = np.empty((episodes, n_agents, n))
    increments = np.empty((episodes, n_steps, n_agents, n))  # the realised noise of every agent and step
    dyn = env.dynamics
    zero_noise = np.zeros((n_agents, n))
    parts = {key: np.empty((episodes, n_agents)) for key in ("state_cost", "control_cost", "terminal_cost", "cost")}
    choices = np.empty((episodes, n_agents), dtype=np.int64)
    t_policy = t_env = 0.0
    bar = _progress(episodes * n_steps, progress, f"evaluate {label}")
    start = np.ones(n_agents, dtype=bool)
    not_start = np.zeros(n_agents, dtype=bool)
    weights = np.full(n_agents, 1.0 / n_agents)
    info: dict = {}
    for e in range(episodes):
        obs = env.reset_arrays(seed=int(env_seeds[e]))
        initial[e] = env.x
        state = None
        if hasattr(policy, "reset_seed"):
            policy.reset_seed()
        for step in range(n_steps):
            realised[e, step] = weights @ env.x
            c0 = time.perf_counter()
            actions, state = policy.predict(obs, state=state, episode_start=start if step == 0 else not_start,
                                            deterministic=True)
            c1 = time.perf_counter()
            u = _checked_actions(actions, label, n_agents, m)
            x_before = env.x
            obs, _, _, info = env.step_arrays(u)
            t_env += time.perf_counter() - c1
            t_policy += c1 - c0
            np.subtract(env.x, dyn.step(x_before, np.clip(u, -env.action_bound, env.action_bound), zero_noise),
                        out=increments[e, step])
            if bar is not None:
                bar.update()
        realised[e, n_steps] = weights @ env.x
        for key in parts:
            parts[key][e] = info[key]
        choices[e] = info["destination"]
    if bar is not None:
        bar.close()
    terminal_states = env.x.copy()

    # ---------------------------------------------------------------- the best response
    c0 = time.perf_counter()
    times = np.linspace(0.0, params.horizon, n_steps + 1)
    path = realised.mean(axis=0)
    responses = [mfg.best_response(params, path, s) for s in range(k)]
    analytic_by_type = expected_value(responses, params, seed=analytic_seed)
    v0 = np.empty((episodes, n_agents))  # V(0, x_i(0); xbar^pi): the control variate
    for s, sl in enumerate(dyn.type_slices):
        if sl.stop > sl.start:
            v0[:, sl] = responses[s].value(0.0, initial[:, sl].reshape(-1, n)).reshape(episodes, -1)
    bound = env.action_bound
    ghost_cost = np.empty((episodes, n_agents))
    for e in range(episodes):
        xg = initial[e].copy()
        running = np.zeros(n_agents)
        for step in range(n_steps):
            u = np.empty((n_agents, m))
            for s, sl in enumerate(dyn.type_slices):
                u[sl] = responses[s].control(times[step], xg[sl])
            np.clip(u, -bound, bound, out=u)
            sp, cp = dyn.running_cost_parts(xg, realised[e, step], u)
            running += sp + cp
            xg = dyn.step(xg, u, zero_noise) + increments[e, step]
        ghost_cost[e] = dyn.dt * running + dyn.terminal_cost(xg)[0]
    t_br = time.perf_counter() - c0

    # ------------------------------------------------------------------- the numbers
    type_index = env.type_index
    share = np.bincount(type_index, minlength=k) / n_agents  # the population's type mix
    pop_by_type = np.array([[parts["cost"][e, type_index == s].mean() if np.any(type_index == s) else np.nan
                             for s in range(k)] for e in range(episodes)])  # (E, k)
    present = share > 0
    episode_cost = parts["cost"].mean(axis=1)
    episode_ghost = ghost_cost.mean(axis=1)  # the same agents, so the same type mix
    episode_gap = episode_cost - episode_ghost
    analytic = float(share[present] @ analytic_by_type[present])
    cdm = np.zeros((k, l))
    for s in range(k):
        sel = type_index == s
        if np.any(sel):
            cdm[s] = np.bincount(choices[:, sel].ravel(), minlength=l) / choices[:, sel].size
    eq_path = equilibrium.mean_path(times)

    def se_last(values: np.ndarray) -> float:  # agent-level standard error of the last episode
        return float(values[-1].std(ddof=1)) / math.sqrt(n_agents) if n_agents > 1 else float("nan")

    cv_policy = parts["cost"] - v0
    cv_ghost = ghost_cost - v0
    return EvaluationReport(
        policy=label, n_agents=n_agents, n_steps=n_steps, episodes=episodes, seed=int(seed),
        cost_mean=float(episode_cost.mean()),
        cost_ci95=_ci95(episode_cost, se_last(parts["cost"])),
        cost_by_type=np.nanmean(pop_by_type, axis=0),
        cost_parts={key.removesuffix("_cost"): float(parts[key].mean())
                    for key in ("state_cost", "control_cost", "terminal_cost")},
        cdm=cdm, equilibrium_cdm=np.asarray(equilibrium.cdm, dtype=float),
        cdm_error=float(np.abs(cdm - equilibrium.cdm)[present].max()),
        times=times, mean_path=path, equilibrium_mean_path=eq_path,
        mean_path_error=float(np.abs(path - eq_path).max()),
        exploitability=float(episode_gap.mean()),
        exploitability_ci95=_ci95(episode_gap, se_last(parts["cost"] - ghost_cost)),
        exploitability_analytic=float(cv_policy.mean()),
        exploitability_analytic_ci95=_ci95(cv_policy.mean(axis=1), se_last(cv_policy)),
        best_response_cost=float(episode_ghost.mean()),
        best_response_cost_analytic=analytic,
        best_response_gap=float(cv_ghost.mean()),
        best_response_gap_ci95=_ci95(cv_ghost.mean(axis=1), se_last(cv_ghost)),
        episode_costs=episode_cost,
        terminal_states=terminal_states,
        timings={"policy": t_policy, "environment": t_env, "best_response": t_br},
    )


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
        return _jsonable({f: getattr(self, f) for f in self.__dataclass_fields__})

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
    progress: bool = False,
) -> FiniteNStudy:
    """The ε_N of Theorem `epsilon-Nash`: cost and exploitability of ``policy`` for each N.

    Each size runs ``max(min_episodes, agents_per_size // N)`` episodes, so every row averages about
    the same number of agent-episodes. Exploitability is measured as in :func:`evaluate`: the
    deviating ghost agents are best responses to the induced mean path that do not move it (at
    finite N a real deviator moves the mean by 1/N of its own deviation).
    """
    from minlqg_env import mfg

    params = MinLQGParams.paper() if params is None else params
    if equilibrium is None:
        equilibrium = getattr(policy, "equilibrium", None) or mfg.solve_equilibrium(params)
    sizes = [_positive_int("n_agents entries", N) for N in n_agents]
    rows = []
    for N in sizes:
        eps = max(min_episodes, agents_per_size // N)
        rep = evaluate(policy, params, n_agents=N, n_steps=n_steps, episodes=eps, seed=seed,
                       equilibrium=equilibrium, progress=progress)
        rows.append((N, eps, rep.cost_mean, rep.cost_ci95, rep.exploitability, rep.exploitability_ci95))
    brs = [mfg.best_response(params, equilibrium.mean_path, s) for s in range(params.k)]
    mf = float(np.asarray(params.fractions) @ expected_value(brs, params, seed=seed))
    cols = list(zip(*rows, strict=True))
    return FiniteNStudy(
        policy=_policy_name(policy, None), n_agents=np.array(cols[0]), episodes=np.array(cols[1]),
        cost_mean=np.array(cols[2]), cost_ci95=np.array(cols[3]), exploitability=np.array(cols[4]),
        exploitability_ci95=np.array(cols[5]), mean_field_cost=mf,
    )


def comparison_table(reports: dict[str, EvaluationReport], reference: str = "mfg-expert") -> str:
    """One Markdown table of several reports: cost ± CI, gap to ``reference`` in %, exploitability, CDM."""
    if reference not in reports:
        raise ValueError(f"reference {reference!r} is not among the reports {sorted(reports)}")
    ref = reports[reference].cost_mean
    rows = [
        "| policy | cost ± 95% CI | gap to expert | exploitability ± CI | exploit. / cost | CDM (row per type) "
        "| equilibrium CDM |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, r in reports.items():
        cdm = "; ".join(" ".join(f"{v:.3f}" for v in row) for row in r.cdm)
        eq = "; ".join(" ".join(f"{v:.3f}" for v in row) for row in r.equilibrium_cdm)
        rows.append(
            f"| {label} | {r.cost_mean:.1f} ± {r.cost_ci95:.1f} | {100 * (r.cost_mean / ref - 1):+.2f}% | "
            f"{r.exploitability:.1f} ± {r.exploitability_ci95:.1f} | {100 * r.exploitability_relative:.2f}% "
            f"| {cdm} | {eq} |"
        )
    return "\n".join(rows)
