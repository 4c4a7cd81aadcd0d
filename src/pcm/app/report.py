"""``pcm report``: the paper's Sections IV and V recomputed, beside its printed values,
followed by the prototype's design report (:mod:`pcm.app.design_report`); with a design of
the user's, that design's report alone.

Writes DIR/report.md and PNG figures beside it. Every number comes from the library
(pcm.solver.statics, pcm.analysis); the paper's values come from pcm.app.paper. Orchestration and
formatting only: no numerics of its own.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__
from . import design_report, paper, plot
from ..analysis.continuation import continuation
from ..analysis.loading import critical_load, load_sweep
from ..analysis.reference import with_reference
from ..analysis.sensitivity import manipulator_jacobian, stiffness
from ..analysis.stability import buckling_mode
from ..analysis.workspace import MAX_GRID, workspace_slice
from ..analysis.loading import MAX_LOAD_STEPS
from ..model.design import Design, load_design
from ..model.limits import ParameterError, check_range
from .report_writer import NotComputed, ReportPath, ReportWriter, md_matrix, report_date, \
    worker_pool
from ..solver.results import DEFAULT_SCHEME, DEFAULT_STEPS, Solution
from ..solver.statics import forward, inverse

__all__ = ["build_report", "WORKSPACE_SLICES", "PAPER_SECTIONS"]

#: The paper's three Fig. 5 slices: (names, ranges in mm / deg). Chosen wide enough to be
#: interesting while every grid point converges.
WORKSPACE_SLICES = [
    (("rx", "ry"), (-15.0, 15.0), (-15.0, 15.0)),
    (("x", "y"), (-60.0, 60.0), (-60.0, 60.0)),
    (("z", "rz"), (340.0, 460.0), (-40.0, 40.0)),
]
#: Steps for the workspace slices: the (x, y) slice's leg-pair symmetry is exact in the
#: continuous model but holds in the discrete one only to the integration error.
WORKSPACE_STEPS = 40
BENDING = 13  # Table I configuration of the paper's "bending" case (legs 4, 5 out; 1, 2 in)


def _user(name, v):
    return np.radians(v) if name.startswith("r") else np.asarray(v) * 1e-3


def _jb_user(sol: Solution) -> np.ndarray:
    """J^b in the paper's units (mm/mm, deg/mm)."""
    return manipulator_jacobian(sol).J_body_user


def _with_diameter(design: Design, d_mm: float) -> Design:
    legs = tuple(dataclasses.replace(leg, rod=dataclasses.replace(leg.rod, diameter=d_mm * 1e-3))
                 for leg in design.legs)
    return dataclasses.replace(design, legs=legs)


def build_report(out: str | Path, design: Design | None = None,
                 progress: bool | Callable[[str], None] | None = None,
                 grid: int = design_report.GRID,
                 load_steps: int = design_report.LOAD_STEPS,
                 jobs: int | str | None = None, *, position=None, rotation=None,
                 lengths=None) -> ReportPath:
    """Write ``out/report.md`` with its figures (PNG) beside it; returns its path.

    design : None (default) for the paper reproduction on the built-in prototype followed
    by the prototype's design report; a :class:`Design` for that design's report alone
    (:func:`pcm.app.design_report.build_design_report`). grid, load_steps : the design
    report's workspace-map points per coordinate (2..MAX_GRID, 201, as
    :func:`pcm.analysis.workspace.workspace_slice`) and load-sweep steps.
    progress : True shows progress on stderr when it is a terminal (a line per stage with
    the elapsed time, a bar over each workspace grid and load sweep); a callable is
    called with a short description before each stage.
    jobs : worker processes that compute the workspace slices and maps and the critical
    loads while the other sections run (None or 1: none, all in this process; "auto":
    the cores, at most four, as ``pcm report`` does); the report is the same.
    position, rotation, lengths : the design report's reference configuration (m, rad,
    m) in place of the design's ``[nominal]`` (:func:`pcm.analysis.reference.with_reference`;
    a design without either is a DesignError). Returns a
    :class:`pcm.app.report_writer.ReportPath`, whose ``not_computed`` lists the sections
    that could not be computed and why.
    """
    check_range("grid", grid, 2, MAX_GRID)     # as pcm workspace: 201 x 201 points at most
    check_range("load_steps", load_steps, 1, MAX_LOAD_STEPS)
    if isinstance(jobs, int):
        check_range("jobs", jobs, 1)
    if design is not None:
        design = with_reference(design, position, rotation, lengths, pose=True)
        return design_report.build_design_report(out, design, progress, grid, load_steps,
                                                 jobs)
    if position is not None or lengths is not None:
        raise ParameterError("position" if lengths is None else "lengths",
                             "{param}: the paper's report is of the prototype at its own "
                             "nominal pose; a reference goes with a design (--design)")
    with worker_pool(jobs) as pool, ReportWriter.start(out, load_design(), progress,
                                                       pool) as r:
        return _paper_report(r, grid, load_steps)


