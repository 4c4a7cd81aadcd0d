"""Robot designs: legs (base point and joint, platform point and joint, rod), platform,
gravity; loading and validating design files (TOML).

Library units are SI (m, rad, N, kg). Design files use mm, degrees, GPa and say so in
every key name (see docs/design-files.md and ``designs/prototype.toml``). Frames: the
base frame sits at the base plate with z up; each ``platform`` point is given in the
platform frame, whose origin is the point that poses and applied loads refer to (the
attachment points' centroid in the built-in designs).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np

from .limits import MAX_LEGS
from .poses import POSE_NAMES, check_pose_names
from .rod import Rod

__all__ = ["Leg", "Design", "DesignError", "load_design", "design_from_dict", "design_to_toml",
           "pattern_points", "BASE_JOINTS", "PLATFORM_JOINTS", "check_toml_shape",
           "MAX_FILE_BYTES", "MAX_LINE_CHARS", "MAX_DEPTH"]

#: Base joints (the kernels have a code for each: pcm.engine.packing maps them).
BASE_JOINTS = ("torsion-free", "clamped", "spherical")
PLATFORM_JOINTS = ("clamped", "spherical")

#: Largest design file read (bytes): a design is a few kB; an 80 MB one took 88 s and
#: 917 MB before it was refused.
MAX_FILE_BYTES = 1 << 20
#: Longest line of a design file (characters), and deepest nesting of its arrays and
#: inline tables: tomllib is quadratic in a dotted key's length and recursive in the
#: nesting (see :func:`check_toml_shape`).
MAX_LINE_CHARS = 10_000
MAX_DEPTH = 32

#: Two points closer than this (m) are "coincident".
COINCIDENT_TOL = 1e-6


class DesignError(ValueError):
    """A design (file or object) that pcm refuses; the message names the key."""


def _vec3(v) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(3)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Leg:
    """One leg of the robot.

    base : hole centre where the rod leaves the base (m, base frame).
    platform : attachment point (m, platform frame).
    rod : the leg's :class:`~pcm.model.rod.Rod`.
    base_joint : ``"torsion-free"`` (position and tangent fixed, free to spin about the
        tangent, zero torsional moment; the paper's eq. 5), ``"clamped"`` (position and
        frame fixed) or ``"spherical"`` (a pin: position fixed, zero moment, the rod's
        base tangent free).
    platform_joint : ``"clamped"`` (tip frame fixed to the platform) or ``"spherical"``
        (tip position fixed to the platform, zero tip moment).
    base_rotation : rotation vector (rad) of the hole's frame in the base frame; the rod
        leaves along its z axis. Zero: straight up.
    platform_rotation : rotation vector (rad) of the tip's frame in the platform frame;
        a clamped tip's tangent is its z axis. Zero: normal to the platform.
    length_offset : m, the rod's arc length from its base hole to the platform minus the
        leg's length as pcm takes and gives it (the commanded length: what the actuator
        is told or reports). Zero by default; a calibration (``pcm calibrate --fit
        length_offsets``) finds it, for a clamp that holds the rod a little off its zero.
        Every solve honours it: lengths in and out are commanded lengths, the rod's shape,
        strain and mass are those of its arc length (:meth:`Design.rod_lengths`).
    """

    base: np.ndarray
    platform: np.ndarray
    rod: Rod
    base_joint: str = "torsion-free"
    platform_joint: str = "clamped"
    base_rotation: np.ndarray = field(default_factory=lambda: _vec3((0, 0, 0)))
    platform_rotation: np.ndarray = field(default_factory=lambda: _vec3((0, 0, 0)))
    length_offset: float = 0.0

    def __post_init__(self):
        for name in ("base", "platform", "base_rotation", "platform_rotation"):
            a = _vec3(getattr(self, name))
            if not np.all(np.isfinite(a)):
                raise DesignError(f"leg {name} must be finite, got {a.tolist()}")
            object.__setattr__(self, name, a)
        try:
            offset = float(self.length_offset)
        except (TypeError, ValueError):
            offset = float("nan")
        if not np.isfinite(offset):
            raise DesignError(f"leg length_offset must be a finite number (m), got "
                              f"{self.length_offset!r}")
        object.__setattr__(self, "length_offset", offset)
        if self.base_joint not in BASE_JOINTS:
            raise DesignError(f"unknown base joint {self.base_joint!r}; expected one of "
                              f"{', '.join(BASE_JOINTS)}")
        if self.platform_joint not in PLATFORM_JOINTS:
            raise DesignError(f"unknown platform joint {self.platform_joint!r}; expected one "
                              f"of {', '.join(PLATFORM_JOINTS)}")

    @property
    def spin_unknown(self) -> bool:
        """True when the base lets the rod spin (torsion-free or spherical) and the spin
        angle is a real unknown (rod not symmetric about its tangent)."""
        return self.base_joint != "clamped" and not self.rod.spin_symmetric


@dataclass(frozen=True, eq=False)
class Design:
    """A parallel continuum manipulator.

    name : label.
    legs : the legs, numbered from 1 in everything a user sees.
    Solve with :meth:`forward` and :meth:`inverse` (:func:`pcm.solver.statics.forward`,
    :func:`pcm.solver.statics.inverse`, attached by the solver layer when pcm is imported).
    platform_mass : kg; its weight acts at ``platform_com`` (m, platform frame).
    platform_inertia : (3, 3) the platform's inertia tensor about its centre of mass
        (kg m^2, platform frame; symmetric, positive semi-definite); only vibrations
        (:mod:`pcm.solver.modes`) use it.
    gravity : m/s^2, base frame (zero: no gravity).
    nominal_position, nominal_rotation, nominal_lengths : an optional reference
        configuration (m, rotation vector in rad, m) used for defaults and reports.
    platform_held : pose coordinates (names of ``POSE_NAMES``: x, y, z of the platform
        origin in the base frame; rx, ry, rz, which only go together) that a frictionless
        guide holds at the nominal pose, as a test rig's linear bearing does; the guide's
        reaction takes up the balance in those directions. Forward kinematics and load
        sweeps honour it; inverse kinematics refuses such a design.
    pattern : the ``[pattern]`` section the legs were generated from (file units: mm,
        deg; with ``overridden_legs``, the legs a ``[[leg]]`` table changed), or None.
        Only reports read it; the legs are the design.
    """

    name: str
    legs: tuple[Leg, ...]
    platform_mass: float = 0.0
    platform_com: np.ndarray = field(default_factory=lambda: _vec3((0, 0, 0)))
    platform_inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    gravity: np.ndarray = field(default_factory=lambda: _vec3((0, 0, 0)))
    nominal_position: np.ndarray | None = None
    nominal_rotation: np.ndarray = field(default_factory=lambda: _vec3((0, 0, 0)))
    nominal_lengths: np.ndarray | None = None
    platform_held: tuple = ()
    description: str = ""
    source: str | None = None
    pattern: dict | None = None
    #: :func:`pcm.solver.statics.forward` and :func:`~pcm.solver.statics.inverse` as
    #: methods, attached when the solver wing is imported (``import pcm`` does it on the
    #: first public name). The model wing does not import the solver, so their types say
    #: only "a callable" here; the functions themselves are fully typed.
    forward: ClassVar[Callable[..., Any]]
    inverse: ClassVar[Callable[..., Any]]

    def __post_init__(self):
        object.__setattr__(self, "legs", tuple(self.legs))
        object.__setattr__(self, "platform_held", tuple(self.platform_held))
        for name in ("platform_com", "gravity", "nominal_rotation"):
            object.__setattr__(self, name, _vec3(getattr(self, name)))
        inertia = np.array(self.platform_inertia, dtype=float)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        inertia.setflags(write=False)
        object.__setattr__(self, "platform_inertia", inertia)
        if self.nominal_position is not None:
            object.__setattr__(self, "nominal_position", _vec3(self.nominal_position))
        if self.nominal_lengths is not None:
            a = np.array(self.nominal_lengths, dtype=float).reshape(-1)
            a.setflags(write=False)
            object.__setattr__(self, "nominal_lengths", a)
        _check_design(self)

    def __repr__(self) -> str:
        """One line (the fields are many): name, legs, joints, plate mass, reference."""
        joints = sorted({f"{leg.base_joint}-{leg.platform_joint}" for leg in self.legs})
        nominal = "no [nominal]" if self.nominal_position is None and \
            self.nominal_lengths is None else "with [nominal]"
        return (f"Design({self.name!r}: {self.n_legs} legs ({', '.join(joints)}), platform "
                f"{self.platform_mass:g} kg, {nominal})")

    def _repr_html_(self) -> str:
        """The design in a notebook: one row per leg (holes mm, joints, rod)."""
        from .display import table
        offsets = bool(np.any(self.length_offsets))
        rows = [[i + 1, _mm3(leg.base), _mm3(leg.platform),
                 f"{leg.base_joint} / {leg.platform_joint}",
                 f"{leg.rod.diameter * 1e3:g}", f"{leg.rod.youngs_modulus / 1e9:g}",
                 "-" if leg.rod.yield_strain is None else f"{100 * leg.rod.yield_strain:g}%"]
                + ([f"{leg.length_offset * 1e3:.4f}"] if offsets else [])
                for i, leg in enumerate(self.legs)]
        return table(repr(self), ["leg", "base point (mm)", "platform point (mm)",
                                  "joints (base / platform)", "d (mm)", "E (GPa)",
                                  "yield strain"] + (["length offset (mm)"] if offsets else []),
                     rows, self.description or None)

    @property
    def n_legs(self) -> int:
        """Number of legs (numbered 1..n_legs in everything a user sees)."""
        return len(self.legs)

    @property
    def yield_strains(self) -> np.ndarray:
        """(n,) each leg's rod's ``yield_strain`` (dimensionless), NaN where its rod sets
        none; a new array each time."""
        return np.array([np.nan if leg.rod.yield_strain is None else leg.rod.yield_strain
                         for leg in self.legs])

    @property
    def length_offsets(self) -> np.ndarray:
        """(n,) each leg's ``length_offset`` (m): rod arc length = commanded length + it."""
        return np.array([leg.length_offset for leg in self.legs])

    def rod_lengths(self, lengths) -> np.ndarray:
        """(n,) or (..., n): the rods' arc lengths (m) at the commanded leg lengths
        ``lengths`` (m), which are what every solve takes and gives: lengths plus
        :attr:`length_offsets`. A new array."""
        return np.asarray(lengths, dtype=float) + self.length_offsets

    @property
    def base_points(self) -> np.ndarray:
        """(n, 3) hole centres (m, base frame)."""
        return np.array([leg.base for leg in self.legs])

    @property
    def platform_points(self) -> np.ndarray:
        """(n, 3) attachment points (m, platform frame)."""
        return np.array([leg.platform for leg in self.legs])

    @property
    def platform_radius(self) -> float:
        """The platform's size (m): the largest distance of the attachment points from
        their centroid; where they coincide (a single leg, a common point), that of the
        base holes; 0.0 where those coincide too. The scale the design report and the
        studies give their pose offsets and load arms."""
        for points in (self.platform_points, self.base_points):
            r = float(np.linalg.norm(points - points.mean(axis=0), axis=1).max())
            if r > 1e-9:
                return r
        return 0.0

    @functools.cached_property
    def bending_stiffness(self) -> float:
        """Mean EI of the legs (N m^2): sets the force scale of the solver. Computed once
        (a design is immutable)."""
        return float(np.mean([leg.rod.EI for leg in self.legs]))

    @property
    def held_mask(self) -> np.ndarray:
        """(6,) bool over POSE_NAMES: the coordinates the platform guide holds."""
        return np.array([name in self.platform_held for name in POSE_NAMES])

    def with_nominal(self, position=None, rotation=None, lengths=None) -> "Design":
        """A copy of this design whose reference configuration (``[nominal]``) is the one
        given, in place of its own: position (3,) m, rotation (3,) rotation vector (rad;
        default 0), lengths (n,) m; what is not given is not set. Checked as a design."""
        return dataclasses.replace(self, nominal_position=position, nominal_lengths=lengths,
                                   nominal_rotation=np.zeros(3) if rotation is None
                                   else rotation)

    @property
    def held_pose(self) -> np.ndarray:
        """(6,) the pose the guide holds: nominal position (m) and rotation vector (rad)."""
        p = self.nominal_position if self.nominal_position is not None else np.zeros(3)
        return np.concatenate([p, self.nominal_rotation])


