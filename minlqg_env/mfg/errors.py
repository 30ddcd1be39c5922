"""Exceptions of the analytic solver: each says what failed and what would be allowed."""

from __future__ import annotations

__all__ = ["AssumptionError", "RiccatiBlowUpError", "ConvergenceError", "BudgetError", "BudgetWarning"]


class AssumptionError(ValueError):
    """The parameters break an assumption that the closed forms need (Assumption 1)."""


class RiccatiBlowUpError(RuntimeError):
    """The nonsymmetric Riccati equation `(aux_riccati)` has no solution on [0, T] (Assumption 2)."""

    def __init__(self, message: str, blow_up_time: float) -> None:
        super().__init__(message)
        self.blow_up_time = blow_up_time


class ConvergenceError(RuntimeError):
    """A fixed-point search did not reach its tolerance."""

    def __init__(self, message: str, residual: float) -> None:
        super().__init__(message)
        self.residual = residual


class BudgetError(ValueError):
    """A solve would exceed its memory or time budget, or its knobs cannot give a sound answer.

    Raised before any large allocation; the message gives the estimated size, the budget and the
    knob to change (``max_memory=``, ``max_time=``, ``cells_per_width=``, ``n_steps=``,
    ``n_particles=`` or ``method="particles"``).
    """


class BudgetWarning(UserWarning):
    """The Fokker-Planck method was over its budget, so the particle method was used instead."""
