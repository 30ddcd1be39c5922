"""Command flow: every command-line option of every command reaches what uses it, in the right place.

tests/test_argument_flow.py's check for the commands of ``minlqg_env/commands`` (``minlqg-train`` / ``train.py``,
``minlqg-evaluate``, ``minlqg-learn``, ``minlqg-benchmark``, ``minlqg-figures``): the bug class "an option not passed
on, passed into another field, read from another ``args`` attribute, or a ``0`` / ``False`` taken as missing".

Each command's ``main(argv)`` runs through its real parser and real checks; only the expensive library call it ends
in is replaced by a recording stub (:data:`STUBS`: ``training.train`` and ``score_and_report`` for train.py,
``evaluate`` / ``finite_n_study`` for minlqg-evaluate -- which then score at a tiny size, so the command ends --,
``fictitious_play`` and ``distill`` for minlqg-learn, ``run_sweep`` and ``write_outputs`` for minlqg-benchmark, the
three ``figure_*`` makers for minlqg-figures, which return an empty 1 x 1 inch figure that the command saves). A stub
records the arguments it was called with, by the real function's parameter names, and stops the command (a private
exception) unless the case asks for more of it (:attr:`Case.stop`). A run's record is those calls, the order they
were made in, the exit code and ``error:`` line of a refused command line, torch's thread count after the run (train,
learn) and the files the command wrote in its (temporary) working folder (a PNG as its size in pixels, a JSON file
as its content without its timings and command line).

For each entry of :data:`CASES` (``"command:dest"``; a ``[...]`` suffix names another code path of one option, e.g.
``train:eval_seed[eval-only]``) the command runs on a base command line and on it with the option changed alone to
another valid value (``0``, ``False``, ``--no-...`` where valid, to catch a falsy value taken as missing):

* the two records differ (an option dropped, or read from nowhere, gives the same record);
* the record holds, at :attr:`Case.where`, exactly the value given on the command line (``--eval-episodes 3`` is
  ``TrainConfig.eval_episodes == 3``), and the base run something else (or :attr:`Case.base_value`: a ``--model``
  run's own settings);
* nothing else changed but :attr:`Case.where` and what :attr:`Case.also` names (an option copied into another field
  too, or into another field instead, changes that field).

The train.py options that ``minlqg-benchmark`` passes through to its trials are checked too (:data:`PASSED_THROUGH`):
each train.py case whose value lands in the ``TrainConfig`` must land in the same field of the trials' shared config.

Completeness: :func:`test_every_option_is_covered_or_exempt` builds every command's parser (:data:`COMMANDS`) and
lists the ``dest`` of every option (``--help`` aside); each must be in :data:`CASES` or in :data:`EXEMPT` with a
one-line reason. A new option makes it fail until it has a case: add one to the command's table below (its base
command line, the option changed, where its value must land), or a stub to :data:`STUBS` for a new library call.
The commands' seeds are covered here (tests/test_seed_flow.py checks the library's seeds, not the command lines').
"""

from __future__ import annotations

import contextlib
import dataclasses
import fnmatch
import functools
import importlib
import inspect
import io
import json
import shutil
import struct
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import same

pytest.importorskip("stable_baselines3")

from minlqg_env.params import MinLQGParams, preset  # noqa: E402

COMMANDS = {
    "train": "minlqg_env.commands.train",
    "evaluate": "minlqg_env.commands.evaluate",
    "learn": "minlqg_env.commands.learning",
    "benchmark": "minlqg_env.commands.benchmark",
    "figures": "minlqg_env.commands.figures",
}
"""Each command's module: its ``build_parser()`` and its ``main(argv)``."""

ANY = object()
"""As :attr:`Case.value`: any value, the path must only exist in the other run's record."""
_UNSET = object()
_THREADS = 3
"""torch's thread count set before every run (no option gives it): a run that sets another shows."""
IGNORED = {"command", "started", "timings"}
"""Record keys left out: the command line echoed, the time a run started, the timings of a report."""


class _Stop(Exception):
    """Raised by a recording stub: the command stops there, before its work."""


# ------------------------------------------------------------------------------------------ the records
class Recorder:
    """The calls the stubs of one run received, by name (the real function's parameters, defaults applied)."""

    def __init__(self, stop: tuple[str, ...]) -> None:
        self.stop = stop
        self.calls: dict[str, dict[str, Any]] = {}
        self.order: list[str] = []
        self._inside = 0  # > 0 while a stub's ``then`` runs: the real calls it makes are not the command's

    def stub(self, name: str, real: Callable, then: Callable[[dict], Any] | None = None, key: str | None = None):
        """A stand-in for ``real`` that records its arguments under ``name`` (``name:<argument key>`` when
        ``key`` names an argument, for a function called once per policy; ``#2``, ``#3``... for a second, third
        call), then stops the command (``name`` in :attr:`stop`) or returns ``then(arguments)``."""
        signature = inspect.signature(real)

        @functools.wraps(real)
        def recording(*args: Any, **kwargs: Any) -> Any:
            if self._inside:
                return real(*args, **kwargs)
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            arguments = dict(bound.arguments)
            label = first = name if key is None else f"{name}:{arguments[key]}"
            for n in range(2, 100):
                if label not in self.calls:
                    break
                label = f"{first}#{n}"
            self.calls[label] = arguments
            self.order.append(label)
            if name in self.stop:
                raise _Stop
            if then is None:
                return None
            self._inside += 1
            try:
                return then(arguments)
            finally:
                self._inside -= 1

        return recording


