"""Every numeric argument of every public entry point, at the ends of its allowed range and just outside.

The ranges are one table, :data:`ENTRIES` (the library's constructors and functions) and, for the console
scripts, the rule each ``argparse`` option's type shows in ``--help`` (its metavar: ``INT>=1``, ``FLOAT>0``,
``FLOAT[0,1]``, ``SEED``...), read from the parsers themselves (:func:`cli_rules`), with the few rules that a
command checks after parsing in :data:`CLI_OVERRIDES`. From each rule the cases are generated, not written by
hand (:func:`accepted_values`, :func:`refused_values`):

* accepted: both ends of a closed interval, the first float inside an open end, a numpy scalar, a Python
  ``int`` where a real is allowed;
* refused: the first float (or integer) outside each end, NaN, +-inf, ``True``, ``"1"``, ``None`` (unless
  allowed), a non-integral number (2.5 would be truncated to 2) and an integral float for an integer;
  each with a ``ValueError`` or ``TypeError`` whose message names the argument.

For the commands a refused value must give one ``error:`` line naming the option and exit code 2 before
anything is written (the current folder stays empty), and an accepted value must pass every check the
command makes before its work starts (the work itself is replaced by a stub that stops the command: the
seams of :data:`CLI_SEAMS`).

Completeness is checked by introspection: every parameter of an entry point whose annotation or default is
a number must be in its rules or explicitly skipped (``skip``, with the reason), and every numeric option of
every command must have a rule its metavar states.
"""

from __future__ import annotations

import argparse
import contextlib
import decimal
import importlib
import inspect
import math
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from minlqg_env.params import AgentType, MinLQGParams

INF = math.inf


@dataclass(frozen=True)
class Rule:
    """The allowed values of one argument: integers or reals in an interval (ends open or closed)."""

    kind: str  # "int" or "real"
    low: float = -INF
    high: float = INF
    low_open: bool = False
    high_open: bool = False
    optional: bool = False  # None is accepted (a default)
    excluded: tuple = ()  # values inside the interval that are refused (sigma = 0)

    def contains(self, v: float) -> bool:
        if v in self.excluded:
            return False
        above = v > self.low if self.low_open else v >= self.low
        below = v < self.high if self.high_open else v <= self.high
        return above and below


INT1 = Rule("int", 1)
INT0 = Rule("int", 0)
SEED = Rule("int", 0)
POS = Rule("real", 0, low_open=True)
NONNEG = Rule("real", 0)
UNIT = Rule("real", 0, 1)
REAL = Rule("real")


def opt(rule: Rule) -> Rule:
    return Rule(rule.kind, rule.low, rule.high, rule.low_open, rule.high_open, True, rule.excluded)


def _inside(rule: Rule) -> float:
    """A finite value well inside the interval."""
    lo = rule.low if math.isfinite(rule.low) else min(-2.5, rule.high - 1)
    hi = rule.high if math.isfinite(rule.high) else max(lo + 2.5, 2.5)
    v = (lo + hi) / 2 if rule.kind == "real" else math.ceil((lo + hi) / 2)
    return v if rule.contains(v) else lo + 1


def accepted_values(rule: Rule) -> list[Any]:
    out: list[Any] = []
    if rule.kind == "int":
        low = int(rule.low) + (1 if rule.low_open else 0) if math.isfinite(rule.low) else -3
        out += [low, np.int64(low), low + 1]
        if math.isfinite(rule.high):
            out.append(int(rule.high) - (1 if rule.high_open else 0))
    else:
        if math.isfinite(rule.low):
            out.append(float(np.nextafter(rule.low, INF)) if rule.low_open else float(rule.low))
        if math.isfinite(rule.high):
            out.append(float(np.nextafter(rule.high, -INF)) if rule.high_open else float(rule.high))
        inner = _inside(rule)
        out += [inner, np.float32(inner)]
        whole = 1
        if math.isfinite(rule.low):
            whole = math.ceil(rule.low) + (1 if rule.low_open and float(rule.low).is_integer() else 0)
        if rule.contains(whole):
            out.append(int(whole))  # a Python int where a real is allowed
    if rule.optional:
        out.append(None)
    return [v for v in dict.fromkeys(out, None) if v is None or rule.contains(float(v))]


