"""The reference policies of minlqg_env.policies: the predict protocol, the policies they claim to be, per-agent
memory, seeding; the one zero policy; the deprecated aliases (baselines, minlqg_env.policy,
minlqg_env.learning.policies)."""

import importlib
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import minlqg_env.policies as B
from minlqg_env import MinLQGParams, preset
from minlqg_env.env import MinLQGEnv
from minlqg_env.mfg import best_response, find_equilibria
from minlqg_env.policies import observation_batch

PAPER = MinLQGParams.paper()
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def eq(equilibrium_of):
    return equilibrium_of("paper")


def _obs(params, t, x):
    env = MinLQGEnv(params=params, n_agents=x.shape[0])
    obs = env.reset_arrays(seed=0).copy()
    lay = env.observation_layout
    obs[:, lay.state] = x
    obs[:, lay.time] = t / params.horizon
    return obs


def _all(params, eq):
    return {
        "mfg-expert": B.MFGExpert(params, eq),
        "lqr-commit": B.LQRCommit(params, equilibrium=eq),
        "greedy-lqr": B.GreedyLQR(params, equilibrium=eq),
        "zero": B.ZeroControl(params),
        "random": B.RandomPolicy(params, seed=1),
    }


@pytest.mark.parametrize("name", list(B.BASELINES))
def test_protocol_shapes_single_and_batched(name, eq):
    pol = _all(PAPER, eq)[name]
    assert isinstance(pol, B.Policy)
    obs = _obs(PAPER, 0.5, np.linspace(-3, 3, 7)[:, None])
    u, state = pol.predict(obs, state=None, episode_start=np.ones(7, bool), deterministic=True)
    assert u.shape == (7, 1) and np.all(np.isfinite(u))
    u1, _ = pol.predict(obs[0])
    assert u1.shape == (1,)
    with pytest.raises(ValueError, match=rf"{pol.name}: observations must have shape \(N, 3\)"):
        pol.predict(np.zeros((4, 5)))


def test_expert_plays_the_equilibrium_control_per_type(equilibrium_of):
    params = preset("hetero-2")
    eq = equilibrium_of("hetero-2")
    pol = B.MFGExpert(params, eq)
    env = MinLQGEnv(params=params, n_agents=10)
    obs = env.reset_arrays(seed=3)
    for _ in range(30):
        obs, *_ = env.step_arrays(pol.predict(obs)[0])
    u, _ = pol.predict(obs)
    for s in range(2):
        sel = env.type_index == s
        assert np.allclose(u[sel], eq.control(env.time, env.x[sel], type_index=s), rtol=1e-5, atol=1e-5)


def test_expert_equilibrium_by_index():
    params = MinLQGParams.paper(Q=25.0)
    eqs = find_equilibria(params)
    pol = B.MFGExpert(params, equilibrium=2)
    assert np.allclose(pol.equilibrium.cdm, eqs[2].cdm)
    with pytest.raises(ValueError, match="out of range: this game has 3 equilibria"):
        B.MFGExpert(params, equilibrium=3)


def test_lqr_commit_keeps_its_choice_until_episode_start(eq):
    pol = B.LQRCommit(PAPER, equilibrium=eq)
    br = best_response(PAPER, eq.mean_path)
    x0 = np.array([[-3.0], [3.0]])
    u, state = pol.predict(_obs(PAPER, 0.0, x0))
    assert list(state) == list(np.argmin(br.cost_to_go_single(0.0, x0), axis=1)) == [0, 1]
    # both agents cross to the other side: the commitment holds ...
    x1 = np.array([[5.0], [-5.0]])
    u, state2 = pol.predict(_obs(PAPER, 1.0, x1), state=state, episode_start=np.zeros(2, bool))
    assert list(state2) == [0, 1]
    expected = np.take_along_axis(br.controls_single(1.0, x1), np.array([[[0]], [[1]]]), axis=1)[:, 0]
    assert np.allclose(u, expected)
    # ... until a new episode starts for agent 0
    _, state3 = pol.predict(_obs(PAPER, 0.0, x1), state=state2, episode_start=np.array([True, False]))
    assert list(state3) == [1, 1]


def test_greedy_rechooses_every_step(eq):
    pol = B.GreedyLQR(PAPER, equilibrium=eq)
    br = best_response(PAPER, eq.mean_path)
    x = np.array([[-0.5], [0.7], [4.0]])
    u, _ = pol.predict(_obs(PAPER, 1.2, x))
    j = np.argmin(br.cost_to_go_single(1.2, x), axis=1)
    assert np.allclose(u, np.take_along_axis(br.controls_single(1.2, x), j[:, None, None], axis=1)[:, 0])


