"""One network for the learned equilibrium: distil fictitious play's mixture, as deep average-network FP does.

Fictitious play's population policy is a mixture (:class:`~minlqg_env.policies.MixturePolicy`): agent
``i`` plays component ``c(i)`` with weight ``w_c``. The *average policy* of mean-field fictitious play
(Lauriere et al. 2022, "Scalable deep reinforcement learning algorithms for mean field games", ICML:
deep average-network FP) is the state-distribution-weighted mixture

    pi_bar(u | t, x) = sum_c w_c mu_c(t, x) pi_c(u | t, x) / sum_c w_c mu_c(t, x),

``mu_c`` the state law of component ``c``'s agents, and D-AFP learns it by supervised learning on
samples of the population. Here the components are deterministic, ``pi_c = delta(u - u_c(t, x))``,
and :func:`distill` fits one network ``f`` by least squares on the pairs ``(o, u)`` of every agent of
the mixture's own population at every step of seeded episodes. ``(t, x)`` is then drawn from
``sum_c w_c mu_c`` and ``u`` from ``pi_bar(. | t, x)``, so the minimiser of the squared error is

    f(t, x) = E[u | t, x] = sum_c w_c mu_c(t, x) u_c(t, x) / sum_c w_c mu_c(t, x),

the mean action of ``pi_bar`` (:class:`~minlqg_env.policies.DistilledPolicy`, deterministic). Where the
components agree -- at a fixed point of fictitious play -- it is their common policy. Where they do
not (before convergence; agents at the same state heading for different destinations) the mixture's
agents play different controls and the one network plays their average, a different population:
what that costs is measured in ``benchmarks/distill.py`` (docs/results.md).

Needs torch (``pip install "minlqg_env[train]"``) to fit; the result is evaluated, saved and loaded
with numpy alone.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from minlqg_env.core import DEFAULT_ACTION_BOUND
from minlqg_env.params import MinLQGParams
from minlqg_env.policies import DistilledPolicy
from minlqg_env.policies.distilled import feature_columns
from minlqg_env.validation import action_array, flag, positive_int, real_number
from minlqg_env.validation import seed as check_seed

__all__ = ["distill", "population_samples"]


def population_samples(
    policy: Any,
    params: MinLQGParams,
    *,
    n_agents: int = 2000,
    n_steps: int = 100,
    episodes: int = 4,
    seed: int = 0,
    action_bound: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The observations and applied controls of every agent at every step of ``policy``'s population.

    ``episodes`` episodes of :class:`~minlqg_env.env.MinLQGEnv` with ``n_agents`` agents, each from a seed
    of ``SeedSequence([seed, 0])``, the whole population acting in one ``predict`` per step (so a
    mixture assigns its components as in :func:`minlqg_env.evaluation.evaluate`). The controls are
    those the environment applies, ``clip(u, -action_bound, action_bound)``.

    Returns
    -------
    obs : (episodes * n_steps * n_agents, obs_dim) float64
    actions : (episodes * n_steps * n_agents, m) float64
    """
    from minlqg_env.env import MinLQGEnv

    env = MinLQGEnv(params=params, n_agents=n_agents, n_steps=n_steps, action_bound=action_bound)
    seeds = np.random.SeedSequence([check_seed(seed), 0]).generate_state(positive_int("episodes", episodes))
    obs_all = np.empty((episodes, env.n_steps, env.n_agents, env.observation_layout.dim))
    u_all = np.empty((episodes, env.n_steps, env.n_agents, params.m))
    start, not_start = np.ones(env.n_agents, dtype=bool), np.zeros(env.n_agents, dtype=bool)
    for e, env_seed in enumerate(seeds):
        obs, state = env.reset_arrays(seed=int(env_seed)), None
        if hasattr(policy, "reset_seed"):
            policy.reset_seed()
        for step in range(env.n_steps):
            actions, state = policy.predict(obs, state=state, episode_start=start if step == 0 else not_start)
            u = action_array(actions, env.n_agents, params.m, who="policy returned actions")
            obs_all[e, step] = obs
            u_all[e, step] = np.clip(u, -env.action_bound, env.action_bound)
            obs, _, _, _ = env.step_arrays(u)
    return obs_all.reshape(-1, env.observation_layout.dim), u_all.reshape(-1, params.m)


def _net_arch(net_arch: Any) -> tuple[int, ...]:
    if isinstance(net_arch, (str, bytes)) or not isinstance(net_arch, Sequence) or len(net_arch) == 0:
        raise ValueError(
            f"net_arch must be a non-empty sequence of hidden layer sizes, e.g. (64, 64), got {net_arch!r}"
        )
    return tuple(positive_int("net_arch entry", size) for size in net_arch)


