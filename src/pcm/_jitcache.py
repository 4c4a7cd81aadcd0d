"""numba's on-disk cache for pcm's kernels, made safe: ``njit`` here replaces numba's.

The checks subclass numba 0.68's cache classes (private API): they are used with that
numba minor only (CHECKED_NUMBA), the one they were written and tested against. With
another numba, pcm uses numba's own cache as it is, and the cases in the table below
behave as "plain numba" says, except a folder that cannot be written at all, which still
compiles in memory (numba's RuntimeError is public behaviour); ``pip install
"numba==0.68.*"`` brings the checks back.

The kernels (``pcm.kernels``) import :func:`njit` from this module instead of from numba. With
``cache=True`` it compiles exactly as numba does and uses numba's cache files and
locations (``NUMBA_CACHE_DIR`` if writable, else the package's ``__pycache__``, else the
user cache folder ``~/.cache/numba``), but survives the cases where plain numba 0.68
crashes or, worse, runs the wrong code (each found by experiment, see
tests/test_jitcache.py):

======================================  =========================  ==========================
case                                    plain numba 0.68           here
======================================  =========================  ==========================
no writable cache folder at all         RuntimeError at import     compiles in memory;
(read-only install, no writable home)   ("no locator available")   says so
``NUMBA_CACHE_DIR`` not writable        silently caches in the     the same; says where
                                        next folder
index file (.nbi) truncated/garbage     EOFError/UnpicklingError   recompiles and rewrites
                                        from the first call        it; says so
data file (.nbc) truncated/garbage      EOFError/UnpicklingError/  the same
                                        OverflowError
data file with flipped bytes            LLVM assertion: the        checksum fails: the same
                                        process aborts
data file of another function, or of    runs that code: silently   owner check fails:
an older source under the same name     wrong results              recompiles; says so
index copied from another function      the same if the bytecode   foreign entries dropped:
                                        differs only in constants  the same
index names a missing data file         recompiles quietly         recompiles; says so
cache folder unusable after import      OSError from the call      compiles in memory;
                                                                   says so
stale: source edited, other numba       recompiles quietly and     the same
version, index written for another      rewrites
source file
a kernel it calls, in another module    runs the old callee's      recompiles quietly
of its folder, edited                   code: silently wrong
======================================  =========================  ==========================

(Code compiled for another CPU is a miss too: numba's index key holds the CPU name and
features.) "Says so" is one line on stderr through the ``pcm`` logger (level WARNING), at
most once per kind of problem per process; further instances are logged at DEBUG.
Configure or silence it with ``logging.getLogger("pcm")``. A cache miss also says, once per
process and only on a terminal, that the kernels compile (:data:`COMPILING`): a first run
would otherwise sit silent for a minute.

Integrity check: every data file written here starts with :data:`MAGIC` and the SHA-256
of its file name and pickled payload, and the payload holds the name of the index it
belongs to, the source stamp (numba's time and size of the kernel's file, and a hash of
every source in its folder) and the index key it was saved under (numba's index key
alone does not tell apart two functions whose bytecode differs only in constants). A
file that fails any check is a cache miss, rewritten by the next save. An ``OSError``
while reading (other than a missing data file) is a miss logged at DEBUG: the folder
itself is unusable, and the save that follows reports it. The index header carries
``numba.__version__ + FORMAT``, so files written by plain numba (or in an older format)
are stale here and vice versa: never misread, only recompiled.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import pickle
import sys

import numba

__all__ = ["FORMAT", "MAGIC", "CHECKED_NUMBA", "PROTECTED", "njit"]

log = logging.getLogger("pcm")

#: Tag appended to numba's version in each index file's header (bump on a format change).
FORMAT = "+pcm2"
#: First bytes of each data file written here; a SHA-256 digest (32 bytes) follows.
MAGIC = b"pcm-nbc1"

#: The numba minor release whose cache internals the checks below subclass, and were
#: tested against (tests/test_jitcache.py). With any other numba, ``njit`` is numba's own
#: (cache=True as numba does it; only a folder that cannot be written at all is still
#: handled, through numba's public behaviour), so pcm depends on no private API there.
CHECKED_NUMBA = "0.68."
PROTECTED = numba.__version__.startswith(CHECKED_NUMBA)

#: Kinds of problem already reported in this process (each is reported once).
_reported: set[str] = set()

#: What compiling in memory costs, for the messages.
COST = "so each run's first solve takes ~30 s longer (2 cores)"
#: Said once per process, on a terminal, when a kernel is not in the cache and compiles.
COMPILING = ("pcm: compiling pcm's kernels for this machine (once: about a minute on 2 "
             "cores; later runs load them from numba's cache in about a second)")


def _report(kind: str, message: str) -> None:
    """Log ``message`` as a warning the first time ``kind`` occurs, at DEBUG after that."""
    if kind in _reported:
        log.debug(message)
    else:
        _reported.add(kind)
        log.warning(message)


class _CorruptEntry(Exception):
    """A cache file whose content fails a check: checksum, owner or foreign entries."""


def _compiling() -> None:
    """Say COMPILING once per process, on stderr if it is a terminal (as the progress
    bars: pipes, files and logs stay clean), before a cache miss compiles."""
    if "compiling" in _reported:
        return
    _reported.add("compiling")
    stream = sys.stderr
    if stream is not None and stream.isatty():
        print(COMPILING, file=stream, flush=True)


def _digest(name: str, raw: bytes) -> bytes:
    return hashlib.sha256(name.encode() + b"\0" + raw).digest()


def _corrupt_message(path: str, e: Exception) -> str:
    reason = str(e) if isinstance(e, _CorruptEntry) else f"{type(e).__name__}: {e}"
    return (f"pcm: numba cache file {path} is damaged ({reason}); recompiling what it "
            "held (a slower first solve) and rewriting it.")


@functools.lru_cache(maxsize=None)
def _folder_digest(folder: str) -> str:
    """SHA-256 of the Python sources in ``folder`` (names and contents). numba stamps a
    cached function with its own file's time and size only, so a kernel compiled with an
    older version of a kernel it calls (inlined or linked into its code), in a sibling
    module, would load as valid: plain numba then runs the old callee. pcm's kernels all
    live in one folder (pcm/kernels), so the folder's sources are what a compiled kernel
    depends on."""
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            with open(os.path.join(folder, name), "rb") as f:
                h.update(name.encode() + b"\0" + f.read() + b"\0")
    return h.hexdigest()


if PROTECTED:  # numba 0.68's cache internals, subclassed (see the module doc)
    from numba.core import caching, config

    class _CheckedCacheFile(caching.IndexDataCacheFile):
        """numba's index + data files, with the integrity checks in the module docstring."""

        def __init__(self, cache_path, filename_base, source_stamp):
            super().__init__(cache_path, filename_base, source_stamp)
            self._version = numba.__version__ + FORMAT

        def _load_index(self):
            try:
                overloads = super()._load_index()  # {} if missing or stale
            except OSError as e:  # the folder is unusable, and the save that follows says so
                log.debug("pcm: cannot read %s (%s)", self._index_path, e)
                return {}
            except Exception as e:  # unreadable content: a miss, and the next save rewrites it
                _report("corrupt", _corrupt_message(self._index_path, e))
                return {}
            # Only this function's data files: numba's save() reuses the name an entry gives,
            # so an index copied from another function would overwrite that one's code.
            mine = self._index_name[:-len("nbi")]
            own = {k: v for k, v in overloads.items() if isinstance(v, str) and v.startswith(mine)}
            if len(own) < len(overloads):
                _report("corrupt", _corrupt_message(self._index_path, _CorruptEntry(
                    "it names data files of another function")))
            return own

        def _owner(self):
            """What a data file must hold besides the code: whose and which version it is."""
            return self._index_name, self._source_stamp

        def save(self, key, data):
            super().save(key, (self._owner(), key, data))

        def load(self, key):
            name = self._load_index().get(key)
            if name is None:
                return None
            path = self._data_path(name)
            try:
                owner, stored_key, data = self._load_data(name)
                if owner != self._owner() or stored_key != key:
                    raise _CorruptEntry("it holds the code of another function or source")
            except FileNotFoundError as e:  # the index names a data file that is not there
                _report("corrupt", _corrupt_message(path, e))
                return None
            except OSError as e:  # the folder is unusable, and the save that follows says so
                log.debug("pcm: cannot read %s (%s)", path, e)
                return None
            except Exception as e:  # a miss: numba compiles, and save_overload rewrites it
                _report("corrupt", _corrupt_message(path, e))
                return None
            return data

        def _save_data(self, name, data):
            raw = self._dump(data)
            with self._open_for_write(self._data_path(name)) as f:
                f.write(MAGIC + _digest(name, raw) + raw)

        def _load_data(self, name):
            with open(self._data_path(name), "rb") as f:
                blob = f.read()
            n = len(MAGIC)
            raw = blob[n + 32:]
            if blob[:n] != MAGIC or blob[n:n + 32] != _digest(name, raw):
                raise _CorruptEntry("its checksum does not match (truncated or overwritten)")
            return pickle.loads(raw)


    class _CheckedCache(caching.FunctionCache):
        """numba's per-function cache with checked files and a save that cannot fail a call.
        Its source stamp covers the function's whole folder (see _folder_digest)."""

        def __init__(self, py_func):
            super().__init__(py_func)
            stamp = (self._impl.locator.get_source_stamp(),
                     _folder_digest(os.path.dirname(os.path.abspath(
                         py_func.__code__.co_filename))))
            self._cache_file = _CheckedCacheFile(self._cache_path, self._impl.filename_base,
                                                 stamp)

        def load_overload(self, sig, target_context):
            data = super().load_overload(sig, target_context)
            if data is None:                     # a miss: numba compiles next
                _compiling()
            return data

        def save_overload(self, sig, data):
            try:
                super().save_overload(sig, data)
            except OSError as e:  # e.g. the folder became read-only or the disk is full
                _report("save", f"pcm: cannot write the numba cache at {self._cache_path} "
                                f"({e}); compiled code is kept in memory only, {COST}. "
                                "Set NUMBA_CACHE_DIR to a writable folder to keep it.")


    def _candidate_dirs(py_func) -> list[str]:
        """The cache folders numba tries for ``py_func``, in its order."""
        path = os.path.abspath(py_func.__code__.co_filename)
        classes = [caching.InTreeCacheLocator, caching.UserWideCacheLocator]
        if config.CACHE_DIR:
            classes.insert(0, caching.UserProvidedCacheLocator)
        return [cls(py_func, path).get_cache_path() for cls in classes]


    def _enable_cache(dispatcher) -> None:
        """Give ``dispatcher`` a :class:`_CheckedCache`, or none if no folder is writable."""
        py_func = dispatcher.py_func
        try:
            cache = _CheckedCache(py_func)
        except RuntimeError as e:  # numba: "cannot cache function ...: no locator available"
            log.debug("numba: %s", e)
            _report("unwritable", f"pcm: no writable numba cache folder (tried "
                                  f"{', '.join(_candidate_dirs(py_func))}); compiling in memory, "
                                  f"{COST}. Set NUMBA_CACHE_DIR to a writable folder to keep "
                                  "compiled code.")
            return
        if config.CACHE_DIR:
            wanted = _candidate_dirs(py_func)[0]
            if os.path.abspath(cache.cache_path) != os.path.abspath(wanted):
                _report("fallback", f"pcm: NUMBA_CACHE_DIR={config.CACHE_DIR} is not writable; "
                                    f"numba caches compiled code in {cache.cache_path} instead.")
        dispatcher._cache = cache  # what numba's Dispatcher.enable_caching() sets


def njit(func=None, *, cache: bool = False, **options):
    """``numba.njit`` (``@njit(...)`` or ``@njit``); ``cache=True`` uses the checked cache
    on numba CHECKED_NUMBA, numba's own cache on any other numba.

    Takes numba's keyword options. Compiled code and results are identical to numba's:
    only where the machine code is stored and read back differs.
    """
    def decorate(f):
        if cache and PROTECTED:
            dispatcher = numba.njit(**options)(f)
            _enable_cache(dispatcher)
            return dispatcher
        if cache:
            try:
                return numba.njit(cache=True, **options)(f)
            except RuntimeError as e:  # numba: "cannot cache function ...: no locator"
                log.debug("numba: %s", e)
                _report("unwritable", f"pcm: no writable numba cache folder; compiling in "
                                      f"memory, {COST}. Set NUMBA_CACHE_DIR to a writable "
                                      "folder to keep compiled code.")
        return numba.njit(**options)(f)

    return decorate if func is None else decorate(func)
