"""The metrics of a design study: one definition each, computed for one design by the
library functions the design report uses, at the study's reference state.

Reference state: the design's ``[nominal]`` pose (position and rotation; without one, the
pose forward kinematics reaches at its ``[nominal]`` lengths), held by inverse kinematics
(the coordinates a design of fewer than six legs leaves free:
:func:`pcm.analysis.freesets.ik_free`; legs 7..n of a larger one at their nominal lengths),
then forward kinematics at those lengths, unloaded but for gravity. A design whose
reference does not converge, is not stable or not admissible (rods through a plate or
each other) is *failed*, with its reason; a metric the design does not allow (no density:
no frequencies) is *not computed*, with its reason. Units are in the names (user units:
mm, N, N mm, rad, Hz, kg); every definition is in :data:`METRICS` and docs/studies.md.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ... import __version__
from ...model.design import Design, DesignError, design_from_dict
from ...solver.results import ConvergenceError, Solution
from ...solver.statics import forward, inverse
from ...solver.verdicts import Flag
from ..freesets import ik_free
from ..loading import LOAD_DIRECTIONS, LOAD_SPAN, critical_load, euler_load
from ..sensitivity import compliance, manipulator_jacobian, stiffness
from ..workspace import usable, workspace_slice
from . import keys

__all__ = ["METRICS", "DEFAULT_METRICS", "SETTINGS", "REFERENCE", "evaluate", "check_metric",
           "merged_settings"]

#: name: (unit, definition). The first ten are the study's defaults.
METRICS = {
    "stiffness_min_translational_N_per_mm": (
        "N/mm", "smallest eigenvalue of the symmetric part of K3, the platform's "
        "translational stiffness with its rotation free (dF = K3 dp; the paper's K)"),
    "stiffness_min_rotational_Nmm_per_rad": (
        "N mm/rad", "smallest eigenvalue of the symmetric part of the rotational "
        "stiffness with the platform free to translate (dM = Kr dphi, Kr the inverse of "
        "the compliance's rotation block)"),
    "condition_number": (
        "1", "condition number of J^b with its rotation rows times the mean reference "
        "leg length (all rows dimensionless), as the design report's"),
    "critical_load_z_N": (
        "N", "critical load along -z (the smallest load at which the reference "
        "equilibrium, followed from zero load, stops being stable), on top of gravity"),
    "critical_load_min_N": (
        "N", "the smallest critical load over the design report's load directions (-z, "
        "+-x, +-y and a torsion about +z of r N m per N, r the platform radius); its "
        "direction and kind are verdicts"),
    "first_frequency_hz": ("Hz", "lowest natural frequency about the reference state"),
    "max_tension_N": (
        "N", "largest leg axial force magnitude (tension or compression) over the pose "
        "set"),
    "max_bending_strain": (
        "1", "largest bending strain at a rod's outer surface over the pose set (a "
        "fraction; the verdict bending_strain_of_yield divides it by the design's "
        "yield_strain when it gives one)"),
    "workspace_volume_mm3": (
        "mm^3", "volume of the reachable workspace at the reference rotation: the grid "
        "points that are converged, stable, admissible, on the branch, not overstrained "
        "and within the tension limit, each standing for one grid cell"),
    "mass_kg": ("kg", "mass of the rods at the reference lengths and of the platform"),
    "stiffness_max_translational_N_per_mm": ("N/mm", "largest eigenvalue of K3's "
                                             "symmetric part"),
    "second_frequency_hz": ("Hz", "second natural frequency (repeated ones counted)"),
    "bending_strain_yield_ratio": (
        "1", "max_bending_strain divided by the smallest yield_strain of the rods (not "
        "computed when the design gives none)"),
}
DEFAULT_METRICS = tuple(METRICS)[:10]

#: The study's reference state, as study.json states it.
REFERENCE = ("the design's [nominal] pose (else the forward kinematics pose of its [nominal] "
             "lengths), held by inverse kinematics (the coordinates a design of fewer than "
             "six legs leaves free: pcm.analysis.freesets.ik_free; legs 7..n at their nominal "
             "lengths), then forward kinematics at those lengths, unloaded but for gravity")

#: What the study computes its metrics on (stated in study.json and study.md): pose
#: set half-ranges (fractions of the platform radius and of the reference height, deg),
#: workspace grid and half-ranges, load sweep steps, the tension limit (N or None).
SETTINGS = {
    "pose_set": {"shift_of_platform_radius": 0.25, "height_fraction": 0.1,
                 "tilt_deg": 10.0,
                 "poses": "the reference pose and one step either way along each "
                          "prescribed coordinate (13 poses for six legs)"},
    "workspace": {"grid": [7, 7, 5], "shift_of_platform_radius": 1.25,
                  "height_fraction": 0.25,
                  "cells": "x, y over +-shift platform radii, z over +-height_fraction of "
                           "the reference height, at the reference rotation"},
    "critical_loads": {"steps": 24, "max_load": f"{LOAD_SPAN:g} x n x 4 pi^2 EI / L^2",
                       "tol": 1e-4,
                       "directions": [label for label, _, _ in LOAD_DIRECTIONS]},
    "modes": {"count": 3},
    "tension_limit_N": None,
}


def check_metric(name: str) -> None:
    """ValueError naming the valid metrics unless ``name`` is one."""
    if name not in METRICS:
        raise ValueError(f"unknown metric {name!r}; valid metrics: {', '.join(METRICS)}")


class Failed(Exception):
    """The design has no usable reference state (the message says why)."""


class _Ref:
    """The reference state of one design, and what its metrics share (``metrics``: the
    names asked for)."""

    def __init__(self, d: Design, settings: dict, metrics: Iterable[str]):
        self.design, self.settings = d, settings
        self.metrics = set(metrics)
        self.free: tuple[str, ...] = ()
        self.fixed: dict[int, float] | None = None
        self.ik: Solution | None = None
        self.pose: NDArray[np.float64]
        if d.platform_held or d.nominal_position is None:
            if d.nominal_lengths is None:
                raise Failed("no reference: the design has no [nominal] section")
            s = forward(d, d.nominal_lengths)
            if not s.converged:
                raise Failed(f"forward kinematics at the nominal lengths did not converge "
                             f"(residual {s.residual:.2e})")
            self.pose = np.r_[s.position, s.rotvec]
            self.ik = None if d.platform_held else s
        else:
            self.pose = np.r_[d.nominal_position, d.nominal_rotation]
        if not d.platform_held:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.free = ik_free(d)
            if d.n_legs > 6:
                if d.nominal_lengths is None:
                    raise Failed("legs 7 and beyond need [nominal] lengths_mm")
                self.fixed = {k: float(d.nominal_lengths[k - 1]) for k in range(7, d.n_legs + 1)}
            self.ik = inverse(d, self.pose[:3], self.pose[3:], free=self.free,
                              lengths=self.fixed)
            if not self.ik.converged:
                raise Failed(f"inverse kinematics at the reference pose did not converge "
                             f"(residual {self.ik.residual:.2e})")
            lengths = self.ik.lengths
        else:
            # a held platform took the first branch, which requires nominal lengths
            assert d.nominal_lengths is not None
            lengths = d.nominal_lengths
        self.sol = forward(d, lengths, guess=self.ik) if self.ik is not None else \
            forward(d, lengths)
        if not self.sol.converged:
            raise Failed(f"forward kinematics at the reference lengths did not converge "
                         f"(residual {self.sol.residual:.2e})")
        _overlap(d)
        bad = [str(f) for f in self.sol.flags if f is not Flag.OVERSTRAINED]
        if bad:
            raise Failed(f"the reference equilibrium is {', '.join(bad)}: {self.sol.verdict}")
        self.lengths = np.asarray(self.sol.lengths, float)
        self.radius = d.platform_radius or 0.01   # m; 1 cm where every point coincides
        self.height = abs(float(self.pose[2])) or self.radius


def _overlap(d: Design) -> None:
    """Failed when two rods overlap where they leave the base or meet the platform (their
    points closer than the mean of their diameters)."""
    for what, pts in (("base", d.base_points), ("platform", d.platform_points)):
        for i in range(d.n_legs):
            for j in range(i):
                gap = float(np.linalg.norm(pts[i] - pts[j]))
                dia = 0.5 * (d.legs[i].rod.diameter + d.legs[j].rod.diameter)
                if gap < dia:
                    raise Failed(f"the rods overlap: legs {j + 1} and {i + 1}'s {what} points "
                                 f"are {gap * 1e3:.4g} mm apart, less than their diameter "
                                 f"({dia * 1e3:.4g} mm)")


class _none(str):
    """A metric not computed: its reason."""


@dataclass
class _Got:
    """What one group of metrics gives: each metric's value (a :class:`_none`: not
    computed, with its reason), and the verdicts and details it adds to the row."""

    values: dict[str, float | _none]
    verdicts: dict[str, object] = field(default_factory=dict)
    details: dict[str, object] = field(default_factory=dict)


def _stiffness(ref: _Ref) -> _Got:
    K = stiffness(ref.sol)
    C = compliance(ref.sol)
    kt = np.linalg.eigvalsh(0.5 * (K.K3 + K.K3.T)) * 1e-3            # N/mm
    Kr = np.linalg.inv(C[3:, 3:])
    kr = np.linalg.eigvalsh(0.5 * (Kr + Kr.T)) * 1e3                  # N mm/rad
    return _Got({"stiffness_min_translational_N_per_mm": float(kt[0]),
                 "stiffness_max_translational_N_per_mm": float(kt[-1]),
                 "stiffness_min_rotational_Nmm_per_rad": float(kr[0])},
                details={"stiffness_translational_eigenvalues_N_per_mm": kt.tolist(),
                         "stiffness_rotational_eigenvalues_Nmm_per_rad": kr.tolist()})


def _condition(ref: _Ref) -> _Got:
    J = manipulator_jacobian(ref.sol)
    return _Got({"condition_number": J.condition_number(float(np.mean(ref.lengths)))})


def _critical(ref: _Ref) -> _Got:
    d = ref.design
    fmax = LOAD_SPAN * euler_load(d, ref.lengths)
    steps = ref.settings["critical_loads"]["steps"]
    found: list[tuple[float, str, str]] = []
    loads: dict[str, tuple[float | None, str]] = {}     # label: (critical load, kind)
    wanted = ref.settings["critical_loads"]["directions"]
    if "critical_load_min_N" not in ref.metrics:
        wanted = ["-z"]                  # the one direction asked for
    unknown = set(wanted) - {label for label, _, _ in LOAD_DIRECTIONS}
    if unknown or "-z" not in wanted:
        raise ValueError(f"settings critical_loads directions: labels of LOAD_DIRECTIONS "
                         f"including -z, got {sorted(wanted)}")
    for label, direction, torsion in LOAD_DIRECTIONS:
        if label not in wanted:
            continue
        mdir = np.array((0.0, 0.0, ref.radius)) if torsion else None
        c = critical_load(d, ref.lengths, direction, fmax, steps, moment_direction=mdir)
        value = None if c.kind == "none" else float(c.critical_load)
        loads[label] = (value, c.kind)
        if value is not None:
            found.append((value, label, c.kind))
    details = {label: {"critical_load_N": value, "kind": kind}
               for label, (value, kind) in loads.items()}
    out = _Got({}, details={"critical_loads": details, "critical_load_max_searched_N": fmax})
    z_load, z_kind = loads["-z"]
    out.values["critical_load_z_N"] = z_load if z_load is not None \
        else _none(f"stable along -z up to {fmax:.4g} N (the largest load searched)")
    out.verdicts["critical_load_z_kind"] = z_kind
    if found:
        value, label, kind = min(found)
        out.values["critical_load_min_N"] = value
        out.verdicts.update(critical_load_min_direction=label, critical_load_min_kind=kind)
    else:
        out.values["critical_load_min_N"] = _none(f"stable in every direction up to "
                                                  f"{fmax:.4g} N")
    return out


def _modes(ref: _Ref) -> _Got:
    from ...solver.modes import modes
    f = modes(ref.sol, ref.settings["modes"]["count"]).frequencies_Hz
    return _Got({"first_frequency_hz": float(f[0]),
                 "second_frequency_hz": float(f[1]) if f.size > 1 else _none("one mode found")},
                details={"frequencies_hz": f.tolist()})


def _prescribed(ref: _Ref) -> list[int]:
    return [i for i, name in enumerate(("x", "y", "z", "rx", "ry", "rz"))
            if name not in ref.free]


def _pose_set(ref: _Ref) -> _Got:
    if ref.ik is None or ref.design.platform_held:
        return _Got({k: _none("the platform guide holds coordinates: no inverse kinematics")
                     for k in ("max_tension_N", "max_bending_strain",
                               "bending_strain_yield_ratio")})
    p = ref.settings["pose_set"]
    step = [p["shift_of_platform_radius"] * ref.radius] * 2 + \
        [p["height_fraction"] * ref.height] + [math.radians(p["tilt_deg"])] * 3
    poses = [ref.pose]
    for i in _prescribed(ref):
        for sign in (1, -1):
            q = ref.pose.copy()
            q[i] += sign * step[i]
            poses.append(q)
    T, bend, used = 0.0, 0.0, 0
    for q in poses:
        s = inverse(ref.design, q[:3], q[3:], free=ref.free, lengths=ref.fixed, guess=ref.ik)
        if not s.converged or any(f is not Flag.OVERSTRAINED for f in s.flags):
            continue
        used += 1
        T = max(T, float(np.abs(s.tensions).max()))
        bend = max(bend, float(s.strain.bending.max()))
    out = _Got({"max_tension_N": T, "max_bending_strain": bend},
               verdicts={"pose_set_used": f"{used} of {len(poses)}"})
    limits = [leg.rod.yield_strain for leg in ref.design.legs if leg.rod.yield_strain]
    if limits:
        out.values["bending_strain_yield_ratio"] = bend / min(limits)
        out.verdicts["bending_strain_of_yield"] = bend / min(limits)
    else:
        out.values["bending_strain_yield_ratio"] = _none("the design gives no yield_strain")
    return out


def _workspace(ref: _Ref) -> _Got:
    key = "workspace_volume_mm3"
    if ref.ik is None or ref.design.platform_held:
        return _Got({key: _none("the platform guide holds coordinates: no inverse kinematics")})
    if {"x", "y", "z"} & set(ref.free):
        return _Got({key: _none(f"inverse kinematics leaves {' '.join(ref.free)} free: the "
                                f"x-y-z grid needs x, y and z prescribed")})
    w = ref.settings["workspace"]
    gx, gy, gz = w["grid"]
    hx = w["shift_of_platform_radius"] * ref.radius
    hz = w["height_fraction"] * ref.height
    limit = ref.settings["tension_limit_N"]
    count, edge = 0, False
    zs = ref.pose[2] + np.linspace(-hz, hz, gz)
    for k, z in enumerate(zs):
        nominal = ref.pose.copy()
        nominal[2] = z
        ws = workspace_slice(ref.design, ("x", "y"), (ref.pose[0] - hx, ref.pose[0] + hx),
                             (ref.pose[1] - hx, ref.pose[1] + hx), gx, nominal=nominal,
                             free=ref.free, fixed_lengths=ref.fixed)
        good = usable(ws)
        if limit is not None:
            good &= np.nan_to_num(np.abs(ws.tensions_N).max(axis=-1), nan=np.inf) <= limit
        count += int(good.sum())
        ring = np.concatenate([good[0], good[-1], good[:, 0], good[:, -1]])
        edge |= bool(ring.any()) or (k in (0, gz - 1) and bool(good.any()))
    cell = (2 * hx / (gx - 1)) * (2 * hx / (gy - 1)) * (2 * hz / (gz - 1)) * 1e9
    return _Got({key: count * cell},
                verdicts={"workspace_points": f"{count} of {gx * gy * gz}",
                          "workspace_reaches_grid_edge": edge})


def _mass(ref: _Ref) -> _Got:
    d = ref.design
    rods = sum(leg.rod.density * leg.rod.area * L
               for leg, L in zip(d.legs, d.rod_lengths(ref.lengths)))
    return _Got({"mass_kg": float(rods + d.platform_mass)},
                details={"rod_mass_kg": float(rods), "platform_mass_kg": d.platform_mass})


#: Each group of metrics and the function that computes it.
GROUPS: tuple[tuple[Callable[[_Ref], _Got], tuple[str, ...]], ...] = ((_stiffness, ("stiffness_min_translational_N_per_mm",
                        "stiffness_max_translational_N_per_mm",
                        "stiffness_min_rotational_Nmm_per_rad")),
          (_condition, ("condition_number",)),
          (_critical, ("critical_load_z_N", "critical_load_min_N")),
          (_modes, ("first_frequency_hz", "second_frequency_hz")),
          (_pose_set, ("max_tension_N", "max_bending_strain", "bending_strain_yield_ratio")),
          (_workspace, ("workspace_volume_mm3",)),
          (_mass, ("mass_kg",)))


def merged_settings(settings: dict | None) -> dict:
    """:data:`SETTINGS` with the entries of ``settings`` in place of its own (one level
    deep: {"workspace": {"grid": [5, 5, 3]}} keeps the other workspace entries)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in SETTINGS.items()}
    for k, v in (settings or {}).items():
        if k not in out:
            raise ValueError(f"settings: unknown entry {k!r}; entries: {', '.join(out)}")
        entry = out[k]
        if isinstance(entry, dict):
            entry.update(v)
        else:
            out[k] = v
    return out


