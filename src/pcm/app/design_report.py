"""``pcm report --design FILE``: the design report of any valid design.

Sections: the design's parameters; its nominal equilibrium with verdicts; stiffness and
the Jacobian's conditioning there; workspace maps (2-D contour maps of reachability,
leg lengths, tensions, stability and admissibility, grown until the workspace's boundary
lies inside them, and that boundary drawn); critical loads along the principal
directions with their kinds; a summary whose every number is computed for the design.
A section the design does not allow says so and why, and the report goes on.

Every study runs at the *reference lengths*: the nominal lengths (``[nominal]
lengths_mm``, or those given in its place: :func:`pcm.analysis.reference.with_reference`),
or those inverse kinematics gives at the nominal pose, rounded to the
1e-6 mm the report prints, so that the ``pcm`` commands it quotes reproduce its numbers.
Orchestration and formatting only: every number comes from the library.
"""

from __future__ import annotations

import math
import shlex
from itertools import combinations
from pathlib import Path

import numpy as np

from .. import __version__, io
from . import designinfo, plot
from ..analysis.loading import (LOAD_DIRECTIONS, LOAD_SPAN, critical_load, euler_load, safe_load,
                                strain_limit)
from ..analysis.reference import with_reference
from ..analysis.sensitivity import manipulator_jacobian, stiffness
from ..analysis.stability import buckling_mode
from ..analysis.workspace import open_coordinates, usable, workspace_slice_to_boundary
from ..model import so3
from ..model.design import Design
from ..model.poses import POSE_NAMES
from .report_writer import (NotComputed, ReportPath, ReportWriter, md_matrix, md_table,
                            report_date, worker_pool)
from ..solver.results import DEFAULT_SCHEME, DEFAULT_STEPS
from ..solver.statics import forward
from ..solver.strain import typical_limits_text

__all__ = ["build_design_report", "run_design_sections", "DESIGN_SECTIONS", "SLICE_PAIRS",
           "LOAD_DIRECTIONS", "GRID", "LOAD_STEPS"]

#: Workspace maps, in order of preference: the first MAPS pairs of coordinates that the
#: design's inverse kinematics prescribes (a design with n < 6 legs leaves some free).
SLICE_PAIRS = (("x", "y"), ("x", "z"), ("rx", "ry"), ("z", "rz")) + tuple(
    p for p in combinations(POSE_NAMES, 2)
    if p not in {("x", "y"), ("x", "z"), ("rx", "ry"), ("z", "rz")})
MAPS = 3
GRID = 9                 # points per coordinate of a map
SHIFT = 0.5              # x, y range: +- this x the platform radius
HEIGHT = 0.15            # z range: +- this x the nominal height
TILT_DEG = 15.0          # rotation range: +- this (deg)
#: A map's half-range along a coordinate doubles while the map has not met the
#: workspace's boundary along it, at most MAP_GROWTHS times (each a map solved anew),
#: to MAX_TILT_DEG for a rotation and about a leg's length for a position (_map_limits).
MAP_GROWTHS = 4
MAX_TILT_DEG = 90.0
LOAD_STEPS = 24          # steps of the load sweep that brackets each critical load
_HELD_BY = {"-z": "z", "+x": "x", "-x": "x", "+y": "y", "-y": "y", "torsion about +z": "rz"}


def _legs(n: int) -> str:
    return f"{n} leg" if n == 1 else f"{n} legs"


def _fmt_mm(values_m) -> str:
    return " ".join(f"{v * io.MM:.6f}" for v in values_m)


#: Entries of a linearisation below this fraction of its largest are rounding noise (the
#: solves behind it resolve about 1e-10 relative) and are shown as 0.
LINEAR_NOISE = 1e-9


def _denoised(A: np.ndarray) -> np.ndarray:
    return io.zero_noise(A, LINEAR_NOISE * float(np.abs(A).max()))


def _radius_m(points) -> float:
    """Largest distance (m) of the points from their centroid."""
    return float(np.linalg.norm(points - points.mean(axis=0), axis=1).max())


def _platform_radius(design: Design) -> float:
    """The platform's radius (m): :attr:`Design.platform_radius`, else (every point
    coincides) a tenth of the nominal height."""
    z = design.nominal_position[2] if design.nominal_position is not None else 0.1
    return design.platform_radius or 0.1 * abs(z) or 0.01


