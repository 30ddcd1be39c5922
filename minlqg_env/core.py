"""What every adapter of the Min-LQG game shares: observations, infos, spaces and argument checks.

The PettingZoo environment (:class:`minlqg_env.env.MinLQGEnv`), the single-agent
:class:`minlqg_env.BestResponseEnv`, the mean-field learners (:mod:`minlqg_env.mean_field`),
the wrappers and the framework adapters build on these pieces, so that an observation, a
reward's info and an action check mean the same everywhere:

* the observation layout ``[x_i, t/T, xbar, one-hot type]`` (:class:`ObservationLayout`,
  :func:`observation_template`, :func:`write_observations`);
* the infos (:data:`INFO_KEYS`, :func:`final_infos`, :func:`info_dicts`, :func:`per_agent_infos`,
  :class:`AgentInfos`);
* the spaces (:func:`action_space`, :func:`state_space`) and :data:`DEFAULT_ACTION_BOUND`;
* the checks of the constructor's arguments (:func:`checked_arguments`,
  :func:`checked_type_index`, :func:`population_dynamics`) and of the dict API's actions
  (:func:`dict_actions`, :func:`action_keys_message`).

This module imports neither the solver :mod:`minlqg_env.mfg`, nor torch, nor matplotlib.
"""

from __future__ import annotations

from collections.abc import KeysView, Mapping
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import gymnasium
import numpy as np

from minlqg_env.dynamics import PopulationDynamics
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import action_array, nonnegative_int, positive_int, real_number

__all__ = [
    "DEFAULT_ACTION_BOUND",
    "AgentInfos",
    "INFO_KEYS",
    "RENDER_MODES",
    "ObservationLayout",
    "action_keys_message",
    "action_space",
    "agent_list",
    "checked_arguments",
    "checked_type_index",
    "dict_actions",
    "final_infos",
    "info_dicts",
    "observation_template",
    "per_agent_infos",
    "population_dynamics",
    "require_matplotlib",
    "state_space",
    "write_observations",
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

INFO_KEYS = ("destination", "state_cost", "control_cost", "terminal_cost", "cost")
"""The keys of every agent's info, at reset and at every step (see :func:`final_infos`)."""

RENDER_MODES = ("human", "rgb_array")
"""The render modes of the environments: ``render_mode`` is None or one of these."""

_PLOT_EXTRA_MESSAGE = 'MinLQGEnv.render needs matplotlib: pip install "minlqg_env[plot]"'


# --------------------------------------------------------------------------------- helpers
def require_matplotlib() -> None:
    """Raise an ``ImportError`` naming the ``plot`` extra if matplotlib is not installed (for ``render``)."""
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
            object.__setattr__(self, name, positive_int(name, getattr(self, name)))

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

    def observation_space(self) -> gymnasium.spaces.Box:
        """The observation space, a new ``Box((dim,), float32)`` with the bounds that are known.

        The states and the mean are unbounded (-inf, inf): the dynamics are linear with Gaussian
        noise, and no bound holds for every game. The normalised time ``t/T`` and the one-hot
        type lie in [0, 1]. (For wrappers that need finite bounds on every entry, use
        :func:`minlqg_env.wrappers.normalize`: its fixed scaling needs no bounds.)
        """
        low = np.full(self.dim, -np.inf, dtype=np.float32)
        high = np.full(self.dim, np.inf, dtype=np.float32)
        low[self.time], high[self.time] = 0.0, 1.0
        low[self.type], high[self.type] = 0.0, 1.0
        return gymnasium.spaces.Box(low, high, dtype=np.float32)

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


# ------------------------------------------------------------- construction, spaces
def checked_arguments(
    params: Any, n_agents: Any, n_steps: Any, action_bound: Any, render_mode: Any
) -> tuple[MinLQGParams, int, int, float]:
    """The constructor's arguments, validated: ``(params, n_agents, n_steps, action_bound)``."""
    if params is None:
        params = MinLQGParams.paper()
    if not isinstance(params, MinLQGParams):
        raise TypeError(f"params must be a MinLQGParams (or None for the paper's game), got {params!r}")
    n_agents = positive_int("n_agents", n_agents)
    n_steps = positive_int("n_steps", n_steps)
    bound = DEFAULT_ACTION_BOUND if action_bound is None else action_bound
    bound = real_number("action_bound", bound, positive=True)
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}")
    if render_mode is not None:
        require_matplotlib()
    return params, n_agents, n_steps, bound


