"""Helpers shared by the command tests (``from helpers import ...``; pytest puts ``tests/`` on the path)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

__all__ = ["cli_args", "error_line", "exit_code", "fill"]


def cli_args(**options: object) -> list[str]:
    """Command-line options from keyword arguments, in order: ``n_agents=8`` is ``--n-agents 8``, ``True`` a flag."""
    out: list[str] = []
    for name, value in options.items():
        out.append("--" + name.replace("_", "-"))
        if value is not True:
            out.append(str(value))
    return out


def error_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The one ``error:`` line argparse printed (after the usage), checked to be the only one and the last."""
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and err.rstrip().splitlines()[-1] == lines[0], err
    assert "Traceback" not in err
    return lines[0]


def exit_code(fn: Callable[[list[str]], object], args: list[str]) -> int:
    """The exit code of ``fn(args)``, which must raise SystemExit."""
    with pytest.raises(SystemExit) as exc:
        fn(args)
    return exc.value.code


def fill(args: list[str], tmp_path: Path) -> list[str]:
    """Placeholders: ``{file}`` an existing regular file, ``{dir}`` an existing folder."""
    (tmp_path / "a-file").write_text("x")
    return [a.format(file=tmp_path / "a-file", dir=tmp_path) for a in args]
