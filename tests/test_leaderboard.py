"""The sweep's result files beyond results.csv (issue 18, item 6) and fictitious play in the sweep (item 5):
``marl_eval.json`` read as marl-eval reads it, the leaderboard's cells (seeds, agent-steps, IQM and
stratified-bootstrap CIs) against an independent computation on the rows of ``results.csv``, the
performance profile, and an ``fp-exact`` trial against a direct ``fictitious_play`` + ``evaluate``.

The fictitious-play trials run in this process (:func:`run_trial`, no worker pool), on tiny
populations, so the module takes a few seconds."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from games import two_types
from helpers import cli_args, leaderboard_cells

from minlqg_env import suite
from minlqg_env.benchmark import run_trial, write_outputs
from minlqg_env.commands import benchmark as bench_cmd
from minlqg_env.evaluation import evaluate, expert_cost
from minlqg_env.learning import fictitious_play
from minlqg_env.mfg import solve_equilibrium

TINY = cli_args(n_agents=8, n_steps=10, eval_agents=40, eval_episodes=1, curve_agents=40, curve_episodes=1)
TINY += cli_args(no_plot=True, no_baselines=True)
ITERATIONS = 3
SEEDS = {"paper": (0, 1, 2), "two_types": (0, 1)}


@pytest.fixture(scope="module")
def fp_sweep(tmp_path_factory):
    """fp-exact on the paper's game (3 seeds) and on the asymmetric two-type game (2 seeds), and its outputs."""
    tmp = tmp_path_factory.mktemp("fp")
    games = {"paper": "paper", "two_types": str(two_types().to_file(tmp / "two_types.toml"))}
    trials = [bench_cmd.trial("fp-exact", g, s, TINY, ITERATIONS) for name, g in games.items() for s in SEEDS[name]]
    out = tmp / "sweep"
    results = [run_trial(t, out) for t in trials]
    write_outputs(results, out, "fp-exact")
    return out, trials, results


def _rows(out):
    with (out / "results.csv").open() as fh:
        return list(csv.DictReader(fh))


# -------------------------------------------------------------------------------- fp-exact
def test_an_fp_exact_trial_is_fictitious_play_scored_by_evaluate(fp_sweep):
    out, trials, results = fp_sweep
    assert [r["row"]["status"] for r in results] == ["ok"] * 5, [r["row"]["error"] for r in results]
    for trial, result in zip(trials, results, strict=True):
        if trial.seed != 1:
            continue
        row, params = result["row"], trial.params
        learned = fictitious_play(
            params, "exact", iterations=ITERATIONS, n_agents=8, n_steps=10, episodes=4, seed=1, progress=False
        )
        settings = {"n_agents": 40, "n_steps": 10, "episodes": 1, "seed": 12345}  # train.py's eval seed
        eq = solve_equilibrium(params)  # once for both (the trial solved it on its own)
        j_star = expert_cost(params, equilibrium=eq, **settings)
        direct = evaluate(learned.policy, params, equilibrium=eq, equilibrium_cost=j_star, **settings)
        assert row["algorithm"] == "fp-exact" and row["game_hash"] == suite.game_hash(params)
        assert row["equilibrium_cost"] == pytest.approx(j_star, rel=1e-12)
        assert row["exploitability_pct"] == pytest.approx(direct.exploitability_pct, rel=1e-9, abs=1e-9)
        assert row["cost_gap_pct"] == pytest.approx(direct.cost_gap_pct, rel=1e-9, abs=1e-9)
        assert row["timesteps"] == ITERATIONS * 8 * 10 * 4  # the population's agent-steps that fed a best response
        assert [p["timesteps"] for p in result["curve"]] == [k * 8 * 10 * 4 for k in range(ITERATIONS + 1)]
        hist = learned.history[-1]["exploitability_pct"]
        assert result["curve"][-1]["exploitability_pct"] == pytest.approx(hist, rel=1e-12)
        assert (out / row["trial"] / "report.json").is_file() and (out / row["trial"] / "learning.json").is_file()
    assert results[0]["row"]["trial"] == "fp-exact-paper-seed0"


