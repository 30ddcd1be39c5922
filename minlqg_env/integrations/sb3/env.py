"""A native stable-baselines3 ``VecEnv`` on the environment's batched array path.

SB3 is single-agent; the Min-LQG game is trained with *parameter sharing*: one policy, and every
agent of the population is one slot of a vectorised environment. :func:`vec_env` builds that
vectorised environment directly on :meth:`MinLQGEnv.reset_arrays` / :meth:`MinLQGEnv.step_arrays`
(one numpy expression per step, no Python loop over agents in the dynamics):

>>> from minlqg_env.integrations.sb3 import vec_env
>>> venv = vec_env(n_agents=256, n_steps=100, seed=0)      # num_envs = 256
>>> from stable_baselines3 import PPO
>>> model = PPO("MlpPolicy", venv, seed=0)                   # doctest: +SKIP

SuperSuit. ``supersuit.pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1(...,
base_class="stable_baselines3")`` also works with the PettingZoo environment (best on
``minlqg_env.wrappers.normalize(minlqg_env.parallel_env())``), but it steps through the dict
API, one Python dict per agent and step, and its ``ConcatVecEnv`` has no ``seed()``, so
``PPO(..., seed=0)`` fails on it (``'ConcatVecEnv' object has no attribute 'seed'``). Wrap it in
:class:`SeedableVecEnv` and it works. The native adapter below has the full SB3 ``VecEnv`` API.

What the adapter changes, compared with the raw environment
------------------------------------------------------------
The normalisation is :mod:`minlqg_env.wrappers`' (the one implementation, shared with the
PettingZoo wrapper :func:`minlqg_env.wrappers.normalize`, the TorchRL and RLlib adapters):

* **Actions** are normalised: the action space is ``Box(-1, 1, (m,))`` and an action ``a`` is
  applied as ``u = a * action_bound`` (the environment then clips ``u`` to its box).
* **Observations** are scaled by *fixed* factors (:class:`~minlqg_env.wrappers.ObservationScaling`):
  ``[x / state_scale, t / T, xbar / mean_scale, one-hot type]``, both scales derived from the
  game: ``state_scale`` = the standard deviation of the initial law (1 in the default game),
  ``mean_scale`` = the largest destination coordinate (10). Running-statistics normalisation
  (SB3's ``VecNormalize(norm_obs=True)``) is deliberately *not* used: the empirical mean
  ``xbar`` barely varies between episodes, so dividing by its running standard deviation
  amplifies its finite-N noise and makes the policy depend on N.
  :class:`~minlqg_env.integrations.sb3.SB3Policy` applies the same scaling, read from the run's ``config.json``.
* **Rewards** are the environment's (``-dt * running cost``, minus the terminal cost at the last
  step), as float32. Normalise them with ``VecNormalize(venv, norm_obs=False, norm_reward=True)``.

Episodes and infos
------------------
Every slot's info holds, at every step, the environment's per-agent info
(:data:`minlqg_env.env.INFO_KEYS`: ``destination``, -1 before the end, and the unscaled costs paid
so far, ``state_cost``, ``control_cost``, ``terminal_cost`` and ``cost``). All agents of a
population end together after ``n_steps`` steps (``done = True`` for all of them, a termination:
``TimeLimit.truncated`` is False). Then the population is reset at once (auto-reset); each slot's
info then also holds ``terminal_observation`` (scaled, like every observation) and ``episode =
{"r": return, "l": n_steps, "t": seconds since creation}`` (as SB3's ``Monitor`` writes it, so
``ep_rew_mean`` is logged); its costs are then the episode's ``J_i`` and its parts.

With ``copies > 1`` the adapter holds several independent populations of ``n_agents`` each:
``num_envs = n_agents * copies``, slot ``c * n_agents + i`` is agent i of population c.

This module imports stable-baselines3; :mod:`minlqg_env` itself never imports it.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn, VecEnvWrapper

from minlqg_env.core import info_dicts
from minlqg_env.env import MinLQGEnv
from minlqg_env.params import MinLQGParams
from minlqg_env.shaping import TerminalPotential
from minlqg_env.validation import action_array, flag, optional_seed, positive_int
from minlqg_env.wrappers import ObservationScaling, controls, normalized_action_space

__all__ = [
    "MinLQGVecEnv",
    "SeedableVecEnv",
    "slot_infos",
    "vec_env",
]


# ---------------------------------------------------------------------------- the VecEnv
def slot_infos(
    terminal_obs: np.ndarray, returns: np.ndarray, length: int, elapsed: float, env_info: dict[str, np.ndarray]
) -> list[dict]:
    """The per-slot infos of an episode's last step, in SB3's and Monitor's conventions.

    Parameters
    ----------
    terminal_obs : ndarray (N, obs_dim)
        The last observations (scaled), each slot's ``terminal_observation``.
    returns : ndarray (N,)
        The episode returns, Monitor's ``episode["r"]``.
    length : int
        The episode length, ``episode["l"]``.
    elapsed : float
        Seconds since the adapter was built, ``episode["t"]``.
    env_info : dict of (N,) arrays
        The environment's per-agent infos (:func:`minlqg_env.env.info_dicts`).

    Returns
    -------
    list of dict
        One info per slot, with ``TimeLimit.truncated = False`` (the horizon is a termination).
    """
    rows = info_dicts(env_info)
    for row, obs, ret in zip(rows, terminal_obs, returns.tolist(), strict=True):
        row["terminal_observation"] = obs
        row["TimeLimit.truncated"] = False
        row["episode"] = {"r": ret, "l": length, "t": elapsed}
    return rows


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
    obs_scaling : ObservationScaling or its ``to_dict()``, optional
        Default :meth:`ObservationScaling.from_params`.
    render_mode : str, optional
        Passed to every population (``"rgb_array"``: ``get_images()`` returns one image per
        population).
    shaping : bool
        Whether the rewards carry the potential-based shaping of :mod:`minlqg_env.shaping`
        (default False: the rewards are ``-`` the costs). It adds ``Phi(x_{k+1}) - Phi(x_k)`` of
        each agent's own state, so every agent's shaped return is its return minus
        ``Phi_0(x_0)``: the game's Nash equilibria are unchanged. The ``episode`` returns in
        the infos are never shaped.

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
        obs_scaling: ObservationScaling | Mapping | None = None,
        render_mode: str | None = None,
        shaping: bool = False,
    ) -> None:
        copies = positive_int("copies", copies)
        seed = optional_seed(seed)
        shaping = flag("shaping", shaping)
        self.envs: list[MinLQGEnv] = [
            MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound, render_mode=render_mode)
            for _ in range(copies)
        ]
        first = self.envs[0]
        self.params: MinLQGParams = first.params
        self.n_agents: int = first.n_agents
        self.n_steps: int = first.n_steps
        self.copies = copies
        self.action_bound: float = first.action_bound
        self.obs_scaling = ObservationScaling.resolve(obs_scaling, self.params)
        self._obs_mult = self.obs_scaling.multipliers
        observation_space = self.obs_scaling.observation_space()
        action_space = normalized_action_space(self.params.m)
        super().__init__(self.n_agents * copies, observation_space, action_space)
        self.metadata = dict(first.metadata, render_modes=self.metadata["render_modes"])

        obs_dim = observation_space.shape[0]
        self._buf_obs = np.zeros((copies, self.n_agents, obs_dim), dtype=np.float32)
        self._returns = np.zeros((copies, self.n_agents))
        self.shaping = shaping
        self._potential = TerminalPotential(self.params, self.n_steps, first.type_index) if shaping else None
        self._last_potential = np.zeros((copies, self.n_agents))  # Phi of the current states (shaping)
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
            self._remember_potential(c, env)
        self._buf_obs *= self._obs_mult
        self._returns[:] = 0.0
        self._reset_seeds()
        self._reset_options()
        return self._buf_obs.reshape(self.num_envs, -1).copy()

    def step_async(self, actions: np.ndarray) -> None:
        """Store the normalised actions, an (num_envs, m) array of real numbers (checked here)."""
        checked = action_array(actions, self.num_envs, self.params.m, who=f"actions (num_envs = {self.num_envs})")
        self._actions = checked.copy()  # kept until step_wait: not the caller's array

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("call step_async (or step) before step_wait")
        u = controls(self._actions, self.action_bound).reshape(self.copies, self.n_agents, self.params.m)
        self._actions = None
        rewards = np.empty((self.copies, self.n_agents), dtype=np.float32)
        dones = np.zeros((self.copies, self.n_agents), dtype=bool)
        infos: list[dict[str, Any]] = []
        for c, env in enumerate(self.envs):
            obs, rew, terminated, env_info = env.step_arrays(u[c])
            self._returns[c] += rew
            if self._potential is not None:  # Phi of the new states, kept for the next step
                before = self._last_potential[c].copy()
                self._remember_potential(c, env)
                rew = rew + self._last_potential[c] - before
            rewards[c] = rew
            if terminated:
                dones[c] = True
                infos.extend(self._terminal_infos(c, obs, env_info))
                obs = env.reset_arrays()
                self._remember_potential(c, env)
                self._returns[c] = 0.0
            else:
                infos.extend(info_dicts(env_info))
            np.multiply(obs, self._obs_mult, out=self._buf_obs[c])
        return self._buf_obs.reshape(self.num_envs, -1).copy(), rewards.reshape(-1), dones.reshape(-1), infos

    def _remember_potential(self, c: int, env: MinLQGEnv) -> None:
        """``Phi`` of population c's current states (one evaluation per step: it is the next step's start)."""
        if self._potential is not None:
            self._last_potential[c] = self._potential(env.x, env.step_index)

    def _terminal_infos(self, c: int, obs: np.ndarray, env_info: dict[str, np.ndarray]) -> Iterable[dict]:
        """Per-slot infos at the end of population c's episode (SB3 and Monitor conventions)."""
        elapsed = round(time.time() - self._t_start, 6)
        return slot_infos(obs * self._obs_mult, self._returns[c], self.n_steps, elapsed, env_info)

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset: slot ``idx`` gets ``seed + idx`` and population c uses the seed
        of its first slot, ``seed + c * n_agents``. Returns the per-slot seeds.

        ``seed`` is None (a random seed) or any non-negative integer, numpy integers included.
        """
        return super().seed(optional_seed(seed))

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

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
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

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """No slot is wrapped in a Gymnasium wrapper (the populations are PettingZoo envs)."""
        return [False] * len(self._slot_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One image per population (``render_mode="rgb_array"``)."""
        return [env.render() for env in self.envs]


