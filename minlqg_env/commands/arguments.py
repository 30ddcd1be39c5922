"""Argument types and checks shared by the commands, built on :mod:`minlqg_env.validation`.

Each type is an ``argparse`` ``type=`` callable: it turns the text into a value or raises
``argparse.ArgumentTypeError``, which ``argparse`` prints as one line
``<prog>: error: argument --name: <what is allowed>, got '<text>'`` with exit code 2. Each type
has a ``metavar`` (e.g. ``INT>=1``) that :class:`HelpFormatter` shows in ``--help``, so the rule
is visible before it is broken.

The checks that need more than one option (an output folder that must not hold a finished run,
a path that must be writable, a torch device) are functions that return an error message or
``None``; the commands pass a message to ``parser.error``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from minlqg_env import validation

__all__ = [
    "HelpFormatter",
    "ArgType",
    "positive_int",
    "nonnegative_int",
    "seed",
    "finite_float",
    "positive_float",
    "nonnegative_float",
    "int_at_least",
    "int_list",
    "unit_interval",
    "writable_dir_problem",
    "writable_file_problem",
    "device_problem",
    "prog_name",
]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows an option's default (when it has one) and, as its metavar, the rule of its type
    (``--n-agents INT>=1``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False) or "%(default)" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)

    def _get_default_metavar_for_optional(self, action: argparse.Action) -> str:
        return getattr(action.type, "metavar", None) or super()._get_default_metavar_for_optional(action)


class ArgType:
    """An ``argparse`` type: ``parse(text)`` then ``check(value)`` (a :mod:`minlqg_env.validation` rule).

    Parameters
    ----------
    metavar : str
        Shown in ``--help`` (e.g. ``FLOAT>0``).
    what : str
        The rule in words, for the error message (e.g. ``"a positive finite number"``).
    parse : callable
        ``str -> value``; a ``ValueError`` means the text is not of the kind at all.
    check : callable
        ``value -> value``; a ``ValueError`` means the value breaks the rule.
    """

    def __init__(self, metavar: str, what: str, parse: Callable[[str], Any], check: Callable[[Any], Any]) -> None:
        self.metavar = metavar
        self.what = what
        self._parse = parse
        self._check = check
        self.__name__ = metavar  # argparse names the type in some messages

    def __call__(self, text: str) -> Any:
        try:
            return self._check(self._parse(text.strip()))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {self.what}, got {text!r}") from None

    def __repr__(self) -> str:
        return f"ArgType({self.metavar})"


def _real(**rule: bool) -> Callable[[Any], float]:
    return lambda v: validation.real_number("value", v, **rule)


def _unit(v: float) -> float:
    v = validation.real_number("value", v)
    if not 0.0 <= v <= 1.0:
        raise ValueError("value must be in [0, 1]")
    return v


positive_int = ArgType("INT>=1", "a positive integer", int, lambda v: validation.positive_int("value", v))
nonnegative_int = ArgType("INT>=0", "a non-negative integer", int, lambda v: validation.nonnegative_int("value", v))
seed = ArgType("SEED", "a seed (an integer >= 0)", int, validation.seed)
finite_float = ArgType("FLOAT", "a finite real number", float, _real())
positive_float = ArgType("FLOAT>0", "a positive finite number", float, _real(positive=True))
nonnegative_float = ArgType("FLOAT>=0", "a non-negative finite number", float, _real(nonnegative=True))
unit_interval = ArgType("FLOAT[0,1]", "a number in [0, 1]", float, _unit)


def int_at_least(low: int) -> ArgType:
    """An integer ``>= low`` (e.g. ``int_at_least(2)`` for a scan of at least two points)."""

    def check(v: int) -> int:
        v = validation.nonnegative_int("value", v) if low >= 0 else int(v)
        if v < low:
            raise ValueError(f"value must be >= {low}")
        return v

    return ArgType(f"INT>={low}", f"an integer >= {low}", int, check)


def int_list(metavar: str = "N1,N2,...") -> ArgType:
    """A comma-separated list of positive integers (at least one)."""

    def parse(text: str) -> list[int]:
        items = [s.strip() for s in text.split(",")]
        if not items or any(not s for s in items):
            raise ValueError("empty item")
        return [int(s) for s in items]

    def check(values: list[int]) -> list[int]:
        return [validation.positive_int("value", v) for v in values]

    return ArgType(metavar, "comma-separated positive integers", parse, check)


# ----------------------------------------------------------------- checks of several options
def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _folder_problem(path: Path) -> str | None:
    """Why the folder ``path`` cannot be created or written into (``None`` if it can)."""
    if path.exists() and not path.is_dir():
        return f"{path} exists and is not a folder"
    base = _nearest_existing(path)
    if not base.is_dir():
        return f"{base} is not a folder"
    if not os.access(base, os.W_OK | os.X_OK):
        return f"{base} is not writable"
    return None


def writable_dir_problem(path: Path, option: str) -> str | None:
    """Why the folder ``path`` (given as ``option``) cannot be created or written (``None`` if it can)."""
    problem = _folder_problem(Path(path))
    return f"{option} {path}: {problem}" if problem else None


def writable_file_problem(path: Path, option: str) -> str | None:
    """Why the file ``path`` cannot be written (``None`` if it can, creating its folder if needed)."""
    path = Path(path)
    if path.is_dir():
        return f"{option} {path}: is a folder, expected a file name"
    if path.exists() and not os.access(path, os.W_OK):
        return f"{option} {path}: is not writable"
    problem = _folder_problem(path.parent)
    return f"{option} {path}: {problem}" if problem else None


def device_problem(device: str) -> str | None:
    """Why ``device`` is not a usable torch device here (``None`` if it is; ``auto`` is SB3's choice)."""
    if device == "auto":
        return None
    from minlqg_env.integrations.sb3 import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError, TypeError):
        return f"--device {device}: not a torch device (e.g. cpu, cuda, cuda:0, mps, auto)"
    if dev.type == "cuda" and not torch.cuda.is_available():
        return f"--device {device}: CUDA is not available on this machine"
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        return f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s)"
    if dev.type == "mps" and not torch.backends.mps.is_available():
        return f"--device {device}: MPS is not available on this machine"
    if dev.type not in ("cpu", "cuda", "mps"):
        return f"--device {device}: unsupported device type {dev.type!r} (use cpu, cuda, mps or auto)"
    return None


def prog_name(console: str, fallback: str) -> str:
    """The program name for messages: the console entry's (``minlqg-train``) when run as it, else ``fallback``."""
    invoked = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return console if invoked.startswith(console) else fallback
