"""How long scoring takes: the MFG expert, N = 10 000 agents, 100 steps, 5 episodes (target < 10 s).

Prints the total wall time and its split between the policy (the expert's u*), the environment
(the batched step) and the best response (its construction, the shadow ghosts and E V(0, x0)).
The equilibrium is solved once beforehand and not counted. One BLAS thread (threadpoolctl).

    python benchmarks/evaluation.py [--n-agents 10000] [--episodes 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

from threadpoolctl import threadpool_limits

from minlqg_env import MinLQGParams
from minlqg_env.evaluation import evaluate
from minlqg_env.policies import MFGExpert


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n-agents", type=int, default=10_000)
    p.add_argument("--n-steps", type=int, default=100)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--repeats", type=int, default=3, help="runs; the median is reported")
    args = p.parse_args(argv)
    params = MinLQGParams.paper()
    with threadpool_limits(limits=1):
        expert = MFGExpert(params)
        evaluate(expert, params, n_agents=200, n_steps=10, episodes=1)  # warm-up (caches, imports)
        runs = []
        for r in range(args.repeats):
            t0 = time.perf_counter()
            rep = evaluate(expert, params, n_agents=args.n_agents, n_steps=args.n_steps, episodes=args.episodes, seed=r)
            runs.append((time.perf_counter() - t0, rep.timings))
    total, timings = sorted(runs, key=lambda x: x[0])[len(runs) // 2]
    other = total - sum(timings.values())
    print(
        f"scoring the MFG expert: N = {args.n_agents}, {args.n_steps} steps, {args.episodes} episodes "
        f"(median of {args.repeats})\n"
    )
    print("| part | time [s] | share |\n|---|---:|---:|")
    for name, t in [*timings.items(), ("other (bookkeeping)", other)]:
        print(f"| {name} | {t:.2f} | {100 * t / total:.0f}% |")
    print(f"| **total** | **{total:.2f}** | 100% |")
    print(
        f"\nagent-steps scored per second: {args.n_agents * args.n_steps * args.episodes / total:,.0f}"
        f" (target: total under 10 s) -- all runs: {', '.join(f'{t:.2f}' for t, _ in runs)} s"
    )


if __name__ == "__main__":
    main()
