"""A planted-bug audit: realistic bugs, planted one at a time, and whether the covering tests catch each.

    python benchmarks/planted_bugs.py [--bug ID ...] [--area AREA ...] [--round 1|2|3|4|5|6|7|8] [--timeout SECONDS]
        [--list] [--baseline] [--slow] [--tests 'PYTEST ARGS']

Unlike the operator mutants of ``benchmarks/mutation.py`` (``+`` -> ``-`` at every site), each bug of
:data:`BUGS` is one a developer could plausibly write: an off-by-one, a transposed product, a wrong
quantile, a dropped factor, a cache keyed too loosely, a non-atomic write, a seed reused, a type's
parameter taken from type 0, a mean where a max belongs, a left point where the right one belongs, a
variance where a std belongs... Each is ``(id, area, file, exact old text, new text, description)``,
and the old text must occur exactly once in the file (the script says so otherwise).
Round 1 (#1-59) is the first audits' bugs; round 2 (:data:`ROUND_2`, #60-84) the next audit's, written from
the source before its author read any test; round 3 (:data:`ROUND_3`, #85-114) the one after, written the same way;
round 4 (:data:`ROUND_4`, #115-144) the one after the round-3 class tests, written the same way; round 5
(:data:`ROUND_5`, #145-174) the one after the round-4 class tests, written the same way; round 6 (:data:`ROUND_6`,
#175-204) the one after the round-5 class tests and the systematic tests, written the same way; round 7
(:data:`ROUND_7`, #205-234) the one after the round-6 class tests, written the same way; round 8
(:data:`ROUND_8`, #235-264) the one after round 7, written the same way.

For each bug the file is rewritten in a scratch copy of the tree (``mutation._scratch``; the checkout
is never touched) and the tests of its area (:data:`AREA_TESTS`, or the bug's own ``tests``) run on it,
group after group with ``-x`` (:func:`run_groups`, on ``mutation._pytest``: a subprocess, ``PYTHONPATH``
set to the scratch tree, one BLAS thread, a per-group timeout); ``tests/test_audit.py``, the class tests
of rounds 3 to 6 (``tests/test_oracles_round3.py`` ... ``tests/test_oracles_round6.py``) and the systematic
tests of the fast suite (:data:`SYSTEMATIC_TESTS`: ``tests/test_boundaries.py``, ``tests/test_seed_flow.py``,
``tests/test_aliasing.py``, ``tests/test_type_permutation.py``, ``tests/test_argument_flow.py``, ~80 s
together), when they exist, run first, in that order. A bug is *caught* when a test fails or the run times
out, *missed* when every group passes.
The ``slow`` tests are deselected unless ``--slow`` is given; a group whose ``-k`` selects no test passes, and a
pytest usage error (a missing file) is reported as an *error*, not a catch. ``--baseline`` first runs
every group on the unplanted tree (a group that fails there would "catch" every bug).

The script prints one line per bug (the first failing test of a caught one), then a table per area and
the total. ``--tests 'tests/test_x.py -k name'`` runs only those tests on each bug (no area groups, no
``tests/test_audit.py``): to see that a new test catches its bug.
"""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mutation  # noqa: E402  (benchmarks/ is not a package: the scratch tree and pytest runner of the mutation pass)

ROOT = mutation.ROOT
AUDIT_TESTS = "tests/test_audit.py"
ORACLE_TESTS = (
    "tests/test_oracles_round3.py",
    "tests/test_oracles_round4.py",
    "tests/test_oracles_round5.py",
    "tests/test_oracles_round6.py",
)
#: The systematic tests of the fast suite (boundaries, seed flow, aliasing, type relabelling, argument flow; ~80 s
#: together), run first with the class tests.
SYSTEMATIC_TESTS = (
    "tests/test_boundaries.py",
    "tests/test_seed_flow.py",
    "tests/test_aliasing.py",
    "tests/test_input_aliasing.py",
    "tests/test_type_permutation.py",
    "tests/test_argument_flow.py",
)

_N10000 = " or ".join(mutation._N10000)
_TRAININGS = " or ".join(mutation._TRAININGS)

#: The tests of each area: groups of pytest arguments, run in order (a group may carry its own ``-k``). The
#: targeted tests first (pins, kills, properties), then the module's own test file; the heavy files (trainings,
#: the N = 10 000 reports, whole-command runs) are left out, for a shared machine.
AREA_TESTS: dict[str, list[list[str]]] = {
    "learning/": [
        ["tests/test_pins_learning.py"],
        ["tests/test_kills.py", "tests/test_mutants.py", "-k", "fictitious_play or oracles"],
        ["tests/test_learning.py", "-k", "mixture or assignment or schemes or adaptive"],
    ],
    "benchmark/": [
        ["tests/test_pins_benchmark.py"],
        ["tests/test_mutants.py", "-k", "stats or outputs"],
        ["tests/test_leaderboard.py"],
        ["tests/test_benchmark.py", "-k", "marl or iqm or bootstrap or probability or profile"],
    ],
    "best_response_env.py": [
        ["tests/test_pins_envs.py"],
        ["tests/test_best_response_env.py"],
        ["tests/test_mutants.py", "tests/test_properties.py", "-k", "best_response_env"],
    ],
    "torchrl": [
        ["tests/test_pins_torchrl.py", "tests/test_kills_torchrl.py"],
        ["tests/test_properties.py", "-k", "torchrl"],
        ["tests/test_torchrl.py"],
        ["tests/test_torchrl_shaping.py"],
    ],
    "shaping.py": [
        ["tests/test_pins_shaping.py"],
        ["tests/test_mutants.py", "-k", "shaping"],
        ["tests/test_learning.py", "-k", "shaping or shaped or potential"],
    ],
    "evaluation.py": [
        ["tests/test_pins_scoring.py"],
        ["tests/test_kills.py", "tests/test_mutants.py", "-k", "evaluation"],
        ["tests/test_metric.py"],
    ],
    "game files and io": [
        ["tests/test_pins_files.py"],
        ["tests/test_game_files.py"],
        ["tests/test_suite.py"],
    ],
    "commands/": [
        ["tests/test_pins_commands.py", "tests/test_cli.py"],
        ["tests/test_learning.py", "-k", "command or option"],
        ["tests/test_benchmark.py", "-k", "seeds or parse"],
        ["tests/test_distill.py", "-k", "command"],  # minlqg-learn --distill
        ["tests/test_command_flow.py"],
    ],
    "testing.py": [["tests/test_pins_commands.py", "-k", "assert_"], ["tests/test_testing.py"]],
    "wrappers.py and validation.py": [
        ["tests/test_pins_commands.py", "-k", "step_arrays"],
        ["tests/test_integrations.py"],
        ["tests/test_properties.py", "-k", "action or scal or wrapper"],
        ["tests/test_conformance.py", "-k", "normalised or normalize"],
    ],
    "mfg/": [
        ["tests/test_mfg_riccati.py", "tests/test_mfg_mean_path.py"],
        ["tests/test_pins_scoring.py", "-k", "gibbs"],
        ["tests/test_mfg_best_response.py", "tests/test_mfg_voronoi.py"],
    ],
    "params.py and env.py": [
        ["tests/test_params.py"],
        ["tests/test_dynamics.py", "tests/test_pins_envs.py"],
    ],
    "training/": [
        ["tests/test_pins_files.py"],
        ["tests/test_train.py", "-k", "seed"],
        ["tests/test_command_flow.py", "-k", "train"],
    ],
    "suite/": [["tests/test_suite.py"], ["tests/test_pins_files.py"]],
    "learning/distill.py": [["tests/test_distill.py"]],
    "benchmark/thresholds.py": [["tests/test_thresholds.py"], ["tests/test_leaderboard.py"]],
    "integrations/benchmarl": [["tests/test_benchmarl.py"]],
    "policies/": [["tests/test_policies.py"]],
    "progress.py": [
        ["tests/test_cli_usability.py", "-k", "progress or lines_not_a_bar"],
        ["tests/test_thresholds.py"],
        ["tests/test_benchmark_marl.py", "-k", "clock"],
    ],
    "integrations/sb3": [["tests/test_sb3.py"], ["tests/test_callbacks.py"], ["tests/test_integrations.py"]],
}


@dataclass(frozen=True)
class Bug:
    """One planted bug: ``old`` (exactly once in ``file``) becomes ``new``."""

    id: int
    area: str
    file: str
    old: str
    new: str
    description: str
    tests: list[list[str]] | None = field(default=None, hash=False)
    round: int = 1


def _bugs(*rows: tuple, start: int = 1, round: int = 1) -> list[Bug]:
    return [Bug(i, *row, round=round) for i, row in enumerate(rows, start=start)]


