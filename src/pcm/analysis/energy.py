"""Elastic strain energy of the legs (J), from the rod states of a solution.

U = sum over legs of int_0^L (1/2) [ (v - v*)^T Kse (v - v*) + (u - u*)^T Kbt (u - u*) ] ds,
with Kse (v - v*) = R^T n and Kbt (u - u*) = R^T m (paper eq. 4), so the integrand is
(1/2) [ (R^T n)^T Kse^-1 (R^T n) + (R^T m)^T Kbt^-1 (R^T m) ].
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import simpson

from ..solver.results import Solution

__all__ = ["strain_energy"]


def strain_energy(sol: Solution) -> float:
    """Total elastic energy of all legs (J), integrated on the solve's own grid (its
    steps of RK6 or RK4) with Simpson's rule (composite, fourth order)."""
    total = 0.0
    for leg, st in zip(sol.design.legs, sol.rod_states()):
        Rt = np.transpose(st["R"], (0, 2, 1))
        nl = np.einsum("kij,kj->ki", Rt, st["n"])
        ml = np.einsum("kij,kj->ki", Rt, st["m"])
        dens = 0.5 * ((nl**2) @ (1.0 / leg.rod.kse) + (ml**2) @ (1.0 / leg.rod.kbt))
        total += float(simpson(dens, x=st["s"]))
    return total
