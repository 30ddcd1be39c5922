"""Class tests from the fourth planted-bug audit: each class of bug the suite missed, against an independent oracle.

The fourth audit (``benchmarks/planted_bugs.py --round 4``, bugs #115-144) planted 30 bugs written from the source
alone, after the round-3 class tests. The bugs the suite missed fall into the classes below; each test checks one
class on asymmetric games (``tests/games.py``) against something computed another way:

* every documented clip holds on every path (the learners' and the ghosts'): an action far outside the box acts
  as the box's edge, so two runs with the same seed agree;
* a callback-style contract seen from the outside (a recording stub policy: ``episode_start`` is True at the first
  step of every episode and only there);
* a probability table's rows are distributions, recomputed from the raw terminal states by a brute-force argmin;
* a paired interval is narrower than the unpaired one on the same draws (single-episode CIs);
* the episode return of a shaped vector env is still ``-J``;
* a documented fallback (a point initial law's scale, a NaN under ``finite=False``) and a documented input form
  (a single ``[types]`` table, a tuple in a JSON report) are accepted or refused as documented;
* the particle simulation replays a per-particle loop of the documented recursion (the control at ``t_k``);
* the noise covariance of the exact step is the integral ``int_0^dt e^{As} sigma sigma' e^{A's} ds`` (``quad_vec``)
  for a non-normal ``sigma``;
* files, folders and hashes: ``--overwrite`` never replaces a folder that is not a run, ``game_hash`` is the
  sha256 of the canonical JSON, a log's last progress line is printed;
* seeds flow: ``reset(seed=s)`` after other resets reproduces a fresh ``reset(seed=s)``, ``--eval-seed`` reaches
  the report.
"""

from __future__ import annotations

import hashlib
import io
import json
import math

import numpy as np
import pytest
from games import moving_path, planar, three_destinations, two_types
from scipy.integrate import quad_vec
from scipy.linalg import expm

from minlqg_env import mfg


# ------------------------------------------------------------------------------------ documented clips
@pytest.mark.parametrize("make", [two_types, planar])
def test_mean_field_learner_acts_as_the_box_edge_beyond_it(make):
    """``BestResponseEnv`` against a mean path: an action far outside the box gives exactly the run of the
    box's edge (same seed), in the states, the rewards and the infos."""
    from minlqg_env import BestResponseEnv

    params, n_steps, bound = make(), 5, 0.5
    for s in range(params.k):
        runs = []
        for action in (40.0, bound):
            env = BestResponseEnv(
                params, population=moving_path(params), n_steps=n_steps, type_index=s, action_bound=bound
            )
            obs, _ = env.reset(seed=5)
            rows = [obs]
            for _ in range(n_steps):
                obs, reward, _, _, info = env.step(np.full(params.m, action))
                rows.append(np.concatenate([obs, [reward, info["cost"]]]))
            runs.append(rows)
        for a, b in zip(*runs, strict=True):
            np.testing.assert_array_equal(a, b)


def test_mean_field_costs_clip_like_the_environment():
    """``oracle_gap``'s learners (``mean_field_costs``): a policy acting at 50 x the bound costs what its clip costs."""
    from minlqg_env.learning.oracles import mean_field_costs

    params = two_types()

    class Constant:
        def __init__(self, value):
            self.value = value

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full((obs.shape[0], params.m), self.value), state

    path = np.linspace(0.4, -0.6, 9)[:, None]
    kw = {"type_index": 1, "copies": 16, "n_steps": 8, "seed": 2, "action_bound": 0.3}
    np.testing.assert_array_equal(
        mean_field_costs(Constant(15.0), params, path, **kw), mean_field_costs(Constant(0.3), params, path, **kw)
    )


