"""A small, targeted mutation-testing pass over one module of minlqg_env.

    python benchmarks/mutation.py minlqg_env/shaping.py [--tests tests/test_pins_shaping.py ...] [-k EXPR]
        [--max-mutants N] [--seed S] [--timeout SECONDS] [--mutant ID ...] [--operator OP ...]
        [--functions REGEX] [--list]

The module is parsed with :mod:`ast`; every mutation site gives one or more mutants (the operators
below). Each mutant is written over the module in a scratch copy of the tree (the worktree is never
touched), and only the tests that cover the module are run on it, in a subprocess, with
``-x -q -p no:cacheprovider``, ``PYTHONPATH`` set to the scratch tree and a per-mutant timeout. A
mutant is *killed* when the tests fail, *timed out* when they run past the timeout, and *survives*
when they pass; a survivor listed in :data:`EQUIVALENT` (a mutant that no test can kill, because
the program means the same) is reported as *equivalent*.

The tests of a module are in :data:`MODULE_TESTS` (``--tests``/``-k`` replace them); they are
collected once, on the unmutated module, into node ids, so every mutant is one pytest run. With
more mutants than ``--max-mutants``, a sample is drawn with ``--seed``: the same seed gives the
same mutants (``--operator`` and ``--functions`` narrow the pool first). ``--mutant ID`` runs only
the given mutants (the ids printed by ``--list`` and in the survivors), e.g. to show that a new
test kills a survivor.

Operators
---------
binop        ``+``/``-``, ``*``/``/``, ``//`` -> ``/``, ``**`` -> ``*``, ``@`` -> ``*``
compare      ``<``/``<=``, ``>``/``>=``, ``==``/``!=``, ``is``/``is not``, ``in``/``not in``
boolop       ``and``/``or``
condition    the test of an ``if``, ``while``, ``assert`` or conditional expression negated
constant     a number ``c`` -> ``c + 1``, ``0`` (or ``1`` for 0) and ``-c``; ``True``/``False`` swapped
unary        a unary ``-`` or ``not`` dropped
call         ``min``/``max``, ``argmin``/``argmax``, ``minimum``/``maximum``, ``any``/``all``,
             ``floor``/``ceil`` swapped (as names or attributes)
augassign    ``+=``/``-=``, ``*=``/``/=``
return       ``return x`` -> ``return None``
slice        a subscript ``a[i]`` -> ``a[i + 1]`` for a name ``i``

Annotations, docstrings and ``__all__`` are not mutated (with ``from __future__ import
annotations`` an annotation is never evaluated, so its mutants would all be equivalent).
"""

from __future__ import annotations

import argparse
import ast
import copy
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_N10000 = ["expert_reproduces", "expert_is_unexploitable", "ghosts_share", "other_baselines", "analytic_and_simulated"]
_N10000 += ["discretisation_gap_shrinks"]
"""The tests of tests/test_evaluation.py on its N = 10 000 reports (minutes per mutant on a shared machine):
left out."""

_TRAININGS = ["tiny_rl_run", "warm_starts", "ppo_oracle", "does_not_observe"]
"""The tests of tests/test_learning.py that train SB3 models (minutes on a shared machine): left out for the
solver's side of learning/ (rl.py runs the short ones)."""

_RL_TESTS = ["learning_rl", "make_oracle_builds", "ppo_oracle", "warm_starts", "does_not_observe"]
_RL_TESTS += ["checked_booleans", "timesteps_default_is_the_oracles"]
"""The tests of the RL oracle (learning/rl.py): its settings, defaults and checks, and SB3 trainings of 64 to
640 agent-steps (seconds)."""

