"""The project's commands, one module each (their ``main(argv)`` is the console entry point).

* ``minlqg-train`` (also ``python train.py``) -- :mod:`minlqg_env.commands.train`: train an SB3
  population policy and score it, with every baseline, against the exact equilibrium;
* ``minlqg-evaluate`` (also ``python -m baselines.evaluate``) -- :mod:`minlqg_env.commands.evaluate`:
  score baselines or a saved model;
* ``minlqg-figures`` -- :mod:`minlqg_env.commands.figures`: the paper's figures as PNGs;
* ``minlqg-benchmark`` (also ``python -m minlqg_env.benchmark``) -- :mod:`minlqg_env.commands.benchmark`:
  a resumable sweep of algorithms x games x seeds (local processes or Ray).

Shared pieces: :mod:`~minlqg_env.commands.arguments` (argument types and checks, so every bad
value is one ``error:`` line with exit code 2 before any work) and
:mod:`~minlqg_env.commands.game_options` (which game to play).

Importing this package imports nothing heavy (no torch, no matplotlib); the commands import
them when they run.
"""