def test_an_fp_trials_time_to_threshold_is_read_from_its_history(fp_sweep):
    """Each row of results.csv against its learning.json read by hand: the first iteration below 5, 2 and 1 %, its
    agent-steps (the measurements so far) and the loop's CPU-seconds; the leaderboard's medians of those rows."""
    out, _, _ = fp_sweep
    rows, crossed = _rows(out), 0
    for row in rows:
        history = json.loads((out / row["trial"] / "learning.json").read_text())["history"]
        cpu = [h["cpu_seconds"] for h in history]
        assert all(0 < a < b for a, b in zip(cpu, cpu[1:], strict=False))
        for tau in (5, 2, 1):
            first = next((h for h in history if h["exploitability_pct"] < tau), None)
            steps, seconds = row[f"timesteps_to_{tau}pct"], row[f"cpu_seconds_to_{tau}pct"]
            if first is None:
                assert steps == seconds == ""
                continue
            crossed += 1
            assert int(steps) == first["iteration"] * 8 * 10 * 4 and float(seconds) == first["cpu_seconds"]
    assert crossed >= 5  # the check has crossings to check (and the paper's iteration 0, zero control, is not one)
    assert all(row["timesteps_to_5pct"] != "0" for row in rows)
    board = (out / "leaderboard.md").read_text()
    table = board[board.index("## time to threshold\n") :]
    for game in SEEDS:
        cells = [line for line in table.splitlines() if line.startswith(f"| {game} | fp-exact |")][0].split("|")[3:6]
        for tau, cell in zip((5, 2, 1), cells, strict=True):
            got = [r for r in rows if r["game"] == game and r[f"timesteps_to_{tau}pct"] != ""]
            if not got:
                assert cell.strip() == f"not reached (0/{len(SEEDS[game])})"
                continue
            steps = np.median([int(r[f"timesteps_to_{tau}pct"]) for r in got])
            seconds = np.median([float(r[f"cpu_seconds_to_{tau}pct"]) for r in got])
            assert cell.strip() == f"{steps:,.0f} / {seconds:,.1f} s ({len(got)}/{len(SEEDS[game])})"


def test_the_command_accepts_the_fictitious_play_algorithms(tmp_path, capsys, monkeypatch):
    seen, out = {}, tmp_path / "sweep"

    def fake_sweep(trials, out, **kwargs):
        seen["trials"] = trials
        raise KeyboardInterrupt

    monkeypatch.setattr("minlqg_env.benchmark.sweep.run_sweep", fake_sweep)
    with pytest.raises(SystemExit):
        bench_cmd.run(["--algos", "fp-exact,fp-ppo,ppo", "--fp-iterations", "7", "--n-epochs", "3", "--out", str(out)])
    assert [(t.algo, t.fp_iterations) for t in seen["trials"][:3]] == [("fp-exact", 7)] * 3
    assert {t.algo for t in seen["trials"]} == {"fp-exact", "fp-ppo", "ppo"}
    capsys.readouterr()
    with pytest.raises(SystemExit):  # resuming with other iterations is refused
        bench_cmd.run(["--algos", "fp-exact,ppo", "--fp-iterations", "8", "--n-epochs", "3", "--out", str(out)])
    assert "holds a sweep with --fp-iterations 7" in capsys.readouterr().err


# ---------------------------------------------------------------------------- marl_eval.json
def test_marl_eval_json_is_nested_as_benchmarl_writes_it(fp_sweep):
    out, trials, results = fp_sweep
    data = json.loads((out / "marl_eval.json").read_text())
    # BenchMARL's JsonWriter (benchmarl/experiment/logger.py):
    #     self.run_data = {"absolute_metrics": {}}
    #     self.data = {environment_name: {task_name: {algorithm_name: {f"seed_{seed}": self.run_data}}}}
    #     step_metrics = {"step_count": total_frames}; step_metrics.update(metrics)   # metrics: lists
    #     self.run_data[f"step_{evaluation_step}"] = step_metrics
    assert list(data) == ["minlqg"] and list(data["minlqg"]) == ["paper", "two_types"]
    for result in results:
        row = result["row"]
        run = data["minlqg"][row["game"]]["fp-exact"][f"seed_{row['seed']}"]
        assert list(run) == [f"step_{k}" for k in range(ITERATIONS + 1)] + ["absolute_metrics"]
        for k, point in enumerate(result["curve"]):
            step = run[f"step_{k}"]
            assert step["step_count"] == point["timesteps"]
            assert step["exploitability_pct"] == [point["exploitability_pct"]]
            assert step["return"] == [-point["cost"]]  # marl-eval maximises: minus the cost
        absolute = run["absolute_metrics"]
        assert absolute["exploitability_pct"] == [row["exploitability_pct"]]
        assert absolute["cost_gap_pct"] == [row["cost_gap_pct"]]
        assert absolute["return"] == [pytest.approx(-row["equilibrium_cost"] * (1 + row["cost_gap_pct"] / 100))]


