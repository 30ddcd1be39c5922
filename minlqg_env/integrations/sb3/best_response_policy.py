"""Fictitious play's RL best responses as a population policy: one SB3 model per type.

:class:`SB3BestResponse` is what the RL oracle of :mod:`minlqg_env.learning.rl` returns: one
model per type, raw observations in, controls out (``u = action_bound * model(scaled observation)``,
the fixed observation scaling of :class:`~minlqg_env.wrappers.ObservationScaling`). It saves to a
folder (``policy.json`` of kind ``"sb3"`` and one ``model_type<s>.zip`` per type) that
:func:`minlqg_env.policies.load_policy` reads back.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.core import ObservationLayout
from minlqg_env.integrations.sb3.framework import ALGORITHM_CLASSES
from minlqg_env.io import atomic_write_json
from minlqg_env.params import MinLQGParams
from minlqg_env.policies.files import POLICY_FILE, POLICY_FORMAT
from minlqg_env.wrappers import ObservationScaling, controls

__all__ = ["SB3BestResponse"]


class SB3BestResponse:
    """One SB3 model per type as a population policy: ``u = action_bound * model(scaled observation)``."""

    writes_policy_json = True

    def __init__(
        self, params: MinLQGParams, algo: str, models: list[Any], obs_scaling: ObservationScaling, action_bound: float
    ) -> None:
        self.params, self.algo, self.models = params, algo, list(models)
        self.obs_scaling, self.action_bound = obs_scaling, float(action_bound)
        self.layout = ObservationLayout.from_params(params)
        self.name = f"{algo}-best-response"

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        _, _, _, type_index = self.layout.split(obs)
        scaled = self.obs_scaling.apply(obs)
        u = np.zeros((obs.shape[0], self.params.m))
        for s, model in enumerate(self.models):
            rows = type_index == s
            if np.any(rows):
                a, _ = model.predict(scaled[rows], deterministic=True)
                u[rows] = controls(np.clip(a, -1.0, 1.0), self.action_bound).reshape(-1, self.params.m)
        return (u[0] if np.ndim(observation) == 1 else u), state

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names = [f"model_type{s}.zip" for s in range(len(self.models))]
        for model, name in zip(self.models, names, strict=True):
            model.save(folder / name)
        manifest = {
            "format": POLICY_FORMAT,
            "kind": "sb3",
            "algo": self.algo,
            "params": self.params.to_dict(),
            "obs_scaling": self.obs_scaling.to_dict(),
            "action_bound": self.action_bound,
            "models": names,
        }
        atomic_write_json(folder / POLICY_FILE, manifest)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> SB3BestResponse:
        folder = Path(folder)
        manifest = json.loads((folder / POLICY_FILE).read_text(encoding="utf-8"))
        algo = manifest["algo"]
        models = [ALGORITHM_CLASSES[algo].load(folder / name, device="cpu") for name in manifest["models"]]
        params = MinLQGParams.from_dict(manifest["params"])
        scaling = ObservationScaling.from_dict(manifest["obs_scaling"])
        return cls(params, algo, models, scaling, manifest["action_bound"])
