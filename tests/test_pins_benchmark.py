"""Pins of the benchmark (issue 20), each against a second computation: the all-games CI is a
bootstrap stratified by game (a hand-written one, and a case where only stratification gives a
point interval), a cell of at least four seeds is their IQM (by hand, where it is not the mean),
the per-game CI is scipy's percentile bootstrap, and a rerun retries the failed trials and only
those (the sweep run with a stand-in for the trial function, so nothing trains)."""

from __future__ import annotations

import concurrent.futures as cf
import io
import re

import numpy as np
import pytest
from helpers import leaderboard_cells

from minlqg_env.benchmark import RESULT_COLUMNS, Trial, is_complete, leaderboard, run_sweep
from minlqg_env.benchmark import sweep as sweep_module
from minlqg_env.benchmark.trials import record_failure
from minlqg_env.io import atomic_write_json


def _result(algo: str, game: str, seed: int, expl: float, gap: float | None = None, status: str = "ok") -> dict:
    row = {c: "" for c in RESULT_COLUMNS}
    row.update(trial=f"{algo}-{game}-seed{seed}", algorithm=algo, game=game, seed=seed, status=status)
    if status == "ok":
        row.update(timesteps=400, wall_seconds=1.0, exploitability_pct=expl, cdm_error=0.01, mean_path_error=0.1)
        row.update(cost_gap_pct=expl / 2 if gap is None else gap)
    return {"row": row, "baselines": {}, "curve": []}


def _ci(cell: str) -> tuple[float, float, float]:
    point, low, high = re.fullmatch(r"(\S+) \[(\S+), (\S+)\]", cell).groups()
    return float(point), float(low), float(high)


def _hand_iqm(x) -> float:
    """The mean of the middle half, trimming floor(n / 4) scores from each end."""
    x = np.sort(np.asarray(x, dtype=float))
    cut = x.size // 4
    return float(np.mean(x[cut : x.size - cut]))


# ---------------------------------------------------------------------------------- the IQM
def test_a_cell_of_four_or_more_seeds_is_their_iqm_not_their_mean():
    expl = {"paper": [1.0, 2.0, 3.0, 100.0], "hetero-2": [4.0, 5.0, 6.0, 7.0, 80.0, 90.0, 0.5, 3.5]}
    gap = {"paper": [-50.0, 1.0, 2.0, 3.0], "hetero-2": [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 70.0]}
    results = [_result("ppo", g, s, x, gap[g][s]) for g, xs in expl.items() for s, x in enumerate(xs)]
    board = leaderboard(results, "ppo")
    for game in expl:
        cells = leaderboard_cells(board, game, "ppo")
        assert cells[1] == str(len(expl[game]))
        assert _hand_iqm(expl[game]) != pytest.approx(np.mean(expl[game]), abs=0.1)
        assert _ci(cells[2])[0] == pytest.approx(_hand_iqm(expl[game]), abs=0.005)
        assert _ci(cells[3])[0] == pytest.approx(_hand_iqm(gap[game]), abs=0.005)
    every = [x for xs in expl.values() for x in xs]  # all games: the IQM of every (game, seed) run
    assert _ci(leaderboard_cells(board, "all games", "ppo")[2])[0] == pytest.approx(_hand_iqm(every), abs=0.005)
    assert _hand_iqm([1.0, 2.0, 9.0]) == pytest.approx(4.0)  # (the hand IQM: below four scores, the mean)


# ------------------------------------------------------------------------------- the intervals
def test_a_games_interval_is_scipys_percentile_bootstrap_over_its_seeds():
    from scipy.stats import bootstrap, trim_mean

    x = np.array([0.3, 1.2, 2.5, 2.9, 4.4, 7.0, 9.5, 15.0])
    board = leaderboard([_result("sac", "paper", s, v) for s, v in enumerate(x)], "sac")
    point, low, high = _ci(leaderboard_cells(board, "paper", "sac")[2])
    ref = bootstrap(
        (x,), lambda a, axis: trim_mean(a, 0.25, axis=axis), method="percentile", n_resamples=20000, random_state=1
    ).confidence_interval
    assert point == pytest.approx(_hand_iqm(x), abs=0.005)
    assert low == pytest.approx(ref.low, abs=0.3) and high == pytest.approx(ref.high, abs=0.3)


def _hand_stratified_ci(strata, n_resamples: int, seed: int) -> tuple[float, float]:
    """Resample by a loop: every resample draws as many seeds as each game has, within each game."""
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(n_resamples):
        draw = np.concatenate([rng.choice(np.asarray(s, dtype=float), size=len(s), replace=True) for s in strata])
        values.append(_hand_iqm(draw))
    low, high = np.quantile(values, [0.025, 0.975])
    return float(low), float(high)