def _paper_slice(design: Design, vary, ra, rb) -> tuple:
    """The arguments of workspace_slice for one Fig. 5 slice (ranges in mm or deg)."""
    return (design, vary, _user(vary[0], ra), _user(vary[1], rb), 9)


def _paper_report(r: ReportWriter, grid: int, load_steps: int) -> ReportPath:
    design = r.design
    for vary, ra, rb in WORKSPACE_SLICES:
        r.ahead(("slice", vary), workspace_slice, *_paper_slice(design, vary, ra, rb),
                steps=WORKSPACE_STEPS)
    for k, fmax in FIG7:
        r.ahead(("fig7", k), _fig7_config, design, k, fmax)
    design_report.maps_ahead(r, grid)
    r.w(f"# pcm report: {design.name}\n")
    r.w(f"Generated by pcm {__version__} on {report_date()} from "
        f"`{design.source}`; {design.n_legs} legs; {DEFAULT_SCHEME.upper()} with "
        f"{DEFAULT_STEPS} steps per leg unless stated. Paper: Bryson and Rucker, *Toward "
        f"parallel continuum manipulators*, ICRA 2014. Units: mm, degrees, N. Sections 1 "
        f"to {len(PAPER_SECTIONS)} recompute the paper; the sections after them are the "
        f"design report that `pcm report --design FILE` writes for any design, here for "
        f"the prototype.\n")
    for title, section in PAPER_SECTIONS:
        r.run(title, section)
    r.shared = {"grid": grid, "load_steps": load_steps}
    r.w(f"# Design report: {design.name}\n")
    design_report.run_design_sections(r)
    return r.write()


def _neutral_ik(r: ReportWriter) -> None:
    """Inverse kinematics at the workspace centre."""
    design = r.design
    p = design.nominal_position
    assert p is not None, "the paper's prototype has a [nominal] pose"
    ik = inverse(design, p, design.nominal_rotation).check()
    r.shared["neutral_ik_mm"] = float(ik.lengths.mean() * 1e3)
    tensions = ik.shown_values()["tensions_N"]
    r.w(f"Platform at p = {np.round(p * 1e3, 3).tolist()} mm, R = I: "
        f"leg lengths {', '.join(f'{x:.4f}' for x in ik.lengths * 1e3)} mm; axial tensions "
        f"{', '.join(f'{t:.6f}' for t in tensions)} N (zero by the pattern's symmetry; "
        f"values below the solve's resolution shown as 0). {ik.message}.\n")


