"""The figures of the paper's Section V, recomputed from the exact equilibrium (needs matplotlib).

The command ``minlqg-figures`` (:mod:`minlqg_env.commands.figures`) writes them as PNGs:

* ``fig1_distribution_q0.1.png`` -- Fig. 1: the density of the agents at t = 0, T/2 and T (the
  Fokker-Planck equation `(FP-eq)` under the equilibrium control), the mean of a generic agent,
  the tracked path ``xbar^Lambda`` `(eq: x-lambda def)` and ten sample paths, for the default game
  ``MinLQGParams.paper()`` (Q = 0.1);
* ``fig2_distribution_q10_q20.png`` -- Fig. 2: the density over (t, x) for Q = 10 and Q = 20;
* ``fig3_distribution_sigma3_sigma5.png`` -- Fig. 3: the same for Q = 20, sigma = 3 and 5;
* ``fig4_fixed_points_vs_q.png`` -- Fig. 4: every fixed point r of ``G(r) = F(r, 1 - r)_1``
  (:func:`~minlqg_env.mfg.find_equilibria`) against Q = 0, 1, ..., 40 (three for Q above ~21).

The functions are reusable: :func:`plot_distribution`, :func:`plot_density_evolution` and
:func:`plot_fixed_points` draw into a given matplotlib ``Axes`` (or a new figure), and
:func:`fixed_points_vs_q` (no matplotlib needed) returns the Q-sweep as arrays.

New figures are :class:`matplotlib.figure.Figure` objects built without pyplot, so nothing here
changes the pyplot state or backend of a running session; the command selects ``Agg``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from typing import Any, NamedTuple

import numpy as np

from minlqg_env.mfg.equilibrium import Equilibrium, find_equilibria, solve_equilibrium
from minlqg_env.mfg.fokker_planck import FP_CELLS_PER_WIDTH, FP_STEPS, solve_fokker_planck
from minlqg_env.mfg.particles import simulate_particles
from minlqg_env.params import MinLQGParams
from minlqg_env.progress import track

__all__ = [
    "FixedPointSweep",
    "fixed_points_vs_q",
    "plot_distribution",
    "plot_density_evolution",
    "plot_fixed_points",
    "figure_distribution",
    "figure_density_evolution",
    "figure_fixed_points",
    "DEFAULT_QS",
]

DEFAULT_QS = tuple(float(q) for q in range(41))
"""Q = 0, 1, ..., 40: the range of the paper's Fig. 4."""

_EXTRA_HINT = 'the figures need matplotlib, an optional extra: pip install "minlqg_env[plot]"'


# ---------------------------------------------------------------------------- helpers
def _matplotlib() -> Any:
    """``matplotlib``, or an ImportError that names the optional extra."""
    try:
        import matplotlib
        import matplotlib.figure  # noqa: F401 - makes matplotlib.figure available
    except ImportError as exc:  # pragma: no cover - exercised only without matplotlib
        raise ImportError(_EXTRA_HINT) from exc
    return matplotlib


def _new_axes(ax: Any, figsize: tuple[float, float]) -> tuple[Any, Any]:
    """``(figure, axes)``: those of ``ax``, or a new pyplot-free figure with one axes."""
    mpl = _matplotlib()
    if ax is not None:
        return ax.figure, ax
    fig = mpl.figure.Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _progress(items: Sequence[Any], desc: str, enabled: bool) -> Iterator[Any]:
    """Iterate with a progress bar on stderr when enabled (tqdm on a terminal, plain lines in a log:
    :func:`minlqg_env.progress.track`); else silently."""
    if not enabled:
        yield from items
        return
    yield from track(items, desc, unit="Q")


def _binary_paper_game(params: MinLQGParams) -> None:
    if params.n != 1 or params.k != 1 or params.l != 2:
        raise ValueError(
            "this figure is for a scalar binary-choice game with one type (n = 1, k = 1, l = 2), like "
            f"MinLQGParams.paper(); got n = {params.n}, k = {params.k}, l = {params.l}"
        )


def _title(params: MinLQGParams, r: float) -> str:
    t = params.types[0]
    q, s = float(t.Q[0, 0]), float(t.sigma[0, 0])
    return rf"$Q = {q:g}$, $\sigma = {s:g}$: $r = \Lambda_{{11}} = {r:.3f}$"


