"""Drawing (needs matplotlib, the ``plot`` extra: ``pip install "minlqg_env[plot]"``).

* :mod:`minlqg_env.plots.paper` -- the figures of the paper's Section V from the exact
  equilibrium (the density of the agents `(FP-eq)`, the fixed points against Q);
* :mod:`minlqg_env.plots.training` -- a trained policy against the expert (mean paths, final
  distributions, cost by part), the ``comparison.png`` of a training run;
* :mod:`minlqg_env.plots.environment` -- the environment's drawing.

Importing this package imports nothing heavy: matplotlib is imported by the submodules' functions
when they draw. New figures are :class:`matplotlib.figure.Figure` objects built without pyplot.
"""
