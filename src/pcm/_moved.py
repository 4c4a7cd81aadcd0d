"""The module paths of pcm 0.1, which 0.2 moved into its wings: each old name still
imports, as the same module object as the new one, with a DeprecationWarning, until
0.3 (CHANGELOG.md). ``import pcm.statics``, ``from pcm.statics import forward`` and
``pcm.statics`` as an attribute all work; ``python -m`` takes the new paths only.

A finder on ``sys.meta_path`` (installed by ``pcm/__init__.py``) answers the old names;
the modules themselves live only at their new paths. It also answers the public short
paths of :data:`ALIASES` (``import pcm.viewer``), without a warning: those are names to
keep, not old ones.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings

#: Old module path (under pcm) -> new.
MOVED = {
    "design": "model.design", "rod": "model.rod", "so3": "model.so3", "poses": "model.poses",
    "designs": "model.designs", "progress": "io.progress",
    "kernels": "engine.kernels", "packing": "engine.packing",
    "statics": "solver.statics", "tracking": "solver.tracking", "verdicts": "solver.verdicts",
    "results": "solver.results", "modes": "solver.modes", "dynamics": "solver.dynamics",
    "sweep": "analysis.sweep", "motion": "analysis.motion",
    "cli": "app.cli", "report": "app.report", "design_report": "app.design_report",
    "report_writer": "app.report_writer", "designinfo": "app.designinfo", "serve": "app.serve",
    "live": "app.live", "plot": "app.plot", "html_view": "app.html_view", "paper": "app.paper",
}

#: Public short path (under pcm) -> the module in its wing: ``pcm.viewer`` is
#: :mod:`pcm.app.viewer` (pcm/__init__.py's ``_MODULES`` gives the attribute).
ALIASES = {"viewer": "app.viewer"}
#: Both, as the finder looks names up (it is asked about every import in the process).
_PATHS = {**MOVED, **ALIASES}


def new_name(fullname: str) -> str | None:
    """The new path of an old module path (``pcm.kernels.rod`` -> ``pcm.engine.kernels.rod``)
    or of a public alias (``pcm.viewer`` -> ``pcm.app.viewer``), or None if ``fullname``
    is neither."""
    parts = fullname.split(".")
    if parts[0] != "pcm" or len(parts) < 2 or parts[1] not in _PATHS:
        return None
    return ".".join(["pcm", _PATHS[parts[1]], *parts[2:]])


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path=None, target=None):
        new = new_name(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, self, is_package=False)

    def create_module(self, spec):
        new = new_name(spec.name)
        if spec.name.split(".")[1] not in ALIASES:
            warnings.warn(f"{spec.name} moved to {new} in pcm 0.2.0; the old name works "
                          "until 0.3 (CHANGELOG.md)", DeprecationWarning, stacklevel=4)
        module = importlib.import_module(new)     # the module itself, not a copy
        spec.loader_state = (module.__spec__, module.__loader__)
        return module

    def exec_module(self, module):
        # the import system set the old name's spec on the module: give it back its own
        if module.__spec__.loader is self:
            module.__spec__, module.__loader__ = module.__spec__.loader_state


def install() -> None:
    """Put the finder first on ``sys.meta_path`` (once), so that an old submodule path
    (``pcm.kernels.binding``) is the new module, not a second copy loaded from its file."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())