# ---------------------------------------------------------------------------- Fig. 4 data
class FixedPointSweep(NamedTuple):
    """Every fixed point found for every Q, as flat arrays of equal length (one entry per fixed point).

    ``q[i]`` is the coupling, ``r[i] = Lambda_11`` the fixed point, ``residual[i] = |G(r) - r|``,
    ``branch[i]`` its rank among the fixed points of that Q (0 = smallest r). Within one Q the
    points are sorted by r.
    """

    q: np.ndarray
    r: np.ndarray
    residual: np.ndarray
    branch: np.ndarray

    def count(self, q: float) -> int:
        """How many fixed points were found at coupling ``q``."""
        return int(np.sum(np.isclose(self.q, q, rtol=0.0, atol=1e-12)))

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """``(distinct Q values, number of fixed points at each)``."""
        qs, n = np.unique(self.q, return_counts=True)
        return qs, n


def fixed_points_vs_q(
    qs: Iterable[float] = DEFAULT_QS,
    *,
    sigma: float = 1.5,
    tol: float | None = None,
    progress: bool = False,
    paper_kwargs: dict[str, Any] | None = None,
    **find_kwargs: Any,
) -> FixedPointSweep:
    """All fixed points ``r = G(r)`` of the paper's game (:meth:`MinLQGParams.paper`) for each Q.

    Parameters
    ----------
    qs : couplings Q (default 0, 1, ..., 40, the range of the paper's Fig. 4)
    sigma : noise intensity (paper: 1.5)
    tol : tolerance on each fixed point (default: that of :func:`~minlqg_env.mfg.find_equilibria`)
    progress : show a progress bar (tqdm when installed) on stderr
    paper_kwargs : other keyword arguments of :meth:`MinLQGParams.paper` (A, B, R, M, ...)
    **find_kwargs : passed to :func:`~minlqg_env.mfg.find_equilibria` (``n_scan``, ``n_steps``,
        ``cells_per_width``, ...)
    """
    qs = [float(q) for q in qs]
    if not qs:
        raise ValueError("qs must hold at least one coupling Q")
    if any(not np.isfinite(q) or q < 0 for q in qs):
        raise ValueError(f"every Q must be finite and >= 0, got {qs}")
    extra = dict(paper_kwargs or {})
    q_out, r_out, res_out, br_out = [], [], [], []
    for q in _progress(qs, "fixed points vs Q", progress):
        eqs = find_equilibria(MinLQGParams.paper(Q=q, sigma=sigma, **extra), tol=tol, **find_kwargs)
        for i, e in enumerate(sorted(eqs, key=lambda e: e.cdm[0, 0])):
            q_out.append(q)
            r_out.append(float(e.cdm[0, 0]))
            res_out.append(e.residual)
            br_out.append(i)
    return FixedPointSweep(
        q=np.array(q_out),
        r=np.array(r_out),
        residual=np.array(res_out),
        branch=np.array(br_out, dtype=int),
    )


# ---------------------------------------------------------------------------- Fig. 1
def _draw_side_densities(ax: Any, fp: Any, T: float, lo: float, hi: float) -> None:
    """The Fokker-Planck density at t = 0, T/2 and T, drawn sideways from each time on one scale."""
    x = fp.centres
    picks = [int(np.argmin(np.abs(fp.times - s))) for s in (0.0, 0.5 * T, T)]
    dens = [fp.density(i) for i in picks]
    scale = 0.22 * T / max(float(d.max()) for d in dens)
    colours = ("tab:green", "tab:orange", "tab:purple")
    inside = (x >= lo) & (x <= hi)
    for i, d, c in zip(picks, dens, colours, strict=True):
        t0 = fp.times[i]
        ax.fill_betweenx(x[inside], t0, t0 + scale * d[inside], color=c, alpha=0.35, lw=0)
        ax.plot(t0 + scale * d[inside], x[inside], color=c, lw=1.4, label=rf"density $p(t, x)$ at $t = {t0:g}$")
        ax.axvline(t0, color=c, lw=0.6, ls=":")


