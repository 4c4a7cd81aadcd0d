"""``python -m pcm ...``: the ``pcm`` command (:func:`pcm.cli.main`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
