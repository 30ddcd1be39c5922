"""Learning the mean-field equilibrium by playing: fictitious play and its relatives.

Iteration k (modelled on OpenSpiel's mean-field algorithms: an object with :meth:`iteration` and
:meth:`get_policy`, so a caller can step it, log and stop):

1. the population of ``n_agents`` plays the current population policy ``pi^pop_k`` in the
   N-agent environment, and :func:`minlqg_env.evaluation.evaluate` measures its mean path
   ``xbar_k`` (the episode-averaged empirical mean on the grid), its cost, choice distribution
   and exploitability;
2. an oracle returns ``pi_{k+1}``, a best response to ``xbar_k`` (exact: `(optimal-crt-exp)`);
3. the population policy is updated by the ``scheme``:

   * ``"fictitious-play"``: the uniform mixture of the best responses ``pi_1, ..., pi_{k+1}``; with
     ``keep_initial=True`` also of the initial population ``pi_0`` (OpenSpiel's convention). Not by
     default: ``pi_0`` (zero control) costs about 14 000 more than a best response in the paper's
     game, so with weight ``1 / (k + 2)`` it alone keeps the exploitability above
     ``14 000 / (k + 2)`` -- 450, 20% of the equilibrium cost, after 30 iterations;
   * ``"best-response"``: ``pi_{k+1}`` alone (plain fixed-point iteration of ``xbar -> xbar(BR(xbar))``);
   * ``"damped"``: weights ``(1 - damping) w_k + damping e_{k+1}`` (``pi_0`` dropped unless
     ``keep_initial``);
   * ``"adaptive"`` (the default): weights ``(1 - a_k) w_k + a_k e_{k+1}`` with Kesten's step ``a_k = 1 / (1 + s_k)``,
     where ``s_k`` counts the sign changes of the measured mean path's moves so far: iteration j
     counts one when ``<xbar_j - xbar_{j-1}, xbar_{j-1} - xbar_{j-2}> < 0`` (the paths on the
     grid, flattened). While the moves keep their direction it is plain best-response iteration
     (``a = 1``, fast far from the fixed point); once they oscillate -- overshoot, or sampling noise
     dominating the moves -- the step falls like fictitious play's, which averages the noise out.

   Each agent plays one component, assigned stratified over agents and types
   (:class:`~minlqg_env.policies.MixturePolicy`), so the population's law is the mixture's.

Because a best-response population ignores the empirical mean (its control is a function of
``(t, x)``), the mean path of a mixture is the mixture of the components' mean paths: fictitious
play is the averaging ``xbar_{k+1} = xbar_k + (xbar(BR(xbar_k)) - xbar_k) / (k + 1)`` of the paths,
which averages out the sampling noise of each measurement and cannot oscillate. Near a fixed point
where the choice map ``F`` `(finit_ope)` has slope ``g < 1`` its error decays like ``k^-(1 - g)``,
while plain iteration contracts like ``g^k`` down to the noise floor of one measurement: in the
Min-LQG games the coupling attracts agents to the crowd, ``F`` is increasing, and plain iteration
converges there too (faster, when ``g`` is far from 0), see the measurements in the docs.
Where ``g`` is close to 1 -- strongly coupled games, and near an unstable equilibrium that the
iteration must leave -- uniform averaging stalls (``k^-(1 - g)``), which is why the default is
``"adaptive"``: best-response steps while the path moves one way, averaging once it oscillates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.evaluation import METRIC_KEYS
from minlqg_env.io import to_jsonable
from minlqg_env.learning.oracles import RL_ALGOS, exact_cdm, make_oracle, mixture_cdm, oracle_gap
from minlqg_env.params import MinLQGParams
from minlqg_env.policies import DestinationPolicy, MixturePolicy, ZeroPolicy, load_policy
from minlqg_env.validation import positive_int, real_number
from minlqg_env.validation import seed as check_seed

__all__ = ["HISTORY_KEYS", "SCHEMES", "FictitiousPlay", "LearningResult", "fictitious_play", "initial_policy"]

SCHEMES = ("fictitious-play", "best-response", "damped", "adaptive")
HISTORY_KEYS = (
    "iteration",
    *METRIC_KEYS,
    "cdm",
    "cdm_error",
    "cdm_exact",
    "cdm_error_exact",
    "mean_path_error",
    "agent_steps",
    "oracle_gap",
    "seconds",
    "cpu_seconds",
)
"""The keys of every row of :attr:`LearningResult.history`: :data:`minlqg_env.evaluation.METRIC_KEYS`
(``exploitability_pct`` and ``cost_gap_pct`` in % of ``equilibrium_cost`` J*, the expert's cost on the
iteration's evaluation seeds), the CDM and its error, the mean-path error, the oracle's agent-steps and gap,
and the wall and CPU (``time.process_time()``, every thread of the process) seconds since the loop was made
(after the equilibrium solve), its measurements included: they are the loop's own mean-path simulations.

``cdm`` and ``cdm_error`` (``max |Lambda_hat - Lambda|`` over the types present) are measured on the finite
population (``n_agents`` x ``episodes`` agent-episodes: a standard deviation of about ``sqrt(0.25 / (N E alpha))``
per entry of a type of fraction ``alpha``). ``cdm_exact`` is the population's exact mean-field CDM,
``sum_c w_c F^(c)`` over the components, ``F^(c)_sj = E[w_j(0, x0)]`` the choice probabilities of component c
(:func:`~minlqg_env.learning.oracles.exact_cdm`), and ``cdm_error_exact = max_sj |cdm_exact - Lambda|``: no
sampling noise (Lambda is the run's ``solve_equilibrium(params)``, for n = 1 by Fokker-Planck: within about
1e-3 of the Gibbs F, measured on the suite; the measured CDM also has a time-discretisation bias of a few
1e-3, see :func:`~minlqg_env.learning.oracles.exact_cdm`). They are None and NaN when a component of positive
weight has no exact choice probabilities (RL best responses; the initial population, so always in row 0 and
with ``keep_initial``)."""


def initial_policy(params: MinLQGParams, initial: Any) -> Any:
    """The first population policy: None or ``"zero"`` (zero control), ``"destination-j"`` (everyone
    steers to ``p_j``, :class:`~minlqg_env.policies.DestinationPolicy`), or a ``predict`` policy."""
    if initial is None or initial == "zero":
        return ZeroPolicy(params)
    if isinstance(initial, str):
        prefix = "destination-"
        if initial.startswith(prefix) and initial[len(prefix) :].isdigit():
            return DestinationPolicy(params, int(initial[len(prefix) :]))
        raise ValueError(f'initial must be None, "zero", "destination-<j>" or a predict policy, got {initial!r}')
    if not callable(getattr(initial, "predict", None)):
        raise TypeError(
            f'initial must be None, "zero", "destination-<j>" or a policy with predict(observation, state, '
            f"episode_start, deterministic), got {initial!r}"
        )
    return initial


@dataclass
class LearningResult:
    """What a learning run produced: the final population policy and one history row per iteration.

    ``history[k]`` describes the population policy after k updates (row 0: the initial population),
    measured by :func:`minlqg_env.evaluation.evaluate`; its keys are :data:`HISTORY_KEYS`.
    """

    policy: MixturePolicy
    history: list[dict[str, Any]]
    params: MinLQGParams
    config: dict[str, Any]
    equilibrium_cdm: np.ndarray
    final_report: Any = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict: the game, the configuration, the equilibrium CDM and the history."""
        return to_jsonable(
            {
                "params": self.params.to_dict(),
                "config": self.config,
                "equilibrium_cdm": self.equilibrium_cdm,
                "history": self.history,
            }
        )

    def plot(self, path: str | Path | None = None) -> Any:
        """Exploitability against iteration and agent-steps, and the CDM against the equilibrium's
        (:func:`minlqg_env.plots.learning.plot_learning`); saved to ``path`` if given."""
        from minlqg_env.plots.learning import plot_learning

        return plot_learning(self, path)

    @staticmethod
    def load_policy(folder: str | Path) -> Any:
        """A policy saved by ``result.policy.save(folder)``."""
        return load_policy(folder)


def _scheme(scheme: Any, damping: Any) -> tuple[str, float]:
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {list(SCHEMES)}, got {scheme!r}")
    d = real_number("damping", damping, positive=True)
    if d > 1:
        raise ValueError(f"damping must lie in (0, 1], got {damping!r}")
    return scheme, d


class FictitiousPlay:
    """The learning loop as an object: :meth:`iteration` runs one update, :meth:`get_policy` gives
    the current population policy (see the module docstring; :func:`fictitious_play` runs the loop).

    Parameters
    ----------
    params : the game (default the paper's Section V game)
    best_response : ``"exact"`` (:func:`minlqg_env.mfg.best_response`), ``"ppo"``, ``"sac"``, ``"td3"``
        (SB3 on :class:`~minlqg_env.integrations.sb3.BestResponseVecEnv`, options in ``rl_options``), or
        a callable ``(params, mean_path, previous_policy) -> policy``
    n_agents, n_steps, episodes : the population that plays and is measured each iteration
    seed : everything random derives from it (iteration k's evaluation seed from ``(seed, k)``)
    initial : the first population (see :func:`initial_policy`; default zero control)
    scheme : ``"adaptive"`` (the default: Kesten's step, see the module docstring), ``"fictitious-play"``
        (the uniform average), ``"best-response"`` or ``"damped"`` (weight ``damping``)
    keep_initial : keep ``pi_0`` in the fictitious-play average (weight ``1 / (k + 2)``; see the module doc)
    gap_copies : the copies of the population over which the oracle gap is measured
    **rl_options : the RL oracle's options (its budget, ``warm_start``, ``observe_mean``, ...)
    """

    def __init__(
        self,
        params: MinLQGParams | None = None,
        best_response: Any = "exact",
        *,
        n_agents: int = 2000,
        n_steps: int = 100,
        episodes: int = 4,
        seed: int = 0,
        initial: Any = None,
        scheme: str = "adaptive",
        damping: float = 0.5,
        keep_initial: bool = False,
        gap_copies: int = 2000,
        **rl_options: Any,
    ) -> None:
        from minlqg_env import mfg

        params = MinLQGParams.paper() if params is None else params
        if not isinstance(params, MinLQGParams):
            raise TypeError(
                f"params must be a MinLQGParams (or None for the paper's game), got {type(params).__name__}"
            )
        self.params = params
        self.n_agents = positive_int("n_agents", n_agents)
        self.n_steps = positive_int("n_steps", n_steps)
        self.episodes = positive_int("episodes", episodes)
        self.seed = check_seed(seed)
        self.gap_copies = positive_int("gap_copies", gap_copies)
        self.scheme, self.damping = _scheme(scheme, damping)
        self.keep_initial = bool(keep_initial)
        if isinstance(best_response, str) and best_response in RL_ALGOS:
            rl_options.setdefault("seed", self.seed)  # the RL models are seeded by the run's seed too
        self.oracle, self.oracle_name = make_oracle(best_response, **rl_options)
        self.components = [initial_policy(params, initial)]
        self.component_cdms = [exact_cdm(self.components[0])]  # F^(c) of each component, or None
        self.weights = np.ones(1)
        self.equilibrium = mfg.solve_equilibrium(params)
        self.k = 0
        self.agent_steps = 0
        self.history: list[dict[str, Any]] = []
        self.report: Any = None
        self._last_gap = 0.0 if self.oracle_name == "exact" else float("nan")
        self.sign_changes = 0
        self.previous_path: np.ndarray | None = None
        self.previous_move: np.ndarray | None = None
        self._t0, self._c0 = time.perf_counter(), time.process_time()

    # ------------------------------------------------------------------ the population
    def get_policy(self) -> MixturePolicy:
        """The current population policy (a mixture; one component for ``"best-response"``)."""
        return MixturePolicy(self.params, self.components, self.weights)

    def exact_cdm(self) -> np.ndarray | None:
        """The current population's exact CDM ``sum_c w_c F^(c)`` (k, l), or None if a component of positive
        weight has no exact choice probabilities (see :data:`HISTORY_KEYS`)."""
        return mixture_cdm(self.weights, self.component_cdms)

    def _update_weights(self) -> None:
        """The weights after appending a best response (the scheme)."""
        k = len(self.components)
        step = self.step_size()
        if self.scheme == "fictitious-play":
            w = np.ones(k)
        else:
            w = np.append((1.0 - step) * self.weights, 0.0)
        if not self.keep_initial:
            w[0] = 0.0  # the initial population only seeds the first mean path
        w[-1] = 1.0 if self.scheme == "fictitious-play" else step
        self.weights = w / w.sum()

    def step_size(self) -> float:
        """The weight of the next best response in the population: ``1`` (best-response), ``damping``
        (damped), ``1 / (k + 1)`` (fictitious play), or Kesten's ``1 / (1 + s_k)`` (adaptive), where
        ``s_k`` counts the sign changes of the mean path's successive moves (see the module docstring)."""
        if self.scheme == "best-response":
            return 1.0
        if self.scheme == "damped":
            return self.damping
        if self.scheme == "adaptive":
            return 1.0 / (1.0 + self.sign_changes)
        return 1.0 / len(self.components)

    def _evaluate(self) -> dict[str, Any]:
        """Measure the current population and append its history row."""
        from minlqg_env.evaluation import evaluate, expert_cost

        seed = int(np.random.SeedSequence([self.seed, self.k]).generate_state(1)[0])
        settings = {"n_agents": self.n_agents, "n_steps": self.n_steps, "episodes": self.episodes, "seed": seed}
        j_star = expert_cost(self.params, equilibrium=self.equilibrium, **settings)
        self.report = r = evaluate(
            self.get_policy(),
            self.params,
            equilibrium=self.equilibrium,
            name=f"{self.scheme} {self.k}",
            equilibrium_cost=j_star,
            **settings,
        )
        exact = self.exact_cdm()
        row = {
            "iteration": self.k,
            **r.metrics(),
            "cdm": r.cdm.tolist(),
            "cdm_error": r.cdm_error,
            "cdm_exact": None if exact is None else exact.tolist(),
            "cdm_error_exact": float("nan") if exact is None else float(np.abs(exact - self.equilibrium.cdm).max()),
            "mean_path_error": r.mean_path_error,
            "agent_steps": self.agent_steps,
            "oracle_gap": self._last_gap,
            "seconds": time.perf_counter() - self._t0,
            "cpu_seconds": time.process_time() - self._c0,
        }
        self.history.append(row)
        self._count_sign_change(np.asarray(r.mean_path, dtype=float).ravel())
        return row

    def _count_sign_change(self, path: np.ndarray) -> None:
        """Kesten's rule: one more sign change when the mean path's move ``xbar_k - xbar_{k-1}`` points
        against the move before it (``<d_k, d_{k-1}> < 0``): the iteration overshoots or noise dominates."""
        if self.previous_path is not None:
            move = path - self.previous_path
            if self.previous_move is not None and float(move @ self.previous_move) < 0.0:
                self.sign_changes += 1
            self.previous_move = move
        self.previous_path = path

    def iteration(self) -> dict[str, Any]:
        """One update: best-respond to the measured mean path, mix, measure; returns the new history row.

        The first call also measures the initial population (``history[0]``).
        """
        if self.report is None:
            self._evaluate()
        path = np.array(self.report.mean_path)
        previous = self.components[-1]
        steps_before = getattr(self.oracle, "agent_steps", 0)
        new = self.oracle(self.params, path, previous)
        if not callable(getattr(new, "predict", None)):
            raise TypeError(f"the best-response oracle {self.oracle_name!r} returned {new!r}, which has no predict")
        self.agent_steps += int(getattr(self.oracle, "agent_steps", 0) - steps_before)
        if self.oracle_name != "exact":
            seed = int(np.random.SeedSequence([self.seed, self.k, 1]).generate_state(1)[0])
            self._last_gap = oracle_gap(new, self.params, path, copies=self.gap_copies, n_steps=self.n_steps, seed=seed)
        self.components.append(new)
        self.component_cdms.append(exact_cdm(new))
        self._update_weights()
        self.k += 1
        return self._evaluate()

    def result(self) -> LearningResult:
        """The run so far as a :class:`LearningResult`."""
        if self.report is None:
            self._evaluate()
        config = {
            "best_response": self.oracle_name,
            "scheme": self.scheme,
            "damping": self.damping if self.scheme == "damped" else None,
            "keep_initial": self.keep_initial,
            "iterations": self.k,
            "n_agents": self.n_agents,
            "n_steps": self.n_steps,
            "episodes": self.episodes,
            "seed": self.seed,
            "initial": getattr(self.components[0], "name", type(self.components[0]).__name__),
        }
        return LearningResult(
            policy=self.get_policy(),
            history=list(self.history),
            params=self.params,
            config=config,
            equilibrium_cdm=np.asarray(self.equilibrium.cdm),
            final_report=self.report,
        )


def fictitious_play(
    params: MinLQGParams | None = None,
    best_response: Any = "exact",
    iterations: int = 30,
    *,
    progress: bool = True,
    callback: Any = None,
    **settings: Any,
) -> LearningResult:
    """Learn the mean-field equilibrium by fictitious play (or plain / damped best-response iteration).

    Parameters
    ----------
    params, best_response : the game and the oracle, as in :class:`FictitiousPlay`
    iterations : best responses to compute (the history has ``iterations + 1`` rows)
    progress : a progress bar per iteration (needs tqdm)
    callback : called with each new history row (a dict) after its iteration, e.g. to log it
    **settings : the keywords of :class:`FictitiousPlay`, with its defaults: ``n_agents``, ``n_steps``,
        ``episodes``, ``seed``, ``initial``, ``scheme``, ``damping``, ``keep_initial``, ``gap_copies`` and
        the RL oracle's options

    Returns
    -------
    LearningResult
    """
    iterations = positive_int("iterations", iterations)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable (it gets each history row), got {type(callback).__name__}")
    algo = FictitiousPlay(params, best_response, **settings)
    bar = _progress_bar(iterations, progress, f"{algo.scheme} ({algo.oracle_name})")
    try:
        for _ in range(iterations):
            row = algo.iteration()
            if callback is not None:
                callback(dict(row))
            if bar is not None:
                bar.set_postfix(
                    exploitability_pct=f"{row['exploitability_pct']:.3g}%",
                    cdm_error=f"{row['cdm_error']:.3f}",
                    cdm_error_exact=f"{row['cdm_error_exact']:.4f}",
                )
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    return algo.result()


def _progress_bar(total: int, enabled: bool, desc: str) -> Any:
    """A tqdm bar on a terminal, else a line per iteration (:func:`minlqg_env.progress.progress_bar`)."""
    from minlqg_env.progress import progress_bar

    return progress_bar(total, desc, unit="it", min_seconds=0.0) if enabled else None