def _check_leg_count(n: int, where: str) -> None:
    if n > MAX_LEGS:
        raise DesignError(f"{where}: at most {MAX_LEGS} legs, got {n} (a solve's cost grows "
                          f"with the cube of the legs: 64 legs took 6.6 s a check)")


def _check_design(d: Design) -> None:
    if not isinstance(d.name, str) or not d.name.strip():
        raise DesignError("name: must be a non-empty string")
    n = len(d.legs)
    if n < 1:
        raise DesignError("leg: a design needs at least 1 leg, got 0")
    _check_leg_count(n, "leg")
    if not (np.isfinite(d.platform_mass) and d.platform_mass >= 0.0):
        raise DesignError(f"platform.mass_kg: must be finite and >= 0, got {d.platform_mass}")
    for name in ("platform_com", "gravity", "nominal_rotation"):
        if not np.all(np.isfinite(getattr(d, name))):
            raise DesignError(f"{name}: must be finite")
    J = d.platform_inertia
    if (J.shape != (3, 3) or not np.all(np.isfinite(J)) or np.abs(J - J.T).max() > 1e-12 * max(
            np.abs(J).max(), 1e-300) or np.linalg.eigvalsh(J).min() < -1e-12 * np.abs(J).max()):
        raise DesignError("platform.inertia_kg_m2: must be 3 finite numbers (the diagonal) or "
                          "a symmetric, positive semi-definite 3 x 3 matrix")
    for what, pts in (("base_mm", d.base_points), ("platform_mm", d.platform_points)):
        for i in range(n):
            for j in range(i):
                if np.linalg.norm(pts[i] - pts[j]) < COINCIDENT_TOL:
                    raise DesignError(f"leg[{i + 1}].{what}: coincides with leg[{j + 1}].{what} "
                                      f"({[round(float(v), 6) for v in pts[i] * 1e3]} mm); attachment "
                                      f"points must be distinct")
    held = check_pose_names(d.platform_held, "platform.held", DesignError)
    if 0 < len({"rx", "ry", "rz"} & set(held)) < 3:
        raise DesignError(f"platform.held: rx, ry and rz are held together or not at all, "
                          f"got {list(held)}")
    if set(held) & {"x", "y", "z"} and d.nominal_position is None:
        raise DesignError("platform.held: needs [nominal] position_mm (the guide holds the "
                          "platform there)")
    if len(held) == 6:
        raise DesignError("platform.held: holding all six coordinates leaves nothing to solve")
    # Spherical tips on one line let the platform turn about it freely; clamped tips
    # resist that turn by bending, and a single leg resists its own spin only when clamped
    # at both ends.
    if "rx" not in held and all(leg.platform_joint == "spherical" for leg in d.legs):
        c = d.platform_points - d.platform_points.mean(axis=0)
        sv = np.linalg.svd(c, compute_uv=False)
        if n < 3 or sv[1] < 1e-6 * max(sv[0], 1e-300):
            raise DesignError("leg.platform_mm: the spherical platform joints are collinear "
                              "(a degenerate pattern); the platform's rotation about that "
                              "line would be undetermined")
    elif n == 1 and "rx" not in held and (d.legs[0].base_joint,
                                         d.legs[0].platform_joint) != ("clamped", "clamped"):
        raise DesignError("leg: a single leg must be clamped at both ends "
                          "(base_joint = platform_joint = \"clamped\"), or the platform's "
                          "spin about it would be undetermined")
    if d.nominal_lengths is not None:
        if d.nominal_lengths.shape != (n,):
            raise DesignError(f"nominal.lengths_mm: expected {n} lengths (one per leg), got "
                              f"{d.nominal_lengths.size}")
        if not np.all(np.isfinite(d.nominal_lengths)) or np.any(d.nominal_lengths <= 0):
            raise DesignError("nominal.lengths_mm: lengths must be finite and > 0")
    if d.nominal_position is not None and not np.all(np.isfinite(d.nominal_position)):
        raise DesignError("nominal.position_mm: must be finite")