BUGS: list[Bug] = _bugs(
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "seed = int(np.random.SeedSequence([self.seed, self.k]).generate_state(1)[0])",
        "seed = int(np.random.SeedSequence(self.seed).generate_state(1)[0])",
        "a seed reused: every iteration is measured on the same episodes (not seeded from (seed, k))",
    ),
    (
        "learning/",
        "minlqg_env/learning/oracles.py",
        "gap += fraction * float(diff.mean())",
        "gap += float(diff.mean()) / params.k",
        "oracle_gap weighs the types equally, not by their fractions",
    ),
    (
        "learning/",
        "minlqg_env/policies/mixture.py",
        "quantiles = (np.arange(rows.size) + 0.5) / max(rows.size, 1)",
        "quantiles = np.arange(rows.size) / max(rows.size, 1)",
        "a left point where the midpoint belongs: the stratified quantiles i / c, not (i + 1/2) / c",
    ),
    (
        "learning/",
        "minlqg_env/policies/mixture.py",
        "key = (type_index.shape[0], type_index.tobytes())",
        "key = (type_index.shape[0],)",
        "a cache keyed too loosely: a mixture's assignment depends on the number of agents, not their types",
    ),
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "w = np.append((1.0 - step) * self.weights, 0.0)",
        "w = np.append(self.weights, 0.0)",
        "a dropped factor: the old weights are not scaled by (1 - step) in the damped/adaptive schemes",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        "point, low, high = stratified_bootstrap_ci(scores, iqm, seed=seed)",
        "point, low, high = stratified_bootstrap_ci(scores, np.mean, seed=seed)",
        "a mean where the IQM belongs: the leaderboard cells show the mean over seeds",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "alpha = 0.5 * (1.0 - confidence)",
        "alpha = 1.0 - confidence",
        "a wrong quantile: the bootstrap CI's ends at alpha and 1 - alpha, not alpha/2",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        'expl = [_scores(groups[(g, algo)], "exploitability_pct") for g in played]',
        'expl = [np.concatenate([_scores(groups[(g, algo)], "exploitability_pct") for g in played])]',
        "the all-games CI pools the seeds of every game into one stratum (not resampled within games)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/trials.py",
        'return result is not None and result.get("row", {}).get("status") == "ok"',
        "return result is not None",
        "a rerun skips the failed trials too (any result file counts as complete), so they are never retried",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "np.mean((x[:, None] < y[None, :]) + 0.5 * (x[:, None] == y[None, :]))",
        "np.mean(x[:, None] < y[None, :])",
        "the probability of improvement counts ties as 0, not 1/2",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/marl_eval.py",
        "cost = j_star * (1.0 + gap / 100.0)",
        "cost = j_star * gap / 100.0",
        "marl_eval.json: a dropped term, the cost of a curve point taken as J* gap% instead of J* (1 + gap%)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/marl_eval.py",
        'steps = {f"step_{k}": {"step_count": int(p["timesteps"]), **_metrics(p)} for k, p in enumerate(curve)}',
        'steps = {f"step_{k}": {"step_count": int(p["timesteps"]), **_metrics(p)} for k, p in enumerate(curve, 1)}',
        "marl_eval.json: an off-by-one, the steps numbered from step_1",
    ),
    # ------------------------------------------------------------------ best_response_env.py
    (
        "best_response_env.py",
        "minlqg_env/mean_field.py",
        "self.dynamics.running_cost_parts(self.x, self.path[step - 1], u)",
        "self.dynamics.running_cost_parts(self.x, self.path[step], u)",
        "the running cost of step k against xbar(t_{k+1}), the right point, not xbar(t_k)",
    ),
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "self.env, self.policy, self.learner = env, policy, rows.start",
        "self.env, self.policy, self.learner = env, policy, rows.stop - 1",
        "with a finite population the learner is the last agent of its type, not the documented first",
    ),
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "return obs[i].copy(), rewards[i], terminated, {key: value[i] for key, value in infos.items()}",
        "return obs[i], rewards[i], terminated, {key: value[i] for key, value in infos.items()}",
        "a finite population's observation returned as a view of the population's array (aliased)",
    ),
    # ------------------------------------------------------------------ torchrl
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "            self._pending_seeds[c] = None\n",
        "",
        "a set seed is reused by every later reset (not only the next one)",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "x, obs, sums = state.x.clone(), state.obs.clone(), state.sums.clone()",
        "x, obs, sums = state.x, state.obs, state.sums.clone()",
        "a reset writes into the tensors of the TensorDict returned before (no clone)",
    ),
    # ------------------------------------------------------------------ shaping.py
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "np.linalg.solve(eye + agent.M @ agent.BRinvBt * tau, agent.M)",
        "np.linalg.solve(eye + agent.BRinvBt @ agent.M * tau, agent.M)",
        "a transposed product: (I + S M tau)^-1 M, not (I + M S tau)^-1 M (equal only when M and S commute)",
    ),
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "out[rows] = -np.min(destination_distances(x[rows], destinations, self.gains[s][step]), axis=1)",
        "out[rows] = -np.min(destination_distances(x[rows], destinations, self.gains[min(self.gains)][step]), axis=1)",
        "a type's parameter taken from the first type: every agent gets the lowest type's gains",
    ),
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "to_go = params.horizon * (1.0 - np.arange(n_steps + 1) / n_steps)",
        "to_go = params.horizon * (1.0 - np.arange(1, n_steps + 2) / n_steps)",
        "an off-by-one: P(t_{k+1}) in the potential of step k",
    ),
    (
        "shaping.py",
        "minlqg_env/integrations/sb3/best_response.py",
        "            obs = self.core.reset(self.np_random)\n            self._remember_potential()\n",
        "            obs = self.core.reset(self.np_random)\n",
        "BestResponseVecEnv: Phi_0 not recomputed after an automatic reset (the next episode's shaping is off)",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "cdm_error=float(np.abs(cdm - equilibrium.cdm)[present].max())",
        "cdm_error=float(np.abs(cdm - equilibrium.cdm)[present].mean())",
        "a mean where a max belongs: cdm_error averaged over types and destinations",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "x0 = (params.initial_mean[0] + math.sqrt(params.initial_cov[0, 0]) * z)[:, None]",
        "x0 = (params.initial_mean[0] + params.initial_cov[0, 0] * z)[:, None]",
        "a variance where the std belongs: the Gauss-Hermite nodes of expected_value scaled by initial_cov",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "best_response_cost_analytic=float(share[present] @ analytic_by_type[present])",
        "best_response_cost_analytic=float(analytic_by_type[present].mean())",
        "the analytic best-response cost weighs the types equally, not by the population's mix",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "return float(student_t.ppf(0.975, samples.size - 1) * samples.std(ddof=1) / math.sqrt(samples.size))",
        "return float(student_t.ppf(0.95, samples.size - 1) * samples.std(ddof=1) / math.sqrt(samples.size))",
        "a wrong quantile: the 95% CI's half-width from t(0.95), a one-sided 90% interval",
    ),
    # ------------------------------------------------------------------ game files and io
    (
        "game files and io",
        "minlqg_env/io.py",
        "    path = Path(path)\n    fd, tmp = tempfile.mkstemp(",
        '    path = Path(path)\n    path.write_text(text, encoding="utf-8")\n    return\n'
        "    fd, tmp = tempfile.mkstemp(",
        "a non-atomic write: the file written in place (a failed write leaves half a file)",
    ),
    (
        "game files and io",
        "minlqg_env/io.py",
        "    except BaseException:\n        Path(tmp).unlink(missing_ok=True)",
        "    except OSError:\n        Path(tmp).unlink(missing_ok=True)",
        "a failed write that is not an OSError (a TypeError, Ctrl-C) leaves its temporary file behind",
    ),
    (
        "game files and io",
        "minlqg_env/params.py",
        "suffix = path.suffix.lower()",
        "suffix = path.suffix",
        "a game file named *.TOML or *.JSON is refused (the suffix compared case-sensitively)",
    ),
    (
        "game files and io",
        "minlqg_env/suite/specs.py",
        "return list(range(lo, hi + 1))",
        "return list(range(lo, hi))",
        "an off-by-one: random:A-B expands to A..B-1",
    ),
    (
        "game files and io",
        "minlqg_env/suite/random_games.py",
        'head = [float(f"{v:.3f}") for v in (u / u.sum())[:-1]]',
        'head = [float(f"{v:.3f}") for v in (u / u.sum())[1:]]',
        "a random game's fractions: the head taken from the last k - 1 draws (the first type's draw dropped)",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/evaluate.py",
        '    if args.json is not None:\n        problem = writable_file_problem(args.json, "--json")\n'
        "        if problem:\n            parser.error(problem)\n",
        "",
        "minlqg-evaluate --json PATH: an unwritable PATH found only after the evaluation",
    ),
    (
        "commands/",
        "minlqg_env/commands/benchmark.py",
        "seeds += [s for s in range(a, b + 1) if s not in seeds]",
        "seeds += [s for s in range(a, b) if s not in seeds]",
        "an off-by-one: --seeds 0-4 runs the seeds 0..3",
    ),
    (
        "commands/",
        "minlqg_env/commands/learning.py",
        '_SAME_NAME += ("damping", "keep_initial")',
        '_SAME_NAME += ("damping",)',
        "minlqg-learn --keep-initial never reaches fictitious_play (dropped from the same-name list)",
    ),
    # ------------------------------------------------------------------ testing.py
    (
        "testing.py",
        "minlqg_env/testing.py",
        '    params = params if params is not None else getattr(policy, "params", None) or MinLQGParams.paper()\n'
        "    label, ref_label = _label(policy), _label(reference)",
        "    params = params if params is not None else MinLQGParams.paper()\n"
        "    label, ref_label = _label(policy), _label(reference)",
        "assert_not_worse without params scores the policy on the paper's game, not its own",
    ),
    (
        "testing.py",
        "minlqg_env/testing.py",
        "counts = params.type_counts(report.n_agents)[:, None] * report.episodes",
        "counts = params.type_counts(report.n_agents)[:, None]",
        "a dropped factor: the CDM's binomial CI counts the agents of one episode, not of all episodes",
    ),
    # ------------------------------------------------------------------ wrappers.py and validation.py
    (
        "wrappers.py and validation.py",
        "minlqg_env/validation.py",
        "bad = np.flatnonzero(~np.isfinite(u).all(axis=1))",
        "bad = np.flatnonzero(~np.isfinite(u[:, 0]))",
        "an action row with a NaN in a coordinate other than the first passes (m >= 2)",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/wrappers.py",
        "spread = float(np.sqrt(np.max(np.diag(params.initial_cov))))",
        "spread = float(np.max(np.diag(params.initial_cov)))",
        "a variance where the std belongs: the observation's state_scale is max initial_cov, not its sqrt",
    ),
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/riccati.py",
        "P1 = np.kron(np.asarray(params.fractions)[None, :], np.eye(n))",
        "P1 = np.kron(np.full((1, params.k), 1.0 / params.k), np.eye(n))",
        "the mean-path ODE's population average weighs the types equally, not by their fractions",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/riccati.py",
        "dPi = Pi @ S @ Pi - A.T @ Pi - Pi @ A - Q  # (pi-beta-delta)",
        "dPi = Pi @ S @ Pi - A @ Pi - Pi @ A.T - Q  # (pi-beta-delta)",
        "a transposed product: A and A' swapped in the tracking Riccati (equal only for a symmetric A)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/gibbs.py",
        "m0, s0 = float(p.initial_mean[0]), float(np.sqrt(p.initial_cov[0, 0]))",
        "m0, s0 = float(p.initial_mean[0]), float(p.initial_cov[0, 0])",
        "a variance where the std belongs: the gibbs choice map's initial law for n = 1",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/gibbs.py",
        "x0 = p.initial_mean + grid @ psd_factor(p.initial_cov).T",
        "x0 = p.initial_mean + grid @ psd_factor(p.initial_cov)",
        "a transposed factor: the gibbs choice map's quadrature nodes for n >= 2 (wrong for a correlated cov)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/particles.py",
        "x = p.initial_mean + rng.standard_normal((n_particles, p.n)) @ psd_factor(p.initial_cov).T",
        "x = p.initial_mean + rng.standard_normal((n_particles, p.n)) * np.sqrt(np.diag(p.initial_cov))",
        "the particles' initial law drops the correlations of initial_cov (only the diagonal's std)",
    ),
    # ------------------------------------------------------------------ params.py and env.py
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        'order = np.argsort(-(exact - counts), kind="stable")',
        'order = np.argsort(exact - counts, kind="stable")',
        "type_counts gives the spare agents to the smallest remainders, not the largest",
    ),
    (
        "params.py and env.py",
        "minlqg_env/dynamics.py",
        "        cov = F.T @ G\n",
        "        cov = G @ F.T\n",
        "a transposed product: the exact noise covariance G F' instead of F' G (equal only when A commutes)",
    ),
    (
        "params.py and env.py",
        "minlqg_env/dynamics.py",
        "return self.params.initial_mean + z @ self._initial_factor.T",
        "return self.params.initial_mean + z @ self._initial_factor",
        "a transposed factor: the initial states' covariance L'L instead of LL' (wrong for a correlated cov)",
    ),
    # ------------------------------------------------------------------ training/
    (
        "training/",
        "minlqg_env/training/scoring.py",
        '"seed": "eval_seed", "n_steps"',
        '"seed": "seed", "n_steps"',
        "a seed reused: the policies are scored on the training seed, not eval_seed",
    ),
    (
        "training/",
        "minlqg_env/training/folders.py",
        "        if self.target.exists():\n            old = Path(",
        "        if self.target.exists() and any(self.target.iterdir()):\n"
        "            shutil.copytree(self.path, self.target, dirs_exist_ok=True)\n"
        "            shutil.rmtree(self.path, ignore_errors=True)\n"
        "            self.committed = True\n"
        "            return self.target\n"
        "        if self.target.exists():\n            old = Path(",
        "--overwrite merges the new run into the old folder (the old run's other files stay beside the new)",
    ),
    # ------------------------------------------------------------------ a second batch (after the first audit)
    (
        "benchmark/",
        "minlqg_env/benchmark/marl_eval.py",
        '"return": None if cost is None else -cost',
        '"return": None if cost is None else cost',
        "marl_eval.json: a dropped sign, the return is the cost (marl-eval maximises it)",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "cdm[s] = np.bincount(choices[:, sel].ravel(), minlength=l) / choices[:, sel].size",
        "cdm[s] = np.bincount(choices[:, sel].ravel(), minlength=l) / np.count_nonzero(sel)",
        "a dropped factor: the CDM divides the agent-episodes by the agents of one episode",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "v0[:, sl] = responses[s].value(0.0, initial[:, sl].reshape(-1, n)).reshape(episodes, -1)",
        "v0[:, sl] = responses[0].value(0.0, initial[:, sl].reshape(-1, n)).reshape(episodes, -1)",
        "a type's parameter taken from type 0: the control variate V_s(0, x) of every type is type 0's",
    ),
    (
        "best_response_env.py",
        "minlqg_env/mean_field.py",
        "return write_observations(self.layout, x, self.path[step], step / self.n_steps, self._template)",
        "return write_observations(self.layout, x, self.path[step - 1], step / self.n_steps, self._template)",
        "an off-by-one: the learner observes xbar(t_{k-1}) at step k (xbar(T) at reset)",
    ),
    (
        "game files and io",
        "minlqg_env/suite/catalog.py",
        "return float(np.asarray(params.fractions) @ expected_value(brs, params, seed=0))",
        "return float(np.mean(expected_value(brs, params, seed=0)))",
        "a suite game's mean-field cost J(Lambda) weighs the types equally, not by their fractions",
    ),
    (
        "testing.py",
        "minlqg_env/testing.py",
        "return float(student_t.ppf(0.975, diff.size - 1) * diff.std(ddof=1) / math.sqrt(diff.size))",
        "return float(student_t.ppf(0.975, diff.size - 1) * diff.std() / math.sqrt(diff.size))",
        "a biased std: assert_not_worse's paired interval from the std with ddof = 0",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/voronoi.py",
        "        L = psd_factor(cov)\n        out = np.empty((means.shape[0], self.l))",
        "        L = np.sqrt(np.diag(cov)) * np.eye(cov.shape[0])\n        out = np.empty((means.shape[0], self.l))",
        "the Voronoi cell probabilities of n >= 2 drop the correlation of the state's covariance",
    ),
    # ------------------------------------------------------------------ a third batch
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        'info["destination"] = torch.full((rows, self.n_agents), -1, dtype=torch.int64, device=self.device)',
        'info["destination"] = torch.zeros((rows, self.n_agents), dtype=torch.int64, device=self.device)',
        "a reset's info says destination 0, not -1 (nothing chosen yet)",
    ),
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "return 1.0 / (1.0 + self.sign_changes)",
        "return 1.0 / (2.0 + self.sign_changes)",
        "an off-by-one: the adaptive scheme's first step is 1/2, not Kesten's 1 / (1 + 0)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        "f\"| {np.mean(_scores(group, 'cdm_error')):.3f} | ",
        "f\"| {np.median(_scores(group, 'cdm_error')):.3f} | ",
        "a median where the mean belongs: the leaderboard's CDM error (mean) column",
    ),
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        '        if hasattr(self.policy, "reset_seed"):\n            self.policy.reset_seed()\n',
        "",
        "a finite population's random policy is not replayed at reset (its numbers run on across episodes)",
    ),
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        "counts = np.floor(exact).astype(int)",
        "counts = np.round(exact).astype(int)",
        "type_counts rounds before the largest remainders (the counts may not sum to N)",
    ),
)


