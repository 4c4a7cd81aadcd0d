"""``python -m pcm.app.cli ...``: the ``pcm`` command."""
import sys

from . import main

sys.exit(main())
