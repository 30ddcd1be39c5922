"""``minlqg_env.integrations``: one home per framework, its import guard, the policy loaders' base and the old paths.

* Without its framework, importing an integration raises :class:`MissingDependency` (an
  ``ImportError``) that names the extra to install -- checked for real, in a subprocess whose
  import system refuses the framework.
* The three framework policy loaders share :class:`FrameworkPolicy`'s ``predict``.
* The old module paths still work for one release, with a ``DeprecationWarning``.
* The frameworks are imported only inside ``minlqg_env/integrations/`` (tests/test_architecture.py).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from minlqg_env.integrations import EXTRAS, MissingDependency, require
from minlqg_env.integrations.policy_base import FrameworkPolicy

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "minlqg_env"
FRAMEWORKS = ("stable_baselines3", "torch", "torchrl", "tensordict", "benchmarl", "ray")

pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning:torchrl.*"),
    # torchrl's own, raised while BenchMARL imports its collectors (attributed to abc, not to torchrl)
    pytest.mark.filterwarnings("ignore:Creating .* which inherits from WeightUpdaterBase:DeprecationWarning"),
]


# ------------------------------------------------------------------------- the guard
# Every case in one subprocess that forks a child per case (a Python start-up and a torch import per case
# were most of this file's time): the child's import system refuses the hidden modules, then it imports the
# target. The cases that do not hide torch fork after the parent has imported torch, as an installation
# without the framework but with torch would have it; the ones that hide torch fork before.
_HIDE = """
import json, os, sys, warnings

warnings.simplefilter("ignore", DeprecationWarning)
from minlqg_env.integrations import MissingDependency

class Refuse:
    def __init__(self, hidden):
        self.hidden = hidden

    def find_spec(self, name, path=None, target=None):
        if any(name == h or name.startswith(h + ".") for h in self.hidden):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

def child(target, hidden):
    sys.meta_path.insert(0, Refuse(hidden))
    try:
        __import__(target)
    except MissingDependency as exc:
        assert isinstance(exc, ImportError)
        return 0, f"{exc.name}|{exc.extra}\\n{exc}"
    except BaseException as exc:
        return 1, f"{type(exc).__name__}: {exc}"
    return 1, "imported without the framework"

