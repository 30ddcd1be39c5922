"""``python -m minlqg_env.benchmark``: the sweep command (:mod:`minlqg_env.commands.benchmark`)."""

import sys

from minlqg_env.commands.benchmark import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