def checked_type_index(params: MinLQGParams, type_index: Any) -> int:
    """``type_index`` as an int in ``[0, k)``, or a ``ValueError`` saying what is wrong."""
    s = nonnegative_int("type_index", type_index)
    if s >= params.k:
        raise ValueError(f"type_index must be an integer in [0, k) = [0, {params.k}), got {type_index!r}")
    return s


def population_dynamics(params: MinLQGParams, n_agents: int, n_steps: int) -> PopulationDynamics:
    """The exact dynamics with ``dt = T / n_steps``; a non-finite discretisation names T and n_steps."""
    try:
        return PopulationDynamics(params, n_agents, params.horizon / n_steps)
    except ValueError as exc:
        raise ValueError(f"{exc} (dt = horizon / n_steps = {params.horizon:g} / {n_steps})") from None


def action_space(bound: float, m: int) -> gymnasium.spaces.Box:
    """The action space of one agent, ``Box(-bound, bound, (m,), float32)``."""
    return gymnasium.spaces.Box(-bound, bound, shape=(m,), dtype=np.float32)


def state_space(n_agents: int, n: int, horizon: float) -> gymnasium.spaces.Box:
    """``[x_0, ..., x_{N-1}, t]``: unbounded states, time in [0, T]."""
    low = np.full(n_agents * n + 1, -np.inf, dtype=np.float32)
    high = np.full(n_agents * n + 1, np.inf, dtype=np.float32)
    low[-1], high[-1] = 0.0, horizon
    return gymnasium.spaces.Box(low, high, dtype=np.float32)


def observation_template(layout: ObservationLayout, type_index: np.ndarray) -> np.ndarray | None:
    """The constant part of the (N, dim) observations, the one-hot types (None when k == 1)."""
    if not layout.n_type:
        return None
    template = np.zeros((type_index.shape[0], layout.dim), dtype=np.float32)
    template[np.arange(type_index.shape[0]), layout.type.start + type_index] = 1.0
    return template


def write_observations(
    layout: ObservationLayout, x: np.ndarray, xbar: np.ndarray, time_fraction: float, template: np.ndarray | None
) -> np.ndarray:
    """The (N, dim) float32 observations ``[x_i, t/T, xbar, one-hot type]`` of N agents.

    ``xbar`` (n,) is the same for every row (the empirical mean in :class:`~minlqg_env.env.MinLQGEnv`;
    an exogenous mean path in :class:`minlqg_env.BestResponseEnv`); ``template`` is
    :func:`observation_template`'s one-hot block (None when k == 1). A new array every call.
    """
    n = layout.n
    obs = template.copy() if template is not None else np.empty((x.shape[0], layout.dim), dtype=np.float32)
    # Column by column: much faster than broadcasting a short row over (N, n) slices.
    for j in range(n):
        obs[:, j] = x[:, j]
        obs[:, n + 1 + j] = xbar[j]
    obs[:, n] = time_fraction
    return obs


