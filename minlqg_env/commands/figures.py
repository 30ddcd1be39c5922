"""``minlqg-figures``: write the paper's Section V figures as PNGs (needs matplotlib).

Examples::

    minlqg-figures --out figures_out                        # all four; about a minute
    minlqg-figures --out figs --figures fig4 --qs 0,25      # Fig. 4 at two couplings only
    minlqg-figures --help

The figures are those of :mod:`minlqg_env.plots.paper`: ``fig1_distribution_q0.1.png``,
``fig2_distribution_q10_q20.png``, ``fig3_distribution_sigma3_sigma5.png`` and
``fig4_fixed_points_vs_q.png``. Every option is checked before anything is computed or written.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.commands.arguments import (
    ArgType,
    command_parser,
    int_at_least,
    interruptible,
    nonnegative_float,
    positive_float,
    seed,
    writable_dir_problem,
)
from minlqg_env.params import MinLQGParams

__all__ = ["FIGURES", "build_parser", "main"]

FIGURES = ("fig1", "fig2", "fig3", "fig4")
PROG = "minlqg-figures"


def _parse_qs(text: str) -> list[float]:
    items = [s.strip() for s in text.split(",")]
    if not items or any(not s for s in items):
        raise ValueError("empty item")
    return [float(s) for s in items]


def _check_qs(qs: list[float]) -> list[float]:
    if any(not np.isfinite(q) or q < 0 for q in qs):
        raise ValueError("every Q must be finite and >= 0")
    return qs


def _parse_figures(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names or any(s not in FIGURES for s in names):
        raise ValueError("unknown figure")
    return names


QS = ArgType("Q1,Q2,...", "comma-separated numbers >= 0", _parse_qs, _check_qs)
FIGURE_LIST = ArgType("FIG,...", f"a comma-separated subset of {','.join(FIGURES)}", _parse_figures, list)


def build_parser() -> argparse.ArgumentParser:
    ap = command_parser(
        PROG,
        "Write PNGs reproducing the figures of the paper's Section V (needs matplotlib: "
        'pip install "minlqg_env[plot]").',
    )
    ap.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    ap.add_argument("--dpi", type=positive_float, default=100.0, help="resolution of the PNGs")
    ap.add_argument("--q-max", type=nonnegative_float, default=40.0, help="largest Q of the Fig. 4 sweep")
    ap.add_argument("--q-step", type=positive_float, default=1.0, help="Q step of the Fig. 4 sweep")
    ap.add_argument(
        "--qs",
        type=QS,
        default=None,
        help="explicit Q values for Fig. 4, e.g. 0,25 (default: 0 to --q-max by --q-step)",
    )
    ap.add_argument(
        "--tol",
        type=positive_float,
        default=None,
        help="tolerance on the fixed points of the sweep (default: find_equilibria's, 1e-6)",
    )
    ap.add_argument("--n-scan", type=int_at_least(2), default=11, help="scan points of [0, 1] per Q in find_equilibria")
    ap.add_argument("--figures", type=FIGURE_LIST, default=list(FIGURES), help="which figures to write")
    ap.add_argument("--seed", type=seed, default=0, help="seed of the sample paths of Fig. 1")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar for the Q sweep")
    return ap


def _couplings(args: argparse.Namespace) -> list[float]:
    if args.qs is not None:
        return list(args.qs)
    return [float(q) for q in np.round(np.arange(0.0, args.q_max + 0.5 * args.q_step, args.q_step), 10)]


def _draw(name: str, args: argparse.Namespace) -> tuple[Any, str]:
    """The figure called ``name`` and its file name."""
    from minlqg_env.plots import paper

    if name == "fig1":
        return paper.figure_distribution(MinLQGParams.paper(), seed=args.seed), "fig1_distribution_q0.1.png"
    if name == "fig2":
        games = [MinLQGParams.paper(Q=10.0), MinLQGParams.paper(Q=20.0)]
        return paper.figure_density_evolution(games), "fig2_distribution_q10_q20.png"
    if name == "fig3":
        games = [MinLQGParams.paper(Q=20.0, sigma=3.0), MinLQGParams.paper(Q=20.0, sigma=5.0)]
        return paper.figure_density_evolution(games), "fig3_distribution_sigma3_sigma5.png"
    fig = paper.figure_fixed_points(_couplings(args), tol=args.tol, n_scan=args.n_scan, progress=not args.no_progress)
    return fig, "fig4_fixed_points_vs_q.png"


@interruptible(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    """Check the options, draw the chosen figures, write them into ``--out``; return 0 (130 on Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    problem = writable_dir_problem(args.out, "--out")
    if problem:
        parser.error(problem)
    if importlib.util.find_spec("matplotlib") is None:
        parser.error('the figures need matplotlib, an optional extra: pip install "minlqg_env[plot]"')
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    written = 0
    try:
        for name in (f for f in FIGURES if f in args.figures):
            fig, file_name = _draw(name, args)
            path = args.out / file_name
            fig.savefig(path, dpi=args.dpi)  # a pyplot-free Figure: no backend to select
            written += 1
            print(f"wrote {path} ({path.stat().st_size / 1024:.0f} kB)", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; kept the {written} figure(s) written in {args.out}", file=sys.stderr)
        return 130
    print(f"{written} figure(s) in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":  # python -m minlqg_env.commands.figures: Ctrl-C handed back to main (minlqg_launch)
    import minlqg_launch  # not `from ... import run`: the module may have its own run

    sys.exit(minlqg_launch.run(main, "python -m minlqg_env.commands.figures"))