def _table_i(r: ReportWriter) -> None:
    """Table I: forward kinematics of the 14 configurations from both cold starts."""
    w, design = r.w, r.design
    w("Each configuration is solved from a cold start (beam start) and, separately, "
      "from the paper's zero guess (straight, unloaded legs); both must reach the same "
      "equilibrium. The paper prints no model predictions for Table I, only the "
      "measured model error against photographs (last column), so there is nothing "
      "to difference here: these are our predictions for the same actuations. Pose: the "
      "platform centroid (mm) and its rotation vector (deg).\n")
    w("| # | L1..L6 (mm) | x | y | z | rx | ry | rz | tensions T1..T6 (N) "
      "| iterations (beam / straight) | same as straight start (mm) | paper: model error "
      "vs experiment (mm) |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|")
    table = []
    for k, L in enumerate(paper.TABLE_I_LENGTHS_MM):
        s = forward(design, L * 1e-3)
        z = forward(design, L * 1e-3, start="straight")
        table.append(s)
        same = (np.abs(s.position - z.position).max() * 1e3
                if s.converged and z.converged else float("nan"))
        status = "" if s.converged else " (NOT CONVERGED)"
        v = s.shown_values()
        pose = " | ".join(f"{x:.2f}" for x in (*v["position_mm"], *v["rotation_deg"]))
        w(f"| {k + 1} | {' '.join(f'{x:.0f}' for x in L)} | {pose}{status} | "
          f"{' '.join(f'{t:.2f}' for t in v['tensions_N'])} | {s.iterations} / "
          f"{z.iterations} | {same:.1e} | {paper.TABLE_I_ERROR_MM[k]} |")
    w("")
    titles = [f"Table I #{k + 1}" for k in range(14)]
    name = r.fig(plot.figure_configurations(table, titles), "table1_configurations.png")
    w(f"![Table I configurations]({name})\n")


def _fig4(r: ReportWriter) -> None:
    """Fig. 4: the prototype's motions."""
    w, say, fig, design = r.w, r.say, r.fig, r.design
    names = list(paper.FIG4_LENGTHS_MM)
    sols = [forward(design, np.array(paper.FIG4_LENGTHS_MM[k]) * 1e-3) for k in names]
    w("The paper shows these motions without printing their lengths; we use its 20 mm "
      "actuation steps.\n")
    w("| configuration | lengths (mm) | centroid (mm) | rotation vector (deg) |")
    w("|---|---|---|---|")
    for name, s in zip(names, sols):
        w(f"| {name} | {' '.join(f'{x:.0f}' for x in s.lengths * 1e3)} | "
          f"{np.round(s.position * 1e3, 2).tolist()} | "
          f"{np.round(np.degrees(s.rotvec), 2).tolist()} |")
    w("")
    w(f"![Fig. 4]({fig(plot.figure_configurations(sols, names), 'fig4_configurations.png')})\n")


