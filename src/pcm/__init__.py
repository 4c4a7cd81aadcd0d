"""pcm: statics of parallel continuum manipulators (Cosserat-rod legs, shooting).

Library units are SI (m, rad, N, N m); see README.md for frames and conventions.

>>> import pcm
>>> robot = pcm.load_design()            # the paper's prototype
>>> sol = robot.inverse([0, 0, 0.4])     # platform centroid 400 mm above the base
>>> sol.converged, sol.lengths           # doctest: +SKIP

The names below load on first use (PEP 562), so that ``import pcm`` imports no numpy,
scipy or matplotlib until a name needs them; type checkers and IDEs see them through the
explicit imports under ``TYPE_CHECKING`` (tests/test_architecture.py keeps the two lists
equal).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

from . import _moved

_moved.install()            # pcm 0.1's module paths, deprecated (pcm._moved)

if TYPE_CHECKING:
    from .model.design import Design, DesignError, Leg, load_design
    from .solver.results import (ConvergenceError, Result, Solution, SolveOptions, State,
                                 Status, Strategy)
    from .model.rod import Rod
    from .solver.statics import forward, inverse, solve
    from .analysis.sweep import SweepResult, solve_path, sweep
    from .analysis.sensing import Sensing, SensingRows, sense, sense_rows
    from .analysis.study import StudyResult, study
    from .solver.tracking import Tracker
    from .solver.verdicts import Flag
    from .app.mesh import export_mesh
    from .analysis.calibration import calibrate
    from .app import viewer

#: Each public name and the module that defines it.
_HOME = {
    "Design": "model.design", "DesignError": "model.design", "Leg": "model.design",
    "load_design": "model.design",
    "Rod": "model.rod",
    "ConvergenceError": "solver.results", "Solution": "solver.results",
    "SolveOptions": "solver.results", "State": "solver.results", "Status": "solver.results",
    "Strategy": "solver.results", "Result": "solver.results",
    "forward": "solver.statics", "inverse": "solver.statics", "solve": "solver.statics",
    "SweepResult": "analysis.sweep", "solve_path": "analysis.sweep", "sweep": "analysis.sweep",
    "Sensing": "analysis.sensing", "SensingRows": "analysis.sensing",
    "sense": "analysis.sensing", "sense_rows": "analysis.sensing",
    "study": "analysis.study", "StudyResult": "analysis.study",
    "Tracker": "solver.tracking",
    "Flag": "solver.verdicts",
    "export_mesh": "app.mesh",
    "calibrate": "analysis.calibration",
}

#: Public modules reached as ``pcm.<name>`` that live in a wing under another name:
#: ``pcm.viewer`` is :mod:`pcm.app.viewer` (``pcm.viewer.show(design, solution)``).
_MODULES = _moved.ALIASES      # import pcm.viewer works too (pcm._moved's finder)

__all__ = list(_HOME)
#: The version, in this one place (pyproject.toml reads it).
__version__ = "0.2.0"


def __getattr__(name: str):
    """A public name (imported from its module once, then kept here) or a submodule."""
    if name in _HOME:
        importlib.import_module(".solver.statics", __name__)  # attaches Design.forward, .inverse
        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _MODULES:
        value = importlib.import_module(f".{_MODULES[name]}", __name__)
        globals()[name] = value
        return value
    if not name.startswith("__"):
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_HOME) | set(_MODULES))


class _Package(types.ModuleType):
    """pcm itself. ``pcm.sweep`` is a function and also 0.1's path of its module: loading
    that path (``from pcm.sweep import ...``, pcm._moved) makes the import system set the
    package's attribute to the module; the public function is kept instead."""

    def __setattr__(self, name, value):
        if name in _HOME and isinstance(value, types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
