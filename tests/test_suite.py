"""The game suite ``minlqg-bench-v1`` (:mod:`minlqg_env.suite`): its games and their stored equilibria against
the solver, its version and hash, the random games, and the game names of the command lines."""

from __future__ import annotations

import hashlib
from importlib import resources

import numpy as np
import pytest

from minlqg_env import mfg, suite
from minlqg_env.params import PRESETS, MinLQGParams, preset
from minlqg_env.suite import catalog

PINNED = {"minlqg-bench-v1": "18f450350c3088791b6f576370067bf85fda02670f04c1acaf4ba6779d841cd6"}
"""The content hash of each released version: a changed game must come with a new VERSION (and HASH)."""

FAST = ("paper", "paper-q10", "paper-q20", "hetero-2", "line-4", "unstable", "noisy", "long", "triple", "mixed-2")
"""The games whose every equilibrium the search finds in a few seconds (the others' searches run under ``slow``)."""


# ------------------------------------------------------------------------------------------ version and hash
def test_the_version_and_the_hash_are_pinned():
    assert suite.VERSION == "minlqg-bench-v1"
    assert suite.content_hash() == suite.HASH, "a game changed: bump suite.VERSION and set suite.HASH"
    assert PINNED.get(suite.VERSION) == suite.HASH, "a new VERSION: pin its HASH here"


def test_the_hash_changes_with_any_game_and_not_with_line_endings(monkeypatch, tmp_path):
    before = suite.content_hash()
    changed = suite.load("noisy").replace(horizon=2.5)
    real = catalog.load
    monkeypatch.setattr(catalog, "load", lambda name: changed if name == "noisy" else real(name))
    assert suite.content_hash() != before
    monkeypatch.undo()
    text = suite.load("mixed-2").to_file(tmp_path / "g.toml").read_text()
    (tmp_path / "crlf.toml").write_bytes(text.replace("\n", "\r\n").encode())
    assert suite.game_hash(MinLQGParams.from_file(tmp_path / "crlf.toml")) == suite.game_hash(suite.load("mixed-2"))
    assert suite.short_hash(changed) == suite.game_hash(changed)[:8] != suite.short_hash(suite.load("noisy"))


# ---------------------------------------------------------------------------------------------------- the games
def test_the_suite_has_the_presets_and_the_games_that_stress_them():
    names = suite.names()
    assert len(names) >= 12 and names[:5] == ["paper", "paper-q10", "paper-q20", "planar-3", "hetero-2"]
    for name in PRESETS:
        assert suite.load(name) == preset(name)
    games = {name: suite.load(name) for name in names}
    infos = {name: suite.info(name) for name in names}
    assert any(p.n == 1 and p.l >= 4 for p in games.values())  # many destinations on a line
    assert any(p.n == 2 and p.l >= 5 for p in games.values())  # ... and in the plane
    assert {p.n for p in games.values()} == {1, 2, 3}
    assert any(p.k == 3 for p in games.values())
    assert any(np.linalg.eigvals(p.types[0].A).real.max() >= 1.0 for p in games.values())  # unstable A
    assert any(p.types[0].sigma[0, 0] >= 5.0 for p in games.values())  # high noise
    assert any(p.horizon >= 8.0 for p in games.values())  # long horizon
    assert any(games[n].k == 1 and i.n_equilibria == 3 for n, i in infos.items())  # three equilibria
    mixed = [
        n
        for n, i in infos.items()
        if games[n].k == 2
        and i.n_equilibria >= 3
        and any(np.all((e.array > 0.1) & (e.array < 0.9)) for e in i.equilibria)
    ]
    assert mixed == ["mixed-2"]  # two types: an interior mixed equilibrium between consensus ones


def test_every_game_ships_in_the_package_with_its_tags_and_description():
    folder = resources.files("minlqg_env.suite").joinpath("v1")
    for name in suite.names():
        assert folder.joinpath(f"{name}.toml").is_file()
        i = suite.info(name)
        assert i.description and i.tags and i.method == "gibbs" and i.certified
        p = suite.load(name)
        assert {f"n={p.n}", f"l={p.l}", f"k={p.k}"} <= set(i.tags)
        assert ("multiple-equilibria" in i.tags) == (i.n_equilibria > 1)
        assert i.equilibrium_cost == i.equilibria[i.reference].cost
        assert i.game_hash == suite.game_hash(p)
    assert sorted(p.name for p in folder.iterdir() if p.name.endswith(".toml")) == sorted(
        f"{n}.toml" for n in suite.names()
    )


