"""minlqg_env.learning.distill: fictitious play's mixture distilled into one network (needs torch)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch")

from minlqg_env import suite  # noqa: E402
from minlqg_env.commands import learning as command  # noqa: E402
from minlqg_env.core import ObservationLayout  # noqa: E402
from minlqg_env.evaluation import evaluate, expert_cost  # noqa: E402
from minlqg_env.learning.distill import distill, population_samples  # noqa: E402
from minlqg_env.mean_field import mean_path_on_grid  # noqa: E402
from minlqg_env.params import MinLQGParams  # noqa: E402
from minlqg_env.policies import (  # noqa: E402
    BestResponsePolicy,
    DestinationPolicy,
    DistilledPolicy,
    MixturePolicy,
    load_policy,
)

TINY = {"n_agents": 40, "n_steps": 20, "episodes": 1, "epochs": 2, "net_arch": (8,), "threads": 1}
FIT = {"n_agents": 300, "n_steps": 50, "episodes": 1, "epochs": 10, "net_arch": (32, 32), "threads": 1}
FIT |= {"batch_size": 256, "learning_rate": 3e-2}


def _fixed_point_mixture(params: MinLQGParams) -> MixturePolicy:
    """A mixture at the fixed point: two components, both the exact best response to the equilibrium path."""
    path = mean_path_on_grid("equilibrium", params, 50)
    return MixturePolicy(params, [BestResponsePolicy(params, path), BestResponsePolicy(params, path)], [0.3, 0.7])


@pytest.fixture(scope="module")
def paper_fit():
    params = MinLQGParams.paper()
    mixture = _fixed_point_mixture(params)
    return params, mixture, distill(mixture, params, seed=4, **FIT)


def test_at_a_fixed_point_the_network_plays_the_mixture(paper_fit):
    """On held-out states of the population (other episodes), the controls and the exploitability agree."""
    params, mixture, net = paper_fit
    obs, u = population_samples(mixture, params, n_agents=200, n_steps=50, episodes=1, seed=99)
    rmse = np.sqrt(np.mean((net.predict(obs)[0] - u) ** 2))
    assert rmse < 0.05 * u.std(), (rmse, u.std())
    settings = {"n_agents": 400, "n_steps": 50, "episodes": 2, "seed": 7}
    j_star = expert_cost(params, **settings)
    gap = [evaluate(p, params, equilibrium_cost=j_star, **settings).exploitability_pct for p in (mixture, net)]
    assert abs(gap[1] - gap[0]) < 0.3, gap


def test_the_network_reads_the_type_of_a_two_type_game():
    """``hetero-2``: each type's controls are its own best response's (the one-hot type is an input)."""
    params = suite.load("hetero-2")
    mixture = _fixed_point_mixture(params)
    net = distill(mixture, params, seed=1, **FIT)
    obs, u = population_samples(mixture, params, n_agents=200, n_steps=50, episodes=1, seed=98)
    layout = ObservationLayout.from_params(params)
    type_index = layout.split(obs)[3]
    predicted = net.predict(obs)[0]
    errors = [np.sqrt(np.mean((predicted[type_index == s] - u[type_index == s]) ** 2)) for s in range(params.k)]
    assert max(errors) < 0.08 * u.std(), errors
    swapped = obs.copy()  # the same states as agents of the other type: their best response differs
    swapped[:, layout.type] = swapped[:, layout.type][:, ::-1]
    other = mixture.components[0].predict(swapped)[0]
    assert np.sqrt(np.mean((other - u) ** 2)) > 3 * max(errors)
    assert np.sqrt(np.mean((net.predict(swapped)[0] - other) ** 2)) < 0.1 * u.std()


def test_where_the_components_disagree_the_network_plays_their_weighted_mean():
    """At t = 0 every agent has the same law, so ``f = sum_c w_c u_c``: the least-squares fit of the
    population's pairs is the state-law-weighted mean action (here with weights 0.25 / 0.75)."""
    params = MinLQGParams.paper()
    components = [DestinationPolicy(params, 0), DestinationPolicy(params, 1)]
    mixture = MixturePolicy(params, components, [0.25, 0.75])
    net = distill(mixture, params, seed=2, **FIT)
    obs, _ = population_samples(mixture, params, n_agents=400, n_steps=50, episodes=1, seed=97)
    first = obs[obs[:, 1] == 0.0]
    mean_action = 0.25 * components[0].predict(first)[0] + 0.75 * components[1].predict(first)[0]
    spread = np.abs(components[0].predict(first)[0] - components[1].predict(first)[0]).mean()
    error = np.abs(net.predict(first)[0] - mean_action).mean()
    assert error < 0.1 * spread, (error, spread)  # weights 0.5 / 0.5 would be 0.25 * spread off


