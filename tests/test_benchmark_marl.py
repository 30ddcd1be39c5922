"""BenchMARL and RLlib trials of the benchmark (``--algos mappo,ippo,masac,iddpg,rllib-ppo``): a tiny real sweep
that mixes BenchMARL's with SB3's PPO (one leaderboard, the same evaluation, the same curve points, the budget in
agent-steps), the budget's conversion to BenchMARL's frames, and the refusals (unknown names, BenchMARL settings, a
family whose framework is not installed). The BenchMARL tests run in the main virtualenv, the ``rllib-ppo`` sweep in
RLlib's (``.venv-rllib``), and each virtualenv checks the refusal of the other's family."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


def _imports(module: str) -> bool:
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


HAS_BENCHMARL = importlib.util.find_spec("benchmarl") is not None
HAS_RLLIB = _imports("ray.rllib")
needs_benchmarl = pytest.mark.skipif(not HAS_BENCHMARL, reason="BenchMARL (the torchrl extra) is not installed")
needs_rllib = pytest.mark.skipif(not HAS_RLLIB, reason="ray.rllib does not import (RLlib's virtualenv: .venv-rllib)")

from helpers import cli_args, error_line, exit_code, leaderboard_cells  # noqa: E402

import minlqg_env  # noqa: E402
from minlqg_env.benchmark import RESULT_COLUMNS  # noqa: E402
from minlqg_env.benchmark.thresholds import THRESHOLD_COLUMNS  # noqa: E402
from minlqg_env.commands import benchmark as bench_cmd  # noqa: E402
from minlqg_env.evaluation import CURVE_KEYS, evaluate  # noqa: E402
from minlqg_env.progress import CLOCK_KEYS  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torchrl's, at import and at every collector

N, T = 8, 10  # one BenchMARL iteration = one episode of the population: N x T = 80 agent-steps
TINY = cli_args(n_agents=N, n_steps=T, timesteps=400, eval_agents=40, eval_episodes=1, curve_agents=40)
TINY += cli_args(curve_episodes=1, eval_freq=200, no_plot=True)
FAST = ["--benchmarl", "on_policy_n_minibatch_iters=2", "--benchmarl", "off_policy_n_optimizer_steps=4"]
SWEEP = ["--algos", "ppo,mappo,masac", "--games", "paper", "--seeds", "0", "--workers", "2", "--no-progress"]


def _rows(path):
    with path.open() as fh:
        return {r["algorithm"]: r for r in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def mixed_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("marl") / "sweep"
    results = bench_cmd.run([*SWEEP, *TINY, *FAST, "--out", str(out)])
    return out, {r["row"]["algorithm"]: r for r in results}


@needs_benchmarl
def test_a_mappo_trial_writes_a_complete_row_with_finite_metrics(mixed_sweep):
    out, results = mixed_sweep
    rows = _rows(out / "results.csv")
    assert set(rows) == {"ppo", "mappo", "masac"}
    for algo in ("mappo", "masac"):
        row = rows[algo]
        assert row["status"] == "ok" and row["error"] == "" and row["trial"] == f"{algo}-paper-seed0"
        # every column filled but the error and the thresholds a tiny trial does not reach (empty cells)
        assert all(row[c] != "" for c in RESULT_COLUMNS if c != "error" and c not in THRESHOLD_COLUMNS), row
        assert all(row[c] == "" for c in THRESHOLD_COLUMNS) and float(row["exploitability_pct"]) > 5
        for key in ("cost_gap_pct", "exploitability_pct", "exploitability", "equilibrium_cost", "cdm_error"):
            assert math.isfinite(float(row[key])), (algo, key)
        assert int(row["timesteps"]) == 400  # 5 iterations of 10 frames of 8 agents
        report = json.loads((out / row["trial"] / "report.json").read_text())
        assert report["config"]["frames_done"] == 50 and report["config"]["max_n_frames"] == 50
        assert report["config"]["task"]["shaping"] is True  # the task's default: shaped training rewards
        assert float(row["exploitability_pct"]) == report["summary"]["exploitability_pct"]
    # the same evaluation as the SB3 trial: the same expert cost J* on the same seeds, the same baselines
    assert rows["mappo"]["equilibrium_cost"] == rows["ppo"]["equilibrium_cost"] == rows["masac"]["equilibrium_cost"]
    assert results["mappo"]["baselines"] == results["ppo"]["baselines"]
    assert rows["mappo"]["game_hash"] == rows["ppo"]["game_hash"]


@needs_benchmarl
def test_the_row_is_the_learned_policys_score_reloaded_from_its_checkpoint(mixed_sweep):
    """An independent check: BenchMARL's saved checkpoint, reloaded and scored on the row's evaluation seeds, gives
    the row's numbers."""
    from minlqg_env.integrations.torchrl import TorchRLPolicy
    from minlqg_env.params import preset

    out, results = mixed_sweep
    report = json.loads((out / "mappo-paper-seed0" / "report.json").read_text())
    folder = report["config"]["experiment_folder"]
    checkpoint = f"{folder}/checkpoints/checkpoint_{report['config']['frames_done']}.pt"
    policy = TorchRLPolicy.load_benchmarl(checkpoint)
    ev = report["evaluation"]
    settings = {k: ev[k] for k in ("n_agents", "episodes", "seed", "n_steps")}
    again = evaluate(policy, preset("paper"), **settings)
    j_star = results["mappo"]["row"]["equilibrium_cost"]
    again = again.with_equilibrium_cost(j_star).metrics()
    assert again["exploitability_pct"] == pytest.approx(results["mappo"]["row"]["exploitability_pct"], rel=1e-9)
    assert again["cost"] == pytest.approx(results["mappo"]["cost"], rel=1e-9)


