"""The ``pcm`` command: a thin layer over the library.

The CLI speaks mm, degrees, N and N*mm (the library speaks SI). Exit codes: 0 converged
and not flagged; 3 converged but flagged (unstable, through a plate, rods in contact, a
distant branch: the result is still printed); 1 a solve or an analysis did not converge
(the message gives the residual); 2 bad input (one line on stderr, no traceback); 4 an
internal error (a bug: the traceback is printed). Exception classes decide them, never
message texts.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .design import DesignError, load_design
from .progress import Progress
from .poses import POSE_NAMES
from .results import ConvergenceError, Solution
from .statics import forward, inverse

__all__ = ["EXIT_BAD_INPUT", "EXIT_FLAGGED", "EXIT_INTERNAL", "EXIT_NOT_CONVERGED", "EXIT_OK",
           "build_parser", "main"]

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_FLAGGED, EXIT_INTERNAL = 0, 1, 2, 3, 4
#: What every command's --help says about the verdicts and exit codes.
VERDICTS_HELP = (
    "\n\nverdicts: every equilibrium printed says whether it is stable, admissible (no "
    "rod through the base or platform plate, no two rods in contact; clearance_mm the "
    "smallest rod-rod gap) and on the branch followed (connected by continuation to the "
    "reference configuration, or to the previous step); JSON keys stable, admissible, "
    "on_branch, flags (unstable, through_base, through_platform, rod_contact, "
    "distant_branch), clearance_mm.\nexit codes: 0 converged and not flagged, 3 converged "
    "but flagged (the result is still printed), 1 not converged, 2 bad input, 4 internal "
    "error.")
#: Largest --steps accepted: the solve's cost grows linearly with it (2 s at 100,000 for one
#: converging FK solve), so a mistyped huge value would otherwise run for hours.
MAX_STEPS = 1_000


class BadInput(Exception):
    """Input the CLI refuses; printed as one line, exit code 2."""


def _one_line(message) -> str:
    """An error message on one line (argv tokens or file names may hold line breaks)."""
    return str(message).replace("\r", "\\r").replace("\n", "\\n")


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"pcm: error: {_one_line(message)}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _solution_csv_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--csv", metavar="FILE.csv", help="write one row per leg: leg, "
                   "length_mm, tension_N, base_fx_N, base_fy_N, base_fz_N (internal force "
                   "at the leg's base, base frame), base_mx_Nmm, base_my_Nmm, base_mz_Nmm "
                   "(moment), then the platform pose x_mm, y_mm, z_mm, rx_deg, ry_deg, "
                   "rz_deg (the same on every row); written only if the solve converges")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", metavar="FILE", help="design file (TOML); default: the "
                   "built-in prototype of the paper")
    p.add_argument("--force", nargs=3, type=float, metavar=("FX", "FY", "FZ"),
                   help="force on the platform at its frame origin, base frame (N)")
    p.add_argument("--moment", nargs=3, type=float, metavar=("MX", "MY", "MZ"),
                   help="moment on the platform, base frame (N*mm)")
    p.add_argument("--steps", type=int, help="integration steps per leg (default 20, "
                   "at most 1000)")
    p.add_argument("--scheme", choices=("rk6", "rk4"), default="rk6",
                   help="integration scheme (default rk6, Butcher's sixth order)")
    p.add_argument("--start", choices=("beam", "straight"), default="beam",
                   help="cold start: legs bent as linear beams (default) or straight "
                   "unloaded legs (the paper's zero guess)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of "
                   "a table")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command (its --help texts carry the units)."""
    parser = _Parser(prog="pcm", description="Statics of parallel continuum manipulators "
                     "(Cosserat-rod legs, shooting). Units: mm, degrees, N, N*mm.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fk = sub.add_parser(
        "fk", help="forward kinematics: leg lengths -> platform pose and leg tensions",
        description="Forward kinematics: the equilibrium platform pose for given leg "
        "lengths (mm) and an optional platform load.",
        epilog="examples:\n  pcm fk --lengths 406 406 426 406 406 426 --force 0 0 -1\n"
        "  pcm fk --design examples/buckling/snap_arch.toml --lengths 100.124922 "
        "100.124922 --force 0 0 -20 --all",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    fk.add_argument("--lengths", nargs="+", type=float, required=True, metavar="L",
                    help="leg lengths between base holes and platform, legs 1..n (mm)")
    fk.add_argument("--all", action="store_true", help="search for every equilibrium of "
                    "these lengths and load (many starts) and print each with its "
                    "stability and potential energy (J), lowest energy first")
    _solution_csv_arg(fk)
    _common(fk)
    ik = sub.add_parser(
        "ik", help="inverse kinematics: platform pose -> leg lengths and tensions",
        description="Inverse kinematics: the leg lengths (mm) and base wrenches that hold "
        "the platform at a pose. The rotation is a rotation vector in degrees, "
        "R = exp(hat(theta)).",
        epilog="example: pcm ik --position 0 0 400 --rotation 10 0 0",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ik.add_argument("--position", nargs=3, type=float, required=True,
                    metavar=("X", "Y", "Z"), help="platform-frame origin, base frame (mm)")
    ik.add_argument("--rotation", nargs=3, type=float, default=[0.0, 0.0, 0.0],
                    metavar=("RX", "RY", "RZ"), help="rotation vector (degrees); default 0")
    ik.add_argument("--free", nargs="+", choices=POSE_NAMES, default=[], metavar="COORD",
                    help="for designs with fewer than 6 legs: the pose coordinates left "
                    "free (x y z rx ry rz); their given values seed the solve")
    _solution_csv_arg(ik)
    _common(ik)
    jac = sub.add_parser(
        "jacobian", help="manipulator Jacobian J^b at the FK equilibrium of given lengths",
        description="Body-frame manipulator Jacobian J^b (Murray, Li and Sastry: twist = "
        "g^-1 g_dot): rows vx, vy, vz (mm/mm, platform frame) and wx, wy, wz (deg/mm), one "
        "column per leg, from the model's implicit-function sensitivities.",
        epilog="example: pcm jacobian --lengths 406 406 406 406 406 406",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    stf = sub.add_parser(
        "stiffness", help="platform output stiffness at the FK equilibrium of given lengths",
        description="Output stiffness of the platform, base frame: K (N/mm) with dF = K dp "
        "for a force at the platform origin, the platform free to rotate (the paper's K); "
        "the same with rotation held; and the 6x6 K6 with [dF (N); dM (N*mm)] = "
        "K6 [dp (mm); dphi (deg)].",
        epilog="example: pcm stiffness --lengths 386 386 406 426 426 406",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    jac_csv = ("write J^b as a table: header matrix, row, L1_mm .. Ln_mm; rows vx_mm, vy_mm, "
               "vz_mm, wx_deg, wy_deg, wz_deg (platform frame); each entry is "
               "d(row)/d(column): mm/mm, deg/mm")
    stf_csv = ("write the matrices as one table: header matrix, row, x_mm, y_mm, z_mm, "
               "rx_deg, ry_deg, rz_deg; rows Fx_N .. Fz_N of K and K_rotation_held (rotation "
               "columns empty), then Fx_N .. Mz_Nmm of K6 (base frame); each entry is "
               "d(row)/d(column): N/mm, N/deg, N*mm/mm, N*mm/deg")
    for p, csv_help in ((jac, jac_csv), (stf, stf_csv)):
        p.add_argument("--lengths", nargs="+", type=float, required=True, metavar="L",
                       help="leg lengths, legs 1..n (mm)")
        p.add_argument("--csv", metavar="FILE.csv", help=csv_help)
        _common(p)
    ws = sub.add_parser(
        "workspace", help="leg lengths and tensions over a 2-D slice of poses (IK grid)",
        description="Inverse kinematics over a grid of poses varying two coordinates "
        "(x, y, z in mm; rx, ry, rz rotation-vector components in degrees), the others at "
        "the design's nominal pose (the prototype: x = y = rx = ry = rz = 0, z = 400 mm). "
        "Every point's convergence is reported.",
        epilog="example: pcm workspace --vary x y --range -60 60 -60 60 --out xy.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ws.add_argument("--vary", nargs=2, choices=POSE_NAMES, required=True, metavar=("A", "B"),
                    help="the two pose coordinates to vary")
    ws.add_argument("--range", nargs=4, type=float, required=True, dest="ranges",
                    metavar=("A_MIN", "A_MAX", "B_MIN", "B_MAX"),
                    help="ranges of A and B (mm or degrees)")
    ws.add_argument("--grid", type=int, default=9, help="points per coordinate (default 9)")
    ws.add_argument("--out", metavar="FILE.png", help="write the figure (lengths and "
                    "tensions against A and B) to this PNG file")
    ws.add_argument("--csv", metavar="FILE.csv", help="write one row per grid point")
    ws.add_argument("--design", metavar="FILE", help="design file (default: the prototype)")
    ws.add_argument("--steps", type=int, help="integration steps per leg (default 20, "
                    "at most 1000)")
    ws.add_argument("--json", action="store_true", help="print one JSON object")
    rep = sub.add_parser(
        "report", help="recompute the paper's results and write DIR/report.md with figures",
        description="Recompute the paper's Sections IV and V (Table I, Fig. 4, J^b, output "
        "stiffness, Fig. 5 workspace slices) and write DIR/report.md beside PNG figures, "
        "with the paper's printed values, the differences and a discussion of each.",
        epilog="example: pcm report --out report",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    rep.add_argument("--out", metavar="DIR", required=True, help="output folder")
    rep.add_argument("--design", metavar="FILE", help="design file (default: the prototype)")
    _design_parser(sub)
    _load_parsers(sub)
    ren = sub.add_parser(
        "render", help="draw the robot at given lengths (FK) or a given pose (IK) to a PNG "
        "or an interactive HTML page",
        description="A 3-D view (mm) of the rods, base and platform plates and leg numbers "
        "at the forward kinematics equilibrium of --lengths (mm) or the inverse kinematics "
        "solution at --position (mm) / --rotation (rotation vector, degrees); rods can be "
        "coloured by axial force (N) or bending moment (N*mm). --out writes a PNG, --html a "
        "self-contained page (no network) that rotates in a browser; give one or both.",
        epilog="examples:\n  pcm render --lengths 386 386 406 426 426 406 --out bend.png "
        "--color-by axial\n  pcm render --position 0 0 400 --rotation 10 0 0 --out tilt.png"
        "\n  pcm render --position 0 0 400 --rotation 10 0 0 --html tilt.html "
        "--color-by moment",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    where = ren.add_mutually_exclusive_group(required=True)
    where.add_argument("--lengths", nargs="+", type=float, metavar="L",
                       help="leg lengths, legs 1..n (mm)")
    where.add_argument("--position", nargs=3, type=float, metavar=("X", "Y", "Z"),
                       help="platform-frame origin, base frame (mm)")
    ren.add_argument("--rotation", nargs=3, type=float, default=[0.0, 0.0, 0.0],
                     metavar=("RX", "RY", "RZ"), help="rotation vector (degrees); with "
                     "--position")
    ren.add_argument("--free", nargs="+", choices=POSE_NAMES, default=[], metavar="COORD",
                     help="with --position, for designs with fewer than 6 legs: the pose "
                     "coordinates left free")
    _view_outputs(ren)
    ren.add_argument("--color-by", choices=("axial", "moment"), dest="color_by",
                     help="colour the rods by axial force (N) or bending moment (N*mm)")
    _common(ren)
    _add_verdicts_help(sub)
    return parser


def _add_verdicts_help(sub) -> None:
    """Append the verdicts and exit codes to every sub-command's --help."""
    for p in sub.choices.values():
        nested = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if nested:
            _add_verdicts_help(nested[0])
        p.epilog = (p.epilog or "") + VERDICTS_HELP


def _design_parser(sub) -> None:
    dsg = sub.add_parser(
        "design", help="check a design file (derived quantities, neutral pose) or draw it",
        description="Work on a design file (TOML, see README.md): 'check' validates it and "
        "prints derived quantities and the neutral pose, 'show' draws it.",
        epilog="examples:\n  pcm design check examples/designs/tripod.toml\n"
        "  pcm design show examples/designs/tripod.toml --out tripod.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    act = dsg.add_subparsers(dest="action", required=True, parser_class=_Parser,
                             metavar="ACTION")
    chk = act.add_parser(
        "check", help="validate FILE; print derived quantities and the neutral pose",
        description="Load and validate a design file, then print per leg EA and GA (N), EI "
        "and GJ (N*mm^2), the radius of gyration (mm) and slenderness (nominal length / "
        "radius of gyration), the platform mass (kg), weight (N) and gravity (m/s^2); with a "
        "[nominal] section, inverse kinematics at the nominal pose and forward kinematics at "
        "the nominal lengths: lengths (mm), tensions (N), pose (mm, degrees). Designs with "
        "n < 6 legs leave the first 6 - n of x, y, rz free. Exit codes: 0 valid and "
        "converged, 1 a solve did not converge, 2 bad file.",
        epilog="example: pcm design check examples/designs/tripod.toml --json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    chk.add_argument("file", metavar="FILE", help="design file (TOML; mm, degrees, GPa)")
    chk.add_argument("--json", action="store_true", help="print one JSON object (keys "
                     "carry their units: EA_N, EI_Nmm2, lengths_mm, ...)")
    shw = act.add_parser(
        "show", help="draw the FK equilibrium of FILE at given lengths to a PNG or an "
        "interactive HTML page",
        description="Forward kinematics at the given leg lengths (mm; default: the "
        "design's [nominal] lengths_mm) and a 3-D view of the rods and plates (mm) written "
        "to a PNG file (--out) and/or a self-contained HTML page that rotates in a browser "
        "(--html).",
        epilog="examples:\n  pcm design show examples/designs/miniature.toml --out mini.png "
        "--lengths 25 25 25.5 25.5 25 25\n"
        "  pcm design show examples/designs/tripod.toml --html tripod.html",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    shw.add_argument("file", metavar="FILE", help="design file (TOML; mm, degrees, GPa)")
    _view_outputs(shw)
    shw.add_argument("--lengths", nargs="+", type=float, metavar="L",
                     help="leg lengths, legs 1..n (mm); default: [nominal] lengths_mm")
    shw.add_argument("--json", action="store_true", help="print the FK solution as one "
                     "JSON object")


def _view_outputs(p: argparse.ArgumentParser) -> None:
    """--out and --html of the commands that draw the robot (at least one is required,
    checked by :func:`_check_view_outputs`)."""
    p.add_argument("--out", metavar="FIG.png", help="write a PNG figure to this file")
    p.add_argument("--html", metavar="FILE.html", help="write a self-contained interactive "
                   "3-D view (mm; drag rotates, wheel zooms) to this HTML file")


def _load_parsers(sub) -> None:
    ld = sub.add_parser(
        "load", help="quasistatic load sweep at fixed leg lengths, with stability per step",
        description="Grow a platform force F = lambda * direction (N, base frame, at the "
        "platform origin; optionally a moment lambda * MOMENT_DIRECTION, N*mm per N) from 0 "
        "to --max in --load-steps steps, the leg lengths held; each step is continued from "
        "the last (a step that cannot be is solved cold and marked a jump) and tested for "
        "elastic stability (conjugate points of each leg, platform stiffness eigenvalues); "
        "the critical load is the refined stability boundary. Prints load (N), centroid position and displacement (mm), "
        "rotation (deg), tensions (N), converged and stable per step. With --continuation "
        "the path of equilibria is traced by pseudo-arclength continuation instead, round "
        "limit points (folds) where load stepping stops, and a snap-through's target is "
        "found.",
        epilog="examples:\n  pcm load --lengths 406 406 426 406 406 426 --direction 0 0 -1 "
        "--max 20 --load-steps 40 --out sweep.png\n  pcm load --design examples/buckling/"
        "snap_arch.toml --lengths 100.124922 100.124922 --direction 0 0 -1 --max 60 "
        "--continuation --out snap.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    bk = sub.add_parser(
        "buckle", help="critical load along a direction: the smallest load where the "
        "equilibrium stops being stable",
        description="Critical load (N) of the platform force along DIRECTION at fixed leg "
        "lengths: a load sweep brackets it, bisection refines it (1e-4 relative); reports "
        "whether it is a bifurcation or a limit point (fold), the buckling mode (platform "
        "displacement direction, mm and deg) and the legs that buckle with their ends held; "
        "at a limit point, the equilibrium the robot snaps to. --out draws the buckling "
        "mode (the null vector of the equilibrium equations' Jacobian) over the robot.",
        epilog="example: pcm buckle --lengths 406 406 426 406 406 426 --direction 0 0 -1 "
        "--max 40 --out mode.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    for p in (ld, bk):
        p.add_argument("--lengths", nargs="+", type=float, required=True, metavar="L",
                       help="leg lengths, legs 1..n (mm)")
        p.add_argument("--direction", nargs=3, type=float, required=True,
                       metavar=("FX", "FY", "FZ"), help="force direction (normalised)")
        p.add_argument("--moment-direction", nargs=3, type=float, dest="moment_direction",
                       metavar=("MX", "MY", "MZ"), help="moment added per newton of "
                       "force (N*mm / N)")
        p.add_argument("--max", type=float, required=True, dest="max_load",
                       help="largest load (N)")
        p.add_argument("--load-steps", type=int, default=40, dest="load_steps",
                       help="load steps from 0 to --max (default 40, at most 10000)")
        p.add_argument("--design", metavar="FILE", help="design file (default: the "
                       "prototype)")
        p.add_argument("--out", metavar="FIG.png", help="figure: displacement against "
                       "load (load) or the robot at the critical load (buckle)")
        p.add_argument("--csv", metavar="FILE.csv", help="one row per load step (load)")
        p.add_argument("--json", action="store_true", help="print one JSON object")
    ld.add_argument("--continuation", action="store_true", help="trace the path by "
                    "pseudo-arclength continuation (loads may fall after a fold and go "
                    "down to -MAX)")
    ld.add_argument("--max-points", type=int, default=400, dest="max_points",
                    help="with --continuation: most points on the path (default 400)")
    bk.add_argument("--branch", metavar="FIG.png", help="at a bifurcation, trace the "
                    "branch that leaves it along the buckling mode up to --max and draw "
                    "it (centroid displacement, mm, against load, N); JSON key branch")


def _check_view_outputs(args) -> None:
    if not (args.out or args.html):
        what = "design show" if args.command == "design" else args.command
        raise BadInput(f"{what}: nothing to write: give --out FIG.png and/or "
                       f"--html FILE.html")


def _writing(flag: str, path, write) -> dict:
    """write(path), an OSError being bad input (exit 2) naming ``flag``; returns the
    key the output is listed under."""
    try:
        write(path)
    except OSError as e:
        raise BadInput(f"{flag}: cannot write {path} ({e.strerror or e})") from None
    key = {"--out": "figure", "--html": "html", "--csv": "table",
           "--branch": "branch_figure"}[flag]
    return {key: str(path)}


def _figure(flag: str, path, fig) -> dict:
    from . import plot
    return _writing(flag, path, lambda p: plot.save(fig, p))


def _views(args, sol: Solution, title: str, color_by=None) -> dict:
    """Write the PNG (--out) and/or HTML view (--html) of ``sol``."""
    written = {}
    if args.out:
        from . import plot
        written |= _figure("--out", args.out, plot.figure_robot(sol, title, color_by=color_by))
    if args.html:
        from .html_view import write_html
        written |= _writing("--html", args.html, lambda p: write_html(sol, p, color_by=color_by,
                                                                      title=title))
    return written


def _output_folders_exist(args, flags) -> None:
    """Refuse, before a long computation, output paths whose folder does not exist."""
    import os
    for flag in flags:
        path = getattr(args, flag.lstrip("-").replace("-", "_"), None)
        if path is None:
            continue
        folder = os.path.dirname(os.path.abspath(path)) if path else ""
        if not path or not os.path.isdir(folder):
            raise BadInput(f"{flag}: cannot write {path!r} (no such folder)")


def _exit_code(sol: Solution) -> int:
    """0 converged and not flagged, 3 converged but flagged, 1 not converged."""
    if not sol.converged:
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if sol.flags else EXIT_OK


def _print(args, out: dict, text: str, written: dict) -> None:
    """The command's JSON (with the files written) or its text."""
    if args.json:
        print(json.dumps(dict(out, **written), indent=1))
    else:
        print(text + "".join(f"\n{key}: {path}" for key, path in written.items()))


def _lengths_m(lengths, design) -> np.ndarray:
    """--lengths (mm) as metres; one value per leg (the library checks the values)."""
    if len(lengths) != design.n_legs:
        raise BadInput(f"--lengths: the design {design.name!r} has {design.n_legs} legs, "
                       f"got {len(lengths)} lengths")
    return np.array(lengths, dtype=float) * 1e-3


def _check_steps(steps) -> None:
    if steps is not None and not 1 <= steps <= MAX_STEPS:
        raise BadInput(f"--steps: must be 1..{MAX_STEPS}, got {steps}")


def _solve(args, design) -> Solution:
    """FK of --lengths or IK of --position/--rotation, with the common options."""
    _check_steps(args.steps)
    kw = dict(force=args.force, moment=None if args.moment is None
              else np.array(args.moment) * 1e-3, steps=args.steps, start=args.start,
              scheme=args.scheme)
    if getattr(args, "lengths", None) is not None:
        return forward(design, _lengths_m(args.lengths, design), **kw)
    return inverse(design, np.array(args.position) * 1e-3, np.radians(args.rotation),
                   free=tuple(args.free), **kw)


def _solution(args, design) -> int:
    """fk, ik, jacobian, stiffness, render: a solve, and what the command adds to it."""
    if args.command == "render":
        _check_view_outputs(args)
    if args.command == "fk" and args.all:
        return _all_equilibria(args, design)
    sol = _solve(args, design)
    out, text, written = sol.to_dict(), sol.table(), {}
    if not sol.converged:
        _print(args, out, text, written)
        print(f"pcm: {sol.message}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    result = None
    if args.command == "jacobian":
        from .analysis.sensitivity import manipulator_jacobian
        result = manipulator_jacobian(sol)
        text += "\n\nbody Jacobian J^b (columns: legs 1..n)\n" + _matrix(
            result.J_body_user, result.to_dict()["J_body_rows"])
    elif args.command == "stiffness":
        from .analysis.sensitivity import stiffness
        result = stiffness(sol)
        text += ("\n\nstiffness K3 (N/mm), platform free to rotate\n"
                 + _matrix(result.K3 / 1e3, ["Fx", "Fy", "Fz"])
                 + "\n\nstiffness K3_rotation_held (N/mm), platform rotation held\n"
                 + _matrix(result.K3_rotation_held / 1e3, ["Fx", "Fy", "Fz"])
                 + f"\n\nK6 ({result.K6_UNITS})\n"
                 + _matrix(result.K6_user, ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]))
    if result is not None:
        out.update(result.to_dict())
    if args.command == "render":
        written = _views(args, sol, f"{design.name}: {sol.kind}", color_by=args.color_by)
    if getattr(args, "csv", None) is not None:
        written |= _writing("--csv", args.csv, (result or sol).to_csv)
    _print(args, out, text, written)
    return _exit_code(sol)


def _matrix(A, labels) -> str:
    return "\n".join(f"{lab:>12} " + " ".join(f"{x:10.4f}" for x in row)
                     for lab, row in zip(labels, A))


def _all_equilibria(args, design) -> int:
    """``pcm fk --all``: the equilibria :func:`pcm.analysis.equilibria.equilibria` finds."""
    from .analysis.equilibria import equilibria
    if args.start != "beam" or args.scheme != "rk6" or getattr(args, "csv", None):
        raise BadInput("--all: takes the default --start and --scheme, and no --csv")
    _check_steps(args.steps)
    moment = None if args.moment is None else np.array(args.moment) * 1e-3
    eqs = equilibria(design, _lengths_m(args.lengths, design), force=args.force,
                     moment=moment, steps=args.steps)
    rows = [e.to_dict() for e in eqs]
    # the set is a result when one of its equilibria is stable, admissible and on the
    # branch of the reference configuration
    code = EXIT_OK if any(not e.solution.flags for e in eqs) else EXIT_FLAGGED
    lines = [f"{design.name}: {len(rows)} equilibria found (lowest potential energy first)",
             "   #  stable  energy (J)   position (mm)                    rotation (deg)"
             "                   flags"]
    lines += [f"  {i + 1:2d}  {str(r['stable']):>6}  {r['potential_energy_J']:10.5g}   "
              f"{np.round(r['position_mm'], 3).tolist()!s:32} "
              f"{np.round(r['rotation_deg'], 3).tolist()!s:24} {', '.join(r['flags']) or '-'}"
              for i, r in enumerate(rows)]
    _print(args, {"equilibria": rows}, "\n".join(lines), {})
    return code


def _path_table(rows) -> str:
    lines = ["  load (N)  converged  stable   dx (mm)   dy (mm)   dz (mm)  flags"]
    for r in rows:
        marks = r["flags"] + (["jump"] if r["jump"] else [])
        lines.append(f"{r['load_N']:10.4f}  {str(r['converged']):>9}  {str(r['stable']):>6}"
                     + "".join(f"{(v if v is not None else float('nan')):10.4f}"
                               for v in r["displacement_mm"])
                     + f"  {', '.join(marks) or '-'}")
    return "\n".join(lines)


def _loading(args, design) -> int:
    from .analysis.continuation import unit_direction
    _output_folders_exist(args, ("--out", "--csv", "--branch"))
    L = _lengths_m(args.lengths, design)
    if not 1 <= args.load_steps <= 10_000:
        raise BadInput(f"--load-steps: expected 1..10000, got {args.load_steps}")
    d = unit_direction(args.direction, "--direction")
    mdir = None if args.moment_direction is None else np.array(args.moment_direction) * 1e-3
    if args.command == "buckle":
        return _buckle(args, design, L, d, mdir)
    if args.continuation:
        return _continuation(args, design, L, d, mdir)
    from .analysis.loading import critical_load, load_sweep
    bar = Progress(not args.json)
    sw = load_sweep(design, L, d, args.max_load, args.load_steps, mdir,
                    progress=lambda i, k: bar.count(i, k, "load: steps"))
    c = critical_load(design, L, d, args.max_load, moment_direction=mdir, sweep=sw)
    crit = c.to_dict()["critical_load_N"]
    written = {}
    if args.out:
        from . import plot
        written |= _figure("--out", args.out, plot.figure_load_sweep(
            sw.loads, sw.displacement * 1e3, sw.converged, stable=sw.stable, jump=sw.jump,
            critical_N=crit, title=f"{design.name}: load along {np.round(d, 3).tolist()}",
            inadmissible=[s.admissible is False for s in sw.solutions]))
    if args.csv:
        written |= _writing("--csv", args.csv, sw.to_csv)
    out = dict(sw.to_dict(), critical_load_N=crit, critical_kind=c.kind)
    rows = out["steps"]
    text = (f"{design.name}: load sweep along {np.round(d, 4).tolist()}\n" + _path_table(rows)
            + (f"\nstable up to {args.max_load:g} N" if crit is None else
               f"\ncritical load {crit:.4f} N ({c.kind}): the stability boundary of the "
               f"branch followed from zero load"))
    _print(args, out, text, written)
    if not sw.converged.all():
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if any(r["flags"] or r["jump"] for r in rows) else EXIT_OK


def _buckle(args, design, L, d, mdir) -> int:
    from .analysis.loading import critical_load
    c = critical_load(design, L, d, args.max_load, args.load_steps, moment_direction=mdir,
                      progress=Progress(not args.json, label="buckle: steps"))
    out = dict(c.to_dict(), branch=None, max_load_N=args.max_load)
    written = {}
    if args.out and c.solution is not None:
        from . import plot
        from .analysis.stability import buckling_mode
        leg = c.legs_buckled[0] if c.legs_buckled else None
        written |= _figure("--out", args.out, plot.figure_mode(
            buckling_mode(c.solution, leg),
            title=f"{design.name}: buckling mode at {c.critical_load:.4g} N ({c.kind})"))
    if args.branch and c.kind == "bifurcation":
        from . import plot
        from .analysis.continuation import switch_branch
        br = switch_branch(design, L, d, c.solution, args.max_load,
                           leg=c.legs_buckled[0] if c.legs_buckled else None,
                           moment_direction=mdir, max_points=60)
        written |= _figure("--branch", args.branch, plot.figure_branch(
            br, title=f"{design.name}: the branch leaving the bifurcation at "
                      f"{c.critical_load:.4g} N"))
        out["branch"] = br.to_dict()
    elif args.branch:
        print(f"pcm: --branch: the critical point is a {c.kind}, not a bifurcation; no "
              f"branch drawn", file=sys.stderr)
    if c.kind == "none":
        text = f"{design.name}: stable up to {args.max_load} N along {np.round(d, 4).tolist()}"
    else:
        text = (f"{design.name}: critical load {c.critical_load:.4f} N ({c.kind})\n"
                f"  mode [dx, dy, dz] / leg length, [drx, dry, drz] (rad), unit norm: "
                f"{np.round(c.mode, 4).tolist()}")
        if c.legs_buckled:
            text += f"\n  legs buckling with ends held just past it: {c.legs_buckled}"
        if out["jump"] is not None:
            text += (f"\n  snaps to: position {np.round(out['jump']['position_mm'], 3).tolist()}"
                     f" mm, rotation {np.round(out['jump']['rotation_deg'], 3).tolist()} deg")
        if out["branch"] is not None:
            b = out["branch"]["points"]
            text += (f"\n  bifurcating branch: {len(b)} points, loads {b[0]['load_N']:.4f} to "
                     f"{b[-1]['load_N']:.4f} N, "
                     f"{'stable' if all(p['stable'] for p in b) else 'partly unstable'}")
    _print(args, out, text, written)
    return EXIT_OK


def _continuation(args, design, L, d, mdir) -> int:
    from .analysis.continuation import continuation
    if not 2 <= args.max_points <= 100_000:
        raise BadInput(f"--max-points: expected 2..100000, got {args.max_points}")
    bar = Progress(not args.json)
    br = continuation(design, L, d, args.max_load, moment_direction=mdir,
                      max_points=args.max_points,
                      progress=lambda i, k: bar.count(i, k, "load: path points"))
    bar.count(br.loads.size, br.loads.size, "load: path points")
    out = br.to_dict()
    written = {}
    if args.out:
        from . import plot
        written |= _figure("--out", args.out, plot.figure_branch(
            br, title=f"{design.name}: path of equilibria along {np.round(d, 3).tolist()}"))
    if args.csv:
        written |= _writing("--csv", args.csv, br.to_csv)
    lines = [f"{design.name}: path of equilibria along {np.round(d, 4).tolist()} "
             f"({br.loads.size} points; {br.message})", _path_table(out["points"])]
    lines += [f"limit point (the load turns back) at {lam:.4f} N" for lam in br.limit_points]
    lines += [f"stability {c['stability']} at {c['load_N']:.4f} N"
              for c in out["stability_changes"]]
    if out["jump"] is not None:
        lines.append(f"snap-through at {out['jump']['load_N']:.4f} N to position "
                     f"{np.round(out['jump']['position_mm'], 3).tolist()} mm")
    _print(args, out, "\n".join(lines), written)
    return EXIT_FLAGGED if any(p["flags"] for p in out["points"]) else EXIT_OK


def _workspace(args, design) -> int:
    from .analysis.workspace import workspace_slice
    from .io import POSE_UNITS
    a0, a1, b0, b1 = args.ranges
    if args.vary[0] == args.vary[1]:
        raise BadInput("--vary: the two coordinates must differ")
    if not np.all(np.isfinite(args.ranges)) or not (a0 < a1 and b0 < b1):
        raise BadInput(f"--range: expected A_MIN < A_MAX and B_MIN < B_MAX, got {args.ranges}")
    if args.grid < 2 or args.grid > 201:
        raise BadInput(f"--grid: expected 2..201 points, got {args.grid}")
    _check_steps(args.steps)
    fa, fb = (POSE_UNITS[v][1] for v in args.vary)
    ws = workspace_slice(design, tuple(args.vary), (a0 / fa, a1 / fa), (b0 / fb, b1 / fb),
                         args.grid, steps=args.steps,
                         progress=Progress(not args.json, label="workspace: points"))
    written = {}
    if args.out:
        from . import plot
        written |= _figure("--out", args.out, plot.figure_workspace(ws))
    if args.csv is not None:
        written |= _writing("--csv", args.csv, ws.to_csv)
    ua, ub = (POSE_UNITS[v][0] for v in args.vary)
    text = (f"{design.name}: workspace slice {ws.vary[0]} ({ua}) x {ws.vary[1]} ({ub}), "
            f"{args.grid} x {args.grid} points: {ws.converged.size - ws.n_failed} converged, "
            f"{ws.n_failed} failed, {ws.n_flagged} flagged (unstable, inadmissible or on a "
            f"distant branch)\nleg lengths {np.nanmin(ws.lengths_mm):.3f} to "
            f"{np.nanmax(ws.lengths_mm):.3f} mm; tensions {np.nanmin(ws.tensions_N):.3f} to "
            f"{np.nanmax(ws.tensions_N):.3f} N")
    _print(args, ws.to_dict(), text, written)
    if ws.n_failed:
        print(f"pcm: {ws.n_failed} of {ws.converged.size} points did not converge "
              f"(marked in the output)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if ws.n_flagged else EXIT_OK


def _design(args) -> int:
    from . import designinfo
    design = load_design(args.file)
    if args.action == "check":
        info, sols = designinfo.check(design)
        _print(args, info, designinfo.check_text(info), {})
        failed = [s for s in sols.values() if s is not None and not s.converged]
        for sol in failed:
            print(f"pcm: {sol.message}", file=sys.stderr)
        codes = [_exit_code(s) for s in sols.values() if s is not None]
        return EXIT_NOT_CONVERGED if failed else max(codes, default=EXIT_OK)
    _check_view_outputs(args)
    if args.lengths is not None:
        L, which = _lengths_m(args.lengths, design), "given"
    elif design.nominal_lengths is not None:
        L, which = design.nominal_lengths, "nominal"
    else:
        raise BadInput(f"--lengths: the design {design.name!r} has no [nominal] lengths_mm; "
                       f"give {design.n_legs} leg lengths (mm)")
    sol = forward(design, L)
    written = {}
    if sol.converged:
        written = _views(args, sol, f"{design.name}: FK at the {which} lengths")
    _print(args, sol.to_dict(), sol.table(), written)
    if not sol.converged:
        print(f"pcm: {sol.message}", file=sys.stderr)
    return _exit_code(sol)


def _run(args) -> int:
    if args.command == "design":
        return _design(args)
    design = load_design(args.design)
    if args.command == "workspace":
        return _workspace(args, design)
    if args.command == "report":
        from .report import build_report
        print(f"report: {build_report(args.out, design, progress=True)}")
        return EXIT_OK
    if args.command in ("load", "buckle"):
        return _loading(args, design)
    return _solution(args, design)


def main(argv=None) -> int:
    """Entry point of the ``pcm`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except ConvergenceError as e:
        print(f"pcm: {_one_line(e)}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except np.linalg.LinAlgError:  # a ValueError, but never the user's input: a bug
        return _internal_error()
    except (BadInput, DesignError, ValueError) as e:
        print(f"pcm: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # the reader (e.g. `| head`) went away: not an error of ours
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception:
        return _internal_error()


def _internal_error() -> int:
    """Print the traceback of an unexpected exception as the bug it is; exit code 4."""
    import traceback
    traceback.print_exc()
    print("pcm: internal error (a bug in pcm, not in your input): please report it with "
          "the command line and the traceback above", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