#: The tests that cover each module: groups of pytest arguments (a group may carry its own ``-k``).
MODULE_TESTS: dict[str, list[list[str]]] = {
    "minlqg_env/shaping.py": [
        ["tests/test_pins_shaping.py"],
        ["tests/test_mutants.py", "-k", "shaping"],
        ["tests/test_sb3.py", "tests/test_learning.py", "tests/test_train.py", "-k", "shaping or potential"],
    ],
    "minlqg_env/benchmark/stats.py": [
        ["tests/test_pins_benchmark.py"],
        ["tests/test_mutants.py", "-k", "stats"],
        ["tests/test_benchmark.py", "-k", "iqm or bootstrap or probability or leaderboard"],
    ],
    "minlqg_env/benchmark/outputs.py": [
        ["tests/test_pins_benchmark.py"],
        ["tests/test_mutants.py", "-k", "outputs"],
        ["tests/test_benchmark.py", "-k", "leaderboard or failing_trial_reports"],
        ["tests/test_benchmark.py", "-k", "tiny_local_sweep"],  # two tiny PPO trainings: last
    ],
    "minlqg_env/best_response_env.py": [
        ["tests/test_best_response_env.py", "tests/test_pins_envs.py"],
        ["tests/test_mutants.py", "-k", "best_response_env"],
        ["tests/test_properties.py", "-k", "best_response_env"],
    ],
    "minlqg_env/integrations/torchrl/env.py": [
        ["tests/test_torchrl.py", "tests/test_pins_torchrl.py"],
        ["tests/test_mutants.py", "-k", "torchrl"],
        ["tests/test_properties.py", "tests/test_kills_torchrl.py", "-k", "torchrl"],
    ],
    "minlqg_env/evaluation.py": [  # the fast, exact tests first: most mutants die before the slow fixtures
        ["tests/test_pins_scoring.py"],
        ["tests/test_mutants.py", "tests/test_kills.py", "-k", "evaluation"],
        ["tests/test_evaluation.py", "-k", f"not ({' or '.join(_N10000)})"],
    ],
    "minlqg_env/learning/fictitious_play.py": [
        ["tests/test_mutants.py", "tests/test_kills.py", "-k", "fictitious_play"],
        ["tests/test_pins_learning.py"],
        ["tests/test_learning.py", "-k", f"not ({' or '.join(_TRAININGS)})"],
    ],
    "minlqg_env/learning/oracles.py": [
        ["tests/test_mutants.py", "tests/test_kills.py", "-k", "oracles"],
        ["tests/test_pins_learning.py", "-k", "oracle_gap"],
        ["tests/test_best_response_env.py", "-k", "costs_its_value or costs_more"],
        ["tests/test_learning.py", "-k", f"not ({' or '.join(_TRAININGS)})"],
    ],
    "minlqg_env/learning/rl.py": [  # one pytest run: the SB3 import is most of a mutant's time
        ["tests/test_kills.py", "tests/test_train.py", "tests/test_sb3.py", "tests/test_cli_usability.py"]
        + ["tests/test_learning.py", "-k", " or ".join(_RL_TESTS)],  # the trainings last
    ],
}

