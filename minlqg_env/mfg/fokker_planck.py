"""The Fokker-Planck equation of a best-responding population, for scalar states (n = 1).

`(FP-eq)`: the density ``p(t, x)`` of ``dx = (A x + B u*(t, x)) dt + sigma dw`` solves

.. math:: \\partial_t p = -\\partial_x(\\mu p) + \\tfrac{\\sigma^2}{2}\\partial_x^2 p,\\qquad
          \\mu(t, x) = A x + B u^*(t, x),\\quad p(0, .) = N(m_0, s_0^2).

Scheme (finite volumes on a uniform cell grid, zero-flux walls):

* Scharfetter-Gummel (exponentially fitted, Chang-Cooper type) fluxes
  ``F_{i+1/2} = (D/h)[B(-w) p_i - B(w) p_{i+1}]``, ``w = mu_{i+1/2} h / D``, ``D = sigma^2/2``,
  ``B(z) = z/(e^z - 1)``: exact for a locally constant drift, upwind when drift dominates;
* implicit Euler in time with the drift frozen at the midpoint of each step, so every step
  solves ``(I - dt L) p^{n+1} = p^n`` with ``I - dt L`` an M-matrix whose columns sum to one:
  **mass is conserved to round-off and the density stays non-negative** for every dt.

The grid follows the actual spread of the law. Under ``u*`` `(optimal-crt-exp)` the drift is

.. math:: \\mu(t, x) = (A - S\\Pi(t))\\,x - S\\textstyle\\sum_j w_j(t, x)\\,\\beta_j(t),\\qquad S = B^2/R,

with weights ``w_j >= 0`` summing to one, so the affine term lies between ``c_lo(t)`` and
``c_hi(t)``, the smallest and the largest of the ``-S beta_j(t)``. Driven by the same noise, the
state therefore stays between the solutions of the linear closed loops
``dx = ((A - S Pi) x + c_lo/hi) dt + sigma dw`` from the same initial state (a pathwise
comparison): Gaussians with means ``m_lo(t) <= m_hi(t)``
(``m' = (A - S Pi) m + c``, ``m(0) = m_0``) and the common closed-loop variance ``v(t)``
(Lyapunov: ``v' = 2 (A - S Pi) v + sigma^2``, ``v(0) = s_0^2``). The grid spans

.. math:: \\big[\\min_t\\,(m_{lo}(t) - 8\\sqrt{v(t)}),\\ \\max_t\\,(m_{hi}(t) + 8\\sqrt{v(t)})\\big],

which holds the law up to a mass ``Phi(-8) ~ 6e-16`` at every t. ``beta_j`` is affine in the
mean path, which is affine in the CDM ``Lambda``; for a mean-field path ``xbar^Lambda`` the
bounds are taken over *every* CDM (at the vertices of the simplices), so the grid is the same for
all ``Lambda`` and ``F`` has no jumps from grid changes; for any other posited path they are the
path's own. The spacing resolves the narrowest density, ``h = min_t sqrt(v(t)) / cells_per_width``
(default 6 cells; for a point-mass initial law the minimum is over ``t >= T/200``), and the edges
lie on the lattice ``h Z``. The linear ODEs are solved with an exponential integrator on the time
grid of :mod:`.tables`. (The bound is for the exact law; the scheme's numerical diffusion may carry
a little mass further, which the zero-flux walls keep.) A point-mass initial law is shared by the
two nearest cell centres, so its mean is exact. Time steps are uniform (``n_steps``, default 200); the error is first
order in ``dt`` and second order in ``h`` (see the tests for the measured convergence).

Before allocating, :func:`fokker_planck_cost` estimates the peak memory and the time of the solve
(:mod:`.budget`); ``u*`` is evaluated on the faces in chunks of time steps, so the peak memory is
bounded, and a solve over ``max_memory`` or ``max_time`` raises
:class:`~minlqg_env.mfg.errors.BudgetError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import dgtsv
from scipy.special import ndtr

from minlqg_env.mfg.best_response import BestResponse, best_response
from minlqg_env.mfg.budget import MAX_MEMORY, MAX_TIME, Cost, check_budget, progress_bar
from minlqg_env.mfg.errors import BudgetError
from minlqg_env.mfg.mean_path import mean_path
from minlqg_env.mfg.riccati import tracking_riccati
from minlqg_env.mfg.tables import snapshot_steps
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import positive_int, real_number

__all__ = [
    "FokkerPlanckSolution",
    "FokkerPlanckDomain",
    "solve_fokker_planck",
    "fokker_planck_domain",
    "fokker_planck_grid",
    "fokker_planck_cost",
    "FP_STEPS",
    "FP_CELLS_PER_WIDTH",
    "ENVELOPE_SDS",
]

FP_STEPS = 200
FP_CELLS_PER_WIDTH = 6.0
ENVELOPE_SDS = 8.0
"""Standard deviations of margin around the linear closed-loop means."""
CHUNK_POINTS = 2**18
"""Face-time points of ``u*`` evaluated at once (the chunk of time steps is this over the faces)."""
# The cost model, measured on the development machine (one core, tracemalloc and CPU time): per face
# and time step, the evaluation of u* (control_table) with the drift arrays; l = 2 has a faster path.
_BYTES_PER_CELL = 8.0 * 16  # mass, edges, faces, the tridiagonal system, the initial CDF
_OVERHEAD_S = 0.02  # the envelope and the grid
_STEP_OVERHEAD_S = 2e-4


def _bytes_per_point(l: int) -> float:
    return 96.0 if l <= 2 else 100.0 * l


def _ns_per_point(l: int) -> float:
    return 200.0 if l <= 2 else 160.0 * l


def _bernoulli(z: np.ndarray) -> np.ndarray:
    """``z / (e^z - 1)`` with ``B(0) = 1``, safe for large |z|."""
    out = np.ones_like(z)
    small = np.abs(z) < 1e-8
    big = z > 700.0
    mid = ~(small | big)
    out[mid] = z[mid] / np.expm1(z[mid])
    out[big] = z[big] * np.exp(-z[big])
    out[small] = 1.0 - 0.5 * z[small]
    return out


@dataclass(frozen=True)
class FokkerPlanckSolution:
    """Cell masses of the density on a uniform grid at a few times.

    ``masses[i, c]`` is the probability of cell c (edges ``edges[c], edges[c+1]``) at ``times[i]``;
    ``times`` are grid times: always 0, T/2 and T, and the grid times nearest to the requested
    snapshot times (see :func:`~minlqg_env.mfg.tables.snapshot_steps`).
    """

    edges: np.ndarray
    times: np.ndarray
    masses: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    def density(self, i: int) -> np.ndarray:
        """Density values (mass / h) at ``times[i]`` on the cell centres."""
        return self.masses[i] / np.diff(self.edges)

    def interval_probabilities(self, lower: np.ndarray, upper: np.ndarray, i: int = -1) -> np.ndarray:
        """Probability of each interval ``[lower_j, upper_j]`` at ``times[i]``, the density taken
        constant inside each cell."""
        cdf = np.concatenate([[0.0], np.cumsum(self.masses[i])])

        def cdf_at(x: np.ndarray) -> np.ndarray:
            return np.interp(x, self.edges, cdf)

        return cdf_at(upper) - cdf_at(lower)


@dataclass(frozen=True)
class FokkerPlanckDomain:
    """The cell grid of a Fokker-Planck solve, before it is allocated (see the module docstring).

    Edges ``h * (first + c)``, ``c = 0 .. n_cells``; ``lower``, ``upper``: the envelope
    ``min_t (m_lo - 8 sd)``, ``max_t (m_hi + 8 sd)``; ``narrowest``: ``min_t sd``. ``n_cells`` is a
    float (it may be astronomically large, or inf when the law overflows).
    """

    first: float
    h: float
    n_cells: float
    lower: float
    upper: float
    narrowest: float

    def edges(self) -> np.ndarray:
        return self.h * (self.first + np.arange(int(self.n_cells) + 1, dtype=float))


def _phi(z: np.ndarray) -> np.ndarray:
    """``(e^z - 1) / z``, 1 at 0."""
    out = np.ones_like(z)
    nz = z != 0.0
    with np.errstate(over="ignore"):
        out[nz] = np.expm1(z[nz]) / z[nz]
    return out


def _linear_envelope(
    grid: np.ndarray, a: np.ndarray, c_lo: np.ndarray, c_hi: np.ndarray, sigma: float, m0: float, s0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Means ``m_lo, m_hi`` of ``m' = a m + c`` from ``m0`` and the variance of ``v' = 2 a v + sigma^2``
    from ``s0^2``, on ``grid``: an exponential integrator with the interval averages of a and c."""
    dt = np.diff(grid)
    z = 0.5 * (a[1:] + a[:-1]) * dt
    with np.errstate(over="ignore", invalid="ignore"):
        e1, e2 = np.exp(z), np.exp(2.0 * z)
        f_lo = dt * _phi(z) * 0.5 * (c_lo[1:] + c_lo[:-1])
        f_hi = dt * _phi(z) * 0.5 * (c_hi[1:] + c_hi[:-1])
        f_v = sigma * sigma * dt * _phi(2.0 * z)
    out = np.empty((3, grid.size))
    m_lo, m_hi, v = m0, m0, s0 * s0
    out[:, 0] = m_lo, m_hi, v
    with np.errstate(over="ignore", invalid="ignore"):
        for i, (g1, g2, fl, fh, fv) in enumerate(
            zip(e1.tolist(), e2.tolist(), f_lo.tolist(), f_hi.tolist(), f_v.tolist(), strict=True)
        ):
            m_lo, m_hi, v = g1 * m_lo + fl, g1 * m_hi + fh, g2 * v + fv
            out[:, i + 1] = m_lo, m_hi, v
    return out[0], out[1], out[2]