#: The second round (issue 20's "next audit"): 25 fresh bugs written from the source alone, before reading any
#: test, by another helper playing the next auditor; ``--round 2`` selects them.
ROUND_2: list[Bug] = _bugs(
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "float(move @ self.previous_move) < 0.0",
        "float(move @ self.previous_move) > 0.0",
        "a sign: Kesten's rule counts the moves that keep their direction, not the reversals",
    ),
    (
        "learning/",
        "minlqg_env/learning/oracles.py",
        "            exact, params, exact.mean_path, **kw\n",
        '            exact, params, exact.mean_path, **{**kw, "seed": seed + 1}\n',
        "oracle_gap unpaired: the exact best response scored on other initial states and noise (seed + 1)",
    ),
    (
        "learning/distill.py",
        "minlqg_env/learning/distill.py",
        "u_all[e, step] = np.clip(u, -env.action_bound, env.action_bound)",
        "u_all[e, step] = u",
        "a dropped clip: the distillation targets are the policy's raw actions, not the controls applied",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        '[row["exploitability_pct"] for row in c]) for c in curves]',
        '[row["exploitability_pct"] for row in curves[0]]) for c in curves]',
        "curve bands: every seed's curve takes the first seed's values (only its timesteps are its own)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "return np.mean(x[None, :] < t[:, None], axis=1)",
        "return np.mean(x[None, :] <= t[:, None], axis=1)",
        "a check with <= for <: the performance profile counts the runs at tau as below it",
    ),
    (
        "benchmark/thresholds.py",
        "minlqg_env/benchmark/thresholds.py",
        'return f"{np.median(steps[hit]):,.0f} / {cpu_text} {seeds}"',
        'return f"{np.mean(steps[hit]):,.0f} / {cpu_text} {seeds}"',
        "a mean where the median belongs: the time-to-threshold cell's agent-steps",
    ),
    # ------------------------------------------------------------------ environments
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "        self.env.np_random = rng  # the learner's generator drives the whole population\n",
        "",
        "a seed that does not flow: a finite population draws from its own generator, not reset(seed)'s",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "state_cost, control_cost = sums * self.dt",
        "state_cost, control_cost = sums",
        "a dropped factor: the info's state and control costs are sums of running costs without dt",
    ),
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "to_go = params.horizon * (1.0 - np.arange(n_steps + 1) / n_steps)",
        "to_go = params.horizon * np.arange(n_steps + 1) / n_steps",
        "the potential's gains P(t_k) at the time elapsed t_k, not the time to go T - t_k",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "sp, cp = dynamics.running_cost_parts(xg, realised[e, step], u)",
        "sp, cp = dynamics.running_cost_parts(xg, realised[e, step + 1], u)",
        "the shadow ghosts' running cost against xbar(t_{k+1}), the right point, not xbar(t_k)",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        'run = _rollout(expert, env, seeds[:episodes], "mfg-expert", None)',
        'run = _rollout(expert, env, seeds[1:], "mfg-expert", None)',
        "an off-by-one: expert_cost's J* on the episodes seeds[1:], not evaluate's seeds[:episodes]",
    ),
    # ------------------------------------------------------------------ game files and io
    (
        "game files and io",
        "minlqg_env/io.py",
        "return v if math.isfinite(v) else None",
        "return None if math.isnan(v) else v",
        "to_jsonable keeps an infinite float (only NaN becomes None): the JSON write fails",
    ),
    (
        "game files and io",
        "minlqg_env/params.py",
        'for key in ("horizon", "destinations", "fractions", "initial_mean", "initial_cov"):',
        'for key in ("horizon", "destinations", "initial_mean", "initial_cov"):',
        "a TOML game file drops the fractions (read back as equal fractions)",
    ),
    (
        "suite/",
        "minlqg_env/suite/catalog.py",
        "equilibrium_cost=eqs[ref].cost,",
        "equilibrium_cost=eqs[0].cost,",
        "a suite game's J* is the first equilibrium's cost, not the reference equilibrium's",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/arguments.py",
        "if not 0.0 <= v <= 1.0:",
        "if not 0.0 < v <= 1.0:",
        "a check with < for <=: a [0, 1] option refuses 0",
    ),
    (
        "commands/",
        "minlqg_env/commands/arguments.py",
        "if not value.is_finite() or value.adjusted() >= _MAX_DIGITS or value != value.to_integral_value():",
        "if not value.is_finite() or value.adjusted() >= _MAX_DIGITS:",
        "an integer option accepts 2.5e0 and truncates it to 2 (the integral check dropped)",
    ),
    # ------------------------------------------------------------------ testing.py, wrappers
    (
        "testing.py",
        "minlqg_env/testing.py",
        "low, high = float(np.max((err - half)[present])), float(np.max((err + half)[present]))",
        "low, high = float(np.mean((err - half)[present])), float(np.max((err + half)[present]))",
        "a mean where a max belongs: assert_near_equilibrium's CDM lower bound averaged over the entries",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/wrappers.py",
        "reach = float(np.max(np.abs(params.destinations)))",
        "reach = float(np.max(params.destinations))",
        "a dropped abs: the observation's mean_scale is the largest destination coordinate, not |.|",
    ),
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        "            - 0.5 * trace[:, None]\n",
        "            - trace[:, None]\n",
        "a dropped factor: delta_j's noise term Tr(sigma' Pi sigma) without its 1/2 (the value V is off)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/equilibrium.py",
        "certified=bool(res + 2.0 * se_F <= tol),",
        "certified=bool(res + se_F <= tol),",
        "a dropped factor: a particle solve is certified with residual + SE, not residual + 2 SE",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/voronoi.py",
        "self.offsets.append(np.array([0.5 * (sq[k] - sq[j]) for k in others]))",
        "self.offsets.append(np.array([0.5 * (sq[j] - sq[k]) for k in others]))",
        "a sign: the Voronoi faces' offsets (p_k'Mp_k - p_j'Mp_j) / 2 reversed (zero for symmetric destinations)",
    ),
    # ------------------------------------------------------------------ params.py and env.py
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        "            _arrays_key(self.destinations, self.initial_mean, self.initial_cov),\n            self.horizon,\n",
        "            _arrays_key(self.destinations, self.initial_mean, self.initial_cov),\n",
        "a key too loose: two games that differ only in the horizon are equal (and share the solver's caches)",
    ),
    (
        "params.py and env.py",
        "minlqg_env/dynamics.py",
        "        if self._scalar and len(self._coef) == 1:  # one scalar type: in place\n",
        "        if self._scalar:  # one scalar type: in place\n",
        "a type's parameter taken from type 0: the scalar running costs of every type use type 0's Q and R",
    ),
    # ------------------------------------------------------------------ training/, integrations
    (
        "training/",
        "minlqg_env/training/config.py",
        'freq = self.eval_freq or math.ceil(self.resolved_hyperparameters()["timesteps"] / CURVE_POINTS)',
        'freq = self.eval_freq or self.resolved_hyperparameters()["timesteps"] // CURVE_POINTS',
        "a floor where the ceiling belongs: the default curve period rounded down (204 agent-steps for 2048, not 205)",
    ),
    (
        "integrations/benchmarl",
        "minlqg_env/integrations/benchmarl/task.py",
        "worst = float(max(costs))",
        "worst = float(costs[0])",
        "a type's parameter taken from type 0: the default reward scale from type 0's M only",
    ),
    start=len(BUGS) + 1,
    round=2,
)
BUGS += ROUND_2


#: The third round: 30 fresh bugs written from the source alone, before reading any test, by a third helper
#: playing the next auditor (``--round 3``).
ROUND_3: list[Bug] = _bugs(
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "float(np.abs(exact - self.equilibrium.cdm).max())",
        "float(np.abs(exact - self.equilibrium.cdm).mean())",
        "a mean where a max belongs: the history's cdm_error_exact averaged over types and destinations",
    ),
    (
        "learning/",
        "minlqg_env/learning/oracles.py",
        "np.clip(rows, 0.0, None) / np.maximum(rows.sum(axis=1, keepdims=True), 1e-300)",
        "np.clip(rows, 0.0, None) / np.maximum(rows.sum(axis=0, keepdims=True), 1e-300)",
        "a wrong axis: exact_cdm normalises each destination's column over the types, not each type's row",
    ),
    (
        "learning/",
        "minlqg_env/learning/rl.py",
        "return max(1, round(self.timesteps * self.budget_growth ** int(call)))",
        "return max(1, round(self.timesteps * self.budget_growth ** (int(call) + 1)))",
        "an off-by-one: the RL oracle's call c trains timesteps g^(c+1), not g^c (call 0 already grown)",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "draws = [s[rng.integers(0, s.size, size=(n_resamples, s.size))] for s in strata]",
        "draws = [s[rng.integers(0, s.size - 1, size=(n_resamples, s.size))] for s in strata]",
        "an off-by-one: the bootstrap never draws a stratum's last score (integers' high is exclusive)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        'baselines = next(iter(r["baselines"] for rs in groups.values() for r in rs if r["row"]["game"] == game), {})',
        'baselines = next(iter(r["baselines"] for rs in groups.values() for r in rs), {})',
        "a key too loose: every game's leaderboard table shows the first game's baselines",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/trials.py",
        "per_measure = config.n_agents * config.n_steps * FP_EPISODES",
        "per_measure = config.n_agents * config.n_steps",
        "a dropped factor: a fictitious-play trial's curve counts one episode per measurement, not FP_EPISODES",
    ),
    # ------------------------------------------------------------------ environments
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "self._core = MeanFieldAgents(params, self.mean_path, self.type_index, 1, n_steps, bound)",
        "self._core = MeanFieldAgents(params, self.mean_path, 0, 1, n_steps, bound)",
        "a type's parameter taken from type 0: the mean-field learner has type 0's dynamics, costs and one-hot",
    ),
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "return obs[i].copy(), rewards[i], terminated, {key: value[i] for key, value in infos.items()}",
        "return obs[i].copy(), rewards[i], terminated, {key: value[:1] for key, value in infos.items()}",
        "a finite population's info is agent 0's, not the learner's (the same only for type 0)",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "        xbar = dyn.mean(x)\n",
        "        xbar = state.xbar\n",
        "a stale mean: the torchrl step keeps the reset's population mean (observation and running cost)",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "rng.standard_normal(int(self._pos[c]) * self._size)",
        "rng.standard_normal((int(self._pos[c]) + 1) * self._size)",
        "an off-by-one: a rewind before an unseeded reset skips one step's normals more than were used",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/dynamics.py",
        "return 0.5 * ((v @ W) * v).sum(-1)",
        "return ((v @ W) * v).sum(-1)",
        "a dropped factor 1/2: torch's quadratic form of the running costs (n >= 2)",
    ),
    # ------------------------------------------------------------------ shaping.py
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "            return -np.min(destination_distances(x, destinations, gains), axis=1)\n",
        "            return -np.max(destination_distances(x, destinations, gains), axis=1)\n",
        "a max where a min belongs: the potential of one type measured to the farthest destination",
    ),
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "np.linalg.solve(eye + agent.M @ agent.BRinvBt * tau, agent.M)",
        "np.linalg.solve(eye + agent.M @ agent.B @ agent.B.T * tau, agent.M)",
        "a dropped factor: the potential's gains with B B' for B R^-1 B' (right only when R = 1)",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "student_t.ppf(0.975, samples.size - 1)",
        "student_t.ppf(0.975, samples.size)",
        "an off-by-one: the CI's Student t with E degrees of freedom, not E - 1",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "mean_path_error=float(np.abs(path - eq_path).max()),",
        "mean_path_error=float(np.abs(path - eq_path).mean()),",
        "a mean where a max belongs: the report's mean_path_error averaged over the grid",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "u[sl] = responses[s].control(times[step], xg[sl])",
        "u[sl] = responses[s].control(times[step + 1], xg[sl])",
        "the shadow ghosts' control at t_{k+1}, the right point, not t_k (held over [t_k, t_{k+1}))",
    ),
    # ------------------------------------------------------------------ game files, io, suite
    (
        "game files and io",
        "minlqg_env/params.py",
        "return repr(float(value))",
        'return f"{float(value):g}"',
        "a lossy format: TOML game files write floats with 6 significant digits (no exact round trip)",
    ),
    (
        "game files and io",
        "minlqg_env/io.py",
        "            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the mode open() would\n",
        "",
        "an atomic write leaves mkstemp's mode 0600, not the mode open() gives (others cannot read the file)",
    ),
    (
        "suite/",
        "minlqg_env/suite/random_games.py",
        ">= MIN_SEPARATION**2 for q in points",
        ">= MIN_SEPARATION for q in points",
        "a dropped square: random destinations only sqrt(2) apart, not MIN_SEPARATION = 2",
    ),
    (
        "suite/",
        "minlqg_env/suite/random_games.py",
        "if not 2 <= l <= MAX_DESTINATIONS:",
        "if not 2 <= l < MAX_DESTINATIONS:",
        "a validation bound off by one: random_game refuses destinations = MAX_DESTINATIONS",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/game_options.py",
        "for name in TYPE_FIELDS if getattr(args, name, None) is not None}",
        "for name in TYPE_FIELDS if getattr(args, name, None)}",
        "a truthiness test: an override of 0 (--A 0, --Q 0) is dropped",
    ),
    (
        "commands/",
        "minlqg_env/commands/arguments.py",
        "        if v < low:\n",
        "        if v <= low:\n",
        "a check with <= for <: int_at_least(low) refuses low itself",
    ),
    # ------------------------------------------------------------------ training/
    (
        "training/",
        "minlqg_env/training/scoring.py",
        'recorded[f] >= (0 if k == "seed" else 1)',
        "recorded[f] >= 1",
        "a validation bound off by one: a run's recorded evaluation seed 0 is ignored (rescored on the default)",
    ),
    (
        "training/",
        "minlqg_env/training/scoring.py",
        'bool(metrics["cost_gap_pct"] <= 100 * GOAL)',
        'bool(metrics["cost_gap_pct"] <= GOAL)',
        "a dropped factor 100: the cost goal compares a percentage with the fraction GOAL",
    ),
    (
        "training/",
        "minlqg_env/training/config.py",
        "return self.n_steps * population",
        "return self.n_steps * self.n_agents",
        "a dropped factor: PPO's update_steps (one rollout) without the copies",
    ),
    # ------------------------------------------------------------------ mfg/, policies
    (
        "mfg/",
        "minlqg_env/mfg/riccati.py",
        "dSigma = -np.exp(2.0 * ell) * (Psi_hat @ SS @ Psi_hat.T)",
        "dSigma = -np.exp(ell) * (Psi_hat @ SS @ Psi_hat.T)",
        "a dropped factor 2: Sigma_t integrates exp(ell) Psi_hat SS Psi_hat', not Psi SS Psi' = exp(2 ell) ...",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        'base = np.einsum("ni,tji->tnj", x, c["Psi"])',
        'base = np.einsum("ni,tij->tnj", x, c["Psi"])',
        "a transposed product: the terminal law's mean Psi' x, not Psi x (n >= 2, a non-symmetric A)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        "w[..., 0, None] * (beta[:, 0, :] - beta[:, 1, :])",
        "w[..., 1, None] * (beta[:, 0, :] - beta[:, 1, :])",
        "the l = 2 control's weights swapped: w_2 beta_1 + w_1 beta_2",
    ),
    (
        "policies/",
        "minlqg_env/policies/lqr.py",
        "elif np.any(episode_start):",
        "elif np.all(episode_start):",
        "LQRCommit re-chooses only when every row starts an episode (a partial episode_start is ignored)",
    ),
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        "return _arrays_key(self.A, self.B, self.sigma, self.Q, self.R, self.M)",
        "return _arrays_key(self.A, self.B, self.sigma, self.Q, self.R)",
        "a key too loose: agent types that differ only in M are equal (and share the Riccati cache)",
    ),
    start=len(BUGS) + 1,
    round=3,
)
BUGS += ROUND_3