# ----------------------------------------------------------------------------- files

_ROD_KEYS = {
    # key: (kind, required at top level, scale to SI)
    "diameter_mm": ("number", True, 1e-3),
    "inner_diameter_mm": ("number", False, 1e-3),
    "youngs_modulus_GPa": ("number", True, 1e9),
    "poisson_ratio": ("number", True, 1.0),
    "density_kg_m3": ("number", False, 1.0),
    "viscosity_Pa_s": ("number", False, 1.0),
    "drag_coefficient": ("number", False, 1.0),
    "precurvature_per_m": ("vec3", False, 1.0),
    "distributed_force_N_per_m": ("vec3", False, 1.0),
    "distributed_moment_Nm_per_m": ("vec3", False, 1.0),
    "yield_strain": ("number", False, 1.0),
}
_ROD_FIELDS = {
    "diameter_mm": "diameter", "inner_diameter_mm": "inner_diameter",
    "youngs_modulus_GPa": "youngs_modulus", "poisson_ratio": "poisson_ratio",
    "density_kg_m3": "density", "viscosity_Pa_s": "viscosity",
    "drag_coefficient": "drag_coefficient",
    "precurvature_per_m": "precurvature",
    "distributed_force_N_per_m": "distributed_force",
    "distributed_moment_Nm_per_m": "distributed_moment",
    "yield_strain": "yield_strain",
}
_TOP_KEYS = {"name", "description", "rod", "platform", "gravity", "nominal", "leg",
             "pattern"}