def final_infos(
    dynamics: PopulationDynamics, x: np.ndarray | None, state_sum: np.ndarray, control_sum: np.ndarray
) -> dict[str, np.ndarray]:
    """The infos of a step, fresh (N,) arrays with the keys :data:`INFO_KEYS`: the cost so far.

    ``state_sum`` / ``control_sum`` (N,) are the running-cost parts ``||x_i - xbar||^2_Q`` and
    ``||u_i||^2_R`` summed over the steps so far (this one included); they are multiplied by
    ``dt`` (the left-point quadrature of `(agents_cost)`).

    * At the last step, ``x`` is the (N, n) states at T: ``destination`` (int64) is the index of
      the nearest destination in the M-norm (the agent's choice), ``terminal_cost`` is
      ``min_j ||x_i(T) - p_j||^2_M`` and ``cost`` is the realised ``J_i``.
    * Before it (``x`` None, and at reset with zero sums): ``destination = -1`` (no choice yet),
      ``terminal_cost = 0`` (not paid yet) and ``cost`` is the running cost paid so far.

    Either way ``cost = state_cost + control_cost + terminal_cost`` is minus the sum of the
    agent's rewards so far. Every value is a real number (no NaN placeholders: PettingZoo's and
    Gymnasium's determinism checks compare infos with ``==``).

    The five arrays are the rows of one new (5, N) block (``destination`` viewed as int64): one
    large allocation instead of five. With glibc's allocator this is what keeps large N fast: a
    step that frees five (N,) arrays of N >= ~10^4 returns the memory to the system, and the next
    step page-faults it back in (about 1 300 faults per step at N = 10^5 in the faults column of
    ``benchmarks/env_throughput.py``); a larger block raises the allocator's trim threshold.
    """
    block = np.empty((5, state_sum.shape[0]))
    destination = block[0].view(np.int64)
    state_cost = np.multiply(state_sum, dynamics.dt, out=block[1])
    control_cost = np.multiply(control_sum, dynamics.dt, out=block[2])
    terminal, cost = block[3], block[4]
    np.add(state_cost, control_cost, out=cost)
    if x is None:
        destination.fill(-1)
        terminal.fill(0.0)
    else:
        terminal[:], destination[:] = dynamics.terminal_cost(x)
        cost += terminal
    return {
        "destination": destination,
        "state_cost": state_cost,
        "control_cost": control_cost,
        "terminal_cost": terminal,
        "cost": cost,
    }


# ---------------------------------------------------------------------------- messages
def agent_list(names: list[str]) -> str:
    """The first five of ``names``, comma-separated, with ``" ..."`` when there are more (for messages)."""
    return ", ".join(names[:5]) + (" ..." if len(names) > 5 else "")


def action_keys_message(actions: Mapping, possible_agents: list[str], agent_set: frozenset) -> str:
    """The dict API's message for an action dict that misses live agents or names unknown ones."""
    missing = [a for a in possible_agents if a not in actions]
    unknown = [a for a in actions if a not in agent_set]
    parts = []
    if missing:
        more = " ..." if len(missing) > 5 else ""
        parts.append(f"missing actions for {len(missing)} agent(s): {missing[:5]}{more}")
    if unknown:
        more = " ..." if len(unknown) > 5 else ""
        parts.append(f"unknown agent(s) {unknown[:5]}{more}")
    return (
        "actions must hold exactly one action for every live agent ('agent_0' ... "
        f"'agent_{len(possible_agents) - 1}'); " + "; ".join(parts)
    )


_KIND_NAMES = {"b": "bool", "c": "complex", "U": "str", "S": "bytes", "O": "object"}


def _action_problem(value: Any, m: int) -> str | None:
    """What is wrong with one agent's action (None if it is a real array of an allowed shape)."""
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        return f"{value!r} ({type(value).__name__})"
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return f"{type(value).__name__}, not a regular array"
    if arr.dtype.kind not in "iuf":
        kind = _KIND_NAMES.get(arr.dtype.kind, str(arr.dtype))
        return f"{value!r} ({kind})" if arr.ndim == 0 else f"a {kind} array of shape {arr.shape}"
    if arr.shape != (m,) and not (m == 1 and arr.shape == ()):
        return str(arr.shape)
    return None


def _action_values_message(values: list, possible_agents: list[str], m: int) -> str | None:
    """The dict path's message naming the agents whose action is not a real (m,) array, or None."""
    bad = []
    for agent, value in zip(possible_agents, values, strict=True):
        problem = _action_problem(value, m)
        if problem is not None:
            bad.append(f"{agent}: {problem}")
    if not bad:
        return None
    return (
        f"each agent's action must be a real array of shape ({m},)"
        + (" or a real number" if m == 1 else "")
        + f" (no strings, booleans or complex numbers); got {agent_list(bad)}"
    )


