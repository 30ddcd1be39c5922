"""PPO's initial exploration on the game's own scale (``training.defaults.exploration_log_std``).

The oracle recomputes the rule by brute force (a double loop over the points, the gains by an SVD of each
type's B) and checks the rule's invariances: moving the whole game, scaling its lengths, its gains or its
horizon, on asymmetric games (k = 2 unequal types, l = 3, n = 2 with a non-square B).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from minlqg_env import suite
from minlqg_env.params import AgentType, MinLQGParams
from minlqg_env.training import TrainConfig
from minlqg_env.training.defaults import DEFAULTS, EXPLORATION, exploration_log_std
from tests import games


def _brute_force(params: MinLQGParams, bound: float, scale: float = EXPLORATION) -> float:
    points = [np.asarray(p, float) for p in params.destinations] + [np.asarray(params.initial_mean, float)]
    d = max(math.dist(a, b) for a, b in itertools.product(points, points)) / 2
    if d == 0:
        d = math.sqrt(max(np.diag(params.initial_cov))) or 1.0
    gains = [np.linalg.svd(np.atleast_2d(t.B), compute_uv=False)[0] for t in params.types]
    gain = min([g for g in gains if g > 0] or [1.0])
    return math.log(scale * d / (params.horizon * gain * bound))


def _moved(params: MinLQGParams, shift: np.ndarray, factor: float = 1.0) -> MinLQGParams:
    """The game with every length multiplied by ``factor`` and then moved by ``shift``."""
    return dataclasses.replace(
        params,
        destinations=params.destinations * factor + shift,
        initial_mean=params.initial_mean * factor + shift,
        initial_cov=params.initial_cov * factor**2,
    )


def _two_types_planar() -> MinLQGParams:
    """n = 2, m = 1 (B is 2 x 1), two unequal types, three destinations, a correlated initial law."""
    a = AgentType(
        A=[[0.1, 0.3], [0.0, -0.2]],
        B=[[0.4], [0.7]],
        sigma=[[0.5, 0.1], [0.0, 0.6]],
        Q=np.eye(2),
        R=[[2.0]],
        M=30 * np.eye(2),
    )
    b = AgentType(
        A=np.zeros((2, 2)), B=[[1.5], [-0.2]], sigma=0.8 * np.eye(2), Q=0.5 * np.eye(2), R=[[1.0]], M=50 * np.eye(2)
    )
    return MinLQGParams(
        types=(a, b),
        fractions=(0.3, 0.7),
        destinations=[[-2.0, 1.0], [3.0, 0.5], [0.5, -4.0]],
        horizon=1.7,
        initial_mean=[0.4, -0.3],
        initial_cov=[[1.3, 0.4], [0.4, 0.7]],
    )


GAMES = {
    "paper": suite.load("paper"),
    "types-3": suite.load("types-3"),
    "planar-3": suite.load("planar-3"),
    "two_types": games.two_types(),
    "three_destinations": games.three_destinations(),
    "planar": games.planar(),
    "two_types_planar": _two_types_planar(),
}


@pytest.mark.parametrize("name", sorted(GAMES))
@pytest.mark.parametrize("bound", [100.0, 7.5])
def test_the_rule_is_its_brute_force_computation(name, bound):
    params = GAMES[name]
    assert exploration_log_std(params, bound) == pytest.approx(_brute_force(params, bound), rel=1e-12, abs=1e-12)


def test_the_paper_game_explores_three_quarters_of_the_bound():
    # d = 10 (the destinations +-10), T = 2, b = 0.2: 3 * 10 / (2 * 0.2) = 75 of the bound 100
    assert exploration_log_std(suite.load("paper"), 100.0) == pytest.approx(math.log(0.75), abs=1e-12)


@pytest.mark.parametrize("name", sorted(GAMES))
def test_the_rule_moves_with_the_game_and_not_with_its_place(name):
    params = GAMES[name]
    base = exploration_log_std(params, 100.0)
    shift = np.linspace(-3.0, 5.0, params.n)
    assert exploration_log_std(_moved(params, shift), 100.0) == pytest.approx(base, abs=1e-12)
    # lengths x 4: the std x 4; gains x 2: / 2; the horizon x 3: / 3; the bound x 5: the normalised std / 5
    assert exploration_log_std(_moved(params, 0.0, 4.0), 100.0) == pytest.approx(base + math.log(4.0), abs=1e-12)
    doubled = dataclasses.replace(params, types=tuple(dataclasses.replace(t, B=2.0 * t.B) for t in params.types))
    assert exploration_log_std(doubled, 100.0) == pytest.approx(base - math.log(2.0), abs=1e-12)
    longer = dataclasses.replace(params, horizon=3.0 * params.horizon)
    assert exploration_log_std(longer, 100.0) == pytest.approx(base - math.log(3.0), abs=1e-12)
    assert exploration_log_std(params, 500.0) == pytest.approx(base - math.log(5.0), abs=1e-12)
    assert exploration_log_std(params, 100.0, scale=6.0) == pytest.approx(base + math.log(2.0), abs=1e-12)


def test_the_weakest_type_sets_the_gain_and_a_type_without_control_is_skipped():
    params = GAMES["two_types_planar"]
    weak = np.linalg.norm(params.types[0].B, 2)  # 0.806, against 1.513 for the second type
    d = 0.5 * max(math.dist(a, b) for a in params.destinations for b in params.destinations)
    assert exploration_log_std(params, 100.0) == pytest.approx(math.log(3 * d / (1.7 * weak * 100)), abs=1e-12)
    idle = dataclasses.replace(params.types[0], B=np.zeros((2, 1)))
    without = dataclasses.replace(params, types=(idle, params.types[1]))
    strong = np.linalg.norm(params.types[1].B, 2)
    assert exploration_log_std(without, 100.0) == pytest.approx(math.log(3 * d / (1.7 * strong * 100)), abs=1e-12)


def test_an_initial_mean_outside_the_destinations_widens_the_points():
    # the points -10, 10 and 25: half their diameter is 17.5, not the destinations' 10
    params = dataclasses.replace(GAMES["paper"], initial_mean=[25.0])
    assert exploration_log_std(params, 100.0) == pytest.approx(math.log(3 * 17.5 / (2 * 0.2 * 100)), abs=1e-12)
    one = dataclasses.replace(GAMES["paper"], destinations=[[-4.0]])  # one destination: its distance to m0, halved
    assert exploration_log_std(one, 100.0) == pytest.approx(math.log(3 * 2.15 / (2 * 0.2 * 100)), abs=1e-12)


def test_one_destination_at_the_initial_mean_falls_back_to_the_initial_spread():
    params = dataclasses.replace(GAMES["paper"], destinations=[[0.3]], initial_cov=[[2.25]])
    assert exploration_log_std(params, 100.0) == pytest.approx(math.log(3 * 1.5 / (2 * 0.2 * 100)), abs=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "100", None, True])
def test_a_bound_or_scale_that_is_not_a_positive_finite_number_is_refused(bad):
    with pytest.raises((ValueError, TypeError), match="action_bound"):
        exploration_log_std(GAMES["paper"], bad)
    with pytest.raises((ValueError, TypeError), match="scale"):
        exploration_log_std(GAMES["paper"], 100.0, scale=bad)


def test_a_game_that_is_not_a_params_is_refused():
    with pytest.raises(TypeError, match="MinLQGParams"):
        exploration_log_std({"destinations": [[-10.0], [10.0]]}, 100.0)


def test_a_ppo_run_resolves_its_exploration_from_its_game_and_bound_and_keeps_an_explicit_one():
    assert DEFAULTS["ppo"]["log_std_init"] is None and DEFAULTS["sac"]["log_std_init"] is None
    for name in ("paper", "types-3", "two_types_planar"):
        game = GAMES[name]
        hp = TrainConfig(game=game, game_name="g").resolved_hyperparameters()
        assert hp["log_std_init"] == pytest.approx(_brute_force(game, 100.0), abs=1e-12)
        hp = TrainConfig(game=game, game_name="g", action_bound=20.0).resolved_hyperparameters()
        assert hp["log_std_init"] == pytest.approx(_brute_force(game, 20.0), abs=1e-12)
    given = TrainConfig(game=GAMES["types-3"], game_name="g", hyperparameters={"log_std_init": -1.5})
    assert given.resolved_hyperparameters()["log_std_init"] == -1.5
    sac = TrainConfig(algorithm="sac", game=GAMES["types-3"]).resolved_hyperparameters()["log_std_init"]
    assert sac == pytest.approx(_brute_force(GAMES["types-3"], 100.0, scale=1.0), abs=1e-12)  # SAC: 1 crossing control


def test_the_trained_model_starts_at_the_resolved_log_std():
    pytest.importorskip("stable_baselines3")
    from minlqg_env.training.models import make_model, make_venv

    config = TrainConfig(game=GAMES["types-3"], game_name="g", n_agents=8, n_steps=10)
    hp = config.resolved_hyperparameters()
    model = make_model("ppo", make_venv(config, hp), hp, 1e-4, seed=0, device="cpu")
    log_std = model.policy.log_std.detach().numpy()
    np.testing.assert_allclose(log_std, _brute_force(GAMES["types-3"], 100.0), atol=1e-6)
