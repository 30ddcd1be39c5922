"""``python -m minlqg_env.suite``: list the suite, or recompute its stored equilibria.

* no option -- one line per game: name, (n, k, l), equilibria, ``J*`` and tags, then the version and hash;
* ``--regenerate [NAME ...]`` -- solve the games again (every game, or those named) with
  :func:`~minlqg_env.suite.catalog.solve_game` (``find_equilibria(method="gibbs", tol=1e-6)`` and each
  equilibrium's mean-field cost) and rewrite ``v1/index.json`` beside the game files, keeping the
  descriptions and tags; then print :func:`~minlqg_env.suite.catalog.content_hash`, which must equal
  :data:`~minlqg_env.suite.catalog.HASH` (a changed game needs a new VERSION and HASH). Run it from a source
  checkout (it writes into the package). The games with n >= 2 and l >= 4 take about half a minute each.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import resources

from minlqg_env.io import atomic_write_text
from minlqg_env.suite import catalog

__all__ = ["main", "regenerate"]


def regenerate(only: list[str] | None = None, stream=None) -> dict:
    """Recompute the equilibria of the games ``only`` (default every game) and rewrite the index; return it."""
    stream = sys.stdout if stream is None else stream
    path = resources.files("minlqg_env.suite").joinpath("v1", "index.json")
    index = json.loads(path.read_text(encoding="utf-8"))
    names = list(only or catalog.names())
    for name in names:  # every name checked before any solve
        if name not in index["games"]:
            raise ValueError(f"unknown suite game {name!r}; the games are {', '.join(catalog.names())}")
    for name in names:
        t0 = time.perf_counter()
        records, ref = catalog.solve_game(catalog.load(name))
        entry = index["games"][name]
        entry["reference"] = ref
        entry["equilibria"] = [
            {"cdm": [list(row) for row in r.cdm], "cost": r.cost, "residual": r.residual} for r in records
        ]
        print(
            f"{name}: {len(records)} equilibria, J* = {records[ref].cost:.6g} ({time.perf_counter() - t0:.1f} s)",
            file=stream,
            flush=True,
        )
    atomic_write_text(path, json.dumps(index, indent=1) + "\n")
    catalog.clear_cache()
    return index


def _listing() -> str:
    lines = []
    for name in catalog.names():
        p, i = catalog.load(name), catalog.info(name)
        lines.append(
            f"{name:12s} n={p.n} k={p.k} l={p.l}  {i.n_equilibria} equilibria  J* = {i.equilibrium_cost:10.4f}  "
            f"{', '.join(i.tags)}"
        )
    lines.append(f"{catalog.VERSION} {catalog.content_hash()}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m minlqg_env.suite", description=__doc__.split("\n\n")[0])
    parser.add_argument("--regenerate", nargs="*", metavar="NAME", default=None, help="recompute the stored equilibria")
    args = parser.parse_args(argv)
    if args.regenerate is not None:
        for name in args.regenerate:  # checked before any solve: one error line, exit 2
            if name not in catalog.names():
                try:
                    catalog.load(name)
                    why = f"{name!r} is not one of the suite's stored games, which are the only ones regenerated"
                except ValueError as exc:  # its message has the did-you-mean
                    why = str(exc)
                print(f"{parser.prog}: error: {why}", file=sys.stderr)
                return 2
        regenerate(args.regenerate)
        digest = catalog.content_hash()
        print(f"content hash {digest}" + ("" if digest == catalog.HASH else " != HASH: bump VERSION and HASH"))
        return 0
    print(_listing())
    return 0


if __name__ == "__main__":  # Ctrl-C handed back to main (minlqg_launch)
    import minlqg_launch  # not `from ... import run`: the module may have its own run

    sys.exit(minlqg_launch.run(main, "python -m minlqg_env.suite"))
