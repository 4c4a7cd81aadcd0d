"""A design's reference configuration: the pose and/or leg lengths that a design report,
a workspace slice, the live view and the stability studies start from and centre on.

It is given (``position``, ``rotation``, ``lengths``: on the command line ``--position``,
``--rotation``, ``--lengths``) or the design's ``[nominal]`` section; a given reference
replaces ``[nominal]`` whole. Without either, :func:`with_reference` raises a DesignError
that names both ways. A study that needs a pose (the workspace maps) gets, from lengths
alone, the forward kinematics pose of those lengths; a study at fixed lengths (a load
sweep, a critical load) gets, from a pose alone, the inverse kinematics lengths there.
"""

from __future__ import annotations

import numpy as np

from ..model.design import Design, DesignError
from ..model.limits import ParameterError
from ..solver.statics import forward, inverse

__all__ = ["NO_REFERENCE", "with_reference", "reference_pose", "reference_lengths"]

#: Why a study has no reference, and the two ways of giving one.
NO_REFERENCE = ("no reference configuration: give a pose (--position X Y Z in mm, "
                "optionally --rotation RX RY RZ in deg) or leg lengths (--lengths L1 .. Ln "
                "in mm), or add a [nominal] section (position_mm, rotation_deg and/or "
                "lengths_mm) to the design")


def with_reference(design: Design, position=None, rotation=None, lengths=None, *,
                   pose: bool = False) -> Design:
    """``design`` with its reference configuration: the one given (position (3,) m,
    rotation (3,) rotation vector in rad, only with a position; lengths (n,) m), which
    replaces ``[nominal]`` (but for the pose a platform guide holds, which lengths alone
    keep), else the design's own ``[nominal]``. DesignError
    (:data:`NO_REFERENCE`) without either. pose : the reference must hold a pose: from
    lengths alone, the pose forward kinematics reaches at them (ConvergenceError if it
    does not converge)."""
    if position is None and rotation is not None and np.any(np.asarray(rotation) != 0):
        raise ParameterError("rotation", "{param} needs a position (the pose it turns)")
    if position is None and lengths is not None and design.platform_held:
        position, rotation = design.nominal_position, design.nominal_rotation  # the guide's
    if position is not None or lengths is not None:
        design = design.with_nominal(position, rotation, lengths)
    elif design.nominal_position is None and design.nominal_lengths is None:
        raise DesignError(f"design {design.name!r}: {NO_REFERENCE}")
    if pose and design.nominal_position is None:
        sol = forward(design, design.nominal_lengths).check()
        design = design.with_nominal(sol.position, sol.rotvec, design.nominal_lengths)
    return design


def reference_pose(design: Design) -> np.ndarray:
    """(6,) the reference pose [x, y, z (m), rx, ry, rz (rad)] of ``design``
    (:func:`with_reference` with ``pose=True``)."""
    d = with_reference(design, pose=True)
    return np.r_[d.nominal_position, d.nominal_rotation]


def reference_lengths(design: Design, position=None, rotation=None, lengths=None):
    """(n,) the reference leg lengths (m) of ``design`` with the reference given as for
    :func:`with_reference` (else its ``[nominal]``): the lengths given or nominal, else
    those inverse kinematics holds the reference pose with (the coordinates a design of
    fewer than six legs leaves free: :func:`pcm.analysis.freesets.ik_free`;
    ConvergenceError if it does not converge)."""
    from .freesets import ik_free
    d = with_reference(design, position, rotation, lengths)
    if d.nominal_lengths is not None:
        return np.asarray(d.nominal_lengths, dtype=float)
    return inverse(d, d.nominal_position, d.nominal_rotation, free=ik_free(d)).check().lengths

