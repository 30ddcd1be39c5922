"""Where a trained policy loses against the equilibrium: its control error along the expert's paths.

For a policy u near the equilibrium strategy u* (the best response to the equilibrium path), the
excess cost of one agent is to second order the control error's own cost plus what the error does
to the state cost. The first part, ``E Σ_k ½ (u − u*)′R_s(u − u*) Δt`` along the expert's own
paths, is what this script prints per tenth of the horizon, beside the RMS of u − u*, its mean (a
bias shared by the agents) and the RMS of u*; the total is in % of J*, the expert's cost on the
same episodes. It is a diagnostic, not a score (the score is ``minlqg_env.evaluate``'s
exploitability): it says *when* in the horizon and *how* (noise or bias) a policy misses.

    python benchmarks/policy_gap.py runs/train                      # a train.py run folder
    python benchmarks/policy_gap.py runs/train --agents 4000 --episodes 2 --seed 7
    python benchmarks/policy_gap.py runs/train --against own        # its own best response, its own paths

``--against own`` compares the policy instead with the exact best response to the mean path its own
population makes (:class:`minlqg_env.policies.BestResponsePolicy` on ``evaluate``'s measured path),
along the paths the policy itself moves: the error that the exploitability scores. On a weakly
coupled game (the paper's, Q = 0.1) that best response is nearly u*, and the two tables agree.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from minlqg_env.env import MinLQGEnv  # noqa: E402
from minlqg_env.evaluation import evaluate, expert_cost  # noqa: E402
from minlqg_env.integrations.sb3.policy import SB3Policy  # noqa: E402
from minlqg_env.policies import BestResponsePolicy, MFGExpert  # noqa: E402
from minlqg_env.validation import action_array  # noqa: E402

DECILES = 10


def control_gap(
    policy, params, n_agents: int, n_steps: int, episodes: int, seed: int, reference=None, mover: str = "reference"
) -> dict[str, np.ndarray]:
    """Per step k: the RMS of u − u*, its mean over agents and coordinates, the RMS of u*, and
    ``mean_i ½ (u − u*)′R_s(u − u*) Δt`` (averaged over episodes); and the population's mean cost.

    ``reference`` plays u* (default: ``MFGExpert(params)``). ``mover`` says whose controls move the
    population: ``"reference"`` (``expert_cost`` is then the reference's cost) or ``"policy"`` (its
    controls clipped to the action bound; ``expert_cost`` is then the policy's cost)."""
    if mover not in ("reference", "policy"):
        raise ValueError(f"mover must be 'reference' or 'policy', got {mover!r}")
    expert = MFGExpert(params) if reference is None else reference
    env = MinLQGEnv(params, n_agents=n_agents, n_steps=n_steps)
    R = np.stack([np.asarray(t.R, dtype=float) for t in params.types])[env.type_index]  # (N, m, m)
    out = {key: np.zeros(n_steps) for key in ("rms_error", "mean_error", "rms_expert", "cost")}
    population_cost = 0.0
    for e in range(episodes):
        obs = env.reset_arrays(seed=seed + e)
        info: dict = {}
        for k in range(n_steps):
            u_star = action_array(expert.predict(obs)[0], n_agents, params.m, who="the expert")
            u = action_array(policy.predict(obs, deterministic=True)[0], n_agents, params.m, who="the policy")
            d = np.clip(u, -env.action_bound, env.action_bound) - u_star
            out["rms_error"][k] += np.sqrt(np.mean(d**2)) / episodes
            out["mean_error"][k] += d.mean() / episodes
            out["rms_expert"][k] += np.sqrt(np.mean(u_star**2)) / episodes
            out["cost"][k] += 0.5 * np.einsum("ni,nij,nj->n", d, R, d).mean() * env.dt / episodes
            obs, _, _, info = env.step_arrays(u_star if mover == "reference" else u_star + d)
        population_cost += float(np.mean(info["cost"])) / episodes
    out["expert_cost"] = np.array(population_cost)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", help="a train.py run folder (model.zip, config.json)")
    parser.add_argument("--agents", type=int, default=2000, help="agents per episode (default: 2000)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes (default: 2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default: 0)")
    parser.add_argument(
        "--against",
        choices=("equilibrium", "own"),
        default="equilibrium",
        help="u* of the equilibrium along the expert's paths, or the best response to the policy's own mean "
        "path along its own paths (default: equilibrium)",
    )
    args = parser.parse_args(argv)
    if args.agents < 1 or args.episodes < 1:
        parser.error("--agents and --episodes must be at least 1")
    policy = SB3Policy.load(args.run)
    params = policy.params
    n_steps = int(policy.config.get("n_steps", 100))
    if args.against == "own":
        settings = {"n_agents": args.agents, "n_steps": n_steps, "episodes": args.episodes}
        measured = evaluate(policy, params, seed=args.seed + 1, **settings)  # its mean path, on other episodes
        reference = BestResponsePolicy(params, measured.mean_path)
        gap = control_gap(policy, params, args.agents, n_steps, args.episodes, args.seed, reference, mover="policy")
        j_star = expert_cost(params, seed=args.seed, **settings)
    else:
        gap = control_gap(policy, params, args.agents, n_steps, args.episodes, args.seed)
        j_star = float(gap["expert_cost"])
    star = "u*" if args.against == "equilibrium" else "u_BR"
    against = "u* on the expert's paths" if args.against == "equilibrium" else "its own best response on its own paths"
    print(
        f"{args.run}: {args.agents} agents x {args.episodes} episodes, seed {args.seed}; J* = {j_star:.4g}; {against}"
    )
    print(
        f"| steps | RMS u - {star} | mean u - {star} | RMS {star} | ½(u - {star})'R(u - {star})Δt, % of J* "
        "| cumulative % |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    total = 0.0
    for chunk in np.array_split(np.arange(n_steps), DECILES):
        part = 100 * gap["cost"][chunk].sum() / j_star
        total += part
        print(
            f"| {chunk[0]}-{chunk[-1]} | {gap['rms_error'][chunk].mean():.2f} | {gap['mean_error'][chunk].mean():+.2f} "
            f"| {gap['rms_expert'][chunk].mean():.2f} | {part:.3f} | {total:.3f} |"
        )
    last = 100 * gap["cost"][-1] / j_star
    print(f"total {total:.3f}% of J* (the last step alone {last:.3f}%, RMS error there {gap['rms_error'][-1]:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
