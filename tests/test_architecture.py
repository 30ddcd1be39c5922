"""Dependencies point one way: params -> dynamics/mfg -> env/evaluation -> baselines -> train.py."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


@pytest.mark.parametrize("path", sorted((ROOT / "minlqg_env" / "mfg").glob("*.py")), ids=lambda p: p.name)
def test_the_solver_never_imports_the_environment(path):
    bad = {m for m in _imports(path) if m.startswith(("minlqg_env.env", "minlqg_env.evaluation", "minlqg_env.sb3",
                                                       "baselines", "torch", "stable_baselines3"))}
    assert not bad, f"{path.name} imports {bad}"


@pytest.mark.parametrize("name", ["env.py", "dynamics.py", "params.py"])
def test_the_environment_never_imports_the_solver(name):
    # matplotlib may be imported lazily inside render(); the import-time check is the subprocess test below
    bad = {m for m in _imports(ROOT / "minlqg_env" / name) if m.startswith(("minlqg_env.mfg", "minlqg_env.evaluation",
                                                                            "torch"))}
    assert not bad, f"{name} imports {bad}"


def test_importing_the_core_imports_no_torch_nor_matplotlib():
    code = ("import sys, minlqg_env, minlqg_env.mfg, minlqg_env.evaluation, baselines; "
            "print(any(m in sys.modules for m in ('torch', 'matplotlib', 'stable_baselines3')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
