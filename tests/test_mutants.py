"""Tests that kill the survivors of ``benchmarks/mutation.py`` (docs/testing.md, "Mutation testing").

Each test is named after the module whose mutants it kills, so the script selects it with ``-k``.
"""

from __future__ import annotations

import numpy as np
import pytest
from games import planar, two_types
from helpers import leaderboard_cells

from minlqg_env.benchmark import RESULT_COLUMNS, leaderboard, write_outputs
from minlqg_env.benchmark.outputs import curve_bands, write_curves_png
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


# ---------------------------------------------------------------- minlqg_env/benchmark/outputs.py
def _run(algo: str, game: str, seed: int, expl: float, status: str = "ok", curve=None, baselines=None) -> dict:
    row = {c: "" for c in RESULT_COLUMNS}
    row.update(trial=f"{algo}-{game}-seed{seed}", algorithm=algo, game=game, seed=seed, status=status)
    if status == "ok":
        row.update(timesteps=400, wall_seconds=2.0, exploitability_pct=expl, cost_gap_pct=expl / 3, cdm_error=0.01)
    return {"row": row, "baselines": baselines or {}, "curve": curve or []}


def _two_games() -> list[dict]:
    scores = {("ppo", "paper"): [2.0, 3.5, 4.1], ("sac", "paper"): [1.0, 5.2, 6.3], ("sac", "hetero-2"): [0.4, 0.9]}
    return [_run(a, g, s, x) for (a, g), xs in scores.items() for s, x in enumerate(xs)]


def test_outputs_the_reference_and_a_game_without_it():
    # kills the negated `"(reference)" if algo == reference else "n/a"` of the game table (and its twin)
    results = _two_games()
    board = leaderboard(results, "ppo")
    assert leaderboard_cells(board, "paper", "ppo")[4] == "(reference)"
    paper = probability_of_improvement([[1.0, 5.2, 6.3]], [[2.0, 3.5, 4.1]])
    assert leaderboard_cells(board, "paper", "sac")[4] == f"{paper:.2f}"
    assert leaderboard_cells(board, "hetero-2", "sac")[4] == "n/a"  # ppo did not play hetero-2
    assert leaderboard_cells(board, "hetero-2", "ppo")[:3] == ["ppo", "0", "(no finished seed)"]
    assert leaderboard_cells(board, "all games", "ppo")[4] == "(reference)"
    assert leaderboard_cells(board, "all games", "sac")[1:2] == ["2"]
    assert leaderboard_cells(board, "all games", "sac")[4] == f"{paper:.2f}"  # over the games both played


def test_outputs_the_all_games_section_only_for_several_games():
    one = [r for r in _two_games() if r["row"]["game"] == "paper"]  # kills `len(games) > 1` -> `>= 1`, `> 0`, `> 2`
    assert "## all games" not in leaderboard(one, "ppo")
    assert "## all games" in leaderboard(_two_games(), "ppo")


def test_outputs_each_game_shows_its_own_baselines_and_failures_are_counted():
    base = {
        g: {"zero": {"exploitability_pct": v, "cost_gap_pct": v / 2, "cdm_error": 0.5}}
        for g, v in [("a", 11.0), ("b", 22.0)]
    }
    results = [_run("ppo", g, s, 1.0 + s, baselines=base[g]) for g in ("a", "b") for s in range(2)]
    results.append(_run("ppo", "b", 2, 0.0, status="failed"))
    board = leaderboard(results, "ppo")
    assert "4 of 5 trial(s) finished, 1 failed (see results.csv)." in board
    for game, v in (("a", 11.0), ("b", 22.0)):
        assert leaderboard_cells(board, game, "*zero* (baseline)")[2:4] == [f"{v:.2f}", f"{v / 2:+.2f}"]
    assert "failed" not in leaderboard(results[:4], "ppo").split("\n")[2]


def _noisy(n: int = 12) -> list[dict]:
    x = np.random.default_rng(5).lognormal(size=(2, n))

    def curve(s: int) -> list[dict]:
        return [{"timesteps": t, "exploitability_pct": float(x[1, s]) * (4 - i)} for i, t in enumerate((100, 300))]

    return [_run("ppo", "paper", s, float(x[0, s]), curve=curve(s)) for s in range(n)]


def test_outputs_the_leaderboard_and_the_curves_default_to_seed_0():
    results = _noisy()  # kills a default seed 0 -> 1 in leaderboard, curve_bands and write_curves_png
    assert leaderboard(results, "ppo") == leaderboard(results, "ppo", seed=0) != leaderboard(results, "ppo", seed=1)
    for a, b in zip(curve_bands(results)["paper"]["ppo"], curve_bands(results, seed=0)["paper"]["ppo"], strict=True):
        np.testing.assert_array_equal(a, b)
    band, other = curve_bands(results)["paper"]["ppo"], curve_bands(results, seed=1)["paper"]["ppo"]
    assert not (np.array_equal(band[2], other[2]) and np.array_equal(band[3], other[3]))


