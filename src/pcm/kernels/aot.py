"""The ahead-of-time build of the kernels' main entry points (numba.pycc): one extension
module, ``pcm.kernels._compiled``, with the functions and declarations of
:data:`pcm.kernels.binding.AOT`, compiled from the same Python sources as the JIT for
the host CPU, plus ``built_for()``, the fingerprint (:func:`binding.fingerprint`) that
the binding checks before it uses the module.

setup.py calls :func:`extension` at install (``pip install``); ``python -m
pcm.kernels.aot [DIR]`` builds the module by hand into DIR (default: next to this file).
Needs numba and a C compiler; pcm works without the module (the JIT compiles instead).
"""

from __future__ import annotations

import os
import sys

from . import binding


def _numba_type(decl):
    from numba.core import types
    if decl is None:
        return types.none
    if isinstance(decl, tuple):
        return types.BaseTuple.from_types([_numba_type(d) for d in decl])
    dtype = {"f8": types.float64, "i8": types.int64, "b1": types.boolean}[decl[:2]]
    if "[" not in decl:
        return dtype
    return types.Array(dtype, decl.count(":"), "C", readonly=decl.endswith("r"))


def compiler(output_dir: str | None = None):
    """A numba.pycc.CC holding every AOT entry point (JIT sources, declared types) and the
    fingerprint function, set to compile for this CPU."""
    os.environ.setdefault("NUMBA_DISABLE_PERFORMANCE_WARNINGS", "1")
    from numba.core import codegen
    from numba.pycc import CC
    # pycc's host target takes the CPU model's default features; the JIT asks LLVM for
    # the ones this CPU has. A VM may mask some of its model's (this one: pku, mwaitx,
    # wbnoinvd), so the build asks too, as the JIT does.
    # (numba's private classes: without them, no build rather than a guess.)
    codegen.AOTCPUCodegen._customize_tm_features = \
        codegen.JITCPUCodegen._customize_tm_features
    cc = CC(binding.AOT_MODULE.rsplit(".", 1)[1], source_module=__name__)
    cc.target_cpu = "host"
    if output_dir is not None:
        cc.output_dir = output_dir
    for name, (args, ret) in binding.AOT.items():
        sig = _numba_type(ret)(*[_numba_type(a) for a in args])
        cc.export(name, sig)(binding.jit_function(name).py_func)
    stamp = binding.fingerprint()
    env: dict = {}
    exec(f"def {binding.FINGERPRINT}():\n    return {stamp}\n", env)
    cc.export(binding.FINGERPRINT, "i8()")(env[binding.FINGERPRINT])
    return cc


def extension():
    """The setuptools Extension that builds the module at install (setup.py)."""
    return compiler().distutils_extension()


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    compiler(out).compile()
    print(f"built {binding.AOT_MODULE} in {out}")
