"""The finite-dimensional map F and its fixed points: the mean-field equilibria (Section IV).

`(finit_ope)`: ``F(Lambda)_{sj} = P(x_*^{s,Lambda}(T) in W_j)`` when every type-s agent plays its
best response (:mod:`.best_response`) to ``xbar^Lambda`` (:mod:`.mean_path`). By Theorem
`lemma:existance11` the mean-field equilibria are exactly the fixed points ``Lambda = F(Lambda)``;
there may be several (docs/model.md, "4. The mean-field equilibrium").

``F`` is computed per type by one of three methods (``method=``):

* ``"fokker-planck"`` (n = 1 only; the default there) -- the Fokker-Planck equation `(FP-eq)`
  (:mod:`.fokker_planck`): deterministic, first order in the time step;
* ``"gibbs"`` (any n; the default for n >= 2) -- ``F(Lambda)_sj = E[w_j(0, x0)]``, the Gibbs weights of
  `(optimal-crt-exp)` at t = 0 averaged over the initial law (:mod:`.gibbs`): a quadrature, no time steps,
  no sampling;
* ``"particles"`` (any n) -- best-responding particles (:mod:`.particles`): a Monte Carlo estimate with
  standard error ``sqrt(F (1 - F) / n_particles)`` and an O(dt) bias.

The Fokker-Planck and Gibbs costs do not depend on ``Lambda`` (the grid covers every CDM; the quadrature's
sizes are those of the game), so the searches decide once, before iterating, whether the method is within
budget (:mod:`.budget`); if not they use particles throughout, say so in one
:class:`~minlqg_env.mfg.errors.BudgetWarning`, and report ``method="particles"``; when the particles are
over budget too, a :class:`~minlqg_env.mfg.errors.BudgetError` names the knobs before any heavy work.

Search (:func:`find_equilibria`, :func:`solve_equilibrium`; one dispatch):

* k = 1, l = 2 with Fokker-Planck or Gibbs -- the paper's scheme made exhaustive: ``G(r) = F(r, 1 - r)_1``
  is scanned on ``n_scan`` points of [0, 1] and Brent's method finds a root of ``G(r) - r`` in every
  bracket with a sign change (``G(0) >= 0`` and ``G(1) <= 1``, so there is always one);
* otherwise with Fokker-Planck or Gibbs, :func:`find_equilibria` -- a root finder, so that the fixed
  points the iteration cannot reach (unstable ones: a mixed equilibrium between two consensus corners,
  the splits between destinations) are found too: MINPACK's hybrid method (``scipy.optimize.root``,
  ``"hybr"``) on ``G(x) = F(P(x))_free - x``, where ``x`` holds the ``k (l - 1)`` free coordinates (the
  first l - 1 columns of each row) and ``P`` completes the rows and projects them on the simplices, so
  that ``G`` is defined everywhere and its roots are exactly the fixed points. It runs from every start
  (below); a run that reaches a known equilibrium (within half the merge distance ``max(10 tol, 1e-3)``)
  stops there, one that ends above ``tol`` is restarted once from its end (a polish), and from the
  starts other than the design the damped iteration below is the fallback;
* :func:`solve_equilibrium` (one equilibrium, fast) with Fokker-Planck -- a damped fixed-point
  iteration ``Lambda <- (1 - w) Lambda + w F(Lambda)`` from the uniform CDM: a *stable* fixed point; with
  Gibbs (whose F costs up to seconds when n >= 2 and whose damped iteration can contract at 0.9 per step)
  the same iteration Anderson-accelerated (below), from the uniform CDM: usually the same stable fixed point
  (an accelerated iteration can in principle land on an unstable one; :func:`find_equilibria` lists all);
* with particles -- F is a Monte Carlo estimate, so the search makes it a
  deterministic map with common random numbers (one seed for every evaluation) and finds its fixed
  point by Anderson acceleration on the simplex, in stages of growing particle counts: 4 000, then
  8 times more per stage, up to the count whose standard error ``SE`` satisfies ``2 SE <= 0.9 tol``
  (default ``tol = 2e-3``). The result reports the residual, ``SE`` and whether
  ``residual + 2 SE <= tol`` (``certified``); the budget of :func:`choice_map` may cap the count.

Starts of :func:`find_equilibria`: the uniform CDM, every vertex of the simplex (all types at one
destination) and ``n_random`` seeded random CDMs; for the root finder also a design of ``n_starts``
scrambled Sobol points (seeded), uniform on the product of the simplices (default ``8 k (l - 1)``,
:func:`default_starts`). The limits are deduplicated. Cost: a run of the root finder takes about
``k (l - 1) + 5`` evaluations of F (the first Jacobian by forward differences, then Broyden updates),
fewer when it reaches a known equilibrium: 94 for hetero-2, 125 for a two-type game with three
equilibria, 137 for planar-3 with Gibbs (seven equilibria).

Limitation: with particles the search finds the *stable* fixed points of the (Anderson) iteration only.
With common random numbers F is a step function of ``Lambda`` (counts of particles in cells), so a
Newton-type root finder on it is unsound (its finite-difference Jacobian is zero or huge), and an
unstable fixed point cannot be reached by iterating. For every equilibrium of an n >= 2 game use
``method="gibbs"`` (exact, deterministic; the default), then, if wanted, check each by particles.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import brentq, root
from scipy.stats import qmc

from minlqg_env.mfg.best_response import BestResponse, best_response, require_assumption1
from minlqg_env.mfg.budget import MAX_MEMORY, MAX_TIME, check_budget, check_progress
from minlqg_env.mfg.errors import BudgetError, BudgetWarning, ConvergenceError
from minlqg_env.mfg.fokker_planck import FP_CELLS_PER_WIDTH, FP_STEPS, fokker_planck_cost, solve_fokker_planck
from minlqg_env.mfg.gibbs import GIBBS_G_POINTS, gibbs_cost, gibbs_row
from minlqg_env.mfg.mean_path import MeanPath, mean_path, validate_cdm
from minlqg_env.mfg.particles import PARTICLES, simulate_particles
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import nonnegative_int, positive_int, real_number
from minlqg_env.validation import seed as check_seed

__all__ = ["Equilibrium", "choice_map", "default_starts", "find_equilibria", "solve_equilibrium", "METHODS"]

METHODS = ("fokker-planck", "particles", "gibbs")


def _method(params: MinLQGParams, method: str | None) -> str:
    if method is None:
        return "fokker-planck" if params.n == 1 else "gibbs"
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS} (or None for the default), got {method!r}")
    if method == "fokker-planck" and params.n != 1:
        raise ValueError(
            f"method='fokker-planck' needs scalar states (n = 1); this game has n = {params.n}: use method='particles' "
            "or method='gibbs'"
        )
    return method


def _check_assumptions(params: MinLQGParams) -> None:
    for s, t in enumerate(params.types):
        require_assumption1(t, s)


def choice_map(
    params: MinLQGParams,
    cdm: object,
    method: str | None = None,
    *,
    n_steps: int | None = None,
    cells_per_width: float = FP_CELLS_PER_WIDTH,
    n_particles: int = PARTICLES,
    seed: int = 0,
    max_memory: float = MAX_MEMORY,
    max_time: float = MAX_TIME,
    progress: bool | None = None,
) -> np.ndarray:
    """``F(Lambda)`` of `(finit_ope)`: a (k, l) row-stochastic matrix.

    Parameters
    ----------
    params : MinLQGParams
    cdm : (k, l) row-stochastic array (a flat vector of l probabilities when k = 1)
    method : "fokker-planck" (n = 1 only; the default there), "gibbs" (any n; the default for n > 1:
        ``E[w_j(0, x0)]``, a quadrature, see :mod:`.gibbs`) or "particles" (any n)
    n_steps : time steps of Fokker-Planck or particles (a positive integer); None: 200 (``FP_STEPS``,
        ``PARTICLE_STEPS``), for particles doubled until the step is stable (see :mod:`.particles`).
        Unused by "gibbs", which has no time steps.
    cells_per_width : Fokker-Planck grid resolution: cells per narrowest standard deviation of the
        law (see :mod:`.fokker_planck`)
    n_particles : particle method only: the number of particles (default ``PARTICLES`` = 20 000)
    seed : particles (type s uses ``seed + s``) and "gibbs" for n >= 4 (its Sobol points); the same
        seed gives the same F
    max_memory, max_time : the budget of each solve of one row of F (bytes; estimated seconds; ``inf``
        for none), see :mod:`.budget`. Defaults ``MAX_MEMORY`` = 2 GiB and ``MAX_TIME`` = 10 s.
    progress : a tqdm bar per solve: True, False, or None (the default: only for solves estimated over
        3 s)

    Over budget, the Fokker-Planck and Gibbs methods fall back to particles with a
    :class:`~minlqg_env.mfg.errors.BudgetWarning` that says why (one per call).

    Raises
    ------
    BudgetError
        If the particle method (chosen, or the fallback) is over budget too, or ``n_steps`` gives an
        unstable particle step; the message names the knob to change.
    """
    lam = validate_cdm(params, cdm)
    method = _method(params, method)
    opts = _map_options(n_steps, cells_per_width, n_particles, seed, max_memory, max_time, progress)
    _check_assumptions(params)
    path = mean_path(params, lam)
    return _choice_map_on_path(params, path, method, opts)


def _map_options(n_steps, cells_per_width, n_particles, seed, max_memory, max_time, progress) -> dict:
    """The validated solver knobs of :func:`choice_map`."""
    max_memory, max_time = check_budget(max_memory, max_time)
    return {
        "n_steps": None if n_steps is None else positive_int("n_steps", n_steps),
        "cells_per_width": real_number("cells_per_width", cells_per_width, positive=True),
        "n_particles": positive_int("n_particles", n_particles),
        "seed": check_seed(seed),
        "max_memory": max_memory,
        "max_time": max_time,
        "progress": check_progress(progress),
    }


_MAP_DEFAULTS = {
    "n_steps": None,
    "cells_per_width": FP_CELLS_PER_WIDTH,
    "n_particles": PARTICLES,
    "seed": 0,
    "max_memory": MAX_MEMORY,
    "max_time": MAX_TIME,
    "progress": None,
}


def _map_options_of(kw: dict) -> dict:
    """:func:`_map_options` of the ``**map_kwargs`` of a search (a TypeError names an unknown knob)."""
    unknown = sorted(set(kw) - set(_MAP_DEFAULTS))
    if unknown:
        raise TypeError(f"unknown solver knob(s) {unknown}; the knobs of choice_map are {sorted(_MAP_DEFAULTS)}")
    return _map_options(**{**_MAP_DEFAULTS, **kw})


def _excess(br: BestResponse, method: str, opts: dict) -> str | None:
    """Why the Fokker-Planck or Gibbs solve of the type of ``br`` is over budget, or None."""
    if method == "gibbs":
        return gibbs_cost(br).excess(opts["max_memory"], opts["max_time"])
    n_steps = opts["n_steps"] or FP_STEPS
    cost = fokker_planck_cost(br, n_steps, opts["cells_per_width"], max_memory=opts["max_memory"])
    return cost.excess(opts["max_memory"], opts["max_time"])


def _method_best_response(params: MinLQGParams, path: MeanPath, s: int, method: str, seed: int) -> BestResponse:
    """The best response of type ``s`` as ``method`` uses it (Gibbs: ``GIBBS_G_POINTS`` QMC points)."""
    if method == "gibbs":
        return best_response(params, path, s, qmc_points=GIBBS_G_POINTS, seed=seed)
    return best_response(params, path, s)


def _fallback_warning(why: str, what: str, detail: str, method: str) -> BudgetWarning:
    if method == "fokker-planck":
        knobs = "coarsen cells_per_width= / n_steps=, or choose method='particles' or method='gibbs' (no warning)"
    else:
        knobs = "or choose method='particles' (no warning)"
    return BudgetWarning(
        f"{why}, so {what} by the particle method instead ({detail}). Raise max_memory= / max_time=, {knobs}."
    )


def _exact_row(br: BestResponse, method: str, opts: dict) -> np.ndarray | None:
    """The row of F by Fokker-Planck or Gibbs, or None (with a BudgetWarning) when it is over budget."""
    why = _excess(br, method, opts)
    if why:
        n = opts["n_particles"]
        detail = f"{n:,} particles: standard error up to {0.5 / np.sqrt(n):.1g}"
        warnings.warn(_fallback_warning(why, f"F of type {br.type_index} is computed", detail, method), stacklevel=4)
        return None
    if method == "gibbs":
        return gibbs_row(br, seed=opts["seed"], max_memory=opts["max_memory"], max_time=opts["max_time"])[0]
    fp = solve_fokker_planck(
        br,
        n_steps=opts["n_steps"] or FP_STEPS,
        cells_per_width=opts["cells_per_width"],
        progress=opts["progress"],
        max_memory=opts["max_memory"],
        max_time=opts["max_time"],
    )
    return fp.interval_probabilities(br.cells.lower, br.cells.upper)


def _particle_row(br: BestResponse, opts: dict, fallback: str | None) -> np.ndarray:
    """The row of F by particles; ``fallback``: the method over budget that they replace, or None."""
    try:
        ps = simulate_particles(
            br,
            n_particles=opts["n_particles"],
            n_steps=opts["n_steps"],
            seed=opts["seed"] + br.type_index,
            max_memory=opts["max_memory"],
            max_time=opts["max_time"],
            progress=opts["progress"],
        )
    except BudgetError as exc:
        if not fallback:
            raise
        name = "Fokker-Planck" if fallback == "fokker-planck" else "Gibbs"
        raise BudgetError(f"the {name} method is over budget and the particle method too: {exc}") from None
    return ps.cell_fractions(br)


def _choice_map_on_path(params: MinLQGParams, path: MeanPath, method: str, opts: dict) -> np.ndarray:
    out = np.empty((params.k, params.l))
    for s in range(params.k):
        br = _method_best_response(params, path, s, method, opts["seed"])
        row = None if method == "particles" else _exact_row(br, method, opts)
        if row is None:
            if method == "gibbs":  # the fallback's particles play the ordinary best response
                br = best_response(params, path, s)
            row = _particle_row(br, opts, fallback=None if method == "particles" else method)
        out[s] = np.clip(row, 0.0, None) / max(row.sum(), 1e-300)
    return out


def _search_method(params: MinLQGParams, method: str, kw: dict) -> str:
    """The method a search uses throughout: Fokker-Planck or Gibbs, unless some type is over budget (a cost
    that does not depend on ``Lambda``), then particles, with one BudgetWarning."""
    if method == "particles":
        return method
    opts = _map_options_of(kw)
    path = mean_path(params, np.full((params.k, params.l), 1.0 / params.l))
    for s in range(params.k):
        why = _excess(_method_best_response(params, path, s, method, opts["seed"]), method, opts)
        if why:
            what = "the equilibrium search computes F" + (f" (type {s} is over budget)" if params.k > 1 else "")
            detail = "the staged particle search: see the certified and residual_se of the result"
            warnings.warn(_fallback_warning(why, what, detail, method), stacklevel=4)
            return "particles"
    return method


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A mean-field equilibrium: a fixed point ``Lambda = F(Lambda)`` and its path ``xbar^Lambda``.

    Attributes
    ----------
    params : MinLQGParams
    cdm : (k, l) array -- ``Lambda``, the equilibrium choice distribution matrix
    residual : float -- ``max |F(Lambda) - Lambda|``, F as computed by ``method`` (with particles: the
        estimate from ``n_particles`` particles, the seed of the search)
    method : str -- how F was computed: "fokker-planck", "particles" (also when the Fokker-Planck
        method was over budget and the search fell back to particles) or "gibbs"
    residual_se : float -- the largest standard error ``sqrt(F (1 - F) / n_particles)`` of the entries of
        that F (0 for Fokker-Planck and Gibbs, whose F is deterministic)
    certified : bool -- ``residual + 2 residual_se <= tol``: the tolerance holds for the exact F (up to the
        time-discretisation bias of the method; Gibbs has none), at two standard errors
    n_particles : int or None -- the particles of the last evaluation of F (particle method)
    """

    params: MinLQGParams
    cdm: np.ndarray
    residual: float
    method: str
    residual_se: float = 0.0
    certified: bool = True
    n_particles: int | None = None
    _brs: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:  # a read-only copy: the caller's array is not the equilibrium's
        cdm = np.array(self.cdm, dtype=float)
        cdm.setflags(write=False)
        object.__setattr__(self, "cdm", cdm)

    @cached_property
    def mean_path(self) -> MeanPath:
        """``xbar^Lambda`` of `(eq: x-lambda def)`."""
        return mean_path(self.params, self.cdm)

    def best_response(self, type_index: int = 0) -> BestResponse:
        """The (cached) best response of a type to ``xbar^Lambda``: the equilibrium policy."""
        if type_index not in self._brs:
            self._brs[type_index] = best_response(self.params, self.mean_path, type_index)
        return self._brs[type_index]

    def control(self, t: object, x: object, type_index: int = 0) -> np.ndarray:
        """The equilibrium control ``u*(t, x)`` `(optimal-crt-exp)` of a type; (N, m)."""
        return self.best_response(type_index).control(t, x)

    def value(self, t: object, x: object, type_index: int = 0) -> np.ndarray:
        """The equilibrium cost-to-go ``V(t, x)`` `(sol_hjb)` of a type; (N,)."""
        return self.best_response(type_index).value(t, x)

    def __repr__(self) -> str:
        cdm = np.array2string(self.cdm, precision=4, separator=", ").replace("\n", "")
        extra = "" if self.n_particles is None else f", se={self.residual_se:.1e}, certified={self.certified}"
        return f"Equilibrium(cdm={cdm}, residual={self.residual:.2e}{extra}, method={self.method!r})"