def refused_values(rule: Rule) -> list[Any]:
    out: list[Any] = [True, "1", float("nan"), INF, -INF]
    if not rule.optional:
        out.append(None)
    if rule.kind == "int":
        if math.isfinite(rule.low):
            out.append(int(rule.low) - (0 if rule.low_open else 1))
            out.append(float(int(rule.low) + (1 if rule.low_open else 0)))  # an integral float
        if math.isfinite(rule.high):
            out.append(int(rule.high) + (0 if rule.high_open else 1))
        out.append(_inside(rule) + 0.5)  # 2.5 must not be truncated
    else:
        out.append(1j)
        if math.isfinite(rule.low):
            out.append(float(rule.low) if rule.low_open else float(np.nextafter(rule.low, -INF)))
        if math.isfinite(rule.high):
            out.append(float(rule.high) if rule.high_open else float(np.nextafter(rule.high, INF)))
        out += list(rule.excluded)
    return out


# ------------------------------------------------------------------------------------------ the library
@dataclass
class Entry:
    """A public entry point: ``build(**{name: value})`` runs it cheaply on a small game."""

    build: Callable[..., Any]
    rules: dict[str, Rule]
    signature: Callable | None = None  # whose numeric parameters must all be in rules or skip
    skip: dict[str, str] = field(default_factory=dict)  # numeric parameters not tested here, and why
    context: dict[str, dict] = field(default_factory=dict)  # extra arguments an argument needs
    costly: bool = False  # each call runs the algorithm: every argument at its low ends in one call, then high


def _paper(**kw):
    return MinLQGParams.paper(**kw)


def _game_field(**kw):
    base = {"types": (AgentType(A=0.1, B=0.2, sigma=1.5, Q=0.1, R=5.0, M=500.0),), "destinations": [-1.0, 1.0]}
    return MinLQGParams(**{**base, **kw})


def _fractions(f0):
    """Two types with fractions ``(f0, 1 - f0)`` (``(f0, 0.5)`` for a value that is not a number)."""
    t = AgentType(A=0.1, B=0.2, sigma=1.5, Q=0.1, R=5.0, M=500.0)
    return MinLQGParams(types=(t, t), fractions=[f0, 1 - f0] if _number(f0) else [f0, 0.5])


def _number(v) -> bool:
    return isinstance(v, (int, float, np.number)) and not isinstance(v, (bool, np.bool_))


SMALL = MinLQGParams.paper()


def _env(**kw):
    from minlqg_env.env import MinLQGEnv

    return MinLQGEnv(SMALL, **{"n_agents": 2, "n_steps": 2, **kw})


def _vec_env(**kw):
    from minlqg_env.integrations.sb3 import MinLQGVecEnv

    return MinLQGVecEnv(SMALL, **{"n_agents": 2, "n_steps": 2, **kw})


def _br_env(**kw):
    from games import two_types

    from minlqg_env.best_response_env import BestResponseEnv
    from minlqg_env.policies import make_baseline

    game = two_types()
    population = make_baseline("zero", game) if "n_agents" in kw else (lambda t: np.zeros(1))
    return BestResponseEnv(game, population, **{"n_steps": 2, **kw})


def _br_vec_env(**kw):
    from games import two_types

    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    return BestResponseVecEnv(two_types(), lambda t: np.zeros(1), **{"copies": 2, "n_steps": 2, **kw})


def _torchrl_env(**kw):
    pytest.importorskip("torchrl")
    from minlqg_env.integrations.torchrl import MinLQGTorchEnv

    return MinLQGTorchEnv(SMALL, **{"n_agents": 2, "n_steps": 2, **kw})


def _train_config(**kw):
    from minlqg_env.training import TrainConfig

    return TrainConfig(**kw)


def _hyperparameter(algorithm: str):
    def build(**kw):
        from minlqg_env.training import TrainConfig

        return TrainConfig(algorithm=algorithm, hyperparameters=kw)

    return build


def _rl_oracle(**kw):
    from minlqg_env.learning.rl import RLOracle

    return RLOracle("ppo", **kw)


def _fictitious_play(**kw):
    from minlqg_env.learning import fictitious_play

    settings = {"n_agents": 2, "n_steps": 2, "episodes": 1, "gap_copies": 2, "iterations": 1, "progress": False}
    return fictitious_play(SMALL, "exact", **{**settings, **kw})


