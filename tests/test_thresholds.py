"""Time to threshold (issue 19, item 5): the first learning-curve point below 5%, 2% and 1% of J*, on
synthetic curves whose crossings are known by hand (a point exactly at a threshold, a curve that dips
below and comes back, one that never gets there, NaN and missing points) and against a plain loop on
random curves; the leaderboard's table against medians by hand; a result file of an earlier release;
and the learning curve's clocks (the curve's evaluations excluded; a resumed run continues them).
The real trials' rows against their own curves: ``test_benchmark.py`` (PPO, ``curves.csv``) and
``test_leaderboard.py`` (fictitious play, ``learning.json``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from minlqg_env.benchmark import RESULT_COLUMNS
from minlqg_env.benchmark.outputs import leaderboard
from minlqg_env.benchmark.thresholds import CPU_COLUMNS, STEPS_COLUMNS, THRESHOLD_COLUMNS, time_to_threshold
from minlqg_env.benchmark.trials import read_result

NAN = float("nan")


def _curve(expl, steps=None, cpu=None):
    steps = [100 * (i + 1) for i in range(len(expl))] if steps is None else steps
    cpu = [1.5 * (i + 1) for i in range(len(expl))] if cpu is None else cpu
    return [
        {"timesteps": t, "exploitability_pct": e, "cpu_seconds": c} for t, e, c in zip(steps, expl, cpu, strict=True)
    ]


# ------------------------------------------------------------------------------- one curve
def test_the_columns_are_steps_then_cpu_seconds_for_5_2_1_percent():
    assert STEPS_COLUMNS == ("timesteps_to_5pct", "timesteps_to_2pct", "timesteps_to_1pct")
    assert CPU_COLUMNS == ("cpu_seconds_to_5pct", "cpu_seconds_to_2pct", "cpu_seconds_to_1pct")
    assert set(THRESHOLD_COLUMNS) < set(RESULT_COLUMNS)
    assert RESULT_COLUMNS[-2:] == ("status", "error")


def test_the_crossing_is_the_first_point_strictly_below():
    # points:     100   200  300  400  500  600  700
    curve = _curve([10.0, 6.0, 4.9, 3.0, 2.0, 1.5, 0.9])
    cells = time_to_threshold(curve)
    assert list(cells) == list(THRESHOLD_COLUMNS)
    # 5%: 4.9 at 300 (6.0 is not below); 2%: 2.0 at 500 is *at* the threshold, not below: 1.5 at 600; 1%: 700
    assert [cells[c] for c in STEPS_COLUMNS] == [300, 600, 700]
    assert [cells[c] for c in CPU_COLUMNS] == [4.5, 9.0, 10.5]  # the same points' CPU-seconds
    assert all(isinstance(cells[c], int) for c in STEPS_COLUMNS)


def test_a_dip_below_counts_even_if_the_curve_comes_back_up():
    curve = _curve([8.0, 4.0, 6.0, 7.0, 1.8, 3.0], cpu=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    cells = time_to_threshold(curve)
    assert cells["timesteps_to_5pct"] == 200 and cells["cpu_seconds_to_5pct"] == 0.2  # not the re-crossing at 500
    assert cells["timesteps_to_2pct"] == 500 and cells["cpu_seconds_to_2pct"] == 0.5
    assert cells["timesteps_to_1pct"] is None and cells["cpu_seconds_to_1pct"] is None


def test_a_curve_that_never_gets_there_and_no_curve_give_empty_cells():
    assert time_to_threshold(_curve([80.0, 40.0, 5.0])) == dict.fromkeys(THRESHOLD_COLUMNS)  # 5.0 is not below 5
    assert time_to_threshold([]) == dict.fromkeys(THRESHOLD_COLUMNS)


def test_nan_and_missing_points_are_never_below():
    curve = _curve([NAN, 3.0, NAN, 0.5], cpu=[1.0, NAN, 3.0, 4.0])
    curve.insert(0, {"timesteps": 50, "exploitability_pct": None, "cpu_seconds": 0.5})  # JSON's null for NaN
    curve.insert(1, {"timesteps": 60, "exploitability_pct": "", "cpu_seconds": 0.6})  # an empty csv cell
    cells = time_to_threshold(curve)
    assert [cells[c] for c in STEPS_COLUMNS] == [200, 400, 400]
    assert cells["cpu_seconds_to_5pct"] is None  # the crossing point has no CPU-seconds: unknown, not another point's
    assert cells["cpu_seconds_to_2pct"] == cells["cpu_seconds_to_1pct"] == 4.0
    old = [{"timesteps": 10, "exploitability_pct": 0.1}]  # a curve of an earlier release: no cpu_seconds
    assert time_to_threshold(old) == {**dict.fromkeys(THRESHOLD_COLUMNS), **dict.fromkeys(STEPS_COLUMNS, 10)}


def _first_below_by_loop(curve, tau):
    for point in curve:
        value = point["exploitability_pct"]
        if value is not None and not math.isnan(value) and value < tau:
            return point["timesteps"], point["cpu_seconds"]
    return None, None


def test_random_curves_agree_with_a_loop():
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(0, 12))
        expl = rng.choice([0.5, 1.0, 1.9, 2.0, 4.0, 5.0, 7.0, NAN], size=n)  # ties at the thresholds, NaN
        steps = np.cumsum(rng.integers(1, 500, size=n)).tolist()
        curve = _curve(expl.tolist(), steps=steps, cpu=rng.uniform(0, 100, size=n).tolist())
        cells = time_to_threshold(curve)
        for tau, steps_col, cpu_col in zip((5, 2, 1), STEPS_COLUMNS, CPU_COLUMNS, strict=True):
            assert (cells[steps_col], cells[cpu_col]) == _first_below_by_loop(curve, tau)


# ---------------------------------------------------------------------------- the leaderboard
def _result(algo, game, seed, curve):
    row = {c: "" for c in RESULT_COLUMNS}
    row.update(trial=f"{algo}-{game}-seed{seed}", algorithm=algo, game=game, seed=seed, status="ok")
    row.update(timesteps=1000, wall_seconds=1.0, exploitability_pct=1.0, cost_gap_pct=0.5, cdm_error=0.01)
    row.update(mean_path_error=0.1, **time_to_threshold(curve))
    return {"row": row, "baselines": {}, "curve": curve}


def _table_row(board, game, algo):
    part = board[board.index("## time to threshold\n") :]
    rows = [line for line in part.splitlines() if line.startswith(f"| {game} | {algo} |")]
    assert len(rows) == 1, part
    return [c.strip() for c in rows[0].strip("|").split("|")][2:]


def test_the_leaderboard_gives_the_median_over_the_seeds_that_got_there():
    results = [
        _result("ppo", "paper", 0, _curve([9.0, 4.0, 1.5], steps=[100, 200, 300], cpu=[1.0, 2.0, 3.0])),
        _result("ppo", "paper", 1, _curve([3.0, 0.5], steps=[100, 200], cpu=[10.0, 20.0])),
        _result("ppo", "paper", 2, _curve([4.5, 4.0, 1.9], steps=[1000, 2000, 3000], cpu=[5.0, NAN, 7.0])),
        _result("ppo", "paper", 3, _curve([50.0, 20.0], steps=[100, 200], cpu=[1.0, 2.0])),
        _result("sac", "paper", 0, _curve([50.0, 20.0])),
        _result("sac", "paper", 1, []),  # no curve: not counted
        _result("td3", "paper", 0, []),
    ]
    board = leaderboard(results, "ppo")
    assert "## time to threshold" in board and "| game | algorithm | below 5% | below 2% | below 1% |" in board
    five, two, one = _table_row(board, "paper", "ppo")
    # below 5%: seeds 0 (200, 2 s), 1 (100, 10 s), 2 (1000, 5 s); seed 3 never: medians 200 and 5 s, 3 of 4
    assert five == "200 / 5.0 s (3/4)"
    # below 2%: seeds 0 (300, 3 s), 1 (200, 20 s), 2 (3000, 7 s): medians 300 and 7 s
    assert two == "300 / 7.0 s (3/4)"
    # below 1%: seed 1 only (200, 20 s)
    assert one == "200 / 20.0 s (1/4)"
    assert _table_row(board, "paper", "sac") == ["not reached (0/1)"] * 3
    assert _table_row(board, "paper", "td3") == ["no curve"] * 3
    # an even count: the median is the mean of the middle two, CPU-seconds unknown at the crossing: n/a
    even = [_result("a", "g", s, _curve([0.5], steps=[t], cpu=[NAN])) for s, t in enumerate((100, 400))]
    assert _table_row(leaderboard(even, "a"), "g", "a") == ["250 / n/a (2/2)"] * 3


def test_a_result_of_an_earlier_release_gets_its_cells_from_its_curve(tmp_path):
    result = _result("ppo", "paper", 0, _curve([6.0, 1.5], cpu=[2.0, 4.0]))
    for column in THRESHOLD_COLUMNS:
        del result["row"][column]
    (tmp_path / "old.json").write_text(json.dumps(result))
    row = read_result(tmp_path / "old.json")["row"]
    assert [row[c] for c in THRESHOLD_COLUMNS] == [200, 200, None, 4.0, 4.0, None]
    kept = _result("ppo", "paper", 0, _curve([6.0, 1.5]))
    kept["row"]["timesteps_to_5pct"] = 123  # a row that has the cells keeps them
    (tmp_path / "new.json").write_text(json.dumps(kept))
    assert read_result(tmp_path / "new.json")["row"]["timesteps_to_5pct"] == 123


# ------------------------------------------------------------------------ the curve's clocks
def test_the_curves_clocks_leave_out_its_evaluations(monkeypatch):
    """Each evaluation is made to burn 0.8 CPU-seconds and sleep 0.4 s: the training's clocks between two points
    (one rollout of 8 agents x 10 steps and one small update) stay far below that. The CPU bound leaves room for a
    thread pool's idle spinning, which the process's CPU clock counts (see the fictitious-play test below)."""
    pytest.importorskip("stable_baselines3")
    import time

    from stable_baselines3 import PPO

    from minlqg_env.integrations.sb3 import ExploitabilityCallback, vec_env
    from minlqg_env.params import MinLQGParams

    params = MinLQGParams.paper()
    real = ExploitabilityCallback._evaluate

    def slow(self, policy, name):
        start = time.thread_time()
        while time.thread_time() - start < 0.8:
            pass
        time.sleep(0.4)
        return real(self, policy, name)

    monkeypatch.setattr(ExploitabilityCallback, "_evaluate", slow)
    venv = vec_env(params, n_agents=8, n_steps=10, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=10, batch_size=40, n_epochs=1, seed=0)
    callback = ExploitabilityCallback(params, 80, n_agents=20, episodes=1, n_steps=10)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=320, callback=callback)
    cpu_all, wall_all = time.process_time() - cpu0, time.perf_counter() - wall0
    cpu = np.array([row["cpu_seconds"] for row in callback.history])
    wall = np.array([row["wall_seconds"] for row in callback.history])
    assert len(cpu) == 4 and np.all(np.diff(cpu) > 0) and np.all(np.diff(wall) > 0)
    assert np.all(np.diff(cpu) < 0.6) and np.all(np.diff(wall) < 0.3)  # each interval held a 0.8 / 1.2 s evaluation
    assert 0 < cpu[0] < 0.6 and 0 < wall[0] < 0.3  # one rollout and update: not the expert's scoring at the start
    total_cpu, total_wall = callback.clock.read()  # what config.json records for --resume
    assert cpu[-1] <= total_cpu < cpu_all - 4 * 0.8 and wall[-1] <= total_wall < wall_all - 4 * 1.2
    assert all(row["seconds"] >= 1.2 for row in callback.history)  # the evaluations' own wall time


def test_fictitious_plays_cpu_seconds_are_cpu_time_not_wall_time():
    """An oracle that sleeps 1.5 s per best response: the history's wall seconds hold the sleeps, its CPU-seconds do
    not. The CPU clock sums every thread of the process, and a BLAS or OpenMP pool's idle threads spin for a while
    after each call (on a CI machine with more cores an iteration of 8 agents took 0.3 CPU-seconds in 0.05 s of
    work), so the test asks for a sleep that no spin covers: at least 1 s of each iteration's wall time not in its
    CPU time."""
    import time

    from minlqg_env.learning import fictitious_play
    from minlqg_env.params import MinLQGParams
    from minlqg_env.policies import ZeroPolicy

    def sleepy(params, path, previous):
        time.sleep(1.5)
        return ZeroPolicy(params)

    cpu0 = time.process_time()
    history = fictitious_play(
        MinLQGParams.paper(), sleepy, iterations=2, n_agents=8, n_steps=10, episodes=1, progress=False
    ).history
    cpu, wall = (np.array([h[k] for h in history]) for k in ("cpu_seconds", "seconds"))
    assert np.all(np.diff(wall) >= 1.5) and np.all(np.diff(cpu) > 0) and np.all(np.diff(wall) - np.diff(cpu) > 1.0)
    assert 0 < cpu[-1] < time.process_time() - cpu0


def test_a_curve_csv_without_the_clocks_reads_as_nan(tmp_path):
    """A ``curves.csv`` of an earlier release (no ``cpu_seconds``) resumed: its rows are rewritten with empty
    cells, which read back as NaN -- never below a threshold, never a CPU time."""
    from minlqg_env.training.run import read_curves

    (tmp_path / "curves.csv").write_text("timesteps,exploitability_pct,cpu_seconds\n80,3.5,\n160,,2.5\n")
    rows = read_curves(tmp_path / "curves.csv")
    assert rows[0]["timesteps"] == 80 and rows[0]["exploitability_pct"] == 3.5 and math.isnan(rows[0]["cpu_seconds"])
    assert math.isnan(rows[1]["exploitability_pct"]) and rows[1]["cpu_seconds"] == 2.5
    assert time_to_threshold(rows) == {**dict.fromkeys(THRESHOLD_COLUMNS), "timesteps_to_5pct": 80}


def test_the_work_clock_counts_from_its_start_and_offsets_and_leaves_out_its_pauses():
    import time

    from minlqg_env.progress import CLOCK_KEYS, WorkClock

    clock = WorkClock(10.0, 20.0)
    assert clock.read() == (10.0, 20.0)  # not started: the offsets alone
    clock.start()
    outer = time.process_time(), time.perf_counter()
    start = time.thread_time()
    while time.thread_time() - start < 0.2:  # 0.2 CPU-seconds of work
        pass
    with clock.paused():
        time.sleep(0.5)
        start = time.thread_time()
        while time.thread_time() - start < 0.3:  # left out
            pass
    cpu, wall = clock.read()
    outer = time.process_time() - outer[0], time.perf_counter() - outer[1]
    # the burns are this thread's CPU (process_time also counts other threads); 0.02 s of slack for the
    # calls between start() and the outer readings: counting the pause would add 0.3 / 0.8 s
    assert 10.2 <= cpu < 10.0 + outer[0] - 0.28 and 20.2 <= wall < 20.0 + outer[1] - 0.48, (cpu, wall, outer)
    assert list(clock.row()) == list(CLOCK_KEYS)
    unknown = WorkClock(float("nan"), 0.0)
    unknown.start()
    assert math.isnan(unknown.read()[0]) and unknown.read()[1] >= 0


def test_a_restarted_work_clock_forgets_the_pauses_before_the_restart(monkeypatch):
    """``start()`` restarts the count: the pauses of the earlier start are not taken off the new one."""
    from minlqg_env.progress import WorkClock

    times = iter([(0.0, 0.0), (1.0, 1.0), (3.0, 4.0), (10.0, 10.0), (11.0, 12.0)])  # start, pause, restart, read
    monkeypatch.setattr(WorkClock, "_now", staticmethod(lambda: next(times)))
    clock = WorkClock(5.0, 7.0)
    clock.start()
    with clock.paused():  # 2 CPU-s and 3 wall-s left out of the first count
        pass
    clock.start()
    assert clock.read() == (6.0, 9.0)  # the offsets and the 1 and 2 s since the restart
