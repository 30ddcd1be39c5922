"""Throughput of the Min-LQG environment: agent-steps per second.

For each population size N, three ways to advance N agents of the same game by one step:

* ``bare numpy``: the exact update ``x <- Ad x + Bd u + L z`` with fresh Gaussian noise ``z``,
  nothing else (no costs, no observations): the practical limit of a Python environment;
* ``batched``: ``env.step_arrays(actions)``, the environment's array path ((N, m) actions in,
  (N, obs_dim) observations, (N,) rewards out);
* ``dict API``: ``env.step({agent: action})``, the PettingZoo ParallelEnv API.

Only ``step`` is timed (resets at episode ends are not). Each figure is the best of
``--repeats`` runs of at least ``--min-time`` seconds, the three methods taking turns.
BLAS/OpenMP pools are pinned to one thread (threadpoolctl). Run from the repository root::

    python benchmarks/env_throughput.py
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable

import numpy as np
from threadpoolctl import threadpool_limits

import minlqg_env
from minlqg_env.dynamics import discretise
from minlqg_env.env import MinLQGEnv
from minlqg_env.params import preset


def measure(step: Callable[[], bool], reset: Callable[[], None], n_agents: int, n_steps: int,
            min_time: float) -> float:
    """Agent-steps/s over one run of at least ``min_time`` s; ``step()`` is True at an episode end."""
    reset()
    steps, elapsed, left = 0, 0.0, n_steps
    while elapsed < min_time:
        chunk = min(left, 10)
        t0 = time.perf_counter()
        for _ in range(chunk):
            done = step()
        elapsed += time.perf_counter() - t0
        steps += chunk
        left -= chunk
        if done or left == 0:
            reset()
            left = n_steps
    return n_agents * steps / elapsed


def bare_numpy(game, n_agents: int, dt: float, seed: int):
    """The exact one-step update of the first agent type, as a bare numpy loop."""
    d = discretise(game.types[0], dt)
    rng = np.random.default_rng(seed)
    n, m = game.n, game.m
    u = rng.uniform(-1.0, 1.0, (n_agents, m))
    z = np.empty((n_agents, n))
    state = {"x": rng.standard_normal((n_agents, n))}
    if n == 1 and m == 1:
        a, b, s = d.Ad[0, 0], d.Bd[0, 0], d.noise_factor[0, 0]

        def step() -> bool:
            rng.standard_normal(out=z)
            state["x"] = a * state["x"] + b * u + s * z
            return False
    else:
        AdT, BdT, LT = d.Ad.T.copy(), d.Bd.T.copy(), d.noise_factor.T.copy()

        def step() -> bool:
            rng.standard_normal(out=z)
            state["x"] = state["x"] @ AdT + u @ BdT + z @ LT
            return False

    return step, (lambda: None)


def batched(game, n_agents: int, n_steps: int, seed: int):
    env = MinLQGEnv(game, n_agents=n_agents, n_steps=n_steps)
    u = np.random.default_rng(seed).uniform(-1.0, 1.0, (n_agents, game.m))

    def step() -> bool:
        return env.step_arrays(u)[2]

    return step, (lambda: env.reset_arrays(seed=seed))


def dict_api(game, n_agents: int, n_steps: int, seed: int):
    env = MinLQGEnv(game, n_agents=n_agents, n_steps=n_steps)
    u = np.random.default_rng(seed).uniform(-1.0, 1.0, (n_agents, game.m)).astype(np.float32)
    actions = dict(zip(env.possible_agents, u, strict=True))

    def step() -> bool:
        return env.step(actions)[2]["agent_0"]

    return step, (lambda: env.reset(seed=seed))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1_000, 10_000, 100_000],
                        help="population sizes N (default: %(default)s)")
    parser.add_argument("--preset", default="paper",
                        help="game from minlqg_env.params.PRESETS (default: paper)")
    parser.add_argument("--n-steps", type=int, default=100, help="steps per episode (default: 100)")
    parser.add_argument("--min-time", type=float, default=0.2, help="seconds per timed run (default: 0.2)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="timed runs per figure, best kept (default: 5)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    game = preset(args.preset)
    dt = game.horizon / args.n_steps
    print(f"minlqg_env {minlqg_env.__version__}, numpy {np.__version__}, Python {platform.python_version()}, "
          f"{platform.machine()}; game {args.preset!r} (n={game.n}, m={game.m}, k={game.k}), "
          f"{args.n_steps} steps/episode; one thread; best of {args.repeats} x >= {args.min_time} s")
    header = f"| {'N':>7} | {'bare numpy':>12} | {'batched':>12} | {'bare/batched':>12} | {'dict API':>12} |"
    print()
    print("agent-steps per second")
    print(header)
    print("|" + "|".join("-" * (len(c) + 0) for c in header.split("|")[1:-1]) + "|")
    with threadpool_limits(limits=1):
        for n_agents in args.sizes:
            runners = [bare_numpy(game, n_agents, dt, args.seed)]
            runners += [factory(game, n_agents, args.n_steps, args.seed) for factory in (batched, dict_api)]
            # Round robin, best of the repeats: a burst of load on the shared machine hits
            # every method alike instead of one of them.
            rates = [0.0, 0.0, 0.0]
            for _ in range(args.repeats):
                for i, (step, reset) in enumerate(runners):
                    rates[i] = max(rates[i], measure(step, reset, n_agents, args.n_steps, args.min_time))
            bare, arr, dic = rates
            print(f"| {n_agents:>7,} | {bare:>12,.0f} | {arr:>12,.0f} | {bare / arr:>11.2f}x "
                  f"| {dic:>12,.0f} |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