def _evaluate(**kw):
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import make_baseline

    settings = {"n_agents": 2, "n_steps": 2, "episodes": 1}
    return evaluate(make_baseline("zero", SMALL), SMALL, **{**settings, **kw})


def _oracle_gap(**kw):
    from minlqg_env.learning import oracle_gap
    from minlqg_env.policies import make_baseline

    path = lambda t: np.zeros(1)  # noqa: E731
    return oracle_gap(make_baseline("zero", SMALL), SMALL, path, **{"copies": 2, "n_steps": 2, **kw})


def _bootstrap(**kw):
    from minlqg_env.benchmark.stats import stratified_bootstrap_ci

    return stratified_bootstrap_ci([[1.0, 2.0, 4.0], [0.5, 3.0]], **{"n_resamples": 3, **kw})


def _trial(**kw):
    from minlqg_env.benchmark.trials import Trial

    return Trial("ppo", "paper", **{"seed": 0, **kw})


def _run_sweep(tmp: Any = None, **kw):
    """The sweep's options, checked before any file is written: run on no trial, in a fresh folder."""
    import tempfile
    from pathlib import Path

    from minlqg_env.benchmark.sweep import run_sweep

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "sweep"
        try:
            return run_sweep([], out, progress=False, **kw)
        except (ValueError, TypeError):
            assert not out.exists(), "run_sweep wrote its folder before refusing an option"
            raise


def _random_game(**kw):
    from minlqg_env.suite.random_games import random_game

    return random_game(**{"seed": 0, **kw})


def _find_equilibria(**kw):
    from minlqg_env.mfg import find_equilibria

    return find_equilibria(SMALL, **{"n_scan": 2, "n_random": 0, "max_iter": 3, **kw})


def _sig(path: str) -> Callable:
    module, _, name = path.rpartition(":")
    obj = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


_GAME_SKIP = {"types": "a tuple of AgentType", "fractions": "tested through _fractions"}
_SIZES = {"n_agents": INT1, "n_steps": INT1}