#: The fourth round: 30 fresh bugs written from the source alone, before reading any test, by a fourth helper
#: playing the next auditor after the round-3 class tests (``--round 4``).
ROUND_4: list[Bug] = _bugs(
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/oracles.py",
        "used = np.flatnonzero(w > 0)",
        "used = np.flatnonzero(w >= 0)",
        "a check with >= for >: mixture_cdm needs every component's CDM, also those of weight 0 (fictitious play "
        "without keep_initial from a policy with no exact CDM: cdm_exact is None for ever)",
    ),
    (
        "learning/",
        "minlqg_env/learning/rl.py",
        "return -(-self.call_budget(call) // unit) * unit",
        "return (self.call_budget(call) // unit) * unit",
        "a floor where the ceiling belongs: call_agent_steps rounds the budget down to whole rollouts (SB3 rounds "
        "up), so the counted agent-steps are short (and 0 below one rollout)",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "return trim_mean(np.asarray(scores, dtype=float), 0.25, axis=axis)",
        "return trim_mean(np.asarray(scores, dtype=float), 0.2, axis=axis)",
        "a wrong percentile: the IQM trims 20% from each end, not 25% (4 seeds: the plain mean; 8: one, not two)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        "poi = f\"{probability_of_improvement([expl], [_scores(ref, 'exploitability_pct')]):.2f}\"",
        "poi = f\"{probability_of_improvement([_scores(ref, 'exploitability_pct')], [expl]):.2f}\"",
        "arguments swapped: a game table's P(better than reference) is P(reference better), 1 - P",
    ),
    # ------------------------------------------------------------------ best_response_env.py
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "start = np.full(env.n_agents, env.step_index == 0)",
        "start = np.zeros(env.n_agents, dtype=bool)",
        "a finite population's policy never sees episode_start = True (not even at the first step of an episode)",
    ),
    (
        "best_response_env.py",
        "minlqg_env/mean_field.py",
        "        u = np.clip(u, -self.action_bound, self.action_bound)\n",
        "",
        "a dropped clip: the mean-field learners (BestResponseEnv, BestResponseVecEnv, oracle_gap) act with "
        "controls outside the action box",
    ),
    # ------------------------------------------------------------------ torchrl
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "sums[:, index] = 0.0",
        "sums[index] = 0.0",
        "a wrong axis: a reset zeroes the rows of the (state, control) axis, not the populations' (one "
        "population: its control cost runs on into the next episode; a partial reset zeroes the wrong ones)",
    ),
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/dynamics.py",
        "[0.5 * float(t.M[0, 0]) for t in params.types], dynamics.type_index",
        "[0.5 * float(params.types[0].M[0, 0]) for t in params.types], dynamics.type_index",
        "a type's parameter taken from type 0: torch's terminal cost (n = 1) of every type with type 0's M",
    ),
    # ------------------------------------------------------------------ shaping.py (and sb3)
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "if types.size and (types[0] < 0 or types[-1] >= params.k):",
        "if types.size and (types[0] < 0 or types[-1] > params.k):",
        "a validation bound off by one: TerminalPotential accepts type_index = k (an IndexError later, not the "
        "ValueError)",
    ),
    (
        "shaping.py",
        "minlqg_env/integrations/sb3/best_response.py",
        "rewards = rewards + self._last_potential - before",
        "rewards = rewards + self._last_potential - before\n            self._returns += self._last_potential - before",
        "BestResponseVecEnv: the episode returns in the infos carry the shaping (they are the return minus Phi_0, "
        "not -J)",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "            np.clip(u, -action_bound, action_bound, out=u)\n",
        "",
        "a dropped clip: the shadow ghosts play the best response unclipped (the agents' controls are clipped), "
        "so with a binding action bound the exploitability is off",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "cdm[s] = np.bincount(choices[:, sel].ravel(), minlength=l) / choices[:, sel].size",
        "cdm[s] = np.bincount(choices[:, sel].ravel(), minlength=l) / choices.size",
        "a wrong denominator: each type's CDM row divided by all the agent-episodes, not its type's (k >= 2: the "
        "rows sum to the type's share)",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "exploitability_ci95=_ci95(episode_gap, se_last(cost - ghost_cost)),",
        "exploitability_ci95=_ci95(episode_gap, se_last(cost)),",
        "unpaired: a single episode's exploitability CI from the cost's agent-level SE, not the paired "
        "difference's (far too wide)",
    ),
    # ------------------------------------------------------------------ game files and io
    (
        "game files and io",
        "minlqg_env/io.py",
        "if isinstance(value, (list, tuple)):",
        "if isinstance(value, list):",
        "to_jsonable leaves a tuple as it is: a tuple holding NaN or a numpy integer fails the JSON write",
    ),
    (
        "game files and io",
        "minlqg_env/params.py",
        "        if isinstance(types, dict):\n            types = [types]\n",
        "",
        "a game file whose types is one table ([types], a dict), not an array of tables, is refused",
    ),
    # ------------------------------------------------------------------ commands/ (and progress.py)
    (
        "commands/",
        "minlqg_env/commands/evaluate.py",
        'given["seed"] = args.eval_seed if args.seed is None else args.seed',
        'given["seed"] = args.seed',
        "a seed not forwarded: minlqg-evaluate --eval-seed S is ignored (scored on the run's or the default seed)",
    ),
    (
        "commands/",
        "minlqg_env/progress.py",
        "if tenth > self.last_tenth and (done or now - self.last_time >= self.min_seconds):",
        "if tenth > self.last_tenth and now - self.last_time >= self.min_seconds:",
        "LineProgress: the 100% line is not printed when the work ends within min_seconds of the last line",
    ),
    # ------------------------------------------------------------------ testing.py
    (
        "testing.py",
        "minlqg_env/testing.py",
        "counts = params.type_counts(report.n_agents)[:, None] * report.episodes",
        "counts = params.type_counts(report.n_agents)[None, :] * report.episodes",
        "a wrong axis: the CDM's binomial CI counts type s's agents by destination s (k >= 2: transposed, or a "
        "shape error when k != l)",
    ),
    # ------------------------------------------------------------------ wrappers.py and validation.py
    (
        "wrappers.py and validation.py",
        "minlqg_env/wrappers.py",
        "state_scale=spread if spread > 0 else reach",
        "state_scale=spread if spread > 0 else 1.0",
        "a point initial law (initial_cov = 0) gets state_scale 1, not the destinations' scale max |p_j|",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/validation.py",
        "if (finite and not np.isfinite(out)) or np.isnan(out):",
        "if finite and not np.isfinite(out):",
        "real_number(finite=False) lets NaN through (max_time = nan, max_memory = nan: no budget at all)",
    ),
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/riccati.py",
        "dXi = -(A.T - pi @ S) @ Xi",
        "dXi = -(A.T - S @ pi) @ Xi",
        "a transposed product: the co-state transition Xi with S pi for pi S (k >= 2 or n >= 2: the mean path "
        "xbar^Lambda is off)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        'dh = np.einsum("kab,bc,klc->kla", Psi, S, beta)',
        'dh = np.einsum("kba,bc,klc->kla", Psi, S, beta)',
        "a transposed factor: h_j integrates Psi' S beta_j, not Psi S beta_j (n >= 2, a non-symmetric Psi)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        'trace = np.einsum("ab,kbc,ca->k", sig.T, Pi, sig)',
        'trace = np.einsum("ab,kbc,ca->k", sig, Pi, sig.T)',
        "a transposed product: delta_j's noise term Tr(sigma Pi sigma'), not Tr(sigma' Pi sigma) (n >= 2, a "
        "non-normal sigma)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/particles.py",
        "u = br.control(k * dt, x)  # held over",
        "u = br.control((k + 1) * dt, x)  # held over",
        "the particles' control at t_{k+1}, the right point, not t_k (the particle CDM biased by O(dt))",
    ),
    # ------------------------------------------------------------------ params.py and env.py
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        '_check_psd("M", M, strict=True)',
        '_check_psd("M", M, strict=False)',
        "a validation bound inclusive: a singular terminal cost M (M = 0) is accepted",
    ),
    (
        "params.py and env.py",
        "minlqg_env/env.py",
        "if seed is not None or self.np_random is None:",
        "if self.np_random is None:",
        "a seed not forwarded: reset(seed=s) after the first reset keeps the old generator",
    ),
    (
        "params.py and env.py",
        "minlqg_env/dynamics.py",
        "vl[:n, n:] = sig @ sig.T",
        "vl[:n, n:] = sig.T @ sig",
        "a transposed product: the exact noise covariance from sigma' sigma, not sigma sigma' (n >= 2, a "
        "non-normal sigma)",
    ),
    # ------------------------------------------------------------------ training/, suite/, policies/
    (
        "training/",
        "minlqg_env/training/folders.py",
        "    if not run_files:\n",
        "    if not run_files and not overwrite:\n",
        "--overwrite replaces a folder that is not a run folder (its other files deleted), not refused",
    ),
    (
        "suite/",
        "minlqg_env/suite/catalog.py",
        'text = json.dumps(params.to_dict(), sort_keys=True, separators=(",", ":"))',
        'text = json.dumps(params.to_dict(), separators=(",", ":"))',
        "game_hash without sort_keys: not the sha256 of the documented canonical JSON (every hash and trial name "
        "changes)",
    ),
    (
        "policies/",
        "minlqg_env/policies/mixture.py",
        'np.searchsorted(edges, quantiles, side="right")',
        'np.searchsorted(edges, quantiles, side="left")',
        "a quantile on a cumulative-weight edge goes to the lower component (intervals (a, b], not [a, b): "
        "weights 1/2, 1/2 and an odd count of a type)",
    ),
    start=len(BUGS) + 1,
    round=4,
)
BUGS += ROUND_4


