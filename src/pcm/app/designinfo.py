"""Derived quantities of a design and its neutral (nominal) configuration.

Everything returned by :func:`summary` is in CLI units (mm, N, N*mm^2, kg, m/s^2) and
every key says its unit, so that ``pcm design check --json`` can print it as it is.
:func:`nominal_solutions` solves inverse kinematics at the design's nominal pose and
forward kinematics at its nominal lengths (SI :class:`~pcm.solver.statics.Solution` objects).
"""

from __future__ import annotations

import math

import numpy as np

from .. import io
from ..model import so3
from ..analysis.freesets import (FREE_CONDITION_MAX, FREE_ORDER, free_sets, ik_free,
                                  straight_lengths)
from ..model.design import Design
from ..solver.results import Solution
from ..model.limits import ParameterError
from ..solver.statics import beam_lengths, forward, inverse

__all__ = ["summary", "nominal_solutions", "mismatch", "check", "check_text", "show", "ik_free",
           "free_sets", "FREE_ORDER", "FREE_CONDITION_MAX"]   # the last four: pcm.analysis.freesets


def summary(design: Design) -> dict:
    """Derived quantities of ``design`` (no solve), in CLI units.

    Per leg: hole and attachment points (``base_mm``, ``platform_mm``), joints, diameters
    (mm), EA and GA (N), EI and GJ (N*mm^2), area (mm^2), radius of gyration
    r = sqrt(I / A) (mm) and slenderness L / r, with L the rod's length at the nominal
    length (``length_mm``: ``[nominal] lengths_mm``, else the length that spans the
    straight base-to-platform distance at the nominal pose; the rod's is that plus
    ``length_offset_mm``; ``slenderness`` is None without either). Platform mass (kg), its weight (N) and
    gravity (m/s^2); the nominal configuration if the design has one; ``pattern``: the
    ``[pattern]`` section the legs were made from (None without one).
    """
    lengths = design.nominal_lengths
    length_source: str | None = "nominal lengths_mm"
    if lengths is None:
        lengths = straight_lengths(design)
        length_source = "straight distance at the nominal pose"
    if lengths is None:
        length_source = None
    legs = []
    for i, leg in enumerate(design.legs):
        rod = leg.rod
        r_g = math.sqrt(rod.second_moment / rod.area)
        L = None if lengths is None else float(lengths[i])
        legs.append({
            "leg": i + 1,
            "base_mm": (leg.base * 1e3).tolist(),
            "platform_mm": (leg.platform * 1e3).tolist(),
            "base_joint": leg.base_joint,
            "platform_joint": leg.platform_joint,
            "diameter_mm": rod.diameter * 1e3,
            "inner_diameter_mm": rod.inner_diameter * 1e3,
            "youngs_modulus_GPa": rod.youngs_modulus * 1e-9,
            "poisson_ratio": rod.poisson_ratio,
            "area_mm2": rod.area * 1e6,
            "EA_N": rod.EA,
            "GA_N": rod.GA,
            "EI_Nmm2": rod.EI * 1e6,
            "GJ_Nmm2": rod.GJ * 1e6,
            "radius_of_gyration_mm": r_g * 1e3,
            "length_mm": None if L is None else L * 1e3,
            "length_offset_mm": leg.length_offset * 1e3,
            "slenderness": None if L is None else (L + leg.length_offset) / r_g,
            "precurvature_per_m": list(rod.precurvature),
            "spin_unknown": leg.spin_unknown,
        })
    nominal = None
    if design.nominal_position is not None or design.nominal_lengths is not None:
        nominal = {
            "position_mm": None if design.nominal_position is None
            else (design.nominal_position * 1e3).tolist(),
            "rotation_deg": np.degrees(design.nominal_rotation).tolist(),
            "lengths_mm": None if design.nominal_lengths is None
            else (design.nominal_lengths * 1e3).tolist(),
        }
    return {
        "design": design.name,
        "description": design.description,
        "source": design.source,
        "n_legs": design.n_legs,
        "base_joints": sorted({leg.base_joint for leg in design.legs}),
        "platform_joints": sorted({leg.platform_joint for leg in design.legs}),
        "pattern": None if design.pattern is None else dict(design.pattern),
        "ik_free": list(ik_free(design)),
        "ik_free_sets": free_sets(design),
        "legs": legs,
        "slenderness_length": length_source,
        "platform_mass_kg": design.platform_mass,
        "platform_center_of_mass_mm": (design.platform_com * 1e3).tolist(),
        "gravity_m_s2": design.gravity.tolist(),
        "platform_weight_N": float(design.platform_mass * np.linalg.norm(design.gravity)),
        "nominal": nominal,
        "notes": notes(design),
    }