#: Survivors that are equivalent mutants: module -> {(function, before, after): why no test can kill it}.
EQUIVALENT: dict[str, dict[tuple[str, str, str], str]] = {
    "minlqg_env/shaping.py": {
        (
            "TerminalPotential.__call__",
            "step >= self.n_steps",
            "step > self.n_steps",
        ): "at step == n_steps the gains are 0, so the general branch returns -min(0) = 0 too",
        (
            "TerminalPotential.__call__",
            "...stances(x, destinations, gains), axis=1)",
            "...stances(x, destinations, gains), axis=-1)",
        ): "the distances are (N, l): axis -1 is axis 1",
        (
            "TerminalPotential.__call__",
            "...tinations, self.gains[s][step]), axis=1)",
            "...tinations, self.gains[s][step]), axis=-1)",
        ): "the distances are (N, l): axis -1 is axis 1",
    },
    "minlqg_env/benchmark/stats.py": {
        (
            "_strata",
            "...tion.real_array('strata', s).reshape(-1)",
            "...tion.real_array('strata', s).reshape(-2)",
        ): "numpy (2.4) takes any negative size as the unknown dimension, as -1",
        (
            "_strata",
            "any((s.size == 0 for s in out))",
            "all((s.size == 0 for s in out))",
        ): "validation.real_array refuses an empty stratum first: the test is never reached with one",
        (
            "stratified_bootstrap_ci",
            "...atistic(np.concatenate(strata), axis=-1)",
            "...atistic(np.concatenate(strata), axis=-0)",
        ): "the concatenated strata are 1-D: axis 0 is axis -1",
        (
            "stratified_bootstrap_ci",
            "np.concatenate(draws, axis=1)",
            "np.concatenate(draws, axis=-1)",
        ): "the draws are (n_resamples, size): axis -1 is axis 1",
        (
            "stratified_bootstrap_ci",
            "...c(np.concatenate(draws, axis=1), axis=-1)",
            "...c(np.concatenate(draws, axis=1), axis=1)",
        ): "the resamples are (n_resamples, size): axis 1 is axis -1",
        (
            "probability_of_improvement",
            "zip(cand, ref, strict=True)",
            "zip(cand, ref, strict=False)",
        ): "the lengths are checked just before, with a clearer message",
    },
    "minlqg_env/benchmark/outputs.py": {
        (
            "curve_bands",
            "zip(*cis, strict=True)",
            "zip(*cis, strict=False)",
        ): "every CI is a (point, low, high) triple: the lengths always agree",
    },
    "minlqg_env/evaluation.py": {
        (
            "_report",
            "ghost_cost.mean(axis=1)",
            "ghost_cost.mean(axis=-1)",
        ): "the ghosts' costs are (E, N): axis -1 is axis 1",
        (
            "_report",
            "cost.mean(axis=1)",
            "cost.mean(axis=-1)",
        ): "the agents' costs are (E, N): axis -1 is axis 1",
    },
    "minlqg_env/learning/fictitious_play.py": {
        (
            "FictitiousPlay.iteration",
            "...self.seed, self.k, 1]).generate_state(1)",
            "...self.seed, self.k, 1]).generate_state(2)",
        ): "only word [0] is used, and generate_state(n) is prefix-stable: the first word of 2 is the word of 1",
    },
    "minlqg_env/learning/rl.py": {
        (
            "_copy",
            "buffer.seek(0)",
            "buffer.seek(1)",
        ): "zipfile reads the saved archive by absolute seeks from its end: where the stream stands does not matter",
    },
    "minlqg_env/integrations/torchrl/env.py": {
        (
            "MinLQGTorchEnv._set_seed",
            "....random.SeedSequence().generate_state(1)",
            "....random.SeedSequence().generate_state(2)",
        ): "a seed from fresh entropy: the first of one or of two random words is as random",
        (
            "MinLQGTorchEnv._output",
            "torch.from_numpy(value).reshape(E, N, 1)",
            "torch.from_numpy(value).reshape(E, N, -1)",
        ): "an info array has one entry per agent, E * N: the -1 is 1",
        (
            "MinLQGTorchEnv._output",
            "...rch.from_numpy(rewards).reshape(E, N, 1)",
            "...rch.from_numpy(rewards).reshape(E, N, -1)",
        ): "the rewards have one entry per agent, E * N: the -1 is 1",
    },
}

_SWAP_BINOP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.FloorDiv: ast.Div}
_SWAP_BINOP |= {ast.Pow: ast.Mult, ast.MatMult: ast.Mult}
_SWAP_CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq, ast.NotEq: ast.Eq}
_SWAP_CMP |= {ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn, ast.NotIn: ast.In}
_SWAP_AUG = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult}
_PAIRS = [("min", "max"), ("argmin", "argmax"), ("minimum", "maximum"), ("any", "all"), ("floor", "ceil")]
_SWAP_NAME = {a: b for a, b in _PAIRS} | {b: a for a, b in _PAIRS}
_SKIP_FIELDS = {"annotation", "returns", "type_comment"}

Builder = Callable[[ast.AST], ast.AST]


@dataclass(frozen=True)
class Mutant:
    """One mutant: the ``site``-th mutable node of the module and the ``variant``-th mutation of it."""

    id: int
    site: int
    variant: int
    operator: str
    line: int
    function: str
    before: str
    after: str


def _is_docstring(node: ast.AST, parent: ast.AST | None) -> bool:
    body = getattr(parent, "body", None)
    return (
        isinstance(node, ast.Expr)
        and isinstance(node.value, ast.Constant)
        and isinstance(node.value.value, str)
        and isinstance(body, list)
        and body
        and body[0] is node
    )


def _is_all(node: ast.AST) -> bool:
    return isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets)


