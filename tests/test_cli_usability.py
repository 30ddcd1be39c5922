"""What a new user of the commands trips on (issue 21): abbreviated options, hidden defaults,
``1e6`` as an integer, Ctrl-C during start-up, output paths that cannot be written, and progress
bars that fill a log with carriage returns."""

from __future__ import annotations

import argparse
import dataclasses
import functools
import io
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import SLOW_IMPORT, popen_as_in_a_terminal, side_by_side

from minlqg_env import progress
from minlqg_env.commands import arguments
from minlqg_env.commands import benchmark as benchmark_cmd
from minlqg_env.commands import evaluate as evaluate_cmd
from minlqg_env.commands import figures as figures_cmd
from minlqg_env.commands import learning as learning_cmd
from minlqg_env.commands import train as train_cmd

ROOT = Path(__file__).resolve().parents[1]
PARSERS = {
    "train": train_cmd.build_parser,
    "evaluate": evaluate_cmd.build_parser,
    "figures": figures_cmd.build_parser,
    "learn": learning_cmd.build_parser,
    "benchmark": benchmark_cmd.build_parser,
}
MAINS = {
    "train": train_cmd.main,
    "evaluate": evaluate_cmd.main,
    "figures": figures_cmd.main,
    "learn": learning_cmd.main,
    "benchmark": benchmark_cmd.main,
}
UNCREATABLE = Path("/proc/minlqg-no-such-folder")  # no folder can be made there, not even by root
needs_proc = pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs Linux's /proc")


def _error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and err.rstrip().splitlines()[-1] == lines[0], err
    assert "Traceback" not in err
    return lines[0]


def _exit_code(fn, argv) -> int:
    with pytest.raises(SystemExit) as exc:
        fn(argv)
    return exc.value.code


def _options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if a.option_strings and not isinstance(a, argparse._HelpAction)]


# ------------------------------------------------------------------- 1. no abbreviations
ABBREVIATED = [
    ("train", train_cmd.run, ["--timestep", "1000"], "--timesteps"),
    ("train", train_cmd.run, ["--n-agent=8"], "--n-agents"),
    ("evaluate", evaluate_cmd.main, ["--episode", "3"], "--episodes"),
    ("figures", figures_cmd.main, ["--out", "x", "--figure", "fig1"], "--figures"),
    ("learn", learning_cmd.main, ["--iteration", "3"], "--iterations"),
    ("benchmark", benchmark_cmd.main, ["--out", "x", "--worker", "3"], "--workers"),  # passed on to train.py's parser
    ("benchmark", benchmark_cmd.main, ["--out", "x", "--n-agent", "8"], "--n-agents"),
    ("benchmark", benchmark_cmd.main, ["--out", "x", "--sed", "1"], "--seeds"),  # not train.py's --seed
]


@pytest.mark.parametrize(
    ("name", "fn", "argv", "closest"), ABBREVIATED, ids=lambda v: " ".join(v) if isinstance(v, list) else None
)
def test_an_abbreviation_is_refused_with_the_closest_option(name, fn, argv, closest, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _exit_code(fn, argv) == 2
    line = _error_line(capsys)
    assert "unrecognized arguments: " in line and line.endswith(f"did you mean {closest}?"), line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_no_parser_accepts_abbreviations(name):
    parser = PARSERS[name]()
    assert isinstance(parser, arguments.CommandParser) and parser.allow_abbrev is False
    assert isinstance(parser.formatter_class(parser.prog), arguments.HelpFormatter)


def test_the_hint_names_each_unknown_option_and_only_options():
    parser = arguments.command_parser("prog", "a test")
    parser.add_argument("--timesteps", type=int)
    parser.add_argument("--seed", type=int)
    with pytest.raises(SystemExit), pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "stderr", io.StringIO())
        parser.parse_args(["--timestep", "5", "--sed=1", "-3", "--zzzzzzzz"])
    assert parser.closest_option("--zzzzzzzz") is None
    assert arguments._hint(parser, ["--timestep", "5", "--sed=1", "-3", "--zzzzzzzz"]) == (
        "; did you mean --timesteps for --timestep, --seed for --sed?"
    )
    assert arguments._hint(parser, ["1000", "-3"]) == ""


# --------------------------------------------------------------- 2. defaults in --help
NO_DEFAULT = {  # options whose absence means "not asked for", not a value
    "train": {"--model"},
    "evaluate": {"--model", "--finite-n", "--json"},
    "figures": set(),
    "learn": set(),
    "benchmark": set(),
}


