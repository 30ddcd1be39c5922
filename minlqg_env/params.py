"""Parameters of the Min-LQG game, validated once and frozen.

The N-player game of Section II (`(agents_dyn)`, `(agents_cost)`) is fixed by

* k agent types, each with ``Theta_s = (A, B, sigma, Q, R, M)``  (:class:`AgentType`);
* the fraction ``alpha_s`` of agents of each type;
* the l destinations ``p_1..p_l`` (rows of an ``(l, n)`` array);
* the horizon ``T`` and the Gaussian initial law ``x_i(0) ~ N(initial_mean, initial_cov)``.

Every quadratic form carries a factor one half: ``||x||^2_Q = 1/2 x'Qx`` (SPEC section 1).

Scalars stand for multiples of the identity: ``Q=0.1`` in a 2-D game is ``0.1 I_2``.
Arrays are stored as read-only 2-D float arrays, so parameter objects are hashable and can
key caches.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from minlqg_env.validation import real_array

__all__ = ["AgentType", "MinLQGParams", "PRESETS", "preset", "TYPE_FIELDS", "GAME_FIELDS"]

TYPE_FIELDS = ("A", "B", "sigma", "Q", "R", "M")
"""The parameters of one agent type, in the constructor's order."""
GAME_FIELDS = ("types", "fractions", "destinations", "horizon", "initial_mean", "initial_cov")
"""The fields of a game, the constructor's names."""

_SYM_RTOL = 1e-10
_EIG_TOL = 1e-12
_ASSUMPTION1_RTOL = 1e-8


