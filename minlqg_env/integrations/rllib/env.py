"""The Min-LQG game as an RLlib ``MultiAgentEnv`` (the shared-policy PPO configuration is in :mod:`.config`).

>>> from minlqg_env.integrations import rllib         # imports ray (``import minlqg_env`` does not)
>>> config = rllib.ppo_config(n_agents=64, n_steps=50, seed=0)
>>> algo = config.build_algo()
>>> result = algo.train()                              # one PPO iteration
>>> path = algo.save_to_path("runs/rllib-ppo")         # -> rllib.RLlibPolicy.load(path)

:class:`MinLQGMultiAgentEnv` is RLlib's view of one population (RLlib 2.61's new API stack,
``MultiAgentEnvRunner``): every agent ``agent_i`` is one RLlib agent, all of them act at every
step, and all of them terminate together at ``t = T``. It runs the environment's batched array
path (:meth:`minlqg_env.env.MinLQGEnv.step_arrays`) and shows RLlib what
:class:`minlqg_env.integrations.sb3.MinLQGVecEnv` shows stable-baselines3:

* actions ``a`` in the normalised box ``[-1, 1]^m``; the control applied is ``u = a * action_bound``
  (RLlib clips its actions to that box before they reach the environment);
* observations with the fixed scaling ``[x / state_scale, t / T, xbar / mean_scale, one-hot type]``
  of :class:`minlqg_env.wrappers.ObservationScaling` (default :meth:`ObservationScaling.from_params`);
* rewards ``reward_scale * r_i`` with ``r_i`` the environment's reward (so ``-sum_k r_i / reward_scale``
  is agent i's realised cost ``J_i`` of `(agents_cost)`); ``reward_scale`` defaults to
  :data:`DEFAULT_REWARD_SCALE` = 10^-3 in :func:`env_config` and :func:`ppo_config` alike, so a
  return is minus the cost in thousands of cost units;
* infos: the environment's own per-agent infos at reset and at every step (fresh dicts with the
  keys :data:`minlqg_env.env.INFO_KEYS`, unscaled: ``destination`` -1 and ``terminal_cost`` 0
  before the last step, ``cost`` the cost paid so far, ``J_i`` at the end).

:func:`register` registers it with Ray Tune under :data:`ENV_NAME` (so ``PPOConfig().environment(
ENV_NAME, env_config=env_config(...))`` works on every env runner), and :func:`ppo_config` builds a
PPO configuration with ONE policy, :data:`POLICY_ID`, shared by all agents (parameter sharing, as
in ``train.py``). A checkpoint of it is scored like an SB3 run with
``RLlibPolicy.load(path)`` and :func:`minlqg_env.evaluation.evaluate`.

Notes
-----
RLlib keeps per-agent Python dicts at every step, so it is far slower than the SB3 path per agent
step; use a few dozen agents per population (the mean-field behaviour shows at moderate N).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv
from ray.tune.registry import register_env

from minlqg_env.core import final_infos, info_dicts
from minlqg_env.env import MinLQGEnv
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import action_array, real_number
from minlqg_env.wrappers import ObservationScaling, normalized_action_space

__all__ = [
    "DEFAULT_REWARD_SCALE",
    "ENV_CONFIG_KEYS",
    "ENV_NAME",
    "MinLQGMultiAgentEnv",
    "env_config",
    "make_env",
    "register",
]

ENV_NAME = "minlqg_v0"
"""The name under which :func:`register` registers :class:`MinLQGMultiAgentEnv` with Ray Tune."""

DEFAULT_REWARD_SCALE = 1e-3
"""The default reward multiplier of :func:`env_config` and of :func:`~.config.ppo_config` (one default).