def _help_blocks(parser: argparse.ArgumentParser) -> dict[str, str]:
    """The help text of each option, by each of its option strings (wrapped lines joined)."""
    blocks: dict[str, str] = {}
    current: list[str] = []
    for line in parser.format_help().splitlines():
        stripped = line.strip()
        if line.startswith("  -"):
            current = [stripped]
            for option in stripped.split("  ")[0].split(", "):
                blocks[option.split(" ")[0]] = current  # type: ignore[assignment]
        elif line.startswith("   ") and current:
            current.append(stripped)
        else:
            current = []
    return {option: " ".join(lines) for option, lines in blocks.items()}


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_every_option_shows_its_default(name):
    parser = PARSERS[name]()
    blocks = _help_blocks(parser)
    missing = []
    for action in _options(parser):
        option = action.option_strings[-1] if action.option_strings[0].startswith("--no-") else action.option_strings[0]
        text = blocks[action.option_strings[0]]
        flag = isinstance(action, argparse._StoreTrueAction) or action.required
        if flag or option in NO_DEFAULT[name] or action.dest in ("game",):  # --game: the exclusive --preset says
            continue
        if "default" not in text.lower():
            missing.append(option)
    assert not missing, f"{name} --help shows no default for {missing}"
    assert "default: None" not in parser.format_help() and "default: False" not in parser.format_help()


def test_zero_defaults_show_and_lists_read_as_typed():
    text = " ".join(train_cmd.build_parser().format_help().split())
    assert "seed of the training run (default: 0)" in text and "SB3 verbosity (default: 0)" in text
    assert "(default: fig1,fig2,fig3,fig4)" in " ".join(figures_cmd.build_parser().format_help().split())
    assert "(default: 100)" in " ".join(figures_cmd.build_parser().format_help().split())  # --dpi, not 100.0


def test_the_hyperparameter_defaults_come_from_the_table():
    from minlqg_env.training.defaults import DEFAULTS

    text = " ".join(train_cmd.build_parser().format_help().split())
    assert f"minibatch size (default: ppo {DEFAULTS['ppo']['batch_size']}, sac and td3 " in text
    assert f"PPO epochs per rollout (default: ppo {DEFAULTS['ppo']['n_epochs']})" in text


def test_the_learning_commands_timesteps_default_is_the_oracles():
    pytest.importorskip("stable_baselines3")
    import inspect

    from minlqg_env.learning.rl import RLOracle

    assert inspect.signature(RLOracle).parameters["timesteps"].default == learning_cmd.RL_TIMESTEPS
    assert f"(default: {learning_cmd.RL_TIMESTEPS:,}," in " ".join(learning_cmd.build_parser().format_help().split())


# ------------------------------------------------------------ 3. integers written 1e6
def _integer_options() -> list[tuple[str, str, argparse.Action]]:
    out = []
    for name, build in PARSERS.items():
        for action in _options(build()):
            metavar = getattr(action.type, "metavar", "") or ""
            if metavar.startswith("INT") or metavar == "SEED":
                out.append((name, action.option_strings[0], action))
    return out


INTEGER_OPTIONS = _integer_options()


@pytest.mark.parametrize(("name", "option", "action"), INTEGER_OPTIONS, ids=[f"{n} {o}" for n, o, _ in INTEGER_OPTIONS])
def test_every_integer_option_takes_scientific_notation_when_integral(name, option, action):
    kind = action.type
    assert kind("1e3") == 1000 and type(kind("1e3")) is int
    assert kind("2.5e5") == 250_000 and kind("1_000") == 1000 and kind("4.0") == 4
    for text in ("1.5", "1e-3", "2.500001e5", "nan", "inf", "-inf", "1e999999", "True", "x", "", "1e6e2"):
        with pytest.raises(argparse.ArgumentTypeError, match=rf"^expected .*, got {text!r}$"):
            kind(text)


def test_timesteps_1e6_reach_the_training_config():
    args = train_cmd.build_parser().parse_args(["--timesteps", "1e6", "--net-arch", "1.28e2,64"])
    assert args.timesteps == 1_000_000 and type(args.timesteps) is int and args.net_arch == [128, 64]


def test_a_fractional_integer_is_one_error_line(capsys):
    assert _exit_code(train_cmd.run, ["--timesteps", "1.5e0"]) == 2
    assert _error_line(capsys).endswith("argument --timesteps: expected a positive integer, got '1.5e0'")
    assert _exit_code(evaluate_cmd.main, ["--episodes", "1e-3"]) == 2
    assert _error_line(capsys).endswith("argument --episodes: expected a positive integer, got '1e-3'")


