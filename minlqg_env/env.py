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
Formulation*, Section II; the model and its conventions: ``docs/model.md``). :class:`MinLQGEnv`
documents the environment in full.

Every step goes through one batched array path, :meth:`MinLQGEnv.step_arrays` ((N, m) actions
in, (N, obs_dim) observations out, one numpy expression per agent type, no Python loop over
agents); the PettingZoo dict API (:meth:`MinLQGEnv.step`) is a thin layer over it. Use the array
path directly for large N (``env.unwrapped.step_arrays(actions)``).

This module imports neither the analytic solver :mod:`minlqg_env.mfg` nor torch; matplotlib (and
the drawing, :mod:`minlqg_env.plots.environment`) is imported only by :meth:`MinLQGEnv.render`.
"""

from __future__ import annotations

import math
import sys
import types
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from minlqg_env.core import (
    DEFAULT_ACTION_BOUND,
    INFO_KEYS,
    RENDER_MODES,
    ObservationLayout,
    action_keys_message,
    action_space,
    agent_list,
    checked_arguments,
    dict_actions,
    final_infos,
    info_dicts,
    observation_template,
    per_agent_infos,
    population_dynamics,
    require_matplotlib,
    state_space,
    write_observations,
)
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import action_array, optional_seed

# DEFAULT_ACTION_BOUND, INFO_KEYS, ObservationLayout, final_infos, info_dicts and write_observations
# live in minlqg_env.core (what every adapter shares); they stay importable from here.
__all__ = [
    "DEFAULT_ACTION_BOUND",
    "ENV_ID",
    "MinLQGEnv",
    "ObservationLayout",
    "env",
    "INFO_KEYS",
    "final_infos",
    "info_dicts",
    "parallel_env",
    "raw_env",
    "write_observations",
]

ENV_ID = "minlqg/MinLQG-v0"
"""The id under which the environment is registered in PettingZoo's registry.

