"""``minlqg-benchmark`` (or ``python -m minlqg_env.benchmark``): a sweep of algorithms x games x seeds.

Every trial is one training run (:func:`minlqg_env.training.train` of the trial's
:class:`~minlqg_env.training.TrainConfig`, in a worker process or a Ray task) with its usual
outputs and learning curve in ``OUT/<algo>-<game>-seed<seed>/``; the
sweep then writes ``OUT/results.csv``, ``OUT/leaderboard.md`` and ``OUT/curves.png``
(:mod:`minlqg_env.benchmark`). Options of ``train.py`` not listed here (``--learning-rate``,
``--n-agents``, ``--eval-episodes``, ``--Q``, ...) are passed through to every trial.

Algorithms, by family (:func:`algo_families`): the ``train.py`` ones (SB3 ``ppo``, ``sac``, ``td3``);
BenchMARL's ``mappo``, ``ippo``, ``masac``, ``iddpg`` (:mod:`minlqg_env.benchmark.marl`: BenchMARL's own
algorithm configs on the native TorchRL environment, the budget in agent-steps converted to BenchMARL's
frames; ``--benchmarl FIELD=VALUE`` sets other fields of its configs; needs the ``torchrl`` extra, else the
sweep is refused); RLlib's ``rllib-ppo`` (:mod:`minlqg_env.benchmark.rllib_ppo`, only in RLlib's own
virtualenv ``.venv-rllib``, else the sweep is refused); and fictitious play, ``fp-exact``
(exact best responses, the reference) and ``fp-ppo`` (PPO best responses), for ``--fp-iterations``
iterations on a population of ``--n-agents`` (:data:`minlqg_env.benchmark.trials.FP_ALGOS`), all scored
alike. An unknown name is refused with the closest ones. Besides the files above the sweep writes
``OUT/marl_eval.json`` (BenchMARL's JSON for marl-eval) and ``OUT/performance_profile.png``.

Examples::

    python -m minlqg_env.benchmark --algos ppo,sac --games paper,paper-q10 --seeds 0-2 --out runs/benchmark/small
    python -m minlqg_env.benchmark --algos ppo,sac,td3 --games paper,paper-q10,planar-3,hetero-2,my_game.toml \\
        --seeds 0-4 --workers 2 --out runs/benchmark/full
    python -m minlqg_env.benchmark --algos ppo,mappo,ippo,masac,iddpg --games paper --out runs/benchmark/marl
    python -m minlqg_env.benchmark --backend ray --ray-address auto --out /shared/runs/benchmark/full ...

Resumable: a rerun with the same ``--out`` skips the trials that are complete (their result file
in ``OUT/trials/`` says ok), retries the failed ones and runs any new ones (more seeds, games or
algorithms); the ``train.py`` options must be those the folder was started with. A failed trial
is recorded (``results.csv`` status and error, its log in ``OUT/logs/``) and does not stop the
sweep; the exit code is then 1. Every option is checked before any work (one ``error:`` line,
exit code 2). Ctrl-C stops the sweep (exit code 130) and keeps every complete trial.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shlex
import sys
from pathlib import Path
from typing import Any

from minlqg_env import suite
from minlqg_env.commands.arguments import (
    command_parser,
    interruptible,
    positive_float,
    positive_int,
    prog_name,
    writable_dir_problem,
)
from minlqg_env.commands.game_options import add_game_arguments, game_error, game_overrides
from minlqg_env.io import atomic_write_json, one_line
from minlqg_env.params import MinLQGParams
from minlqg_env.training import ALGOS, hyperparameters
from minlqg_env.training.defaults import option_name
from minlqg_env.training.games import game_name, is_game_file, load_game, named_game

__all__ = ["SWEEP_FILE", "build_parser", "main", "parse_seeds", "run", "sweep_algos", "trial"]

PROG = ("minlqg-benchmark", "python -m minlqg_env.benchmark")
SWEEP_FILE = "sweep.json"
_CONTROLLED = ("--algo", "--seed", "--out", "--name", "--eval-only", "--model", "--overwrite", "--no-progress")


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"0,2,5-6"`` -> ``[0, 2, 5, 6]`` (``ValueError`` otherwise)."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        if not lo.strip().isdigit() or (sep and not hi.strip().isdigit()):
            raise ValueError(f"expected seeds like 0-4 or 0,2,5-6, got {text!r}")
        a, b = int(lo), int(hi) if sep else int(lo)
        if b < a:
            raise ValueError(f"a seed range must be increasing, got {part.strip()!r}")
        seeds += [s for s in range(a, b + 1) if s not in seeds]
    return seeds


def algo_families() -> dict[str, tuple[str, ...]]:
    """The sweep's algorithms by family: SB3 (``train.py``'s), BenchMARL (:data:`minlqg_env.benchmark.marl.MARL_ALGOS`),
    fictitious play (:data:`minlqg_env.benchmark.trials.FP_ALGOS`) and RLlib
    (:data:`minlqg_env.benchmark.rllib_ppo.RLLIB_ALGOS`; imported when called, so that a Ctrl-C while the command
    starts is still caught)."""
    from minlqg_env.benchmark.trials import FP_ALGOS, MARL_ALGOS, RLLIB_ALGOS

    return {
        "SB3": ALGOS,
        "BenchMARL": tuple(MARL_ALGOS),
        "fictitious play": tuple(FP_ALGOS),
        "RLlib": tuple(RLLIB_ALGOS),
    }


def sweep_algos() -> tuple[str, ...]:
    """The algorithms of a sweep, every family's (:func:`algo_families`)."""
    return tuple(a for family in algo_families().values() for a in family)


