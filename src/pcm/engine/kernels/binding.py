"""Which compiled code answers a call to ``pcm.engine.kernels.<name>``: the module compiled
ahead of time (``pcm.engine.kernels._compiled``, built by :mod:`pcm.engine.kernels.aot` into the wheel
or at install) or numba's just-in-time dispatchers (the kernel modules themselves).

The ahead-of-time (AOT) module holds the entry points of inverse and forward kinematics,
the tracker, chains, the verdicts, the rods' shapes, the Jacobian and modes (``AOT``
below: all that the statics commands call; dynamics stays JIT only), compiled from the
same sources for a portable CPU baseline (``BASELINES``) or, built from source on
request, for the host CPU. It is used when it exists, was built from the kernel sources
as they are now (:func:`source_digest`) and this CPU can run it (it has the baseline's
features, or it is the host it was built for); otherwise every call goes to the JIT,
which compiles on first use and caches (:mod:`pcm.engine.kernels.jit`), and the first call
says why on stderr. A first ``pcm ik`` on the AOT module needs neither numba's import
(about 0.4 s) nor its compiler (about 50 s on an empty cache).

An AOT function accepts exactly its declared types and does not check them (a float
array passed where int64 is declared would be read as integers), so each call here is
guarded: arguments that do not match the declaration go to the JIT dispatcher instead,
which handles any types, and are counted (:func:`fallbacks`; the tests assert that the
solver layer never needs one).

``PCM_KERNELS=jit`` forces the JIT, ``PCM_KERNELS=aot`` demands the AOT module (an error
says why it cannot be used), unset or ``auto`` takes the AOT module when it is valid.
This module imports numpy, never numba (the JIT's modules import it when first used).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import logging
import os
import platform
from pathlib import Path

import numpy as np

#: Where each public entry point lives among the kernel modules (the JIT's home; the
#: AOT module exports the same functions under the same names).
HOME = {
    "leg_size": "counts", "unknown_scale": "counts",
    "coarse_steps": "rod", "integrate": "rod", "leg_tangents_along": "rod",
    "rod_states": "rod",
    "evaluate": "residuals", "jacobian_dense": "residuals",
    "newton": "solvers", "follow": "solvers",
    "solve_chain": "sweeps", "track_step": "chains",
    "beam_guess": "starts", "beam_pose": "starts",
    "verdict_scan": "scan", "rod_gaps": "scan", "plate_depths": "scan",
    "frames_geometry": "scan", "polylines_touch": "scan",
    "leg_transfer": "modes", "modal_matrix": "modes",
}

# Declared types: "f8", "i8", "b1" scalars; "f8[:]", "i8[:,:]", ... C-contiguous arrays
# of that dtype and dimension, writable, or read-only with a trailing "r" (the packed
# design arrays are read-only; a read-only declaration also accepts a writable array);
# a tuple of declarations is a tuple argument. The bundles are layout's.
_MODEL = ("f8[:,:]r", "i8[:,:]r", "f8[:]", "f8[:]", "i8", "i8")
_FREE = ("b1[:]", "b1")
_STATE = ("f8[:,:]", "f8[:]", "f8[:]", "f8[:,:]", "f8[:]")
_OUT = ("f8[:]", "f8[:,:]", "f8[:]")

#: The AOT module's entry points: name -> (argument declarations, return declaration).
AOT = {
    "leg_size": (("i8[:]r",), "i8"),
    "unknown_scale": (("i8", "i8", "f8[:]"), "f8"),
    "coarse_steps": (("i8",), "i8"),
    "rod_states": (("f8[:]r", "i8[:]r", "f8", "f8[:]", "i8", "i8"), "f8[:,:]"),
    "jacobian_dense": (("f8[:,:]r", "i8[:,:]r", "f8[:]", "f8[:,:]", "f8[:]", "f8[:,:]",
                        "f8[:]", "f8[:]", "i8", "i8"), ("f8[:]", "f8[:,:]")),
    "newton": ((_MODEL, _FREE, _STATE, ("f8", "i8", "f8"), _OUT), "i8"),
    "follow": ((_MODEL, _FREE, _STATE, ("f8[:]",) * 4, ("f8", "i8"), _OUT), "i8"),
    "track_step": ((_MODEL, "b1[:]", _STATE, "f8",
                    ("f8[:,:,:]", "f8[:,:]", "f8[:,:]", "f8[:,:,:]", "i8[:]"),
                    ("f8[:,:]", "i8[:]"), "f8[:]"), "i8"),
    "beam_guess": (("f8[:,:]r", "i8[:,:]r", "f8[:]", "f8[:,:]", "f8[:]"), None),
    "beam_pose": (("f8[:,:]r", "i8[:,:]r", "f8[:]", "f8[:]", "b1[:]"), "b1"),
    "verdict_scan": (("f8[:,:]r", "i8[:,:]r", "f8[:]", "f8[:,:]", "f8[:]", "f8[:,:]",
                      "f8[:]", "f8[:]", "i8", "i8", "f8[:,:]", "f8[:]", "f8[:,:]",
                      "i8[:]", "f8[:,:,:]", "f8[:,:]"), None),
    "rod_gaps": (("f8[:,:,:]", "f8[:]r", "f8[:,:]", "i8[:,:,:]"), None),
    "solve_chain": ((_MODEL, "b1[:]", "f8[:,:]r", "i8", ("f8", "i8", "f8"),
                     ("f8[:,:]", "f8[:]", "f8[:]", "f8[:,:]"),
                     ("f8[:,:,:]", "f8[:,:]", "f8[:,:]", "f8[:,:,:]", "i8[:]", "f8[:]",
                      "i8[:]"), "b1",
                     ("f8[:]r", "f8[:,:]r", "f8[:,:]r", "f8[:,:]r", "f8[:,:]r"),
                     ("f8[:,:,:]", "i8[:,:]", "f8[:,:]", "f8[:,:]", "f8[:,:,:]", "f8[:,:,:]",
                      "f8[:,:]")), None),
    "leg_transfer": (("f8[:]r", "i8[:]r", "f8", "f8[:]", "f8[:]", "f8", "i8", "i8",
                      "f8[:,:]", "f8[:,:,:]"), "f8[:]"),
    "modal_matrix": (("f8[:,:]r", "i8[:,:]r", "f8[:]r", "f8[:,:]r", "f8[:]r", "f8[:,:]r",
                      "f8[:]", "f8[:,:]", "f8", "f8[:,:]r", "f8[:]", "f8", "i8", "i8"),
                     "f8[:,:]"),
    "plate_depths": (("f8[:,:,:]", "f8[:,:]r", "f8[:,:]r", "f8[:,:]", "f8[:,:]", "f8[:]",
                      "f8[:]"), None),
}

#: Name of the AOT module's function that returns the fingerprint it was built for.
FINGERPRINT = "built_for"
AOT_MODULE = "pcm.engine.kernels._compiled"
_HERE = Path(__file__).resolve().parent
#: Kernel files that do not go into the compiled code (this one, the build, the package).
_NOT_COMPILED = {"binding.py", "aot.py", "__init__.py"}

#: The portable build's CPU model (an LLVM name) by architecture, and the CPU features
#: (LLVM's names) that code compiled for it may use beyond the architecture's own
#: baseline: x86-64-v3 is x86-64-v2 (SSE4.2, POPCNT, CMPXCHG16B, LAHF) plus AVX, AVX2,
#: BMI1/2, F16C, FMA, LZCNT, MOVBE and XSAVE; an architecture not listed here is built
#: for LLVM's generic model of it, which every CPU of that architecture runs.
BASELINES = {
    "x86_64": ("x86-64-v3", frozenset({
        "cx16", "sahf", "popcnt", "sse3", "ssse3", "sse4.1", "sse4.2",
        "avx", "avx2", "bmi", "bmi2", "f16c", "fma", "lzcnt", "movbe", "xsave"})),
}
_ARCH_ALIASES = {"amd64": "x86_64", "x64": "x86_64"}
#: Linux's /proc/cpuinfo flag for each LLVM feature name that differs from it.
_LINUX_FLAGS = {"sahf": "lahf_lm", "sse3": "pni", "sse4.1": "sse4_1", "sse4.2": "sse4_2",
                "bmi": "bmi1", "lzcnt": "abm"}


def baseline() -> tuple[str, frozenset]:
    """(LLVM CPU model, features it needs) of the portable build on this architecture."""
    arch = platform.machine().lower()
    return BASELINES.get(_ARCH_ALIASES.get(arch, arch), ("generic", frozenset()))


def cpu_features() -> frozenset:
    """The CPU features this machine has, by LLVM's names: on Linux from
    /proc/cpuinfo's flags (no import; the names that differ are mapped), elsewhere
    from llvmlite (LLVM's own detection, ~0.1 s to import)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    for line in text.splitlines():
        if line.split(":")[0].strip() == "flags":
            flags = set(line.split(":", 1)[1].split())
            names = {f for _, fs in BASELINES.values() for f in fs}
            return frozenset({f for f in names if _LINUX_FLAGS.get(f, f) in flags})
    import llvmlite.binding as ll
    return frozenset(k for k, v in ll.get_host_cpu_features().items() if v)


@functools.cache
def source_digest() -> str:
    """SHA-256 (hex) of the kernel sources: every file the compiled code is built from,
    names and contents. It keys all compiled code: the AOT module's fingerprint and the
    JIT's cache folder (:mod:`pcm.engine.kernels.jit`), so an edit of any kernel, the callee of
    another included, is never answered by code compiled from the old text."""
    h = hashlib.sha256()
    for p in sorted(_HERE.glob("*.py")):
        if p.name not in _NOT_COMPILED:
            h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def fingerprint(kind: str = "portable") -> int:
    """A 63-bit digest of what an AOT module's code depends on: the kernel sources, the
    declarations above, and what it is compiled for: the portable baseline's name, or
    for ``kind="host"`` this CPU's model and feature flags."""
    h = hashlib.sha256(source_digest().encode())
    h.update(repr(sorted(AOT.items())).encode())
    h.update(_cpu().encode() if kind == "host" else
             f"portable {platform.machine().lower()} {baseline()[0]}".encode())
    return int.from_bytes(h.digest()[:8], "little") >> 1


def _cpu() -> str:
    """This CPU's model and feature flags (Linux: /proc/cpuinfo's first processor), or
    what the platform module says elsewhere."""
    try:
        text = Path("/proc/cpuinfo").read_text().split("\n\n", 1)[0]
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    keep = ("model name", "flags", "Features", "CPU implementer", "CPU part")
    return "\n".join(ln for ln in text.splitlines() if ln.split(":")[0].strip() in keep)


_F8, _I8, _B1 = np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_)


