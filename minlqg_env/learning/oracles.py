"""Best-response oracles: who answers a mean path, and how well.

An oracle is a callable ``(params, mean_path, previous_policy) -> policy``: given the measured
mean path ``xbar`` of the population ((n_steps + 1, n) on the grid) it returns a population
policy (``predict`` protocol) that best-responds to it.

* ``"exact"`` -- :func:`exact_oracle`: every type's exact best response `(optimal-crt-exp)`
  (:func:`minlqg_env.mfg.best_response`), :class:`~minlqg_env.policies.BestResponsePolicy`;
* ``"ppo"``, ``"sac"``, ``"td3"`` -- :class:`RLOracle`: stable-baselines3 trained on
  :class:`~minlqg_env.integrations.sb3.BestResponseVecEnv` against that path, warm-started from the
  previous best response when it is one of its own, for a fixed budget of agent-steps.

:func:`mean_field_costs` scores any policy against a path in the mean-field limit (the batched
:class:`~minlqg_env.mean_field.MeanFieldAgents`), and :func:`oracle_gap` is the paired
cost gap of a policy to the exact best response (same initial states, same noise).
:func:`exact_cdm` is the exact mean-field choice distribution of a best response or of a mixture of them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from minlqg_env.core import DEFAULT_ACTION_BOUND
from minlqg_env.mean_field import MeanFieldAgents, mean_path_on_grid
from minlqg_env.params import MinLQGParams
from minlqg_env.policies import BestResponsePolicy
from minlqg_env.training.defaults import ALGOS
from minlqg_env.validation import action_array, positive_int, real_number
from minlqg_env.validation import seed as check_seed

__all__ = [
    "ORACLES",
    "RL_ALGOS",
    "exact_cdm",
    "exact_oracle",
    "make_oracle",
    "mean_field_costs",
    "mixture_cdm",
    "oracle_gap",
]

RL_ALGOS = ALGOS
"""The RL oracles: the algorithms of ``train.py`` (:data:`minlqg_env.training.defaults.ALGOS`)."""
ORACLES = ("exact", *RL_ALGOS)
"""The oracles known by name (any callable ``(params, mean_path, previous_policy) -> policy`` works too)."""


def exact_oracle(params: MinLQGParams, mean_path: np.ndarray, previous_policy: Any = None) -> BestResponsePolicy:
    """Every type's exact best response to ``mean_path`` (``previous_policy`` is not needed)."""
    return BestResponsePolicy(params, mean_path)


def exact_cdm(policy: Any) -> np.ndarray | None:
    """The exact choice distribution of a population playing ``policy`` in the mean-field limit, (k, l), or None.

    For a :class:`~minlqg_env.policies.BestResponsePolicy` (exact best responses to a path ``xbar``) row ``s``
    is ``F_s = E[w^s_j(0, x0)]``, ``x0 ~ N(m_0, Sigma_0)`` of type ``s``: the Gibbs weight ``w_j(0, x)`` is the
    probability that the optimally controlled state started at ``x`` ends in ``W_j`` `(finit_ope)`, and the
    expectation is the quadrature the solver's ``"gibbs"`` choice map uses (:func:`minlqg_env.mfg.gibbs.gibbs_row`:
    adaptive Gauss-Kronrod for n = 1, Gauss-Hermite for n = 2, 3, seeded Sobol points for n >= 4; the solver's
    clip-and-normalise). For a :class:`~minlqg_env.policies.MixturePolicy` it is ``sum_c w_c F^(c)``: each
    component plays on the share ``w_c`` of every type. None when some component (of positive weight) has no
    exact choice probabilities (an RL policy, zero control, ...) or its quadrature is over the solver's budget.

    This is the continuous-time law; the environment's piecewise-constant controls over ``n_steps`` steps
    shift a measured CDM by a time-discretisation bias (about -0.003 on ``paper-q10`` at 100 steps, -0.0016 at
    400, measured with 400 000 agents; docs/results.md).
    """
    from minlqg_env.mfg.errors import BudgetError
    from minlqg_env.mfg.gibbs import gibbs_row
    from minlqg_env.policies import MixturePolicy

    if isinstance(policy, MixturePolicy):
        return mixture_cdm(policy.weights, [exact_cdm(c) for c in policy.components])
    if not isinstance(policy, BestResponsePolicy):
        return None
    try:
        rows = np.array([gibbs_row(br)[0] for br in policy.responses])
    except BudgetError:
        return None
    return np.clip(rows, 0.0, None) / np.maximum(rows.sum(axis=1, keepdims=True), 1e-300)  # as the solver's rows