# --------------------------------------------------------------------------------- callback contracts
def test_finite_population_policy_sees_episode_start_exactly_at_each_first_step():
    """A recording population: ``episode_start`` all True at the first step of each episode, all False after."""
    from minlqg_env import BestResponseEnv

    params = two_types()

    class Recorder:
        def __init__(self):
            self.starts = []

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            self.starts.append(np.asarray(episode_start, dtype=bool).copy())
            return np.zeros((obs.shape[0], params.m)), state

    rec, n_steps = Recorder(), 3
    env = BestResponseEnv(params, population=rec, n_agents=6, n_steps=n_steps, type_index=1)
    for episode in range(2):
        env.reset(seed=episode)
        for _ in range(n_steps):
            env.step(np.zeros(params.m))
    assert len(rec.starts) == 2 * n_steps
    for k, start in enumerate(rec.starts):
        assert start.shape == (6,)
        assert start.all() if k % n_steps == 0 else not start.any(), (k, start)


# ------------------------------------------------------------------------------ distributions, brute force
@pytest.mark.parametrize("make", [two_types, three_destinations])
def test_report_cdm_rows_are_the_brute_force_choice_frequencies_of_each_type(make):
    """One episode: ``cdm[s, j]`` = the share of type-s agents whose terminal state is nearest (in ``M_s``) to
    ``p_j``, recomputed from ``terminal_states`` by a loop; every row sums to 1."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import ZeroControl

    params = make()
    eq = mfg.solve_equilibrium(params)
    report = evaluate(ZeroControl(params), params, equilibrium=eq, n_agents=40, n_steps=10, episodes=1, seed=4)
    counts = params.type_counts(40)
    type_of = np.repeat(np.arange(params.k), counts)
    want = np.zeros((params.k, params.l))
    for x, s in zip(np.asarray(report.terminal_states), type_of, strict=True):
        M = params.types[s].M
        want[s, int(np.argmin([(x - p) @ M @ (x - p) for p in params.destinations]))] += 1.0 / counts[s]
    np.testing.assert_allclose(report.cdm, want, atol=1e-12)
    np.testing.assert_allclose(np.asarray(report.cdm).sum(axis=1), 1.0, atol=1e-12)


def test_cdm_binomial_ci_counts_each_types_own_agents():
    """``testing._cdm_ci95``: ``1.96 sqrt(P_sj (1 - P_sj) / (N_s E))``, ``N_s`` the count of type s (k = 2, l = 3)."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import ZeroControl
    from minlqg_env.testing import _cdm_ci95

    params = two_types()
    report = evaluate(ZeroControl(params), params, n_agents=20, n_steps=6, episodes=2, seed=1)
    counts = params.type_counts(20)
    want = np.empty((params.k, params.l))
    for s in range(params.k):
        for j in range(params.l):
            p = report.cdm[s, j]
            want[s, j] = 1.959963984540054 * math.sqrt(p * (1 - p) / (counts[s] * 2))
    np.testing.assert_allclose(_cdm_ci95(report, params), want, rtol=1e-3)


# ------------------------------------------------------------------------------------ paired intervals
def test_single_episode_exploitability_ci_is_the_paired_one():
    """With one episode the CI is agent-level; the exploitability's is that of the paired differences
    ``J_i - J_i^ghost``, far narrower than the cost's for the expert (who plays almost like its ghost)."""
    from minlqg_env.evaluation import evaluate
    from minlqg_env.policies import MFGExpert

    params = two_types()
    eq = mfg.solve_equilibrium(params)
    r = evaluate(MFGExpert(params, equilibrium=eq), params, equilibrium=eq, n_agents=60, n_steps=20, episodes=1)
    assert 0 < r.exploitability_ci95 < 0.2 * r.cost_ci95, (r.exploitability_ci95, r.cost_ci95)


# ----------------------------------------------------------------------------------------- shaped returns
def test_shaped_vec_env_episode_return_is_minus_the_cost():
    """``BestResponseVecEnv(shaping=True)``: the infos' ``episode["r"]`` is the unshaped return, ``-info["cost"]``,
    while the shaped rewards sum to it minus ``Phi_0``."""
    from minlqg_env.integrations.sb3 import BestResponseVecEnv

    params, n_steps, copies = two_types(), 4, 5
    venv = BestResponseVecEnv(
        params, population=moving_path(params), copies=copies, n_steps=n_steps, seed=3, type_index=1, shaping=True
    )
    venv.reset()
    phi0 = venv._last_potential.copy()
    total = np.zeros(copies)
    for _ in range(n_steps):
        _, rewards, dones, infos = venv.step(np.full((copies, params.m), 0.2))
        total += rewards
    assert dones.all()
    ret = np.array([i["episode"]["r"] for i in infos])
    np.testing.assert_allclose(ret, -np.array([i["cost"] for i in infos]), rtol=1e-9)
    np.testing.assert_allclose(total, ret - phi0, rtol=1e-5, atol=1e-4)


