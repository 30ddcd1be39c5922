"""Particle approximation of a best-responding population (any n): the law behind `(finit_ope)`.

``n_particles`` independent copies of ``dx = (A x + B u*(t, x)) dt + sigma dw`` from the initial
law, stepped with the exact zero-order-hold discretisation of :mod:`minlqg_env.dynamics` (the
control is held at ``u*(t_k, x_k)`` over each of ``n_steps`` steps). The choice probabilities are
the fractions of particles in each M-norm Voronoi cell at T: a Monte Carlo estimate with standard
error ``sqrt(F (1 - F) / n_particles)``, plus an O(dt) time-discretisation bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from minlqg_env.dynamics import discretise, psd_factor
from minlqg_env.mfg.best_response import BestResponse
from minlqg_env.mfg.tables import snapshot_steps

__all__ = ["ParticleSolution", "simulate_particles"]


@dataclass(frozen=True)
class ParticleSolution:
    """Particle states at the grid times ``times``: 0, T and those nearest to the requested snapshots."""

    times: np.ndarray
    states: np.ndarray
    """(len(times), n_particles, n)."""

    def cell_fractions(self, br: BestResponse) -> np.ndarray:
        """Fraction of particles in each Voronoi cell at T, (l,)."""
        cells = br.cells.cell_of(self.states[-1])
        return np.bincount(cells, minlength=br.l) / cells.size


def simulate_particles(
    br: BestResponse,
    n_particles: int = 20_000,
    n_steps: int = 400,
    seed: int | np.random.Generator | None = 0,
    snapshot_times: tuple[float, ...] = (),
) -> ParticleSolution:
    """Simulate particles of the type of ``br`` under its best response ``u*`` (seeded)."""
    for name, v in (("n_particles", n_particles), ("n_steps", n_steps)):
        if int(v) != v or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    rng = np.random.default_rng(seed)
    p = br.params
    T = p.horizon
    dt = T / n_steps
    disc = discretise(br.agent_type, dt)
    x = p.initial_mean + rng.standard_normal((n_particles, p.n)) @ psd_factor(p.initial_cov).T
    snap_steps = snapshot_steps((0.0, T, *snapshot_times), T, n_steps)
    times, snaps = [], []
    if 0 in snap_steps:
        times.append(0.0)
        snaps.append(x.copy())
    AdT, BdT, LT = disc.Ad.T, disc.Bd.T, disc.noise_factor.T
    for k in range(n_steps):
        u = br.control(k * dt, x)
        x = x @ AdT + u @ BdT + rng.standard_normal(x.shape) @ LT
        if k + 1 in snap_steps:
            times.append((k + 1) * dt)
            snaps.append(x.copy())
    return ParticleSolution(times=np.array(times), states=np.array(snaps))
