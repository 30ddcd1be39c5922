"""Multi-seed sweeps of algorithms x games x seeds, scored against the exact equilibrium.

``python -m minlqg_env.benchmark`` (or ``minlqg-benchmark``; the command line is
:mod:`minlqg_env.commands.benchmark`) runs one :func:`minlqg_env.training.train` per trial (each
:class:`Trial` holds a :class:`~minlqg_env.training.TrainConfig`) -- the code path of ``train.py``,
the same outputs in ``OUT/<trial>/`` with a learning curve -- on a process pool or on Ray, and
writes ``results.csv``, ``leaderboard.md`` (IQM and bootstrap CIs over seeds, probability of
improvement) and ``curves.png``. A rerun skips the trials that are complete.

* :mod:`~minlqg_env.benchmark.trials` -- :class:`Trial`, :func:`run_trial` (the unit of work);
* :mod:`~minlqg_env.benchmark.sweep` -- :func:`run_sweep` (backends, progress, resuming);
* :mod:`~minlqg_env.benchmark.stats` -- :func:`iqm`, :func:`stratified_bootstrap_ci`,
  :func:`probability_of_improvement`;
* :mod:`~minlqg_env.benchmark.outputs` -- :func:`write_outputs`.
"""

from minlqg_env.benchmark.outputs import leaderboard, write_outputs
from minlqg_env.benchmark.stats import iqm, probability_of_improvement, stratified_bootstrap_ci
from minlqg_env.benchmark.sweep import BACKENDS, run_sweep
from minlqg_env.benchmark.trials import RESULT_COLUMNS, Trial, is_complete, run_trial

__all__ = [
    "BACKENDS",
    "RESULT_COLUMNS",
    "Trial",
    "iqm",
    "is_complete",
    "leaderboard",
    "probability_of_improvement",
    "run_sweep",
    "run_trial",
    "stratified_bootstrap_ci",
    "write_outputs",
]
