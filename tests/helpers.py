"""Helpers shared by the command tests (``from helpers import ...``; pytest puts ``tests/`` on the path)."""

from __future__ import annotations

import ast
import concurrent.futures
import dataclasses
import signal
import subprocess
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

__all__ = [
    "SLOW_IMPORT",
    "cli_args",
    "error_line",
    "exit_code",
    "fill",
    "interrupt_after",
    "leaderboard_cells",
    "popen_as_in_a_terminal",
    "same",
    "side_by_side",
]


def side_by_side(calls: dict[str, Callable[[], object]], workers: int = 2) -> dict[str, object]:
    """``{name: call()}``, the calls run in ``workers`` threads: for the tests whose time is a subprocess's start-up
    (its imports), so that two of them overlap on a 2-core machine. An exception of a call is raised here."""
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        futures = {name: pool.submit(call) for name, call in calls.items()}
        return {name: future.result() for name, future in futures.items()}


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


def leaderboard_cells(board: str, section: str, algo: str) -> list[str]:
    """The cells of ``algo``'s row in the section ``## section`` of a ``leaderboard.md``."""
    part = board[board.index(f"## {section}\n") :]
    part = part[: part.find("\n## ", 1)] if "\n## " in part[1:] else part
    rows = [line for line in part.splitlines() if line.startswith(f"| {algo} |")]
    assert len(rows) == 1, part
    return [c.strip() for c in rows[0].strip("|").split("|")]


def interrupt_after(monkeypatch: pytest.MonkeyPatch, steps: int) -> None:
    """Make training raise KeyboardInterrupt (as Ctrl-C does) once ``steps`` agent-steps are done."""
    import time

    from minlqg_env.training import run as training_run

    real = training_run.training_callback

    def interrupting(schedule, seconds, clock=time.perf_counter):
        cb = real(schedule, seconds, clock)
        on_step = cb._on_step

        def step():
            if cb.num_timesteps >= steps:
                raise KeyboardInterrupt
            return on_step()

        cb._on_step = step
        return cb

    monkeypatch.setattr(training_run, "training_callback", interrupting)


SLOW_IMPORT = textwrap.dedent(
    """
    import os, sys, time

    class SlowImport:
        '''Announce the import of $MINLQG_SLOW_IMPORT on stdout, then take a minute (Ctrl-C it).'''

        def find_spec(self, name, path=None, target=None):
            if name == os.environ.get("MINLQG_SLOW_IMPORT"):
                sys.meta_path.remove(self)
                print("importing " + name, flush=True)
                for _ in range(600):  # in short sleeps: a SIGINT taken by another thread is acted on soon
                    time.sleep(0.1)
            return None

    sys.meta_path.insert(0, SlowImport())
    """
)
"""A ``sitecustomize.py`` that makes the import of the module ``$MINLQG_SLOW_IMPORT`` announce itself and hang."""


def popen_as_in_a_terminal(argv: list[str], env: dict[str, str], cwd: Path) -> subprocess.Popen:
    """``argv`` started with its output piped (text), with the default SIGINT disposition, as in a
    terminal: a CI job run in the background inherits SIGINT ignored, and Python then installs no
    ``KeyboardInterrupt`` handler at all."""
    return subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=cwd,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def same(a: Any, b: Any) -> bool:
    """Deep equality: arrays bit for bit (NaN equal to NaN), dicts, sequences, numbers, strings."""
    if hasattr(a, "numpy") and callable(a.numpy):
        a = a.detach().numpy() if hasattr(a, "detach") else a.numpy()
    if hasattr(b, "numpy") and callable(b.numpy):
        b = b.detach().numpy() if hasattr(b, "detach") else b.numpy()
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype == b.dtype and bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    if type(a) is not type(b):
        return False
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    return bool(a == b)


def public_modules(package: Path) -> Iterator[tuple[str, ast.Module]]:
    """``(dotted name, parsed source)`` of every public module of ``package`` (no part of its name private; a
    package's ``__init__`` under the package's name), read with ``ast``: nothing is imported."""
    for path in sorted(package.rglob("*.py")):
        module = ".".join(path.relative_to(package.parent).with_suffix("").parts)
        if any(part.startswith("_") and part != "__init__" for part in module.split(".")):
            continue
        yield module.removesuffix(".__init__"), ast.parse(path.read_text(encoding="utf-8"))