FAMILY_NEEDS = {
    "BenchMARL": (("benchmarl", "torchrl", "tensordict"), 'pip install "minlqg_env[torchrl]"'),
    "RLlib": (
        ("ray.rllib",),
        "RLlib has its own lock and virtualenv: run the sweep in .venv-rllib (pip install -c constraints-rllib.txt "
        '-e ".[train,plot,dev,bench,rllib]"; docs/ecosystem.md, RLlib)',
    ),
}
"""What each family's trials import, and how to install it (a sweep asking for the family without it is refused)."""


def _algos_problem(algos: list[str]) -> str | None:
    """Why ``--algos`` cannot run here (an unknown name, with the closest ones; a family whose framework is missing)."""
    import difflib

    known = sweep_algos()
    for algo in algos:
        if algo not in known:
            close = difflib.get_close_matches(algo, known, n=2, cutoff=0.5)
            hint = f"did you mean {' or '.join(close)}? " if close else ""
            return f"--algos: unknown algorithm {algo!r}; {hint}choose from {_families_text()}"
    for family, members in algo_families().items():
        asked = [a for a in algos if a in members]
        modules, install = FAMILY_NEEDS.get(family, ((), ""))
        missing = [m for m in modules if not _importable(m)]
        if asked and missing:
            needs = ", ".join(missing)
            return f"--algos {','.join(asked)}: {family} trials need {needs}, not installed here: {install}"
    return None


def _importable(module: str) -> bool:
    """Whether ``module`` is installed: found, for a top-level name (not imported); imported, for a dotted one (the
    ``ray`` wheel ships ``ray.rllib``, which imports only where RLlib's own dependencies are installed)."""
    if "." not in module:
        return importlib.util.find_spec(module) is not None
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


def _families_text() -> str:
    """``SB3: ppo, sac, td3; BenchMARL: mappo, ...``."""
    return "; ".join(f"{family}: {', '.join(members)}" for family, members in algo_families().items())