def _check_clocks(curve, trial_seconds=None):
    """The training's clocks on every point: positive and increasing; with ``trial_seconds`` (the row's
    wall time), the training's wall time plus the curve's earlier evaluations (``seconds``) fit in it,
    which they do not if the clock counts the evaluations too (they are most of a tiny trial)."""
    cpu, wall = (np.array([p[k] for p in curve]) for k in CLOCK_KEYS)
    assert np.all(cpu > 0) and np.all(np.diff(cpu) > 0) and np.all(np.diff(wall) > 0)
    if trial_seconds is not None:
        earlier = sum(p["seconds"] for p in curve[:-1])
        assert wall[-1] + earlier <= trial_seconds


@needs_benchmarl
def test_the_curve_has_the_points_of_an_sb3_run(mixed_sweep):
    out, results = mixed_sweep
    for algo in ("mappo", "masac"):
        curve = results[algo]["curve"]
        assert [p["timesteps"] for p in curve] == [p["timesteps"] for p in results["ppo"]["curve"]] == [240, 400]
        assert all(set(p) == {*CURVE_KEYS, *CLOCK_KEYS} for p in curve)
        assert all(math.isfinite(p["exploitability_pct"]) for p in curve)
        _check_clocks(curve, float(_rows(out / "results.csv")[algo]["wall_seconds"]))
        with (out / f"{algo}-paper-seed0" / "curves.csv").open() as fh:
            assert [int(float(r["timesteps"])) for r in csv.DictReader(fh)] == [240, 400]
    # the last point is the final policy, scored on the curve's seeds (fewer than the row's: not the same number)
    assert results["mappo"]["curve"][-1]["exploitability_pct"] > 0


