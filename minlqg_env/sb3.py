"""A native stable-baselines3 ``VecEnv`` on the environment's batched array path.

SB3 is single-agent; the Min-LQG game is trained with *parameter sharing*: one policy, and every
agent of the population is one slot of a vectorised environment. :func:`vec_env` builds that
vectorised environment directly on :meth:`MinLQGEnv.reset_arrays` / :meth:`MinLQGEnv.step_arrays`
(one numpy expression per step, no Python loop over agents in the dynamics):

>>> from minlqg_env.sb3 import vec_env
>>> venv = vec_env(n_agents=256, n_steps=100, seed=0)      # num_envs = 256
>>> from stable_baselines3 import PPO
>>> model = PPO("MlpPolicy", venv, seed=0)                   # doctest: +SKIP

Why not SuperSuit? ``supersuit.pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` also works
with the plain PettingZoo environment (``minlqg_env.parallel_env()``), but it steps through the
dict API, and its ``ConcatVecEnv`` has no ``seed()``, so ``PPO(..., seed=0)`` fails on it with
SB3 2.9. This adapter has the full SB3 ``VecEnv`` API.

What the adapter changes, compared with the raw environment
------------------------------------------------------------
* **Actions** are normalised: the action space is ``Box(-1, 1, (m,))`` and an action ``a`` is
  applied as ``u = a * action_bound`` (the environment then clips ``u`` to its box).
* **Observations** are scaled by *fixed* factors (:class:`ObservationScaling`):
  ``[x / state_scale, t / T, xbar / mean_scale, one-hot type]``, both scales derived from the
  game: ``state_scale`` = the standard deviation of the initial law (1 in the default game),
  ``mean_scale`` = the largest destination coordinate (10). Running-statistics normalisation
  (SB3's ``VecNormalize(norm_obs=True)``) is deliberately *not* used: the empirical mean
  ``xbar`` barely varies between episodes, so dividing by its running standard deviation
  amplifies its finite-N noise and makes the policy depend on N.
  :class:`baselines.SB3Policy` applies the same scaling, read from the run's ``config.json``.
* **Rewards** are the environment's (``-dt * running cost``, minus the terminal cost at the last
  step), as float32. Normalise them with ``VecNormalize(venv, norm_obs=False, norm_reward=True)``.

Episodes and infos
------------------
All agents of a population end together after ``n_steps`` steps (``done = True`` for all of
them, a termination: ``TimeLimit.truncated`` is False). Then the population is reset at once
(auto-reset); each slot's info holds ``terminal_observation`` (scaled, like every observation),
``episode = {"r": return, "l": n_steps, "t": seconds since creation}`` (as SB3's ``Monitor``
writes it, so ``ep_rew_mean`` is logged) and the environment's per-agent ``destination``,
``state_cost``, ``control_cost``, ``terminal_cost`` and ``cost``.

With ``copies > 1`` the adapter holds several independent populations of ``n_agents`` each:
``num_envs = n_agents * copies``, slot ``c * n_agents + i`` is agent i of population c.

This module imports stable-baselines3; :mod:`minlqg_env` itself never imports it.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from minlqg_env.env import MinLQGEnv, ObservationLayout
from minlqg_env.params import MinLQGParams

__all__ = [
    "MinLQGVecEnv",
    "ObservationScaling",
    "vec_env",
]


# ------------------------------------------------------------------- observation scaling
@dataclass(frozen=True)
class ObservationScaling:
    """The fixed observation scaling ``[x / state_scale, t / T, xbar / mean_scale, one-hot type]``.

    Parameters
    ----------
    n, k : int
        State dimension and number of types of the game (the :class:`ObservationLayout`).
    state_scale : float
        Positive length dividing the agent's own state ``x``.
    mean_scale : float, optional
        Positive length dividing the empirical mean ``xbar`` (default: ``state_scale``).
    """

    n: int
    k: int
    state_scale: float
    mean_scale: float | None = None

    def __post_init__(self) -> None:
        if self.mean_scale is None:
            object.__setattr__(self, "mean_scale", self.state_scale)
        for name in ("state_scale", "mean_scale"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "n", int(self.n))
        object.__setattr__(self, "k", int(self.k))

    @classmethod
    def from_params(cls, params: MinLQGParams) -> ObservationScaling:
        """The default scaling of a game.

        * ``state_scale = sqrt(max_d S0_dd)``, the initial law's standard deviation for
          ``x(0) ~ N(m0, S0)`` (if the initial law is a point: the destinations' scale below);
        * ``mean_scale = max_j |p_j|_inf``, the largest destination coordinate (1 if it is 0).

        The default game gets ``state_scale = 1``, ``mean_scale = 10``.

        Why two scales. Which destination an agent heads for is decided early, from where it
        starts, so the policy must resolve the initial states: dividing ``x`` by ``max |p_j|``
        squeezed them into [-0.2, 0.4], PPO could not tell them apart at first and sent every
        agent to the same destination (1.18 x the expert's cost after 6M steps). The mean, on the
        other hand, only moves on the scale of the destinations, and its finite-N fluctuations
        are noise that the policy should not amplify: with ``xbar`` at unit scale too, a PPO
        policy became sensitive to them, and its population drifted in some episodes (episode
        costs from 1.02 to 1.9 x the expert's).
        """
        reach = float(np.max(np.abs(params.destinations)))
        reach = reach if reach > 0 else 1.0
        spread = float(np.sqrt(np.max(np.diag(params.initial_cov))))
        return cls(n=params.n, k=params.k, state_scale=spread if spread > 0 else reach, mean_scale=reach)

    @property
    def layout(self) -> ObservationLayout:
        return ObservationLayout(n=self.n, k=self.k)

    @property
    def multipliers(self) -> np.ndarray:
        """The (obs_dim,) float32 factors that multiply a raw observation."""
        layout = self.layout
        mult = np.ones(layout.dim, dtype=np.float32)
        mult[layout.state] = 1.0 / self.state_scale
        mult[layout.mean] = 1.0 / self.mean_scale
        return mult

    def apply(self, obs: np.ndarray) -> np.ndarray:
        """Scaled copy of raw observations ``(..., obs_dim)``, float32."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim < 1 or obs.shape[-1] != self.layout.dim:
            raise ValueError(
                f"observations must have shape (..., {self.layout.dim}) for this game (n = {self.n}, "
                f"k = {self.k}), got shape {obs.shape}"
            )
        return obs * self.multipliers

    def invert(self, scaled: np.ndarray) -> np.ndarray:
        """Raw observations from scaled ones (the inverse of :meth:`apply`)."""
        return np.asarray(scaled, dtype=np.float32) / self.multipliers

    def to_dict(self) -> dict[str, Any]:
        return {"n": self.n, "k": self.k, "state_scale": self.state_scale, "mean_scale": self.mean_scale}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ObservationScaling:
        """Inverse of :meth:`to_dict` (a single ``scale`` key means both scales)."""
        if "scale" in d:
            return cls(n=d["n"], k=d["k"], state_scale=d["scale"], mean_scale=d["scale"])
        return cls(n=d["n"], k=d["k"], state_scale=d["state_scale"], mean_scale=d["mean_scale"])


# ---------------------------------------------------------------------------- the VecEnv
class MinLQGVecEnv(VecEnv):
    """``copies`` Min-LQG populations of ``n_agents`` as one SB3 ``VecEnv`` (see the module doc).

    Parameters
    ----------
    params : MinLQGParams, optional
        The game (default: the paper's Section V game).
    n_agents : int
        Agents per population.
    n_steps : int
        Steps per episode.
    copies : int
        Independent populations; ``num_envs = n_agents * copies``.
    seed : int, optional
        Seed of the first reset (as ``seed(seed)``): population c is seeded with
        ``seed + c * n_agents`` (the seed of its first slot, SB3's ``seed + idx`` convention).
    action_bound : float, optional
        The environment's action bound; normalised actions in [-1, 1] are multiplied by it.
    obs_scaling : ObservationScaling, optional
        Default :meth:`ObservationScaling.from_params`.
    render_mode : str, optional
        Passed to every population (``"rgb_array"``: ``get_images()`` returns one image per
        population).

    Attributes
    ----------
    envs : list of MinLQGEnv
        The populations.
    """

    def __init__(
        self,
        params: MinLQGParams | None = None,
        n_agents: int = 256,
        n_steps: int = 100,
        copies: int = 1,
        seed: int | None = None,
        action_bound: float | None = None,
        obs_scaling: ObservationScaling | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(copies, bool) or int(copies) != copies or copies < 1:
            raise ValueError(f"copies must be a positive integer, got {copies!r}")
        copies = int(copies)
        self.envs: list[MinLQGEnv] = [
            MinLQGEnv(
                params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound, render_mode=render_mode
            )
            for _ in range(copies)
        ]
        first = self.envs[0]
        self.params: MinLQGParams = first.params
        self.n_agents: int = first.n_agents
        self.n_steps: int = first.n_steps
        self.copies = copies
        self.action_bound: float = first.action_bound
        if obs_scaling is None:
            obs_scaling = ObservationScaling.from_params(self.params)
        if (obs_scaling.n, obs_scaling.k) != (self.params.n, self.params.k):
            raise ValueError(
                f"obs_scaling is for a game with (n, k) = ({obs_scaling.n}, {obs_scaling.k}), "
                f"but this game has ({self.params.n}, {self.params.k})"
            )
        self.obs_scaling = obs_scaling
        self._obs_mult = obs_scaling.multipliers

        raw_space = first.observation_space(first.possible_agents[0])
        with np.errstate(invalid="ignore"):
            low = (raw_space.low * self._obs_mult).astype(np.float32)
            high = (raw_space.high * self._obs_mult).astype(np.float32)
        observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        m = self.params.m
        action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        super().__init__(self.n_agents * copies, observation_space, action_space)
        self.metadata = dict(first.metadata, render_modes=self.metadata["render_modes"])

        obs_dim = observation_space.shape[0]
        self._buf_obs = np.zeros((copies, self.n_agents, obs_dim), dtype=np.float32)
        self._returns = np.zeros((copies, self.n_agents))
        self._actions: np.ndarray | None = None
        self._t_start = time.time()
        if seed is not None:
            self.seed(seed)

    # ---------------------------------------------------------------------- core API
    def _population_seed(self, c: int) -> int | None:
        return self._seeds[c * self.n_agents]

    def reset(self) -> np.ndarray:
        """Reset every population (with the seeds set by :meth:`seed`, used once)."""
        for c, env in enumerate(self.envs):
            self._buf_obs[c] = env.reset_arrays(seed=self._population_seed(c))
        self._buf_obs *= self._obs_mult
        self._returns[:] = 0.0
        self._reset_seeds()
        self._reset_options()
        return self._buf_obs.reshape(self.num_envs, -1).copy()

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        m = self.params.m
        if actions.shape not in ((self.num_envs, m), (self.num_envs,) if m == 1 else None):
            raise ValueError(
                f"actions must have shape (num_envs, m) = ({self.num_envs}, {m}), got shape {actions.shape}"
            )
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("call step_async (or step) before step_wait")
        u = self._actions.reshape(self.copies, self.n_agents, self.params.m).astype(np.float64)
        u *= self.action_bound
        self._actions = None
        rewards = np.empty((self.copies, self.n_agents), dtype=np.float32)
        dones = np.zeros((self.copies, self.n_agents), dtype=bool)
        infos: list[dict[str, Any]] = []
        for c, env in enumerate(self.envs):
            obs, rew, terminated, env_info = env.step_arrays(u[c])
            rewards[c] = rew
            self._returns[c] += rew
            if terminated:
                dones[c] = True
                infos.extend(self._terminal_infos(c, obs, env_info))
                obs = env.reset_arrays()
                self._returns[c] = 0.0
            else:
                infos.extend({} for _ in range(self.n_agents))
            np.multiply(obs, self._obs_mult, out=self._buf_obs[c])
        return self._buf_obs.reshape(self.num_envs, -1).copy(), rewards.reshape(-1), dones.reshape(-1), infos

    def _terminal_infos(self, c: int, obs: np.ndarray, env_info: dict[str, np.ndarray]) -> Iterable[dict]:
        """Per-slot infos at the end of population c's episode (SB3 and Monitor conventions)."""
        terminal_obs = obs * self._obs_mult
        elapsed = round(time.time() - self._t_start, 6)
        length = self.n_steps
        keys = tuple(env_info)
        columns = [env_info[key].tolist() for key in keys]
        returns = self._returns[c].tolist()
        return (
            {
                "terminal_observation": terminal_obs[i],
                "TimeLimit.truncated": False,
                "episode": {"r": returns[i], "l": length, "t": elapsed},
                **dict(zip(keys, row, strict=True)),
            }
            for i, row in enumerate(zip(*columns, strict=True))
        )

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset: slot ``idx`` gets ``seed + idx`` and population c uses the seed
        of its first slot, ``seed + c * n_agents``. Returns the per-slot seeds."""
        return super().seed(seed)

    # ------------------------------------------------------------- attributes, methods
    def _slot_indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]

    def _population_of(self, idx: int) -> int:
        if not -self.num_envs <= idx < self.num_envs:
            raise IndexError(f"env index {idx} out of range for num_envs = {self.num_envs}")
        return (idx % self.num_envs) // self.n_agents

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute ``attr_name`` of the population of each slot in ``indices``."""
        envs = getattr(self, "envs", None)
        if envs is None:  # during VecEnv.__init__ (render_mode probe): not built yet
            raise AttributeError(attr_name)
        return [getattr(envs[self._population_of(i)], attr_name) for i in self._slot_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on each population that owns a slot in ``indices`` (once per population)."""
        for c in sorted({self._population_of(i) for i in self._slot_indices(indices)}):
            setattr(self.envs[c], attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call a population method; one call per population, its result repeated for each slot.

        A population is one :class:`MinLQGEnv` shared by its ``n_agents`` slots, so a method is
        called once per population touched by ``indices`` (not once per slot), and the list
        returned has one entry per slot, as SB3 expects.
        """
        slots = self._slot_indices(indices)
        results: dict[int, Any] = {}
        for c in sorted({self._population_of(i) for i in slots}):
            results[c] = getattr(self.envs[c], method_name)(*method_args, **method_kwargs)
        return [results[self._population_of(i)] for i in slots]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No slot is wrapped in a Gymnasium wrapper (the populations are PettingZoo envs)."""
        return [False] * len(self._slot_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One image per population (``render_mode="rgb_array"``)."""
        return [env.render() for env in self.envs]


def vec_env(
    params: MinLQGParams | None = None,
    n_agents: int = 256,
    n_steps: int = 100,
    copies: int = 1,
    seed: int | None = None,
    action_bound: float | None = None,
    obs_scaling: ObservationScaling | None = None,
    render_mode: str | None = None,
) -> MinLQGVecEnv:
    """An SB3 ``VecEnv`` of ``copies`` populations of ``n_agents``: see :class:`MinLQGVecEnv`.

    ``action_bound=None`` means the environment's default,
    :data:`minlqg_env.env.DEFAULT_ACTION_BOUND` (100).
    """
    return MinLQGVecEnv(
        params=params,
        n_agents=n_agents,
        n_steps=n_steps,
        copies=copies,
        seed=seed,
        action_bound=action_bound,
        obs_scaling=obs_scaling,
        render_mode=render_mode,
    )