def _seeds_type(text: str) -> list[int]:
    try:
        return parse_seeds(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


_seeds_type.metavar = "SEEDS"  # type: ignore[attr-defined]


def _names(text: str) -> list[str]:
    items = [s.strip() for s in text.split(",")]
    if not items or any(not s for s in items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list without empty items, got {text!r}")
    return list(dict.fromkeys(items))


def _field_value(text: str) -> tuple[str, str]:
    """``"lr=3e-4"`` -> ``("lr", "0.0003")``: the field and its value as JSON (a value that is not JSON is a string)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE, got {text!r}")
    try:
        parsed = json.loads(value)
    except ValueError:
        parsed = value.strip()
    return name.strip(), json.dumps(parsed)


_field_value.metavar = "FIELD=VALUE"  # type: ignore[attr-defined]


def _benchmarl(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[list[str]]:
    """``--benchmarl``'s ``[field, JSON value]`` pairs, checked against BenchMARL's configs (the last one of a field
    wins)."""
    from minlqg_env.benchmark.marl import MARL_ALGOS

    pairs = dict(args.benchmarl)
    asked = [a for a in args.algos if a in MARL_ALGOS]
    if pairs and not asked:
        parser.error(f"--benchmarl: no BenchMARL algorithm in --algos ({', '.join(MARL_ALGOS)})")
    if pairs:
        from minlqg_env.integrations.benchmarl import checked_overrides

        try:
            checked_overrides({k: json.loads(v) for k, v in pairs.items()}, asked)
        except ValueError as exc:
            parser.error(f"--benchmarl {exc}")
    return [[k, v] for k, v in pairs.items()]


def build_parser() -> argparse.ArgumentParser:
    from minlqg_env.benchmark.sweep import BACKENDS

    p = command_parser(  # no abbreviations: one must not hide a train.py option (--algo is not --algos)
        PROG,
        "Sweep algorithms x games x seeds: one train.py run (or fictitious-play run) per trial, then results.csv, "
        "marl_eval.json, leaderboard.md (IQM and bootstrap CIs over seeds), curves.png and performance_profile.png. "
        "Resumable; other train.py options "
        "(e.g. --learning-rate, --n-agents, --eval-episodes) are passed through to every trial.",
    )
    g = p.add_argument_group("sweep")
    g.add_argument(
        "--algos",
        type=_names,
        default="ppo",
        metavar="A1,A2",
        help=f"algorithms, of the families {_families_text()} (BenchMARL: the torchrl extra; RLlib: its own "
        "virtualenv .venv-rllib; docs/benchmarks.md)",
    )
    g.add_argument(
        "--games",
        type=_names,
        default=None,
        metavar="G1,G2",
        help=f"games: suite games ({', '.join(suite.names())}), random games random:SEED or random:A-B "
        "(minlqg_env.suite.random_game), or game files (.toml, .json); default paper",
    )
    g.add_argument("--seeds", type=_seeds_type, default="0-2", help="training seeds, e.g. 0-4 or 0,2,5-6")
    g.add_argument("--timesteps", type=positive_int, help="agent-steps per trial (default: train.py's per algorithm)")
    g.add_argument(
        "--fp-iterations", type=positive_int, default=30, help="fp-exact, fp-ppo: fictitious-play iterations"
    )
    g.add_argument(
        "--benchmarl",
        type=_field_value,
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="BenchMARL trials: a field of BenchMARL's experiment, algorithm or model config, VALUE in JSON "
        "(e.g. lr=0.0003, on_policy_n_minibatch_iters=10, num_cells=[64,64]); repeatable",
    )
    g.add_argument("--reference", help="the algorithm the others are compared with (default: the first of --algos)")
    g.add_argument("--out", required=True, help="the sweep's folder, e.g. runs/benchmark/NAME (resumed if it exists)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar (one line per trial still)")
    b = p.add_argument_group("backend")
    b.add_argument("--backend", choices=BACKENDS, default="local", help="a local process pool, or Ray tasks")
    b.add_argument("--workers", type=positive_int, default=2, help="local backend: trials at a time")
    b.add_argument("--cpus-per-trial", type=positive_float, default=1.0, help="Ray backend: num_cpus of each task")
    b.add_argument(
        "--ray-address",
        help="Ray backend: an existing cluster, e.g. auto or ray://host:10001 (default: the Ray instance of this "
        "process, else a new local one)",
    )
    add_game_arguments(p)
    return p


def _game_problem(game: str) -> str | None:
    if is_game_file(game):
        try:
            MinLQGParams.from_file(game)
        except (OSError, ValueError) as exc:
            return f"--games {game}: {one_line(exc)}"
        return None
    try:
        named_game(game)
    except ValueError as exc:
        return f"--games {game}: {one_line(exc)} (or a .toml / .json game file)"
    return None


def _games(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    given = [
        f"{o} {v if isinstance(v, str) else ','.join(v)}"
        for o, v in (("--games", args.games), ("--preset", args.preset), ("--game", args.game))
        if v is not None
    ]
    if len(given) > 1:
        parser.error(f"{' and '.join(given)} both name the games; use one of them (--games takes a list)")
    try:
        games = suite.expand_games(args.games or [x for x in (args.preset, args.game) if x is not None] or ["paper"])
    except ValueError as exc:
        parser.error(f"--games {exc}")
    overrides = game_overrides(args)
    for game in games:
        problem = _game_problem(game)
        if problem:
            parser.error(problem)
        if overrides:  # every trial plays the game with the overrides: it must load, before any folder is made
            try:
                load_game(game, None, overrides)
            except ValueError as exc:
                parser.error(f"--games {game}: {game_error(exc)}")
    games = [str(Path(g).absolute()) if is_game_file(g) else g for g in games]
    labels = [game_name(g) for g in games]
    if len(set(labels)) != len(labels):
        parser.error(f"--games: two games have the same name ({', '.join(labels)}); rename a game file")
    return games


def _train_parser(prog: str, sweep_parser: Any = None) -> argparse.ArgumentParser:
    """``train.py``'s parser under the benchmark's name; an unknown option's hint also looks at ``sweep_parser``'s."""
    from minlqg_env.commands import train

    tparser = train.build_parser()
    tparser.prog = prog
    if sweep_parser is not None:
        tparser.also_known, tparser.withheld = tuple(sweep_parser.known_options()), _CONTROLLED
    return tparser


def trial(
    algo: str,
    game: str,
    seed: int,
    train_args: list[str] | tuple[str, ...] = (),
    fp_iterations: int = 30,
    benchmarl: list | tuple = (),
) -> Any:
    """The :class:`~minlqg_env.benchmark.Trial` of ``algo`` on ``game`` with ``seed``, sharing the
    ``train.py`` options ``train_args`` (as a sweep's ``sweep.json`` records them), for fictitious
    play ``fp_iterations``, for BenchMARL the ``[field, JSON value]`` pairs ``benchmarl``."""
    from minlqg_env.benchmark.trials import Trial
    from minlqg_env.commands import train

    targs = _train_parser(prog_name(*PROG)).parse_args(list(train_args))
    shared = train.config_from_args(targs, MinLQGParams.paper(), [])
    overrides = tuple(game_overrides(targs).items())
    pairs = tuple((str(k), str(v)) for k, v in benchmarl)
    return Trial(algo, game, seed, shared, overrides, tuple(train_args), fp_iterations, pairs)


def _train_args(parser: argparse.ArgumentParser, args: argparse.Namespace, extra: list[str]) -> list[str]:
    """The ``train.py`` options shared by the trials, checked with ``train.py``'s own parser."""
    from minlqg_env.commands import train

    for option in extra:
        name = option.split("=", 1)[0]
        if name in (*_CONTROLLED, "--preset", "--game"):
            parser.error(f"{name}: set by the benchmark for each trial (use --algos, --games, --seeds, --out)")
    passed = [*extra, *(["--timesteps", str(args.timesteps)] if args.timesteps else [])]
    for key, value in game_overrides(args).items():
        passed += [f"--{key}", repr(value)]
    targs = _train_parser(parser.prog, parser).parse_args(passed)  # a bad value: one error line, exit 2
    given = [key for key in train.hyperparameter_overrides(targs) if key != "timesteps"]  # the budget: every family
    if given and not any(a in ALGOS for a in args.algos):  # else silently unused: refused
        parser.error(
            f"{option_name(given[0])}: a hyperparameter of the SB3 trials ({', '.join(ALGOS)}), and --algos has none "
            "(BenchMARL trials take --benchmarl FIELD=VALUE)"
        )
    for algo in (a for a in args.algos if a in ALGOS):
        try:
            hyperparameters(algo, train.hyperparameter_overrides(targs))
        except ValueError as exc:
            parser.error(str(exc))
    return passed


def _out_problem(out: Path, train_args: list[str], fp_iterations: int, benchmarl: list | None = None) -> str | None:
    problem = writable_dir_problem(out, "--out")
    if problem or not out.exists() or not any(out.iterdir()):
        return problem
    sweep = out / SWEEP_FILE
    if not sweep.is_file():
        return f"--out {out}: the folder exists and is not a benchmark folder (it has no {SWEEP_FILE})"
    try:
        record = json.loads(sweep.read_text(encoding="utf-8"))
        recorded, iterations = record.get("train_args"), record.get("fp_iterations", 30)
        settings = record.get("benchmarl", [])
    except (OSError, ValueError, AttributeError):
        return f"--out {out}: {SWEEP_FILE} is not readable; choose another --out"
    if recorded != train_args:
        return (
            f"--out {out}: holds a sweep with other train.py options ({shlex.join(recorded or []) or 'none'}); "
            "rerun with those, or choose another --out"
        )
    if iterations != fp_iterations:
        return f"--out {out}: holds a sweep with --fp-iterations {iterations}; rerun with it, or choose another --out"
    if settings != (benchmarl or []):
        shown = " ".join(f"--benchmarl {k}={v}" for k, v in settings) or "no --benchmarl"
        return f"--out {out}: holds a sweep with {shown}; rerun with those, or choose another --out"
    return None


def _check(
    parser: argparse.ArgumentParser, args: argparse.Namespace, extra: list[str]
) -> tuple[list, list[str], list[list[str]]]:
    problem = _algos_problem(args.algos)
    if problem:
        parser.error(problem)
    args.reference = args.reference or args.algos[0]
    if args.reference not in args.algos:
        parser.error(f"--reference {args.reference}: not one of --algos ({', '.join(args.algos)})")
    if args.backend != "ray" and args.ray_address is not None:
        parser.error("--ray-address is only used with --backend ray")
    if args.backend == "ray" and importlib.util.find_spec("ray") is None:
        parser.error("--backend ray needs Ray Core: pip install 'minlqg_env[ray]' (or pip install ray)")
    games = _games(parser, args)
    train_args = _train_args(parser, args, extra)
    benchmarl = _benchmarl(parser, args)
    problem = _out_problem(Path(args.out), train_args, args.fp_iterations, benchmarl)
    if problem:
        parser.error(problem)
    trials = [
        trial(a, g, s, train_args, args.fp_iterations, benchmarl) for g in games for a in args.algos for s in args.seeds
    ]
    return trials, train_args, benchmarl


def run(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Check every option, run the sweep (skipping complete trials), write its outputs; return the results."""
    from minlqg_env.benchmark.outputs import write_outputs
    from minlqg_env.benchmark.sweep import run_sweep

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    trials, train_args, benchmarl = _check(parser, args, extra)
    out = Path(args.out).absolute()
    out.mkdir(parents=True, exist_ok=True)
    command = f"{prog_name(*PROG)} {shlex.join(argv)}"
    atomic_write_json(
        out / SWEEP_FILE,
        {"command": command, "train_args": train_args, "fp_iterations": args.fp_iterations, "benchmarl": benchmarl},
    )
    print(f"{len(trials)} trial(s): {', '.join(args.algos)} x {len(trials) // len(args.algos)} game-seed(s) -> {out}")
    try:
        results = run_sweep(
            trials,
            out,
            backend=args.backend,
            workers=args.workers,
            cpus_per_trial=args.cpus_per_trial,
            ray_address=args.ray_address,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        from minlqg_env.benchmark.trials import is_complete

        done = sum(is_complete(t, out) for t in trials)
        print(
            f"{parser.prog}: interrupted; {done} of {len(trials)} trial(s) are complete in {out}: rerun the same "
            "command to resume",
            file=sys.stderr,
            flush=True,
        )
        raise SystemExit(130) from None
    written = write_outputs(results, out, args.reference, command=command)
    failed = [r["row"]["trial"] for r in results if r["row"]["status"] != "ok"]
    print(f"wrote {', '.join(str(p) for p in written)}")
    if failed:
        print(f"{len(failed)} trial(s) failed: {', '.join(failed)} (errors in results.csv, logs in {out / 'logs'})")
    return results


@interruptible(PROG, "interrupted; rerun the same command to resume")
def main(argv: list[str] | None = None) -> int:
    """The command: :func:`run`; exit code 0, or 1 when a trial failed, 130 on Ctrl-C (the console entry
    ``minlqg-benchmark``)."""
    results = run(argv)
    return 1 if any(r["row"]["status"] != "ok" for r in results) else 0


if __name__ == "__main__":  # python -m minlqg_env.commands.benchmark: Ctrl-C handed back to main (minlqg_launch)
    import minlqg_launch  # not `from ... import run`: the module may have its own run

    sys.exit(minlqg_launch.run(main, "python -m minlqg_env.commands.benchmark"))
