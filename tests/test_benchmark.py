"""The benchmark (``python -m minlqg_env.benchmark``): a tiny sweep on the local backend (outputs,
resuming, a failing trial), the same sweep on a real local Ray instance, the statistics against
scipy, and the command's argument checks."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from helpers import cli_args, exit_code  # noqa: E402

import minlqg_env  # noqa: E402
from minlqg_env import suite  # noqa: E402
from minlqg_env.benchmark import (  # noqa: E402
    RESULT_COLUMNS,
    Trial,
    iqm,
    probability_of_improvement,
    run_sweep,
    stratified_bootstrap_ci,
    write_outputs,
)
from minlqg_env.commands import benchmark as bench_cmd  # noqa: E402
from minlqg_env.params import MinLQGParams, preset  # noqa: E402

TINY = cli_args(n_agents=8, n_steps=10, timesteps=400, eval_agents=40, eval_episodes=1, curve_agents=40)
TINY += cli_args(curve_episodes=1, eval_freq=200, no_plot=True)
SWEEP = ["--algos", "ppo", "--games", "paper", "--seeds", "0-1", "--workers", "2", "--no-progress"]


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "sweep"
    results = bench_cmd.run([*SWEEP, *TINY, "--out", str(out)])
    return out, results


def test_a_tiny_local_sweep_writes_every_output(local_sweep):
    out, results = local_sweep
    rows = _rows(out / "results.csv")
    assert tuple(rows[0]) == RESULT_COLUMNS
    assert [(r["algorithm"], r["game"], r["seed"], r["status"]) for r in rows] == [
        ("ppo", "paper", "0", "ok"),
        ("ppo", "paper", "1", "ok"),
    ]
    for row, result in zip(rows, results, strict=True):
        report = json.loads((out / row["trial"] / "report.json").read_text())  # a train.py run folder
        assert float(row["exploitability_pct"]) == pytest.approx(report["summary"]["exploitability_pct"], rel=1e-12)
        assert int(row["timesteps"]) == report["config"]["timesteps_done"] == 400
        assert (out / row["trial"] / "curves.csv").is_file() and (out / row["trial"] / "game.toml").is_file()
        assert [p["timesteps"] for p in result["curve"]] == [240, 400]  # on updates (rollouts of 80)
        _the_row_times_its_curve_csv(row, out / row["trial"] / "curves.csv")
    assert rows[0]["exploitability_pct"] != rows[1]["exploitability_pct"]  # the seeds differ
    lock = Path(minlqg_env.__file__).resolve().parent.parent / "constraints.txt"
    for row in rows:  # what the row is a result of
        assert row["game_hash"] == suite.game_hash(preset("paper")) and row["suite_version"] == suite.VERSION
        assert row["package_version"] == minlqg_env.__version__
        assert row["lock_hash"] == hashlib.sha256(lock.read_bytes()).hexdigest()
    board = (out / "leaderboard.md").read_text()
    assert "## paper" in board and "| ppo | 2 |" in board and "| *mfg-expert* (baseline) |" in board
    assert "| *zero* (baseline) |" in board and "exploitability % IQM [95% CI]" in board
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| 400 |" in board.split("## paper")[1].splitlines()[4]  # the cell's budget in agent-steps
    assert (out / "performance_profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    runs = json.loads((out / "marl_eval.json").read_text())["minlqg"]["paper"]["ppo"]  # BenchMARL's nesting
    for row, result in zip(rows, results, strict=True):
        run = runs[f"seed_{row['seed']}"]
        assert list(run) == ["step_0", "step_1", "absolute_metrics"]
        assert [run[s]["step_count"] for s in ("step_0", "step_1")] == [p["timesteps"] for p in result["curve"]]
        assert run["step_1"]["exploitability_pct"] == [result["curve"][1]["exploitability_pct"]]
        assert run["absolute_metrics"]["exploitability_pct"] == [pytest.approx(float(row["exploitability_pct"]))]
        assert run["absolute_metrics"]["return"] == [-result["cost"]]


def _the_row_times_its_curve_csv(row: dict, path: Path) -> None:
    """The row's time-to-threshold cells against its ``curves.csv`` read by hand: the agent-steps and CPU-seconds
    of the first line below 5, 2 and 1 % (empty cells when none is)."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    points = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]
    cpu = [float(p["cpu_seconds"]) for p in points]
    assert all(0 < a < b for a, b in zip(cpu, cpu[1:], strict=False))  # the training's CPU time goes on
    for tau in ("5", "2", "1"):
        first = next((p for p in points if float(p["exploitability_pct"]) < float(tau)), None)
        assert row[f"timesteps_to_{tau}pct"] == ("" if first is None else first["timesteps"])
        assert row[f"cpu_seconds_to_{tau}pct"] == ("" if first is None else first["cpu_seconds"])


