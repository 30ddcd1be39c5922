"""Running an RLlib algorithm in this process: :func:`running`.

:func:`running` starts Ray (one CPU, no dashboard) unless it is already running, builds the
algorithm of a configuration (e.g. :func:`minlqg_env.integrations.rllib.ppo_config`) and, on exit,
stops it and shuts down the Ray it started. The benchmark's ``rllib-ppo`` trials
(:mod:`minlqg_env.benchmark.rllib_ppo`) train in it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import ray

__all__ = ["running"]


@contextlib.contextmanager
def running(config: Any, num_cpus: int = 1) -> Iterator[Any]:
    """``config.build_algo()`` on a Ray instance (this process's, else a new local one of ``num_cpus``), stopped on
    exit (and the Ray instance shut down if :func:`running` started it)."""
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        algo = config.build_algo()
        try:
            yield algo
        finally:
            algo.stop()
    finally:
        if started:
            ray.shutdown()
