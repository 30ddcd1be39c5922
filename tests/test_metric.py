"""One metric definition on every surface (docs/model.md, "One metric definition").

Exploitability % and cost gap % are in % of J*, the MFG expert's cost on the same evaluation seeds,
under the names of :data:`minlqg_env.evaluation.METRIC_KEYS`. One evaluation (a tiny trial on an
asymmetric game and on a preset) is checked on every surface it reaches: the table row, the
report dict, the results.csv row, the leaderboard cell, the sweep's line and the learning curve's
point; fictitious play's history row and progress line; ``minlqg-evaluate``'s printout.
"""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
from games import two_types

from minlqg_env import mfg
from minlqg_env.evaluation import METRIC_KEYS, comparison_table, evaluate, expert_cost, relative_to
from minlqg_env.params import preset
from minlqg_env.policies import MFGExpert, make_baseline

GAMES = {"two_types": two_types, "paper": lambda: preset("paper")}
SMALL = {"n_agents": 300, "n_steps": 20, "episodes": 2, "seed": 3}


def _cells(table: str, label: str) -> list[str]:
    (line,) = [row for row in table.splitlines() if row.startswith(f"| {label} |")]
    return [cell.strip() for cell in line.strip("|").split("|")]


@pytest.mark.parametrize("game", sorted(GAMES))
def test_the_metrics_are_in_percent_of_the_experts_cost_on_the_same_seeds(game):
    params = GAMES[game]()
    eq = mfg.solve_equilibrium(params)
    reports = {
        label: evaluate(make_baseline(label, params), params, equilibrium=eq, name=label, **SMALL)
        for label in ("zero", "mfg-expert")
    }
    j_star = expert_cost(params, equilibrium=eq, **SMALL)
    assert j_star == reports["mfg-expert"].cost_mean  # the rollout alone gives the expert's cost exactly
    zero = relative_to(reports)["zero"]
    # the definition, computed by hand from the two reports
    raw = reports["zero"]
    expected = {
        "cost": raw.cost_mean,
        "cost_ci95": raw.cost_ci95,
        "equilibrium_cost": j_star,
        "cost_gap": raw.cost_mean - j_star,
        "cost_gap_pct": 100 * (raw.cost_mean / j_star - 1),
        "exploitability": raw.exploitability,
        "exploitability_ci95": raw.exploitability_ci95,
        "exploitability_pct": 100 * raw.exploitability / j_star,
    }
    assert list(zero.metrics()) == list(METRIC_KEYS)
    for key, value in expected.items():
        assert zero.metrics()[key] == pytest.approx(value, rel=1e-12), key
        assert zero.to_dict()[key] == pytest.approx(value, rel=1e-12), key
    # not relative to the policy's own cost (the table's old "exploit. / cost")
    assert abs(zero.exploitability_pct - 100 * raw.exploitability / raw.cost_mean) > 1.0
    cells = _cells(comparison_table(reports), "zero")
    assert cells[2] == f"{expected['cost_gap_pct']:+.2f}%" and cells[4] == f"{expected['exploitability_pct']:.2f}%"
    assert f"{zero.exploitability_pct:.2f}% of J* = {j_star:.2f}" in str(zero)
    # evaluate(..., equilibrium_cost=J*) gives the same report as relative_to
    direct = evaluate(make_baseline("zero", params), params, equilibrium=eq, equilibrium_cost=j_star, **SMALL)
    assert direct.metrics() == zero.metrics()
    assert math.isnan(raw.exploitability_pct) and "expert not scored" in str(raw)


def test_equilibrium_cost_is_checked():
    with pytest.raises(ValueError, match="equilibrium_cost"):
        evaluate(MFGExpert(preset("paper")), preset("paper"), equilibrium_cost=-1.0, **SMALL)


# ---------------------------------------------------------------- one trial, every surface
def _csv_rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module", params=sorted(GAMES))
def one_trial(request, tmp_path_factory):
    """One tiny trial (train.py's code path) whose curve's last point is scored like its report."""
    pytest.importorskip("stable_baselines3")
    from minlqg_env.benchmark import Trial, run_trial
    from minlqg_env.training import TrainConfig

    out = tmp_path_factory.mktemp("metric") / "sweep"
    game = "paper"
    if request.param != "paper":
        game = str(GAMES[request.param]().to_file(out.parent / f"{request.param}.toml"))
    settings = {"eval_agents": 300, "eval_episodes": 2, "curve_agents": 300, "curve_episodes": 2}
    config = TrainConfig(n_agents=8, n_steps=20, timesteps=160, baselines=False, plot=False, **settings)
    result = run_trial(Trial("ppo", game, 0, config=config), out)
    assert result["row"]["status"] == "ok", result["row"]["error"]
    return out, result