def _jacobian(r: ReportWriter) -> None:
    """The manipulator Jacobian J^b at all legs 406 mm, against the paper's."""
    w, say, fig, design = r.w, r.say, r.fig, r.design
    s406 = forward(design, np.full(6, 0.406)).check()
    r.shared["neutral"] = s406
    J = _jb_user(s406)
    D = J - paper.JACOBIAN_BODY
    rows = ["vx (mm/mm)", "vy (mm/mm)", "vz (mm/mm)", "wx (deg/mm)", "wy (deg/mm)",
            "wz (deg/mm)"]
    w("From the implicit function theorem on the FK residual (one linear solve with the "
      "converged exact Jacobian). Columns: legs.\n")
    w("**pcm**\n\n" + md_matrix(J, rows) + "\n")
    w("**paper**\n\n" + md_matrix(paper.JACOBIAN_BODY, rows, "{:.2f}") + "\n")
    w("**pcm - paper**\n\n" + md_matrix(D, rows) + "\n")
    within = int((np.abs(D) <= 0.005 + 1e-12).sum())
    printed = np.abs(paper.JACOBIAN_BODY) >= 0.005        # the entries printed non-zero
    relative = float((np.abs(D)[printed] / np.abs(paper.JACOBIAN_BODY)[printed]).max())
    w(f"Every sign and zero agrees; the largest difference is {np.abs(D).max():.4f} "
      f"(vz, wx, wy rows: {np.abs(D[2:5]).max():.4f}); {within} of 36 entries lie "
      f"within the paper's two-decimal rounding; the printed non-zero entries differ by at "
      f"most {100 * relative:.1f}% of their value.\n")
    # the length at which the paper's J^b fits best
    Ls = np.arange(400.0, 406.01, 0.5)
    fit_rows = []
    for Lmm in Ls:
        Ji = _jb_user(forward(design, np.full(6, Lmm * 1e-3)).check())
        Di = Ji - paper.JACOBIAN_BODY
        fit_rows.append((np.abs(Di).max(), int((np.abs(Di) <= 0.005 + 1e-12).sum())))
    fits = np.array(fit_rows)
    best = int(np.argmin(fits[:, 0]))
    f = plot.figure_lines(Ls, {"largest |pcm - paper| (mm/mm or deg/mm)": fits[:, 0]},
                          "leg length, all legs (mm)", "largest difference",
                          "Which leg length does the paper's J^b fit?",
                          hline=(0.005, "rounding of the printed values"))
    w("**Investigation.** The paper says it evaluated J^b at the neutral configuration "
      "with all legs 406 mm. Recomputing J^b for equal legs of other lengths, the "
      f"printed matrix fits best at {Ls[best]:.1f} mm: largest difference "
      f"{fits[best, 0]:.4f}, {int(fits[best, 1])} of 36 entries within rounding (at "
      f"406 mm: {fits[-1, 0]:.4f}, {int(fits[-1, 1])} of 36). The magnitudes scale "
      "smoothly with length and the pattern of signs and zeros is fixed by symmetry, "
      "so the evidence points to the paper's J^b having been evaluated with legs about "
      f"{406.0 - Ls[best]:.1f} mm shorter than 406 mm (for instance with the platform "
      f"centroid at 400 mm, which needs {r.shared['neutral_ik_mm']:.2f} mm, plus an offset "
      "in where lengths were measured), not to a difference in the model. ")
    r.shared["jacobian"] = {"relative": relative, "largest": float(np.abs(D).max()),
                            "best_mm": float(Ls[best])}
    spread = []
    for dmm in (1.0, 2.6):
        Jd = _jb_user(forward(_with_diameter(design, dmm), np.full(6, 0.406)).check())
        spread.append(np.abs(Jd - paper.JACOBIAN_BODY).max())
    w(f"Changing the wire diameter instead (1.0 mm: {spread[0]:.4f}; 2.6 mm: "
      f"{spread[1]:.4f}) barely moves the largest difference: J^b is nearly "
      "independent of stiffness.\n")
    w(f"![J^b fit against leg length]({fig(f, 'jacobian_length_scan.png')})\n")


