"""The Min-LQG game as a native TorchRL environment, :class:`MinLQGTorchEnv`.

>>> from minlqg_env.integrations.torchrl import MinLQGTorchEnv
>>> env = MinLQGTorchEnv(n_agents=100, n_steps=100, num_envs=8, seed=0)   # doctest: +SKIP
>>> td = env.rollout(100)                          # doctest: +SKIP
>>> td["next", "agents", "reward"].shape           # doctest: +SKIP
torch.Size([8, 100, 100, 1])

The environment is batched: ``batch_size = [num_envs]``, each batch entry one independent
population of ``n_agents`` agents, and the agents of a population are one TorchRL agent group
``"agents"`` (the multi-agent layout of TorchRL's ``VmasEnv`` and of BenchMARL):

* ``("agents", "observation")``: ``[E, N, obs_dim]`` float32, ``[x_i, t/T, xbar, one-hot type]``
  (:class:`~minlqg_env.env.ObservationLayout`);
* ``("agents", "action")``: ``[E, N, m]`` float32, the control ``u_i`` (``u_i / action_bound``
  when normalised), clipped to the action box;
* ``("agents", "reward")``: ``[E, N, 1]`` float32, ``-dt`` times the running cost, minus the
  terminal cost at the last step (as :class:`~minlqg_env.env.MinLQGEnv`);
* ``"done"``, ``"terminated"``: ``[E, 1]`` bool, the population's episode ended (t = T), and the
  same flags per agent, ``("agents", "done")``, ``("agents", "terminated")``: ``[E, N, 1]``
  (all agents of a population end together; there is no truncation); with ``done_keys="root"``
  the root flags only (:data:`DONE_KEYS`: what ``StepCounter(max_steps=k)`` needs);
* ``("agents", "info", key)``: ``[E, N, 1]``, the environment's own per-agent infos
  (:data:`minlqg_env.env.INFO_KEYS`, :func:`minlqg_env.env.final_infos`) at reset and at every
  step: ``state_cost``, ``control_cost``, ``terminal_cost`` and ``cost`` (float64) and
  ``destination`` (int64);

with E = ``num_envs``, N = ``n_agents``. The info convention is :class:`~minlqg_env.env.MinLQGEnv`'s:
``cost = state_cost + control_cost + terminal_cost`` is what the agent has paid so far, minus
the sum of its rewards so far (the left-point quadrature of `(agents_cost)`); before the last step
``destination = -1`` (no choice yet) and ``terminal_cost = 0`` (not paid yet); on the step that
ends the episode ``destination`` is the index of the nearest destination in the M-norm (the
agent's choice) and ``cost`` is its realised ``J_i``. At reset: ``-1`` and zero costs. Every
entry is a real number (no NaN placeholders), so a generic logger's mean is a real number too.

Every population is one :class:`minlqg_env.env.MinLQGEnv` stepped through its batched array
path (:meth:`~minlqg_env.env.MinLQGEnv.step_arrays`): the dynamics, the costs and the action
clipping are the environment's own, so rewards and costs are exactly those of ``MinLQGEnv`` for
the same seed and actions. The empirical mean ``xbar`` is per population. The step loops over the
E populations (never over agents), which costs a few tens of microseconds per population and step:
keep E small next to N (e.g. 10 populations of 1000 agents rather than 1000 of 10).

Normalised spaces (``normalize=True``): actions live in ``[-1, 1]`` and are multiplied by the
action bound, and observations are scaled by the fixed factors of
:class:`minlqg_env.wrappers.ObservationScaling` (the scaling the SB3 adapter trains with).

This module imports torch, tensordict and torchrl; :mod:`minlqg_env` itself never imports it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from minlqg_env.core import INFO_KEYS, final_infos
from minlqg_env.env import MinLQGEnv
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import optional_seed, positive_int
from minlqg_env.validation import seed as check_seed
from minlqg_env.wrappers import ObservationScaling, controls

__all__ = ["COST_KEYS", "DONE_KEYS", "GROUP", "INFO_KEYS", "MinLQGTorchEnv", "population_seeds"]

GROUP = "agents"
"""The name of the one agent group."""
COST_KEYS = tuple(key for key in INFO_KEYS if key != "destination")
"""The float64 info entries: the cost parts paid so far and their sum ``cost`` (``J_i`` at the end).

