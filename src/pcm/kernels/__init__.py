"""Compiled hot code (numba ``@njit(cache=True)`` on plain float64/int64 arrays), by
concern: ``layout`` names every array slot; ``rod`` integrates one rod with its
sensitivities; ``residuals`` forms the boundary-value residual and its structured
Jacobian blocks; ``linalg`` factorises them (per-leg LU and a Schur complement);
``newton`` solves (damped Newton, Levenberg-Marquardt, natural-parameter continuation);
``starts`` gives linear-beam cold starts; ``chains`` solves trajectories and sequences;
``scan`` gives the verdicts' compiled part (conjugate points, rod distances);
``modes`` carries small harmonic vibrations along the legs (pcm.modes); ``dynamics``
integrates one implicit time step of the rods with inertia and damping (pcm.dynamics).

Nothing here knows about files, designs, units other than SI, or Python objects. Only
the solver layer (:mod:`pcm.statics`, :mod:`pcm.verdicts`) calls these functions; the
rest of pcm asks the solver layer.
"""

from .chains import solve_chain, track_step
from .layout import *  # noqa: F401,F403 (the named layout is the boundary's vocabulary)
from .layout import leg_size, unknown_scale
from .newton import FOLLOW_TOL, THETA_MAX, follow, newton
from .residuals import evaluate, jacobian_dense
from .rod import (RK4, RK6, SCHEME_NAMES, coarse_steps, integrate, leg_tangents_along,
                  rod_states)
from .scan import (MAXCP, frames_geometry, plate_depths, polylines_touch, rod_gaps,
                   verdict_scan)
from .starts import beam_guess, beam_pose

__all__ = ["solve_chain", "track_step", "leg_size", "unknown_scale", "FOLLOW_TOL",
           "THETA_MAX", "follow", "newton", "evaluate", "jacobian_dense", "RK4", "RK6",
           "SCHEME_NAMES", "coarse_steps", "integrate", "leg_tangents_along", "rod_states",
           "MAXCP", "rod_gaps", "polylines_touch", "plate_depths", "frames_geometry",
           "verdict_scan", "beam_guess", "beam_pose"]