def test_a_failing_trial_is_recorded_and_a_rerun_skips_finished_ones(local_sweep, tmp_path, capsys):
    out, _ = local_sweep
    train_args = tuple(json.loads((out / bench_cmd.SWEEP_FILE).read_text())["train_args"])
    bad = tmp_path / "broken.toml"
    bad.write_text(preset("paper").to_file(tmp_path / "ok.toml").read_text().replace("R = [[5.0]]", "R = [[-5.0]]"))
    trials = [bench_cmd.trial("ppo", "paper", s, train_args) for s in (0, 1)]
    trials.append(bench_cmd.trial("ppo", str(bad), 0, train_args))
    stamps = {t.name: t.result_path(out).stat().st_mtime_ns for t in trials[:2]}
    capsys.readouterr()
    results = run_sweep(trials, out, workers=2, progress=False)
    printed = capsys.readouterr().out
    assert "2 of 3 trial(s) already complete" in printed and "ppo-broken-seed0: FAILED" in printed
    assert {t.name: t.result_path(out).stat().st_mtime_ns for t in trials[:2]} == stamps  # not rerun
    failed = results[2]["row"]
    assert failed["status"] == "failed" and "types[0].R: R must be symmetric positive definite" in failed["error"]
    write_outputs(results, out, "ppo")
    rows = _rows(out / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "ok", "failed"] and "broken.toml" in rows[2]["error"]
    assert "2 of 3 trial(s) finished, 1 failed" in (out / "leaderboard.md").read_text()
    # the command resumes the sweep: nothing is trained again
    results = bench_cmd.run([*SWEEP, *TINY, "--out", str(out)])
    assert "2 of 2 trial(s) already complete" in capsys.readouterr().out
    assert [r["row"]["status"] for r in results] == ["ok", "ok"]
    assert {t.name: t.result_path(out).stat().st_mtime_ns for t in trials[:2]} == stamps


@pytest.mark.slow  # Ray's start-up and two workers' imports: the local sweep's rows again, through Ray (in .ci/run)
def test_the_ray_backend_gives_the_same_results(local_sweep, tmp_path):
    ray = pytest.importorskip("ray")
    out, local = local_sweep
    train_args = tuple(json.loads((out / bench_cmd.SWEEP_FILE).read_text())["train_args"])
    trials = [bench_cmd.trial("ppo", "paper", s, train_args) for s in (0, 1)]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_sweep(trials, tmp_path / "ray", backend="ray", progress=False)
    finally:
        ray.shutdown()
    for a, b in zip(local, remote, strict=True):
        keep = [c for c in RESULT_COLUMNS if c != "wall_seconds" and not c.startswith("cpu_seconds_to_")]
        assert {c: a["row"][c] for c in keep} == {c: b["row"][c] for c in keep}
        untimed = {"seconds": 0, "cpu_seconds": 0, "wall_seconds": 0}
        assert [dict(p, **untimed) for p in a["curve"]] == [dict(p, **untimed) for p in b["curve"]]
    assert (tmp_path / "ray" / "ppo-paper-seed1" / "model.zip").is_file()


