"""Every command checks every option before any work: a bad value is one ``error:`` line and exit
code 2 (argparse style), never a traceback, and nothing is written. A saved model carries its game:
it is scored on it unless the command line names another, and ``SB3Policy.load`` refuses damaged
or mismatched runs with one clear error."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib import import_module
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from helpers import cli_args, error_line, exit_code, fill  # noqa: E402

from minlqg_env import preset  # noqa: E402
from minlqg_env.commands import evaluate as evaluate_cmd  # noqa: E402
from minlqg_env.commands import figures as figures_cmd  # noqa: E402
from minlqg_env.commands import train as train_cmd  # noqa: E402
from minlqg_env.integrations.sb3 import SB3Policy  # noqa: E402
from minlqg_env.params import MinLQGParams  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = cli_args(n_agents=8, n_steps=10, timesteps=160, eval_agents=20, eval_episodes=1, no_progress=True)
TINY += cli_args(max_train_minutes=0, no_baselines=True, no_plot=True)
FAST_EVAL = ["--n-agents", "20", "--n-steps", "10", "--episodes", "1", "--no-progress"]


@pytest.fixture(scope="module")
def q10_run(tmp_path_factory):
    """A tiny run trained on the Q = 10 game."""
    out = tmp_path_factory.mktemp("q10") / "run"
    train_cmd.run([*TINY, "--Q", "10", "--out", str(out)])
    return out


# ------------------------------------------------------------------------------ bad values
COMMANDS = {"train": (train_cmd.run, TINY), "evaluate": (evaluate_cmd.main, FAST_EVAL)}
COMMANDS["figures"] = (figures_cmd.main, ["--out", "figs"])
"""Each command's entry point and the options it is run with before the bad ones."""

