"""Population policies for the Min-LQG game, all with SB3's ``predict`` protocol.

``predict(observation (N, obs_dim), state=None, episode_start=None, deterministic=True)
-> (actions (N, m), state)`` in the environment's raw observation layout
(:class:`~minlqg_env.env.ObservationLayout`) and action units:

* :class:`Policy` -- the protocol; :class:`BatchPolicy` -- the one ``predict`` (checks the batch);
  :class:`ObservationPolicy` -- the base class that decodes the observations (:mod:`.base`);
* :class:`MFGExpert` -- the exact mean-field equilibrium policy (:mod:`.expert`);
* :class:`LQRCommit` -- commit at t = 0 to the cheapest single-destination LQG problem;
  :class:`GreedyLQR` -- re-choose the cheapest one at every step, no risk term (:mod:`.lqr`);
* :class:`ZeroControl` (also ``ZeroPolicy``), :class:`RandomPolicy` -- model-free reference points
  (:mod:`.simple`);
* :class:`DestinationPolicy` -- everyone steers to destination ``p_j``; :class:`BestResponsePolicy`
  -- every type's exact best response to one mean path (:mod:`.best_response`);
* :class:`MixturePolicy` -- a mixture in which each agent plays one component, assigned
  :func:`stratified_assignment` over the agents of each type (:mod:`.mixture`);
* :class:`DistilledPolicy` -- one network, e.g. a mixture distilled by
  :func:`minlqg_env.learning.distill.distill` (numpy inference; :mod:`.distilled`);
* :func:`load_policy` -- reads back any ``save(folder)`` (:mod:`.saved`, format :mod:`.files`);
* :data:`BASELINES`, :func:`make_baseline`, :func:`all_baselines` -- the baselines by command-line
  name (:mod:`.registry`).

Importing this package imports neither torch nor stable-baselines3 nor matplotlib.
"""

from minlqg_env.policies.base import BatchPolicy, ObservationPolicy, Policy, observation_batch
from minlqg_env.policies.best_response import BestResponsePolicy, DestinationPolicy
from minlqg_env.policies.distilled import DistilledPolicy
from minlqg_env.policies.expert import MFGExpert
from minlqg_env.policies.files import POLICY_FILE, POLICY_FORMAT, SavablePolicy, write_policy_file
from minlqg_env.policies.lqr import GreedyLQR, LQRCommit
from minlqg_env.policies.mixture import MixturePolicy, stratified_assignment
from minlqg_env.policies.registry import BASELINES, all_baselines, make_baseline
from minlqg_env.policies.saved import load_policy
from minlqg_env.policies.simple import RandomPolicy, ZeroControl, ZeroPolicy

__all__ = [
    "BASELINES",
    "POLICY_FILE",
    "POLICY_FORMAT",
    "BatchPolicy",
    "BestResponsePolicy",
    "DestinationPolicy",
    "DistilledPolicy",
    "GreedyLQR",
    "LQRCommit",
    "MFGExpert",
    "MixturePolicy",
    "ObservationPolicy",
    "Policy",
    "RandomPolicy",
    "SavablePolicy",
    "ZeroControl",
    "ZeroPolicy",
    "all_baselines",
    "load_policy",
    "make_baseline",
    "observation_batch",
    "stratified_assignment",
    "write_policy_file",
]