def mixture_cdm(weights: Any, parts: list[np.ndarray | None]) -> np.ndarray | None:
    """``sum_c w_c F^(c)`` over the components of positive weight, (k, l); None if one of them is None."""
    w = np.asarray(weights, dtype=float)
    used = np.flatnonzero(w > 0)
    if any(parts[c] is None for c in used):
        return None
    return np.einsum("c,csj->sj", w[used] / w[used].sum(), np.array([parts[c] for c in used]))


def make_oracle(best_response: Any, **rl_options: Any) -> tuple[Callable, str]:
    """The oracle called ``best_response`` (a name of :data:`ORACLES` or a callable) and its label."""
    if isinstance(best_response, str):
        if best_response == "exact":
            if rl_options:
                raise ValueError(f"the exact oracle takes no RL options, got {sorted(rl_options)}")
            return exact_oracle, "exact"
        if best_response in RL_ALGOS:
            from minlqg_env.learning.rl import RLOracle

            return RLOracle(best_response, **rl_options), best_response
        raise ValueError(f"best_response must be one of {list(ORACLES)} or a callable, got {best_response!r}")
    if callable(best_response):
        if rl_options:
            raise ValueError(f"RL options are for the named RL oracles, got {sorted(rl_options)} with a callable")
        return best_response, getattr(best_response, "__name__", type(best_response).__name__)
    raise TypeError(
        "best_response must be one of "
        f"{list(ORACLES)} or a callable (params, mean_path, previous_policy) -> policy, got {best_response!r}"
    )


def mean_field_costs(
    policy: Any,
    params: MinLQGParams,
    mean_path: Any,
    *,
    type_index: int = 0,
    copies: int = 2000,
    n_steps: int = 100,
    seed: int = 0,
    action_bound: float | None = None,
) -> np.ndarray:
    """The realised cost ``J`` `(agents_cost)` of ``copies`` independent type-``type_index`` agents
    playing ``policy`` against the exogenous ``mean_path`` (the mean-field limit), (copies,).

    The same seed gives every policy the same initial states and noise, so two policies' costs
    are paired.
    """
    copies = positive_int("copies", copies)
    n_steps = positive_int("n_steps", n_steps)
    bound = real_number("action_bound", DEFAULT_ACTION_BOUND if action_bound is None else action_bound, positive=True)
    path = mean_path_on_grid(mean_path, params, n_steps)
    core = MeanFieldAgents(params, path, type_index, copies, n_steps, bound)
    rng = np.random.default_rng(check_seed(seed))
    obs = core.reset(rng)
    state, start = None, np.ones(copies, dtype=bool)
    for _ in range(n_steps):
        actions, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(copies, dtype=bool)
        obs, _, _, infos = core.step(action_array(actions, copies, params.m, who="policy returned actions"), rng)
    return infos["cost"]


def oracle_gap(
    policy: Any, params: MinLQGParams, mean_path: Any, *, copies: int = 2000, n_steps: int = 100, seed: int = 0
) -> float:
    """``J(policy) - J(exact best response)`` against ``mean_path``, paired, averaged over types by fraction."""
    exact = exact_oracle(params, mean_path_on_grid(mean_path, params, n_steps))
    gap = 0.0
    for s, fraction in enumerate(params.fractions):
        kw = {"type_index": s, "copies": copies, "n_steps": n_steps, "seed": seed}
        diff = mean_field_costs(policy, params, exact.mean_path, **kw) - mean_field_costs(
            exact, params, exact.mean_path, **kw
        )
        gap += fraction * float(diff.mean())
    return gap
