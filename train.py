"""``python train.py``: the training command, :mod:`minlqg_env.commands.train` (also ``minlqg-train``);
``--help`` lists the options."""

import sys

from minlqg_env.commands.train import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
