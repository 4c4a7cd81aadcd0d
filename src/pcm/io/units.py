"""User units in: values in mm, degrees, N and N mm (the CLI's, the live view's, the CSV
files') as the library's SI, each conversion written once, with the hint when values
given in mm look like metres. The way out is the result types' ``to_dict`` and
``text`` (with :mod:`pcm.io`'s MM, DEG, NMM), and :func:`mm_from_m` for a figure.

Every function leaves None as None (an option not given).
"""

from __future__ import annotations

import warnings

import numpy as np

from . import DEG, MM, NMM, POSE_UNITS
from ..model.limits import ParameterError, UnitsHint

__all__ = ["mm_from_m", "m_from_mm", "moment_from_Nmm", "rad_from_deg", "pose_from_mm_deg", "poses_from_mm_deg",
           "load_from_N_Nmm", "pose_coordinate_from_user", "lengths_from_mm",
           "position_from_mm", "fixed_lengths_from_mm", "reference_from_user", "metres_hint",
           "warn_metres", "WRENCH_COMPONENTS", "wrench_components_from_user"]

#: The wrench components by name, in the order of every wrench vector: force (N) at the
#: platform-frame origin, then moment (N m; N mm for users), base frame.
WRENCH_COMPONENTS = ("FX", "FY", "FZ", "MX", "MY", "MZ")


def mm_from_m(values):
    """Lengths (m) as mm, for a figure's axis or a printed number."""
    return None if values is None else np.asarray(values, dtype=float) * MM


def m_from_mm(values):
    """Lengths or positions (mm) as metres."""
    return None if values is None else np.asarray(values, dtype=float) / MM


def moment_from_Nmm(values):
    """Moments (N mm) as N m; a moment per unit of load (N mm / N) as m."""
    return None if values is None else np.asarray(values, dtype=float) / NMM


def rad_from_deg(values):
    """Angles (deg) as radians."""
    return None if values is None else np.asarray(values, dtype=float) / DEG


def pose_from_mm_deg(rows):
    """Poses [x, y, z (mm), rx, ry, rz (deg)], (..., 6), as [m, rad]."""
    if rows is None:
        return None
    rows = np.asarray(rows, dtype=float)
    return np.concatenate([rows[..., :3] / MM, rows[..., 3:] / DEG], axis=-1)


def poses_from_mm_deg(rows, design, param: str = "poses"):
    """Poses (mm, deg; rows of six) as [m, rad], warning when the positions look like
    metres already."""
    warn_metres(param, np.asarray(rows, dtype=float)[..., :3], design)
    return pose_from_mm_deg(rows)


def load_from_N_Nmm(rows):
    """Platform loads [fx, fy, fz (N), mx, my, mz (N mm)], (..., 6), as [N, N m]."""
    if rows is None:
        return None
    rows = np.asarray(rows, dtype=float)
    return np.concatenate([rows[..., :3], rows[..., 3:] / NMM], axis=-1)


def pose_coordinate_from_user(name: str, value):
    """One pose coordinate (x, y, z in mm; rx, ry, rz in deg) in SI (m, rad)."""
    return np.asarray(value, dtype=float) / POSE_UNITS[name][1]


def _plate_radius_mm(design) -> float:
    return MM * max(np.linalg.norm(design.base_points, axis=1).max(),
                    np.linalg.norm(design.platform_points, axis=1).max())


def metres_hint(name: str, values_mm, design) -> str | None:
    """The hint, naming ``name``, when values given in mm look like metres: all below
    1 mm while 1000 times them is at least a tenth of the design's plate radius (which
    is over 1 mm); None when they do not. ``name`` is the option repeated in the hint."""
    values_mm = np.asarray(values_mm, dtype=float).ravel()
    size_mm = _plate_radius_mm(design)
    big = float(np.max(np.abs(values_mm), initial=0.0))
    if size_mm > 1.0 and 0.0 < big < 1.0 and 1e3 * big >= 0.1 * size_mm:
        shown = " ".join(f"{v * 1e3:g}" for v in values_mm)
        return (f"{name} is in mm, and these values look like metres for a design of "
                f"{size_mm:.3g} mm plate radius: did you mean {name} {shown}?")
    return None


def warn_metres(param: str, values_mm, design) -> None:
    """Warn (:class:`pcm.model.limits.UnitsHint`) when :func:`metres_hint` has a hint;
    ``{param}`` in it stands for the parameter's name."""
    hint = metres_hint("{param}", values_mm, design)
    if hint is not None:
        warnings.warn(UnitsHint(param, hint), stacklevel=3)


def lengths_from_mm(values_mm, design, param: str = "lengths"):
    """Leg lengths (mm; one a leg, or rows of them) as metres, warning
    (:class:`pcm.model.limits.UnitsHint`) when they look like metres already; the
    library's solves check their count and values."""
    if values_mm is None:
        return None
    warn_metres(param, values_mm, design)
    return m_from_mm(values_mm)


def position_from_mm(values_mm, design, param: str = "position"):
    """A platform position (mm) as metres, warning when it looks like metres already."""
    warn_metres(param, values_mm, design)
    return m_from_mm(values_mm)


def reference_from_user(position_mm, rotation_deg, lengths_mm, design) -> dict:
    """A reference configuration given in mm and degrees (each None if not given) as
    :func:`pcm.analysis.reference.with_reference`'s keywords (m, rad), with the hint
    when the mm look like metres (``design`` None: no hint)."""
    for param, values in (("position", position_mm), ("lengths", lengths_mm)):
        if values is not None and design is not None:
            warn_metres(param, values, design)
    return {"position": m_from_mm(position_mm), "rotation": rad_from_deg(rotation_deg),
            "lengths": m_from_mm(lengths_mm)}


def fixed_lengths_from_mm(pairs, param: str = "lengths"):
    """(leg, length (mm)) pairs, legs numbered from 1 (floats that are whole numbers
    accepted), as the (leg, length (m)) pairs of :func:`pcm.solver.statics.inverse`'s
    ``lengths=``, which checks the legs. None or no pairs: None. A length that is not
    finite and > 0 mm is a ParameterError."""
    if not pairs:
        return None
    out = []
    for leg, mm in pairs:
        leg = int(leg) if float(leg) == int(leg) else leg
        if not (np.isfinite(mm) and mm > 0):
            raise ParameterError(param, f"leg {leg:g} length must be > 0 mm, got {mm:g}")
        out.append((leg, mm / MM))
    return out


def wrench_components_from_user(pairs, param: str = "held"):
    """(name, value) pairs, FX FY FZ in N and MX MY MZ in N mm (names in any case; values
    numbers or their text), as {NAME: value (N, N m)}; None or no pairs: None. An unknown
    name, a value that is not a finite number or a name given twice is a ParameterError."""
    if not pairs:
        return None
    out = {}
    for name, value in pairs:
        key = str(name).upper()
        if key not in WRENCH_COMPONENTS:
            raise ParameterError(param, f"wrench components are {' '.join(WRENCH_COMPONENTS)}, "
                                 f"got {name!r}")
        try:
            v = float(value)
        except ValueError:
            v = float("nan")
        if not np.isfinite(v):
            raise ParameterError(param, f"{key}: expected a finite number, got {value!r}")
        if key in out:
            raise ParameterError(param, f"{key} given twice")
        out[key] = v / NMM if key.startswith("M") else v
    return out

