"""``python -m gmdh_sklearn.monitor_cli``: the ``gmdh-monitor`` command."""

import sys

from . import main

sys.exit(main())