def _stand_in(params: MinLQGParams) -> Any:
    """An :class:`Equilibrium` of ``params`` at the uniform CDM, not solved (the tiny scorings need one)."""
    from minlqg_env.mfg import Equilibrium

    return Equilibrium(params=params, cdm=np.full((params.k, params.l), 1.0 / params.l), residual=0.0, method="-")


def _stub_train(mp: pytest.MonkeyPatch, rec: Recorder) -> None:
    from minlqg_env import training
    from minlqg_env.training import scoring

    mp.setattr(training, "train", rec.stub("train", training.train))
    mp.setattr(scoring, "score_and_report", rec.stub("score_and_report", scoring.score_and_report))


def _stub_evaluate(mp: pytest.MonkeyPatch, rec: Recorder) -> None:
    from minlqg_env import evaluation

    real_evaluate, real_study = evaluation.evaluate, evaluation.finite_n_study

    def tiny_evaluate(a: dict) -> Any:  # the command's policy and game, scored at a tiny size
        settings = {"n_agents": 2, "n_steps": 2, "episodes": 1, "seed": a["seed"], "progress": False}
        eq = _stand_in(a["params"])
        return real_evaluate(
            a["policy"], a["params"], equilibrium=eq, action_bound=a["action_bound"], name=a["name"], **settings
        )

    def tiny_study(a: dict) -> Any:
        settings = {"n_steps": 2, "agents_per_size": 2, "min_episodes": 1, "seed": a["seed"], "progress": False}
        return real_study(a["policy"], a["params"], [2], equilibrium=_stand_in(a["params"]), **settings)

    mp.setattr(evaluation, "evaluate", rec.stub("evaluate", real_evaluate, tiny_evaluate, key="name"))
    mp.setattr(evaluation, "finite_n_study", rec.stub("finite_n_study", real_study, tiny_study))


@functools.cache
def _learning_result() -> Any:
    """A real result of fictitious play, tiny (what the command writes and distils when it goes on)."""
    from minlqg_env.learning import fictitious_play

    return fictitious_play(MinLQGParams.paper(), "exact", 1, progress=False, n_agents=6, n_steps=3, episodes=1)


def _stub_learn(mp: pytest.MonkeyPatch, rec: Recorder) -> None:
    from minlqg_env import learning

    distill = importlib.import_module("minlqg_env.learning.distill")
    result = _learning_result()
    mp.setattr(learning, "fictitious_play", rec.stub("fictitious_play", learning.fictitious_play, lambda a: result))
    mp.setattr(distill, "distill", rec.stub("distill", distill.distill))


def _stub_benchmark(mp: pytest.MonkeyPatch, rec: Recorder) -> None:
    from minlqg_env.benchmark import outputs, sweep

    mp.setattr(sweep, "run_sweep", rec.stub("run_sweep", sweep.run_sweep, lambda a: []))
    mp.setattr(outputs, "write_outputs", rec.stub("write_outputs", outputs.write_outputs, lambda a: []))


def _stub_figures(mp: pytest.MonkeyPatch, rec: Recorder) -> None:
    from matplotlib.figure import Figure

    from minlqg_env.plots import paper

    for name in ("figure_distribution", "figure_density_evolution", "figure_fixed_points"):
        mp.setattr(paper, name, rec.stub(name, getattr(paper, name), lambda a: Figure(figsize=(1, 1))))


STUBS: dict[str, Callable[[pytest.MonkeyPatch, Recorder], None]] = {
    "train": _stub_train,
    "evaluate": _stub_evaluate,
    "learn": _stub_learn,
    "benchmark": _stub_benchmark,
    "figures": _stub_figures,
}
"""How each command's expensive calls are replaced by recording stubs."""
STOP = {
    "train": ("train", "score_and_report"),
    "evaluate": (),
    "learn": ("fictitious_play", "distill"),
    "benchmark": (),
    "figures": (),
}
"""The stubs that stop each command (the others return: the command goes on), unless a case says otherwise."""
THREADS = {"train", "learn"}
"""The commands that set torch's thread count (``--threads``)."""


def _plain(value: Any, places: Mapping[str, str]) -> Any:
    """``value`` as plain data (dicts, lists, numbers, strings), the folders of ``places`` named by their key."""
    if isinstance(value, (str, Path)):
        text = str(value)
        for path, tag in places.items():
            text = text.replace(path, tag)
        return text
    if value is None or isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, MinLQGParams):
        return _plain(value.to_dict(), places)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _plain({f.name: getattr(value, f.name) for f in dataclasses.fields(value)}, places)
    if isinstance(value, Mapping):
        return {str(k): _plain(v, places) for k, v in value.items() if k not in IGNORED and "seconds" not in str(k)}
    if isinstance(value, (list, tuple)):
        return [_plain(v, places) for v in value]
    if callable(value) and hasattr(value, "__name__"):
        return f"<function {value.__name__}>"
    return f"<{type(value).__name__}>"