def _design_option(design: Design) -> str:
    """``--design FILE `` for a design read from a file; nothing for the built-in
    prototype or a design made in code."""
    return f"--design {shlex.quote(design.source)} " \
        if design.source and Path(design.source).is_file() else ""


def _parameters(r: ReportWriter) -> None:
    """The design's geometry, wires, joints and the stiffness of each leg."""
    d = r.design
    info = designinfo.summary(d)
    if d.description:
        r.w(f"{d.description}\n")
    held = (f" A frictionless guide holds the platform's {', '.join(d.platform_held)}."
            if d.platform_held else "")
    r.w(f"{_legs(d.n_legs)}; base joints {', '.join(info['base_joints'])}; platform joints "
        f"{', '.join(info['platform_joints'])}. Base points on a radius of "
        f"{_radius_m(d.base_points) * io.MM:.4g} mm, platform attachments on "
        f"{_radius_m(d.platform_points) * io.MM:.4g} mm. Platform mass "
        f"{info['platform_mass_kg']:g} kg (weight {info['platform_weight_N']:.4g} N), "
        f"gravity {io.vector(info['gravity_m_s2'], 4)} m/s^2.{held}\n")
    rows = []
    for leg, g in zip(d.legs, info["legs"]):
        tube = f"/{g['inner_diameter_mm']:g}" if g["inner_diameter_mm"] else ""
        rows.append([g["leg"], io.vector(leg.base * io.MM, 3), io.vector(leg.platform * io.MM, 3),
                     f"{g['base_joint']} / {g['platform_joint']}",
                     f"{g['diameter_mm']:g}{tube}", f"{g['youngs_modulus_GPa']:g}",
                     f"{g['EA_N']:.5g}", f"{g['EI_Nmm2']:.5g}", f"{g['GJ_Nmm2']:.5g}",
                     "-" if g["length_mm"] is None else f"{g['length_mm']:.3f}",
                     "-" if g["slenderness"] is None else f"{g['slenderness']:.0f}",
                     io.vector(g["precurvature_per_m"], 4)])
    r.w(md_table(["leg", "base point (mm)", "platform point (mm)", "joints (base / platform)",
                  "d (mm, outer/inner)", "E (GPa)", "EA (N)", "EI (N mm^2)", "GJ (N mm^2)",
                  "L (mm)", "L / r_g", "precurvature (1/m)"], rows) + "\n")
    if info["slenderness_length"]:
        r.w(f"L: the {info['slenderness_length']}; r_g = sqrt(I / A), the radius of "
            "gyration.\n")
    if any(g["length_offset_mm"] for g in info["legs"]):
        r.w("Length offsets (mm, legs 1..n; each rod is its leg's commanded length plus "
            "its offset, and L / r_g is the rod's): " + ", ".join(
                f"{g['length_offset_mm']:.4f}" for g in info["legs"]) + ".\n")
    sets = info["ik_free_sets"]
    if sets:
        listed = "; ".join(f"{' '.join(s['free'])} (condition {s['condition']:.3g})"
                           for s in sets if s["valid"]) or "none"
        r.w(f"With {_legs(d.n_legs)}, inverse kinematics leaves {6 - d.n_legs} pose "
            f"coordinates free. Valid sets (condition number of the length-to-pose map "
            f"below {designinfo.FREE_CONDITION_MAX:g} at the nominal configuration): "
            f"{listed}. This report and `pcm ik` use {' '.join(info['ik_free'])}.\n")