@needs_benchmarl
def test_one_leaderboard_and_one_marl_eval_file_for_every_family(mixed_sweep):
    out, results = mixed_sweep
    board = (out / "leaderboard.md").read_text()
    for algo in ("ppo", "mappo", "masac"):
        cells = leaderboard_cells(board, "paper", algo)
        assert cells[1] == "1" and cells[-1] == "400", cells  # seeds, agent-steps
    runs = json.loads((out / "marl_eval.json").read_text())["minlqg"]["paper"]
    assert set(runs) == {"ppo", "mappo", "masac"}
    mappo = runs["mappo"]["seed_0"]
    assert [mappo[s]["step_count"] for s in ("step_0", "step_1")] == [240, 400]
    assert mappo["absolute_metrics"]["exploitability_pct"] == [results["mappo"]["row"]["exploitability_pct"]]
    assert (out / "performance_profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    recorded = json.loads((out / bench_cmd.SWEEP_FILE).read_text())["benchmarl"]
    assert recorded == [["on_policy_n_minibatch_iters", "2"], ["off_policy_n_optimizer_steps", "4"]]


@needs_benchmarl
def test_a_rerun_skips_the_benchmarl_trials_and_other_settings_are_refused(mixed_sweep, capsys):
    out, _ = mixed_sweep
    again = bench_cmd.run([*SWEEP, *TINY, *FAST, "--out", str(out)])
    assert "3 of 3 trial(s) already complete" in capsys.readouterr().out
    assert [r["row"]["status"] for r in again] == ["ok"] * 3
    assert exit_code(bench_cmd.run, [*SWEEP, *TINY, "--out", str(out)]) == 2
    assert "holds a sweep with --benchmarl on_policy_n_minibatch_iters=2" in capsys.readouterr().err


@needs_benchmarl
def test_the_budget_in_agent_steps_becomes_benchmarl_frames(tmp_path):
    from minlqg_env.integrations.benchmarl import experiment_config, frames

    assert frames(400, 8) == 50 and frames(401, 8) == 51 and frames(1, 256) == 1
    config = experiment_config(agent_steps=100, n_agents=8, n_steps=10, populations=2, folder=tmp_path)
    assert config.max_n_frames == 13 and config.max_n_iters is None
    assert config.on_policy_collected_frames_per_batch == config.off_policy_collected_frames_per_batch == 20
    assert config.get_max_n_iters(True) == 1  # 20 frames of 8 agents = 160 agent-steps: the budget rounded up
    assert config.on_policy_n_envs_per_worker == 2 and config.gamma == 1.0 and config.evaluation is False
    assert config.off_policy_memory_size == frames(1_000_000, 8)
    with pytest.raises(ValueError, match="agent_steps must be a positive integer"):
        frames(0, 8)


@needs_benchmarl
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algos", "mapo"], "--algos: unknown algorithm 'mapo'; did you mean mappo"),
        (["--algos", "ppo,isac"], "did you mean"),
        (["--algos", "nope"], "BenchMARL: mappo, ippo, masac, iddpg"),
        (["--algos", "mappo", "--benchmarl", "lrr=0.001"], "--benchmarl lrr: not a field of BenchMARL's"),
        (["--algos", "mappo", "--benchmarl", "clip_epsilom=0.1"], "did you mean clip_epsilon?"),
        (["--algos", "mappo", "--benchmarl", "max_n_frames=10"], "max_n_frames: set by the benchmark"),
        (["--algos", "mappo", "--benchmarl", "lr=fast"], "lr='fast': expected a float"),
        (["--algos", "mappo", "--benchmarl", 'shaping="no"'], "shaping='no': expected a bool like the default True"),
        (["--algos", "mappo", "--benchmarl", "reward_scale=-1"], "reward_scale must be a positive"),
        (["--algos", "mappo", "--benchmarl", "n_agents=3"], "n_agents: a task option the sweep sets"),
        (["--algos", "mappo", "--benchmarl", "shapin=true"], "nor a Min-LQG task option; did you mean shaping?"),
        (["--algos", "mappo", "--benchmarl", "lr"], "expected FIELD=VALUE"),
        (["--algos", "ppo", "--benchmarl", "lr=0.001"], "--benchmarl: no BenchMARL algorithm in --algos"),
        (["--algos", "mappo,fp-exact", "--learning-rate", "1e-3"], "--learning-rate: a hyperparameter of the SB3"),
    ],
)
def test_bad_algorithms_and_settings_are_refused_before_any_folder(argv, message, tmp_path, capsys):
    assert message in _refused(argv, tmp_path, capsys)


def test_the_algos_help_lists_the_families(capsys):
    with pytest.raises(SystemExit):
        bench_cmd.build_parser().parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    families = (
        "SB3: ppo, sac, td3; BenchMARL: mappo, ippo, masac, iddpg; fictitious play: fp-exact, fp-ppo; RLlib: rllib-ppo"
    )
    assert families in text and ".venv-rllib" in text


def _refused(argv, tmp_path, capsys) -> str:
    out = tmp_path / "sweep"
    assert exit_code(bench_cmd.run, [*argv, "--out", str(out)]) == 2
    line = error_line(capsys)
    assert not out.exists()
    return line


@pytest.mark.skipif(HAS_RLLIB, reason="ray.rllib imports here")
def test_rllib_ppo_is_refused_outside_rllibs_virtualenv(tmp_path, capsys):
    line = _refused(["--algos", "ppo,rllib-ppo", *TINY], tmp_path, capsys)  # tiny: a sweep not refused ends soon
    assert "--algos rllib-ppo: RLlib trials need ray.rllib, not installed here" in line
    assert ".venv-rllib" in line and "constraints-rllib.txt" in line


