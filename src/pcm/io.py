"""User units and file formats: the one place where SI values become mm, degrees, N and
N mm, where JSON gets its null for NaN, and where CSV tables are written (one header
row, units in the column names, floats to 9 significant digits).

Every result type's ``to_dict()`` (JSON-ready, user units) and ``to_csv(path)`` use
these; the CLI, the report and the benchmarks print what they give.
"""

from __future__ import annotations

import csv
import math

import numpy as np

__all__ = ["MM", "DEG", "NMM", "POSE_COLUMNS", "TWIST_ROWS", "WRENCH_ROWS", "POSE_UNITS",
           "pose_user", "to_list", "write_csv", "cell"]

#: SI -> user units: m -> mm, rad -> deg, N m -> N mm.
MM = 1e3
DEG = 180.0 / math.pi
NMM = 1e3

#: Pose coordinates as columns (the platform-frame origin, mm; the rotation vector, deg).
POSE_COLUMNS = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
#: Body-twist rows of the manipulator Jacobian (per mm of leg length: mm/mm, deg/mm).
TWIST_ROWS = ["vx_mm", "vy_mm", "vz_mm", "wx_deg", "wy_deg", "wz_deg"]
#: Wrench rows of a stiffness (N, N mm).
WRENCH_ROWS = ["Fx_N", "Fy_N", "Fz_N", "Mx_Nmm", "My_Nmm", "Mz_Nmm"]
#: Unit of each pose coordinate as users see it, and the factor from SI to it.
POSE_UNITS = {"x": ("mm", MM), "y": ("mm", MM), "z": ("mm", MM),
              "rx": ("deg", DEG), "ry": ("deg", DEG), "rz": ("deg", DEG)}


def pose_user(position, rotvec) -> list:
    """[x, y, z (mm), rx, ry, rz (deg)] of a position (m) and a rotation vector (rad)."""
    return to_list(np.r_[np.asarray(position, float) * MM, np.asarray(rotvec, float) * DEG])


def to_list(a):
    """A JSON-ready nested list of an array (or a float), NaN and inf as None."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        v = float(a)
        return v if math.isfinite(v) else None
    return [to_list(x) for x in a]


def cell(x) -> str:
    """One CSV cell: floats to 9 significant digits (nan for None or NaN), booleans as
    true/false, the rest as text."""
    if x is None:
        return "nan"
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.9g}"
    return str(x)


def write_csv(path, header: list, rows: list) -> None:
    """Write one header row, then ``rows`` (see :func:`cell`). Raises OSError when the
    path cannot be written."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows([cell(x) for x in row] for row in rows)