@pytest.mark.slow
def test_every_surface_shows_the_same_numbers(one_trial):
    from minlqg_env.benchmark import leaderboard, write_outputs
    from minlqg_env.benchmark.sweep import trial_line

    out, result = one_trial
    row = result["row"]
    report = json.loads((out / row["trial"] / "report.json").read_text())
    summ, label = report["summary"], report["summary"]["policy"]
    policy = report["reports"][label]
    j_star = report["reports"]["mfg-expert"]["cost_mean"]
    # the report dict: the summary, the policy's report and the definition agree
    assert summ["equilibrium_cost"] == j_star == policy["equilibrium_cost"]
    assert summ["exploitability_pct"] == policy["exploitability_pct"] == 100 * policy["exploitability"] / j_star
    assert summ["cost_gap_pct"] == policy["cost_gap_pct"] == pytest.approx(100 * (policy["cost_mean"] / j_star - 1))
    for key in METRIC_KEYS:
        assert summ[key] == policy[key], key
    # the table row
    cells = _cells(report["table"], label)
    assert cells[2] == f"{summ['cost_gap_pct']:+.2f}%" and cells[4] == f"{summ['exploitability_pct']:.2f}%"
    assert cells[3].startswith(f"{summ['exploitability']:.1f} ± ")
    # results.csv and the trial's result
    write_outputs([result], out, "ppo")
    (csv_row,) = _csv_rows(out / "results.csv")
    for key in ("cost_gap_pct", "exploitability_pct", "exploitability", "equilibrium_cost"):
        assert float(csv_row[key]) == row[key] == summ[key], key
    assert (
        result["baselines"]["mfg-expert"]["exploitability_pct"] == report["reports"]["mfg-expert"]["exploitability_pct"]
    )
    # the leaderboard cell (the IQM of one seed is its value) and the sweep's line
    board = leaderboard([result], "ppo")
    expl, gap = summ["exploitability_pct"], summ["cost_gap_pct"]
    assert f"| ppo | 1 | {expl:.2f} [{expl:.2f}, {expl:.2f}] | {gap:.2f} [{gap:.2f}, {gap:.2f}] |" in board
    assert "in % of J*, the equilibrium cost" in board
    assert f"exploitability {expl:.2f}% of J* (the expert's cost), cost gap {gap:+.2f}% of J*" in trial_line(result)
    # the curve's last point: the final policy scored on the same seeds and settings
    point = result["curve"][-1]
    assert point["timesteps"] == row["timesteps"]
    for key in METRIC_KEYS:
        assert point[key] == pytest.approx(summ[key], rel=1e-9, abs=1e-9), key
    log = (out / "logs" / f"{row['trial']}.log").read_text()
    assert f"exploitability {expl:.2f}% of J* = {j_star:.1f}, the expert's cost" in log


# ------------------------------------------------------------------ fictitious play
@pytest.mark.parametrize("game", ["two_types", pytest.param("paper", marks=pytest.mark.slow)])
def test_fictitious_play_history_and_progress_line(game, tmp_path, capsys):
    from minlqg_env.commands import learning as learning_cmd
    from minlqg_env.learning import HISTORY_KEYS

    params = GAMES[game]()
    path = params.to_file(tmp_path / "game.toml")
    settings = ["--n-agents", "300", "--n-steps", "20", "--episodes", "2", "--iterations", "1"]
    assert learning_cmd.main(["--game", str(path), *settings, "--no-progress", "--out", str(tmp_path / "fp")]) == 0
    printed = capsys.readouterr().out
    report = json.loads((tmp_path / "fp" / "report.json").read_text())
    history, final = report["history"], report["final_evaluation"]
    assert set(METRIC_KEYS) <= set(HISTORY_KEYS) and list(history[-1]) == list(HISTORY_KEYS)
    last = history[-1]
    expert = evaluate(MFGExpert(params), params, n_agents=300, n_steps=20, episodes=2, seed=final["seed"])
    assert last["equilibrium_cost"] == final["equilibrium_cost"] == expert.cost_mean
    for key in METRIC_KEYS:
        assert last[key] == final[key], key
    assert last["exploitability_pct"] == pytest.approx(100 * last["exploitability"] / expert.cost_mean, rel=1e-12)
    line = f"iteration 1: exploitability {last['exploitability_pct']:.3f}% of J* ({last['exploitability']:.4g} +- "
    assert line in printed
    assert f"after 1 iterations: exploitability {last['exploitability_pct']:.3f}% of J* = " in printed
    with (tmp_path / "fp" / "history.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["exploitability_pct"]) == last["exploitability_pct"]
    assert re.search(r"cost gap [+-]\d+\.\d{3}% of J\*", printed)
    assert np.isfinite(last["cost_gap_pct"])


def test_a_curve_point_carries_the_reports_own_errors_and_metrics():
    """Each field of a learning-curve point is the report's field of that name (the CDM error and the mean
    path's error apart, as they are on a two-type game), and the metrics are in % of the J* given."""
    from minlqg_env.evaluation import CURVE_KEYS, curve_row

    params = two_types()
    report = evaluate(make_baseline("zero", params), params, **SMALL)
    j_star = 1.7
    row = curve_row(400, report, j_star, seconds=2.5)
    assert list(row) == list(CURVE_KEYS)
    assert report.cdm_error != pytest.approx(report.mean_path_error, rel=0.1)  # the two errors are apart here
    assert row["cdm_error"] == float(report.cdm_error) and row["mean_path_error"] == float(report.mean_path_error)
    assert row["timesteps"] == 400 and row["seconds"] == 2.5
    assert row["exploitability_pct"] == pytest.approx(100 * report.exploitability / j_star, rel=1e-12)
    assert row["cost_gap_pct"] == pytest.approx(100 * (report.cost_mean - j_star) / j_star, rel=1e-12)
