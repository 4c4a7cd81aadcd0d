"""Compiled hot code (numba ``@njit(cache=True)`` on plain float64/int64 arrays), by
concern: ``layout`` names every array slot and code; ``counts`` the legs' unknowns;
``rod`` integrates one rod with its sensitivities; ``residuals`` forms the
boundary-value residual and its structured Jacobian blocks; ``linalg`` factorises them
(per-leg LU and a Schur complement); ``iteration`` holds what the Newton-like loops
share (Broyden's update, the contraction monitor, their counters); ``solvers`` solves
(damped Newton, Levenberg-Marquardt, natural-parameter continuation); ``starts`` gives linear-beam cold
starts; ``chains`` tracks trajectories; ``sweeps`` solves sequences with their verdicts'
data; ``scan`` gives the verdicts' compiled part (conjugate points, rod distances);
``modes`` carries small harmonic vibrations along the legs (pcm.solver.modes); ``dynamics``
integrates one implicit time step of the rods with inertia and damping (pcm.solver.dynamics).

The entry points (``pcm.engine.kernels.newton``, ...) are bound on first use by ``binding``:
those of the statics (kinematics, tracking, chains, verdicts, modes) to the module
compiled ahead of time (``aot``: in the wheel, or at a build from source) when it
matches these sources and this CPU can run it,
the others (dynamics) and every entry point otherwise to numba's JIT. Importing this
package imports neither numba nor a kernel module; the layout's names are here at once.

Nothing here knows about files, designs, units other than SI, or Python objects. Only
the solver layer (:mod:`pcm.solver.statics`, :mod:`pcm.solver.verdicts`) calls these functions; the
rest of pcm asks the solver layer.
"""

import importlib as _importlib
import os as _os

from . import binding as _binding
from .binding import prepared  # noqa: F401 (a hot loop's call, checked once)
from .layout import *  # noqa: F401,F403 (the named layout is the boundary's vocabulary)

#: The kernel modules: this package's source files, without the private ones (a listing
#: of the folder, 20 us; pkgutil's scan cost 13 ms of every start-up).
_SUBMODULES = {f[:-3] for f in _os.listdir(_os.path.dirname(__file__))
               if f.endswith(".py") and not f.startswith("_")}


def __getattr__(name):
    """An entry point (bound once, then a plain attribute) or a kernel module."""
    if name in _SUBMODULES:
        return _importlib.import_module(f"{__name__}.{name}")
    value = _binding.resolve(name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_binding.HOME) | _SUBMODULES)
