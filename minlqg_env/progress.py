"""Progress bars that suit where the output goes.

On a terminal (or in a Jupyter kernel) a progress bar is a tqdm bar, redrawn in place. When the
output is piped or redirected to a log, redrawing in place writes a carriage return per update
(a log full of ``\\r``); there :func:`progress_bar` gives a :class:`LineProgress` instead, which
prints a plain line at most once per tenth of the work (and a last line when it is done).

* :func:`is_interactive` -- whether a stream is a terminal (or a notebook's output);
* :func:`terminal_bar` -- a tqdm bar on an interactive stream, else ``None`` (for callers that
  already print a line per item);
* :func:`progress_bar` -- a tqdm bar on an interactive stream, else a :class:`LineProgress`;
* :func:`track` -- iterate over a sequence with a :func:`progress_bar`;
* :class:`WorkClock` -- the CPU and wall seconds some work has taken, its pauses left out (a
  learning curve's ``cpu_seconds`` and ``wall_seconds``: :data:`CLOCK_KEYS`).

tqdm is optional (the ``train`` extra): without it :func:`progress_bar` gives ``None`` (no bar) and
:func:`track` a :class:`LineProgress`.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator, Sequence
from typing import Any, TextIO

__all__ = ["CLOCK_KEYS", "LineProgress", "WorkClock", "is_interactive", "progress_bar", "terminal_bar", "track"]

CLOCK_KEYS = ("cpu_seconds", "wall_seconds")
"""The keys of :meth:`WorkClock.row`: the work's CPU and wall seconds so far."""


def is_interactive(stream: Any) -> bool:
    """Whether ``stream`` is a terminal, or the output of a Jupyter kernel (where tqdm draws a widget)."""
    if "ipykernel" in sys.modules and type(stream).__module__.startswith("ipykernel"):
        return True
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def terminal_bar(
    total: int, desc: str, *, unit: str = "it", leave: bool = True, file: TextIO | None = None, initial: int = 0
) -> Any:
    """A tqdm bar on ``file`` (default stderr) when it is interactive and tqdm is installed, else ``None``."""
    stream = sys.stderr if file is None else file
    tqdm = _tqdm()
    if tqdm is None or not is_interactive(stream):
        return None
    return tqdm(total=total, desc=desc, unit=unit, leave=leave, file=stream, initial=initial)


def _tqdm() -> Any:
    try:
        from tqdm.auto import tqdm
    except ImportError:  # the bar is a nicety of the [train] extra
        return None
    return tqdm


