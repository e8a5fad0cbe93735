"""``python -m gmdh_sklearn.damadics``: the ``gmdh-damadics`` benchmark CLI."""

import sys

from ._cli import main

if __name__ == "__main__":
    sys.exit(main())
