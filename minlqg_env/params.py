"""Parameters of the Min-LQG game, validated once and frozen.

The N-player game of Section II (`(agents_dyn)`, `(agents_cost)`) is fixed by

* k agent types, each with ``Theta_s = (A, B, sigma, Q, R, M)``  (:class:`AgentType`);
* the fraction ``alpha_s`` of agents of each type;
* the l destinations ``p_1..p_l`` (rows of an ``(l, n)`` array);
* the horizon ``T`` and the Gaussian initial law ``x_i(0) ~ N(initial_mean, initial_cov)``.

Every quadratic form carries a factor one half: ``||x||^2_Q = 1/2 x'Qx`` (docs/model.md, "1. Conventions").

Scalars stand for multiples of the identity: ``Q=0.1`` in a 2-D game is ``0.1 I_2``.
Arrays are stored as read-only 2-D float arrays, so parameter objects are hashable and can
key caches.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.validation import positive_int, real_array, real_number

__all__ = ["AgentType", "MinLQGParams", "PRESETS", "preset", "TYPE_FIELDS", "GAME_FIELDS", "GAME_FILE_SUFFIXES"]

TYPE_FIELDS = ("A", "B", "sigma", "Q", "R", "M")
"""The parameters of one agent type, in the constructor's order."""
GAME_FIELDS = ("types", "fractions", "destinations", "horizon", "initial_mean", "initial_cov")
"""The fields of a game, the constructor's names."""

_SYM_RTOL = 1e-10
"""A matrix is symmetric when ``|W_ij - W_ji| <= 1e-10 max_ij |W_ij|``."""
_EIG_RTOL = 1e-12
"""Definiteness is judged relative to the matrix's own size: positive definite means
``lambda_min > 1e-12 |lambda|_max``, semi-definite ``lambda_min >= -1e-12 |lambda|_max`` (and an
invertible ``sigma`` has ``s_min > 1e-12 s_max``). So ``R = 1e-13`` is positive definite and
``R = -1e-13`` is not, whatever the units."""
_ASSUMPTION1_RTOL = 1e-8