def _marl_eval_matrices(raw: dict, env: str) -> dict[str, dict[str, np.ndarray]]:
    """A transcription of what marl-eval (instadeepai/marl-eval, marl_eval/utils/data_processing_utils.py) does
    with the file, to check that every key it looks up is there:

    data_process_pipeline:  raw_data = lower_case_dictionary_keys(raw_data)
        for env, tasks in raw_data.items(): for task, algorithms in tasks.items():
            for algorithm, runs in algorithms.items(): for run, steps in runs.items():
                for step, metrics in steps.items(): for metric in metrics.keys():
                    if "step_count" not in metric: ...[f"mean_{metric}"] = np.mean(metrics[metric])
                    else: eval_interval_per_env.append(metrics[metric] - step_count)
    create_matrices_for_rliable:
        tasks = list(data_env.keys()); algorithms = list(data_env[tasks[0]].keys())
        runs = list(data_env[tasks[0]][algorithms[0]].keys())
        steps = list(data_env[tasks[0]][algorithms[0]][runs[0]].keys())
        absolute_metric_key = check_absolute_metric(steps)          # the step with "absolute" in its name
        absolute_metrics = list(data_env[...][runs[0]][absolute_metric_key].keys())
        metric_dictionary[metric][algorithm] = np.zeros(shape=(len(runs), len(tasks)))
        ... [i][j] = np.mean(data_env[task][algorithm][run][absolute_metric_key][metric])
        steps.remove(absolute_metric_key); for step in steps: ... data_env[task][algorithm][run][step][metric]
    """
    raw = json.loads(json.dumps(raw).lower())  # lower_case_dictionary_keys (and values, harmless here)
    for tasks in raw.values():
        for algorithms in tasks.values():
            for runs in algorithms.values():
                for steps in runs.values():
                    for metrics in steps.values():
                        for metric in [m for m in metrics if "step_count" not in m]:
                            metrics[f"mean_{metric}"] = float(np.mean(metrics[metric]))
    data_env = raw[env]
    tasks = list(data_env)
    algorithms = list(data_env[tasks[0]])
    runs = list(data_env[tasks[0]][algorithms[0]])
    steps = list(data_env[tasks[0]][algorithms[0]][runs[0]])
    absolute = next(s for s in steps if "absolute" in s)
    metrics = [m for m in data_env[tasks[0]][algorithms[0]][runs[0]][absolute] if m.startswith("mean_")]
    out: dict[str, dict[str, np.ndarray]] = {}
    for metric in metrics:
        for algorithm in algorithms:
            matrix = np.zeros((len(runs), len(tasks)))
            for i, run in enumerate(runs):
                for j, task in enumerate(tasks):
                    matrix[i, j] = np.mean(data_env[task][algorithm][run][absolute][metric])
                    for step in (s for s in steps if s != absolute):
                        assert np.isfinite(np.mean(data_env[task][algorithm][run][step][metric]))
            out.setdefault(metric, {})[algorithm] = matrix
    return out


def test_marl_eval_reads_the_file_unchanged(fp_sweep):
    out, _, _ = fp_sweep
    raw = json.loads((out / "marl_eval.json").read_text())
    # marl-eval's matrices are runs x tasks: give both games the same seeds, as marl-eval assumes
    del raw["minlqg"]["paper"]["fp-exact"]["seed_2"]
    matrices = _marl_eval_matrices(raw, "minlqg")
    assert set(matrices) == {"mean_return", "mean_exploitability_pct", "mean_cost_gap_pct"}
    rows = {(r["game"], int(r["seed"])): r for r in _rows(out)}
    expected = [[float(rows[(g, s)]["exploitability_pct"]) for g in ("paper", "two_types")] for s in (0, 1)]
    np.testing.assert_allclose(matrices["mean_exploitability_pct"]["fp-exact"], expected, rtol=1e-12)


# ------------------------------------------------------------------------------ leaderboard.md
def _ci(cell: str) -> tuple[float, float, float]:
    """``"1.23 [0.50, 2.00]"`` -> ``(1.23, 0.5, 2.0)``."""
    return tuple(float(v) for v in cell.replace("[", " ").replace("]", " ").replace(",", " ").split())


