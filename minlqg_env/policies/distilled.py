"""One network as a population policy: the distilled average of a learned mixture (numpy inference).

:func:`minlqg_env.learning.distill.distill` fits the network (with torch); this module only evaluates
it, so scoring, saving and loading a distilled policy need neither torch nor stable-baselines3.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.params import MinLQGParams
from minlqg_env.policies.files import SavablePolicy
from minlqg_env.validation import real_array

__all__ = ["DistilledPolicy", "feature_columns"]


def feature_columns(params: MinLQGParams, observe_mean: bool) -> np.ndarray:
    """The observation entries the network reads: ``x``, ``t/T``, ``xbar`` if ``observe_mean``, the one-hot type.

    The type block is there whenever the game has ``k >= 2`` types (:class:`~minlqg_env.core.ObservationLayout`).
    """
    from minlqg_env.core import ObservationLayout

    layout = ObservationLayout.from_params(params)
    blocks = [layout.state, layout.time, *([layout.mean] if observe_mean else []), layout.type]
    return np.concatenate([np.arange(layout.dim)[b] for b in blocks])


class DistilledPolicy(SavablePolicy):
    """``u(o) = mu_u + s_u * f((phi(o) - mu_o) / s_o)``: one MLP for every agent and type.

    ``phi(o)`` are the observation entries of :func:`feature_columns`; ``mu_o, s_o`` and
    ``mu_u, s_u`` the per-entry mean and scale of the training inputs and targets;
    ``f(z) = W_L h_{L-1} + b_L`` with ``h_i = tanh(W_i h_{i-1} + b_i)``, ``h_0 = z``. The output is
    deterministic (``deterministic`` is ignored): the mean action of the distilled policy. Computed in
    float64 from the stored weights, so it is the same on every machine.

    Parameters
    ----------
    params : the game
    layers : ``[(W_1, b_1), ..., (W_L, b_L)]``, ``W_i`` of shape (out, in) as in ``torch.nn.Linear``
    input_mean, input_scale, output_mean, output_scale : the standardisation (per feature / action entry)
    observe_mean : whether the network reads ``xbar``
    config : how it was made (the distillation's settings and training record), saved with it
    """

    name = "distilled"

    def __init__(
        self,
        params: MinLQGParams,
        layers: list[tuple[Any, Any]],
        *,
        input_mean: Any,
        input_scale: Any,
        output_mean: Any,
        output_scale: Any,
        observe_mean: bool = False,
        config: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(params)
        self.observe_mean = bool(observe_mean)
        self.columns = feature_columns(params, self.observe_mean)
        self.layers = [(real_array("weight", w), real_array("bias", b)) for w, b in layers]
        self.input_mean, self.input_scale = real_array("input_mean", input_mean), real_array("input_scale", input_scale)
        self.output_mean = real_array("output_mean", output_mean)
        self.output_scale = real_array("output_scale", output_scale)
        self.config = dict(config or {})
        width = self.columns.size
        for i, (w, b) in enumerate(self.layers):
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(f"layer {i}: weight {w.shape} and bias {b.shape} do not take {width} inputs")
            width = w.shape[0]
        if not self.layers or width != params.m:
            raise ValueError(f"the network must end in {params.m} outputs (the control dimension), got {width}")
        if self.input_mean.shape != (self.columns.size,) or self.input_scale.shape != (self.columns.size,):
            raise ValueError(f"input_mean and input_scale must have {self.columns.size} entries")
        if self.output_mean.shape != (params.m,) or self.output_scale.shape != (params.m,):
            raise ValueError(f"output_mean and output_scale must have {params.m} entries")

    def batch_predict(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """Controls (N, m) for a checked batch ``obs`` (N, obs_dim); ``state`` is passed through."""
        h = (np.asarray(obs, dtype=np.float64)[:, self.columns] - self.input_mean) / self.input_scale
        for w, b in self.layers[:-1]:
            h = np.tanh(h @ w.T + b)
        w, b = self.layers[-1]
        return self.output_mean + self.output_scale * (h @ w.T + b), state

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {
            "kind": "distilled",
            "observe_mean": self.observe_mean,
            "layers": [{"weight": w.tolist(), "bias": b.tolist()} for w, b in self.layers],
            "input_mean": self.input_mean.tolist(),
            "input_scale": self.input_scale.tolist(),
            "output_mean": self.output_mean.tolist(),
            "output_scale": self.output_scale.tolist(),
            "config": self.config,
        }

    @classmethod
    def from_manifest(cls, params: MinLQGParams, manifest: dict[str, Any]) -> DistilledPolicy:
        """The policy of a ``policy.json`` written by :meth:`save` (the weights are stored exactly)."""
        return cls(
            params,
            [(layer["weight"], layer["bias"]) for layer in manifest["layers"]],
            input_mean=manifest["input_mean"],
            input_scale=manifest["input_scale"],
            output_mean=manifest["output_mean"],
            output_scale=manifest["output_scale"],
            observe_mean=manifest["observe_mean"],
            config=manifest.get("config"),
        )

    def __repr__(self) -> str:
        arch = ",".join(str(w.shape[0]) for w, _ in self.layers[:-1])
        return f"DistilledPolicy(net_arch=[{arch}], observe_mean={self.observe_mean})"
