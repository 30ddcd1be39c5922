"""SAC's and TD3's settings on the game's own scale (``training.defaults.game_scaled``) and their SB3 models.

The oracle: the crossing control by brute force (``test_exploration._brute_force``), the Gaussian entropy by
scipy, the SB3 models read back after they are built (the actor's log std at random states, the entropy
coefficient and target, TD3's noises).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from minlqg_env import suite
from minlqg_env.training import TrainConfig
from minlqg_env.training.defaults import (
    DEFAULTS,
    OFF_POLICY_SCALES,
    entropy_target,
    game_scaled,
    hyperparameters,
    noise_std,
)
from tests.test_exploration import GAMES, _brute_force

SCALED = {
    "sac": ("log_std_init", "target_entropy", "ent_coef_init"),
    "td3": ("action_noise", "target_policy_noise", "target_noise_clip"),
}


def _gaussian_entropy(params, bound: float, scale: float) -> float:
    sigma = math.exp(_brute_force(params, bound, scale))  # scale crossing controls, normalised
    return params.m * float(stats.norm(scale=sigma).entropy())


@pytest.mark.parametrize("name", sorted(GAMES))
@pytest.mark.parametrize("bound", [100.0, 7.5])
def test_the_noises_and_the_entropy_target_are_their_independent_computations(name, bound):
    params = GAMES[name]
    for scale in (0.3, 1.0, 2.5):
        assert noise_std(params, bound, scale) == pytest.approx(math.exp(_brute_force(params, bound, scale)), rel=1e-12)
        assert entropy_target(params, bound, scale) == pytest.approx(_gaussian_entropy(params, bound, scale), rel=1e-12)


def test_sb3s_default_entropy_target_is_a_fixed_control_std_whatever_the_game():
    # -m is the entropy of sigma = exp(-1 - log(2 pi e) / 2) = 0.0893 per coordinate: 8.9 at the bound 100,
    # 0.36 crossing controls on the paper's game (crossing 25) and 5.1 on planar-3 (crossing 1.73)
    sigma = math.exp(-1.0 - 0.5 * math.log(2 * math.pi * math.e))
    for name, crossings in (("paper", 0.356), ("planar-3", 5.139)):
        params = suite.load(name)
        crossing = math.exp(_brute_force(params, 100.0, 1.0))
        assert sigma / crossing == pytest.approx(crossings, rel=2e-3)
        assert entropy_target(params, 100.0, sigma / crossing) == pytest.approx(-params.m, abs=1e-12)


@pytest.mark.parametrize("algo", ["sac", "td3"])
@pytest.mark.parametrize("name", ["paper", "planar-3", "two_types_planar"])
def test_a_run_resolves_the_game_scaled_defaults_and_keeps_explicit_ones(algo, name):
    params = GAMES[name]
    for bound, n_steps in ((100.0, 100), (20.0, 40)):
        hp = TrainConfig(algorithm=algo, game=params, action_bound=bound, n_steps=n_steps).resolved_hyperparameters()
        for key in SCALED[algo]:
            if DEFAULTS[algo][key] is not None:
                continue
            if key == "ent_coef_init":
                expected = 1.0 / n_steps
            elif key == "target_entropy":
                expected = _gaussian_entropy(params, bound, OFF_POLICY_SCALES[algo][key])
            elif key == "log_std_init":
                expected = _brute_force(params, bound, OFF_POLICY_SCALES[algo][key])
            else:
                expected = math.exp(_brute_force(params, bound, OFF_POLICY_SCALES[algo][key]))
            assert hp[key] == pytest.approx(expected, rel=1e-12), key
    given = {key: 0.125 for key in SCALED[algo]}
    hp = TrainConfig(algorithm=algo, game=params, hyperparameters=given).resolved_hyperparameters()
    assert {key: hp[key] for key in given} == given


def test_game_scaled_leaves_other_algorithms_keys_and_set_values_alone():
    params = GAMES["paper"]
    hp = hyperparameters("sac")
    hp.update(target_entropy=-2.0, log_std_init=-1.0, ent_coef_init=0.5)
    assert game_scaled("sac", hp, params, 100.0, 100) == hp
    assert game_scaled("unknown", {"action_noise": None}, params, 100.0, 100) == {"action_noise": None}


@pytest.mark.parametrize("bad", [0, -3, 2.5, "100", None, True])
def test_game_scaled_refuses_a_bad_n_steps(bad):
    with pytest.raises((TypeError, ValueError), match="n_steps"):
        game_scaled("sac", hyperparameters("sac"), GAMES["paper"], 100.0, bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "1", True])
def test_the_rules_refuse_a_bad_bound_or_scale(bad):
    for rule in (noise_std, entropy_target):
        with pytest.raises((TypeError, ValueError), match="action_bound"):
            rule(GAMES["paper"], bad, 1.0)
        with pytest.raises((TypeError, ValueError), match="scale"):
            rule(GAMES["paper"], 100.0, bad)
    with pytest.raises(TypeError, match="MinLQGParams"):
        entropy_target({"m": 1}, 100.0, 1.0)


@pytest.mark.parametrize(
    ("algo", "key", "bad"),
    [
        ("sac", "ent_coef_init", 0.0),
        ("sac", "ent_coef_init", "auto"),
        ("sac", "target_entropy", float("nan")),
        ("sac", "target_entropy", "high"),
        ("td3", "action_noise", -0.1),
        ("td3", "target_policy_noise", float("inf")),
        ("td3", "target_noise_clip", "0.5"),
    ],
)
def test_a_config_refuses_a_bad_scaled_setting(algo, key, bad):
    with pytest.raises((TypeError, ValueError), match=key):
        TrainConfig(algorithm=algo, hyperparameters={key: bad})


def _model(algo: str, **hyperparameters):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.training.models import make_model, make_venv

    config = TrainConfig(algorithm=algo, game=GAMES["types-3"], n_agents=8, n_steps=10, hyperparameters=hyperparameters)
    hp = config.resolved_hyperparameters()
    return make_model(algo, make_venv(config, hp), hp, 1e-4, seed=0, device="cpu"), hp


@pytest.mark.parametrize("given", [{}, {"log_std_init": -3.25, "ent_coef_init": 0.02, "target_entropy": -4.5}])
def test_the_sac_model_starts_at_the_resolved_std_entropy_coefficient_and_target(given):
    import torch

    model, hp = _model("sac", **given)
    states = np.random.default_rng(1).normal(size=(64, model.observation_space.shape[0]))
    obs = torch.as_tensor(states, dtype=torch.float32)
    with torch.no_grad():
        _, log_std, _ = model.actor.get_action_dist_params(obs)
    np.testing.assert_allclose(log_std.numpy(), hp["log_std_init"], atol=1e-6)  # at every state
    assert math.exp(model.log_ent_coef.item()) == pytest.approx(hp["ent_coef_init"], rel=1e-6)
    assert model.target_entropy == pytest.approx(hp["target_entropy"], rel=1e-6)


def test_the_td3_model_uses_the_resolved_noises():
    model, hp = _model("td3")
    assert model.target_policy_noise == pytest.approx(hp["target_policy_noise"], rel=1e-12)
    assert model.target_noise_clip == pytest.approx(hp["target_noise_clip"], rel=1e-12)
    np.testing.assert_allclose(model.action_noise._sigma, hp["action_noise"], rtol=1e-12)
