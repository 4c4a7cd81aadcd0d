"""Which pose coordinates inverse kinematics leaves free for a design with n < 6 legs:
every set of 6 - n coordinates with the conditioning of the rest at the nominal
configuration (:func:`free_sets`), the default (:func:`ik_free`), and a given set
checked against the design, with a warning when the lengths control it poorly.
``pcm ik``, ``pcm workspace``, ``pcm design check`` and the design report use them.
"""

from __future__ import annotations

import warnings
from itertools import combinations

import numpy as np

from ..model import so3
from ..model.design import Design
from ..model.limits import ParameterError, PcmWarning
from ..model.poses import POSE_NAMES
from ..solver.statics import forward
from .sensitivity import body_jacobian

__all__ = ["free_sets", "ik_free", "straight_lengths", "FREE_ORDER", "FREE_CONDITION_MAX"]

#: Pose coordinates in the order of preference for leaving them free (a tie in the
#: conditioning below goes to the earlier set).
FREE_ORDER = ("x", "y", "rz", "z", "rx", "ry")
#: A set of free coordinates is valid when the remaining n pose coordinates are
#: controlled by the n lengths with a condition number below this (the n x n block of
#: the rate map, lengths and rotations made dimensionless by the mean leg length).
FREE_CONDITION_MAX = 1e4


def free_sets(design: Design) -> list[dict]:
    """Which 6 - n pose coordinates inverse kinematics of a design with n < 6 legs can
    leave free: every set, in the order of preference of FREE_ORDER, with the condition
    number of the n x n map from the n length rates to the prescribed coordinates' rates
    at the nominal configuration (FK at the [nominal] lengths, or at the straight lengths
    of the nominal pose); those below FREE_CONDITION_MAX are valid. Empty for 6 legs or more, or when the design has
    no nominal configuration or its FK does not converge."""
    n = design.n_legs
    L = design.nominal_lengths if design.nominal_lengths is not None else straight_lengths(design)
    if n >= 6 or L is None:
        return []
    fk = forward(design, L, verdicts=False)
    if not fk.converged:
        return []
    Jb = body_jacobian(fk)
    ls = float(np.mean(fk.lengths))
    # coordinate rates per unit length rate: dp = R v, d(rotvec) = Jr(rotvec)^-1 w
    G = np.vstack([fk.R @ Jb[:3], ls * np.linalg.solve(so3.right_jacobian(fk.rotvec), Jb[3:])])
    if not np.all(np.isfinite(G)):           # a singular linearisation: no set is valid
        G = np.zeros_like(G)
    out = []
    order = sorted(POSE_NAMES, key=FREE_ORDER.index)
    for free in combinations(order, 6 - n):
        rows = [POSE_NAMES.index(c) for c in POSE_NAMES if c not in free]
        sv = np.linalg.svd(G[rows], compute_uv=False)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
        out.append({"free": list(free), "condition": cond,
                    "valid": bool(cond < FREE_CONDITION_MAX)})
    return out


def ik_free(design: Design, free=()) -> tuple[str, ...]:
    """The pose coordinates inverse kinematics leaves free for ``design``.

    free : the set asked for (names from x, y, z, rx, ry, rz); empty: the default, for
    fewer than six legs the first valid set of :func:`free_sets` (the first 6 - n of
    :data:`FREE_ORDER` when none can be computed), none for six legs or more. A set
    given is checked against the design (ParameterError ``free``: a 6-leg design takes
    none, an n-leg one exactly 6 - n), and one the lengths control poorly at the nominal
    configuration is warned about (:class:`pcm.model.limits.PcmWarning`). ``pcm ik``
    and ``pcm design check`` both use it."""
    n, free = design.n_legs, tuple(free)
    if n >= 6:
        if free:
            raise ParameterError("free", f"the design {design.name!r} has {n} legs, so "
                                 f"inverse kinematics prescribes all six pose coordinates; "
                                 f"{{param}} is for designs with fewer than 6 legs")
        return ()
    sets = free_sets(design)
    valid = [f["free"] for f in sets if f["valid"]]
    if not free:
        return tuple(valid[0]) if valid else FREE_ORDER[:6 - n]
    listed = "; ".join(" ".join(f) for f in valid) or "none found"
    if len(set(free)) != 6 - n:
        raise ParameterError("free", f"the {n}-leg design {design.name!r} leaves exactly "
                             f"{6 - n} pose coordinates free, got {' '.join(free)} (sets "
                             f"the lengths control: {listed})")
    for f in sets:
        if set(f["free"]) == set(free) and not f["valid"]:
            warnings.warn(PcmWarning("free", f"{{param}} {' '.join(free)}: the lengths control the "
                                     f"other pose coordinates poorly at the nominal "
                                     f"configuration (condition number {f['condition']:.2g}); "
                                     f"the answer may lie far from the pose asked; sets the "
                                     f"lengths control: {listed}"), stacklevel=2)
    return free


def straight_lengths(design: Design) -> np.ndarray | None:
    """The commanded lengths (m) whose rods span the base-to-attachment distances at the
    nominal pose (the distances less the legs' length offsets), or None without one."""
    if design.nominal_position is None:
        return None
    R = so3.exp(design.nominal_rotation)
    tips = design.nominal_position + design.platform_points @ R.T
    return np.linalg.norm(tips - design.base_points, axis=1) - design.length_offsets