def _frozen_array(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _square(name: str, value: Any, size: int) -> np.ndarray:
    """A scalar means ``value * I_size``; otherwise a ``(size, size)`` matrix is required."""
    arr = real_array(name, value)
    if arr.ndim == 0:
        return arr * np.eye(size)
    if arr.shape != (size, size):
        raise ValueError(f"{name} must be a scalar or a {size}x{size} matrix, got shape {arr.shape}")
    return arr


def _unit_scaled(mat: np.ndarray) -> tuple[np.ndarray, float]:
    """``mat / max|mat|`` (entries in [-1, 1], so no later sum overflows) and that scale (0 for 0)."""
    scale = float(np.max(np.abs(mat)))
    return (mat / scale if scale > 0 else mat), scale


def _in_units(value: float, scale: float) -> str:
    """``value * scale`` for a message, without overflowing to inf."""
    out = value * scale
    return f"{out:.3g}" if np.isfinite(out) else f"{value:.3g} x {scale:.3g}"


_FLOAT_MAX = float(np.finfo(np.float64).max)


def _check_representable(name: str, mat: np.ndarray, top: float, scale: float, what: str) -> None:
    """Refuse a matrix whose norm (``top * scale``: its largest |eigenvalue| or singular value) overflows float64.

    Its entries are finite, but ``W v`` overflows for a unit vector ``v`` along the top direction,
    and so does everything the game computes from ``W`` (costs, Riccati equations, covariance
    factors). Judged on the scaled copy, so the check itself cannot overflow. (A ``sigma`` whose
    ``sigma sigma'`` overflows is refused later, by the discretisation, naming the step.)
    """
    if top * scale <= _FLOAT_MAX:  # the entries are finite and top <= n, so no NaN here
        return
    raise ValueError(
        f"{name} is too large for float64: its largest {what} is {_in_units(top, scale)}, so {name} times a unit "
        f"vector exceeds the largest float64 ({_FLOAT_MAX:.3g}) and the game's arithmetic (costs, Riccati equations, "
        f"covariances) would overflow; express the game in smaller units, got {mat.tolist()}"
    )


def _check_matrix_norm(name: str, mat: np.ndarray) -> None:
    """:func:`_check_representable` for a matrix without a definiteness rule (``A``, ``B``)."""
    unit, scale = _unit_scaled(mat)
    if scale > 0:
        _check_representable(name, mat, float(np.linalg.norm(unit, 2)), scale, "singular value")


def _check_symmetric(name: str, mat: np.ndarray, unit: np.ndarray) -> None:
    if not np.allclose(unit, unit.T, rtol=0.0, atol=_SYM_RTOL):
        raise ValueError(
            f"{name} must be symmetric (|{name}_ij - {name}_ji| <= {_SYM_RTOL:g} max|{name}_ij|), got {mat.tolist()}"
        )


def _check_psd(name: str, mat: np.ndarray, strict: bool) -> None:
    """Symmetric positive (semi-)definite, judged on ``mat / max|mat|`` (see ``_EIG_RTOL``)."""
    unit, scale = _unit_scaled(mat)
    _check_symmetric(name, mat, unit)
    eigs = np.linalg.eigvalsh(0.5 * (unit + unit.T))
    low, top = float(eigs.min()), float(np.max(np.abs(eigs)))
    if strict and not low > _EIG_RTOL * top:
        raise ValueError(
            f"{name} must be symmetric positive definite; its smallest eigenvalue is {_in_units(low, scale)}, "
            f"and the rule is smallest > {_EIG_RTOL:g} x largest |eigenvalue| ({_in_units(top, scale)})"
        )
    if not strict and low < -_EIG_RTOL * top:
        raise ValueError(
            f"{name} must be symmetric positive semi-definite; its smallest eigenvalue is {_in_units(low, scale)}, "
            f"and the rule is smallest >= -{_EIG_RTOL:g} x largest |eigenvalue| ({_in_units(top, scale)})"
        )
    _check_representable(name, mat, top, scale, "|eigenvalue|")


def _check_invertible(name: str, mat: np.ndarray) -> None:
    unit, scale = _unit_scaled(mat)
    svals = np.linalg.svd(unit, compute_uv=False)
    if not svals.min() > _EIG_RTOL * svals.max():
        raise ValueError(
            f"{name} must be invertible (the noise must act on every state direction); its smallest singular "
            f"value is {_in_units(float(svals.min()), scale)}, and the rule is smallest > {_EIG_RTOL:g} x "
            f"largest ({_in_units(float(svals.max()), scale)})"
        )
    _check_representable(name, mat, float(svals.max()), scale, "singular value")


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

    Every field is a real number or array (no strings, booleans, complex numbers or None).
    Symmetry and definiteness are judged on the matrix's own scale: ``R`` is positive definite
    when its smallest eigenvalue exceeds ``1e-12`` times its largest ``|eigenvalue|`` (so
    ``R = 1e-13`` passes and ``R = -1e-13`` does not), ``Q`` semi-definite when it is at least
    ``-1e-12`` times that, and ``sigma`` invertible when its smallest singular value exceeds
    ``1e-12`` times its largest. Every matrix must also be representable: a norm (largest
    |eigenvalue| or singular value) above the largest float64 is refused, e.g.
    ``Q = [[1e308, -1e308], [-1e308, 1e308]]`` (PSD, but its eigenvalue 2e308 overflows, and so
    would ``Q x`` and the Riccati equations).
    """

    A: np.ndarray
    B: np.ndarray
    sigma: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    M: np.ndarray

    def __post_init__(self) -> None:
        A = real_array("A", self.A)
        if A.ndim == 0:
            A = A.reshape(1, 1)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be a scalar or a square n x n matrix, got shape {A.shape}")
        n = A.shape[0]
        B = real_array("B", self.B)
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
        _check_invertible("sigma", sigma)
        _check_matrix_norm("A", A)
        _check_matrix_norm("B", B)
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


def _agent_types(value: Any) -> tuple[AgentType, ...]:
    """One AgentType or a non-empty iterable of them, sharing (n, m)."""
    if isinstance(value, AgentType):
        return (value,)
    rule = "types must be one AgentType or a non-empty sequence of AgentType"
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise ValueError(f"{rule}, got {value!r}")
    types = tuple(value)
    if not types or not all(isinstance(t, AgentType) for t in types):
        raise ValueError(f"{rule}, got {value!r}")
    n, m = types[0].n, types[0].m
    for s, t in enumerate(types):
        if (t.n, t.m) != (n, m):
            raise ValueError(
                f"all types must share state and control dimensions; type 0 has (n, m) = "
                f"({n}, {m}) but type {s} has ({t.n}, {t.m})"
            )
    return types


def _fractions(value: Any, k: int) -> tuple[float, ...]:
    """The population fractions ``alpha_s``: k non-negative numbers summing to 1 (default equal)."""
    if value is None:
        return tuple(float(f) for f in np.full(k, 1.0 / k))
    fractions = real_array("fractions", value).reshape(-1)
    if fractions.shape != (k,):
        raise ValueError(f"fractions must have one entry per type (k = {k}), got {fractions.tolist()}")
    if np.any(fractions < 0):
        raise ValueError(f"fractions must be non-negative, got {fractions.tolist()}")
    if abs(fractions.sum() - 1.0) > 1e-9:
        raise ValueError(f"fractions must sum to 1, got sum {fractions.sum():.12g}")
    return tuple(float(f) for f in fractions)


def _destinations(value: Any, n: int) -> np.ndarray:
    """The destinations as an (l, n) array of distinct rows (a flat list when n = 1)."""
    dest = real_array("destinations", value, allow_empty=True)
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
    return dest


def _initial_mean(value: Any, n: int) -> np.ndarray:
    mean = real_array("initial_mean", value)
    mean = np.full(n, float(mean)) if mean.ndim == 0 else mean.reshape(-1)
    if mean.shape != (n,):
        raise ValueError(f"initial_mean must be a scalar or a vector of length n = {n}, got shape {mean.shape}")
    return mean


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
        Agents start i.i.d. from ``N(initial_mean, initial_cov)``; its largest eigenvalue must be
        a finite float64 (see :class:`AgentType`).
    """

    types: tuple[AgentType, ...]
    fractions: tuple[float, ...] | None = None
    destinations: np.ndarray = field(default_factory=lambda: np.array([[-10.0], [10.0]]))
    horizon: float = 2.0
    initial_mean: np.ndarray | float = 0.0
    initial_cov: np.ndarray | float = 1.0

    def __post_init__(self) -> None:
        types = _agent_types(self.types)
        n = types[0].n
        horizon = real_number("horizon", self.horizon, positive=True)
        cov = _square("initial_cov", self.initial_cov, n)
        _check_psd("initial_cov", cov, strict=False)
        object.__setattr__(self, "types", types)
        object.__setattr__(self, "fractions", _fractions(self.fractions, len(types)))
        object.__setattr__(self, "destinations", _frozen_array(_destinations(self.destinations, n)))
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "initial_mean", _frozen_array(_initial_mean(self.initial_mean, n)))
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
        n_agents = positive_int("n_agents", n_agents)
        exact = np.asarray(self.fractions) * n_agents
        counts = np.floor(exact).astype(int)
        short = n_agents - counts.sum()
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
                raise ValueError(
                    f"types[{s}] must have exactly the fields {list(TYPE_FIELDS)}; missing {missing}, unknown {extra}"
                )
            try:
                parsed.append(AgentType(**{name: t[name] for name in TYPE_FIELDS}))
            except ValueError as exc:
                raise ValueError(f"types[{s}]: {exc}") from None
        kwargs = {key: d[key] for key in GAME_FIELDS if key != "types" and key in d}
        if "fractions" in kwargs and kwargs["fractions"] is not None:
            kwargs["fractions"] = tuple(np.atleast_1d(real_array("fractions", kwargs["fractions"])).tolist())
        return cls(types=tuple(parsed), **kwargs)

    # ------------------------------------------------------------ game files
    def to_file(self, path: str | os.PathLike) -> Path:
        """Write the game to ``path``: TOML (``.toml``) or JSON (``.json``), by suffix; return the path.

        The keys are :meth:`to_dict`'s: top-level ``horizon``, ``destinations``, ``fractions``,
        ``initial_mean``, ``initial_cov`` and one ``[[types]]`` table per agent type with ``A, B,
        sigma, Q, R, M`` (nested lists). Floats are written with ``repr``, so :meth:`from_file`
        gives back an equal game. The file is written atomically (whole or absent).
        """
        from minlqg_env.io import atomic_write_text

        path = Path(path)
        kind = _game_file_kind(path)
        text = _toml_text(self.to_dict()) if kind == "toml" else json.dumps(self.to_dict(), indent=2) + "\n"
        atomic_write_text(path, text)
        return path

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> MinLQGParams:
        """The game in the TOML (``.toml``) or JSON (``.json``) file ``path`` (see :meth:`to_file`).

        Scalars stand for multiples of the identity, as in the constructor. Raises
        ``FileNotFoundError`` for a missing file and ``ValueError`` whose message names the file
        and the field, e.g. ``game file g.toml: types[1].R: R must be symmetric positive definite ...``.
        """
        path = Path(path)
        kind = _game_file_kind(path)
        if not path.is_file():
            raise FileNotFoundError(f"game file {path}: no such file")
        try:
            text = path.read_text(encoding="utf-8")
            data = _toml_loads(text) if kind == "toml" else json.loads(text)
        except UnicodeDecodeError as exc:
            raise ValueError(f"game file {path}: not UTF-8 text ({exc.reason})") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"game file {path}: not valid JSON ({exc})") from None
        except ValueError as exc:  # tomllib.TOMLDecodeError is a ValueError
            raise ValueError(f"game file {path}: not valid TOML ({exc})") from None
        if not isinstance(data, dict):
            raise ValueError(f"game file {path}: must hold an object of game fields, got {type(data).__name__}")
        try:
            return cls.from_dict(data)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"game file {path}: {_field_message(str(exc))}") from None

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
            destinations=real_array("destinations", destinations, allow_empty=True).reshape(-1, 1),
            horizon=horizon,
            initial_mean=initial_mean,
            initial_cov=initial_cov,
        )


