"""Exact discrete-time dynamics and costs of the Min-LQG game, vectorised over agents.

Pure functions and one small immutable class; no environment and no solver here.

Over a step of length ``dt`` with the control held constant (zero-order hold), the SDE
``dx = (A x + B u) dt + sigma dw`` `(agents_dyn)` is solved exactly by

.. math::

    x_{t+dt} = e^{A dt} x_t + \\Big(\\int_0^{dt} e^{As} ds\\Big) B u_t + \\xi_t,\\qquad
    \\xi_t \\sim N\\Big(0, \\int_0^{dt} e^{As}\\sigma\\sigma' e^{A's} ds\\Big),

with the three matrices from block matrix exponentials (Van Loan, 1978). This is not
Euler-Maruyama: the one-step law is exact for every ``dt``.

Costs follow `(agents_cost)` with the convention ``||x||^2_Q = 1/2 x'Qx``:
running ``1/2 (x - xbar)'Q(x - xbar) + 1/2 u'Ru``, terminal ``min_j 1/2 (x - p_j)'M(x - p_j)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from minlqg_env.params import AgentType, MinLQGParams
from minlqg_env.validation import positive_int, real_number

__all__ = [
    "Discretisation",
    "discretise",
    "psd_factor",
    "quadratic_form",
    "terminal_cost",
    "destination_distances",
    "PopulationDynamics",
]


@dataclass(frozen=True)
class Discretisation:
    """Exact one-step map ``x' = Ad x + Bd u + noise_factor z``, ``z ~ N(0, I_n)``."""

    dt: float
    Ad: np.ndarray
    """``e^{A dt}``, (n, n)."""
    Bd: np.ndarray
    """``int_0^dt e^{As} ds B``, (n, m)."""
    noise_cov: np.ndarray
    """``int_0^dt e^{As} sigma sigma' e^{A's} ds``, (n, n)."""
    noise_factor: np.ndarray
    """A matrix ``L`` with ``L L' = noise_cov`` (symmetric eigen-factor), (n, n)."""


def discretise(agent_type: AgentType, dt: float) -> Discretisation:
    """Zero-order-hold transition, input matrix and exact noise covariance over ``dt``.

    Van Loan's method: with ``C = [[-A, S], [0, A']] dt`` and ``S = sigma sigma'``,
    ``expm(C) = [[., G], [0, F]]`` gives ``Ad = F'`` and ``noise_cov = F' G``;
    ``expm([[A, B], [0, 0]] dt)`` gives ``Ad`` and ``Bd`` in its first block row.

    Raises a ``ValueError`` naming the parameter (A, B or sigma) and ``dt`` when one of the
    matrices is not finite (huge parameters or a huge step): such a game cannot be simulated.
    """
    dt = real_number("dt", dt, positive=True)
    A, B, sig = agent_type.A, agent_type.B, agent_type.sigma
    n, m = agent_type.n, agent_type.m
    with np.errstate(all="ignore"):
        blk = np.zeros((n + m, n + m))
        blk[:n, :n] = A
        blk[:n, n:] = B
        blk *= dt
        e = expm(blk) if np.all(np.isfinite(blk)) else np.full_like(blk, np.nan)
        Ad, Bd = e[:n, :n], e[:n, n:]
        vl = np.zeros((2 * n, 2 * n))
        vl[:n, :n] = -A
        vl[:n, n:] = sig @ sig.T
        vl[n:, n:] = A.T
        vl *= dt
        ev = expm(vl) if np.all(np.isfinite(vl)) else np.full_like(vl, np.nan)
        F = ev[n:, n:]
        G = ev[:n, n:]
        cov = F.T @ G
        cov = 0.5 * cov + 0.5 * cov.T  # not 0.5 * (cov + cov.T): the sum may overflow
        factor = psd_factor(cov) if np.all(np.isfinite(cov)) else cov
    _check_finite_step(agent_type, dt, Ad, Bd, factor)
    return Discretisation(dt=dt, Ad=Ad, Bd=Bd, noise_cov=cov, noise_factor=factor)


