"""The shape of the code: no function in the package is longer than about 80 lines.

A function may be longer when a comment right above its ``def`` (or on the line itself) says why,
starting with ``# long:`` -- e.g. one straight-line numerical recipe that reads best in one piece.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "minlqg_env"
MAX_LINES = 80
FILES = sorted(PACKAGE.rglob("*.py"))


def _long_functions(path: Path, root: Path = PACKAGE.parent) -> list[str]:
    source = path.read_text(encoding="utf-8")
    lines = source.splitlines()
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        first = min([node.lineno] + [d.lineno for d in node.decorator_list])
        length = node.end_lineno - first + 1
        if length <= MAX_LINES:
            continue
        context = lines[max(0, first - 3) : node.lineno]
        if any("# long:" in line for line in context):
            continue
        out.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({length} lines)")
    return out


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(PACKAGE.parent)) for p in FILES])
def test_no_function_over_80_lines_without_a_reason(path):
    long = _long_functions(path)
    assert not long, f"functions over {MAX_LINES} lines without a '# long: why' comment: {long}"


def test_the_check_sees_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    f = tmp_path / "m.py"
    f.write_text(f"def f():\n{body}\n", encoding="utf-8")
    assert len(_long_functions(f, tmp_path)) == 1
    f.write_text(f"# long: one recipe\ndef f():\n{body}\n", encoding="utf-8")
    assert _long_functions(f, tmp_path) == []