def _png_size(path: Path) -> list[int]:
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return [width, height]


def _files(folder: Path) -> dict[str, Any]:
    """The files under ``folder`` (hidden ones aside): a PNG's size in pixels, a JSON file's content, else ``True``."""
    out: dict[str, Any] = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if path.is_dir() or any(part.startswith(".") for part in rel.parts):
            continue
        if path.suffix == ".png":
            out[rel.as_posix()] = _png_size(path)
        elif path.suffix == ".json":
            out[rel.as_posix()] = json.loads(path.read_text(encoding="utf-8"))
        else:
            out[rel.as_posix()] = True
    return out


def _error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if "error:" in line]
    return lines[-1] if lines else ""


def _execute(command: str, argv: list[str], stop: tuple[str, ...], setup: str | None, places: Places) -> dict:
    """One run of ``command``'s ``main(argv)`` in a new working folder, its expensive calls stubbed: its record."""
    tags = {str(path): f"<{name}>" for name, path in places.paths.items()}  # made (unstubbed) before the stubs
    main = importlib.import_module(COMMANDS[command]).main
    torch = importlib.import_module("torch") if command in THREADS else None
    threads = torch.get_num_threads() if torch else None
    rec = Recorder(stop)
    record: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
        cwd = Path(tmp).resolve()
        mp.chdir(cwd)
        if setup is not None:
            SETUPS[setup](cwd)
        STUBS[command](mp, rec)
        if torch:
            torch.set_num_threads(_THREADS)
        stdout, stderr = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
                code = main(argv)
            record["outcome"] = f"exit {code}"
        except _Stop:
            record["outcome"] = "stopped"
        except SystemExit as exc:
            record["outcome"] = f"exit {exc.code}"
            record["error"] = _error_line(stderr.getvalue())
        finally:
            if torch:
                record["torch_threads"] = torch.get_num_threads()
                torch.set_num_threads(threads)
        record.update(calls=rec.order, **rec.calls, files=_files(cwd))
        return _plain(record, {str(cwd): "<cwd>", tmp: "<cwd>", **tags})


_RECORDS: dict[tuple, dict] = {}


def _record(command: str, argv: tuple[str, ...], case: Case, places: Places) -> dict:
    """The record of ``command`` on ``argv`` (``{run_a}``-style placeholders filled), cached: a base run is shared."""
    stop = STOP[command] if case.stop is None else case.stop
    key = (command, argv, stop, case.setup)
    if key not in _RECORDS:
        filled = [a.format(**places.paths) if "{" in a else a for a in argv]
        _RECORDS[key] = _execute(command, filled, stop, case.setup, places)
    return _RECORDS[key]


def _flat(value: Any, path: tuple = ()) -> dict[tuple, Any]:
    if isinstance(value, dict) and value:
        return {k: v for key, item in value.items() for k, v in _flat(item, (*path, key)).items()}
    if isinstance(value, list) and value:
        return {k: v for i, item in enumerate(value) for k, v in _flat(item, (*path, i)).items()}
    return {path: value}


_MISSING = object()


def _at(record: dict, path: tuple) -> Any:
    """The value at ``path`` in ``record`` (keys of dicts, indices of lists), or :data:`_MISSING`."""
    value: Any = record
    for key in path:
        try:
            value = value[key]
        except (KeyError, IndexError, TypeError):
            return _MISSING
    return value


def _under(key: tuple, prefix: tuple) -> bool:
    """Whether the record path ``key`` is ``prefix`` or below it (each key of ``prefix`` an fnmatch pattern)."""
    if len(key) < len(prefix):
        return False
    return all(fnmatch.fnmatchcase(str(k), str(p)) for k, p in zip(key[: len(prefix)], prefix, strict=True))


# ------------------------------------------------------------------------------------------ the saved runs
TINY = (
    *("--n-agents", "8", "--n-steps", "10", "--timesteps", "160", "--eval-agents", "20", "--eval-episodes", "1"),
    *("--no-progress", "--no-baselines", "--no-plot", "--eval-freq", "0", "--max-train-minutes", "0", "--M", "400"),
)
"""A train.py run of a few seconds (the saved model of the ``--model`` cases), on a game that is not the default
(``M = 400``: a game option given to score it must apply to its game, not to the paper's)."""
OWN_A = {"n_agents": 7, "n_steps": 9, "episodes": 3, "seed": 11}
OWN_B = {"n_agents": 6, "n_steps": 8, "episodes": 2, "seed": 13}
"""The evaluation settings that the runs ``{run_a}`` and ``{run_b}`` record (their ``report.json``)."""


