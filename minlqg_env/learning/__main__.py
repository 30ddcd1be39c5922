"""``python -m minlqg_env.learning``: the ``minlqg-learn`` command (:mod:`minlqg_env.commands.learning`),
launched by :func:`minlqg_launch.launch` (Ctrl-C while it imports: one line and exit code 130)."""

import sys

from minlqg_launch import launch

if __name__ == "__main__":
    sys.exit(launch("minlqg_env.commands.learning", "python -m minlqg_env.learning"))
