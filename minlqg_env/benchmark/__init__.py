"""Multi-seed sweeps of algorithms x games x seeds, scored against the exact equilibrium.

``python -m minlqg_env.benchmark`` (or ``minlqg-benchmark``; the command line is
:mod:`minlqg_env.commands.benchmark`) runs one :func:`minlqg_env.training.train` per trial (each
:class:`Trial` holds a :class:`~minlqg_env.training.TrainConfig`) -- the code path of ``train.py``,
the same outputs in ``OUT/<trial>/`` with a learning curve; or one fictitious-play run for ``fp-exact``
and ``fp-ppo``, :data:`FP_ALGOS`; or one BenchMARL experiment for ``mappo``, ``ippo``, ``masac`` and ``iddpg``,
:data:`MARL_ALGOS` -- on a process pool or on Ray, and writes ``results.csv``,
``marl_eval.json`` (BenchMARL's JSON for marl-eval), ``leaderboard.md`` (IQM and bootstrap CIs over
seeds, probability of improvement, seeds and agent-steps), ``curves.png`` and
``performance_profile.png``. A rerun skips the trials that are complete.

* :mod:`~minlqg_env.benchmark.trials` -- :class:`Trial`, :func:`run_trial` (the unit of work);
* :mod:`~minlqg_env.benchmark.marl` -- :func:`~minlqg_env.benchmark.marl.run_benchmarl` (BenchMARL trials);
* :mod:`~minlqg_env.benchmark.sweep` -- :func:`run_sweep` (backends, progress, resuming);
* :mod:`~minlqg_env.benchmark.stats` -- :func:`iqm`, :func:`stratified_bootstrap_ci`,
  :func:`probability_of_improvement`, :func:`performance_profile`;
* :mod:`~minlqg_env.benchmark.marl_eval` -- :func:`marl_eval_data` (``marl_eval.json``);
* :mod:`~minlqg_env.benchmark.outputs` -- :func:`write_outputs`.
"""

from minlqg_env.benchmark.marl import MARL_ALGOS
from minlqg_env.benchmark.marl_eval import marl_eval_data
from minlqg_env.benchmark.outputs import leaderboard, write_outputs
from minlqg_env.benchmark.stats import iqm, performance_profile, probability_of_improvement, stratified_bootstrap_ci
from minlqg_env.benchmark.sweep import BACKENDS, run_sweep
from minlqg_env.benchmark.trials import FP_ALGOS, RESULT_COLUMNS, Trial, is_complete, run_trial

__all__ = [
    "BACKENDS",
    "FP_ALGOS",
    "MARL_ALGOS",
    "RESULT_COLUMNS",
    "Trial",
    "iqm",
    "is_complete",
    "leaderboard",
    "marl_eval_data",
    "performance_profile",
    "probability_of_improvement",
    "run_sweep",
    "run_trial",
    "stratified_bootstrap_ci",
    "write_outputs",
]
