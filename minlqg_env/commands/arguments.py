"""Argument types and checks shared by the commands, built on :mod:`minlqg_env.validation`.

Each type is an ``argparse`` ``type=`` callable: it turns the text into a value or raises
``argparse.ArgumentTypeError``, which ``argparse`` prints as one line
``<prog>: error: argument --name: <what is allowed>, got '<text>'`` with exit code 2. Each type
has a ``metavar`` (e.g. ``INT>=1``) that :class:`HelpFormatter` shows in ``--help``, so the rule
is visible before it is broken.

The checks that need more than one option (an output folder that must not hold a finished run,
a path that must be writable, a torch device) are functions that return an error message or
``None``; the commands pass a message to ``parser.error``. They live below the commands
(:mod:`minlqg_env.training.folders`, :mod:`minlqg_env.training.models`, :func:`minlqg_env.io.prog_name`),
so that the training library checks the same; this module re-exports them.

Every command builds its parser with :func:`command_parser` (a :class:`CommandParser`): no
abbreviated options (``--timestep`` is not ``--timesteps``), an unknown option's error names the
closest one (``did you mean --timesteps?``), and ``--help`` shows every default. Every command's
``main`` is wrapped by :func:`interruptible`: Ctrl-C at any point, start-up included, prints one
line and exits with code 130.
"""

from __future__ import annotations

import argparse
import decimal
import difflib
import functools
import sys
from collections.abc import Callable, Sequence
from typing import Any

from minlqg_env import validation
from minlqg_env.io import prog_name
from minlqg_env.training.folders import writable_dir_problem, writable_file_problem
from minlqg_env.training.models import device_problem

