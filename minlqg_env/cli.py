"""Command-line options shared by the project's commands: which game to play.

``add_game_arguments(parser)`` adds ``--preset`` and overrides of the paper's scalar parameters
(``--Q``, ``--sigma``, ``--A``, ``--B``, ``--R``, ``--M``, ``--horizon``); ``game_from_args(args)``
builds the :class:`~minlqg_env.params.MinLQGParams`.
"""

from __future__ import annotations

import argparse

from minlqg_env.params import PRESETS, MinLQGParams, preset

__all__ = ["add_game_arguments", "game_from_args"]

_SCALARS = ("Q", "sigma", "A", "B", "R", "M", "horizon")


def add_game_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the game options to ``parser`` (in their own argument group)."""
    g = parser.add_argument_group("game", "the paper's Section V game by default; override any of its scalars")
    g.add_argument("--preset", choices=sorted(PRESETS), default="paper",
                   help="a named game (default: %(default)s); the scalar overrides apply to 'paper' only")
    g.add_argument("--Q", type=float, default=None, help="social coupling Q (paper: 0.1)")
    g.add_argument("--sigma", type=float, default=None, help="noise intensity sigma (paper: 1.5)")
    g.add_argument("--A", type=float, default=None, help="drift A (paper: 0.1)")
    g.add_argument("--B", type=float, default=None, help="input gain B (paper: 0.2)")
    g.add_argument("--R", type=float, default=None, help="control weight R (paper: 5)")
    g.add_argument("--M", type=float, default=None, help="terminal weight M (paper: 500)")
    g.add_argument("--horizon", type=float, default=None, help="horizon T (paper: 2)")


def game_from_args(args: argparse.Namespace) -> MinLQGParams:
    """The game the options describe; a ValueError if overrides are combined with another preset."""
    overrides = {name: getattr(args, name) for name in _SCALARS if getattr(args, name, None) is not None}
    if args.preset == "paper":
        return MinLQGParams.paper(**overrides)
    if overrides:
        raise ValueError(f"--{' --'.join(overrides)} only apply to --preset paper, not to {args.preset!r}")
    return preset(args.preset)