_PATTERN_KEYS = {"legs", "base_radius_mm", "platform_radius_mm", "major_angle_deg",
                 "platform_rotation_deg", "base_joint", "platform_joint"}
_PLATFORM_KEYS = {"mass_kg", "center_of_mass_mm", "inertia_kg_m2", "held"}
_GRAVITY_KEYS = {"vector_m_s2"}
_NOMINAL_KEYS = {"position_mm", "rotation_deg", "lengths_mm"}
_LEG_KEYS = {"base_mm", "platform_mm", "base_joint", "platform_joint", "base_rotation_deg",
             "platform_rotation_deg", "length_offset_mm", "rod"}


def _check_keys(table, allowed, where):
    if not isinstance(table, dict):
        raise DesignError(f"{where}: must be a table")
    for k in table:
        if k not in allowed:
            raise DesignError(f"{where}.{k}: unknown key; allowed keys are "
                              f"{', '.join(sorted(allowed))}" if where else
                              f"{k}: unknown key; allowed keys are {', '.join(sorted(allowed))}")


def _number(v, where) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DesignError(f"{where}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise DesignError(f"{where}: must be finite, got {v!r}")
    return x


def _vector(v, where, size=3) -> np.ndarray:
    if not isinstance(v, list) or len(v) != size:
        raise DesignError(f"{where}: expected a list of {size} numbers, got {v!r}")
    return np.array([_number(x, f"{where}[{i}]") for i, x in enumerate(v)])


def _get(table, key, kind, where, required, default=None):
    path = f"{where}.{key}" if where else key
    if key not in table:
        if required:
            raise DesignError(f"{path}: missing required key")
        return default
    v = table[key]
    if kind == "number":
        return _number(v, path)
    if kind == "vec3":
        return _vector(v, path)
    if kind == "string":
        if not isinstance(v, str):
            raise DesignError(f"{path}: expected a string, got {v!r}")
        return v
    raise AssertionError(kind)


def _rod_values(table, where, required) -> dict:
    _check_keys(table, set(_ROD_KEYS), where)
    out = {}
    for key, (kind, req, scale) in _ROD_KEYS.items():
        v = _get(table, key, kind, where, required and req)
        if v is not None:
            v = v * scale
            if not np.all(np.isfinite(v)):  # finite in the file, but overflows in SI
                raise DesignError(f"{where}.{key}: out of range, got {table[key]!r}")
            out[key] = v
    return out


def _make_rod(values: dict, where: str) -> Rod:
    checks = [
        ("diameter_mm", lambda x: x > 0, "must be > 0"),
        ("youngs_modulus_GPa", lambda x: x > 0, "must be > 0"),
        ("poisson_ratio", lambda x: -1 < x < 0.5, "must be in (-1, 0.5)"),
        ("density_kg_m3", lambda x: x >= 0, "must be >= 0"),
        ("viscosity_Pa_s", lambda x: x >= 0, "must be >= 0"),
        ("drag_coefficient", lambda x: x >= 0, "must be >= 0"),
        ("inner_diameter_mm", lambda x: x >= 0, "must be >= 0"),
        ("yield_strain", lambda x: 0 < x < 1, "must be in (0, 1)"),
    ]
    for key, ok, msg in checks:
        if key in values and not ok(values[key]):
            scale = _ROD_KEYS[key][2]
            raise DesignError(f"{where}.{key}: {msg}, got {values[key] / scale:g}")
    if values.get("inner_diameter_mm", 0.0) >= values["diameter_mm"]:
        raise DesignError(f"{where}.inner_diameter_mm: must be smaller than diameter_mm "
                          f"({values['diameter_mm'] * 1e3:g} mm), got "
                          f"{values['inner_diameter_mm'] * 1e3:g} mm")
    try:
        return Rod(**{_ROD_FIELDS[k]: v for k, v in values.items()})
    except ValueError as e:  # e.g. a section whose stiffness over- or underflows
        raise DesignError(f"{where}: {e}") from None


def pattern_points(legs: int, base_radius: float, platform_radius: float,
                   major_angle_deg: float | None = None,
                   platform_rotation_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The hole pattern of a ``[pattern]`` section: (base, platform) points, each (legs, 3)
    in the unit of the radii (z = 0).

    Even ``legs`` = 2m: legs 2k-1 and 2k (k = 1..m) are pair k, centred at
    phi_k = (k - 1) P with P = 360/m deg. Its base holes sit at phi_k -+ (P - a)/2 (the
    minor angle P - a apart), its platform points at phi_k -+ a/2 + platform_rotation (the
    major angle a apart); a = ``major_angle_deg`` in (0, P), default P/2 (evenly spaced).
    The prototype is legs = 6, a = 100 deg (Bryson and Rucker 2014; Till et al. 2019).
    Odd ``legs``: evenly spaced, leg k at (k - 1) 360/legs deg on the base and that plus
    ``platform_rotation_deg`` on the platform (``major_angle_deg`` must be None).
    """
    if legs % 2 == 0:
        P = 720.0 / legs
        a = P / 2 if major_angle_deg is None else float(major_angle_deg)
        centre = [(k // 2) * P for k in range(legs)]
        sign = [-1.0 if k % 2 == 0 else 1.0 for k in range(legs)]
        tb = [c + s * (P - a) / 2 for c, s in zip(centre, sign)]
        tp = [c + s * a / 2 + platform_rotation_deg for c, s in zip(centre, sign)]
    else:
        if major_angle_deg is not None:
            raise ValueError("major_angle_deg: only for an even number of legs")
        tb = [k * 360.0 / legs for k in range(legs)]
        tp = [t + platform_rotation_deg for t in tb]

    def ring(radius, angles):
        return np.array([[radius * math.cos(math.radians(t)),
                          radius * math.sin(math.radians(t)), 0.0] for t in angles])
    return ring(base_radius, tb), ring(platform_radius, tp)


def _joint(t, key, where, allowed):
    j = _get(t, key, "string", where, True)
    if j not in allowed:
        raise DesignError(f"{where}.{key}: unknown joint {j!r}; expected one of "
                          f"{', '.join(repr(x) for x in allowed)}")
    return j


def _pattern(data: dict, legs_t: list | None) -> tuple[list, dict]:
    """[pattern] and its [[leg]] overrides -> (one leg table per leg, the pattern as
    reported). Each override table names its leg (``leg = k``); its keys replace the
    generated ones."""
    t = data["pattern"]
    _check_keys(t, _PATTERN_KEYS, "pattern")
    n = t.get("legs")
    if n is None:
        raise DesignError("pattern.legs: missing required key")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DesignError(f"pattern.legs: must be an integer >= 1, got {n!r}")
    _check_leg_count(n, "pattern.legs")
    rb = _get(t, "base_radius_mm", "number", "pattern", True)
    rp = _get(t, "platform_radius_mm", "number", "pattern", False, rb)
    for key, r in (("base_radius_mm", rb), ("platform_radius_mm", rp)):
        if r <= 0:
            raise DesignError(f"pattern.{key}: must be > 0, got {r:g}")
    a = _get(t, "major_angle_deg", "number", "pattern", False)
    if a is not None:
        if n % 2:
            raise DesignError(f"pattern.major_angle_deg: only for an even number of legs "
                              f"(pairs); {n} legs are evenly spaced")
        if not 0.0 < a < 720.0 / n:
            raise DesignError(f"pattern.major_angle_deg: must be in (0, {720.0 / n:g}) for "
                              f"{n} legs (360 / {n // 2} pairs), got {a:g}")
    rot = _get(t, "platform_rotation_deg", "number", "pattern", False, 0.0)
    bj = _joint(t, "base_joint", "pattern", BASE_JOINTS)
    pj = _joint(t, "platform_joint", "pattern", PLATFORM_JOINTS)
    base, plat = pattern_points(n, rb, rp, a, rot)
    tables = [{"base_mm": list(base[k]), "platform_mm": list(plat[k]), "base_joint": bj,
               "platform_joint": pj} for k in range(n)]
    owner: dict[int, int] = {}
    for i, o in enumerate(legs_t or []):
        where = f"leg[{i + 1}]"
        _check_keys(o, _LEG_KEYS | {"leg"}, where)
        k = o.get("leg")
        if k is None:
            raise DesignError(f"{where}.leg: missing; with [pattern], a [[leg]] table "
                              f"overrides pattern leg k and says so with leg = k")
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= n:
            raise DesignError(f"{where}.leg: must be a leg of the pattern, 1 to {n}, "
                              f"got {k!r}")
        if k in owner:
            raise DesignError(f"{where}.leg: leg {k} is already overridden by "
                              f"leg[{owner[k]}]; give each leg's overrides in one table")
        owner[k] = i + 1
        tables[k - 1].update({key: v for key, v in o.items() if key != "leg"})
    info = {"legs": n, "base_radius_mm": rb, "platform_radius_mm": rp,
            "major_angle_deg": None if n % 2 else (360.0 / n if a is None else a),
            "platform_rotation_deg": rot, "base_joint": bj, "platform_joint": pj,
            "overridden_legs": sorted(owner)}
    return tables, info


def design_from_dict(data: dict, source: str | None = None) -> Design:
    """Build a :class:`Design` from the parsed contents of a design file.

    Raises :class:`DesignError` naming the offending key for unknown or missing keys,
    non-finite or non-physical values, no legs, or a degenerate pattern (spherical
    platform joints on a line, a single leg not clamped at both ends, an inconsistent
    platform guide).
    """
    _check_keys(data, _TOP_KEYS, "")
    name = _get(data, "name", "string", "", True)
    description = _get(data, "description", "string", "", False, "")
    if "rod" not in data:
        raise DesignError("rod: missing required table [rod] (defaults for every leg)")
    rod_defaults = _rod_values(data["rod"], "rod", True)
    platform = data.get("platform", {})
    _check_keys(platform, _PLATFORM_KEYS, "platform")
    mass = _get(platform, "mass_kg", "number", "platform", False, 0.0)
    if mass < 0:
        raise DesignError(f"platform.mass_kg: must be >= 0, got {mass:g}")
    com = _get(platform, "center_of_mass_mm", "vec3", "platform", False, np.zeros(3)) * 1e-3
    inertia = platform.get("inertia_kg_m2", [0.0, 0.0, 0.0])
    try:
        inertia = np.array(inertia, dtype=float)
        if inertia.shape not in ((3,), (3, 3)):
            raise ValueError
    except (TypeError, ValueError):
        raise DesignError("platform.inertia_kg_m2: expected 3 numbers (the diagonal) or a "
                          f"3 x 3 matrix, got {platform.get('inertia_kg_m2')!r}") from None
    held = platform.get("held", [])
    if not isinstance(held, list) or not all(isinstance(h, str) for h in held):
        raise DesignError(f"platform.held: expected a list of coordinate names, got {held!r}")
    gravity_t = data.get("gravity", {})
    _check_keys(gravity_t, _GRAVITY_KEYS, "gravity")
    gravity = _get(gravity_t, "vector_m_s2", "vec3", "gravity", False, np.zeros(3))
    nominal = data.get("nominal", {})
    _check_keys(nominal, _NOMINAL_KEYS, "nominal")
    nom_p = _get(nominal, "position_mm", "vec3", "nominal", False)
    nom_r = _get(nominal, "rotation_deg", "vec3", "nominal", False, np.zeros(3))
    nom_l = None
    if "lengths_mm" in nominal:
        v = nominal["lengths_mm"]
        if not isinstance(v, list):
            raise DesignError(f"nominal.lengths_mm: expected a list of numbers, got {v!r}")
        nom_l = np.array([_number(x, f"nominal.lengths_mm[{i}]") for i, x in enumerate(v)])
        if np.any(nom_l <= 0):
            raise DesignError("nominal.lengths_mm: lengths must be > 0")
        nom_l = nom_l * 1e-3
    legs_t = data.get("leg")
    if legs_t is None and "pattern" not in data:
        raise DesignError("leg: missing; give at least one [[leg]] table or a [pattern]")
    if legs_t is not None and (not isinstance(legs_t, list)
                               or not all(isinstance(t, dict) for t in legs_t)):
        raise DesignError("leg: must be an array of tables ([[leg]])")
    _check_leg_count(len(legs_t or ()), "leg")
    pattern = None
    if "pattern" in data:
        legs_t, pattern = _pattern(data, legs_t)
    assert legs_t is not None   # no [[leg]] array is refused above without a [pattern]

    legs = []
    for i, t in enumerate(legs_t):
        where = f"leg[{i + 1}]"
        if "leg" in t and pattern is None:
            raise DesignError(f"{where}.leg: only beside a [pattern] section (it names the "
                              f"pattern leg the table overrides)")
        _check_keys(t, _LEG_KEYS, where)
        base = _get(t, "base_mm", "vec3", where, True) * 1e-3
        plat = _get(t, "platform_mm", "vec3", where, True) * 1e-3
        bj = _get(t, "base_joint", "string", where, True)
        if bj not in BASE_JOINTS:
            raise DesignError(f"{where}.base_joint: unknown joint {bj!r}; expected one of "
                              f"{', '.join(repr(j) for j in BASE_JOINTS)}")
        pj = _get(t, "platform_joint", "string", where, True)
        if pj not in PLATFORM_JOINTS:
            raise DesignError(f"{where}.platform_joint: unknown joint {pj!r}; expected one of "
                              f"{', '.join(repr(j) for j in PLATFORM_JOINTS)}")
        brot = np.radians(_get(t, "base_rotation_deg", "vec3", where, False, np.zeros(3)))
        prot = np.radians(_get(t, "platform_rotation_deg", "vec3", where, False, np.zeros(3)))
        offset = _get(t, "length_offset_mm", "number", where, False, 0.0) * 1e-3
        values = dict(rod_defaults)
        if "rod" in t:
            values.update(_rod_values(t["rod"], f"{where}.rod", False))
        rod = _make_rod(values, f"{where}.rod" if "rod" in t else "rod")
        legs.append(Leg(base=base, platform=plat, rod=rod, base_joint=bj, platform_joint=pj,
                        base_rotation=brot, platform_rotation=prot, length_offset=offset))
    return Design(name=name, legs=tuple(legs), platform_mass=mass, platform_com=com,
                  platform_inertia=inertia, gravity=gravity,
                  nominal_position=None if nom_p is None else nom_p * 1e-3,
                  nominal_rotation=np.radians(nom_r), nominal_lengths=nom_l,
                  platform_held=tuple(held), description=description, source=source,
                  pattern=pattern)


def _read_limited(p: Path) -> str:
    """The text of the design file ``p``, refused above MAX_FILE_BYTES before it is read
    whole (a design file is a few kB)."""
    with open(p, "rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise DesignError(f"larger than {MAX_FILE_BYTES} bytes (1 MiB); a design file is a "
                          f"few kB, so this is not one")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise DesignError(f"line {line}: not a text (UTF-8) file") from None


_TOKEN = re.compile(r'"""|\'\'\'|["\'#\[\]{}]')
_CLOSE = {'"""': re.compile(r'\\[\s\S]|"""'), '"': re.compile(r'\\.|"|\n'),
          "'''": re.compile("'''"), "'": re.compile("'|\n"), "#": re.compile("\n")}


def check_toml_shape(text: str) -> None:
    """Refuse (DesignError naming the line) TOML text that the parser would take a long
    time or too deep a recursion over: a line longer than MAX_LINE_CHARS (a long dotted
    key is quadratic in tomllib: 100 kB took over a minute) or arrays and inline tables
    nested deeper than MAX_DEPTH (100,000 deep raised RecursionError). Strings and
    comments are skipped; table headers count as one or two levels."""
    for n, line in enumerate(text.split("\n"), 1):
        if len(line) > MAX_LINE_CHARS:
            raise DesignError(f"line {n}: longer than {MAX_LINE_CHARS} characters "
                              f"({len(line)}); a design file's lines are short")
    depth, pos = 0, 0
    while (m := _TOKEN.search(text, pos)) is not None:
        t, pos = m.group(), m.end()
        if t in _CLOSE:                  # a string or comment: go to its end
            while (c := _CLOSE[t].search(text, pos)) is not None:
                pos = c.end()
                if c.group() in (t, "\n"):
                    break
            else:
                return
        elif t in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise DesignError(f"line {text.count(chr(10), 0, m.start()) + 1}: arrays or "
                                  f"tables nested deeper than {MAX_DEPTH}")
        else:
            depth = max(depth - 1, 0)


def load_design(path: str | Path | None = None) -> Design:
    """Load a design file (TOML). Without a path: the paper's prototype, shipped with pcm.

    Refuses (DesignError, before parsing) a file above MAX_FILE_BYTES (1 MiB), a line
    above MAX_LINE_CHARS or nesting above MAX_DEPTH (:func:`check_toml_shape`), and a
    design of more than :data:`pcm.model.limits.MAX_LEGS` legs."""
    if path is None:
        text = resources.files("pcm.model.designs").joinpath("prototype.toml").read_text()
        source = "prototype (built in)"
    else:
        p = Path(path)
        try:
            text = _read_limited(p)
        except OSError as e:
            raise DesignError(f"{path}: cannot read design file ({e.strerror})") from None
        except DesignError as e:
            raise DesignError(f"{path}: {e}") from None
        source = str(p)
    try:
        check_toml_shape(text)
        data = tomllib.loads(text)
    except DesignError as e:
        raise DesignError(f"{source}: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise DesignError(f"{source}: not valid TOML: {e}") from None
    except RecursionError:
        raise DesignError(f"{source}: nested too deeply to parse") from None
    try:
        return design_from_dict(data, source=source)
    except DesignError as e:
        raise DesignError(f"{source}: {e}") from None


def _mm3(v) -> str:
    """A point (m) as [x, y, z] in mm, three decimals (for people)."""
    return "[" + ", ".join(f"{x * 1e3:.3f}" for x in v) + "]"


# ----------------------------------------------------------------------------- writing

def _toml_value(v) -> str:
    """A TOML value: strings quoted (JSON's escapes are TOML's), floats exact (repr)."""
    if isinstance(v, str):
        import json
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))