__all__ = [
    "HelpFormatter",
    "CommandParser",
    "command_parser",
    "given_options",
    "interruptible",
    "parse_integer",
    "shown_default",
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


def shown_default(value: Any) -> str:
    """A default as ``--help`` shows it, as it would be typed: ``0.5``, ``100`` (not ``100.0``),
    ``fig1,fig2`` (not a list)."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return ",".join(shown_default(v) for v in value)
    return str(value)


class HelpFormatter(argparse.HelpFormatter):
    """Shows every option's default, ``(default: ...)``, unless its help already says it or it
    has none (``None``, or ``False`` of a flag); and, as its metavar, the rule of its type
    (``--n-agents INT>=1``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS or not action.option_strings:
            return action.help
        if "%(default)" in text or "default" in text.lower():
            return action.help
        shown = shown_default(default).replace("%", "%%")  # argparse %-formats the help
        return f"{text} (default: {shown})" if text else f"default: {shown}"

    def _get_default_metavar_for_optional(self, action: argparse.Action) -> str:
        return getattr(action.type, "metavar", None) or super()._get_default_metavar_for_optional(action)


class CommandParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose error for an unknown option names the closest known one.

    ``prog: error: unrecognized arguments: --timestep 1000; did you mean --timesteps?`` (one line,
    exit code 2). ``also_known`` adds options that another parser takes and ``withheld`` removes
    some (the benchmark passes unknown options on to ``train.py``'s parser, whose hints then name
    the benchmark's options, not the ``train.py`` options the benchmark sets itself).
    """

    also_known: tuple[str, ...] = ()
    withheld: tuple[str, ...] = ()

    def known_options(self) -> list[str]:
        """Every option string this parser (and ``also_known``, not ``withheld``) accepts, ``--help`` included."""
        return sorted({*self._option_string_actions, *self.also_known} - set(self.withheld))

    def closest_option(self, option: str) -> str | None:
        """The known option closest to ``option`` (an unambiguous prefix first), or ``None``."""
        known = self.known_options()
        prefixed = [k for k in known if k.startswith(option)]
        if len(prefixed) == 1:
            return prefixed[0]
        match = difflib.get_close_matches(option, prefixed or known, n=1, cutoff=0.6)
        return match[0] if match else None

    def error(self, message: str) -> None:  # type: ignore[override]
        prefix = "unrecognized arguments: "
        if message.startswith(prefix):
            message += _hint(self, message[len(prefix) :].split())
        super().error(message)


def _hint(parser: CommandParser, words: Sequence[str]) -> str:
    """``; did you mean --timesteps?`` for the unknown options among ``words`` (``""`` if none is close)."""
    pairs = []
    for word in words:
        if not word.startswith("-") or word == "-" or word[1:2].isdigit():  # a value, not an option
            continue
        option = word.split("=", 1)[0]
        close = parser.closest_option(option)
        if close is not None and close != option:
            pairs.append((option, close))
    if not pairs:
        return ""
    if len(pairs) == 1:
        return f"; did you mean {pairs[0][1]}?"
    return "; did you mean " + ", ".join(f"{close} for {option}" for option, close in pairs) + "?"


def command_parser(prog: tuple[str, str] | str, description: str, **kwargs: Any) -> CommandParser:
    """The parser of a command: no abbreviations, a hint for an unknown option, every default in ``--help``.

    ``prog`` is the program name, or ``(console name, fallback)`` as :func:`prog_name` takes.
    """
    kwargs.setdefault("formatter_class", HelpFormatter)
    name = prog_name(*prog) if isinstance(prog, tuple) else prog
    return CommandParser(prog=name, description=description, allow_abbrev=False, **kwargs)


def given_options(parser: argparse.ArgumentParser, argv: Sequence[str], dests: Any) -> dict[str, Any]:
    """The values of the options ``dests`` (their ``dest`` names) that the command line ``argv``
    itself gives, ``None`` for those it does not (their defaults left out): ``argv`` parsed again
    into a namespace that holds ``None`` for them, which argparse does not overwrite with a default."""
    dests = list(dests)
    args = parser.parse_args(list(argv), namespace=argparse.Namespace(**dict.fromkeys(dests)))
    return {dest: getattr(args, dest) for dest in dests}


def interruptible(prog: tuple[str, str] | str, message: str = "interrupted; nothing was written") -> Callable:
    """Wrap a command's ``main(argv) -> int``: Ctrl-C anywhere in it (its imports, the checks, the
    work) prints ``<prog>: <message>`` on stderr and returns 130, never a traceback.

    The command's own handlers (which say what was kept) run first; this one catches the rest.
    ``prog`` is the program name, or ``(console name, fallback)`` as :func:`prog_name` takes.
    """

    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def command(argv: Sequence[str] | None = None) -> int:
            try:
                return main(argv)
            except KeyboardInterrupt:
                name = prog if isinstance(prog, str) else prog_name(*prog)
                print(f"{name}: {message}", file=sys.stderr, flush=True)
                return 130

        return command

    return wrap


_MAX_DIGITS = 4300  # Python's own limit on the digits of int(text)


def parse_integer(text: str) -> int:
    """An integer from ``1000000``, ``1_000_000``, ``1e6`` or ``2.5e5`` (SB3 users' notation).

    Raises ``ValueError`` for a number that is not integral (``1.5``, ``1e-3``), not finite
    (``nan``, ``inf``) or not a number (``True``, ``x``).
    """
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = decimal.Decimal(text)
    except decimal.InvalidOperation:
        raise ValueError(f"not a number: {text!r}") from None
    if not value.is_finite() or value.adjusted() >= _MAX_DIGITS or value != value.to_integral_value():
        raise ValueError(f"not an integer: {text!r}")
    return int(value)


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


positive_int = ArgType("INT>=1", "a positive integer", parse_integer, lambda v: validation.positive_int("value", v))
nonnegative_int = ArgType(
    "INT>=0", "a non-negative integer", parse_integer, lambda v: validation.nonnegative_int("value", v)
)
seed = ArgType("SEED", "a seed (an integer >= 0)", parse_integer, validation.seed)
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

    return ArgType(f"INT>={low}", f"an integer >= {low}", parse_integer, check)


def int_list(metavar: str = "N1,N2,...") -> ArgType:
    """A comma-separated list of positive integers (at least one)."""

    def parse(text: str) -> list[int]:
        items = [s.strip() for s in text.split(",")]
        if not items or any(not s for s in items):
            raise ValueError("empty item")
        return [parse_integer(s) for s in items]

    def check(values: list[int]) -> list[int]:
        return [validation.positive_int("value", v) for v in values]

    return ArgType(metavar, "comma-separated positive integers", parse, check)
