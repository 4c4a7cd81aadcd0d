"""The ``pcm`` console script's entry (and ``python -m pcm``): runs the command in the
resident process of ``pcm daemon start`` when one serves this version of pcm
(:mod:`pcm.resident`), else in this process (:mod:`pcm.cli`). Imports only the standard
library until it knows which."""

from __future__ import annotations

import os
import sys

from . import resident

__all__ = ["main"]


def main(argv: list[str] | None = None) -> None:
    """Run ``argv`` (default: the command line) and exit with its exit code. ``pcm daemon
    ...`` and, with ``PCM_RESIDENT=0``, every command run in this process."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] != ["daemon"] and os.environ.get("PCM_RESIDENT", "1") != "0" and \
            resident.available():
        code = resident.forward(argv)
        if code is not None:
            sys.exit(code)
    from .cli import main as run
    sys.exit(run(argv))