def _nominal(r: ReportWriter) -> None:
    """The nominal equilibrium (IK at the nominal pose, FK at the nominal lengths) with
    its verdicts; sets the reference lengths and state of the later sections."""
    d = r.design
    if d.nominal_position is None and d.nominal_lengths is None:
        raise NotComputed("the design has no [nominal] section (position_mm or lengths_mm)")
    sols = designinfo.nominal_solutions(d)
    for key, what in (("ik", "Inverse kinematics at the nominal pose"),
                      ("fk", "Forward kinematics at the nominal lengths")):
        s = sols[key]
        if s is None:
            continue
        v = s.shown_values()
        r.w(f"**{what}**: {'converged' if s.converged else 'NOT CONVERGED'} "
            f"({s.iterations} iterations; {s.message}). Verdict: {s.verdict}. Platform at "
            f"{io.vector(v['position_mm'], 4)} mm, rotation {io.vector(v['rotation_deg'], 4)} "
            f"deg.\n")
        if s.converged:
            e = s.strain
            r.w(md_table(["leg", "length (mm)", "tension (N)", "largest strain (%)",
                          "at (mm from the base)"],
                         [[i + 1, f"{L * io.MM:.6f}", io.fixed(T, 6),
                           f"{100 * e.equivalent[i]:.3g}", f"{e.at[i] * io.MM:.1f}"]
                          for i, (L, T) in enumerate(zip(s.lengths, v["tensions_N"]))]) + "\n")
    r.w(_strain_words(d) + "\n")
    if d.nominal_position is not None and sols["ik"] is None:
        r.w("Inverse kinematics is not solved: the platform guide holds coordinates.\n")
    source = sols["fk"] if sols["fk"] is not None else sols["ik"]
    if source is None:          # a guided platform at a nominal pose without its lengths
        raise NotComputed("the platform guide holds coordinates and [nominal] gives no "
                          "lengths_mm, so no later section has a reference state")
    if not source.converged:
        raise NotComputed(f"the nominal equilibrium did not converge "
                          f"(residual {source.residual:.2e}), so no later section has a "
                          f"reference state")
    lengths = np.round(source.lengths * io.MM, 6) / io.MM
    ref = forward(d, lengths)
    if not ref.converged:
        raise NotComputed(f"forward kinematics at the nominal lengths did not converge "
                          f"(residual {ref.residual:.2e})")
    r.shared["lengths"], r.shared["reference"] = lengths, ref
    loads_ahead(r)
    r.w(f"**Reference state of the sections below**: forward kinematics at the lengths "
        f"{_fmt_mm(lengths)} mm, unloaded; verdict: {ref.verdict}.\n")
    name = r.fig(plot.figure_robot(ref, f"{d.name}: nominal equilibrium, axial force",
                                   color_by="axial"), "design_nominal.png")
    r.w(f"![nominal equilibrium]({name})\n")


def _strain_words(d: Design) -> str:
    """What the strain column is and what it is held against."""
    limits = sorted({leg.rod.yield_strain for leg in d.legs if leg.rod.yield_strain})
    what = ("Largest strain: the von Mises equivalent strain at the rods' outer surface "
            "(bending, axial and torsional shear combined; `pcm ik --json` gives each "
            "kind).")
    if limits:
        return (f"{what} Yield strain of the rods ([rod] yield_strain): "
                f"{', '.join(f'{100 * y:g}%' for y in limits)}; an equilibrium beyond it "
                f"is flagged overstrained.")
    return (f"{what} No yield_strain is set, so no equilibrium is held against a limit; "
            f"typical elastic limits: {typical_limits_text()}.")


def _reference(r: ReportWriter):
    if "reference" not in r.shared:
        raise NotComputed("no converged nominal equilibrium (see the nominal section)")
    return r.shared["reference"], r.shared["lengths"]


def _conditioning(r: ReportWriter) -> None:
    """Output stiffness and the manipulator Jacobian's conditioning at the reference."""
    ref, lengths = _reference(r)
    d = r.design
    cmd = f"pcm {{}} {_design_option(d)}--lengths {_fmt_mm(lengths)} --json"
    J = manipulator_jacobian(ref)
    J_user = _denoised(J.J_body_user)
    l_mean = float(np.mean(lengths))
    sv = J.singular_values(l_mean)             # rotations times the mean leg length
    cond = J.condition_number(l_mean)
    r.shared["condition"] = cond
    r.w(f"**Manipulator Jacobian** J^b (platform body twist per unit leg length rate; "
        f"rows vx, vy, vz in mm/mm and wx, wy, wz in deg/mm; columns: legs), from `"
        f"{cmd.format('jacobian')}`:\n")
    r.w(md_matrix(J_user, ["vx", "vy", "vz", "wx", "wy", "wz"]) + "\n")
    r.w(f"Singular values with the rotation rows in rad/m times the mean leg length "
        f"({l_mean * io.MM:.4g} mm), so that all rows are dimensionless: "
        f"{', '.join(f'{s:.4g}' for s in sv)}; condition number {cond:.4g}.\n")
    if d.platform_held:
        r.w(f"**Output stiffness**: not defined, the platform guide holds "
            f"{', '.join(d.platform_held)} (infinitely stiff there).\n")
        return
    K = stiffness(ref)
    K3, K3_held = (_denoised(M / io.MM) for M in (K.K3, K.K3_rotation_held))
    eig, vec = np.linalg.eigh(0.5 * (K3 + K3.T))
    r.shared["stiffness"] = (eig, vec)
    r.w(f"**Output stiffness** (N/mm, base frame, at the platform origin; dF = K3 dp), "
        f"from `{cmd.format('stiffness')}`:\n")
    r.w("K3, platform free to rotate:\n\n" + md_matrix(K3, list("xyz"), "{:.6g}",
                                                        list("xyz")) + "\n")
    r.w("K3, platform rotation held:\n\n" + md_matrix(K3_held, list("xyz"),
                                                       "{:.6g}", list("xyz")) + "\n")
    r.w(f"Eigenvalues of K3 (symmetric part): {', '.join(f'{e:.4g}' for e in eig)} N/mm; "
        f"softest along {io.vector(vec[:, 0], 3)}, stiffest along {io.vector(vec[:, -1], 3)}"
        f" (ratio {eig[-1] / eig[0]:.3g}).\n" if eig[0] > 0 else
        f"Eigenvalues of K3 (symmetric part): {', '.join(f'{e:.4g}' for e in eig)} N/mm: "
        f"not positive definite, the reference state is not stable against a force.\n")


