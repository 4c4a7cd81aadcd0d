"""A numba cache that is unwritable, corrupt or stale (pcm._jitcache): the program still
runs, gives the right numbers, and says so in exactly one line of stderr (or nothing, for
a stale cache, which is normal after an edit or an upgrade).

Every case is a fresh subprocess with its own temporary NUMBA_CACHE_DIR, so the real cache
is never damaged (two cases only read the one this test process uses). The file-level
cases use small modules of ``@njit(cache=True)`` functions (each compiles in a fraction of
a second); three cases run the real ``pcm fk``. About 45-60 s in all on a 2-core machine,
almost all of it the read-only-install case, which compiles every kernel in memory.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest
from numba.core.caching import _CacheLocator
from numba.core.registry import CPUDispatcher

import pcm
from pcm import kernels
from pcm.kernels import binding
from pcm._jitcache import FORMAT
from pcm.cli import main

PY = f"py{sys.version_info[0]}{sys.version_info[1]}"
FK = ["fk", "--lengths", "406", "411", "426", "398", "406", "420", "--json"]

#: Imports the modules named in argv[2:] from the folders in argv[1] (joined by
#: os.pathsep), calls every jitted function f(2.0) and prints {module.function: [value, cache hits]} as JSON.
PROBE = """
import importlib, json, os, sys
sys.path[:0] = sys.argv[1].split(os.pathsep)
out = {}
for mod in sys.argv[2:]:
    for name, f in vars(importlib.import_module(mod)).items():
        if hasattr(f, "stats"):
            out[mod + "." + name] = [f(2.0), sum(f.stats.cache_hits.values())]
