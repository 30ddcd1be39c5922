"""The training command (``python train.py``, :mod:`minlqg_env.commands.train`): a tiny end-to-end
run (train, save, reload, score, report), its options, the time budget (with a fake clock), run
folders that are never replaced without ``--overwrite``, Ctrl-C (a real SIGINT to a subprocess),
and one slow run that must learn something (beat zero control)."""

from __future__ import annotations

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

from minlqg_env.commands import train as train_cmd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# --max-train-minutes 0 (the default): no wall-clock budget, so the tiny runs are reproducible on a busy machine
TINY = [
    "--n-agents",
    "8",
    "--n-steps",
    "10",
    "--timesteps",
    "400",
    "--eval-agents",
    "40",
    "--eval-episodes",
    "2",
    "--no-progress",
    "--max-train-minutes",
    "0",
]
RUN_FILES = ("model.zip", "vecnormalize.pkl", "config.json", "report.json")
POLICIES = ("mfg-expert", "lqr-commit", "greedy-lqr", "zero", "random")


def _check_report(report: dict, label: str) -> None:
    assert set(report) >= {"config", "summary", "table", "evaluation", "reports", "scored_game"}
    assert list(report["reports"]) == [label, *POLICIES]
    summ = report["summary"]
    assert summ["policy"] == label
    assert math.isfinite(summ["cost"]) and summ["cost"] > 0
    assert summ["cost_ratio"] == pytest.approx(summ["cost"] / summ["expert_cost"])
    assert set(summ["goal"]) == {"cost_within_5pct", "exploitability_under_5pct"}
    for r in report["reports"].values():
        assert r["n_agents"] == 40 and r["episodes"] == 2 and r["seed"] == 12345
        assert math.isfinite(r["cost_mean"]) and math.isfinite(r["exploitability"])
    assert report["table"].count("\n") == 1 + len(report["reports"])


def _error_line(capsys) -> str:
    """The one ``error:`` line argparse printed (after the usage), checked to be the only one."""
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and err.rstrip().splitlines()[-1] == lines[0], err
    assert "Traceback" not in err
    return lines[0]


