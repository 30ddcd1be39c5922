"""The finite-dimensional map F and its fixed points: the mean-field equilibria (Section IV).

`(finit_ope)`: ``F(Lambda)_{sj} = P(x_*^{s,Lambda}(T) in W_j)`` when every type-s agent plays its
best response (:mod:`.best_response`) to ``xbar^Lambda`` (:mod:`.mean_path`). By Theorem
`lemma:existance11` the mean-field equilibria are exactly the fixed points ``Lambda = F(Lambda)``;
there may be several.

``F`` is computed per type either from the Fokker-Planck equation `(FP-eq)` (n = 1, the default
there) or from particles (any n) -- ``method="fokker-planck"`` or ``"particles"``.

Search (:func:`find_equilibria`):

* k = 1, l = 2 -- the paper's scheme made exhaustive: ``G(r) = F(r, 1 - r)_1`` is scanned on
  ``n_scan`` points of [0, 1] and Brent's method finds a root of ``G(r) - r`` in every bracket
  with a sign change (``G(0) >= 0`` and ``G(1) <= 1``, so there is always one);
* otherwise -- a damped fixed-point iteration ``Lambda <- (1 - w) Lambda + w F(Lambda)`` from the
  uniform CDM, every vertex of the simplex and ``n_random`` seeded random CDMs; the limits are
  deduplicated. It finds the *stable* fixed points of the iteration.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from minlqg_env.mfg.best_response import BestResponse, best_response, require_assumption1
from minlqg_env.mfg.errors import ConvergenceError
from minlqg_env.mfg.fokker_planck import FP_CELLS_PER_WIDTH, FP_STEPS, solve_fokker_planck
from minlqg_env.mfg.mean_path import MeanPath, mean_path, validate_cdm
from minlqg_env.mfg.particles import simulate_particles
from minlqg_env.params import MinLQGParams

__all__ = ["Equilibrium", "choice_map", "find_equilibria", "solve_equilibrium", "METHODS"]

METHODS = ("fokker-planck", "particles")

PARTICLES = 20_000
PARTICLE_STEPS = 200


def _method(params: MinLQGParams, method: str | None) -> str:
    if method is None:
        return "fokker-planck" if params.n == 1 else "particles"
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS} (or None for the default), got {method!r}")
    if method == "fokker-planck" and params.n != 1:
        raise ValueError(f"method='fokker-planck' needs scalar states (n = 1); this game has n = {params.n}: "
                         "use method='particles'")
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
) -> np.ndarray:
    """``F(Lambda)`` of `(finit_ope)`: a (k, l) row-stochastic matrix.

    Parameters
    ----------
    params : MinLQGParams
    cdm : (k, l) row-stochastic array (a flat vector of l probabilities when k = 1)
    method : "fokker-planck" (n = 1 only; default there) or "particles" (default for n > 1)
    n_steps : time steps of the method (default 200 for both)
    cells_per_width : Fokker-Planck grid resolution (see :mod:`.fokker_planck`)
    n_particles, seed : particle method only; the same seed gives the same F
    """
    lam = validate_cdm(params, cdm)
    method = _method(params, method)
    _check_assumptions(params)
    path = mean_path(params, lam)
    return _choice_map_on_path(params, path, method, n_steps, cells_per_width, n_particles, seed)


def _choice_map_on_path(params, path, method, n_steps, cells_per_width, n_particles, seed) -> np.ndarray:
    out = np.empty((params.k, params.l))
    for s in range(params.k):
        br = best_response(params, path, s)
        if method == "fokker-planck":
            fp = solve_fokker_planck(br, n_steps=n_steps or FP_STEPS, cells_per_width=cells_per_width)
            row = fp.interval_probabilities(br.cells.lower, br.cells.upper)
        else:
            ps = simulate_particles(br, n_particles=n_particles, n_steps=n_steps or PARTICLE_STEPS, seed=seed + s)
            row = ps.cell_fractions(br)
        out[s] = np.clip(row, 0.0, None) / max(row.sum(), 1e-300)
    return out


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A mean-field equilibrium: a fixed point ``Lambda = F(Lambda)`` and its path ``xbar^Lambda``.

    Attributes
    ----------
    params : MinLQGParams
    cdm : (k, l) array -- ``Lambda``, the equilibrium choice distribution matrix
    residual : float -- ``max |F(Lambda) - Lambda|``
    method : str -- how F was computed
    """

    params: MinLQGParams
    cdm: np.ndarray
    residual: float
    method: str
    _brs: dict = field(default_factory=dict, repr=False, compare=False)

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
        return f"Equilibrium(cdm={cdm}, residual={self.residual:.2e}, method={self.method!r})"


def _binary_G(params, method, kwargs):
    def G(r: float) -> float:
        return float(choice_map(params, [[r, 1.0 - r]], method, **kwargs)[0, 0])

    return G


def _make(params, lam, method, kwargs) -> Equilibrium:
    lam = np.asarray(lam, dtype=float)
    res = float(np.abs(choice_map(params, lam, method, **kwargs) - lam).max())
    lam.setflags(write=False)
    return Equilibrium(params=params, cdm=lam, residual=res, method=method)


def _damped(params, lam0, method, kwargs, damping, tol, max_iter) -> tuple[np.ndarray, float]:
    lam = lam0
    res = np.inf
    for _ in range(max_iter):
        F = choice_map(params, lam, method, **kwargs)
        res = float(np.abs(F - lam).max())
        if res <= tol:
            return F, res
        lam = (1.0 - damping) * lam + damping * F
        lam = lam / lam.sum(axis=1, keepdims=True)
    return lam, res