def test_the_game_files_are_not_left_out_of_the_wheel():
    """The wheel (hatchling, ``packages = ["minlqg_env"]``) takes every file of the package that git does not ignore."""
    import shutil
    import subprocess
    from pathlib import Path

    root = Path(catalog.__file__).resolve().parents[2]
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    files = [f"minlqg_env/suite/v1/{n}.toml" for n in suite.names()] + ["minlqg_env/suite/v1/index.json"]
    ignored = subprocess.run(["git", "check-ignore", *files], cwd=root, capture_output=True, text=True).stdout
    assert ignored == ""
    assert 'packages = ["minlqg_env"' in (root / "pyproject.toml").read_text()


def test_unknown_names_are_refused_with_a_did_you_mean():
    with pytest.raises(ValueError, match=r"unknown game 'mixd-2'; did you mean 'mixed-2'\?"):
        suite.load("mixd-2")
    with pytest.raises(ValueError, match=r"unknown game 'papr'; did you mean 'paper'"):
        suite.info("papr")
    with pytest.raises(ValueError, match="random:A-B is for a list of games"):
        suite.load("random:1-3")
    with pytest.raises(ValueError, match="expected random:SEED"):
        suite.load("random:x")
    with pytest.raises(TypeError, match="name must be a str"):
        suite.load(3)


def _check_stored(name):
    """Every stored equilibrium is a fixed point of the Gibbs choice map, with the stored cost; distinct."""
    params, i = suite.load(name), suite.info(name)
    for e in i.equilibria:
        lam = e.array
        assert np.abs(mfg.choice_map(params, lam, method="gibbs") - lam).max() < 1e-6
        assert suite.mean_field_cost(params, lam) == pytest.approx(e.cost, rel=1e-9)
    lams = [e.array for e in i.equilibria]
    assert all(np.abs(a - b).max() > 1e-3 for j, a in enumerate(lams) for b in lams[:j])
    ref = mfg.solve_equilibrium(params, method="gibbs", tol=1e-6)
    assert np.abs(ref.cdm - lams[i.reference]).max() < 1e-5


@pytest.mark.parametrize("name", catalog.names())
def test_the_stored_equilibria_are_the_solvers_fixed_points(name):
    _check_stored(name)


@pytest.mark.parametrize("name", [n for n in catalog.names() if n not in FAST])
@pytest.mark.slow
def test_the_search_finds_exactly_the_stored_equilibria_of_the_costly_games(name):
    _same_set(name)


def _same_set(name):
    found = mfg.find_equilibria(suite.load(name), method="gibbs", tol=1e-6)
    stored = [e.array for e in suite.info(name).equilibria]
    assert len(found) == len(stored)
    for e in found:
        assert sum(np.abs(e.cdm - s).max() < 1e-5 for s in stored) == 1


@pytest.mark.parametrize("name", ["triple", "paper", pytest.param("mixed-2", marks=pytest.mark.slow)])
def test_the_search_finds_exactly_the_stored_equilibria(name):
    _same_set(name)


def test_the_three_equilibria_agree_with_a_scan_of_the_choice_map():
    """Independent of the search: the sign changes of ``G(r) - r`` on a grid, refined by bisection."""
    params = suite.load("triple")
    grid = np.linspace(0.0, 1.0, 41)
    g = np.array([mfg.choice_map(params, [[r, 1 - r]], method="gibbs")[0, 0] - r for r in grid])
    roots = []
    for j in np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:])):
        a, b, ga = grid[j], grid[j + 1], g[j]
        for _ in range(40):
            mid = 0.5 * (a + b)
            gm = mfg.choice_map(params, [[mid, 1 - mid]], method="gibbs")[0, 0] - mid
            a, b, ga = (mid, b, gm) if np.sign(gm) == np.sign(ga) else (a, mid, ga)
        roots.append(0.5 * (a + b))
    stored = [e.cdm[0][0] for e in suite.info("triple").equilibria]
    assert len(roots) == 3 and np.allclose(roots, stored, atol=1e-6)


# ---------------------------------------------------------------------------------------------- random games
def test_a_random_game_is_pinned_to_its_seed():
    assert suite.random_game(0).to_dict() == {
        "types": [{"A": [[0.137]], "B": [[0.416]], "sigma": [[0.525]], "Q": [[4.09]], "R": [[0.684]], "M": [[184.0]]}],
        "fractions": [1.0],
        "destinations": [[0.853], [3.48]],
        "horizon": 1.07,
        "initial_mean": [2.48],
        "initial_cov": [[0.255]],
    }
    assert suite.random_game(0) == suite.random_game(0) != suite.random_game(1)
    assert suite.load("random:0") == suite.random_game(0)