ENTRIES: dict[str, Entry] = {
    "MinLQGParams.paper": Entry(
        _paper,
        {"Q": NONNEG, "R": POS, "M": POS, "horizon": POS, "initial_cov": NONNEG, "sigma": Rule("real", excluded=(0.0,))}
        | {"A": REAL, "B": REAL, "initial_mean": REAL},
        _sig("minlqg_env.params:MinLQGParams.paper"),
        {"destinations": "a sequence (its rules are the game files' tests)"},
    ),
    "MinLQGParams": Entry(
        _game_field,
        {"horizon": POS, "initial_cov": NONNEG, "initial_mean": REAL},
        _sig("minlqg_env.params:MinLQGParams"),
        {**_GAME_SKIP, "destinations": "an array"},
    ),
    "MinLQGParams.fractions": Entry(lambda f0: _fractions(f0), {"f0": UNIT}),
    "MinLQGEnv": Entry(
        _env,
        {**_SIZES, "action_bound": opt(POS)},
        _sig("minlqg_env.env:MinLQGEnv.__init__"),
    ),
    "MinLQGVecEnv": Entry(
        _vec_env,
        {**_SIZES, "copies": INT1, "seed": opt(SEED), "action_bound": opt(POS)},
        _sig("minlqg_env.integrations.sb3:MinLQGVecEnv.__init__"),
    ),
    "BestResponseEnv": Entry(
        _br_env,
        {"n_agents": opt(INT1), "n_steps": INT1, "type_index": Rule("int", 0, 1), "action_bound": opt(POS)},
        _sig("minlqg_env.best_response_env:BestResponseEnv.__init__"),
    ),
    "BestResponseVecEnv": Entry(
        _br_vec_env,
        {"copies": INT1, "n_steps": INT1, "type_index": Rule("int", 0, 1), "seed": opt(SEED), "action_bound": opt(POS)},
        _sig("minlqg_env.integrations.sb3:BestResponseVecEnv.__init__"),
    ),
    "MinLQGTorchEnv": Entry(
        _torchrl_env,
        {**_SIZES, "num_envs": INT1, "seed": opt(SEED), "action_bound": opt(POS)},
    ),
    "TrainConfig": Entry(
        _train_config,
        {
            name: INT1
            for name in ("n_agents", "copies", "n_steps", "eval_episodes", "eval_agents", "curve_agents")
            + ("curve_episodes", "threads")
        }
        | {"verbose": INT0, "seed": SEED, "eval_seed": SEED, "eval_freq": opt(INT0), "timesteps": opt(INT1)}
        | {"state_scale": opt(POS), "mean_scale": opt(POS), "action_bound": opt(POS), "max_train_minutes": NONNEG},
        _sig("minlqg_env.training:TrainConfig"),
    ),
    "TrainConfig.hyperparameters (ppo)": Entry(
        _hyperparameter("ppo"),
        {"learning_rate": POS, "learning_rate_final": NONNEG, "batch_size": INT1, "n_epochs": INT1}
        | {"gae_lambda": UNIT, "log_std_init": REAL},
    ),
    "TrainConfig.hyperparameters (sac)": Entry(
        _hyperparameter("sac"), {"gradient_steps": INT1, "buffer_size": INT1, "n_step_return": INT1}
    ),
    "RLOracle": Entry(
        _rl_oracle,
        {"timesteps": INT1, "copies": INT1, "seed": SEED, "later_peak": opt(POS), "budget_growth": Rule("real", 1)},
        _sig("minlqg_env.learning.rl:RLOracle.__init__"),
        context={"later_peak": {"lr_schedule": "restarted"}},
    ),
    "fictitious_play": Entry(
        _fictitious_play,
        {"iterations": INT1, "n_agents": INT1, "n_steps": INT1, "episodes": INT1, "gap_copies": INT1, "seed": SEED}
        | {"damping": Rule("real", 0, 1, low_open=True)},
        _sig("minlqg_env.learning.fictitious_play:FictitiousPlay.__init__"),
        context={"damping": {"scheme": "damped"}},
        costly=True,
    ),
    "evaluate": Entry(
        _evaluate,
        {**_SIZES, "episodes": INT1, "seed": SEED, "action_bound": opt(POS), "equilibrium_cost": opt(POS)},
        _sig("minlqg_env.evaluation:evaluate"),
        costly=True,
    ),
    "oracle_gap": Entry(
        _oracle_gap, {"copies": INT1, "n_steps": INT1, "seed": SEED}, _sig("minlqg_env.learning.oracles:oracle_gap")
    ),
    "stratified_bootstrap_ci": Entry(
        _bootstrap,
        {"confidence": Rule("real", 0, 1, True, True), "n_resamples": INT1, "seed": SEED},
        _sig("minlqg_env.benchmark.stats:stratified_bootstrap_ci"),
    ),
    "Trial": Entry(
        _trial,
        {"seed": SEED, "fp_iterations": INT1},
        _sig("minlqg_env.benchmark.trials:Trial"),
        {"overrides": "(name, value) pairs, the game options' tests"},
    ),
    "run_sweep": Entry(
        _run_sweep, {"workers": INT1, "cpus_per_trial": POS}, _sig("minlqg_env.benchmark.sweep:run_sweep")
    ),
    "random_game": Entry(
        _random_game,
        {"seed": SEED, "n": Rule("int", 1, 3), "destinations": Rule("int", 2, 8), "types": Rule("int", 1, 4)},
        _sig("minlqg_env.suite.random_games:random_game"),
    ),
    "find_equilibria": Entry(
        _find_equilibria,
        {"n_scan": Rule("int", 2), "n_random": INT0, "n_starts": opt(INT0), "max_iter": INT1, "seed": SEED}
        | {"tol": opt(POS), "damping": Rule("real", 0, 1, low_open=True)},
        _sig("minlqg_env.mfg.equilibrium:find_equilibria"),
        costly=True,
    ),
}


def _values(entry_name: str, arg: str, accepted: bool) -> list:
    rule = ENTRIES[entry_name].rules[arg]
    if not accepted:
        return refused_values(rule)
    return accepted_values(rule)


LIBRARY_ARGS = [pytest.param(e, a, id=f"{e}-{a}") for e, entry in ENTRIES.items() for a in entry.rules]
CHEAP_ARGS = [p for p in LIBRARY_ARGS if not ENTRIES[p.values[0]].costly]


