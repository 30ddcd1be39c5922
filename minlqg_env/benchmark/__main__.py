"""``python -m minlqg_env.benchmark``: the sweep command (:mod:`minlqg_env.commands.benchmark`), launched
by :func:`minlqg_launch.launch` (Ctrl-C while it imports: one line and exit code 130)."""

import sys

from minlqg_launch import launch

if __name__ == "__main__":
    sys.exit(launch("minlqg_env.commands.benchmark", "python -m minlqg_env.benchmark"))