def test_random_policy_is_seeded_and_bounded():
    obs = _obs(PAPER, 0.0, np.zeros((50, 1)))
    a = B.RandomPolicy(PAPER, seed=4, action_bound=7.0).predict(obs)[0]
    b = B.RandomPolicy(PAPER, seed=4, action_bound=7.0).predict(obs)[0]
    c = B.RandomPolicy(PAPER, seed=5, action_bound=7.0).predict(obs)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c) and np.all(np.abs(a) <= 7.0)
    assert np.array_equal(B.RandomPolicy(PAPER, seed=np.int64(4), action_bound=7.0).predict(obs)[0], a)
    for bad in (-1.0, 0.0, np.inf, "7"):
        with pytest.raises(ValueError, match="action_bound must be a positive finite real number"):
            B.RandomPolicy(PAPER, action_bound=bad)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        B.RandomPolicy(PAPER, seed=-1)


def test_make_baseline_names():
    assert isinstance(B.make_baseline("zero", PAPER), B.ZeroControl)
    with pytest.raises(ValueError, match="unknown policy 'ppo'; choose one of"):
        B.make_baseline("ppo", PAPER)


def test_the_one_observation_check():
    """``observation_batch`` is the input check of every ``predict`` (the baselines' and SB3Policy's)."""
    obs, single = observation_batch(np.zeros(3, np.float32), 3, "p")
    assert single and obs.shape == (1, 3)
    obs, single = observation_batch(np.zeros((4, 3)), 3, "p")
    assert not single and obs.shape == (4, 3)
    pol = B.ZeroControl(PAPER)
    with pytest.raises(ValueError, match=r"zero: observations must have shape \(N, 3\) for this game, got \(2, 2, 3\)"):
        pol.predict(np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="zero: observations must be real numbers, got an array of dtype <U1"):
        pol.predict(np.full((2, 3), "a"))
    with pytest.raises(ValueError, match="non-ragged"):
        pol.predict([[0.0, 1.0, 2.0], [0.0]])


# ------------------------------------------------------------------ one zero policy, saved folders
def test_one_zero_policy_saved_as_before(tmp_path):
    assert B.ZeroPolicy is B.ZeroControl and B.BASELINES["zero"] is B.ZeroControl
    params = preset("hetero-2")
    folder = B.MixturePolicy(params, [B.ZeroControl(params), B.DestinationPolicy(params, 1)], [1, 3]).save(tmp_path)
    assert json.loads((folder / "component_0" / B.POLICY_FILE).read_text())["kind"] == "zero"
    loaded = B.load_policy(folder)
    assert [type(c) for c in loaded.components] == [B.ZeroControl, B.DestinationPolicy]
    obs = _obs(params, 0.4, np.linspace(-2, 2, 8)[:, None])
    assert np.array_equal(loaded.predict(obs)[0], B.MixturePolicy(params, loaded.components, [1, 3]).predict(obs)[0])


def test_every_reference_policy_has_the_one_base():
    params = preset("hetero-2")
    for cls in (B.MFGExpert, B.LQRCommit, B.GreedyLQR, B.ZeroControl, B.RandomPolicy):
        assert issubclass(cls, B.ObservationPolicy)
    for pol in (B.DestinationPolicy(params, 0), B.BestResponsePolicy(params, np.zeros((11, 1)))):
        assert isinstance(pol, B.ObservationPolicy) and isinstance(pol, B.Policy)
        with pytest.raises(ValueError, match=rf"{pol.name}: observations must have shape \(N, 5\)"):
            pol.predict(np.zeros((2, 3)))


def test_an_old_pickled_baseline_still_loads(tmp_path, monkeypatch):
    # the old code pickled the baselines of a mixture under their old module, baselines.simple
    old = pickle.dumps(B.RandomPolicy(PAPER, seed=3), protocol=0)
    assert b"minlqg_env.policies.simple" in old
    (tmp_path / "component.pkl").write_bytes(old.replace(b"minlqg_env.policies.simple", b"baselines.simple"))
    (tmp_path / B.POLICY_FILE).write_text(
        json.dumps({"format": B.POLICY_FORMAT, "kind": "pickle", "file": "component.pkl"})
    )
    monkeypatch.delitem(sys.modules, "baselines.simple", raising=False)
    with pytest.warns(DeprecationWarning, match="baselines.simple is deprecated since 0.2.0"):
        policy = B.load_policy(tmp_path)
    assert type(policy) is B.RandomPolicy and policy.seed == 3


