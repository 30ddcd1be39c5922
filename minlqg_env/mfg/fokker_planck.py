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

The grid adapts to the game: it spans the destinations and the initial law with a margin of
eight spreads ``e^{|A|T} sqrt(s_0^2 + sigma^2 T)``, and its spacing resolves the narrowest
density the problem makes, ``min(s_0, sigma / sqrt(2 B^2 M / R))``, with ``cells_per_width``
cells (default 6). Time steps are uniform (``n_steps``, default 200); the error is first order in
``dt`` and second order in ``h`` (see the tests for the measured convergence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgtsv
from scipy.special import ndtr

from minlqg_env.mfg.best_response import BestResponse
from minlqg_env.mfg.tables import snapshot_steps

__all__ = ["FokkerPlanckSolution", "solve_fokker_planck", "fokker_planck_grid", "FP_STEPS", "FP_CELLS_PER_WIDTH"]

FP_STEPS = 200
FP_CELLS_PER_WIDTH = 6.0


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


def fokker_planck_grid(br: BestResponse, cells_per_width: float = FP_CELLS_PER_WIDTH) -> np.ndarray:
    """The adaptive cell edges for the type of ``br`` (see the module docstring)."""
    p = br.params
    t = br.agent_type
    T = p.horizon
    a, b, s, r, mm = (float(v[0, 0]) for v in (t.A, t.B, t.sigma, t.R, t.M))
    s0 = float(np.sqrt(p.initial_cov[0, 0]))
    m0 = float(p.initial_mean[0])
    spread = np.exp(abs(a) * T) * np.sqrt(s0**2 + s**2 * T)
    lo = min(m0, p.destinations.min()) - 8.0 * spread
    hi = max(m0, p.destinations.max()) + 8.0 * spread
    widths = [s / np.sqrt(2.0 * b * b * mm / r)]
    if s0 > 0:
        widths.append(s0)
    h = min(widths) / cells_per_width
    n_cells = int(np.ceil((hi - lo) / h))
    return lo + h * np.arange(n_cells + 1)


def solve_fokker_planck(
    br: BestResponse,
    n_steps: int = FP_STEPS,
    cells_per_width: float = FP_CELLS_PER_WIDTH,
    snapshot_times: tuple[float, ...] = (),
) -> FokkerPlanckSolution:
    """Propagate the initial law under ``u*`` of ``br`` from 0 to T `(FP-eq)`; n = 1 only."""
    if br.n != 1:
        raise ValueError(f"the Fokker-Planck method is for scalar states (n = 1), this game has n = {br.n}")
    if int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be a positive integer, got {n_steps!r}")
    p = br.params
    t = br.agent_type
    T = p.horizon
    a, b, s = (float(v[0, 0]) for v in (t.A, t.B, t.sigma))
    D = 0.5 * s * s
    edges = fokker_planck_grid(br, cells_per_width)
    h = edges[1] - edges[0]
    faces = edges[1:-1]  # interior faces
    m0 = float(p.initial_mean[0])
    s0 = float(np.sqrt(p.initial_cov[0, 0]))
    if s0 > 0:
        mass = np.diff(ndtr((edges - m0) / s0))
    else:
        mass = np.zeros(edges.size - 1)
        mass[np.clip(np.searchsorted(edges, m0) - 1, 0, mass.size - 1)] = 1.0
    mass = mass / mass.sum()

    dt = T / n_steps
    snap_steps = snapshot_steps((0.0, 0.5 * T, T, *snapshot_times), T, n_steps)
    times, snaps = [], []
    if 0 in snap_steps:
        times.append(0.0)
        snaps.append(mass.copy())
    c = D / (h * h)
    # the drift at every face and every step midpoint, in one batched evaluation of u*
    mids = (np.arange(n_steps) + 0.5) * dt
    w_all = (a * faces[None, :] + b * br.control_table(mids, faces[:, None])[:, :, 0]) * (h / D)
    bp_all = (dt * c) * _bernoulli(w_all)  # dt c B(w): weight of p_{i+1} in F_{i+1/2}
    bm_all = (dt * c) * _bernoulli(-w_all)  # dt c B(-w): weight of p_i
    diag = np.ones(mass.size)
    for step in range(n_steps):
        bp, bm = bp_all[step], bm_all[step]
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
    return FokkerPlanckSolution(edges=edges, times=np.array(times), masses=np.array(snaps))
