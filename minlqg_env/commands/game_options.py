"""Command-line options shared by the commands: which game to play.

``add_game_arguments(parser)`` adds ``--preset NAME`` (a game of the suite, :func:`minlqg_env.suite.names`)
or ``--game FILE|NAME`` (a TOML or JSON game file, :meth:`~minlqg_env.params.MinLQGParams.from_file`, or a
named game: a suite game or ``random:SEED``, :func:`minlqg_env.training.games.named_game`; the two are
exclusive) and overrides of the scalar parameters (``--A --B --sigma --Q --R --M`` for every agent type,
``--horizon``), applied on top of the preset or the file; ``game_from_args(args)``
builds the :class:`~minlqg_env.params.MinLQGParams` (a ``ValueError`` for a game that breaks the
model's assumptions), ``game_tag(args)`` names it (for run names). ``scoring_game`` decides which
game a saved model is scored on: the one it was trained on, unless the command line names another.
"""

from __future__ import annotations

import argparse
from typing import Any

from minlqg_env import suite
from minlqg_env.commands.arguments import finite_float, positive_float
from minlqg_env.params import MinLQGParams, preset
from minlqg_env.training.games import game_file, game_name, load_game

__all__ = [
    "TYPE_FIELDS",
    "add_game_arguments",
    "game_error",
    "game_file",
    "game_from_args",
    "game_given",
    "game_overrides",
    "game_tag",
    "policy_game_problem",
    "scoring_game",
]

TYPE_FIELDS = ("A", "B", "sigma", "Q", "R", "M")


def _paper_values() -> dict[str, float]:
    """The scalars of the paper's game, read from :meth:`MinLQGParams.paper` (for ``--help``)."""
    paper = MinLQGParams.paper()
    values = {name: float(getattr(paper.types[0], name)[0, 0]) for name in TYPE_FIELDS}
    values["horizon"] = float(paper.horizon)
    return values


def add_game_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the game options to ``parser`` (in their own argument group)."""
    paper = _paper_values()
    g = parser.add_argument_group("game", "the paper's Section V game by default; override any of its scalars")
    which = g.add_mutually_exclusive_group()
    which.add_argument(
        "--game",
        metavar="FILE|NAME",
        default=None,
        help="a game file (.toml or .json, see MinLQGParams.from_file; a run folder's game.toml re-plays its game), "
        "a suite game (see --preset) or random:SEED (minlqg_env.suite.random_game)",
    )
    which.add_argument(
        "--preset",
        choices=suite.names(),
        default=None,
        help=f"a named game of the suite {suite.VERSION} (default: paper, the paper's Section V game with Q = 0.1)",
    )
    for name in TYPE_FIELDS:
        g.add_argument(
            f"--{name}",
            type=finite_float,
            default=None,
            help=f"override {name} of every agent type; default: the game's (paper: {paper[name]:g})",
        )
    g.add_argument(
        "--horizon",
        type=positive_float,
        default=None,
        help=f"override the horizon T; default: the game's (paper: {paper['horizon']:g})",
    )


def game_overrides(args: argparse.Namespace) -> dict[str, float]:
    """The overrides given on the command line, by field name."""
    out = {name: getattr(args, name) for name in TYPE_FIELDS if getattr(args, name, None) is not None}
    if getattr(args, "horizon", None) is not None:
        out["horizon"] = args.horizon
    return out


def game_given(args: argparse.Namespace) -> bool:
    """Whether the command line names a game (a preset, a game file or any override)."""
    named = getattr(args, "preset", None) is not None or getattr(args, "game", None) is not None
    return named or bool(game_overrides(args))


def game_from_args(args: argparse.Namespace, base: MinLQGParams | None = None) -> MinLQGParams:
    """The overrides applied to every agent type of ``base`` (default: the preset; validated again).

    ``--preset`` (or ``--game FILE``) always starts from the named game; without it, from ``base``
    if given (e.g. the game a saved model was trained on), else the paper's game. Raises
    ``ValueError`` for a game that breaks the model's assumptions or a game file that cannot be
    read (the message names the file and the parameter); :func:`minlqg_env.training.games.load_game`.
    """
    return load_game(getattr(args, "game", None), getattr(args, "preset", None), game_overrides(args), base)


def game_error(exc: Exception) -> str:
    """The one-line message of a game the constructor refused."""
    return f"invalid game: {exc}"


def game_tag(args: argparse.Namespace) -> str:
    """A short name of the game, e.g. ``paper`` or ``paper-Q10`` (:func:`minlqg_env.training.games.game_name`)."""
    return game_name(getattr(args, "game", None), getattr(args, "preset", None), game_overrides(args))


def scoring_game(args: argparse.Namespace, trained: MinLQGParams | None) -> tuple[MinLQGParams, dict[str, Any]]:
    """The game to score a saved model on, and a note saying which one it is and why.

    The model's own game (``trained``, from its ``config.json``) unless the command line names a
    game (``--preset`` or overrides, applied to the trained game when there is no ``--preset``).
    The note (for the report) has ``source`` (``"run"``, ``"command line"`` or ``"default"``),
    ``same_as_trained`` and a one-line ``message``.
    """
    if not game_given(args):
        if trained is None:
            params = preset("paper")
            return params, {
                "source": "default",
                "same_as_trained": None,
                "message": "the run does not record its game: scoring on the paper's game",
            }
        return trained, {"source": "run", "same_as_trained": True, "message": "scoring on the game it was trained on"}
    params = game_from_args(args, base=trained)
    same = trained is not None and params == trained
    options = " ".join(
        ([f"--preset {args.preset}"] if args.preset else [])
        + ([f"--game {args.game}"] if getattr(args, "game", None) else [])
        + [f"--{k} {v:g}" for k, v in game_overrides(args).items()]
    )
    if same:
        message = f"scoring on the game given on the command line ({options}), the one it was trained on"
    else:
        message = f"scoring on a DIFFERENT game than it was trained on, as asked ({options})"
    return params, {"source": "command line", "same_as_trained": same, "message": message}


def policy_game_problem(policy: Any, params: MinLQGParams) -> str | None:
    """Why a saved model cannot play ``params`` (its observations or actions have other shapes), or ``None``."""
    scaling = getattr(policy, "obs_scaling", None) or getattr(policy, "params", None)  # a saved policy: its game
    if scaling is not None and (scaling.n, scaling.k) != (params.n, params.k):
        return (
            f"the model observes a game with (n, k) = ({scaling.n}, {scaling.k}) but the game to score it on has "
            f"({params.n}, {params.k}); choose a game of the same shape"
        )
    trained = getattr(policy, "params", None)
    if trained is not None and trained.m != params.m:
        return f"the model acts in {trained.m} dimension(s) but the game to score it on has m = {params.m}"
    return None
