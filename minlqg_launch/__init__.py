"""The console scripts' entry points: Ctrl-C at any instant prints one line and exits with code 130.

A console script (``minlqg-train``, ...) imports its command before it runs it, and those imports
(``import minlqg_env``: numpy, SciPy, Gymnasium; then torch and stable-baselines3) take a second or
more, outside the command's own Ctrl-C handling (:func:`minlqg_env.commands.arguments.interruptible`).
So the entry points live here, outside the ``minlqg_env`` package, in a module that imports
nothing at all at import time: :func:`launch` imports the command with a SIGINT handler that
prints ``<prog>: interrupted before anything was written`` and exits with code 130 at once (no
``KeyboardInterrupt`` is raised inside an import, where a C extension could turn it into another
error), then restores Python's handler and runs the command's ``main``, which says what it kept
on a later Ctrl-C. ``python train.py`` goes through :func:`launch` too.

``python -m minlqg_env.<module>`` imports the package ``minlqg_env`` (runpy imports the parents of
the module it runs, ``sys.argv[0]`` being ``"-m"`` meanwhile) before any code of the module: the
package's ``__init__`` calls :func:`guard_python_m` first, which installs the same handler, only in
that case (``import minlqg_env`` in a program is left alone), and the ``__main__`` blocks of the
package's runnable modules end with :func:`run` (or :func:`launch`), which hands Ctrl-C back to the
command's ``main``.

What no package can cover: the first ~20-40 ms, while the interpreter itself starts (``site``),
and the last moments of its shutdown, once the command's work is done and printed, after CPython
has restored the default action of SIGINT (the process then ends silently, killed by the signal).
"""

import sys

__all__ = [
    "AFTER",
    "BEFORE",
    "COMMANDS",
    "benchmark",
    "evaluate",
    "figures",
    "guard_python_m",
    "launch",
    "learn",
    "python_m_module",
    "run",
    "train",
]

COMMANDS = {
    "minlqg-train": "minlqg_env.commands.train",
    "minlqg-evaluate": "minlqg_env.commands.evaluate",
    "minlqg-figures": "minlqg_env.commands.figures",
    "minlqg-learn": "minlqg_env.commands.learning",
    "minlqg-benchmark": "minlqg_env.commands.benchmark",
}
"""The console scripts and the command module whose ``main(argv) -> int`` each runs."""


BEFORE = "interrupted before anything was written"
AFTER = "interrupted while exiting, its work done"


def _say(prog: str, message: str) -> None:
    try:
        sys.stdout.flush()
        print(f"{prog}: {message}", file=sys.stderr, flush=True)
    except BaseException:  # noqa: BLE001 - a second Ctrl-C, a closed pipe: the exit code still tells
        pass


def _answer_sigint(prog: str, message: str | None) -> None:
    """SIGINT from now on: ``<prog>: <message>`` and exit code 130 at once (``None``: Python's
    ``KeyboardInterrupt``). Left alone when SIGINT was not Python's (ignored in a background job)."""
    import os
    import signal

    def stop(signum, frame) -> None:  # noqa: ANN001
        _say(prog, message)
        os._exit(130)

    if signal.getsignal(signal.SIGINT) in (signal.default_int_handler, _answer_sigint.handler):
        _answer_sigint.handler = signal.default_int_handler if message is None else stop
        signal.signal(signal.SIGINT, _answer_sigint.handler)


_answer_sigint.handler = None


def launch(module: str, prog: str, argv: list[str] | None = None) -> int:
    """Import ``module`` and return ``module.main(argv)`` (``argv`` default: ``sys.argv[1:]``), for a
    console script: Ctrl-C while importing prints ``<prog>: interrupted before anything was written``
    on stderr and gives 130; then as :func:`run`."""
    try:
        _answer_sigint(prog, BEFORE)
        __import__(module)
    except KeyboardInterrupt:  # before the handler was set
        _say(prog, BEFORE)
        return 130
    return run(sys.modules[module].main, prog, argv)


def run(main, prog: str, argv: list[str] | None = None) -> int:  # noqa: ANN001 - a command's main
    """Return ``main(argv)`` (``argv`` default: ``sys.argv[1:]``), its imports done: while ``main``
    runs, ``main`` answers Ctrl-C (Python's handler; a ``KeyboardInterrupt`` it lets through prints
    ``<prog>: interrupted before anything was written`` and gives 130); after ``main`` returned (the
    interpreter's shutdown), Ctrl-C prints ``<prog>: interrupted while exiting, its work done`` and
    exits with 130 at once."""
    try:
        _answer_sigint(prog, None)
        code = main(None if argv is None else list(argv))
    except KeyboardInterrupt:  # let through by main
        _say(prog, BEFORE)
        return 130
    _answer_sigint(prog, AFTER)
    return code


def python_m_module(package: str) -> str | None:
    """The module that ``python -m`` is about to run, while runpy imports its parent packages
    (``sys.argv[0] == "-m"``), when it is ``package`` or inside it; else ``None``.

    ``sys.orig_argv`` ends with the module's name (``-m NAME`` or ``-mNAME``) and then
    ``sys.argv[1:]``, the module's own arguments."""
    argv, orig = sys.argv, getattr(sys, "orig_argv", [])
    if argv[:1] != ["-m"] or len(orig) < len(argv) + 1:
        return None
    name = orig[len(orig) - len(argv)]
    if name.startswith("-"):  # -mNAME, or options joined before it (-ImNAME): no short option but m is m
        name = name.split("m", 1)[1]
    return name if name == package or name.startswith(package + ".") else None


def guard_python_m(package: str) -> None:
    """For ``python -m <package>.<module>`` only (:func:`python_m_module`): Ctrl-C from now until
    the module's ``__main__`` block calls :func:`run` prints ``python -m <package>.<module>:
    interrupted before anything was written`` and exits with 130. Called first by the package's
    ``__init__``, before its imports; does nothing on a plain ``import``."""
    module = python_m_module(package)
    if module is not None:
        _answer_sigint(f"python -m {module}", BEFORE)


def _command(name: str):  # noqa: ANN202 - an entry point
    def entry() -> int:
        return launch(COMMANDS[name], name)

    entry.__name__ = entry.__qualname__ = name.removeprefix("minlqg-")
    entry.__doc__ = f"The console script ``{name}``: :func:`launch` of :mod:`{COMMANDS[name]}`."
    return entry


train = _command("minlqg-train")
evaluate = _command("minlqg-evaluate")
figures = _command("minlqg-figures")
learn = _command("minlqg-learn")
benchmark = _command("minlqg-benchmark")