class Places:
    """The saved runs the cases name (``{run_a}``, ``{run_b}``: a tiny trained run recording :data:`OWN_A`,
    :data:`OWN_B`; ``{interrupted}``: the same run as a Ctrl-C checkpoint of :data:`TINY`), made when first asked."""

    def __init__(self, factory: pytest.TempPathFactory) -> None:
        self._factory = factory

    @functools.cached_property
    def paths(self) -> dict[str, Path]:
        from minlqg_env.commands import train

        root = self._factory.mktemp("saved-runs")
        run = root / "trained"
        with contextlib.redirect_stdout(io.StringIO()):
            train.run([*TINY, "--out", str(run)])
        out = {}
        for name, own in (("run_a", OWN_A), ("run_b", OWN_B)):
            out[name] = shutil.copytree(run, root / name)
            report = json.loads((run / "report.json").read_text())
            (out[name] / "report.json").write_text(json.dumps({**report, "evaluation": own}))
        out["interrupted"] = shutil.copytree(run, root / "interrupted")
        config = json.loads((run / "config.json").read_text())
        (out["interrupted"] / "config.json").write_text(json.dumps({**config, "interrupted": True}))
        (out["interrupted"] / "report.json").unlink()
        return out


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    return Places(tmp_path_factory)


def _finished(folder: str) -> Callable[[Path], None]:
    def setup(cwd: Path) -> None:
        (cwd / folder).mkdir()
        (cwd / folder / "report.json").write_text("{}")

    return setup


def _learned_policy(cwd: Path) -> None:
    _learning_result().policy.save(cwd / "learned")


SETUPS: dict[str, Callable[[Path], None]] = {
    "report in scored": _finished("scored"),
    "report in done": _finished("done"),
    "learned policy": _learned_policy,  # a policy folder of minlqg-learn (its policy.json), in learned/
}
"""What a case puts in the working folder before both of its runs."""


# ------------------------------------------------------------------------------------------ the table
@dataclasses.dataclass(frozen=True)
class Case:
    """A command line (``base``) and the option changed alone (``option``, appended); where its value must land."""

    option: tuple[str, ...]
    where: tuple | None = None  # a path in the other run's record (None: only "the records differ")
    value: Any = ANY  # exactly what must be there
    base: tuple[str, ...] = ()
    base_value: Any = _UNSET  # what the base run must have there (default: anything but ``value``)
    also: tuple[tuple, ...] = ()  # other paths (fnmatch patterns per key) the option may change
    stop: tuple[str, ...] | None = None  # the stubs that stop the command (default: STOP[command])
    setup: str | None = None  # a key of SETUPS
    scope: bool = True  # check that nothing else changed


def _case(option: str, where: tuple | None = None, value: Any = ANY, *, base: str = "", **kw: Any) -> Case:
    return Case(tuple(option.split()), where, value, tuple(base.split()), **kw)


PAPER_Q10 = _plain(preset("paper-q10"), {})
TC = ("train", "config")
HP = (*TC, "hyperparameters")
SR = ("score_and_report",)
EVAL_ONLY = "--eval-only --model {run_a} --out scored"


def _game_cases(command: str, game: tuple, also: tuple[tuple, ...]) -> dict[str, Case]:
    """The game options (commands/game_options.py) of a command whose game lands at ``game`` in the record."""
    overrides = {"A": ("0", [[0.0]]), "B": ("0.4", [[0.4]]), "sigma": ("0.5", [[0.5]]), "Q": ("0", [[0.0]])}
    overrides.update(R=("2", [[2.0]]), M=("50", [[50.0]]))
    cases = {
        f"{command}:{dest}": _case(f"--{dest} paper-q10", game, PAPER_Q10, also=also) for dest in ("game", "preset")
    }
    for dest, (text, value) in overrides.items():
        cases[f"{command}:{dest}"] = _case(f"--{dest} {text}", (*game, "types", 0, dest), value, also=also)
    cases[f"{command}:horizon"] = _case("--horizon 1.5", (*game, "horizon"), 1.5, also=also)
    return cases