print(json.dumps(out))
"""


def _module(names: list[str], first_k: int = 2) -> str:
    """Source of a module of cached functions f(x) = k x + 1, k = first_k, first_k + 1, ...
    in the order of ``names`` (so f(2) = 2 k + 1 tells which code ran)."""
    src = ["from pcm._jitcache import njit", ""]
    for k, name in enumerate(names, start=first_k):
        src += ["", "@njit(cache=True)", f"def {name}(x):", f"    return x * {k}.0 + 1.0", ""]
    return "\n".join(src)


def _expected(mod: str, names: list[str], first_k: int = 2) -> dict[str, float]:
    return {f"{mod}.{n}": 2.0 * k + 1.0 for k, n in enumerate(names, start=first_k)}


def _env(**extra) -> dict[str, str]:
    """This process's environment with numba's cache folder unset and the JIT forced
    (these tests are about its cache; the AOT kernels bypass it, tests/test_aot.py)."""
    env = dict(os.environ, PCM_KERNELS="jit")
    for key in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        env.pop(key, None)
    env.update(extra)
    return env


def _probe(pkg: Path | str, mods: list[str], cache: Path):
    r = subprocess.run([sys.executable, "-c", PROBE, str(pkg), *mods], capture_output=True,
                       text=True, env=_env(NUMBA_CACHE_DIR=str(cache)), timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    return {k: v[0] for k, v in out.items()}, {k: v[1] for k, v in out.items()}, r.stderr


def _files(cache: Path, mod: str, name: str) -> tuple[Path, Path]:
    """The index file and the first data file of ``mod.name`` in the cache."""
    index = next(cache.glob(f"*/{mod}.{name}-*.{PY}.nbi"))
    return index, index.with_name(index.name.replace(f".{PY}.nbi", f".{PY}.1.nbc"))


def _flip(path: Path, count: int = 64) -> None:
    """Invert ``count`` bytes in the middle of a file (same size, garbage inside)."""
    b = bytearray(path.read_bytes())
    mid = len(b) // 2
    b[mid:mid + count] = bytes(x ^ 0xFF for x in b[mid:mid + count])
    path.write_bytes(b)


def _one_line(stderr: str, *words: str) -> str:
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("pcm: ") and all(w in lines[0] for w in words), lines[0]
    return lines[0]


BROKEN = ["idx_empty", "idx_garbage", "idx_half", "idx_other", "data_empty", "data_half",
          "data_garbage", "data_flipped", "data_swapped", "data_missing", "control"]
STALE = ["other_numba", "other_file", "control"]


def test_corrupt_and_stale_cache_files(tmp_path):
    """What numba 0.68 alone does with each damaged file, from the module's table:
    an unreadable index or data file raises on the first call, flipped bytes abort the
    process in LLVM, a data file of another function (or an index pointing at one whose
    bytecode differs only in constants) runs that function's code, and so does a data
    file left from an older source under the same name (here ``swap.s``: plain numba
    returns 7 where the source says 9). Here each is a cache miss, the program recompiles
    and rewrites the file, and one line says so. Stale files (another numba version's
    index, an index written for another source file, an edited source) recompile
    quietly, as in numba."""
    pkg, swap, cache = tmp_path / "pkg", tmp_path / "swap", tmp_path / "cache"
    pkg.mkdir()
    swap.mkdir()  # its own folder: editing it leaves the others' caches valid
    both = os.pathsep.join((str(pkg), str(swap)))
    (pkg / "broken.py").write_text(_module(BROKEN))
    (pkg / "stale.py").write_text(_module(STALE))
    (swap / "swap.py").write_text(_module(["s"], first_k=3))
    mods = ["broken", "stale", "swap"]
    expected = {**_expected("broken", BROKEN), **_expected("stale", STALE), "swap.s": 7.0}

    values, hits, err = _probe(both, mods, cache)  # cold: compiles and writes everything
    assert values == expected and set(hits.values()) == {0} and err == ""

    rng = random.Random(0)
    f = {name: _files(cache, "broken", name) for name in BROKEN}
    f["idx_empty"][0].write_bytes(b"")
    f["idx_garbage"][0].write_bytes(rng.randbytes(300))
    idx = f["idx_half"][0]
    idx.write_bytes(idx.read_bytes()[:idx.stat().st_size // 2])
    shutil.copy(f["control"][0], f["idx_other"][0])  # same bytecode, other constant
    f["data_empty"][1].write_bytes(b"")
    data = f["data_half"][1]
    data.write_bytes(data.read_bytes()[:data.stat().st_size // 2])
    f["data_garbage"][1].write_bytes(rng.randbytes(f["data_garbage"][1].stat().st_size))
    _flip(f["data_flipped"][1])
    shutil.copy(f["control"][1], f["data_swapped"][1])
    f["data_missing"][1].unlink()

    numba_index = _files(cache, "stale", "other_numba")[0]
    with open(numba_index, "rb") as fh:  # numba's layout: pickled version, then the rest
        assert pickle.load(fh) == numba.__version__ + FORMAT
        rest = fh.read()
    numba_index.write_bytes(pickle.dumps("0.60.0" + FORMAT) + rest)
    shutil.copy(_files(cache, "swap", "s")[0], _files(cache, "stale", "other_file")[0])
    swap_data = _files(cache, "swap", "s")[1]
    old_swap_data = swap_data.read_bytes()
    (swap / "swap.py").write_text(_module(["s"], first_k=4))  # same lines, other constant

    values, hits, err = _probe(both, ["stale", "swap"], cache)
    assert values == {**_expected("stale", STALE), "swap.s": 9.0}
    assert hits == {"stale.other_numba": 0, "stale.other_file": 0, "stale.control": 1,
                    "swap.s": 0}
    assert err == ""  # stale, not broken: quiet

    swap_data.write_bytes(old_swap_data)  # v1 code under the name v2's index points at
    values, hits, err = _probe(both, ["broken", "swap"], cache)
    assert values == {**_expected("broken", BROKEN), "swap.s": 9.0}
    assert hits == {**{f"broken.{n}": 0 for n in BROKEN[:-1]}, "broken.control": 1,
                    "swap.s": 0}
    _one_line(err, "numba cache file", "is damaged", "recompiling")

    values, hits, err = _probe(both, mods, cache)  # everything rewritten: all hits
    assert values == {**expected, "swap.s": 9.0} and set(hits.values()) == {1}
    assert err == ""


LATE = """
import shutil, sys
sys.path.insert(0, sys.argv[1])
import late
folder = late.a.stats.cache_path
shutil.rmtree(folder, ignore_errors=True)
open(folder, "w").close()  # a file where numba's folder was: no save can succeed
print(late.a(2.0), late.b(2.0))
"""


def test_cache_folder_lost_after_import(tmp_path):
    """The cache folder was fine at import and is gone (a file in its place) when the
    compiled code is saved: plain numba raises from the call; here it runs, once said."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "late.py").write_text(_module(["a", "b"]))
    r = subprocess.run([sys.executable, "-c", LATE, str(pkg)], capture_output=True,
                       text=True, env=_env(NUMBA_CACHE_DIR=str(tmp_path / "cache")),
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["5.0", "7.0"]
    _one_line(r.stderr, "cannot write the numba cache at", "kept in memory only",
              "NUMBA_CACHE_DIR")


CALLEE = """from pcm._jitcache import njit


@njit(cache=True)
def g(x):
    return x * {k}.0 + 1.0


@njit(cache=True, inline="always")
def h(x):
    return x * {k}.0 + 2.0
"""

CALLER = """from pcm._jitcache import njit
from callee import g, h


@njit(cache=True)
def f(x):
    return g(x) + 10.0 * h(x)
"""


def test_edited_callee_in_another_module_recompiles(tmp_path):
    """A cached kernel calling kernels of a sibling module (one linked, one inlined),
    whose module is then edited: numba 0.68 alone stamps the caller's cache with its own
    file only, and runs the old callees' code (f(2) = 7 + 10 * 8 = 87 where the source
    now says 15 + 10 * 16 = 175; found by experiment); here the stamp covers the folder,
    so the caller recompiles quietly."""
    pkg, cache = tmp_path / "pkg", tmp_path / "cache"
    pkg.mkdir()
    (pkg / "callee.py").write_text(CALLEE.format(k=3))
    (pkg / "caller.py").write_text(CALLER)
    values, hits, err = _probe(pkg, ["caller"], cache)
    assert values == {"caller.f": 87.0, "caller.g": 7.0, "caller.h": 8.0}, values
    assert err == ""
    (pkg / "callee.py").write_text(CALLEE.format(k=7))
    values, hits, err = _probe(pkg, ["caller"], cache)
    assert values == {"caller.f": 175.0, "caller.g": 15.0, "caller.h": 16.0}, values
    assert hits["caller.f"] == 0 and err == ""
    values, hits, err = _probe(pkg, ["caller"], cache)  # and then cached again
    assert values["caller.f"] == 175.0 and hits["caller.f"] == 1


@pytest.fixture(scope="module")
def fk_reference():
    """`pcm fk ... --json` in this process (warm cache): the numbers every run must print,
    bit for bit (JSON floats are shortest round-trip reprs)."""
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(FK) == 0
    return json.loads(buf.getvalue())


def _pcm_fk(env, prefix=()):
    r = subprocess.run([*prefix, sys.executable, "-m", "pcm.cli", *FK], capture_output=True,
                       text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), r.stderr


def _read_only_prefix(folder: Path, scratch: Path) -> list[str] | None:
    """argv prefix that runs a command with ``folder`` mounted read-only in a private
    mount namespace (``unshare``: nothing outside the command sees it), or None."""
    prefix = ["unshare", "--map-root-user", "--mount", "sh", "-c",
              'mount --bind -o ro "$0" "$0" && exec "$@"', str(folder)]
    scratch.mkdir()
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run([*prefix[:-1], str(scratch), "sh", "-c", f"! touch {scratch}/x"],
                           capture_output=True, timeout=30)
    return prefix if probe.returncode == 0 else None


def test_read_only_install_compiles_in_memory(tmp_path, fk_reference):
    """A read-only install with no writable cache folder anywhere: the package folder is
    mounted read-only (a real EROFS, as on a read-only image; we run as root, so chmod
    would not stop writes), and NUMBA_CACHE_DIR and the user cache folder
    (XDG_CACHE_HOME) lie under a regular file. numba 0.68 alone raises RuntimeError
    ("no locator available") at import. Here pcm compiles in memory, says so once, and
    prints the same bits as the warm-cache run: cold vs warm compile are identical."""
    pkg = Path(pcm.__file__).parent
    prefix = _read_only_prefix(pkg, tmp_path / "scratch")
    if prefix is None:
        pytest.skip("needs unshare with user and mount namespaces for a read-only mount")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out, err = _pcm_fk(_env(NUMBA_CACHE_DIR=str(blocker / "numba"),
                            XDG_CACHE_HOME=str(blocker / "xdg")), prefix)
    assert out == fk_reference
    line = _one_line(err, "no writable numba cache folder",
                     str(pkg / "kernels" / "__pycache__"),
                     "compiling in memory", "NUMBA_CACHE_DIR")
    assert str(blocker / "numba") in line


def test_unwritable_numba_cache_dir_falls_back(tmp_path, fk_reference):
    """NUMBA_CACHE_DIR under a regular file: numba silently uses the next folder (here the
    package's __pycache__, the one this process uses); pcm says where, once."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out, err = _pcm_fk(_env(NUMBA_CACHE_DIR=str(blocker / "numba")))
    assert out == fk_reference
    _one_line(err, f"NUMBA_CACHE_DIR={blocker / 'numba'} is not writable",
              "caches compiled code in")


def test_corrupt_kernel_cache_recompiles(tmp_path, fk_reference):
    """`pcm fk` on a copy of this process's warm cache with a garbage index (leg_size)
    and a data file with flipped bytes (beam_pose): it recompiles those two, prints the
    same bits, says so once; the next run finds the rewritten files and says nothing."""
    import importlib
    import pkgutil
    _pcm_fk(_env())  # the JIT's kernels in this process's cache (the AOT ones skip it)
    if binding.jit_function("newton").stats.cache_path is None:
        pytest.skip("this process has no on-disk numba cache to copy")
    cache = tmp_path / "cache"
    dirs = {}
    for info in pkgutil.iter_modules(kernels.__path__):
        mod = importlib.import_module(f"pcm.kernels.{info.name}")
        for f in vars(mod).values():
            if not isinstance(f, CPUDispatcher) or f.py_func.__module__ != mod.__name__:
                continue
            if f.stats.cache_path is None:
                continue
            dst = cache / _CacheLocator.get_suitable_cache_subpath(mod.__file__)
            dst.mkdir(parents=True, exist_ok=True)
            dirs[info.name] = dst
            base = f"{info.name}.{f.__name__}-{f.py_func.__code__.co_firstlineno}.{PY}."
            for p in Path(f.stats.cache_path).glob(base + "*"):
                shutil.copy(p, dst)
    from pcm.kernels import counts, starts
    (dirs["counts"] / f"counts.leg_size-{counts.leg_size.py_func.__code__.co_firstlineno}"
                      f".{PY}.nbi").write_bytes(random.Random(1).randbytes(200))
    _flip(dirs["starts"] / f"starts.beam_pose-"
                           f"{starts.beam_pose.py_func.__code__.co_firstlineno}.{PY}.1.nbc")
    env = _env(NUMBA_CACHE_DIR=str(cache))
    out, err = _pcm_fk(env)
    assert out == fk_reference
    _one_line(err, "numba cache file", "is damaged", "recompiling")
    out, err = _pcm_fk(env)
    assert out == fk_reference and err == ""


def test_njit_forms_compile_like_numba():
    """Bare ``@njit`` and ``@njit(...)`` without cache: plain numba dispatchers, no cache."""
    from pcm._jitcache import njit

    @njit
    def bare(x):
        return x + 1.0

    @njit(fastmath=False)
    def called(x):
        return bare(x) * 2.0

    assert (bare(1.0), called(1.0)) == (2.0, 4.0)
    assert bare.stats.cache_path is None and called.stats.cache_path is None


def test_other_numba_versions_get_numba_s_own_cache(monkeypatch):
    """The checks subclass numba 0.68's private cache classes, so they are used with that
    numba only: with another version, njit(cache=True) is numba's own cached dispatcher
    (no pcm cache object), which compiles and runs the same code."""
    from numba.core.caching import FunctionCache

    from pcm import _jitcache
    monkeypatch.setattr(_jitcache, "PROTECTED", False)

    @_jitcache.njit(cache=True)
    def twice(x):
        return 2.0 * x

    assert twice(1.5) == 3.0
    assert type(twice._cache) is FunctionCache  # numba's own, not pcm's subclass


def _probe_on_a_terminal(pkg: Path, mods: list[str], cache: Path) -> str:
    """_probe's run with stderr on a pseudo-terminal; what it printed there."""
    import pty
    main_fd, term = pty.openpty()
    try:
        r = subprocess.run([sys.executable, "-c", PROBE, str(pkg), *mods],
                           stdout=subprocess.PIPE, stderr=term, text=True,
                           env=_env(NUMBA_CACHE_DIR=str(cache)), timeout=300)
        assert r.returncode == 0
        os.close(term)
        term = None
        out = b""
        while True:
            try:
                chunk = os.read(main_fd, 4096)
            except OSError:          # EIO: the terminal's other side is closed
                break
            if not chunk:
                break
            out += chunk
        return out.decode()
    finally:
        os.close(main_fd)
        if term is not None:
            os.close(term)


def test_a_compile_says_so_once_on_a_terminal(tmp_path):
    """A cache miss (here two functions, cold) says COMPILING once on a terminal; a warm
    cache says nothing; and on a pipe nothing at all (test_edited_callee... asserts an
    empty stderr for a cold run)."""
    from pcm._jitcache import COMPILING
    pkg, cache = tmp_path / "pkg", tmp_path / "cache"
    pkg.mkdir()
    (pkg / "two.py").write_text(_module(["a", "b"]))
    cold = _probe_on_a_terminal(pkg, ["two"], cache)
    assert cold.count(COMPILING) == 1 and cold.strip() == COMPILING, cold
    assert _probe_on_a_terminal(pkg, ["two"], cache) == ""