_DTYPE = attrgetter("dtype")
_REAL_SCALARS = (int, float, np.integer, np.floating)


def _plainly_real(values: list) -> bool:
    """True if every value is a real scalar or a real ndarray: one pass over the dtypes (or types)."""
    try:  # numpy arrays and scalars: their dtypes say it all
        return all(d.kind in "iuf" for d in set(map(_DTYPE, values)))
    except (AttributeError, TypeError):  # Python numbers (no dtype), or something else
        pass
    types = set(map(type, values))
    for t in types:
        if t is not np.ndarray and (issubclass(t, (bool, np.bool_)) or not issubclass(t, _REAL_SCALARS)):
            return False
    if np.ndarray in types:
        arrays = [v for v in values if type(v) is np.ndarray]
        return all(d.kind in "iuf" for d in set(map(_DTYPE, arrays)))
    return True


def dict_actions(values: list, possible_agents: list[str], m: int) -> np.ndarray:
    """The dict path's actions as an (N, m) array, checked like the array path's (action_array).

    ``values`` are the actions of ``possible_agents``, in that order. A ``ValueError`` names the
    agents whose action is not a real (m,) array (or a real number when m == 1).
    """
    if not _plainly_real(values):
        message = _action_values_message(values, possible_agents, m)
        if message is not None:
            raise ValueError(message)
    try:
        return action_array(values, len(values), m)
    except ValueError:
        message = _action_values_message(values, possible_agents, m)
        if message is not None:
            raise ValueError(message) from None
        shapes = sorted({str(np.shape(v)) for v in values})
        if len(shapes) > 1:
            raise ValueError(
                f"each agent's action must be a real array of shape ({m},)"
                + (" or a real number" if m == 1 else "")
                + f", all alike; got mixed shapes {', '.join(shapes)}"
            ) from None
        raise


