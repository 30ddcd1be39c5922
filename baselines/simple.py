"""Deprecated since 0.2.0, removed in 0.3.0: use :mod:`minlqg_env.policies` (this is :mod:`minlqg_env.policies.simple`).

Kept so that old imports and old pickled policies (saved mixture components) still load.
"""

from minlqg_env.deprecation import reexport

reexport(globals(), "minlqg_env.policies", ["RandomPolicy", "ZeroControl"])