def _affine_terms(params: MinLQGParams, type_index: int, path: object, grid: np.ndarray) -> np.ndarray:
    """``-S beta_j(t)`` (len(grid), l): the affine drift terms of the single-destination controls."""
    br = best_response(params, path, type_index)
    return -float(br.agent_type.BRinvBt[0, 0]) * br.coefficients(grid)["beta"][:, :, 0]


@lru_cache(maxsize=64)
def _cdm_drift_bounds(params: MinLQGParams, type_index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``min_j`` and ``max_j`` of ``-S beta_j(t)`` over every CDM, on the grid of the type's tables.

    ``beta_j`` is affine in ``Lambda``, whose rows range over simplices: the extremes are the terms
    at ``Lambda_0`` (every row on destination 0) plus, per row, the most negative / positive change
    when that row moves to another vertex -- ``1 + k (l - 1)`` best responses.
    """
    k, l = params.k, params.l
    grid = tracking_riccati(params.types[type_index], params.horizon).grid
    lam0 = np.zeros((k, l))
    lam0[:, 0] = 1.0
    base = _affine_terms(params, type_index, mean_path(params, lam0), grid)
    lo, hi = base.copy(), base.copy()
    for r in range(k):
        d_lo, d_hi = np.zeros_like(base), np.zeros_like(base)
        for i in range(1, l):
            lam = lam0.copy()
            lam[r] = np.eye(l)[i]
            d = _affine_terms(params, type_index, mean_path(params, lam), grid) - base
            np.minimum(d_lo, d, out=d_lo)
            np.maximum(d_hi, d, out=d_hi)
        lo += d_lo
        hi += d_hi
    return grid, lo.min(axis=1), hi.max(axis=1)


def _drift_bounds(br: BestResponse) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(grid, c_lo, c_hi)`` for ``br``: over every CDM for a mean-field path, else its own."""
    if br.mean_path.cdm is not None:
        return _cdm_drift_bounds(br.params, br.type_index)
    grid = br.riccati.grid  # the grid of the CDM bounds: the spacing never depends on the path
    c = -float(br.agent_type.BRinvBt[0, 0]) * br.coefficients(grid)["beta"][:, :, 0]
    return grid, c.min(axis=1), c.max(axis=1)


def fokker_planck_domain(br: BestResponse, cells_per_width: float = FP_CELLS_PER_WIDTH) -> FokkerPlanckDomain:
    """The grid of the type of ``br``, from the envelope of its law (see the module docstring); cheap."""
    cpw = real_number("cells_per_width", cells_per_width, positive=True)
    p, t = br.params, br.agent_type
    grid, c_lo, c_hi = _drift_bounds(br)
    a = float(t.A[0, 0]) - float(t.BRinvBt[0, 0]) * br.coefficients(grid)["Pi"][:, 0, 0]
    m0, s0 = float(p.initial_mean[0]), float(np.sqrt(p.initial_cov[0, 0]))
    m_lo, m_hi, var = _linear_envelope(grid, a, c_lo, c_hi, float(t.sigma[0, 0]), m0, s0)
    sd = np.sqrt(np.clip(var, 0.0, None))
    lower = float(np.min(m_lo - ENVELOPE_SDS * sd))
    upper = float(np.max(m_hi + ENVELOPE_SDS * sd))
    narrowest = float(sd[grid >= (0.0 if s0 > 0 else br.horizon / FP_STEPS)].min())
    h = narrowest / cpw
    if not (np.isfinite(lower) and np.isfinite(upper) and h > 0 and np.isfinite(h)):
        return FokkerPlanckDomain(first=0.0, h=h, n_cells=np.inf, lower=lower, upper=upper, narrowest=narrowest)
    first = np.floor(lower / h) - 1.0  # one spare cell each side, edges on the lattice h Z
    return FokkerPlanckDomain(
        first=float(first),
        h=h,
        n_cells=float(np.ceil(upper / h) + 1.0 - first),
        lower=lower,
        upper=upper,
        narrowest=narrowest,
    )


def fokker_planck_grid(br: BestResponse, cells_per_width: float = FP_CELLS_PER_WIDTH) -> np.ndarray:
    """The cell edges for the type of ``br`` (see :func:`fokker_planck_domain`).

    Raises
    ------
    BudgetError
        If the edges alone would take more than ``MAX_MEMORY`` bytes.
    """
    domain = fokker_planck_domain(br, cells_per_width)
    if not 8.0 * (domain.n_cells + 1) <= MAX_MEMORY:
        raise BudgetError(
            f"the Fokker-Planck grid would have {domain.n_cells:.3g} cells (spacing {domain.h:.3g} "
            f"on [{domain.lower:.6g}, {domain.upper:.6g}]): use a smaller cells_per_width= or the "
            'particle method (method="particles")'
        )
    return domain.edges()


def _plan(domain: FokkerPlanckDomain, n_steps: int, l: int, n_snapshots: int, max_memory: float) -> tuple[Cost, int]:
    """The estimated cost of a solve and its chunk of time steps (the largest within budget)."""
    cells = domain.n_cells
    if not np.isfinite(cells):
        return Cost("Fokker-Planck", memory=np.inf, seconds=np.inf, sizes="an unbounded grid (the law overflows)"), 1
    faces = max(cells - 1.0, 1.0)
    per_point = _bytes_per_point(l)
    fixed = cells * (_BYTES_PER_CELL + 8.0 * n_snapshots)
    chunk = int(min(n_steps, max(1.0, CHUNK_POINTS // faces)))
    if fixed + chunk * faces * per_point > max_memory:  # smaller chunks, down to one step
        chunk = int(max(1.0, min(chunk, (max_memory - fixed) // (faces * per_point))))
    memory = fixed + chunk * faces * per_point
    seconds = _OVERHEAD_S + n_steps * (_STEP_OVERHEAD_S + 1e-9 * cells * _ns_per_point(l))
    sizes = f"{cells:,.0f} cells x {n_steps} steps x {l} destinations"
    return Cost("Fokker-Planck", memory=float(memory), seconds=float(seconds), sizes=sizes), chunk


def fokker_planck_cost(
    br: BestResponse,
    n_steps: int = FP_STEPS,
    cells_per_width: float = FP_CELLS_PER_WIDTH,
    snapshot_times: tuple[float, ...] = (),
    *,
    max_memory: float = MAX_MEMORY,
) -> Cost:
    """The estimated peak memory and time of :func:`solve_fokker_planck` with these arguments."""
    n_steps = positive_int("n_steps", n_steps)
    T = br.horizon
    snaps = snapshot_steps((0.0, 0.5 * T, T, *snapshot_times), T, n_steps)
    return _plan(fokker_planck_domain(br, cells_per_width), n_steps, br.l, len(snaps), max_memory)[0]


def _over_budget(
    why: str, domain: FokkerPlanckDomain, cost: Cost, cpw: float, max_memory: float, max_time: float
) -> BudgetError:
    fit = min(max_memory / cost.memory, max_time / cost.seconds)
    hint = f"cells_per_width={cpw * fit:.3g} or less" if fit * cpw > 0.5 else "a coarser cells_per_width="
    return BudgetError(
        f"{why} (spacing {domain.h:.3g} on [{domain.lower:.6g}, {domain.upper:.6g}]). Raise the budget "
        f"(max_memory=, max_time=), coarsen the solve ({hint}, or fewer n_steps=) or use the particle method "
        '(method="particles").'
    )


def solve_fokker_planck(
    br: BestResponse,
    n_steps: int = FP_STEPS,
    cells_per_width: float = FP_CELLS_PER_WIDTH,
    snapshot_times: tuple[float, ...] = (),
    *,
    max_memory: float = MAX_MEMORY,
    max_time: float = MAX_TIME,
    progress: bool | None = None,
) -> FokkerPlanckSolution:
    """Propagate the initial law under ``u*`` of ``br`` from 0 to T `(FP-eq)`; n = 1 only.

    Parameters
    ----------
    br : the best response whose population is propagated
    n_steps : uniform time steps (positive integer)
    cells_per_width : cells per narrowest standard deviation of the law (positive)
    snapshot_times : extra times to keep (the nearest grid times are kept)
    max_memory, max_time : the budget (bytes; estimated seconds), see :mod:`.budget`
    progress : a tqdm bar over the steps: True, False, or None (only for solves over a few seconds)

    Raises
    ------
    BudgetError
        If the estimated memory or time is over budget (before anything large is allocated).
    """
    if br.n != 1:
        raise ValueError(f"the Fokker-Planck method is for scalar states (n = 1), this game has n = {br.n}")
    n_steps = positive_int("n_steps", n_steps)
    cpw = real_number("cells_per_width", cells_per_width, positive=True)
    max_memory, max_time = check_budget(max_memory, max_time)
    T = br.horizon
    snap_steps = snapshot_steps((0.0, 0.5 * T, T, *snapshot_times), T, n_steps)
    domain = fokker_planck_domain(br, cpw)
    cost, chunk = _plan(domain, n_steps, br.l, len(snap_steps), max_memory)
    why = cost.excess(max_memory, max_time)
    if why:
        raise _over_budget(why, domain, cost, cpw, max_memory, max_time)
    bar = progress_bar(n_steps, progress, cost.seconds, "Fokker-Planck")
    try:
        return _propagate(br, domain, n_steps, chunk, snap_steps, bar)
    finally:
        if bar is not None:
            bar.close()


def _initial_masses(edges: np.ndarray, m0: float, s0: float) -> np.ndarray:
    """Cell masses of ``N(m0, s0^2)``; for ``s0 = 0`` the point mass is shared by the two nearest cell
    centres (linearly, so that the mean is exactly ``m0``)."""
    if s0 > 0:
        mass = np.diff(ndtr((edges - m0) / s0))
        return mass / mass.sum()
    mass = np.zeros(edges.size - 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    u = np.clip((m0 - centres[0]) / (centres[1] - centres[0]), 0.0, mass.size - 1.0)
    j = min(int(np.floor(u)), mass.size - 2)
    mass[j], mass[j + 1] = 1.0 - (u - j), u - j
    return mass


def _propagate(
    br: BestResponse, domain: FokkerPlanckDomain, n_steps: int, chunk: int, snap_steps: set[int], bar: object
) -> FokkerPlanckSolution:
    """The implicit Scharfetter-Gummel steps, ``u*`` evaluated on the faces ``chunk`` steps at a time."""
    p, t = br.params, br.agent_type
    T = p.horizon
    a, b, s = (float(v[0, 0]) for v in (t.A, t.B, t.sigma))
    D = 0.5 * s * s
    edges = domain.edges()
    h = domain.h
    faces = edges[1:-1]  # interior faces
    mass = _initial_masses(edges, float(p.initial_mean[0]), float(np.sqrt(p.initial_cov[0, 0])))
    dt = T / n_steps
    times, snaps = [], []
    if 0 in snap_steps:
        times.append(0.0)
        snaps.append(mass.copy())
    c = D / (h * h)
    mids = (np.arange(n_steps) + 0.5) * dt
    diag = np.ones(mass.size)
    for start in range(0, n_steps, chunk):
        stop = min(start + chunk, n_steps)
        # the drift at every face and step midpoint of the chunk, in one batched evaluation of u*
        w_all = (a * faces[None, :] + b * br.control_table(mids[start:stop], faces[:, None])[:, :, 0]) * (h / D)
        if not np.all(np.isfinite(w_all)):
            raise FloatingPointError(
                f"the drift A x + B u*(t, x) is not finite on the Fokker-Planck grid between "
                f"t = {mids[start]:.6g} and {mids[stop - 1]:.6g}: the best response overflowed"
            )
        bp_all = (dt * c) * _bernoulli(w_all)  # dt c B(w): weight of p_{i+1} in F_{i+1/2}
        bm_all = (dt * c) * _bernoulli(-w_all)  # dt c B(-w): weight of p_i
        for step in range(start, stop):
            bp, bm = bp_all[step - start], bm_all[step - start]
            # (I - dt L) p^{n+1} = p^n with, in row i,
            # (L p)_i = c [B(w_{i+1/2}) p_{i+1} - B(-w_{i+1/2}) p_i + B(-w_{i-1/2}) p_{i-1} - B(w_{i-1/2}) p_i]
            diag[:] = 1.0
            diag[:-1] += bm
            diag[1:] += bp
            _, _, _, mass, info = dgtsv(-bm, diag, -bp, mass, overwrite_b=True)
            if info != 0:
                raise RuntimeError(f"the implicit Fokker-Planck step {step} failed (LAPACK dgtsv info = {info})")
            if step + 1 in snap_steps:
                times.append((step + 1) * dt)
                snaps.append(mass.copy())
            if bar is not None:
                bar.update(1)
    return FokkerPlanckSolution(edges=edges, times=np.array(times), masses=np.array(snaps))
