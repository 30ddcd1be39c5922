"""Assertions for test suites: is a policy near the equilibrium, did a change make it worse?

The exact equilibrium makes "my MARL algorithm still converges" or "this refactor did not make
the policy exploitable" a unit test, the way ``numpy.testing`` makes "these arrays agree" one:

>>> from minlqg_env.policies import MFGExpert
>>> from minlqg_env.params import MinLQGParams
>>> from minlqg_env.testing import assert_near_equilibrium
>>> params = MinLQGParams.paper()
>>> report = assert_near_equilibrium(MFGExpert(params), params, n_agents=500)

* :func:`assert_near_equilibrium` scores the policy with :func:`minlqg_env.evaluation.evaluate`
  and the MFG expert on the same seeds, and checks, **at 95% confidence**, that the
  exploitability ``J_i(pi) - inf_u J_i(u, xbar^pi)`` is at most ``max_exploitability`` times the
  expert's cost, that the choice distribution is within ``max_cdm_error`` of the equilibrium CDM
  ``Lambda`` `(FP-eq)` (absolute), and, if ``max_cost_gap`` is given, that the cost is at most
  ``(1 + max_cost_gap)`` times the expert's. Each bound is decided by its 95% confidence
  interval (the exploitability's over episodes, the paired interval of the per-episode cost
  difference, the binomial interval of each choice frequency): it **holds** when the whole
  interval is within the bound, it **fails** when the whole interval is beyond it, and it is
  **undecided** otherwise. While some bound is undecided and none failed, the evaluation is run
  again with twice the episodes (the same ``seed``, so the first episodes are the same ones and
  new ones are added), up to ``max_episodes``; then :class:`InconclusiveError` is raised
  ("inconclusive: raise n_agents or episodes"). So the assertion fails only when the evidence
  shows the policy beyond a bound, not because the sample is too small to show it within.
* :func:`assert_not_worse` compares a policy with a reference policy on the same seeds and fails
  only when the policy is worse *beyond the noise*: when the 95% lower bound of the paired cost
  difference, or of the exploitability difference, exceeds ``margin`` times the reference's cost.

Both raise ``AssertionError`` whose message says which threshold failed, with the numbers, and
the evaluation's table (:func:`~minlqg_env.evaluation.comparison_table`); they return the
policy's :class:`~minlqg_env.evaluation.EvaluationReport` when they pass.
:class:`InconclusiveError` is deliberately *not* an ``AssertionError``: an ``AssertionError``
means "the evidence shows the policy worse than the bound", so ``pytest.raises(AssertionError)``
around a known-bad policy never passes on noise; pytest still fails a test that raises it, under
its own name, and unittest reports it as an error, not a failure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from minlqg_env import validation
from minlqg_env.params import MinLQGParams

__all__ = ["InconclusiveError", "assert_near_equilibrium", "assert_not_worse"]

_Z95 = 1.96


class InconclusiveError(Exception):
    """:func:`assert_near_equilibrium` could not decide: a 95% interval still straddles a bound at ``max_episodes``.

    The sample is too small to show the policy either within or beyond the bound; the message
    names the undecided bounds with their intervals and says "inconclusive: raise n_agents or
    episodes". Not an ``AssertionError`` (which means the policy was shown worse than a bound),
    but any test that raises it fails.
    """


def _paired_ci95(diff: np.ndarray) -> float:
    """Half-width of the 95% CI of the mean of the paired per-episode differences (Student's t)."""
    from scipy.stats import t as student_t

    if diff.size < 2:
        return float("nan")  # one episode: no paired interval (the caller says so)
    return float(student_t.ppf(0.975, diff.size - 1) * diff.std(ddof=1) / math.sqrt(diff.size))


def _score(
    policies: dict[str, Any], params: MinLQGParams, kw: dict[str, Any], equilibrium: Any = None
) -> dict[str, Any]:
    from minlqg_env import mfg
    from minlqg_env.evaluation import evaluate

    equilibrium = equilibrium if equilibrium is not None else mfg.solve_equilibrium(params)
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


def _cdm_ci95(report: Any, params: MinLQGParams) -> np.ndarray:
    """The binomial 95% half-widths ``1.96 sqrt(P(1-P) / (N_s E))`` of the choice frequencies, (k, l).

    NaN for a type with no agent.
    """
    counts = params.type_counts(report.n_agents)[:, None] * report.episodes
    p = report.cdm
    se = np.sqrt(np.clip(p * (1.0 - p), 0.0, None) / np.maximum(counts, 1))
    return np.where(counts > 0, _Z95 * se, np.nan)


def _message(problems: list[str], reports: dict[str, Any], reference: str, label: str, what: str) -> str:
    from minlqg_env.evaluation import comparison_table

    table = comparison_table(reports, reference=reference)
    lines = table.splitlines()
    row = next(line for line in lines[2:] if line.startswith(f"| {label} |"))
    return f"{label} {what}:\n" + "\n".join(f"  - {p}" for p in problems) + "\n" + "\n".join([*lines[:2], row])


def _fail(problems: list[str], reports: dict[str, Any], reference: str, label: str, what: str) -> None:
    if problems:
        raise AssertionError(_message(problems, reports, reference, label, what))


_HOLDS, _FAILS, _UNDECIDED = "holds", "fails", "undecided"


def _verdict(low: float, high: float, bound: float) -> str:
    """A bound's verdict from a 95% interval ``[low, high]``: within it, beyond it, or straddling it (or NaN)."""
    if high <= bound:
        return _HOLDS
    if low > bound:
        return _FAILS
    return _UNDECIDED


def _line(what: str, verdict: str, low: float, high: float, bound: float, name: str, fmt: Any) -> str:
    if verdict == _FAILS:
        return f"{what}: its 95% lower bound {fmt(low)} exceeds {name} = {fmt(bound)}"
    return f"{what}: its 95% interval [{fmt(low)}, {fmt(high)}] contains {name} = {fmt(bound)}"


def _pct(v: float) -> str:
    return f"{100 * v:.3f}%"


def _abs4(v: float) -> str:
    return f"{v:.4f}"


def _near_checks(r: Any, expert: Any, params: MinLQGParams, bounds: tuple) -> list[tuple[str, str]]:
    """The verdict and message line of each bound of :func:`assert_near_equilibrium` on one evaluation."""
    max_expl, max_cdm, max_gap = bounds
    scale = expert.cost_mean
    checks = []
    e, c = r.exploitability / scale, r.exploitability_ci95 / scale
    v = _verdict(e - c, e + c, max_expl)
    what = f"exploitability {100 * e:.3f}% ± {100 * c:.3f}% of the expert's cost"
    checks.append((v, _line(what, v, e - c, e + c, max_expl, "max_exploitability", _pct)))
    # the CDM: the worst entry's interval, each choice frequency with its binomial half-width
    err, half = np.abs(r.cdm - r.equilibrium_cdm), _cdm_ci95(r, params)
    present = ~np.isnan(half)
    low, high = float(np.max((err - half)[present])), float(np.max((err + half)[present]))
    v = _verdict(low, high, max_cdm)
    worst = float(half[present][np.argmax(err[present])])
    what = f"CDM error {r.cdm_error:.4f} (sampling error ± {worst:.4f} at 95%)"
    checks.append((v, _line(what, v, low, high, max_cdm, "max_cdm_error", _abs4)))
    if max_gap is not None:
        diff = r.episode_costs - expert.episode_costs
        gap, g = diff.mean() / scale, (_paired_ci95(diff) if diff.size > 1 else r.cost_ci95) / scale
        v = _verdict(gap - g, gap + g, max_gap)
        what = f"cost gap {100 * gap:+.3f}% ± {100 * g:.3f}% to the expert"
        checks.append((v, _line(what, v, gap - g, gap + g, max_gap, "max_cost_gap", _pct)))
    return checks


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
    max_episodes: int | None = None,
) -> Any:
    """Assert that ``policy`` is within the thresholds of the mean-field equilibrium at 95% confidence.

    Each bound is decided by its 95% interval: it holds when the interval is within the bound and
    fails when the interval is beyond it. While a bound is undecided (its interval contains the
    bound) and none failed, the evaluation is repeated with twice the episodes, up to
    ``max_episodes`` (a sequential test; the same ``seed`` keeps the first episodes and adds new
    ones); then :class:`InconclusiveError` is raised.

    Parameters
    ----------
    policy : predict-protocol policy
        Anything :func:`~minlqg_env.evaluation.evaluate` accepts (``predict(obs) -> (actions, state)``).
    params : MinLQGParams, optional
        The game (default: the policy's ``params``, else the paper's game).
    max_exploitability : float
        Bound on the exploitability as a fraction of the MFG expert's cost (0.01 = 1%).
    max_cdm_error : float
        Bound on ``max |P_pi - Lambda|`` over types and destinations (absolute), decided with the
        binomial interval of each choice frequency.
    max_cost_gap : float, optional
        Bound on ``J(pi) / J(pi_MFG) - 1`` (not checked when ``None``), with the paired interval.
    n_agents, n_steps, episodes, seed : int
        The first evaluation (:func:`~minlqg_env.evaluation.evaluate`); the expert is scored on
        the same seeds.
    max_episodes : int, optional
        The most episodes the sequential test may use (default ``4 * episodes``; ``episodes``
        turns the extension off). At least ``episodes``.

    Returns
    -------
    EvaluationReport
        The policy's report (of the last evaluation), when every bound holds.

    Raises
    ------
    AssertionError
        When a bound fails (its whole 95% interval is beyond it), naming each bound that failed,
        with the policy's row of the comparison table.
    InconclusiveError
        When, at ``max_episodes``, no bound failed but an interval still contains its bound:
        "inconclusive: raise n_agents or episodes". Not an ``AssertionError`` (see the module docs).
    """
    from minlqg_env.policies import MFGExpert

    kw = _kwargs(n_agents, n_steps, episodes, seed)
    bounds = (
        _threshold("max_exploitability", max_exploitability),
        _threshold("max_cdm_error", max_cdm_error),
        _threshold("max_cost_gap", max_cost_gap, optional=True),
    )
    cap = _max_episodes(max_episodes, kw["episodes"])
    params = params if params is not None else getattr(policy, "params", None) or MinLQGParams.paper()
    label = _label(policy)
    reference = "mfg-expert" if label != "mfg-expert" else "mfg-expert (reference)"
    policies = {label: policy, reference: MFGExpert(params)}
    return _sequential_test(policies, params, kw, bounds, cap)