PARTICLE_TOL = 2e-3
"""Default tolerance of the particle search on ``max |F(Lambda) - Lambda|``."""
FIRST_PARTICLES = 4_000
"""Particles of the first (rough) stage of the particle search."""
MAX_PARTICLES = 2_000_000
"""The particle search never uses more particles than this (nor more than the budget allows)."""
_SE_SHARE = 0.45  # the last stage aims at 2 SE <= 0.9 tol, leaving tol / 10 for the residual itself
_MEMORY = 3  # Anderson acceleration: residuals kept


def _check_knobs(tol, damping, max_iter, n_scan=2, n_random=0, seed=0, n_starts=0) -> float | None:
    """The search knobs, validated (a ValueError names the knob); returns ``tol`` as a float or None."""
    real_number("damping", damping, positive=True)
    if damping > 1:
        raise ValueError(f"damping must lie in (0, 1], got {damping!r}")
    positive_int("max_iter", max_iter)
    if positive_int("n_scan", n_scan) < 2:
        raise ValueError(f"n_scan must be an integer >= 2, got {n_scan!r}")
    nonnegative_int("n_random", n_random)
    if n_starts is not None:
        nonnegative_int("n_starts", n_starts)
    check_seed(seed)
    return None if tol is None else real_number("tol", tol, positive=True)


