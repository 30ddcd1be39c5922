"""The analytic equilibrium policy: every agent plays u*(t, x) against xbar^Lambda."""

from __future__ import annotations

import numpy as np

from minlqg_env.mfg import Equilibrium, find_equilibria, solve_equilibrium
from minlqg_env.params import MinLQGParams
from minlqg_env.policies.base import ObservationPolicy

__all__ = ["MFGExpert"]


class MFGExpert(ObservationPolicy):
    """The mean-field equilibrium strategy `(optimal-crt-exp)` against ``xbar^Lambda``.

    Parameters
    ----------
    params : MinLQGParams
    equilibrium : Equilibrium, int or None
        The equilibrium to play. None: :func:`minlqg_env.mfg.solve_equilibrium`; an int ``i``: the
        i-th of :func:`minlqg_env.mfg.find_equilibria` (sorted by ``Lambda``), to pick one of
        several equilibria.

    The policy is decentralised: it reads its own state and the time, and ignores the observed
    empirical mean (the mean-field path replaces it).
    """

    name = "mfg-expert"

    def __init__(self, params: MinLQGParams, equilibrium: Equilibrium | int | None = None) -> None:
        super().__init__(params)
        if equilibrium is None:
            equilibrium = solve_equilibrium(params)
        elif isinstance(equilibrium, (int, np.integer)) and not isinstance(equilibrium, bool):
            eqs = find_equilibria(params)
            if not -len(eqs) <= equilibrium < len(eqs):
                raise ValueError(f"equilibrium index {equilibrium} out of range: this game has {len(eqs)} equilibria")
            equilibrium = eqs[int(equilibrium)]
        if not isinstance(equilibrium, Equilibrium) or equilibrium.params != params:
            raise ValueError("equilibrium must be an Equilibrium of the same game, an index, or None")
        self.equilibrium = equilibrium

    def _act_type(self, s: int, t, x: np.ndarray) -> np.ndarray:
        return self.equilibrium.control(t, x, type_index=s)

    def __repr__(self) -> str:
        return f"MFGExpert(cdm={np.array2string(self.equilibrium.cdm, precision=4)})"
