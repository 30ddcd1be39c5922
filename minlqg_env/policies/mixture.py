"""Population policies of the learning schemes, all with SB3's ``predict`` protocol.

``predict(observation (N, obs_dim), state=None, episode_start=None, deterministic=True) ->
(actions (N, m), state)``, in the environment's raw observation layout
(:class:`~minlqg_env.env.ObservationLayout`) and action units, like :mod:`baselines`:

* :class:`ZeroPolicy` -- ``u = 0``, the default first population;
* :class:`DestinationPolicy` -- everyone steers to destination ``p_j``: the single-destination
  control ``u^(j)`` of `(aux_ctr)` against the consensus path ``xbar^{e_j}``;
* :class:`BestResponsePolicy` -- every type plays its exact best response `(optimal-crt-exp)` to
  one mean path (:func:`minlqg_env.mfg.best_response`);
* :class:`MixturePolicy` -- a mixture of such policies in which each agent plays one component,
  assigned *stratified* over the agents of each type, so the population's law is the mixture's.

Every policy has ``save(dir)``; :func:`load_policy` reads any of them back. Best responses are
saved as the mean path they answer (a few hundred numbers) and rebuilt exactly on load; other
``predict`` objects are pickled (load only folders you wrote).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from minlqg_env.env import ObservationLayout
from minlqg_env.io import atomic_write_json
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import nonnegative_int, real_array

__all__ = [
    "POLICY_FILE",
    "BestResponsePolicy",
    "DestinationPolicy",
    "MixturePolicy",
    "ZeroPolicy",
    "load_policy",
    "stratified_assignment",
]

POLICY_FILE = "policy.json"
_FORMAT = "minlqg-learning-policy"


def _observations(policy: Any, observation: Any) -> tuple[np.ndarray, bool]:
    """Observations as an (N, obs_dim) float array, and whether a single one (obs_dim,) was given."""
    obs = np.asarray(observation, dtype=np.float64)
    single = obs.ndim == 1
    obs = obs[None, :] if single else obs
    if obs.ndim != 2 or obs.shape[1] != policy.layout.dim:
        raise ValueError(f"{policy.name}: observations must have shape (N, {policy.layout.dim}), got {obs.shape}")
    return obs, single


class _Policy:
    """Decodes observations into ``(t, x, type)`` and assembles per-type actions."""

    name = "policy"

    def __init__(self, params: MinLQGParams) -> None:
        if not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
        self.params = params
        self.layout = ObservationLayout.from_params(params)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Actions (N, m) for observations (N, obs_dim); (m,) for a single observation."""
        obs, single = _observations(self, observation)
        x, t_over_T, _, type_index = self.layout.split(obs)
        t = np.clip(t_over_T * self.params.horizon, 0.0, self.params.horizon)
        t = float(t[0]) if np.all(t == t[0]) else t
        u = np.zeros((obs.shape[0], self.params.m))
        for s in range(self.params.k):
            rows = slice(None) if self.params.k == 1 else type_index == s
            if self.params.k == 1 or np.any(rows):
                u[rows] = self._act(s, t if np.ndim(t) == 0 else t[rows], x[rows])
        return (u[0] if single else u), state

    def _act(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _manifest(self, folder: Path) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def save(self, folder: str | Path) -> Path:
        """Write the policy into ``folder`` (created if needed): ``policy.json`` (+ component files)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        manifest = {"format": _FORMAT, "params": self.params.to_dict(), **self._manifest(folder)}
        atomic_write_json(folder / POLICY_FILE, manifest)
        return folder


class ZeroPolicy(_Policy):
    """``u = 0``: agents drift with ``dx = A x dt + sigma dw``."""

    name = "zero"

    def _act(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:
        return np.zeros((x.shape[0], self.params.m))

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {"kind": "zero"}


class DestinationPolicy(_Policy):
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

    def _act(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:
        return self._responses[s].controls_single(t, x)[:, self.destination, :]

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {"kind": "destination", "destination": self.destination}


class BestResponsePolicy(_Policy):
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

        path = real_array("mean_path", mean_path)
        self.mean_path = path.reshape(-1, params.n) if path.ndim == 1 and params.n == 1 else path
        self.mean_path.setflags(write=False)
        self.responses = [mfg.best_response(params, self.mean_path, s) for s in range(params.k)]

    def _act(self, s: int, t: Any, x: np.ndarray) -> np.ndarray:
        return self.responses[s].control(t, x)

    def _manifest(self, folder: Path) -> dict[str, Any]:
        return {"kind": "best-response", "mean_path": self.mean_path.tolist()}


# --------------------------------------------------------------------------- mixtures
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
        obs, single = _observations(self, observation)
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
            "format": _FORMAT,
            "kind": "mixture",
            "params": self.params.to_dict(),
            "weights": self.weights.tolist(),
            "components": names,
        }
        atomic_write_json(folder / POLICY_FILE, manifest)
        return folder

    def __repr__(self) -> str:
        return f"MixturePolicy({len(self.components)} components)"


def _save_component(component: Any, folder: Path) -> None:
    """``component.save(folder)`` for the policies of this package (they write ``policy.json``), else a pickle."""
    if isinstance(component, (_Policy, MixturePolicy)) or getattr(component, "writes_policy_json", False):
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
    atomic_write_json(folder / POLICY_FILE, {"format": _FORMAT, "kind": "pickle", "file": "component.pkl"})


def load_policy(folder: str | Path) -> Any:
    """The policy saved in ``folder`` by a ``save(folder)`` of this module (or of an RL oracle's policy)."""
    folder = Path(folder)
    path = folder / POLICY_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no saved policy here (expected {POLICY_FILE})")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != _FORMAT:
        raise ValueError(f"{path}: not a saved minlqg_env.learning policy")
    kind = manifest.get("kind")
    if kind == "pickle":
        return pickle.loads((folder / manifest["file"]).read_bytes())
    params = MinLQGParams.from_dict(manifest["params"])
    if kind == "zero":
        return ZeroPolicy(params)
    if kind == "destination":
        return DestinationPolicy(params, manifest["destination"])
    if kind == "best-response":
        return BestResponsePolicy(params, manifest["mean_path"])
    if kind == "mixture":
        return MixturePolicy(
            params, [load_policy(folder / name) for name in manifest["components"]], manifest["weights"]
        )
    if kind == "sb3":
        from minlqg_env.learning.rl import SB3BestResponse

        return SB3BestResponse.load(folder)
    raise ValueError(f"{path}: unknown policy kind {kind!r}")
