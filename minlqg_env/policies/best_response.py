"""Best responses as population policies: to the consensus path on one destination, or to any mean path."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.params import MinLQGParams
from minlqg_env.policies.files import SavablePolicy
from minlqg_env.validation import nonnegative_int, real_array

__all__ = ["BestResponsePolicy", "DestinationPolicy"]


class DestinationPolicy(SavablePolicy):
    """Everyone steers to ``p_j``: ``u^(j)(t, x) = -R^{-1}B'(Pi x + beta_j)`` `(aux_ctr)` against ``xbar^{e_j}``.

    ``xbar^{e_j}`` `(eq: x-lambda def)` is the mean path when every agent goes to ``p_j``, so this is
    the population that has agreed on destination ``j`` (a natural first population for the
    games with several equilibria).
    """

    def __init__(self, params: MinLQGParams, destination: int) -> None:
        super().__init__(params)
        j = nonnegative_int("destination", destination)
        if j >= params.l:
            raise ValueError(f"destination must be an index in [0, l) = [0, {params.l}), got {destination!r}")
        from minlqg_env import mfg

        self.destination = j
        self.name = f"destination-{j}"
        cdm = np.zeros((params.k, params.l))
        cdm[:, j] = 1.0
        path = mfg.mean_path(params, cdm)
        self._responses = [mfg.best_response(params, path, s) for s in range(params.k)]

    def _act_type(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:
        return self._responses[s].controls_single(t, x)[:, self.destination, :]

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {"kind": "destination", "destination": self.destination}


class BestResponsePolicy(SavablePolicy):
    """Every type's exact best response `(optimal-crt-exp)` to one mean path ``xbar``.

    Parameters
    ----------
    params : MinLQGParams
    mean_path : (K + 1, n) array
        ``xbar`` on ``linspace(0, T, K + 1)`` (linearly interpolated), e.g. the measured mean path
        of a population (:attr:`minlqg_env.evaluation.EvaluationReport.mean_path`).
    """

    name = "best-response"

    def __init__(self, params: MinLQGParams, mean_path: Any) -> None:
        super().__init__(params)
        from minlqg_env import mfg

        path = np.array(real_array("mean_path", mean_path))  # its own copy: the caller's array is not frozen
        self.mean_path = path.reshape(-1, params.n) if path.ndim == 1 and params.n == 1 else path
        self.mean_path.setflags(write=False)
        self.responses = [mfg.best_response(params, self.mean_path, s) for s in range(params.k)]

    def _act_type(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:
        return self.responses[s].control(t, x)

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {"kind": "best-response", "mean_path": self.mean_path.tolist()}