TRAIN_CASES: dict[str, Case] = {
    "train:algo": _case("--algo sac", (*TC, "algorithm"), "sac"),
    "train:timesteps": _case("--timesteps 1000", (*TC, "timesteps"), 1000),
    "train:learning_rate": _case("--learning-rate 0.001", (*HP, "learning_rate"), 0.001),
    "train:learning_rate_final": _case("--learning-rate-final 0", (*HP, "learning_rate_final"), 0.0),
    "train:net_arch": _case("--net-arch 64,32", (*HP, "net_arch"), [64, 32]),
    "train:batch_size": _case("--batch-size 64", (*HP, "batch_size"), 64),
    "train:n_epochs": _case("--n-epochs 1", (*HP, "n_epochs"), 1),
    "train:gae_lambda": _case("--gae-lambda 0", (*HP, "gae_lambda"), 0.0),
    "train:gradient_steps": _case("--gradient-steps 2", (*HP, "gradient_steps"), 2, base="--algo sac"),
    "train:buffer_size": _case("--buffer-size 1000", (*HP, "buffer_size"), 1000, base="--algo sac"),
    "train:n_step_return": _case("--n-step-return 3", (*HP, "n_step_return"), 3, base="--algo sac"),
    "train:shaping": _case("--no-shaping", (*HP, "shaping"), False),
    "train:log_std_init": _case("--log-std-init 0", (*HP, "log_std_init"), 0.0),
    "train:max_train_minutes": _case("--max-train-minutes 1.5", (*TC, "max_train_minutes"), 1.5),
    "train:seed": _case("--seed 3", (*TC, "seed"), 3),
    "train:device": _case("--device auto", (*TC, "device"), "auto"),
    "train:threads": _case("--threads 2", (*TC, "threads"), 2, also=(("torch_threads",),)),
    "train:threads[torch]": _case("--threads 2", ("torch_threads",), 2, also=((*TC, "threads"),)),
    **_game_cases("train", (*TC, "game"), also=((*TC, "game_name"),)),
    "train:n_agents": _case("--n-agents 5", (*TC, "n_agents"), 5),
    "train:copies": _case("--copies 2", (*TC, "copies"), 2),
    "train:n_steps": _case("--n-steps 10", (*TC, "n_steps"), 10),
    "train:state_scale": _case("--state-scale 2", (*TC, "state_scale"), 2.0),
    "train:mean_scale": _case("--mean-scale 7", (*TC, "mean_scale"), 7.0),
    "train:action_bound": _case("--action-bound 3", (*TC, "action_bound"), 3.0),
    "train:eval_episodes": _case("--eval-episodes 3", (*TC, "eval_episodes"), 3),
    "train:eval_agents": _case("--eval-agents 10", (*TC, "eval_agents"), 10),
    "train:eval_seed": _case("--eval-seed 0", (*TC, "eval_seed"), 0),
    "train:no_baselines": _case("--no-baselines", (*TC, "baselines"), False),
    "train:eval_freq": _case("--eval-freq 0", (*TC, "eval_freq"), 0),
    "train:curve_agents": _case("--curve-agents 10", (*TC, "curve_agents"), 10),
    "train:curve_episodes": _case("--curve-episodes 1", (*TC, "curve_episodes"), 1),
    "train:out": _case("--out elsewhere", (*TC, "out"), "elsewhere"),
    "train:name": _case("--name mine", (*TC, "name"), "mine"),
    "train:overwrite": _case("--overwrite", (*TC, "overwrite"), True),
    "train:resume": _case(
        "--resume", (*TC, "resume"), True, base=" ".join(TINY) + " --out {interrupted}", scope=False
    ),  # the base is refused: its folder holds an interrupted run
    "train:no_progress": _case("--no-progress", ("train", "progress"), False),
    "train:no_plot": _case("--no-plot", (*TC, "plot"), False),
    "train:verbose": _case("--verbose 1", (*TC, "verbose"), 1),
    # --eval-only --model RUN: score a saved run with its own settings, the command line's overriding them
    "train:eval_only": _case(
        "--eval-only", (*SR, "label"), "ppo (trained)", base="--model {run_a} --out scored", scope=False
    ),  # the base is refused: --model without --eval-only
    "train:model": _case(
        "--model {run_b}",
        (*SR, "config", "eval_agents"),
        OWN_B["n_agents"],
        base=EVAL_ONLY,
        base_value=OWN_A["n_agents"],
        also=((*SR, "config", "eval_*"), (*SR, "config", "n_steps")),
    ),
    **{
        f"train:{dest}[eval-only]": _case(
            f"--{dest.replace('_', '-')} {text}",
            (*SR, "config", dest),
            value,
            base=EVAL_ONLY,
            base_value=OWN_A[own],
        )
        for dest, text, value, own in (
            ("eval_episodes", "1", 1, "episodes"),
            ("eval_agents", "10", 10, "n_agents"),
            ("eval_seed", "0", 0, "seed"),
            ("n_steps", "5", 5, "n_steps"),
        )
    },
    "train:out[eval-only]": _case("--out elsewhere", (*SR, "config", "out"), "elsewhere", base=EVAL_ONLY),
    "train:overwrite[eval-only]": _case(
        "--overwrite", (*SR, "config", "overwrite"), True, base=EVAL_ONLY, setup="report in scored", scope=False
    ),  # the base is refused: --out holds a report
    "train:Q[eval-only]": _case(
        "--Q 0.5",
        (*SR, "config", "game", "types", 0, "Q"),
        [[0.5]],
        base=EVAL_ONLY,
        base_value=[[0.1]],
        also=((*SR, "config", "game_name"), (*SR, "game_note")),
    ),
    "train:no_progress[eval-only]": _case("--no-progress", (*SR, "progress"), False, base=EVAL_ONLY),
}

EXPERT = ("evaluate:mfg-expert",)
MODEL = ("evaluate:model",)
STUDY = ("finite_n_study",)


def _settings_case(option: str, key: str, value: Any, base: str = "", base_value: Any = _UNSET) -> Case:
    """An evaluation setting: it reaches every ``evaluate`` call (the first one's checked, the others may move)."""
    first = MODEL if "--model" in base else EXPERT
    return _case(option, (*first, key), value, base=base, base_value=base_value, also=(("evaluate:*", key),))