def _nodes(tree: ast.AST) -> Iterator[tuple[ast.AST, ast.AST | None, str | None, int | None, str]]:
    """Every node that may be mutated, in a fixed order: ``(node, parent, field, index, function)``."""

    def walk(node, parent, field, index, function):
        if _is_docstring(node, parent) or _is_all(node):
            return
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            function = f"{function}.{node.name}" if function else node.name
        yield node, parent, field, index, function
        for name, value in ast.iter_fields(node):
            if name in _SKIP_FIELDS or (isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and name == "args"):
                continue  # annotations; a function's argument defaults are walked below
            if isinstance(value, list):
                for i, child in enumerate(value):
                    if isinstance(child, ast.AST):
                        yield from walk(child, node, name, i, function)
            elif isinstance(value, ast.AST):
                yield from walk(value, node, name, None, function)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):  # defaults, not the annotations
            for name in ("defaults", "kw_defaults"):
                for i, child in enumerate(getattr(node.args, name)):
                    if child is not None:
                        yield from walk(child, node.args, name, i, function)

    yield from walk(tree, None, None, None, "")


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _set_op(op_type: type) -> Builder:
    def build(node):
        node.op = op_type()
        return node

    return build


def _set_cmp(i: int, op_type: type) -> Builder:
    def build(node):
        node.ops[i] = op_type()
        return node

    return build


def _constant(value: object) -> Builder:
    return lambda node: ast.Constant(value=value)


def _rename(new: str) -> Builder:
    def build(node):
        if isinstance(node.func, ast.Name):
            node.func.id = new
        else:
            node.func.attr = new
        return node

    return build


def _negate_test(node):
    node.test = ast.UnaryOp(op=ast.Not(), operand=node.test)
    return node


def _return_none(node):
    node.value = ast.Constant(value=None)
    return node


def _index_plus_one(node):
    node.slice = ast.BinOp(left=node.slice, op=ast.Add(), right=ast.Constant(value=1))
    return node


def _mutations(node: ast.AST, parent: ast.AST | None) -> list[tuple[str, Builder]]:
    """The mutations of one node: ``(operator, builder)``, the builder changing a copy of the node.

    The constant under a unary minus is not negated (that is the ``unary`` mutant).
    """
    negated = isinstance(parent, ast.UnaryOp) and isinstance(parent.op, ast.USub)
    out: list[tuple[str, Builder]] = []
    if isinstance(node, ast.BinOp) and type(node.op) in _SWAP_BINOP:
        out.append(("binop", _set_op(_SWAP_BINOP[type(node.op)])))
    elif isinstance(node, ast.AugAssign) and type(node.op) in _SWAP_AUG:
        out.append(("augassign", _set_op(_SWAP_AUG[type(node.op)])))
    elif isinstance(node, ast.Compare):
        out += [("compare", _set_cmp(i, _SWAP_CMP[type(op)])) for i, op in enumerate(node.ops) if type(op) in _SWAP_CMP]
    elif isinstance(node, ast.BoolOp):
        out.append(("boolop", _set_op(ast.Or if isinstance(node.op, ast.And) else ast.And)))
    elif isinstance(node, ast.If | ast.While | ast.IfExp | ast.Assert):
        out.append(("condition", _negate_test))
    elif isinstance(node, ast.Constant) and isinstance(node.value, bool):
        out.append(("constant", _constant(not node.value)))
    elif isinstance(node, ast.Constant) and _number(node.value):
        c = node.value
        values = [c + 1, 0] if negated else [c + 1, 0, -c] if c != 0 else [1]
        out += [("constant", _constant(v)) for v in dict.fromkeys(values) if v != c]
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.Not):
        out.append(("unary", lambda n: n.operand))
    elif isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, "attr", None)
        if name in _SWAP_NAME:
            out.append(("call", _rename(_SWAP_NAME[name])))
    elif isinstance(node, ast.Return) and node.value is not None:
        if not (isinstance(node.value, ast.Constant) and node.value.value is None):
            out.append(("return", _return_none))
    if isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Load):
        if isinstance(node.slice, ast.Name):  # a constant index is mutated as a constant
            out.append(("slice", _index_plus_one))
    return out


def _short(node: ast.AST) -> str:
    return " ".join(ast.unparse(node).split())