def test_the_same_seed_gives_the_same_network_and_another_seed_another():
    params = MinLQGParams.paper()
    mixture = _fixed_point_mixture(params)
    a, b, c = (distill(mixture, params, seed=s, **TINY) for s in (5, 5, 6))
    for (wa, ba), (wb, bb) in zip(a.layers, b.layers, strict=True):
        np.testing.assert_array_equal(wa, wb)
        np.testing.assert_array_equal(ba, bb)
    assert not np.array_equal(a.layers[0][0], c.layers[0][0])
    # the initial weights derive from the seed (with a learning rate of 1e-9 the network stays at them)
    frozen = {**TINY, "learning_rate": 1e-9}
    d, e = (distill(mixture, params, seed=s, **frozen) for s in (5, 6))
    assert np.abs(d.layers[0][0] - e.layers[0][0]).max() > 1e-3


def test_save_and_load_give_the_same_actions(tmp_path):
    params = suite.load("hetero-2")
    net = distill(_fixed_point_mixture(params), params, seed=3, observe_mean=True, **TINY)
    net.save(tmp_path / "net")
    loaded = load_policy(tmp_path / "net")
    assert isinstance(loaded, DistilledPolicy) and loaded.observe_mean and loaded.config == net.config
    obs, _ = population_samples(net, params, n_agents=50, n_steps=10, episodes=1, seed=1)
    np.testing.assert_array_equal(loaded.predict(obs)[0], net.predict(obs)[0])
    assert net.predict(obs[0])[0].shape == (params.m,)


