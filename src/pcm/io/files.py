"""Files named by a parameter: reading and writing them, and refusing an output path
whose folder does not exist before a long computation, each failure a
:class:`pcm.model.limits.ParameterError` naming the parameter (the CLI names its
option: ``--csv: cannot write ...``)."""

from __future__ import annotations

import os

from ..model.limits import ParameterError

__all__ = ["reading", "writing", "check_folders"]


def reading(param: str, read):
    """read(), an OSError being a ParameterError naming ``param``."""
    try:
        return read()
    except OSError as e:
        raise ParameterError(param, f"cannot read {e.filename} ({e.strerror or e})") from None


def writing(param: str, path, write) -> None:
    """write(path), an OSError being a ParameterError naming ``param``."""
    try:
        write(path)
    except OSError as e:
        raise ParameterError(param, f"cannot write {path} ({e.strerror or e})") from None


def check_folders(paths: dict) -> None:
    """{param: output path or None}: a ParameterError for a path that is empty or whose
    folder does not exist."""
    for param, path in paths.items():
        if path is not None and not (path and os.path.isdir(os.path.dirname(
                os.path.abspath(path)))):
            raise ParameterError(param, f"cannot write {path!r} (no such folder)")