def _slice_ranges(design: Design, vary):
    """(a_range, b_range) in SI (m, rad) and the same in user units for each varied
    coordinate: x, y +- SHIFT plate radii, z +- HEIGHT of the nominal height, rotations
    +- TILT_DEG, each about the nominal pose."""
    nominal = np.r_[design.nominal_position, design.nominal_rotation]
    half = {"x": SHIFT * _platform_radius(design), "y": SHIFT * _platform_radius(design),
            "z": HEIGHT * abs(nominal[2]) or 0.1 * _platform_radius(design)}
    out = []
    for name in vary:
        i = POSE_NAMES.index(name)
        h = half.get(name, math.radians(TILT_DEG))
        unit, scale = io.POSE_UNITS[name]
        h = float(f"{h * scale:.2g}") / scale  # a round range in the user's units
        out.append(((nominal[i] - h, nominal[i] + h),
                    (round((nominal[i] - h) * scale, 3), round((nominal[i] + h) * scale, 3),
                     unit)))
    return out


def _map_plan(d: Design) -> tuple[tuple, list]:
    """(free coordinates, the pairs mapped) of the design's workspace maps; raises
    NotComputed when the design allows none."""
    if d.platform_held:
        raise NotComputed(f"the platform guide holds {', '.join(d.platform_held)}; "
                          "inverse kinematics needs a free platform")
    if d.nominal_position is None:
        raise NotComputed("the design has no [nominal] position_mm to centre the maps on")
    free = designinfo.ik_free(d)
    prescribed = [c for c in POSE_NAMES if c not in free]
    pairs = [p for p in SLICE_PAIRS if set(p) <= set(prescribed)][:MAPS]
    if not pairs:
        raise NotComputed(f"with {_legs(d.n_legs)} inverse kinematics prescribes only "
                          f"{', '.join(prescribed)}: a map needs two prescribed coordinates")
    return free, pairs


def _round_down(value: float) -> float:
    """``value`` > 0 rounded down to 2 significant digits (a round limit that the value
    it stands for does not exceed)."""
    step = 10.0 ** (math.floor(math.log10(value)) - 1)
    return math.floor(value / step * (1 + 1e-12)) * step


def _chord(design: Design) -> float:
    """The legs' mean chord (m): the straight distance from each base point to its
    platform point at the nominal pose (base frame), a leg's length to a few percent."""
    R = so3.exp(design.nominal_rotation)
    tips = design.nominal_position + design.platform_points @ R.T
    return float(np.linalg.norm(tips - design.base_points, axis=1).mean())


def _map_limits(design: Design, vary) -> tuple[float, float]:
    """The largest half-range (m, rad) a map may grow to along each varied coordinate,
    rounded down to 2 significant digits of mm or deg: MAX_TILT_DEG for a rotation, the
    legs' mean chord (:func:`_chord`) for x and y, and for z the smaller of the chord and
    the nominal height (the map stays above the base plane); never below the starting
    half-range (:func:`_slice_ranges`)."""
    p = design.nominal_position
    assert p is not None, "a report's design has a reference pose (with_reference)"
    out = []
    chord, height = _chord(design), abs(float(p[2]))
    for name, ((lo, hi), _) in zip(vary, _slice_ranges(design, vary)):
        unit, scale = io.POSE_UNITS[name]
        limit = math.radians(MAX_TILT_DEG) if unit == "deg" else \
            min(chord, height or chord) if name == "z" else chord
        out.append(max(_round_down(limit * scale) / scale, (hi - lo) / 2))
    return out[0], out[1]


