"""Calibration: fit a design's parameters to measured platform poses (and leg forces).

Each measurement (one row of a CSV file, :func:`read_measurements`) holds the commanded
leg lengths, the measured platform pose (position of the platform-frame origin and the
rotation vector of its orientation, base frame), optionally the measured leg forces and a
known applied platform load, and a weight. The model of a row is forward kinematics
(:func:`pcm.solver.statics.forward`) at the commanded lengths, with the design's
parameters (its legs' length offsets among them) and the row's load; a row's residual is its
position error (mm) / ``sigma_mm``, its orientation error log(R_meas^T R_model) (deg) /
``sigma_deg`` and, with forces, (T_model + force offset - T_meas) / ``sigma_N``, times
sqrt(weight). :func:`calibrate` minimises their sum of squares with
scipy.optimize.least_squares (``loss`` "linear", or a robust one: "soft_l1", "huber",
"cauchy"), its Jacobian from finite differences of the equilibria, each re-solved by
Newton from the current one (warm), and each row warm-started from its neighbour on the
first pass (rows chained by nearest commanded lengths).

Length offsets are the legs' ``length_offset`` (the design file's ``length_offset_mm`` per
``[[leg]]``): the rod of leg i is the commanded length plus offset i long. Every solve
honours them, so the calibrated design file reproduces the measured poses from the
commanded lengths as they are (``pcm fk --design CALIBRATED.toml --lengths ...``).

Units: the library's SI inside; parameters are reported in the design file's units (GPa,
mm, kg, N), residuals in mm and degrees. See docs/calibration.md.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import re
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np

from .. import io
from ..io import files
from ..model import so3
from ..model.design import Design, DesignError, design_to_toml
from ..model.limits import ParameterError
from ..model.rod import Rod
from ..solver import statics
from ..solver.results import Solution

__all__ = ["KEYS", "Measurements", "CalibrationResult", "calibrate", "read_measurements",
           "simulate_measurements", "apply_parameters", "check_output"]

#: The parameters a calibration can fit (``fit=``), with what each stands for.
KEYS = {
    "youngs_modulus": "Young's modulus E of every leg's rod (GPa; the shear modulus "
                      "follows through the Poisson ratio unless shear_modulus is fitted too)",
    "shear_modulus": "shear modulus G of every rod (GPa; fitted with E, it sets the "
                     "Poisson ratio E / 2G - 1)",
    "length_offsets": "one per leg (mm; the design file's length_offset_mm): the rod's "
                      "length = commanded length + offset",
    "base_points": "each base hole's x, y (mm, base frame)",
    "platform_points": "each platform attachment point's x, y (mm, platform frame)",
    "base_pattern": "the base holes as a pattern: its radius (mm, the holes' mean distance "
                    "from their centroid) and a rotation of all of them about z (deg)",
    "platform_pattern": "the platform points as a pattern: radius (mm) and rotation (deg)",
    "platform_mass": "the platform's mass (kg; seen only with gravity)",
    "rod_diameter": "every rod's outer diameter (mm)",
    "force_offsets": "each leg's load-cell zero (N; needs measured forces T1_N..)",
}
#: Column names of a measurement file (user units).
POSE_COLUMNS = io.POSE_COLUMNS
LOAD_COLUMNS = ["FX_N", "FY_N", "FZ_N", "MX_Nmm", "MY_Nmm", "MZ_Nmm"]
WEIGHT_COLUMN = "weight"
#: A singular value of the column-equilibrated Jacobian below this fraction of the
#: largest marks a direction the data do not determine.
RCOND = 1e-2
#: A parameter whose column (d residual / d ln p, or per mm or N) is below this fraction
#: of the largest does not act on the measurements at all.
ZERO_COLUMN = 1e-5
#: A row whose residual (in sigmas, RMS over its components) exceeds this is an outlier.
OUTLIER_SIGMAS = 3.0
#: Residual of a row whose equilibrium fails during the fit (in sigmas, each component).
_FAILED = 1e3
_SOLVE_TOL = 1e-12


# ------------------------------------------------------------------ measurements

@dataclass(frozen=True)
class Measurements:
    """Measurements, SI: lengths (N, n) commanded (m); poses (N, 6) [m, rad] (rotation
    vectors, base frame); tensions (N, n) N or None; loads (N, 6) [N, N m] at the platform
    origin, base frame, or None (unloaded); weights (N,); rows (N,) their numbers in the
    file (from 1, the header not counted)."""

    lengths: np.ndarray
    poses: np.ndarray
    tensions: np.ndarray | None = None
    loads: np.ndarray | None = None
    weights: np.ndarray | None = None
    rows: np.ndarray | None = None

    def __post_init__(self):
        N = len(self.lengths)
        if self.weights is None:
            object.__setattr__(self, "weights", np.ones(N))
        if self.rows is None:
            object.__setattr__(self, "rows", np.arange(1, N + 1))

    def __len__(self) -> int:
        return len(self.lengths)

    def to_csv(self, path) -> None:
        """Write as a measurement file (mm, deg, N, N mm), atomically."""
        n = self.lengths.shape[1]
        head = io.length_columns(n) + POSE_COLUMNS
        cols = [self.lengths * io.MM, self.poses[:, :3] * io.MM, self.poses[:, 3:] * io.DEG]
        if self.tensions is not None:
            head += io.tension_columns(n)
            cols.append(self.tensions)
        if self.loads is not None:
            head += LOAD_COLUMNS
            cols += [self.loads[:, :3], self.loads[:, 3:] * io.NMM]
        head.append(WEIGHT_COLUMN)
        assert self.weights is not None     # __post_init__ gives every row a weight
        cols.append(self.weights[:, None])
        table = np.hstack(cols)
        io.write_csv(path, head, [[float(v) for v in r] for r in table])   # whole or absent


def read_measurements(path, design: Design, param: str = "measurements") -> Measurements:
    """Read a measurement file: columns ``L1_mm..Ln_mm`` (n = the design's legs) and
    ``x_mm, y_mm, z_mm, rx_deg, ry_deg, rz_deg``; optional ``T1_N..Tn_N`` (measured leg
    forces, positive = tension), ``FX_N, FY_N, FZ_N, MX_Nmm, MY_Nmm, MZ_Nmm`` (a known
    applied load; all six or none) and ``weight`` (> 0). A ParameterError naming
    ``param`` for a wrong number of length columns, a missing column, a cell that is not
    a finite number (the line named), or a weight <= 0."""
    try:
        with open(path, newline="") as f:
            head = [c.strip() for c in next(csv.reader(f), [])]
    except OSError as e:
        raise ParameterError(param, f"cannot read {path} ({e.strerror or e})") from None
    n = design.n_legs
    nL = sorted(int(m.group(1)) for c in head if (m := re.fullmatch(r"L(\d+)_mm", c)))
    if nL != list(range(1, n + 1)):
        raise ParameterError(param, f"{path}: the design {design.name!r} has {n} legs: "
                             f"expected length columns L1_mm..L{n}_mm, got "
                             f"{len(nL)} ({', '.join(f'L{k}_mm' for k in nL) or 'none'})")
    nT = [c for c in head if re.fullmatch(r"T\d+_N", c)]
    if nT and sorted(nT) != sorted(io.tension_columns(n)):
        raise ParameterError(param, f"{path}: force columns must be T1_N..T{n}_N, got "
                             f"{', '.join(nT)}")
    loads = [c for c in LOAD_COLUMNS if c in head]
    if loads and len(loads) != 6:
        raise ParameterError(param, f"{path}: a load needs all of {', '.join(LOAD_COLUMNS)}, "
                             f"got {', '.join(loads)}")
    cols = io.length_columns(n) + POSE_COLUMNS + (
        io.tension_columns(n) if nT else []) + (LOAD_COLUMNS if loads else []) + (
        [WEIGHT_COLUMN] if WEIGHT_COLUMN in head else [])
    try:
        a = io.read_csv(path, cols)
    except (ValueError, OSError) as e:
        raise ParameterError(param, str(e)) from None
    k = n + 6
    T = a[:, k:k + n] if nT else None
    k += n if nT else 0
    F = np.concatenate([a[:, k:k + 3], a[:, k + 3:k + 6] / io.NMM], axis=1) if loads else None
    w = a[:, -1] if WEIGHT_COLUMN in head else None
    if w is not None and np.any(w <= 0):
        raise ParameterError(param, f"{path}: line {int(np.argmax(w <= 0)) + 2}: weight must "
                             f"be > 0")
    return Measurements(lengths=a[:, :n] / io.MM,
                        poses=np.concatenate([a[:, n:n + 3] / io.MM, a[:, n + 3:n + 6] / io.DEG],
                                             axis=1), tensions=T, loads=F, weights=w)


# ------------------------------------------------------------------ parameters

def _rod_of(design: Design) -> Rod:
    return design.legs[0].rod


def _nominal_values(design: Design, key: str) -> np.ndarray:
    """The parameter's values in the design file's units."""
    rod, n = _rod_of(design), design.n_legs
    return {
        "youngs_modulus": lambda: np.array([rod.youngs_modulus / 1e9]),
        "shear_modulus": lambda: np.array([rod.shear_modulus / 1e9]),
        "length_offsets": lambda: design.length_offsets * 1e3,
        "base_points": lambda: (design.base_points[:, :2] * 1e3).reshape(-1),
        "platform_points": lambda: (design.platform_points[:, :2] * 1e3).reshape(-1),
        "base_pattern": lambda: np.array([_radius(design.base_points) * 1e3, 0.0]),
        "platform_pattern": lambda: np.array([_radius(design.platform_points) * 1e3, 0.0]),
        "platform_mass": lambda: np.array([design.platform_mass]),
        "rod_diameter": lambda: np.array([rod.diameter * 1e3]),
        "force_offsets": lambda: np.zeros(n),
    }[key]()


def _names(design: Design, key: str) -> list[str]:
    n = design.n_legs
    if key in ("length_offsets", "force_offsets"):
        return [f"{key}[{i + 1}]" for i in range(n)]
    if key in ("base_points", "platform_points"):
        return [f"{key}[{i + 1}].{c}" for i in range(n) for c in "xy"]
    if key in ("base_pattern", "platform_pattern"):
        return [f"{key}.radius", f"{key}.rotation"]
    return [key]


def _radius(points) -> float:
    """Mean distance (m) of the points from their centroid, in the xy plane."""
    c = points[:, :2] - points[:, :2].mean(0)
    return float(np.mean(np.linalg.norm(c, axis=1)))


def _patterned(points, radius_mm, rotation_deg) -> np.ndarray:
    """The points' xy scaled about their centroid to the mean radius and turned about it
    by rotation (z kept)."""
    out = np.array(points, dtype=float)
    c = out[:, :2].mean(0)
    t = math.radians(rotation_deg)
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    out[:, :2] = c + (out[:, :2] - c) @ rot.T * (radius_mm * 1e-3 / _radius(out))
    return out


class _RodChange(TypedDict, total=False):
    """The rod fields a calibration changes (SI)."""

    youngs_modulus: float
    diameter: float
    poisson_ratio: float


def apply_parameters(design: Design, values: dict) -> tuple[Design, np.ndarray]:
    """The design with ``values`` ({KEY: values in file units, as :data:`KEYS`}) put in
    (length offsets as its legs' ``length_offset``); returns (design, force offsets (n,)
    N: the load cells' zeros, not a part of the design). ValueError (a DesignError) when
    the values make no valid design."""
    n = design.n_legs
    legs = list(design.legs)
    pattern = {}
    for which, pts in (("base", design.base_points), ("platform", design.platform_points)):
        if f"{which}_pattern" in values:
            r, t = np.asarray(values[f"{which}_pattern"], dtype=float)
            pattern[which] = _patterned(pts, r, t)
    rodkw: _RodChange = {}
    if "youngs_modulus" in values:
        rodkw["youngs_modulus"] = float(values["youngs_modulus"][0]) * 1e9
    if "rod_diameter" in values:
        rodkw["diameter"] = float(values["rod_diameter"][0]) * 1e-3
    for i, leg in enumerate(legs):
        kw = rodkw.copy()
        if "shear_modulus" in values:
            E = kw.get("youngs_modulus", leg.rod.youngs_modulus)
            kw["poisson_ratio"] = E / (2.0 * float(values["shear_modulus"][0]) * 1e9) - 1.0
        base = pattern["base"][i] if "base" in pattern else leg.base.copy()
        plat = pattern["platform"][i] if "platform" in pattern else leg.platform.copy()
        if "base_points" in values:
            base[:2] = np.asarray(values["base_points"]).reshape(n, 2)[i] * 1e-3
        if "platform_points" in values:
            plat[:2] = np.asarray(values["platform_points"]).reshape(n, 2)[i] * 1e-3
        rod = dataclasses.replace(leg.rod, **kw) if kw else leg.rod
        offset = float(values["length_offsets"][i]) * 1e-3 if "length_offsets" in values \
            else leg.length_offset
        legs[i] = dataclasses.replace(leg, base=base, platform=plat, rod=rod,
                                      length_offset=offset)
    mass = float(values["platform_mass"][0]) if "platform_mass" in values else \
        design.platform_mass
    out = dataclasses.replace(design, legs=tuple(legs), platform_mass=mass)
    return out, np.asarray(values.get("force_offsets", np.zeros(n)), float)


#: Parameters that are positive and enter multiplicatively: scaled in log terms.
_LOG_KEYS = ("youngs_modulus", "shear_modulus", "rod_diameter", "platform_mass")
_SYMBOL = {"youngs_modulus": "E", "shear_modulus": "G", "rod_diameter": "d",
           "platform_mass": "m"}


class _Space:
    """The fitted vector z: (p - p0) / s in each parameter's typical scale s."""

    def __init__(self, design: Design, keys: list[str]):
        self.design, self.keys = design, keys
        self.p0 = {k: _nominal_values(design, k) for k in keys}
        self.names = [nm for k in keys for nm in _names(design, k)]
        self.key_of = [k for k in keys for _ in _names(design, k)]
        scale = {"length_offsets": 0.1, "base_points": 0.1, "platform_points": 0.1,
                 "base_pattern": 0.1, "platform_pattern": 0.1,
                 "force_offsets": 0.01}
        self.s = np.concatenate([
            np.full(len(self.p0[k]), scale[k]) if k in scale else
            np.maximum(0.01 * np.abs(self.p0[k]), 1e-3) for k in keys])
        self.p0v = np.concatenate([self.p0[k] for k in keys])

    def values(self, z) -> dict:
        p = self.p0v + self.s * np.asarray(z)
        out, k0 = {}, 0
        for k in self.keys:
            m = len(self.p0[k])
            out[k] = p[k0:k0 + m]
            k0 += m
        return out

    def model(self, z):
        return apply_parameters(self.design, self.values(z))


# ------------------------------------------------------------------ the forward model

def _chain_order(lengths: np.ndarray) -> np.ndarray:
    """Rows in a nearest-neighbour chain of commanded lengths (from the row nearest the
    mean), so that each warm start is near."""
    N = len(lengths)
    left = list(range(N))
    cur = int(np.argmin(np.linalg.norm(lengths - lengths.mean(0), axis=1)))
    order = [cur]
    left.remove(cur)
    while left:
        d = np.linalg.norm(lengths[left] - lengths[cur], axis=1)
        cur = left.pop(int(np.argmin(d)))
        order.append(cur)
    return np.array(order)


class _Model:
    """Equilibria of the rows for the parameters z, kept for the next warm start."""

    def __init__(self, space: _Space, meas: Measurements, rows: np.ndarray, steps, sig):
        self.space, self.meas, self.rows, self.steps = space, meas, rows, steps
        self.sig = sig  # (mm, deg, N)
        self.order = rows[_chain_order(meas.lengths[rows])]
        self.sols: dict[int, Solution] = {}
        self.failed: dict[int, str] = {}
        self.evaluations = 0

    def solve(self, z, keep: bool = True, start: dict[int, Solution] | None = None,
              verdicts: bool = False) -> dict[int, Solution | None] | None:
        """{row: Solution or None} at z (warm from ``start``, default the kept ones);
        None when z makes no valid design.
        verdicts: judge each equilibrium, and fail the rows flagged (outside the
        workspace: rods through a plate, unstable, off the branch)."""
        try:
            design, _ = self.space.model(z)
        except (ValueError, DesignError):
            return None
        start = self.sols if start is None else start
        out: dict[int, Solution | None] = {}
        prev, meas = None, self.meas
        for i in self.order:
            L = meas.lengths[i]
            F, M = (meas.loads[i, :3], meas.loads[i, 3:]) if meas.loads is not None else (
                None, None)
            sol, why = None, None
            try:
                if start.get(i) is not None:
                    sol = statics.equilibrium(design, statics.rebased(start[i], design, L),
                                              tol=_SOLVE_TOL, verdicts=False)
                    sol = sol if sol.converged else None
                if sol is None:
                    sol = statics.forward(design, L, force=F, moment=M, steps=self.steps,
                                          guess=prev if prev is not None and
                                          prev.design is design else None,
                                          tol=_SOLVE_TOL, verdicts=verdicts)
                    if not sol.converged:
                        why, sol = sol.message, None
                    elif sol.flags:
                        why = ("outside the workspace: its equilibrium is flagged " +
                               ", ".join(f.value for f in sol.flags))
                        sol = None
            except ValueError as e:
                why = str(e)
            if sol is not None:
                prev = sol
            elif keep:
                self.failed.setdefault(int(i), why or "did not converge")
            out[int(i)] = sol
        self.evaluations += 1
        if keep:
            self.sols = {i: s for i, s in out.items() if s is not None} | {
                i: s for i, s in self.sols.items() if out.get(i) is None}
        return out

    def row_residual(self, i: int | np.integer, sol, z) -> np.ndarray:
        """The row's residual in sigmas (not weighted): position (3), orientation (3),
        forces (n, if measured)."""
        meas, (smm, sdeg, sN) = self.meas, self.sig
        tensions = meas.tensions
        nT = 0 if tensions is None else meas.lengths.shape[1]
        if sol is None:
            return np.full(6 + nT, _FAILED)
        dp = (sol.position - meas.poses[i, :3]) * io.MM / smm
        dr = so3.log(so3.exp(meas.poses[i, 3:]).T @ sol.R) * io.DEG / sdeg
        parts = [dp, dr]
        if tensions is not None:
            foff = self.space.values(z).get("force_offsets", np.zeros(nT))
            parts.append((sol.tensions + foff - tensions[i]) / sN)
        return np.concatenate(parts)

    def residuals(self, z, sols) -> np.ndarray:
        assert self.meas.weights is not None    # __post_init__ gives every row a weight
        w = np.sqrt(self.meas.weights)
        return np.concatenate([self.row_residual(i, sols.get(int(i)), z) * w[i]
                               for i in self.rows])


def _errors(meas: Measurements, sols: dict[int, Solution | None], rows) -> np.ndarray:
    """(len(rows), 2): each row's position error (mm) and orientation error (deg), NaN
    for a failed row."""
    out = np.full((len(rows), 2), np.nan)
    for k, i in enumerate(rows):
        s = sols.get(int(i))
        if s is not None:
            out[k, 0] = np.linalg.norm(s.position - meas.poses[i, :3]) * io.MM
            out[k, 1] = np.linalg.norm(so3.log(so3.exp(meas.poses[i, 3:]).T @ s.R)) * io.DEG
    return out


def _summary(err: np.ndarray) -> dict:
    e = err[np.all(np.isfinite(err), axis=1)]
    if len(e) == 0:
        return {"rms_mm": None, "max_mm": None, "rms_deg": None, "max_deg": None, "rows": 0}
    return {"rms_mm": float(np.sqrt(np.mean(e[:, 0] ** 2))), "max_mm": float(e[:, 0].max()),
            "rms_deg": float(np.sqrt(np.mean(e[:, 1] ** 2))), "max_deg": float(e[:, 1].max()),
            "rows": int(len(e))}


# ------------------------------------------------------------------ identifiability

def _combination(names, keys, w) -> str:
    """Plain words for the parameter combination that a null direction w leaves fixed."""
    syms = [_SYMBOL.get(k, nm) for nm, k in zip(names, keys)]
    if len(names) == 1:
        return f"{names[0]} is not determined by these measurements (they do not depend on it)"
    if len(names) == 2:
        # a*x0 + b*x1 stays fixed along w (x: ln p for moduli, diameter, mass)
        a, b = w[1], -w[0]
        if a == 0:
            a, b = b, a
        c = b / a
        logs = [k in _LOG_KEYS for k in keys]
        near = abs(abs(c) - round(abs(c))) < 0.05 and round(abs(c)) > 0
        c_txt = f"{round(abs(c))}" if near else f"{abs(c):.2f}".rstrip("0").rstrip(".")
        one = c_txt == "1"
        if all(logs):
            second = syms[1] if one else f"{syms[1]}^{c_txt}"
            combo = f"{syms[0]}*{second}" if c > 0 else f"{syms[0]}/{second}"
        else:
            lead = [("ln " if logs[j] else "") + syms[j] for j in (0, 1)]
            combo = f"{lead[0]} {'+' if c > 0 else '-'} {'' if one else c_txt + '*'}{lead[1]}"
        return f"{names[0]} and {names[1]}: only {combo} is determined by these poses"
    listed = ", ".join(f"{nm} ({x:+.2f})" for nm, x in zip(names, w))
    return (f"{', '.join(names)}: these move together without changing the fit (along "
            f"{listed}, log scale for moduli, diameter and mass, mm or N for the others)")


def _suggestion(keys: set, meas: Measurements, design: Design) -> str:
    if {"youngs_modulus", "rod_diameter"} <= keys or {"shear_modulus", "rod_diameter"} <= keys:
        return ("measure the rod diameter directly (a micrometer) and leave rod_diameter out "
                "of the fit: poses see the bending stiffness E*I, and only axial stretch "
                "(far heavier loads) separates E from d")
    if keys & {"youngs_modulus", "shear_modulus", "rod_diameter"} and meas.loads is None:
        return ("add poses under known applied loads (FX_N..MZ_Nmm columns): with no load "
                "and no gravity a pose does not depend on the stiffness at all")
    if "platform_mass" in keys and not np.any(design.gravity):
        return "the design has no gravity: the platform's mass has no effect on any pose"
    if "force_offsets" in keys:
        return "add poses with different leg forces (other loads) so each load-cell zero shows"
    return ("add poses spread over the workspace: tilts and off-centre positions, and "
            "different loads")


def _inverse_normal(J) -> np.ndarray:
    """(J^T J)^-1 through the SVD of the column-equilibrated J: a direction the data do
    not see gets a huge (not a zero) variance; an exactly singular one infinite."""
    D = np.linalg.norm(J, axis=0)
    D = np.where(D > 0, D, 1.0)
    _, S, Vt = np.linalg.svd(J / D, full_matrices=False)
    with np.errstate(divide="ignore"):
        inv = np.where(S > 1e-14 * max(S.max(initial=0.0), 1e-300), 1.0 / S**2, np.inf)
    W = Vt.T / D[:, None]
    fin = np.isfinite(inv)
    out = (W[:, fin] * inv[fin]) @ W[:, fin].T
    if not fin.all():  # an undetermined direction: infinite variance where it reaches
        reach = np.abs(W[:, ~fin]).max(axis=1) > 0
        out[reach, :] = out[:, reach] = np.inf
    return out


def _identifiability(J, space: _Space, meas: Measurements, values):
    """(singular values of the column-equilibrated Jacobian, largest first; findings)."""
    nat = np.array([p if k in _LOG_KEYS and p > 0 else 1.0
                    for p, k in zip(values, space.key_of)])
    Js = J * (nat / space.s)  # d r / d ln p, or d r / d (1 mm, 1 N)
    D = np.linalg.norm(Js, axis=0)
    Je = Js / np.where(D > 0, D, 1.0)
    sv = np.linalg.svd(Je, compute_uv=False)
    _, S, Vt = np.linalg.svd(Je, full_matrices=False)
    findings = []
    zero = D <= ZERO_COLUMN * max(D.max(), 1e-300)
    for j in np.flatnonzero(zero):
        findings.append(_combination([space.names[j]], [space.key_of[j]], [1.0]) + "; " +
                        _suggestion({space.key_of[j]}, meas, space.design))
    smax = S.max() if S.size else 0.0
    for k in range(len(S)):
        if S[k] >= RCOND * smax:
            continue
        v = Vt[k].copy()
        v[zero] = 0.0
        if not np.any(v):
            continue
        w = v / np.where(D > 0, D, 1.0)
        big = np.flatnonzero(np.abs(v) > 0.2 * np.abs(v).max())
        if len(big) == 1 and zero[big[0]]:
            continue
        text = _combination([space.names[j] for j in big], [space.key_of[j] for j in big],
                            w[big] / np.abs(w[big]).max())
        findings.append(f"{text} (singular value {S[k] / smax:.1e} of the largest); " +
                        _suggestion({space.key_of[j] for j in big}, meas, space.design))
    return (sv / smax if smax > 0 else sv), findings


# ------------------------------------------------------------------ the result

@dataclass(frozen=True)
class CalibrationResult:
    """What a calibration says (design-file units: GPa, mm, kg, N; residuals mm, deg).

    names : each fitted scalar (``base_points[3].x``); keys : the fitted KEYS;
    values, std_errors, ci95 (pairs) : per name; correlation : (p, p);
    singular_values : of the column-equilibrated Jacobian, over the largest;
    unidentifiable : findings in plain words; residuals : "before", "after", "holdout"
    summaries (RMS and max, mm and deg); rows : per-measurement table (see to_csv);
    rows_failed : [{"row", "reason"}] not used; outliers : [{"row", ...}] used, but
    beyond OUTLIER_SIGMAS; design : the calibrated Design (its legs' fitted length offsets
    in it: it takes the commanded lengths); force_offsets : (n,) N, the load cells'
    fitted zeros (measured = model + offset; zero unless fitted); success, message,
    evaluations : of the least-squares solver.
    """

    names: list
    keys: list
    values: np.ndarray
    std_errors: np.ndarray
    ci95: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    unidentifiable: list
    residuals: dict
    rows: list
    rows_failed: list
    outliers: list
    design: Design
    force_offsets: np.ndarray
    success: bool
    message: str
    evaluations: int
    extra: dict = field(default_factory=dict)

    @property
    def length_offsets(self) -> np.ndarray:
        """(n,) m: the calibrated design's length offsets (its legs' ``length_offset``)."""
        return self.design.length_offsets

    @staticmethod
    def _plain(a):
        """A list (or number) of floats, None where not finite (JSON has no inf)."""
        a = np.asarray(a, dtype=float)
        if a.ndim == 0:
            return float(a) if np.isfinite(a) else None
        return [CalibrationResult._plain(x) for x in a]

    def parameters(self) -> dict:
        """{KEY: {"value", "std_error", "ci95"}}: a number for a scalar key, a list (per
        leg; x, y pairs for points) for the others."""
        out = {}
        for key in self.keys:
            idx = [j for j, nm in enumerate(self.names)
                   if nm == key or nm.startswith((key + "[", key + "."))]
            v, e, c = self.values[idx], self.std_errors[idx], self.ci95[idx]
            if key in ("base_points", "platform_points"):
                v, e, c = v.reshape(-1, 2), e.reshape(-1, 2), c.reshape(-1, 2, 2)
            elif len(idx) == 1:
                v, e, c = v[0], e[0], c[0]
            p = self._plain
            out[key] = {"value": p(v), "std_error": p(e), "ci95": p(c)}
        return out

    def to_dict(self) -> dict:
        return {"parameters": self.parameters(),
                "correlation": {"names": list(self.names),
                                "matrix": self._plain(self.correlation)},
                "singular_values": io.to_list(self.singular_values),
                "unidentifiable": list(self.unidentifiable),
                "residuals": self.residuals, "rows_failed": list(self.rows_failed),
                "outliers": list(self.outliers), "converged": bool(self.success),
                "message": self.message, "evaluations": int(self.evaluations)}

    def text(self) -> str:
        unit = {"youngs_modulus": "GPa", "shear_modulus": "GPa", "platform_mass": "kg",
                "force_offsets": "N", "base_pattern.rotation": "deg",
                "platform_pattern.rotation": "deg"}
        lines = [f"calibration of {self.design.name}: {self.message} "
                 f"({self.evaluations} evaluations)", "parameter  value  std error  95% interval"]
        for nm, v, e, c in zip(self.names, self.values, self.std_errors, self.ci95):
            u = unit.get(nm.split("[")[0], "mm")
            lines.append(f"  {nm} = {v:.6g} {u}  +- {e:.2g}  [{c[0]:.6g}, {c[1]:.6g}]")
        big = [(self.names[i], self.names[j], self.correlation[i, j])
               for i in range(len(self.names)) for j in range(i)
               if abs(self.correlation[i, j]) > 0.9]
        for a, b, r in big:
            lines.append(f"  correlated: {a} and {b} ({r:+.3f})")
        lines.append("singular values (scaled Jacobian): " + " ".join(
            f"{s:.2g}" for s in self.singular_values))
        lines += [f"not identifiable: {t}" for t in self.unidentifiable] or [
            "every parameter is determined by these measurements"]
        for what, s in self.residuals.items():
            if s and s.get("rows"):
                lines.append(f"residuals {what} ({s['rows']} rows): position RMS "
                             f"{s['rms_mm']:.4g} mm, max {s['max_mm']:.4g} mm; orientation "
                             f"RMS {s['rms_deg']:.4g} deg, max {s['max_deg']:.4g} deg")
        for r in self.rows_failed:
            lines.append(f"row {r['row']} not used: {r['reason']}")
        for r in self.outliers:
            lines.append(f"row {r['row']} is an outlier: {r['position_mm']:.4g} mm, "
                         f"{r['orientation_deg']:.4g} deg after the fit")
        if np.any(self.length_offsets):
            lines.append("length offsets (mm; rod length = commanded + offset; in the "
                         "calibrated design file as length_offset_mm): " + " ".join(
                             f"{v:.4f}" for v in self.length_offsets * io.MM))
        return "\n".join(lines)

    def to_csv(self, path) -> None:
        """One row a measurement: row, use (fit, holdout, failed), position and
        orientation error before and after (mm, deg), outlier."""
        head = ["row", "use", "position_before_mm", "orientation_before_deg",
                "position_after_mm", "orientation_after_deg", "outlier"]
        io.write_csv(path, head, [[r[h] for h in head] for r in self.rows])

    def toml(self) -> str:
        """The calibrated design as a complete design file."""
        head = [f"{self.design.name}: calibrated by pcm calibrate ({', '.join(self.keys)})"]
        if np.any(self.force_offsets):
            head += ["load-cell zeros (N, legs 1..n; measured = model + offset):",
                     "  " + " ".join(f"{v:.6f}" for v in self.force_offsets)]
        return design_to_toml(self.design, "\n".join(head))

    def write_design(self, path, nominal=None, force: bool = False) -> None:
        """Write :meth:`toml` to path whole or not at all (:func:`pcm.io.files.write_text`);
        never over ``nominal`` (the design file calibrated) or another existing file unless
        ``force`` (:func:`check_output`)."""
        check_output(path, nominal, force)
        files.write_text(path, self.toml())


def check_output(path, nominal=None, force: bool = False) -> None:
    """ParameterError("out") when ``path`` exists (and, saying so, is the ``nominal``
    design file) and ``force`` is not given."""
    if path is None or force or not os.path.exists(path):
        return
    same = nominal is not None and os.path.exists(nominal) and os.path.samefile(path, nominal)
    raise ParameterError("out", f"{path} exists{' and is the nominal design' if same else ''}; "
                         f"it is replaced only when forced (--force)")


# ------------------------------------------------------------------ calibrate

def calibrate(design: Design, measurements: Measurements, fit, *, sigma_mm: float = 0.1,
              sigma_deg: float = 0.1, sigma_N: float = 0.05, loss: str = "linear",
              holdout: float = 0.0, seed: int = 0, steps: int | None = None,
              max_evaluations: int = 40) -> CalibrationResult:
    """Fit the parameters ``fit`` (names of :data:`KEYS`) of ``design`` to the
    measurements by weighted non-linear least squares (see the module's docstring).

    sigma_mm, sigma_deg, sigma_N : the measurement noise (one standard deviation) of a
        position coordinate, an orientation component and a leg force; they scale the
        residuals, and the standard errors are further scaled by the residual variance.
    loss : scipy's least-squares loss: "linear" or a robust "soft_l1", "huber", "cauchy"
        (their scale, f_scale, is OUTLIER_SIGMAS sigmas).
    holdout : fraction of the rows (chosen with ``seed``) kept out of the fit; their
        errors are reported as the hold-out check.
    steps : integration steps per leg (default: the solver's).

    ParameterError for an unknown key (the message lists the valid ones), force_offsets
    without forces, fewer measurements than parameters, a holdout outside [0, 0.9].
    Rows whose equilibrium fails for the nominal design are listed in ``rows_failed`` and
    left out; the others go on.
    """
    from scipy import optimize, stats

    keys = [fit] if isinstance(fit, str) else list(fit)
    bad = [k for k in keys if k not in KEYS]
    if bad or not keys:
        raise ParameterError("fit", f"unknown key(s) {', '.join(bad) or '(none given)'}; the "
                             f"valid ones are {', '.join(KEYS)}")
    keys = [k for k in KEYS if k in keys]
    for which in ("base", "platform"):
        if {f"{which}_points", f"{which}_pattern"} <= set(keys):
            raise ParameterError("fit", f"{which}_points and {which}_pattern move the same "
                                 f"holes: fit one of them")
    if "force_offsets" in keys and measurements.tensions is None:
        raise ParameterError("fit", "force_offsets needs measured leg forces (columns "
                             "T1_N..Tn_N)")
    if not 0.0 <= holdout <= 0.9:
        raise ParameterError("holdout", f"must be in [0, 0.9], got {holdout!r}")
    for name, v in (("sigma_mm", sigma_mm), ("sigma_deg", sigma_deg), ("sigma_N", sigma_N)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(name, f"must be > 0, got {v!r}")
    if measurements.lengths.shape[1] != design.n_legs:
        raise ParameterError("measurements", f"{measurements.lengths.shape[1]} lengths a row; "
                             f"the design has {design.n_legs} legs")
    space = _Space(design, keys)
    p = len(space.names)
    N = len(measurements)
    rng = np.random.default_rng(seed)
    held = np.zeros(N, dtype=bool)
    held[rng.permutation(N)[:int(round(holdout * N))]] = True
    fitrows = np.flatnonzero(~held)
    if len(fitrows) < p:
        raise ParameterError("measurements", f"{len(fitrows)} measurements for {p} parameters "
                             f"({', '.join(keys)}): give at least as many measurements "
                             f"(rows, not held out) as parameters")
    sig = (sigma_mm, sigma_deg, sigma_N)
    allrows = np.arange(N)
    model = _Model(space, measurements, allrows, steps, sig)
    z0 = np.zeros(p)
    before = model.solve(z0, verdicts=True)
    assert before is not None       # z0 holds the design's own parameters: a valid design
    failed = dict(model.failed)
    good = np.array([i for i in fitrows if i not in failed], dtype=int)
    if len(good) < p:
        raise ParameterError("measurements", f"only {len(good)} of {len(fitrows)} measurements "
                             f"have an equilibrium for the nominal design; {p} parameters "
                             f"need as many")
    fm = _Model(space, measurements, good, steps, sig)
    fm.sols = {i: s for i in good if (s := before[i]) is not None}  # all: none failed
    cache = {}

    def fun(z):
        sols = fm.solve(z)
        cache[z.tobytes()] = sols
        return fm.residuals(z, sols if sols is not None else {})

    H = 1e-3

    def jac(z):
        base = cache.get(z.tobytes()) or fm.solve(z)
        r0 = fm.residuals(z, base)
        J = np.zeros((len(r0), p))
        for j in range(p):
            zj = z.copy()
            zj[j] += H
            sols = fm.solve(zj, keep=False, start=base) or {}
            rj = fm.residuals(zj, sols)
            J[:, j] = np.where((np.abs(rj) >= _FAILED) | (np.abs(r0) >= _FAILED), 0.0,
                               (rj - r0) / H)
        return J

    res = optimize.least_squares(fun, z0, jac=jac, method="trf", loss=loss,
                                 f_scale=OUTLIER_SIGMAS, xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                 max_nfev=max_evaluations)
    z = res.x
    after_fit = fm.solve(z) or {}
    r = fm.residuals(z, after_fit)
    J = jac(z)
    dof = max(len(r) - p, 1)
    s2 = float(r @ r) / dof
    cov = s2 * _inverse_normal(J)
    se_z = np.sqrt(np.maximum(np.diag(cov), 0.0))
    values = space.p0v + space.s * z
    se = se_z * space.s
    tq = float(stats.t.ppf(0.975, dof))
    ci = np.stack([values - tq * se, values + tq * se], axis=1)
    d = np.where((se_z > 0) & np.isfinite(se_z), se_z, np.nan)
    with np.errstate(invalid="ignore"):
        corr = cov / np.outer(d, d)
    np.fill_diagonal(corr, 1.0)
    sv, findings = _identifiability(J, space, measurements, values)
    cal, foff = space.model(z)
    # every row (held out too) with the calibrated design
    model_after = _Model(space, measurements, allrows, steps, sig)
    model_after.sols = {i: s for i, s in after_fit.items() if s is not None}
    after = model_after.solve(z)
    assert after is not None        # space.model(z) gave the calibrated design just above
    eb, ea = _errors(measurements, before, allrows), _errors(measurements, after, allrows)
    use = np.where(held, "holdout", "fit").astype(object)
    for i in good:
        if after_fit.get(int(i)) is None:
            failed[int(i)] = "no equilibrium for the calibrated design"
    for i in failed:
        use[i] = "failed"
    numbers = measurements.rows
    assert numbers is not None      # __post_init__ numbers the rows
    outliers, rows = [], []
    for i in allrows:
        chi = float(np.sqrt(np.mean(fm.row_residual(i, after.get(int(i)), z) ** 2))) \
            if after.get(int(i)) is not None else np.nan
        out = bool(use[i] == "fit" and chi > OUTLIER_SIGMAS)
        row = int(numbers[i])
        if out:
            outliers.append({"row": row, "position_mm": float(ea[i, 0]),
                             "orientation_deg": float(ea[i, 1]), "sigmas": chi})
        rows.append({"row": row, "use": use[i], "position_before_mm": eb[i, 0],
                     "orientation_before_deg": eb[i, 1], "position_after_mm": ea[i, 0],
                     "orientation_after_deg": ea[i, 1], "outlier": out})
    fitmask = use == "fit"
    residuals = {"before": _summary(eb[fitmask]), "after": _summary(ea[fitmask]),
                 "holdout": _summary(ea[held & (use != "failed")]) if held.any() else None,
                 "holdout_before": _summary(eb[held & (use != "failed")]) if held.any()
                 else None}
    rows_failed = [{"row": int(numbers[i]), "reason": why}
                   for i, why in sorted(failed.items())]
    return CalibrationResult(
        names=space.names, keys=keys, values=values, std_errors=se, ci95=ci,
        correlation=corr, singular_values=sv, unidentifiable=findings, residuals=residuals,
        rows=rows, rows_failed=rows_failed, outliers=outliers, design=cal,
        force_offsets=foff, success=bool(res.success),
        message=str(res.message), evaluations=int(res.nfev),
        extra={"sigma2": s2, "dof": dof})


# ------------------------------------------------------------------ synthetic data

def simulate_measurements(design: Design, poses: int = 60, *, length_offsets=None,
                          noise_mm: float = 0.1, noise_deg: float = 0.1,
                          noise_N: float | None = None, load: float = 1.0,
                          spread: float = 0.02, seed: int = 0,
                          steps: int | None = None) -> Measurements:
    """Measurements a bench would give of ``design`` (the *true* robot: put the errors
    to plan for in it), its legs' length offsets replaced by ``length_offsets`` (m; rod
    length = commanded + offset) where given: ``poses`` rows of commanded lengths, the design's [nominal] lengths plus a
    random walk of up to ``spread`` (m) per leg; two rows in three under a known force of
    up to ``load`` (N) in a random direction (the loads are written, as a bench's
    known weights would be); poses from forward kinematics with Gaussian noise
    ``noise_mm`` per coordinate and ``noise_deg`` per rotation component; with
    ``noise_N``, the leg forces too. Rows whose equilibrium fails or is flagged (rods in
    contact or through a plate, unstable, off the branch) are drawn again."""
    n = design.n_legs
    if design.nominal_lengths is None:
        raise ParameterError("design", "simulating measurements needs the design's "
                             "[nominal] lengths_mm (the centre of the commanded lengths)")
    if poses < 1:
        raise ParameterError("poses", f"must be >= 1, got {poses!r}")
    for name, v in (("noise_mm", noise_mm), ("noise_deg", noise_deg), ("noise_N", noise_N),
                    ("load", load), ("spread", spread)):
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise ParameterError(name, f"must be finite and >= 0, got {v!r}")
    rng = np.random.default_rng(seed)
    L0 = design.nominal_lengths     # the offsets below leave it as it is
    if length_offsets is not None:
        off = np.asarray(length_offsets, float)
        if off.shape != (n,) or not np.all(np.isfinite(off)):
            raise ParameterError("length_offsets", f"expected {n} finite numbers (m), got "
                                 f"{np.asarray(length_offsets).tolist()!r}")
        design, _ = apply_parameters(design, {"length_offsets": off * 1e3})
    rows_L: list[np.ndarray] = []
    rows_P: list[np.ndarray] = []
    rows_T: list[np.ndarray] = []
    rows_F: list[np.ndarray] = []
    cur, prev, tries = L0.copy(), None, 0
    while len(rows_L) < poses and tries < 20 * poses:
        tries += 1
        step = cur + rng.normal(0.0, spread / 3, n)
        step = L0 + np.clip(step - L0, -spread, spread)
        F = np.zeros(6)
        if len(rows_L) % 3:
            u = rng.normal(size=3)
            F[:3] = u / np.linalg.norm(u) * load * rng.uniform(0.3, 1.0)
        try:
            sol = statics.forward(design, step, force=F[:3], guess=prev, steps=steps,
                                  tol=_SOLVE_TOL)
        except ValueError:
            continue
        if not sol.converged or sol.flags:  # a bench would not go there
            continue
        prev, cur = sol, step
        rows_L.append(step)
        Rn = sol.R @ so3.exp(np.radians(rng.normal(0.0, noise_deg, 3)))
        rows_P.append(np.concatenate([sol.position + rng.normal(0.0, noise_mm, 3) / io.MM,
                                      so3.log(Rn)]))
        rows_T.append(sol.tensions + (rng.normal(0.0, noise_N, n) if noise_N else 0.0))
        rows_F.append(F)
    return Measurements(lengths=np.array(rows_L), poses=np.array(rows_P),
                        tensions=np.array(rows_T) if noise_N is not None else None,
                        loads=np.array(rows_F))
