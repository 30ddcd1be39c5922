"""One home per RL framework: the env adapters, policy loaders and callbacks of each.

* :mod:`minlqg_env.integrations.sb3` -- stable-baselines3 (``pip install "minlqg_env[train]"``):
  :class:`~minlqg_env.integrations.sb3.MinLQGVecEnv`, ``BestResponseVecEnv``, ``SB3Policy``,
  ``ExploitabilityCallback``;
* :mod:`minlqg_env.integrations.torchrl` -- TorchRL (``pip install "minlqg_env[torchrl]"``):
  ``MinLQGTorchEnv``, ``TorchRLPolicy``;
* :mod:`minlqg_env.integrations.benchmarl` -- BenchMARL tasks (``pip install "minlqg_env[torchrl]"``);
* :mod:`minlqg_env.integrations.rllib` -- RLlib (``pip install "minlqg_env[rllib]"``):
  ``MinLQGMultiAgentEnv``, ``ppo_config``, ``RLlibPolicy``.

Each subpackage imports its framework behind a guard (:func:`require`): without the framework,
importing it raises :class:`MissingDependency`, an ``ImportError`` whose message names the extra
to install. This package itself imports nothing heavy (no torch, no framework); neither does
:mod:`minlqg_env.integrations.policy_base`, the base of the three policy loaders.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRAS", "MissingDependency", "require"]

EXTRAS = {"sb3": "train", "torchrl": "torchrl", "benchmarl": "torchrl", "rllib": "rllib"}
"""The extra of ``pyproject.toml`` that installs each integration's framework."""


class MissingDependency(ImportError):
    """An integration's framework is not installed; the message names the extra to install.

    Attributes
    ----------
    name : str
        The module that could not be imported (as ``ImportError.name``).
    extra : str
        The extra that installs it (``pip install "minlqg_env[<extra>]"``).
    """

    def __init__(self, message: str, *, name: str, extra: str) -> None:
        super().__init__(message, name=name)
        self.extra = extra


def require(integration: str, *modules: str) -> list[ModuleType]:
    """Import ``modules`` for ``integration`` (a key of :data:`EXTRAS`), in order; return them.

    Raises
    ------
    MissingDependency
        If one of them (or a module it needs) is not installed: the message names the missing
        module and ``pip install "minlqg_env[<extra>]"``.
    """
    extra = EXTRAS[integration]
    imported = []
    for module in modules:
        try:
            imported.append(importlib.import_module(module))
        except ModuleNotFoundError as exc:
            missing = exc.name or module
            raise MissingDependency(
                f"minlqg_env.integrations.{integration} needs {module} ({missing!r} is not installed): "
                f'pip install "minlqg_env[{extra}]"',
                name=missing,
                extra=extra,
            ) from exc
    return imported