def checker(decls):
    """A function of the arguments that is True when they match ``decls`` (the AOT
    declarations above) exactly, written out as straight-line code: about 7 us for
    newton's five bundles of 25 arrays and scalars, where a walk over the declarations
    took 12 us, which a cold FK's hundred-odd calls made 8% of its time. Dtypes compare
    by equality (an unpickled array's dtype is an equal object, not numpy's own)."""
    lines, n = [], [0]

    def walk(expr, d):
        if isinstance(d, tuple):
            lines.append(f"if type({expr}) is not tuple or len({expr}) != {len(d)}: "
                         "return False")
            for i, sub in enumerate(d):
                walk(f"{expr}[{i}]", sub)
        elif "[" in d:
            v = f"v{n[0]}"
            n[0] += 1
            dtype = {"f8": "F8", "i8": "I8", "b1": "B1"}[d[:2]]
            bad = (f"type({v}) is not ndarray or {v}.dtype != {dtype} or "
                   f"{v}.ndim != {d.count(':')} or not {v}.flags.c_contiguous")
            if not d.endswith("r"):
                bad += f" or not {v}.flags.writeable"
            lines.extend([f"{v} = {expr}", f"if {bad}: return False"])
        elif d == "f8":
            lines.append(f"if not isinstance({expr}, (float, int, np.floating, "
                         "np.integer)): return False")
        elif d in ("i8", "b1"):
            lines.append(f"if not isinstance({expr}, (int, np.integer, np.bool_)): "
                         "return False")
        else:
            raise ValueError(f"unknown declaration {d!r}")

    args = [f"a{i}" for i in range(len(decls))]
    for a, d in zip(args, decls):
        walk(a, d)
    src = f"def check({', '.join(args)}):\n" + "".join(f"    {x}\n" for x in lines) + \
        "    return True\n"
    env = {"ndarray": np.ndarray, "F8": _F8, "I8": _I8, "B1": _B1, "np": np}
    exec(compile(src, f"<pcm.kernels check {decls!r:.40}>", "exec"), env)
    return env["check"]


