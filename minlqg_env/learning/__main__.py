"""``python -m minlqg_env.learning``: the ``minlqg-learn`` command (:mod:`minlqg_env.commands.learning`)."""

import sys

from minlqg_env.commands.learning import main

sys.exit(main())