#: The fifth round: 30 fresh bugs written from the source alone, before reading any test, by a fifth helper
#: playing the next auditor after the round-4 class tests (``--round 5``), weighted towards the areas the
#: earlier rounds visited least (``progress.py``, ``policies/``, ``integrations/sb3``, ``commands/``,
#: ``training/``, ``suite/``).
ROUND_5: list[Bug] = _bugs(
    # ------------------------------------------------------------------ progress.py
    (
        "progress.py",
        "minlqg_env/progress.py",
        "self._paused = (self._paused[0] + after[0] - before[0], self._paused[1] + after[1] - before[1])",
        "self._paused = (after[0] - before[0], after[1] - before[1])",
        "a running total overwritten: WorkClock leaves out only the last pause (a curve's second evaluation "
        "puts the first one's seconds back into cpu_seconds / wall_seconds)",
    ),
    (
        "progress.py",
        "minlqg_env/progress.py",
        "bar = progress_bar(len(items), desc, unit=unit, file=file, min_seconds=min_seconds)",
        "bar = progress_bar(len(items), desc, unit=unit, file=file)",
        "an argument not passed on: track(..., min_seconds=0) in a log prints at most a line per 5 s (the "
        "progress_bar default), not one per tenth",
    ),
    # ------------------------------------------------------------------ policies/
    (
        "policies/",
        "minlqg_env/policies/lqr.py",
        "state = np.array(state, dtype=np.int64)",
        "state = np.asarray(state, dtype=np.int64)",
        "an alias for a copy: LQRCommit re-chooses in the caller's state array (the state passed in changes "
        "under the caller when some agents start a new episode)",
    ),
    (
        "policies/",
        "minlqg_env/policies/distilled.py",
        "return self.output_mean + self.output_scale * (h @ w.T + b), state",
        "return self.output_mean + self.output_scale * np.tanh(h @ w.T + b), state",
        "a squashed output layer: DistilledPolicy applies tanh to the last layer too (f(z) = W_L h + b_L is "
        "linear; the controls are bounded by |mu_u| + s_u)",
    ),
    (
        "policies/",
        "minlqg_env/policies/expert.py",
        "if not -len(eqs) <= equilibrium < len(eqs):",
        "if not -len(eqs) <= equilibrium <= len(eqs):",
        "an index bound off by one: MFGExpert(params, equilibrium=len(eqs)) passes the check and fails with an "
        "IndexError, not the ValueError naming the range",
    ),
    # ------------------------------------------------------------------ integrations/sb3
    (
        "integrations/sb3",
        "minlqg_env/integrations/sb3/env.py",
        "return self._seeds[c * self.n_agents]",
        "return self._seeds[c]",
        "a wrong index: population c of MinLQGVecEnv is seeded with seed + c, not seed + c * n_agents (the seed of "
        "its first slot; copies = 2: population 1 gets the seed of slot 1)",
    ),
    (
        "integrations/sb3",
        "minlqg_env/integrations/sb3/policy.py",
        "self.scale_observation(obs), state=state, episode_start=episode_start, deterministic=deterministic",
        "self.scale_observation(obs), state=state, episode_start=episode_start, deterministic=True",
        "a flag not passed on: SB3Policy.predict(..., deterministic=False) returns the mode, not a sample",
    ),
    # ------------------------------------------------------------------ shaping.py (MinLQGVecEnv)
    (
        "shaping.py",
        "minlqg_env/integrations/sb3/env.py",
        "before = self._last_potential[c].copy()",
        "before = self._last_potential[c]",
        "a stale alias: MinLQGVecEnv(shaping=True) keeps a view of the potential it overwrites, so "
        "Phi(x_{k+1}) - Phi(x_k) is 0 and the rewards are never shaped",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/evaluate.py",
        '                n_steps=settings["n_steps"],\n                seed=settings["seed"],\n',
        '                n_steps=settings["n_steps"],\n',
        "a seed not passed on: minlqg-evaluate --finite-n ... --seed S runs the study on seed 0",
    ),
    (
        "commands/",
        "minlqg_env/commands/learning.py",
        "if not index.isdigit() or int(index) >= params.l:",
        "if not index.isdigit() or int(index) > params.l:",
        "a bound off by one: minlqg-learn --initial destination-l (l destinations, 0-based) passes the check and "
        "fails later with a traceback, not a one-line error (exit 2)",
    ),
    (
        "commands/",
        "minlqg_env/commands/train.py",
        "return {key: getattr(args, key) for key in OVERRIDABLE if getattr(args, key, None) is not None}",
        "return {key: getattr(args, key) for key in OVERRIDABLE if getattr(args, key, None)}",
        "a falsy value taken for a missing one: --no-shaping, --learning-rate-final 0, --log-std-init 0 or "
        "--gae-lambda 0 are dropped (the algorithm's default is used)",
    ),
    # ------------------------------------------------------------------ training/
    (
        "training/",
        "minlqg_env/training/folders.py",
        'command = [str(c) for c in run_config.get("command") or [] if c not in ("--overwrite", "--resume")]',
        'command = [str(c) for c in run_config.get("command") or [] if c != "--resume"]',
        "a partial run's notice keeps --overwrite in the command it suggests (COMMAND --overwrite --resume, "
        "which train.py refuses)",
    ),
    (
        "training/",
        "minlqg_env/training/run.py",
        "seed=config.eval_seed,",
        "seed=config.seed,",
        "a seed mixed up: the learning curve is scored on the training seed, not eval_seed",
    ),
    # ------------------------------------------------------------------ suite/
    (
        "suite/",
        "minlqg_env/suite/random_games.py",
        "mean = np.vectorize(_sig)(dest.mean(axis=0) + rng.random(n) - 0.5)",
        "mean = np.vectorize(_sig)(dest.mean() + rng.random(n) - 0.5)",
        "a wrong axis: a random game's initial mean is the mean of all destination coordinates, not the "
        "centroid (n >= 2: every coordinate the same centre)",
    ),
    (
        "suite/",
        "minlqg_env/suite/specs.py",
        "out += [g for g in items if g not in out]",
        "out += items",
        "expand_games keeps repeats (['paper', 'paper'] or random:0-2 with random:1: a game played twice)",
    ),
    # ------------------------------------------------------------------ game files and io
    (
        "game files and io",
        "minlqg_env/io.py",
        "if isinstance(value, (bool, np.bool_)):",
        "if isinstance(value, bool):",
        "one type's case for all: to_jsonable leaves numpy booleans as they are (np.bool_ is no np.integer), so "
        "a report holding one fails its JSON write",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/trials.py",
        "if (self.is_file or self.overrides) and self.params is not None:",
        "if self.is_file and self.params is not None:",
        "a key too loose: a trial of an overridden suite game (--Q 10) is named without the game's short hash "
        "(ppo-paper-Q10-seed0, not ppo-paper-Q10-<hash>-seed0)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/trials.py",
        'return {"timesteps": max(config.timesteps // trial.fp_iterations, 1)}',
        'return {"timesteps": config.timesteps}',
        "a dropped fraction: an fp-ppo trial gives the RL oracle the sweep's whole budget per iteration, not "
        "timesteps / iterations",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "if confidence >= 1:",
        "if confidence > 1:",
        "a bound inclusive: stratified_bootstrap_ci accepts confidence = 1 (the interval of the min and max "
        "resample), not the ValueError for (0, 1)",
    ),
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/mean_path.py",
        "            return self._grid.copy()",
        "            return self._grid",
        "an alias for a copy: MeanPath.on_grid returns the path's own grid values (documented: a new array), so "
        "a caller that edits them changes the path",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/tables.py",
        "return {int(s) for s in np.rint(t / horizon * n_steps)}",
        "return {int(s) for s in t / horizon * n_steps}",
        "truncation for rounding: snapshot_steps takes the step below, not the nearest (t = 0.29 T with 100 "
        "steps: step 28; a time between steps: the earlier one)",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "mf = float(np.asarray(params.fractions) @ expected_value(brs, params, seed=seed))",
        "mf = float(np.mean(expected_value(brs, params, seed=seed)))",
        "a mean for a weighted mean: finite_n_study's mean-field cost weighs the types equally (k >= 2 with "
        "unequal fractions)",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "share = np.bincount(type_index, minlength=params.k) / n_agents  # the population's type mix",
        "share = np.asarray(params.fractions)  # the population's type mix",
        "the nominal mix for the realised one: the analytic best-response cost weighs the types by the game's "
        "fractions, not the population's counts (small N), and a type with no agent counts as present",
    ),
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "            history=list(self.history),",
        "            history=self.history,",
        "a stale alias: FictitiousPlay.result()'s history is the loop's own list, so it grows when the loop runs on",
    ),
    (
        "learning/distill.py",
        "minlqg_env/learning/distill.py",
        "            obs_all[e, step] = obs\n"
        "            u_all[e, step] = np.clip(u, -env.action_bound, env.action_bound)\n"
        "            obs, _, _, _ = env.step_arrays(u)\n",
        "            u_all[e, step] = np.clip(u, -env.action_bound, env.action_bound)\n"
        "            obs, _, _, _ = env.step_arrays(u)\n"
        "            obs_all[e, step] = obs\n",
        "an off-by-one pairing: population_samples pairs each control with the next step's observation",
    ),
    # ------------------------------------------------------------------ best_response_env.py
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "        return self._obs[self.learner : self.learner + 1].copy()  # not a view: the policy reads self._obs",
        "        return self._obs[self.learner : self.learner + 1]",
        "a view for a copy: a finite population's reset returns a view of the population's observations, so a "
        "caller that scales its observation in place changes what the others' policy reads",
    ),
    # ------------------------------------------------------------------ params.py and env.py
    (
        "params.py and env.py",
        "minlqg_env/env.py",
        "return obs_d, rew_d, terminations, self._all_false.copy(), per_agent_infos(agents, infos, self._agent_rows)",
        "return obs_d, rew_d, terminations, self._all_false, per_agent_infos(agents, infos, self._agent_rows)",
        "a shared dict for a fresh one: step()'s truncations is the environment's template, so a wrapper that "
        "edits it changes every later step's terminations and truncations",
    ),
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        "return self.B @ np.linalg.solve(self.R, self.B.T)",
        "return self.B.T @ np.linalg.solve(self.R, self.B)",
        "a transposed product: BRinvBt is B' R^-1 B, not B R^-1 B' (n = m >= 2 with a non-symmetric B; the "
        "Riccati equations, the potential and Assumption 1 all use it)",
    ),
    # ------------------------------------------------------------------ wrappers.py and validation.py
    (
        "wrappers.py and validation.py",
        "minlqg_env/wrappers.py",
        '        if not self.observe_mean:\n            out["observe_mean"] = False\n        return out',
        "        return out",
        "a partial write: ObservationScaling.to_dict drops observe_mean = False, so a saved run of (t, x) "
        "policies is loaded with the mean observed",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/validation.py",
        "if (positive and not out > 0) or (nonnegative and not out >= 0):",
        "if (positive and out < 0) or (nonnegative and out < 0):",
        "a bound inclusive: real_number(positive=True) accepts 0 (action_bound = 0, a state_scale of 0: a "
        "division by zero later)",
    ),
    start=len(BUGS) + 1,
    round=5,
)
BUGS += ROUND_5


