"""The one mean-path converter :func:`minlqg_env.mfg.mean_path.as_mean_path` and :meth:`MeanPath.on_grid`."""

from __future__ import annotations

import re

import numpy as np
import pytest

from minlqg_env import preset
from minlqg_env.mfg import MeanPath, as_mean_path, mean_path, solve_equilibrium
from minlqg_env.mfg.mean_path import grid_times


def test_grid_times_end_exactly_at_the_horizon():
    times = grid_times(2.0, 7)
    assert times.shape == (8,) and times[0] == 0.0 and times[-1] == 2.0
    np.testing.assert_array_equal(times, 2.0 * (np.arange(8) / 7))


def test_samples_on_a_uniform_grid_come_back_exactly_on_that_grid():
    params = preset("planar-3")
    values = np.random.default_rng(0).normal(size=(11, 2))
    path = as_mean_path(params, values)
    np.testing.assert_array_equal(path.on_grid(10), values)
    np.testing.assert_allclose(path.on_grid(5), values[::2], rtol=1e-12, atol=1e-12)  # interpolated at the knots
    np.testing.assert_array_equal(path(grid_times(params.horizon, 20)), path.on_grid(20))


def test_on_grid_evaluates_any_other_path_at_the_grid_times():
    params = preset("paper")
    cdm_path = mean_path(params, [[0.3, 0.7]])
    np.testing.assert_array_equal(cdm_path.on_grid(9), cdm_path(grid_times(params.horizon, 9)))
    callable_path = as_mean_path(params, lambda t: [np.cos(t)])
    np.testing.assert_array_equal(callable_path.on_grid(4)[:, 0], np.cos(grid_times(params.horizon, 4)))
    with pytest.raises(ValueError, match="n_steps must be a positive integer"):
        cdm_path.on_grid(0)


def test_the_converter_accepts_the_equilibrium_and_a_cdm():
    params = preset("hetero-2")
    times = np.linspace(0, params.horizon, 13)
    equilibrium = solve_equilibrium(params).mean_path
    np.testing.assert_array_equal(as_mean_path(params, "equilibrium")(times), equilibrium(times))
    cdm = np.array([[0.2, 0.8], [0.6, 0.4]])
    path = as_mean_path(params, cdm)
    assert isinstance(path, MeanPath)
    np.testing.assert_array_equal(path(times), mean_path(params, cdm)(times))
    np.testing.assert_array_equal(path.cdm, cdm)


def test_an_array_that_is_no_distribution_keeps_the_samples_message():
    with pytest.raises(ValueError, match=re.escape("got an array of shape (1, 2)")):
        as_mean_path(preset("paper"), [[0.3, 0.3]])


@pytest.mark.parametrize("name", ["paper", "hetero-2", "planar-3"])
def test_with_n_steps_the_path_remembers_its_checked_grid_values(name):
    params = preset(name)
    values = np.linspace(-1.0, 1.0, 5 * params.n).reshape(5, params.n)
    for population in ("equilibrium", values, lambda t: np.full(params.n, t)):
        path = as_mean_path(params, population, n_steps=4)
        assert isinstance(path, MeanPath) and path.horizon == params.horizon and path.n == params.n
        grid = path.on_grid(4)
        assert grid.shape == (5, params.n) and np.all(np.isfinite(grid))
        grid[:] = np.nan  # a new array every call
        assert np.all(np.isfinite(path.on_grid(4)))
    np.testing.assert_array_equal(as_mean_path(params, values, n_steps=4).on_grid(4), values)


def test_with_n_steps_the_errors_name_the_population():
    params = preset("paper")
    with pytest.raises(ValueError, match=re.escape("population: a mean path array must have shape (n_steps + 1, n)")):
        as_mean_path(params, np.zeros((3, 1)), n_steps=4)
    with pytest.raises(TypeError, match="population must be"):
        as_mean_path(params, None, n_steps=4)
    with pytest.raises(ValueError, match="population: a mean-path callable must return 1 number"):
        as_mean_path(params, lambda t: [t, t], n_steps=4)
    with pytest.raises(ValueError, match="n_steps must be a positive integer"):
        as_mean_path(params, "equilibrium", n_steps=0)