def _ends(rule: Rule) -> tuple[Any, Any]:
    """The lowest and the highest accepted value of :func:`accepted_values` (None, if allowed, counts as high)."""
    numbers = [v for v in accepted_values(rule) if v is not None and type(v) in (int, float)]
    return min(numbers), (None if rule.optional else max(numbers))


@pytest.mark.parametrize("entry_name", [n for n, e in ENTRIES.items() if e.costly])
def test_a_costly_entry_point_accepts_every_argument_at_its_ends_at_once(entry_name):
    """An entry point that runs an algorithm: one call with every argument at its low end, one at its high end
    (or None where None is allowed); a refusal names the argument, so the call says which end broke."""
    entry = ENTRIES[entry_name]
    context = {k: v for extra in entry.context.values() for k, v in extra.items()}
    for end in (0, 1):
        values = {arg: _ends(rule)[end] for arg, rule in entry.rules.items()}
        entry.build(**context, **values)


def _call(entry_name: str, arg: str, value: Any) -> Any:
    entry = ENTRIES[entry_name]
    return entry.build(**entry.context.get(arg, {}), **{arg: value})


@pytest.mark.parametrize(("entry_name", "arg"), CHEAP_ARGS)
def test_an_entry_point_accepts_the_ends_of_each_range(entry_name, arg):
    problems = []
    for value in _values(entry_name, arg, accepted=True):
        try:
            _call(entry_name, arg, value)
        except Exception as exc:  # noqa: BLE001 - every refusal is listed
            problems.append(f"{arg}={value!r}: {type(exc).__name__}: {exc}")
    assert not problems, f"{entry_name} refused allowed values:\n" + "\n".join(problems)


@pytest.mark.parametrize(("entry_name", "arg"), LIBRARY_ARGS)
def test_an_entry_point_refuses_just_outside_each_range_naming_the_argument(entry_name, arg):
    name = "fractions" if entry_name == "MinLQGParams.fractions" else arg
    problems = []
    for value in _values(entry_name, arg, accepted=False):
        try:
            _call(entry_name, arg, value)
        except (ValueError, TypeError) as exc:
            if name not in str(exc):
                problems.append(f"{arg}={value!r}: the message does not name {name}: {exc}")
        except Exception as exc:  # noqa: BLE001
            problems.append(f"{arg}={value!r}: {type(exc).__name__} (not ValueError/TypeError): {exc}")
        else:
            problems.append(f"{arg}={value!r}: accepted")
    assert not problems, f"{entry_name}:\n" + "\n".join(problems)


def _is_numeric(p: inspect.Parameter) -> bool:
    ann = str(p.annotation)
    if re.search(r"\b(int|float)\b", ann) and not re.search(r"\b(Sequence|tuple|list|dict|Mapping)\b", ann):
        return True
    return _number(p.default)


@pytest.mark.parametrize("entry_name", [n for n, e in ENTRIES.items() if e.signature is not None])
def test_every_numeric_parameter_of_an_entry_point_has_a_rule(entry_name):
    """Introspection: a numeric parameter added to an entry point without a row here fails this test."""
    entry = ENTRIES[entry_name]
    numeric = {n for n, p in inspect.signature(entry.signature).parameters.items() if _is_numeric(p)}
    numeric -= {"self"}
    missing = numeric - set(entry.rules) - set(entry.skip)
    assert not missing, f"{entry_name}: numeric parameters without a rule in ENTRIES: {sorted(missing)}"


_DOC_RULE = re.compile(r"``(\w+)`` \((int|float) (>=|>) (\d+)")


@pytest.mark.parametrize("entry_name", ["MinLQGEnv"])
def test_the_ranges_a_docstring_states_are_the_table_s(entry_name):
    """The ``## Arguments`` of an environment's docstring states ``n_agents`` (int >= 1) etc.: the same rule."""
    from minlqg_env.env import MinLQGEnv

    found = _DOC_RULE.findall(MinLQGEnv.__doc__)
    assert found, "the docstring's argument rules were not found"
    for name, kind, op, low in found:
        rule = ENTRIES[entry_name].rules[name]
        assert (rule.kind, rule.low, rule.low_open) == ("int" if kind == "int" else "real", float(low), op == ">")


# ---------------------------------------------------------------------------------------- the commands
COMMANDS = {
    "minlqg-train": "minlqg_env.commands.train",
    "minlqg-evaluate": "minlqg_env.commands.evaluate",
    "minlqg-learn": "minlqg_env.commands.learning",
    "minlqg-benchmark": "minlqg_env.commands.benchmark",
    "minlqg-figures": "minlqg_env.commands.figures",
}

