"""Exceptions of the analytic solver: each says what failed and what would be allowed."""

from __future__ import annotations

__all__ = ["AssumptionError", "RiccatiBlowUpError", "ConvergenceError"]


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