# ----------------------------------------------------------------------------- statistics
def test_iqm_is_the_mean_of_the_middle_half():
    x = np.array([10.0, 1.0, 3.0, 2.0, 100.0, 4.0, 5.0, 6.0])
    assert iqm(x) == pytest.approx(np.mean(np.sort(x)[2:6]))
    assert iqm(np.array([1.0, 2.0, 9.0])) == pytest.approx(4.0)  # under four scores: the mean


def test_the_bootstrap_of_one_stratum_is_scipys_percentile_bootstrap():
    from scipy.stats import bootstrap

    x = np.random.default_rng(1).lognormal(size=12)
    point, low, high = stratified_bootstrap_ci([x], np.mean, n_resamples=20000, seed=3)
    ref = bootstrap((x,), np.mean, method="percentile", n_resamples=20000, random_state=4).confidence_interval
    assert point == pytest.approx(x.mean())
    assert low == pytest.approx(ref.low, rel=0.03) and high == pytest.approx(ref.high, rel=0.03)


def test_the_bootstrap_keeps_each_stratum_its_size():
    # resampling within strata: a constant stratum stays constant, so every resample is the same
    point, low, high = stratified_bootstrap_ci([[1.0, 1.0, 1.0], [7.0]], np.mean)
    assert point == low == high == pytest.approx(2.5)
    # an unstratified bootstrap of the same four numbers would vary
    _, low, high = stratified_bootstrap_ci([[1.0, 1.0, 1.0, 7.0]], np.mean)
    assert low < 2.5 < high


def test_probability_of_improvement_is_the_mann_whitney_statistic():
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(0)
    x, y = rng.normal(size=5), rng.normal(0.5, size=7)
    x[0] = y[0]  # a tie counts one half
    u = mannwhitneyu(y, x).statistic  # pairs with y > x (x better, lower is better), ties 1/2
    assert probability_of_improvement([x], [y]) == pytest.approx(u / (x.size * y.size))
    assert probability_of_improvement([[0.0], [5.0]], [[1.0], [1.0]]) == 0.5  # the mean over strata


