"""Which compiled code answers a call to ``pcm.kernels.<name>``: the module compiled
ahead of time at install (``pcm.kernels._compiled``, built by :mod:`pcm.kernels.aot`)
or numba's just-in-time dispatchers (the kernel modules themselves).

The ahead-of-time (AOT) module holds the entry points of inverse and forward kinematics,
the tracker, chains, the verdicts, the rods' shapes, the Jacobian and modes (``AOT``
below: all that the statics commands call; dynamics stays JIT only), compiled for this
machine's CPU from the same sources. It is used when it exists, was built from the
kernel sources as they are now (a digest of their text) and for this CPU; otherwise
every call goes to the JIT, which compiles on first use and caches. A first ``pcm ik``
then needs neither numba's import (about 0.4 s) nor its compiler (about 50 s on an empty
cache).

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
                      "i8[:]", "f8[:,:,:]", "f8[:]"), None),
    "rod_gaps": (("f8[:,:,:]", "f8[:]r", "f8[:,:]", "i8[:,:,:]"), None),
    "solve_chain": ((_MODEL, "b1[:]", "f8[:,:]r", "i8", ("f8", "i8", "f8"),
                     ("f8[:,:]", "f8[:]", "f8[:]", "f8[:,:]"),
                     ("f8[:,:,:]", "f8[:,:]", "f8[:,:]", "f8[:,:,:]", "i8[:]", "f8[:]",
                      "i8[:]"), "b1",
                     ("f8[:]r", "f8[:,:]r", "f8[:,:]r", "f8[:,:]r", "f8[:,:]r"),
                     ("f8[:,:,:]", "i8[:,:]", "f8[:,:]", "f8[:,:]", "f8[:,:,:]", "f8[:,:]",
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
AOT_MODULE = "pcm.kernels._compiled"
_HERE = Path(__file__).resolve().parent
#: Kernel files that do not go into the compiled code (this one, the build, the package).
_NOT_COMPILED = {"binding.py", "aot.py", "__init__.py"}


def fingerprint() -> int:
    """A 63-bit digest of what the AOT module's code depends on: the text of the kernel
    sources (and of _jitcache, their njit), the declarations above, and this CPU (its
    model and feature flags, as the build compiles for the host CPU)."""
    h = hashlib.sha256()
    for p in sorted(_HERE.glob("*.py")) + [_HERE.parent / "_jitcache.py"]:
        if p.name not in _NOT_COMPILED:
            h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(repr(sorted(AOT.items())).encode())
    h.update(_cpu().encode())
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
    declarations above) exactly: written out as straight-line code, about 2.5 us for
    track_step's 26 arguments."""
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


def backend() -> tuple[str, str]:
    """("aot" or "jit", why): which code answers the AOT entry points, decided once per
    process from PCM_KERNELS and the AOT module's fingerprint."""
    if "backend" not in _state:
        _state["backend"] = _choose()
    return _state["backend"]


def _choose() -> tuple[str, str]:
    want = os.environ.get("PCM_KERNELS", "auto").strip().lower() or "auto"
    if want not in ("auto", "aot", "jit"):
        raise ValueError(f"PCM_KERNELS={want!r}: use auto, aot or jit")
    if want == "jit":
        return "jit", "PCM_KERNELS=jit"
    why = None
    try:
        mod = importlib.import_module(AOT_MODULE)
    except ImportError:
        why = ("not built at install (no C compiler, or PCM_AOT=0); kernels compile on "
               "first use")
    else:
        if getattr(mod, FINGERPRINT)() != fingerprint():
            why = ("built from other kernel sources or for another CPU than these; "
                   "kernels compile on first use (reinstall pcm to rebuild it)")
        else:
            _state["module"] = mod
    if why is None:
        return "aot", "compiled at install for this CPU"
    if want == "aot":
        raise AotUnavailable(f"PCM_KERNELS=aot: the ahead-of-time module is {why}")
    return "jit", f"ahead-of-time module {why}"


def jit_function(name: str):
    """The numba dispatcher of entry point ``name`` (imports numba and its module)."""
    return getattr(importlib.import_module(f"{__package__}.{HOME[name]}"), name)


@functools.cache
def _check(name: str):
    """The argument check of AOT entry point ``name`` (written out once per process)."""
    return checker(AOT[name][0])


@functools.cache
def resolve(name: str):
    """What ``pcm.kernels.<name>`` is: the guarded AOT function or the JIT dispatcher."""
    if name not in HOME:
        raise AttributeError(f"module 'pcm.kernels' has no attribute {name!r}")
    if name not in AOT or backend()[0] != "aot":
        return jit_function(name)
    return _guarded(name, getattr(_state["module"], name), _check(name))


def _guarded(name, fast, check):
    def call(*args):
        if check(*args):
            return fast(*args)
        _fallbacks[name] = _fallbacks.get(name, 0) + 1
        return jit_function(name)(*args)
    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"{name}, compiled ahead of time (pcm.kernels.binding)."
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