def test_the_all_games_interval_resamples_seeds_within_each_game():
    strata = {"paper": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], "hetero-2": [40.0, 60.0, 80.0]}
    results = [_result("td3", g, s, x) for g, xs in strata.items() for s, x in enumerate(xs)]
    point, low, high = _ci(leaderboard_cells(leaderboard(results, "td3"), "all games", "td3")[2])
    hand_low, hand_high = _hand_stratified_ci(list(strata.values()), 4000, seed=11)
    pooled_low, pooled_high = _hand_stratified_ci([[x for xs in strata.values() for x in xs]], 4000, seed=11)
    assert point == pytest.approx(_hand_iqm([x for xs in strata.values() for x in xs]), abs=0.005)
    assert low == pytest.approx(hand_low, abs=0.5) and high == pytest.approx(hand_high, abs=1.0)
    # (one pool of all the seeds gives another interval: about [2.8, 44.4] against [10.2, 19.2])
    assert abs(low - pooled_low) > 5 and abs(high - pooled_high) > 10


def test_constant_games_give_a_point_interval_only_when_resampled_within_games():
    # every game's seeds agree, the games differ: resampled within games, every resample is the same
    strata = {"paper": [1.0, 1.0, 1.0, 1.0], "hetero-2": [9.0, 9.0]}
    results = [_result("ppo", g, s, x) for g, xs in strata.items() for s, x in enumerate(xs)]
    point, low, high = _ci(leaderboard_cells(leaderboard(results, "ppo"), "all games", "ppo")[2])
    assert point == low == high == pytest.approx(_hand_iqm([1.0] * 4 + [9.0] * 2), abs=0.005)
    pooled_low, pooled_high = _hand_stratified_ci([[1.0] * 4 + [9.0] * 2], 2000, seed=0)
    assert pooled_low < point < pooled_high  # one pool of seeds would give an interval


# ---------------------------------------------------------------------------------- the rerun
class StandIn:
    """The trial function of the sweep, without training: records its calls, fails the trials named in ``fail``."""

    def __init__(self, fail: set[str]) -> None:
        self.fail, self.calls = fail, []

    def __call__(self, trial: Trial, out: str) -> dict:
        self.calls.append(trial.name)
        if trial.name in self.fail:
            return record_failure(trial, out, "RuntimeError: planted failure")
        result = _result(trial.algo, trial.game, trial.seed, 1.0 + trial.seed)
        trial.result_path(out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(trial.result_path(out), result)
        return result


@pytest.fixture
def in_process(monkeypatch):
    """Run the local backend's pool in threads of this process, so a stand-in trial function is used."""

    def pool(max_workers, mp_context=None):
        return cf.ThreadPoolExecutor(max_workers=max_workers)

    monkeypatch.setattr(sweep_module.cf, "ProcessPoolExecutor", pool)

    def use(stand_in: StandIn) -> StandIn:
        monkeypatch.setattr(sweep_module, "run_trial", stand_in)
        return stand_in

    return use


def test_a_rerun_retries_the_failed_trials_and_only_those(in_process, tmp_path):
    trials = [Trial("ppo", "paper", s) for s in range(4)]
    first = in_process(StandIn(fail={"ppo-paper-seed1", "ppo-paper-seed3"}))
    results = run_sweep(trials, tmp_path, workers=2, progress=False, stream=io.StringIO())
    assert sorted(first.calls) == [t.name for t in trials]
    assert [r["row"]["status"] for r in results] == ["ok", "failed", "ok", "failed"]
    assert [is_complete(t, tmp_path) for t in trials] == [True, False, True, False]
    stamps = {t.name: t.result_path(tmp_path).stat().st_mtime_ns for t in trials}

    second = in_process(StandIn(fail=set()))
    log = io.StringIO()
    results = run_sweep(trials, tmp_path, workers=2, progress=False, stream=log)
    assert sorted(second.calls) == ["ppo-paper-seed1", "ppo-paper-seed3"]
    assert [r["row"]["status"] for r in results] == ["ok"] * 4
    assert [r["row"]["exploitability_pct"] for r in results] == [1.0, 2.0, 3.0, 4.0]  # in the trials' order
    for name in ("ppo-paper-seed0", "ppo-paper-seed2"):
        assert Trial("ppo", "paper", int(name[-1])).result_path(tmp_path).stat().st_mtime_ns == stamps[name]
    assert "2 of 4 trial(s) already complete" in log.getvalue()

    third = in_process(StandIn(fail=set()))
    run_sweep(trials, tmp_path, workers=2, progress=False, stream=io.StringIO())
    assert third.calls == []  # nothing left to retry


def test_a_rerun_retries_a_trial_whose_result_file_is_unreadable(in_process, tmp_path):
    trials = [Trial("sac", "paper", s) for s in range(2)]
    in_process(StandIn(fail=set()))
    run_sweep(trials, tmp_path, workers=1, progress=False, stream=io.StringIO())
    trials[1].result_path(tmp_path).write_text('{"row": {"status": "ok"')  # cut short
    again = in_process(StandIn(fail=set()))
    results = run_sweep(trials, tmp_path, workers=1, progress=False, stream=io.StringIO())
    assert again.calls == ["sac-paper-seed1"] and [r["row"]["status"] for r in results] == ["ok", "ok"]
