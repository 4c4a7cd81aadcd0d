"""``python -m pcm ...``: the ``pcm`` command (:func:`pcm.app.cli.main`)."""

import sys

from .app.cli import main

if __name__ == "__main__":
    sys.exit(main())
