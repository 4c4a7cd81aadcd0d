"""What the ``pcm`` command prints, beyond its results' own text: a line on stdout that
a closed pipe (``pcm ik ... | head -1``) does not turn into an error (the command's exit
code stays that of its result), one-line messages, Ctrl-C's "interrupted", and an
internal error's traceback."""

from __future__ import annotations

import os
import sys

__all__ = ["EXIT_INTERRUPTED", "one_line", "out", "interrupted", "internal_error"]

#: The exit code of a command stopped by Ctrl-C (SIGINT): 128 + 2, as shells report it.
EXIT_INTERRUPTED = 130


def one_line(message) -> str:
    """An error message on one line (argv tokens or file names may hold line breaks)."""
    return str(message).replace("\r", "\\r").replace("\n", "\\n")


def pipe_closed() -> None:
    """The reader of stdout went away: what is printed from now on is dropped (so that
    Python's flush at exit does not fail)."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def out(text: str) -> bool:
    """Print ``text`` (and flush); False where stdout's reader has gone (a broken pipe),
    which is not an error of the command's: its exit code stays that of its result."""
    try:
        print(text, flush=True)
        return True
    except BrokenPipeError:
        pipe_closed()
        return False


def interrupted() -> int:
    """Ctrl-C: one line on stderr, no traceback; returns EXIT_INTERRUPTED (130).

    CPython remembers a KeyboardInterrupt that passed through a nested ``PyRun_*`` call
    (numba's import has one) and then ends the process by SIGINT whatever the exit code
    (a subprocess sees -2, not 130); an empty ``PyRun_SimpleString`` clears that."""
    try:
        print("\npcm: interrupted", file=sys.stderr, flush=True)
    except OSError:
        pass
    try:
        import ctypes
        ctypes.pythonapi.PyRun_SimpleString(b"")
    except (ImportError, AttributeError, OSError):
        pass
    return EXIT_INTERRUPTED


def internal_error(code: int) -> int:
    """Print the traceback of an unexpected exception as the bug it is; returns ``code``."""
    import traceback
    traceback.print_exc()
    print("pcm: internal error (a bug in pcm, not in your input): please report it with "
          "the command line and the traceback above", file=sys.stderr)
    return code
