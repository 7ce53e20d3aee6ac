"""``python -m tentacle_experiments``: the ``tentacle`` command (``cli.main``)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
