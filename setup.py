"""The install's one build step: the kernels compiled ahead of time for this CPU
(pcm.kernels.aot, numba.pycc), so that a first command does not wait for numba's JIT.
Everything else is in pyproject.toml. The step is optional: without numba.pycc or a C
compiler, or with PCM_AOT=0, pcm installs without it and compiles on first use."""

import os
import sys

from setuptools import setup
from setuptools.command import build_ext as _build_ext


def _extensions():
    if os.environ.get("PCM_AOT", "1").strip() == "0":
        return []
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "src"))
    try:
        from pcm.kernels import aot
        return [aot.extension()]
    except Exception as e:  # noqa: BLE001 (any failure: install without the module)
        print(f"pcm: not compiling the kernels ahead of time ({type(e).__name__}: {e}); "
              "they will compile on first use", file=sys.stderr)
        return []


EXTENSIONS = _extensions()
_base = _build_ext.build_ext  # numba.pycc's subclass once aot.extension() ran


class build_ext(_base):
    """numba.pycc's build_ext that installs without the module when its build fails."""

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as e:  # noqa: BLE001
            print(f"pcm: the ahead-of-time build of {ext.name} failed "
                  f"({type(e).__name__}: {e}); the kernels will compile on first use",
                  file=sys.stderr)


setup(ext_modules=EXTENSIONS, cmdclass={"build_ext": build_ext})