def plot_distribution(
    params: MinLQGParams | None = None,
    ax: Any = None,
    *,
    equilibrium: Equilibrium | None = None,
    n_paths: int = 10,
    seed: int = 0,
    n_steps: int = FP_STEPS,
    cells_per_width: float = FP_CELLS_PER_WIDTH,
    n_mean_times: int = 101,
) -> Any:
    """Fig. 1 style, in the (t, x) plane: the density at t = 0, T/2 and T (drawn sideways from each
    time, on a common scale), the mean of a generic agent (the mean of the Fokker-Planck density),
    the tracked path ``xbar^Lambda`` and ``n_paths`` sample paths under the equilibrium control.

    Parameters
    ----------
    params : a scalar binary game (default ``MinLQGParams.paper()``)
    ax : matplotlib Axes to draw into (default: a new figure)
    equilibrium : the equilibrium to draw (default: :func:`~minlqg_env.mfg.solve_equilibrium`)
    n_paths, seed : the sample paths (particles, seeded)
    n_steps, cells_per_width : Fokker-Planck settings
    n_mean_times : number of times at which the mean is computed

    Returns
    -------
    The matplotlib Figure.
    """
    params = MinLQGParams.paper() if params is None else params
    _binary_paper_game(params)
    fig, ax = _new_axes(ax, (7.5, 5.6))
    eq = solve_equilibrium(params) if equilibrium is None else equilibrium
    br = eq.best_response(0)
    T = params.horizon
    snap = tuple(np.linspace(0.0, T, n_mean_times))
    fp = solve_fokker_planck(br, n_steps=n_steps, cells_per_width=cells_per_width, snapshot_times=snap)
    x = fp.centres
    mean = fp.masses @ x
    # sample paths on the particle grid (every step kept)
    n_part_steps = 400
    ps = simulate_particles(
        br,
        n_particles=n_paths,
        n_steps=n_part_steps,
        seed=seed,
        snapshot_times=tuple(np.arange(n_part_steps + 1) * (T / n_part_steps)),
    )
    p = params.destinations[:, 0]
    lo, hi = p.min() - 0.4 * np.ptp(p), p.max() + 0.4 * np.ptp(p)

    _draw_side_densities(ax, fp, T, lo, hi)
    # sample paths
    for j in range(n_paths):
        ax.plot(
            ps.times,
            ps.states[:, j, 0],
            color="0.45",
            lw=0.7,
            alpha=0.8,
            label=f"sample paths ({n_paths} agents)" if j == 0 else None,
        )
    ts = np.linspace(0.0, T, 201)
    ax.plot(fp.times, mean, color="tab:blue", lw=2.6, label="mean of a generic agent (Fokker-Planck)")
    ax.plot(ts, eq.mean_path(ts)[:, 0], color="tab:red", lw=1.6, ls="--", label=r"tracked path $\bar x^{\Lambda}(t)$")
    x_max = T * 1.3
    for j, pj in enumerate(p):
        ax.axhline(pj, color="k", lw=0.8, ls="-.")
        ax.annotate(
            rf"$p_{j + 1} = {pj:g}$", (x_max, pj), textcoords="offset points", xytext=(-3, 3), ha="right", fontsize=9
        )
    ax.set_xlim(-0.02 * T, x_max)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("time $t$")
    ax.set_ylabel("state $x$")
    ax.set_title(_title(params, float(eq.cdm[0, 0])))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8, frameon=False)
    return fig


def figure_distribution(params: MinLQGParams | None = None, **kwargs: Any) -> Any:
    """A new figure with :func:`plot_distribution` (Fig. 1)."""
    return plot_distribution(params, None, **kwargs)


# ---------------------------------------------------------------------------- Figs. 2, 3
def plot_density_evolution(
    params: MinLQGParams,
    ax: Any = None,
    *,
    equilibrium: Equilibrium | None = None,
    n_steps: int = FP_STEPS,
    cells_per_width: float = FP_CELLS_PER_WIDTH,
    n_times: int = 101,
    colorbar: bool = True,
) -> Any:
    """Figs. 2-3 style: the density ``p(t, x)`` of the agents over (t, x) (colour, square-root
    scale) with the tracked path ``xbar^Lambda`` and the destinations. Returns the Figure.

    ``equilibrium`` defaults to the fixed point with the smallest r (the paper's "first" one).
    """
    _binary_paper_game(params)
    mpl = _matplotlib()
    fig, ax = _new_axes(ax, (6.0, 4.5))
    if equilibrium is None:
        equilibrium = min(find_equilibria(params), key=lambda e: e.cdm[0, 0])
    eq = equilibrium
    T = params.horizon
    fp = solve_fokker_planck(
        eq.best_response(0),
        n_steps=n_steps,
        cells_per_width=cells_per_width,
        snapshot_times=tuple(np.linspace(0.0, T, n_times)),
    )
    p = params.destinations[:, 0]
    lo, hi = p.min() - 0.4 * np.ptp(p), p.max() + 0.4 * np.ptp(p)
    x = fp.centres
    inside = (x >= lo) & (x <= hi)
    dens = np.array([fp.density(i) for i in range(fp.times.size)])[:, inside]
    mesh = ax.pcolormesh(
        fp.times,
        x[inside],
        dens.T,
        shading="nearest",
        cmap="viridis",
        norm=mpl.colors.PowerNorm(gamma=0.5, vmin=0.0, vmax=float(dens.max())),
        rasterized=True,
    )
    ts = np.linspace(0.0, T, 201)
    ax.plot(ts, eq.mean_path(ts)[:, 0], color="tab:red", lw=1.6, ls="--", label=r"tracked path $\bar x^{\Lambda}$")
    for pj in p:
        ax.axhline(pj, color="w", lw=0.7, ls="-.")
    if colorbar:
        fig.colorbar(mesh, ax=ax, label=r"density $p(t, x)$ (square-root scale)")
    ax.set_xlabel("time $t$")
    ax.set_ylabel("state $x$")
    ax.set_ylim(lo, hi)
    ax.set_title(_title(params, float(eq.cdm[0, 0])))
    ax.legend(loc="upper left", fontsize=8)
    return fig