# -------------------------------------------------------------------------- documented fallbacks and forms
def test_point_initial_law_scales_states_by_the_destinations():
    """``initial_cov = 0``: ``state_scale = max_j |p_j|_inf`` (the documented fallback), not 1."""
    from minlqg_env.wrappers import ObservationScaling

    for make in (two_types, planar):
        params = make().replace(initial_cov=0.0)
        scaling = ObservationScaling.from_params(params)
        assert scaling.state_scale == pytest.approx(float(np.abs(params.destinations).max()))


def test_real_number_refuses_nan_even_when_infinity_is_allowed():
    from minlqg_env.validation import real_number

    assert real_number("x", math.inf, positive=True, finite=False) == math.inf
    with pytest.raises(ValueError, match="x"):
        real_number("x", math.nan, finite=False)
    with pytest.raises(ValueError, match="max_time"):
        mfg.solve_equilibrium(two_types(), max_time=math.nan)


def test_a_single_types_table_loads_like_an_array_of_one(tmp_path):
    from minlqg_env.params import MinLQGParams

    params = three_destinations()
    text = params.to_file(tmp_path / "g.toml").read_text().replace("[[types]]", "[types]")
    (tmp_path / "one.toml").write_text(text)
    assert MinLQGParams.from_file(tmp_path / "one.toml") == params
    d = params.to_dict()
    d["types"] = d["types"][0]
    (tmp_path / "one.json").write_text(json.dumps(d))
    assert MinLQGParams.from_file(tmp_path / "one.json") == params


def test_a_tuple_in_a_json_report_is_converted_like_a_list(tmp_path):
    from minlqg_env.io import atomic_write_json

    value = {"a": (np.int64(3), float("nan"), np.float32(0.5)), "b": [(1, np.inf)]}
    atomic_write_json(tmp_path / "r.json", value)
    assert json.loads((tmp_path / "r.json").read_text()) == {"a": [3, None, 0.5], "b": [[1, None]]}


def test_terminal_potential_refuses_type_index_k_with_a_value_error():
    from minlqg_env.shaping import TerminalPotential

    params = two_types()
    for bad in (params.k, np.array([0, params.k])):
        with pytest.raises(ValueError, match="type_index"):
            TerminalPotential(params, 4, bad)


def test_singular_terminal_cost_is_refused():
    from minlqg_env.params import AgentType

    with pytest.raises(ValueError, match="M must be symmetric positive definite"):
        AgentType(A=0.1, B=1.0, sigma=1.0, Q=1.0, R=1.0, M=0.0)
    with pytest.raises(ValueError, match="M must be symmetric positive definite"):
        AgentType(A=np.eye(2), B=np.eye(2), sigma=np.eye(2), Q=np.eye(2), R=np.eye(2), M=np.diag([1.0, 0.0]))


# ------------------------------------------------------------------------------------ brute-force recursions
@pytest.mark.parametrize("make", [two_types, planar])
def test_particles_replay_a_loop_of_the_exact_step_with_the_control_at_t_k(make):
    """``simulate_particles``: ``x_{k+1} = Ad x_k + Bd u*(t_k, x_k) + L z_k`` from ``m_0 + z L_0'``, the same draws."""
    from minlqg_env.dynamics import discretise, psd_factor
    from minlqg_env.mfg.particles import simulate_particles

    params = make()
    s = params.k - 1
    eq = mfg.solve_equilibrium(params)
    br = mfg.best_response(params, eq.mean_path, s)
    P, K = 40, 12
    got = simulate_particles(br, n_particles=P, n_steps=K, seed=6).states[-1]
    rng = np.random.default_rng(6)
    dt = params.horizon / K
    d = discretise(params.types[s], dt)
    x = params.initial_mean + rng.standard_normal((P, params.n)) @ psd_factor(params.initial_cov).T
    for k in range(K):
        u = br.control(k * dt, x)
        x = x @ d.Ad.T + u @ d.Bd.T + rng.standard_normal(x.shape) @ d.noise_factor.T
    np.testing.assert_allclose(got, x, rtol=1e-10, atol=1e-10)


