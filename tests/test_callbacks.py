"""Learning curves: :class:`minlqg_env.integrations.sb3.ExploitabilityCallback` during a tiny PPO run -- its
history against a direct ``evaluate`` of the same policy and seed, its schedule, and the scalars
it writes to TensorBoard."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from minlqg_env import mfg  # noqa: E402
from minlqg_env.evaluation import evaluate  # noqa: E402
from minlqg_env.integrations.sb3 import CLOCK_KEYS, CURVE_KEYS, ExploitabilityCallback, SB3Policy  # noqa: E402
from minlqg_env.params import MinLQGParams  # noqa: E402
from minlqg_env.policies import MFGExpert  # noqa: E402

PARAMS = MinLQGParams.paper()
N_STEPS = 10
EVAL = {"n_agents": 30, "episodes": 1, "seed": 7}


def _train(tmp_path, total: int, eval_freq: int, tensorboard: bool = False):
    from stable_baselines3 import PPO

    from minlqg_env.integrations.sb3 import vec_env

    venv = vec_env(PARAMS, n_agents=8, n_steps=N_STEPS, seed=0)
    log = str(tmp_path / "tb") if tensorboard else None
    model = PPO("MlpPolicy", venv, n_steps=N_STEPS, batch_size=40, n_epochs=1, seed=0, tensorboard_log=log)
    callback = ExploitabilityCallback(PARAMS, eval_freq, n_steps=N_STEPS, **EVAL)
    model.learn(total_timesteps=total, callback=callback)
    return model, venv, callback


def test_history_matches_a_direct_evaluate(tmp_path):
    model, venv, callback = _train(tmp_path, total=400, eval_freq=160)
    history = callback.history
    assert [row["timesteps"] for row in history] == [160, 320, 400]  # every 160, and the final policy
    assert all(set(row) == {*CURVE_KEYS, *CLOCK_KEYS} for row in history)
    # the final policy, scored directly on the same seed, gives the last row exactly
    config = {"obs_scaling": venv.obs_scaling.to_dict(), "action_bound": venv.action_bound}
    policy = SB3Policy.from_model(model, config)
    eq = mfg.solve_equilibrium(PARAMS)
    report = evaluate(policy, PARAMS, n_steps=N_STEPS, equilibrium=eq, action_bound=venv.action_bound, **EVAL)
    expert = evaluate(MFGExpert(PARAMS, equilibrium=eq), PARAMS, n_steps=N_STEPS, equilibrium=eq, **EVAL)
    last = history[-1]
    assert last["exploitability"] == report.exploitability
    assert last["exploitability_ci95"] == report.exploitability_ci95
    assert last["cdm_error"] == report.cdm_error and last["mean_path_error"] == report.mean_path_error
    assert last["equilibrium_cost"] == expert.cost_mean and last["cost"] == report.cost_mean
    assert last["cost_gap"] == pytest.approx(report.cost_mean - expert.cost_mean, rel=1e-12)  # cost units
    assert last["cost_gap_pct"] == pytest.approx(100 * (report.cost_mean / expert.cost_mean - 1.0), rel=1e-12)
    assert last["exploitability_pct"] == pytest.approx(100 * report.exploitability / expert.cost_mean, rel=1e-12)
    assert callback.expert.cost_mean == expert.cost_mean
    # the policy learns between evaluations: the rows differ
    assert len({row["exploitability"] for row in history}) == 3
    assert all(row["seconds"] > 0 for row in history) and callback.eval_seconds == sum(r["seconds"] for r in history)


def test_timesteps_increase_and_follow_eval_freq(tmp_path):
    _, _, callback = _train(tmp_path, total=480, eval_freq=100)
    steps = [row["timesteps"] for row in callback.history]
    assert steps == sorted(set(steps))
    # rollouts are 80 agent-steps: the first update at or past each multiple of 100, and the final policy
    assert steps == [160, 240, 320, 400, 480]


def _parameters(model) -> bytes:
    return b"".join(p.detach().cpu().numpy().tobytes() for p in model.policy.parameters())


@pytest.mark.parametrize("eval_freq", [1, 8, 79])
def test_points_fall_on_updates_never_twice_for_the_same_parameters(tmp_path, eval_freq, monkeypatch):
    """An eval_freq below one rollout (80 agent-steps) scores once per update, not once per vector step."""
    seen = []
    record = ExploitabilityCallback.record

    def recording(self):
        seen.append(_parameters(self.model))
        return record(self)

    monkeypatch.setattr(ExploitabilityCallback, "record", recording)
    _, _, callback = _train(tmp_path, total=400, eval_freq=eval_freq)
    assert [row["timesteps"] for row in callback.history] == [80, 160, 240, 320, 400]  # one point per rollout
    assert len(set(seen)) == len(seen) == 5  # each point scores new parameters


def test_a_run_of_one_rollout_has_one_point(tmp_path):
    _, _, callback = _train(tmp_path, total=80, eval_freq=8)
    assert [row["timesteps"] for row in callback.history] == [80]


def test_tensorboard_scalars_are_written(tmp_path):
    event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    _, _, callback = _train(tmp_path, total=320, eval_freq=160, tensorboard=True)
    (events,) = (tmp_path / "tb").rglob("events.out.tfevents.*")
    acc = event_accumulator.EventAccumulator(str(events.parent))
    acc.Reload()
    for key in ("exploitability", "exploitability_pct", "cost_gap_pct", "cdm_error", "mean_path_error"):
        scalars = acc.Scalars(f"eval/{key}")
        assert [s.step for s in scalars] == [row["timesteps"] for row in callback.history]
        np.testing.assert_allclose([s.value for s in scalars], [row[key] for row in callback.history], rtol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"eval_freq": 0}, "eval_freq must be a positive integer"),
        ({"eval_freq": 10, "n_agents": 0}, "n_agents must be a positive integer"),
        ({"eval_freq": 10, "episodes": 1.5}, "episodes must be a positive integer"),
        ({"eval_freq": 10, "seed": -1}, "seed"),
    ],
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ExploitabilityCallback(PARAMS, **kwargs)
    with pytest.raises(TypeError, match="params must be a MinLQGParams"):
        ExploitabilityCallback({"Q": 1}, 10)