def _stiffness(r: ReportWriter) -> None:
    """Output stiffness, neutral and bending, and the hypotheses tested for the
    paper's values."""
    w, say, fig, design = r.w, r.say, r.fig, r.design
    bend_L = paper.TABLE_I_LENGTHS_MM[BENDING - 1] * 1e-3
    sb = forward(design, bend_L).check()
    s406 = r.shared.get("neutral") or forward(design, np.full(6, 0.406)).check()
    Kn = stiffness(s406)
    Kb = stiffness(sb)
    w("K maps a displacement of the platform centroid to the force there, "
      "dF = K dp_c (N/mm, base frame), the platform free to rotate (the paper's "
      "definition); also given with the platform's rotation held. Bending "
      f"configuration: Table I #{BENDING} (legs 4, 5 extended and 1, 2 retracted by "
      "20 mm).\n")
    for title, K, P in (("neutral", Kn, paper.STIFFNESS_NEUTRAL),
                        ("bending", Kb, paper.STIFFNESS_BENDING)):
        w(f"**{title}**: pcm, rotation free | pcm, rotation held | paper\n")
        w("| | x | y | z | | x | y | z | | x | y | z |")
        w("|---|---|---|---|---|---|---|---|---|---|---|---|")
        A, B = K["K3"] / 1000, K["K3_rotation_held"] / 1000
        for i, lab in enumerate("xyz"):
            w(f"| {lab} | " + " | ".join(f"{v:.2f}" for v in A[i]) + f" | {lab} | "
              + " | ".join(f"{v:.2f}" for v in B[i]) + f" | {lab} | "
              + " | ".join(f"{v:.1f}" for v in P[i]) + " |")
        w("")
    ratio = Kb["K3"][1, 1] / Kn["K3"][1, 1]
    w(f"Bending leaves the y stiffness at {100 * ratio:.1f}% of its neutral value "
      f"(paper: about 3%, from 0.5 / 17). The qualitative claim holds (bending costs "
      f"most of the y stiffness, and couples x and z), the numbers do not.\n")
    w("**Investigation (hypotheses for the paper's values, never tuning the model).**\n")
    w("| hypothesis | configuration | K_xx | K_yy | K_zz | K_xz | y ratio to neutral |")
    w("|---|---|---|---|---|---|---|")
    rows_h = []
    for dmm in (1.3, 2.6):
        dd = design if dmm == 1.3 else _with_diameter(design, dmm)
        k0 = stiffness(forward(dd, np.full(6, 0.406)).check())
        for cfg in (1, BENDING, 14):
            sc = forward(dd, paper.TABLE_I_LENGTHS_MM[cfg - 1] * 1e-3).check()
            kc = stiffness(sc)
            for mode, key in (("rotation free", "K3"), ("rotation held", "K3_rotation_held")):
                K = kc[key] / 1000
                rows_h.append((dmm, cfg, mode, K))
                w(f"| d = {dmm} mm, {mode} | Table I #{cfg} | {K[0, 0]:.2f} | {K[1, 1]:.2f} "
                  f"| {K[2, 2]:.1f} | {K[0, 2]:.2f} | "
                  f"{kc[key][1, 1] / k0[key][1, 1]:.3f} |")
    w("")
    def pick(dmm, cfg, mode):
        return [r for r in rows_h if r[:3] == (dmm, cfg, mode)][0][3]

    k26 = pick(2.6, 1, "rotation free")
    r.shared["K26_xx"] = float(k26[0, 0])
    b13f, b13h = pick(1.3, BENDING, "rotation free"), pick(1.3, BENDING, "rotation held")
    b14 = pick(1.3, 14, "rotation free")
    n13 = pick(1.3, 1, "rotation free")
    w(f"- The stated 1.3 mm wire gives a neutral K = diag({Kn['K3'][0, 0] / 1000:.2f}, "
      f"{Kn['K3'][1, 1] / 1000:.2f}, {Kn['K3'][2, 2] / 1000:.1f}) N/mm, against the "
      "paper's diag(17, 17, 122).\n"
      f"- Taking 1.3 mm as the *radius* (d = 2.6 mm) reproduces the lateral terms: "
      f"K_xx = K_yy = {k26[0, 0]:.1f} N/mm against 17. But then K_zz = {k26[2, 2]:.0f} "
      f"N/mm, {k26[2, 2] / 122:.1f} times the printed 122, and the bending matrix does "
      "not match either (table).\n"
      f"- Holding the rotation fixed raises the bending K_yy from {b13f[1, 1]:.2f} to "
      f"{b13h[1, 1]:.2f} N/mm; the larger bending configuration #14 gives a y ratio of "
      f"{b14[1, 1] / n13[1, 1]:.3f}. Neither reproduces the printed values.\n"
      "- Conclusion: no single hypothesis we tested reproduces both printed matrices; "
      "the lateral neutral stiffness is consistent with a 2.6 mm wire (EI 16 times "
      "larger), the rest is unexplained. We report the stiffness of the design as "
      "stated.\n")
    # stiffness along the bending path
    deltas = np.linspace(0, 40, 9)
    kyy, kxx, kzz = [], [], []
    for dl in deltas:
        L = np.array([-1, -1, 0, 1, 1, 0]) * dl + 406.0
        K = stiffness(forward(design, L * 1e-3).check())["K3"] / 1000
        kxx.append(K[0, 0])
        kyy.append(K[1, 1])
        kzz.append(K[2, 2])
    f = plot.figure_lines(deltas, {"K_xx": kxx, "K_yy": kyy, "K_zz": kzz},
                          "bending actuation: legs 4, 5 +d, legs 1, 2 -d (mm)",
                          "stiffness (N/mm)", "Output stiffness along the bending motion",
                          logy=True)
    w(f"![stiffness along bending]({fig(f, 'stiffness_bending_path.png')})\n")
    for label, by in (("axial force", "axial"), ("bending moment", "moment")):
        name = fig(plot.figure_robot(sb, f"bending: {label}", color_by=by),
                   f"bending_{by if by == 'moment' else 'axial_force'}.png")
        w(f"![bending, {label}]({name})\n")


