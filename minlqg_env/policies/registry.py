"""Reference population policies for the Min-LQG game, all with SB3's ``predict`` protocol.

``predict(observation (N, obs_dim), state=None, episode_start=None, deterministic=True)
-> (actions (N, m), state)`` in the environment's raw observation layout and action units:

* :class:`MFGExpert` -- the exact mean-field equilibrium policy;
* :class:`LQRCommit` -- commit at t = 0 to the cheapest single-destination LQG problem;
* :class:`GreedyLQR` -- re-choose the cheapest one at every step (no risk term);
* :class:`ZeroControl`, :class:`RandomPolicy` -- model-free reference points;
* :class:`SB3Policy` -- a saved stable-baselines3 model (imported on first use: needs torch).
* :class:`TorchRLPolicy` -- a TorchRL / BenchMARL policy module (imported on first use: needs torchrl).
"""

from baselines.lqr import GreedyLQR, LQRCommit
from baselines.mfg_expert import MFGExpert
from baselines.simple import RandomPolicy, ZeroControl
from minlqg_env.policy import ObservationPolicy, Policy

__all__ = [
    "BASELINES",
    "GreedyLQR",
    "LQRCommit",
    "MFGExpert",
    "ObservationPolicy",
    "Policy",
    "RandomPolicy",
    "SB3Policy",
    "TorchRLPolicy",
    "ZeroControl",
    "all_baselines",
    "make_baseline",
]

BASELINES = {
    "mfg-expert": MFGExpert,
    "lqr-commit": LQRCommit,
    "greedy-lqr": GreedyLQR,
    "zero": ZeroControl,
    "random": RandomPolicy,
}
"""The baselines by command-line name."""


def make_baseline(name: str, params, **kwargs):
    """The baseline called ``name`` (a key of :data:`BASELINES`) for the game ``params``."""
    try:
        cls = BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(BASELINES)}") from None
    return cls(params, **kwargs)


def all_baselines(params) -> dict:
    """Every baseline for ``params``, keyed by name, sharing one solved equilibrium."""
    expert = MFGExpert(params)
    eq = expert.equilibrium
    return {
        "mfg-expert": expert,
        "lqr-commit": LQRCommit(params, equilibrium=eq),
        "greedy-lqr": GreedyLQR(params, equilibrium=eq),
        "zero": ZeroControl(params),
        "random": RandomPolicy(params),
    }


def __getattr__(name: str):
    if name == "SB3Policy":
        from baselines.sb3_policy import SB3Policy

        return SB3Policy
    if name == "RLlibPolicy":  # needs ray[rllib]: see minlqg_env.rllib
        from baselines.rllib_policy import RLlibPolicy

        return RLlibPolicy
    if name == "TorchRLPolicy":  # needs torchrl: see minlqg_env.torchrl
        from baselines.torchrl_policy import TorchRLPolicy

        return TorchRLPolicy
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")