EVALUATE_CASES: dict[str, Case] = {
    "evaluate:policy": _case(
        "--policy zero", ("evaluate:zero", "policy"), "<ZeroControl>", also=(("evaluate:zero",), ("calls",))
    ),
    "evaluate:policy[all]": _case(
        "--policy all", ("evaluate:random", "policy"), "<RandomPolicy>", also=(("evaluate:*",), ("calls",))
    ),
    "evaluate:model": _case("--model {run_a}", (*MODEL, "policy"), "<SB3Policy>", also=(("evaluate:*",), ("calls",))),
    "evaluate:model[policy folder]": _case(
        "--model learned",
        (*MODEL, "policy"),
        "<MixturePolicy>",
        setup="learned policy",
        also=(("evaluate:*",), ("calls",)),
    ),
    "evaluate:model[own settings]": _case(
        "--model {run_b}", (*MODEL, "n_agents"), 6, base="--model {run_a}", base_value=7, also=(("evaluate:*",),)
    ),
    **_game_cases("evaluate", (*EXPERT, "params"), also=()),
    "evaluate:Q[model]": _case(
        "--Q 0.5",
        (*MODEL, "params", "types", 0, "Q"),
        [[0.5]],
        base="--model {run_a}",
        base_value=[[0.1]],
        also=(("evaluate:*", "params", "types", 0, "Q"),),  # the run's own game (M = 400) otherwise
    ),
    "evaluate:n_agents": _settings_case("--n-agents 5", "n_agents", 5),
    "evaluate:n_steps": _settings_case("--n-steps 4", "n_steps", 4),
    "evaluate:episodes": _settings_case("--episodes 2", "episodes", 2),
    "evaluate:seed": _settings_case("--seed 3", "seed", 3),
    "evaluate:eval_seed": _settings_case("--eval-seed 3", "seed", 3),
    "evaluate:n_agents[model]": _settings_case("--n-agents 5", "n_agents", 5, "--model {run_a}", OWN_A["n_agents"]),
    "evaluate:n_steps[model]": _settings_case("--n-steps 4", "n_steps", 4, "--model {run_a}", OWN_A["n_steps"]),
    "evaluate:episodes[model]": _settings_case("--episodes 1", "episodes", 1, "--model {run_a}", OWN_A["episodes"]),
    "evaluate:seed[model]": _settings_case("--seed 0", "seed", 0, "--model {run_a}", OWN_A["seed"]),
    "evaluate:eval_seed[model]": _settings_case("--eval-seed 0", "seed", 0, "--model {run_a}", OWN_A["seed"]),
    "evaluate:finite_n": _case(
        "--finite-n 2,5", (*STUDY, "n_agents"), [2, 5], also=(STUDY, ("evaluate:*",), ("calls",), ("files",))
    ),
    "evaluate:n_steps[finite-n]": _case("--n-steps 4", (*STUDY, "n_steps"), 4, base="--finite-n 2"),
    "evaluate:seed[finite-n]": _case("--seed 3", (*STUDY, "seed"), 3, base="--finite-n 2"),
    "evaluate:no_progress[finite-n]": _case("--no-progress", (*STUDY, "progress"), False, base="--finite-n 2"),
    "evaluate:json": _case("--json out.json", ("files", "out.json", "policy"), "mfg-expert", also=(("files",),)),
    "evaluate:json[model]": _case(
        "--json out.json",
        ("files", "out.json", "scored_game", "source"),
        "run",
        base="--model {run_a}",
        also=(("files",),),
    ),
    "evaluate:no_progress": _case("--no-progress", (*EXPERT, "progress"), False),
}

FP = ("fictitious_play",)
SET = (*FP, "settings")
DIS = ("distill",)
PPO = "--best-response ppo"

LEARN_CASES: dict[str, Case] = {
    **_game_cases("learn", (*FP, "params"), also=()),
    "learn:best_response": _case(PPO, (*FP, "best_response"), "ppo", also=(("torch_threads",),)),
    "learn:scheme": _case("--scheme damped", (*SET, "scheme"), "damped"),
    "learn:damping": _case("--damping 0.2", (*SET, "damping"), 0.2),
    "learn:iterations": _case("--iterations 1", (*FP, "iterations"), 1),
    "learn:initial": _case("--initial destination-1", (*SET, "initial"), "destination-1"),
    "learn:keep_initial": _case("--keep-initial", (*SET, "keep_initial"), True),
    "learn:timesteps": _case("--timesteps 1000", (*SET, "timesteps"), 1000, base=PPO),
    "learn:no_warm_start": _case("--no-warm-start", (*SET, "warm_start"), False, base=PPO),
    "learn:lr_schedule": _case("--lr-schedule restarted", (*SET, "lr_schedule"), "restarted", base=PPO),
    "learn:later_peak": _case(
        "--later-peak 0.0001", (*SET, "later_peak"), 0.0001, base=f"{PPO} --lr-schedule restarted"
    ),
    "learn:budget_growth": _case("--budget-growth 1.5", (*SET, "budget_growth"), 1.5, base=PPO),
    "learn:observe_mean": _case("--no-observe-mean", (*SET, "observe_mean"), False, base=PPO),
    "learn:threads": _case("--threads 2", ("torch_threads",), 2, base=PPO),
    "learn:threads[distill]": _case("--threads 2", (*DIS, "threads"), 2, base="--distill", stop=("distill",)),
    "learn:distill": _case(
        "--distill",
        (*DIS, "mixture"),
        "<MixturePolicy>",
        stop=("distill",),
        also=(DIS, ("calls",), ("files",), ("outcome",)),
    ),
    "learn:distill_epochs": _case("--distill-epochs 3", (*DIS, "epochs"), 3, base="--distill", stop=("distill",)),
    "learn:distill_net_arch": _case(
        "--distill-net-arch 8,8", (*DIS, "net_arch"), [8, 8], base="--distill", stop=("distill",)
    ),
    "learn:n_agents": _case("--n-agents 5", (*SET, "n_agents"), 5),
    "learn:n_steps": _case("--n-steps 4", (*SET, "n_steps"), 4),
    "learn:episodes": _case("--episodes 2", (*SET, "episodes"), 2),
    "learn:seed": _case("--seed 3", (*SET, "seed"), 3),
    **{
        f"learn:{dest}[distill]": _case(
            f"--{dest.replace('_', '-')} {text}",
            (*DIS, dest),
            value,
            base="--distill",
            stop=("distill",),
            also=((*SET, dest),),
        )
        for dest, text, value in (("n_agents", "5", 5), ("n_steps", "4", 4), ("episodes", "2", 2), ("seed", "3", 3))
    },
    "learn:out": _case("--out mine", ("files", "mine/report.json", "params"), ANY, stop=(), also=(("files",),)),
    "learn:overwrite": _case(
        "--overwrite", ("calls",), ["fictitious_play"], base="--out done", setup="report in done", scope=False
    ),  # the base is refused: --out holds a finished run
    "learn:no_progress": _case("--no-progress", (*FP, "progress"), False, also=((*FP, "callback"),)),
}