class AotUnavailable(RuntimeError):
    """PCM_KERNELS=aot, and the AOT module cannot be used (the message says why)."""


_state: dict = {}
_fallbacks: dict[str, int] = {}
log = logging.getLogger("pcm")


def backend() -> tuple[str, str]:
    """("aot" or "jit", why): which code answers the AOT entry points, decided once per
    process from PCM_KERNELS, the AOT module's fingerprint and this CPU. Where the JIT
    answers for another reason than PCM_KERNELS=jit, it says so once, on stderr (the
    ``pcm`` logger, WARNING): why, what it costs and how to fix it."""
    if "backend" not in _state:
        kind, why, fix = _choose()
        _state["backend"] = kind, why
        if fix:
            log.warning("pcm: %s. The statics therefore run on numba's JIT: the first "
                        "solve on an empty cache compiles them (about a minute on 2 "
                        "cores) and each later process loads them in about 1.5 s, where "
                        "the compiled module answers in 0.2 s. %s",
                        why[0].upper() + why[1:], fix)
    return _state["backend"]


def _choose() -> tuple[str, str, str]:
    """(kind, why, fix): the backend, why, and for a JIT taken in place of the AOT
    module the fix to tell the user ("" otherwise)."""
    want = os.environ.get("PCM_KERNELS", "auto").strip().lower() or "auto"
    if want not in ("auto", "aot", "jit"):
        raise ValueError(f"PCM_KERNELS={want!r}: use auto, aot or jit")
    if want == "jit":
        return "jit", "PCM_KERNELS=jit", ""
    why, fix, how = None, "", ""
    try:
        mod = importlib.import_module(AOT_MODULE)
    except ImportError:
        why = "the kernels compiled ahead of time are not installed"
        fix = ("Install pcm-robotics from a wheel for this platform, or build it from "
               "source with a C compiler and the Python headers (Debian: apt install "
               "build-essential python3-dev), then reinstall.")
    else:
        stamp = getattr(mod, FINGERPRINT)()
        if stamp == fingerprint("portable"):
            model, needed = baseline()
            missing = sorted(needed - cpu_features()) if needed else []
            if missing:
                why = (f"this CPU lacks {', '.join(missing)} of the {model} baseline "
                       "the installed kernels were compiled for")
                fix = ("Build them for this CPU from a checkout: PCM_AOT_CPU=host pip "
                       "install .")
            else:
                how = f"compiled ahead of time for the portable {model} baseline"
        elif stamp == fingerprint("host"):
            how = "compiled ahead of time for this CPU"
        else:
            why = ("the installed kernels were compiled from other kernel sources or for "
                   "another CPU than these")
            fix = "Rebuild them: pip install -e . (or python -m pcm.engine.kernels.aot)."
        if why is None:
            _state["module"] = mod
            return "aot", how, ""
    if want == "aot":
        raise AotUnavailable(f"PCM_KERNELS=aot, but {why}")
    return "jit", why, fix


