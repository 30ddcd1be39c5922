"""The Min-LQG game as a PettingZoo environment (``minlqg_v0``).

| Import             | ``from minlqg_env import parallel_env`` (AEC: ``env``, ``raw_env``)        |
|--------------------|----------------------------------------------------------------------------|
| Actions            | Continuous                                                                 |
| Parallel API       | Yes (native; the AEC API is a conversion of it)                            |
| Manual Control     | No                                                                         |
| Agents             | ``agents = ['agent_0', ..., 'agent_{N-1}']``                               |
| Agents             | N = ``n_agents`` (default 100)                                             |
| Action Shape       | ``(m,)`` (default game: ``(1,)``)                                          |
| Action Values      | ``Box(-action_bound, action_bound, (m,), float32)`` (default bound 100)    |
| Observation Shape  | ``(2n + 1 + k,)`` if k > 1 types, else ``(2n + 1,)`` (default game: (3,))  |
| Observation Values | states and mean in (-inf, inf), normalised time in [0, 1], one-hot {0, 1}  |
| State Shape        | ``(N n + 1,)``                                                             |
| State Values       | states in (-inf, inf), time in [0, T]                                      |

N agents with linear stochastic dynamics pay a running cost that ties each of them to the
empirical population mean and, at the horizon T, the distance to the nearest of l destinations
(Salhab, Malhame, Le Ny, *Collective Stochastic Discrete Choice Problems: A Min-LQG Game
Formulation*, Section II). :class:`MinLQGEnv` documents the environment in full.

Every step goes through one batched array path, :meth:`MinLQGEnv.step_arrays` ((N, m) actions
in, (N, obs_dim) observations out, one numpy expression per agent type, no Python loop over
agents); the PettingZoo dict API (:meth:`MinLQGEnv.step`) is a thin layer over it. Use the array
path directly for large N (``env.unwrapped.step_arrays(actions)``).

This module imports neither the analytic solver :mod:`minlqg_env.mfg` nor torch; matplotlib is
imported only by :meth:`MinLQGEnv.render`.
"""

from __future__ import annotations

import operator
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from minlqg_env.dynamics import PopulationDynamics
from minlqg_env.params import MinLQGParams

__all__ = [
    "DEFAULT_ACTION_BOUND",
    "ENV_ID",
    "MinLQGEnv",
    "ObservationLayout",
    "env",
    "parallel_env",
    "raw_env",
]

DEFAULT_ACTION_BOUND = 100.0
"""Default bound of every action coordinate, ``|u_i| <= 100``.

In the default game (B = 0.2, R = 5, M = 500, p = +-10, T = 2) an agent that commits to a
destination needs ``int_0^T u dt ~ |p_j - x_0| / B ~ 50``. Simulating 2 x 10^4 agents under the
analytic equilibrium control `(optimal-crt-exp)` (``minlqg_env.mfg.solve_equilibrium``, 100 steps,
2 x 10^6 agent-steps, at Q = 0.1 and at Q = 10) gave ``|u|`` up to 80, reached at the very last
step by an agent far from its destination (the feedback gain ``B R^-1 B' Pi(T)`` is 20); the
99.99th percentile is 56. A bound of 100 therefore never clipped the equilibrium policy there.
"""

ENV_ID = "minlqg/MinLQG-v0"
"""The id under which the environment is registered in PettingZoo's registry."""

_RENDER_MAX_AGENTS = 100
_PLOT_EXTRA_MESSAGE = 'MinLQGEnv.render needs matplotlib: pip install "minlqg_env[plot]"'


# --------------------------------------------------------------------------------- helpers
def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    try:
        out = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be a positive integer, got {value!r}") from None
    if out < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(out)