SWEEP = ("run_sweep",)
TRIAL = (*SWEEP, "trials", 0)
SWEEP_FILE = ("files", "sweep/sweep.json")
BENCH = "--out sweep --seeds 1"
GAME_ALSO = ((*TRIAL, "train_args"), (*TRIAL, "config", "game_name"), (*SWEEP_FILE, "train_args"))

BENCHMARK_CASES: dict[str, Case] = {
    "benchmark:algos": _case(
        "--algos sac", (*TRIAL, "algo"), "sac", base=BENCH, also=(("write_outputs", "reference"),)
    ),
    "benchmark:games": _case("--games paper-q10", (*TRIAL, "game"), "paper-q10", base=BENCH),
    "benchmark:seeds": _case("--seeds 0", (*TRIAL, "seed"), 0, base=BENCH),
    "benchmark:timesteps": _case(
        "--timesteps 1000",
        (*TRIAL, "config", "timesteps"),
        1000,
        base=BENCH,
        also=((*TRIAL, "train_args"), (*SWEEP_FILE, "train_args")),
    ),
    "benchmark:fp_iterations": _case(
        "--fp-iterations 2", (*TRIAL, "fp_iterations"), 2, base=BENCH, also=((*SWEEP_FILE, "fp_iterations"),)
    ),
    "benchmark:benchmarl": _case(
        "--benchmarl lr=0.001",
        (*TRIAL, "benchmarl"),
        [["lr", "0.001"]],
        base=f"{BENCH} --algos mappo",
        also=((*SWEEP_FILE, "benchmarl"),),
    ),
    "benchmark:reference": _case(
        "--reference sac", ("write_outputs", "reference"), "sac", base=f"{BENCH} --algos ppo,sac"
    ),
    "benchmark:out": _case(
        "--out elsewhere", (*SWEEP, "out"), "<cwd>/elsewhere", base=BENCH, also=(("write_outputs", "out"), ("files",))
    ),
    "benchmark:no_progress": _case("--no-progress", (*SWEEP, "progress"), False, base=BENCH),
    "benchmark:backend": _case("--backend ray", (*SWEEP, "backend"), "ray", base=BENCH),
    "benchmark:workers": _case("--workers 1", (*SWEEP, "workers"), 1, base=BENCH),
    "benchmark:cpus_per_trial": _case("--cpus-per-trial 0.5", (*SWEEP, "cpus_per_trial"), 0.5, base=BENCH),
    "benchmark:ray_address": _case(
        "--ray-address auto", (*SWEEP, "ray_address"), "auto", base=f"{BENCH} --backend ray"
    ),
    "benchmark:game": _case("--game paper-q10", (*TRIAL, "game"), "paper-q10", base=BENCH),
    "benchmark:preset": _case("--preset paper-q10", (*TRIAL, "game"), "paper-q10", base=BENCH),
    **{
        f"benchmark:{dest}": _case(
            f"--{dest} {text}", (*TRIAL, "overrides"), [[dest, value]], base=BENCH, also=GAME_ALSO
        )
        for dest, text, value in (("A", "0", 0.0), ("B", "0.4", 0.4), ("sigma", "0.5", 0.5), ("Q", "0", 0.0))
        + (("R", "2", 2.0), ("M", "50", 50.0), ("horizon", "1.5", 1.5))
    },
}