def _map_args(d: Design, vary, grid: int, free, fixed) -> tuple[tuple, dict]:
    """The arguments of :func:`pcm.analysis.workspace.workspace_slice_to_boundary` for
    the map over ``vary`` (the same computed ahead and in the section)."""
    (ra, _), (rb, _) = _slice_ranges(d, vary)
    return (d, vary, ra, rb, grid), dict(limits=_map_limits(d, vary), growths=MAP_GROWTHS,
                                         free=free, fixed_lengths=fixed)


def _half(values, name: str) -> str:
    """The half-range of a map's axis ``values`` (m or rad) in user units: '+-86 mm'."""
    unit, scale = io.POSE_UNITS[name]
    return f"±{round((values[-1] - values[0]) / 2 * scale, 3):g} {unit}"


def _boundary(ws) -> str:
    """Where the map met the workspace's boundary, in words: inside the map, or not along
    a coordinate (its edges all usable: within its half-range)."""
    good = usable(ws)
    if not good.any():
        return "no point of the map is in the workspace"
    ring = np.concatenate([good[0], good[-1], good[1:-1, 0], good[1:-1, -1]])
    if ring.all():
        return f"none within {_half(ws.a, ws.vary[0])} x {_half(ws.b, ws.vary[1])}"
    misses = [f"none along {name} within {_half(values, name)}"
              for name, values, is_open in zip(ws.vary, (ws.a, ws.b), open_coordinates(ws))
              if is_open]
    return "; ".join(["inside the map"] + misses)


def maps_ahead(r: ReportWriter, grid: int) -> None:
    """Start the workspace maps on the report's pool (designs of up to 6 legs: with more,
    the maps hold legs at lengths the nominal section solves for)."""
    d = r.design
    try:
        free, pairs = _map_plan(d)
    except NotComputed:
        return
    if d.n_legs > 6:
        return
    for vary in pairs:
        args, kw = _map_args(d, vary, grid, free, None)
        r.ahead(("map", vary), workspace_slice_to_boundary, *args, **kw)


def _workspace_maps(r: ReportWriter) -> None:
    """Workspace maps over MAPS pairs of prescribed coordinates around the nominal pose,
    each grown until the workspace's boundary lies inside it (or to its limits)."""
    d = r.design
    free, pairs = _map_plan(d)
    fixed = None
    if d.n_legs > 6:
        _, lengths = _reference(r)
        fixed = {leg: float(lengths[leg - 1]) for leg in range(7, d.n_legs + 1)}
        r.w(f"Legs 7 to {d.n_legs} are held at their reference lengths "
            f"({_fmt_mm(lengths[6:])} mm) at every point.\n")
    grid = r.shared.get("grid", GRID)
    r.w(f"Inverse kinematics on {grid} x {grid} grids about the nominal pose, each point "
        f"warm-started from its neighbour"
        + (f", leaving {' '.join(free)} free" if free else "")
        + ". Grey: not reachable (no converged solution); hatched: unstable (////), "
        "inadmissible, rods through a plate or each other (xx), on a distant branch (..), "
        "or overstrained, beyond the rods' yield strain (\\\\)."
        " The workspace is the set of poses reachable, stable, admissible and unflagged; its"
        " boundary is the black line. Each map starts at "
        f"±{SHIFT:g} platform radii in x and y, ±{HEIGHT:g} of the nominal height in z and "
        f"±{TILT_DEG:g} deg in a rotation; while a coordinate's two edges are all in the "
        f"workspace (corners aside), its half-range doubles, up to {MAP_GROWTHS} times, to "
        f"at most ±{MAX_TILT_DEG:g} deg in a rotation, the legs' mean chord "
        f"({_round_down(_chord(d) * io.MM):g} mm) in x and y and the smaller of the chord and "
        f"the nominal height in z; the map is solved anew at each growth.\n")
    rows, totals = [], np.zeros(5, int)
    for vary in pairs:
        r.say(f"workspace map {vary[0]}-{vary[1]}")
        args, kw = _map_args(d, vary, grid, free, fixed)
        try:
            ws = r.result(("map", vary), workspace_slice_to_boundary, *args,
                          progress=r.counter("  grid points"), **kw)
        except ValueError as e:
            rows.append([f"{vary[0]}-{vary[1]}", "-", f"not computed: {e}", "", "", "", "",
                         ""])
            continue
        ok = ws.converged
        stable = ok & ws.stable
        good = usable(ws)
        boundary = _boundary(ws)
        totals += [ok.size, ok.sum(), stable.sum(), good.sum(),
                   boundary.startswith("inside")]
        L, T = ws.lengths_mm[ok], ws.tensions_N[ok]
        (ua, sa), (ub, sb) = (io.POSE_UNITS[v] for v in vary)
        rows.append([f"{vary[0]}-{vary[1]}",
                     f"{round(ws.a[0] * sa, 3):g} to {round(ws.a[-1] * sa, 3):g} {ua} x "
                     f"{round(ws.b[0] * sb, 3):g} to {round(ws.b[-1] * sb, 3):g} {ub}",
                     f"{ok.sum()} of {ok.size}", f"{stable.sum()}", f"{good.sum()}",
                     boundary,
                     f"{L.min():.2f} to {L.max():.2f}" if ok.any() else "-",
                     f"{T.min():.3g} to {T.max():.3g}" if ok.any() else "-"])
        name = r.fig(plot.figure_workspace(ws), f"design_workspace_{vary[0]}_{vary[1]}.png")
        r.shared.setdefault("map_figures", []).append(name)
    r.shared["maps"] = totals
    r.w(md_table(["map", "range", "reachable", "stable", "stable, admissible, unflagged",
                  "workspace boundary", "leg lengths (mm)", "tensions (N)"], rows) + "\n")
    for name in r.shared.get("map_figures", []):
        r.w(f"![workspace map]({name})\n")