# --------------------------------------------------------- 4. Ctrl-C during start-up
BIN = Path(sys.executable).parent  # the console scripts, as pip installs them
PY = sys.executable
STARTUP = [  # (command, a module it imports while starting, the program name)
    ([PY, str(ROOT / "train.py"), "--timesteps", "1000"], "stable_baselines3", "train.py"),
    ([str(BIN / "minlqg-evaluate")], "minlqg_env.policies", "minlqg-evaluate"),
    ([str(BIN / "minlqg-learn")], "minlqg_env.learning", "minlqg-learn"),
    ([str(BIN / "minlqg-benchmark"), "--out", "{tmp}/bench"], "minlqg_env.benchmark", "minlqg-benchmark"),
    ([PY, "-m", "minlqg_env.commands.figures", "--out", "{tmp}/figs"], "minlqg_env.plots.paper", "minlqg-figures"),
]


def _interrupted_while_importing(argv: list[str], module: str, tmp_path: Path) -> tuple[int, str]:
    """Run ``argv``, send a real SIGINT while it imports ``module`` (made slow by a ``sitecustomize``
    hook); return its exit code and stderr."""
    (tmp_path / "sitecustomize.py").write_text(SLOW_IMPORT)
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{ROOT}", MINLQG_SLOW_IMPORT=module)
    env["PYTHONUNBUFFERED"] = "1"
    proc = popen_as_in_a_terminal([a.format(tmp=tmp_path) for a in argv], env, tmp_path)
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if line.startswith(f"importing {module}"):
                break
        else:
            pytest.fail(f"{module} was never imported: {''.join(lines)} {proc.stderr.read()}")
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, stderr


@pytest.mark.parametrize(("argv", "module", "prog"), STARTUP, ids=[s[2] for s in STARTUP])
def test_ctrl_c_during_start_up_is_one_line_and_exit_130(argv, module, prog, tmp_path):
    """A real SIGINT while the command imports ``module``."""
    pytest.importorskip("stable_baselines3")
    if not Path(argv[0]).exists():
        pytest.skip(f"{argv[0]} is not installed")
    code, stderr = _interrupted_while_importing(argv, module, tmp_path)
    assert code == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: interrupted"), stderr


PYTHON_M = [
    "minlqg_env.benchmark",
    "minlqg_env.learning",
    "minlqg_env.suite",
    *(f"minlqg_env.commands.{name}" for name in ("train", "evaluate", "figures", "learning", "benchmark")),
]


@pytest.mark.parametrize("module", PYTHON_M)
def test_ctrl_c_while_python_m_imports_the_package_is_one_line_and_exit_130(module, tmp_path):
    """``python -m minlqg_env.X``: runpy imports ``minlqg_env`` (its ``__init__`` and what that
    imports, here the slowed ``minlqg_env.env``) before any line of ``X``."""
    code, stderr = _interrupted_while_importing([PY, "-m", module, "--help"], "minlqg_env.env", tmp_path)
    assert code == 130, stderr
    assert stderr.splitlines() == [f"python -m {module}: interrupted before anything was written"], stderr


def _main_blocks() -> dict[str, str]:
    """The source of every ``if __name__ == "__main__":`` block of the package, by file."""
    import ast

    out = {}
    for path in sorted((ROOT / "minlqg_env").rglob("*.py")):
        source = path.read_text(encoding="utf-8")
        for node in ast.parse(source).body:
            if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
                out[path.relative_to(ROOT).as_posix()] = ast.unparse(node)
    return out


def test_every_python_m_entry_of_the_package_is_tested_and_hands_ctrl_c_to_its_main():
    """A runnable module's ``__main__`` block ends with :func:`minlqg_launch.run` or ``launch``: after
    the package's guard, Ctrl-C in the command is the command's own (what it kept), not "before
    anything was written"; and each is in :data:`PYTHON_M`."""
    blocks = _main_blocks()
    modules = {f.removesuffix(".py").removesuffix("/__main__").replace("/", ".") for f in blocks}
    assert modules == set(PYTHON_M)
    bad = [f for f, block in blocks.items() if not re.search(r"\b(run|launch)\(", block)]
    assert not bad, f"their __main__ block does not go through minlqg_launch: {bad}"


