"""Unknown counts and scales of the legs (compiled; the slots are layout's): how many
base unknowns a leg has, how many the robot has, and the scale of each (N, N m or rad)."""

from __future__ import annotations

from .jit import njit
from .layout import CLAMPED, FL_BASE, FL_SPIN, TORSION_FREE, X_MU, X_SPIN


@njit(cache=True)
def leg_size(flags):
    """Number of base unknowns of one leg, equal to its number of residuals: n(0) (3),
    then the base moment (3 clamped, 2 torsion-free) or a spherical base's tilt (2), and
    the spin when it is an unknown (FL_SPIN, not clamped)."""
    clamped = flags[FL_BASE] == CLAMPED
    spin = flags[FL_SPIN] != 0
    return 3 + (3 if clamped else 2) + (1 if (spin and not clamped) else 0)


@njit(cache=True)
def leg_unknowns(leg_flags):
    """Number of leg unknowns of the whole robot (the sum of leg_size over the legs of
    the flag array leg_flags (n, NF)), equal to its number of leg residuals."""
    nx = 0
    for leg in range(leg_flags.shape[0]):
        nx += leg_size(leg_flags[leg])
    return nx


@njit(cache=True)
def unknown_scale(i, base, scales):
    """Scale of leg unknown slot i of a leg with base joint code ``base``: force (n(0)),
    moment (mu) or angle (the spherical base's tilt, the spin theta)."""
    if i < X_MU:
        return scales[1]
    if base == CLAMPED or (i < X_SPIN and base == TORSION_FREE):
        return scales[2]
    return 1.0