def _scale(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column mean and standard deviation (1 for a constant column)."""
    mean, std = values.mean(axis=0), values.std(axis=0)
    return mean, np.where(std > 1e-12 * np.maximum(1.0, np.abs(mean)), std, 1.0)


def _settings(mixture: Any, params: MinLQGParams, **given: Any) -> dict[str, Any]:
    """:func:`distill`'s arguments checked (a ``TypeError`` / ``ValueError`` naming the argument) and filled in."""
    if not isinstance(params, MinLQGParams):
        raise TypeError(f"params must be a MinLQGParams, got {type(params).__name__}")
    if not callable(getattr(mixture, "predict", None)):
        raise TypeError(f"mixture must be a policy with predict(observation, ...), got {type(mixture).__name__}")
    own = getattr(mixture, "params", None)
    if isinstance(own, MinLQGParams) and own != params:
        raise ValueError("mixture is a policy of another game than params")
    return {
        "n_agents": positive_int("n_agents", given["n_agents"]),
        "n_steps": positive_int("n_steps", given["n_steps"]),
        "episodes": positive_int("episodes", given["episodes"]),
        "seed": check_seed(given["seed"]),
        "net_arch": list(_net_arch(given["net_arch"])),
        "epochs": positive_int("epochs", given["epochs"]),
        "batch_size": positive_int("batch_size", given["batch_size"]),
        "learning_rate": real_number("learning_rate", given["learning_rate"], positive=True),
        "observe_mean": flag("observe_mean", given["observe_mean"]),
        "action_bound": real_number(
            "action_bound",
            DEFAULT_ACTION_BOUND if given["action_bound"] is None else given["action_bound"],
            positive=True,
        ),
    }


def distill(
    mixture: Any,
    params: MinLQGParams,
    *,
    n_agents: int = 2000,
    n_steps: int = 100,
    episodes: int = 4,
    seed: int = 0,
    net_arch: Sequence[int] = (64, 64),
    epochs: int = 10,
    batch_size: int = 1024,
    learning_rate: float = 1e-2,
    observe_mean: bool = False,
    action_bound: float | None = None,
    threads: int | None = None,
) -> DistilledPolicy:
    """Fit one network to the population of ``mixture``: ``min_f sum_samples |f(phi(o)) - u|^2``.

    Parameters
    ----------
    mixture : the population policy to distil (usually fictitious play's
        :class:`~minlqg_env.policies.MixturePolicy`; any ``predict`` policy works)
    params : its game
    n_agents, n_steps, episodes : the population whose pairs ``(o, u)`` are the training set
        (:func:`population_samples`: ``n_agents * n_steps * episodes`` samples)
    seed : the episodes (``SeedSequence([seed, 0])``), the network's initial weights (``[seed, 1]``) and
        the minibatches (``[seed, 2]``): the same seed gives the same network, bit for bit, on CPU with
        the same number of torch threads
    net_arch : hidden layer sizes (tanh units)
    epochs, batch_size, learning_rate : Adam on minibatches, the learning rate decayed to 0 over the epochs
        (cosine)
    observe_mean : whether the network reads the observed mean ``xbar`` (default no: fictitious play's best
        responses are functions of ``(t, x, type)``)
    action_bound : the environment's action bound (default :data:`minlqg_env.core.DEFAULT_ACTION_BOUND`)
    threads : torch threads while fitting (default: leave torch's setting)

    Returns
    -------
    DistilledPolicy
        Its ``config`` records these settings, the number of samples, the final training RMSE in action
        units (``rmse``) and the seconds spent.
    """
    given = {"n_agents": n_agents, "n_steps": n_steps, "episodes": episodes, "seed": seed, "net_arch": net_arch}
    given |= {"epochs": epochs, "batch_size": batch_size, "learning_rate": learning_rate}
    settings = _settings(mixture, params, **given, observe_mean=observe_mean, action_bound=action_bound)
    threads = None if threads is None else positive_int("threads", threads)
    from minlqg_env.integrations.sb3 import torch

    t0 = time.perf_counter()
    sample_keys = ("n_agents", "n_steps", "episodes", "seed", "action_bound")
    obs, u = population_samples(mixture, params, **{key: settings[key] for key in sample_keys})
    features = obs[:, feature_columns(params, settings["observe_mean"])]
    in_mean, in_scale = _scale(features)
    out_mean, out_scale = _scale(u)
    x = torch.as_tensor((features - in_mean) / in_scale, dtype=torch.float32)
    y = torch.as_tensor((u - out_mean) / out_scale, dtype=torch.float32)
    previous_threads = torch.get_num_threads()
    try:
        torch.set_num_threads(threads or previous_threads)
        net = _fit(torch, x, y, settings)
    finally:
        torch.set_num_threads(previous_threads)
    linears = [module for module in net if isinstance(module, torch.nn.Linear)]
    layers = [(m.weight.detach().double().numpy(), m.bias.detach().double().numpy()) for m in linears]
    policy = DistilledPolicy(
        params,
        layers,
        input_mean=in_mean,
        input_scale=in_scale,
        output_mean=out_mean,
        output_scale=out_scale,
        observe_mean=settings["observe_mean"],
    )
    rmse = float(np.sqrt(np.mean((policy.predict(obs)[0] - u) ** 2)))
    policy.config = {**settings, "samples": int(u.shape[0]), "rmse": rmse, "seconds": time.perf_counter() - t0}
    return policy


def _fit(torch: Any, x: Any, y: Any, settings: dict[str, Any]) -> Any:
    """The MLP ``f`` fitted by Adam to ``y ~ f(x)`` (standardised: ``min mean |f(x) - y|^2`` over minibatches)."""
    seed = settings["seed"]
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(np.random.SeedSequence([seed, 1]).generate_state(1)[0]))
        sizes = [x.shape[1], *settings["net_arch"]]
        modules: list[Any] = []
        for a, b in zip(sizes[:-1], sizes[1:], strict=True):
            modules += [torch.nn.Linear(a, b), torch.nn.Tanh()]
        net = torch.nn.Sequential(*modules, torch.nn.Linear(sizes[-1], y.shape[1]))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    n, batch, epochs = x.shape[0], min(settings["batch_size"], x.shape[0]), settings["epochs"]
    steps_per_epoch = -(-n // batch)
    optimizer = torch.optim.Adam(net.parameters(), lr=settings["learning_rate"])
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=epochs * steps_per_epoch)
    for _ in range(epochs):
        order = torch.from_numpy(rng.permutation(n))
        for i in range(steps_per_epoch):
            rows = order[i * batch : (i + 1) * batch]
            loss = torch.mean((net(x[rows]) - y[rows]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
    return net