def notes(design: Design) -> list[str]:
    """What a careful reader of the design should know and the file does not say: a
    plate with mass but no rotational inertia (it then decides nothing of the rotational
    modes and sway, which it would in a real robot), and rods without a strain limit
    (strain is reported, but no equilibrium can be flagged overstrained)."""
    out = []
    if design.platform_mass > 0 and not np.any(design.platform_inertia):
        out.append(f"the platform has a mass ({design.platform_mass:g} kg) but no inertia "
                   f"([platform] inertia_kg_m2 is zero): its rotational modes and sway in "
                   f"pcm modes and pcm simulate lack the plate's inertia")
    if all(leg.rod.yield_strain is None for leg in design.legs):
        out.append("no rod sets yield_strain: the strain along the legs is reported, but "
                   "no equilibrium is flagged overstrained (typical elastic limits: "
                   "spring steel 0.5-1%, superelastic NiTi 4-6%)")
    return out


def nominal_solutions(design: Design, *, steps: int | None = None,
                      scheme: str | None = None) -> dict[str, Solution | None]:
    """Solve the nominal configuration: ``{"ik": ..., "fk": ...}``.

    ``"ik"``: inverse kinematics at ``[nominal] position_mm, rotation_deg`` (None without
    a nominal position). Designs with fewer than 6 legs leave :func:`ik_free` coordinates
    free (seeded with the nominal values); designs with more than 6 prescribe the last
    n - 6 legs at their nominal lengths (or, without them, at the lengths that reach the
    pose as unloaded linear beams: :func:`pcm.solver.statics.beam_lengths`, no self-stress to
    first order, where straight distances would stretch a leg whose ends are not aligned
    with its chord; rounded to the 1e-6 mm a report prints, so that its numbers can be
    reproduced from them).
    ``"fk"``: forward kinematics at ``[nominal] lengths_mm`` (None without them).
    A design whose platform guide holds coordinates (``platform.held``) gets no IK.
    steps, scheme : integration steps per leg and scheme of both solves (defaults:
    the solver's).
    """
    out: dict[str, Solution | None] = {"ik": None, "fk": None}
    n = design.n_legs
    if design.nominal_position is not None and not design.platform_held:
        prescribed = None
        if n > 6:
            ref = design.nominal_lengths
            if ref is None:
                ref = np.round(beam_lengths(design, design.nominal_position,
                                            design.nominal_rotation) * 1e3, 6) * 1e-3
            prescribed = {leg: float(ref[leg - 1]) for leg in range(7, n + 1)}
        free = ik_free(design)
        out["ik"] = inverse(design, design.nominal_position, design.nominal_rotation,
                            free=free, lengths=prescribed, steps=steps, scheme=scheme)
    if design.nominal_lengths is not None:
        out["fk"] = forward(design, design.nominal_lengths, steps=steps, scheme=scheme)
    return out


def mismatch(design: Design, solutions: dict) -> dict[str, float | None]:
    """How far the nominal section is from the model (CLI units, None where not solved):
    ``ik_lengths_minus_nominal_mm`` (largest |IK length - nominal length| at the nominal
    pose) and ``fk_position_minus_nominal_mm`` / ``fk_rotation_minus_nominal_deg``
    (largest coordinate difference of the FK position at the nominal lengths from the
    nominal position; angle of the rotation between the FK and the nominal orientation).
    Near zero (the rounding of the file's values) for a self-consistent nominal section."""
    ik, fk = solutions.get("ik"), solutions.get("fk")
    out: dict[str, float | None] = {"ik_lengths_minus_nominal_mm": None,
                                    "fk_position_minus_nominal_mm": None,
                                    "fk_rotation_minus_nominal_deg": None}
    if ik is not None and ik.converged and design.nominal_lengths is not None:
        out["ik_lengths_minus_nominal_mm"] = float(
            np.abs(ik.lengths - design.nominal_lengths).max() * 1e3)
    if fk is not None and fk.converged and design.nominal_position is not None:
        out["fk_position_minus_nominal_mm"] = float(
            np.abs(fk.position - design.nominal_position).max() * 1e3)
        dR = fk.R @ so3.exp(design.nominal_rotation).T
        out["fk_rotation_minus_nominal_deg"] = float(np.degrees(np.linalg.norm(so3.log(dR))))
    return out


def check(design: Design) -> tuple[dict, dict]:
    """What ``pcm design check`` reports: (info, solutions). info is :func:`summary`'s
    dict with the nominal solves (``ik``, ``fk``: their ``to_dict()``, or None),
    :func:`mismatch`'s differences and ``converged`` (every solve did); solutions are
    :func:`nominal_solutions`."""
    info = summary(design)
    sols = nominal_solutions(design)
    info["ik"] = None if sols["ik"] is None else sols["ik"].to_dict()
    info["fk"] = None if sols["fk"] is None else sols["fk"].to_dict()
    info.update(mismatch(design, sols))
    info["converged"] = all(s.converged for s in sols.values() if s is not None)
    return info, sols


def show(design: Design, lengths=None) -> tuple[Solution, str]:
    """What ``pcm design show`` draws: forward kinematics at ``lengths`` (m) or, without
    them, at the design's [nominal] lengths (ParameterError ``lengths`` if it has none),
    and which ("given" or "nominal")."""
    if lengths is None and design.nominal_lengths is None:
        raise ParameterError("lengths", f"the design {design.name!r} has no [nominal] "
                             f"lengths_mm; give {design.n_legs} leg lengths (mm)")
    which = "nominal" if lengths is None else "given"
    return forward(design, design.nominal_lengths if lengths is None else lengths), which


