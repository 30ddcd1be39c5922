"""Normalised actions and observations: the one implementation every client uses.

Learning code works best with actions in [-1, 1] and observations of order one. This module holds
the two transformations, and PettingZoo wrappers that apply them:

* **Actions**: the space is ``Box(-1, 1, (m,), float32)`` (:func:`normalized_action_space`), and a
  normalised action ``a`` is the control ``u = a * action_bound`` (:func:`controls`; the
  environment then clips ``u`` to its box, so ``a`` outside [-1, 1] acts as ``clip(a, -1, 1)``).
* **Observations**: *fixed* factors derived from the game, :class:`ObservationScaling`:
  ``[x / state_scale, t / T, xbar / mean_scale, one-hot type]``. The states and the mean are
  unbounded, so a scaling that maps the space's bounds onto [0, 1] (PettingZoo's
  ``RescaleObservationV1``, SuperSuit's ``normalize_obs_v0``) does not apply: it needs finite
  bounds on every entry. This scaling needs none, and keeps the unbounded entries unbounded.
* **Rewards and infos** are left alone: the environment's rewards, and its infos with the unscaled
  costs.

>>> import minlqg_env
>>> from minlqg_env.wrappers import normalize
>>> par = normalize(minlqg_env.parallel_env(n_agents=10))   # a pettingzoo BaseParallelWrapper
>>> aec = normalize(minlqg_env.env(n_agents=10))            # an AEC env, normalised the same way

The SB3 ``VecEnv`` (:mod:`minlqg_env.integrations.sb3`), the TorchRL environment
(:mod:`minlqg_env.integrations.torchrl`), the RLlib adapter (:mod:`minlqg_env.integrations.rllib`) and
their saved-policy loaders take
:class:`ObservationScaling` (and its spaces) from here; the SB3 and TorchRL environments also
:func:`controls`. This module imports neither stable-baselines3 nor torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import aec_to_parallel, parallel_to_aec
from pettingzoo.utils.wrappers import BaseParallelWrapper

from minlqg_env.core import ObservationLayout
from minlqg_env.env import MinLQGEnv
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import flag, positive_int, real_number

__all__ = [
    "NormalizedParallelEnv",
    "ObservationScaling",
    "controls",
    "normalize",
    "normalized_action_space",
]


# ------------------------------------------------------------------------------- actions
def normalized_action_space(m: int) -> gymnasium.spaces.Box:
    """``Box(-1, 1, (m,), float32)``, the space of normalised actions."""
    return gymnasium.spaces.Box(-1.0, 1.0, shape=(positive_int("m", m),), dtype=np.float32)


def controls(actions: np.ndarray, action_bound: float) -> np.ndarray:
    """The controls ``u = a * action_bound`` of normalised actions ``a`` (any shape), float64.

    Not clipped here: the environment clips ``u`` to ``[-action_bound, action_bound]``, so an
    action outside [-1, 1] acts as ``clip(a, -1, 1)``.
    """
    return np.multiply(actions, action_bound, dtype=np.float64)


# -------------------------------------------------------------------- observation scaling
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
    observe_mean : bool
        Whether the policy sees ``xbar`` (default True). False multiplies its columns by 0: a
        policy of ``(t, x)`` and the type only, the input of a best response to a fixed mean path
        (:class:`minlqg_env.learning.rl.RLOracle`), which then cannot depend on ``xbar`` at all.
    """

    n: int
    k: int
    state_scale: float
    mean_scale: float | None = None
    observe_mean: bool = True

    def __post_init__(self) -> None:
        if self.mean_scale is None:
            object.__setattr__(self, "mean_scale", self.state_scale)
        for name in ("state_scale", "mean_scale"):
            object.__setattr__(self, name, real_number(name, getattr(self, name), positive=True))
        for name in ("n", "k"):
            object.__setattr__(self, name, positive_int(name, getattr(self, name)))
        object.__setattr__(self, "observe_mean", flag("observe_mean", self.observe_mean))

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

    @classmethod
    def resolve(cls, obs_scaling: ObservationScaling | Mapping | None, params: MinLQGParams) -> ObservationScaling:
        """``obs_scaling`` for the game ``params``: None (:meth:`from_params`), a scaling or its :meth:`to_dict`.

        Raises a ``TypeError`` for anything else and a ``ValueError`` if the scaling is for a game
        of another state dimension or number of types.
        """
        if obs_scaling is None:
            return cls.from_params(params)
        if isinstance(obs_scaling, Mapping):
            obs_scaling = cls.from_dict(obs_scaling)
        elif not isinstance(obs_scaling, ObservationScaling):
            raise TypeError(
                f"obs_scaling must be an ObservationScaling, its to_dict(), or None, got {type(obs_scaling).__name__}"
            )
        obs_scaling.require_game(params)
        return obs_scaling

    def require_game(self, params: MinLQGParams | None) -> None:
        """A ``ValueError`` unless this scaling fits the game ``params`` (same n and k); None passes."""
        if params is not None and (self.n, self.k) != (params.n, params.k):
            raise ValueError(
                f"obs_scaling is for a game with (n, k) = ({self.n}, {self.k}), "
                f"but this game has ({params.n}, {params.k})"
            )

    @property
    def layout(self) -> ObservationLayout:
        return ObservationLayout(n=self.n, k=self.k)

    @property
    def multipliers(self) -> np.ndarray:
        """The (obs_dim,) float32 factors that multiply a raw observation."""
        layout = self.layout
        mult = np.ones(layout.dim, dtype=np.float32)
        mult[layout.state] = 1.0 / self.state_scale
        mult[layout.mean] = 1.0 / self.mean_scale if self.observe_mean else 0.0
        return mult

    def observation_space(self) -> gymnasium.spaces.Box:
        """The space of scaled observations: the environment's bounds times :attr:`multipliers`.

        The states and the mean stay unbounded; ``t/T`` and the one-hot type stay in [0, 1].
        """
        raw, mult = self.layout.observation_space(), self.multipliers
        with np.errstate(invalid="ignore"):  # inf * 0 where the mean is not observed
            low, high = raw.low * mult, raw.high * mult
        if not self.observe_mean:  # the columns are always 0
            low[self.layout.mean] = high[self.layout.mean] = 0.0
        return gymnasium.spaces.Box(low, high, dtype=np.float32)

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
        """``n, k, state_scale, mean_scale``, and ``observe_mean`` when it is False."""
        out = {"n": self.n, "k": self.k, "state_scale": self.state_scale, "mean_scale": self.mean_scale}
        if not self.observe_mean:
            out["observe_mean"] = False
        return out

    @classmethod
    def from_dict(cls, d: Any) -> ObservationScaling:
        """Inverse of :meth:`to_dict`: a dict with the keys ``n, k, state_scale, mean_scale`` (and ``observe_mean``)."""
        fields = ("n", "k", "state_scale", "mean_scale")
        if not isinstance(d, Mapping) or not set(fields) <= set(d) <= {*fields, "observe_mean"}:
            got = sorted(d) if isinstance(d, Mapping) else type(d).__name__
            raise ValueError(
                f"an observation scaling must be a dict with the keys {list(fields)} (and optionally "
                f"'observe_mean'), got {got}"
            )
        return cls(**{key: d[key] for key in d})