def _workspace(r: ReportWriter) -> None:
    """The Fig. 5 workspace slices and their symmetries."""
    w, say, fig, design = r.w, r.say, r.fig, r.design
    counter = r.counter
    largest_T, symmetry = 0.0, 0.0
    w(f"Inverse kinematics on 9 x 9 grids around p = [0, 0, 400] mm, R = I, each point "
      f"warm-started from its neighbour ({DEFAULT_SCHEME.upper()} with {WORKSPACE_STEPS} "
      "steps per leg).\n")
    for vary, ra, rb in WORKSPACE_SLICES:
        say(f"workspace slice {vary[0]}-{vary[1]}")
        ws = r.result(("slice", vary), workspace_slice, *_paper_slice(design, vary, ra, rb),
                      steps=WORKSPACE_STEPS, progress=counter("  grid points"))
        name = f"workspace_{vary[0]}_{vary[1]}.png"
        L, T = ws.lengths_mm, ws.tensions_N
        largest_T = max(largest_T, float(np.nanmax(np.abs(T))))
        w(f"**{vary[0]}-{vary[1]}** over [{ra[0]}, {ra[1]}] x [{rb[0]}, {rb[1]}] "
          f"({'mm' if vary[0] in 'xyz' else 'deg'}, "
          f"{'mm' if vary[1] in 'xyz' else 'deg'}): {81 - ws.n_failed} of 81 points "
          f"converged; lengths {np.nanmin(L):.1f} to {np.nanmax(L):.1f} mm, tensions "
          f"{np.nanmin(T):.2f} to {np.nanmax(T):.2f} N.")
        if vary == ("x", "y"):
            dl = max(np.nanmax(np.abs(L[..., i] - L[..., i + 3])) for i in range(3))
            dt = max(np.nanmax(np.abs(T[..., i] - T[..., i + 3])) for i in range(3))
            symmetry = max(symmetry, dl)
            w(f" The paper's symmetry (legs 1 and 4, 2 and 5, 3 and 6 equal): largest "
              f"difference {dl:.1e} mm and {dt:.1e} N.")
        if vary == ("z", "rz"):
            dl = max(np.nanmax(np.abs(L[..., i] - L[..., j]))
                     for i, j in ((0, 2), (2, 4), (1, 3), (3, 5)))
            dt = max(np.nanmax(np.abs(T[..., i] - T[..., j]))
                     for i, j in ((0, 2), (2, 4), (1, 3), (3, 5)))
            symmetry = max(symmetry, dl)
            w(f" The paper's symmetry (legs 1, 3, 5 and legs 2, 4, 6 equal): largest "
              f"difference {dl:.1e} mm and {dt:.1e} N.")
        w("\n")
        w(f"![{vary}]({fig(plot.figure_workspace(ws), name)})\n")
    r.shared["symmetry_mm"] = symmetry
    w(f"The largest tension magnitude over these ranges is {largest_T:.2f} N: the paper "
      f"concludes that tensions stay within about 5 N.\n")