def _default_tol(method: str) -> float:
    return PARTICLE_TOL if method == "particles" else 1e-6  # Fokker-Planck and Gibbs: deterministic F


def _binary_G(params, method, kwargs):
    def G(r: float) -> float:
        return float(choice_map(params, [[r, 1.0 - r]], method, **kwargs)[0, 0])

    return G


def _make(params, lam, method, kwargs) -> Equilibrium:
    lam = np.asarray(lam, dtype=float)
    res = float(np.abs(choice_map(params, lam, method, **kwargs) - lam).max())
    lam.setflags(write=False)
    return Equilibrium(params=params, cdm=lam, residual=res, method=method)


def _damped(F_of, lam0, damping, tol, max_iter) -> tuple[np.ndarray, float]:
    lam = lam0
    res = np.inf
    for _ in range(max_iter):
        F = F_of(lam)
        res = float(np.abs(F - lam).max())
        if res <= tol:
            return F, res
        lam = (1.0 - damping) * lam + damping * F
        lam = lam / lam.sum(axis=1, keepdims=True)
    return lam, res


def _one_fixed_point(F_of, lam0, damping, tol, max_iter) -> tuple[np.ndarray, float]:
    """:func:`solve_equilibrium`'s iteration from ``lam0``: damped (Fokker-Planck), or Anderson-accelerated
    (Gibbs, whose F is smooth to ~1e-10 and whose evaluations cost up to seconds when n >= 2)."""
    if F_of.method != "gibbs":
        return _damped(F_of, lam0, damping, tol, max_iter)
    lam, _, res, _ = _anderson(F_of, lam0, tol, damping, max_iter)
    return np.array(lam), res