def _check_finite_step(agent_type: AgentType, dt: float, Ad: np.ndarray, Bd: np.ndarray, factor: np.ndarray) -> None:
    """A ``ValueError`` naming the parameter whose one-step matrix is not finite, and ``dt``.

    The inputs of the block exponentials (``A dt``, ``B dt``, ``sigma sigma' dt``) are looked at
    first: one that overflows names its parameter even if it spoils the other blocks.
    """
    A, B, sig = agent_type.A, agent_type.B, agent_type.sigma
    with np.errstate(all="ignore"):
        inputs = {"A": A * dt, "B": B * dt, "sigma": (sig @ sig.T) * dt}
    outputs = {"A": Ad, "B": Bd, "sigma": factor}
    what = {
        "A": "e^(A dt)",
        "B": "the input matrix int_0^dt e^(As) ds B",
        "sigma": "the noise covariance int_0^dt e^(As) sigma sigma' e^(A's) ds",
    }
    values = {"A": A, "B": B, "sigma": sig}
    for arrays in (inputs, outputs):
        for name, mat in arrays.items():
            if not np.all(np.isfinite(mat)):
                raise ValueError(
                    f"the game cannot be simulated with the step dt = {dt:.6g}: {what[name]} is not finite "
                    f"(max |{name}| = {float(np.max(np.abs(values[name]))):.3g}); use a smaller {name}, a shorter "
                    "horizon or more steps"
                )


def psd_factor(cov: np.ndarray) -> np.ndarray:
    """A matrix ``L`` with ``L L' = cov`` for a symmetric PSD ``cov`` (singular allowed)."""
    w, V = np.linalg.eigh(0.5 * cov + 0.5 * cov.T)  # halves first: cov + cov.T may overflow
    return V * np.sqrt(np.clip(w, 0.0, None))