BAD_VALUES = [
    ("train", ["--Q", "nan"], "argument --Q: expected a finite real number, got 'nan'"),
    ("train", ["--Q", "-1"], "invalid game: Q must be symmetric positive semi-definite"),
    ("train", ["--sigma", "0"], "invalid game: sigma must be invertible"),
    ("train", ["--horizon", "0"], "argument --horizon: expected a positive finite number, got '0'"),
    ("train", ["--n-agents", "0"], "argument --n-agents: expected a positive integer, got '0'"),
    ("train", ["--n-agents", "2.5"], "argument --n-agents: expected a positive integer, got '2.5'"),
    ("train", ["--n-steps", "0"], "argument --n-steps: expected a positive integer, got '0'"),
    ("train", ["--copies", "0"], "argument --copies: expected a positive integer, got '0'"),
    ("train", ["--state-scale", "0"], "argument --state-scale: expected a positive finite number, got '0'"),
    ("train", ["--mean-scale", "inf"], "argument --mean-scale: expected a positive finite number, got 'inf'"),
    ("train", ["--action-bound", "-1"], "argument --action-bound: expected a positive finite number, got '-1'"),
    ("train", ["--learning-rate", "nan"], "argument --learning-rate: expected a positive finite number, got 'nan'"),
    ("train", ["--learning-rate-final=-1e-4"], "argument --learning-rate-final: expected a non-negative finite number"),
    ("train", ["--device", "foo"], "--device foo: not a torch device"),
    ("train", ["--eval-episodes", "0"], "argument --eval-episodes: expected a positive integer, got '0'"),
    ("train", ["--eval-agents", "-3"], "argument --eval-agents: expected a positive integer, got '-3'"),
    ("train", ["--batch-size", "0"], "argument --batch-size: expected a positive integer, got '0'"),
    ("train", ["--batch-size", "-5"], "argument --batch-size: expected a positive integer, got '-5'"),
    ("train", ["--timesteps", "0"], "argument --timesteps: expected a positive integer, got '0'"),
    ("train", ["--timesteps", "-5"], "argument --timesteps: expected a positive integer, got '-5'"),
    ("train", ["--net-arch", "64,x"], "argument --net-arch: expected comma-separated positive integers, got '64,x'"),
    ("train", ["--net-arch", "64,0"], "argument --net-arch: expected comma-separated positive integers, got '64,0'"),
    ("train", ["--gae-lambda", "2"], "argument --gae-lambda: expected a number in [0, 1], got '2'"),
    ("train", ["--seed", "-1"], "argument --seed: expected a seed (an integer >= 0), got '-1'"),
    ("train", ["--threads", "0"], "argument --threads: expected a positive integer, got '0'"),
    ("train", ["--max-train-minutes", "-1"], "argument --max-train-minutes: expected a non-negative finite number"),
    ("train", ["--algo", "td3", "--log-std-init", "-1"], "--log-std-init does not apply to td3"),
    ("train", ["--model", "x"], "--model is only used with --eval-only"),
    ("train", ["--eval-only"], "--eval-only needs --model"),
    ("train", ["--eval-only", "--model", "/nonexistent"], "--model: no SB3 model at /nonexistent"),
    ("train", ["--out", "{file}/run"], "is not a folder"),
    ("train", ["--out", "{file}"], "exists and is not a folder"),
    ("train", ["--game", "{dir}/none.toml"], "invalid game: game file {dir}/none.toml: no such file"),
    ("train", ["--game", "{file}"], "unknown format '(no suffix)'; use .toml or .json"),
    ("train", ["--game", "{dir}/g.toml", "--preset", "paper"], "argument --preset: not allowed with argument --game"),
    ("train", ["--eval-freq", "-1"], "argument --eval-freq: expected a non-negative integer, got '-1'"),
    ("train", ["--curve-agents", "0"], "argument --curve-agents: expected a positive integer, got '0'"),
    ("train", ["--curve-episodes", "x"], "argument --curve-episodes: expected a positive integer, got 'x'"),
    ("evaluate", ["--n-agents", "0"], "argument --n-agents: expected a positive integer, got '0'"),
    ("evaluate", ["--n-steps", "0"], "argument --n-steps: expected a positive integer, got '0'"),
    ("evaluate", ["--episodes", "-1"], "argument --episodes: expected a positive integer, got '-1'"),
    ("evaluate", ["--finite-n", "0"], "argument --finite-n: expected comma-separated positive integers, got '0'"),
    ("evaluate", ["--finite-n", "2,x"], "argument --finite-n: expected comma-separated positive integers, got '2,x'"),
    ("evaluate", ["--seed", "-1"], "argument --seed: expected a seed"),
    ("evaluate", ["--Q", "nan"], "argument --Q: expected a finite real number, got 'nan'"),
    ("evaluate", ["--Q", "-1"], "invalid game: Q must be symmetric positive semi-definite"),
    ("evaluate", ["--policy", "nope"], "argument --policy: invalid choice: 'nope'"),
    ("evaluate", ["--model", "/nonexistent"], "--model: no SB3 model at /nonexistent"),
    ("evaluate", ["--json", "{dir}"], "--json {dir}: is a folder"),
    ("evaluate", ["--json", "{file}/report.json"], "is not a folder"),
    ("evaluate", ["--game", "{dir}/none.json"], "invalid game: game file {dir}/none.json: no such file"),
    ("evaluate", ["--game", "{file}"], "unknown format '(no suffix)'"),
    ("figures", ["--n-scan", "1"], "argument --n-scan: expected an integer >= 2, got '1'"),
    ("figures", ["--tol", "-1"], "argument --tol: expected a positive finite number, got '-1'"),
    ("figures", ["--dpi", "-5"], "argument --dpi: expected a positive finite number, got '-5'"),
    ("figures", ["--q-step", "0"], "argument --q-step: expected a positive finite number, got '0'"),
    ("figures", ["--q-max", "nan"], "argument --q-max: expected a non-negative finite number, got 'nan'"),
    ("figures", ["--qs", "0,x"], "argument --qs: expected comma-separated numbers >= 0, got '0,x'"),
    ("figures", ["--qs", "-1"], "argument --qs: expected comma-separated numbers >= 0, got '-1'"),
    ("figures", ["--figures", "fig9"], "argument --figures: expected a comma-separated subset of fig1,fig2,fig3,fig4"),
    ("figures", ["--seed", "x"], "argument --seed: expected a seed"),
]
"""``(command, argv, message)``: each bad value and the ``error:`` line it gives (``{dir}``, ``{file}``: see fill)."""


def _case_id(value: object) -> str:
    """A case's test id: its command and argv (not its message)."""
    if isinstance(value, list):
        return " ".join(value)
    return value if value in COMMANDS else ""


