"""Tests written for the bugs that the planted-bug audit (``benchmarks/planted_bugs.py``) found missed.

Each test computes its expectation another way than the code does (by hand, Monte Carlo, quadrature, a
brute-force loop), on the asymmetric test games of ``tests/games.py`` where they matter. The bug each
test was written for is named in its docstring (``#id`` of :data:`benchmarks.planted_bugs.BUGS`).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from games import planar


# ------------------------------------------------------------------------------ benchmark/marl_eval.py
def _result(seed: int, status: str = "ok") -> dict:
    row = {"status": status, "game": "g", "algorithm": "ppo", "seed": seed, "timesteps": 200}
    row |= {"exploitability_pct": 1.5, "cost_gap_pct": 2.0, "equilibrium_cost": 10.0}
    curve = [
        {"timesteps": 100, "exploitability_pct": 4.0, "cost_gap_pct": 10.0, "equilibrium_cost": 10.0},
        {"timesteps": 200, "exploitability_pct": 1.5, "cost_gap_pct": 2.0, "equilibrium_cost": 10.0, "cost": 10.25},
    ]
    return {"row": row, "curve": curve, "cost": 10.2}


def test_marl_eval_steps_are_numbered_from_0_and_a_points_cost_is_j_star_times_one_plus_its_gap():
    """#11, #12: the curve's points are ``step_0, step_1``; a point without a cost has the return
    ``-J* (1 + gap / 100) = -10 x 1.1 = -11``; one with a cost ``-cost``; ``absolute_metrics`` is the row's
    final scoring (the result's cost); a failed trial is left out (worked by hand)."""
    from minlqg_env.benchmark.marl_eval import marl_eval_data

    data = marl_eval_data([_result(3), _result(4, status="failed")])
    run = data["minlqg"]["g"]["ppo"]
    assert list(run) == ["seed_3"]
    steps = run["seed_3"]
    assert list(steps) == ["step_0", "step_1", "absolute_metrics"]
    assert steps["step_0"]["step_count"] == 100 and steps["step_1"]["step_count"] == 200
    assert steps["step_0"]["return"] == [pytest.approx(-11.0, rel=1e-12)]
    assert steps["step_0"]["exploitability_pct"] == [4.0] and steps["step_0"]["cost_gap_pct"] == [10.0]
    assert steps["step_1"]["return"] == [-10.25]
    assert steps["absolute_metrics"] == {"return": [-10.2], "exploitability_pct": [1.5], "cost_gap_pct": [2.0]}


# ------------------------------------------------------------------------------ mfg/particles.py
def test_the_particles_start_from_the_correlated_initial_law():
    """#42: the particles at t = 0 of the planar game (initial_cov [[1.5, 0.6], [0.6, 0.7]]) have its mean
    and covariance, correlation included (40 000 draws: the standard error of an entry is below 0.011)."""
    from minlqg_env import mfg
    from minlqg_env.mfg.particles import simulate_particles

    params = planar()
    br = mfg.best_response(params, np.tile(params.initial_mean, (11, 1)), 0)
    sol = simulate_particles(br, n_particles=40_000, n_steps=10, seed=5, progress=False)
    assert sol.times[0] == 0.0
    x0 = sol.states[0]
    np.testing.assert_allclose(x0.mean(axis=0), params.initial_mean, atol=0.03)
    np.testing.assert_allclose(np.cov(x0.T), params.initial_cov, atol=0.05)


# ------------------------------------------------------------------------------ wrappers.py
@pytest.mark.parametrize(("name", "state_scale", "mean_scale"), [("two-types", 1.5, 3.5), ("planar", 1.5**0.5, 3.0)])
def test_the_observation_scales_are_the_initial_std_and_the_destinations_reach(name, state_scale, mean_scale):
    """#36: ``state_scale`` is the largest initial *standard deviation* (two-types: initial_cov 2.25 -> 1.5;
    planar: diagonal (1.5, 0.7) -> sqrt 1.5), ``mean_scale`` the largest destination coordinate (by hand)."""
    from games import game

    from minlqg_env.wrappers import ObservationScaling

    s = ObservationScaling.from_params(game(name))
    assert s.state_scale == pytest.approx(state_scale, rel=1e-12)
    assert s.mean_scale == pytest.approx(mean_scale, rel=1e-12)


# ------------------------------------------------------------------------------ mfg/gibbs.py
def test_the_gibbs_choice_map_of_a_scalar_game_with_initial_cov_2_25_matches_the_closed_loop_choices():
    """#40: n = 1 with initial_cov 2.25 (std 1.5, where a variance and a std differ) and l = 3: the gibbs
    choice map is the fraction of 20 000 Euler-Maruyama paths of the best response ending in each cell."""
    from games import three_destinations
    from test_pins_scoring import closed_loop_choices

    from minlqg_env import mfg

    params = three_destinations()
    cdm = [[0.3, 0.5, 0.2]]
    F = mfg.choice_map(params, cdm, method="gibbs")[0]
    n_paths = 20_000
    simulated = closed_loop_choices(params, cdm, n_paths, 100, seed=2)
    se = np.sqrt(F * (1 - F) / n_paths)
    assert np.all(np.abs(simulated - F) < 4 * se + 3e-3), (F, simulated, se)  # + the Euler bias


# ------------------------------------------------------------------------------ evaluation.py
def test_the_cost_ci_is_scipys_student_interval_over_the_episodes(equilibrium_of):
    """#25: ``cost_ci95`` is the half-width of the 95% Student interval of the mean episode cost
    (``scipy.stats.ttest_1samp(...).confidence_interval``, not the code's ``ppf``)."""
    from scipy.stats import ttest_1samp

    from minlqg_env import preset
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies.simple import ZeroControl

    params = preset("paper")
    r = evaluate(
        ZeroControl(params), params, n_agents=50, n_steps=20, episodes=4, seed=3, equilibrium=equilibrium_of("paper")
    )
    ci = ttest_1samp(r.episode_costs, 0.0).confidence_interval(0.95)
    assert r.cost_ci95 == pytest.approx(0.5 * (ci.high - ci.low), rel=1e-10)
    assert r.cost_mean == pytest.approx(0.5 * (ci.high + ci.low), rel=1e-12)


# ------------------------------------------------------------------------------ io.py
@pytest.mark.parametrize("error", [TypeError, KeyboardInterrupt, MemoryError])
def test_a_write_interrupted_by_any_exception_leaves_the_old_file_and_no_temporary_file(error, tmp_path, monkeypatch):
    """#27: not only an OSError: a TypeError, a Ctrl-C or a MemoryError during the write also removes the
    temporary file, and the old file is intact (the folder listed afterwards)."""
    import os

    from minlqg_env import io

    path = tmp_path / "report.json"
    path.write_text("old\n")

    def fail(fd):
        raise error("while syncing")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(error):
        io.atomic_write_text(path, "new\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
    assert path.read_text() == "old\n"


# ------------------------------------------------------------------------------ suite/random_games.py
@pytest.mark.parametrize("seed", [0, 7])
def test_a_random_games_fractions_replay_the_documented_draws(seed):
    """#30: n = 1, l = 2, k = 3 replayed from ``default_rng(seed).random`` in the documented order: 6 draws
    per type (A, b, r, s, q, m), the destinations ``U(-4, 4)`` to 3 significant digits (a draw within 2 of
    the first rejected), the mean and the covariance, then ``u_s ~ U(1, 2)``: the fractions are ``u_s / sum u``
    to 3 decimals, the last one 1 minus the others."""
    from minlqg_env import suite

    params = suite.random_game(seed, types=3)
    draws = iter(np.random.default_rng(seed).random(200))
    for _ in range(3 * 6):
        next(draws)
    first = float(f"{-4.0 + 8.0 * next(draws):.3g}")
    second = float(f"{-4.0 + 8.0 * next(draws):.3g}")
    while abs(second - first) < 2.0:
        second = float(f"{-4.0 + 8.0 * next(draws):.3g}")
    np.testing.assert_array_equal(params.destinations[:, 0], [first, second])  # the replay is in step
    next(draws), next(draws)  # the mean, the covariance
    u = np.array([next(draws) for _ in range(3)]) + 1.0
    head = [round(float(v), 3) for v in (u / u.sum())[:2]]
    assert params.fractions[:2] == pytest.approx(head, abs=1e-12)
    assert params.fractions[2] == pytest.approx(1.0 - sum(head), abs=1e-9)


# ------------------------------------------------------------------------------ commands/benchmark.py
@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0-4", [0, 1, 2, 3, 4]), ("3-3", [3]), ("0,2,5-6", [0, 2, 5, 6]), ("7", [7]), ("1-2,2-3", [1, 2, 3])],
)
def test_the_benchmarks_seed_ranges_include_both_ends(text, seeds):
    """#32: ``--seeds A-B`` is every seed from A to B, both included, each once (listed by hand), and the
    parser gives the command the same list."""
    from minlqg_env.commands.benchmark import build_parser, parse_seeds

    assert parse_seeds(text) == seeds
    assert build_parser().parse_args(["--seeds", text, "--out", "unused"]).seeds == seeds


# ------------------------------------------------------------------------------ mfg/riccati.py (the mean path)
def test_the_mean_path_of_a_vertex_cdm_is_the_realised_mean_of_its_population():
    """#38: two-types (fractions 0.7 / 0.3, types unequal in A, B, sigma, Q, R, M), everyone heading to p_0:
    the solver's ``xbar^{e_0}(t_k)`` is the empirical mean of 100 000 agents of :class:`MinLQGEnv` playing
    :class:`DestinationPolicy` (exact discretisation, 100 steps) within 0.015 (measured: 0.002; the path with
    the types weighed equally is 0.034 away)."""
    from games import two_types

    from minlqg_env import mfg
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.policies.best_response import DestinationPolicy

    params, n_steps = two_types(), 100
    policy = DestinationPolicy(params, 0)
    env = MinLQGEnv(params, n_agents=100_000, n_steps=n_steps)
    obs = env.reset_arrays(seed=0)
    realised = [env.x.mean(axis=0)]
    for _ in range(n_steps):
        obs = env.step_arrays(policy.predict(obs)[0])[0]
        realised.append(env.x.mean(axis=0))
    cdm = np.zeros((2, 3))
    cdm[:, 0] = 1.0
    path = mfg.mean_path(params, cdm)
    expected = np.array([path(t) for t in np.linspace(0.0, params.horizon, n_steps + 1)])
    assert np.abs(np.array(realised) - expected).max() < 0.015


# ------------------------------------------------------------------------------ training/scoring.py
def test_a_trained_policy_is_scored_on_the_evaluation_seed_not_the_training_seed():
    """#46: with ``seed=3, eval_seed=11`` every report of :func:`score` is the direct ``evaluate`` with seed 11
    (and not the one with seed 3), on the config's agents, episodes and steps."""
    from minlqg_env import preset
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies.simple import ZeroControl
    from minlqg_env.training.config import TrainConfig
    from minlqg_env.training.scoring import score

    params = preset("paper")
    config = TrainConfig(seed=3, eval_seed=11, eval_episodes=2, eval_agents=40, n_steps=20, baselines=False)
    reports = score(ZeroControl(params), "zero", config, None, progress=False)
    kw = {"n_agents": 40, "n_steps": 20, "episodes": 2}
    direct, other = (evaluate(ZeroControl(params), params, seed=s, **kw) for s in (11, 3))
    assert reports["zero"].seed == 11 and reports["zero"].n_agents == 40 and reports["zero"].episodes == 2
    np.testing.assert_array_equal(reports["zero"].episode_costs, direct.episode_costs)
    assert not np.array_equal(reports["zero"].episode_costs, other.episode_costs)


# ------------------------------------------------------------------------------ evaluation.py (the control variate)
def test_the_analytic_exploitability_of_two_types_uses_each_agents_own_value_function():
    """#50: two-types (7 and 3 agents of unequal types), zero control replayed by a plain loop: the analytic
    exploitability is the mean of ``J_i - V_{s_i}(0, x_i(0))`` with each agent's own type's best response to
    the realised mean path (recomputed here per type)."""
    from test_kills import _replayed_zero_control
    from test_pins_scoring import equilibrium

    from minlqg_env import mfg
    from minlqg_env.env import MinLQGEnv
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies.simple import ZeroControl

    eq = equilibrium("two_types")
    params, N, K, E, seed = eq.params, 10, 6, 3, 4
    report = evaluate(ZeroControl(params), params, n_agents=N, n_steps=K, episodes=E, seed=seed, equilibrium=eq)
    initial, means, costs = _replayed_zero_control(params, N, K, E, seed)
    path = means.mean(axis=0)
    types = MinLQGEnv(params, n_agents=N, n_steps=K).type_index
    assert types.tolist() == [0] * 7 + [1] * 3
    v0 = np.empty((E, N))
    for s in range(params.k):
        br = mfg.best_response(params, path, s)
        v0[:, types == s] = br.value(0.0, initial[:, types == s].reshape(-1, params.n)).reshape(E, -1)
    assert report.exploitability_analytic == pytest.approx((costs - v0).mean(), rel=1e-9)


# ------------------------------------------------------------------------------ testing.py (the paired interval)
def test_assert_not_worse_reports_scipys_paired_student_interval():
    """#53: the cost difference's ``± half-width (paired, 95%)`` is the one of ``scipy.stats.ttest_rel`` over
    the episodes' costs (the unbiased std: ddof = 1), from two direct evaluations on the same seeds."""
    import re

    from scipy.stats import ttest_rel

    from minlqg_env import preset
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import MFGExpert
    from minlqg_env.policies.simple import ZeroControl
    from minlqg_env.testing import assert_not_worse

    params = preset("paper")
    kw = {"n_agents": 60, "n_steps": 20, "episodes": 3, "seed": 6}
    zero, expert = ZeroControl(params), MFGExpert(params)
    with pytest.raises(AssertionError) as exc:
        assert_not_worse(zero, expert, params, margin=0.0, **kw)
    a, b = evaluate(zero, params, **kw), evaluate(expert, params, **kw)
    ci = ttest_rel(a.episode_costs, b.episode_costs).confidence_interval(0.95)
    half = 0.5 * (ci.high - ci.low) / b.cost_mean
    shown = re.search(r"cost [+-][0-9.]+% ± ([0-9.]+)% \(paired, 95%\)", str(exc.value))
    assert shown is not None, str(exc.value)
    assert float(shown.group(1)) == pytest.approx(100 * half, abs=6e-4)


# ------------------------------------------------------------------------------ benchmark/outputs.py (columns)
def test_a_leaderboard_rows_cdm_error_and_wall_time_are_the_means_over_its_seeds():
    """#57: three seeds with CDM errors 0.01, 0.02, 0.09 and wall times 10, 20, 90 s: the columns show the
    means 0.040 and 40 s (the medians would be 0.020 and 20 s; by hand)."""
    from helpers import leaderboard_cells
    from test_pins_benchmark import _result

    from minlqg_env.benchmark import leaderboard

    results = [_result("ppo", "paper", s, 1.0 + s) for s in range(3)]
    for r, cdm, wall in zip(results, (0.01, 0.02, 0.09), (10.0, 20.0, 90.0), strict=True):
        r["row"].update(cdm_error=cdm, wall_seconds=wall)
    cells = leaderboard_cells(leaderboard(results, "ppo"), "paper", "ppo")
    assert cells[5] == "0.040" and cells[6] == "40 s"


# ------------------------------------------------------------------------------ best_response_env.py (replays)
def test_a_finite_population_episode_is_a_function_of_its_reset_seed_even_with_a_random_policy():
    """#58: two-types, a learner among 10 agents whose others play :class:`RandomPolicy`: an episode reset with
    seed 0 after another episode is the episode of a fresh environment reset with seed 0 (the population's
    random numbers are replayed at every reset), while seed 5 gives another one."""
    from games import two_types

    from minlqg_env.best_response_env import BestResponseEnv
    from minlqg_env.policies.simple import RandomPolicy

    params = two_types()

    def episode(env, seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for u in (0.3, -0.2, 0.1):
            obs, reward, *_ = env.step(np.array([u]))
            out += [obs, np.array([reward])]
        return np.concatenate(out)

    make = lambda: BestResponseEnv(params, population=RandomPolicy(params, seed=3), n_agents=10, n_steps=3)  # noqa: E731
    fresh = episode(make(), 0)
    env = make()
    other = episode(env, 5)
    np.testing.assert_array_equal(episode(env, 0), fresh)
    assert not np.array_equal(other, fresh)


# ============================================================================== the second round (#60-84)
# ------------------------------------------------------------------------------ learning/distill.py
def test_the_distillation_samples_are_the_controls_the_environment_applies():
    """#62: a policy that asks for 4 x the action bound (with either sign) gives samples whose controls are
    exactly +-action_bound, and whose observations are those of a hand-run :class:`MinLQGEnv` on the
    documented seeds ``SeedSequence([seed, 0])`` stepped with the clipped controls (two-types, 2 episodes)."""
    from games import two_types

    from minlqg_env.env import MinLQGEnv
    from minlqg_env.learning.distill import population_samples

    params, N, K, E, seed, bound = two_types(), 8, 5, 2, 3, 2.0

    class Loud:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.where(obs[:, :1] >= 0.4, 4.0 * bound, -4.0 * bound), state

    obs, u = population_samples(Loud(), params, n_agents=N, n_steps=K, episodes=E, seed=seed, action_bound=bound)
    assert u.shape == (E * K * N, 1) and set(np.unique(u).tolist()) <= {-bound, bound}
    env = MinLQGEnv(params, n_agents=N, n_steps=K, action_bound=bound)
    rows = []
    for env_seed in np.random.SeedSequence([seed, 0]).generate_state(E):
        o = env.reset_arrays(seed=int(env_seed))
        for _ in range(K):
            rows.append(o.copy())
            o, *_ = env.step_arrays(np.where(o[:, :1] >= 0.4, bound, -bound))
    np.testing.assert_array_equal(obs, np.concatenate(rows))
    np.testing.assert_array_equal(u[:, 0], np.where(obs[:, 0] >= 0.4, bound, -bound))


# ------------------------------------------------------------------------------ evaluation.py (the ghosts)
def test_a_ghost_that_plays_the_agents_own_controls_pays_the_agents_own_cost():
    """#69: ghosts whose "best response" is zero control, shadowing a two-types population of 12 that plays
    zero control in :class:`MinLQGEnv`, pay exactly the costs the environment charged (the same initial
    states, noise increments and realised mean, the running cost against ``xbar(t_k)``, the left point); the
    realised mean moves (drift A != 0, noise), so the right point would charge other costs."""
    from games import two_types

    from minlqg_env.env import MinLQGEnv
    from minlqg_env.evaluation import shadow_best_response_costs

    params, N, K = two_types(), 12, 6
    env = MinLQGEnv(params, n_agents=N, n_steps=K)
    env.reset_arrays(seed=11)
    initial, zero, no_noise = env.x.copy(), np.zeros((N, 1)), np.zeros((N, 1))
    realised, increments = [env.x.mean(axis=0)], []
    for _ in range(K):
        before = env.x.copy()
        _, _, _, info = env.step_arrays(zero)
        increments.append(env.x - env.dynamics.step(before, zero, no_noise))
        realised.append(env.x.mean(axis=0))
    assert np.ptp(np.array(realised)) > 0.05  # a path that moves

    class Zero:
        def control(self, t, x):
            return np.zeros((np.shape(x)[0], 1))

    ghosts = shadow_best_response_costs(
        env.dynamics, [Zero(), Zero()], initial[None], np.array(realised)[None], np.array(increments)[None], 5.0
    )
    np.testing.assert_allclose(ghosts[0], info["cost"], rtol=1e-10)


# ------------------------------------------------------------------------------ io.py (non-finite floats)
def test_every_non_finite_float_is_written_as_null(tmp_path):
    """#71: NaN, +inf and -inf (Python and numpy floats, in arrays, tuples and dicts) become ``null``, so the
    strict JSON write (``allow_nan=False``) succeeds; finite floats are kept (the file read back by hand)."""
    import json

    from minlqg_env.io import atomic_write_json, to_jsonable

    value = {"a": float("inf"), "b": np.float64(-np.inf), "c": [np.nan, 1.5], "d": (np.array([np.inf, -2.0]),)}
    expected = {"a": None, "b": None, "c": [None, 1.5], "d": [[None, -2.0]]}
    assert to_jsonable(value) == expected
    atomic_write_json(tmp_path / "x.json", value)
    assert json.loads((tmp_path / "x.json").read_text()) == expected


# ------------------------------------------------------------------------------ commands/arguments.py
def test_a_unit_interval_option_takes_both_ends():
    """#74: ``--gae-lambda 0`` and ``1`` are in [0, 1] (both ends closed), ``-0.01`` and ``1.01`` are not: the
    option types of the command lines by hand."""
    import argparse

    from minlqg_env.commands.arguments import unit_interval

    assert unit_interval("0") == 0.0 and unit_interval("0.0") == 0.0 and unit_interval("1") == 1.0
    for text in ("-0.01", "1.01", "nan"):
        with pytest.raises(argparse.ArgumentTypeError):
            unit_interval(text)


def test_an_integer_option_refuses_a_number_that_is_not_integral():
    """#75: ``2.5e0``, ``1.5`` and ``2.5e-1`` are not integers (an option must not truncate them to 2, 1, 0);
    ``2.5e1`` = 25 and ``1e3`` = 1000 are (the counts and seeds of the command lines, by hand)."""
    import argparse

    from minlqg_env.commands.arguments import parse_integer, positive_int, seed

    assert positive_int("2.5e1") == 25 and seed("1e3") == 1000 and parse_integer("7") == 7
    for kind in (positive_int, seed):
        for text in ("2.5e0", "1.5", "2.5e-1", "0.999999"):
            with pytest.raises(argparse.ArgumentTypeError):
                kind(text)


# ------------------------------------------------------------------------------ wrappers.py (the mean's scale)
@pytest.mark.parametrize(("destinations", "reach"), [([-12.0, 0.5, 3.5], 12.0), ([-4.0, -1.0], 4.0)])
def test_the_mean_scale_is_the_largest_absolute_destination_coordinate(destinations, reach):
    """#77: ``mean_scale = max_j |p_j|_inf``: 12 for destinations (-12, 0.5, 3.5) and 4 for (-4, -1), where the
    largest destination coordinate without the absolute value is 3.5 and -1 (two-types' types, by hand)."""
    from games import two_types

    from minlqg_env.wrappers import ObservationScaling

    s = ObservationScaling.from_params(two_types().replace(destinations=destinations))
    assert s.mean_scale == reach and s.state_scale == 1.5


# ------------------------------------------------------------------------------ mfg/equilibrium.py (certified)
def test_a_particle_equilibrium_is_certified_only_when_its_residual_plus_two_standard_errors_is_within_tol():
    """#79: three-destinations with 200 particles and tol 0.06: the standard error of a fraction is about
    sqrt(1/4 / 200) = 0.035, so ``residual + 2 SE`` exceeds tol (not certified) although ``residual + SE``
    does not; ``residual_se`` is ``max sqrt((F (1 - F) + 1/n) / n)`` by hand (F within the residual of the CDM)."""
    from games import three_destinations

    from minlqg_env import mfg

    tol, n = 0.06, 200
    eq = mfg.solve_equilibrium(three_destinations(), method="particles", n_particles=n, tol=tol, seed=0)
    assert eq.n_particles == n and eq.residual <= tol
    F = np.asarray(eq.cdm)
    assert eq.residual_se == pytest.approx(float(np.sqrt((F * (1 - F) + 1 / n) / n).max()), abs=eq.residual / 10 + 1e-3)
    assert eq.residual + eq.residual_se <= tol < eq.residual + 2 * eq.residual_se
    assert eq.certified is False


# ------------------------------------------------------------------------------ training/config.py
@pytest.mark.parametrize(("timesteps", "freq"), [(2048, 205), (2041, 205), (999, 100), (801, 81)])
def test_the_default_curve_period_is_the_budget_over_the_points_rounded_up(timesteps, freq):
    """#83: without ``eval_freq`` the period is ``ceil(timesteps / CURVE_POINTS)`` (CURVE_POINTS = 10), at least
    one rollout (8 agents x 10 steps = 80 agent-steps): 2048 -> 205, 2041 -> 205, 999 -> 100, 801 -> 81 (by
    hand; rounded down they would be 204, 204, 99, 80)."""
    from minlqg_env import training
    from minlqg_env.training.defaults import CURVE_POINTS

    config = training.TrainConfig(n_agents=8, n_steps=10, timesteps=timesteps)
    assert CURVE_POINTS == 10 and config.update_steps == 80
    assert config.curve_freq == freq


def test_train_config_from_args_lets_the_explicit_fields_win_over_the_options(tmp_path):
    """#213: ``config_from_args(args, params, argv, **fields)`` (``--eval-only``'s run settings) keeps each explicit
    field over the value the parsed options give it, and the options' values where no field is given."""
    from minlqg_env.commands.train import build_parser, config_from_args
    from minlqg_env.params import MinLQGParams

    args = build_parser().parse_args(["--seed", "3", "--n-agents", "12"])
    fields = {"algorithm": "td3", "seed": 7, "eval_agents": 33, "out": str(tmp_path / "run"), "eval_seed": 0}
    config = config_from_args(args, MinLQGParams.paper(), [], **fields)
    assert {key: getattr(config, key) for key in fields} == fields
    assert config.n_agents == 12
    assert config_from_args(args, MinLQGParams.paper(), []).seed == 3


def test_a_benchmark_folder_of_a_sweep_without_train_options_refuses_other_options(tmp_path):
    """#210: a folder whose sweep recorded no train.py options (``[]``) is not resumed with ``--timesteps 5000``."""
    from minlqg_env.commands.benchmark import SWEEP_FILE, _out_problem

    (tmp_path / SWEEP_FILE).write_text(json.dumps({"train_args": [], "fp_iterations": 30, "benchmarl": []}))
    assert _out_problem(tmp_path, [], 30) is None
    problem = _out_problem(tmp_path, ["--timesteps", "5000"], 30)
    assert problem is not None and "other train.py options (none)" in problem


def test_a_resumed_runs_environments_are_seeded_from_its_seed_and_the_agent_steps_done(tmp_path, monkeypatch):
    """#207: a resume re-seeds the environments from ``(seed, agent-steps done)``: resumes of one run from two
    checkpoints, and the same checkpoint of two runs, get four different seeds, none the run's own."""
    from minlqg_env.training import run
    from minlqg_env.training.config import TrainConfig

    class Stop(Exception):
        pass

    seeds = {}

    def recording_venv(config, hp):
        seeds[key] = config.seed
        raise Stop

    monkeypatch.setattr(run, "make_venv", recording_venv)
    for seed in (0, 5):
        for done in (1000, 2000):
            key = (seed, done)
            (tmp_path / "config.json").write_text(json.dumps({"timesteps_done": done}))
            config = TrainConfig(seed=seed, out=str(tmp_path), resume=True)
            with pytest.raises(Stop):
                run._resumed_model(config, {}, None, tmp_path / "new")
    assert len(set(seeds.values())) == 4 and not {0, 5} & set(seeds.values()), seeds


def test_evaluate_command_scores_a_model_and_the_expert_with_the_models_action_bound():
    """#212: ``minlqg-evaluate --model`` scores the model and the expert beside it with the run's action bound (as
    ``train.py`` scores), here 0.5, which binds: their costs are ``evaluate``'s at that bound, not at the default."""
    from minlqg_env.commands.evaluate import _evaluate_all, build_parser
    from minlqg_env.evaluation import evaluate
    from minlqg_env.params import MinLQGParams
    from minlqg_env.policies import GreedyLQR, make_baseline

    class BoundedModel(GreedyLQR):
        action_bound = 0.5

    params = MinLQGParams.paper()
    model = BoundedModel(params)
    settings = {"n_agents": 8, "n_steps": 5, "episodes": 1, "seed": 3}
    args = build_parser().parse_args(["--no-progress"])
    got = _evaluate_all(args, {"model": model}, params, {}, settings)["model"]
    expert = make_baseline("mfg-expert", params)
    for key, policy in (("cost_mean", model), ("equilibrium_cost", expert)):  # J* = the expert's cost_mean
        want = evaluate(policy, params, action_bound=0.5, progress=False, **settings).cost_mean
        default = evaluate(policy, params, progress=False, **settings).cost_mean
        assert got[key] == pytest.approx(want, rel=1e-12) and want != pytest.approx(default), key


def test_evaluate_command_runs_a_models_finite_n_study_at_its_action_bound(monkeypatch):
    """``minlqg-evaluate --model RUN --finite-n ...`` studies the model at the run's action bound, as its scores are
    (#212's twin): the study is handed the model's bound, 0.5 here, and a baseline's study the default (None)."""
    from minlqg_env import evaluation
    from minlqg_env.commands.evaluate import _evaluate_all, build_parser
    from minlqg_env.params import MinLQGParams
    from minlqg_env.policies import GreedyLQR

    class BoundedModel(GreedyLQR):
        action_bound = 0.5

    calls = []

    def recording_study(policy, params, n_agents, **kwargs):
        calls.append(kwargs["action_bound"])
        return evaluation.FiniteNStudy("p", *(np.ones(1),) * 6, mean_field_cost=1.0)

    monkeypatch.setattr(evaluation, "finite_n_study", recording_study)
    params = MinLQGParams.paper()
    args = build_parser().parse_args(["--no-progress", "--finite-n", "2"])
    settings = {"n_agents": 8, "n_steps": 5, "episodes": 1, "seed": 3}
    _evaluate_all(args, {"model": BoundedModel(params)}, params, {}, settings)
    _evaluate_all(args, {"greedy-lqr": GreedyLQR(params)}, params, {}, settings)
    assert calls == [0.5, None]


@pytest.mark.parametrize("option", [["--episodes", "3"], ["--n-agents", "40"]])
def test_evaluate_command_refuses_settings_that_a_finite_n_study_does_not_use(option, tmp_path, capsys):
    """``--finite-n`` sets each size's population and episodes: ``--n-agents`` or ``--episodes`` beside it is one
    ``error:`` line and exit code 2, before any evaluation (they were ignored)."""
    from minlqg_env.commands import evaluate as evaluate_cmd

    with pytest.raises(SystemExit) as exc:
        evaluate_cmd.main(["--finite-n", "2,5", *option, "--json", str(tmp_path / "r.json"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and f"error: {option[0]}: not with --finite-n" in err[-1]
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize(("n", "k"), [(1, 2), (2, 1), (3, 3)])
def test_an_observation_scaling_divides_each_block_by_its_own_scale(n, k):
    """#224: ``[x / state_scale, t, xbar / mean_scale, one-hot]`` by hand, with the two scales apart (2 and 5), and the
    mean's columns 0 when it is not observed; the raw observation comes back from :meth:`invert`."""
    from minlqg_env.wrappers import ObservationScaling

    rng = np.random.default_rng(0)
    x, t, xbar = rng.normal(size=(4, n)), rng.random((4, 1)), rng.normal(size=(4, n))
    onehot = np.eye(k)[rng.integers(0, k, 4)] if k > 1 else np.zeros((4, 0))  # no type columns for one type
    raw = np.hstack([x, t, xbar, onehot]).astype(np.float32)
    scaled = ObservationScaling(n=n, k=k, state_scale=2.0, mean_scale=5.0).apply(raw)
    np.testing.assert_allclose(scaled, np.hstack([x / 2.0, t, xbar / 5.0, onehot]), rtol=1e-6)
    blind = ObservationScaling(n=n, k=k, state_scale=2.0, mean_scale=5.0, observe_mean=False).apply(raw)
    np.testing.assert_allclose(blind, np.hstack([x / 2.0, t, 0 * xbar, onehot]), rtol=1e-6)


# ------------------------------------------------------------------------------ round 8
@pytest.mark.parametrize(("initial_mean", "inside"), [(-0.3, (0.9, 1.0)), (0.3, (0.0, 0.1))])
def test_find_equilibria_finds_an_equilibrium_in_the_first_and_the_last_interval_of_its_scan(initial_mean, inside):
    """#235: on ``paper(Q=20, initial_mean=-0.3)`` the one equilibrium is r = 0.98, in the scan's last interval
    [0.9, 1] (r = 0.02 in its first for +0.3); an independent scan of G(r) - r on 41 points with Brent's method
    finds the same roots as ``find_equilibria``."""
    from scipy.optimize import brentq

    from minlqg_env import mfg
    from minlqg_env.params import MinLQGParams

    params = MinLQGParams.paper(Q=20, initial_mean=initial_mean)

    def excess(r: float) -> float:
        return float(mfg.choice_map(params, [[r, 1.0 - r]])[0, 0]) - r

    rs = np.linspace(0.0, 1.0, 41)
    f = [excess(r) for r in rs]
    roots = [brentq(excess, rs[i], rs[i + 1], xtol=1e-10) for i in range(len(rs) - 1) if f[i] * f[i + 1] < 0]
    assert len(roots) == 1 and inside[0] < roots[0] < inside[1]
    found = [float(eq.cdm[0, 0]) for eq in mfg.find_equilibria(params)]
    np.testing.assert_allclose(found, roots, atol=1e-6)


def test_a_sampled_mean_path_keeps_its_own_copy_of_the_values():
    """#237: ``as_mean_path(params, (times, values))`` interpolates a copy: writing into ``values`` afterwards does
    not move the path."""
    from minlqg_env.mfg.mean_path import as_mean_path
    from minlqg_env.params import MinLQGParams

    params = MinLQGParams.paper()
    times = np.linspace(0.0, params.horizon, 11)
    values = np.sin(times)[:, None].copy()
    path = as_mean_path(params, (times, values))
    before = np.array([path(t) for t in (0.0, 0.37, 1.5, params.horizon)])
    values[:] = 99.0
    after = np.array([path(t) for t in (0.0, 0.37, 1.5, params.horizon)])
    np.testing.assert_array_equal(after, before)
    np.testing.assert_allclose(before[:, 0], np.interp([0.0, 0.37, 1.5, params.horizon], times, np.sin(times)))


class _Amplified:
    """A policy that asks ``factor`` times another's controls (the environment clips them to its bound)."""

    def __init__(self, policy, factor: float, bound: float | None = None) -> None:
        self.policy, self.factor, self.bound, self.name = policy, factor, bound, "amplified"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        u, state = self.policy.predict(observation, state, episode_start, deterministic)
        u = self.factor * np.asarray(u, dtype=np.float64)
        return (u if self.bound is None else np.clip(u, -self.bound, self.bound)), state


def test_evaluate_scores_a_policy_past_the_bound_as_the_same_policy_clipped():
    """#238: the environment applies the clipped controls, so a policy asking 50 times greedy-LQR's controls at a
    bound of 3 moves the population exactly as the same controls clipped to 3 first: every number of the two
    reports, the ghosts' best-response costs included, is the same (the noise is recovered from the applied
    controls, not the asked ones)."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.params import MinLQGParams
    from minlqg_env.policies import make_baseline

    params = MinLQGParams.paper()
    greedy = make_baseline("greedy-lqr", params)
    settings = {"n_agents": 30, "n_steps": 20, "episodes": 2, "seed": 4, "action_bound": 3.0}
    asked = evaluate(_Amplified(greedy, 50.0), params, **settings)
    clipped = evaluate(_Amplified(greedy, 50.0, bound=3.0), params, **settings)
    free = evaluate(_Amplified(greedy, 50.0), params, **{**settings, "action_bound": 1e4})
    assert free.cost_mean != pytest.approx(clipped.cost_mean, rel=1e-3)  # the bound binds
    for key in ("cost_mean", "exploitability", "best_response_cost", "best_response_cost_analytic"):
        assert getattr(asked, key) == pytest.approx(getattr(clipped, key), rel=1e-12, abs=1e-12), key


def test_evaluate_does_not_score_a_policy_against_its_own_equilibrium_of_another_game():
    """#240: the expert of the paper's game scored on ``paper-q10`` is compared with ``paper-q10``'s equilibrium
    CDM (solved for it), not with the CDM of the game the expert was made for."""
    from minlqg_env import mfg
    from minlqg_env.evaluation import evaluate
    from minlqg_env.params import MinLQGParams, preset
    from minlqg_env.policies import MFGExpert

    paper, q10 = MinLQGParams.paper(), preset("paper-q10")
    own = mfg.solve_equilibrium(paper).cdm
    want = mfg.solve_equilibrium(q10).cdm
    assert np.abs(own - want).max() > 0.05  # the two games' equilibria are apart
    report = evaluate(MFGExpert(paper), q10, n_agents=20, n_steps=10, episodes=1, seed=2)
    np.testing.assert_allclose(report.equilibrium_cdm, want, atol=1e-6)


def test_fictitious_plays_j_star_of_each_iteration_is_the_experts_cost_on_that_iterations_episodes():
    """#242: history row k's J* is ``expert_cost`` on the episodes its policy was scored on, seeded from
    ``SeedSequence([seed, k])``, and its % metrics are relative to it; rows of different iterations see
    different episodes, so their J* differ."""
    from games import two_types

    from minlqg_env.evaluation import expert_cost
    from minlqg_env.learning import fictitious_play

    params = two_types()
    settings = {"n_agents": 6, "n_steps": 4, "episodes": 1}
    result = fictitious_play(params, "exact", 2, progress=False, seed=4, **settings)
    stars = []
    for row in result.history:
        seed = int(np.random.SeedSequence([4, row["iteration"]]).generate_state(1)[0])
        stars.append(expert_cost(params, seed=seed, **settings))
        assert row["equilibrium_cost"] == pytest.approx(stars[-1], rel=1e-12)
        assert row["exploitability_pct"] == pytest.approx(100 * row["exploitability"] / stars[-1], rel=1e-9)
    assert len(set(stars)) == len(stars)


def test_a_training_summarys_cost_ratio_is_the_policys_cost_over_the_experts():
    """#250: ``summary``'s ``cost_ratio`` (report.json, the headline's "cost x the expert's") is the policy's cost
    over J*, above 1 for zero control, and ``cost_gap_pct`` is 100 (ratio - 1)."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.params import MinLQGParams
    from minlqg_env.policies import make_baseline
    from minlqg_env.training.scoring import summary

    params = MinLQGParams.paper()
    settings = {"n_agents": 20, "n_steps": 10, "episodes": 1, "seed": 1}
    reports = {name: evaluate(make_baseline(name, params), params, **settings) for name in ("zero", "mfg-expert")}
    summ = summary(reports, "zero")
    ratio = reports["zero"].cost_mean / reports["mfg-expert"].cost_mean
    assert ratio > 2 and summ["cost_ratio"] == pytest.approx(ratio, rel=1e-12)
    assert summ["cost_gap_pct"] == pytest.approx(100 * (ratio - 1), rel=1e-9)


def test_every_planted_bug_still_applies_to_the_source():
    """Each bug of ``benchmarks/planted_bugs.py`` names text found exactly once in its file, so every round can be
    rerun: a change to a planted site must move its bug with it (the script's own check, as ``--list`` runs it)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    try:
        import planted_bugs
    finally:
        sys.path.pop(0)
    assert len(planted_bugs.BUGS) >= 264
    assert planted_bugs.check(planted_bugs.BUGS) == []