# ------------------------------------------------------------------------ the deprecated aliases
def _fresh_import(name: str, monkeypatch: pytest.MonkeyPatch):
    """Import the module ``name`` anew, so its module-level warning fires again (sys.modules restored after)."""
    monkeypatch.delitem(sys.modules, name, raising=False)
    return importlib.import_module(name)


def _python(*args: str) -> subprocess.CompletedProcess:
    """``python *args`` from the repository's root, with this tree first on the path."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=ROOT)


def test_the_baselines_package_is_a_deprecated_alias():
    import baselines  # warns on the use of each name, not at import: the framework loaders stay importable

    for name in ("BASELINES", "GreedyLQR", "LQRCommit", "MFGExpert", "ObservationPolicy", "Policy", "RandomPolicy"):
        with pytest.warns(DeprecationWarning, match=f"import {name} from minlqg_env.policies instead"):
            assert getattr(baselines, name) is getattr(B, name)
    for name in ("ZeroControl", "all_baselines", "make_baseline"):
        with pytest.warns(DeprecationWarning, match="baselines is deprecated since 0.2.0 and will be removed in 0.3.0"):
            assert getattr(baselines, name) is getattr(B, name)
    with pytest.raises(AttributeError, match="module 'baselines' has no attribute 'Nope'"):
        baselines.Nope  # noqa: B018
    done = _python("-W", "error::DeprecationWarning", "-c", "from baselines import GreedyLQR")
    assert done.returncode != 0 and "import GreedyLQR from minlqg_env.policies instead" in done.stderr


@pytest.mark.parametrize(
    ("module", "target"),
    [("baselines.lqr", "minlqg_env.policies.lqr"), ("baselines.mfg_expert", "minlqg_env.policies.expert")]
    + [("baselines.simple", "minlqg_env.policies.simple"), ("minlqg_env.policy", "minlqg_env.policies.base")]
    + [("minlqg_env.learning.policies", "minlqg_env.policies")],
)
def test_the_old_modules_are_deprecated_aliases(module, target, monkeypatch):
    with pytest.warns(DeprecationWarning, match=f"{module} is deprecated since 0.2.0 and will be removed in 0.3.0"):
        old = _fresh_import(module, monkeypatch)
    new = importlib.import_module(target)
    assert old.__all__ and all(getattr(old, name) is getattr(new, name) for name in old.__all__)
    if module == "minlqg_env.learning.policies":
        assert old.ZeroPolicy is B.ZeroControl and old.POLICY_FILE == "policy.json"


def test_reexport_warns_at_the_importing_line_and_fills_the_namespace():
    from minlqg_env.deprecation import reexport

    namespace = {"__name__": "old.module"}
    message = (
        r"^old\.module is deprecated since 0\.2\.0 and will be removed in 0\.3\.0; import minlqg_env\.policies instead$"
    )
    with pytest.warns(DeprecationWarning, match=message):
        reexport(namespace, "minlqg_env.policies", ["ZeroControl", "GreedyLQR"])
    assert namespace["__all__"] == ["ZeroControl", "GreedyLQR"] and namespace["GreedyLQR"] is B.GreedyLQR
    with pytest.warns(DeprecationWarning):
        reexport(namespace, "minlqg_env.policies", {"minlqg_env.policies.base": ["observation_batch"]})
    assert namespace["__all__"] == ["observation_batch"] and namespace["observation_batch"] is observation_batch
    done = _python("-W", "always::DeprecationWarning", "-c", "import minlqg_env.policy")
    assert done.returncode == 0 and "<string>:1: DeprecationWarning: minlqg_env.policy is deprecated" in done.stderr


def test_python_m_baselines_evaluate_warns_and_still_runs(monkeypatch):
    with pytest.warns(DeprecationWarning, match="python -m baselines.evaluate is deprecated since 0.2.0"):
        old = _fresh_import("baselines.evaluate", monkeypatch)
    from minlqg_env.commands.evaluate import main

    assert old.main is main
    done = _python("-m", "baselines.evaluate", "--help")
    assert done.returncode == 0 and "--policy" in done.stdout
    assert "DeprecationWarning: python -m baselines.evaluate is deprecated" in done.stderr


def test_learning_re_exports_the_policies_without_a_warning():
    done = _python("-W", "error::DeprecationWarning", "-c", "from minlqg_env.learning import MixturePolicy, ZeroPolicy")
    assert done.returncode == 0, done.stderr
    import minlqg_env.learning as learning

    assert learning.MixturePolicy is B.MixturePolicy and learning.ZeroPolicy is B.ZeroControl
    assert learning.load_policy is B.load_policy and learning.stratified_assignment is B.stratified_assignment
