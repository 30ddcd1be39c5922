"""Many independent learners against one mean path, as a stable-baselines3 ``VecEnv``.

:class:`BestResponseVecEnv` is the batched :class:`minlqg_env.BestResponseEnv` in the mean-field
limit: ``copies`` representative agents of one type, each its own slot, all against the same
exogenous path ``xbar(t)`` (so they do not interact), advanced by one numpy expression per step
(:class:`minlqg_env.mean_field.MeanFieldAgents`). It follows the conventions of
:class:`minlqg_env.integrations.sb3.MinLQGVecEnv` with the same code: actions normalised to ``[-1, 1]`` and
applied as ``u = a * action_bound``, observations scaled by the fixed
:class:`~minlqg_env.wrappers.ObservationScaling`, float32 rewards, every slot done together at T
(a termination), then auto-reset, each slot's last info holding ``terminal_observation``,
Monitor's ``episode`` and the environment's ``destination`` and cost parts (before the last step
the infos are empty dicts unless ``step_infos=True``).

>>> from minlqg_env.integrations.sb3 import BestResponseVecEnv
>>> venv = BestResponseVecEnv(population="equilibrium", copies=1024, seed=0)   # doctest: +SKIP

This module imports stable-baselines3.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from minlqg_env.core import checked_arguments, checked_type_index, info_dicts
from minlqg_env.integrations.sb3.env import slot_infos
from minlqg_env.mean_field import MeanFieldAgents, mean_path_on_grid
from minlqg_env.params import MinLQGParams
from minlqg_env.shaping import TerminalPotential
from minlqg_env.validation import action_array, flag, optional_seed, positive_int
from minlqg_env.wrappers import ObservationScaling, controls, normalized_action_space

__all__ = ["BestResponseVecEnv"]


class BestResponseVecEnv(VecEnv):
    """``copies`` independent learners of type ``type_index`` against one mean path (see the module doc).

    Parameters
    ----------
    params : MinLQGParams, optional
        The game (default the paper's Section V game).
    population : mean path
        ``"equilibrium"`` (default), a callable ``t -> (n,)``, an (n_steps + 1, n) array on the
        grid or a (k, l) CDM (:func:`minlqg_env.mean_field.mean_path_on_grid`).
    copies : int
        The learners; ``num_envs = copies``.
    n_steps, type_index, action_bound :
        As for :class:`minlqg_env.BestResponseEnv`.
    seed : int, optional
        Seed of the first reset (SB3's ``seed(seed)``).
    obs_scaling : ObservationScaling, optional
        Default :meth:`ObservationScaling.from_params`.
    shaping : bool
        Whether the rewards carry the potential-based shaping of :mod:`minlqg_env.shaping`
        (default False: the rewards are the costs; the episode returns in the infos always are).
    step_infos : bool
        Whether the infos before the last step carry the environment's per-step keys
        (:data:`minlqg_env.env.INFO_KEYS`: ``destination = -1``, the cost so far). Default False:
        empty dicts, as SB3's own environments give. Building 10^4 such dicts costs about 3 ms per
        step, three times the simulation itself; the costs are in the rewards anyway, and the
        last step's infos always hold them.
    """

    def __init__(
        self,
        params: MinLQGParams | None = None,
        population: Any = "equilibrium",
        copies: int = 1024,
        n_steps: int = 100,
        type_index: int = 0,
        seed: int | None = None,
        action_bound: float | None = None,
        obs_scaling: ObservationScaling | None = None,
        step_infos: bool = False,
        shaping: bool = False,
    ) -> None:
        copies = positive_int("copies", copies)
        params, _, n_steps, bound = checked_arguments(params, 1, n_steps, action_bound, None)
        seed = optional_seed(seed)
        self.params, self.n_steps, self.action_bound = params, n_steps, bound
        self.step_infos = bool(step_infos)
        self.type_index = checked_type_index(params, type_index)
        self.mean_path = mean_path_on_grid(population, params, n_steps)
        self.core = MeanFieldAgents(params, self.mean_path, self.type_index, copies, n_steps, bound)
        self.shaping = flag("shaping", shaping)
        self._potential = TerminalPotential(params, n_steps, self.type_index)
        self._last_potential: np.ndarray | None = None
        self.obs_scaling = ObservationScaling.resolve(obs_scaling, params)
        self._obs_mult = self.obs_scaling.multipliers
        super().__init__(copies, self.obs_scaling.observation_space(), normalized_action_space(params.m))
        self.np_random: np.random.Generator | None = None
        self._returns = np.zeros(copies)
        self._actions: np.ndarray | None = None
        self._t_start = time.time()
        if seed is not None:
            self.seed(seed)

    def reset(self) -> np.ndarray:
        """Reset every learner (with the seed set by :meth:`seed`, used once)."""
        first = self._seeds[0] if self._seeds else None
        if first is not None or self.np_random is None:
            self.np_random, _ = seeding.np_random(first)
        obs = self.core.reset(self.np_random)
        self._remember_potential()
        self._returns[:] = 0.0
        self._reset_seeds()
        self._reset_options()
        return obs * self._obs_mult

    def step_async(self, actions: np.ndarray) -> None:
        """Store the normalised actions, a (num_envs, m) array of real numbers in [-1, 1] (checked here)."""
        checked = action_array(actions, self.num_envs, self.params.m, who=f"actions (num_envs = {self.num_envs})")
        self._actions = checked.copy()  # kept until step_wait: not the caller's array

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("call step_async (or step) before step_wait")
        if self.np_random is None:
            raise RuntimeError("call reset before step")
        u = controls(self._actions, self.action_bound)
        self._actions = None
        obs, rewards, terminated, env_info = self.core.step(u, self.np_random)
        self._returns += rewards
        if self.shaping:
            before, self._last_potential = self._last_potential, self.potential(self.core.x, self.core.step_index)
            rewards = rewards + self._last_potential - before
        if terminated:
            elapsed = round(time.time() - self._t_start, 6)
            infos = list(slot_infos(obs * self._obs_mult, self._returns, self.n_steps, elapsed, env_info))
            obs = self.core.reset(self.np_random)
            self._remember_potential()
            self._returns = np.zeros(self.num_envs)
        elif self.step_infos:
            infos = info_dicts(env_info)
        else:
            infos = [{} for _ in range(self.num_envs)]
        dones = np.full(self.num_envs, terminated)
        return obs * self._obs_mult, rewards.astype(np.float32), dones, infos

    def _remember_potential(self) -> None:
        """``Phi`` of the current states after a reset (each step then evaluates it once, at its end)."""
        self._last_potential = self.potential(self.core.x, self.core.step_index) if self.shaping else None

    def potential(self, x: np.ndarray, step: int) -> np.ndarray:
        """The shaping potential ``Phi_step(x)`` of the states ``x`` (copies, n) (:mod:`minlqg_env.shaping`)."""
        return self._potential(x, step)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset (slot ``idx`` gets ``seed + idx``; the learners share the generator of slot 0)."""
        return super().seed(optional_seed(seed))

    def close(self) -> None:
        pass

    # ------------------------------------------------------------- attributes, methods
    def _slots(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute ``attr_name`` of the batched learners (the same object for every slot)."""
        core = self.__dict__.get("core")
        if core is None:  # during VecEnv.__init__ (render_mode probe): not built yet
            raise AttributeError(attr_name)
        return [getattr(core, attr_name)] * len(self._slots(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.core, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        result = getattr(self.core, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._slots(indices))

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._slots(indices))