# ------------------------------------------------------------------- PettingZoo wrappers
class NormalizedParallelEnv(BaseParallelWrapper):
    """A Min-LQG ``ParallelEnv`` with normalised actions and scaled observations (module docstring).

    Parameters
    ----------
    env : ParallelEnv
        :class:`MinLQGEnv`, or a PettingZoo wrapper of it (``env.unwrapped`` is a MinLQGEnv).
    obs_scaling : ObservationScaling or its ``to_dict()``, optional
        Default :meth:`ObservationScaling.from_params` of the environment's game.

    Every agent's action space is ``Box(-1, 1, (m,))`` and its observation space
    :meth:`ObservationScaling.observation_space`; rewards, terminations, truncations, infos,
    ``state()`` and ``render()`` are the wrapped environment's. Actions are checked by the wrapped
    environment (its messages); ``step({})`` after the end returns its five empty dicts.
    """

    def __init__(self, env: ParallelEnv, obs_scaling: ObservationScaling | Mapping | None = None) -> None:
        base = getattr(env, "unwrapped", None)
        if not isinstance(env, ParallelEnv) or not isinstance(base, MinLQGEnv):
            raise TypeError(
                f"env must be a Min-LQG ParallelEnv (a MinLQGEnv or a wrapper of one), got {type(env).__name__}"
            )
        super().__init__(env)
        self.obs_scaling = ObservationScaling.resolve(obs_scaling, base.params)
        self.action_bound: float = base.action_bound
        self._multipliers = self.obs_scaling.multipliers
        self._observation_space = self.obs_scaling.observation_space()
        self._action_space = normalized_action_space(base.params.m)

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The (shared) space of scaled observations."""
        self.env.observation_space(agent)  # the wrapped env rejects an unknown agent
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The (shared) space of normalised actions, ``Box(-1, 1, (m,))``."""
        self.env.action_space(agent)
        return self._action_space

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._scaled(obs), infos

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        obs, rewards, terminations, truncations, infos = self.env.step(self._controls(actions))
        return self._scaled(obs), rewards, terminations, truncations, infos

    def _scaled(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Scaled observations, one (N, dim) product for all agents."""
        if not obs:
            return {}
        agents = list(obs)
        scaled = np.stack([obs[a] for a in agents]) * self._multipliers
        return dict(zip(agents, scaled, strict=True))

    def _controls(self, actions: Any) -> Any:
        """``{agent: a * action_bound}``; anything that is not a dict of real arrays is passed on as it is.

        The wrapped environment then rejects it with its own message (naming the agents), as it
        rejects missing or unknown agents; an empty dict is passed on too (the end of an episode).
        """
        if not isinstance(actions, Mapping) or not actions:
            return actions
        agents = list(actions)
        try:
            values = np.asarray([actions[a] for a in agents])
        except (TypeError, ValueError):  # ragged
            return actions
        if values.dtype.kind not in "iuf":
            return actions
        return dict(zip(agents, controls(values, self.action_bound), strict=True))

    def __str__(self) -> str:
        return f"NormalizedParallelEnv<{self.env!s}>"


def normalize(env: ParallelEnv | AECEnv, obs_scaling: ObservationScaling | Mapping | None = None) -> Any:
    """The Min-LQG environment ``env`` with normalised actions and scaled observations.

    A ``ParallelEnv`` gives a :class:`NormalizedParallelEnv`; an AEC env gives an AEC env (the
    normalised parallel env converted by PettingZoo's ``parallel_to_aec``, in its
    ``OrderEnforcingWrapper``: PettingZoo's ``api_test`` passes on it). ``obs_scaling`` as in
    :class:`NormalizedParallelEnv`.
    """
    if isinstance(env, AECEnv):
        return parallel_to_aec(NormalizedParallelEnv(aec_to_parallel(env), obs_scaling))
    return NormalizedParallelEnv(env, obs_scaling)
