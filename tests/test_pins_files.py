"""Pins of the files (issue 20): a write that fails part-way leaves the old file whole and no
temporary file behind; game files named ``*.TOML`` / ``*.JSON`` load (as game files, also in the
benchmark); ``--overwrite`` replaces a run folder as a whole (nothing of the old run is left)."""

from __future__ import annotations

import dataclasses
import json
import os

import pytest
from games import planar, two_types

from minlqg_env import io as minlqg_io
from minlqg_env.benchmark import Trial
from minlqg_env.io import atomic_write_json, atomic_write_text
from minlqg_env.params import MinLQGParams
from minlqg_env.training.folders import StagedRun
from minlqg_env.training.games import is_game_file, load_game

OLD = '{"old": "file"}\n'


def _only_the_file(folder, name="data.json"):
    assert sorted(p.name for p in folder.iterdir()) == [name]  # no temporary file beside it


class NotJSON:
    """A value json.dumps cannot serialise."""


def test_a_value_json_cannot_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "data.json"
    path.write_text(OLD)
    with pytest.raises(TypeError):
        atomic_write_json(path, {"first": list(range(1000)), "then": NotJSON()})
    assert path.read_text() == OLD
    _only_the_file(tmp_path)


class HalfWriter:
    """A file whose ``write`` writes half the text, flushes it to disk, then fails (a full disk)."""

    def __init__(self, f, seen) -> None:
        self.f, self.seen = f, seen

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self.f.__exit__(*exc)

    def write(self, text):
        self.f.write(text[: len(text) // 2])
        self.f.flush()
        self.seen["written"] = os.path.getsize(self.seen["tmp"]())
        raise OSError(28, "No space left on device")


@pytest.mark.parametrize("fails", ["write", "fsync", "replace"])
def test_a_write_that_fails_part_way_leaves_the_old_file_and_no_temporary_file(fails, tmp_path, monkeypatch):
    path = tmp_path / "data.json"
    path.write_text(OLD)
    text = "x" * 50_000 + "\n"
    seen = {"tmp": lambda: next(str(p) for p in tmp_path.iterdir() if p.name != "data.json")}

    def broken(*args, **kwargs):
        seen["written"] = os.path.getsize(seen["tmp"]())  # what the temporary file held at the failure
        raise OSError(28, "No space left on device")

    if fails == "write":
        real_fdopen = os.fdopen
        monkeypatch.setattr(minlqg_io.os, "fdopen", lambda *a, **kw: HalfWriter(real_fdopen(*a, **kw), seen))
    else:
        monkeypatch.setattr(minlqg_io.os, fails, broken)
    with pytest.raises(OSError, match="No space left"):
        atomic_write_text(path, text)
    assert seen["written"] == (len(text) // 2 if fails == "write" else len(text))  # it failed part-way
    assert path.read_text() == OLD
    _only_the_file(tmp_path)


def test_a_game_file_write_that_fails_leaves_the_old_game(tmp_path, monkeypatch):
    path = tmp_path / "game.toml"
    planar().to_file(path)
    before = path.read_text()

    def no_replace(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(minlqg_io.os, "replace", no_replace)
    with pytest.raises(OSError):
        two_types().to_file(path)
    assert path.read_text() == before and MinLQGParams.from_file(path) == planar()
    _only_the_file(tmp_path, "game.toml")


# ------------------------------------------------------------------------ upper-case suffixes
@pytest.mark.parametrize("name", ["G.TOML", "G.JSON", "g.Toml", "g.Json"])
def test_a_game_file_with_an_upper_case_suffix_loads(name, tmp_path):
    lower = tmp_path / ("g" + os.path.splitext(name)[1].lower())
    two_types().to_file(lower)
    path = tmp_path / name
    os.replace(lower, path)
    if path.suffix.lower() == ".json":
        json.loads(path.read_text())  # really JSON
    assert MinLQGParams.from_file(path) == two_types()
    assert load_game(str(path)) == two_types()
    written = two_types().to_file(tmp_path / ("again" + os.path.splitext(name)[1]))
    assert MinLQGParams.from_file(written) == two_types()
    # the benchmark takes it for a game file too, not for a preset
    assert is_game_file(str(path)) and not is_game_file("paper")
    trial = Trial("ppo", str(path), 0)
    assert trial.is_file and trial.game_label == path.stem
    assert trial.train_config(tmp_path / "out").game == two_types()


def test_the_benchmark_command_accepts_an_upper_case_game_file(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.commands import benchmark as bench_cmd

    path = tmp_path / "Mine.TOML"
    os.replace(two_types().to_file(tmp_path / "mine.toml"), path)
    seen = {}

    def no_training(trials, out, **kwargs):
        seen["trials"] = list(trials)
        raise SystemExit(0)

    monkeypatch.setattr("minlqg_env.benchmark.sweep.run_sweep", no_training)
    with pytest.raises(SystemExit) as exc:
        bench_cmd.run(["--games", str(path), "--seeds", "0", "--no-progress", "--out", str(tmp_path / "sweep")])
    assert exc.value.code == 0, "the game file was refused"
    assert [t.game for t in seen["trials"]] == [str(path)] and seen["trials"][0].is_file


# ---------------------------------------------------------------------------------- overwrite
def test_a_committed_run_replaces_the_old_folder_as_a_whole(tmp_path):
    target = tmp_path / "run"
    (target / "policy").mkdir(parents=True)
    for name in ("model.zip", "report.json", "notes.txt", "policy/stale.pkl"):
        (target / name).write_text("old run")
    staged = StagedRun(target)
    assert staged.replaces_a_run and staged.path.parent == tmp_path
    (staged.path / "model.zip").write_text("new run")
    (staged.path / "config.json").write_text("{}")
    assert staged.commit() == target
    assert sorted(p.name for p in target.rglob("*")) == ["config.json", "model.zip"]
    assert (target / "model.zip").read_text() == "new run"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staged or old folder left beside it
    staged.discard()  # after the commit: a no-op
    assert (target / "model.zip").is_file()


def test_a_discarded_run_leaves_the_old_folder(tmp_path):
    target = tmp_path / "run"
    target.mkdir()
    (target / "model.zip").write_text("old run")
    staged = StagedRun(target)
    (staged.path / "model.zip").write_text("new run")
    staged.discard()
    assert (target / "model.zip").read_text() == "old run" and [p.name for p in tmp_path.iterdir()] == ["run"]


def test_learn_overwrite_leaves_nothing_of_the_old_run(tmp_path, capsys):
    from minlqg_env.commands import learning

    out = tmp_path / "fp"
    argv = ["--iterations", "1", "--n-agents", "20", "--n-steps", "5", "--episodes", "1", "--no-progress"]
    assert learning.main([*argv, "--out", str(out)]) == 0
    first = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    (out / "notes.txt").write_text("a stray file of the old run")
    (out / "policy" / "component_7").mkdir()
    (out / "policy" / "component_7" / "component.pkl").write_bytes(b"stale")
    assert learning.main([*argv, "--seed", "1", "--out", str(out), "--overwrite"]) == 0
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == first
    assert json.loads((out / "report.json").read_text())["config"]["seed"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["fp"]
    capsys.readouterr()


def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="counts the open file descriptors in /proc")
@pytest.mark.parametrize("fails", ["chmod", "fsync"])
def test_a_failed_write_closes_its_temporary_file(fails, tmp_path, monkeypatch):
    path = tmp_path / "data.json"
    path.write_text(OLD)

    def broken(*args, **kwargs):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(minlqg_io.os, fails, broken)
    before = _open_fds()
    for _ in range(3):
        try:
            atomic_write_text(path, "new\n")
        except PermissionError:
            pass
    assert _open_fds() == before
    assert path.read_text() == OLD
    _only_the_file(tmp_path)


def test_an_atomic_write_gives_the_mode_open_would(tmp_path):
    umask = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "data.json", OLD)
    finally:
        os.umask(umask)
    assert (tmp_path / "data.json").stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600


@pytest.mark.slow
def test_train_overwrite_leaves_nothing_of_the_old_run(tmp_path):
    pytest.importorskip("stable_baselines3")
    from minlqg_env.training import TrainConfig, train

    out = tmp_path / "run"
    tiny = {"n_agents": 8, "n_steps": 10, "timesteps": 160, "eval_agents": 20, "eval_episodes": 1}
    config = TrainConfig(**tiny, eval_freq=0, baselines=False, plot=False, out=str(out))
    train(config, progress=False)
    first = sorted(p.name for p in out.iterdir())
    (out / "notes.txt").write_text("a stray file of the old run")
    (out / "comparison.png").write_bytes(b"an old plot")
    done = train(dataclasses.replace(config, seed=1, overwrite=True), progress=False)
    assert done.path == out and sorted(p.name for p in out.iterdir()) == first
    assert json.loads((out / "config.json").read_text())["seed"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