@pytest.mark.filterwarnings("ignore:.*found in sys.modules after import of package:RuntimeWarning")  # in-process
@pytest.mark.parametrize("module", PYTHON_M)
def test_every_python_m_entry_runs_its_command(module, monkeypatch, capsys):
    """``python -m <module> --help`` (its ``__main__`` block, run in-process as runpy runs it) prints
    the command's help and exits 0: the block calls the command's own ``main``."""
    import runpy

    monkeypatch.setattr(sys, "argv", [module, "--help"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_module(module, run_name="__main__", alter_sys=False)
    assert exc.value.code == 0, capsys.readouterr().err
    assert capsys.readouterr().out.startswith("usage:")


CHECK_SIGINT = "import signal; print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)"


def test_a_program_that_imports_the_package_keeps_python_s_ctrl_c(tmp_path):
    """``import minlqg_env`` in a program (``python -c``, or ``python -m`` of another package whose
    ``__init__`` imports it) leaves the SIGINT handler to Python."""
    (tmp_path / "userpkg").mkdir()
    (tmp_path / "userpkg" / "__init__.py").write_text("import minlqg_env\n")
    (tmp_path / "userpkg" / "__main__.py").write_text(CHECK_SIGINT + "\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{ROOT}")
    for argv in ([PY, "-c", f"import minlqg_env; {CHECK_SIGINT}"], [PY, "-m", "userpkg"]):
        proc = popen_as_in_a_terminal(argv, env, tmp_path)  # not SIGINT ignored, as in a background CI job
        stdout, stderr = proc.communicate(timeout=60)
        assert stdout.strip() == "True", (argv, stdout, stderr)


@pytest.mark.parametrize(
    ("argv", "orig_argv", "module"),
    [
        (["-m"], ["py", "-m", "minlqg_env.suite"], "minlqg_env.suite"),
        (["-m", "--help"], ["py", "-X", "importtime", "-m", "minlqg_env.benchmark", "--help"], "minlqg_env.benchmark"),
        (["-m", "-m"], ["py", "-Imminlqg_env.commands.train", "-m"], "minlqg_env.commands.train"),
        (["-m"], ["py", "-m", "minlqg_env"], "minlqg_env"),
        (["-m", "minlqg_env.suite"], ["py", "-m", "userpkg", "minlqg_env.suite"], None),
        (["-m"], ["py", "-m", "minlqg_envx"], None),
        (["/usr/bin/minlqg-train"], ["py", "/usr/bin/minlqg-train"], None),
        (["-c"], ["py", "-c", "import minlqg_env"], None),
    ],
)
def test_python_m_module_names_only_a_module_of_the_package(argv, orig_argv, module, monkeypatch):
    import minlqg_launch

    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.setattr(sys, "orig_argv", orig_argv)
    assert minlqg_launch.python_m_module("minlqg_env") == module


@pytest.mark.parametrize("name", sorted(MAINS))
def test_ctrl_c_anywhere_in_a_command_returns_130(name, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sys.modules[PARSERS[name].__module__], "build_parser", interrupted)
    try:
        code = MAINS[name]([])
    except KeyboardInterrupt:  # not caught: fail this test, not the whole session
        pytest.fail(f"{name}: Ctrl-C while starting escapes main()")
    assert code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ": interrupted" in err[0], err


# ------------------------------------------------ 5. output paths checked before any work
def _no_work(monkeypatch):
    """Make the work itself fail the test: a check that comes after it is too late."""

    def work(*args, **kwargs):
        raise AssertionError("the command started working before checking its output paths")

    import minlqg_env.evaluation
    import minlqg_env.learning
    import minlqg_env.plots.paper
    import minlqg_env.training

    monkeypatch.setattr(minlqg_env.evaluation, "evaluate", work)
    monkeypatch.setattr(minlqg_env.evaluation, "finite_n_study", work)
    monkeypatch.setattr(minlqg_env.learning, "fictitious_play", work)
    monkeypatch.setattr(minlqg_env.training, "train", work)
    monkeypatch.setattr(minlqg_env.plots.paper, "figure_distribution", work)
    monkeypatch.setattr(minlqg_env.plots.paper, "figure_fixed_points", work)


OUTPUTS = [  # (command, argv, the option named in the error)
    ("train", ["--out", "{bad}/run"], "--out"),
    ("train", ["--out", "{bad}"], "--out"),
    ("evaluate", ["--json", "{bad}/report.json"], "--json"),
    ("evaluate", ["--json", "/proc/report.json"], "--json"),
    ("evaluate", ["--finite-n", "2,5", "--json", "{bad}/study.json"], "--json"),
    ("figures", ["--out", "{bad}/figs"], "--out"),
    ("learn", ["--out", "{bad}/run"], "--out"),
    ("benchmark", ["--out", "{bad}/sweep"], "--out"),
]


@needs_proc
@pytest.mark.parametrize(
    ("name", "argv", "option"), OUTPUTS, ids=lambda v: " ".join(v) if isinstance(v, list) else None
)
def test_an_output_path_that_cannot_be_made_is_one_error_line_before_any_work(
    name, argv, option, tmp_path, monkeypatch, capsys
):
    pytest.importorskip("stable_baselines3")
    _no_work(monkeypatch)
    monkeypatch.chdir(tmp_path)
    argv = [a.format(bad=UNCREATABLE) for a in argv]
    run = train_cmd.run if name == "train" else MAINS[name]
    assert _exit_code(run, argv) == 2
    line = _error_line(capsys)
    assert f"error: {option} " in line and ("cannot write into /proc" in line or "not writable" in line), line
    assert list(tmp_path.iterdir()) == []


@needs_proc
def test_eval_only_checks_its_out_before_scoring(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    run = tmp_path / "run"
    tiny = ["--n-agents", "8", "--n-steps", "10", "--timesteps", "160", "--eval-agents", "20", "--eval-episodes", "1"]
    train_cmd.run(
        [*tiny, "--no-progress", "--max-train-minutes", "0", "--no-baselines", "--no-plot", "--out", str(run)]
    )
    capsys.readouterr()
    import minlqg_env.training.scoring

    def work(*args, **kwargs):
        raise AssertionError("scored before checking --out")

    monkeypatch.setattr(minlqg_env.training.scoring, "score_and_report", work)
    argv = ["--eval-only", "--model", str(run), "--out", str(UNCREATABLE / "scored")]
    assert _exit_code(train_cmd.run, argv) == 2
    assert "error: --out /proc/minlqg-no-such-folder/scored: cannot write into /proc" in _error_line(capsys)


def test_a_writable_folder_passes_the_probe_and_keeps_nothing(tmp_path):
    from minlqg_env.training.folders import writable_dir_problem, writable_file_problem

    assert writable_dir_problem(tmp_path / "a" / "b", "--out") is None
    assert writable_file_problem(tmp_path / "report.json", "--json") is None
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------ 6. progress bars in a log
def test_a_piped_stream_gets_lines_not_a_bar():
    stream = io.StringIO()
    assert not progress.is_interactive(stream) and progress.terminal_bar(10, "x", file=stream) is None
    bar = progress.progress_bar(10, "x", file=stream)
    assert isinstance(bar, progress.LineProgress)


def test_line_progress_prints_at_most_one_line_per_tenth():
    stream = io.StringIO()
    bar = progress.LineProgress(1000, "evaluate zero", unit="step", file=stream)
    for _ in range(1000):
        bar.update()
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("evaluate zero: 100% (1000/1000 step, ")
    assert "\r" not in stream.getvalue()
    few = io.StringIO()
    bar = progress.LineProgress(3, "fictitious-play", file=few)
    for i in range(3):
        bar.set_postfix(exploitability=i)
        bar.update()
    assert few.getvalue().splitlines()[0].startswith("fictitious-play: 33% (1/3 it, ")
    assert len(few.getvalue().splitlines()) == 3 and few.getvalue().splitlines()[-1].endswith(", exploitability=2")
    slow = io.StringIO()
    bar = progress.LineProgress(100, "throttled", file=slow, min_seconds=3600)
    for _ in range(100):
        bar.update()
    assert slow.getvalue().splitlines() == [slow.getvalue().splitlines()[-1]]  # only the last line
    over = io.StringIO()
    bar = progress.LineProgress(100, "training", file=over)
    for _ in range(30):
        bar.update(256)  # a rollout overshoots the total
    assert over.getvalue().splitlines() == ["training: 100% (256/100 it, 0 s)"]  # never above 100%
    interrupted = io.StringIO()
    bar = progress.LineProgress(100, "interrupted", file=interrupted, min_seconds=3600)
    bar.update(50)
    bar.close()
    assert interrupted.getvalue() == ""


def test_the_solver_bar_in_a_log_has_no_carriage_returns(capsys):
    from minlqg_env.mfg.budget import progress_bar

    bar = progress_bar(20, True, 0.0, "particles")
    for _ in range(20):
        bar.update()
    bar.close()
    err = capsys.readouterr().err
    assert "\r" not in err and err.splitlines()[-1].startswith("particles: 100% (20/20 step")


def _piped(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("COLUMNS", None)
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


PIPED = [  # (command line, a line expected on stdout or stderr)
    (
        [
            "-m",
            "minlqg_env.commands.evaluate",
            "--policy",
            "zero",
            "--n-agents",
            "20",
            "--n-steps",
            "10",
            "--episodes",
            "2",
        ],
        "evaluate zero: 100% (20/20 step",
    ),
    (
        [
            "-m",
            "minlqg_env.learning",
            "--iterations",
            "2",
            "--n-agents",
            "20",
            "--n-steps",
            "10",
            "--episodes",
            "1",
            "--out",
            "learn",
        ],
        ": 100% (2/2 it",
    ),
    (
        [
            str(ROOT / "train.py"),
            "--n-agents",
            "8",
            "--n-steps",
            "10",
            "--timesteps",
            "160",
            "--eval-agents",
            "20",
            "--eval-episodes",
            "1",
            "--max-train-minutes",
            "0",
            "--no-baselines",
            "--no-plot",
            "--out",
            "run",
        ],
        "training: 100% (160/160 agent-steps",
    ),
]


FIG4 = ["-m", "minlqg_env.commands.figures", "--out", "figs", "--figures", "fig4", "--qs", "0,25"]


@pytest.fixture(scope="module")
def piped_runs(tmp_path_factory):
    """The commands of ``PIPED`` and the fig4 sweep, piped, two at a time (each is mostly its start-up's imports):
    ``{name: completed process}``."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("tqdm")
    pytest.importorskip("matplotlib")
    runs = {**{name: argv for name, (argv, _) in zip(PIPED_IDS, PIPED, strict=True)}, "fig4": FIG4}
    return side_by_side(
        {name: functools.partial(_piped, argv, tmp_path_factory.mktemp(name)) for name, argv in runs.items()}
    )


PIPED_IDS = ["evaluate", "learn", "train"]


@pytest.mark.parametrize(
    ("name", "expected"), [(name, e) for name, (_, e) in zip(PIPED_IDS, PIPED, strict=True)], ids=PIPED_IDS
)
def test_piped_commands_print_progress_lines_without_carriage_returns(name, expected, piped_runs):
    done = piped_runs[name]
    assert done.returncode == 0, done.stderr
    assert "\r" not in done.stdout and "\r" not in done.stderr
    assert expected in done.stdout + done.stderr, done.stdout + done.stderr


def test_the_fig4_sweep_in_a_log_has_no_carriage_returns(piped_runs):
    done = piped_runs["fig4"]
    assert done.returncode == 0, done.stderr
    assert "\r" not in done.stderr and ": 100% (2/2 Q" in done.stderr, done.stderr


# ------------------------------------------------------------------------------ the suite's game names
@pytest.mark.parametrize("name", ["train", "evaluate", "learn"])
def test_every_game_command_takes_every_suite_game_and_random_games(name):
    from minlqg_env import suite
    from minlqg_env.commands.game_options import game_from_args, game_tag

    parser = PARSERS[name]()
    for game in suite.names():
        for option in ("--game", "--preset"):
            args = parser.parse_known_args([option, game])[0]
            assert game_from_args(args) == suite.load(game) and game_tag(args) == game
    args = parser.parse_known_args(["--game", "random:4", "--Q", "2"])[0]
    played = suite.random_game(4)
    assert game_from_args(args) == played.replace(types=tuple(dataclasses.replace(t, Q=2.0) for t in played.types))
    assert game_tag(args) == "random-4-Q2"


@pytest.mark.parametrize(
    ("name", "argv", "message"),
    [
        ("train", ["--game", "mixd-2"], "invalid game: unknown game 'mixd-2'; did you mean 'mixed-2'?"),
        ("evaluate", ["--game", "random:x"], "expected random:SEED or random:A-B"),
        ("learn", ["--game", "random:2-5"], "random:A-B is for a list of games"),
        ("train", ["--preset", "mixd-2"], "argument --preset: invalid choice: 'mixd-2'"),
    ],
)
def test_a_bad_game_name_is_one_error_line(name, argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _exit_code(MAINS[name], argv) == 2
    assert message in _error_line(capsys)
    assert not any(tmp_path.iterdir())