def figure_density_evolution(games: Sequence[MinLQGParams], **kwargs: Any) -> Any:
    """A new figure with one :func:`plot_density_evolution` panel per game, side by side."""
    mpl = _matplotlib()
    fig = mpl.figure.Figure(figsize=(5.6 * len(games), 4.4), layout="constrained")
    axes = fig.subplots(1, len(games), squeeze=False)[0]
    for game, ax in zip(games, axes, strict=True):
        plot_density_evolution(game, ax, **kwargs)
    return fig


# ---------------------------------------------------------------------------- Fig. 4
def plot_fixed_points(
    qs: Iterable[float] | None = DEFAULT_QS,
    ax: Any = None,
    *,
    sweep: FixedPointSweep | None = None,
    progress: bool = False,
    **sweep_kwargs: Any,
) -> Any:
    """Fig. 4 style: every fixed point r against Q. Returns the Figure.

    Pass a precomputed ``sweep`` (:func:`fixed_points_vs_q`) or the couplings ``qs`` to compute it
    (``sweep_kwargs`` go to :func:`fixed_points_vs_q`). Where there are three fixed points the
    middle one is an unstable fixed point of ``r -> G(r)`` (``G`` crosses the diagonal upwards
    there), the outer two stable.
    """
    if sweep is None:
        if qs is None:
            raise ValueError("pass the couplings qs or a precomputed sweep")
        sweep = fixed_points_vs_q(qs, progress=progress, **sweep_kwargs)
    fig, ax = _new_axes(ax, (6.5, 4.5))
    qv, counts = sweep.counts()
    n_of = dict(zip(qv.tolist(), counts.tolist(), strict=True))
    n_each = np.array([n_of[q] for q in sweep.q.tolist()])
    lower = sweep.branch == 0
    upper = (sweep.branch == n_each - 1) & (n_each > 1)
    middle = ~(lower | upper)
    style = dict(ms=5, lw=1.2)
    ax.plot(sweep.q[lower], sweep.r[lower], "o-", color="tab:blue", label="lowest fixed point (stable)", **style)
    if np.any(middle):
        ax.plot(
            sweep.q[middle],
            sweep.r[middle],
            "s--",
            color="tab:gray",
            mfc="none",
            label="middle fixed point (unstable)",
            **style,
        )
    if np.any(upper):
        ax.plot(sweep.q[upper], sweep.r[upper], "^-", color="tab:red", label="highest fixed point (stable)", **style)
    ax.set_xlabel("social coupling $Q$")
    ax.set_ylabel(r"fixed point $r = \Lambda_{11} = P(\mathrm{choose}\ p_1)$")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    multi = qv[counts >= 3]
    note = f"; three fixed points from Q = {multi.min():g}" if multi.size else ""
    ax.set_title(f"Fixed points of $G(r) = F(r, 1-r)_1$ against $Q${note}", fontsize=10)
    ax.legend(loc="center left", fontsize=8)
    return fig


def figure_fixed_points(qs: Iterable[float] | None = DEFAULT_QS, **kwargs: Any) -> Any:
    """A new figure with :func:`plot_fixed_points` (Fig. 4)."""
    return plot_fixed_points(qs, None, **kwargs)