#: The call each command makes once every check has passed: replaced by a stub that raises ``_Reached``.
CLI_SEAMS = {
    "minlqg-train": ["minlqg_env.training.train", "minlqg_env.commands.train._score_only"],
    "minlqg-evaluate": ["minlqg_env.commands.evaluate._evaluate_all"],
    "minlqg-learn": ["minlqg_env.learning.fictitious_play"],
    "minlqg-benchmark": ["minlqg_env.benchmark.sweep.run_sweep"],
    "minlqg-figures": ["minlqg_env.commands.figures._draw"],
}

#: The options every run of a command needs (``{out}``: a folder in the test's empty current folder).
CLI_BASE = {
    "minlqg-benchmark": ["--out", "{out}"],
    "minlqg-figures": ["--out", "{out}"],
    "minlqg-evaluate": ["--policy", "zero"],  # no expert to build before the work (its solve is the work)
}

#: Options an option needs beside it (an RL oracle for the RL oracle's options...).
CLI_CONTEXT = {
    ("minlqg-learn", "--timesteps"): ["--best-response", "ppo"],
    ("minlqg-learn", "--later-peak"): ["--best-response", "ppo", "--lr-schedule", "restarted"],
    ("minlqg-learn", "--budget-growth"): ["--best-response", "ppo"],
    ("minlqg-learn", "--distill-epochs"): ["--distill"],
    ("minlqg-learn", "--learning-rate"): ["--best-response", "ppo"],
    ("minlqg-train", "--gradient-steps"): ["--algo", "sac"],
    ("minlqg-train", "--buffer-size"): ["--algo", "sac"],
    ("minlqg-train", "--n-step-return"): ["--algo", "sac"],
}

#: Rules a command checks after parsing, stricter than its option's type (the metavar).
CLI_OVERRIDES = {
    ("minlqg-learn", "--damping"): Rule("real", 0, 1, low_open=True),
    ("minlqg-evaluate", "--B"): Rule("real", excluded=(0.0,)),  # every report needs the equilibrium: Assumption 1
}

_METAVAR = {
    "INT>=1": INT1,
    "INT>=0": INT0,
    "SEED": SEED,
    "FLOAT": REAL,
    "FLOAT>0": POS,
    "FLOAT>=0": NONNEG,
    "FLOAT[0,1]": UNIT,
}


def metavar_rule(metavar: str) -> Rule | None:
    """The rule a metavar states: ``INT>=k``, ``FLOAT>=k``, ``FLOAT[a,b]``... (None: not a number)."""
    if metavar in _METAVAR:
        return _METAVAR[metavar]
    m = re.fullmatch(r"(INT|FLOAT)(>=|>)(-?\d+(?:\.\d+)?)", metavar)
    if m:
        return Rule("int" if m[1] == "INT" else "real", float(m[3]), low_open=m[2] == ">")
    m = re.fullmatch(r"(INT|FLOAT)\[(-?[\d.]+),(-?[\d.]+)\]", metavar)
    if m:
        return Rule("int" if m[1] == "INT" else "real", float(m[2]), float(m[3]))
    return None


def _parser(command: str) -> argparse.ArgumentParser:
    return importlib.import_module(COMMANDS[command]).build_parser()


def cli_rules() -> dict[tuple[str, str], Rule]:
    """``{(command, option): rule}`` for every numeric option of every command, read from the parsers."""
    rules = {}
    for command in COMMANDS:
        for action in _parser(command)._actions:
            metavar = getattr(action.type, "metavar", None)
            rule = metavar_rule(metavar) if metavar else None
            if rule is not None and action.option_strings:
                key = (command, action.option_strings[0])
                rules[key] = CLI_OVERRIDES.get(key, rule)
    return rules


CLI_RULES = cli_rules()

#: Numeric options whose value the command checks against the game (``--A`` and the other game overrides are
#: checked by MinLQGParams: their refused values are those of ``MinLQGParams.paper``).
_GAME_OPTIONS = {"--A", "--B", "--sigma", "--Q", "--R", "--M", "--horizon"}


