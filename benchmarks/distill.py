"""What distilling fictitious play's mixture into one network costs (:func:`minlqg_env.learning.distill.distill`).

For each game (default ``paper``, ``hetero-2``, ``mixed-2``) and scheme (default uniform
``fictitious-play``, whose population is a genuine mixture; ``--schemes fictitious-play,adaptive`` adds
the default scheme), exact fictitious play runs to each checkpoint iteration (default 3 and 30);
the mixture there is distilled at the defaults
of ``distill`` (seed ``--seed``) and both are scored by :func:`minlqg_env.evaluation.evaluate` on
the same held-out episodes (N = 2000, 100 steps, 4 episodes, evaluation seed 1000 + ``--seed``,
which ``distill``'s episodes do not use): exploitability in % of J* (the expert's cost on those
episodes), CDM error, and the RMSE of the network's controls against the mixture's on held-out
states of the mixture's own population (seed 2000 + ``--seed``). The last row per game is a
mixture whose components disagree everywhere: half the agents of each type steer to destination
0 and half to destination 1 (:class:`~minlqg_env.policies.DestinationPolicy`).

Torch runs on one thread, BLAS too (threadpoolctl). Run from the repository root::

    python benchmarks/distill.py                               # about an hour on a loaded 2-core machine
    python benchmarks/distill.py --games paper --checkpoints 3 --schemes fictitious-play
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from threadpoolctl import threadpool_limits

import minlqg_env
from minlqg_env import suite
from minlqg_env.evaluation import evaluate, expert_cost
from minlqg_env.learning import FictitiousPlay
from minlqg_env.learning.distill import distill, population_samples
from minlqg_env.policies import DestinationPolicy, MixturePolicy

SETTINGS = {"n_agents": 2000, "n_steps": 100, "episodes": 4}


def _row(label: str, params, mixture, args: argparse.Namespace) -> None:
    t0 = time.perf_counter()
    net = distill(mixture, params, seed=args.seed, threads=1)
    seconds = time.perf_counter() - t0
    settings = {**SETTINGS, "seed": 1000 + args.seed}
    j_star = expert_cost(params, **settings)
    cells = []
    for policy in (mixture, net):
        r = evaluate(policy, params, equilibrium_cost=j_star, **settings)
        cells.append(f"{r.exploitability_pct:.3f} / {r.cdm_error:.4f}")
    obs, u = population_samples(mixture, params, n_agents=500, episodes=1, seed=2000 + args.seed)
    rmse = float(np.sqrt(np.mean((net.predict(obs)[0] - u) ** 2)))
    print(
        f"| {label} | {len(mixture.components)} | {cells[0]} | {cells[1]} | {rmse:.3f} / {u.std():.2f} "
        f"| {seconds:.0f} |",
        flush=True,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--games", default="paper,hetero-2,mixed-2", help="comma-separated suite games")
    parser.add_argument(
        "--schemes", default="fictitious-play", help="comma-separated schemes (e.g. fictitious-play,adaptive)"
    )
    parser.add_argument("--checkpoints", default="3,30", help="comma-separated iterations")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--split", action=argparse.BooleanOptionalAction, default=True, help="the destination 0 / 1 row per game"
    )
    args = parser.parse_args(argv)
    from minlqg_env.integrations.sb3 import torch

    torch.set_num_threads(1)
    checkpoints = sorted(int(k) for k in args.checkpoints.split(","))
    print(
        f"minlqg_env {minlqg_env.__version__}, numpy {np.__version__}, torch {torch.__version__}, "
        f"Python {platform.python_version()}, {platform.machine()}; one thread\n"
    )
    print("## distilling exact fictitious play (exploitability % of J* / CDM error; control RMSE / control std)")
    print("| game, scheme, iteration | components | mixture | distilled | RMSE / std | distil s |")
    print("|---|---:|---|---|---|---:|")
    with threadpool_limits(limits=1):
        for name in args.games.split(","):
            params = suite.load(name)
            for scheme in args.schemes.split(","):
                fp = FictitiousPlay(params, "exact", scheme=scheme, seed=args.seed)
                for k in range(1, checkpoints[-1] + 1):
                    fp.iteration()
                    if k in checkpoints:
                        _row(f"{name}, {scheme}, {k}", params, fp.get_policy(), args)
            if args.split:
                split = [DestinationPolicy(params, 0), DestinationPolicy(params, 1)]
                _row(f"{name}, destination 0 / 1 half each, -", params, MixturePolicy(params, split, [0.5, 0.5]), args)


if __name__ == "__main__":
    main()