@pytest.mark.skipif(HAS_BENCHMARL, reason="BenchMARL is installed here")
def test_benchmarl_trials_are_refused_where_benchmarl_is_not_installed(tmp_path, capsys):
    line = _refused(["--algos", "mappo,ippo", *TINY], tmp_path, capsys)
    assert "--algos mappo,ippo: BenchMARL trials need benchmarl" in line and "minlqg_env[torchrl]" in line


def _sha256(name: str) -> str:
    lock = Path(minlqg_env.__file__).resolve().parent.parent / name
    return hashlib.sha256(lock.read_bytes()).hexdigest()


def test_the_lock_hash_is_the_lock_of_this_virtualenv():
    """``ray.rllib`` imports only in RLlib's virtualenv, installed from constraints-rllib.txt (gymnasium 1.2.2)."""
    from importlib import metadata

    from minlqg_env.benchmark.trials import _matches, lock_hash

    assert lock_hash() == _sha256("constraints-rllib.txt" if HAS_RLLIB else "constraints.txt")
    numpy = metadata.version("numpy")
    assert _matches({"numpy": numpy, "no-such-package-here": "1.0"}) and not _matches({"numpy": "0.0.1"})


@needs_rllib
def test_an_rllib_ppo_trial_shares_the_leaderboard_and_the_evaluation(tmp_path):
    out = tmp_path / "sweep"
    argv = ["--algos", "ppo,rllib-ppo", "--games", "paper", "--seeds", "0", "--workers", "2", "--no-progress"]
    results = {r["row"]["algorithm"]: r for r in bench_cmd.run([*argv, *TINY, "--out", str(out)])}
    rows = _rows(out / "results.csv")
    row = rows["rllib-ppo"]
    assert row["status"] == "ok", row["error"]
    assert int(row["timesteps"]) == 400 and row["equilibrium_cost"] == rows["ppo"]["equilibrium_cost"]
    assert row["lock_hash"] == rows["ppo"]["lock_hash"] == _sha256("constraints-rllib.txt")
    assert all(math.isfinite(float(row[k])) for k in ("cost_gap_pct", "exploitability_pct", "cdm_error"))
    assert [p["timesteps"] for p in results["rllib-ppo"]["curve"]] == [240, 400]
    _check_clocks(results["rllib-ppo"]["curve"])
    assert leaderboard_cells((out / "leaderboard.md").read_text(), "paper", "rllib-ppo")[-1] == "400"
    runs = json.loads((out / "marl_eval.json").read_text())["minlqg"]["paper"]
    assert set(runs) == {"ppo", "rllib-ppo"}
    from minlqg_env.integrations.rllib import RLlibPolicy
    from minlqg_env.params import preset

    report = json.loads((out / "rllib-ppo-paper-seed0" / "report.json").read_text())
    ev = report["evaluation"]
    again = evaluate(RLlibPolicy.load(report["config"]["checkpoint"]), preset("paper"), **{k: ev[k] for k in ev})
    assert again.with_equilibrium_cost(float(row["equilibrium_cost"])).exploitability_pct == pytest.approx(
        float(row["exploitability_pct"]), rel=1e-9
    )


@needs_benchmarl
def test_the_benchmarl_curves_clocks_leave_out_its_evaluations(monkeypatch):
    """Each evaluation of :class:`ExploitabilityCurve` made to burn 0.4 CPU-seconds and sleep 0.4 s:
    the training's clocks between two points (nothing else happens between them here) stay far below."""
    import time

    from minlqg_env.integrations.benchmarl.callbacks import ExploitabilityCurve
    from minlqg_env.params import preset

    def slow(self, clock):
        start = time.thread_time()
        while time.thread_time() - start < 0.4:
            pass
        time.sleep(0.4)
        return clock

    monkeypatch.setattr(ExploitabilityCurve, "_record", slow)
    curve = ExploitabilityCurve(preset("paper"), 100)
    curve.on_setup()
    rows = [curve.record() for _ in range(3)]
    cpu, wall = (np.array([r[k] for r in rows]) for k in CLOCK_KEYS)
    assert np.all(np.diff(cpu) < 0.3) and np.all(np.diff(wall) < 0.3) and wall[0] < 0.3


