"""numba's JIT for pcm's kernels, with its on-disk cache kept current by public means.

Every kernel is compiled by :func:`njit` (``numba.njit`` with ``cache=True``), whose
cache files go to a folder of pcm's own, named by the digest of all the kernel sources
(:func:`pcm.engine.kernels.binding.source_digest`)::

    $PCM_CACHE_DIR                      if set, else
    $NUMBA_CACHE_DIR/pcm                if set, else
    the user's cache folder /pcm        (~/.cache/pcm, $XDG_CACHE_HOME/pcm,
                                         ~/Library/Caches/pcm, %LOCALAPPDATA%\\pcm)
      └── kernels-<digest>/             numba's files for exactly these sources

numba stamps each cached function with its own file's time and size only, so a kernel
compiled against an older version of a kernel it calls in another file would load as
current and run the old callee. A folder per source digest cannot: any edit of any
kernel moves every kernel to a new, empty folder (the old one can be deleted at will).
numba's own checks (its version, the CPU, each function's signature) still apply inside.

The folder is handed to numba through ``numba.config.CACHE_DIR`` (the documented
``NUMBA_CACHE_DIR`` setting) while each kernel is decorated, and restored at once, so
other numba code in the process keeps its own cache. If the folder cannot be created or
written, or is not the user's alone (another owner, or writable by its group or others:
numba unpickles its files), the kernels compile in memory and pcm says so once on
stderr. pcm creates it with mode 700.

A compile on an empty folder takes about a minute on 2 cores; a first use says so on a
terminal (:func:`announce`).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import sys
from pathlib import Path

import numba

from . import binding

__all__ = ["announce", "cache_folder", "njit"]

log = logging.getLogger("pcm")
_said: set[str] = set()


def _user_cache() -> Path:
    if os.environ.get("PCM_CACHE_DIR"):
        return Path(os.environ["PCM_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "pcm"
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local")) / "pcm"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "pcm"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pcm"


@functools.cache
def cache_folder() -> Path | None:
    """The kernels' cache folder for these sources (created), or None where it cannot be
    written (the kernels then compile in memory; said once on stderr)."""
    folder = _user_cache() / f"kernels-{binding.source_digest()[:16]}"
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        folder.mkdir(mode=0o700, exist_ok=True)
        unsafe = _not_private(folder)
        if unsafe:
            log.warning("pcm: the kernel cache at %s is %s, so its files (which numba "
                        "unpickles) could be another user's; the kernels compile in memory. "
                        "Remove the folder, or make it yours alone (chmod go-w), or set "
                        "PCM_CACHE_DIR to a folder of your own.", folder, unsafe)
            return None
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        log.warning("pcm: cannot write the kernel cache at %s (%s); the kernels compile in "
                    "memory, so every process's first solve waits for numba's compiler "
                    "(about a minute on 2 cores). Set PCM_CACHE_DIR to a writable folder.",
                    folder, e)
        return None
    return folder


def _not_private(folder: Path) -> str:
    """Why ``folder`` is not the user's alone ("owned by uid 0", "writable by others"),
    or "" when it is (or the system has no owners and modes: Windows)."""
    if not hasattr(os, "getuid"):
        return ""
    st = os.stat(folder)
    if st.st_uid != os.getuid():
        return f"owned by uid {st.st_uid}, not you (uid {os.getuid()})"
    if st.st_mode & 0o022:
        who = "others" if st.st_mode & 0o002 else "its group"
        return f"writable by {who} (mode {st.st_mode & 0o777:o})"
    return ""


@contextlib.contextmanager
def _numba_cache_dir(folder: Path):
    # numba.config makes its options module globals at run time (globals()[name] = ...),
    # so its inline types have no CACHE_DIR
    old = numba.config.CACHE_DIR  # type: ignore[attr-defined]  # set at run time
    numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]  # set at run time
    try:
        yield
    finally:
        numba.config.CACHE_DIR = old  # type: ignore[attr-defined]  # set at run time


def njit(func=None, *, cache: bool = False, **options):
    """``numba.njit(cache=..., **options)``; with ``cache=True`` in pcm's cache folder (or
    in memory where it cannot be written). ``@njit`` or ``@njit(...)``; compiled code
    and results are numba's own."""
    def decorate(f):
        folder = cache_folder() if cache else None
        if folder is None:
            return numba.njit(**options)(f)
        with _numba_cache_dir(folder):
            return numba.njit(cache=True, **options)(f)
    return decorate if func is None else decorate(func)


def announce(module: str) -> None:
    """Before the first call of ``module``'s kernels in this process: say on a terminal
    that they compile, unless a process has used them with this cache folder before (a
    marker file ``<module>.used`` in it records that)."""
    if module in _said:
        return
    _said.add(module)
    folder = cache_folder()
    marker = None if folder is None else folder / f"{module}.used"
    if marker is not None and marker.exists():
        return
    if sys.stderr is not None and sys.stderr.isatty():
        print(f"pcm: compiling pcm's {module} kernels for this machine (once: about a "
              "minute on 2 cores; later runs load them from the cache)", file=sys.stderr,
              flush=True)
    if marker is not None:
        with contextlib.suppress(OSError):
            marker.touch()
