"""RLlib trials of a sweep: ``rllib-ppo`` (:data:`RLLIB_ALGOS`), in RLlib's own virtualenv.

RLlib pins another gymnasium than the main lock, so it lives in a second lock and virtualenv
(``constraints-rllib.txt``, ``.venv-rllib``; docs/ecosystem.md, "RLlib"): a sweep asking for
``rllib-ppo`` where ``ray.rllib`` does not import is refused before any work, in one line naming them.

A trial trains :func:`minlqg_env.integrations.rllib.ppo_config` (RLlib's PPO, new API stack, one policy
shared by the agents, ``train.py``'s PPO hyperparameters) on the trial's game with the trial's seed, on one
population of the sweep's ``n_agents`` and ``n_steps``, ``copies`` whole episodes per iteration. Its budget
is in agent-steps (RLlib's ``count_steps_by="agent_steps"``): the sweep's ``--timesteps``, else ``ppo``'s
default; every iteration samples ``copies x n_steps x n_agents`` agent-steps (SB3 PPO's rollout in
``train.py``), and the run ends after whole iterations. Its curve has the points of a ``train.py`` run
(after the first iteration at or past each multiple of ``eval_freq``, and after the last), scored like
them; the final policy is saved (``OUT/<trial>/rllib/``, :meth:`~minlqg_env.integrations.rllib.RLlibPolicy.load`
reads it) and scored with :func:`minlqg_env.training.score`, like every trial.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from minlqg_env.training.defaults import DEFAULTS

__all__ = ["RLLIB_ALGOS", "run_rllib"]

RLLIB_ALGOS = {"rllib-ppo": "ppo"}
"""The sweep's RLlib algorithms and their SB3 counterparts (whose default budget they get)."""


def run_rllib(trial: Any, out: Path) -> tuple[dict[str, Any], Path, list[dict[str, float]]]:
    """Run the RLlib trial ``trial`` into ``out / trial.name``; return its report, folder and curve."""
    from minlqg_env.benchmark.marl import curve_freq, scored
    from minlqg_env.evaluation import curve_row, evaluate, expert_cost
    from minlqg_env.integrations.rllib import RLlibPolicy, ppo_config, running
    from minlqg_env.progress import WorkClock

    config = trial.train_config(out)
    folder = config.run_folder
    folder.mkdir(parents=True, exist_ok=True)
    timesteps = config.timesteps or int(DEFAULTS[RLLIB_ALGOS[trial.algo]]["timesteps"])
    batch = config.copies * config.n_steps * config.n_agents
    iterations = -(-timesteps // batch)
    freq = curve_freq(config.eval_freq, timesteps, batch)
    settings = {"n_agents": config.curve_agents, "episodes": config.curve_episodes, "seed": config.eval_seed}
    settings["n_steps"] = config.n_steps
    ppo = ppo_config(
        config.game,
        config.n_agents,
        config.n_steps,
        action_bound=config.action_bound,
        episodes_per_iteration=config.copies,
        seed=trial.seed,
    )
    curve = _Curve()
    j_star = expert_cost(config.game, action_bound=config.action_bound, **settings) if freq else None
    next_point = freq
    clock = WorkClock()  # the training's CPU and wall seconds, the curve's evaluations left out
    with running(ppo) as algo:
        clock.start()
        for k in range(1, iterations + 1):
            algo.train()
            done = k * batch
            if freq and (done >= next_point or k == iterations):
                next_point = (done // freq + 1) * freq
                times = clock.row()
                with clock.paused():
                    policy = RLlibPolicy.from_algorithm(algo, name="training")
                    game, bound = config.game, config.action_bound
                    report = evaluate(policy, game, action_bound=bound, name="training", **settings)
                    curve.history.append({**curve_row(done, report, j_star), **times})
        path = algo.save_to_path(str((folder / "rllib").absolute()))
    run = {
        "framework": "rllib",
        "timesteps_planned": timesteps,
        "timesteps_done": iterations * batch,
        "iterations": iterations,
        "checkpoint": str(path),
    }
    return scored(trial, config, RLlibPolicy.load(path), run, curve)


class _Curve:
    """The learning curve's rows (:func:`minlqg_env.training.write_curves` reads ``history``)."""

    def __init__(self) -> None:
        self.history: list[dict[str, float]] = []