def _refused(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        train_cmd.run(argv)
    assert exc.value.code == 2
    return _error_line(capsys)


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
    schedule = train_cmd.PlannedLinearSchedule(5e-4, 1e-4, planned=1000)
    assert schedule(1.0) == 5e-4
    schedule.done = 250
    assert schedule(0.123) == pytest.approx(4e-4)  # SB3's progress_remaining is not used
    schedule.done = 5000
    assert schedule(0.0) == pytest.approx(1e-4)


def _fake_model():
    return types.SimpleNamespace(num_timesteps=0, get_env=lambda: None)


def test_time_budget_projects_the_run_that_fits():
    """With a fake clock: the plan shrinks to the steps that fit, the schedule follows, the deadline stops."""
    now = [0.0]
    schedule = train_cmd.PlannedLinearSchedule(1.0, 0.0, planned=100_000)
    cb = train_cmd.training_callback(schedule, seconds=100.0, clock=lambda: now[0])
    model = _fake_model()
    cb.init_callback(model)
    cb.on_training_start({}, {})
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
    schedule = train_cmd.PlannedLinearSchedule(1.0, 0.0, planned=1000)
    cb = train_cmd.training_callback(schedule, seconds=100.0, clock=lambda: now[0])
    model = _fake_model()
    cb.init_callback(model)
    cb.on_training_start({}, {})
    now[0], model.num_timesteps = 20.0, 500  # 25 steps/s: 2500 would fit, 1000 were asked for
    assert cb.on_step() and schedule.planned == 1000 and not cb.triggered
    now[0], model.num_timesteps = 40.0, 1000  # the request is done: stop
    assert not cb.on_step() and not cb.triggered
    no_budget = train_cmd.training_callback(schedule, seconds=None, clock=lambda: 1e9)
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
    params = train_cmd.game_from_args(args)
    assert params.types[0].Q[0, 0] == 10.0 and params.types[0].M[0, 0] == 500.0
    assert train_cmd.game_tag(args) == "paper-Q10"
    args = train_cmd.build_parser().parse_args(["--preset", "hetero-2", "--sigma", "2", "--horizon", "3"])
    params = train_cmd.game_from_args(args)
    assert params.k == 2 and params.horizon == 3.0
    assert all(t.sigma[0, 0] == 2.0 for t in params.types)


_TIMINGS = {"seconds", "total_seconds", "train_seconds", "timings", "eval_seconds", "overhead", "command"}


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
    assert [line.rsplit(",", 1)[0] for line in curves[0]] == [line.rsplit(",", 1)[0] for line in curves[1]]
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
    replayed = train_cmd.game_from_args(args)
    assert replayed.k == 2 and all(t.Q[0, 0] == 3.0 for t in replayed.types)  # overrides apply on top
    assert train_cmd.game_tag(args) == "run-Q3"  # a run's game.toml is named after its run folder


def test_game_files_on_the_command_line(tmp_path, capsys):
    from minlqg_env.params import preset

    path = preset("planar-3").to_file(tmp_path / "my_game.toml")
    args = train_cmd.build_parser().parse_args(["--game", str(path)])
    assert train_cmd.game_from_args(args) == preset("planar-3")
    assert train_cmd.game_tag(args) == "my_game"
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
    sac, td3 = train_cmd.DEFAULTS["sac"], train_cmd.DEFAULTS["td3"]
    assert {k: v for k, v in sac.items() if k not in ("ent_coef", "log_std_init")} == {
        k: v for k, v in td3.items() if k != "action_noise"
    }
    args = train_cmd.build_parser().parse_args(["--algo", "sac", "--net-arch", "64,32", "--batch-size", "7"])
    hp = train_cmd.hyperparameters(args)
    assert hp["net_arch"] == [64, 32] and hp["batch_size"] == 7
    assert train_cmd.DEFAULTS["sac"]["net_arch"] == [128, 128]  # the defaults are not modified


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
    assert train_cmd._minibatch_size(25600, 6400) == 6400
    assert train_cmd._minibatch_size(80, 6400) == 80
    b = train_cmd._minibatch_size(10000, 6400)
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


def _interrupt_after(monkeypatch, steps: int) -> None:
    """Make training raise KeyboardInterrupt (as Ctrl-C does) once ``steps`` agent-steps are done."""
    real = train_cmd.training_callback

    def interrupting(schedule, seconds, clock=time.perf_counter):
        cb = real(schedule, seconds, clock)
        on_step = cb._on_step

        def step():
            if cb.num_timesteps >= steps:
                raise KeyboardInterrupt
            return on_step()

        cb._on_step = step
        return cb

    monkeypatch.setattr(train_cmd, "training_callback", interrupting)


def test_ctrl_c_keeps_a_consistent_checkpoint(tmp_path, monkeypatch, capsys):
    from minlqg_env.integrations.sb3 import SB3Policy

    _interrupt_after(monkeypatch, 160)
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
    _interrupt_after(monkeypatch, 80)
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

    monkeypatch.setattr(train_cmd, "score", interrupted_scoring)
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
        "--n-agents",
        "8",
        "--n-steps",
        "10",
        "--timesteps",
        "10000000",
        "--max-train-minutes",
        "0",
        "--no-baselines",
        "--no-plot",
        "--out",
        str(out),
        *extra,
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    # The child gets the default SIGINT disposition, as in a terminal: a CI job run in the background
    # inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler at all.
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=out.parent,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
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
        assert config["interrupted"] is True and config["timesteps_done"] > 0
        SB3Policy.load(out)


def test_sigint_during_training_exits_130_with_one_line(tmp_path):
    out = tmp_path / "run"
    done = _sigint_run(out, "--no-progress")
    assert done.returncode == 130, done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("train.py: interrupted"), done.stderr
    _assert_consistent_or_absent(out)


def test_sigint_with_the_progress_bar_leaves_no_traceback(tmp_path):
    pytest.importorskip("rich")
    pytest.importorskip("tqdm")
    out = tmp_path / "run"
    done = _sigint_run(out)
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
    hp = train_cmd.hyperparameters(args)
    assert hp["shaping"] is expected
    plan = train_cmd._Plan(args=args, params=train_cmd.MinLQGParams.paper(), out=tmp_path, hp=hp)
    assert train_cmd._make_venv(plan).venv.shaping is expected