def info_dicts(infos: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    """One fresh ``{key: Python scalar}`` dict per agent from :func:`final_infos`' ``{key: (N,) array}``.

    The keys are :data:`INFO_KEYS`, in that order. One dict display per agent (the keys spelled
    out) is about 4x faster than ``dict(zip(keys, row))``, which matters because the dict API
    builds these at every step.
    """
    columns = [infos[key].tolist() for key in INFO_KEYS]
    return [
        {"destination": d, "state_cost": s, "control_cost": c, "terminal_cost": t, "cost": j}
        for d, s, c, t, j in zip(*columns, strict=True)
    ]


def per_agent_infos(
    agents: list[str], infos: Mapping[str, np.ndarray], rows: Mapping[str, int] | None = None
) -> AgentInfos:
    """``{agent: info}`` of :func:`info_dicts`, each agent's dict built when it is first looked up.

    ``rows`` maps each agent to its row in the (N,) arrays (default: its position in ``agents``;
    pass a mapping built once to save building it at every step).
    """
    if rows is None:
        rows = {agent: i for i, agent in enumerate(agents)}
    return AgentInfos(agents, rows, infos)


class AgentInfos(dict):
    """The dict API's ``{agent: info}`` of one step, each agent's info built when first looked up.

    A ``dict`` (``isinstance(infos, dict)``), keyed by every agent, in order, whose values are
    the plain dicts of :func:`info_dicts`: fresh at every step, mutable, JSON-able, with the
    keys :data:`INFO_KEYS`. Building N five-key dicts at every step cost the dict API more than
    half its time at N = 1 000, and most loops never read them; here ``infos[agent]`` (and
    ``get``) builds that agent's dict on first access and keeps it (the same object afterwards),
    ``len``, ``in``, iteration and ``keys()`` need no dict at all, and everything else (``values``,
    ``items``, ``==``, ``repr``, copies, pickling, any mutation) first builds the missing ones.
    ``copy()``, ``copy.copy``, ``copy.deepcopy`` and pickling give a plain ``dict``.

    The first agent's dict is built at once, so that C code that tests a dict's size directly
    (the ``json`` encoder's fast path) never sees an empty dict.
    """

    __slots__ = ("_agents", "_rows", "_columns", "_complete")

    def __init__(self, agents: list[str], rows: Mapping[str, int], infos: Mapping[str, np.ndarray]) -> None:
        super().__init__()
        self._agents = agents
        self._rows = rows
        self._columns = [infos[key] for key in INFO_KEYS]
        self._complete = False
        if agents:
            self.__missing__(agents[0])

    def __missing__(self, key: Any) -> dict[str, Any]:
        """Build the info of a known agent that has none yet (``dict.__getitem__`` calls this)."""
        if self._complete or key not in self._rows:
            raise KeyError(key)
        i = self._rows[key]
        values = [column[i].item() for column in self._columns]
        info = dict(zip(INFO_KEYS, values, strict=True))
        dict.__setitem__(self, key, info)
        return info

    def complete(self) -> AgentInfos:
        """Build every agent's info that is not built yet (keeping those already built); ``self``."""
        if not self._complete:
            built = dict(zip(self._agents, info_dicts(dict(zip(INFO_KEYS, self._columns, strict=True))), strict=True))
            built.update(dict.items(self))
            dict.clear(self)
            dict.update(self, built)
            self._complete = True
            self._columns = None
        return self

    def get(self, key: Any, default: Any = None) -> Any:
        """``self[key]`` if ``key`` is an agent, else ``default``."""
        try:
            return self[key]
        except KeyError:
            return default

    def __contains__(self, key: Any) -> bool:
        return dict.__contains__(self, key) if self._complete else key in self._rows

    def __len__(self) -> int:
        return dict.__len__(self) if self._complete else len(self._agents)

    def __iter__(self) -> Any:
        return dict.__iter__(self) if self._complete else iter(self._agents)

    def keys(self) -> Any:
        """The agents (a live view once every info is built)."""
        return dict.keys(self) if self._complete else KeysView(self)

    def __reversed__(self) -> Any:
        return dict.__reversed__(self.complete())

    def values(self) -> Any:
        """Every agent's info (all built)."""
        return dict.values(self.complete())

    def items(self) -> Any:
        """``(agent, info)`` pairs (all built)."""
        return dict.items(self.complete())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, AgentInfos):
            other.complete()
        return dict.__eq__(self.complete(), other)

    def __ne__(self, other: object) -> bool:
        equal = self.__eq__(other)
        return equal if equal is NotImplemented else not equal

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return dict.__repr__(self.complete())

    def copy(self) -> dict[str, dict[str, Any]]:
        """A plain ``dict`` with the same (built) infos."""
        return dict.copy(self.complete())

    __copy__ = copy

    def __deepcopy__(self, memo: dict) -> dict[str, dict[str, Any]]:
        import copy

        return copy.deepcopy(self.copy(), memo)

    def __reduce__(self) -> tuple:
        return (dict, (self.copy(),))

    def __or__(self, other: Any) -> Any:
        return dict.__or__(self.complete(), other)

    def __ror__(self, other: Any) -> Any:
        return dict.__ror__(self.complete(), other)

    @classmethod
    def fromkeys(cls, iterable: Any, value: Any = None) -> dict:  # type: ignore[override]
        """A plain ``dict.fromkeys`` (an AgentInfos needs the step's arrays)."""
        return dict.fromkeys(iterable, value)


def _completing(name: str) -> Any:
    method = getattr(dict, name)

    def mutate(self: AgentInfos, *args: Any, **kwargs: Any) -> Any:
        return method(self.complete(), *args, **kwargs)

    mutate.__name__ = mutate.__qualname__ = name
    mutate.__doc__ = f"``dict.{name}``, after building every agent's info."
    return mutate


for _name in ("__setitem__", "__delitem__", "__ior__", "pop", "popitem", "setdefault", "update", "clear"):
    setattr(AgentInfos, _name, _completing(_name))
del _name