# ------------------------------------------------------------------ game files
GAME_FILE_SUFFIXES = (".toml", ".json")
"""The game-file formats of :meth:`MinLQGParams.to_file` / :meth:`MinLQGParams.from_file`."""


def _game_file_kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in GAME_FILE_SUFFIXES:
        raise ValueError(f"game file {path}: unknown format {suffix or '(no suffix)'!r}; use .toml or .json")
    return suffix[1:]


def _toml_loads(text: str) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return tomllib.loads(text)


def _toml_value(value: Any) -> str:
    """A number or nested list of numbers as TOML (floats by ``repr``: exact round trip)."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"cannot write {value!r} to a game file (numbers and lists of numbers only)")
    return repr(float(value))


def _toml_text(game: dict[str, Any]) -> str:
    """The TOML text of :meth:`MinLQGParams.to_dict`'s dict (this fixed schema only)."""
    lines = ["# A Min-LQG game (minlqg_env.MinLQGParams.from_file); scalars mean multiples of the identity."]
    for key in ("horizon", "destinations", "fractions", "initial_mean", "initial_cov"):
        lines.append(f"{key} = {_toml_value(game[key])}")
    for t in game["types"]:
        lines += ["", "[[types]]", *(f"{name} = {_toml_value(t[name])}" for name in TYPE_FIELDS)]
    return "\n".join(lines) + "\n"


_TYPE_MESSAGE = re.compile(r"^types\[(\d+)\]: (\w+)")


def _field_message(message: str) -> str:
    """``from_dict``'s message prefixed by the field it is about: ``types[1].R: ...``, ``fractions: ...``.

    A message that already starts with its field (``types[0] must ...``) is kept as it is.
    """
    m = _TYPE_MESSAGE.match(message)
    if m and m.group(2) in TYPE_FIELDS:
        return f"types[{m.group(1)}].{m.group(2)}: {message[m.start(2) :]}"
    first = message.split(" ", 1)[0]
    if first.startswith("types") or first == "unknown":
        return message
    if first in GAME_FIELDS:
        return f"{first}: {message}"
    if "destination" in message:
        return f"destinations: {message}"
    return f"types: {message}" if "types" in message else message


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
        types=(t1, t2),
        fractions=(0.6, 0.4),
        destinations=[-10.0, 10.0],
        horizon=2.0,
        initial_mean=0.3,
        initial_cov=1.0,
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
