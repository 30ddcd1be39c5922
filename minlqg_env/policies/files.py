"""The saved-policy format: a folder with ``policy.json`` (a manifest: format, kind, game) and component files.

:class:`SavablePolicy` is the base of the policies that save themselves in it;
:func:`minlqg_env.policies.load_policy` reads every kind back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from minlqg_env.io import atomic_write_json
from minlqg_env.policies.base import ObservationPolicy

__all__ = ["POLICY_FILE", "POLICY_FORMAT", "SavablePolicy", "write_policy_file"]

POLICY_FILE = "policy.json"
"""The manifest of a saved policy folder."""

POLICY_FORMAT = "minlqg-learning-policy"
"""The ``"format"`` entry of every manifest (the name it had in ``minlqg_env.learning``, kept on disk)."""


def write_policy_file(folder: str | Path, manifest: dict[str, Any]) -> Path:
    """Write ``{"format": POLICY_FORMAT, **manifest}`` as ``folder/policy.json`` (the folder created if needed)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_json(folder / POLICY_FILE, {"format": POLICY_FORMAT, **manifest})
    return folder


class SavablePolicy(ObservationPolicy):
    """An :class:`~minlqg_env.policies.base.ObservationPolicy` that saves itself: ``save(folder)``.

    Subclasses implement ``_manifest(folder) -> dict`` with their ``"kind"`` and what rebuilds them.
    """

    writes_policy_json = True

    def _manifest(self, folder: Path) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def save(self, folder: str | Path) -> Path:
        """Write the policy into ``folder`` (created if needed): ``policy.json`` (+ component files)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        return write_policy_file(folder, {"params": self.params.to_dict(), **self._manifest(folder)})