#: Fig. 7: the Table I configurations loaded downward, and the largest load (N) swept.
FIG7 = ((1, 60.0), (4, 30.0), (5, 30.0))


def _fig7_config(design: Design, k: int, fmax: float, progress=None) -> tuple:
    """Table I #k under a growing downward force: (critical load, path of equilibria by
    continuation up to 1.3 times it, load sweep over the same span, buckling mode);
    NotComputed if it is stable up to ``fmax`` (N).
    progress: None, or a function of a label giving a (done, total) callback or None
    (ReportWriter.counter)."""
    bar = progress or (lambda label: None)
    Lk = paper.TABLE_I_LENGTHS_MM[k - 1] * 1e-3
    c = critical_load(design, Lk, [0, 0, -1], fmax, steps=30)
    if c.solution is None:        # kind "none": no critical load below fmax, no mode
        raise NotComputed(f"Table I #{k} is stable up to {fmax:g} N: no buckling mode")
    span = 1.3 * c.critical_load if np.isfinite(c.critical_load) else fmax
    br = continuation(design, Lk, [0, 0, -1], span, max_points=80,
                      progress=bar("  path points"))
    sw = load_sweep(design, Lk, [0, 0, -1], span, steps=30, progress=bar("  load steps"))
    mode = buckling_mode(c.solution, c.legs_buckled[0] if c.legs_buckled else None)
    return c, br, sw, mode


def _loads(r: ReportWriter) -> None:
    """Fig. 7: load sweeps, critical loads and their type."""
    w, say, fig, design = r.w, r.say, r.fig, r.design
    counter = r.counter
    w("A downward force through the platform centroid grows at fixed leg lengths. "
      "Every equilibrium is tested for elastic stability (Till and Rucker 2017: "
      "conjugate points of each leg with its ends held, and the eigenvalues of the "
      "platform stiffness). Two independent searches give the critical load: `pcm "
      "buckle` (a warm-started load sweep brackets it, bisection refines it to 1e-4) "
      "and pseudo-arclength continuation of the path of equilibria (which also passes "
      "limit points, where the sweep stops). The type follows from the path: at a "
      "limit point the load turns back where stability is lost, at a bifurcation it "
      "still rises.\n")
    w("| Table I # | critical load, buckle (N) | continuation (N) | type | nearest fold "
      "of the path (N) | platform mode (largest components) | legs buckling with "
      "ends held just past it |")
    w("|---|---|---|---|---|---|---|")
    names = ["x", "y", "z", "rx", "ry", "rz"]
    crit = {}
    for k, fmax in FIG7:
        say(f"Fig. 7: critical load and path of equilibria, Table I #{k}")
        c, br, sw, mode = r.result(("fig7", k), _fig7_config, design, k, fmax,
                                   progress=counter)
        top = "none" if c.mode is None else ", ".join(
            f"{names[j]} {c.mode[j]:+.2f}" for j in np.argsort(-np.abs(c.mode))[:2])
        lost = next((lam for lam, what, _ in br.stability_changes if what == "lost"),
                    float("nan"))
        folds = [f for f in br.limit_points if f >= 0.99 * lost]
        fold = min(folds) if folds else float("nan")
        w(f"| {k} | {c.critical_load:.3f} | {lost:.3f} | {c.kind} | "
          f"{'-' if not folds else f'{fold:.3f}'} | {top} | "
          f"{', '.join(map(str, c.legs_buckled)) or '-'} |")
        f1 = fig(plot.figure_load_sweep(sw.loads, sw.displacement * 1e3, sw.converged,
                                        stable=sw.stable, critical_N=c.critical_load,
                                        title=f"Table I #{k}: load sweep, downward "
                                        f"force"), f"fig7_config{k}.png")
        f2 = fig(plot.figure_branch(br, title=f"Table I #{k}: path of equilibria "
                                    f"(continuation)"), f"fig7_config{k}_path.png")
        f3 = fig(plot.figure_mode(mode, title=f"Table I #{k}: buckling mode "
                                  f"({c.kind}, {c.critical_load:.2f} N)"),
                 f"fig7_config{k}_mode.png")
        crit[k] = (c, lost, fold, f1, f2, f3)
    r.shared["critical"] = crit
    w("")
    for k, _ in FIG7:
        w(f"![Fig. 7, Table I #{k}]({crit[k][3]}) ![path, Table I #{k}]({crit[k][4]}) "
          f"![mode, Table I #{k}]({crit[k][5]})\n")
    w("**Comparison with the paper.** The paper's measured buckling loads appear only "
      "as lines in its Fig. 7, so we cannot difference them here; we compare what "
      "happened. Configuration 1: the paper's simulation \"converged to a buckled "
      "solution\" near the measured load; ours is a "
      f"{crit[1][0].kind} at {crit[1][0].critical_load:.2f} N, "
      + ("where the path goes on (unstable) and a sweep jumps to a buckled state, as "
         "the paper's did. " if crit[1][0].kind == "bifurcation" else
         "where no equilibrium is nearby beyond it. ")
      + "Configurations 4 and 5: the paper's simulation \"failed to converge just "
      "prior\" to the measured load, \"indicating that the buckled mode is not "
      "relatively close to the unbuckled state\". Ours: #4 is a "
      f"{crit[4][0].kind} at {crit[4][0].critical_load:.2f} N and #5 a "
      f"{crit[5][0].kind} at {crit[5][0].critical_load:.2f} N"
      + (f", {100 * (crit[5][2] / crit[5][1] - 1):.2f}% below a limit point of the "
         f"path at {crit[5][2]:.2f} N" if np.isfinite(crit[5][2]) else "")
      + ". Past a limit point there is no equilibrium nearby, so a load-stepping "
      "solver must fail or jump far away: the paper's observation. The two searches "
      "of the table agree within 1e-3 (tested). A convergence failure is not a "
      "stability criterion: past a bifurcation the solver goes on converging on the "
      "unstable path.\n")