FIG4 = "figs/fig4_fixed_points_vs_q.png"
FIXED = ("figure_fixed_points",)
FIGURES_CASES: dict[str, Case] = {
    "figures:out": _case("--out other", ("files", "other/fig1_distribution_q0.1.png"), [100, 100], also=(("files",),)),
    "figures:dpi": _case("--dpi 50", ("files", FIG4), [50, 50], also=(("files",),)),
    "figures:q_max": _case("--q-max 0", (*FIXED, "qs"), [0.0]),
    "figures:q_step": _case("--q-step 10", (*FIXED, "qs"), [0.0, 10.0, 20.0, 30.0, 40.0]),
    "figures:qs": _case("--qs 0,25", (*FIXED, "qs"), [0.0, 25.0]),
    "figures:tol": _case("--tol 0.001", (*FIXED, "kwargs", "tol"), 0.001),
    "figures:n_scan": _case("--n-scan 2", (*FIXED, "kwargs", "n_scan"), 2),
    "figures:figures": _case("--figures fig4", ("calls",), ["figure_fixed_points"], also=(("figure_*",), ("files",))),
    "figures:seed": _case("--seed 3", ("figure_distribution", "kwargs", "seed"), 3),
    "figures:no_progress": _case("--no-progress", (*FIXED, "kwargs", "progress"), False),
}
FIGURES_CASES = {name: dataclasses.replace(c, base=("--out", "figs", *c.base)) for name, c in FIGURES_CASES.items()}

CASES: dict[str, Case] = {**TRAIN_CASES, **EVALUATE_CASES, **LEARN_CASES, **BENCHMARK_CASES, **FIGURES_CASES}

EXEMPT: dict[str, str] = {}
"""``"command:dest"``: why the option has no case (none: every option of every command has one)."""


# ------------------------------------------------------------------------------------------ completeness
def _dests(command: str) -> set[str]:
    parser = importlib.import_module(COMMANDS[command]).build_parser()
    return {action.dest for action in parser._actions if action.dest != "help"}


def test_every_option_is_covered_or_exempt():
    found = {f"{command}:{dest}" for command in COMMANDS for dest in _dests(command)}
    assert len(found) > 100, sorted(found)
    covered = {name.split("[")[0] for name in CASES} | set(EXEMPT)
    missing = found - covered
    assert not missing, f"options with no case in CASES (nor a reason in EXEMPT): {sorted(missing)}"
    stale = covered - found
    assert not stale, f"CASES/EXEMPT name options that are not (or no longer) there: {sorted(stale)}"
    assert not {name.split("[")[0] for name in CASES} & set(EXEMPT)


# ------------------------------------------------------------------------------------------ the checks
def _check(name: str, command: str, case: Case, places: Places) -> None:
    base = _record(command, case.base, case, places)
    other = _record(command, case.base + case.option, case, places)
    shown = " ".join(case.option)
    assert not same(base, other), f"{name}: {shown} gave the same record as without it (not passed on?)"
    if case.where is None:
        return
    got = _at(other, case.where)
    assert got is not _MISSING, f"{name}: {shown}: nothing at {case.where}; the record: {other}"
    if case.value is not ANY:
        assert same(got, case.value), f"{name}: {shown} put {got!r} at {case.where}, not {case.value!r}"
    before = _at(base, case.where)
    if case.base_value is not _UNSET:
        assert same(before, case.base_value), f"{name}: the base run has {before!r} at {case.where}"
    elif case.value is not ANY:
        assert not same(before, case.value), f"{name}: the base run already has {before!r} at {case.where}"
    if case.scope:
        flat_base, flat_other = _flat(base), _flat(other)
        changed = [
            k for k in {*flat_base, *flat_other} if not same(flat_base.get(k, _MISSING), flat_other.get(k, _MISSING))
        ]
        allowed = (case.where, *case.also)
        stray = [k for k in changed if not any(_under(k, p) for p in allowed) and not _under(case.where, k)]
        stray.sort(key=str)  # (an ancestor of where: a container that was empty in the base run)
        assert not stray, f"{name}: {shown} also changed {[(k, flat_base.get(k), flat_other.get(k)) for k in stray]}"


TORCHRL_WARNINGS = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torchrl's, when BenchMARL is imported


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=TORCHRL_WARNINGS) if "benchmarl" in n else n for n in sorted(CASES)]
)
def test_the_option_reaches_its_target_and_nothing_else(name, places):
    _check(name, name.split(":")[0], CASES[name], places)


_CONTROLLED = importlib.import_module(COMMANDS["benchmark"])._CONTROLLED  # the options the sweep sets per trial
_OWN = ("game", "preset", "A", "B", "sigma", "Q", "R", "M", "horizon", "timesteps")  # the sweep's own (cases above)
PASSED_THROUGH = {
    name.replace("train:", "benchmark:train "): Case(
        c.option,
        (*TRIAL, "config", *c.where[len(TC) :]),
        c.value,
        base=tuple(BENCH.split()),
        also=((*TRIAL, "train_args"), (*SWEEP_FILE, "train_args"), (*TRIAL, "config", "game_name")),
    )
    for name, c in TRAIN_CASES.items()
    if not c.base and c.where[: len(TC)] == TC and c.option[0] not in _CONTROLLED and "[" not in name
    if name.split(":")[1] not in _OWN
}
"""The train.py cases whose value lands in the TrainConfig, as options a sweep passes through to its trials."""


@pytest.mark.parametrize("name", sorted(PASSED_THROUGH))
def test_the_train_options_a_sweep_passes_through_reach_its_trials(name, places):
    _check(name, "benchmark", PASSED_THROUGH[name], places)


def test_the_pass_through_cases_are_there():
    assert len(PASSED_THROUGH) > 25, sorted(PASSED_THROUGH)