#: The sixth round: 30 fresh bugs written from the source alone, before reading any test, by a sixth helper
#: playing the next auditor after the round-5 class tests and the systematic tests (``--round 6``), weighted
#: towards what the earlier rounds visited least (``training/``, ``benchmark/`` marl and sweep, ``mfg/``
#: equilibrium search with k >= 2, ``learning/``, ``suite/``, ``core.py``, ``policies/base.py``).
ROUND_6: list[Bug] = _bugs(
    # ------------------------------------------------------------------ params.py and env.py (core.py)
    (
        "params.py and env.py",
        "minlqg_env/core.py",
        "            built.update(dict.items(self))\n",
        "",
        "a partial merge: AgentInfos.complete() rebuilds every agent's info, dropping those already built (an "
        "info the caller looked up and edited loses the edit, and is no longer the same object, once values(), "
        "items(), == or a copy completes the dict)",
    ),
    (
        "params.py and env.py",
        "minlqg_env/params.py",
        "_arrays_key(self.destinations, self.initial_mean, self.initial_cov),",
        "_arrays_key(self.destinations, self.initial_mean),",
        "a cache keyed too loosely: MinLQGParams equality and hash ignore initial_cov (two games that differ only "
        "in their initial law are equal, and every cache keyed on the game returns the other one's solution)",
    ),
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/fokker_planck.py",
        "mids = (np.arange(n_steps) + 0.5) * dt",
        "mids = np.arange(n_steps) * dt",
        "the left point for the midpoint: the Fokker-Planck drift of each implicit step frozen at t_n, not at "
        "t_n + dt/2 (documented: 'the drift frozen at the midpoint of each step')",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/equilibrium.py",
        'seed=opts["seed"] + br.type_index,',
        'seed=opts["seed"],',
        "a seed reused: every type's particles of choice_map(method='particles') are drawn from the same seed "
        "(documented: type s uses seed + s), so the rows of F share their noise",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/equilibrium.py",
        "cuts = np.sort(u.reshape(n_starts, k, l - 1), axis=2)",
        "cuts = np.sort(u.reshape(n_starts, k, l - 1), axis=1)",
        "a wrong axis: the root finder's Sobol design sorts the cuts across the types, not within each row (for "
        "k >= 2, l >= 3 the spacings of a row can be negative: starts off the simplices)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/equilibrium.py",
        "theta = css[np.arange(k), rho - 1] / rho",
        "theta = css[0, rho - 1] / rho",
        "a type's value taken from type 0: the simplex projection of every row of a CDM uses row 0's cumulative "
        "sums (k >= 2: the free coordinates of the root finder complete to the wrong CDM)",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/marl.py",
        "    if eval_freq == 0:\n        return 0",
        "    if not eval_freq:\n        return 0",
        "a missing value taken as falsy: a BenchMARL trial without --eval-freq (None, the default: "
        "timesteps / 10) gets no learning curve, as if --eval-freq 0 had been given",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/sweep.py",
        "bar = _Progress(len(trials), skipped, progress and bool(todo), stream)",
        "bar = _Progress(len(trials), 0, progress and bool(todo), stream)",
        "a count restarted: a resumed sweep numbers its finished trials from 1 ([1/4] for the third of four), "
        "not after the skipped ones",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/sweep.py",
        "return [read_result(t.result_path(out)) for t in trials]",
        "return [read_result(t.result_path(out)) for t in todo]",
        "the wrong list: run_sweep returns only the results of the trials it ran, not every trial's in order "
        "(a resumed sweep's leaderboard loses the skipped ones)",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        'f"| {algo} | {len(played)} | {_ci_cell(expl, seed)} |',
        'f"| {algo} | {len(played)} | {_ci_cell([np.concatenate(expl)], seed)} |',
        "a wrong stratification: the leaderboard's all-games exploitability CI pools the runs of every game in "
        "one stratum instead of resampling seeds within each game",
    ),
    # ------------------------------------------------------------------ training/
    (
        "training/",
        "minlqg_env/training/defaults.py",
        "gain = min((g for g in gains if g > 0.0), default=1.0)",
        "gain = max((g for g in gains if g > 0.0), default=1.0)",
        "a max for a min: exploration_log_std uses the strongest type's gain ||B_s||, not the weakest's (k >= 2 "
        "unequal B: the exploration is smaller than documented)",
    ),
    (
        "training/",
        "minlqg_env/training/defaults.py",
        "hp = copy.deepcopy(DEFAULTS[algo])",
        "hp = dict(DEFAULTS[algo])",
        "an alias for a copy: hyperparameters() returns a shallow copy, so the caller's edit of its net_arch "
        "list changes DEFAULTS for every later run",
    ),
    (
        "training/",
        "minlqg_env/training/defaults.py",
        "return float(params.m * (log_std + 0.5 * np.log(2 * np.pi * np.e)))",
        "return float(log_std + 0.5 * np.log(2 * np.pi * np.e))",
        "a dropped factor: SAC's entropy target without the m of m action coordinates (m >= 2: the target of "
        "one coordinate)",
    ),
    (
        "training/",
        "minlqg_env/training/games.py",
        "params = params.replace(types=tuple(dataclasses.replace(t, **overrides) for t in params.types))",
        "params = params.replace(types=tuple(dataclasses.replace(params.types[0], **overrides) for t in params.types))",
        "a type's parameters taken from type 0: an override (--Q 10) on a game of k >= 2 types makes every type "
        "a copy of type 0 with the override",
    ),
    (
        "training/",
        "minlqg_env/training/models.py",
        "schedule.planned = min(self.requested, self._start_steps + int(done * seconds / elapsed))",
        "schedule.planned = min(self.requested, int(done * seconds / elapsed))",
        "an offset dropped: the time budget's projected plan leaves out the agent-steps done before this "
        "training started (a resumed run under --max-train-minutes plans, and stops, too early)",
    ),
    (
        "training/",
        "minlqg_env/training/models.py",
        "scaling = dataclasses.replace(scaling, mean_scale=config.mean_scale)",
        "scaling = dataclasses.replace(scaling, state_scale=config.mean_scale)",
        "a copy-paste: make_venv puts --mean-scale into the state scale (the mean is scaled by the default, "
        "the state by the mean's scale)",
    ),
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "seed = int(np.random.SeedSequence([self.seed, self.k, 1]).generate_state(1)[0])",
        "seed = int(np.random.SeedSequence([self.seed, self.k]).generate_state(1)[0])",
        "a seed reused: the oracle gap of iteration k is measured on the seed of the evaluation of iteration "
        "k's population (documented: the stream (seed, k, 1))",
    ),
    (
        "learning/",
        "minlqg_env/learning/rl.py",
        "                seed=self.seed + self.calls,\n",
        "                seed=self.seed,\n",
        "a seed reused: the RL oracle's BestResponseVecEnv is seeded with the same seed at every call "
        "(documented: call c uses seed + c), so every call trains on the same episodes",
    ),
    (
        "learning/distill.py",
        "minlqg_env/learning/distill.py",
        "steps_per_epoch = -(-n // batch)",
        "steps_per_epoch = n // batch",
        "truncation for a ceiling: the distillation's last partial minibatch of each epoch is never trained on "
        "(and the cosine schedule's length is shorter)",
    ),
    # ------------------------------------------------------------------ suite/
    (
        "suite/",
        "minlqg_env/suite/random_games.py",
        "certified=all(r.residual <= SOLVE_TOL for r in records),",
        "certified=records[ref].residual <= SOLVE_TOL,",
        "one for all: random_game_info certifies a game when its reference equilibrium's residual is below "
        "the tolerance, not every equilibrium's (documented: every residual)",
    ),
    (
        "suite/",
        "minlqg_env/suite/catalog.py",
        "eqs = mfg.find_equilibria(params, method=METHOD, tol=SOLVE_TOL, **find_kwargs)",
        "eqs = mfg.find_equilibria(params, method=METHOD, tol=SOLVE_TOL)",
        "an argument not passed on: solve_game drops its find_kwargs (n_starts, seed, n_random...)",
    ),
    # ------------------------------------------------------------------ torchrl
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/policy.py",
        "return actions.reshape(B * n, -1)[: obs.shape[0]], state",
        "return actions.reshape(B * n, -1)[-obs.shape[0] :], state",
        "the wrong end: an agent-independent TorchRLPolicy on a population that is not a multiple of its group "
        "keeps the last N actions (padding included, shifted by the padding), not the first N",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/train_options.py",
        '"--eval-freq",\n        type=nonnegative_int,',
        '"--eval-freq",\n        type=positive_int,',
        "an open bound: --eval-freq 0 (documented: no curve) is refused",
    ),
    (
        "commands/",
        "minlqg_env/commands/figures.py",
        "np.arange(0.0, args.q_max + 0.5 * args.q_step, args.q_step)",
        "np.arange(0.0, args.q_max, args.q_step)",
        "an off-by-one: the Fig. 4 sweep of minlqg-figures stops before --q-max (documented: 0 to --q-max by --q-step)",
    ),
    # ------------------------------------------------------------------ shaping.py
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "np.linalg.solve(eye + agent.M @ agent.BRinvBt * tau, agent.M)",
        "np.linalg.solve(eye + agent.BRinvBt @ agent.M * tau, agent.M)",
        "a transposed product: the potential's gains (I + B R^-1 B' M tau)^-1 M for (I + M B R^-1 B' tau)^-1 M "
        "(n >= 2 with M and B R^-1 B' not commuting)",
    ),
    # ------------------------------------------------------------------ policies/
    (
        "policies/",
        "minlqg_env/policies/base.py",
        "self._act_type(s, t if np.ndim(t) == 0 else t[rows], x[rows])",
        "self._act_type(s, t if np.ndim(t) == 0 else t[0], x[rows])",
        "agent 0's value for every agent: a batch of observations at different times gives every agent the "
        "first agent's time (the per-type policies: LQR, best responses, ...)",
    ),
    # ------------------------------------------------------------------ integrations/sb3
    (
        "integrations/sb3",
        "minlqg_env/integrations/sb3/callbacks.py",
        "            self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq\n"
        "            self.record()",
        "            self._next = self.num_timesteps + self.eval_freq\n            self.record()",
        "a drifting schedule: the curve's next point is eval_freq after the last one, not the next multiple of "
        "eval_freq (documented: the first update at or past each multiple), so points are skipped",
    ),
    # ------------------------------------------------------------------ best_response_env.py
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "        self._obs = obs\n        i = slice",
        "        i = slice",
        "a state not updated: a finite population of BestResponseEnv acts on its reset observations at every "
        "step (its policy never sees the states move)",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "cost_by_type=np.nanmean(pop_by_type, axis=0),",
        "cost_by_type=np.nanmean(pop_by_type, axis=1),",
        "a wrong axis: the report's cost_by_type averages over the types of each episode (E,), not over the "
        "episodes of each type (k,)",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "x0 = dyn.sample_initial(np.random.default_rng(seed), _ANALYTIC_SAMPLES)",
        "x0 = dyn.sample_initial(np.random.default_rng(0), _ANALYTIC_SAMPLES)",
        "an argument not passed on: expected_value's seed is ignored for n >= 2 (its Monte Carlo draws always "
        "from seed 0)",
    ),
    start=len(BUGS) + 1,
    round=6,
)
BUGS += ROUND_6


