"""The deprecated aliases of 0.2.0: one helper that makes a moved module's old path warn and re-export.

Each alias (``minlqg_env.sb3``, ``baselines.lqr``, ...) is a docstring and a call of :func:`reexport`,
which warns at import time and fills the alias's namespace and ``__all__`` from the new modules. The
new modules are imported after the warning, so an alias of an integration whose framework is missing
still raises that integration's :class:`~minlqg_env.integrations.MissingDependency`.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Mapping, MutableMapping, Sequence
from typing import Any

__all__ = ["SINCE", "UNTIL", "reexport"]

SINCE = "0.2.0"
"""The release that deprecated the old paths."""

UNTIL = "0.3.0"
"""The release that removes them."""


def reexport(namespace: MutableMapping[str, Any], new: str, names: Sequence[str] | Mapping[str, Sequence[str]]) -> None:
    """Make the module whose globals are ``namespace`` (its old path) a deprecated alias of ``new``.

    Parameters
    ----------
    namespace : the alias module's ``globals()``; its ``__name__`` is the old path, named in the warning
    new : the path to import instead, named in the warning
    names : the names the alias exports, from ``new``; or ``{module: [name, ...]}``, the module each comes from

    Warns
    -----
    DeprecationWarning
        ``"<old> is deprecated since 0.2.0 and will be removed in 0.3.0; import <new> instead"``, at the
        line that imports the alias.
    """
    old = namespace["__name__"]
    warnings.warn(
        f"{old} is deprecated since {SINCE} and will be removed in {UNTIL}; import {new} instead",
        DeprecationWarning,
        stacklevel=3,
    )
    exported: list[str] = []
    for module, module_names in names.items() if isinstance(names, Mapping) else [(new, names)]:
        target = importlib.import_module(module)
        namespace.update({name: getattr(target, name) for name in module_names})
        exported.extend(module_names)
    namespace["__all__"] = exported
