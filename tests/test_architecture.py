"""Dependencies point one way: params -> dynamics/mfg -> env/evaluation -> baselines -> plots -> commands.

* the solver :mod:`minlqg_env.mfg` never imports the environment, the drawing or the commands;
* the environment never imports the solver;
* the core (params, dynamics, validation, io, env, evaluation, sb3) never imports the drawing or
  the commands at module import;
* the drawing never imports the commands;
* ``import minlqg_env`` (and the solver, the evaluation, the baselines, the plots and commands
  packages) imports neither torch nor matplotlib.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "minlqg_env"
CORE = (
    "params.py",
    "dynamics.py",
    "validation.py",
    "io.py",
    "env.py",
    "policy.py",
    "evaluation.py",
    "sb3.py",
    "__init__.py",
)


def _imports(path: Path, *, top_level_only: bool = False) -> set[str]:
    """Modules imported by ``path``: anywhere, or only at module import (not inside functions)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def _py(folder: str) -> list[Path]:
    return sorted((PACKAGE / folder).glob("*.py"))


@pytest.mark.parametrize("path", _py("mfg"), ids=lambda p: p.name)
def test_the_solver_never_imports_the_environment(path):
    bad = {
        m
        for m in _imports(path)
        if m.startswith(
            (
                "minlqg_env.env",
                "minlqg_env.evaluation",
                "minlqg_env.sb3",
                "minlqg_env.plots",
                "minlqg_env.commands",
                "baselines",
                "torch",
                "stable_baselines3",
                "matplotlib",
            )
        )
    }
    assert not bad, f"{path.name} imports {bad}"


@pytest.mark.parametrize("name", ["env.py", "dynamics.py", "params.py"])
def test_the_environment_never_imports_the_solver(name):
    # matplotlib may be imported lazily inside render(); the import-time check is the subprocess test below
    bad = {m for m in _imports(PACKAGE / name) if m.startswith(("minlqg_env.mfg", "minlqg_env.evaluation", "torch"))}
    assert not bad, f"{name} imports {bad}"


@pytest.mark.parametrize("name", [n for n in CORE if (PACKAGE / n).exists()])
def test_the_core_never_imports_the_commands_or_the_drawing(name):
    bad = {
        m
        for m in _imports(PACKAGE / name, top_level_only=True)
        if m.startswith(("minlqg_env.commands", "minlqg_env.plots", "minlqg_env.cli", "matplotlib"))
    }
    assert not bad, f"{name} imports {bad} at module import"


@pytest.mark.parametrize("path", _py("plots"), ids=lambda p: p.name)
def test_the_drawing_never_imports_the_commands(path):
    bad = {m for m in _imports(path) if m.startswith(("minlqg_env.commands", "torch", "stable_baselines3"))}
    assert not bad, f"plots/{path.name} imports {bad}"


def test_there_is_one_home_for_commands_and_one_for_drawing():
    assert not (PACKAGE / "cli.py").exists() and not (PACKAGE / "mfg" / "figures.py").exists()
    for entry in (ROOT / "train.py", ROOT / "baselines" / "evaluate.py"):  # thin entry points
        assert len(entry.read_text().splitlines()) <= 12, entry
        assert "minlqg_env.commands" in entry.read_text()


def test_importing_the_core_imports_no_torch_nor_matplotlib():
    code = (
        "import sys, minlqg_env, minlqg_env.mfg, minlqg_env.evaluation, minlqg_env.plots, minlqg_env.commands, "
        "minlqg_env.policies; "
        "print(sorted(m for m in ('torch', 'matplotlib', 'stable_baselines3') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
