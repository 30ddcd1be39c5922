"""The shared game options of the commands (:mod:`minlqg_env.commands.game_options`)."""

import argparse

import pytest

from minlqg_env import MinLQGParams, preset
from minlqg_env.commands.game_options import (
    add_game_arguments,
    game_from_args,
    game_given,
    game_tag,
    scoring_game,
)


def _parse(argv):
    p = argparse.ArgumentParser()
    add_game_arguments(p)
    return p.parse_args(argv)


def test_defaults_and_overrides():
    assert game_from_args(_parse([])) == MinLQGParams.paper()
    args = _parse(["--Q", "10", "--sigma", "3"])
    assert game_from_args(args) == MinLQGParams.paper(Q=10.0, sigma=3.0)
    assert game_tag(args) == "paper-sigma3-Q10"
    hetero = game_from_args(_parse(["--preset", "hetero-2", "--M", "100", "--horizon", "1"]))
    assert all(t.M[0, 0] == 100.0 for t in hetero.types) and hetero.horizon == 1.0
    assert hetero.fractions == preset("hetero-2").fractions


def test_invalid_overrides_are_validated():
    with pytest.raises(ValueError, match="R must be symmetric positive definite"):
        game_from_args(_parse(["--R", "-1"]))


def test_help_shows_the_papers_values(capsys):
    p = argparse.ArgumentParser()
    add_game_arguments(p)
    with pytest.raises(SystemExit):
        p.parse_args(["--help"])
    text = capsys.readouterr().out
    paper = MinLQGParams.paper()
    for name in ("A", "B", "sigma", "Q", "R", "M"):
        assert f"(paper: {float(getattr(paper.types[0], name)[0, 0]):g})" in text
    assert f"(paper: {paper.horizon:g})" in text


def test_a_saved_model_is_scored_on_its_own_game_unless_asked():
    trained = MinLQGParams.paper(Q=10.0)
    params, note = scoring_game(_parse([]), trained)
    assert params == trained and note["source"] == "run" and note["same_as_trained"] is True
    assert not game_given(_parse([]))
    params, note = scoring_game(_parse(["--sigma", "3"]), trained)  # overrides apply to the trained game
    assert params == MinLQGParams.paper(Q=10.0, sigma=3.0)
    assert note["source"] == "command line" and note["same_as_trained"] is False and "DIFFERENT" in note["message"]
    params, note = scoring_game(_parse(["--preset", "paper"]), trained)  # a preset starts from the preset
    assert params == MinLQGParams.paper() and note["same_as_trained"] is False
    params, note = scoring_game(_parse(["--Q", "10"]), trained)
    assert params == trained and note["same_as_trained"] is True
    params, note = scoring_game(_parse([]), None)
    assert params == MinLQGParams.paper() and note["source"] == "default"