class _EmptyInfo(dict):
    """The read-only empty info dict shared by all agents before the last step.

    Sharing one object keeps the dict API fast at large N; making it read-only means that code
    which adds keys to an agent's info gets a clear error instead of silently writing into
    every agent's info.
    """

    __slots__ = ()

    def _read_only(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError(
            "this info dict is a read-only empty dict shared by all agents; "
            "copy it first, e.g. info = dict(info)"
        )

    __setitem__ = __delitem__ = update = setdefault = pop = popitem = clear = __ior__ = _read_only


_EMPTY_INFO = _EmptyInfo()


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ImportError(_PLOT_EXTRA_MESSAGE) from exc


@dataclass(frozen=True)
class ObservationLayout:
    """Where each entry of an agent's observation vector lives.

    The observation of agent i is ``[x_i (n), t/T (1), xbar (n), one-hot type (k, only if k > 1)]``.

    Parameters
    ----------
    n : int
        State dimension.
    k : int
        Number of agent types.
    """

    n: int
    k: int

    def __post_init__(self) -> None:
        for name in ("n", "k"):
            object.__setattr__(self, name, _positive_int(name, getattr(self, name)))

    @classmethod
    def from_params(cls, params: MinLQGParams) -> ObservationLayout:
        """The layout of the game ``params``."""
        return cls(n=params.n, k=params.k)

    @property
    def n_type(self) -> int:
        """Length of the one-hot type block: k if k > 1, else 0."""
        return self.k if self.k > 1 else 0

    @property
    def dim(self) -> int:
        """Length of one observation, ``2n + 1 (+ k if k > 1)``."""
        return 2 * self.n + 1 + self.n_type

    @property
    def state(self) -> slice:
        """Own state ``x_i``."""
        return slice(0, self.n)

    @property
    def time(self) -> slice:
        """Normalised time ``t / T`` (one entry)."""
        return slice(self.n, self.n + 1)

    @property
    def mean(self) -> slice:
        """Empirical population mean ``xbar = (1/N) sum_i x_i``."""
        return slice(self.n + 1, 2 * self.n + 1)

    @property
    def type(self) -> slice:
        """One-hot type (empty when k == 1)."""
        return slice(2 * self.n + 1, self.dim)

    def split(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Decode observations of shape ``(..., dim)`` (usually ``(N, dim)``).

        Returns
        -------
        x : (..., n) float64
            Own states.
        t_over_T : (...) float64
            Normalised times.
        xbar : (..., n) float64
            Empirical population means.
        type_index : (...) int64
            Agent types in ``0..k-1`` (all 0 when k == 1).
        """
        obs = np.asarray(obs)
        if obs.ndim < 1 or obs.shape[-1] != self.dim:
            raise ValueError(
                f"observations must have shape (..., {self.dim}) for this layout (n = {self.n}, "
                f"k = {self.k}), got shape {obs.shape}"
            )
        x = np.array(obs[..., self.state], dtype=np.float64)
        t_over_T = np.array(obs[..., self.n], dtype=np.float64)
        xbar = np.array(obs[..., self.mean], dtype=np.float64)
        if self.k > 1:
            type_index = np.argmax(obs[..., self.type], axis=-1).astype(np.int64)
        else:
            type_index = np.zeros(obs.shape[:-1], dtype=np.int64)
        return x, t_over_T, xbar, type_index


# ----------------------------------------------------------------------------- environment
class MinLQGEnv(ParallelEnv):
    r"""The N-player Min-LQG game of the paper's Section II as a PettingZoo ``ParallelEnv``.

    ## Description

    Agent i has a type ``s(i)`` and, over the horizon ``[0, T]``, the linear dynamics
    `(agents_dyn)`

    .. math:: dx_i = (A_s x_i + B_s u_i)\,dt + \sigma_s\, dw_i,

    with independent Brownian motions. It pays `(agents_cost)`

    .. math:: J_i = \int_0^T \big(\|x_i - \bar x\|^2_{Q_s} + \|u_i\|^2_{R_s}\big)\,dt
              + \min_j \|x_i(T) - p_j\|^2_{M_s},
              \qquad \|v\|^2_W := \tfrac12 v'Wv,

    where ``xbar(t)`` is the empirical mean of all N agents: it is pulled towards the crowd
    while it runs, and pays for the distance to the nearest destination ``p_j`` at the end.
    Which destination to head for is each agent's discrete choice, and what the others choose
    moves the mean.

    Time is split into ``n_steps`` steps of length ``dt = T / n_steps``. The control is held
    over a step (zero-order hold) and the linear SDE is then solved *exactly*
    (:mod:`minlqg_env.dynamics`: ``x' = e^{A dt} x + (int_0^dt e^{As} ds) B u + xi``, ``xi``
    Gaussian with the exact covariance): no Euler error, whatever ``dt``.

    Types are assigned deterministically: agents ``0..c_0-1`` have type 0, the next ``c_1``
    type 1, and so on, with counts ``c_s`` proportional to the fractions ``alpha_s``
    (largest remainder, :meth:`MinLQGParams.type_counts`); see ``env.type_index``.

    ## Action Space

    ``Box(-action_bound, action_bound, (m,), float32)``: the control ``u_i``. Actions outside the
    box are clipped to it (like Gymnasium's Pendulum) and the reward charges the clipped, i.e.
    applied, control. The default bound :data:`DEFAULT_ACTION_BOUND` = 100 is far above what the
    analytic equilibrium of the default game uses (its docstring says why), so the equilibrium
    policy is essentially never clipped. Non-finite actions, wrong shapes and missing or unknown
    agents raise a ``ValueError``.

    ## Observation Space

    ``Box(low, high, (dim,), float32)`` with ``dim = 2n + 1`` (``+ k`` when there are k > 1
    types); :class:`ObservationLayout` (``env.observation_layout``) gives the slices and decodes
    batches. For agent i:

    | Num              | Observation                                   | Min  | Max |
    |------------------|-----------------------------------------------|------|-----|
    | 0 .. n-1         | own state ``x_i(t)``                          | -Inf | Inf |
    | n                | normalised time ``t / T``                     | 0    | 1   |
    | n+1 .. 2n        | empirical mean ``xbar(t) = (1/N) sum_i x_i``  | -Inf | Inf |
    | 2n+1 .. 2n+k     | one-hot type ``s(i)`` (only when k > 1)       | 0    | 1   |

    The default game has n = 1, k = 1: ``[x_i, t/T, xbar]``.

    ## Rewards

    At step ``k`` (time ``t_k = k dt``), with the control ``u_i`` applied over the step:

    .. math:: r_i = -dt \big(\|x_i(t_k) - \bar x(t_k)\|^2_Q + \|u_i\|^2_R\big)
              \;-\; [k = n_{steps} - 1]\,\min_j \|x_i(T) - p_j\|^2_M,

    the running cost at the start of the step (``xbar`` the empirical mean of all N agents at
    that time) times ``dt``, plus the terminal cost at the last step. Rewards are always
    ``<= 0`` (range ``(-inf, 0]``), and the sum of an agent's rewards over an episode is
    exactly ``-J_i``, its realised cost under this left-point quadrature.

    ## Starting State

    ``x_i(0) ~ N(initial_mean, initial_cov)``, i.i.d. over agents, drawn from the environment's
    generator ``env.np_random`` (seeded by ``reset(seed=...)``).

    ## Episode End

    After ``n_steps`` steps, at ``t = T``, every agent is *terminated* (``terminated=True``,
    ``truncated=False``: the horizon is part of the game and the terminal cost is paid), and
    ``env.agents`` becomes ``[]``. The final step still returns an observation for every agent,
    and each agent's info then holds ``destination`` (index of the nearest destination in the
    M-norm, i.e. the agent's choice), ``state_cost``, ``control_cost``, ``terminal_cost`` and
    ``cost`` (= ``J_i``, the sum of the three). Before that every agent's info is one shared,
    read-only empty dict (copy it before adding keys: ``dict(info)``). Stepping before
    ``reset`` or after the end raises a ``RuntimeError``.

    ## Arguments

    ``MinLQGEnv(params=None, n_agents=100, n_steps=100, action_bound=None, render_mode=None)``

    * ``params`` (:class:`~minlqg_env.params.MinLQGParams`): the game. Default
      ``MinLQGParams.paper()``, the scalar binary-choice game of the paper's Section V; the
      named games are in :data:`minlqg_env.params.PRESETS`.
    * ``n_agents`` (int >= 1): N, the number of agents.
    * ``n_steps`` (int >= 1): steps per episode, ``dt = T / n_steps``. The factories also
      accept ``max_cycles`` (PettingZoo's name, which its registry may pass) as an alias.
      ``parallel_api_test`` assigns ``env.max_cycles``; the environment never reads it: an
      episode always ends at T.
    * ``action_bound`` (float > 0, finite): the action box; ``None`` means
      :data:`DEFAULT_ACTION_BOUND`.
    * ``render_mode`` (None, ``"rgb_array"``, ``"human"``): ``"rgb_array"`` makes ``render()``
      return an (H, W, 3) uint8 image of the states so far (up to 100 agents, evenly spaced so
      every type appears, the empirical mean in black, destinations marked); ``"human"`` shows
      that picture in a matplotlib window, updated at every ``reset`` and ``step``. Both need
      matplotlib (``pip install "minlqg_env[plot]"``). The state history is kept only when a
      render mode is set.

    All agents share one observation space object and one action space object (they are
    identical); ``observation_space(agent)`` returns the same object every call.

    ## Version History

    * v0: initial version.
    """

    metadata = {
        "name": "minlqg_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 20,
    }

    def __init__(
        self,
        params: MinLQGParams | None = None,
        n_agents: int = 100,
        n_steps: int = 100,
        action_bound: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        if params is None:
            params = MinLQGParams.paper()
        if not isinstance(params, MinLQGParams):
            raise TypeError(f"params must be a MinLQGParams (or None for the paper's game), got {params!r}")
        n_agents = _positive_int("n_agents", n_agents)
        n_steps = _positive_int("n_steps", n_steps)
        if action_bound is None:
            action_bound = DEFAULT_ACTION_BOUND
        try:
            bound = float(action_bound)
        except (TypeError, ValueError):
            raise ValueError(f"action_bound must be a positive finite number, got {action_bound!r}") from None
        if not np.isfinite(bound) or bound <= 0:
            raise ValueError(f"action_bound must be a positive finite number, got {action_bound!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        if render_mode is not None:
            _require_matplotlib()

        self.params = params
        self.n_agents = n_agents
        self.n_steps = n_steps
        self.dt = params.horizon / n_steps
        self.action_bound = bound
        self.render_mode = render_mode

        self.dynamics = PopulationDynamics(params, n_agents, self.dt)
        self.type_index: np.ndarray = self.dynamics.type_index.copy()
        self.type_index.setflags(write=False)
        self.observation_layout = ObservationLayout.from_params(params)
        layout = self.observation_layout
        n, m = params.n, params.m

        self.possible_agents: list[str] = [f"agent_{i}" for i in range(n_agents)]
        self._agent_set = frozenset(self.possible_agents)
        self.agents: list[str] = []

        low = np.full(layout.dim, -np.inf, dtype=np.float32)
        high = np.full(layout.dim, np.inf, dtype=np.float32)
        low[layout.time], high[layout.time] = 0.0, 1.0
        low[layout.type], high[layout.type] = 0.0, 1.0
        self._observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self._action_space = gymnasium.spaces.Box(-bound, bound, shape=(m,), dtype=np.float32)
        state_low = np.full(n_agents * n + 1, -np.inf, dtype=np.float32)
        state_high = np.full(n_agents * n + 1, np.inf, dtype=np.float32)
        state_low[-1], state_high[-1] = 0.0, params.horizon
        self.state_space = gymnasium.spaces.Box(state_low, state_high, dtype=np.float32)

        # Constant parts of the observation (the one-hot types) and of the dict API.
        self._obs_template: np.ndarray | None = None
        if layout.n_type:
            self._obs_template = np.zeros((n_agents, layout.dim), dtype=np.float32)
            self._obs_template[np.arange(n_agents), layout.type.start + self.type_index] = 1.0
        self._all_false = dict.fromkeys(self.possible_agents, False)
        self._all_true = dict.fromkeys(self.possible_agents, True)
        self._empty_infos = dict.fromkeys(self.possible_agents, _EMPTY_INFO)
        self._noise = np.empty((n_agents, n))
        self._mean_weights = np.full(n_agents, 1.0 / n_agents)

        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._x: np.ndarray | None = None
        self._xbar: np.ndarray | None = None
        self.step_index = 0
        self._needs_reset = True
        self._has_reset = False
        self._state_sum = np.zeros(n_agents)
        self._control_sum = np.zeros(n_agents)
        # The agents drawn by render(): evenly spaced, so that every type appears.
        rows = np.linspace(0, n_agents - 1, min(n_agents, _RENDER_MAX_AGENTS)).round()
        self._render_rows = np.unique(rows).astype(int)
        self._history: list[np.ndarray] = []
        self._mean_history: list[np.ndarray] = []
        self._human_fig = None

    # ------------------------------------------------------------------ read-only views
    @property
    def x(self) -> np.ndarray | None:
        """Current states of all agents, (N, n) float64 (None before the first reset).

        A new array after every step: earlier references are never modified.
        """
        return self._x

    @property
    def time(self) -> float:
        """Current time ``t = step_index * dt`` (exactly T at the end)."""
        return self.params.horizon * (self.step_index / self.n_steps)

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The (shared) observation space of ``agent``."""
        if agent not in self._agent_set:
            raise ValueError(self._unknown_agent_message(agent))
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The (shared) action space of ``agent``."""
        if agent not in self._agent_set:
            raise ValueError(self._unknown_agent_message(agent))
        return self._action_space

    def _unknown_agent_message(self, agent: Any) -> str:
        return (
            f"unknown agent {agent!r}: this environment has agents 'agent_0' ... "
            f"'agent_{self.n_agents - 1}'"
        )

    # -------------------------------------------------------------------- batched path
    def reset_arrays(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
        """Start an episode; return the observations of all agents, (N, obs_dim) float32.

        ``seed`` re-seeds ``env.np_random``; with ``seed=None`` the existing generator continues
        (a fresh, randomly seeded one on the first reset), as in Gymnasium. ``options`` is
        accepted for API compatibility and not used.
        """
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        self._x = self.dynamics.sample_initial(self.np_random)
        self._xbar = self._population_mean(self._x)
        self.step_index = 0
        self._state_sum = np.zeros(self.n_agents)
        self._control_sum = np.zeros(self.n_agents)
        self._needs_reset = False
        self._has_reset = True
        self.agents = self.possible_agents[:]
        if self.render_mode is not None:
            self._history = [self._x[self._render_rows].copy()]
            self._mean_history = [self._xbar.copy()]
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """Advance all agents by one step: the batched path under the dict API.

        Parameters
        ----------
        actions : (N, m) array (or (N,) when m == 1)
            Row i is agent i's control; clipped to ``[-action_bound, action_bound]``.

        Returns
        -------
        obs : (N, obs_dim) float32
            A new array every step.
        rewards : (N,) float64
            ``-dt * running cost`` (and ``- terminal cost`` at the last step).
        terminated : bool
            True after the last step (all agents end together).
        infos : dict of (N,) arrays
            ``{}`` before the last step; then ``destination`` (int64), ``state_cost``,
            ``control_cost``, ``terminal_cost`` and ``cost`` (``J_i``, = -sum of rewards).
        """
        if self._needs_reset:
            raise RuntimeError(self._reset_message())
        u = self._validated_actions(actions)
        dyn = self.dynamics
        state_part, control_part = dyn.running_cost_parts(self._x, self._xbar, u)
        rewards = state_part + control_part
        rewards *= -self.dt
        self._state_sum += state_part
        self._control_sum += control_part
        self.np_random.standard_normal(out=self._noise)
        x = dyn.step(self._x, u, self._noise)
        self._x = x
        self._xbar = self._population_mean(x)
        self.step_index += 1
        terminated = self.step_index == self.n_steps
        infos: dict[str, np.ndarray] = {}
        if terminated:
            terminal, destination = dyn.terminal_cost(x)
            rewards -= terminal
            state_cost = self.dt * self._state_sum
            control_cost = self.dt * self._control_sum
            infos = {
                "destination": destination,
                "state_cost": state_cost,
                "control_cost": control_cost,
                "terminal_cost": terminal,
                "cost": state_cost + control_cost + terminal,
            }
            self._needs_reset = True
            self.agents = []
        if self.render_mode is not None:
            self._history.append(x[self._render_rows].copy())
            self._mean_history.append(self._xbar.copy())
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminated, infos

    def _reset_message(self) -> str:
        if not self._has_reset:
            return "Call reset before using step method."
        return (
            f"The episode has ended (t = T after {self.n_steps} steps, all agents terminated); "
            "call reset before using step method again."
        )

    def _validated_actions(self, actions: Any) -> np.ndarray:
        N, m = self.n_agents, self.params.m
        expected = f"({N}, {m})" + (f" or ({N},)" if m == 1 else "")
        try:
            u = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"actions must be a numeric array of shape {expected}: {exc}") from None
        if u.shape != (N, m):
            if m == 1 and u.shape == (N,):
                u = u.reshape(N, 1)
            else:
                raise ValueError(f"actions must have shape (n_agents, m) = {expected}, got shape {u.shape}")
        # One pass without a temporary; the full check only when the sum is not finite (NaN, inf,
        # or an overflow of huge finite entries, which are then clipped like any other).
        with np.errstate(over="ignore", invalid="ignore"):
            total = np.add.reduce(u, axis=None)
        if not np.isfinite(total):
            bad = np.flatnonzero(~np.isfinite(u).all(axis=1))
            if bad.size:
                names = ", ".join(self.possible_agents[i] for i in bad[:5]) + (" ..." if bad.size > 5 else "")
                raise ValueError(f"actions must be finite; {bad.size} agent(s) have NaN or inf: {names}")
        return np.clip(u, -self.action_bound, self.action_bound)

    def _observe(self) -> np.ndarray:
        n = self.observation_layout.n
        if self._obs_template is not None:
            obs = self._obs_template.copy()
        else:
            obs = np.empty((self.n_agents, self.observation_layout.dim), dtype=np.float32)
        # Column by column: much faster than broadcasting a short row over (N, n) slices.
        x, xbar = self._x, self._xbar
        for j in range(n):
            obs[:, j] = x[:, j]
            obs[:, n + 1 + j] = xbar[j]
        obs[:, n] = self.step_index / self.n_steps
        return obs

    def _population_mean(self, x: np.ndarray) -> np.ndarray:
        """``(1/N) sum_i x_i``, (n,); a matrix-vector product (numpy's axis-0 mean is slow for (N, 2))."""
        return self._mean_weights @ x

    # ------------------------------------------------------------------------ dict API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode: ``(observations, infos)`` keyed by agent name (infos are empty)."""
        obs = self.reset_arrays(seed=seed, options=options)
        agents = self.possible_agents
        return dict(zip(agents, obs, strict=True)), self._empty_infos.copy()

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One step with a dict ``{agent: action of shape (m,)}`` holding every live agent.

        Returns ``(observations, rewards, terminations, truncations, infos)``, each keyed by
        agent name; see the class docstring (Rewards, Episode End).
        """
        if self._needs_reset:
            raise RuntimeError(self._reset_message())
        if not isinstance(actions, Mapping):
            raise TypeError(
                "actions must be a dict {agent name: action}; for an (N, m) array use step_arrays(actions)"
            )
        agents = self.possible_agents
        try:
            values = list(map(actions.__getitem__, agents))
        except KeyError:
            values = None
        if values is None or len(actions) != self.n_agents:
            raise ValueError(self._action_keys_message(actions))
        try:
            u = np.array(values, dtype=np.float64)
        except (TypeError, ValueError):
            u = None
        m = self.params.m
        if u is None or not (u.shape == (self.n_agents, m) or (m == 1 and u.ndim == 1)):
            raise ValueError(self._action_shapes_message(values))
        obs, rewards, terminated, infos = self.step_arrays(u)
        obs_d = dict(zip(agents, obs, strict=True))
        rew_d = dict(zip(agents, rewards.tolist(), strict=True))
        truncations = self._all_false.copy()
        if terminated:
            terminations = self._all_true.copy()
            keys = tuple(infos)
            columns = [infos[key].tolist() for key in keys]
            rows = zip(*columns, strict=True)
            info_d = {a: dict(zip(keys, row, strict=True)) for a, row in zip(agents, rows, strict=True)}
        else:
            terminations = self._all_false.copy()
            info_d = self._empty_infos.copy()
        return obs_d, rew_d, terminations, truncations, info_d

    def _action_keys_message(self, actions: Mapping) -> str:
        missing = [a for a in self.possible_agents if a not in actions]
        unknown = [a for a in actions if a not in self._agent_set]
        parts = []
        if missing:
            more = " ..." if len(missing) > 5 else ""
            parts.append(f"missing actions for {len(missing)} agent(s): {missing[:5]}{more}")
        if unknown:
            more = " ..." if len(unknown) > 5 else ""
            parts.append(f"unknown agent(s) {unknown[:5]}{more}")
        return (
            "actions must hold exactly one action for every live agent ('agent_0' ... "
            f"'agent_{self.n_agents - 1}'); " + "; ".join(parts)
        )

    def _action_shapes_message(self, values: list) -> str:
        m = self.params.m
        allowed = {(m,)} | ({(), (1,)} if m == 1 else set())
        bad = []
        for agent, v in zip(self.possible_agents, values, strict=True):
            try:
                shape = np.shape(v)
            except Exception:  # noqa: BLE001 - ragged nested sequences
                shape = "not an array"
            if shape not in allowed or not _is_numeric(v):
                bad.append(f"{agent}: {shape}")
        detail = ", ".join(bad[:5]) + (" ..." if len(bad) > 5 else "")
        return f"each agent's action must be a numeric array of shape ({m},)" + (
            " or a number" if m == 1 else ""
        ) + f"; got {detail or 'mixed shapes'}"

    # ------------------------------------------------------------- state, render, close
    def state(self) -> np.ndarray:
        """Global state ``[x_0, ..., x_{N-1}, t]``: all states (row-major), then t; (N n + 1,) float32."""
        if not self._has_reset:
            raise RuntimeError("Call reset before using state method.")
        return np.concatenate([self._x.ravel(), [self.time]]).astype(np.float32)

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an (H, W, 3) uint8 image of the episode so far; ``"human"``: show it."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Set render_mode="rgb_array" or "human" when creating the environment.'
            )
            return None
        _require_matplotlib()
        if not self._has_reset:
            raise RuntimeError("Call reset before using render method.")
        if self.render_mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(6.4, 4.8), dpi=80)
            canvas = FigureCanvasAgg(fig)
            self._draw(fig)
            canvas.draw()
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()
        import matplotlib.pyplot as plt

        if self._human_fig is None or not plt.fignum_exists(self._human_fig.number):
            self._human_fig = plt.figure(figsize=(6.4, 4.8), dpi=80)
        self._human_fig.clear()
        self._draw(self._human_fig)
        self._human_fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def _draw(self, fig: Any) -> None:
        params = self.params
        ax = fig.add_subplot(1, 1, 1)
        hist = np.stack(self._history)  # (steps so far + 1, rows, n)
        mean = np.stack(self._mean_history)  # (steps so far + 1, n)
        times = self.dt * np.arange(hist.shape[0])
        types = self.type_index[self._render_rows]
        dest = params.destinations
        for s in range(params.k):
            cols = types == s
            if not cols.any():
                continue
            color = f"C{s}"
            if params.n == 1:
                ax.plot(times, hist[:, cols, 0], color=color, lw=0.7, alpha=0.5)
                ax.plot([], [], color=color, label=f"type {s}" if params.k > 1 else "agents")
            else:
                ax.plot(hist[:, cols, 0], hist[:, cols, 1], color=color, lw=0.6, alpha=0.4)
                ax.scatter(hist[-1, cols, 0], hist[-1, cols, 1], color=color, s=8,
                           label=f"type {s}" if params.k > 1 else "agents")
        if params.n == 1:
            ax.plot(times, mean[:, 0], color="k", lw=2.0, label="mean")
            for j, p in enumerate(dest[:, 0]):
                ax.axhline(p, color="r", ls="--", lw=1.0)
                label = "destinations" if j == 0 else None
                ax.plot([params.horizon], [p], "r*", ms=14, clip_on=False, label=label)
            ax.set_xlim(0.0, params.horizon)
            ax.set_xlabel("t")
            ax.set_ylabel("x")
        else:
            ax.plot(mean[:, 0], mean[:, 1], color="k", lw=2.0, label="mean")
            ax.plot(dest[:, 0], dest[:, 1], "r*", ms=16, ls="none", label="destinations")
            ax.set_xlabel("x[0]")
            ax.set_ylabel("x[1]")
            ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"Min-LQG, N = {self.n_agents}: t = {self.time:.3g} / T = {params.horizon:g}")
        ax.legend(loc="upper left", fontsize="small")

    def close(self) -> None:
        """Close the ``"human"`` window, if any."""
        if self._human_fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._human_fig)
            self._human_fig = None


def _is_numeric(v: Any) -> bool:
    try:
        np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


# ------------------------------------------------------------------------------ factories
def _resolve_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Accept PettingZoo's ``max_cycles`` as an alias of ``n_steps`` (steps per episode)."""
    kwargs = dict(kwargs)
    if "max_cycles" in kwargs:
        max_cycles = kwargs.pop("max_cycles")
        if "n_steps" in kwargs and kwargs["n_steps"] != max_cycles:
            raise ValueError(
                f"max_cycles is an alias of n_steps; got n_steps={kwargs['n_steps']!r} and "
                f"max_cycles={max_cycles!r}"
            )
        kwargs["n_steps"] = max_cycles
    return kwargs


def parallel_env(**kwargs: Any) -> MinLQGEnv:
    """The parallel environment, ``MinLQGEnv(**kwargs)`` (``max_cycles`` is an alias of ``n_steps``)."""
    return MinLQGEnv(**_resolve_kwargs(kwargs))


def raw_env(**kwargs: Any) -> parallel_to_aec_wrapper:
    """The AEC version: :func:`parallel_env` converted by PettingZoo's ``parallel_to_aec_wrapper``."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> wrappers.OrderEnforcingWrapper:
    """The AEC environment, :func:`raw_env` in PettingZoo's ``OrderEnforcingWrapper``."""
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))


def _register() -> None:
    """Register ``minlqg/MinLQG-v0`` in PettingZoo's registry, once.

    Then ``pettingzoo.make("parallel", "minlqg/MinLQG-v0", **kwargs)`` gives :func:`parallel_env`
    and ``pettingzoo.make("aec", ...)`` gives :func:`env`. PettingZoo releases without a registry
    (before 1.27) are left alone.
    """
    import pettingzoo

    register = getattr(pettingzoo, "register", None)
    registries = {"parallel": getattr(pettingzoo, "parallel_registry", None),
                  "aec": getattr(pettingzoo, "aec_registry", None)}
    if register is None or None in registries.values():
        return
    entry_points = {"parallel": "minlqg_env.env:parallel_env", "aec": "minlqg_env.env:env"}
    for kind, entry_point in entry_points.items():
        if ENV_ID not in registries[kind]:
            register(kind, ENV_ID, entry_point=entry_point)


_register()
