"""Planted bugs of the classes the generated tests aim at, and which of those tests fail on each.

    python benchmarks/systematic_plants.py [ID ...]

The bugs of :data:`PLANTS` (a boundary moved, a seed that does not flow, an output that aliases state) are
planted one at a time, like :mod:`planted_bugs`'s (``mutation._scratch``: a scratch copy of the tree, the
checkout never touched), and the three files of generated tests (:data:`TESTS`) run on each without ``-x``,
so every test that fails is listed. docs/testing.md ("Systematic tests") has the last run's table.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mutation  # noqa: E402  (benchmarks/ is not a package)
from planted_bugs import Bug  # noqa: E402

TESTS = ["tests/test_boundaries.py", "tests/test_seed_flow.py", "tests/test_aliasing.py"]

_ROWS = [
    (
        "commands/",
        "minlqg_env/commands/arguments.py",
        "value.adjusted() >= _MAX_DIGITS or value != value.to_integral_value():",
        "value.adjusted() >= _MAX_DIGITS:",
        "CLI integers: 2.5e0 truncated to 2 (the integral check dropped)",
    ),
    (
        "commands/",
        "minlqg_env/commands/arguments.py",
        '    if not 0.0 <= v <= 1.0:\n        raise ValueError("value must be in [0, 1]")',
        '    if not 0.0 < v <= 1.0:\n        raise ValueError("value must be in [0, 1]")',
        "CLI FLOAT[0,1]: 0 refused where allowed",
    ),
    (
        "training/",
        "minlqg_env/training/config.py",
        "    if not 0.0 <= v <= 1.0:",
        "    if not 0.0 <= v < 1.0:",
        "TrainConfig gae_lambda: 1 refused (an interval's end)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/equilibrium.py",
        "    if damping > 1:",
        "    if damping >= 1:",
        "find_equilibria damping: 1 refused (< for <=)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "    if confidence >= 1:",
        "    if confidence > 1:",
        "the bootstrap's confidence: 1 accepted",
    ),
    (
        "params.py and env.py",
        "minlqg_env/core.py",
        "    if s >= params.k:",
        "    if s > params.k:",
        "type_index = k accepted",
    ),
    (
        "suite/",
        "minlqg_env/suite/random_games.py",
        "    if k > MAX_TYPES:",
        "    if k >= MAX_TYPES:",
        "random_game types: MAX_TYPES refused (the high end)",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "    seeds = np.random.SeedSequence(seed).generate_state(episodes + 1)\n    bar",
        "    seeds = np.random.SeedSequence(seed or None).generate_state(episodes + 1)\n    bar",
        "evaluate: seed 0 taken as no seed (fresh entropy)",
    ),
    (
        "policies/",
        "minlqg_env/policies/simple.py",
        "        self.rng = np.random.default_rng(self.seed)",
        "        self.rng = np.random.default_rng(np.random.randint(2**31))",
        "RandomPolicy: a generator drawn from numpy's global state, off the caller's seed",
    ),
    (
        "learning/",
        "minlqg_env/integrations/sb3/env.py",
        "        return self._seeds[c * self.n_agents]",
        "        return self._seeds[0]",
        "MinLQGVecEnv: every population reset with population 0's seed (a reused seed)",
    ),
    (
        "learning/",
        "minlqg_env/integrations/sb3/env.py",
        "        return self._buf_obs.reshape(self.num_envs, -1).copy(), rewards",
        "        return self._buf_obs.reshape(self.num_envs, -1), rewards",
        "MinLQGVecEnv.step_wait returns its buffer (aliased)",
    ),
    (
        "params.py and env.py",
        "minlqg_env/core.py",
        "    obs = template.copy() if template is not None else",
        "    obs = template if template is not None else",
        "write_observations: the one-hot template returned (aliased, k > 1)",
    ),
    (
        "commands/",
        "minlqg_env/commands/learning.py",
        "    if args.damping <= 0:",
        "    if args.damping < 0:",
        "minlqg-learn --damping 0 accepted (a rule checked after parsing)",
    ),
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        '        self.n_agents = positive_int("n_agents", n_agents)',
        "        self.n_agents = int(n_agents)",
        "FictitiousPlay n_agents unchecked (2.5 truncated, 0 accepted)",
    ),
    (
        "learning/",
        "minlqg_env/learning/oracles.py",
        "    rng = np.random.default_rng(check_seed(seed))",
        "    rng = np.random.default_rng(check_seed(seed) and 0)",
        "mean_field_costs: the seed checked, then ignored",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/validation.py",
        "    if (positive and not out > 0) or",
        "    if (positive and not out >= 0) or",
        "real_number(positive=True) accepts 0 (every positive real)",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "    return [int(s) for s in np.random.SeedSequence(seed).generate_state(num_envs)]",
        "    return [int(np.random.SeedSequence(seed).generate_state(1)[0])] * num_envs",
        "TorchRL population_seeds: one seed for every population (a reused seed)",
    ),
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "        self.env.np_random = rng  # the learner's",
        "        self.env.np_random = np.random.default_rng()  # the learner's",
        "BestResponseEnv: a finite population off the learner's generator (fresh entropy)",
    ),
]
PLANTS: list[Bug] = [
    Bug(i, area, file, old, new, what) for i, (area, file, old, new, what) in enumerate(_ROWS, start=1)
]


def run(bug: Bug) -> tuple[str, list[str], float]:
    """Plant ``bug`` in a scratch tree and run :data:`TESTS`: (pytest's summary line, the failed tests, seconds)."""
    text = (mutation.ROOT / bug.file).read_text()
    if text.count(bug.old) != 1:
        raise SystemExit(f"bug {bug.id}: its old text occurs {text.count(bug.old)} times in {bug.file}")
    tree = mutation._scratch()
    try:
        (tree / bug.file).write_text(text.replace(bug.old, bug.new))
        start = time.monotonic()
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow", *TESTS]
        done = subprocess.run(cmd, cwd=tree, env=mutation._env(tree), capture_output=True, text=True)
        lines = done.stdout.strip().splitlines()
        failed = sorted(re.sub(r"^FAILED tests/| - .*$", "", line) for line in lines if line.startswith("FAILED"))
        return (lines[-1] if lines else done.stderr[-300:]), failed, time.monotonic() - start
    finally:
        shutil.rmtree(tree, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("ids", nargs="*", type=int, metavar="ID", help="the bugs to plant (default: all)")
    args = parser.parse_args(argv)
    known = {bug.id for bug in PLANTS}
    if set(args.ids) - known:
        parser.error(f"no planted bug {sorted(set(args.ids) - known)}: the ids are {min(known)}-{max(known)}")
    ids = set(args.ids)
    missed = 0
    for bug in PLANTS:
        if ids and bug.id not in ids:
            continue
        summary, failed, seconds = run(bug)
        missed += not failed
        verdict = "caught" if failed else "MISSED"
        print(f"#{bug.id} {bug.file}: {bug.description}\n  {verdict}: {summary} ({seconds:.0f} s)")
        for name in failed:
            print(f"    {name}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
