"""Writing results: JSON-safe values and files that are either whole or absent.

* :func:`to_jsonable` turns numpy arrays and scalars (``np.bool_``, ``np.integer``,
  ``np.floating``), tuples and dicts into plain JSON values; non-finite floats become ``None``.
* :func:`atomic_write_text` / :func:`atomic_write_json` write to a temporary file in the same
  folder and ``os.replace`` it into place, so a reader (or an interrupted run) sees the old file
  or the new one, never half of one.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_write_json", "atomic_write_text", "one_line", "prog_name", "to_jsonable"]


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy types replaced by JSON values (NaN and inf become ``None``)."""
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, Path):
        return str(value)
    return value


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file in the same folder, then rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:  # closed however the write ends
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the mode open() would
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_json(path: str | os.PathLike, value: Any) -> None:
    """Write ``to_jsonable(value)`` as indented JSON to ``path`` atomically."""
    atomic_write_text(path, json.dumps(to_jsonable(value), indent=2, allow_nan=False) + "\n")


def one_line(message: object) -> str:
    """``message`` on one line (for an ``error:`` line, a failed trial's result and the interrupt notice)."""
    return " ".join(str(message).split())


def prog_name(console: str, fallback: str) -> str:
    """The program name for messages: the console entry's (``minlqg-train``) when run as it, else ``fallback``."""
    import sys

    invoked = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return console if invoked.startswith(console) else fallback