Every entry under ``("agents", "info")`` is one of :data:`minlqg_env.env.INFO_KEYS` (re-exported
here as ``INFO_KEYS``): these and ``destination`` (int64, -1 before the end).
"""


DONE_KEYS = ("all", "root")
"""The values of ``MinLQGTorchEnv(done_keys=...)``.

* ``"all"`` (the default): ``"done"``/``"terminated"`` at the root, ``[E, 1]``, and per agent,
  ``("agents", "done")``/``("agents", "terminated")``, ``[E, N, 1]`` (the layout of TorchRL's
  multi-agent environments and of BenchMARL, which reads the per-agent flags);
* ``"root"``: the root flags only. TorchRL's ``StepCounter(max_steps=k)`` (and other transforms
  that propagate a root flag to nested done keys with ``expand_as``) cannot expand an ``[E, 1]``
  flag to ``[E, N, 1]`` and raises a ``RuntimeError``; with root-only done keys it works. Every
  other entry of a rollout is the same as with ``"all"``.
"""


def population_seeds(seed: int, num_envs: int) -> list[int]:
    """The seed of each population when the environment is seeded with ``seed``.

    Population ``c`` is reset with ``np.random.SeedSequence(seed).generate_state(num_envs)[c]``:
    distinct, well-mixed seeds, and population ``c``'s seed does not depend on ``num_envs``. A
    :class:`MinLQGEnv` reset with that seed reproduces population ``c`` exactly.
    """
    seed = check_seed(seed)
    num_envs = positive_int("num_envs", num_envs)
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(num_envs)]


def _torch_device(device: Any) -> torch.device:
    try:
        return torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device must be a torch device or its name (e.g. 'cpu'), got {device!r}") from None


class MinLQGTorchEnv(EnvBase):
    """``num_envs`` Min-LQG populations of ``n_agents`` agents as one batched TorchRL environment.

    See the module docstring for the keys and shapes. An episode of a population ends after
    ``n_steps`` steps (``terminated``; the horizon is part of the game, there is no truncation).
    A population that has ended must be reset before it is stepped again: ``rollout`` and the
    collectors do it through the ``"_reset"`` mask (a partial reset: only the populations whose
    ``_reset`` entry is True start a new episode; the others keep their state).

    Parameters
    ----------
    params : MinLQGParams, optional
        The game (default ``MinLQGParams.paper()``; the named games are
        :data:`minlqg_env.params.PRESETS`).
    n_agents : int
        N, agents per population.
    n_steps : int
        Steps per episode, ``dt = T / n_steps``.
    num_envs : int
        E, independent populations (the batch size).
    action_bound : float, optional
        The bound of every action coordinate (default
        :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`); actions outside it are clipped.
    normalize : bool
        Actions in ``[-1, 1]`` (times ``action_bound``) and scaled observations.
    obs_scaling : ObservationScaling, optional
        The observation scaling when ``normalize`` (default
        ``ObservationScaling.from_params(params)``).
    device : torch device
        Where the output tensors live (the simulation runs in numpy on the CPU).
    seed : int, optional
        Seed of the next reset, as :meth:`set_seed`: population c gets
        ``population_seeds(seed, num_envs)[c]``.
    done_keys : {"all", "root"}
        ``"all"`` (default): done and terminated flags at the root and per agent; ``"root"``: at
        the root only, for transforms such as ``StepCounter(max_steps=k)`` that cannot expand a
        root flag to the per-agent ones (see :data:`DONE_KEYS`).
    """

    def __init__(
        self,
        params: MinLQGParams | None = None,
        n_agents: int = 100,
        n_steps: int = 100,
        num_envs: int = 1,
        *,
        action_bound: float | None = None,
        normalize: bool = False,
        obs_scaling: Any = None,
        device: Any = "cpu",
        seed: int | None = None,
        done_keys: str = "all",
    ) -> None:
        num_envs = positive_int("num_envs", num_envs)
        if not isinstance(done_keys, str) or done_keys not in DONE_KEYS:
            raise ValueError(f"done_keys must be one of {list(DONE_KEYS)}, got {done_keys!r}")
        if not isinstance(normalize, (bool, np.bool_)):
            raise ValueError(f"normalize must be True or False, got {normalize!r}")
        seed = optional_seed(seed)
        device = _torch_device(device)
        if params is not None and not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams (None: the paper's game), got {type(params).__name__}")
        # MinLQGEnv validates n_agents, n_steps and action_bound.
        self._populations = tuple(
            MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound) for _ in range(num_envs)
        )
        first = self._populations[0]
        self.params: MinLQGParams = first.params
        self.n_agents: int = first.n_agents
        self.n_steps: int = first.n_steps
        self.num_envs = num_envs
        self.action_bound: float = first.action_bound
        self.normalize = bool(normalize)
        self.obs_scaling = self._resolve_scaling(obs_scaling) if self.normalize else None
        if obs_scaling is not None and not self.normalize:
            raise ValueError("obs_scaling is only used with normalize=True")
        self.observation_layout = first.observation_layout
        self.done_keys_mode = done_keys
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self._make_specs()
        self._pending_seeds: list[int | None] = [None] * num_envs
        self._done = np.ones(num_envs, dtype=bool)
        self._obs = np.zeros((num_envs, self.n_agents, self.observation_layout.dim), dtype=np.float32)
        self._info = self._empty_info()
        if seed is not None:
            self.set_seed(seed)

    def _resolve_scaling(self, obs_scaling: Any) -> ObservationScaling:
        return ObservationScaling.resolve(obs_scaling, self.params)  # the one copy of the scaling

    # ------------------------------------------------------------------------- specs
    def _make_specs(self) -> None:
        E, N, m = self.num_envs, self.n_agents, self.params.m
        dim, dev = self.observation_layout.dim, self.device
        per_agent = (E, N, 1)
        info = Composite(
            {key: Unbounded(shape=per_agent, dtype=torch.float64, device=dev) for key in COST_KEYS},
            destination=Unbounded(shape=per_agent, dtype=torch.int64, device=dev),
            shape=(E, N),
            device=dev,
        )
        observation = Unbounded(shape=(E, N, dim), dtype=torch.float32, device=dev)
        self.observation_spec = Composite(
            {GROUP: Composite(observation=observation, info=info, shape=(E, N), device=dev)}, shape=(E,), device=dev
        )
        bound = 1.0 if self.normalize else self.action_bound
        action = Bounded(low=-bound, high=bound, shape=(E, N, m), dtype=torch.float32, device=dev)
        self.action_spec = Composite({GROUP: Composite(action=action, shape=(E, N))}, shape=(E,), device=dev)
        reward = Unbounded(shape=per_agent, dtype=torch.float32, device=dev)
        self.reward_spec = Composite({GROUP: Composite(reward=reward, shape=(E, N))}, shape=(E,), device=dev)

        def flags(shape: tuple[int, ...]) -> dict[str, Categorical]:
            return {key: Categorical(n=2, shape=shape, dtype=torch.bool, device=dev) for key in ("done", "terminated")}

        nested = {GROUP: Composite(flags(per_agent), shape=(E, N), device=dev)} if self.done_keys_mode == "all" else {}
        self.done_spec = Composite({**flags((E, 1)), **nested}, shape=(E,), device=dev)

    @property
    def group_map(self) -> dict[str, list[str]]:
        """``{"agents": ["agent_0", ..., "agent_{N-1}"]}``, the PettingZoo names of the agents."""
        return {GROUP: list(self._populations[0].possible_agents)}

    @property
    def populations(self) -> tuple[MinLQGEnv, ...]:
        """The E :class:`MinLQGEnv` populations (read their states ``x``; do not step them directly)."""
        return self._populations

    # ------------------------------------------------------------------------ seeding
    def _set_seed(self, seed: int | None) -> None:
        """Seed the next reset of every population (``None``: fresh entropy); used once per population."""
        seed = optional_seed(seed)
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._pending_seeds = list(population_seeds(seed, self.num_envs))

    # ------------------------------------------------------------------- reset, step
    def _reset_mask(self, tensordict: TensorDictBase | None) -> np.ndarray:
        """Which populations to reset: the root ``"_reset"`` (E, 1), else ``("agents", "_reset")``."""
        if tensordict is None:
            return np.ones(self.num_envs, dtype=bool)
        mask = tensordict.get("_reset", None)
        if mask is None:
            mask = tensordict.get((GROUP, "_reset"), None)
        if mask is None:
            return np.ones(self.num_envs, dtype=bool)
        return mask.reshape(self.num_envs, -1).any(-1).cpu().numpy()

    def _reset_info(self) -> dict[str, np.ndarray]:
        """The environment's infos at reset, ``{key: (N,) array}`` (``destination = -1``, zero costs)."""
        zeros = np.zeros(self.n_agents)
        return final_infos(self._populations[0].dynamics, None, zeros, zeros)

    def _empty_info(self) -> dict[str, np.ndarray]:
        """``{key: (E, N) array}`` of every population's reset infos (before the first reset)."""
        return {key: np.tile(value, (self.num_envs, 1)) for key, value in self._reset_info().items()}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        obs, info = self._obs.copy(), {key: value.copy() for key, value in self._info.items()}
        blank = self._reset_info()
        for c in np.flatnonzero(mask):
            obs[c] = self._populations[c].reset_arrays(seed=self._pending_seeds[c])
            self._pending_seeds[c] = None
            for key in INFO_KEYS:
                info[key][c] = blank[key]
        self._done[mask] = False
        self._obs, self._info = obs, info
        return self._output(obs, None, self._done.copy(), info)

    def _actions(self, tensordict: TensorDictBase) -> np.ndarray:
        action = tensordict.get((GROUP, "action"))
        u = action.detach().to(device="cpu", dtype=torch.float64).numpy()
        if u.shape != (self.num_envs, self.n_agents, self.params.m):
            raise ValueError(
                f"('agents', 'action') must have shape (num_envs, n_agents, m) = "
                f"({self.num_envs}, {self.n_agents}, {self.params.m}), got {tuple(action.shape)}"
            )
        return controls(u, self.action_bound) if self.normalize else u

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self._done.any():
            ended = np.flatnonzero(self._done).tolist()
            raise RuntimeError(
                f"population(s) {ended[:10]} have ended (or were never reset); reset them first "
                "(env.reset(), or a '_reset' mask for a partial reset)"
            )
        u = self._actions(tensordict)
        E, N = self.num_envs, self.n_agents
        obs = np.empty_like(self._obs)
        rewards = np.empty((E, N), dtype=np.float32)
        done = np.zeros(E, dtype=bool)
        infos = []
        for c, population in enumerate(self._populations):
            obs[c], rewards[c], done[c], step_info = population.step_arrays(u[c])
            infos.append(step_info)
        # The environment's own infos of this step (fresh arrays), stacked over the populations.
        info = {key: np.stack([step_info[key] for step_info in infos]) for key in INFO_KEYS}
        self._done, self._obs, self._info = done, obs, info
        return self._output(obs, rewards, done.copy(), info)

    def _output(
        self, obs: np.ndarray, rewards: np.ndarray | None, done: np.ndarray, info: dict[str, np.ndarray]
    ) -> TensorDictBase:
        """The TensorDict of one reset or step (``rewards`` None on reset)."""
        E, N = self.num_envs, self.n_agents
        if self.normalize:
            obs = self.obs_scaling.apply(obs)
        done_t = torch.from_numpy(done).reshape(E, 1)
        group = {
            "observation": torch.from_numpy(obs),
            "info": TensorDict(
                {key: torch.from_numpy(value).reshape(E, N, 1) for key, value in info.items()}, batch_size=(E, N)
            ),
        }
        if self.done_keys_mode == "all":
            agents_done = done_t.reshape(E, 1, 1).expand(E, N, 1)
            group["done"], group["terminated"] = agents_done.clone(), agents_done.clone()
        if rewards is not None:
            group["reward"] = torch.from_numpy(rewards).reshape(E, N, 1)
        out = TensorDict(
            {GROUP: TensorDict(group, batch_size=(E, N)), "done": done_t, "terminated": done_t.clone()},
            batch_size=self.batch_size,
        )
        return out if self.device.type == "cpu" else out.to(self.device)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_envs={self.num_envs}, n_agents={self.n_agents}, n_steps={self.n_steps}, "
            f"normalize={self.normalize}, device={self.device}"
            + (f", done_keys={self.done_keys_mode!r})" if self.done_keys_mode != "all" else ")")
        )