_LIST_METAVARS = {"SEEDS"}  # a list of seeds ("0-2,5"): the benchmark's parsing tests


def test_every_numeric_option_has_a_rule():
    """Every option with a number type states its rule in its metavar (``INT>=1``, ...) and is in the table."""
    seen = set()
    for command in COMMANDS:
        for action in _parser(command)._actions:
            if action.type in (int, float):
                raise AssertionError(f"{command} {action.option_strings}: a bare {action.type.__name__} type")
            metavar = getattr(action.type, "metavar", None)
            if metavar and metavar.startswith(("INT", "FLOAT", "SEED")) and metavar not in _LIST_METAVARS:
                assert (command, action.option_strings[0]) in CLI_RULES, (command, action.option_strings, metavar)
                seen.add(command)
    assert seen == set(COMMANDS)


def _text(v: Any) -> str:
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e16:
        return repr(v)  # "2.0", not "2"
    return str(v)


def _cli_values(command: str, option: str, accepted: bool) -> list[str]:
    rule = CLI_RULES[(command, option)]
    if option in _GAME_OPTIONS and (command, option) not in CLI_OVERRIDES:
        rule = _game_rule(option)
    if accepted:
        values = [v for v in accepted_values(rule) if v is not None and not isinstance(v, (np.integer, np.floating))]
        if option in _GAME_OPTIONS:  # the command solves the game: the first float above 0 is no game to solve
            values = [0.05 if v == float(np.nextafter(0, 1)) else v for v in values]
        if rule.kind == "int":
            values += [f"{int(values[0])}e0", f"{int(values[0]) * 10}e-1"]  # the SB3 notation, integral
    else:
        values = [v for v in refused_values(rule) if v is not None and v is not True and v != 1j and v != "1"]
        values += ["x", ""]
        if rule.kind == "int":
            values = [v for v in values if not (isinstance(v, float) and v.is_integer())]  # "2.0" is 2 here
            values.append("2.5e0")
    return [_text(v) for v in values]


CLI_OPTIONS = [pytest.param(c, o, id=f"{c} {o}") for c, o in CLI_RULES]


def _is_text_one(v: Any) -> bool:
    return isinstance(v, str) and v == "1"


def _game_rule(option: str) -> Rule:
    return ENTRIES["MinLQGParams.paper"].rules[option[2:]]


class _Reached(Exception):
    """The command passed every check and started its work."""


def _run(command: str, argv: list[str], tmp_path) -> tuple[Any, bool]:
    """Run the command's ``main`` in ``tmp_path`` with its work stubbed: (exit code or None, reached the work)."""
    module = importlib.import_module(COMMANDS[command])
    shutil.rmtree(tmp_path.parent / "out", ignore_errors=True)  # a fresh output folder for every run
    out = str(tmp_path.parent / "out")
    argv = [a.replace("{out}", out) for a in CLI_BASE.get(command, [])] + argv
    with contextlib.ExitStack() as stack:
        for seam in CLI_SEAMS[command]:
            stack.enter_context(mock.patch(seam, side_effect=_Reached))
        try:
            code = module.main(argv)
        except SystemExit as exc:
            return exc.code, False
        except _Reached:
            return None, True
    return code, False


@pytest.fixture
def empty_cwd(tmp_path, monkeypatch):
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


@pytest.mark.parametrize(("command", "option"), CLI_OPTIONS)
def test_a_command_accepts_the_ends_of_each_option_s_range(command, option, empty_cwd, capsys):
    problems = []
    for text in _cli_values(command, option, accepted=True):
        argv = CLI_CONTEXT.get((command, option), []) + [option, text]
        code, reached = _run(command, argv, empty_cwd)
        err = capsys.readouterr().err
        if not reached:
            problems.append(f"{' '.join(argv)}: stopped before its work (exit {code}): {err.strip()}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(("command", "option"), CLI_OPTIONS)
def test_a_command_refuses_just_outside_each_range_in_one_line_before_writing(command, option, empty_cwd, capsys):
    named = option[2:] if option in _GAME_OPTIONS else option  # "invalid game: sigma must be invertible ..."
    problems = []
    for text in _cli_values(command, option, accepted=False):
        argv = CLI_CONTEXT.get((command, option), []) + [f"{option}={text}"]
        code, reached = _run(command, argv, empty_cwd)
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if "error:" in line]
        if reached:
            problems.append(f"{' '.join(argv)}: accepted")
        elif code != 2 or len(lines) != 1 or err.rstrip().splitlines()[-1] != lines[0] or named not in lines[0]:
            problems.append(f"{' '.join(argv)}: exit {code}, not one error line naming {option}: {err.strip()}")
        elif any(empty_cwd.iterdir()) or (empty_cwd.parent / "out").exists():
            problems.append(f"{' '.join(argv)}: a file was written")
    assert not problems, "\n".join(problems)