#: The seventh round: 30 fresh bugs written from the source alone, before reading any test, by a seventh helper
#: playing the next auditor after the round-6 class tests (``--round 7``), weighted towards what the earlier
#: rounds visited least (``commands/``, ``training/``, ``benchmark/``, ``integrations/``, ``progress.py``,
#: ``policies/``, ``suite/``, io, ``wrappers.py`` and ``validation.py``, ``core.py`` and ``env.py``).
ROUND_7: list[Bug] = _bugs(
    # ------------------------------------------------------------------ params.py and env.py (core.py)
    (
        "params.py and env.py",
        "minlqg_env/env.py",
        "        self._state_sum = np.zeros(self.n_agents)\n        self._control_sum = np.zeros(self.n_agents)\n",
        "        self._state_sum = np.zeros(self.n_agents)\n",
        "a running total not restarted: reset_arrays() zeroes the state-cost sums but not the control-cost sums, so "
        "the second episode's infos (control_cost, cost) carry the first episode's control cost",
    ),
    (
        "params.py and env.py",
        "minlqg_env/core.py",
        "    bound = DEFAULT_ACTION_BOUND if action_bound is None else action_bound\n",
        "    bound = action_bound or DEFAULT_ACTION_BOUND\n",
        "a falsy value taken as missing: MinLQGEnv(action_bound=0) silently gets the default bound 100 instead of "
        "the ValueError that any other non-positive bound gets",
    ),
    # ------------------------------------------------------------------ training/
    (
        "training/",
        "minlqg_env/training/run.py",
        "    seed = int(np.random.SeedSequence([config.seed, done]).generate_state(1)[0] >> 1)",
        "    seed = int(np.random.SeedSequence(config.seed).generate_state(1)[0] >> 1)",
        "a seed reused: a resumed run's environments and model are seeded from the run's seed alone, not from "
        "(seed, agent-steps done), so every resume of a run (whatever its checkpoint) replays the same stream",
    ),
    (
        "training/",
        "minlqg_env/training/run.py",
        '    left = int(hp["timesteps"]) - (model.num_timesteps if config.resume else 0)',
        '    left = int(hp["timesteps"])',
        "an offset dropped: --resume trains the whole budget again instead of what is left (a run interrupted at "
        "60% ends at 160% of its agent-steps)",
    ),
    (
        "training/",
        "minlqg_env/training/config.py",
        "        return max(freq, self.update_steps)",
        "        return min(freq, self.update_steps)",
        "a min for a max: the learning curve's period is at most one rollout (update_steps), not at least one "
        "(documented: never more often than the model updates), so the default curve evaluates every update",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/benchmark.py",
        "    if recorded != train_args:",
        "    if recorded and recorded != train_args:",
        "a falsy value taken as missing: a benchmark folder whose sweep was run without train.py options ([]) is "
        "resumed with other options (--timesteps 5000) without complaint, mixing trials of two budgets",
    ),
    (
        "commands/",
        "minlqg_env/commands/evaluate.py",
        "    return {k: v if v is not None else used.get(k, DEFAULTS[k]) for k, v in given.items()}",
        "    return {k: v or used.get(k, DEFAULTS[k]) for k, v in given.items()}",
        "a falsy value taken as missing: minlqg-evaluate --model RUN --seed 0 scores on the run's recorded "
        "eval seed, not on seed 0",
    ),
    (
        "commands/",
        "minlqg_env/commands/evaluate.py",
        "        out[label] = evaluate(pol, params, action_bound=bound, name=label, progress=progress, **settings)",
        "        out[label] = evaluate(pol, params, name=label, progress=progress, **settings)",
        "an argument not passed on: minlqg-evaluate --model scores the run (and the expert beside it) with the "
        "default action bound, not the run's own (documented: as train.py scores)",
    ),
    (
        "commands/",
        "minlqg_env/commands/train.py",
        "    return training.TrainConfig(**{**values, **fields})",
        "    return training.TrainConfig(**{**fields, **values})",
        "a precedence reversed: config_from_args lets the command-line values override the explicit fields "
        "(--eval-only's run settings, its --out folder and the run's algorithm are replaced by the options' "
        "defaults)",
    ),
    (
        "commands/",
        "minlqg_env/commands/learning.py",
        "    report = evaluate(net, result.params, seed=result.final_report.seed, equilibrium_cost=j_star, **settings)",
        "    report = evaluate(net, result.params, seed=args.seed, equilibrium_cost=j_star, **settings)",
        "a seed not paired: minlqg-learn --distill scores the distilled network on --seed, not on the seeds of "
        "the final report whose J* it is compared with",
    ),
    (
        "commands/",
        "minlqg_env/commands/game_options.py",
        "    params = game_from_args(args, base=trained)",
        "    params = game_from_args(args)",
        "an argument not passed on: scoring a model with a game override (--Q 10) applies it to the paper's game, "
        "not to the game the model was trained on",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/marl_eval.py",
        '    return {**steps, "absolute_metrics": _metrics(final)}',
        '    return {**steps, "absolute_metrics": _metrics(curve[-1])}',
        "the wrong record: marl_eval.json's absolute_metrics are the last learning-curve point's (curve agents and "
        "episodes), not the final evaluation's",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/trials.py",
        "        seed=trial.seed,\n        progress=False,",
        "        progress=False,",
        "a seed not passed: every fictitious-play trial of a sweep learns with fictitious_play's default seed, so "
        "its seeds are one run repeated",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/outputs.py",
        '    games = list(dict.fromkeys(r["row"]["game"] for r in results))',
        '    games = list(dict.fromkeys(r["row"]["game"] for r in ok))',
        "the wrong list: a game all of whose trials failed disappears from the leaderboard, instead of a table of "
        "'(no finished seed)' rows",
    ),
    # ------------------------------------------------------------------ progress.py
    (
        "progress.py",
        "minlqg_env/progress.py",
        "        done = self.total and self.n >= self.total",
        "        done = self.total and self.n > self.total",
        "a boundary: LineProgress treats exactly total items as not done, so the 100% line waits for min_seconds "
        "and is never printed by a fast loop",
    ),
    (
        "progress.py",
        "minlqg_env/progress.py",
        "        self._start, self._paused = self._now(), (0.0, 0.0)",
        "        self._start = self._now()",
        "a state not restarted: WorkClock.start() keeps the paused time of the previous start, so a restarted "
        "clock reads less than the time since the restart (even negative)",
    ),
    # ------------------------------------------------------------------ suite/
    (
        "suite/",
        "minlqg_env/suite/specs.py",
        "    if hi < lo:",
        "    if hi <= lo:",
        "a boundary: random:3-3 (a one-game range) is refused as a decreasing range",
    ),
    # ------------------------------------------------------------------ game files and io
    (
        "game files and io",
        "minlqg_env/io.py",
        '    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)',
        '    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp")',
        "a non-atomic write: atomic_write_text's temporary file is made in the system temp folder, not beside "
        "the target (os.replace across file systems fails, and within one it is no longer in the target's folder)",
    ),
    # ------------------------------------------------------------------ wrappers.py and validation.py
    (
        "wrappers.py and validation.py",
        "minlqg_env/validation.py",
        "        return int(operator.index(value))",
        "        return int(value)",
        "truncation for a check: positive_int / nonnegative_int / seed accept 2.5 (as 2), 0.9 (as 0) and the "
        "string '3', instead of refusing non-integers",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/wrappers.py",
        "        mult[layout.mean] = 1.0 / self.mean_scale if self.observe_mean else 0.0",
        "        mult[layout.mean] = 1.0 / self.state_scale if self.observe_mean else 0.0",
        "a copy-paste: ObservationScaling.multipliers divides the mean columns by the state scale, not the mean scale",
    ),
    # ------------------------------------------------------------------ policies/
    (
        "policies/",
        "minlqg_env/policies/best_response.py",
        "        return self._responses[s].controls_single(t, x)[:, self.destination, :]",
        "        return self._responses[0].controls_single(t, x)[:, self.destination, :]",
        "a type's response taken from type 0: DestinationPolicy steers every type with type 0's gains (k >= 2 "
        "types that differ)",
    ),
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/mean_path.py",
        "        if self._grid is not None and self._grid.shape[0] == n_steps + 1:",
        "        if self._grid is not None:",
        "a cache keyed too loosely: MeanPath.on_grid returns its stored grid whatever n_steps is asked (a path "
        "sampled on 100 steps gives 101 rows for on_grid(50))",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        "    top = z[..., 0].copy()\n",
        "    top = z[..., 0]\n",
        "an alias for a copy: _softmax's running max (l >= 3) is a view of the first logit column, so the max "
        "overwrites logit 0 and destination 0 gets the weight of the best one",
    ),
    # ------------------------------------------------------------------ integrations/sb3
    (
        "integrations/sb3",
        "minlqg_env/integrations/sb3/env.py",
        "                self._remember_potential(c, env)\n                self._returns[c] = 0.0",
        "                self._remember_potential(c, env)",
        "a running total not restarted: MinLQGVecEnv's episode returns (the Monitor-style 'episode' info) are "
        "not zeroed at an automatic reset, so the second episode's return includes the first's",
    ),
    (
        "integrations/sb3",
        "minlqg_env/integrations/sb3/env.py",
        "        self._next_seed = None\n        self.reset_infos",
        "        self.reset_infos",
        "a seed used more than once: SeedableVecEnv keeps the seed set by seed() for every later reset "
        "(documented: used once), so each explicit reset replays the same episodes",
    ),
    # ------------------------------------------------------------------ integrations/benchmarl
    (
        "integrations/benchmarl",
        "minlqg_env/integrations/benchmarl/task.py",
        "            seed=seed,\n            shaping=bool(cfg.shaping),",
        "            shaping=bool(cfg.shaping),",
        "an argument not passed on: the BenchMARL task's get_env_fun drops BenchMARL's seed, so the environments "
        "are seeded at random (experiments not reproducible)",
    ),
    # ------------------------------------------------------------------ torchrl
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "            terminal = torch.where(ended, terminal, 0.0)\n",
        "",
        "a mask dropped: when some populations end and others do not (after partial resets), the terminal cost "
        "is charged to every population's reward and cost, not only to those that ended",
    ),
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "        previous = self.components[-1]",
        "        previous = self.components[0]",
        "a wrong index: the oracle is handed the initial population as the previous best response, so the RL "
        "oracle never warm-starts from its last model",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "        eps = max(min_episodes, agents_per_size // N)",
        "        eps = min(min_episodes, agents_per_size // N)",
        "a min for a max: finite_n_study runs at most min_episodes episodes per size (documented: "
        "max(min_episodes, agents_per_size // N)), so small N average few agent-episodes",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        '        "mean_path_error": float(report.mean_path_error),\n        "seconds": float(seconds),',
        '        "mean_path_error": float(report.cdm_error),\n        "seconds": float(seconds),',
        "a copy-paste: curve_row's mean_path_error is the report's CDM error",
    ),
    start=len(BUGS) + 1,
    round=7,
)
BUGS += ROUND_7