def test_exact_step_noise_covariance_is_the_integral_for_a_non_normal_sigma():
    """``noise_cov = int_0^dt e^{As} sigma sigma' e^{A's} ds`` (``quad_vec``), for the planar game's sigma (``sigma
    sigma' != sigma' sigma``)."""
    from minlqg_env.dynamics import discretise

    t = planar().types[0]
    assert not np.allclose(t.sigma @ t.sigma.T, t.sigma.T @ t.sigma)
    dt = 0.3
    want, _ = quad_vec(lambda r: expm(t.A * r) @ t.sigma @ t.sigma.T @ expm(t.A.T * r), 0.0, dt, epsabs=1e-13)
    d = discretise(t, dt)
    np.testing.assert_allclose(d.noise_cov, want, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(d.noise_factor @ d.noise_factor.T, want, rtol=1e-9, atol=1e-13)


# --------------------------------------------------------------------------------- files, folders, hashes
def test_overwrite_never_replaces_a_folder_that_is_not_a_run(tmp_path):
    from minlqg_env.training.folders import run_folder_problem

    (tmp_path / "notes.txt").write_text("mine")
    for overwrite in (False, True):
        problem = run_folder_problem(tmp_path, overwrite)
        assert problem is not None and "not a run folder" in problem


def test_game_hash_is_the_sha256_of_the_sorted_compact_json():
    from minlqg_env.suite import game_hash

    for params in (two_types(), planar()):
        text = json.dumps(params.to_dict(), sort_keys=True, separators=(",", ":"))
        assert game_hash(params) == hashlib.sha256(text.encode("utf-8")).hexdigest()


def test_log_progress_prints_the_last_line_however_fast_the_work_ends():
    from minlqg_env.progress import LineProgress

    out = io.StringIO()
    bar = LineProgress(10, "work", file=out, min_seconds=1e6)
    for _ in range(10):
        bar.update()
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines and "100%" in lines[-1] and "(10/10" in lines[-1], lines


# ------------------------------------------------------------------------------------------ seeds flow
@pytest.mark.parametrize("make", [two_types, planar])
def test_a_seeded_reset_after_other_episodes_reproduces_a_fresh_one(make):
    from minlqg_env import MinLQGEnv

    params = make()
    used = MinLQGEnv(params, n_agents=8, n_steps=3)
    used.reset_arrays(seed=1)
    used.step_arrays(np.zeros((8, params.m)))
    fresh = MinLQGEnv(params, n_agents=8, n_steps=3)
    np.testing.assert_array_equal(used.reset_arrays(seed=2), fresh.reset_arrays(seed=2))
    np.testing.assert_array_equal(
        used.step_arrays(np.ones((8, params.m)))[0], fresh.step_arrays(np.ones((8, params.m)))[0]
    )


def test_evaluate_command_scores_on_the_eval_seed(tmp_path):
    from minlqg_env.commands.evaluate import main

    out = tmp_path / "r.json"
    argv = ["--policy", "zero", "--n-agents", "8", "--n-steps", "4", "--episodes", "1", "--no-progress"]
    assert main([*argv, "--eval-seed", "7", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["seed"] == 7


# ------------------------------------------------------------------------------------------ mixtures
def test_stratified_assignment_is_the_brute_force_interval_of_each_quantile():
    """Agent i of c of a type plays the component whose half-open interval ``[e_{j-1}, e_j)`` of cumulative weights
    holds ``(i + 1/2) / c``; edges hit exactly (weights 1/2, 1/2 and odd c) go up."""
    from minlqg_env.policies.mixture import stratified_assignment

    for weights in ([0.5, 0.5], [0.25, 0.25, 0.5], [0.2, 0.3, 0.5]):
        w = np.asarray(weights)
        edges = np.cumsum(w) / w.sum()
        for counts in ([3, 5], [1, 7], [4, 2]):
            type_index = np.repeat(np.arange(2), counts)
            got = stratified_assignment(type_index, w, 2)
            for s, c in enumerate(counts):
                rows = np.flatnonzero(type_index == s)
                for i, row in enumerate(rows):
                    q = (i + 0.5) / c
                    want = next(j for j in range(len(w)) if q < edges[j] or j == len(w) - 1)
                    assert got[row] == want, (weights, counts, s, i)


# ------------------------------------------------------------------------------- ghosts at a binding bound
@pytest.mark.parametrize("make", [two_types, planar])
def test_shadow_ghosts_clip_at_a_binding_bound_like_a_per_agent_loop(make):
    """With a bound that binds (on many steps ``|u*| > bound``), the ghosts' costs are those of a per-agent loop of
    ``x_{k+1} = Ad x_k + Bd clip(u*(t_k, x_k)) + xi_k``."""
    from minlqg_env.dynamics import PopulationDynamics, discretise
    from minlqg_env.evaluation import shadow_best_response_costs

    params = make()
    n_steps, N, bound = 5, 4, 0.2
    dt = params.horizon / n_steps
    rng = np.random.default_rng(1)
    path = np.array([params.initial_mean + 0.3 * k * np.ones(params.n) for k in range(n_steps + 1)])
    responses = [mfg.best_response(params, path, s) for s in range(params.k)]
    dyn = PopulationDynamics(params, N, dt)
    initial = rng.normal(size=(1, N, params.n)) * 2.0
    increments = rng.normal(size=(1, n_steps, N, params.n)) * 0.2
    got = shadow_best_response_costs(dyn, responses, initial, path[None], increments, bound)[0]
    times = np.linspace(0.0, params.horizon, n_steps + 1)
    binding = 0
    for i in range(N):
        s = int(dyn.type_index[i])
        t, d = params.types[s], discretise(params.types[s], dt)
        x, cost = initial[0, i].copy(), 0.0
        for k in range(n_steps):
            raw = responses[s].control(times[k], x[None])[0]
            binding += int(np.any(np.abs(raw) > bound))
            u = np.clip(raw, -bound, bound)
            dx = x - path[k]
            cost += dt * (0.5 * dx @ t.Q @ dx + 0.5 * u @ t.R @ u)
            x = d.Ad @ x + d.Bd @ u + increments[0, k, i]
        cost += min(0.5 * (x - p) @ t.M @ (x - p) for p in params.destinations)
        assert got[i] == pytest.approx(cost, rel=1e-9), i
    assert binding >= N * n_steps // 4  # the bound binds: an unclipped ghost would pay otherwise


# ------------------------------------------------------------------------------ the HJB of each destination
@pytest.mark.parametrize(("make", "s"), [(planar, 0), (two_types, 1)])
def test_per_destination_values_solve_their_hjb_by_finite_differences(make, s):
    """``V_j = cost_to_go_single`` solves ``dV/dt + (Ax)'dV - 1/2 dV' S dV + 1/2 |x - xbar|^2_Q
    + 1/2 Tr(sigma sigma' d2V) = 0`` (``S = B R^-1 B'``), every derivative by central differences of ``V_j``
    itself, on a moving mean path (planar: a non-normal sigma, so ``Tr(sigma sigma' Pi) != Tr(sigma' sigma Pi)``)."""
    params = make()
    path = moving_path(params)
    br = mfg.best_response(params, path, s)
    t = params.types[s]
    S = t.B @ np.linalg.solve(t.R, t.B.T)
    n, h, e = params.n, 1e-4, 1e-3
    eye = np.eye(n)
    rng = np.random.default_rng(0)
    for frac in (0.2, 0.5, 0.8):
        tt = frac * params.horizon
        x = rng.normal(size=(3, n)) * 1.5

        def V(t_, z):
            return br.cost_to_go_single(t_, z)  # (N, l)

        dvt = (V(tt + h, x) - V(tt - h, x)) / (2 * h)
        grad = np.stack([(V(tt, x + e * eye[i]) - V(tt, x - e * eye[i])) / (2 * e) for i in range(n)], axis=-1)
        hess = np.empty((x.shape[0], params.l, n, n))
        for i in range(n):
            for j in range(n):
                a, b = e * eye[i], e * eye[j]
                hess[..., i, j] = (V(tt, x + a + b) - V(tt, x + a - b) - V(tt, x - a + b) + V(tt, x - a - b)) / (
                    4 * e * e
                )
        xb = np.asarray(path(tt))
        residual = (
            dvt
            + np.einsum("ni,ji,nlj->nl", x, t.A, grad)
            - 0.5 * np.einsum("nli,ij,nlj->nl", grad, S, grad)
            + 0.5 * np.einsum("ni,ij,nj->n", x - xb, t.Q, x - xb)[:, None]
            + 0.5 * np.einsum("ij,nlji->nl", t.sigma @ t.sigma.T, hess)
        )
        assert np.abs(residual).max() <= 1e-6 * max(1.0, np.abs(dvt).max()), (frac, np.abs(residual).max())


# ------------------------------------------------------------------------- terminal means and the fixed point
def _closed_loop_mean(br, t0: float, x0: np.ndarray, j: int) -> np.ndarray:
    """``x(T)`` of the noiseless ``dx/dt = A x + B u^(j)(t, x)`` from ``x(t0) = x0``, by ``solve_ivp``."""
    from scipy.integrate import solve_ivp

    A, B = br.agent_type.A, br.agent_type.B

    def rhs(t, y):
        u = br.controls_single(min(t, br.horizon), y[None])[0, j]
        return A @ y + B @ u

    sol = solve_ivp(rhs, (t0, br.horizon), x0, method="DOP853", rtol=1e-10, atol=1e-10)
    return sol.y[:, -1]


def test_terminal_mean_offsets_h_are_those_of_the_closed_loop_ode():
    """``Psi(t) x + h_j(t)`` (``coefficients``) is where the noiseless feedback ``u^(j)`` takes ``x`` at T (planar:
    a non-symmetric ``Psi``), on a moving mean path."""
    params = planar()
    br = mfg.best_response(params, moving_path(params), 0)
    x0 = np.array([0.7, -1.1])
    for t0 in (0.0, 0.4):
        c = br.coefficients(np.array([t0]))
        Psi, h = c["Psi"][0], c["h"][0]
        for j in range(params.l):
            np.testing.assert_allclose(Psi @ x0 + h[j], _closed_loop_mean(br, t0, x0, j), rtol=1e-6, atol=1e-6)


# This test found the sign of (aux_riccati): +Q L where the costate equation q' = -A'q - Q (X - xbar) gives -Q L;
# with the sign fixed xbar^Lambda is this fixed point to 1e-9 (k = 1, L = 0, and identical types were unaffected).
@pytest.mark.parametrize("make", [two_types, planar])
def test_mean_path_of_a_cdm_is_the_fixed_point_of_its_best_responses(make):
    """``xbar^Lambda(t) = sum_s alpha_s sum_j Lambda_sj xbar_sj(t)``, each ``xbar_sj`` the noiseless closed loop of
    type s's ``u^(j)`` against ``xbar^Lambda`` itself, from ``m_0`` (an interior, asymmetric CDM)."""
    params = make()
    cdm = np.array([[0.5, 0.2, 0.3], [0.1, 0.6, 0.3]])[: params.k]
    path = mfg.mean_path(params, cdm)
    T = params.horizon
    want = np.zeros(params.n)
    for s, alpha in enumerate(params.fractions):
        br = mfg.best_response(params, path, s)
        for j in range(params.l):
            want += alpha * cdm[s, j] * _closed_loop_mean(br, 0.0, np.asarray(params.initial_mean, dtype=float), j)
    np.testing.assert_allclose(np.asarray(path(T)).reshape(params.n), want, rtol=1e-6, atol=1e-6)
