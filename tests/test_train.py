"""The training command (``python train.py``, :mod:`minlqg_env.commands.train`): a tiny end-to-end
run (train, save, reload, score, report), its options, the time budget (with a fake clock), run
folders that are never replaced without ``--overwrite``, Ctrl-C (a real SIGINT to a subprocess),
and one slow run that must learn something (beat zero control)."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from helpers import cli_args, error_line, exit_code, interrupt_after, popen_as_in_a_terminal, side_by_side  # noqa: E402

from minlqg_env import training  # noqa: E402
from minlqg_env.commands import game_options  # noqa: E402
from minlqg_env.commands import train as train_cmd  # noqa: E402
from minlqg_env.training import models as training_models  # noqa: E402
from minlqg_env.training import scoring as training_scoring  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# --max-train-minutes 0 (the default): no wall-clock budget, so the tiny runs are reproducible on a busy machine
TINY = cli_args(n_agents=8, n_steps=10, timesteps=400, eval_agents=40, eval_episodes=2, no_progress=True)
TINY += cli_args(max_train_minutes=0)
RUN_FILES = ("model.zip", "vecnormalize.pkl", "config.json", "report.json")
POLICIES = ("mfg-expert", "lqr-commit", "greedy-lqr", "zero", "random")


def _check_report(report: dict, label: str) -> None:
    assert set(report) >= {"config", "summary", "table", "evaluation", "reports", "scored_game"}
    assert list(report["reports"]) == [label, *POLICIES]
    summ = report["summary"]
    assert summ["policy"] == label
    assert math.isfinite(summ["cost"]) and summ["cost"] > 0
    assert summ["cost_ratio"] == pytest.approx(summ["cost"] / summ["equilibrium_cost"])
    assert summ["equilibrium_cost"] == report["reports"]["mfg-expert"]["cost_mean"]
    assert set(summ["goal"]) == {"cost_within_5pct", "exploitability_under_5pct"}
    for r in report["reports"].values():
        assert r["n_agents"] == 40 and r["episodes"] == 2 and r["seed"] == 12345
        assert math.isfinite(r["cost_mean"]) and math.isfinite(r["exploitability"])
    assert report["table"].count("\n") == 1 + len(report["reports"])


def _refused(argv: list[str], capsys) -> str:
    assert exit_code(train_cmd.run, argv) == 2
    return error_line(capsys)


def test_train_smoke_saves_reloads_and_scores(tmp_path, capsys):
    out = tmp_path / "run"
    report = train_cmd.run([*TINY, "--out", str(out)])
    for name in (*RUN_FILES, "comparison.png"):
        assert (out / name).is_file(), name
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging folder left
    on_disk = json.loads((out / "report.json").read_text())  # strict JSON (no NaN)
    assert on_disk == report
    _check_report(report, "ppo (trained)")
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == "ppo" and config["timesteps_done"] >= 400 and config["interrupted"] is False
    assert config["name"] == "run" and config["stopped_by_time_limit"] is False
    assert config["obs_scaling"]["state_scale"] == 1.0 and config["obs_scaling"]["mean_scale"] == 10.0
    assert config["action_bound"] == 100.0
    assert config["hyperparameters"]["gamma"] == 1.0
    assert report["scored_game"]["source"] == "run"
    printed = capsys.readouterr().out
    assert report["table"] in printed and "| ppo (trained) |" in printed
    if (out / "tb").exists():  # TensorBoard logs when tensorboard is installed
        assert any((out / "tb").rglob("events.out.tfevents.*"))

    # --eval-only --model scores the saved model identically (same seeds)
    again = train_cmd.run(
        [
            "--eval-only",
            "--model",
            str(out / "model.zip"),
            "--out",
            str(tmp_path / "eval"),
            "--n-steps",
            "10",
            "--eval-agents",
            "40",
            "--eval-episodes",
            "2",
            "--no-progress",
            "--no-plot",
        ]
    )
    assert again["reports"]["ppo (trained)"]["cost_mean"] == pytest.approx(
        report["reports"]["ppo (trained)"]["cost_mean"], rel=1e-9
    )
    assert (tmp_path / "eval" / "report.json").is_file()
    assert not (tmp_path / "eval" / "model.zip").exists()


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_train_off_policy_smoke(tmp_path, algo):
    out = tmp_path / algo
    report = train_cmd.run([*TINY, "--algo", algo, "--out", str(out), "--no-baselines", "--no-plot"])
    assert list(report["reports"]) == [f"{algo} (trained)", "mfg-expert"]
    assert all((out / name).is_file() for name in RUN_FILES)


def test_the_learning_rate_decays_over_the_requested_steps():
    schedule = training.PlannedLinearSchedule(5e-4, 1e-4, planned=1000)
    assert schedule(1.0) == 5e-4
    schedule.done = 250
    assert schedule(0.123) == pytest.approx(4e-4)  # SB3's progress_remaining is not used
    schedule.done = 5000
    assert schedule(0.0) == pytest.approx(1e-4)


def _fake_model():
    return types.SimpleNamespace(num_timesteps=0, get_env=lambda: None)


def _started_callback(schedule, now: list[float], seconds: float | None = 100.0):
    """The training callback on a fake model, its clock ``now[0]``, started: ``(callback, model)``."""
    cb = training.training_callback(schedule, seconds=seconds, clock=lambda: now[0])
    model = _fake_model()
    cb.init_callback(model)
    cb.on_training_start({}, {})
    return cb, model


def test_time_budget_projects_the_run_that_fits():
    """With a fake clock: the plan shrinks to the steps that fit, the schedule follows, the deadline stops."""
    now = [0.0]
    schedule = training.PlannedLinearSchedule(1.0, 0.0, planned=100_000)
    cb, model = _started_callback(schedule, now)
    now[0], model.num_timesteps = 5.0, 1000  # before 10% of the budget: no projection yet
    assert cb.on_step() and schedule.planned == 100_000 and not cb.triggered
    now[0], model.num_timesteps = 20.0, 4000  # 200 steps/s -> 20 000 fit in 100 s
    assert cb.on_step() and schedule.planned == 20_000 and cb.triggered
    assert schedule(1.0) == pytest.approx(1.0 - 4000 / 20_000)
    now[0], model.num_timesteps = 60.0, 9000  # slower now: 150 steps/s -> 15 000
    assert cb.on_step() and schedule.planned == 15_000
    now[0], model.num_timesteps = 101.0, 14_900  # past the deadline: stop, and what was done is the plan
    assert not cb.on_step() and cb.triggered and schedule.planned == 14_900


def test_fast_training_keeps_the_request():
    now = [0.0]
    schedule = training.PlannedLinearSchedule(1.0, 0.0, planned=1000)
    cb, model = _started_callback(schedule, now)
    now[0], model.num_timesteps = 20.0, 500  # 25 steps/s: 2500 would fit, 1000 were asked for
    assert cb.on_step() and schedule.planned == 1000 and not cb.triggered
    now[0], model.num_timesteps = 40.0, 1000  # the request is done: stop
    assert not cb.on_step() and not cb.triggered
    no_budget = training.training_callback(schedule, seconds=None, clock=lambda: 1e9)
    no_budget.init_callback(model)
    no_budget.on_training_start({}, {})
    model.num_timesteps = 700
    assert no_budget.on_step() and schedule.done == 700


def test_time_limit_stops_training(tmp_path):
    report = train_cmd.run(
        [
            *TINY,
            "--timesteps",
            "100000",
            "--max-train-minutes",
            "1e-6",
            "--no-baselines",
            "--no-plot",
            "--out",
            str(tmp_path / "run"),
        ]
    )
    config = report["config"]
    assert config["stopped_by_time_limit"] is True
    assert config["timesteps_done"] < 100000 and config["timesteps_planned"] < 100000


def test_scale_options(tmp_path):
    report = train_cmd.run(
        [
            *TINY,
            "--state-scale",
            "2",
            "--mean-scale",
            "5",
            "--no-baselines",
            "--no-plot",
            "--out",
            str(tmp_path / "run"),
        ]
    )
    assert report["config"]["obs_scaling"] == {"n": 1, "k": 1, "state_scale": 2.0, "mean_scale": 5.0}


def test_game_options():
    args = train_cmd.build_parser().parse_args(["--Q", "10"])
    params = game_options.game_from_args(args)
    assert params.types[0].Q[0, 0] == 10.0 and params.types[0].M[0, 0] == 500.0
    assert game_options.game_tag(args) == "paper-Q10"
    args = train_cmd.build_parser().parse_args(["--preset", "hetero-2", "--sigma", "2", "--horizon", "3"])
    params = game_options.game_from_args(args)
    assert params.k == 2 and params.horizon == 3.0
    assert all(t.sigma[0, 0] == 2.0 for t in params.types)


_TIMINGS = {"seconds", "total_seconds", "train_seconds", "timings", "eval_seconds", "overhead", "command"}
_TIMINGS |= {"train_cpu_seconds", "train_wall_seconds"}


def _without_timings(value):
    """``value`` without its wall-clock timings (and the command line, whose --out differs)."""
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in _TIMINGS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _parameters(run: Path) -> dict:
    from stable_baselines3 import PPO

    return {k: v.clone() for k, v in PPO.load(run / "model.zip", device="cpu").policy.state_dict().items()}


def test_the_same_seed_gives_the_same_weights_and_report(tmp_path):
    # no --max-train-minutes: the default is the fixed schedule, whatever the machine's speed
    tiny = [a for a in TINY if a not in ("--max-train-minutes", "0")]
    argv = [*tiny, "--eval-freq", "160", "--curve-agents", "40", "--curve-episodes", "1", "--no-plot"]
    runs = [tmp_path / name / "run" for name in ("a", "b")]
    reports = [train_cmd.run([*argv, "--out", str(run)]) for run in runs]
    first, second = (_parameters(run) for run in runs)
    assert first.keys() == second.keys() and first
    for key in first:
        assert first[key].numpy().tobytes() == second[key].numpy().tobytes(), key  # bit for bit
    on_disk = [json.loads((run / "report.json").read_text()) for run in runs]
    assert _without_timings(on_disk[0]) == _without_timings(on_disk[1])
    assert _without_timings(reports[0]) == _without_timings(reports[1])
    curves = [(run / "curves.csv").read_text().splitlines() for run in runs]
    timings = 3  # the last columns: seconds, cpu_seconds, wall_seconds
    assert [line.rsplit(",", timings)[0] for line in curves[0]] == [line.rsplit(",", timings)[0] for line in curves[1]]
    assert len(curves[0]) == 1 + 3  # header, 160, 320 and the end of training (400)
    # and a different seed trains different weights (the comparison can fail)
    other = tmp_path / "c" / "run"
    train_cmd.run([*argv, "--seed", "1", "--out", str(other)])
    assert any(not bool((first[k] == v).all()) for k, v in _parameters(other).items())
    # the learning curve does not perturb training: without it, the same weights
    plain = tmp_path / "d" / "run"
    train_cmd.run([*argv, "--eval-freq", "0", "--out", str(plain)])
    assert all(bool((first[k] == v).all()) for k, v in _parameters(plain).items())


def test_config_records_versions_command_and_the_game(tmp_path):
    out = tmp_path / "run"
    argv = [*TINY, "--no-baselines", "--no-plot", "--eval-freq", "0", "--preset", "hetero-2", "--out", str(out)]
    report = train_cmd.run(argv)
    config = json.loads((out / "config.json").read_text())
    assert config == report["config"]
    assert config["command"][1:] == argv and config["command"][0] in ("train.py", "minlqg-train")
    import numpy
    import stable_baselines3
    import torch

    import minlqg_env

    assert config["versions"]["minlqg_env"] == minlqg_env.__version__
    assert config["versions"]["numpy"] == numpy.__version__
    assert config["versions"]["torch"] == torch.__version__
    assert config["versions"]["stable_baselines3"] == stable_baselines3.__version__
    assert config["versions"]["python"] == ".".join(map(str, sys.version_info[:3]))
    assert config["max_train_minutes"] == 0.0 and "curve" not in config and not (out / "curves.csv").exists()
    # the run's game.toml is its game: re-trained or re-scored on exactly it
    from minlqg_env.params import MinLQGParams

    game = MinLQGParams.from_file(out / "game.toml")
    assert game == MinLQGParams.from_dict(config["params"]) == MinLQGParams.from_dict(report["scored_game"]["params"])
    args = train_cmd.build_parser().parse_args(["--game", str(out / "game.toml"), "--Q", "3"])
    replayed = game_options.game_from_args(args)
    assert replayed.k == 2 and all(t.Q[0, 0] == 3.0 for t in replayed.types)  # overrides apply on top
    assert game_options.game_tag(args) == "run-Q3"  # a run's game.toml is named after its run folder


def test_game_files_on_the_command_line(tmp_path, capsys):
    from minlqg_env.params import preset

    path = preset("planar-3").to_file(tmp_path / "my_game.toml")
    args = train_cmd.build_parser().parse_args(["--game", str(path)])
    assert game_options.game_from_args(args) == preset("planar-3")
    assert game_options.game_tag(args) == "my_game"
    line = _refused(["--game", str(path), "--preset", "paper"], capsys)
    assert "argument --preset: not allowed with argument --game" in line
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace("R = [[1.0, 0.0], [0.0, 1.0]]", "R = [[1.0, 0.0], [0.0, -1.0]]", 1))
    line = _refused(["--game", str(bad), "--out", str(tmp_path / "run")], capsys)
    assert f"error: invalid game: game file {bad}: types[0].R: R must be symmetric positive definite" in line
    line = _refused(["--game", str(tmp_path / "none.toml"), "--out", str(tmp_path / "run")], capsys)
    assert "none.toml: no such file" in line
    assert not (tmp_path / "run").exists()


def test_hyperparameters_share_one_base():
    sac, td3 = training.DEFAULTS["sac"], training.DEFAULTS["td3"]
    sac_only = ("ent_coef", "ent_coef_init", "log_std_init", "target_entropy")
    td3_only = ("action_noise", "target_policy_noise", "target_noise_clip")
    assert {k: v for k, v in sac.items() if k not in sac_only} == {k: v for k, v in td3.items() if k not in td3_only}
    args = train_cmd.build_parser().parse_args(["--algo", "sac", "--net-arch", "64,32", "--batch-size", "7"])
    hp = training.hyperparameters(args.algo, train_cmd.hyperparameter_overrides(args))
    assert hp["net_arch"] == [64, 32] and hp["batch_size"] == 7
    assert training.DEFAULTS["sac"]["net_arch"] == [128, 128]  # the defaults are not modified


def test_help_and_argument_errors(capsys):
    with pytest.raises(SystemExit) as exc:
        train_cmd.run(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for option in (
        "--algo",
        "--timesteps",
        "--n-agents",
        "--n-steps",
        "--seed",
        "--Q",
        "--sigma",
        "--preset",
        "--eval-episodes",
        "--eval-only",
        "--model",
        "--out",
        "--device",
        "--overwrite",
    ):
        assert option in text
    assert "--n-agents INT>=1" in text and "--state-scale FLOAT>0" in text  # the rules are shown
    assert "error: --eval-only needs --model" in _refused(["--eval-only"], capsys)
    assert "--n-epochs does not apply to sac" in _refused(["--algo", "sac", "--n-epochs", "3"], capsys)


def test_minibatch_sizes_divide_the_rollout():
    assert training_models.minibatch_size(25600, 6400) == 6400
    assert training_models.minibatch_size(80, 6400) == 80
    b = training_models.minibatch_size(10000, 6400)
    assert 10000 % b == 0


# ------------------------------------------------------------------------ nothing lost
@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("finished") / "run"
    train_cmd.run([*TINY, "--no-baselines", "--no-plot", "--out", str(out)])
    return out


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def test_a_finished_run_is_not_replaced_without_overwrite(finished_run, capsys):
    before = _snapshot(finished_run)
    line = _refused([*TINY, "--out", str(finished_run)], capsys)
    assert "already holds a run" in line and "--overwrite" in line
    # also when the bad value would only be found after training (it is checked first)
    assert "--eval-episodes" in _refused([*TINY, "--eval-episodes", "0", "--out", str(finished_run)], capsys)
    line = _refused(["--eval-only", "--model", str(finished_run), "--no-progress"], capsys)
    assert "already holds a report" in line
    assert _snapshot(finished_run) == before


def test_the_same_run_twice_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = [*TINY, "--no-baselines", "--no-plot", "--timesteps", "80"]
    train_cmd.run(argv)
    capsys.readouterr()
    assert "runs/ppo-paper-seed0: already holds a run" in _refused(argv, capsys)
    report = train_cmd.run([*argv, "--overwrite"])  # asked: replaced, consistently
    config = json.loads((tmp_path / "runs" / "ppo-paper-seed0" / "config.json").read_text())
    assert config == report["config"]
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["ppo-paper-seed0"]


def test_a_folder_of_other_files_is_never_a_run(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    for extra in ([], ["--overwrite"]):
        assert "is not a run folder" in _refused([*TINY, "--out", str(tmp_path), *extra], capsys)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_ctrl_c_keeps_a_consistent_checkpoint(tmp_path, monkeypatch, capsys):
    from minlqg_env.integrations.sb3 import SB3Policy

    interrupt_after(monkeypatch, 160)
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exc:
        train_cmd.run([*TINY, "--timesteps", "100000", "--out", str(out)])
    assert exc.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted after 160 of 100,000 agent-steps: kept a checkpoint" in err[0]
    config = json.loads((out / "config.json").read_text())
    assert config["interrupted"] is True and config["timesteps_done"] == 160
    assert not (out / "report.json").exists()
    SB3Policy.load(out)  # model, config and statistics of the same run
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_ctrl_c_never_replaces_a_previous_run(finished_run, monkeypatch, capsys):
    before = _snapshot(finished_run)
    interrupt_after(monkeypatch, 80)
    with pytest.raises(SystemExit) as exc:
        train_cmd.run([*TINY, "--timesteps", "100000", "--out", str(finished_run), "--overwrite"])
    assert exc.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing new was kept" in err[0] and "still holds the previous run" in err[0]
    assert _snapshot(finished_run) == before
    assert not [p for p in finished_run.parent.iterdir() if p.name.startswith(".")]


def test_ctrl_c_while_scoring_keeps_the_trained_run(tmp_path, monkeypatch, capsys):
    def interrupted_scoring(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(training_scoring, "score", interrupted_scoring)
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exc:
        train_cmd.run([*TINY, "--out", str(out)])
    assert exc.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted while scoring: kept the trained run" in err[0]
    assert sorted(p.name for p in out.iterdir() if p.is_file()) == [
        "config.json",
        "curves.csv",
        "curves.png",
        "game.toml",
        "model.zip",
        "vecnormalize.pkl",
    ]  # the trained run, its game and learning curve; no report
    assert json.loads((out / "config.json").read_text())["interrupted"] is False


def _sigint_run(out: Path, *extra: str) -> subprocess.CompletedProcess:
    """``python train.py`` on a long budget, SIGINT once training has started; its exit code and output."""
    argv = [
        sys.executable,
        str(ROOT / "train.py"),
        *cli_args(n_agents=8, n_steps=10, timesteps=10_000_000, max_train_minutes=0, no_baselines=True, no_plot=True),
        *cli_args(out=out),
        *extra,
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    proc = popen_as_in_a_terminal(argv, env, out.parent)
    lines = []
    for line in proc.stdout:  # the marker: training has started
        lines.append(line)
        if line.startswith("training PPO for"):
            break
    else:
        pytest.fail(f"training never started: {''.join(lines)} {proc.stderr.read()}")
    time.sleep(1.5)  # inside model.learn by now
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(argv, proc.returncode, "".join(lines) + stdout, stderr)


def _assert_consistent_or_absent(out: Path) -> None:
    from minlqg_env.integrations.sb3 import SB3Policy

    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no staging folder left
    if out.exists():
        assert {"model.zip", "config.json", "vecnormalize.pkl"} <= {p.name for p in out.iterdir()}
        config = json.loads((out / "config.json").read_text())
        # 0 when the signal came before the first step (a loaded machine): an untrained checkpoint, as consistent
        assert config["interrupted"] is True and 0 <= config["timesteps_done"] < 10_000_000
        SB3Policy.load(out)


@pytest.fixture(scope="module")
def sigint_runs(tmp_path_factory):
    """The two interrupted runs of ``train.py``, without and with the progress bar, started side by side (each is
    mostly its start-up's imports): ``{"no-progress" | "progress": (out folder, completed process)}``."""
    runs = {"no-progress": ("--no-progress",), "progress": ()}
    outs = {name: tmp_path_factory.mktemp(f"sigint-{name}") / "run" for name in runs}
    done = side_by_side({name: functools.partial(_sigint_run, outs[name], *extra) for name, extra in runs.items()})
    return {name: (outs[name], done[name]) for name in runs}


def test_sigint_during_training_exits_130_with_one_line(sigint_runs):
    out, done = sigint_runs["no-progress"]
    assert done.returncode == 130, done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("train.py: interrupted"), done.stderr
    _assert_consistent_or_absent(out)


def test_sigint_with_the_progress_bar_leaves_no_traceback(sigint_runs):
    pytest.importorskip("rich")
    pytest.importorskip("tqdm")
    out, done = sigint_runs["progress"]
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr and "Error" not in done.stderr, done.stderr
    assert "train.py: interrupted" in done.stderr.strip().splitlines()[-1]
    _assert_consistent_or_absent(out)


@pytest.mark.slow
def test_short_ppo_run_beats_zero_control(tmp_path):
    """A short PPO run (about a minute) must learn to move: far cheaper than zero control."""
    report = train_cmd.run(
        [
            "--timesteps",
            "409600",
            "--n-agents",
            "128",
            "--eval-agents",
            "500",
            "--eval-episodes",
            "2",
            "--no-progress",
            "--no-plot",
            "--max-train-minutes",
            "0",
            "--out",
            str(tmp_path / "run"),
        ]
    )
    costs = {k: r["cost_mean"] for k, r in report["reports"].items()}
    assert costs["ppo (trained)"] < 0.5 * costs["zero"]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [([], True), (["--no-shaping"], False), (["--algo", "sac"], True), (["--algo", "td3", "--no-shaping"], False)],
)
def test_shaping_option_reaches_the_training_environment(tmp_path, argv, expected):
    args = train_cmd.build_parser().parse_args(argv)
    hp = training.hyperparameters(args.algo, train_cmd.hyperparameter_overrides(args))
    assert hp["shaping"] is expected
    config = train_cmd.config_from_args(args, game_options.game_from_args(args), [])
    assert training_models.make_venv(config, config.resolved_hyperparameters()).venv.shaping is expected