#: The eighth round: 30 fresh bugs written from the source alone, before reading any test, by an eighth helper
#: playing the next auditor after round 7 (``--round 8``), spread over the library (``mfg/``, ``evaluation.py``,
#: ``learning/``, ``benchmark/``, ``commands/``, ``training/``, the environments, shaping, the integrations, game
#: files and the suite, ``wrappers.py`` and ``validation.py``, ``core.py`` and ``env.py``, ``policies/``).
ROUND_8: list[Bug] = _bugs(
    # ------------------------------------------------------------------ mfg/
    (
        "mfg/",
        "minlqg_env/mfg/equilibrium.py",
        "    for i in range(len(rs) - 1):\n        if f[i] * f[i + 1] < 0:",
        "    for i in range(len(rs) - 2):\n        if f[i] * f[i + 1] < 0:",
        "an off-by-one: the scan of find_equilibria (k = 1, l = 2) never brackets its last interval [0.9, 1], so an "
        "equilibrium there is not found (paper(Q=20, initial_mean=-0.3): its one equilibrium r = 0.98 is missed)",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/best_response.py",
        '            - 0.5 * np.einsum("ki,ki->k", xb, Qx)[:, None]\n',
        '            - np.einsum("ki,ki->k", xb, Qx)[:, None]\n',
        "a dropped factor: the tracking term of ddelta_j is xbar'Q xbar, not 1/2 xbar'Q xbar, so V(t, x) (and the "
        "analytic best-response cost, the stored equilibrium costs) shift by int_t^T 1/2 xbar'Q xbar; the controls "
        "do not change",
    ),
    (
        "mfg/",
        "minlqg_env/mfg/mean_path.py",
        "    times, values = times.copy(), values.copy()\n",
        "    times = times.copy()\n",
        "an alias for a copy: a sampled mean path interpolates the caller's values array itself, so writing into "
        "the array after as_mean_path(params, (times, values)) changes the path",
    ),
    # ------------------------------------------------------------------ evaluation.py
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "            applied = np.clip(u, -env.action_bound, env.action_bound)\n",
        "            applied = u\n",
        "a clip dropped: the noise increments are recovered from the policy's unclipped actions, so for a policy "
        "whose actions exceed the bound the ghosts get wrong noise and the exploitability is off",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "exploitability_analytic_ci95=_ci95(cv_policy.mean(axis=1), se_last(cv_policy)),",
        "exploitability_analytic_ci95=_ci95(cv_policy.mean(axis=0), se_last(cv_policy)),",
        "a wrong axis: the analytic exploitability's CI is over the N agents' means (correlated through the mean), "
        "not over the episodes, so it is far too narrow",
    ),
    (
        "evaluation.py",
        "minlqg_env/evaluation.py",
        "    if isinstance(own, Equilibrium) and own.params == params:\n",
        "    if isinstance(own, Equilibrium):\n",
        "a check dropped: evaluate scores a policy against its own equilibrium even when that is of another game "
        "than params (an expert of the paper's game scored on paper-q10 is compared with the wrong CDM and path)",
    ),
    # ------------------------------------------------------------------ learning/
    (
        "learning/",
        "minlqg_env/learning/oracles.py",
        "core = MeanFieldAgents(params, path, type_index, copies, n_steps, bound)",
        "core = MeanFieldAgents(params, path, 0, copies, n_steps, bound)",
        "a type's parameter taken from type 0: mean_field_costs plays every type's copies as type 0, so oracle_gap "
        "of a two-type game averages type 0's gap twice",
    ),
    (
        "learning/",
        "minlqg_env/learning/fictitious_play.py",
        "        j_star = expert_cost(self.params, equilibrium=self.equilibrium, **settings)",
        '        j_star = expert_cost(self.params, equilibrium=self.equilibrium, **{**settings, "seed": self.seed})',
        "a seed reused: J* of every history row is the expert's cost on the run's seed, not on the iteration's "
        "evaluation seeds, so exploitability_pct and cost_gap_pct are no longer paired with the policy's episodes",
    ),
    (
        "learning/distill.py",
        "minlqg_env/learning/distill.py",
        "    rmse = float(np.sqrt(np.mean((policy.predict(obs)[0] - u) ** 2)))",
        "    rmse = float(np.mean((policy.predict(obs)[0] - u) ** 2))",
        "a variance for a std: the distilled policy's config rmse is the mean squared control error, not its root "
        "(not in action units)",
    ),
    # ------------------------------------------------------------------ benchmark/
    (
        "benchmark/",
        "minlqg_env/benchmark/stats.py",
        "    low = min(max(float(positive.min()) if positive.size else floor, floor), 1.0) / 10**0.5",
        "    low = min(float(positive.min()) if positive.size else floor, 1.0) / 10**0.5",
        "a clip dropped: profile_thresholds starts half a decade below the smallest positive score even when that "
        "is below floor (documented: clipped to [floor, 1]), so a run at 1e-6% stretches the profile's axis",
    ),
    (
        "benchmark/",
        "minlqg_env/benchmark/trials.py",
        '            "timesteps": row["iteration"] * per_measure + row["agent_steps"],',
        '            "timesteps": (row["iteration"] + 1) * per_measure + row["agent_steps"],',
        "an off-by-one: a fictitious-play trial's curve counts one measurement too many at every point (row 0, the "
        "initial population, already at n_agents x n_steps x episodes), and so does its budget",
    ),
    (
        "benchmark/thresholds.py",
        "minlqg_env/benchmark/thresholds.py",
        '    seeds = f"({int(hit.sum())}/{len(runs)})"',
        '    seeds = f"({int(hit.sum())}/{len(group)})"',
        "a wrong denominator: the time-to-threshold cell's (k/m) counts every finished seed, not the m seeds with a "
        "curve (documented), so a group with curveless runs looks as if some seeds never got there",
    ),
    # ------------------------------------------------------------------ commands/
    (
        "commands/",
        "minlqg_env/commands/learning.py",
        '    j_star = result.history[-1]["equilibrium_cost"]',
        '    j_star = result.history[0]["equilibrium_cost"]',
        "a first for a last: minlqg-learn --distill scores the network on the last iteration's episodes but "
        "relative to J* of iteration 0's seeds, so its exploitability % is not paired with the mixture's last row",
    ),
    (
        "commands/",
        "minlqg_env/commands/game_options.py",
        "    return named or bool(game_overrides(args))",
        "    return named",
        "a condition dropped: game_given ignores the overrides, so minlqg-evaluate --model RUN --Q 10 (and train.py "
        "--eval-only) silently scores the model on the game it was trained on",
    ),
    (
        "commands/",
        "minlqg_env/commands/evaluate.py",
        "    out = relative_to(out, REFERENCE)  # J* = the expert's cost on the same seeds\n",
        "",
        "a step dropped: minlqg-evaluate's reports are never given J* (the expert's cost on the same seeds), so the "
        "printed reports and the --json have no cost gap % or exploitability % (NaN / null)",
    ),
    # ------------------------------------------------------------------ training/
    (
        "training/",
        "minlqg_env/training/scoring.py",
        '        "cost_ratio": r.cost_mean / ref.cost_mean,',
        '        "cost_ratio": ref.cost_mean / r.cost_mean,',
        "a transposed ratio: report.json's cost_ratio (and the headline's 'cost x the expert's') is the expert's "
        "cost over the policy's, below 1 for a policy worse than the expert",
    ),
    (
        "training/",
        "minlqg_env/training/scoring.py",
        "    used = {k: v for k, v in recorded.items() if given.get(k) is None}",
        "    used = {k: v for k, v in recorded.items() if not given.get(k)}",
        "a falsy value taken as missing: --seed 0 on the command line is overridden by the run's recorded "
        "evaluation seed (minlqg-evaluate --model RUN --seed 0 scores on the run's seed)",
    ),
    # ------------------------------------------------------------------ best_response_env.py
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        'who="population: predict returned actions").copy()',
        'who="population: predict returned actions")',
        "an alias for a copy: the learner's action is written into the array the population policy returned (a "
        "policy that returns a cached array then plays the learner's action for that row)",
    ),
    (
        "best_response_env.py",
        "minlqg_env/best_response_env.py",
        "        if rows.stop <= rows.start:\n",
        "        if rows.stop < rows.start:\n",
        "a boundary < for <=: a finite population with no agent of the learner's type is accepted, and the learner "
        "is silently the first agent of the next type (or an index past the population)",
    ),
    # ------------------------------------------------------------------ shaping.py
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "    agent = params.types[type_index]\n",
        "    agent = params.types[0]\n",
        "a type's parameter taken from type 0: terminal_potential uses type 0's M and B R^-1 B' for every type, so "
        "the potential of a type with another M is not -min 1/2 |x - p_j|^2_P(t) of its own game",
    ),
    (
        "shaping.py",
        "minlqg_env/shaping.py",
        "            gains = self.gains[int(self.type_index)][step]\n",
        "            gains = self.gains[int(self.type_index)][step + 1]\n",
        "an off-by-one: the potential of a single-type learner at step k uses the gain P(t_{k+1}), so Phi_k is "
        "not the documented one (and Phi_{n_steps - 1} = 0)",
    ),
    # ------------------------------------------------------------------ torchrl
    (
        "torchrl",
        "minlqg_env/integrations/torchrl/env.py",
        "            rewards += potential - state.potential\n",
        "            rewards += state.potential - potential\n",
        "a sign: the TorchRL environment's shaped rewards add Phi_k(x_k) - Phi_{k+1}(x_{k+1}), rewarding moves away "
        "from the destinations (the shaped return is no longer the return minus Phi_0)",
    ),
    # ------------------------------------------------------------------ integrations/sb3
    (
        "integrations/sb3",
        "minlqg_env/integrations/sb3/callbacks.py",
        "        if self.num_timesteps >= self._next and self._updates() != self._scored_updates:",
        "        if self.num_timesteps > self._next and self._updates() != self._scored_updates:",
        "a boundary > for >=: a learning-curve point due exactly at a multiple of eval_freq (the usual case, "
        "eval_freq a multiple of the rollout) waits for the next rollout, so the curve's points are shifted",
    ),
    # ------------------------------------------------------------------ game files and io, suite/
    (
        "game files and io",
        "minlqg_env/io.py",
        "    if isinstance(value, (float, np.floating)):\n",
        "    if isinstance(value, float):\n",
        "a type too narrow: to_jsonable leaves numpy float32 (and float16) scalars as they are, so a report holding "
        "one fails to write (json.dumps TypeError) and a NaN float32 is not turned into null",
    ),
    (
        "suite/",
        "minlqg_env/suite/catalog.py",
        "    ref = int(np.argmin([np.abs(e.cdm - one.cdm).max() for e in eqs]))",
        "    ref = int(np.argmax([np.abs(e.cdm - one.cdm).max() for e in eqs]))",
        "a max for a min: solve_game's reference equilibrium is the one farthest from solve_equilibrium's, so a "
        "random game with several equilibria stores the wrong J* (equilibrium_cost)",
    ),
    # ------------------------------------------------------------------ wrappers.py and validation.py
    (
        "wrappers.py and validation.py",
        "minlqg_env/wrappers.py",
        '        if values.dtype.kind not in "iuf":\n',
        '        if values.dtype.kind not in "f":\n',
        "a type too narrow: the normalised wrapper passes integer actions on unscaled, so {agent: 1} is the "
        "control 1, not action_bound",
    ),
    (
        "wrappers.py and validation.py",
        "minlqg_env/validation.py",
        '    return dtype.kind in "iuf"\n',
        '    return dtype.kind in "iufc"\n',
        "a type too wide: complex arrays pass as real numbers (real_array, action_array), cut to their real part "
        "instead of the documented ValueError (real_array('x', [1 + 2j]) is [1.0])",
    ),
    # ------------------------------------------------------------------ params.py and env.py (core.py)
    (
        "params.py and env.py",
        "minlqg_env/env.py",
        "        return np.concatenate([self._x.ravel(), [self.time]]).astype(np.float32)",
        "        return np.concatenate([self._x.T.ravel(), [self.time]]).astype(np.float32)",
        "a transposed flattening: state() lists the states coordinate by coordinate (column-major), not agent by "
        "agent (documented: [x_0, ..., x_{N-1}, t], row-major); identical for n = 1, wrong for n >= 2",
    ),
    (
        "params.py and env.py",
        "minlqg_env/core.py",
        "    obs = template.copy() if template is not None else np.empty(",
        "    obs = template if template is not None else np.empty(",
        "an alias for a copy: with k > 1 types every observation is written into the one-hot template itself, so "
        "each step's observations overwrite the ones returned before (documented: a new array every call)",
    ),
    # ------------------------------------------------------------------ policies/
    (
        "policies/",
        "minlqg_env/policies/best_response.py",
        'path = np.array(real_array("mean_path", mean_path))',
        'path = real_array("mean_path", mean_path)',
        "an alias for a copy: BestResponsePolicy keeps (and freezes, write=False) the caller's float64 mean-path "
        "array, so the caller can no longer write into it",
    ),
    start=len(BUGS) + 1,
    round=8,
)
BUGS += ROUND_8


def groups_of(bug: Bug, tree: Path, slow: bool, tests: list[str] | None = None) -> list[list[str]]:
    """The pytest groups of ``bug`` in ``tree``: ``tests/test_audit.py``, the class tests of rounds 3 to 6
    (``tests/test_oracles_round{3,4,5,6}.py``) and the systematic tests (:data:`SYSTEMATIC_TESTS`), each when it
    exists, then its area's tests
    (``tests``, when given, replaces them all: to see which test catches a bug)."""
    if tests:
        return [[*tests, *([] if slow else ["-m", "not slow"])]]
    groups = [list(g) for g in (bug.tests or AREA_TESTS[bug.area])]
    # the audit's own, then the class tests of rounds 3-6, then the systematic tests
    for extra in (*reversed(SYSTEMATIC_TESTS), *reversed(ORACLE_TESTS), AUDIT_TESTS):
        if (tree / extra).exists():
            groups.insert(0, [extra])
    if not slow:
        groups = [[*g, "-m", "not slow"] for g in groups]
    return groups


def check(bugs: list[Bug]) -> list[str]:
    """The problems of the bug list: an old text that is not exactly once in its file, a no-op, a bad area."""
    problems = []
    for bug in bugs:
        text = (ROOT / bug.file).read_text()
        if text.count(bug.old) != 1:
            problems.append(f"bug {bug.id}: its old text occurs {text.count(bug.old)} times in {bug.file}")
        if bug.old == bug.new:
            problems.append(f"bug {bug.id}: old and new are the same")
        if bug.area not in AREA_TESTS:
            problems.append(f"bug {bug.id}: unknown area {bug.area!r}")
    return problems


def run_groups(tree: Path, groups: list[list[str]], timeout: float | None) -> tuple[str, str, float]:
    """Run the groups one after the other until one fails: ``(outcome, output, seconds)``.

    ``"passed"`` when every group passes or selects no test (pytest's exit code 5: a ``-k`` that matches
    nothing in a file); ``"failed"`` on a failing test or a collection error (codes 1, 2); ``"timeout"``
    past ``timeout`` seconds for a group; ``"error"`` for pytest's internal or usage errors (3, 4: e.g. a
    test file that does not exist), which say nothing about the bug.
    """
    total, out = 0.0, ""
    for group in groups:
        code, out, seconds = mutation._pytest(tree, group, timeout)
        total += seconds
        if code is None:
            return "timeout", out, total
        if code in (1, 2):
            return "failed", out, total
        if code not in (0, 5):
            return "error", out, total
    return "passed", out, total


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--bug", type=int, nargs="+", help="run only these bug ids")
    p.add_argument("--area", nargs="+", help="run only the bugs of these areas")
    p.add_argument("--round", type=int, nargs="+", help="run only the bugs of these rounds (1 to 8)")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per test group (default 900)")
    p.add_argument("--baseline", action="store_true", help="first run every group on the unplanted tree")
    p.add_argument("--slow", action="store_true", help="also run the tests marked slow")
    p.add_argument("--tests", help="run only these pytest arguments, one quoted string ('tests/test_x.py -k name')")
    p.add_argument("--list", action="store_true", help="list the bugs and exit")
    return p.parse_args(argv)


def report(results: list[tuple[Bug, str]]) -> str:
    """The Markdown table of caught bugs per area (in :data:`AREA_TESTS` order) and the total."""
    counts: dict[str, Counter] = {}
    for bug, outcome in results:
        counts.setdefault(bug.area, Counter())[outcome] += 1
    lines = ["| area | caught |", "|---|---:|"]
    for area in [a for a in AREA_TESTS if a in counts]:
        c = counts[area]
        lines.append(f"| `{area}` | {c['caught']} of {c['caught'] + c['missed']} |")
    total = Counter(outcome for _, outcome in results)
    n = total["caught"] + total["missed"]
    rate = f" ({100 * total['caught'] / n:.0f}%)" if n else ""
    lines.append(f"| **total** | **{total['caught']} of {n}**{rate} |")
    if total["error"]:
        lines.append(f"({total['error']} bug(s) not counted: pytest usage errors, see above)")
    missed = [f"MISSED #{b.id} [{b.area}] {b.file}: {b.description}" for b, o in results if o == "missed"]
    return "\n".join([*lines, "", *missed])


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    problems = check(BUGS)
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 2
    bugs = [
        b
        for b in BUGS
        if (args.bug is None or b.id in args.bug)
        and (args.area is None or b.area in args.area)
        and (args.round is None or b.round in args.round)
    ]
    if args.list:
        for b in bugs:
            print(f"#{b.id} [{b.area}] {b.file}: {b.description}")
        return 0
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a kill still removes the scratch tree
    tree = mutation._scratch()
    try:
        if args.baseline:
            seen: set[tuple[str, ...]] = set()
            for bug in bugs:
                for group in groups_of(bug, tree, args.slow, shlex.split(args.tests or "")):
                    if tuple(group) not in seen:
                        seen.add(tuple(group))
                        outcome, out, seconds = run_groups(tree, [group], None)
                        print(f"baseline {' '.join(group)}: {outcome} ({seconds:.0f} s)", flush=True)
                        if outcome != "passed":
                            print(out[-3000:])
                            raise SystemExit("a test group fails on the unplanted tree")
        results = []
        for bug in bugs:
            target = tree / bug.file
            original = target.read_text()
            target.write_text(original.replace(bug.old, bug.new, 1))
            try:
                outcome, out, seconds = run_groups(
                    tree, groups_of(bug, tree, args.slow, shlex.split(args.tests or "")), args.timeout
                )
            finally:
                target.write_text(original)
            verdict = {"passed": "missed", "error": "error"}.get(outcome, "caught")
            failed = next((line for line in out.splitlines() if line.startswith(("FAILED", "ERROR"))), "")
            how = "timeout" if outcome == "timeout" else failed[:150]
            print(f"#{bug.id} [{bug.area}] {verdict} ({seconds:.0f} s) {how}", flush=True)
            results.append((bug, verdict))
    finally:
        mutation.shutil.rmtree(tree, ignore_errors=True)
    print()
    print(report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