def _opt(x, fmt) -> str:
    return "-" if x is None else format(x, fmt)


def check_text(info: dict) -> str:
    """The text of ``pcm design check``: :func:`check`'s dict for people."""
    rows = [f"{info['design']}: {info['n_legs']} legs ({info['source']})"]
    if info["description"]:
        rows.append(f"  {info['description']}")
    rows += [f"joints: base {', '.join(info['base_joints'])}; platform "
             f"{', '.join(info['platform_joints'])}",
             f"platform: mass {info['platform_mass_kg']:g} kg, weight "
             f"{info['platform_weight_N']:.6g} N; gravity "
             f"[{', '.join(f'{g:g}' for g in info['gravity_m_s2'])}] m/s^2"]
    rows += [f"note: {n}" for n in info["notes"]]
    if info["ik_free"]:
        valid = [" ".join(f["free"]) for f in info["ik_free_sets"] if f["valid"]]
        rows.append(f"inverse kinematics leaves {', '.join(info['ik_free'])} free by default "
                    f"(valid --free sets: {'; '.join(valid) or 'none found'})")
    pat = info.get("pattern")
    if pat is not None:
        major = ("evenly spaced" if pat["major_angle_deg"] is None
                 else f"major angle {pat['major_angle_deg']:g} deg")
        over = pat["overridden_legs"]
        rows += ["", f"pattern: {pat['legs']} legs, base radius {pat['base_radius_mm']:g} mm, "
                 f"platform radius {pat['platform_radius_mm']:g} mm, {major}, platform "
                 f"rotation {pat['platform_rotation_deg']:g} deg"
                 + (f"; overridden: leg {', '.join(map(str, over))}" if over else ""),
                 " leg  base (mm)                                   platform (mm)"]
        rows += [f"{g['leg']:4d}  {io.vector(g['base_mm']):42s}  {io.vector(g['platform_mm'])}"
                 for g in info["legs"]]
    rows += ["", " leg  base / platform joint    d (mm)      EA (N)      GA (N)  EI (N*mm^2)"
                 "  GJ (N*mm^2)  r_g (mm)    L (mm)  L/r_g"]
    for g in info["legs"]:
        d = f"{g['diameter_mm']:g}" + (f"/{g['inner_diameter_mm']:g}"
                                        if g["inner_diameter_mm"] else "")
        rows.append(f"{g['leg']:4d}  {g['base_joint'] + ' / ' + g['platform_joint']:24s}"
                    f"{d:>7s} {g['EA_N']:11.5g} {g['GA_N']:11.5g} {g['EI_Nmm2']:12.5g} "
                    f"{g['GJ_Nmm2']:12.5g} {g['radius_of_gyration_mm']:9.4g} "
                    f"{_opt(g['length_mm'], '9.3f')} {_opt(g['slenderness'], '6.0f')}")
    if any(g["length_offset_mm"] for g in info["legs"]):
        rows.append("length offsets (mm; rod length = commanded length + offset; L/r_g uses "
                    "the rod's): " + " ".join(f"{g['length_offset_mm']:.4f}"
                                              for g in info["legs"]))
    nom = info["nominal"]
    if nom is None:
        rows += ["", "no [nominal] section: neutral pose not solved"]
        return "\n".join(rows)
    if nom["position_mm"] is not None:
        rows += ["", f"nominal pose: position {io.vector(nom['position_mm'])} mm, rotation "
                 f"{io.vector(nom['rotation_deg'])} deg"]
    for key, what in (("ik", "inverse kinematics at the nominal pose"),
                      ("fk", "forward kinematics at the nominal lengths")):
        sol = info[key]
        if sol is None:
            continue
        state = "converged" if sol["converged"] else "NOT CONVERGED"
        rows += ["", f"{what}: {state} ({sol['iterations']} iterations, {sol['strategy']})",
                 f"  verdict: {sol['verdict']}",
                 f"  position (mm) {io.vector(sol['position_mm'])}, rotation (deg) "
                 f"{io.vector(sol['rotation_deg'])}",
                 "  leg   length (mm)   tension (N)"]
        rows += [f"  {i + 1:3d} {io.fixed(L, 6, 13)} {io.fixed(T, 6, 13)}"
                 for i, (L, T) in enumerate(zip(sol["lengths_mm"], sol["tensions_N"]))]
    diffs = [(info["ik_lengths_minus_nominal_mm"], "IK lengths - nominal lengths", "mm"),
             (info["fk_position_minus_nominal_mm"], "FK position - nominal position", "mm"),
             (info["fk_rotation_minus_nominal_deg"], "FK rotation - nominal rotation", "deg")]
    shown = [f"  {label}: {v:.3g} {unit}" for v, label, unit in diffs if v is not None]
    if shown:
        rows += ["", "nominal section against the model (largest difference):"] + shown
    return "\n".join(rows)
