"""The build's one compiled step: the statics kernels compiled ahead of time
(pcm.engine.kernels.aot, numba.pycc), so that no statics command waits for numba's JIT.
Everything else is in pyproject.toml.

``PCM_AOT_CPU``: ``portable`` (default: the baseline of pcm.engine.kernels.binding.BASELINES,
what a wheel holds) or ``host`` (this machine's CPU only). ``PCM_AOT=0`` builds without
the module. A module already in the source tree (``python -m pcm.engine.kernels.aot``, or taken
from a wheel) that was built from these sources for the same target is reused instead of
compiled again. Without numba.pycc or a C compiler the install goes on without the
module; pcm then says so on its first solve and compiles on first use.
"""

import importlib.machinery
import importlib.util
import os
import shutil
import sys

from setuptools import setup
from setuptools.command import build_ext as _build_ext

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "src"))


def _say(message):
    print(f"pcm: {message}", file=sys.stderr)


def _extensions():
    if os.environ.get("PCM_AOT", "1").strip() == "0":
        _say("PCM_AOT=0: building without the kernels compiled ahead of time")
        return []
    try:
        from pcm.engine.kernels import aot
        ext = aot.extension()
    except Exception as e:  # noqa: BLE001 (any failure: build without the module)
        _say(f"not compiling the kernels ahead of time ({type(e).__name__}: {e}); "
             "pcm will compile them on first use")
        return []
    # numba.pycc names its C sources (numba's own) by absolute paths, which setuptools'
    # build_py refuses ("setup script specifies an absolute path"); relative ones work.
    ext.sources = [_relative(p) for p in ext.sources]
    ext.depends = [_relative(p) for p in ext.depends]
    return [ext]


def _relative(path):
    try:
        return os.path.relpath(path, HERE)
    except ValueError:  # another drive (Windows): nothing relative exists
        return path


def _current(path):
    """True if ``path`` is an AOT module built from these kernel sources for the target
    this build asks for."""
    from pcm.engine.kernels import aot, binding
    name = binding.AOT_MODULE
    try:
        spec = importlib.util.spec_from_loader(
            name, importlib.machinery.ExtensionFileLoader(name, path))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return getattr(module, binding.FINGERPRINT)() == binding.fingerprint(aot.target())
    except Exception:  # noqa: BLE001 (unloadable or foreign: not current)
        return False


EXTENSIONS = _extensions()
_base = _build_ext.build_ext  # numba.pycc's subclass once aot.extension() ran


class build_ext(_base):
    """numba.pycc's build_ext: reuses a current module of the source tree, and builds
    without the module when compiling fails."""

    def build_extension(self, ext):
        out = self.get_ext_fullpath(ext.name)
        tree = os.path.join(HERE, "src", *ext.name.split(".")[:-1],
                            os.path.basename(out))
        if os.path.exists(tree) and _current(tree):
            _say(f"reusing {os.path.relpath(tree, HERE)} (built from these sources)")
            if os.path.abspath(tree) != os.path.abspath(out):
                os.makedirs(os.path.dirname(out), exist_ok=True)
                shutil.copyfile(tree, out)
            return
        try:
            super().build_extension(ext)
        except Exception as e:  # noqa: BLE001
            _say(f"the ahead-of-time build of {ext.name} failed ({type(e).__name__}: "
                 f"{e}); pcm will compile its kernels on first use")


setup(ext_modules=EXTENSIONS, cmdclass={"build_ext": build_ext})