def _window(before: str, after: str, width: int = 76) -> tuple[str, str]:
    """``before`` and ``after`` cut to a window around their first difference."""
    start = next(
        (i for i, (a, b) in enumerate(zip(before, after, strict=False)) if a != b), min(map(len, (before, after)))
    )
    start = max(0, start - width // 2)

    def cut(text: str) -> str:
        part = text[start : start + width]
        return ("..." if start else "") + part + ("..." if start + width < len(text) else "")

    return cut(before), cut(after)


def _replace(parent: ast.AST, field: str, index: int | None, new: ast.AST) -> None:
    if index is None:
        setattr(parent, field, new)
    else:
        getattr(parent, field)[index] = new


def _context(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> ast.AST:
    """The expression to show a mutation of ``node`` in: a constant is shown in its enclosing call, operation..."""
    if not isinstance(node, ast.Constant) and not (
        isinstance(node, ast.UnaryOp) and isinstance(node.operand, ast.Constant)
    ):
        return node
    context = parents.get(node)
    while context is not None and (
        isinstance(context, ast.keyword | ast.UnaryOp | ast.Tuple | ast.List | ast.arguments)
        or not isinstance(context, ast.expr | ast.keyword | ast.arguments)
    ):
        if isinstance(context, ast.stmt):
            return context
        context = parents.get(context)
    return context if context is not None else node


def enumerate_mutants(source: str) -> list[Mutant]:
    """Every mutant of ``source``, in a fixed order (so a mutant's id names it across runs)."""
    tree = ast.parse(source)
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    out: list[Mutant] = []
    for site, (node, parent, field, index, function) in enumerate(_nodes(tree)):
        context = _context(node, parents)
        before = _short(context)
        for variant, (operator, build) in enumerate(_mutations(node, parent)):
            after = build(copy.deepcopy(node))
            if context is not node:  # show the mutation in its context, then put the node back
                _replace(parent, field, index, after)
                after = context
            line = getattr(node, "lineno", 0)
            out.append(Mutant(len(out), site, variant, operator, line, function, *_window(before, _short(after))))
            if context is not node:
                _replace(parent, field, index, node)
    return out


def mutate(source: str, mutant: Mutant) -> str:
    """The source of ``mutant`` (the whole module re-written by :func:`ast.unparse`)."""
    tree = ast.parse(source)
    for site, (node, parent, field, index, _) in enumerate(_nodes(tree)):
        if site == mutant.site:
            _replace(parent, field, index, _mutations(node, parent)[mutant.variant][1](copy.deepcopy(node)))
            return ast.unparse(ast.fix_missing_locations(tree)) + "\n"
    raise ValueError(f"no site {mutant.site}")


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1", PYTHONHASHSEED="0")
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        env[name] = "1"
    return env


def _pytest(tree: Path, args: list[str], timeout: float | None) -> tuple[int | None, str, float]:
    """Run pytest in ``tree``: (return code or None on a timeout, output, seconds)."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *args]
    start = time.monotonic()
    try:
        done = subprocess.run(cmd, cwd=tree, env=_env(tree), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "", time.monotonic() - start
    return done.returncode, done.stdout + done.stderr, time.monotonic() - start


def collect(tree: Path, groups: list[list[str]]) -> list[list[str]]:
    """The node ids of the tests each group selects (on the unmutated tree), one list per group."""
    out: list[list[str]] = []
    for group in groups:
        code, text, _ = _pytest(tree, ["--collect-only", *group], None)
        if code not in (0, 5):
            raise SystemExit(f"collecting {group} failed:\n{text}")
        ids = [line for line in text.splitlines() if "::" in line and not line.startswith(("ERROR", "FAILED"))]
        if ids:
            out.append(ids)
    return out


def run_tests(tree: Path, groups: list[list[str]], timeout: float | None) -> tuple[str, str, float]:
    """Run the groups one after the other until one fails: (outcome, output, seconds).

    The outcome is ``"passed"``, ``"failed"`` or ``"timeout"`` (the timeout is per group).
    """
    total, out = 0.0, ""
    for ids in groups:
        code, out, seconds = _pytest(tree, ids, timeout)
        total += seconds
        if code is None:
            return "timeout", out, total
        if code != 0:
            return "failed", out, total
    return "passed", out, total


def _scratch() -> Path:
    tree = Path(tempfile.mkdtemp(prefix="minlqg-mutation-"))
    ignore = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.pyc", "runs", ".ruff_cache", ".pytest_cache")
    for name in ("minlqg_env", "baselines", "tests", "benchmarks", "docs"):
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, tree / name, ignore=ignore)
    for path in ROOT.glob("*.*"):
        if path.is_file():
            shutil.copy2(path, tree / path.name)
    return tree


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("module", help="the module, e.g. minlqg_env/shaping.py")
    p.add_argument("--tests", nargs="+", help="the test files (default: MODULE_TESTS[module])")
    p.add_argument("-k", dest="keyword", help="a pytest -k expression for --tests")
    p.add_argument("--max-mutants", type=int, default=None, help="sample this many mutants (default: all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    p.add_argument("--timeout", type=float, default=None, help="seconds per mutant (default: 3 x baseline + 10)")
    p.add_argument("--mutant", type=int, nargs="+", help="run only these mutant ids")
    p.add_argument("--operator", nargs="+", help="run only these operators")
    p.add_argument("--functions", help="run only the mutants in functions whose qualified name matches this regex")
    p.add_argument("--list", action="store_true", help="list the mutants and exit")
    return p.parse_args(argv)


def _select(mutants: list[Mutant], args: argparse.Namespace) -> list[Mutant]:
    if args.mutant is not None:
        return [m for m in mutants if m.id in set(args.mutant)]
    if args.operator:
        mutants = [m for m in mutants if m.operator in args.operator]
    if args.functions:
        mutants = [m for m in mutants if re.search(args.functions, m.function)]
    if args.max_mutants is not None and len(mutants) > args.max_mutants:
        mutants = sorted(random.Random(args.seed).sample(mutants, args.max_mutants), key=lambda m: m.id)
    return mutants


def _report(module: str, results: list[tuple[Mutant, str]]) -> None:
    counts: dict[str, Counter] = {}
    for mutant, outcome in results:
        counts.setdefault(mutant.operator, Counter())[outcome] += 1
    total = Counter(outcome for _, outcome in results)
    print("\n| operator | mutants | killed | timed out | survived | equivalent |\n|---|---|---|---|---|---|")
    for operator, c in sorted(counts.items()) + [("**all**", total)]:
        n = sum(c.values())
        print(f"| {operator} | {n} | {c['killed']} | {c['timeout']} | {c['survived']} | {c['equivalent']} |")
    for mutant, outcome in results:
        if outcome in ("survived", "equivalent"):
            tag = "EQUIVALENT" if outcome == "equivalent" else "SURVIVED"
            print(f"{tag} #{mutant.id} {module}:{mutant.line} in {mutant.function or '<module>'} [{mutant.operator}]")
            print(f"    {mutant.before}  ->  {mutant.after}")
            if outcome == "equivalent":
                print(f"    ({EQUIVALENT[module][(mutant.function, mutant.before, mutant.after)]})")
    dead = total["killed"] + total["timeout"]
    live = dead + total["survived"]
    rate = f"{100 * dead / live:.1f}%" if live else "n/a"
    print(f"\nkill rate {rate}: {dead} killed of {live} non-equivalent mutants ({total['equivalent']} equivalent)")


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    module = Path(args.module).resolve().relative_to(ROOT).as_posix()
    source = (ROOT / module).read_text()
    mutants = enumerate_mutants(source)
    if args.list:
        for m in mutants:
            print(f"#{m.id} {module}:{m.line} [{m.operator}] {m.before}  ->  {m.after}")
        return 0
    groups = [[*args.tests, *(["-k", args.keyword] if args.keyword else [])]] if args.tests else MODULE_TESTS[module]
    selected = _select(mutants, args)
    tree = _scratch()
    try:
        target = tree / module
        target.write_text(ast.unparse(ast.parse(source)) + "\n")  # the baseline, re-written as the mutants are
        ids = collect(tree, groups)
        outcome, out, seconds = run_tests(tree, ids, None)
        if outcome != "passed":
            print(out)
            raise SystemExit("the tests fail on the unmutated module")
        timeout = args.timeout or 3 * seconds + 10
        n_tests = sum(map(len, ids))
        print(f"{module}: {len(mutants)} mutants, running {len(selected)}; {n_tests} tests, baseline {seconds:.1f} s")
        results = []
        for mutant in selected:
            target.write_text(mutate(source, mutant))
            outcome, out, seconds = run_tests(tree, ids, timeout)
            if outcome != "passed":
                outcome = "killed" if outcome == "failed" else "timeout"
            elif (mutant.function, mutant.before, mutant.after) in EQUIVALENT.get(module, {}):
                outcome = "equivalent"
            else:
                outcome = "survived"
            print(f"  #{mutant.id} line {mutant.line} [{mutant.operator}] {outcome} ({seconds:.1f} s)", flush=True)
            results.append((mutant, outcome))
    finally:
        shutil.rmtree(tree, ignore_errors=True)
    _report(module, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
