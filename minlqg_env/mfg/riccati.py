"""The Riccati equations of the Min-LQG game, solved once with dense output.

Two equations, not to be confused (docs/model.md, "1. Conventions" and "3. The best response"):

* ``Pi`` (capital), the symmetric Riccati of one agent's LQG tracking problem `(pi-beta-delta)`:

  .. math:: \\dot\\Pi = \\Pi S \\Pi - A'\\Pi - \\Pi A - Q,\\quad \\Pi(T) = M,\\qquad S = BR^{-1}B'.

  :class:`TrackingRiccati` also carries what depends only on ``Pi``: the transition matrix
  ``Psi(t) = alpha(T, t)`` of the closed loop ``A - S Pi`` (`(eq: definition of alpha)`), and the
  terminal covariance ``Sigma_t = int_t^T Psi sigma sigma' Psi' dtau`` of `(g1_g2 bis)`.
  ``Psi`` decays like ``exp(-int_t^T |A - S Pi|)`` and underflows in long, strongly stable games, so
  it is carried in scaled form, ``Psi = exp(ell) Psi_hat`` with

  .. math:: \\dot\\ell = -c,\\quad \\dot{\\hat\\Psi} = -\\hat\\Psi\\,(A - S\\Pi - c I),\\qquad
            c = \\mathrm{Tr}(A - S\\Pi)/n,\\quad \\ell(T) = 0,\\ \\hat\\Psi(T) = I:

  ``det Psi_hat = 1`` and for n = 1 ``Psi_hat = 1``, so the transitions ``alpha(tau, t)`` between any
  two times are available without inverting a tiny matrix (:mod:`.best_response`), and ``Psi > 0``
  for n = 1.

* ``pi`` (lower case), the nonsymmetric Riccati of the stacked mean-field equations `(aux_riccati)`:

  .. math:: \\dot\\pi = -A'\\pi - \\pi A + \\pi S \\pi - Q L,\\quad \\pi(T) = M,

  with block-diagonal ``A, S, Q, M`` over the k types and ``L = I_{nk} - 1_k \\otimes P_1``. The sign of
  ``Q L`` is the costate equation's, ``q' = -A'q - Q L Xbar`` for ``q = pi Xbar + h`` (the paper states
  ``+ Q L``, which made ``xbar^Lambda`` miss the mean of its own best responses for unequal types).
  For k = 1, ``L = 0``: ``pi`` has no Q term and is **not** ``Pi``. For k > 1 it may blow up
  before reaching 0 (Assumption 2 fails): :class:`AuxRiccati` detects that and raises
  :class:`~minlqg_env.mfg.errors.RiccatiBlowUpError` with the time.

Precision: DOP853 (explicit Runge-Kutta of order 8, 7th-order dense output) with
``rtol = 1e-10`` and ``atol = 1e-12`` times the scale of the terminal condition.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import block_diag

from minlqg_env.mfg.errors import RiccatiBlowUpError
from minlqg_env.mfg.tables import refined_grid, time_grid
from minlqg_env.params import AgentType, MinLQGParams

__all__ = ["TrackingRiccati", "AuxRiccati", "tracking_riccati", "aux_riccati", "ODE_RTOL", "ODE_ATOL", "dop853"]

ODE_RTOL = 1e-10
ODE_ATOL = 1e-12


def dop853(rhs: Callable, t_span: tuple[float, float], y0: np.ndarray, M: np.ndarray, events: Any = None) -> Any:
    """``solve_ivp`` of ``rhs`` over ``t_span`` from ``y0`` at the module's precision (see the module doc).

    DOP853 with dense output, ``rtol = ODE_RTOL`` and ``atol = ODE_ATOL * max(1, max |M|)`` (``M`` the
    terminal cost, the scale of the solution); ``events`` as in ``solve_ivp``.
    """
    atol = ODE_ATOL * max(1.0, float(np.abs(M).max()))
    return solve_ivp(rhs, t_span, y0, method="DOP853", dense_output=True, events=events, rtol=ODE_RTOL, atol=atol)


def _check(sol, what: str) -> None:
    if not sol.success:
        raise RuntimeError(f"integration of {what} failed: {sol.message}")


class TrackingRiccati:
    """``Pi(t)``, ``Psi(t) = alpha(T, t)`` and ``Sigma_t`` of one agent type on ``[0, T]``.

    The state of the backward solve is ``(Pi, ell, Psi_hat, Sigma)`` with ``Psi = exp(ell) Psi_hat``
    (see the module docstring).
    """

    def __init__(self, agent_type: AgentType, horizon: float) -> None:
        self.agent_type = agent_type
        self.horizon = float(horizon)
        A, Q, M, sig = agent_type.A, agent_type.Q, agent_type.M, agent_type.sigma
        S = agent_type.BRinvBt
        SS = sig @ sig.T
        n = agent_type.n
        self.n = n
        nn = n * n
        eye = np.eye(n)

        def rhs(_t: float, y: np.ndarray) -> np.ndarray:
            Pi = y[:nn].reshape(n, n)
            ell = y[nn]
            Psi_hat = y[nn + 1 : 2 * nn + 1].reshape(n, n)
            closed = A - S @ Pi
            c = np.trace(closed) / n
            dPi = Pi @ S @ Pi - A.T @ Pi - Pi @ A - Q  # (pi-beta-delta)
            dPsi_hat = -Psi_hat @ (closed - c * eye)  # d/dt alpha(T, t) = -alpha(T, t) closed, scaled
            dSigma = -np.exp(2.0 * ell) * (Psi_hat @ SS @ Psi_hat.T)  # d/dt int_t^T alpha sigma sigma' alpha'
            return np.concatenate([dPi.ravel(), [-c], dPsi_hat.ravel(), dSigma.ravel()])

        y_T = np.concatenate([M.ravel(), [0.0], eye.ravel(), np.zeros(nn)])
        sol = dop853(rhs, (self.horizon, 0.0), y_T, M)
        _check(sol, "the tracking Riccati equation (pi-beta-delta)")
        self._sol = sol.sol
        self._nn = nn

    @cached_property
    def grid(self) -> np.ndarray:
        """The time grid of the tables of this type (:mod:`.tables`): ``time_grid(T)``, refined so that
        every step ``h`` has ``h (|A - S Pi| + |A|) <= MAX_STEP_RATE`` (Frobenius norms; ``|A|`` for the
        time scale of the mean path). The same for every mean path; the default games need no refinement."""
        base = time_grid(self.horizon)
        closed = self.agent_type.A - self.agent_type.BRinvBt @ self.Pi(base)
        rates = np.linalg.norm(closed, axis=(1, 2)) + np.linalg.norm(self.agent_type.A)
        return refined_grid(base, rates)

    def _split(self, y: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(Pi, ell, Psi_hat, Sigma)`` from dense-output rows y (K, state); Pi and Sigma symmetrised."""
        n, nn = self.n, self._nn
        Pi = y[:, :nn].reshape(-1, n, n)
        Sig = y[:, nn * 2 + 1 :].reshape(-1, n, n)
        Psi_hat = np.ones((y.shape[0], 1, 1)) if n == 1 else y[:, nn + 1 : 2 * nn + 1].reshape(-1, n, n)
        return (0.5 * (Pi + np.swapaxes(Pi, 1, 2)), y[:, nn], Psi_hat, 0.5 * (Sig + np.swapaxes(Sig, 1, 2)))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Pi(t), Psi(t), Sigma_t)`` at a scalar time; ``Sigma_t`` symmetrised and >= 0."""
        Pi, ell, Psi_hat, Sig = (a[0] for a in self._split(self._sol(float(t))[None, :]))
        if float(t) >= self.horizon:
            Sig = np.zeros((self.n, self.n))
        return Pi, np.exp(ell) * Psi_hat, Sig

    def sample(self, grid: np.ndarray) -> dict[str, np.ndarray]:
        """``Pi, Psi, Sigma`` and their time derivatives on a grid, each (len(grid), n, n), and the
        scaled form ``Psi = exp(log_scale) Psi_hat`` (``log_scale`` (len(grid),))."""
        grid = np.asarray(grid, dtype=float)
        Pi, ell, Psi_hat, Sig = self._split(self._sol(grid).T)
        Sig[grid >= self.horizon] = 0.0
        Psi = np.exp(ell)[:, None, None] * Psi_hat
        t = self.agent_type
        A, S, Q, sig = t.A, t.BRinvBt, t.Q, t.sigma
        closed = A - S @ Pi
        return {
            "Pi": Pi,
            "Psi": Psi,
            "Sigma": Sig,
            "closed": closed,
            "log_scale": ell,
            "Psi_hat": Psi_hat,
            "dPi": Pi @ S @ Pi - A.T @ Pi - Pi @ A - Q,
            "dPsi": -Psi @ closed,
            "dSigma": -Psi @ (sig @ sig.T) @ np.swapaxes(Psi, 1, 2),
        }

    def Pi(self, t: float | np.ndarray) -> np.ndarray:
        """``Pi(t)``: (n, n) for a scalar t, (len(t), n, n) for an array."""
        t_arr = np.asarray(t, dtype=float)
        y = self._sol(t_arr.ravel())[: self._nn]
        out = np.moveaxis(y, -1, 0).reshape(-1, self.n, self.n)
        return out[0] if t_arr.ndim == 0 else out


@lru_cache(maxsize=64)
def tracking_riccati(agent_type: AgentType, horizon: float) -> TrackingRiccati:
    """Cached :class:`TrackingRiccati` (parameter objects are hashable)."""
    return TrackingRiccati(agent_type, horizon)


def stacked_matrices(params: MinLQGParams) -> dict[str, np.ndarray]:
    """Block-diagonal ``A, S = BR^{-1}B', Q, M`` over the types, ``P_1 = P_theta' (x) I_n`` and ``L``."""
    n, k = params.n, params.k
    P1 = np.kron(np.asarray(params.fractions)[None, :], np.eye(n))  # (n, nk)
    L = np.eye(n * k) - np.kron(np.ones((k, 1)), P1)
    return {
        "A": block_diag(*[t.A for t in params.types]),
        "S": block_diag(*[t.BRinvBt for t in params.types]),
        "Q": block_diag(*[t.Q for t in params.types]),
        "M": block_diag(*[t.M for t in params.types]),
        "P1": P1,
        "L": L,
    }


class AuxRiccati:
    """``pi(t)`` of `(aux_riccati)` and the co-state transition ``Xi(t)``, solved backward from T.

    With ``q = pi X + s`` in `(MF-1)`-`(MF-2)`, the offset obeys ``ds/dt = -(A' - pi S) s``, so
    ``s(t) = Xi(t) s(T)`` with

    .. math:: \\dot\\Xi = -(A' - \\pi S)\\,\\Xi,\\qquad \\Xi(T) = I.

    The paper's `(eq:r1r2)` writes ``R_1(T, t)'`` in place of ``Xi(t)``; the two are equal when
    ``pi`` is symmetric (k = 1) but not for k > 1, where ``pi`` is not. ``Xi`` is the one that
    makes ``xbar^Lambda`` solve `(MF-1)`-`(MF-2)` (checked in the tests against a BVP solver).

    Raises
    ------
    RiccatiBlowUpError
        If ``|pi|`` exceeds ``1e8 (1 + |M|)`` before t = 0 (Assumption 2 fails).
    """

    def __init__(self, params: MinLQGParams) -> None:
        mats = stacked_matrices(params)
        A, S, QL, M = mats["A"], mats["S"], mats["Q"] @ mats["L"], mats["M"]
        d = A.shape[0]
        self.dim = d
        dd = d * d
        limit = 1e8 * (1.0 + float(np.abs(M).max()))

        def rhs(_t: float, y: np.ndarray) -> np.ndarray:
            pi = y[:dd].reshape(d, d)
            Xi = y[dd:].reshape(d, d)
            dpi = -A.T @ pi - pi @ A + pi @ S @ pi - QL  # (aux_riccati)
            dXi = -(A.T - pi @ S) @ Xi
            return np.concatenate([dpi.ravel(), dXi.ravel()])

        def blow_up(_t: float, y: np.ndarray) -> float:
            return limit - np.abs(y[:dd]).max()

        blow_up.terminal = True
        y_T = np.concatenate([M.ravel(), np.eye(d).ravel()])
        sol = dop853(rhs, (params.horizon, 0.0), y_T, M, events=blow_up)
        if sol.status == 1 or (sol.t_events[0].size and sol.t_events[0][0] > 0):
            t_b = float(sol.t_events[0][0])
            raise RiccatiBlowUpError(
                f"the Riccati equation (aux_riccati) of the mean-field equations blows up at t = {t_b:.6g} "
                f"(it must exist on [0, T] = [0, {params.horizon:g}]; Assumption 2 fails). "
                "A weaker coupling Q, a shorter horizon or more similar types can restore it.",
                blow_up_time=t_b,
            )
        _check(sol, "the Riccati equation (aux_riccati)")
        self._sol = sol.sol
        self._dd = dd
        self.mats = mats

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(pi(t), Xi(t))`` at a scalar time."""
        y = self._sol(float(t))
        d, dd = self.dim, self._dd
        return y[:dd].reshape(d, d), y[dd:].reshape(d, d)


@lru_cache(maxsize=64)
def aux_riccati(params: MinLQGParams) -> AuxRiccati:
    """Cached :class:`AuxRiccati`."""
    return AuxRiccati(params)
