"""Files named by a parameter: reading and writing them, and refusing an output path
whose folder does not exist before a long computation, each failure a
:class:`pcm.model.limits.ParameterError` naming the parameter (the CLI names its
option: ``--csv: cannot write ...``).

Every file pcm writes is whole or absent (:func:`atomic_open`): it is written to a
temporary file in the same folder and renamed over the path only when complete, so an
interrupted or failed write leaves the previous file (or none), never a part. The
rename replaces a symbolic link at the path by the file (the link's target is left as it
was; :func:`writing` warns). A report's folder is replaced the same way as a whole
(:func:`replacing_folder`).
"""

from __future__ import annotations

import errno
import os
import secrets
import shutil
import signal
import threading
import warnings
from contextlib import contextmanager
from pathlib import Path

from ..model.limits import ParameterError, PcmWarning

__all__ = ["reading", "writing", "check_folders", "atomic_open", "write_text",
           "replacing_folder", "folder_target"]

#: The names of the temporary files and folders beside an output (``.NAME.<hex>.part``).
PART = ".part"


def reading(param: str, read):
    """read(), an OSError being a ParameterError naming ``param``."""
    try:
        return read()
    except OSError as e:
        raise ParameterError(param, f"cannot read {e.filename} ({e.strerror or e})") from None


def writing(param: str, path, write) -> None:
    """write(path), an OSError being a ParameterError naming ``param``; a warning says so
    when ``path`` was a symbolic link (the file written replaces the link)."""
    if os.path.islink(path):
        warnings.warn(PcmWarning(param, f"{path} was a symbolic link (to "
                                        f"{os.readlink(path)}): replaced by the file "
                                        f"written; its target is left as it was"), stacklevel=2)
    try:
        write(path)
    except OSError as e:
        raise ParameterError(param, f"cannot write {path} ({e.strerror or e})") from None


def check_folders(paths: dict) -> None:
    """{param: output path or None}: a ParameterError for a path that is empty, is a
    folder, or whose folder does not exist."""
    for param, path in paths.items():
        if path is not None and not (path and os.path.isdir(os.path.dirname(
                os.path.abspath(path)))):
            raise ParameterError(param, f"cannot write {path!r} (no such folder)")
        if path and os.path.isdir(path) and not os.path.islink(path):
            raise ParameterError(param, f"cannot write {path!r} (it is a folder; give a "
                                        f"file name)")


def _part(path: Path) -> Path:
    return path.with_name(f".{path.name}.{secrets.token_hex(4)}{PART}")


@contextmanager
def _no_interrupt():
    """SIGINT held back (delivered at the end) while a few renames finish together."""
    main = threading.current_thread() is threading.main_thread()
    if main and hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    else:
        yield


@contextmanager
def atomic_open(path, mode: str = "w", **kw):
    """``open(path, mode, **kw)`` ("w" or "wb") of a temporary file beside ``path``, renamed
    to ``path`` when the block ends without an exception (the file is then whole on
    disk: flushed and synced) and removed when it raises (``path`` then keeps what it
    had). The new file gets the mode bits of the file it replaces, else the umask's.
    Raises IsADirectoryError when ``path`` is a folder, OSError when the folder cannot
    be written."""
    if mode not in ("w", "wb"):
        raise ValueError(f"mode: expected 'w' or 'wb', got {mode!r}")
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        raise IsADirectoryError(errno.EISDIR, "it is a folder", str(path))
    part = _part(path)
    fd = os.open(part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with open(fd, mode, **kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        try:
            if path.is_file() and not path.is_symlink():
                os.chmod(part, path.stat().st_mode & 0o7777)
        except OSError:
            pass
        os.replace(part, path)
    except BaseException:
        try:
            os.unlink(part)
        except OSError:
            pass
        raise


def write_text(path, text: str, encoding: str = "utf-8") -> None:
    """``text`` written to ``path`` whole or not at all (:func:`atomic_open`)."""
    with atomic_open(path, "w", encoding=encoding, newline="") as f:
        f.write(text)


def folder_target(out) -> Path:
    """The folder that :func:`replacing_folder` replaces for ``out``: ``out`` (absolute),
    or the folder a symbolic link ``out`` points to."""
    out = Path(out)
    return Path(os.path.realpath(out) if out.is_symlink() else os.path.abspath(out))


@contextmanager
def replacing_folder(out, previous=lambda names: not names, param: str = "out"):
    """A new, empty folder beside ``out`` to write into (yielded as a Path); when the block
    ends without an exception it replaces ``out`` as a whole (the old folder is removed,
    the new one renamed in its place), and when it raises it
    is removed and ``out`` keeps what it had, so ``out`` never mixes two runs.

    ``previous(names)``: whether a folder ``out`` that exists, holding the files
    ``names``, may be replaced (default: only an empty one); else a ParameterError
    naming ``param``, raised before the block runs. A symbolic link ``out`` to a folder
    is followed: its target, :func:`folder_target`, is replaced (the link is kept). The
    current folder and its parents are refused (replacing them would pull the folder
    from under the shell that runs pcm)."""
    out, final = Path(out), folder_target(out)
    cwd = Path(os.path.realpath(os.getcwd()))
    if Path(os.path.realpath(final)) in (cwd, *cwd.parents):
        raise ParameterError(param, f"cannot replace {out}: it is the current folder or "
                                    f"holds it; give a new folder")
    if final.exists() and not final.is_dir():
        raise ParameterError(param, f"cannot write the folder {out} (a file of that name "
                                    f"exists)")
    if final.is_dir():
        names = sorted(p.name for p in final.iterdir())
        if not previous(names):
            shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
            raise ParameterError(param, f"{out} holds files that are not a previous report's "
                                        f"({shown}); give a new or empty folder")
    if not final.parent.is_dir():
        final.parent.mkdir(parents=True, exist_ok=True)
    tmp = _part(final)
    tmp.mkdir(0o777)                     # the umask's mode bits, as mkdir gives
    try:
        yield tmp
        old = _part(final) if final.exists() else None
        with _no_interrupt():
            if old is not None:
                os.rename(final, old)
            os.rename(tmp, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
