"""The analytic solver of the Min-LQG game: exact best responses and mean-field equilibria.

It depends on :mod:`minlqg_env.params` (and the pure :mod:`minlqg_env.dynamics` for the particle
method), never on the environment. The mathematics it implements, with the paper's equation
labels and the project's conventions, is written out in ``docs/model.md``.

>>> from minlqg_env import MinLQGParams, mfg
>>> params = MinLQGParams.paper()
>>> eq = mfg.solve_equilibrium(params)            # Lambda = F(Lambda); eq.cdm ~ [[0.39, 0.61]]
>>> br = mfg.best_response(params, eq.mean_path)  # the best response to any posited path
>>> br.control(0.0, [[0.3]]), br.value(0.0, [[0.3]])

Modules, one per mathematical object: :mod:`.riccati` (``Pi``, ``pi``), :mod:`.voronoi` (cell
probabilities), :mod:`.best_response` (``V``, ``u*``, ``g_j``), :mod:`.mean_path`
(``xbar^Lambda``), :mod:`.fokker_planck`, :mod:`.particles`, :mod:`.gibbs` (``F = E[w_j(0, x0)]``, no
simulation), :mod:`.equilibrium` (``F`` and its fixed points). The paper's figures are drawn by
:mod:`minlqg_env.plots.paper`.
"""

from minlqg_env.mfg.best_response import BestResponse, best_response
from minlqg_env.mfg.equilibrium import Equilibrium, choice_map, find_equilibria, solve_equilibrium
from minlqg_env.mfg.errors import AssumptionError, BudgetError, BudgetWarning, ConvergenceError, RiccatiBlowUpError
from minlqg_env.mfg.mean_path import MeanPath, as_mean_path, mean_path

__all__ = [
    "AssumptionError",
    "BestResponse",
    "BudgetError",
    "BudgetWarning",
    "ConvergenceError",
    "Equilibrium",
    "MeanPath",
    "RiccatiBlowUpError",
    "as_mean_path",
    "best_response",
    "choice_map",
    "find_equilibria",
    "mean_path",
    "solve_equilibrium",
]
