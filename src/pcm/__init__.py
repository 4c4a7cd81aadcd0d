"""pcm: statics of parallel continuum manipulators (Cosserat-rod legs, shooting).

Library units are SI (m, rad, N, N m); see README.md for frames and conventions.

>>> import pcm
>>> robot = pcm.load_design()            # the paper's prototype
>>> sol = robot.inverse([0, 0, 0.4])     # platform centroid 400 mm above the base
>>> sol.converged, sol.lengths           # doctest: +SKIP
"""

from .design import Design, DesignError, Leg, load_design
from .rod import Rod
from .results import ConvergenceError, Solution, State, Status
from .statics import forward, inverse, solve
from .sweep import SweepResult, solve_path, sweep
from .tracking import Tracker
from .verdicts import Flag

__all__ = ["Design", "DesignError", "Leg", "Rod", "load_design", "forward", "inverse", "solve",
           "Solution", "State", "Status", "Flag", "ConvergenceError", "sweep", "solve_path", "SweepResult",
           "Tracker"]
__version__ = "0.1.0"
