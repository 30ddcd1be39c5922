"""Pins of the test helpers, the commands and the actions (issue 20): without ``params`` the test
helpers score a policy on its own game (two_types, checked against a direct evaluation there);
``minlqg-evaluate --json PATH`` with an unwritable PATH exits 2 with one ``error:`` line before
any evaluation; ``step_arrays`` refuses an action row with a NaN or inf in one coordinate only (planar, m = 2)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from games import planar, two_types

from minlqg_env.env import MinLQGEnv
from minlqg_env.evaluation import evaluate
from minlqg_env.mfg import solve_equilibrium
from minlqg_env.policies import MFGExpert, ZeroControl
from minlqg_env.testing import assert_near_equilibrium, assert_not_worse

KW = {"n_agents": 40, "n_steps": 10, "episodes": 2, "seed": 4}


# ------------------------------------------------------------------------------ the test helpers
@pytest.fixture(scope="module")
def equilibrium():
    return solve_equilibrium(two_types())


def test_assert_near_equilibrium_scores_the_policy_on_its_own_game(equilibrium):
    params = two_types()
    expert = MFGExpert(params, equilibrium)
    report = assert_near_equilibrium(expert, max_exploitability=1.0, max_cdm_error=1.0, max_episodes=2, **KW)
    np.testing.assert_allclose(report.equilibrium_cdm, equilibrium.cdm, rtol=1e-12)
    direct = evaluate(expert, params, equilibrium=equilibrium, **KW)
    assert report.cdm.shape == (2, 3) and report.cost_mean == pytest.approx(direct.cost_mean, rel=1e-12)


def test_assert_not_worse_scores_the_policy_on_its_own_game(equilibrium):
    params = two_types()
    expert = MFGExpert(params, equilibrium)
    report = assert_not_worse(expert, ZeroControl(params), margin=0.0, **KW)
    direct = evaluate(expert, params, equilibrium=equilibrium, **KW)
    assert report.cdm.shape == (2, 3) and report.cost_mean == pytest.approx(direct.cost_mean, rel=1e-12)


# --------------------------------------------------------------------------- minlqg-evaluate --json
@pytest.mark.parametrize("below", ["report.json", "sub/report.json"])
def test_evaluate_json_under_a_file_exits_2_before_any_evaluation(below, tmp_path, capsys, monkeypatch):
    from minlqg_env.commands import evaluate as evaluate_cmd

    def no_work(*args, **kwargs):
        raise AssertionError("an evaluation ran")

    for name in ("evaluate", "finite_n_study"):
        monkeypatch.setattr(f"minlqg_env.evaluation.{name}", no_work)
    blocker = tmp_path / "a-file.txt"
    blocker.write_text("not a folder")
    path = blocker / below
    for extra in ([], ["--finite-n", "2,5"], ["--policy", "all"]):
        start = time.perf_counter()
        with pytest.raises(SystemExit) as exc:
            evaluate_cmd.main(["--json", str(path), "--n-agents", "100000", "--no-progress", *extra])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if "error:" in line]
        assert len(lines) == 1 and "--json" in lines[0] and "a-file.txt" in lines[0], err
        assert time.perf_counter() - start < 5
    assert blocker.read_text() == "not a folder"


def test_evaluate_json_naming_a_folder_exits_2(tmp_path, capsys, monkeypatch):
    from minlqg_env.commands import evaluate as evaluate_cmd

    monkeypatch.setattr("minlqg_env.evaluation.evaluate", lambda *a, **k: pytest.fail("an evaluation ran"))
    with pytest.raises(SystemExit) as exc:
        evaluate_cmd.main(["--json", str(tmp_path), "--no-progress"])
    assert exc.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "is a folder" in lines[0]


def test_evaluate_json_in_a_read_only_folder_exits_2_before_any_evaluation(tmp_path, capsys, monkeypatch):
    import os

    from minlqg_env.commands import evaluate as evaluate_cmd
    from minlqg_env.training import folders

    monkeypatch.setattr("minlqg_env.evaluation.evaluate", lambda *a, **k: pytest.fail("an evaluation ran"))
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    # the tests run as root, for whom every folder is writable: the folder reports itself read-only
    monkeypatch.setattr(
        folders.os, "access", lambda p, mode: False if os.fspath(p) == str(locked) else real_access(p, mode)
    )
    for path in (locked / "report.json", locked / "new" / "report.json"):
        with pytest.raises(SystemExit) as exc:
            evaluate_cmd.main(["--json", str(path), "--no-progress"])
        assert exc.value.code == 2
        lines = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
        assert len(lines) == 1 and "is not writable" in lines[0]
    assert list(locked.iterdir()) == []


# ------------------------------------------------------------------------------------- actions
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("column", [0, 1])
def test_step_arrays_refuses_a_row_with_one_bad_coordinate(bad, column):
    params = planar()
    assert params.m == 2
    env = MinLQGEnv(params, n_agents=5, n_steps=4)
    env.reset_arrays(seed=0)
    actions = np.ones((5, 2))
    actions[3, column] = bad
    with pytest.raises(ValueError, match=r"1 agent\(s\) have NaN or inf: agent_3$"):
        env.step_arrays(actions)
    with pytest.raises(ValueError, match="agent_3"):  # the dict API too
        env.step({f"agent_{i}": actions[i] for i in range(5)})
    env.step_arrays(np.ones((5, 2)))  # nothing was advanced by the refused steps
    assert env.step_index == 1


def test_step_arrays_passes_huge_finite_actions_whose_sum_overflows():
    env = MinLQGEnv(planar(), n_agents=3, n_steps=4)
    env.reset_arrays(seed=0)
    huge = np.full((3, 2), 1e308)
    obs, rewards, _, _ = env.step_arrays(huge)  # clipped to the box
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
