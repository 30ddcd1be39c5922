"""What the TorchRL policy loader needs from a BenchMARL experiment.

:class:`~minlqg_env.integrations.torchrl.TorchRLPolicy` rebuilds experiments with BenchMARL's
``Experiment`` (re-exported here) and asks :func:`independent_agents` whether their actors may
score a population of any size.
"""

from __future__ import annotations

from typing import Any

from benchmarl.experiment import Experiment
from benchmarl.models import Mlp
from benchmarl.models.common import Model

__all__ = ["Experiment", "independent_agents"]


def independent_agents(experiment: Any) -> bool:
    """Whether the experiment's actors are decentralised with parameters shared by the group.

    Parameters
    ----------
    experiment : benchmarl.experiment.Experiment
        A BenchMARL experiment (its ``config`` and ``policy`` are read).

    Returns
    -------
    bool
        True when every model of the policy is a shared-parameter, decentralised MLP.
    """
    if not getattr(experiment.config, "share_policy_params", False):
        return False
    models = [m for m in experiment.policy.modules() if isinstance(m, Model)]
    # Only MLPs are known to act on each agent's own input (GNNs and deep sets mix the agents).
    return bool(models) and all(isinstance(m, Mlp) and m.share_params and not m.centralised for m in models)