def _standard_error(F: np.ndarray, n: int) -> float:
    """The largest standard error of the fractions ``F`` of ``n`` particles (at least that of one particle)."""
    return float(np.sqrt((F * (1.0 - F) + 1.0 / n) / n).max())


def _simplex(lam: np.ndarray) -> np.ndarray:
    lam = np.clip(lam, 0.0, None)
    return lam / np.maximum(lam.sum(axis=1, keepdims=True), 1e-300)


def _anderson(F_of, lam0, tol, damping, max_iter) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Anderson-accelerated fixed-point iteration of ``F_of`` (a deterministic map, common random numbers)
    on the simplex rows, from ``lam0``: ``(Lambda, F(Lambda), residual, evaluations)`` of the best point.

    Mixing ``Lambda + damping g - (dX + damping dG) gamma`` with ``g = F(Lambda) - Lambda`` and the
    least-squares ``gamma`` over the last residual differences; the history restarts when the residual
    grows (F of particles is piecewise constant, so the acceleration must not trust stale secants).
    """
    lam = lam0
    X, R = [], []
    best = (lam0, None, np.inf)
    for it in range(1, max_iter + 1):
        F = F_of(lam)
        g = F - lam
        res = float(np.abs(g).max())
        if res < best[2]:
            best = (lam, F, res)
        elif X:
            X, R = [], []
        if res <= tol:
            return lam, F, res, it
        X.append(lam.ravel())
        R.append(g.ravel())
        X, R = X[-_MEMORY - 1 :], R[-_MEMORY - 1 :]
        step = lam.ravel() + damping * g.ravel()
        if len(R) > 1:
            dX = np.diff(np.array(X), axis=0).T
            dR = np.diff(np.array(R), axis=0).T
            gamma = np.linalg.lstsq(dR, g.ravel(), rcond=None)[0]
            step = step - (dX + damping * dR) @ gamma
        lam = _simplex(step.reshape(lam.shape))
    return best[0], best[1], best[2], max_iter


def _particle_map(params, kw, n):
    def F_of(lam: np.ndarray) -> np.ndarray:
        return choice_map(params, lam, "particles", **kw, n_particles=n)

    return F_of


def _particle_search(params, starts, kw, tol, damping, max_iter) -> tuple[list[Equilibrium], float]:
    """Staged particle search: Anderson with common random numbers (the seed of ``kw``) at
    ``FIRST_PARTICLES``, then 8 times more per stage up to the count whose standard error
    satisfies ``2 SE <= 0.9 tol``; the limits of one stage start the next (deduplicated).
    A given ``n_particles`` is used throughout instead. Returns the converged equilibria and the best residual."""
    fixed = kw.pop("n_particles", None)
    n = FIRST_PARTICLES if fixed is None else positive_int("n_particles", fixed)
    var, prev, limit, cands = 0.25, None, None, [np.asarray(s, dtype=float) for s in starts]
    while True:
        cap = min(MAX_PARTICLES, max(FIRST_PARTICLES, int(np.ceil(var / (_SE_SHARE * tol) ** 2))))
        final = fixed is not None or n >= cap or n == limit
        se = np.sqrt((var + 1.0 / n) / n)
        stage_tol = max(tol - 2.0 * se, 0.1 * tol) if final else max(tol, 3.0 * se)
        try:
            runs = [_anderson(_particle_map(params, kw, n), lam, stage_tol, damping, max_iter) for lam in cands]
        except BudgetError as exc:
            if prev is None:
                raise
            if n > 2 * prev[0]:  # over budget: try half as many (the check comes before any simulation)
                n = max(prev[0], n // 2)
                continue
            warnings.warn(BudgetWarning(f"the particle search stops at {prev[0]:,} particles: {exc}"), stacklevel=4)
            n, limit, cands = prev[0], prev[0], [lam for lam, _, _, _ in prev[1]]  # rerun there as the final stage
            continue
        if final:
            break
        var = max(float((F * (1.0 - F)).max()) for _, F, _, _ in runs)
        prev, cands = (n, runs), _distinct([lam for lam, _, _, _ in runs], max(tol, 5.0 * se))
        cap = min(MAX_PARTICLES, int(np.ceil(var / (_SE_SHARE * tol) ** 2)))
        n = max(n, cap if 16 * n >= cap else 8 * n)  # the same n again: its rerun is the final stage
    found = []
    for lam, F, res, _ in runs:
        if res <= tol:
            se_F = _standard_error(F, n)
            lam = np.array(lam)
            lam.setflags(write=False)
            found.append(
                Equilibrium(
                    params=params,
                    cdm=lam,
                    residual=res,
                    method="particles",
                    residual_se=se_F,
                    certified=bool(res + 2.0 * se_F <= tol),
                    n_particles=n,
                )
            )
    return found, min(res for _, _, res, _ in runs)


def _distinct(lams: list[np.ndarray], dist: float) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for lam in lams:
        if all(np.abs(lam - o).max() >= dist for o in out):
            out.append(lam)
    return out


def _sorted_unique(eqs: list[Equilibrium], dedupe: float) -> list[Equilibrium]:
    """One equilibrium (the smallest residual) per cluster closer than ``dedupe``, sorted by ``Lambda``.

    Each is compared with every one kept, not only with its neighbour in the sorted order: two copies of one
    equilibrium can sort apart (``(1e-4, 0.99989, 2e-5)`` and ``(1.1e-4, 0.99989, 2e-5)`` around
    ``(1e-4, 2e-5, 0.99989)``).
    """
    out: list[Equilibrium] = []
    for e in sorted(eqs, key=lambda e: e.residual):
        if all(np.abs(o.cdm - e.cdm).max() >= dedupe for o in out):
            out.append(e)
    return sorted(out, key=lambda e: tuple(e.cdm.ravel()))


def _brent(params, method, kw, tol, n_scan, one) -> list[Equilibrium]:
    """k = 1, l = 2 with Fokker-Planck: Brent on ``G(r) - r`` (one root on [0, 1], or every bracket of a scan)."""
    G = _binary_G(params, method, kw)
    if one:
        g0 = G(0.0)
        if g0 == 0.0:
            r = 0.0
        else:
            g1 = G(1.0)
            r = 1.0 if g1 == 1.0 else brentq(lambda r: G(r) - r, 0.0, 1.0, xtol=tol)
        return [_make(params, [[r, 1.0 - r]], method, kw)]
    rs = np.linspace(0.0, 1.0, n_scan)
    f = np.array([G(r) - r for r in rs])
    roots = [rs[i] for i in range(len(rs)) if f[i] == 0.0]
    for i in range(len(rs) - 1):
        if f[i] * f[i + 1] < 0:
            roots.append(brentq(lambda r: G(r) - r, rs[i], rs[i + 1], xtol=tol))
    eqs = [_make(params, [[r, 1.0 - r]], method, kw) for r in roots]
    return _sorted_unique(eqs, dedupe=max(10 * tol, 1e-5))


class _CountedMap:
    """``F`` of one search with a count of its evaluations (``evaluations``); the last values are memoised,
    so a root finder that re-evaluates its best point, and the residual of a result, cost nothing."""

    _KEEP = 16

    def __init__(self, params: MinLQGParams, method: str, kwargs: dict) -> None:
        self.params, self.method, self.kwargs = params, method, kwargs
        self.evaluations = 0
        self._memo: dict[bytes, np.ndarray] = {}

    def __call__(self, lam: np.ndarray) -> np.ndarray:
        """``F(Lambda)`` (a copy), evaluated unless it is one of the last few."""
        lam = np.ascontiguousarray(lam, dtype=float)
        key = lam.tobytes()
        if key not in self._memo:
            if len(self._memo) >= self._KEEP:
                self._memo.pop(next(iter(self._memo)))
            self._memo[key] = choice_map(self.params, lam, self.method, **self.kwargs)
            self.evaluations += 1
        return self._memo[key].copy()


def _project(lam: np.ndarray) -> np.ndarray:
    """The Euclidean projection of each row of ``lam`` onto the probability simplex."""
    k, l = lam.shape
    u = -np.sort(-lam, axis=1)
    css = np.cumsum(u, axis=1) - 1.0
    rho = np.count_nonzero(u * np.arange(1, l + 1) > css, axis=1)
    theta = css[np.arange(k), rho - 1] / rho
    out = np.maximum(lam - theta[:, None], 0.0)
    return out / out.sum(axis=1, keepdims=True)


def _full(x: np.ndarray, k: int, l: int) -> np.ndarray:
    """The CDM of the free coordinates ``x`` (the first l - 1 columns of each row), projected on the simplices."""
    head = x.reshape(k, l - 1)
    return _project(np.hstack([head, 1.0 - head.sum(axis=1, keepdims=True)]))


ROOT_EPS = 1e-10
"""``eps`` (MINPACK's ``epsfcn``) of hybr: forward-difference steps of ``1e-5 |x|`` (``1e-5`` at 0), well above
the ~1e-10 error of the quadratures of F, so that error does not dominate the finite-difference Jacobian."""
ROOT_MAXFEV = 15
"""Evaluations of F per free coordinate (plus 15) allowed to one root-finder run."""


class _NearKnown(Exception):
    """A root-finder run has come within the merge distance of an equilibrium already found."""


def _hybr(F_of: _CountedMap, lam0: np.ndarray, tol: float, known: list[np.ndarray], radius: float):
    """A root of ``G(x) = F(P(x))_free - x`` by MINPACK's hybrid method from ``lam0``: ``(Lambda, residual)``,
    or None when the run comes within ``radius`` of a CDM of ``known`` (it would only find that one again).

    ``x`` holds the free coordinates (the first l - 1 columns of each row) and ``P`` completes the rows and
    projects them on the simplices, so ``G`` is defined everywhere and its roots are exactly the fixed points:
    ``F`` is row-stochastic, so a root ``x`` completes to a point of the simplices, where ``P`` is the identity.
    A run that ends above ``tol`` is restarted once from its end (a fresh Jacobian polishes a near miss).
    """
    k, l = lam0.shape
    d = k * (l - 1)

    def G(x: np.ndarray) -> np.ndarray:
        lam = _full(x, k, l)
        if any(np.abs(lam - c).max() < radius for c in known):
            raise _NearKnown
        return F_of(lam)[:, :-1].ravel() - x

    x, lam, res = lam0[:, :-1].ravel(), lam0, np.inf
    for _ in range(2):
        try:
            sol = root(G, x, method="hybr", options={"maxfev": ROOT_MAXFEV * (d + 1), "eps": ROOT_EPS})
        except _NearKnown:
            return None
        x = sol.x
        lam = _full(x, k, l)
        res = float(np.abs(F_of(lam) - lam).max())
        if res <= tol or res > 0.05:  # converged, or not near a root: a restart would not help
            break
    return lam, res


STARTS_PER_COORDINATE = 8
"""The default design of the root finder: 8 starts per free coordinate, ``8 k (l - 1)``."""


def default_starts(params: MinLQGParams) -> int:
    """The default number of root-finder starts of :func:`find_equilibria`: ``STARTS_PER_COORDINATE k (l - 1)``."""
    return STARTS_PER_COORDINATE * params.k * (params.l - 1)


def _design(params: MinLQGParams, n_starts: int, seed: int) -> list[np.ndarray]:
    """``n_starts`` scrambled Sobol points (seeded) spread uniformly over the product of the k simplices."""
    k, l = params.k, params.l
    if n_starts == 0:
        return []
    m = max(0, int(np.ceil(np.log2(n_starts))))
    u = qmc.Sobol(k * (l - 1), scramble=True, seed=seed).random_base2(m)[:n_starts]
    cuts = np.sort(u.reshape(n_starts, k, l - 1), axis=2)  # l - 1 sorted uniforms: their spacings are uniform
    ends = np.concatenate([np.zeros((n_starts, k, 1)), cuts, np.ones((n_starts, k, 1))], axis=2)
    return list(np.diff(ends, axis=2))


def _root_search(params, method, kw, starts, design, tol, dedupe, damping, max_iter) -> tuple[list[Equilibrium], float]:
    """Fokker-Planck or Gibbs, several starts: hybr (:func:`_hybr`) from every start of ``starts`` and
    ``design``; from a start of ``starts`` where it fails, the damped iteration. Unstable fixed points too."""
    F_of = _CountedMap(params, method, kw)
    found, best = [], np.inf
    for i, lam0 in enumerate(starts + design):
        run = _hybr(F_of, lam0, tol, [e.cdm for e in found], 0.5 * dedupe)
        if run is None:  # on its way to one already found
            continue
        lam, res = run
        if res > tol and i < len(starts):
            lam, res = _damped(F_of, lam0, damping, tol, max_iter)
        best = min(best, res)
        if res <= tol:
            lam = np.array(lam)
            lam.setflags(write=False)
            found.append(Equilibrium(params=params, cdm=lam, residual=res, method=method))
    return found, best


def _dedupe(tol: float) -> float:
    """Equilibria closer than this (``max |Lambda - Lambda'|``) are one: ``max(10 tol, 1e-3)``."""
    return max(10.0 * tol, 1e-3)


def _starts(params, one, n_random, seed) -> list[np.ndarray]:
    k, l = params.k, params.l
    starts = [np.full((k, l), 1.0 / l)]
    if not one:
        rng = np.random.default_rng(seed)
        starts += [np.tile(np.eye(l)[j], (k, 1)) for j in range(l)]
        starts += [rng.dirichlet(np.ones(l), size=k) for _ in range(n_random)]
    return starts


def _search(
    params, method, map_kwargs, *, one, tol, n_scan=11, n_random=4, n_starts=None, damping=0.5, max_iter=200, seed=0
):
    """The one dispatch of :func:`find_equilibria` (``one=False``) and :func:`solve_equilibrium` (``one=True``)."""
    method = _method(params, method)
    tol = _check_knobs(tol, damping, max_iter, n_scan, n_random, seed, n_starts)
    _check_assumptions(params)
    mean_path(params, np.full((params.k, params.l), 1.0 / params.l))  # Assumption 2 fails early, clearly
    kw = dict(map_kwargs)
    method = _search_method(params, method, kw)  # decided once: the FP cost does not depend on Lambda
    tol = _default_tol(method) if tol is None else tol
    if params.l == 1:
        return [_make(params, np.ones((params.k, 1)), method, kw)]
    if method != "particles" and params.k == 1 and params.l == 2:
        return _brent(params, method, kw, tol, int(n_scan), one)
    starts = _starts(params, one, n_random, seed)
    if method == "particles":
        found, best = _particle_search(params, starts, kw, tol, float(damping), int(max_iter))
    elif not one:
        design = _design(params, default_starts(params) if n_starts is None else int(n_starts), seed)
        found, best = _root_search(params, method, kw, starts, design, tol, _dedupe(tol), damping, max_iter)
        starts = starts + design
    else:
        lam, best = _one_fixed_point(_CountedMap(params, method, kw), starts[0], damping, tol, max_iter)
        lam.setflags(write=False)
        found = [Equilibrium(params=params, cdm=lam, residual=best, method=method)] if best <= tol else []
    if not found:
        if method == "particles" or (one and method == "gibbs"):
            what = "particle search (Anderson)" if method == "particles" else "Anderson-accelerated iteration"
        else:
            what = "damped fixed-point iteration" if one else "root finder (hybr) and damped fixed-point iteration"
        where = "from the uniform CDM" if one else f"from any of {len(starts)} starts"
        hint = "find_equilibria (several starts), " if one else ""
        raise ConvergenceError(
            f"the {what} {where} did not converge in {max_iter} iterations: best residual max|F(L) - L| = "
            f"{best:.3g} > tol = {tol:.3g}. Try {hint}a smaller damping, more iterations or a looser tol.",
            residual=best,
        )
    return found[:1] if one else _sorted_unique(found, dedupe=_dedupe(tol))


def find_equilibria(
    params: MinLQGParams,
    method: str | None = None,
    *,
    n_scan: int = 11,
    tol: float | None = None,
    n_random: int = 4,
    n_starts: int | None = None,
    damping: float = 0.5,
    max_iter: int = 200,
    seed: int = 0,
    **map_kwargs,
) -> list[Equilibrium]:
    """All equilibria the search finds, deduplicated and sorted (lexicographically by ``Lambda``).

    With Fokker-Planck or Gibbs every fixed point ``Lambda = F(Lambda)``, stable or not, that a root-finder
    run from the starts reaches (see the module docstring); with particles the stable ones only.

    Parameters
    ----------
    params : MinLQGParams
    method : "fokker-planck" (n = 1; the default there), "gibbs" (any n, a quadrature; the default for
        n >= 2) or "particles"; see :func:`choice_map` and the module docstring. When the Fokker-Planck or
        Gibbs solve is over budget (decided once, before the search) the search uses particles throughout,
        with one BudgetWarning, and the results say ``method="particles"``.
    n_scan : number of scan points of [0, 1] (k = 1, l = 2, Fokker-Planck or Gibbs), an integer >= 2
    tol : tolerance of the search: ``|r - r*|`` for the scan (Brent's ``xtol``); ``max |F(Lambda) - Lambda|``
        otherwise. Default: 1e-6 with Fokker-Planck and Gibbs, ``PARTICLE_TOL`` = 2e-3 with particles,
        where a result meets it for the particle estimate of F and is ``certified`` when
        ``residual + 2 residual_se <= tol`` (see :class:`Equilibrium`)
    n_random, seed : the starts besides the uniform CDM and the vertices: ``n_random`` seeded random CDMs
        (``seed`` is that of the starts, not of the particles: pass ``map_kwargs`` ``seed`` for those)
    n_starts : Fokker-Planck or Gibbs, k >= 2 or l >= 3: the root finder's design besides those starts,
        ``n_starts`` scrambled Sobol points (seed ``seed``) on the product of the simplices; None (the
        default): ``8 k (l - 1)`` (:func:`default_starts`); 0: the listed starts only. Unused by the scan
        (k = 1, l = 2) and by particles (see the module docstring: stable equilibria only)
    damping : in (0, 1], the step ``w`` of the damped iteration (the root finder's fallback; the mixing of
        Anderson's, particles)
    max_iter : iterations of the damped iteration per start (per stage, particles)
    **map_kwargs : the knobs of :func:`choice_map`, passed to every evaluation of F:
        ``n_steps``, ``cells_per_width``, ``n_particles`` (with particles it fixes the particle count
        instead of the staged growth), ``seed`` (of the particles), ``max_memory`` / ``max_time`` (the
        budget of each solve of F, see :mod:`.budget`), ``progress`` (a tqdm bar per solve: True, False
        or None for solves over 3 s)

    Returns
    -------
    list of Equilibrium
        Each with ``residual``, ``method``, and with particles ``residual_se``, ``certified`` and
        ``n_particles``.

    Raises
    ------
    ValueError
        If a knob is out of range (named in the message).
    ConvergenceError
        If no start converged.
    BudgetError
        If the particle method is over budget even at its first stage.
    """
    return _search(
        params,
        method,
        map_kwargs,
        one=False,
        tol=tol,
        n_scan=n_scan,
        n_random=n_random,
        n_starts=n_starts,
        damping=damping,
        max_iter=max_iter,
        seed=seed,
    )


def solve_equilibrium(
    params: MinLQGParams,
    method: str | None = None,
    *,
    tol: float | None = None,
    damping: float = 0.5,
    max_iter: int = 200,
    **map_kwargs,
) -> Equilibrium:
    """One mean-field equilibrium, fast.

    Which one: for k = 1, l = 2 with Fokker-Planck or Gibbs, the root of ``G(r) - r`` that Brent's method
    finds on [0, 1] (the paper's bisection scheme; when there are three fixed points it may be any of
    them -- use :func:`find_equilibria` for all); otherwise the limit of the search from the uniform CDM
    (see the module docstring; with particles, check ``certified`` and ``residual_se``).

    Parameters
    ----------
    params : MinLQGParams
    method : "fokker-planck" (n = 1; the default there), "gibbs" (any n; the default for n >= 2) or
        "particles"; an over-budget Fokker-Planck or Gibbs solve makes the search use particles throughout
        (one BudgetWarning; the result says ``method="particles"``)
    tol : ``|r - r*|`` (Brent) or ``max |F(Lambda) - Lambda|``; default 1e-6 (Fokker-Planck, Gibbs) or
        ``PARTICLE_TOL`` = 2e-3 (particles: the result is ``certified`` when
        ``residual + 2 residual_se <= tol``)
    damping, max_iter : as in :func:`find_equilibria`
    **map_kwargs : the knobs of :func:`choice_map` (``n_steps``, ``cells_per_width``, ``n_particles``,
        ``seed``, ``max_memory``, ``max_time``, ``progress``), as in :func:`find_equilibria`

    Raises
    ------
    ValueError
        If a knob is out of range (named in the message).
    ConvergenceError
        If the iteration does not converge.
    BudgetError
        If the particle method is over budget even at its first stage.
    """
    return _search(params, method, map_kwargs, one=True, tol=tol, damping=damping, max_iter=max_iter)[0]
