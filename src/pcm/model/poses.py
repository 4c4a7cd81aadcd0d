"""Platform pose coordinates: their names, and the check of a list of names.

A pose is [x, y, z, rx, ry, rz]: the platform-frame origin in the base frame (m in the
library, mm in the CLI and files), then the platform's rotation vector (rad; degrees in
the CLI and files), R = exp(hat([rx, ry, rz])).
"""

from __future__ import annotations

__all__ = ["POSE_NAMES", "check_pose_names"]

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
