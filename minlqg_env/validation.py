"""Argument checks shared by every entry point: one copy of each rule, one wording of each message.

Every public function of the package validates its arguments with these helpers *before* any
expensive work, so a wrong value gives a ``ValueError`` (or ``TypeError`` for an object of the
wrong kind) whose message names the argument and says what is allowed.

* Integers (:func:`positive_int`, :func:`nonnegative_int`) accept Python and numpy integers and
  reject booleans, floats (even integral ones) and strings.
* Seeds (:func:`seed`, :func:`optional_seed`) accept any non-negative integer, numpy integers
  included, as Gymnasium's ``reset(seed=...)`` does.
* Real numbers (:func:`real_number`) and arrays (:func:`real_array`) accept Python and numpy
  integers and floats (and arrays of them) and reject booleans, strings, complex numbers,
  ``None`` and other objects: a complex number is never silently cut to its real part.
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

__all__ = [
    "action_array",
    "nonnegative_int",
    "optional_seed",
    "positive_int",
    "real_array",
    "real_number",
    "seed",
]


def _integer(name: str, value: Any, what: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        return int(operator.index(value))
    except TypeError:
        raise ValueError(f"{name} must be {what}, got {value!r}") from None


def positive_int(name: str, value: Any) -> int:
    """``value`` as an ``int >= 1``, or a ``ValueError`` naming ``name``."""
    out = _integer(name, value, "a positive integer")
    if out < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return out


def nonnegative_int(name: str, value: Any) -> int:
    """``value`` as an ``int >= 0``, or a ``ValueError`` naming ``name``."""
    out = _integer(name, value, "a non-negative integer")
    if out < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return out


def seed(value: Any, name: str = "seed") -> int:
    """A seed: any non-negative integer (Python or numpy)."""
    return nonnegative_int(name, value)


def optional_seed(value: Any, name: str = "seed") -> int | None:
    """``None`` (fresh entropy) or a seed, see :func:`seed`."""
    return None if value is None else seed(value, name)


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool: only True or False (numpy's too); a ``TypeError`` otherwise ("no" is not False)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _is_real_dtype(dtype: np.dtype) -> bool:
    return dtype.kind in "iuf"


def real_number(
    name: str,
    value: Any,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    finite: bool = True,
) -> float:
    """``value`` as a Python float, or a ``ValueError`` naming ``name`` and the rule.

    Parameters
    ----------
    positive, nonnegative : require ``value > 0`` / ``value >= 0``
    finite : require a finite number (no NaN, no inf)
    """
    rule = "a positive" if positive else "a non-negative" if nonnegative else "a"
    rule += " finite real number" if finite else " real number"
    if isinstance(value, (bool, np.bool_)) or value is None:
        raise ValueError(f"{name} must be {rule}, got {value!r}")
    arr = np.asarray(value) if isinstance(value, (int, float, np.number, np.ndarray)) else None
    if arr is None or arr.ndim != 0 or not _is_real_dtype(arr.dtype):
        raise ValueError(f"{name} must be {rule}, got {value!r}")
    out = float(arr)
    if (finite and not np.isfinite(out)) or np.isnan(out):
        raise ValueError(f"{name} must be {rule}, got {value!r}")
    if (positive and not out > 0) or (nonnegative and not out >= 0):
        raise ValueError(f"{name} must be {rule}, got {value!r}")
    return out


def real_array(name: str, value: Any, *, finite: bool = True, allow_empty: bool = False) -> np.ndarray:
    """``value`` (a real number or a nested sequence / array of them) as a float64 array.

    Rejects booleans, strings, complex numbers, ``None`` and ragged or object arrays with a
    ``ValueError`` naming ``name``; with ``finite``, NaN and inf too; zero-size arrays unless
    ``allow_empty``.
    """
    what = "a finite real number or array" if finite else "a real number or array"
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    arr, holds = _as_array(value)
    if arr is None:
        raise ValueError(f"{name} must be {what} (a regular, non-ragged array), got {value!r}")
    if holds:
        raise ValueError(f"{name} must be {what}; it holds {holds}: {value!r}")
    if arr.size == 0 and not allow_empty:
        raise ValueError(f"{name} must not be empty, got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {arr.tolist()}")
    return arr


_KIND_NAMES = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes", "O": "objects"}


def _as_array(value: Any) -> tuple[np.ndarray | None, str | None]:
    """``(np.asarray(value), None)``; ``(None, None)`` for a ragged value; ``(array, what it holds)``
    (e.g. ``"strings"``) when its dtype is not a real number type."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return None, None
    if not _is_real_dtype(arr.dtype):
        return arr, _KIND_NAMES.get(arr.dtype.kind, f"dtype {arr.dtype}")
    return arr, None


def action_array(actions: Any, n_agents: int, m: int, *, who: str = "actions") -> np.ndarray:
    """Actions of a whole population as an (N, m) float64 array: the one check of every path.

    Accepts an (N, m) array (or (N,) when m == 1) of real numbers; rejects strings, booleans,
    complex numbers, ``None`` and other objects, wrong shapes and NaN/inf, with a ``ValueError``
    that starts with ``who`` (e.g. ``"policy 'ppo' returned actions"``) and names the offending
    agents. Huge finite values pass (the environment clips them to its box).
    """
    if type(actions) is np.ndarray and actions.dtype == np.float64 and actions.shape == (n_agents, m):
        u = actions  # the common case, without the conversions below
    else:
        u = _converted_actions(actions, n_agents, m, who)
    # One pass without a temporary; the full check only when the sum is not finite (NaN, inf, or
    # an overflow of huge finite entries).
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.add.reduce(u, axis=None)
    if not np.isfinite(total):
        bad = np.flatnonzero(~np.isfinite(u).all(axis=1))
        if bad.size:
            names = ", ".join(f"agent_{i}" for i in bad[:5]) + (" ..." if bad.size > 5 else "")
            raise ValueError(f"{who} must be finite; {bad.size} agent(s) have NaN or inf: {names}")
    return u


def _converted_actions(actions: Any, n_agents: int, m: int, who: str) -> np.ndarray:
    """:func:`action_array`'s type and shape checks and conversion to an (N, m) float64 array."""
    expected = f"({n_agents}, {m})" + (f" or ({n_agents},)" if m == 1 else "")
    raw, holds = _as_array(actions)
    if raw is None:
        raise ValueError(f"{who} must be a real array of shape {expected} (a regular, non-ragged array)")
    if holds:
        raise ValueError(f"{who} must be real numbers of shape {expected}; got {holds} ({type(actions).__name__})")
    if raw.shape != (n_agents, m):
        if m == 1 and raw.shape == (n_agents,):
            raw = raw.reshape(n_agents, 1)
        else:
            raise ValueError(f"{who} must have shape (n_agents, m) = {expected}, got shape {raw.shape}")
    return raw.astype(np.float64, copy=False)
