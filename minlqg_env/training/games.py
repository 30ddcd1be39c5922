"""Which game a run plays: a preset or a game file, with overrides of its scalars, and its short name.

:func:`load_game` builds the :class:`~minlqg_env.params.MinLQGParams` (``ValueError`` naming the file
and the field for a game that breaks the model's assumptions or a file that cannot be read);
:func:`game_name` names it (``paper``, ``paper-Q10``, a game file's stem). The commands' game options
(:mod:`minlqg_env.commands.game_options`) and the benchmark's trials use both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

from minlqg_env.params import MinLQGParams, preset

__all__ = ["GAME_FILE_SUFFIXES", "game_file", "game_name", "is_game_file", "load_game"]

GAME_FILE_SUFFIXES = (".toml", ".json")
"""A game given by name is a game file when it ends with one of these (in any case), else a preset."""


def is_game_file(name: str) -> bool:
    """Whether the game ``name`` is a game file (it ends with :data:`GAME_FILE_SUFFIXES`, in any case:
    ``g.TOML`` too, as :meth:`MinLQGParams.from_file` reads it), else a preset name."""
    return str(name).lower().endswith(GAME_FILE_SUFFIXES)


def game_file(path: str) -> MinLQGParams:
    """The game in the file ``path`` (``ValueError`` naming the file and the field, also for a missing file)."""
    try:
        return MinLQGParams.from_file(path)
    except OSError as exc:
        message = str(exc) if str(exc).startswith("game file") else f"game file {path}: {exc.strerror or exc}"
        raise ValueError(message) from None


def load_game(
    file: str | None = None,
    preset_name: str | None = None,
    overrides: Mapping[str, float] | None = None,
    base: MinLQGParams | None = None,
) -> MinLQGParams:
    """The overrides applied to every agent type of the game (validated again).

    The game is the file ``file`` if given, else the preset ``preset_name``, else ``base`` (e.g.
    the game a saved model was trained on), else the paper's. ``overrides`` maps the scalar fields
    of an agent type (``A``, ``B``, ``sigma``, ``Q``, ``R``, ``M``) and ``horizon`` to values.
    """
    if file is not None:
        params = game_file(file)
    elif preset_name is not None or base is None:
        params = preset(preset_name or "paper")
    else:
        params = base
    overrides = dict(overrides or {})
    horizon = overrides.pop("horizon", None)
    if overrides:
        params = params.replace(types=tuple(dataclasses.replace(t, **overrides) for t in params.types))
    if horizon is not None:
        params = params.replace(horizon=horizon)
    return params


def game_name(
    file: str | None = None, preset_name: str | None = None, overrides: Mapping[str, float] | None = None
) -> str:
    """A short name of the game, e.g. ``paper`` or ``paper-Q10`` (a run folder's ``game.toml``: the folder's name)."""
    if file is not None:
        tag = Path(file).stem if Path(file).stem != "game" else Path(file).absolute().parent.name
    else:
        tag = preset_name or "paper"
    for key, value in (overrides or {}).items():
        tag += f"-{key}{value:g}"
    return tag
