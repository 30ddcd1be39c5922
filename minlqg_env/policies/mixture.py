"""Mixtures of population policies: each agent plays one component, assigned stratified over its type.

So the population's law is the mixture's: every component gets its weight's share of the agents
of every type, up to one agent (:func:`stratified_assignment`), deterministically.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.core import ObservationLayout
from minlqg_env.params import MinLQGParams
from minlqg_env.policies.base import observation_batch
from minlqg_env.policies.files import write_policy_file
from minlqg_env.validation import real_array

__all__ = ["MixturePolicy", "stratified_assignment"]


def stratified_assignment(type_index: np.ndarray, weights: np.ndarray, k: int) -> np.ndarray:
    """Which component each agent plays: stratified over the agents of each type, reproducibly.

    The ``c`` agents of a type (in row order) sit at the quantiles ``(i + 1/2) / c`` and agent ``i``
    plays the component whose cumulative-weight interval holds its quantile, so every component
    gets ``c w_j`` agents of every type up to one agent (deterministic: no random numbers).

    Returns
    -------
    (N,) int array of component indices.
    """
    edges = np.cumsum(weights) / np.sum(weights)
    out = np.empty(type_index.shape[0], dtype=np.int64)
    for s in range(k):
        rows = np.flatnonzero(type_index == s)
        quantiles = (np.arange(rows.size) + 0.5) / max(rows.size, 1)
        out[rows] = np.minimum(np.searchsorted(edges, quantiles, side="right"), len(weights) - 1)
    return out


class MixturePolicy:
    """A mixture of population policies: agent i plays component ``assignment[i]`` (see :func:`stratified_assignment`).

    Parameters
    ----------
    params : MinLQGParams
    components : sequence of policies with ``predict``
    weights : sequence of non-negative numbers (normalised; components of weight 0 are dropped)
    """

    name = "mixture"
    writes_policy_json = True

    def __init__(self, params: MinLQGParams, components: list[Any], weights: Any) -> None:
        w = real_array("weights", weights).reshape(-1)
        if len(components) != w.size or np.any(w < 0) or not w.sum() > 0:
            raise ValueError(
                f"weights must be {len(components)} non-negative numbers, one per component, not all 0; got {w}"
            )
        keep = np.flatnonzero(w > 0)
        self.params = params
        self.layout = ObservationLayout.from_params(params)
        self.components = [components[i] for i in keep]
        self.weights = w[keep] / w[keep].sum()
        self._cache: dict[tuple, np.ndarray] = {}

    def assignment(self, type_index: np.ndarray) -> np.ndarray:
        """The component of each row, for rows of types ``type_index`` (cached)."""
        key = (type_index.shape[0], type_index.tobytes())
        if key not in self._cache:
            self._cache = {key: stratified_assignment(type_index, self.weights, self.params.k)}
        return self._cache[key]

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Actions (N, m): each row from its component's ``predict``."""
        obs, single = observation_batch(observation, self.layout.dim, self.name)
        obs = np.asarray(obs, dtype=np.float64)
        _, _, _, type_index = self.layout.split(obs)
        which = self.assignment(type_index)
        u = np.zeros((obs.shape[0], self.params.m))
        for c, component in enumerate(self.components):
            rows = np.flatnonzero(which == c)
            if rows.size:
                actions, _ = component.predict(obs[rows], deterministic=deterministic)
                u[rows] = np.asarray(actions, dtype=np.float64).reshape(rows.size, self.params.m)
        return (u[0] if single else u), None

    def reset_seed(self) -> None:
        """Replay the components' random numbers, if they have any (as evaluate does per episode)."""
        for component in self.components:
            if hasattr(component, "reset_seed"):
                component.reset_seed()

    def save(self, folder: str | Path) -> Path:
        """Write ``policy.json`` with the weights and one sub-folder ``component_<i>`` per component."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names = []
        for i, component in enumerate(self.components):
            names.append(f"component_{i}")
            _save_component(component, folder / names[-1])
        manifest = {
            "kind": "mixture",
            "params": self.params.to_dict(),
            "weights": self.weights.tolist(),
            "components": names,
        }
        return write_policy_file(folder, manifest)

    def __repr__(self) -> str:
        return f"MixturePolicy({len(self.components)} components)"


def _save_component(component: Any, folder: Path) -> None:
    """``component.save(folder)`` if it writes ``policy.json`` (``writes_policy_json``), else a pickle."""
    if getattr(component, "writes_policy_json", False):
        component.save(folder)
        return
    folder.mkdir(parents=True, exist_ok=True)
    try:
        data = pickle.dumps(component)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        raise TypeError(
            f"cannot save the component {component!r}: it is not a minlqg_env.learning policy and cannot be "
            f"pickled ({exc})"
        ) from None
    (folder / "component.pkl").write_bytes(data)
    write_policy_file(folder, {"kind": "pickle", "file": "component.pkl"})