def jit_function(name: str):
    """The numba dispatcher of entry point ``name`` (imports numba and its module)."""
    return getattr(importlib.import_module(f"{__package__}.{HOME[name]}"), name)


def _jit_entry(name: str):
    """:func:`jit_function` for a call about to be made: says on a terminal that its
    kernels compile when they are new to the cache (:func:`pcm.engine.kernels.jit.announce`)."""
    importlib.import_module(f"{__package__}.jit").announce(HOME[name])
    return jit_function(name)


@functools.cache
def _check(name: str):
    """The argument check of AOT entry point ``name`` (built once per process)."""
    return checker(AOT[name][0])


@functools.cache
def resolve(name: str):
    """What ``pcm.engine.kernels.<name>`` is: the guarded AOT function or the JIT dispatcher."""
    if name not in HOME:
        raise AttributeError(f"module 'pcm.engine.kernels' has no attribute {name!r}")
    if name not in AOT or backend()[0] != "aot":
        return _jit_entry(name)
    return _guarded(name, getattr(_state["module"], name), _check(name))


def _guarded(name, fast, check):
    def call(*args):
        if check(*args):
            return fast(*args)
        _fallbacks[name] = _fallbacks.get(name, 0) + 1
        return jit_function(name)(*args)
    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"{name}, compiled ahead of time (pcm.engine.kernels.binding)."
    return call


def prepared(name: str, *args):
    """A call of entry point ``name`` on ``args`` with no arguments left, checked once
    (for a hot loop whose arguments are the same objects at every call, updated in
    place, as the tracker's: the check costs about 2.5 us of its 50 us step)."""
    if name in AOT and backend()[0] == "aot" and _check(name)(*args):
        return functools.partial(getattr(_state["module"], name), *args)
    return functools.partial(resolve(name), *args)


def fallbacks() -> dict[str, int]:
    """Calls of an AOT entry point that went to the JIT because their arguments did not
    match its declaration, by name, in this process."""
    return dict(_fallbacks)
