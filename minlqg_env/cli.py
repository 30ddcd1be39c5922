"""Command-line options shared by the project's commands: which game to play.

``add_game_arguments(parser)`` adds ``--preset`` and overrides of the scalar parameters
(``--A --B --sigma --Q --R --M`` for every agent type, ``--horizon``); ``game_from_args(args)``
builds the :class:`~minlqg_env.params.MinLQGParams`, ``game_tag(args)`` names it (for run names).
"""

from __future__ import annotations

import argparse
import dataclasses

from minlqg_env.params import PRESETS, MinLQGParams, preset

__all__ = ["add_game_arguments", "game_from_args", "game_overrides", "game_tag"]

TYPE_FIELDS = ("A", "B", "sigma", "Q", "R", "M")
_PAPER = {"A": 0.1, "B": 0.2, "sigma": 1.5, "Q": 0.1, "R": 5.0, "M": 500.0}


def add_game_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the game options to ``parser`` (in their own argument group)."""
    g = parser.add_argument_group("game", "the paper's Section V game by default; override any of its scalars")
    g.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="a named game (default: paper, the paper's Section V game with Q = 0.1)")
    for name in TYPE_FIELDS:
        g.add_argument(f"--{name}", type=float, default=None,
                       help=f"override {name} of every agent type (paper: {_PAPER[name]:g})")
    g.add_argument("--horizon", type=float, default=None, help="override the horizon T (paper: 2)")


def game_overrides(args: argparse.Namespace) -> dict[str, float]:
    """The overrides given on the command line, by field name."""
    out = {name: getattr(args, name) for name in TYPE_FIELDS if getattr(args, name, None) is not None}
    if getattr(args, "horizon", None) is not None:
        out["horizon"] = args.horizon
    return out


def game_from_args(args: argparse.Namespace) -> MinLQGParams:
    """The preset with the overrides applied to every agent type (validated again)."""
    params = preset(args.preset or "paper")
    overrides = game_overrides(args)
    horizon = overrides.pop("horizon", None)
    if overrides:
        params = params.replace(types=tuple(dataclasses.replace(t, **overrides) for t in params.types))
    if horizon is not None:
        params = params.replace(horizon=horizon)
    return params


def game_tag(args: argparse.Namespace) -> str:
    """A short name of the game, e.g. ``paper`` or ``paper-Q10``."""
    tag = args.preset or "paper"
    for key, value in game_overrides(args).items():
        tag += f"-{key}{value:g}"
    return tag
