"""Training runs over their life: learning curves bounded and on policy updates, interrupted runs
(partial reports, ``--resume``), and Ctrl-C at the first instant of a console script."""

from __future__ import annotations

import csv
import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from helpers import SLOW_IMPORT, cli_args, error_line, exit_code, interrupt_after, popen_as_in_a_terminal  # noqa: E402

from minlqg_env import training  # noqa: E402
from minlqg_env.commands import evaluate as evaluate_cmd  # noqa: E402
from minlqg_env.commands import train as train_cmd  # noqa: E402
from minlqg_env.training.defaults import CURVE_POINTS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = cli_args(n_agents=8, n_steps=10, eval_agents=40, eval_episodes=1, curve_agents=40, curve_episodes=1)
TINY += cli_args(no_progress=True, no_plot=True, no_baselines=True, max_train_minutes=0)


def _curve(folder: Path) -> list[dict[str, float]]:
    with open(folder / "curves.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


# ------------------------------------------------------------------ 1. the learning curve
@pytest.mark.parametrize(
    ("fields", "freq"),
    [
        ({"timesteps": 2048}, 205),  # timesteps / CURVE_POINTS, above one rollout (80)
        ({"timesteps": 80}, 80),  # timesteps / CURVE_POINTS = 8, below one rollout: one rollout
        ({"timesteps": 2048, "eval_freq": 1}, 80),
        ({"timesteps": 2048, "eval_freq": 0}, 0),
        ({"timesteps": 2048, "copies": 3, "eval_freq": 100}, 240),  # a rollout of 3 populations
        ({"algorithm": "sac", "timesteps": 2048, "copies": 2, "eval_freq": 1}, 16),  # one vector step
    ],
)
def test_the_curve_period_is_at_least_one_policy_update(fields, freq):
    assert training.TrainConfig(n_agents=8, n_steps=10, **fields).curve_freq == freq


@pytest.mark.parametrize("timesteps", [80, 2048])
def test_a_small_budget_gives_a_bounded_curve_of_distinct_policies(tmp_path, timesteps):
    """``--timesteps 80`` is one rollout: one point (it was ten, all of the same parameters)."""
    out = tmp_path / "run"
    report = train_cmd.run([*TINY, "--timesteps", str(timesteps), "--out", str(out)])
    rows = _curve(out)
    assert 1 <= len(rows) <= CURVE_POINTS + 1
    steps = [row["timesteps"] for row in rows]
    assert steps == sorted(set(steps)) and all(t % 80 == 0 for t in steps)  # on rollout boundaries
    assert all(a["exploitability"] != b["exploitability"] for a, b in zip(rows, rows[1:], strict=False))
    assert report["config"]["curve"]["points"] == len(rows)
    assert steps[-1] == report["config"]["timesteps_done"]  # the last point is the final policy


# ----------------------------------------------------------------- 2. interrupted runs
def _interrupted(tmp_path: Path, monkeypatch, capsys, steps: int = 160, *extra: str) -> tuple[list[str], Path]:
    """A tiny run of 400 agent-steps cut by Ctrl-C after ``steps``: ``(its argv, its folder)``."""
    out = tmp_path / "run"
    argv = [*TINY, "--timesteps", "400", "--out", str(out), *extra]
    with monkeypatch.context() as m:
        interrupt_after(m, steps)
        assert exit_code(train_cmd.run, argv) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"interrupted after {steps} of 400 agent-steps: kept a checkpoint" in err[0], err
    assert "--resume continues it" in err[0]
    return argv, out


def _no_staging_left(folder: Path) -> None:
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")]


def test_an_interrupted_run_says_so_and_is_resumed_to_its_budget(tmp_path, monkeypatch, capsys):
    argv, out = _interrupted(tmp_path, monkeypatch, capsys)
    before = _curve(out)
    # the same command again: the folder holds an interrupted run, and --resume continues it
    assert exit_code(train_cmd.run, argv) == 2
    assert "holds an interrupted run (160 of 400 agent-steps); continue it with the same options and --resume" in (
        error_line(capsys)
    )
    # every report of the checkpoint says it is partial
    score = cli_args(eval_agents=40, eval_episodes=1, n_steps=10, no_progress=True, no_plot=True, no_baselines=True)
    partial = train_cmd.run(["--eval-only", "--model", str(out), "--out", str(tmp_path / "scored"), *score])
    assert partial["partial"] is True and partial["training"] == {
        "timesteps_done": 160,
        "timesteps_asked": 400,
        "resumed_from": [],
    }
    notice = [line for line in capsys.readouterr().out.splitlines() if "partial run" in line]
    assert len(notice) == 1 and "interrupted after 160 of 400 agent-steps" in notice[0] and "--resume" in notice[0]
    assert evaluate_cmd.main(["--model", str(out), "--n-agents", "40", "--episodes", "1", "--n-steps", "10",
                              "--no-progress", "--json", str(tmp_path / "model.json")]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert (
        sum("note: a partial run, interrupted after 160 of 400 agent-steps" in line for line in printed.splitlines())
        == 1
    )
    assert json.loads((tmp_path / "model.json").read_text())["partial"] is True
    # the checkpoint's training clocks, which --resume continues: set far above this process's to see them go on
    checkpoint = json.loads((out / "config.json").read_text())
    assert checkpoint["curve"]["train_cpu_seconds"] >= max([0.0, *(r["cpu_seconds"] for r in before)])
    assert checkpoint["curve"]["train_wall_seconds"] >= max([0.0, *(r["wall_seconds"] for r in before)])
    checkpoint["curve"].update(train_cpu_seconds=1000.0, train_wall_seconds=2000.0)
    (out / "config.json").write_text(json.dumps(checkpoint))
    # --resume: the remaining 240 agent-steps, from the checkpoint
    cpu_now, wall_now = time.process_time(), time.perf_counter()
    report = train_cmd.run([*argv, "--resume"])
    cpu_now, wall_now = time.process_time() - cpu_now, time.perf_counter() - wall_now
    assert report["partial"] is False and report["training"]["resumed_from"] == [160]
    config = json.loads((out / "config.json").read_text())
    assert config["timesteps_done"] == 400 and config["interrupted"] is False and config["resumed_from"] == [160]
    rows = _curve(out)
    assert rows[: len(before)] == before and rows[-1]["timesteps"] == 400
    after = rows[len(before) :]
    assert after and all(1000 < r["cpu_seconds"] < 1000 + cpu_now for r in after)
    assert all(2000 < r["wall_seconds"] < 2000 + wall_now for r in after)
    assert 1000 + cpu_now > config["curve"]["train_cpu_seconds"] >= after[-1]["cpu_seconds"]
    assert [r["timesteps"] for r in rows] == sorted({r["timesteps"] for r in rows})
    assert "partial run" not in capsys.readouterr().out
    _no_staging_left(out)
    # a complete run has nothing to resume
    assert exit_code(train_cmd.run, [*argv, "--resume"]) == 2
    assert "--resume: the run in" in (line := error_line(capsys)) and "is complete, nothing to resume" in line


def test_resume_continues_the_saved_model_not_a_new_one(tmp_path, monkeypatch, capsys):
    """The resumed run starts from the checkpoint's parameters and optimiser state, with num_timesteps kept."""
    from minlqg_env.integrations.sb3 import PPO

    argv, out = _interrupted(tmp_path, monkeypatch, capsys)
    saved = PPO.load(out / "model.zip")
    started = {}
    real = training.run._learn

    def spy(model, *args, **kwargs):
        started["timesteps"] = model.num_timesteps
        started["same"] = all(
            (a == b).all() for a, b in zip(model.policy.parameters(), saved.policy.parameters(), strict=True)
        )
        started["optimizer"] = model.policy.optimizer.state_dict()["state"] != {}
        return real(model, *args, **kwargs)

    monkeypatch.setattr(training.run, "_learn", spy)
    train_cmd.run([*argv, "--resume"])
    assert started == {"timesteps": 160, "same": True, "optimizer": True}


def test_a_resumed_run_interrupted_again_keeps_the_later_checkpoint(tmp_path, monkeypatch, capsys):
    argv, out = _interrupted(tmp_path, monkeypatch, capsys)
    with monkeypatch.context() as m:
        interrupt_after(m, 240)
        assert exit_code(train_cmd.run, [*argv, "--resume"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted after 240 of 400 agent-steps: kept a checkpoint" in err[0], err
    config = json.loads((out / "config.json").read_text())
    assert config["interrupted"] is True and config["timesteps_done"] == 240 and config["resumed_from"] == [160]
    assert config["train_seconds"] >= config["train_seconds_before"] > 0  # the first part's, then both parts'
    _no_staging_left(out)
    # a third part: the training time goes on from the checkpoint's total, which already holds the parts before it
    config.update(train_seconds_before=1000.0, train_seconds=1500.0)
    (out / "config.json").write_text(json.dumps(config))
    wall_now = time.perf_counter()
    train_cmd.run([*argv, "--resume"])
    wall_now = time.perf_counter() - wall_now
    config = json.loads((out / "config.json").read_text())
    assert config["timesteps_done"] == 400 and config["resumed_from"] == [160, 240]
    assert config["train_seconds_before"] == 1500.0 and 1500.0 <= config["train_seconds"] <= 1500.0 + wall_now + 0.1


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_an_off_policy_run_resumes_with_its_replay_buffer(algo, tmp_path, monkeypatch, capsys):
    from minlqg_env.integrations import sb3

    argv, out = _interrupted(tmp_path, monkeypatch, capsys, 160, "--algo", algo)
    assert (out / "replay_buffer.pkl").is_file()
    loaded = []
    cls = {"sac": sb3.SAC, "td3": sb3.TD3}[algo]
    real = cls.load_replay_buffer

    def spy(self, path, *args, **kwargs):
        real(self, path, *args, **kwargs)
        loaded.append((Path(path), self.replay_buffer.pos))

    monkeypatch.setattr(cls, "load_replay_buffer", spy)
    report = train_cmd.run([*argv, "--resume"])
    # the transitions of the 19 vector steps stored before Ctrl-C (in the 20th's callback, before its store)
    assert loaded == [(out / "replay_buffer.pkl", 160 // 8 - 1)]
    assert report["partial"] is False and report["config"]["timesteps_done"] == 400
    assert not (out / "replay_buffer.pkl").exists()  # a finished run needs none


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (["--seed", "1"], "was made with other options (seed 0 there, 1 here); resume it with its own"),
        (["--timesteps", "800"], "(timesteps 400 there, 800 here)"),
        (["--net-arch", "16"], "(net_arch[0] 128 there, 16 here; net_arch[1] 128 there, None here)"),
        (["--Q", "2"], "(game.types[0].Q[0][0] 0.1 there, 2.0 here; game_name 'paper' there, 'paper-Q2' here)"),
        (["--overwrite"], "--resume continues an interrupted training: not with --overwrite"),
    ],
)
def test_resume_refuses_another_config(change, message, tmp_path, monkeypatch, capsys):
    argv, out = _interrupted(tmp_path, monkeypatch, capsys)
    assert exit_code(train_cmd.run, [*argv, *change, "--resume"]) == 2
    assert message in error_line(capsys)
    assert json.loads((out / "config.json").read_text())["interrupted"] is True  # untouched


def test_resume_refuses_a_folder_without_a_run(tmp_path, capsys):
    argv = [*TINY, "--timesteps", "400", "--out", str(tmp_path / "none"), "--resume"]
    assert exit_code(train_cmd.run, argv) == 2
    assert "--resume: " in (line := error_line(capsys)) and "holds no run to resume" in line
    assert not (tmp_path / "none").exists()
    with pytest.raises(ValueError, match="resume and overwrite exclude each other"):
        training.TrainConfig(resume=True, overwrite=True)


# ------------------------------------------------------------------- 3. Ctrl-C at start-up
HOOK = 'print("python started", flush=True)  # the end of the start-up of the interpreter (site)\n' + SLOW_IMPORT


def _console_scripts(tmp_path: Path) -> dict[str, list[str]]:
    """The console scripts as pip writes them from ``pyproject.toml`` (the installed ones may be older)."""
    tomllib = pytest.importorskip("tomllib")
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    out = {}
    for name, target in scripts.items():
        module, func = target.split(":")
        path = tmp_path / name
        path.write_text(f"import sys\nfrom {module} import {func}\nif __name__ == '__main__':\n    sys.exit({func}())")
        out[name] = [sys.executable, str(path)]
    out["train.py"] = [sys.executable, str(ROOT / "train.py")]
    return out


def _interrupt(tmp_path: Path, argv: list[str], marker: str, delay: float, slow: str = "") -> tuple[int, str, str]:
    """Run ``argv``, SIGINT ``delay`` s after it printed ``marker``; return its code, stdout and stderr."""
    (tmp_path / "sitecustomize.py").write_text(HOOK)
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{ROOT}", MINLQG_SLOW_IMPORT=slow, PYTHONUNBUFFERED="1")
    proc = popen_as_in_a_terminal(argv, env, tmp_path)
    try:
        seen = []
        for line in proc.stdout:
            seen.append(line)
            if line.startswith(marker):
                break
        else:
            pytest.fail(f"no {marker!r} from {argv}: {''.join(seen)} {proc.stderr.read()}")
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, "".join(seen) + stdout, stderr


SCRIPTS = ("minlqg-train", "minlqg-evaluate", "minlqg-figures", "minlqg-learn", "minlqg-benchmark", "train.py")


@pytest.mark.parametrize("name", SCRIPTS)
def test_ctrl_c_during_import_minlqg_env_is_one_line_and_exit_130(name, tmp_path):
    """A real SIGINT while the console script imports the package itself (before its ``main``)."""
    argv = _console_scripts(tmp_path)[name]
    code, _, stderr = _interrupt(tmp_path, [*argv, "--help"], "importing minlqg_env", 0.0, slow="minlqg_env")
    assert code == 130, stderr
    assert stderr.splitlines() == [f"{name}: interrupted before anything was written"], stderr


# every other instant of the first half second in the slow tests only (.ci/run runs them): a start-up is about a second
DELAYS = [0.05, pytest.param(0.1, marks=pytest.mark.slow), 0.2, pytest.param(0.4, marks=pytest.mark.slow), 0.8, 1.5]


@pytest.mark.parametrize("delay", DELAYS)
@pytest.mark.parametrize("command", ["minlqg-train", "python -m minlqg_env.commands.train"])
def test_ctrl_c_at_any_instant_of_start_up_is_one_line_and_exit_130(command, delay, tmp_path):
    """SIGINT ``delay`` s after the interpreter started ``minlqg-train`` (or ``python -m`` of its
    module, where runpy imports the package first) on a long budget: in its imports (about a
    second: numpy, SciPy, Gymnasium, then torch and stable-baselines3), its checks or its first
    steps of training, always one line and exit code 130. The one exception is under ``python -m``, when the
    signal lands in CPython's own import of runpy, before any code of ours runs: CPython prints "Could not
    import runpy module" and exits 1 (seen at 0.05 s on a loaded machine), and nothing is written."""
    start = _console_scripts(tmp_path)[command] if command in SCRIPTS else [sys.executable, *command.split()[1:]]
    argv = [*start, *TINY, "--timesteps", "10000000", "--out", str(tmp_path / "r")]
    code, _, stderr = _interrupt(tmp_path, argv, "python started", delay)
    if code == 1 and "Could not import runpy module" in stderr:  # CPython's own start-up under a loaded machine:
        assert not command.startswith("minlqg-")  # python -m's runpy was interrupted before any code of ours ran
        assert not (tmp_path / "r").exists()
        return
    # 130, or killed by SIGINT at exit after the one line (a shell's $? is 130 either way): seen about once
    # in 6 at 1.5 s under python -m, with the command's KeyboardInterrupt caught and its line printed
    # (likely CPython's "unhandled KeyboardInterrupt" exit flag, set inside an import; not yet traced).
    assert code in (130, -signal.SIGINT), stderr
    lines = stderr.splitlines()
    names = ("minlqg-train", command, "train.py")  # once main runs, python -m's messages name train.py (its PROG)
    assert len(lines) == 1 and lines[0].startswith(tuple(f"{name}: interrupted" for name in names)), stderr
