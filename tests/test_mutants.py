"""Tests that kill the survivors of ``benchmarks/mutation.py`` (docs/testing.md, "Mutation testing").

Each test is named after the module whose mutants it kills, so the script selects it with ``-k``.
"""

from __future__ import annotations

import numpy as np
import pytest
from games import planar, two_types

from minlqg_env.benchmark.stats import iqm, probability_of_improvement, stratified_bootstrap_ci
from minlqg_env.shaping import TerminalPotential, terminal_potential


# ------------------------------------------------------------------------- minlqg_env/shaping.py
def test_shaping_gains_are_exactly_symmetric():
    # P(t) is symmetric; the solve leaves rounding asymmetry, which the gains average away
    # (kills swapaxes(gains, 1, 2) -> swapaxes(gains, 2, 2) and the like: no symmetrisation)
    for params in (planar(), two_types()):
        for s in range(params.k):
            gains = terminal_potential(params, s, 7)
            np.testing.assert_array_equal(gains, np.swapaxes(gains, 1, 2))


@pytest.mark.parametrize("bad", [-1, 2, [0, 2], [-1, 1], [0, 1, 5]])
def test_shaping_refuses_a_type_index_out_of_range_on_either_side(bad):
    # kills `types[0] < 0 or types[-1] >= k` -> `... and ...` and `>= k` -> `> k`
    with pytest.raises(ValueError, match=r"type_index must be in 0\.\.1, got \["):
        TerminalPotential(two_types(), 4, np.asarray(bad))


def test_shaping_accepts_every_type_in_range():
    potential = TerminalPotential(two_types(), 4, np.array([0, 1, 1, 0]))  # the bounds themselves are valid
    assert sorted(potential.gains) == [0, 1]


def test_shaping_type_index_defaults_to_type_zero():
    params, x = two_types(), np.linspace(-3.0, 4.0, 6).reshape(-1, 1)  # kills the default 0 -> 1
    np.testing.assert_array_equal(TerminalPotential(params, 4)(x, 1), TerminalPotential(params, 4, 0)(x, 1))
    assert not np.allclose(TerminalPotential(params, 4, 0)(x, 1), TerminalPotential(params, 4, 1)(x, 1))


# ------------------------------------------------------------------ minlqg_env/benchmark/stats.py
def test_stats_iqm_of_a_table_is_along_its_last_axis_by_default():
    table = np.array([[1.0, 2.0, 3.0, 100.0], [0.0, 10.0, 20.0, 30.0], [5.0, 6.0, 7.0, 8.0]])  # kills axis -1 -> 0
    np.testing.assert_allclose(iqm(table), [2.5, 15.0, 6.5])
    np.testing.assert_allclose(iqm(table, axis=0), [2.0, 6.0, 10.0, 46.0])  # three rows: nothing trimmed


def test_stats_refuses_no_strata_and_an_empty_stratum():
    # kills `not out or any(size == 0)` -> `not out and ...` (an empty list must be refused by its own message)
    for call in (lambda s: stratified_bootstrap_ci(s), lambda s: probability_of_improvement(s, s)):
        with pytest.raises(ValueError, match="strata must be a non-empty list of non-empty score arrays"):
            call([])
        for strata in ([[]], [[1.0, 2.0], []], [[], [3.0]]):  # (validation.real_array refuses these first)
            with pytest.raises(ValueError, match="strata must not be empty"):
                call(strata)


@pytest.mark.parametrize("confidence", [0.0, -0.5, 1.0, 1.5, 2.5])
def test_stats_refuses_a_confidence_outside_the_open_unit_interval(confidence):
    # kills positive=True -> False, `confidence >= 1` -> `> 1` and `>= 2`
    with pytest.raises(ValueError, match="confidence must be"):
        stratified_bootstrap_ci([[1.0, 2.0, 3.0]], confidence=confidence)


def test_stats_bootstrap_defaults_are_0_95_2000_resamples_and_seed_0():
    strata = [[0.3, 1.2, 2.5, 2.9, 4.4, 7.0], [9.5, 15.0, 11.0]]  # kills a changed default n_resamples or seed
    assert stratified_bootstrap_ci(strata) == stratified_bootstrap_ci(
        strata, iqm, confidence=0.95, n_resamples=2000, seed=0
    )
    x = [np.random.default_rng(2).lognormal(size=9)]  # the mean of a resample: (almost) no two alike
    default = stratified_bootstrap_ci(x, np.mean)
    assert default == stratified_bootstrap_ci(x, np.mean, n_resamples=2000, seed=0)
    assert default != stratified_bootstrap_ci(x, np.mean, n_resamples=2001)
    assert default != stratified_bootstrap_ci(x, np.mean, seed=1)


def test_stats_bootstrap_draws_every_seed_and_its_bounds_are_the_quantiles():
    # the max over resamples of [100, 0, 0, 0]: only a resample that drew seed 0 reaches 100
    point, low, high = stratified_bootstrap_ci([[100.0, 0.0, 0.0, 0.0]], np.max, confidence=0.9, n_resamples=4000)
    assert (point, low, high) == (100.0, 0.0, 100.0)  # P(max = 100) = 1 - (3/4)^4 = 0.68: both 5% tails differ
    rng = np.random.default_rng(7)
    x = np.array([0.5, 1.0, 4.0, 2.0, 8.0, 3.0])
    values = np.mean(x[rng.integers(0, x.size, size=(3000, x.size))], axis=-1)
    expected = np.quantile(values, [0.1, 0.9])
    _, low, high = stratified_bootstrap_ci([x], np.mean, confidence=0.8, n_resamples=3000, seed=7)
    np.testing.assert_allclose([low, high], expected, rtol=0, atol=0)


def test_stats_probability_of_improvement_refuses_unmatched_strata():
    with pytest.raises(ValueError, match="candidate and reference must have the same strata, got 2 and 1"):
        probability_of_improvement([[1.0], [2.0]], [[1.0]])
    assert probability_of_improvement([[1.0, 2.0]], [[2.0, 3.0]]) == pytest.approx((1 + 1 + 0.5 + 1) / 4)