class _Refuses:
    """A policy that must not be played: a bad argument is refused before any rollout."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        raise AssertionError("the rollout started")


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"net_arch": ()}, ValueError, "net_arch"),
        ({"net_arch": (16, 0)}, ValueError, "net_arch"),
        ({"net_arch": "64"}, ValueError, "net_arch"),
        ({"epochs": 0}, ValueError, "epochs"),
        ({"batch_size": -1}, ValueError, "batch_size"),
        ({"learning_rate": 0.0}, ValueError, "learning_rate"),
        ({"n_agents": 0}, ValueError, "n_agents"),
        ({"seed": -1}, ValueError, "seed"),
        ({"observe_mean": "yes"}, TypeError, "observe_mean"),
        ({"threads": 0}, ValueError, "threads"),
    ],
)
def test_bad_arguments_are_refused_before_any_work(kwargs, error, match):
    with pytest.raises(error, match=match):
        distill(_Refuses(), MinLQGParams.paper(), **kwargs)


def test_a_mixture_of_another_game_or_no_policy_is_refused():
    paper = MinLQGParams.paper()
    with pytest.raises(ValueError, match="another game"):
        distill(_fixed_point_mixture(paper), MinLQGParams.paper(Q=10.0))
    with pytest.raises(TypeError, match="predict"):
        distill(object(), paper)
    with pytest.raises(TypeError, match="MinLQGParams"):
        distill(_Refuses(), "paper")


# --------------------------------------------------------------------------- the command
CHEAP = ["--iterations", "1", "--n-agents", "60", "--n-steps", "10", "--episodes", "1", "--no-progress"]


def test_the_command_distils_saves_and_scores_the_network(tmp_path, capsys):
    out = tmp_path / "fp"
    argv = [*CHEAP, "--distill", "--distill-epochs", "1", "--distill-net-arch", "8,4", "--seed", "2"]
    assert command.main([*argv, "--out", str(out)]) == 0
    assert "distilled into one network" in capsys.readouterr().out
    net = load_policy(out / "distilled")
    assert isinstance(net, DistilledPolicy) and [w.shape[0] for w, _ in net.layers] == [8, 4, 1]
    report = json.loads((out / "report.json").read_text())
    assert report["distilled"]["config"]["epochs"] == 1 and report["distilled"]["config"]["seed"] == 2
    assert report["distilled"]["evaluation"]["seed"] == report["final_evaluation"]["seed"]
    assert report["distilled"]["evaluation"]["n_agents"] == 60
    # J* of the last iteration's episodes, which the network is scored on (round 8's #247: iteration 0's)
    stars = [row["equilibrium_cost"] for row in report["history"]]
    assert len(set(stars)) == len(stars) == 2 and report["distilled"]["evaluation"]["equilibrium_cost"] == stars[-1]
    distilled = report["distilled"]["evaluation"]
    assert distilled["exploitability_pct"] == pytest.approx(100 * distilled["exploitability"] / stars[-1], rel=1e-9)


@pytest.mark.parametrize(
    "bad",
    [
        ["--distill-epochs", "3"],
        ["--distill-net-arch", "8"],
        ["--distill", "--distill-epochs", "0"],
        ["--distill", "--distill-net-arch", "8,0"],
    ],
)
def test_bad_distillation_options_give_one_error_line_and_exit_code_2(bad, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        command.main([*bad, *CHEAP, "--out", str(tmp_path / "x")])  # cheap, if the check were missing
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.strip().splitlines()[-1].count("error:") == 1
    assert not (tmp_path / "x").exists()


def test_minlqg_evaluate_scores_a_saved_policy_folder_as_evaluate_does(tmp_path, capsys):
    """``minlqg-evaluate --model OUT/distilled`` loads the policy.json folder and scores it on its own
    game: the same numbers as ``evaluate(load_policy(...))`` on the same settings."""
    from minlqg_env.commands import evaluate as evaluate_command

    out = tmp_path / "fp"
    argv = [*CHEAP, "--distill", "--distill-epochs", "1", "--distill-net-arch", "8", "--out", str(out)]
    assert command.main(argv) == 0
    capsys.readouterr()
    settings = {"n_agents": 50, "n_steps": 10, "episodes": 2, "seed": 5}
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in settings.items()]
    js = tmp_path / "report.json"
    assert evaluate_command.main(["--model", str(out / "distilled"), *flags, "--json", str(js), "--no-progress"]) == 0
    assert "scoring on the game it was trained on" in capsys.readouterr().out
    got = json.loads(js.read_text())  # one policy: its report alone
    net = load_policy(out / "distilled")
    want = evaluate(net, net.params, name="model", **settings)
    assert got["cost_mean"] == want.cost_mean and got["exploitability"] == want.exploitability
    with pytest.raises(SystemExit) as exc:  # another game's shape: refused before any work
        evaluate_command.main(["--model", str(out / "distilled"), "--preset", "planar-3", "--no-progress"])
    assert exc.value.code == 2 and "(n, k)" in capsys.readouterr().err


def test_the_recorded_rmse_is_the_root_mean_square_control_error_on_the_training_samples():
    """``config["rmse"]`` is ``sqrt(mean((f(o) - u)^2))`` in action units on the samples the network was fitted
    to (the same seed gives the same samples), not the mean square (round 8's #243)."""
    params = MinLQGParams.paper()
    mixture = _fixed_point_mixture(params)
    net = distill(mixture, params, seed=5, **TINY)
    keys = ("n_agents", "n_steps", "episodes")
    obs, u = population_samples(mixture, params, seed=5, **{k: TINY[k] for k in keys})
    error = net.predict(obs)[0] - u
    assert net.config["samples"] == u.shape[0]
    assert net.config["rmse"] == pytest.approx(float(np.sqrt(np.mean(error**2))), rel=1e-6)
    assert abs(net.config["rmse"] - float(np.mean(error**2))) > 1e-3  # the two differ here