def evaluate(base: dict, parameters: dict, metrics=DEFAULT_METRICS,
             settings: dict | None = None) -> dict:
    """One design of a study: ``base`` (a design file's contents) with ``parameters``
    applied (:func:`pcm.analysis.study.keys.apply`), its ``metrics`` computed. Returns
    a row: parameters, metrics {name: value or None}, not_computed {name: reason},
    verdicts, details, status ("ok", "partial": some metric not computed, "failed": no
    usable reference state or an invalid design), reason, seconds, pcm_version.
    settings : :func:`merged_settings`'s. Never raises for a design's own failure."""
    settings = merged_settings(settings)
    t0 = time.perf_counter()
    values: dict[str, float | None] = {m: None for m in metrics}
    not_computed: dict[str, str] = {}
    verdicts: dict[str, object] = {}
    details: dict[str, object] = {}
    row: dict[str, object] = {
        "parameters": dict(parameters), "metrics": values, "not_computed": not_computed,
        "verdicts": verdicts, "details": details, "status": "ok", "reason": None,
        "pcm_version": __version__}
    try:
        design = design_from_dict(keys.apply(base, parameters), source=None)
        ref = _Ref(design, settings, metrics)
        verdicts["reference"] = ref.sol.verdict
        details["reference_pose_mm_deg"] = (
            np.r_[ref.pose[:3] * 1e3, np.degrees(ref.pose[3:])].tolist())
        details["reference_lengths_mm"] = (ref.lengths * 1e3).tolist()
    except Exception as e:        # a design's failure, whatever it is, never stops a study
        invalid = isinstance(e, (DesignError, keys.KeyRefused))
        known = invalid or isinstance(e, (Failed, ConvergenceError, ValueError))
        row.update(status="failed", reason=f"{'invalid design: ' if invalid else ''}"
                                           f"{'' if known else type(e).__name__ + ': '}{e}")
        row["seconds"] = time.perf_counter() - t0
        return row
    for fn, names in GROUPS:
        wanted = [m for m in names if m in values]
        if not wanted:
            continue
        try:
            got = fn(ref)
        except Exception as e:    # the metric is not computed; the others go on
            known = isinstance(e, (ValueError, RuntimeError, ConvergenceError))
            got = _Got({m: _none(f"{fn.__name__.strip('_')}: "
                                 f"{'' if known else type(e).__name__ + ': '}{e}")
                        for m in names})
        verdicts.update(got.verdicts)
        details.update(got.details)
        for m in wanted:
            v = got.values.get(m)
            if isinstance(v, _none):
                not_computed[m] = str(v)
            elif v is not None and math.isfinite(v):
                values[m] = v
            else:
                not_computed[m] = f"not finite ({v})"
    if not_computed:
        row["status"] = "partial"
        row["reason"] = "; ".join(f"{k}: {v}" for k, v in not_computed.items())
    row["seconds"] = time.perf_counter() - t0
    return row