def _independent_iqm(x) -> float:
    """The interquartile mean by ranks: the scores ranked n // 4 to n - n // 4 - 1 (all of them below four)."""
    ranks = np.argsort(np.argsort(x))
    n = len(x)
    return float(np.asarray(x, dtype=float)[(ranks >= n // 4) & (ranks < n - n // 4)].mean())


def test_the_leaderboard_cells_are_the_iqm_and_bootstrap_of_the_rows(fp_sweep):
    from scipy.stats import bootstrap

    out, _, _ = fp_sweep
    board = (out / "leaderboard.md").read_text()
    rows = _rows(out)
    budget = f"{ITERATIONS * 8 * 10 * 4:,}"
    strata = []
    for game in ("paper", "two_types"):
        x = np.array([float(r["exploitability_pct"]) for r in rows if r["game"] == game])
        strata.append(x)
        cells = leaderboard_cells(board, game, "fp-exact")
        assert cells[1] == str(len(SEEDS[game])) and cells[-1] == budget  # seeds and agent-steps of the cell
        point, low, high = _ci(cells[2])
        ref = bootstrap((x,), _stat, method="percentile", n_resamples=20000, random_state=1).confidence_interval
        width = max(x.max() - x.min(), 0.01)
        assert point == pytest.approx(_independent_iqm(x), abs=0.005)
        assert low == pytest.approx(ref.low, abs=0.15 * width + 0.005)
        assert high == pytest.approx(ref.high, abs=0.15 * width + 0.005)
    cells = leaderboard_cells(board, "all games", "fp-exact")
    assert cells[1] == "2" and cells[-2:] == ["5", budget]  # games, runs, agent-steps
    point, low, high = _ci(cells[2])
    assert point == pytest.approx(_independent_iqm(np.concatenate(strata)), abs=0.005)
    rng = np.random.default_rng(7)  # a bootstrap stratified by game, written out with a loop
    draws = [_independent_iqm(np.concatenate([rng.choice(s, size=s.size) for s in strata])) for _ in range(4000)]
    ref_low, ref_high = np.quantile(draws, [0.025, 0.975])
    width = max(np.ptp(np.concatenate(strata)), 0.01)
    assert low == pytest.approx(ref_low, abs=0.15 * width + 0.005)
    assert high == pytest.approx(ref_high, abs=0.15 * width + 0.005)
    assert "performance_profile.png" in board


def _stat(a, axis):
    from scipy.stats import trim_mean

    return trim_mean(a, 0.25, axis=axis)


# --------------------------------------------------------------------------- performance profile
def test_the_performance_profile_is_the_fraction_of_runs_below_each_level(fp_sweep):
    from minlqg_env.benchmark.outputs import performance_profiles
    from minlqg_env.benchmark.stats import performance_profile

    out, _, results = fp_sweep
    assert (out / "performance_profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    x = [float(r["exploitability_pct"]) for r in _rows(out)]
    taus, fractions = performance_profiles(results)["fp-exact"]
    assert taus[0] <= 1.0 / np.sqrt(10) + 1e-12 and np.all(np.diff(np.log(taus)) > 0)  # log-spaced, 1% shown
    for tau, fraction in zip(taus, fractions, strict=True):
        assert fraction == sum(v < tau for v in x) / len(x)
    assert performance_profile([3.0, 1.0, 2.0, 2.0], [0.5, 1.0, 2.0, 2.5, 9.0]).tolist() == [0, 0, 0.25, 0.75, 1]


@pytest.mark.slow
def test_an_fp_ppo_trial_counts_its_oracles_agent_steps(tmp_path):
    trial = bench_cmd.trial("fp-ppo", "paper", 0, [*TINY, "--timesteps", "300"], 2)
    result = run_trial(trial, tmp_path)
    row = result["row"]
    assert row["status"] == "ok", row["error"]
    learning = json.loads((tmp_path / row["trial"] / "learning.json").read_text())
    assert learning["config"]["best_response"] == "ppo"
    oracle = learning["history"][-1]["agent_steps"]
    assert oracle >= 2 * 150  # the sweep's 300 agent-steps over 2 iterations, in whole rollouts
    assert row["timesteps"] == 2 * 8 * 10 * 4 + oracle
    assert [p["timesteps"] for p in result["curve"]] == [
        k * 8 * 10 * 4 + h["agent_steps"] for k, h in enumerate(learning["history"])
    ]
