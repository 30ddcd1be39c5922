"""``python -m baselines.evaluate``: deprecated since 0.2.0 (removed in 0.3.0); use ``minlqg-evaluate``."""

import sys
import warnings

from minlqg_env.commands.evaluate import main

__all__ = ["main"]
_WHY = "python -m baselines.evaluate is deprecated since 0.2.0 and will be removed in 0.3.0; use minlqg-evaluate"
warnings.warn(_WHY, DeprecationWarning, stacklevel=1 if __name__ == "__main__" else 2)
if __name__ == "__main__":
    sys.exit(main())