# ------------------------------------------------------------------------ the library
def _tiny_config(out: Path, **fields) -> training.TrainConfig:
    values = dict(n_agents=8, n_steps=10, timesteps=400, eval_agents=40, eval_episodes=2, curve_agents=40)
    values.update(curve_episodes=1, eval_freq=200, plot=False, out=str(out))
    return training.TrainConfig(**{**values, **fields})


@pytest.mark.parametrize(
    ("fields", "error", "message"),
    [
        ({"algorithm": "dqn"}, ValueError, "algorithm must be one of ['ppo', 'sac', 'td3'], got 'dqn'"),
        ({"game": "paper"}, TypeError, "game must be a MinLQGParams, got str"),
        ({"algorithm": "sac", "hyperparameters": {"n_epochs": 3}}, ValueError, "--n-epochs does not apply to sac"),
        ({"hyperparameters": {"learning_rate": -1.0}}, ValueError, "learning_rate must be"),
        ({"hyperparameters": {"net_arch": [64, 0]}}, ValueError, "net_arch must be a positive integer"),
        ({"hyperparameters": {"timesteps": 10}}, ValueError, "give the budget as TrainConfig.timesteps"),
        ({"timesteps": 0}, ValueError, "timesteps must be a positive integer"),
        ({"n_agents": 2.5}, ValueError, "n_agents must be a positive integer"),
        ({"eval_seed": -1}, ValueError, "eval_seed"),
        ({"eval_freq": -1}, ValueError, "eval_freq must be a non-negative integer"),
        ({"action_bound": 0.0}, ValueError, "action_bound must be"),
        ({"max_train_minutes": -1.0}, ValueError, "max_train_minutes must be"),
        ({"baselines": "yes"}, TypeError, "baselines"),
        ({"device": ""}, TypeError, "device must be a non-empty string"),
    ],
)
def test_a_train_config_is_checked_when_made(fields, error, message):
    with pytest.raises(error) as exc:
        training.TrainConfig(**fields)
    assert message in str(exc.value)