def fork(case):
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        code, text = child(*case)
        os.write(write, json.dumps([code, text]).encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as fh:
        answer = fh.read()
    os.waitpid(pid, 0)
    return json.loads(answer) if answer else [1, "the child died"]

cases = [tuple(c) for c in json.loads(sys.argv[1])]
answers = {}
for case in [c for c in cases if "torch" in c[1]]:  # before torch is imported
    answers[json.dumps(case)] = fork(case)
try:
    import torch  # noqa: F401
except ImportError:
    pass
for case in [c for c in cases if "torch" not in c[1]]:
    answers[json.dumps(case)] = fork(case)
print(json.dumps(answers))
"""

_GUARD_CASES = [
    ("minlqg_env.integrations.sb3", ("stable_baselines3",), "stable_baselines3", "train"),
    ("minlqg_env.integrations.sb3", ("torch",), "torch", "train"),
    ("minlqg_env.integrations.torchrl", ("torchrl",), "torchrl", "torchrl"),
    ("minlqg_env.integrations.torchrl", ("tensordict",), "tensordict", "torchrl"),
    ("minlqg_env.integrations.benchmarl", ("benchmarl",), "benchmarl", "torchrl"),
    ("minlqg_env.integrations.rllib", ("ray",), "ray", "rllib"),
    ("minlqg_env.integrations.rllib", ("ray.rllib",), "ray.rllib", "rllib"),
    # a submodule, an old path and a user of the integration get the same error
    ("minlqg_env.integrations.torchrl.policy", ("torchrl",), "torchrl", "torchrl"),
    ("minlqg_env.torchrl", ("torchrl",), "torchrl", "torchrl"),
    ("minlqg_env.learning.rl", ("stable_baselines3",), "stable_baselines3", "train"),
]
_OLD_PATH_CASE = ("minlqg_env.benchmarl", ("benchmarl",))


@pytest.fixture(scope="module")
def imports_without():
    """``(target, hidden) -> [name|extra, message]``: importing ``target`` where ``hidden`` are not installed."""
    cases = [[target, list(hidden)] for target, hidden, *_ in _GUARD_CASES]
    cases.append([_OLD_PATH_CASE[0], list(_OLD_PATH_CASE[1])])
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(_HIDE), json.dumps(cases)], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 0, out.stderr
    answers = json.loads(out.stdout.strip().splitlines()[-1])

    def answer(target: str, hidden: tuple[str, ...]) -> list[str]:
        code, text = answers[json.dumps([target, list(hidden)])]
        assert code == 0, text
        return text.splitlines()

    return answer


@pytest.mark.parametrize(("target", "hidden", "missing", "extra"), _GUARD_CASES)
def test_without_its_framework_an_integration_names_the_extra(target, hidden, missing, extra, imports_without):
    # the guard is tested by hiding an installed framework (the RLlib lock has no torchrl, this one no ray.rllib)
    needed = {"train": ("torch", "stable_baselines3"), "torchrl": ("tensordict", "torchrl", "benchmarl")}
    needed["rllib"] = ("ray",)
    absent = [m for m in needed[extra] if importlib.util.find_spec(m) is None]
    if absent:
        pytest.skip(f"{absent} not installed here")
    (names, message) = imports_without(target, hidden)
    assert names == f"{missing}|{extra}"
    assert f'pip install "minlqg_env[{extra}]"' in message
    assert missing in message


def test_missing_dependency_is_an_import_error_with_its_name():
    with pytest.raises(ImportError) as info:
        require("torchrl", "minlqg_env_no_such_module")
    exc = info.value
    assert isinstance(exc, MissingDependency) and exc.name == "minlqg_env_no_such_module" and exc.extra == "torchrl"
    assert str(exc) == (
        "minlqg_env.integrations.torchrl needs minlqg_env_no_such_module ('minlqg_env_no_such_module' is not "
        'installed): pip install "minlqg_env[torchrl]"'
    )
    assert set(EXTRAS) == {"sb3", "torchrl", "benchmarl", "rllib"}


def test_the_integrations_package_and_the_policy_base_import_no_framework():
    code = (
        "import sys, minlqg_env.integrations, minlqg_env.integrations.policy_base; "
        f"print(sorted(m for m in {FRAMEWORKS!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------- the policy loaders' base
class _Model(FrameworkPolicy):
    """A fake loader: the model's action is the observation's first column, times 3."""

    def __init__(self, action_bound):
        self.name, self.action_bound, self.obs_dim = "fake", action_bound, 4

    def model_actions(self, obs, state, episode_start, deterministic):
        return 3.0 * obs[:, :1], (state, episode_start, deterministic)


def test_the_base_predict_maps_normalised_actions_to_controls():
    obs = np.array([[0.1, 0, 0, 0], [-0.5, 0, 0, 0], [0.2, 0, 0, 0]])
    u, state = _Model(10.0).predict(obs, state="s", episode_start=None, deterministic=False)
    np.testing.assert_array_equal(u, np.clip(3.0 * obs[:, :1], -1.0, 1.0) * 10.0)
    assert state == ("s", None, False)
    single, _ = _Model(10.0).predict(obs[0])
    assert single.shape == (1,) and single[0] == pytest.approx(3.0)
    raw, _ = _Model(None).predict(obs)  # no bound: the model's actions are controls already
    np.testing.assert_array_equal(raw, 3.0 * obs[:, :1])
    assert repr(_Model(1.0)) == "_Model('fake')"
    with pytest.raises(ValueError, match="fake"):
        _Model(1.0).predict(np.zeros((2, 5)))


@pytest.mark.parametrize(
    ("module", "cls"),
    [
        ("minlqg_env.integrations.sb3", "SB3Policy"),
        ("minlqg_env.integrations.torchrl", "TorchRLPolicy"),
        ("minlqg_env.integrations.rllib", "RLlibPolicy"),
    ],
)
def test_the_policy_loaders_share_one_predict(module, cls):
    loader = getattr(_import_or_skip(module), cls)
    assert issubclass(loader, FrameworkPolicy)
    assert "predict" not in vars(loader) and "__repr__" not in vars(loader)


def _import_or_skip(module: str):
    try:
        return importlib.import_module(module)
    except MissingDependency as exc:
        pytest.skip(str(exc))


# --------------------------------------------------------------------- the old paths
SHIMS = [
    ("minlqg_env.sb3", "minlqg_env.integrations.sb3", ["MinLQGVecEnv", "SeedableVecEnv", "vec_env"]),
    ("minlqg_env.callbacks", "minlqg_env.integrations.sb3", ["CURVE_KEYS", "ExploitabilityCallback"]),
    ("minlqg_env.learning.vec_env", "minlqg_env.integrations.sb3", ["BestResponseVecEnv"]),
    (
        "baselines.sb3_policy",
        "minlqg_env.integrations.sb3",
        ["SB3Policy", "ALGORITHMS", "MODEL_FILE", "CONFIG_FILE", "VECNORMALIZE_FILE"],
    ),
    ("minlqg_env.torchrl", "minlqg_env.integrations.torchrl", ["COST_KEYS", "GROUP", "INFO_KEYS", "MinLQGTorchEnv"]),
    ("baselines.torchrl_policy", "minlqg_env.integrations.torchrl", ["TorchRLPolicy"]),
    (
        "minlqg_env.benchmarl",
        "minlqg_env.integrations.benchmarl",
        ["ENV_NAME", "MinLQGClass", "MinLQGTask", "TaskConfig", "default_reward_scale", "task"],
    ),
    ("minlqg_env.rllib", "minlqg_env.integrations.rllib", ["MinLQGMultiAgentEnv", "env_config", "ppo_config"]),
    ("baselines.rllib_policy", "minlqg_env.integrations.rllib", ["RLlibPolicy", "MODULE_DIR"]),
]


@pytest.mark.parametrize(("old", "new", "names"), SHIMS, ids=[s[0] for s in SHIMS])
def test_an_old_path_warns_and_gives_the_same_objects(old, new, names):
    target = _import_or_skip(new)
    sys.modules.pop(old, None)  # so that importing it runs the module, and warns, again
    with pytest.warns(DeprecationWarning, match=rf"{old} is deprecated since 0\.2\.0 .* import {new} instead"):
        module = importlib.import_module(old)
    assert set(names) <= set(module.__all__)
    for name in names:
        assert getattr(module, name) is getattr(target, name), name


def test_the_old_sb3_module_still_gives_the_scaling():
    _import_or_skip("minlqg_env.integrations.sb3")
    from minlqg_env.wrappers import ObservationScaling

    sys.modules.pop("minlqg_env.sb3", None)
    with pytest.warns(DeprecationWarning):
        old = importlib.import_module("minlqg_env.sb3")
    assert old.ObservationScaling is ObservationScaling


@pytest.mark.parametrize(
    ("name", "old", "new"),
    [
        ("SB3Policy", "baselines.sb3_policy", "minlqg_env.integrations.sb3"),
        ("TorchRLPolicy", "baselines.torchrl_policy", "minlqg_env.integrations.torchrl"),
        ("RLlibPolicy", "baselines.rllib_policy", "minlqg_env.integrations.rllib"),
    ],
)
def test_the_lazy_baselines_exports_still_work(name, old, new):
    import baselines

    target = _import_or_skip(new)
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=old):
        assert getattr(baselines, name) is getattr(target, name)


def test_importing_an_old_path_without_its_framework_still_names_the_extra(imports_without):
    if importlib.util.find_spec("minlqg_env.benchmarl") is None:  # pragma: no cover - after 0.3.0
        pytest.skip("the old path is gone")
    if importlib.util.find_spec("torchrl") is None:
        pytest.skip("torchrl is not installed here")
    (names, message) = imports_without(*_OLD_PATH_CASE)
    assert names == "benchmarl|torchrl" and 'pip install "minlqg_env[torchrl]"' in message
