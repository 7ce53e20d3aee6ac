"""``python -m tentacle_experiments``: the ``tentacle`` command (``cli.main``)."""

from .cli import main

if __name__ == "__main__":
    main()
