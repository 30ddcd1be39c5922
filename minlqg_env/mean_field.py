"""The mean-field population: learners of one type against a given mean path ``xbar(t)``.

In the mean-field limit the population is an exogenous mean path that no agent can move: a
callable ``t -> (n,)``, an (n_steps + 1, n) array on the grid ``t_k = k T / n_steps``, a CDM
``Lambda`` (its path ``xbar^Lambda``) or ``"equilibrium"``, put on the grid by
:func:`mean_path_on_grid` (the one converter, :func:`minlqg_env.mfg.mean_path.as_mean_path`).
:class:`MeanFieldAgents` advances any number of independent learners against that path, one
numpy expression per step, with the environment's pieces (:mod:`minlqg_env.core`).

:class:`minlqg_env.BestResponseEnv` (one learner, Gymnasium), the SB3 ``VecEnv``
:class:`minlqg_env.integrations.sb3.BestResponseVecEnv` (many) and the learning oracles build on it.

This module imports neither torch nor matplotlib; the solver is imported by
:func:`mean_path_on_grid` only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from minlqg_env.core import (
    ObservationLayout,
    final_infos,
    observation_template,
    population_dynamics,
    write_observations,
)
from minlqg_env.dynamics import PopulationDynamics
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import positive_int

__all__ = ["MeanFieldAgents", "mean_path_on_grid", "single_type_game"]


def single_type_game(params: MinLQGParams, type_index: int) -> MinLQGParams:
    """The game with only type ``type_index`` (fraction 1): the dynamics and costs of one learner."""
    return params.replace(types=(params.types[type_index],), fractions=(1.0,))


def mean_path_on_grid(population: Any, params: MinLQGParams, n_steps: int) -> np.ndarray:
    """The exogenous mean path of a mean-field ``population`` on ``t_k = k T / n_steps``: (n_steps + 1, n).

    ``population`` is ``"equilibrium"``, a callable ``t -> (n,)`` (a
    :class:`~minlqg_env.mfg.MeanPath` too), an (n_steps + 1, n) array, or a (k, l) CDM ``Lambda``
    (its path ``xbar^Lambda`` `(eq: x-lambda def)`). Raises a ``ValueError`` saying what is wrong
    (wrong shape, NaN, a CDM that is not a distribution), a ``TypeError`` for another object.

    This is ``as_mean_path(params, population, n_steps=n_steps).on_grid(n_steps)``
    (:func:`minlqg_env.mfg.mean_path.as_mean_path`, imported here: the environments import no solver
    at module import).
    """
    from minlqg_env.mfg.mean_path import as_mean_path

    return as_mean_path(params, population, n_steps=n_steps).on_grid(n_steps)


class MeanFieldAgents:
    """``copies`` independent learners of one type against an exogenous mean path: the batched core.

    Each step is one numpy expression over the copies, with the environment's pieces: the exact
    step of :class:`~minlqg_env.dynamics.PopulationDynamics`, the running cost against
    ``xbar(t_k)`` (left point), the terminal cost at T, :func:`~minlqg_env.core.write_observations`
    and :func:`~minlqg_env.core.final_infos`.

    Parameters
    ----------
    params : MinLQGParams
    path : (n_steps + 1, n) array
        ``xbar(t_k)`` on the grid (:func:`mean_path_on_grid`).
    type_index, copies, n_steps : int
    action_bound : float
    """

    def __init__(
        self, params: MinLQGParams, path: np.ndarray, type_index: int, copies: int, n_steps: int, action_bound: float
    ) -> None:
        self.params = params
        self.type_index = type_index
        self.copies = positive_int("copies", copies)
        self.n_steps = n_steps
        self.action_bound = action_bound
        self.path = np.array(path, dtype=np.float64)
        self.path.setflags(write=False)
        self.render_mode = None  # for SB3's VecEnv, which asks every environment for it
        self.dynamics: PopulationDynamics = population_dynamics(single_type_game(params, type_index), copies, n_steps)
        self.layout = ObservationLayout.from_params(params)
        self._template = observation_template(self.layout, np.full(copies, type_index))
        self._noise = np.empty((copies, params.n))
        self.x: np.ndarray | None = None
        self.step_index = 0
        self._state_sum = np.zeros(copies)
        self._control_sum = np.zeros(copies)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """New initial states from ``rng``; the (copies, obs_dim) observations."""
        self.x = self.dynamics.sample_initial(rng)
        self.step_index = 0
        self._state_sum = np.zeros(self.copies)
        self._control_sum = np.zeros(self.copies)
        return self._observe(self.x, 0)

    def step(
        self, u: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """Advance by one step with the (copies, m) controls ``u`` (clipped to the action box).

        Returns ``(obs, rewards, terminated, infos)`` as :meth:`MinLQGEnv.step_arrays` does.
        """
        u = np.clip(u, -self.action_bound, self.action_bound)
        step = self.step_index + 1
        terminated = step == self.n_steps
        with np.errstate(over="ignore", invalid="ignore"):
            state_part, control_part = self.dynamics.running_cost_parts(self.x, self.path[step - 1], u)
            rewards = state_part + control_part
            rewards *= -self.dynamics.dt
            rng.standard_normal(out=self._noise)
            x = self.dynamics.step(self.x, u, self._noise)
            self._state_sum += state_part
            self._control_sum += control_part
            infos = final_infos(self.dynamics, x if terminated else None, self._state_sum, self._control_sum)
            if terminated:
                rewards -= infos["terminal_cost"]
            obs = self._observe(x, step)
        _check_finite(step, self.n_steps, obs, rewards, infos["cost"])
        self.x, self.step_index = x, step
        return obs, rewards, terminated, infos

    def _observe(self, x: np.ndarray, step: int) -> np.ndarray:
        return write_observations(self.layout, x, self.path[step], step / self.n_steps, self._template)


def _check_finite(step: int, n_steps: int, obs: np.ndarray, rewards: np.ndarray, cost: np.ndarray) -> None:
    """A FloatingPointError naming the step if the observations, rewards or episode costs are not finite."""
    with np.errstate(over="ignore"):  # a sum of huge finite entries may overflow: then each entry is checked
        total = float(np.add.reduce(obs, axis=None)) + float(np.add.reduce(rewards)) + float(np.add.reduce(cost))
    if math.isfinite(total) or all(np.all(np.isfinite(a)) for a in (obs, rewards, cost)):
        return
    raise FloatingPointError(
        f"the episode cannot continue at step {step} of {n_steps}: the states, rewards or costs are not finite "
        "(the game explodes over this horizon, or its parameters are too large); shorten the horizon or scale the "
        "game down, then call reset"
    )