@pytest.mark.parametrize(("n", "l", "k"), [(1, 2, 1), (1, 4, 2), (2, 3, 1), (2, 2, 3), (3, 5, 1)])
def test_random_games_are_well_posed_and_their_files_exact(n, l, k, tmp_path):  # noqa: E741
    for seed in range(8):
        p = suite.random_game(seed, n=n, destinations=l, types=k)
        assert (p.n, p.l, p.k) == (n, l, k)
        dist = np.linalg.norm(p.destinations[:, None] - p.destinations[None], axis=-1)
        assert dist[np.triu_indices(l, 1)].min() >= 2.0
        assert all(eta is not None for eta in p.assumption1_etas())  # the analytic solver applies
        for t in p.types:
            assert np.linalg.eigvalsh(t.R).min() > 0 and np.linalg.eigvalsh(t.M).min() > 0
            assert np.linalg.eigvalsh(t.Q).min() > 0
        span = p.destinations.max(axis=0) - p.destinations.min(axis=0)
        assert np.all(np.abs(p.initial_mean - p.destinations.mean(axis=0)) <= 0.5 + 1e-9) and np.all(span > 0)
        values = np.concatenate([np.ravel(v) for v in p.to_dict()["types"][0].values()] + [p.destinations.ravel()])
        assert all(float(f"{v:.3g}") == v for v in values)  # 3 significant digits: the file is exact
        assert MinLQGParams.from_file(p.to_file(tmp_path / "g.toml")) == p


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seed": -1}, "seed must be a non-negative integer"),
        ({"seed": 1.5}, "seed must be a non-negative integer"),
        ({"seed": 0, "n": 4}, "n must be 1, 2 or 3"),
        ({"seed": 0, "destinations": 1}, "destinations must be between 2 and"),
        ({"seed": 0, "types": 0}, "types must be a positive integer"),
        ({"seed": True}, "seed must be a non-negative integer"),
    ],
)
def test_random_game_arguments_are_checked_before_any_draw(kwargs, message, monkeypatch):
    monkeypatch.setattr(np.random, "default_rng", lambda *a: pytest.fail("drew"))
    with pytest.raises(ValueError, match=message):
        suite.random_game(**kwargs)


def test_a_random_game_is_solved_and_certified():
    i = suite.random_game_info(3)
    params = suite.random_game(3)
    assert i.name == "random:3" and i.certified and i.game_hash == suite.game_hash(params)
    for e in i.equilibria:
        assert np.abs(mfg.choice_map(params, e.array, method="gibbs") - e.array).max() < 1e-6
    grid = np.linspace(0, 1, 21)
    g = [mfg.choice_map(params, [[r, 1 - r]], method="gibbs")[0, 0] - r for r in grid]
    assert sum(np.sign(a) != np.sign(b) for a, b in zip(g[:-1], g[1:], strict=True)) == i.n_equilibria
    assert suite.random_game_name(3, n=2, destinations=3) == "random:3/n2-l3-k1"


def test_the_game_lists_of_the_command_lines():
    assert suite.expand_games(["paper", "random:0-2", "random:1", "paper"]) == [
        "paper",
        "random:0",
        "random:1",
        "random:2",
    ]
    assert suite.random_seed("random:7") == 7 and suite.random_seed("paper") is None
    assert suite.random_label("random:7") == "random-7"
    for bad, message in (
        ("random:5-2", "must be increasing"),
        ("random:x", "expected random:SEED"),
        ("random:", "random:A-B"),
    ):
        with pytest.raises(ValueError, match=message):
            suite.expand_games([bad])


def test_the_suite_listing_runs(capsys):
    from minlqg_env.suite.__main__ import main

    assert main([]) == 0
    out = capsys.readouterr().out
    assert "mixed-2" in out and "3 equilibria" in out and suite.HASH in out


def test_the_lock_hash_is_the_constraints_files():
    from pathlib import Path

    import minlqg_env
    from minlqg_env.benchmark.trials import lock_hash

    lock = Path(minlqg_env.__file__).resolve().parent.parent / "constraints.txt"
    assert lock_hash() == (hashlib.sha256(lock.read_bytes()).hexdigest() if lock.is_file() else "unknown")


@pytest.mark.parametrize("name", ["mixd-2", "random:3"])
def test_regenerate_refuses_a_name_that_is_not_a_stored_game_in_one_line(name, capsys):
    from minlqg_env.suite.__main__ import main

    assert main(["--regenerate", "paper", name]) == 2  # refused before paper is solved or anything written
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("python -m minlqg_env.suite: error:") and name in err[0]


@pytest.mark.parametrize("name", ["triple", "mixed-2"])
def test_solve_games_reference_is_the_equilibrium_that_solve_equilibrium_reaches(name):
    """With several equilibria, the reference (whose cost is J*) is the one nearest to ``solve_equilibrium``'s,
    checked against the solver called directly; the others are farther from it (round 8's #259)."""
    params = suite.load(name)
    records, ref = catalog.solve_game(params)
    one = mfg.solve_equilibrium(params, method=catalog.METHOD, tol=catalog.SOLVE_TOL).cdm
    distances = [float(np.abs(np.array(r.cdm) - one).max()) for r in records]
    assert len(records) >= 2 and distances[ref] < 1e-3 < min(d for i, d in enumerate(distances) if i != ref)
