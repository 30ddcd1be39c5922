"""Running a sweep of trials on a backend, with progress, and resuming one.

:func:`run_sweep` skips the trials that are complete in ``out`` (:func:`~.trials.is_complete`),
runs the others with :func:`~.trials.run_trial` on the chosen backend and returns every trial's
result in the order of ``trials``:

* ``"local"`` -- a process pool of ``workers`` processes on this machine (``spawn`` start method:
  every trial gets a fresh interpreter, like ``python train.py``);
* ``"ray"`` -- the same function as Ray tasks (``num_cpus=cpus_per_trial`` each) on the Ray
  instance already initialised in this process, else a new local one, or the cluster at
  ``ray_address``; ``out`` must then be a path every node can write (a shared file system).

Progress: an overall bar (tqdm, when installed, on a terminal) and one line per finished trial.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from minlqg_env import validation
from minlqg_env.benchmark.trials import Trial, is_complete, read_result, record_failure, run_trial

__all__ = ["BACKENDS", "run_sweep", "trial_line"]

BACKENDS = ("local", "ray")


def trial_line(result: dict[str, Any]) -> str:
    """One line about a finished trial, e.g. ``ppo-paper-seed0: ok, exploitability 2.31%, ...``."""
    row = result["row"]
    if row["status"] != "ok":
        return f"{row['trial']}: FAILED after {row['wall_seconds']:.0f} s: {row['error']}"
    return (
        f"{row['trial']}: ok, exploitability {row['exploitability_pct']:.2f}% of J* (the expert's cost), cost gap "
        f"{row['cost_gap_pct']:+.2f}% of J*, CDM error {row['cdm_error']:.3f}, {row['timesteps']:,} agent-steps in "
        f"{row['wall_seconds']:.0f} s"
    )


class _Progress:
    """An overall bar (tqdm, if installed and enabled, on a terminal only) and one line per finished trial."""

    def __init__(self, total: int, done: int, enabled: bool, stream: Any) -> None:
        from minlqg_env.progress import terminal_bar

        self.stream = stream
        self.count, self.total = done, total
        self.bar = terminal_bar(total, "trials", unit="trial", file=stream, initial=done) if enabled else None

    def finished(self, result: dict[str, Any]) -> None:
        self.count += 1
        line = f"[{self.count}/{self.total}] {trial_line(result)}"
        if self.bar is not None:
            self.bar.write(line, file=self.stream)
            self.bar.update(1)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _run_local(todo: Sequence[Trial], out: Path, workers: int, done: Callable[[dict], None]) -> None:
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(run_trial, trial, str(out)): trial for trial in todo}
        for future in cf.as_completed(futures):
            try:
                done(future.result())
            except Exception as exc:  # noqa: BLE001 - a worker that died (not an error of train.py)
                done(record_failure(futures[future], out, f"worker process failed: {type(exc).__name__}: {exc}"))


def _run_ray(
    todo: Sequence[Trial], out: Path, cpus_per_trial: float, address: str | None, done: Callable[[dict], None]
) -> None:
    import ray

    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=cpus_per_trial)(run_trial)
        pending = [task.remote(trial, str(out)) for trial in todo]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            done(ray.get(ready[0]))
    finally:
        if started:
            ray.shutdown()


def run_sweep(
    trials: Sequence[Trial],
    out: str | Path,
    *,
    backend: str = "local",
    workers: int = 2,
    cpus_per_trial: float = 1.0,
    ray_address: str | None = None,
    progress: bool = True,
    stream: Any = None,
) -> list[dict[str, Any]]:
    """Run the trials not yet complete in ``out``; return every trial's result, in order.

    ``workers`` (an integer >= 1) is the local backend's number of processes, ``cpus_per_trial`` (a number > 0)
    the CPUs Ray reserves per trial; both are checked, with ``backend``, before ``out`` is made.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    workers = validation.positive_int("workers", workers)
    cpus_per_trial = validation.real_number("cpus_per_trial", cpus_per_trial, positive=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stream = sys.stdout if stream is None else stream
    todo = [t for t in trials if not is_complete(t, out)]
    skipped = len(trials) - len(todo)
    if skipped:
        print(f"{skipped} of {len(trials)} trial(s) already complete in {out}: skipped", file=stream, flush=True)
    bar = _Progress(len(trials), skipped, progress and bool(todo), stream)
    try:
        if todo and backend == "local":
            _run_local(todo, out, workers, bar.finished)
        elif todo:
            _run_ray(todo, out, cpus_per_trial, ray_address, bar.finished)
    finally:
        bar.close()
    return [read_result(t.result_path(out)) for t in trials]