The unit: RLlib sees ``reward_scale * r_i``, with ``r_i`` the environment's reward in the game's
cost units, so with the default an agent's episode return is minus its realised cost ``J_i`` in
thousands (a return of -2.1 is ``J_i = 2 100``). The paper's game costs about 2 x 10^3 per agent at
the equilibrium (1.6 x 10^4 with zero control, about 10^4 for uniform random actions), and RLlib's
episode return sums the agents' (about -6 x 10^5 for 64 random agents, unscaled), so raw returns
would saturate RLlib's value-loss clip (``vf_clip_param = 10``); scaled by 10^-3 they are O(1).
(``train.py`` normalises rewards with VecNormalize instead; RLlib's new API stack has no reward
normaliser.) The infos stay unscaled.
"""

ENV_CONFIG_KEYS = ("params", "n_agents", "n_steps", "action_bound", "obs_scaling", "reward_scale")
"""The keys of an ``env_config`` (see :func:`env_config`)."""


# ---------------------------------------------------------------------- configuration
def env_config(
    params: MinLQGParams | Mapping | None = None,
    n_agents: int = 64,
    n_steps: int = 50,
    *,
    action_bound: float | None = None,
    obs_scaling: ObservationScaling | Mapping | None = None,
    reward_scale: float = DEFAULT_REWARD_SCALE,
) -> dict[str, Any]:
    """A checked, JSON-safe ``env_config`` for :class:`MinLQGMultiAgentEnv`.

    Parameters
    ----------
    params : MinLQGParams or its ``to_dict()``, optional
        The game (default: the paper's Section V game).
    n_agents, n_steps : int
        Agents per population and steps per episode (``dt = T / n_steps``).
    action_bound : float, optional
        The environment's action bound (default :data:`minlqg_env.env.DEFAULT_ACTION_BOUND`);
        a normalised action ``a`` in [-1, 1] is the control ``a * action_bound``.
    obs_scaling : ObservationScaling or its ``to_dict()``, optional
        Default :meth:`ObservationScaling.from_params`.
    reward_scale : float
        Positive multiplier of the rewards, default :data:`DEFAULT_REWARD_SCALE` = 10^-3 (the
        default of :func:`~.config.ppo_config` too): returns are then minus the cost in thousands
        of the game's cost units (``J_i = -1000 x return``); pass 1.0 for returns in cost units.

    Returns
    -------
    dict
        With the keys :data:`ENV_CONFIG_KEYS`; ``params`` and ``obs_scaling`` as dicts.
    """
    if params is None:
        params = MinLQGParams.paper()
    elif isinstance(params, Mapping):
        params = MinLQGParams.from_dict(dict(params))
    elif not isinstance(params, MinLQGParams):
        raise TypeError(f"params must be a MinLQGParams, its to_dict(), or None, got {type(params).__name__}")
    env = MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound)  # checks them
    obs_scaling = ObservationScaling.resolve(obs_scaling, params)
    return {
        "params": params.to_dict(),
        "n_agents": env.n_agents,
        "n_steps": env.n_steps,
        "action_bound": env.action_bound,
        "obs_scaling": obs_scaling.to_dict(),
        "reward_scale": real_number("reward_scale", reward_scale, positive=True),
    }


def _checked_env_config(config: Mapping | None) -> dict[str, Any]:
    """:func:`env_config` of a (possibly partial) mapping, e.g. RLlib's ``EnvContext``."""
    config = {} if config is None else config
    if not isinstance(config, Mapping):
        raise TypeError(f"env_config must be a mapping (dict or RLlib EnvContext), got {type(config).__name__}")
    unknown = sorted(set(config) - set(ENV_CONFIG_KEYS))
    if unknown:
        raise ValueError(f"unknown env_config keys {unknown}; allowed: {list(ENV_CONFIG_KEYS)}")
    return env_config(**dict(config))


# ------------------------------------------------------------------------ environment
class MinLQGMultiAgentEnv(MultiAgentEnv):
    """One Min-LQG population as an RLlib ``MultiAgentEnv`` (see the module docstring).

    Parameters
    ----------
    config : mapping, optional
        An ``env_config`` (any subset of :data:`ENV_CONFIG_KEYS`, see :func:`env_config`); RLlib
        passes its ``EnvContext`` here.

    Attributes
    ----------
    env : MinLQGEnv
        The underlying PettingZoo environment (run through its batched array path).
    config : dict
        The complete, checked ``env_config``.
    obs_scaling : ObservationScaling
    action_bound, reward_scale : float
    """

    metadata = {"render_modes": []}

    def __init__(self, config: Mapping | None = None) -> None:
        super().__init__()
        self.config = _checked_env_config(config)
        c = self.config
        self.params = MinLQGParams.from_dict(c["params"])
        self.env = MinLQGEnv(self.params, n_agents=c["n_agents"], n_steps=c["n_steps"], action_bound=c["action_bound"])
        self.n_agents, self.n_steps, self.action_bound = self.env.n_agents, self.env.n_steps, self.env.action_bound
        self.obs_scaling = ObservationScaling.from_dict(c["obs_scaling"])
        self.reward_scale = float(c["reward_scale"])
        self._obs_mult = self.obs_scaling.multipliers

        obs_space = self.obs_scaling.observation_space()
        act_space = normalized_action_space(self.params.m)
        self.possible_agents = list(self.env.possible_agents)
        self.agents = []
        self.observation_spaces = dict.fromkeys(self.possible_agents, obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, act_space)
        self._all_false = dict.fromkeys(self.possible_agents, False)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode: the scaled observations of all agents and the environment's reset infos.

        Every agent's info is a fresh dict with the keys :data:`minlqg_env.env.INFO_KEYS`,
        ``destination = -1`` and zero costs, as :meth:`MinLQGEnv.reset` returns.
        """
        obs = self.env.reset_arrays(seed=seed, options=options)
        self.agents = self.possible_agents[:]
        zeros = np.zeros(self.n_agents)
        return self._observations(obs), self._infos(final_infos(self.env.dynamics, None, zeros, zeros))

    def step(self, action_dict: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Advance all agents: ``action_dict`` maps every agent to its action in [-1, 1]^m.

        Returns RLlib's five dicts; ``terminateds["__all__"]`` is True at ``t = T``. Every agent's
        info is the environment's, at every step (:func:`minlqg_env.env.final_infos`):
        ``destination`` (-1 before the last step), ``state_cost``, ``control_cost``,
        ``terminal_cost`` (0 before the last step) and ``cost``, unscaled (the cost paid so far;
        the realised ``J_i`` at the last step).
        """
        if not self.agents:
            raise RuntimeError("call reset() before step() (the episode is over or not started)")
        actions = self._actions(action_dict)
        obs, rewards, terminated, env_info = self.env.step_arrays(actions)
        agents = self.possible_agents
        reward_d = dict(zip(agents, (rewards * self.reward_scale).tolist(), strict=True))
        terminated_d = dict.fromkeys(agents, bool(terminated))
        terminated_d["__all__"] = bool(terminated)
        truncated_d = dict(self._all_false, __all__=False)
        if terminated:
            self.agents = []
        return self._observations(obs), reward_d, terminated_d, truncated_d, self._infos(env_info)

    def _infos(self, env_info: Mapping[str, np.ndarray]) -> dict[str, dict]:
        """``{agent: info}``: one fresh dict per agent of the environment's (N,) info arrays."""
        return dict(zip(self.possible_agents, info_dicts(env_info), strict=True))

    def _observations(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        scaled = obs * self._obs_mult
        return dict(zip(self.possible_agents, scaled, strict=True))

    def _actions(self, action_dict: Mapping[str, Any]) -> np.ndarray:
        """The (N, m) controls ``clip(a, -1, 1) * action_bound`` for an action of every agent."""
        if not isinstance(action_dict, Mapping):
            raise TypeError(f"actions must be a dict mapping agent ids to actions, got {type(action_dict).__name__}")
        if len(action_dict) != self.n_agents or not all(a in action_dict for a in self.possible_agents):
            missing = [a for a in self.possible_agents if a not in action_dict][:5]
            unknown = [a for a in action_dict if a not in self.observation_spaces][:5]
            raise ValueError(
                f"actions must hold one action for each of the {self.n_agents} agents; "
                f"missing (first 5): {missing}, unknown (first 5): {unknown}"
            )
        stacked = [action_dict[agent] for agent in self.possible_agents]
        a = action_array(stacked, self.n_agents, self.params.m, who="actions")
        return np.clip(a, -1.0, 1.0) * self.action_bound

    def close(self) -> None:
        self.env.close()


def make_env(config: Mapping | None = None) -> MinLQGMultiAgentEnv:
    """The environment creator registered by :func:`register`: ``MinLQGMultiAgentEnv(config)``."""
    return MinLQGMultiAgentEnv(config)


def register(name: str = ENV_NAME) -> str:
    """Register :class:`MinLQGMultiAgentEnv` with Ray Tune (``ray.tune.registry.register_env``).

    Idempotent. Returns ``name``, for ``AlgorithmConfig.environment(name, env_config=...)``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    register_env(name, make_env)
    return name