def _load_plan(r: ReportWriter) -> tuple:
    """(reference lengths m, Euler load N, largest load N, platform radius mm, sweep
    steps) of the critical-load section."""
    _, lengths = _reference(r)
    d = r.design
    euler = euler_load(d, lengths)
    fmax = float(f"{LOAD_SPAN * euler:.2g}")
    r_mm = round(_platform_radius(d) * io.MM, 3)
    return lengths, euler, fmax, r_mm, r.shared.get("load_steps", LOAD_STEPS)


def _load_args(d: Design, lengths, fmax, r_mm, steps, direction, torsion) -> tuple:
    """(args, keywords) of critical_load for one row of the section."""
    mdir = np.array((0.0, 0.0, r_mm)) / io.NMM if torsion else None
    return (d, lengths, direction, fmax), dict(steps=steps, moment_direction=mdir)


def loads_ahead(r: ReportWriter) -> None:
    """Start the critical loads on the report's pool (once the reference is known)."""
    d = r.design
    lengths, _, fmax, r_mm, steps = _load_plan(r)
    for label, direction, torsion in LOAD_DIRECTIONS:
        if _HELD_BY[label] not in d.platform_held:
            args, kw = _load_args(d, lengths, fmax, r_mm, steps, direction, torsion)
            r.ahead(("load", label), critical_load, *args, **kw)