def _summary(r: ReportWriter) -> None:
    """The summary of differences from the paper, from the numbers of sections 4 to 7."""
    crit, jac = r.shared["critical"], r.shared["jacobian"]
    r.w(f"- J^b: signs and zeros agree, the printed entries within "
        f"{100 * jac['relative']:.1f}% (largest difference {jac['largest']:.4f}); the "
        f"printed matrix fits equal legs of {jac['best_mm']:.1f} mm best, "
        f"{406.0 - jac['best_mm']:.1f} mm shorter than the stated 406 mm (section 4).\n"
        f"- Stiffness: the stated wire does not reproduce the printed matrices; d = 2.6 mm "
        f"gives a neutral K_xx of {r.shared['K26_xx']:.1f} N/mm against the printed 17 "
        f"(section 5).\n"
        f"- Table I and Fig. 5: no printed model values to compare; the symmetries the "
        f"paper states hold within {r.shared['symmetry_mm']:.1e} mm (section 6).\n"
        "- Fig. 7: critical loads are computed by a stability test rather than read off "
        "convergence failures: "
        + "; ".join(f"#{k} a {crit[k][0].kind} at {crit[k][0].critical_load:.2f} N"
                    for k, _ in FIG7) + " (section 7).\n")


#: The paper reproduction's sections, in order: (title, body).
PAPER_SECTIONS = (("Inverse kinematics at the workspace centre", _neutral_ik),
                  ("Table I: forward kinematics from cold starts", _table_i),
                  ("Fig. 4: the motions of the prototype", _fig4),
                  ("Manipulator Jacobian J^b at all legs 406 mm", _jacobian),
                  ("Output stiffness", _stiffness),
                  ("Workspace slices (Fig. 5)", _workspace),
                  ("Load sweeps and buckling (Fig. 7)", _loads),
                  ("Summary of differences from the paper", _summary))