def _default_tol(method: str, kwargs: dict) -> float:
    if method == "particles":
        # three standard errors of a fraction near 1/2
        return 3.0 * 0.5 / np.sqrt(kwargs.get("n_particles", PARTICLES))
    return 1e-6


def _sorted_unique(eqs: list[Equilibrium], dedupe: float) -> list[Equilibrium]:
    eqs = sorted(eqs, key=lambda e: tuple(e.cdm.ravel()))
    out: list[Equilibrium] = []
    for e in eqs:
        if out and np.abs(out[-1].cdm - e.cdm).max() < dedupe:
            if e.residual < out[-1].residual:
                out[-1] = e
            continue
        out.append(e)
    return out


def find_equilibria(
    params: MinLQGParams,
    method: str | None = None,
    *,
    n_scan: int = 11,
    tol: float | None = None,
    n_random: int = 4,
    damping: float = 0.5,
    max_iter: int = 200,
    seed: int = 0,
    **map_kwargs,
) -> list[Equilibrium]:
    """All equilibria the search finds, deduplicated and sorted (lexicographically by ``Lambda``).

    Parameters
    ----------
    method : see :func:`choice_map`
    n_scan : number of scan points of [0, 1] (k = 1, l = 2)
    tol : tolerance on the fixed point (``|r - r*|`` for the scan; ``max |F - Lambda|`` otherwise).
        Default: 1e-6 with Fokker-Planck, three standard errors with particles.
    n_random, damping, max_iter, seed : the damped iteration of the general case
    **map_kwargs : passed to :func:`choice_map` (``n_steps``, ``cells_per_width``, ``n_particles``)

    Raises
    ------
    ConvergenceError
        If no start of the damped iteration converged.
    """
    method = _method(params, method)
    _check_assumptions(params)
    mean_path(params, np.full((params.k, params.l), 1.0 / params.l))  # Assumption 2 fails early, clearly
    kw = dict(map_kwargs)
    tol = _default_tol(method, kw) if tol is None else float(tol)
    if params.l == 1:
        return [_make(params, np.ones((params.k, 1)), method, kw)]
    if params.k == 1 and params.l == 2:
        if int(n_scan) != n_scan or n_scan < 2:
            raise ValueError(f"n_scan must be an integer >= 2, got {n_scan!r}")
        G = _binary_G(params, method, kw)
        rs = np.linspace(0.0, 1.0, int(n_scan))
        f = np.array([G(r) - r for r in rs])
        roots = [rs[i] for i in range(len(rs)) if f[i] == 0.0]
        for i in range(len(rs) - 1):
            if f[i] * f[i + 1] < 0:
                roots.append(brentq(lambda r: G(r) - r, rs[i], rs[i + 1], xtol=tol))
        eqs = [_make(params, [[r, 1.0 - r]], method, kw) for r in roots]
        return _sorted_unique(eqs, dedupe=max(10 * tol, 1e-5))
    rng = np.random.default_rng(seed)
    k, l = params.k, params.l
    starts = [np.full((k, l), 1.0 / l)] + [np.tile(np.eye(l)[j], (k, 1)) for j in range(l)]
    starts += [rng.dirichlet(np.ones(l), size=k) for _ in range(n_random)]
    found, best = [], np.inf
    for lam0 in starts:
        lam, res = _damped(params, lam0, method, kw, damping, tol, max_iter)
        best = min(best, res)
        if res <= tol:
            lam.setflags(write=False)
            found.append(Equilibrium(params=params, cdm=lam, residual=res, method=method))
    if not found:
        raise ConvergenceError(
            f"the damped fixed-point iteration did not converge from any of {len(starts)} starts in {max_iter} "
            f"iterations: best residual max|F(L) - L| = {best:.3g} > tol = {tol:.3g}. Try a smaller damping, "
            "more iterations or a looser tol.",
            residual=best,
        )
    return _sorted_unique(found, dedupe=max(10 * tol, 1e-3))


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

    Which one: for k = 1, l = 2, the root of ``G(r) - r`` that Brent's method finds on [0, 1]
    (the paper's bisection scheme; when there are three fixed points it may be any of them --
    use :func:`find_equilibria` for all); otherwise the limit of the damped iteration from the
    uniform CDM.

    Raises
    ------
    ConvergenceError
        If the damped iteration does not converge.
    """
    method = _method(params, method)
    _check_assumptions(params)
    kw = dict(map_kwargs)
    tol = _default_tol(method, kw) if tol is None else float(tol)
    if params.l == 1:
        return _make(params, np.ones((params.k, 1)), method, kw)
    if params.k == 1 and params.l == 2:
        G = _binary_G(params, method, kw)
        g0 = G(0.0)
        if g0 == 0.0:
            r = 0.0
        else:
            g1 = G(1.0)
            r = 1.0 if g1 == 1.0 else brentq(lambda r: G(r) - r, 0.0, 1.0, xtol=tol)
        return _make(params, [[r, 1.0 - r]], method, kw)
    lam0 = np.full((params.k, params.l), 1.0 / params.l)
    lam, res = _damped(params, lam0, method, kw, damping, tol, max_iter)
    if res > tol:
        raise ConvergenceError(
            f"the damped fixed-point iteration from the uniform CDM did not converge in {max_iter} iterations: "
            f"residual max|F(L) - L| = {res:.3g} > tol = {tol:.3g}. Try find_equilibria (several starts), "
            "a smaller damping or more iterations.",
            residual=res,
        )
    lam.setflags(write=False)
    return Equilibrium(params=params, cdm=lam, residual=res, method=method)
