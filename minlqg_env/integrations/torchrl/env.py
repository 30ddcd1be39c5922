r"""The Min-LQG game as a native TorchRL environment, :class:`MinLQGTorchEnv`.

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

The step runs in torch on the environment's device, every population at once
(:class:`~minlqg_env.integrations.torchrl.dynamics.TorchDynamics`, no Python loop over the
populations or the agents). For agent i of type s in population e, with the control ``u_ei``
(clipped to the action box) held over the step of length ``dt = T / n_steps``:

.. math::

    x_{ei}' = e^{A_s dt} x_{ei} + \Big(\int_0^{dt} e^{A_s r} dr\Big) B_s u_{ei} + L_s z_{ei},
    \qquad r_{ei} = -dt\big(\|x_{ei} - \bar x_e\|^2_{Q_s} + \|u_{ei}\|^2_{R_s}\big)
    - [\text{last step}]\,\min_j \|x_{ei}' - p_j\|^2_{M_s},

the exact solution of `(agents_dyn)` (:mod:`minlqg_env.dynamics`, whose matrices are used as
they are) and the rewards of :class:`~minlqg_env.env.MinLQGEnv`, with ``xbar_e`` the mean of
population e and ``z_ei ~ N(0, I)`` drawn from population e's own generator (that of the
:class:`~minlqg_env.env.MinLQGEnv` in :attr:`MinLQGTorchEnv.populations`, which also draws the
initial states at a reset), ahead of time in blocks of steps. So the numbers are those of
``MinLQGEnv.step_arrays`` for the same seed and actions: bit for bit for the states of a scalar
game; to float64 rounding (the mean over the agents, matrix products) for the costs and the
rest, so float32 observations and rewards agree to one unit in the last place at worst
(``tests/test_torchrl_dynamics.py``). States, rewards or costs that stop being finite raise a
``FloatingPointError`` naming the populations, which must then be reset.

Normalised spaces (``normalize=True``): actions live in ``[-1, 1]`` and are multiplied by the
action bound, and observations are scaled by the fixed factors of
:class:`minlqg_env.wrappers.ObservationScaling` (the scaling the SB3 adapter trains with).

Shaped rewards (``shaping=True``, off by default): the reward of agent i at step k (k = 0 .. n_steps - 1)
gets the potential-based term of :mod:`minlqg_env.shaping`, as SB3's ``MinLQGVecEnv(shaping=True)``
(the same :class:`~minlqg_env.shaping.TerminalPotential`):

.. math::

    \tilde r_{ei,k} = r_{ei,k} + \Phi_{k+1}(x_{ei,k+1}) - \Phi_k(x_{ei,k}),
    \qquad \Phi_{n\_steps} = 0,

so an episode's shaped rewards sum to its return minus ``Phi_0(x_0)``, which no action changes;
a reset (also a partial or automatic one) restarts the sum at the new ``Phi_0``. The sum is taken in
float64 before the float32 cast. The infos (``cost`` and its parts) are never shaped, so scores
and exploitabilities computed from them (or by :func:`minlqg_env.evaluation.evaluate`) are the
game's own.

This module imports torch, tensordict and torchrl; :mod:`minlqg_env` itself never imports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from minlqg_env.core import INFO_KEYS
from minlqg_env.env import MinLQGEnv
from minlqg_env.integrations.torchrl.dynamics import TorchDynamics
from minlqg_env.params import MinLQGParams
from minlqg_env.shaping import TerminalPotential
from minlqg_env.validation import flag, optional_seed, positive_int
from minlqg_env.validation import seed as check_seed
from minlqg_env.wrappers import ObservationScaling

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


_NOISE_BLOCK = 1 << 20
"""The standard normals drawn ahead for all populations together (8 MiB of float64), at most."""
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_OBSERVABLE_SQUARED = (0.5 * _FLOAT32_MAX) ** 2
"""States with ``sum x^2`` below this are finite and below half the float32 maximum (MinLQGEnv's test)."""


_UNCHECKED_TD = getattr(TensorDict, "_new_unsafe", None)


def _new_td(source: dict[str, Any], batch_size: tuple[int, ...], device: torch.device) -> TensorDict:
    """``TensorDict(source, batch_size, device=device)`` of tensors already of that shape and on that device.

    Without the per-entry checks when tensordict offers it (``TensorDict._new_unsafe``, which
    TorchRL's own Brax environment uses the same way): a third of the cost of building the
    three TensorDicts of every step, about 7% of a ``rollout``.
    """
    if _UNCHECKED_TD is None:
        return TensorDict(source, batch_size=batch_size, device=device)
    return _UNCHECKED_TD(source, batch_size=batch_size, device=device)


@dataclass(frozen=True)
class _State:
    """The state of the E populations after a reset or a step: replaced, never modified in place (but ``done``)."""

    x: torch.Tensor
    """The states, (E, N, n) float64."""
    xbar: torch.Tensor
    """The population means, (E, 1, n) float64."""
    sums: torch.Tensor
    """The running-cost parts summed over the steps so far, (2, E, N) float64: state, control."""
    obs: torch.Tensor
    """The raw observations, (E, N, obs_dim) float32."""
    info: dict[str, torch.Tensor]
    """The infos, ``{key: (E, N) tensor}``."""
    steps: np.ndarray
    """The steps of each population's episode so far, (E,) int64."""
    done: np.ndarray
    """Which populations have ended (or were never reset, or failed), (E,) bool: they must be reset."""
    potential: torch.Tensor | None = None
    """``Phi_k(x)`` of the states at their step k, (E, N) float64 (``shaping=True``; None otherwise)."""


class _NoiseBlocks:
    """The standard normals ``z`` of the populations' steps, drawn ahead from their own generators.

    :class:`MinLQGEnv` draws ``z ~ N(0, I)``, (N, n), from ``np_random`` at every step. numpy's
    generators fill an array element by element, so drawing k steps at once gives the same
    numbers: population c draws the next ``min(block, steps left)`` steps of its episode in one
    call, and the step reads them (no Python loop over populations, except once every ``block``
    steps). A reset within a block rewinds the generator to where :class:`MinLQGEnv`'s would be
    (the state before the block, then the normals used), so that an unseeded reset continues it.
    """

    def __init__(self, populations: tuple[MinLQGEnv, ...], n_steps: int) -> None:
        first = populations[0]
        self._populations = populations
        self._size = first.n_agents * first.params.n
        E = len(populations)
        self.block = max(1, min(n_steps, _NOISE_BLOCK // (E * self._size)))
        self._buffer = np.zeros((E, self.block, first.n_agents, first.params.n))
        self._tensor = torch.from_numpy(self._buffer)  # the same memory
        self._pos = np.zeros(E, dtype=np.int64)
        self._len = np.zeros(E, dtype=np.int64)
        self._states: list[dict | None] = [None] * E

    def refill(self, c: int, steps_left: int) -> None:
        """Draw population c's next ``min(block, steps_left)`` steps of normals."""
        rng = self._populations[c].np_random
        self._states[c] = rng.bit_generator.state
        k = min(self.block, steps_left)
        rng.standard_normal(out=self._buffer[c, :k])
        self._pos[c], self._len[c] = 0, k

    def rewind(self, c: int) -> None:
        """Give back population c's normals drawn ahead and not used (before a reset)."""
        if self._pos[c] < self._len[c]:
            rng = self._populations[c].np_random
            rng.bit_generator.state = self._states[c]
            rng.standard_normal(int(self._pos[c]) * self._size)
        self._pos[c] = self._len[c] = 0

    def draw(self, device: torch.device) -> torch.Tensor:
        """The normals of every population's current step, (E, N, n) float64 (a view when they are aligned)."""
        pos = self._pos
        if (pos == pos[0]).all():
            z = self._tensor[:, int(pos[0])]
        else:
            z = self._tensor[torch.arange(pos.size), torch.from_numpy(pos)]
        return z.to(device)

    def advance(self, steps_left: np.ndarray) -> None:
        """Every population has used its current step; refill the blocks that ran out (and have steps left)."""
        self._pos += 1
        for c in np.flatnonzero((self._pos == self._len) & (steps_left > 0)).tolist():
            self.refill(c, int(steps_left[c]))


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
        Where the simulation runs and the output tensors live (the normals are drawn by numpy on
        the CPU and copied there).
    seed : int, optional
        Seed of the next reset, as :meth:`set_seed`: population c gets
        ``population_seeds(seed, num_envs)[c]``.
    done_keys : {"all", "root"}
        ``"all"`` (default): done and terminated flags at the root and per agent; ``"root"``: at
        the root only, for transforms such as ``StepCounter(max_steps=k)`` that cannot expand a
        root flag to the per-agent ones (see :data:`DONE_KEYS`).
    shaping : bool
        Whether the rewards carry the potential-based terminal shaping of :mod:`minlqg_env.shaping`
        (default False: the rewards are minus the costs; see the module docstring). The infos are
        never shaped.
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
        shaping: bool = False,
    ) -> None:
        num_envs = positive_int("num_envs", num_envs)
        shaping = flag("shaping", shaping)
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
        self.dt: float = first.dt
        self.num_envs = num_envs
        self.action_bound: float = first.action_bound
        self.normalize = bool(normalize)
        self.obs_scaling = self._resolve_scaling(obs_scaling) if self.normalize else None
        if obs_scaling is not None and not self.normalize:
            raise ValueError("obs_scaling is only used with normalize=True")
        self.observation_layout = first.observation_layout
        self.done_keys_mode = done_keys
        self.shaping = shaping
        # Phi of every agent of the E populations (the type index tiled): minlqg_env.shaping's one copy
        tiled = np.tile(first.type_index, num_envs)
        self._potential = TerminalPotential(self.params, self.n_steps, tiled) if shaping else None
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self._make_specs()
        self._dyn = TorchDynamics(first.dynamics, self.device)
        self._noise = _NoiseBlocks(self._populations, self.n_steps)
        types = first.observation_layout.n_type
        index = torch.tensor(first.type_index.copy(), device=self.device)
        self._one_hot = torch.nn.functional.one_hot(index, types).float()[None] if types else None
        if self.normalize:
            self._multipliers = torch.tensor(self.obs_scaling.multipliers, device=self.device)
        # The state of the E populations (replaced, never modified in place, at every reset and step)
        E, N, n = num_envs, self.n_agents, self.params.n
        self._pending_seeds: list[int | None] = [None] * num_envs
        zeros = {"dtype": torch.float64, "device": self.device}
        self._state = _State(
            x=torch.zeros((E, N, n), **zeros),
            xbar=torch.zeros((E, 1, n), **zeros),
            sums=torch.zeros((2, E, N), **zeros),
            obs=torch.zeros((E, N, self.observation_layout.dim), dtype=torch.float32, device=self.device),
            info=self._blank_info(E),
            steps=np.zeros(num_envs, dtype=np.int64),
            done=np.ones(num_envs, dtype=bool),
            potential=torch.zeros((E, N), **zeros) if shaping else None,
        )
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
        """The E :class:`MinLQGEnv` populations: their generators, types and resets (do not step them).

        The steps run in torch (:class:`~minlqg_env.integrations.torchrl.dynamics.TorchDynamics`):
        a population's ``x`` is its state at its last reset; the current states are :attr:`states`.
        """
        return self._populations

    @property
    def states(self) -> torch.Tensor:
        """The current states of every agent, ``[E, N, n]`` float64 (a new tensor after every step and reset)."""
        return self._state.x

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

    def _blank_info(self, rows: int) -> dict[str, torch.Tensor]:
        """The infos at reset of ``rows`` populations, ``{key: (rows, N) tensor}``: ``destination = -1``, zero costs."""
        zeros = torch.zeros((rows, self.n_agents), dtype=torch.float64, device=self.device)
        info = {key: zeros.clone() for key in COST_KEYS}
        info["destination"] = torch.full((rows, self.n_agents), -1, dtype=torch.int64, device=self.device)
        return {key: info[key] for key in INFO_KEYS}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        rows, state = np.flatnonzero(self._reset_mask(tensordict)), self._state
        states, observations = [], []
        for c in rows.tolist():  # the populations' own generators: one draw each, once per episode
            if self._pending_seeds[c] is None:
                self._noise.rewind(c)  # the generator continues where the numpy path's would
            observations.append(self._populations[c].reset_arrays(seed=self._pending_seeds[c]))
            states.append(self._populations[c].x)
            self._pending_seeds[c] = None
            self._noise.refill(c, self.n_steps)
        if rows.size == 0:
            return self._output(state.obs, None, state.done.copy(), state.info)
        index = torch.from_numpy(rows).to(self.device)
        x, obs, sums = state.x.clone(), state.obs.clone(), state.sums.clone()
        x[index] = torch.from_numpy(np.stack(states)).to(self.device)
        obs[index] = torch.from_numpy(np.stack(observations)).to(self.device)
        xbar = state.xbar.clone()
        xbar[index] = self._dyn.mean(x[index])
        sums[:, index] = 0.0
        info = {key: value.clone() for key, value in state.info.items()}
        for key, blank in self._blank_info(rows.size).items():
            info[key][index] = blank
        steps, done = state.steps.copy(), state.done.copy()
        steps[rows], done[rows] = 0, False
        potential = self._potentials(x, steps, rows, state.potential)
        self._state = _State(x=x, xbar=xbar, sums=sums, obs=obs, info=info, steps=steps, done=done, potential=potential)
        return self._output(obs, None, done.copy(), info)

    def _potentials(
        self, x: torch.Tensor, steps: np.ndarray, rows: np.ndarray, previous: torch.Tensor | None
    ) -> torch.Tensor | None:
        """``Phi_{steps_e}(x_ei)`` of the populations ``rows`` (the others keep ``previous``), (E, N) float64.

        :class:`minlqg_env.shaping.TerminalPotential` on the CPU in float64, one call per distinct
        step among ``rows`` (one when the populations are in step); 0 at ``n_steps``. None without shaping.
        """
        if self._potential is None:
            return None
        E, N = self.num_envs, self.n_agents
        flat = x.detach().cpu().numpy().reshape(E * N, self.params.n)
        out = previous.detach().cpu().numpy().copy()
        for step in np.unique(steps[rows]).tolist():
            chosen = rows[steps[rows] == step]
            out[chosen] = self._potential(flat, step).reshape(E, N)[chosen]
        return torch.from_numpy(out).to(self.device)

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        """Uniform actions in the action box, written to ``("agents", "action")`` of ``tensordict`` (or a new one).

        The numbers of ``action_spec.rand()`` (``U * (high - low) + low`` from torch's generator),
        without the generic spec's bookkeeping: ``rollout`` without a policy calls it at every step.
        """
        E, N, bound = self.num_envs, self.n_agents, 1.0 if self.normalize else self.action_bound
        shape = (E, N, self.params.m)
        action = torch.zeros(shape, dtype=torch.float32, device=self.device).uniform_() * (2.0 * bound) - bound
        if tensordict is None:
            group = TensorDict({"action": action}, batch_size=(E, N))
            return TensorDict({GROUP: group}, batch_size=self.batch_size)
        tensordict.set((GROUP, "action"), action)
        return tensordict

    def _controls(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The clipped controls (E, N, m) float64, the unclipped ones and their sum (NaN/inf if one is)."""
        action = tensordict.get((GROUP, "action"))
        if tuple(action.shape) != (self.num_envs, self.n_agents, self.params.m):
            raise ValueError(
                f"('agents', 'action') must have shape (num_envs, n_agents, m) = "
                f"({self.num_envs}, {self.n_agents}, {self.params.m}), got {tuple(action.shape)}"
            )
        u = action.detach().to(device=self.device, dtype=torch.float64)
        if self.normalize:  # minlqg_env.wrappers.controls: u = a * action_bound in float64
            u = u * self.action_bound
        return u.clamp(-self.action_bound, self.action_bound), u, u.sum()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = self._state
        if state.done.any():
            ended = np.flatnonzero(state.done).tolist()
            raise RuntimeError(
                f"population(s) {ended[:10]} have ended (or were never reset); reset them first "
                "(env.reset(), or a '_reset' mask for a partial reset)"
            )
        u, raw, action_sum = self._controls(tensordict)
        dyn, steps = self._dyn, state.steps + 1
        terminated = steps == self.n_steps
        # MinLQGEnv._advance's order: running costs at the start of the step, then the update.
        state_part, control_part = dyn.running_cost_parts(state.x, state.xbar, u)
        rewards = (state_part + control_part).mul_(-self.dt)
        x = dyn.step(state.x, u, self._noise.draw(self.device))
        xbar = dyn.mean(x)
        sums = torch.stack((state_part, control_part)).add_(state.sums)  # numpy: sums += parts
        info = self._step_info(x, sums, terminated)
        rewards -= info["terminal_cost"]  # zero before the last step
        self._check_finite(raw, action_sum, x, rewards, info["cost"])
        potential = self._potentials(x, steps, np.arange(self.num_envs), state.potential)
        if potential is not None:  # r + Phi_{k+1}(x_{k+1}) - Phi_k(x_k), in float64
            rewards += potential - state.potential
        self._noise.advance(self.n_steps - steps)
        obs = self._observe(x, xbar, steps)
        self._state = _State(
            x=x, xbar=xbar, sums=sums, obs=obs, info=info, steps=steps, done=terminated, potential=potential
        )
        return self._output(obs, rewards.float(), terminated.copy(), info)

    def _step_info(self, x: torch.Tensor, sums: torch.Tensor, terminated: np.ndarray) -> dict[str, torch.Tensor]:
        """:func:`minlqg_env.env.final_infos` of every population, ``{key: (E, N) tensor}``.

        ``state_cost = dt sum_k state part``, ``control_cost`` alike, ``cost = state_cost + control_cost
        (+ terminal_cost)``; on the last step of a population its ``destination`` and ``terminal_cost``
        (:meth:`TorchDynamics.terminal_cost`), before it -1 and 0.
        """
        state_cost, control_cost = sums * self.dt
        cost = state_cost + control_cost
        if terminated.any():
            ended = torch.from_numpy(terminated).to(self.device)[:, None]
            terminal, choice = self._dyn.terminal_cost(x)
            terminal = torch.where(ended, terminal, 0.0)
            destination = torch.where(ended, choice, -1)
            cost = cost + terminal
        else:
            terminal = torch.zeros_like(cost)
            destination = torch.full(cost.shape, -1, dtype=torch.int64, device=self.device)
        values = (destination, state_cost, control_cost, terminal, cost)
        return dict(zip(INFO_KEYS, values, strict=True))  # ("destination", "state_cost", ..., "cost")

    def _check_finite(
        self, u: torch.Tensor, action_sum: torch.Tensor, x: torch.Tensor, rewards: torch.Tensor, cost: torch.Tensor
    ) -> None:
        """A ValueError for non-finite actions, a FloatingPointError for non-finite states, rewards or costs.

        :class:`MinLQGEnv`'s fast test, in one synchronisation: ``sum u`` finite, ``sum x^2`` below
        the square of half the float32 maximum (then the float32 observations are finite) and
        ``rewards . cost`` finite (NaN or inf if any entry is). The populations are looked up only
        when a test fails; nothing has changed then, and those that failed must be reset.
        """
        flat = x.reshape(-1)
        checks = torch.stack((action_sum, flat @ flat, rewards.reshape(-1) @ cost.reshape(-1))).tolist()
        total, squares, product = checks
        if math.isfinite(total) and squares < _OBSERVABLE_SQUARED and math.isfinite(product):
            return
        E = self.num_envs
        if not math.isfinite(total):
            bad = np.flatnonzero((~torch.isfinite(u).reshape(E, -1).all(-1)).cpu().numpy()).tolist()
            raise ValueError(f"('agents', 'action') must be finite; population(s) {bad[:10]} have NaN or inf")
        finite = (torch.isfinite(x) & (x.abs() < 0.5 * _FLOAT32_MAX)).reshape(E, -1).all(-1)
        finite &= torch.isfinite(rewards).all(-1) & torch.isfinite(cost).all(-1)
        bad = np.flatnonzero(~finite.cpu().numpy())
        if bad.size == 0:
            return  # only a sum of huge finite entries overflowed
        self._state.done[bad] = True
        steps = (self._state.steps[bad] + 1).tolist()
        raise FloatingPointError(
            f"the episode cannot continue: the states, rewards or costs of population(s) {bad.tolist()[:10]} "
            f"(at step(s) {steps[:10]} of {self.n_steps}) are not finite or exceed the float32 range of the "
            "observations. The game explodes over this horizon (e.g. a large A with a long horizon) or its "
            "parameters are too large for float64: shorten the horizon or scale the game down, then reset them"
        )

    def _observe(self, x: torch.Tensor, xbar: torch.Tensor, steps: np.ndarray) -> torch.Tensor:
        """The raw (E, N, obs_dim) float32 observations ``[x_i, t/T, xbar, one-hot type]`` (a new tensor)."""
        E, N, n = self.num_envs, self.n_agents, self.params.n
        t = torch.from_numpy(steps / self.n_steps).to(device=self.device, dtype=torch.float32).reshape(E, 1, 1)
        parts = [x.float(), t.expand(E, N, 1), xbar.float().expand(E, N, n)]
        if self._one_hot is not None:
            parts.append(self._one_hot.expand(E, N, -1))
        return torch.cat(parts, dim=-1)

    def _output(
        self, obs: torch.Tensor, rewards: torch.Tensor | None, done: np.ndarray, info: dict[str, torch.Tensor]
    ) -> TensorDictBase:
        """The TensorDict of one reset or step (``rewards`` (E, N) None on reset)."""
        E, N, dev = self.num_envs, self.n_agents, self.device
        if self.normalize:
            obs = obs * self._multipliers
        done_t = torch.from_numpy(done).reshape(E, 1).to(dev)
        info_td = _new_td({key: value.unsqueeze(-1) for key, value in info.items()}, (E, N), dev)
        group = {"observation": obs, "info": info_td}
        if self.done_keys_mode == "all":
            agents_done = done_t.reshape(E, 1, 1).expand(E, N, 1)
            group["done"], group["terminated"] = agents_done.clone(), agents_done.clone()
        if rewards is not None:
            group["reward"] = rewards.unsqueeze(-1)
        # With the device set (the tensors are there already): rollout would otherwise copy it with .to(device)
        root = {GROUP: _new_td(group, (E, N), dev), "done": done_t, "terminated": done_t.clone()}
        return _new_td(root, self.batch_size, dev)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_envs={self.num_envs}, n_agents={self.n_agents}, n_steps={self.n_steps}, "
            f"normalize={self.normalize}, device={self.device}"
            + (", shaping=True" if self.shaping else "")
            + (f", done_keys={self.done_keys_mode!r})" if self.done_keys_mode != "all" else ")")
        )
