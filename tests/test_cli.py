"""The shared game options of the command-line tools."""

import argparse

import pytest

from minlqg_env import MinLQGParams, preset
from minlqg_env.cli import add_game_arguments, game_from_args, game_tag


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