def _frozen_array(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _finite(name: str, value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number or array, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _square(name: str, value: Any, size: int) -> np.ndarray:
    """A scalar means ``value * I_size``; otherwise a ``(size, size)`` matrix is required."""
    arr = _finite(name, value)
    if arr.ndim == 0:
        return arr * np.eye(size)
    if arr.shape != (size, size):
        raise ValueError(f"{name} must be a scalar or a {size}x{size} matrix, got shape {arr.shape}")
    return arr


def _check_symmetric(name: str, mat: np.ndarray) -> None:
    scale = max(1.0, float(np.max(np.abs(mat))))
    if not np.allclose(mat, mat.T, rtol=0.0, atol=_SYM_RTOL * scale):
        raise ValueError(f"{name} must be symmetric, got {mat.tolist()}")


def _check_psd(name: str, mat: np.ndarray, strict: bool) -> None:
    _check_symmetric(name, mat)
    eigs = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    scale = max(1.0, float(np.max(np.abs(eigs))))
    if strict and eigs.min() <= _EIG_TOL * scale:
        raise ValueError(
            f"{name} must be symmetric positive definite; its smallest eigenvalue is {eigs.min():.3g}"
        )
    if not strict and eigs.min() < -_EIG_TOL * scale:
        raise ValueError(
            f"{name} must be symmetric positive semi-definite; its smallest eigenvalue is {eigs.min():.3g}"
        )


def _arrays_key(*arrays: np.ndarray) -> tuple:
    return tuple((a.shape, a.tobytes()) for a in arrays)


@dataclass(frozen=True, eq=False)
class AgentType:
    """Parameters ``Theta = (A, B, sigma, Q, R, M)`` of one agent type (paper Section II).

    Dynamics ``dx = (A x + B u) dt + sigma dw`` `(agents_dyn)`; running cost
    ``1/2 (x - xbar)' Q (x - xbar) + 1/2 u' R u`` and terminal cost
    ``min_j 1/2 (x(T) - p_j)' M (x(T) - p_j)`` `(agents_cost)`.

    Parameters
    ----------
    A : (n, n) array or scalar (then n = 1)
    B : (n, m) array, or scalar (then m = n and B = b I_n)
    sigma : (n, n) invertible array, or scalar (multiple of I_n)
    Q : (n, n) symmetric positive semi-definite, or scalar
    R : (m, m) symmetric positive definite, or scalar
    M : (n, n) symmetric positive definite, or scalar
    """

    A: np.ndarray
    B: np.ndarray
    sigma: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    M: np.ndarray

    def __post_init__(self) -> None:
        A = _finite("A", self.A)
        if A.ndim == 0:
            A = A.reshape(1, 1)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be a scalar or a square n x n matrix, got shape {A.shape}")
        n = A.shape[0]
        B = _finite("B", self.B)
        if B.ndim == 0:
            B = B * np.eye(n)
        elif B.ndim == 1 and n == 1:
            B = B.reshape(1, -1)
        if B.ndim != 2 or B.shape[0] != n or B.shape[1] < 1:
            raise ValueError(f"B must be a scalar or an n x m matrix with n = {n}, got shape {B.shape}")
        m = B.shape[1]
        sigma = _square("sigma", self.sigma, n)
        Q = _square("Q", self.Q, n)
        R = _square("R", self.R, m)
        M = _square("M", self.M, n)
        _check_psd("Q", Q, strict=False)
        _check_psd("R", R, strict=True)
        _check_psd("M", M, strict=True)
        svals = np.linalg.svd(sigma, compute_uv=False)
        if svals.min() <= 1e-12 * max(1.0, svals.max()):
            raise ValueError(
                "sigma must be invertible (the noise must act on every state direction); "
                f"its smallest singular value is {svals.min():.3g}"
            )
        for name, arr in (("A", A), ("B", B), ("sigma", sigma), ("Q", Q), ("R", R), ("M", M)):
            object.__setattr__(self, name, _frozen_array(arr))

    @property
    def n(self) -> int:
        """State dimension."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Control dimension."""
        return self.B.shape[1]

    @property
    def BRinvBt(self) -> np.ndarray:
        """``B R^{-1} B'``, the matrix that appears in every Riccati equation."""
        return self.B @ np.linalg.solve(self.R, self.B.T)

    def assumption1_eta(self, rtol: float = _ASSUMPTION1_RTOL) -> float | None:
        """The scalar ``eta > 0`` with ``B R^{-1} B' = eta sigma sigma'`` (Assumption 1), or None.

        Assumption 1 (`assumption_linear`) is what the Hopf-Cole closed forms of the best
        response need; it always holds when n = m = 1, with ``eta = B^2 / (R sigma^2)``.
        The environment does not need it.
        """
        brb = self.BRinvBt
        ss = self.sigma @ self.sigma.T
        eta = float(np.trace(brb) / np.trace(ss))
        if eta <= 0:
            return None
        if np.linalg.norm(brb - eta * ss) > rtol * np.linalg.norm(brb):
            return None
        return eta

    def _key(self) -> tuple:
        return _arrays_key(self.A, self.B, self.sigma, self.Q, self.R, self.M)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, AgentType) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        def fmt(a: np.ndarray) -> str:
            return f"{a.item():g}" if a.size == 1 else np.array2string(a, precision=4)

        return (
            f"AgentType(A={fmt(self.A)}, B={fmt(self.B)}, sigma={fmt(self.sigma)}, "
            f"Q={fmt(self.Q)}, R={fmt(self.R)}, M={fmt(self.M)})"
        )


@dataclass(frozen=True, eq=False)
class MinLQGParams:
    """The whole Min-LQG game: agent types, fractions, destinations, horizon, initial law.

    Parameters
    ----------
    types : AgentType or sequence of k AgentType
        All types share the state dimension n and the control dimension m.
    fractions : sequence of k floats, optional
        Population fractions ``alpha_s`` (non-negative, summing to 1). Default: equal.
    destinations : (l, n) array
        The destinations ``p_j`` as rows; for n = 1 a flat list of l numbers is accepted.
    horizon : float
        ``T > 0``.
    initial_mean : (n,) array or scalar
    initial_cov : (n, n) symmetric PSD array or scalar (a multiple of I_n)
        Agents start i.i.d. from ``N(initial_mean, initial_cov)``.
    """

    types: tuple[AgentType, ...]
    fractions: tuple[float, ...] | None = None
    destinations: np.ndarray = field(default_factory=lambda: np.array([[-10.0], [10.0]]))
    horizon: float = 2.0
    initial_mean: np.ndarray | float = 0.0
    initial_cov: np.ndarray | float = 1.0

    def __post_init__(self) -> None:
        types = self.types
        if isinstance(types, AgentType):
            types = (types,)
        types = tuple(types)
        if len(types) < 1 or not all(isinstance(t, AgentType) for t in types):
            raise ValueError("types must be one AgentType or a non-empty sequence of AgentType")
        n, m = types[0].n, types[0].m
        for s, t in enumerate(types):
            if (t.n, t.m) != (n, m):
                raise ValueError(
                    f"all types must share state and control dimensions; type 0 has (n, m) = "
                    f"({n}, {m}) but type {s} has ({t.n}, {t.m})"
                )
        k = len(types)
        if self.fractions is None:
            fractions = np.full(k, 1.0 / k)
        else:
            fractions = _finite("fractions", self.fractions).reshape(-1)
        if fractions.shape != (k,):
            raise ValueError(f"fractions must have one entry per type (k = {k}), got {fractions.tolist()}")
        if np.any(fractions < 0):
            raise ValueError(f"fractions must be non-negative, got {fractions.tolist()}")
        if abs(fractions.sum() - 1.0) > 1e-9:
            raise ValueError(f"fractions must sum to 1, got sum {fractions.sum():.12g}")

        dest = _finite("destinations", self.destinations)
        if dest.ndim == 0:
            dest = dest.reshape(1, 1)
        if dest.ndim == 1:
            dest = dest.reshape(-1, 1) if n == 1 else dest.reshape(1, -1)
        if dest.ndim != 2 or dest.shape[1] != n:
            raise ValueError(f"destinations must be an (l, n) array with n = {n}, got shape {dest.shape}")
        if dest.shape[0] < 1:
            raise ValueError("there must be at least one destination (l >= 1)")
        if len({tuple(row) for row in dest.tolist()}) != dest.shape[0]:
            raise ValueError(f"destinations must be distinct points, got {dest.tolist()}")

        horizon = _finite("horizon", self.horizon)
        if horizon.ndim != 0 or horizon <= 0:
            raise ValueError(f"horizon must be a positive number, got {self.horizon!r}")

        mean = _finite("initial_mean", self.initial_mean)
        mean = np.full(n, float(mean)) if mean.ndim == 0 else mean.reshape(-1)
        if mean.shape != (n,):
            raise ValueError(f"initial_mean must be a scalar or a vector of length n = {n}, got shape {mean.shape}")
        cov = _square("initial_cov", self.initial_cov, n)
        _check_psd("initial_cov", cov, strict=False)

        object.__setattr__(self, "types", types)
        object.__setattr__(self, "fractions", tuple(float(f) for f in fractions))
        object.__setattr__(self, "destinations", _frozen_array(dest))
        object.__setattr__(self, "horizon", float(horizon))
        object.__setattr__(self, "initial_mean", _frozen_array(mean))
        object.__setattr__(self, "initial_cov", _frozen_array(cov))

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        """State dimension."""
        return self.types[0].n

    @property
    def m(self) -> int:
        """Control dimension."""
        return self.types[0].m

    @property
    def k(self) -> int:
        """Number of agent types."""
        return len(self.types)

    @property
    def l(self) -> int:  # noqa: E743 - the paper's symbol
        """Number of destinations."""
        return self.destinations.shape[0]

    def type_counts(self, n_agents: int) -> np.ndarray:
        """How many of ``n_agents`` agents have each type: proportional to the fractions.

        Largest-remainder rounding, so the counts sum to ``n_agents`` and each is within one of
        ``alpha_s * n_agents``. Agents ``0..c_0-1`` are type 0, the next ``c_1`` type 1, and so on.
        """
        if int(n_agents) != n_agents or n_agents < 1:
            raise ValueError(f"n_agents must be a positive integer, got {n_agents!r}")
        exact = np.asarray(self.fractions) * int(n_agents)
        counts = np.floor(exact).astype(int)
        short = int(n_agents) - counts.sum()
        order = np.argsort(-(exact - counts), kind="stable")
        counts[order[:short]] += 1
        return counts

    def assumption1_etas(self) -> tuple[float | None, ...]:
        """``eta`` of Assumption 1 for each type (None where it fails)."""
        return tuple(t.assumption1_eta() for t in self.types)

    def replace(self, **changes: Any) -> MinLQGParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict of the game (nested lists), inverted by :meth:`from_dict`.

        The keys are the constructor's: ``types`` (one dict of ``A, B, sigma, Q, R, M`` per
        type), ``fractions``, ``destinations``, ``horizon``, ``initial_mean``, ``initial_cov``.
        """
        return {
            "types": [{name: getattr(t, name).tolist() for name in TYPE_FIELDS} for t in self.types],
            "fractions": list(self.fractions),
            "destinations": self.destinations.tolist(),
            "horizon": self.horizon,
            "initial_mean": self.initial_mean.tolist(),
            "initial_cov": self.initial_cov.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Any) -> MinLQGParams:
        """The game of a dict written by :meth:`to_dict` (validated like the constructor's arguments)."""
        if not isinstance(d, dict):
            raise ValueError(f"a game must be a dict with the keys of MinLQGParams, got {type(d).__name__}")
        unknown = sorted(set(d) - set(GAME_FIELDS))
        if unknown:
            raise ValueError(f"unknown game field(s) {unknown}; the fields are {list(GAME_FIELDS)}")
        if "types" not in d:
            raise ValueError("a game needs 'types': a list of dicts with the fields " + ", ".join(TYPE_FIELDS))
        types = d["types"]
        if isinstance(types, dict):
            types = [types]
        if not isinstance(types, list) or not types:
            raise ValueError(f"types must be a non-empty list of dicts with the fields {list(TYPE_FIELDS)}")
        parsed = []
        for s, t in enumerate(types):
            if not isinstance(t, dict):
                raise ValueError(f"types[{s}] must be a dict with the fields {list(TYPE_FIELDS)}, got {t!r}")
            missing = [name for name in TYPE_FIELDS if name not in t]
            extra = sorted(set(t) - set(TYPE_FIELDS))
            if missing or extra:
                raise ValueError(f"types[{s}] must have exactly the fields {list(TYPE_FIELDS)}; "
                                 f"missing {missing}, unknown {extra}")
            try:
                parsed.append(AgentType(**{name: t[name] for name in TYPE_FIELDS}))
            except ValueError as exc:
                raise ValueError(f"types[{s}]: {exc}") from None
        kwargs = {key: d[key] for key in GAME_FIELDS if key != "types" and key in d}
        if "fractions" in kwargs and kwargs["fractions"] is not None:
            kwargs["fractions"] = tuple(np.atleast_1d(real_array("fractions", kwargs["fractions"])).tolist())
        return cls(types=tuple(parsed), **kwargs)

    # ------------------------------------------------------------- equality
    def _key(self) -> tuple:
        return (
            tuple(t._key() for t in self.types),
            self.fractions,
            _arrays_key(self.destinations, self.initial_mean, self.initial_cov),
            self.horizon,
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MinLQGParams) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # -------------------------------------------------------------- presets
    @classmethod
    def paper(
        cls,
        Q: float = 0.1,
        sigma: float = 1.5,
        *,
        A: float = 0.1,
        B: float = 0.2,
        R: float = 5.0,
        M: float = 500.0,
        horizon: float = 2.0,
        initial_mean: float = 0.3,
        initial_cov: float = 1.0,
        destinations: Sequence[float] = (-10.0, 10.0),
    ) -> MinLQGParams:
        """The scalar binary-choice game of the paper's Section V.

        ``A = 0.1, B = 0.2, R = 5, M = 500, T = 2, sigma = 1.5, x(0) ~ N(0.3, 1)``,
        ``p = (-10, 10)``; the paper reports ``r = P(choose p_1) = 0.39`` at ``Q = 0.1``.
        """
        return cls(
            types=(AgentType(A=A, B=B, sigma=sigma, Q=Q, R=R, M=M),),
            destinations=np.asarray(destinations, dtype=float).reshape(-1, 1),
            horizon=horizon,
            initial_mean=initial_mean,
            initial_cov=initial_cov,
        )


def _planar_three() -> MinLQGParams:
    """A 2-D game with three destinations on a triangle; Assumption 1 holds (B = R = sigma = I)."""
    t = AgentType(A=np.zeros((2, 2)), B=np.eye(2), sigma=np.eye(2), Q=1.0, R=1.0, M=50.0)
    dest = np.array([[4.0, 0.0], [-2.0, 3.4641016], [-2.0, -3.4641016]])
    return MinLQGParams(types=(t,), destinations=dest, horizon=2.0, initial_mean=[0.5, 0.0], initial_cov=1.0)


def _heterogeneous_two() -> MinLQGParams:
    """The paper's scalar game with two types that differ in their social coupling Q and noise."""
    t1 = AgentType(A=0.1, B=0.2, sigma=1.5, Q=0.1, R=5.0, M=500.0)
    t2 = AgentType(A=0.1, B=0.2, sigma=2.0, Q=10.0, R=5.0, M=500.0)
    return MinLQGParams(
        types=(t1, t2), fractions=(0.6, 0.4), destinations=[-10.0, 10.0], horizon=2.0,
        initial_mean=0.3, initial_cov=1.0,
    )


PRESETS = {
    "paper": lambda: MinLQGParams.paper(),
    "paper-q10": lambda: MinLQGParams.paper(Q=10.0),
    "paper-q20": lambda: MinLQGParams.paper(Q=20.0),
    "planar-3": _planar_three,
    "hetero-2": _heterogeneous_two,
}
"""Named games: ``paper`` (Section V, Q = 0.1), ``paper-q10``, ``paper-q20``, ``planar-3``
(n = 2, three destinations), ``hetero-2`` (k = 2 types)."""


def preset(name: str) -> MinLQGParams:
    """The game called ``name`` in :data:`PRESETS`."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}") from None