# ------------------------------------------------------------------------------------------ property tests
_ARG_TYPES = ["positive_int", "nonnegative_int", "seed", "finite_float", "positive_float", "nonnegative_float"]
_ARG_TYPES += ["unit_interval"]


_ALL_ARG_TYPES = _ARG_TYPES + ["int_at_least(-2)", "int_at_least(0)", "int_at_least(2)"]
_EDGES = [-3, -2, -1, 0, 1, 2, 3, -0.0, 0.0, 1.0, 5e-324, -5e-324, 1 - 2**-53, 1 + 2**-52, 2.5, math.nan, INF, -INF]


def _check_arg_type(name: str, value: Any) -> None:
    """The ``argparse`` type ``name`` of :mod:`minlqg_env.commands.arguments` on ``value`` typed as text: accepted
    exactly when the rule its metavar shows in ``--help`` holds, and then parsed to the number typed."""
    from minlqg_env.commands import arguments

    arg_type = eval(f"arguments.{name}", {"arguments": arguments})  # noqa: S307 - a name from the list above
    rule = metavar_rule(arg_type.metavar)
    text = repr(float(value)) if isinstance(value, float) else str(value)
    expected = math.isfinite(float(value)) and rule.contains(float(value))
    if rule.kind == "int":
        expected = expected and float(value).is_integer()
    try:
        got = arg_type(text)
    except argparse.ArgumentTypeError:
        assert not expected, f"{name} refused {text!r}, which {arg_type.metavar} allows"
    else:
        assert expected, f"{name} accepted {text!r} as {got!r}, which {arg_type.metavar} does not allow"
        typed = float(text) if rule.kind == "real" else int(decimal.Decimal(text))  # the number as typed
        assert got == typed and (rule.kind == "real" or isinstance(got, int)), (text, got)


@pytest.mark.parametrize("name", _ALL_ARG_TYPES)
def test_an_option_type_accepts_exactly_what_its_metavar_states_at_the_edges(name):
    for value in _EDGES:
        _check_arg_type(name, value)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(
    name=st.sampled_from(_ALL_ARG_TYPES),
    value=st.one_of(st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True), st.floats(-2, 2)),
)
def test_an_option_type_accepts_exactly_what_its_metavar_states(name, value):
    """:func:`_check_arg_type` at numbers hypothesis draws."""
    _check_arg_type(name, value)


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    which=st.sampled_from(["positive_int", "nonnegative_int", "seed", "positive", "nonnegative", "real"]),
    value=st.one_of(st.integers(-3, 3), st.floats(allow_nan=True, allow_infinity=True), st.booleans()),
)
def test_a_validator_accepts_exactly_its_rule(which, value):
    """:mod:`minlqg_env.validation`'s checks, at values hypothesis draws: accepted exactly when the rule holds
    (integers: Python or numpy ints only, never bools or floats; reals: finite, never bools)."""
    from minlqg_env import validation

    rules = {"positive_int": INT1, "nonnegative_int": INT0, "seed": SEED, "positive": POS, "nonnegative": NONNEG}
    rule = rules.get(which, REAL)
    sign = {"positive": which == "positive", "nonnegative": which == "nonnegative"}
    checks = {
        "positive_int": validation.positive_int,
        "nonnegative_int": validation.nonnegative_int,
        "seed": lambda name, v: validation.seed(v, name),
    }
    check = checks.get(which, lambda name, v: validation.real_number(name, v, **sign))
    number = not isinstance(value, bool) and (rule.kind == "real" or isinstance(value, int))
    expected = number and math.isfinite(float(value)) and rule.contains(float(value))
    try:
        check("x", value)
    except ValueError as exc:
        assert not expected and "x must be" in str(exc), (which, value, exc)
    else:
        assert expected, f"{which} accepted {value!r}"
