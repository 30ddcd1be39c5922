"""Session fixtures: the solved equilibria of the presets, each computed once and only when asked for.

``equilibrium_of("paper")`` is ``solve_equilibrium(preset("paper"))``, solved on first use and
shared by the whole session, so collecting the tests solves nothing. The tests use ``paper``,
``paper-q10``, ``hetero-2`` (~2 s) and ``planar-3`` (~40 s).
"""

import functools

import pytest

from minlqg_env import preset
from minlqg_env.mfg import solve_equilibrium


@pytest.fixture(scope="session")
def equilibrium_of():
    """A function ``preset name -> Equilibrium``, cached for the session."""
    return functools.cache(lambda name: solve_equilibrium(preset(name)))