@needs_benchmarl
def test_the_game_scaled_exploration_is_train_py_s_initial_std():
    """``exploration_scale_mapping``: BenchMARL's initial pre-tanh scale ``c_0 = exp(exploration_log_std)``; by hand on
    the paper's game ``3 d / (T b bound) = 3 x 10 / (2 x 0.2 x 100) = 0.75``."""
    from tensordict.nn.utils import mappings

    from minlqg_env.benchmark.marl import exploration_scale_mapping
    from minlqg_env.params import preset
    from minlqg_env.training.defaults import exploration_log_std

    torch = pytest.importorskip("torch")
    assert exploration_scale_mapping(preset("paper")) == "biased_softplus_0.75_0.01"
    for name, bound in (("paper", 100.0), ("planar-3", 100.0), ("hetero-2", 40.0)):
        initial = float(mappings(exploration_scale_mapping(preset(name), bound))(torch.zeros(1)))
        assert initial == pytest.approx(np.exp(exploration_log_std(preset(name), bound)), rel=1e-5)
    one = exploration_scale_mapping(preset("paper"), 100.0, 1.0)  # one crossing control: 25 / 100
    assert float(mappings(one)(torch.zeros(1))) == pytest.approx(0.25)
    with pytest.raises(TypeError, match="params must be a MinLQGParams"):
        exploration_scale_mapping("paper")
    with pytest.raises(ValueError, match="scale must be a positive"):
        exploration_scale_mapping(preset("paper"), 100.0, -1.0)
    with pytest.raises(ValueError, match="action_bound must be a positive"):
        exploration_scale_mapping(preset("paper"), 0.0)


@needs_benchmarl
def test_scale_mapping_game_gives_each_trial_its_game_s_exploration(tmp_path):
    """``--benchmarl scale_mapping='"game"'``: the trial's MAPPO actor starts with the scale of its own game's
    ``exploration_scale_mapping`` (planar-3: 0.052, where BenchMARL's default starts at 1)."""
    from minlqg_env.benchmark.marl import _experiment, exploration_scale_mapping
    from minlqg_env.benchmark.trials import Trial
    from minlqg_env.params import preset
    from minlqg_env.training import TrainConfig
    from minlqg_env.training.defaults import exploration_log_std

    trial = Trial("mappo", "planar-3", 0, config=TrainConfig(n_agents=4, n_steps=3, eval_freq=0))
    trial = dataclasses.replace(trial, benchmarl=(("scale_mapping", '"game"'),))
    experiment, _ = _experiment(trial, trial.train_config(tmp_path), 24)
    assert experiment.algorithm_config.scale_mapping == exploration_scale_mapping(preset("planar-3"))
    scale = experiment.policy(experiment.env_func().reset())["agents", "scale"].detach()
    initial = np.exp(exploration_log_std(preset("planar-3"), 100.0))
    assert initial == pytest.approx(0.052, abs=1e-3) and abs(float(scale.median()) / initial - 1) < 0.2


@needs_benchmarl
def test_the_frameworks_loggers_follow_each_trials_log_and_survive_its_close(tmp_path, capfd):
    """A sweep's worker runs trials one after the other, each with stdout and stderr in its own log file, closed at
    its end. torchrl's and tensordict's handlers keep the stream of their import: the second BenchMARL trial of a
    worker failed at once ("I/O operation on closed file", in ``setStream``'s flush of the first log). Each
    trial's records must land in its own log, and a record after the last trial must not be a logging error."""
    import contextlib
    import logging

    import torchrl  # noqa: F401  (creates torchrl's handler)

    from minlqg_env.benchmark.marl import _log_to_current_stderr

    loggers = [logging.getLogger(name) for name in ("torchrl", "tensordict")]
    assert all(logger.handlers for logger in loggers)
    for trial in range(3):
        with (tmp_path / f"{trial}.log").open("w", encoding="utf-8") as log:
            with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
                _log_to_current_stderr()
                for logger in loggers:
                    logger.warning("record of trial %d from %s", trial, logger.name)
    for trial in range(3):
        lines = (tmp_path / f"{trial}.log").read_text(encoding="utf-8").splitlines()
        for name in ("torchrl", "tensordict"):  # the frameworks' own formats, not pytest's log capture
            own = [line for line in lines if f"[{name}][WARNING]" in line]
            assert len(own) == 1 and f"record of trial {trial} from {name}" in own[0], (trial, name, lines)
        assert not any(f"trial {other} " in line for line in lines for other in range(3) if other != trial)
    capfd.readouterr()
    for logger in loggers:
        logger.warning("after the trials")
    err = capfd.readouterr().err
    assert "Logging error" not in err and sum("after the trials" in line for line in err.splitlines()) >= 2, err
