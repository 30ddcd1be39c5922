"""Learning the equilibrium with exact best responses: speed and the tables of the docs.

1. ``--part speed``: exact fictitious play, 30 iterations on the default game (the paper's, N = 2000,
   100 steps, 4 episodes per measurement): wall-clock and CPU time (the goal: under 60 s);
2. ``--part schemes``: every scheme (uniform fictitious play, plain best-response iteration, damped with
   weight 0.5, the adaptive default) on ``paper`` and ``paper-q10``: exploitability (% of J*, the
   expert's cost) and CDM error at iterations 1, 3, 10, 30;
3. ``--part q25``: at Q = 25 (three equilibria, r = 0.0051, 0.6502, 0.9674), which equilibrium
   fictitious play reaches from zero control and from everyone steering to -10 or to +10;
4. ``--part suite`` (not in ``all``; about a minute a game on a quiet machine): ``--schemes`` (default
   the adaptive default) on ``--games`` (default ``suite``, every game of the suite; or names and
   ``random:A-B``, e.g. ``random:0-9``): the first iteration with exploitability < 0.5% of J*, the first
   with the population's exact CDM (the mixture's choice probabilities, no sampling noise) within 0.01
   of the nearest of the game's equilibria, the first with both, and the last iteration's values
   (``--stop-after K`` stops a run K iterations after the first with both);
5. ``--part oracle`` (not in ``all``; needs stable-baselines3, ~4 minutes per row): the PPO oracle
   against the *fixed* equilibrium path of ``paper-q10``, with and without the reward shaping:
   its cost gap to the exact best response (paired: same initial states and noise), the cost
   parts and the choice split against the exact best response's.

The expert's cost is the exact equilibrium policy's, measured by the same evaluation. BLAS/OpenMP
pools are pinned to one thread (threadpoolctl). Run from the repository root::

    python benchmarks/learning.py                 # all three parts, ~5 minutes
    python benchmarks/learning.py --part speed
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from threadpoolctl import threadpool_limits

import minlqg_env
from minlqg_env import mfg, preset
from minlqg_env.learning import SCHEMES, fictitious_play
from minlqg_env.params import MinLQGParams

CHECKPOINTS = (1, 3, 10, 30)


def speed(args: argparse.Namespace) -> None:
    params = MinLQGParams.paper()
    fictitious_play(params, iterations=1, progress=False)  # warm the solver's caches
    w0, c0 = time.perf_counter(), time.process_time()
    result = fictitious_play(params, iterations=30, progress=False)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    last = result.history[-1]
    print("## speed: exact fictitious play, 30 iterations, paper game, N = 2000, 100 steps, 4 episodes")
    print(
        f"wall {wall:.1f} s, CPU {cpu:.1f} s (goal: < 60 s); final exploitability {last['exploitability']:.2f} "
        f"+- {last['exploitability_ci95']:.2f} ({last['exploitability_pct']:.3f}% of J*), "
        f"CDM error {last['cdm_error']:.4f}\n"
    )


def schemes(args: argparse.Namespace) -> None:
    print("## fictitious play against plain best-response iteration (exploitability % of J*, the expert's cost)")
    print("| game | scheme | " + " | ".join(f"it {k}: expl. % / CDM err." for k in CHECKPOINTS) + " |")
    print("|---|---|" + "---|" * len(CHECKPOINTS))
    for name in ("paper", "paper-q10"):
        params = preset(name)
        for scheme in SCHEMES:
            r = fictitious_play(params, iterations=max(CHECKPOINTS), scheme=scheme, seed=args.seed, progress=False)
            cells = [f"{r.history[k]['exploitability_pct']:.3f} / {r.history[k]['cdm_error']:.4f}" for k in CHECKPOINTS]
            print(f"| {name} | {scheme} | " + " | ".join(cells) + " |", flush=True)
    print()


def _game_info(name: str):
    """The game ``name`` (a suite game or ``random:SEED``) and its GameInfo (a random game is solved here)."""
    from minlqg_env import suite

    seed = suite.random_seed(name)
    if seed is not None:
        return suite.random_game(seed), suite.random_game_info(seed)
    return suite.load(name), suite.info(name)


def _first(flags: list[bool]) -> int | None:
    return next((k for k, ok in enumerate(flags) if ok), None)


def suite_games(args: argparse.Namespace) -> None:
    """``--schemes`` on the games of ``--games``: the first iteration with exploitability < 0.5% of J*, the
    first with the *exact* CDM (the mixture's, no sampling noise) within 0.01 of one of the game's equilibria
    (the nearest stored one), the first with both, and how many later iterations break either. A run stops
    ``--stop-after`` iterations after the first with both (0: never), at ``--iterations`` at the latest; the
    values (exploitability % / exact CDM error / measured CDM error) are the last iteration's."""
    from minlqg_env import suite
    from minlqg_env.learning import FictitiousPlay

    schemes = args.schemes.split(",")
    specs = args.games.split(",")
    games = suite.expand_games([g for spec in specs for g in (suite.names() if spec == "suite" else [spec])])
    stop = f", stopped {args.stop_after} after the first with both" if args.stop_after else ""
    print(
        f"## {', '.join(schemes)} on {args.games} ({suite.VERSION}), seed {args.seed}, at most {args.iterations} "
        f"iterations{stop} (exploitability % of J* / exact CDM error / measured CDM error, to the nearest equilibrium)"
    )
    print(
        "| game | n, l, k | equilibria | scheme | first < 0.5% | first exact CDM < 0.01 | first both | later misses "
        "| iterations run | last iteration | s |"
    )
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---|---:|")
    for name in games:
        params, info = _game_info(name)
        eqs = [e.array for e in info.equilibria]
        for scheme in schemes:
            t0 = time.perf_counter()
            algo = FictitiousPlay(params, scheme=scheme, seed=args.seed)
            pct, exact, measured, both = [], [], [], None
            while algo.k < args.iterations and (not args.stop_after or both is None or algo.k < both + args.stop_after):
                algo.iteration()
                for row in algo.history[len(pct) :]:
                    pct.append(row["exploitability_pct"])
                    cdm = np.nan if row["cdm_exact"] is None else np.asarray(row["cdm_exact"])
                    exact.append(min(float(np.max(np.abs(cdm - e))) for e in eqs))
                    measured.append(min(float(np.max(np.abs(np.asarray(row["cdm"]) - e))) for e in eqs))
                ok = [p < 0.5 and c < 0.01 for p, c in zip(pct, exact, strict=True)]
                both = _first(ok)
            misses = "" if both is None else str(sum(not o for o in ok[both:]))
            cells = [_first([p < 0.5 for p in pct]), _first([c < 0.01 for c in exact]), both]
            shown = " | ".join("—" if c is None else str(c) for c in cells)
            print(
                f"| {name} | {params.n}, {params.l}, {params.k} | {len(eqs)} | {scheme} | {shown} | {misses} "
                f"| {algo.k} "
                f"| {pct[-1]:.3f} / {exact[-1]:.4f} / {measured[-1]:.4f} | {time.perf_counter() - t0:.0f} |",
                flush=True,
            )
    print()


def q25(args: argparse.Namespace) -> None:
    params = MinLQGParams.paper(Q=25.0)
    eqs = mfg.find_equilibria(params)
    roots = [float(e.cdm[0, 0]) for e in eqs]
    print(f"## Q = 25: the equilibria have r = P(choose -10) = {', '.join(f'{r:.4f}' for r in roots)}")
    print("| initial population | scheme | r after 30 iterations | nearest equilibrium | exploitability |")
    print("|---|---|---|---|---|")
    for initial, label in (
        ("destination-0", "everyone steers to -10"),
        ("destination-1", "everyone steers to +10"),
        ("zero", "zero control"),
    ):
        for scheme in ("fictitious-play", "best-response"):
            r = fictitious_play(params, iterations=30, initial=initial, scheme=scheme, seed=args.seed, progress=False)
            last = r.history[-1]
            reached = last["cdm"][0][0]
            nearest = min(roots, key=lambda x: abs(x - reached))
            print(
                f"| {label} | {scheme} | {reached:.4f} | {nearest:.4f} | {last['exploitability']:.2f} "
                f"+- {last['exploitability_ci95']:.2f} |",
                flush=True,
            )
    print()


def _choice_and_parts(policy, params: MinLQGParams, path: np.ndarray, copies: int, seed: int) -> dict:
    """The last step's infos (destination, cost parts) of ``copies`` agents playing ``policy`` against ``path``."""
    from minlqg_env.mean_field import MeanFieldAgents

    core = MeanFieldAgents(params, path, 0, copies, path.shape[0] - 1, 100.0)
    rng = np.random.default_rng(seed)
    obs = core.reset(rng)
    for _ in range(path.shape[0] - 1):
        actions, _ = policy.predict(obs)
        obs, _, _, infos = core.step(np.asarray(actions).reshape(copies, -1), rng)
    return infos


def oracle(args: argparse.Namespace) -> None:
    from minlqg_env.integrations.sb3 import torch
    from minlqg_env.learning.oracles import exact_oracle
    from minlqg_env.learning.rl import RLOracle
    from minlqg_env.mean_field import mean_path_on_grid

    torch.set_num_threads(1)
    params = preset("paper-q10")
    path = mean_path_on_grid("equilibrium", params, 100)
    exact = exact_oracle(params, path)
    ref = _choice_and_parts(exact, params, path, 4000, 11)
    print(f"## the PPO oracle against the equilibrium path, paper-q10 ({args.timesteps:,} agent-steps, 256 learners)")
    print(f"exact best response: cost {ref['cost'].mean():.1f}, P(choose -10) {np.mean(ref['destination'] == 0):.3f}")
    print("| shaping | seed | gap (% of the exact BR's cost) | P(choose -10) | state / control / terminal cost | s |")
    print("|---|---|---|---|---|---|")
    for shaping in (False, True):
        t0 = time.perf_counter()
        policy = RLOracle("ppo", timesteps=args.timesteps, copies=256, seed=args.seed, shaping=shaping)(params, path)
        seconds = time.perf_counter() - t0
        got = _choice_and_parts(policy, params, path, 4000, 11)  # same seed: paired with the exact BR
        gap = got["cost"] - ref["cost"]
        parts = " / ".join(f"{got[k].mean():.0f}" for k in ("state_cost", "control_cost", "terminal_cost"))
        print(
            f"| {shaping} | {args.seed} | {100 * gap.mean() / ref['cost'].mean():.2f} +- "
            f"{200 * gap.std() / np.sqrt(gap.size) / ref['cost'].mean():.2f} | {np.mean(got['destination'] == 0):.3f} "
            f"| {parts} | {seconds:.0f} |",
            flush=True,
        )
    print()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", choices=["speed", "schemes", "q25", "suite", "oracle", "all"], default="all")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--schemes", default="adaptive", help="comma-separated schemes of --part suite")
    parser.add_argument("--games", default="suite", help="--part suite: comma-separated suite, names, random:A-B")
    parser.add_argument("--iterations", type=int, default=30, help="iterations of --part suite (at most)")
    parser.add_argument("--stop-after", type=int, default=0, help="--part suite: stop this many after both hold")
    parser.add_argument("--timesteps", type=int, default=2_500_000, help="agent-steps of the oracle (--part oracle)")
    args = parser.parse_args(argv)
    print(
        f"minlqg_env {minlqg_env.__version__}, numpy {np.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}; one thread\n"
    )
    with threadpool_limits(limits=1):
        for part, fn in (("speed", speed), ("schemes", schemes), ("q25", q25)):
            if args.part in (part, "all"):
                fn(args)
        if args.part == "oracle":
            oracle(args)
        if args.part == "suite":
            suite_games(args)


if __name__ == "__main__":
    main()