@pytest.mark.parametrize(("command", "argv", "message"), BAD_VALUES, ids=_case_id)
def test_every_command_refuses_bad_values_before_any_work(command, argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    fn, options = COMMANDS[command]
    assert exit_code(fn, [*options, *fill(argv, tmp_path)]) == 2
    line = error_line(capsys)
    assert message.format(dir=tmp_path) in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]  # nothing written (no runs/, no figs/, no json)
    assert "wrote" not in capsys.readouterr().out


def test_figures_need_a_writable_out(tmp_path, capsys):
    assert exit_code(figures_cmd.main, []) == 2
    assert "the following arguments are required: --out" in error_line(capsys)
    (tmp_path / "a-file").write_text("x")
    assert exit_code(figures_cmd.main, ["--out", str(tmp_path / "a-file" / "figs")]) == 2
    assert "is not a folder" in error_line(capsys)


def test_the_entry_points_exit_2_with_one_line():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for argv, prog in (
        ([str(ROOT / "train.py"), "--n-agents", "0"], "train.py"),
        (["-m", "baselines.evaluate", "--episodes", "-1"], "python -m baselines.evaluate"),
        (["-m", "minlqg_env.commands.figures", "--out", "x", "--dpi", "-5"], "minlqg-figures"),
        (["-m", "minlqg_env.benchmark", "--out", "x", "--workers", "0"], "python -m minlqg_env.benchmark"),
    ):
        done = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env, cwd=ROOT)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr
        assert done.stderr.strip().splitlines()[-1].startswith(f"{prog}: error: argument "), done.stderr


def test_console_scripts_point_at_the_commands():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert set(scripts) == {"minlqg-train", "minlqg-evaluate", "minlqg-figures", "minlqg-learn", "minlqg-benchmark"}
    import minlqg_launch

    for name, target in scripts.items():  # each through the launcher (Ctrl-C while importing: one line)
        assert target == f"minlqg_launch:{name.removeprefix('minlqg-')}", target
        assert callable(getattr(minlqg_launch, target.split(":")[1]))
        assert callable(import_module(minlqg_launch.COMMANDS[name]).main)