vec_env = MinLQGVecEnv
"""``vec_env(params=None, n_agents=256, n_steps=100, copies=1, seed=None, ...)``: another name of
:class:`MinLQGVecEnv` (same arguments). ``action_bound=None`` means the environment's default,
:data:`minlqg_env.env.DEFAULT_ACTION_BOUND` (100)."""


# ------------------------------------------------------------------------------ SuperSuit
class SeedableVecEnv(VecEnvWrapper):
    """SuperSuit's SB3 vector environment with a working ``seed()``: ``PPO(..., seed=...)`` runs on it.

    SuperSuit's ``concat_vec_envs_v1(..., base_class="stable_baselines3")`` returns an SB3
    ``VecEnvWrapper`` around its own vector env (``ConcatVecEnv``, or ``ProcConcatVec`` with
    ``num_cpus > 1``), which has no ``seed()``: SB3 calls ``env.seed(seed)`` when a model is built
    with a seed, and fails. This wrapper stores the seed and passes it to the next reset of
    SuperSuit's vector env, which resets its copy ``c`` of the environment with ``seed + c``
    (later resets continue each copy's generator), so two runs with the same seed are identical.

    >>> import supersuit as ss                                           # doctest: +SKIP
    >>> venv = ss.pettingzoo_env_to_vec_env_v1(normalize(parallel_env(n_agents=16)))
    >>> venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=0, base_class="stable_baselines3")
    >>> model = PPO("MlpPolicy", SeedableVecEnv(venv), seed=0)

    Parameters
    ----------
    venv : VecEnv
        The result of SuperSuit's ``concat_vec_envs_v1(..., base_class="stable_baselines3")``.
    """

    def __init__(self, venv: VecEnv) -> None:
        inner = getattr(venv, "venv", None)
        if not isinstance(venv, VecEnv) or not callable(getattr(inner, "reset", None)):
            raise TypeError(
                "venv must be SuperSuit's SB3 vector env, concat_vec_envs_v1(..., "
                f'base_class="stable_baselines3"), got {type(venv).__name__}'
            )
        super().__init__(venv)
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset: copy c of the environment gets ``seed + c``; returns ``seed + slot`` per slot.

        ``seed`` is None (a random seed) or any non-negative integer, numpy integers included.
        """
        seed = optional_seed(seed)
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._next_seed = seed
        return [seed + idx for idx in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        """Reset SuperSuit's vector env, with the seed set by :meth:`seed` (used once)."""
        obs, infos = self.venv.venv.reset(seed=self._next_seed)
        self._next_seed = None
        self.reset_infos = self.venv.reset_infos = list(infos)
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        return self.venv.step_wait()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """SuperSuit's ``get_attr``, except ``render_mode``: its vector env holds one for all slots."""
        if attr_name == "render_mode":
            return [self.venv.render_mode] * len(self._get_indices(indices))
        return self.venv.get_attr(attr_name, indices)
