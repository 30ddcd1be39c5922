"""``python -m baselines.evaluate``: the scoring command, :mod:`minlqg_env.commands.evaluate`
(also ``minlqg-evaluate``); ``--help`` lists the options."""

import sys

from minlqg_env.commands.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