# ------------------------------------------------------------------------ damaged runs
def _damaged(run: Path, tmp_path: Path, how: str) -> Path:
    out = tmp_path / "damaged"
    shutil.copytree(run, out)
    config = json.loads((out / "config.json").read_text())
    if how == "random-bytes":
        (out / "model.zip").write_bytes(np.random.default_rng(0).bytes(4096))
    elif how == "truncated":
        data = (out / "model.zip").read_bytes()
        (out / "model.zip").write_bytes(data[: len(data) // 2])
    elif how == "malformed-config":
        (out / "config.json").write_text('{"algo": "ppo", "params": ')
    elif how == "config-not-an-object":
        (out / "config.json").write_text("[1, 2]")
    elif how == "no-action-bound":
        del config["action_bound"]
        (out / "config.json").write_text(json.dumps(config))
    elif how == "other-game":  # a planar game: other observation and action shapes than the model's
        config["params"] = preset("planar-3").to_dict()
        config["obs_scaling"] = {"n": 2, "k": 1, "state_scale": 1.0, "mean_scale": 1.0}
        (out / "config.json").write_text(json.dumps(config))
    return out


DAMAGE = {
    "random-bytes": "is not a readable PPO model",
    "truncated": "is not a readable PPO model",
    "malformed-config": "is not valid JSON",
    "config-not-an-object": "must hold a JSON object, got list",
    "no-action-bound": "has no 'action_bound'",
    "other-game": "the model and the config are not of the same run",
}


@pytest.mark.parametrize("how", sorted(DAMAGE))
def test_damaged_runs_give_one_clear_error(q10_run, tmp_path, capsys, how):
    run = _damaged(q10_run, tmp_path, how)
    with pytest.raises(ValueError, match=DAMAGE[how]):
        SB3Policy.load(run)
    assert exit_code(evaluate_cmd.main, [*FAST_EVAL, "--model", str(run)]) == 2
    assert f"--model: {run}" in error_line(capsys)
    out = tmp_path / "eval"
    assert exit_code(train_cmd.run, ["--eval-only", "--model", str(run), "--out", str(out)]) == 2
    assert DAMAGE[how] in error_line(capsys)
    assert not out.exists()


# ------------------------------------------------------------------- the game travels
def test_evaluate_scores_a_model_on_its_own_game(q10_run, tmp_path, capsys, equilibrium_of):
    path = tmp_path / "report.json"
    assert evaluate_cmd.main([*FAST_EVAL, "--model", str(q10_run), "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["scored_game"]["source"] == "run" and data["scored_game"]["same_as_trained"] is True
    assert data["scored_game"]["params"]["types"][0]["Q"] == [[10.0]]
    assert np.allclose(data["equilibrium_cdm"], equilibrium_of("paper-q10").cdm, atol=1e-6)
    assert "scoring on the game it was trained on" in capsys.readouterr().out


def test_evaluate_on_another_game_only_when_asked(q10_run, tmp_path, capsys, equilibrium_of):
    path = tmp_path / "report.json"
    assert evaluate_cmd.main([*FAST_EVAL, "--model", str(q10_run), "--Q", "0.1", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["scored_game"]["source"] == "command line" and data["scored_game"]["same_as_trained"] is False
    assert np.allclose(data["equilibrium_cdm"], equilibrium_of("paper").cdm, atol=1e-6)
    assert "DIFFERENT game than it was trained on, as asked (--Q 0.1)" in capsys.readouterr().out
    assert exit_code(evaluate_cmd.main, [*FAST_EVAL, "--model", str(q10_run), "--preset", "planar-3"]) == 2
    assert "the model observes a game with (n, k) = (1, 1)" in error_line(capsys)


def test_a_runs_game_file_replays_exactly_its_game(q10_run, tmp_path, capsys, equilibrium_of):
    game = q10_run / "game.toml"
    assert MinLQGParams.from_file(game) == preset("paper-q10")
    path = tmp_path / "report.json"
    assert evaluate_cmd.main([*FAST_EVAL, "--model", str(q10_run), "--game", str(game), "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["scored_game"]["source"] == "command line" and data["scored_game"]["same_as_trained"] is True
    assert f"(--game {game}), the one it was trained on" in capsys.readouterr().out
    assert evaluate_cmd.main([*FAST_EVAL, "--policy", "zero", "--game", str(game), "--json", str(path)]) == 0
    assert np.allclose(json.loads(path.read_text())["equilibrium_cdm"], equilibrium_of("paper-q10").cdm, atol=1e-6)


def test_the_learning_command_reads_game_files(tmp_path, capsys):
    from minlqg_env.commands import learning as learning_cmd

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**preset("paper").to_dict(), "horizon": -2.0}))
    out = tmp_path / "learn"
    assert exit_code(learning_cmd.main, ["--game", str(bad), "--out", str(out)]) == 2
    assert f"invalid game: game file {bad}: horizon: horizon must be" in error_line(capsys)
    assert not out.exists()


def test_eval_only_scores_on_the_runs_game(q10_run, tmp_path, capsys):
    eval_only = ["--eval-only", "--model", str(q10_run), "--out", str(tmp_path / "eval")]
    small = cli_args(n_steps=10, eval_agents=20, eval_episodes=1, no_progress=True, no_plot=True, no_baselines=True)
    report = train_cmd.run([*eval_only, *small])
    assert report["scored_game"]["source"] == "run"
    assert report["scored_game"]["params"]["types"][0]["Q"] == [[10.0]]
    assert "scoring on the game it was trained on" in capsys.readouterr().out
    again = train_cmd.run([*eval_only, "--overwrite", "--Q", "0.1", *small])
    assert again["scored_game"]["same_as_trained"] is False
    assert json.loads((tmp_path / "eval" / "report.json").read_text()) == again


def test_eval_only_scores_a_run_with_its_own_settings_as_evaluate_does(q10_run, tmp_path, capsys):
    """``train.py --eval-only --model RUN`` and ``minlqg-evaluate --model RUN`` score with the run's own
    evaluation settings (not train.py's defaults, 5 episodes of 2000 agents): the same numbers; an
    option given overrides its setting only."""
    path = tmp_path / "evaluate.json"
    assert evaluate_cmd.main(["--model", str(q10_run), "--no-progress", "--json", str(path)]) == 0
    by_evaluate = json.loads(path.read_text())
    capsys.readouterr()
    eval_only = ["--eval-only", "--model", str(q10_run), "--out", str(tmp_path / "eval"), "--no-progress", "--no-plot"]
    report = train_cmd.run([*eval_only, "--no-baselines"])
    own = "the run's own evaluation settings (report.json): n agents 20, n steps 10, episodes 1, seed 12345"
    assert own in capsys.readouterr().out
    assert {k: v for k, v in report["evaluation"].items() if k != "seconds"} == {
        "episodes": 1,
        "n_agents": 20,
        "seed": 12345,
        "n_steps": 10,
    }
    scored = report["reports"][report["summary"]["policy"]]
    for key in ("cost_mean", "cost_ci95", "exploitability", "exploitability_ci95", "cdm_error", "seed", "n_agents"):
        assert scored[key] == by_evaluate[key], key
    for key in ("equilibrium_cost", "cost_gap_pct", "exploitability_pct"):
        assert report["summary"][key] == by_evaluate[key], key
    again = train_cmd.run([*eval_only, "--no-baselines", "--overwrite", "--eval-seed", "7", "--eval-agents", "30"])
    assert "the run's own evaluation settings (report.json): n steps 10, episodes 1\n" in capsys.readouterr().out
    assert {k: again["evaluation"][k] for k in ("seed", "n_agents", "episodes", "n_steps")} == {
        "seed": 7,
        "n_agents": 30,
        "episodes": 1,
        "n_steps": 10,
    }


def test_a_runs_own_settings_come_from_its_report_else_its_config_valid_values_only(tmp_path):
    from minlqg_env.training.scoring import run_settings

    none = dict.fromkeys(("n_agents", "n_steps", "episodes", "seed"))
    assert run_settings(tmp_path, none) == ({}, "")
    config = {"train_config": {"eval_agents": 30, "n_steps": 10, "eval_episodes": 2, "eval_seed": 4}}
    (tmp_path / "config.json").write_text(json.dumps(config))
    used, line = run_settings(tmp_path / "model.zip", {**none, "seed": 9})
    assert used == {"n_agents": 30, "n_steps": 10, "episodes": 2}
    assert line.endswith("the run's own evaluation settings (config.json): n agents 30, n steps 10, episodes 2")
    report = {"evaluation": {"n_agents": 0, "n_steps": True, "episodes": 3, "seed": 0, "seconds": 1.5}}
    (tmp_path / "report.json").write_text(json.dumps(report))
    assert run_settings(tmp_path, none)[0] == {"episodes": 3, "seed": 0}  # a count of 0, a bool: not settings


def test_evaluate_a_run_reproduces_its_report(q10_run, tmp_path, capsys):
    """``minlqg-evaluate --model RUN`` scores on the run's own evaluation seeds and settings, beside the expert:
    the run's report digit for digit; an explicit ``--eval-seed`` overrides them."""
    report = json.loads((q10_run / "report.json").read_text())
    label = report["summary"]["policy"]
    path = tmp_path / "again.json"
    assert evaluate_cmd.main(["--model", str(q10_run), "--no-progress", "--json", str(path)]) == 0
    printed = capsys.readouterr().out
    assert "the run's own evaluation settings (report.json): n agents 20, n steps 10, episodes 1, seed 12345" in printed
    again = json.loads(path.read_text())
    for key in ("cost_mean", "cost_ci95", "exploitability", "exploitability_ci95", "cdm_error", "seed", "n_agents"):
        assert again[key] == report["reports"][label][key], key
    for key in ("equilibrium_cost", "cost_gap_pct", "exploitability_pct"):
        assert again[key] == report["summary"][key], key
    table = report["table"].splitlines()
    run_rows = {line.split("|")[1].strip(): line.split("|")[2:] for line in table[2:]}
    printed_rows = {line.split("|")[1].strip(): line.split("|")[2:] for line in printed.splitlines() if "±" in line}
    assert printed_rows["mfg-expert"] == run_rows["mfg-expert"]  # the expert row, digit for digit
    assert printed_rows["model"] == run_rows[label]
    assert evaluate_cmd.main(["--model", str(q10_run), "--no-progress", "--eval-seed", "7", "--json", str(path)]) == 0
    other = json.loads(path.read_text())
    assert other["seed"] == 7 and other["cost_mean"] != again["cost_mean"]
    assert "seed 12345" not in capsys.readouterr().out
    assert exit_code(evaluate_cmd.main, ["--model", str(q10_run), "--seed", "1", "--eval-seed", "2"]) == 2
    assert "--seed 1 and --eval-seed 2 contradict each other" in error_line(capsys)