def test_a_train_config_round_trips_through_json():
    from minlqg_env.params import preset

    config = training.TrainConfig(
        algorithm="sac",
        game=preset("hetero-2"),
        game_name="hetero-2",
        seed=3,
        timesteps=5000,
        hyperparameters={"net_arch": (64, 32), "learning_rate": 1e-3, "shaping": False},
        action_bound=50.0,
        baselines=False,
        eval_freq=0,
        out="runs/x",
        command=("train.py", "--algo", "sac"),
    )
    data = json.loads(json.dumps(config.to_dict()))
    again = training.TrainConfig.from_dict(data)
    assert again == config and again.to_dict() == data
    assert again.resolved_hyperparameters()["net_arch"] == [64, 32]
    assert again.resolved_hyperparameters()["timesteps"] == 5000
    assert training.TrainConfig.from_dict({}) == training.TrainConfig()
    with pytest.raises(ValueError, match="unknown TrainConfig key"):
        training.TrainConfig.from_dict({**data, "no_such_field": 1})
    assert config.run_folder == Path("runs/x") and training.TrainConfig(seed=2).run_folder == Path(
        "runs/ppo-paper-seed2"
    )


def test_train_called_directly_returns_a_result(tmp_path, capsys):
    rows = []
    config = _tiny_config(tmp_path / "run")
    result = training.train(config, progress=False, callback=rows.append)
    assert isinstance(result, training.TrainResult) and result.path == tmp_path / "run"
    # eval_freq 200, rollouts of 80: the first update at or past 200, and the final policy
    assert [row["timesteps"] for row in result.curves] == [240, 400] and list(result.curves) == rows
    assert result.report == json.loads((result.path / "report.json").read_text())
    assert result.report["summary"]["policy"] == "ppo (trained)"
    saved = json.loads((result.path / "config.json").read_text())
    assert training.TrainConfig.from_dict({**saved["train_config"], "out": config.out}) == dataclasses.replace(
        config, command=()
    )
    assert saved["hyperparameters"] == config.resolved_hyperparameters() and saved["command"] == []
    assert "training PPO for 400 agent-steps" in capsys.readouterr().out
    with pytest.raises(ValueError, match="already holds a run"):  # the folder is checked before any work
        training.train(config, progress=False)


