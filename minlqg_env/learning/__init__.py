"""Learning the Min-LQG equilibrium by playing: fictitious play with exact or RL best responses.

>>> from minlqg_env import learning, preset
>>> result = learning.fictitious_play(preset("paper-q10"), iterations=30, progress=False)  # doctest: +SKIP
>>> result.history[-1]["exploitability"], result.policy                                    # doctest: +SKIP

* :mod:`.fictitious_play` -- :class:`FictitiousPlay` (``iteration()``, ``get_policy()``) and the
  convenience :func:`fictitious_play`, returning a :class:`LearningResult`;
* :mod:`.oracles` -- best-response oracles (``"exact"``, ``"ppo"``, ``"sac"``, ``"td3"``, or any
  callable) and their paired gap to the exact best response;
* :mod:`minlqg_env.policies` -- the population policies (best responses, mixtures), saved and
  loaded (re-exported here);
* :mod:`.vec_env` -- :class:`~.vec_env.BestResponseVecEnv`, many learners against one mean path as
  an SB3 ``VecEnv`` (imports stable-baselines3; not imported here);
* ``python -m minlqg_env.learning`` / ``minlqg-learn`` -- the command line
  (:mod:`minlqg_env.commands.learning`).

Importing this package imports neither torch nor stable-baselines3 nor matplotlib.
"""

from minlqg_env.learning.fictitious_play import (
    HISTORY_KEYS,
    SCHEMES,
    FictitiousPlay,
    LearningResult,
    fictitious_play,
    initial_policy,
)
from minlqg_env.learning.oracles import ORACLES, exact_oracle, mean_field_costs, oracle_gap
from minlqg_env.policies import (
    BestResponsePolicy,
    DestinationPolicy,
    MixturePolicy,
    ZeroPolicy,
    load_policy,
    stratified_assignment,
)

__all__ = [
    "HISTORY_KEYS",
    "ORACLES",
    "SCHEMES",
    "BestResponsePolicy",
    "DestinationPolicy",
    "FictitiousPlay",
    "LearningResult",
    "MixturePolicy",
    "ZeroPolicy",
    "exact_oracle",
    "fictitious_play",
    "initial_policy",
    "load_policy",
    "mean_field_costs",
    "oracle_gap",
    "stratified_assignment",
]
