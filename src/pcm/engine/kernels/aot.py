"""The ahead-of-time build of the kernels' main entry points (numba.pycc): one extension
module, ``pcm.engine.kernels._compiled``, with the functions and declarations of
:data:`pcm.engine.kernels.binding.AOT`, compiled from the same Python sources as the JIT, plus
``built_for()``, the fingerprint (:func:`binding.fingerprint`) that the binding checks
before it uses the module.

What CPU the module is compiled for (``PCM_AOT_CPU`` at build time):

- unset or ``portable`` (the default, and what a wheel holds): the baseline of
  :data:`binding.BASELINES` for this architecture, x86-64-v3 on x86-64 (AVX2 and FMA,
  no AVX-512: Intel since Haswell, 2013, AMD since Excavator, 2015). The binding
  checks at load time that the CPU has the baseline's features and otherwise runs the
  JIT, saying why.
- ``host``: this machine's own CPU model and features (opt-in, for a build from
  source on the machine that runs it); the module then runs only on this CPU.

setup.py calls :func:`extension` when it builds (``python -m build``, ``pip install``
from source);
``python -m pcm.engine.kernels.aot [DIR]`` builds the module by hand into DIR (default: next to
this file). Needs numba and a C compiler; pcm works without the module (the JIT
compiles instead). Only numba's public ``numba.pycc`` interface is used.
"""

from __future__ import annotations

import os
import sys

from . import binding


def _numba_type(decl):
    from numba import types
    if decl is None:
        return types.none
    if isinstance(decl, tuple):
        return types.BaseTuple.from_types([_numba_type(d) for d in decl])
    dtype = {"f8": types.float64, "i8": types.int64, "b1": types.boolean}[decl[:2]]
    if "[" not in decl:
        return dtype
    return types.Array(dtype, decl.count(":"), "C", readonly=decl.endswith("r"))


def target() -> str:
    """The build's target: ``"portable"`` or ``"host"`` (``PCM_AOT_CPU``)."""
    want = os.environ.get("PCM_AOT_CPU", "portable").strip().lower() or "portable"
    if want not in ("portable", "host"):
        raise ValueError(f"PCM_AOT_CPU={want!r}: use portable or host")
    return want


#: The fingerprint baked into the module (a module-level constant: numba freezes a
#: global read by compiled code at compile time).
_STAMP = 0


def built_for() -> int:
    """The fingerprint the module was built for (compiled into it)."""
    return _STAMP


def compiler(output_dir: str | None = None, kind: str | None = None):
    """A numba.pycc.CC holding every AOT entry point (JIT sources, declared types) and the
    fingerprint function, set to compile for ``kind`` (default :func:`target`)."""
    global _STAMP
    os.environ.setdefault("NUMBA_DISABLE_PERFORMANCE_WARNINGS", "1")
    from numba.pycc import CC
    kind = target() if kind is None else kind
    cc = CC(binding.AOT_MODULE.rsplit(".", 1)[1], source_module=__name__)
    cc.target_cpu = "host" if kind == "host" else binding.baseline()[0]
    if output_dir is not None:
        cc.output_dir = output_dir
    for name, (args, ret) in binding.AOT.items():
        sig = _numba_type(ret)(*[_numba_type(a) for a in args])
        cc.export(name, sig)(binding.jit_function(name).py_func)
    _STAMP = binding.fingerprint(kind)
    cc.export(binding.FINGERPRINT, "i8()")(built_for)
    return cc


def extension():
    """The setuptools Extension that builds the module (setup.py)."""
    return compiler().distutils_extension()


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    compiler(out).compile()
    print(f"built {binding.AOT_MODULE} ({target()}) in {out}")