def _sequential_test(policies: dict[str, Any], params: MinLQGParams, kw: dict, bounds: tuple, cap: int) -> Any:
    """:func:`assert_near_equilibrium`'s decision: evaluate, and double the episodes while a bound is undecided."""
    from minlqg_env import mfg

    (label, reference), equilibrium = policies, mfg.solve_equilibrium(params)
    while True:
        reports = _score(policies, params, kw, equilibrium)
        checks = _near_checks(reports[label], reports[reference], params, bounds)
        _fail([line for v, line in checks if v == _FAILS], reports, reference, label, "is not near the equilibrium")
        undecided = [line for v, line in checks if v == _UNDECIDED]
        if not undecided:
            return reports[label]
        if kw["episodes"] >= cap:
            what = (
                f"is inconclusive: raise n_agents or episodes (at {kw['n_agents']} agents x {kw['episodes']} "
                f"episodes, max_episodes = {cap}, these 95% intervals still contain their bound)"
            )
            raise InconclusiveError(_message(undecided, reports, reference, label, what))
        kw = {**kw, "episodes": min(2 * kw["episodes"], cap)}


def _max_episodes(value: Any, episodes: int) -> int:
    """``max_episodes`` of :func:`assert_near_equilibrium`: default ``4 * episodes``, at least ``episodes``."""
    if value is None:
        return 4 * episodes
    cap = validation.positive_int("max_episodes", value)
    if cap < episodes:
        raise ValueError(f"max_episodes must be at least episodes = {episodes}, got {cap}")
    return cap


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