def _critical_loads(r: ReportWriter) -> None:
    """Critical loads along -z, +-x, +-y and a torsion about +z at the reference lengths."""
    d = r.design
    lengths, euler, fmax, r_mm, steps = _load_plan(r)
    r.w(f"A load grows from zero at the reference lengths, up to {fmax:g} N ({LOAD_SPAN:g} "
        f"times {d.n_legs} x 4 pi^2 EI / L^2 = {euler:.4g} N, the Euler load of the legs as "
        f"clamped-clamped columns of the mean EI and length); every step is tested for "
        f"stability, bisection refines the first loss to 1e-4 relative, and a short "
        f"continuation tells a limit point (fold: the robot snaps) from a bifurcation. The "
        f"torsion is a moment about +z of {r_mm:g} N mm per N of load (the load applied "
        f"tangentially at the platform radius); its row gives that load in N and the "
        f"moment in N mm. {_gravity_words(d)}\n")
    rows, commands, found, results = [], [], [], {}
    for label, direction, torsion in LOAD_DIRECTIONS:
        if _HELD_BY[label] in d.platform_held:
            rows.append([label, "-", "held by the platform guide", "-", "-", "-"])
            continue
        mdir_mm = (0.0, 0.0, r_mm) if torsion else None
        r.say(f"critical load, {label}")
        args, kw = _load_args(d, lengths, fmax, r_mm, steps, direction, torsion)
        c = r.result(("load", label), critical_load, *args,
                     progress=r.counter("  load steps"), **kw)
        results[label] = c
        value = "-" if c.kind == "none" else f"{c.critical_load:.4f}"
        moment = f"{c.critical_load * r_mm:.4g}" if torsion and c.kind != "none" else "-"
        rows.append([label, value, c.kind if c.kind != "none" else f"stable up to {fmax:g} N",
                     ", ".join(map(str, c.legs_buckled)) or "-",
                     "-" if c.mode is None else io.vector(c.mode, 3), moment])
        moment = f" --moment-direction {io.vector(mdir_mm, 3)[1:-1].replace(',', '')}" \
            if torsion else ""
        commands.append(f"pcm buckle {_design_option(d)}--lengths {_fmt_mm(lengths)} "
                        f"--direction {' '.join(f'{x:g}' for x in direction)}{moment} "
                        f"--max {fmax:g} --load-steps {steps} --json")
        if c.kind != "none":
            found.append((c.critical_load, label, c))
    r.w(md_table(["load", "critical load (N)", "kind", "legs buckling with ends held",
                  "platform mode [dp / L; dphi (rad)]", "critical moment (N mm)"], rows)
        + "\n")
    if commands:
        r.w("Each row is reproduced by:\n\n```\n" + "\n".join(commands) + "\n```\n")
    r.shared["critical"] = (sorted(found, key=lambda t: t[0]), fmax)
    if "-z" in results:
        r.shared["payload"] = _payload(d, results["-z"], fmax)
        r.w(f"**Largest safe payload** (a load along -z"
            f"{', on top of gravity' if _heavy(d) else ''}): {r.shared['payload']}\n")
    if found:
        load, label, c = min(found, key=lambda t: t[0])
        sw = c.sweep
        name = r.fig(plot.figure_load_sweep(sw.loads, sw.displacement * io.MM, sw.converged,
                                            stable=sw.stable, critical_N=c.critical_load,
                                            title=f"{d.name}: load {label}"),
                     "design_load_sweep.png")
        r.w(f"![load sweep, {label}]({name})\n")
        if c.solution is not None:
            leg = c.legs_buckled[0] if c.legs_buckled else None
            mode = buckling_mode(c.solution, leg)
            name = r.fig(plot.figure_mode(mode, title=f"{d.name}: buckling mode, load {label}"
                                          f" ({c.kind}, {load:.3g} N)"),
                         "design_buckling_mode.png")
            r.w(f"![buckling mode, {label}]({name})\n")


def _payload(d: Design, c, fmax: float) -> str:
    """The largest load along -z that is both stable and within the rods' yield strain
    (the smaller of the critical load and the strain limit along the same branch),
    which limit binds, and the other, in words."""
    limited = any(leg.rod.yield_strain for leg in d.legs)
    sl = strain_limit(c.sweep, critical=c)
    load, binds = safe_load(c, sl)
    stability = (f"the stability limit is {c.critical_load:.4g} N ({c.kind})"
                 if c.kind != "none" else f"the branch is stable up to {fmax:g} N")
    if binds == "none":
        if limited:
            return f"none below {fmax:g} N: {stability} and no leg reaches its yield strain."
        return (f"none below {fmax:g} N: {stability}; no yield_strain is set (typical "
                f"elastic limits: {typical_limits_text()}).")
    if binds == "strain":
        return (f"{load:.4g} N, set by the strain limit: leg {sl.leg} reaches its yield "
                f"strain ({100 * sl.yield_strain:g}%) there; {stability}.")
    e = c.solution.strain.equivalent.max() if c.solution is not None else float("nan")
    if limited:
        return (f"{load:.4g} N, set by the stability limit ({c.kind}); the legs' largest "
                f"strain there is {100 * e:.3g}%, within their yield strain.")
    return (f"{load:.4g} N, set by the stability limit ({c.kind}); the legs' largest "
            f"strain there is {100 * e:.3g}%. No yield_strain is set, so strain is not "
            f"held against a limit (typical elastic limits: {typical_limits_text()}).")


def _heavy(d: Design) -> bool:
    """Whether gravity acts on the design (a platform or legs with mass)."""
    return bool(np.any(d.gravity)) and (d.platform_mass > 0 or any(
        leg.rod.density > 0 for leg in d.legs))