The environment's ``metadata["name"]``, ``"minlqg_v0"`` (the name of the versioned module
:mod:`minlqg_env.minlqg_v0`, as PettingZoo's own families are named), is registered too, so
``pettingzoo.make("parallel", env.metadata["name"])`` resolves (PettingZoo stores it as ``minlqg-v0``).
"""

_RENDER_MAX_AGENTS = 100

# The float32 observations of states up to half float32's maximum are finite; the square of that
# bound is a finite float64 (_check_finite's fast test).
_OBSERVABLE_SQUARED = (0.5 * float(np.finfo(np.float32).max)) ** 2


def _render_rows(n_agents: int) -> np.ndarray:
    """The agents drawn by ``render()``: at most 100, evenly spaced, so that every type appears."""
    rows = np.linspace(0, n_agents - 1, min(n_agents, _RENDER_MAX_AGENTS)).round()
    return np.unique(rows).astype(int)


# ---------------------------------------------------------------------------- messages
def _unknown_agent_message(agent: Any, n_agents: int) -> str:
    return f"unknown agent {agent!r}: this environment has agents 'agent_0' ... 'agent_{n_agents - 1}'"


def _reset_message(has_reset: bool, n_steps: int, stopped: str | None) -> str:
    if not has_reset:
        return "Call reset before using step method."
    if stopped is not None:
        return f"The episode was stopped ({stopped}); call reset before using step method again."
    return (
        f"The episode has ended (t = T after {n_steps} steps, all agents terminated); "
        "call reset before using step method again."
    )


_NON_FINITE = {
    "x": "the states are NaN or inf",
    "obs": "the states exceed the float32 range of the observations (|x| > 3.4e38)",
    "rewards": "the rewards overflow (a cost exceeds 1.8e308)",
    "cost": "the episode costs overflow (they exceed 1.8e308)",
}


def _non_finite_message(step: int, n_steps: int, time: float, arrays: dict[str, np.ndarray | None]) -> str | None:
    """Which agents' states, observations, rewards or costs are not finite, at which step (None: all are)."""
    if step == 0:
        when, why = "at reset (step 0)", "The initial law is too large for float32 observations: scale the game down"
    else:
        when = f"at step {step} of {n_steps} (t = {time:.6g})"
        why = (
            "The game explodes over this horizon (e.g. a large A with a long horizon) or its parameters are "
            "too large for float64: shorten the horizon or scale the game down, then call reset"
        )
    for key, values in arrays.items():
        if values is None:
            continue
        bad = np.flatnonzero(~np.isfinite(values.reshape(values.shape[0], -1)).all(axis=1))
        if bad.size:
            names = agent_list([f"agent_{i}" for i in bad])
            return f"the episode cannot continue {when}: {_NON_FINITE[key]} for {bad.size} agent(s) ({names}). {why}"
    return None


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
    policy is essentially never clipped. Actions must be real numbers: strings, booleans, complex
    numbers, ``None``, non-finite values, wrong shapes and missing or unknown agents raise a
    ``ValueError``.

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
    generator ``env.np_random`` (seeded by ``reset(seed=...)``, any non-negative integer).

    ## Episode End

    After ``n_steps`` steps, at ``t = T``, every agent is *terminated* (``terminated=True``,
    ``truncated=False``: the horizon is part of the game and the terminal cost is paid), and
    ``env.agents`` becomes ``[]``. The final step still returns an observation for every agent,
    and each agent's info then holds ``destination`` (index of the nearest destination in the
    M-norm, i.e. the agent's choice), ``state_cost``, ``control_cost``, ``terminal_cost`` and
    ``cost`` (= ``J_i``, the sum of the three). Stepping before ``reset`` raises a
    ``RuntimeError``, and so does stepping after the end, except ``step({})``, which then
    returns five empty dicts (no agent is left), as PettingZoo's MPE environments do.

    ## Infos

    Every agent's info has the same keys at reset and at every step, :data:`INFO_KEYS`, and is a
    fresh dict (add keys to it freely). Before the last step ``destination`` is -1 (no choice
    yet), ``terminal_cost`` is 0 (not paid yet), and ``state_cost``, ``control_cost`` and
    ``cost`` are the running costs paid so far; at every step ``cost`` is minus the sum of the
    agent's rewards so far. The array path returns the same keys as (N,) arrays (:func:`final_infos`).

    The environment never returns NaN or inf: a game whose discretisation over ``dt`` is not
    finite is rejected by the constructor (``ValueError`` naming the parameter and ``dt``), and
    if the states, observations (float32) or rewards stop being finite during an episode (a game
    that explodes, e.g. ``MinLQGParams.paper(A=50, horizon=100)``), ``reset``/``step`` raise a
    ``FloatingPointError`` naming the step, and the episode must be reset.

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
        "render_modes": list(RENDER_MODES),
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
        params, n_agents, n_steps, bound = checked_arguments(params, n_agents, n_steps, action_bound, render_mode)
        self.params = params
        self.n_agents = n_agents
        self.n_steps = n_steps
        self.dt = params.horizon / n_steps
        self.action_bound = bound
        self.render_mode = render_mode

        self.dynamics = population_dynamics(params, n_agents, n_steps)
        self.type_index: np.ndarray = self.dynamics.type_index.copy()
        self.type_index.setflags(write=False)
        self.observation_layout = ObservationLayout.from_params(params)
        self.possible_agents: list[str] = [f"agent_{i}" for i in range(n_agents)]
        self._agent_set = frozenset(self.possible_agents)
        self._agent_rows = {agent: i for i, agent in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._observation_space = self.observation_layout.observation_space()
        self._action_space = action_space(bound, params.m)
        self.state_space = state_space(n_agents, params.n, params.horizon)

        # Constant parts of the observation (the one-hot types) and of the dict API.
        self._obs_template = observation_template(self.observation_layout, self.type_index)
        self._all_false = dict.fromkeys(self.possible_agents, False)
        self._all_true = dict.fromkeys(self.possible_agents, True)
        self._noise = np.empty((n_agents, params.n))
        # Buffers used within a step only: the clipped actions, the running-cost parts, the update's products
        self._clipped = np.empty((n_agents, params.m))
        self._cost_parts = (np.empty(n_agents), np.empty(n_agents))
        self._scratch = np.empty((n_agents, params.n))
        self._mean_weights = np.full(n_agents, 1.0 / n_agents)

        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._x: np.ndarray | None = None
        self._xbar: np.ndarray | None = None
        self.step_index = 0
        self._needs_reset = True
        self._has_reset = False
        self._stopped: str | None = None
        self._state_sum = np.zeros(n_agents)
        self._control_sum = np.zeros(n_agents)
        self._render_rows = _render_rows(n_agents)
        self._history: list[np.ndarray] = []
        self._mean_history: list[np.ndarray] = []
        self._human_fig = None

    # ------------------------------------------------------------------ read-only views
    @property
    def x(self) -> np.ndarray | None:
        """Current states of all agents, (N, n) float64 (None before the first reset).

        A read-only view (writing into it would move the agents): a new array after every step, so earlier
        references are never modified.
        """
        if self._x is None:
            return None
        view = self._x.view()
        view.flags.writeable = False
        return view

    @property
    def time(self) -> float:
        """Current time ``t = step_index * dt`` (exactly T at the end)."""
        return self.params.horizon * (self.step_index / self.n_steps)

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The (shared) observation space of ``agent``."""
        if agent not in self._agent_set:
            raise ValueError(_unknown_agent_message(agent, self.n_agents))
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The (shared) action space of ``agent``."""
        if agent not in self._agent_set:
            raise ValueError(_unknown_agent_message(agent, self.n_agents))
        return self._action_space

    # -------------------------------------------------------------------- batched path
    def reset_arrays(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
        """Start an episode; return the observations of all agents, (N, obs_dim) float32.

        ``seed`` (any non-negative integer, numpy integers included) re-seeds ``env.np_random``;
        with ``seed=None`` the existing generator continues (a fresh, randomly seeded one on the
        first reset), as in Gymnasium. ``options`` is accepted for API compatibility and not used.
        """
        seed = optional_seed(seed)
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported by _check_finite
            x = self.dynamics.sample_initial(self.np_random)
            xbar = self._population_mean(x)
            obs = self._observe(x, xbar, 0)
            self._check_finite(0, x, obs)
        self._x, self._xbar = x, xbar
        self.step_index = 0
        self._state_sum = np.zeros(self.n_agents)
        self._control_sum = np.zeros(self.n_agents)
        self._needs_reset = False
        self._has_reset = True
        self._stopped = None
        self.agents = self.possible_agents[:]
        if self.render_mode is not None:
            self._history = [x[self._render_rows].copy()]
            self._mean_history = [xbar.copy()]
        if self.render_mode == "human":
            self.render()
        return obs

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """Advance all agents by one step: the batched path under the dict API.

        Parameters
        ----------
        actions : (N, m) array (or (N,) when m == 1)
            Row i is agent i's control, real numbers; clipped to ``[-action_bound, action_bound]``.

        Returns
        -------
        obs : (N, obs_dim) float32
            A new array every step.
        rewards : (N,) float64
            ``-dt * running cost`` (and ``- terminal cost`` at the last step).
        terminated : bool
            True after the last step (all agents end together).
        infos : dict of (N,) arrays
            The keys :data:`INFO_KEYS` at every step, fresh arrays (:func:`final_infos`):
            ``destination`` (int64; -1 before the last step), ``state_cost``, ``control_cost``,
            ``terminal_cost`` (0 before the last step) and ``cost`` (= -sum of the rewards so
            far; ``J_i`` at the last step).

        Raises
        ------
        FloatingPointError
            If the new states, observations or rewards are not finite (an exploding game); the
            message names the step, and the episode must be reset.
        """
        if self._needs_reset:
            raise RuntimeError(_reset_message(self._has_reset, self.n_steps, self._stopped))
        return self._advance(action_array(actions, self.n_agents, self.params.m))

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """:meth:`step_arrays` after the checks: ``actions`` is a finite (N, m) float64 array."""
        u = np.clip(actions, -self.action_bound, self.action_bound, out=self._clipped)  # actions may be the caller's
        step = self.step_index + 1
        terminated = step == self.n_steps
        dyn = self.dynamics
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported by _check_finite
            state_part, control_part = dyn._running_cost_parts(self._x, self._xbar, u, self._cost_parts)
            rewards = state_part + control_part
            rewards *= -self.dt
            self.np_random.standard_normal(out=self._noise)
            x = dyn._step(self._x, u, self._noise, self._scratch)
            xbar = self._population_mean(x)
            self._state_sum += state_part
            self._control_sum += control_part
            infos = final_infos(dyn, x if terminated else None, self._state_sum, self._control_sum)
            if terminated:
                rewards -= infos["terminal_cost"]
            obs = self._observe(x, xbar, step)
            self._check_finite(step, x, obs, rewards, infos["cost"])
        self._x, self._xbar, self.step_index = x, xbar, step
        if terminated:
            self._needs_reset = True
            self.agents = []
        if self.render_mode is not None:
            self._history.append(x[self._render_rows].copy())
            self._mean_history.append(xbar.copy())
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminated, infos

    def _check_finite(
        self,
        step: int,
        x: np.ndarray,
        obs: np.ndarray,
        rewards: np.ndarray | None = None,
        cost: np.ndarray | None = None,
    ) -> None:
        """Raise a FloatingPointError naming the step if observations, rewards or costs are not finite.

        The fast test: the observations ``[x_i, t/T, xbar, one-hot]`` are finite float32 when the
        states are finite and below half the float32 maximum, which ``sum x_i^2`` (one dot product,
        NaN if any entry is) below that bound's square guarantees (``|xbar| <= max |x_i|``); the
        rewards and costs (given together) by the dot product ``rewards . cost``, which is NaN or
        infinite if any entry is (``0 * inf`` is NaN). The agents are looked up only when a test
        fails (or a product of huge finite entries overflowed).
        """
        flat = x.reshape(-1)
        together = 0.0 if rewards is None else float(rewards @ cost)
        if float(flat @ flat) < _OBSERVABLE_SQUARED and math.isfinite(together):
            return
        message = _non_finite_message(
            step,
            self.n_steps,
            self.params.horizon * (step / self.n_steps),
            {"x": x, "obs": obs, "rewards": rewards, "cost": cost},
        )
        if message is None:
            return  # only a sum of huge finite entries overflowed
        self._stopped = f"the values became non-finite at step {step}"
        self._needs_reset = True
        self.agents = []
        raise FloatingPointError(message)

    def _observe(self, x: np.ndarray, xbar: np.ndarray, step: int) -> np.ndarray:
        return write_observations(self.observation_layout, x, xbar, step / self.n_steps, self._obs_template)

    def _population_mean(self, x: np.ndarray) -> np.ndarray:
        """``(1/N) sum_i x_i``, (n,); a matrix-vector product (numpy's axis-0 mean is slow for (N, 2))."""
        return self._mean_weights @ x

    # ------------------------------------------------------------------------ dict API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode: ``(observations, infos)`` keyed by agent name.

        Every agent's info is a fresh dict with the keys :data:`INFO_KEYS`: ``destination = -1``
        and zero costs (nothing paid yet), as :func:`final_infos` describes.
        """
        obs = self.reset_arrays(seed=seed, options=options)
        agents = self.possible_agents
        zeros = np.zeros(self.n_agents)
        infos = per_agent_infos(agents, final_infos(self.dynamics, None, zeros, zeros), self._agent_rows)
        return dict(zip(agents, obs, strict=True)), infos

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One step with a dict ``{agent: action of shape (m,)}`` holding every live agent.

        Returns ``(observations, rewards, terminations, truncations, infos)``, each keyed by
        agent name; see the class docstring (Rewards, Episode End). Every agent's info is a fresh
        dict with the keys :data:`INFO_KEYS` (:func:`final_infos`).

        When no agent is left (after the last step), ``step({})`` returns five empty dicts, as
        PettingZoo's MPE environments do (wrappers such as SuperSuit's ``black_death_v3`` step
        the remaining agents, none); any other action dict then raises a ``RuntimeError``.
        """
        if self._needs_reset:
            if self._has_reset and isinstance(actions, Mapping) and not actions:
                return {}, {}, {}, {}, {}
            raise RuntimeError(_reset_message(self._has_reset, self.n_steps, self._stopped))
        if not isinstance(actions, Mapping):
            raise TypeError("actions must be a dict {agent name: action}; for an (N, m) array use step_arrays(actions)")
        agents = self.possible_agents
        try:
            values = list(map(actions.__getitem__, agents))
        except KeyError:
            values = None
        if values is None or len(actions) != self.n_agents:
            raise ValueError(action_keys_message(actions, agents, self._agent_set))
        obs, rewards, terminated, infos = self._advance(dict_actions(values, agents, self.params.m))
        obs_d = dict(zip(agents, obs, strict=True))
        rew_d = dict(zip(agents, rewards.tolist(), strict=True))
        terminations = self._all_true.copy() if terminated else self._all_false.copy()
        return obs_d, rew_d, terminations, self._all_false.copy(), per_agent_infos(agents, infos, self._agent_rows)

    # ------------------------------------------------------------- state, render, close
    def state(self) -> np.ndarray:
        """Global state ``[x_0, ..., x_{N-1}, t]``: all states (row-major), then t; (N n + 1,) float32."""
        if not self._has_reset:
            raise RuntimeError("Call reset before using state method.")
        return np.concatenate([self._x.ravel(), [self.time]]).astype(np.float32)

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an (H, W, 3) uint8 image of the episode so far; ``"human"``: show it.

        The picture is :func:`minlqg_env.plots.environment.draw_population`'s.
        """
        if self.render_mode is None:
            gymnasium.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Set render_mode="rgb_array" or "human" when creating the environment.'
            )
            return None
        require_matplotlib()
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

    def _draw(self, fig: Any) -> Any:
        """Draw the population so far on ``fig``; the Axes drawn on."""
        from minlqg_env.plots.environment import draw_population

        states = np.stack(self._history)  # (steps so far + 1, rows, n)
        return draw_population(
            fig,
            self.params,
            states,
            np.stack(self._mean_history),
            self.dt * np.arange(states.shape[0]),
            self.type_index[self._render_rows],
            n_agents=self.n_agents,
            time=self.time,
        )

    def close(self) -> None:
        """Close the ``"human"`` window, if any."""
        if self._human_fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._human_fig)
            self._human_fig = None


# ------------------------------------------------------------------------------ factories
def _resolve_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Accept PettingZoo's ``max_cycles`` as an alias of ``n_steps`` (steps per episode)."""
    kwargs = dict(kwargs)
    if "max_cycles" in kwargs:
        max_cycles = kwargs.pop("max_cycles")
        if "n_steps" in kwargs and kwargs["n_steps"] != max_cycles:
            raise ValueError(
                f"max_cycles is an alias of n_steps; got n_steps={kwargs['n_steps']!r} and max_cycles={max_cycles!r}"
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
    """Register ``minlqg/MinLQG-v0`` and ``minlqg_v0`` (``metadata["name"]``) in PettingZoo's registry, once.

    Then ``pettingzoo.make("parallel", "minlqg/MinLQG-v0", **kwargs)`` (or ``"minlqg_v0"``) gives
    :func:`parallel_env` and ``pettingzoo.make("aec", ...)`` gives :func:`env`. PettingZoo stores
    ids in Gymnasium's form (``minlqg_v0`` becomes ``minlqg-v0``) and resolves either spelling.
    PettingZoo releases without a registry (before 1.27) are left alone.
    """
    import pettingzoo

    register = getattr(pettingzoo, "register", None)
    registries = {
        "parallel": getattr(pettingzoo, "parallel_registry", None),
        "aec": getattr(pettingzoo, "aec_registry", None),
    }
    if register is None or None in registries.values():
        return
    stored = getattr(pettingzoo, "EnvSpec", None)  # normalises an id as the registry stores it
    entry_points = {"parallel": "minlqg_env.env:parallel_env", "aec": "minlqg_env.env:env"}
    for kind, entry_point in entry_points.items():
        for env_id in (ENV_ID, MinLQGEnv.metadata["name"]):
            key = stored(id=env_id).id if stored is not None else env_id
            if key not in registries[kind]:
                register(kind, env_id, entry_point=entry_point)


_register()


class _CallableModule(types.ModuleType):
    """This module, callable: ``minlqg_env.env(**kwargs)`` is the AEC factory :func:`env`.

    The package's attribute ``minlqg_env.env`` is this module (so ``import minlqg_env.env as m;
    m.MinLQGEnv`` works), and calling it calls :func:`env`, PettingZoo's ``env()`` convention.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> wrappers.OrderEnforcingWrapper:
        return env(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
