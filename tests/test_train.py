"""``train.py``: a tiny end-to-end run (train, save, reload, score, report), options, and one
slow run that must learn something (beat zero control)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import train  # noqa: E402

TINY = ["--n-agents", "8", "--n-steps", "10", "--timesteps", "400", "--eval-agents", "40",
        "--eval-episodes", "2", "--no-progress"]
RUN_FILES = ("model.zip", "vecnormalize.pkl", "config.json", "report.json")
POLICIES = ("mfg-expert", "lqr-commit", "greedy-lqr", "zero", "random")


def _check_report(report: dict, label: str) -> None:
    assert set(report) >= {"config", "summary", "table", "evaluation", "reports"}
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


def test_train_smoke_saves_reloads_and_scores(tmp_path, capsys):
    out = tmp_path / "run"
    report = train.main([*TINY, "--out", str(out)])
    for name in (*RUN_FILES, "comparison.png"):
        assert (out / name).is_file(), name
    on_disk = json.loads((out / "report.json").read_text())  # strict JSON (no NaN)
    assert on_disk == report
    _check_report(report, "ppo (trained)")
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == "ppo" and config["timesteps_done"] >= 400
    assert config["obs_scaling"]["state_scale"] == 1.0 and config["obs_scaling"]["mean_scale"] == 10.0
    assert config["action_bound"] == 100.0
    assert config["hyperparameters"]["gamma"] == 1.0
    printed = capsys.readouterr().out
    assert report["table"] in printed and "| ppo (trained) |" in printed
    if (out / "tb").exists():  # TensorBoard logs when tensorboard is installed
        assert any((out / "tb").rglob("events.out.tfevents.*"))

    # --eval-only --model scores the saved model identically (same seeds)
    again = train.main(["--eval-only", "--model", str(out / "model.zip"), "--out", str(tmp_path / "eval"),
                        "--n-steps", "10", "--eval-agents", "40", "--eval-episodes", "2", "--no-progress",
                        "--no-plot"])
    assert again["reports"]["ppo (trained)"]["cost_mean"] == pytest.approx(
        report["reports"]["ppo (trained)"]["cost_mean"], rel=1e-9)
    assert (tmp_path / "eval" / "report.json").is_file()


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_train_off_policy_smoke(tmp_path, algo):
    out = tmp_path / algo
    report = train.main([*TINY, "--algo", algo, "--out", str(out), "--no-baselines", "--no-plot"])
    assert list(report["reports"]) == [f"{algo} (trained)", "mfg-expert"]
    assert all((out / name).is_file() for name in RUN_FILES)


def test_time_limit_stops_training(tmp_path):
    report = train.main([*TINY, "--timesteps", "100000", "--max-train-minutes", "1e-6", "--no-baselines",
                         "--no-plot", "--out", str(tmp_path / "run")])
    config = report["config"]
    assert config["stopped_by_time_limit"] is True
    assert config["timesteps_done"] < 100000


def test_time_budget_shortens_the_run(tmp_path):
    report = train.main([*TINY, "--timesteps", "10000000", "--max-train-minutes", "0.03", "--no-baselines",
                         "--no-plot", "--out", str(tmp_path / "run")])
    config = report["config"]
    assert config["stopped_by_time_limit"] is True
    assert config["timesteps_planned"] < 10_000_000 and config["timesteps_done"] < 10_000_000
    assert config["train_seconds"] < 30


def test_scale_options(tmp_path):
    report = train.main([*TINY, "--state-scale", "2", "--mean-scale", "5", "--no-baselines", "--no-plot",
                         "--out", str(tmp_path / "run")])
    assert report["config"]["obs_scaling"] == {"n": 1, "k": 1, "state_scale": 2.0, "mean_scale": 5.0}


def test_game_options():
    args = train.build_parser().parse_args(["--Q", "10"])
    params = train.game_from_args(args)
    assert params.types[0].Q[0, 0] == 10.0 and params.types[0].M[0, 0] == 500.0
    assert train.game_tag(args) == "paper-Q10"
    args = train.build_parser().parse_args(["--preset", "hetero-2", "--sigma", "2", "--horizon", "3"])
    params = train.game_from_args(args)
    assert params.k == 2 and params.horizon == 3.0
    assert all(t.sigma[0, 0] == 2.0 for t in params.types)


def test_help_and_argument_errors(capsys):
    with pytest.raises(SystemExit) as exc:
        train.main(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for option in ("--algo", "--timesteps", "--n-agents", "--n-steps", "--seed", "--Q", "--sigma", "--preset",
                   "--eval-episodes", "--eval-only", "--model", "--out", "--device"):
        assert option in text
    with pytest.raises(SystemExit):
        train.main(["--eval-only"])
    with pytest.raises(SystemExit, match="does not apply"):
        train.main(["--algo", "sac", "--n-epochs", "3"])


def test_minibatch_sizes_divide_the_rollout():
    assert train._minibatch_size(25600, 6400) == 6400
    assert train._minibatch_size(80, 6400) == 80
    b = train._minibatch_size(10000, 6400)
    assert 10000 % b == 0


@pytest.mark.slow
def test_short_ppo_run_beats_zero_control(tmp_path):
    """A short PPO run (about a minute) must learn to move: far cheaper than zero control."""
    report = train.main(["--timesteps", "409600", "--n-agents", "128", "--eval-agents", "500",
                         "--eval-episodes", "2", "--no-progress", "--no-plot", "--out", str(tmp_path / "run")])
    costs = {k: r["cost_mean"] for k, r in report["reports"].items()}
    assert costs["ppo (trained)"] < 0.5 * costs["zero"]