# ------------------------------------------------------------------------------ the command
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seeds", "4-2"], "a seed range must be increasing"),
        (["--seeds", "a"], "expected seeds like 0-4"),
        (["--algos", "ppo,dqn"], "--algos: unknown algorithm 'dqn'"),
        (["--games", "paper,nope"], "--games nope: unknown game 'nope'"),
        (["--games", "papr"], "did you mean 'paper'"),
        (["--games", "random:5-2"], "a seed range must be increasing"),
        (["--games", "random:x"], "expected random:SEED or random:A-B"),
        (["--preset", "paper-q10", "--games", "paper"], "--games paper and --preset paper-q10 both name the games"),
        (["--game", "line-4", "--games", "paper,random:0-3"], "--games paper,random:0-3 and --game line-4 both name"),
        (["--games", "missing.toml"], "missing.toml: no such file"),
        (["--algo", "sac"], "--algo: set by the benchmark for each trial"),
        (["--see", "3"], "unrecognized arguments: --see 3"),
        (["--preset", "paper", "--game", "x.toml"], "not allowed with argument"),
        (["--ray-address", "auto"], "--ray-address is only used with --backend ray"),
        (["--algos", "ppo,sac", "--n-epochs", "3"], "--n-epochs does not apply to sac"),
        (["--learning-rate", "-1"], "argument --learning-rate: expected a positive finite number"),
        (["--workers", "0"], "argument --workers: expected a positive integer"),
        (["--reference", "sac"], "--reference sac: not one of --algos"),
    ],
)
def test_bad_values_are_refused_before_any_work(argv, message, tmp_path, capsys, monkeypatch):
    def no_work(*args, **kwargs):
        raise AssertionError("the sweep started")

    monkeypatch.setattr("minlqg_env.benchmark.sweep.run_sweep", no_work)
    out = tmp_path / "sweep"
    assert exit_code(bench_cmd.run, [*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and message in lines[0], err
    assert not out.exists()


def test_a_folder_of_other_files_or_options_is_refused(tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit):
        bench_cmd.run(["--out", str(other)])
    assert "is not a benchmark folder" in capsys.readouterr().err
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / bench_cmd.SWEEP_FILE).write_text(json.dumps({"train_args": ["--n-agents", "8"]}))
    with pytest.raises(SystemExit):
        bench_cmd.run(["--n-agents", "16", "--out", str(sweep)])
    assert "holds a sweep with other train.py options (--n-agents 8)" in capsys.readouterr().err


def test_a_trial_is_named_by_its_game_or_the_games_hash(tmp_path):
    paper = bench_cmd.trial("ppo", "paper", 0)
    assert paper.name == "ppo-paper-seed0" and paper.identity()["game_hash"] == suite.game_hash(preset("paper"))
    q10 = bench_cmd.trial("ppo", "paper", 0, ["--Q", "10"])
    played = MinLQGParams.paper(Q=10.0)  # --Q 10 on every type of the paper game
    assert q10.train_config(tmp_path).game == played
    assert q10.name == f"ppo-paper-Q10-{suite.short_hash(played)}-seed0" and q10.game_label == "paper-Q10"
    assert q10.identity()["game_hash"] == suite.game_hash(played) != paper.identity()["game_hash"]
    random7 = bench_cmd.trial("sac", "random:7", 2)
    assert random7.name == "sac-random-7-seed2" and random7.train_config(tmp_path).game == suite.random_game(7)
    assert "--game random:7" in " ".join(random7.argv(tmp_path))
    file = preset("paper-q10").to_file(tmp_path / "mine.toml")
    mine = bench_cmd.trial("ppo", str(file), 1)
    assert mine.name == f"ppo-mine-{suite.short_hash(preset('paper-q10'))}-seed1"
    mixed = bench_cmd.trial("ppo", "mixed-2", 0)
    assert mixed.name == "ppo-mixed-2-seed0" and mixed.train_config(tmp_path).game == suite.load("mixed-2")


def test_the_sweep_takes_every_suite_game_and_random_ranges(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(
        "minlqg_env.benchmark.sweep.run_sweep", lambda trials, *a, **k: seen.setdefault("t", trials) and []
    )
    monkeypatch.setattr("minlqg_env.benchmark.outputs.write_outputs", lambda *a, **k: [])
    games = ",".join([*suite.names(), "random:0-2"])
    bench_cmd.run(["--games", games, "--seeds", "0", "--out", str(tmp_path / "s")])
    names = [t.name for t in seen["t"]]
    assert names == [f"ppo-{g}-seed0" for g in suite.names()] + [f"ppo-random-{s}-seed0" for s in range(3)]


def test_seed_lists():
    assert bench_cmd.parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert bench_cmd.parse_seeds("0,2,5-6,2") == [0, 2, 5, 6]


def _synthetic(algo: str, game: str, seed: int, expl: float, status: str = "ok") -> dict:
    row = {c: "" for c in RESULT_COLUMNS}
    row.update(trial=f"{algo}-{game}-seed{seed}", algorithm=algo, game=game, seed=seed, status=status)
    if status == "ok":
        row.update(timesteps=400, wall_seconds=10.0, cost_gap_pct=expl / 2, exploitability_pct=expl, cdm_error=0.01)
        row.update(mean_path_error=0.1)
    curve = [{"timesteps": t, "exploitability_pct": expl * (3 - i)} for i, t in enumerate((100, 200, 300))]
    baselines = {"mfg-expert": {"cost_gap_pct": 0.0, "exploitability_pct": 0.01, "cdm_error": 0.002}}
    return {"row": row, "baselines": baselines if status == "ok" else {}, "curve": curve if status == "ok" else []}


def test_the_leaderboard_of_several_games_and_algorithms(tmp_path):
    scores = {("ppo", "paper"): [2.0, 3.0, 4.0], ("sac", "paper"): [1.0, 5.0, 6.0], ("ppo", "hetero-2"): [1.0, 1.5, 2]}
    scores[("sac", "hetero-2")] = [0.5, 0.7]
    results = [_synthetic(a, g, s, x) for (a, g), xs in scores.items() for s, x in enumerate(xs)]
    results.append(_synthetic("sac", "hetero-2", 2, 0.0, status="failed"))
    written = write_outputs(results, tmp_path, "ppo", command="minlqg-benchmark --algos ppo,sac")
    names = ["results.csv", "marl_eval.json", "leaderboard.md", "curves.png", "performance_profile.png"]
    assert [p.name for p in written] == names
    board = (tmp_path / "leaderboard.md").read_text()
    assert "11 of 12 trial(s) finished, 1 failed" in board and "Command: `minlqg-benchmark --algos ppo,sac`" in board
    assert board.index("## paper") < board.index("## hetero-2") < board.index("## all games")
    poi = probability_of_improvement([scores[("sac", "paper")]], [scores[("ppo", "paper")]])
    assert f"| sac | 3 | {iqm(np.array([1.0, 5.0, 6.0])):.2f} [" in board and f"| {poi:.2f} |" in board
    overall = probability_of_improvement(
        [scores[("sac", "paper")], scores[("sac", "hetero-2")]], [scores[("ppo", "paper")], scores[("ppo", "hetero-2")]]
    )
    aggregate = board[board.index("## all games") :]
    assert "| ppo | 2 |" in aggregate and f"| {overall:.2f} |" in aggregate and "(reference)" in aggregate
    assert board.count("| *mfg-expert* (baseline) |") == 2
    from minlqg_env.benchmark.outputs import curve_bands

    t, point, low, high = curve_bands(results)["paper"]["sac"]
    assert t.tolist() == [100, 200, 300] and np.all(low <= point) and np.all(point <= high)
    assert point[0] == pytest.approx(iqm(3 * np.array(scores[("sac", "paper")])))


# ------------------------------------------------------------------------ trials as configs
def test_a_trial_holds_a_train_config(tmp_path):
    from minlqg_env.suite import short_hash
    from minlqg_env.training import TrainConfig
    from minlqg_env.training.games import load_game

    trial = bench_cmd.trial("sac", "hetero-2", 3, ["--n-agents", "8", "--Q", "10", "--no-plot"])
    assert isinstance(trial, Trial) and isinstance(trial.config, TrainConfig)
    config = trial.train_config(tmp_path)
    assert (config.algorithm, config.seed, config.n_agents, config.plot) == ("sac", 3, 8, False)
    assert config.game == load_game(preset_name="hetero-2", overrides={"Q": 10.0})
    assert all(float(t.Q[0, 0]) == 10.0 for t in config.game.types)
    tag = f"hetero-2-Q10-{short_hash(config.game)}"  # an ad-hoc game: its label and its hash
    assert config.game_name == "hetero-2-Q10" and config.out == str(tmp_path / f"sac-{tag}-seed3")
    assert config.overwrite and config.command[0] == "train.py" and list(config.command[1:]) == trial.argv(tmp_path)


def test_a_failing_trial_reports_the_exception_message(tmp_path):
    from minlqg_env.benchmark import run_trial
    from minlqg_env.training import TrainConfig

    trial = Trial("sac", "paper", 0, TrainConfig(hyperparameters={"n_epochs": 3}))
    result = run_trial(trial, tmp_path)  # the config does not apply to the trial's algorithm: no training
    assert result["row"]["status"] == "failed"
    assert result["row"]["error"] == "ValueError: --n-epochs does not apply to sac"
    assert "Traceback" in (tmp_path / "logs" / "sac-paper-seed0.log").read_text()
    missing = Trial("ppo", str(tmp_path / "none.toml"), 0)
    error = run_trial(missing, tmp_path)["row"]["error"]
    assert error.startswith("ValueError: invalid game: game file") and "none.toml" in error
    assert json.loads(missing.result_path(tmp_path).read_text())["row"]["error"] == error