def _gravity_words(d: Design) -> str:
    """Whether the loads come on top of gravity, in words."""
    weight = float(d.platform_mass * np.linalg.norm(d.gravity))
    legs = any(leg.rod.density > 0 for leg in d.legs) and np.any(d.gravity)
    if _heavy(d):
        parts = ([f"the platform's weight ({weight:.4g} N)"] if weight > 0 else []) + \
            (["the legs' own weight"] if legs else [])
        return (f"Every load comes on top of gravity: {' and '.join(parts)} stay applied, "
                f"and a critical load is the load added to them.")
    return "The design has no weight (no gravity, or no mass): the load is the only one."


def _summary(r: ReportWriter) -> None:
    """The design's findings in a few computed sentences."""
    d, s = r.design, r.shared
    lines = []
    if "reference" in s:
        lines.append(f"- Reference state: {s['reference'].verdict}.")
    if "stiffness" in s:
        eig, vec = s["stiffness"]
        lines.append(f"- Output stiffness from {eig[0]:.4g} N/mm (softest, along "
                     f"{io.vector(vec[:, 0], 3)}) to {eig[-1]:.4g} N/mm; J^b condition "
                     f"number {s['condition']:.4g}.")
    if "maps" in s:
        n, ok, stable, good, inside = s["maps"]
        lines.append(f"- Workspace maps: {ok} of {n} poses reachable, {stable} stable, "
                     f"{good} stable, admissible and unflagged; the workspace's boundary "
                     f"inside {inside} of {len(s.get('map_figures', []))} maps.")
    if "critical" in s:
        found, fmax = s["critical"]
        if found:
            load, label, c = found[0]
            lines.append(f"- Lowest critical load: {load:.4g} N along {label} ({c.kind}); "
                         + (f"{len(found) - 1} more below {fmax:g} N." if len(found) > 1
                            else f"no other below {fmax:g} N."))
        else:
            lines.append(f"- No critical load below {fmax:g} N in any direction studied.")
    if "payload" in s:
        lines.append(f"- Largest safe payload along -z: {s['payload']}")
    for number, title, reason in r.skipped:
        lines.append(f"- Section {number} ({title}) not computed: {reason}.")
    r.w("\n".join(lines) + "\n" if lines else f"Nothing could be computed for {d.name}.\n")


#: The design report's sections, in order: (title, body).
DESIGN_SECTIONS = (("Design parameters", _parameters),
                   ("Nominal equilibrium", _nominal),
                   ("Stiffness and conditioning at the reference state", _conditioning),
                   ("Workspace maps", _workspace_maps),
                   ("Critical loads", _critical_loads),
                   ("Design summary", _summary))


def run_design_sections(r: ReportWriter) -> None:
    """Append the design report's sections to ``r``."""
    for title, body in DESIGN_SECTIONS:
        r.run(title, body)


def build_design_report(out, design: Design, progress=None, grid: int = GRID,
                        load_steps: int = LOAD_STEPS,
                        jobs: int | str | None = None) -> ReportPath:
    """Write ``out/report.md`` (and its PNG figures) for ``design``; returns its path (a
    :class:`pcm.app.report_writer.ReportPath`: ``not_computed`` lists the sections that
    could not be). The design needs a reference (``[nominal]`` or
    :func:`pcm.analysis.reference.with_reference`'s): a DesignError without one.
    grid : points per coordinate of the workspace maps; load_steps : steps of each load
    sweep. progress : as for :meth:`ReportWriter.start`. jobs : worker processes that
    compute the workspace maps and the critical loads while the other sections run (None
    or 1: none; "auto": see :func:`pcm.app.report_writer.worker_pool`); the report is the
    same either way."""
    if grid < 2:
        raise ValueError(f"grid must be >= 2, got {grid}")
    design = with_reference(design, pose=True)
    with worker_pool(jobs) as pool, ReportWriter.start(out, design, progress, pool) as r:
        r.shared.update(grid=grid, load_steps=load_steps)
        maps_ahead(r, grid)
        r.w(f"# pcm design report: {design.name}\n")
        r.w(_preamble(design))
        run_design_sections(r)
        return r.write()


def _preamble(design: Design) -> str:
    return (f"Generated by pcm {__version__} on {report_date()} from "
            f"`{design.source or 'a design built in code'}`; {_legs(design.n_legs)}; "
            f"{DEFAULT_SCHEME.upper()} with {DEFAULT_STEPS} steps per leg. Units: mm, "
            "degrees, N.\n")