def test_train_raises_keyboard_interrupt_after_saving_a_checkpoint(tmp_path, monkeypatch):
    interrupt_after(monkeypatch, 160)
    with pytest.raises(KeyboardInterrupt) as exc:
        training.train(_tiny_config(tmp_path / "run", timesteps=100_000), progress=False)
    assert isinstance(exc.value, training.TrainingInterrupted) and exc.value.path == tmp_path / "run"
    assert "interrupted after 160 of 100,000 agent-steps: kept a checkpoint" in exc.value.message
    assert json.loads((tmp_path / "run" / "config.json").read_text())["interrupted"] is True


def test_the_old_names_of_train_py_still_resolve_with_a_warning():
    from minlqg_env.training import defaults, models

    for name, value in [
        ("ALGOS", defaults.ALGOS),
        ("DEFAULTS", defaults.DEFAULTS),
        ("REFERENCE", defaults.REFERENCE),
        ("GOAL", defaults.GOAL),
        ("make_model", models.make_model),
        ("PlannedLinearSchedule", models.PlannedLinearSchedule),
        ("training_callback", models.training_callback),
        ("game_tag", game_options.game_tag),
    ]:
        with pytest.warns(DeprecationWarning, match=f"commands.train.{name} is deprecated since 0.2.0"):
            assert getattr(train_cmd, name) is value
    args = train_cmd.build_parser().parse_args(["--algo", "sac", "--batch-size", "7"])
    with pytest.warns(DeprecationWarning, match="removed in 0.3.0"):
        old = train_cmd.hyperparameters
    assert old(args) == training.hyperparameters("sac", {"batch_size": 7})
    code = "from minlqg_env.commands.train import ALGOS, DEFAULTS, make_model; print(ALGOS)"
    done = subprocess.run(
        [sys.executable, "-W", "error::DeprecationWarning", "-c", code], capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode != 0 and "DeprecationWarning" in done.stderr
    with pytest.raises(AttributeError):
        train_cmd.no_such_name  # noqa: B018


def test_the_names_have_one_source():
    from minlqg_env.commands import benchmark as bench_cmd
    from minlqg_env.commands import learning as learn_cmd
    from minlqg_env.learning import oracles
    from minlqg_env.learning.fictitious_play import SCHEMES
    from minlqg_env.training import defaults

    assert defaults.ALGOS == tuple(defaults.DEFAULTS) == ("ppo", "sac", "td3")
    assert oracles.RL_ALGOS is defaults.ALGOS and oracles.ORACLES == ("exact", *defaults.ALGOS)
    assert learn_cmd.ORACLE_CHOICES is oracles.ORACLES and learn_cmd.SCHEME_CHOICES is SCHEMES
    algo = next(a for a in train_cmd.build_parser()._actions if a.dest == "algo")
    assert tuple(algo.choices) == defaults.ALGOS
    assert "SB3: ppo, sac, td3;" in " ".join(bench_cmd.build_parser().format_help().split())
    for path in (ROOT / "minlqg_env").rglob("*.py"):  # the names are written once
        text = path.read_text()
        if path.name != "defaults.py":
            assert '"ppo": {' not in text, path
        if path.name != "fictitious_play.py":
            assert '("fictitious-play", "best-response", "damped")' not in text, path


def test_the_ppo_oracle_settings_come_from_the_table():
    from minlqg_env.learning.rl import ppo_defaults

    ppo = training.DEFAULTS["ppo"]
    settings = ppo_defaults(640)
    assert settings["batch_size"] == 160 and ppo_defaults(10**6)["batch_size"] == ppo["batch_size"] == 6400
    assert ppo_defaults(8)["batch_size"] == 64
    assert settings["learning_rate"](1.0) == 5e-4 == ppo["learning_rate"] and settings["learning_rate"](0.0) == 0.0
    assert {k: settings[k] for k in ("n_epochs", "gae_lambda", "clip_range", "ent_coef")} == {
        "n_epochs": 10,
        "gae_lambda": 0.98,
        "clip_range": 0.2,
        "ent_coef": 0.0,
    }
    assert settings["policy_kwargs"]["net_arch"] == {"pi": [128, 128], "vf": [128, 128]}
    assert settings["policy_kwargs"]["log_std_init"] == -1.5


def test_nothing_below_the_commands_imports_them():
    import ast

    package = ROOT / "minlqg_env"
    for path in package.rglob("*.py"):
        rel = path.relative_to(package)
        if rel.parts[0] == "commands" or path.name == "__main__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not [n for n in names if n.startswith("minlqg_env.commands")], rel
    code = (
        "import sys, minlqg_env.training; print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert done.stdout.strip() == "[]"
