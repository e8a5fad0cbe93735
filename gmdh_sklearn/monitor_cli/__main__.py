"""``python -m gmdh_sklearn.monitor_cli``: the ``gmdh-monitor`` command."""

import sys

from . import main

# Guarded so that importing every module (the numba-cache test walks the
# package) does not run the command.
if __name__ == "__main__":
    sys.exit(main())