def test_outputs_curve_bands_are_the_iqm_and_a_500_resample_bootstrap_on_the_first_seeds_points():
    results = _noisy()
    results[1]["curve"] = [{"timesteps": 50, "exploitability_pct": 8.0}, {"timesteps": 500, "exploitability_pct": 2.0}]
    t, point, low, high = curve_bands(results, seed=3)["paper"]["ppo"]
    assert t.tolist() == [100, 300]  # the first seed's points (kills curves[0] -> curves[1])
    values = np.array([[r["curve"][0]["exploitability_pct"], r["curve"][1]["exploitability_pct"]] for r in results])
    values[1] = [8.0 - 6.0 * 50 / 450, 8.0 - 6.0 * 250 / 450]  # seed 1 interpolated onto 100 and 300
    for j in range(2):
        expected = stratified_bootstrap_ci([values[:, j]], iqm, seed=3, n_resamples=500)
        assert (point[j], low[j], high[j]) == pytest.approx(expected, rel=1e-12)
        assert expected != stratified_bootstrap_ci([values[:, j]], iqm, seed=3, n_resamples=501)


def test_outputs_write_curves_png_plots_the_curve_bands(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    import minlqg_env.plots.training as training

    seen = []
    real = training.plot_sweep_curves
    monkeypatch.setattr(training, "plot_sweep_curves", lambda bands: seen.append(bands) or real(bands))
    results = _noisy()
    assert write_curves_png(results, tmp_path / "c.png") is True
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG" and [p.name for p in tmp_path.iterdir()] == ["c.png"]
    for a, b in zip(seen[0]["paper"]["ppo"], curve_bands(results, seed=0)["paper"]["ppo"], strict=True):
        np.testing.assert_array_equal(a, b)


def test_outputs_without_curves_no_png_is_written_or_listed(tmp_path):
    results = [_run("ppo", "paper", s, 1.0 + s) for s in range(2)]  # no curve: kills `return False` -> True/None
    assert write_curves_png(results, tmp_path / "curves.png") is False
    (tmp_path / "out").mkdir()
    written = write_outputs(results, tmp_path / "out", "ppo")
    files = ["results.csv", "marl_eval.json", "leaderboard.md", "performance_profile.png"]  # a profile needs no curve
    assert [p.name for p in written] == files
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(files)
    assert (tmp_path / "out" / "leaderboard.md").read_text().endswith("\n") and "## paper" in (
        tmp_path / "out" / "leaderboard.md"
    ).read_text()


# ----------------------------------------------------------------- minlqg_env/best_response_env.py
class _Zero:
    """A ``predict`` population that plays 0."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 1)), state


def test_best_response_env_a_finite_population_has_100_agents_by_default():
    from minlqg_env.best_response_env import BestResponseEnv

    env = BestResponseEnv(two_types(), population=_Zero(), n_steps=3)  # kills the default N 100 -> 101
    assert env.n_agents == 100 and env.mean_path is None
    assert BestResponseEnv(two_types(), population=_Zero(), n_agents=7, n_steps=3).n_agents == 7


def test_outputs_a_game_whose_trials_all_failed_keeps_its_table():
    """A game where every trial failed is still on the leaderboard: a table of ``(no finished seed)`` rows."""
    results = [*_two_games(), _run("ppo", "triple", 0, 0.0, status="failed"), _run("sac", "triple", 0, 0.0, "failed")]
    board = leaderboard(results, "ppo")
    assert "## triple" in board and "2 failed (see results.csv)" in board
    for algo in ("ppo", "sac"):
        assert leaderboard_cells(board, "triple", algo)[:3] == [algo, "0", "(no finished seed)"]


def test_stats_profile_thresholds_start_half_a_decade_below_the_floor_at_most():
    """A run at 1e-6 % does not stretch the profile's axis: the thresholds start at ``floor / sqrt(10)`` (documented:
    the smallest positive score clipped to [floor, 1]); above the floor they start half a decade below the smallest
    score, and they end half a decade above the largest (round 8's #244)."""
    from minlqg_env.benchmark.stats import profile_thresholds

    for scores, low, high in (([1e-6, 5.0], 1e-2, 5.0), ([0.3, 5.0], 0.3, 5.0), ([40.0, 50.0], 1.0, 50.0)):
        x = profile_thresholds(scores, num=7, floor=1e-2)
        assert x[0] == pytest.approx(low / 10**0.5, rel=1e-12) and x[-1] == pytest.approx(high * 10**0.5, rel=1e-12)
