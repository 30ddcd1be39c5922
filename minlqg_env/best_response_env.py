"""One agent against a population: the Min-LQG best-response problem as a Gymnasium environment.

``BestResponseEnv`` is the single-agent problem behind the exploitability and behind learning the
equilibrium: one *learner* of type ``type_index`` plays the Min-LQG game `(agents_dyn)`,
`(agents_cost)` against

* **the mean-field limit** -- an exogenous mean path ``xbar(t)`` that the learner cannot move: a
  callable ``t -> (n,)``, an array ``(n_steps + 1, n)`` on the grid ``t_k = k T / n_steps``, a CDM
  ``Lambda`` (k x l; the path ``xbar^Lambda`` of `(eq: x-lambda def)`), or ``"equilibrium"`` (the
  default: ``xbar^Lambda`` of :func:`minlqg_env.mfg.solve_equilibrium`). The best response to it
  is :func:`minlqg_env.mfg.best_response`, with value ``V(0, x_0)`` `(sol_hjb)`;
* **a finite population** -- a policy with the ``predict`` protocol played by the N - 1 other
  agents of an N-agent :class:`~minlqg_env.env.MinLQGEnv` (``n_agents = N``). The empirical mean
  includes the learner, whose own state moves it by 1/N: the deviation game behind ε-Nash
  (Theorem `epsilon-Nash`).

Observation, reward, cost accounting, exact discretisation, termination at T and the final info
are those of the PettingZoo environment, from the same code (:mod:`minlqg_env.dynamics`,
:func:`minlqg_env.core.write_observations`, :func:`minlqg_env.core.final_infos`): the observation is
``[x, t/T, xbar, one-hot type]`` in the game's :class:`~minlqg_env.core.ObservationLayout`, so a
policy trained here plays in :class:`~minlqg_env.env.MinLQGEnv` unchanged.

>>> import gymnasium, minlqg_env
>>> env = gymnasium.make("minlqg/BestResponse-v0")          # against the equilibrium path
>>> obs, info = env.reset(seed=0)

The mean-field limit is :class:`minlqg_env.mean_field.MeanFieldAgents` with one learner. For
training, :class:`minlqg_env.integrations.sb3.BestResponseVecEnv` holds many independent
learners against one mean path as an SB3 ``VecEnv`` (one numpy expression per step).

This module imports neither torch nor matplotlib; the solver is imported only when a mean-field
population is converted to its path (:func:`~minlqg_env.mean_field.mean_path_on_grid`).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from minlqg_env.core import (
    ObservationLayout,
    action_space,
    checked_arguments,
    checked_type_index,
    final_infos,
    info_dicts,
)
from minlqg_env.dynamics import PopulationDynamics
from minlqg_env.env import MinLQGEnv
from minlqg_env.mean_field import MeanFieldAgents, mean_path_on_grid, single_type_game
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import action_array

__all__ = ["ENV_ID", "BestResponseEnv", "MeanFieldAgents", "mean_path_on_grid", "single_type_game"]

ENV_ID = "minlqg/BestResponse-v0"
"""The id under which :class:`BestResponseEnv` is registered in Gymnasium."""

# MeanFieldAgents, mean_path_on_grid and single_type_game live in minlqg_env.mean_field; they stay
# importable from here.


# ------------------------------------------------------------------ a finite population
class _FinitePopulation:
    """The learner as one agent of an N-agent :class:`MinLQGEnv` whose other agents play ``policy``.

    The learner is the first agent of its type (``env.type_slices``); the population's policy
    gets the observations of all N agents (its actions for the learner's row are replaced).
    """

    def __init__(self, env: MinLQGEnv, policy: Any, type_index: int) -> None:
        rows = env.dynamics.type_slices[type_index]
        if rows.stop <= rows.start:
            raise ValueError(
                f"n_agents = {env.n_agents} gives no agent of type {type_index} (type counts "
                f"{env.params.type_counts(env.n_agents).tolist()}); use more agents"
            )
        self.env, self.policy, self.learner = env, policy, rows.start
        self._obs: np.ndarray | None = None
        self._state: Any = None

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.env.np_random = rng  # the learner's generator drives the whole population
        self._obs = self.env.reset_arrays()
        self._state = None
        if hasattr(self.policy, "reset_seed"):
            self.policy.reset_seed()
        return self._obs[self.learner : self.learner + 1].copy()  # not a view: the policy reads self._obs

    def step(self, u: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, bool, dict]:
        env = self.env
        start = np.full(env.n_agents, env.step_index == 0)
        out = self.policy.predict(self._obs, state=self._state, episode_start=start, deterministic=True)
        if not (isinstance(out, tuple) and len(out) == 2):
            raise ValueError(f"population: predict must return (actions, state), got {type(out).__name__}")
        actions = action_array(out[0], env.n_agents, env.params.m, who="population: predict returned actions").copy()
        self._state = out[1]
        actions[self.learner] = u[0]
        obs, rewards, terminated, infos = env.step_arrays(actions)
        self._obs = obs
        i = slice(self.learner, self.learner + 1)
        return obs[i].copy(), rewards[i], terminated, {key: value[i] for key, value in infos.items()}


# -------------------------------------------------------------------------- the Gym env
def _scalar_info(infos: dict[str, np.ndarray]) -> dict[str, Any]:
    """Row 0 of the array infos as Python scalars (the PettingZoo dict API's per-agent info)."""
    return info_dicts({key: value[:1] for key, value in infos.items()})[0]


class BestResponseEnv(gymnasium.Env):
    r"""One Min-LQG agent against a population, as a ``gymnasium.Env`` (see the module docstring).

    ## Spaces, rewards, episode end

    As for one agent of :class:`~minlqg_env.env.MinLQGEnv`: the observation
    ``[x, t/T, xbar, one-hot type (k > 1)]`` (float32, the game's ``ObservationLayout``), where
    ``xbar`` is the exogenous path ``xbar(t_k)`` (mean field) or the empirical mean of all N
    agents, learner included (finite population); the action ``Box(-action_bound, action_bound,
    (m,))``, clipped; the reward ``-dt (||x - xbar||^2_Q + ||u||^2_R)`` at the start of each step
    minus the terminal cost ``min_j ||x(T) - p_j||^2_M`` at the last, so the return is exactly
    ``-J`` under the environment's left-point quadrature. After ``n_steps`` steps the episode is
    *terminated* at T (never truncated). The info (Python scalars) has the keys of the PettingZoo
    environment's at reset and at every step, :data:`minlqg_env.env.INFO_KEYS`: ``destination``
    (-1 until the last step, then the chosen cell), ``state_cost``, ``control_cost``,
    ``terminal_cost`` (0 until the last step) and ``cost`` (minus the return so far; ``J`` at the end).

    ## Arguments

    ``BestResponseEnv(params=None, population="equilibrium", n_agents=None, n_steps=100,
    type_index=0, action_bound=None, render_mode=None)``

    * ``params``: the game (default the paper's Section V game);
    * ``population``: the mean-field limit (``"equilibrium"``, a callable path, an
      (n_steps + 1, n) path on the grid, a (k, l) CDM) or a ``predict`` policy of the others;
    * ``n_agents``: N for a policy population (default 100); not allowed for a mean path;
    * ``n_steps``: steps per episode, ``dt = T / n_steps``;
    * ``type_index``: the learner's type;
    * ``action_bound``: default :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`;
    * ``render_mode``: ``"rgb_array"`` / ``"human"`` (needs matplotlib).

    Seeding: ``reset(seed=...)`` seeds ``env.np_random``, which draws the initial states and the
    noise of the learner and, for a finite population, of every agent.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        params: MinLQGParams | None = None,
        population: Any = "equilibrium",
        n_agents: int | None = None,
        n_steps: int = 100,
        type_index: int = 0,
        action_bound: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        finite = callable(getattr(population, "predict", None))
        if n_agents is not None and not finite:
            raise ValueError(
                "n_agents is the size of a finite population: give it only with a predict policy as population "
                f"(a mean path has no agents to count), got n_agents={n_agents!r}"
            )
        N = 100 if n_agents is None else n_agents
        params, N, n_steps, bound = checked_arguments(params, N, n_steps, action_bound, render_mode)
        self.params, self.n_steps, self.action_bound, self.render_mode = params, n_steps, bound, render_mode
        self.type_index = checked_type_index(params, type_index)
        self.dt = params.horizon / n_steps
        self.layout = ObservationLayout.from_params(params)
        self.observation_space = self.layout.observation_space()
        self.action_space = action_space(bound, params.m)
        if finite:
            self.n_agents: int | None = N
            self.mean_path: np.ndarray | None = None
            inner = MinLQGEnv(params, n_agents=N, n_steps=n_steps, action_bound=bound, render_mode=render_mode)
            self._core: Any = _FinitePopulation(inner, population, self.type_index)
        else:
            self.n_agents = None
            self.mean_path = mean_path_on_grid(population, params, n_steps)
            self._core = MeanFieldAgents(params, self.mean_path, self.type_index, 1, n_steps, bound)
        self.population = population.copy() if isinstance(population, np.ndarray) else population  # not the caller's
        self._needs_reset = True
        self._history: list[np.ndarray] = []
        self._human_fig: Any = None

    @property
    def x(self) -> np.ndarray | None:
        """The learner's state, (n,) (None before the first reset)."""
        core = self._core
        if isinstance(core, MeanFieldAgents):
            return None if core.x is None else core.x[0].copy()
        return None if core.env.x is None else core.env.x[core.learner].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        obs = self._core.reset(self.np_random)
        self._needs_reset = False
        self._history = [self._frame()] if self.render_mode is not None else []
        if self.render_mode == "human":
            self.render()
        return obs[0], self._reset_info()

    def _reset_info(self) -> dict[str, Any]:
        """The info at reset: the keys of every step's info, nothing chosen or paid yet."""
        zeros = np.zeros(1)
        return _scalar_info(final_infos(self._core_dynamics(), None, zeros, zeros))

    def _core_dynamics(self) -> PopulationDynamics:
        core = self._core
        return core.dynamics if isinstance(core, MeanFieldAgents) else core.env.dynamics

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._needs_reset:
            raise RuntimeError("Call reset before step (the episode ended at T, or was never started).")
        u = action_array(np.reshape(action, (1, -1)) if np.ndim(action) else [action], 1, self.params.m, who="action")
        try:
            obs, rewards, terminated, infos = self._core.step(u, self.np_random)
        except FloatingPointError:
            self._needs_reset = True
            raise
        self._needs_reset = terminated
        if self.render_mode is not None:
            self._history.append(self._frame())
        if self.render_mode == "human":
            self.render()
        return obs[0], float(rewards[0]), bool(terminated), False, _scalar_info(infos)

    # ----------------------------------------------------------------------- render
    def _frame(self) -> np.ndarray | None:
        """``[x, xbar(t)]`` of the mean-field learner now (for render); None for a finite population."""
        core = self._core
        if not isinstance(core, MeanFieldAgents) or self.render_mode is None:
            return None
        return np.concatenate([core.x[0], core.path[core.step_index]])

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an image of the learner's path against the mean path so far; ``"human"``: show it.

        With a finite population, the picture of the whole population (:meth:`MinLQGEnv.render`).
        """
        if self.render_mode is None:
            gymnasium.logger.warn('Calling render without a render mode; set render_mode="rgb_array" or "human".')
            return None
        if isinstance(self._core, _FinitePopulation):
            return self._core.env.render()
        if not self._history:
            raise RuntimeError("Call reset before using render method.")
        return self._render_mean_field()

    def _render_mean_field(self) -> np.ndarray | None:
        from minlqg_env.plots.environment import draw_population

        n = self.params.n
        frames = np.stack(self._history)  # (steps so far + 1, 2n)
        times = self.dt * np.arange(frames.shape[0])
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            if self._human_fig is None or not plt.fignum_exists(self._human_fig.number):
                self._human_fig = plt.figure(figsize=(6.4, 4.8), dpi=80)
            fig = self._human_fig
            fig.clear()
        else:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(6.4, 4.8), dpi=80)
        draw_population(
            fig,
            self.params,
            frames[:, None, :n],
            frames[:, n:],
            times,
            np.array([self.type_index]),
            n_agents=1,
            time=float(times[-1]),
        )
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            fig.canvas.draw_idle()
            plt.pause(1.0 / self.metadata["render_fps"])
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Close the ``"human"`` window, if any."""
        if isinstance(self._core, _FinitePopulation):
            self._core.env.close()
        if self._human_fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._human_fig)
            self._human_fig = None


def _register() -> None:
    """Register ``minlqg/BestResponse-v0`` in Gymnasium's registry, once."""
    if ENV_ID not in gymnasium.envs.registry:
        gymnasium.register(ENV_ID, entry_point="minlqg_env.best_response_env:BestResponseEnv")


_register()
