"""Assertions for test suites: is a policy near the equilibrium, did a change make it worse?

The exact equilibrium makes "my MARL algorithm still converges" or "this refactor did not make
the policy exploitable" a unit test, the way ``numpy.testing`` makes "these arrays agree" one:

>>> from minlqg_env.policies import MFGExpert
>>> from minlqg_env.params import MinLQGParams
>>> from minlqg_env.testing import assert_near_equilibrium
>>> params = MinLQGParams.paper()
>>> report = assert_near_equilibrium(MFGExpert(params), params, n_agents=500)

* :func:`assert_near_equilibrium` scores the policy with :func:`minlqg_env.evaluation.evaluate`
  and the MFG expert on the same seeds, and passes when, **at 95% confidence**, the
  exploitability ``J_i(pi) - inf_u J_i(u, xbar^pi)`` is at most ``max_exploitability`` times the
  expert's cost, the choice distribution is within ``max_cdm_error`` of the equilibrium CDM
  ``Lambda`` `(FP-eq)` (absolute), and, if ``max_cost_gap`` is given, the cost is at most
  ``(1 + max_cost_gap)`` times the expert's. "At 95%" means the upper end of the 95% confidence
  interval is compared with the threshold: the exploitability's CI over episodes and the paired
  CI of the per-episode cost difference (same seeds, same initial states and noise). The CDM
  error is compared as measured: its binomial sampling error at the defaults (2000 agents x 3
  episodes, about +-0.012 at 95%) is of the size of the default bound, so an upper-bound test
  would fail the exact equilibrium itself; the message gives that interval.
* :func:`assert_not_worse` compares a policy with a reference policy on the same seeds and fails
  only when the policy is worse *beyond the noise*: when the 95% lower bound of the paired cost
  difference, or of the exploitability difference, exceeds ``margin`` times the reference's cost.

Both raise ``AssertionError`` whose message says which threshold failed, with the numbers, and
the evaluation's table (:func:`~minlqg_env.evaluation.comparison_table`); they return the
policy's :class:`~minlqg_env.evaluation.EvaluationReport` when they pass.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from minlqg_env import validation
from minlqg_env.params import MinLQGParams

__all__ = ["assert_near_equilibrium", "assert_not_worse"]

_Z95 = 1.96


def _paired_ci95(diff: np.ndarray) -> float:
    """Half-width of the 95% CI of the mean of the paired per-episode differences (Student's t)."""
    from scipy.stats import t as student_t

    if diff.size < 2:
        return float("nan")  # one episode: no paired interval (the caller says so)
    return float(student_t.ppf(0.975, diff.size - 1) * diff.std(ddof=1) / math.sqrt(diff.size))


def _score(policies: dict[str, Any], params: MinLQGParams, kw: dict[str, Any]) -> dict[str, Any]:
    from minlqg_env import mfg
    from minlqg_env.evaluation import evaluate

    equilibrium = mfg.solve_equilibrium(params)
    return {
        label: evaluate(
            p, params, equilibrium=equilibrium, name=label, action_bound=getattr(p, "action_bound", None), **kw
        )
        for label, p in policies.items()
    }


def _label(policy: Any) -> str:
    return str(getattr(policy, "name", None) or type(policy).__name__)


def _kwargs(n_agents: int, n_steps: int, episodes: int, seed: int) -> dict[str, int]:
    return {
        "n_agents": validation.positive_int("n_agents", n_agents),
        "n_steps": validation.positive_int("n_steps", n_steps),
        "episodes": validation.positive_int("episodes", episodes),
        "seed": validation.seed(seed),
    }


def _threshold(name: str, value: float | None, optional: bool = False) -> float | None:
    if value is None and optional:
        return None
    return validation.real_number(name, value, nonnegative=True)


def _cdm_ci95(report: Any, params: MinLQGParams) -> float:
    """The largest binomial 95% half-width ``1.96 sqrt(P(1-P) / (N_s E))`` of the choice frequencies."""
    counts = params.type_counts(report.n_agents)[:, None] * report.episodes
    present = counts[:, 0] > 0
    p = report.cdm
    se = np.sqrt(np.clip(p * (1.0 - p), 0.0, None) / np.maximum(counts, 1))
    return float((_Z95 * se)[present].max())


def _fail(problems: list[str], reports: dict[str, Any], reference: str, label: str, what: str) -> None:
    from minlqg_env.evaluation import comparison_table

    if problems:
        table = comparison_table(reports, reference=reference)
        lines = table.splitlines()
        row = next(line for line in lines[2:] if line.startswith(f"| {label} |"))
        raise AssertionError(
            f"{label} {what}:\n" + "\n".join(f"  - {p}" for p in problems) + "\n" + "\n".join([*lines[:2], row])
        )


def assert_near_equilibrium(
    policy: Any,
    params: MinLQGParams | None = None,
    *,
    max_exploitability: float = 0.01,
    max_cdm_error: float = 0.02,
    max_cost_gap: float | None = None,
    n_agents: int = 2000,
    n_steps: int = 100,
    episodes: int = 3,
    seed: int = 0,
) -> Any:
    """Assert that ``policy`` is within the thresholds of the mean-field equilibrium at 95% confidence.

    Parameters
    ----------
    policy : predict-protocol policy
        Anything :func:`~minlqg_env.evaluation.evaluate` accepts (``predict(obs) -> (actions, state)``).
    params : MinLQGParams, optional
        The game (default: the policy's ``params``, else the paper's game).
    max_exploitability : float
        Bound on the exploitability as a fraction of the MFG expert's cost (0.01 = 1%).
    max_cdm_error : float
        Bound on ``max |P_pi - Lambda|`` over types and destinations (absolute).
    max_cost_gap : float, optional
        Bound on ``J(pi) / J(pi_MFG) - 1`` (not checked when ``None``).
    n_agents, n_steps, episodes, seed : int
        The evaluation (:func:`~minlqg_env.evaluation.evaluate`); the expert is scored on the same seeds.

    Returns
    -------
    EvaluationReport
        The policy's report, when every bound holds.

    Raises
    ------
    AssertionError
        Naming each bound that failed, with the policy's row of the comparison table.
    """
    from minlqg_env.policies import MFGExpert

    kw = _kwargs(n_agents, n_steps, episodes, seed)
    max_expl = _threshold("max_exploitability", max_exploitability)
    max_cdm = _threshold("max_cdm_error", max_cdm_error)
    max_gap = _threshold("max_cost_gap", max_cost_gap, optional=True)
    params = params if params is not None else getattr(policy, "params", None) or MinLQGParams.paper()
    label = _label(policy)
    reference = "mfg-expert" if label != "mfg-expert" else "mfg-expert (reference)"
    reports = _score({label: policy, reference: MFGExpert(params)}, params, kw)
    r, expert = reports[label], reports[reference]
    scale = expert.cost_mean
    problems = []
    upper = (r.exploitability + r.exploitability_ci95) / scale
    if not upper <= max_expl:
        problems.append(
            f"exploitability {100 * r.exploitability / scale:.3f}% ± {100 * r.exploitability_ci95 / scale:.3f}% of the "
            f"expert's cost: its 95% upper bound {100 * upper:.3f}% exceeds max_exploitability = {100 * max_expl:.3f}%"
        )
    if not r.cdm_error <= max_cdm:
        problems.append(
            f"CDM error {r.cdm_error:.4f} (sampling error ± {_cdm_ci95(r, params):.4f} at 95%) exceeds "
            f"max_cdm_error = {max_cdm:.4f}"
        )
    if max_gap is not None:
        diff = r.episode_costs - expert.episode_costs
        gap_upper = (diff.mean() + (_paired_ci95(diff) if diff.size > 1 else r.cost_ci95)) / scale
        if not gap_upper <= max_gap:
            problems.append(
                f"cost gap {100 * diff.mean() / scale:+.3f}% to the expert: its 95% upper bound "
                f"{100 * gap_upper:+.3f}% exceeds max_cost_gap = {100 * max_gap:.3f}%"
            )
    _fail(problems, reports, reference, label, "is not near the equilibrium")
    return r


def assert_not_worse(
    policy: Any,
    reference: Any,
    params: MinLQGParams | None = None,
    *,
    margin: float = 0.0,
    n_agents: int = 2000,
    n_steps: int = 100,
    episodes: int = 3,
    seed: int = 0,
) -> Any:
    """Assert that ``policy`` is not worse than ``reference`` beyond the noise (a regression test).

    Both are scored on the same seeds (same initial states and noise, so the costs are paired).
    The assertion fails when the 95% lower bound of the per-episode cost difference
    ``J(policy) - J(reference)``, or of the exploitability difference (CIs combined as
    independent), exceeds ``margin`` times the reference's cost.

    Parameters
    ----------
    policy, reference : predict-protocol policies
    params : MinLQGParams, optional
        The game (default: the policy's ``params``, else the paper's game).
    margin : float
        Allowed worsening as a fraction of the reference's cost (0.01 = 1%).
    n_agents, n_steps, episodes, seed : int
        The evaluation; at least two episodes give the paired cost interval.

    Returns
    -------
    EvaluationReport
        The policy's report, when it is not worse.
    """
    kw = _kwargs(n_agents, n_steps, episodes, seed)
    margin = _threshold("margin", margin)
    params = params if params is not None else getattr(policy, "params", None) or MinLQGParams.paper()
    label, ref_label = _label(policy), _label(reference)
    if ref_label == label:
        ref_label = f"{ref_label} (reference)"
    reports = _score({label: policy, ref_label: reference}, params, kw)
    r, ref = reports[label], reports[ref_label]
    scale = ref.cost_mean
    diff = r.episode_costs - ref.episode_costs
    cost_ci = _paired_ci95(diff) if diff.size > 1 else math.hypot(r.cost_ci95, ref.cost_ci95)
    expl_diff = r.exploitability - ref.exploitability
    expl_ci = math.hypot(r.exploitability_ci95, ref.exploitability_ci95)
    problems = []
    if (diff.mean() - cost_ci) / scale > margin:
        problems.append(
            f"cost {100 * diff.mean() / scale:+.3f}% ± {100 * cost_ci / scale:.3f}% (paired, 95%) against {ref_label}: "
            f"worse beyond margin = {100 * margin:.3f}% of its cost"
        )
    if (expl_diff - expl_ci) / scale > margin:
        problems.append(
            f"exploitability {100 * expl_diff / scale:+.3f}% ± {100 * expl_ci / scale:.3f}% of {ref_label}'s cost "
            f"higher than {ref_label}'s: worse beyond margin = {100 * margin:.3f}%"
        )
    _fail(problems, reports, ref_label, label, f"is worse than {ref_label}")
    return r