def quadratic_form(v: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``1/2 v_i' W v_i`` for every row ``v_i`` of ``v`` (N, d) -> (N,)."""
    if W.shape == (1, 1):
        return 0.5 * W[0, 0] * v[:, 0] * v[:, 0]
    return 0.5 * np.einsum("ij,ij->i", v @ W, v)


def terminal_cost(x: np.ndarray, destinations: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``min_j 1/2 (x - p_j)'M(x - p_j)`` and the minimising ``j`` (M-norm Voronoi cell).

    ``x`` (N, n), ``destinations`` (l, n) -> (cost (N,), choice (N,) int). Ties go to the
    lowest index, as in the closed Voronoi cells of the paper.
    """
    costs = destination_distances(x, destinations, M)
    choice = np.argmin(costs, axis=1)
    return costs[np.arange(x.shape[0]), choice], choice


def destination_distances(x: np.ndarray, destinations: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``1/2 (x_i - p_j)'M(x_i - p_j)`` for every state and destination: the terminal costs of `(agents_cost)`.

    ``x`` (N, n), ``destinations`` (l, n), ``M`` (n, n) -> (N, l). The one copy of this formula:
    :func:`terminal_cost`, the solver's terminal values and its Voronoi cells use it.
    """
    diff = x[:, None, :] - destinations[None, :, :]  # (N, l, n)
    if M.shape == (1, 1):
        return 0.5 * M[0, 0] * diff[..., 0] ** 2
    return 0.5 * np.einsum("ijk,kl,ijl->ij", diff, M, diff)


def _discretise_type(params: MinLQGParams, s: int, dt: float) -> Discretisation:
    """:func:`discretise` of type ``s``; an error names the type when there are several."""
    try:
        return discretise(params.types[s], dt)
    except ValueError as exc:
        if params.k == 1:
            raise
        raise ValueError(f"agent type {s}: {exc}") from None


class PopulationDynamics:
    """The exact discrete dynamics and costs of N agents of k types.

    Agents of one type are contiguous (``params.type_counts``), so every operation is one
    numpy expression per type, never a loop over agents.

    Parameters
    ----------
    params : MinLQGParams
    n_agents : int
    dt : float
    """

    def __init__(self, params: MinLQGParams, n_agents: int, dt: float) -> None:
        self.params = params
        self.n_agents = positive_int("n_agents", n_agents)
        self.dt = real_number("dt", dt, positive=True)
        counts = params.type_counts(self.n_agents)
        bounds = np.concatenate([[0], np.cumsum(counts)])
        self.type_slices: tuple[slice, ...] = tuple(
            slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)
        )
        self.type_index = np.repeat(np.arange(params.k), counts)
        self.discretisations = tuple(_discretise_type(params, s, self.dt) for s in range(params.k))
        # Transposed copies, so a step is ``x @ AdT + u @ BdT + z @ LT`` with no transposes.
        self._ops = tuple((d.Ad.T.copy(), d.Bd.T.copy(), d.noise_factor.T.copy()) for d in self.discretisations)
        self._initial_factor = psd_factor(params.initial_cov)
        self._scalar = params.n == 1 and params.m == 1
        if self._scalar:
            self._coef = tuple(
                (float(d.Ad[0, 0]), float(d.Bd[0, 0]), float(d.noise_factor[0, 0])) for d in self.discretisations
            )
            self._cost_coef = tuple((0.5 * float(t.Q[0, 0]), 0.5 * float(t.R[0, 0])) for t in params.types)

    def sample_initial(self, rng: np.random.Generator, n_agents: int | None = None) -> np.ndarray:
        """Draw ``x_i(0) ~ N(initial_mean, initial_cov)`` i.i.d., (N, n)."""
        n_agents = self.n_agents if n_agents is None else n_agents
        z = rng.standard_normal((n_agents, self.params.n))
        return self.params.initial_mean + z @ self._initial_factor.T

    def step(self, x: np.ndarray, u: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """Next states ``Ad x + Bd u + L z`` for states (N, n), controls (N, m), normals z (N, n): a new array."""
        return self._step(x, u, noise, None)

    def _step(self, x: np.ndarray, u: np.ndarray, noise: np.ndarray, scratch: np.ndarray | None) -> np.ndarray:
        """:meth:`step`; ``scratch``, the owner's (N, n) float64 buffer (or None), holds the scalar game's
        products: fewer fresh arrays per step (large ones are what the allocator returns to the system
        and faults back in)."""
        if self._scalar and len(self._coef) == 1:  # one fresh array, the rest in place
            a, b, s = self._coef[0]
            out = np.multiply(noise, s)
            out += np.multiply(x, a, out=scratch)
            out += np.multiply(u, b, out=scratch)
            return out
        out = np.empty_like(x)
        for sl, (AdT, BdT, LT) in zip(self.type_slices, self._ops, strict=True):
            out[sl] = x[sl] @ AdT + u[sl] @ BdT + noise[sl] @ LT
        return out

    def running_cost_parts(self, x: np.ndarray, xbar: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """State part ``1/2 (x - xbar)'Q(x - xbar)`` and control part ``1/2 u'Ru``, each (N,), new arrays."""
        return self._running_cost_parts(x, xbar, u, None)

    def _running_cost_parts(
        self, x: np.ndarray, xbar: np.ndarray, u: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`running_cost_parts`, written into ``out`` (the owner's two distinct (N,) float64 buffers) if given."""
        state, control = (np.empty(x.shape[0]), np.empty(x.shape[0])) if out is None else out
        if self._scalar and len(self._coef) == 1:  # one scalar type: in place
            q, r = self._cost_coef[0]
            np.subtract(x[:, 0], xbar[0], out=state)
            state *= state
            state *= q
            np.multiply(u[:, 0], u[:, 0], out=control)
            control *= r
            return state, control
        d = x - xbar
        for sl, t in zip(self.type_slices, self.params.types, strict=True):
            state[sl] = quadratic_form(d[sl], t.Q)
            control[sl] = quadratic_form(u[sl], t.R)
        return state, control

    def terminal_cost(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Terminal cost (N,) and chosen destination index (N,) of every agent, per type's M."""
        cost = np.empty(x.shape[0])
        choice = np.empty(x.shape[0], dtype=np.int64)
        for sl, t in zip(self.type_slices, self.params.types, strict=True):
            cost[sl], choice[sl] = terminal_cost(x[sl], self.params.destinations, t.M)
        return cost, choice