def _rod_lines(rod: Rod, base: Rod | None = None) -> list[str]:
    """The rod's keys in file units; with ``base``, only those that differ from it."""
    lines = []
    for key, fieldname in _ROD_FIELDS.items():
        v = getattr(rod, fieldname)
        if v is None or (base is not None and v == getattr(base, fieldname)):
            continue
        scale = _ROD_KEYS[key][2]
        v = [x / scale for x in v] if isinstance(v, tuple) else v / scale
        lines.append(f"{key} = {_toml_value(v)}")
    return lines


def design_to_toml(design: Design, header: str = "") -> str:
    """A complete design file (TOML, file units) that :func:`load_design` reads back as
    this design: every leg written out as a [[leg]] table (a ``[pattern]`` the design came
    from is not kept: its legs are the design), the first leg's rod as [rod] and each
    other leg's differences as its [leg.rod]. ``header``: comment lines put first."""
    out = [f"# {line}" if line else "#" for line in header.splitlines()]
    out += [f"name = {_toml_value(design.name)}"]
    if design.description:
        out.append(f"description = {_toml_value(design.description)}")
    rod0 = design.legs[0].rod
    out += ["", "[rod]", *_rod_lines(rod0), "", "[platform]",
            f"mass_kg = {_toml_value(design.platform_mass)}",
            f"center_of_mass_mm = {_toml_value(design.platform_com * 1e3)}",
            f"inertia_kg_m2 = {_toml_value([list(r) for r in design.platform_inertia])}"]
    if design.platform_held:
        out.append(f"held = {_toml_value(list(design.platform_held))}")
    out += ["", "[gravity]", f"vector_m_s2 = {_toml_value(design.gravity)}"]
    if design.nominal_position is not None or design.nominal_lengths is not None:
        out += ["", "[nominal]",
                f"rotation_deg = {_toml_value(np.degrees(design.nominal_rotation))}"]
        if design.nominal_position is not None:
            out.append(f"position_mm = {_toml_value(design.nominal_position * 1e3)}")
        if design.nominal_lengths is not None:
            out.append(f"lengths_mm = {_toml_value(design.nominal_lengths * 1e3)}")
    for i, leg in enumerate(design.legs):
        out += ["", f"[[leg]]                         # leg {i + 1}",
                f"base_mm = {_toml_value(leg.base * 1e3)}",
                f"platform_mm = {_toml_value(leg.platform * 1e3)}",
                f"base_joint = {_toml_value(leg.base_joint)}",
                f"platform_joint = {_toml_value(leg.platform_joint)}"]
        if np.any(leg.base_rotation):
            out.append(f"base_rotation_deg = {_toml_value(np.degrees(leg.base_rotation))}")
        if np.any(leg.platform_rotation):
            out.append(f"platform_rotation_deg = "
                       f"{_toml_value(np.degrees(leg.platform_rotation))}")
        if leg.length_offset:
            out.append(f"length_offset_mm = {_toml_value(leg.length_offset * 1e3)}")
        differs = _rod_lines(leg.rod, rod0)
        if differs:
            out += ["[leg.rod]", *differs]
    return "\n".join(out) + "\n"