class LineProgress:
    """A tqdm-like counter for logs: a plain line when the count passes the next tenth of ``total``.

    A line is printed at each tenth reached, if ``min_seconds`` have passed since the last line,
    and always when the count first reaches ``total`` (not when :meth:`close` ends it early, e.g. on
    Ctrl-C; not again when it overshoots). With ``total <= 10`` each update passes a tenth: one
    line per update.

    Parameters
    ----------
    total : int
        The count at which the work is done.
    desc : str
        The line's label.
    unit : str
        What is counted (``"step"``, ``"it"``).
    file : text stream, optional
        Where the lines go (default: stderr at the time of printing).
    initial : int
        The count already done.
    min_seconds : float
        The least time between two lines before the last (default 0: every tenth).
    """

    def __init__(
        self,
        total: int,
        desc: str,
        *,
        unit: str = "it",
        file: TextIO | None = None,
        initial: int = 0,
        min_seconds: float = 0.0,
    ) -> None:
        self.total, self.desc, self.unit, self.file = max(int(total), 0), desc, unit, file
        self.n = int(initial)
        self.min_seconds = float(min_seconds)
        self.started = self.last_time = time.perf_counter()
        self.last_tenth = self._tenth(self.n)
        self.postfix = ""
        self.closed = False

    def _tenth(self, n: int) -> int:
        return 10 * n // self.total if self.total else 10

    def _print(self, text: str) -> None:
        print(text, file=sys.stderr if self.file is None else self.file, flush=True)

    def update(self, n: int = 1) -> None:
        """Count ``n`` more; print a line if that passes a tenth (or finishes; nothing after that)."""
        self.n += int(n)
        if self.last_tenth >= 10:  # done already (SB3 may overshoot the total by a rollout)
            return
        tenth, now = min(self._tenth(self.n), 10), time.perf_counter()
        done = self.total and self.n >= self.total
        if tenth > self.last_tenth and (done or now - self.last_time >= self.min_seconds):
            self.last_tenth, self.last_time = tenth, now
            self._print(self.line())

    def line(self) -> str:
        """The current line, e.g. ``evaluate zero: 40% (4/10 step, 1 s)``."""
        pct = f"{min(100, 100 * self.n / self.total):.0f}%" if self.total else "?%"  # SB3 overshoots by a rollout
        elapsed = time.perf_counter() - self.started
        return f"{self.desc}: {pct} ({self.n}/{self.total} {self.unit}, {elapsed:.0f} s){self.postfix}"

    def set_postfix(self, **values: Any) -> None:
        """Values shown at the end of the next line (``, key=value``), as tqdm's ``set_postfix``."""
        self.postfix = "".join(f", {key}={value}" for key, value in values.items())

    def write(self, text: str, file: TextIO | None = None) -> None:
        """Print ``text`` as a line (tqdm's ``write``)."""
        print(text, file=file or (sys.stderr if self.file is None else self.file), flush=True)

    def close(self) -> None:
        """End the counter (no line: the last one, if the work was done, is already printed)."""
        self.closed = True

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(
    total: int,
    desc: str,
    *,
    unit: str = "it",
    leave: bool = True,
    file: TextIO | None = None,
    initial: int = 0,
    min_seconds: float = 5.0,
) -> Any:
    """A tqdm bar on an interactive ``file`` (default stderr), else a :class:`LineProgress` on it
    (a line per tenth of the work at most every ``min_seconds``, and one when it is done); ``None``
    without tqdm (the bars are a nicety of the ``train`` extra).

    Both have ``update(n)``, ``set_postfix(**values)``, ``write(text)`` and ``close()``.
    """
    if _tqdm() is None:
        return None
    bar = terminal_bar(total, desc, unit=unit, leave=leave, file=file, initial=initial)
    if bar is not None:
        return bar
    return LineProgress(total, desc, unit=unit, file=file, initial=initial, min_seconds=min_seconds)


def track(
    items: Sequence[Any], desc: str, *, unit: str = "it", file: TextIO | None = None, min_seconds: float = 5.0
) -> Iterator[Any]:
    """Iterate over ``items`` with a :func:`progress_bar` (a :class:`LineProgress` without tqdm),
    closed at the end or when the loop stops early."""
    bar = progress_bar(len(items), desc, unit=unit, file=file, min_seconds=min_seconds)
    if bar is None:
        bar = LineProgress(len(items), desc, unit=unit, file=file, min_seconds=min_seconds)
    try:
        for item in items:
            yield item
            bar.update()
    finally:
        bar.close()


class WorkClock:
    """The CPU and wall seconds of some work (a training run), its pauses (the learning curve's own
    evaluations) left out, continued from an earlier part of the work (a resumed run):

        read() = offset + (now - start) - (the time spent inside ``paused()`` since ``start``),

    for the CPU clock ``time.process_time()`` (the process's CPU time, every thread summed) and the wall
    clock ``time.perf_counter()``. Before :meth:`start`, ``read()`` is the offsets alone; an offset may be
    NaN (unknown: the earlier part was not counted), and so is then every reading.
    """

    def __init__(self, cpu_offset: float = 0.0, wall_offset: float = 0.0) -> None:
        self.offset = (float(cpu_offset), float(wall_offset))
        self._start: tuple[float, float] | None = None
        self._paused = (0.0, 0.0)

    @staticmethod
    def _now() -> tuple[float, float]:
        return time.process_time(), time.perf_counter()

    def start(self) -> None:
        """Start (or restart) counting now, from the offsets."""
        self._start, self._paused = self._now(), (0.0, 0.0)

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        """Leave the time spent in the ``with`` block out of the count."""
        before = self._now()
        try:
            yield
        finally:
            after = self._now()
            self._paused = (self._paused[0] + after[0] - before[0], self._paused[1] + after[1] - before[1])

    def read(self) -> tuple[float, float]:
        """``(cpu_seconds, wall_seconds)`` of the work so far."""
        if self._start is None:
            return self.offset
        now = self._now()
        return tuple(o + n - s - p for o, n, s, p in zip(self.offset, now, self._start, self._paused, strict=True))

    def row(self) -> dict[str, float]:
        """``{"cpu_seconds": ..., "wall_seconds": ...}`` (:data:`CLOCK_KEYS`) of :meth:`read`."""
        return dict(zip(CLOCK_KEYS, self.read(), strict=True))
