"""Reading saved policies back: :func:`load_policy` for every kind of :mod:`minlqg_env.policies.files`.

Best responses are saved as the mean path they answer (a few hundred numbers) and rebuilt exactly on
load; mixtures as their weights and one sub-folder per component; distilled networks as their weights
(exactly, in ``policy.json``); other ``predict`` objects are
pickled (load only folders you wrote).
"""

from __future__ import annotations

import importlib
import json
import pickle
from pathlib import Path
from typing import Any

from minlqg_env.params import MinLQGParams
from minlqg_env.policies.best_response import BestResponsePolicy, DestinationPolicy
from minlqg_env.policies.distilled import DistilledPolicy
from minlqg_env.policies.files import POLICY_FILE, POLICY_FORMAT
from minlqg_env.policies.mixture import MixturePolicy
from minlqg_env.policies.simple import ZeroControl

__all__ = ["load_policy"]


FRAMEWORK_KINDS: dict[str, tuple[str, str]] = {"sb3": ("minlqg_env.integrations.sb3", "SB3BestResponse")}
"""The saved kinds a framework integration writes: kind -> (module, class with ``load(folder)``).

The module is imported by name when such a folder is loaded: the policies sit below the
integrations (which build on them) and import none of them.
"""


def load_policy(folder: str | Path) -> Any:
    """The policy saved in ``folder`` by a ``save(folder)`` of this package (or of an RL oracle's policy)."""
    folder = Path(folder)
    path = folder / POLICY_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no saved policy here (expected {POLICY_FILE})")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != POLICY_FORMAT:
        raise ValueError(f"{path}: not a saved minlqg_env.learning policy")
    kind = manifest.get("kind")
    if kind == "pickle":
        return pickle.loads((folder / manifest["file"]).read_bytes())
    params = MinLQGParams.from_dict(manifest["params"])
    if kind == "zero":
        return ZeroControl(params)
    if kind == "destination":
        return DestinationPolicy(params, manifest["destination"])
    if kind == "best-response":
        return BestResponsePolicy(params, manifest["mean_path"])
    if kind == "distilled":
        return DistilledPolicy.from_manifest(params, manifest)
    if kind == "mixture":
        return MixturePolicy(
            params, [load_policy(folder / name) for name in manifest["components"]], manifest["weights"]
        )
    if kind in FRAMEWORK_KINDS:
        module, name = FRAMEWORK_KINDS[kind]
        return getattr(importlib.import_module(module), name).load(folder)
    raise ValueError(f"{path}: unknown policy kind {kind!r}")
