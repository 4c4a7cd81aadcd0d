"""Platform pose coordinates: their names, the check of a list of names, and the forms
a pose may be given in (:func:`as_pose`: a rotation vector, a rotation matrix, a scipy
Rotation or a 4 x 4 homogeneous transform).

A pose is [x, y, z, rx, ry, rz]: the platform-frame origin in the base frame (m in the
library, mm in the CLI and files), then the platform's rotation vector (rad; degrees in
the CLI and files), R = exp(hat([rx, ry, rz])).
"""

from __future__ import annotations

import numpy as np

from . import so3

__all__ = ["POSE_NAMES", "check_pose_names", "as_pose"]

#: Platform pose coordinates: origin x, y, z (base frame) and rotation-vector components.
POSE_NAMES = ("x", "y", "z", "rx", "ry", "rz")


def check_pose_names(names, where: str, error=ValueError) -> tuple:
    """``names`` as a tuple of distinct names from POSE_NAMES; otherwise ``error`` (an
    exception class) with a message naming ``where``."""
    names = tuple(names)
    for name in names:
        if name not in POSE_NAMES:
            raise error(f"{where}: unknown pose coordinate {name!r}; expected names from "
                        f"{', '.join(POSE_NAMES)}")
    if len(set(names)) != len(names):
        raise error(f"{where}: a coordinate is named twice in {list(names)}")
    return names


def as_pose(position, rotation=None) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,) m, rotation vector (3,) rad) of a pose given as a position (3,)
    with a rotation (a rotation vector, a 3 x 3 matrix or a scipy Rotation:
    :func:`pcm.model.so3.as_rotation_vector`; None: none), or as a (4, 4) homogeneous
    transform (platform to base, metres; its last row [0, 0, 0, 1]) with no rotation.
    ValueError otherwise."""
    T = np.asarray(position, dtype=float) if not hasattr(position, "as_rotvec") else None
    if T is not None and T.shape == (4, 4):
        if rotation is not None:
            raise ValueError("position: a 4 x 4 transform carries its rotation; give no "
                             "rotation with it")
        if np.abs(T[3] - (0.0, 0.0, 0.0, 1.0)).max() > 1e-12:
            raise ValueError("position: a 4 x 4 transform's last row must be [0, 0, 0, 1]")
        return T[:3, 3].copy(), so3.as_rotation_vector(T[:3, :3], "position")
    rv = np.zeros(3) if rotation is None else so3.as_rotation_vector(rotation, "rotvec")
    return np.asarray(position, dtype=float), rv

