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
           "build_parser", "main",
           "solution_dict"]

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


def _check_view_outputs(args) -> None:
    if not (args.out or args.html):
        what = "design show" if args.command == "design" else args.command
        raise BadInput(f"{what}: nothing to write: give --out FIG.png and/or "
                       f"--html FILE.html")


def _write_views(args, sol: Solution, title: str, color_by=None) -> dict:
    """Write the PNG (--out) and/or HTML view (--html) of ``sol``; returns
    {"figure": path, "html": path} for those written. Unwritable paths: BadInput."""
    written = {}
    if args.out:
        from . import plot
        _save_figure(plot.figure_robot(sol, title, color_by=color_by), args.out)
        written["figure"] = args.out
    if args.html:
        from .html_view import write_html
        try:
            write_html(sol, args.html, color_by=color_by, title=title)
        except OSError as e:
            raise BadInput(f"--html: cannot write {args.html} ({e.strerror or e})") from None
        written["html"] = args.html
    return written


def _written_text(written: dict) -> str:
    return "".join(f"\n{key}: {path}" for key, path in written.items())


def _load_parsers(sub) -> None:
    ld = sub.add_parser(
        "load", help="quasistatic load sweep at fixed leg lengths, with stability per step",
        description="Grow a platform force F = lambda * direction (N, base frame, at the "
        "platform origin; optionally a moment lambda * MOMENT_DIRECTION, N*mm per N) from 0 "
        "to --max in --steps steps, the leg lengths held; each step is warm-started from the "
        "last and tested for elastic stability (conjugate points of each leg, platform "
        "stiffness eigenvalues). Prints load (N), centroid position and displacement (mm), "
        "rotation (deg), tensions (N), converged and stable per step. With --continuation "
        "the path of equilibria is traced by pseudo-arclength continuation instead, round "
        "limit points (folds) where load stepping stops, and a snap-through's target is "
        "found.",
        epilog="examples:\n  pcm load --lengths 406 406 426 406 406 426 --direction 0 0 -1 "
        "--max 20 --steps 40 --out sweep.png\n  pcm load --design examples/buckling/"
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
        p.add_argument("--steps", type=int, default=40, help="load steps (default 40)")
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


def _loading(args, design) -> int:
    from .analysis.loading import critical_load, load_sweep
    _output_folders_exist(args, ("--out", "--csv", "--branch"))
    L = _lengths_arg(args.lengths, design) * 1e-3
    if not (np.isfinite(args.max_load) and args.max_load > 0):
        raise BadInput(f"--max: must be finite and > 0 N, got {args.max_load}")
    if args.steps < 1 or args.steps > 10_000:
        raise BadInput(f"--steps: expected 1..10000, got {args.steps}")
    d = np.array(args.direction)
    if not (np.all(np.isfinite(d)) and np.linalg.norm(d) > 0):
        raise BadInput(f"--direction: expected a finite non-zero vector, got {d.tolist()}")
    mdir = None
    if args.moment_direction is not None:
        mdir = np.array(args.moment_direction) * 1e-3
        if not np.all(np.isfinite(mdir)):
            raise BadInput("--moment-direction: values must be finite")
    if args.command == "load" and args.continuation:
        return _continuation(args, design, L, d, mdir)
    if args.command == "load":
        bar = Progress(not args.json)
        sw = load_sweep(design, L, d, args.max_load, args.steps, mdir,
                        progress=lambda i, k: bar.count(i, k, "load: steps"))
        c = critical_load(design, L, d, args.max_load, moment_direction=mdir, sweep=sw)
        crit = c.critical_load if np.isfinite(c.critical_load) else None
        rows = [_load_row(sw.loads[i], sw.converged[i], sw.stable[i], sw.position[i],
                          sw.displacement[i], sw.rotvec[i], sw.tensions[i], sw.flags[i],
                          bool(sw.jump[i]))
                for i in range(sw.loads.size)]
        if args.out:
            from . import plot
            _save_figure(plot.figure_load_sweep(
                sw.loads, sw.displacement * 1e3, sw.converged, stable=sw.stable,
                jump=sw.jump, critical_N=crit,
                inadmissible=[s is not None and s.admissible is False for s in sw.solutions],
                title=f"{design.name}: load along {np.round(sw.direction, 3).tolist()}"),
                args.out)
        if args.csv:
            _load_csv(rows, design.n_legs, args.csv)
        if args.json:
            print(json.dumps({"direction": sw.direction.tolist(), "steps": rows,
                              "critical_load_N": crit, "critical_kind": c.kind}, indent=1))
        else:
            print(f"{design.name}: load sweep along {np.round(sw.direction, 4).tolist()}")
            _load_table(rows)
            print(f"stable up to {args.max_load:g} N" if crit is None else
                  f"critical load {crit:.4f} N ({c.kind}): the stability boundary of the "
                  f"branch followed from zero load")
        if not sw.converged.all():
            return EXIT_NOT_CONVERGED
        return EXIT_FLAGGED if any(r["flags"] or r["jump"] for r in rows) else EXIT_OK
    c = critical_load(design, L, d, args.max_load, args.steps, moment_direction=mdir,
                      progress=Progress(not args.json, label="buckle: steps"))
    mode = c.mode
    if args.out and c.solution is not None:
        from . import plot
        from .analysis.stability import buckling_mode
        leg = c.legs_buckled[0] if c.legs_buckled else None
        _save_figure(plot.figure_mode(buckling_mode(c.solution, leg), title=f"{design.name}"
                                      f": buckling mode at {c.critical_load:.4g} N "
                                      f"({c.kind})"), args.out)
    branch = None
    if args.branch and c.kind == "bifurcation":
        from . import plot
        from .analysis.continuation import switch_branch
        br = switch_branch(design, L, d, c.solution, args.max_load,
                           leg=c.legs_buckled[0] if c.legs_buckled else None,
                           moment_direction=mdir, max_points=60)
        _save_figure(plot.figure_branch(br, title=f"{design.name}: the branch leaving the "
                                        f"bifurcation at {c.critical_load:.4g} N"),
                     args.branch, "--branch")
        branch = {"loads_N": br.loads.tolist(), "stable": br.stable.tolist(),
                  "position_mm": (br.position * 1e3).tolist(),
                  "rotation_deg": np.degrees(br.rotvec).tolist(), "stopped": br.message}
    elif args.branch:
        print(f"pcm: --branch: the critical point is a {c.kind}, not a bifurcation; no "
              f"branch drawn", file=sys.stderr)
    jump = None
    if c.jump is not None:
        jump = {"load_N": float(c.jump.force @ (d / np.linalg.norm(d))),
                "position_mm": (c.jump.position * 1e3).tolist(),
                "rotation_deg": np.degrees(c.jump.rotvec).tolist(),
                "tensions_N": c.jump.tensions.tolist(), "stable": c.jump.stable,
                "admissible": c.jump.admissible,
                "flags": [f.value for f in c.jump.flags]}
    res = {"critical_load_N": None if not np.isfinite(c.critical_load) else c.critical_load,
           "kind": c.kind, "mode_scaled": None if mode is None else mode.tolist(),
           "mode_units": "[dp / mean leg length; dphi (rad)], unit norm, base frame",
           "legs_buckled": c.legs_buckled, "jump": jump, "branch": branch,
           "max_load_N": args.max_load}
    if args.json:
        print(json.dumps(res, indent=1))
    elif c.kind == "none":
        print(f"{design.name}: stable up to {args.max_load} N along "
              f"{np.round(d / np.linalg.norm(d), 4).tolist()}")
    else:
        print(f"{design.name}: critical load {c.critical_load:.4f} N ({c.kind})")
        print(f"  mode [dx, dy, dz] / leg length, [drx, dry, drz] (rad), unit norm: "
              f"{np.round(mode, 4).tolist()}")
        if c.legs_buckled:
            print(f"  legs buckling with ends held just past it: {c.legs_buckled}")
        if jump is not None:
            print(f"  snaps to: position {np.round(jump['position_mm'], 3).tolist()} mm, "
                  f"rotation {np.round(jump['rotation_deg'], 3).tolist()} deg")
        if branch is not None:
            print(f"  bifurcating branch: {len(branch['loads_N'])} points, loads "
                  f"{branch['loads_N'][0]:.4f} to {branch['loads_N'][-1]:.4f} N, "
                  f"{'stable' if all(branch['stable']) else 'partly unstable'}; figure "
                  f"{args.branch}")
    return EXIT_OK


def _load_row(load, converged, stable, position, displacement, rotvec, tensions, flags,
              jump) -> dict:
    """One load step or path point in CLI units (mm, degrees, N), with its verdicts:
    flags (names) and jump (not connected to the branch followed up to the step before)."""
    return {"load_N": float(load), "converged": bool(converged),
            "stable": bool(stable) if converged else None, "flags": list(flags),
            "jump": bool(jump), "position_mm": _nan_list(position * 1e3),
            "displacement_mm": _nan_list(displacement * 1e3),
            "rotation_deg": _nan_list(np.degrees(rotvec)), "tensions_N": _nan_list(tensions)}


def _load_csv(rows, n, path) -> None:
    lines = [",".join(["load_N", "converged", "stable", "jump", "flags", "x_mm", "y_mm",
                       "z_mm", "dx_mm", "dy_mm", "dz_mm"] + [f"T{i + 1}_N" for i in range(n)])]
    for r in rows:
        lines.append(",".join([f"{r['load_N']:.9g}", str(r["converged"]).lower(),
                               str(bool(r["stable"])).lower(), str(r["jump"]).lower(),
                               "+".join(r["flags"])]
                              + [f"{v:.9g}" if v is not None else "nan" for v in
                                 r["position_mm"] + r["displacement_mm"] + r["tensions_N"]]))
    try:
        with open(path, "w") as f:
            f.write("\n".join(lines) + "\n")
    except OSError as e:
        raise BadInput(f"--csv: cannot write {path} ({e.strerror or e})") from None


def _load_table(rows) -> None:
    print("  load (N)  converged  stable   dx (mm)   dy (mm)   dz (mm)  flags")
    for r in rows:
        dd = r["displacement_mm"]
        marks = r["flags"] + (["jump"] if r["jump"] else [])
        print(f"{r['load_N']:10.4f}  {str(r['converged']):>9}  {str(r['stable']):>6}"
              + "".join(f"{(v if v is not None else float('nan')):10.4f}" for v in dd)
              + f"  {', '.join(marks) or '-'}")


def _continuation(args, design, L, d, mdir) -> int:
    from .analysis.continuation import continuation
    if not 2 <= args.max_points <= 100_000:
        raise BadInput(f"--max-points: expected 2..100000, got {args.max_points}")
    bar = Progress(not args.json)
    br = continuation(design, L, d, args.max_load, moment_direction=mdir,
                      max_points=args.max_points,
                      progress=lambda i, k: bar.count(i, k, "load: path points"))
    bar.count(br.loads.size, br.loads.size, "load: path points")
    p0 = br.position[0]
    rows = [_load_row(br.loads[i], True, br.stable[i], br.position[i], br.position[i] - p0,
                      br.rotvec[i], br.tensions[i],
                      [f.value for f in br.solutions[i].flags], False)
            for i in range(br.loads.size)]
    jump = None if br.jump is None else {
        "load_N": float(br.jump.force @ br.direction),
        "position_mm": (br.jump.position * 1e3).tolist(),
        "displacement_mm": ((br.jump.position - p0) * 1e3).tolist(),
        "rotation_deg": np.degrees(br.jump.rotvec).tolist(), "stable": br.jump.stable,
        "admissible": br.jump.admissible, "flags": [f.value for f in br.jump.flags]}
    changes = [{"load_N": lam, "stability": what} for lam, what, _ in br.stability_changes]
    if args.out:
        from . import plot
        _save_figure(plot.figure_branch(br, title=f"{design.name}: path of equilibria "
                                        f"along {np.round(br.direction, 3).tolist()}"),
                     args.out)
    if args.csv:
        _load_csv(rows, design.n_legs, args.csv)
    if args.json:
        print(json.dumps({"direction": br.direction.tolist(), "points": rows,
                          "limit_points_N": br.limit_points, "stability_changes": changes,
                          "jump": jump, "stopped": br.message}, indent=1))
        return EXIT_FLAGGED if any(r["flags"] for r in rows) else EXIT_OK
    print(f"{design.name}: path of equilibria along {np.round(br.direction, 4).tolist()} "
          f"({br.loads.size} points; {br.message})")
    _load_table(rows)
    for lam in br.limit_points:
        print(f"limit point (the load turns back) at {lam:.4f} N")
    for c in changes:
        print(f"stability {c['stability']} at {c['load_N']:.4f} N")
    if jump is not None:
        print(f"snap-through at {jump['load_N']:.4f} N to position "
              f"{np.round(jump['position_mm'], 3).tolist()} mm")
    return EXIT_FLAGGED if any(r["flags"] for r in rows) else EXIT_OK


def _nan_list(a):
    return [None if not np.isfinite(v) else float(v) for v in a]


def solution_dict(sol: Solution) -> dict:
    """JSON-ready summary of a solution in CLI units (mm, degrees, N, N*mm)."""
    return {
        "converged": sol.converged,
        "status": sol.status.name.lower(),
        "message": sol.message,
        "design": sol.design.name,
        "lengths_mm": (sol.lengths * 1e3).tolist(),
        "tensions_N": sol.tensions.tolist(),
        "position_mm": (sol.position * 1e3).tolist(),
        "rotation_deg": np.degrees(sol.rotvec).tolist(),
        "base_force_N": sol.base_force.tolist(),
        "base_moment_Nmm": (sol.base_moment * 1e3).tolist(),
        "residual": dict(sol.residuals, scaled=sol.residual),
        "iterations": sol.iterations,
        "strategy": sol.strategy,
        "steps_per_leg": sol.steps,
        "stable": sol.stable,
        "admissible": sol.admissible,
        "on_branch": sol.on_branch,
        "flags": [f.value for f in sol.flags],
        "clearance_mm": (None if sol.clearance is None or not np.isfinite(sol.clearance)
                         else sol.clearance * 1e3),
        "verdict": sol.verdict,
    }


def _exit_code(sol: Solution) -> int:
    """0 converged and not flagged, 3 converged but flagged, 1 not converged."""
    if not sol.converged:
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if sol.flags else EXIT_OK


def _table(sol: Solution) -> str:
    rows = [f"{sol.design.name}: {sol.message}", f"verdict: {sol.verdict}", "",
            f"platform position (mm):        {_fmt(sol.position * 1e3)}",
            f"platform rotation vector (deg): {_fmt(np.degrees(sol.rotvec))}", "",
            " leg   length (mm)   tension (N)   base force (N)"]
    for i in range(sol.design.n_legs):
        rows.append(f"{i + 1:4d} {sol.lengths[i] * 1e3:13.6f} {sol.tensions[i]:13.6f}   "
                    f"{_fmt(sol.base_force[i])}")
    return "\n".join(rows)


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.6f}" for x in v) + "]"


def _check_steps(steps) -> None:
    if steps is not None and not 1 <= steps <= MAX_STEPS:
        raise BadInput(f"--steps: must be 1..{MAX_STEPS}, got {steps}")


def _save_figure(fig, path, flag="--out") -> None:
    """Write a figure; an unwritable path is bad input (exit 2) naming ``flag``."""
    from . import plot
    try:
        plot.save(fig, path)
    except OSError as e:
        raise BadInput(f"{flag}: cannot write {path} ({e.strerror or e})") from None


def _workspace(args, design) -> int:
    from .analysis.workspace import POSE_UNITS, workspace_slice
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
    if args.out:
        from . import plot
        _save_figure(plot.figure_workspace(ws), args.out)
    if args.csv is not None:
        _workspace_csv(ws, args.csv)
    ua, ub = (POSE_UNITS[v][0] for v in args.vary)
    n_flagged = sum(1 for row in ws.flags for f in row if f)
    if args.json:
        print(json.dumps({
            "vary": list(ws.vary), f"a_values_{ua}": ws.a_values.tolist(),
            f"b_values_{ub}": ws.b_values.tolist(),
            "lengths_mm": np.where(np.isnan(ws.lengths_mm), None, ws.lengths_mm).tolist(),
            "tensions_N": np.where(np.isnan(ws.tensions_N), None, ws.tensions_N).tolist(),
            "converged": ws.converged.tolist(), "residual": ws.residual.tolist(),
            "stable": ws.stable.tolist(), "admissible": ws.admissible.tolist(),
            "flags": ws.flags, "points": int(ws.converged.size), "failed": ws.n_failed,
            "flagged": n_flagged}, indent=1))
    else:
        print(f"{design.name}: workspace slice {ws.vary[0]} ({ua}) x {ws.vary[1]} ({ub}), "
              f"{args.grid} x {args.grid} points: {ws.converged.size - ws.n_failed} "
              f"converged, {ws.n_failed} failed, {n_flagged} flagged (unstable, "
              f"inadmissible or on a distant branch)")
        print(f"leg lengths {np.nanmin(ws.lengths_mm):.3f} to {np.nanmax(ws.lengths_mm):.3f} "
              f"mm; tensions {np.nanmin(ws.tensions_N):.3f} to {np.nanmax(ws.tensions_N):.3f} N")
        if args.out:
            print(f"figure: {args.out}")
        if args.csv is not None:
            print(f"table: {args.csv}")
    if ws.n_failed:
        print(f"pcm: {ws.n_failed} of {ws.converged.size} points did not converge "
              f"(marked in the output)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if n_flagged else EXIT_OK


def _workspace_csv(ws, path) -> None:
    from .analysis.workspace import POSE_UNITS
    n = ws.lengths.shape[2]
    ua, ub = (POSE_UNITS[v][0] for v in ws.vary)
    head = ([f"{ws.vary[0]}_{ua}", f"{ws.vary[1]}_{ub}", "converged", "residual"]
            + [f"L{i + 1}_mm" for i in range(n)] + [f"T{i + 1}_N" for i in range(n)]
            + ["stable", "admissible", "flags"])
    rows = []
    for i, a in enumerate(ws.a_values):
        for j, b in enumerate(ws.b_values):
            vals = [f"{a:.6g}", f"{b:.6g}", str(bool(ws.converged[i, j])).lower(),
                    f"{ws.residual[i, j]:.3g}"]
            vals += [f"{x:.9g}" for x in ws.lengths_mm[i, j]]
            vals += [f"{x:.9g}" for x in ws.tensions_N[i, j]]
            vals += [str(bool(ws.stable[i, j])).lower(), str(bool(ws.admissible[i, j])).lower(),
                     "+".join(ws.flags[i][j])]
            rows.append(vals)
    _write_csv(path, head, rows)


def _write_csv(path, head: list, rows: list) -> None:
    """One header row, then ``rows`` (floats to 9 significant digits, as in every CSV of
    pcm); an unwritable path is BadInput (exit 2)."""
    import csv
    try:
        with open(path, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(head)
            w.writerows([f"{x:.9g}" if isinstance(x, float) else x for x in row]
                        for row in rows)
    except OSError as e:
        raise BadInput(f"--csv: cannot write {path} ({e.strerror or e})") from None


#: CSV column names of a platform pose (mm, deg), as in pcm.sweep.SweepResult.to_csv.
POSE_COLUMNS = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
JACOBIAN_ROWS = ["vx_mm", "vy_mm", "vz_mm", "wx_deg", "wy_deg", "wz_deg"]
WRENCH_ROWS = ["Fx_N", "Fy_N", "Fz_N", "Mx_Nmm", "My_Nmm", "Mz_Nmm"]


def _csv_table(command: str, out: dict) -> tuple[list, list]:
    """(header, rows) of --csv for fk, ik, jacobian and stiffness (layouts in --help),
    from the command's JSON dict ``out`` (CLI units), so the two always agree."""
    if command == "jacobian":
        n = len(out["lengths_mm"])
        return (["matrix", "row"] + [f"L{i + 1}_mm" for i in range(n)],
                [["Jb", lab, *row] for lab, row in zip(JACOBIAN_ROWS, out["jacobian_body"])])
    if command == "stiffness":
        rows = [["K", lab, *row, "", "", ""]
                for lab, row in zip(WRENCH_ROWS, out["stiffness_N_per_mm"])]
        rows += [["K_rotation_held", lab, *row, "", "", ""]
                 for lab, row in zip(WRENCH_ROWS, out["stiffness_rotation_fixed_N_per_mm"])]
        rows += [["K6", lab, *row] for lab, row in zip(WRENCH_ROWS, out["stiffness6"])]
        return ["matrix", "row"] + POSE_COLUMNS, rows
    head = (["leg", "length_mm", "tension_N", "base_fx_N", "base_fy_N", "base_fz_N",
             "base_mx_Nmm", "base_my_Nmm", "base_mz_Nmm"] + POSE_COLUMNS)
    pose = out["position_mm"] + out["rotation_deg"]
    rows = [[i + 1, L, T, *F, *M, *pose] for i, (L, T, F, M) in enumerate(zip(
        out["lengths_mm"], out["tensions_N"], out["base_force_N"], out["base_moment_Nmm"]))]
    return head, rows


def _report(args, design) -> int:
    from .report import build_report
    path = build_report(args.out, design, progress=True)
    print(f"report: {path}")
    return EXIT_OK


def _lengths_arg(lengths, design) -> np.ndarray:
    """--lengths (mm) checked against the design: one finite positive value per leg."""
    L = np.array(lengths, dtype=float)
    n = design.n_legs
    if L.size != n:
        raise BadInput(f"--lengths: the design {design.name!r} has {n} legs, got "
                       f"{L.size} lengths")
    if not np.all(np.isfinite(L)) or np.any(L <= 0):
        raise BadInput(f"--lengths: lengths must be finite and > 0 mm, got {L.tolist()}")
    return L


def _design(args) -> int:
    design = load_design(args.file)
    if args.action == "check":
        return _design_check(args, design)
    return _design_show(args, design)


def _design_check(args, design) -> int:
    from .designinfo import mismatch, nominal_solutions, summary
    info = summary(design)
    sols = nominal_solutions(design)
    info["ik"] = None if sols["ik"] is None else solution_dict(sols["ik"])
    info["fk"] = None if sols["fk"] is None else solution_dict(sols["fk"])
    info.update(mismatch(design, sols))
    failed = [s for s in sols.values() if s is not None and not s.converged]
    info["converged"] = not failed
    print(json.dumps(info, indent=2) if args.json else _check_text(info))
    for sol in failed:
        print(f"pcm: {sol.message}", file=sys.stderr)
    codes = [_exit_code(s) for s in sols.values() if s is not None]
    return EXIT_NOT_CONVERGED if failed else (EXIT_FLAGGED if EXIT_FLAGGED in codes
                                              else EXIT_OK)


def _opt(x, fmt) -> str:
    return "-" if x is None else format(x, fmt)


def _check_text(info: dict) -> str:
    rows = [f"{info['design']}: {info['n_legs']} legs ({info['source']})"]
    if info["description"]:
        rows.append(f"  {info['description']}")
    rows += [f"joints: base {', '.join(info['base_joints'])}; platform "
             f"{', '.join(info['platform_joints'])}",
             f"platform: mass {info['platform_mass_kg']:g} kg, weight "
             f"{info['platform_weight_N']:.6g} N; gravity "
             f"[{', '.join(f'{g:g}' for g in info['gravity_m_s2'])}] m/s^2"]
    if info["ik_free"]:
        rows.append(f"inverse kinematics leaves {', '.join(info['ik_free'])} free")
    rows += ["", " leg  base / platform joint    d (mm)      EA (N)      GA (N)  EI (N*mm^2)"
                 "  GJ (N*mm^2)  r_g (mm)    L (mm)  L/r_g"]
    for g in info["legs"]:
        d = f"{g['diameter_mm']:g}" + (f"/{g['inner_diameter_mm']:g}"
                                        if g["inner_diameter_mm"] else "")
        rows.append(f"{g['leg']:4d}  {g['base_joint'] + ' / ' + g['platform_joint']:24s}"
                    f"{d:>7s} {g['EA_N']:11.5g} {g['GA_N']:11.5g} {g['EI_Nmm2']:12.5g} "
                    f"{g['GJ_Nmm2']:12.5g} {g['radius_of_gyration_mm']:9.4g} "
                    f"{_opt(g['length_mm'], '9.3f')} {_opt(g['slenderness'], '6.0f')}")
    nom = info["nominal"]
    if nom is None:
        rows += ["", "no [nominal] section: neutral pose not solved"]
        return "\n".join(rows)
    if nom["position_mm"] is not None:
        rows += ["", f"nominal pose: position {_fmt(nom['position_mm'])} mm, rotation "
                 f"{_fmt(nom['rotation_deg'])} deg"]
    for key, what in (("ik", "inverse kinematics at the nominal pose"),
                      ("fk", "forward kinematics at the nominal lengths")):
        sol = info[key]
        if sol is None:
            continue
        state = "converged" if sol["converged"] else "NOT CONVERGED"
        rows += ["", f"{what}: {state} ({sol['iterations']} iterations, {sol['strategy']})",
                 f"  verdict: {sol['verdict']}",
                 f"  position (mm) {_fmt(sol['position_mm'])}, rotation (deg) "
                 f"{_fmt(sol['rotation_deg'])}",
                 "  leg   length (mm)   tension (N)"]
        rows += [f"  {i + 1:3d} {L:13.6f} {T:13.6f}"
                 for i, (L, T) in enumerate(zip(sol["lengths_mm"], sol["tensions_N"]))]
    diffs = [(info["ik_lengths_minus_nominal_mm"], "IK lengths - nominal lengths", "mm"),
             (info["fk_position_minus_nominal_mm"], "FK position - nominal position", "mm"),
             (info["fk_rotation_minus_nominal_deg"], "FK rotation - nominal rotation", "deg")]
    shown = [f"  {label}: {v:.3g} {unit}" for v, label, unit in diffs if v is not None]
    if shown:
        rows += ["", "nominal section against the model (largest difference):"] + shown
    return "\n".join(rows)


def _design_show(args, design) -> int:
    _check_view_outputs(args)
    if args.lengths is not None:
        L = _lengths_arg(args.lengths, design) * 1e-3
        which = "given"
    elif design.nominal_lengths is not None:
        L = design.nominal_lengths
        which = "nominal"
    else:
        raise BadInput(f"--lengths: the design {design.name!r} has no [nominal] lengths_mm; "
                       f"give {design.n_legs} leg lengths (mm)")
    sol = forward(design, L)
    if not sol.converged:
        print(json.dumps(solution_dict(sol), indent=2) if args.json else _table(sol))
        print(f"pcm: {sol.message}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    written = _write_views(args, sol, f"{design.name}: FK at the {which} lengths")
    if args.json:
        print(json.dumps(dict(solution_dict(sol), **written), indent=2))
    else:
        print(_table(sol) + "\n" + _written_text(written))
    return _exit_code(sol)


def _run(args) -> int:
    if args.command == "design":
        return _design(args)
    design = load_design(args.design)
    if args.command == "workspace":
        return _workspace(args, design)
    if args.command == "report":
        return _report(args, design)
    if args.command in ("load", "buckle"):
        return _loading(args, design)
    if args.command == "render":
        _check_view_outputs(args)
    force = None if args.force is None else np.array(args.force)
    moment = None if args.moment is None else np.array(args.moment) * 1e-3
    for name, v in (("--force", force), ("--moment", moment)):
        if v is not None and not np.all(np.isfinite(v)):
            raise BadInput(f"{name}: values must be finite, got {v.tolist()}")
    _check_steps(args.steps)
    kw = dict(force=force, moment=moment, steps=args.steps, start=args.start,
              scheme=args.scheme)
    if args.command == "fk" and args.all:
        return _all_equilibria(args, design, _lengths_arg(args.lengths, design) * 1e-3, kw)
    if args.command in ("fk", "jacobian", "stiffness") or (
            args.command == "render" and args.lengths is not None):
        sol = forward(design, _lengths_arg(args.lengths, design) * 1e-3, **kw)
    else:
        p = np.array(args.position)
        r = np.array(args.rotation)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(r))):
            raise BadInput("--position/--rotation: values must be finite")
        sol = inverse(design, p * 1e-3, np.radians(r), free=tuple(args.free), **kw)
    if not sol.converged:
        if args.json:
            print(json.dumps(solution_dict(sol), indent=2))
        else:
            print(_table(sol))
        print(f"pcm: {sol.message}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    out = solution_dict(sol)
    text = _table(sol)
    if args.command == "render":
        written = _write_views(args, sol, f"{design.name}: {sol.kind}",
                               color_by=args.color_by)
        out.update(written)
        text += "\n" + _written_text(written)
    elif args.command == "jacobian":
        Jb = _jacobian_user(sol)
        out["jacobian_body"] = Jb.tolist()
        out["jacobian_body_rows"] = ["vx (mm/mm)", "vy (mm/mm)", "vz (mm/mm)",
                                     "wx (deg/mm)", "wy (deg/mm)", "wz (deg/mm)"]
        text += "\n\nbody Jacobian J^b (columns: legs 1..n)\n" + _matrix(
            Jb, out["jacobian_body_rows"])
    elif args.command == "stiffness":
        K = _stiffness_user(sol)
        out.update(K)
        text += ("\n\nstiffness K (N/mm), platform free to rotate\n"
                 + _matrix(np.array(K["stiffness_N_per_mm"]), ["Fx", "Fy", "Fz"])
                 + "\n\nstiffness (N/mm), platform rotation held\n"
                 + _matrix(np.array(K["stiffness_rotation_fixed_N_per_mm"]),
                           ["Fx", "Fy", "Fz"])
                 + f"\n\nK6 ({K['stiffness6_units']})\n"
                 + _matrix(np.array(K["stiffness6"]), ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]))
    if getattr(args, "csv", None) is not None:
        _write_csv(args.csv, *_csv_table(args.command, out))
        out["table"] = args.csv
        text += _written_text({"table": args.csv})
    print(json.dumps(out, indent=2) if args.json else text)
    return _exit_code(sol)


def _all_equilibria(args, design, L, kw) -> int:
    """``pcm fk --all``: the equilibria :func:`pcm.analysis.equilibria.equilibria` finds."""
    from .analysis.equilibria import equilibria
    if args.start != "beam" or args.scheme != "rk6" or getattr(args, "csv", None):
        raise BadInput("--all: takes the default --start and --scheme, and no --csv")
    eqs = equilibria(design, L, force=kw["force"], moment=kw["moment"], steps=kw["steps"])
    rows = [dict(solution_dict(e.solution), potential_energy_J=float(e.energy)) for e in eqs]
    # the set is a result when one of its equilibria is stable, admissible and on the
    # branch of the reference configuration
    code = EXIT_OK if any(not e.solution.flags for e in eqs) else EXIT_FLAGGED
    if args.json:
        print(json.dumps({"equilibria": rows}, indent=1))
        return code
    print(f"{design.name}: {len(rows)} equilibria found (lowest potential energy first)")
    print("   #  stable  energy (J)   position (mm)                    rotation (deg)"
          "                   flags")
    for i, r in enumerate(rows):
        print(f"  {i + 1:2d}  {str(r['stable']):>6}  {r['potential_energy_J']:10.5g}   "
              f"{np.round(r['position_mm'], 3).tolist()!s:32} "
              f"{np.round(r['rotation_deg'], 3).tolist()!s:24} "
              f"{', '.join(r['flags']) or '-'}")
    return code


def _matrix(A, labels) -> str:
    return "\n".join(f"{lab:>12} " + " ".join(f"{x:10.4f}" for x in row)
                     for lab, row in zip(labels, A))


def _jacobian_user(sol: Solution) -> np.ndarray:
    """J^b in the paper's units: [mm/mm; deg/mm]."""
    from .analysis import body_jacobian
    Jb = body_jacobian(sol)
    Jb[3:] = np.degrees(Jb[3:]) / 1000.0
    return Jb


def _stiffness_user(sol: Solution) -> dict:
    from .analysis import stiffness
    K = stiffness(sol)
    K6 = K["K6"].copy()
    K6[:3, :3] /= 1000.0  # N/m -> N/mm
    K6[:3, 3:] *= np.pi / 180.0  # N/rad -> N/deg
    K6[3:, 3:] *= 1000.0 * np.pi / 180.0  # N m/rad -> N mm/deg; N m/m = N mm/mm
    return {"stiffness_N_per_mm": (K["K3"] / 1000.0).tolist(),
            "stiffness_rotation_fixed_N_per_mm": (K["K3_rotation_fixed"] / 1000.0).tolist(),
            "stiffness6": K6.tolist(),
            "stiffness6_units": "[dF (N); dM (N*mm)] = K6 [dp (mm); dphi (deg)], base frame, "
                                "at the platform origin; blocks N/mm, N/deg, N*mm/mm, "
                                "N*mm/deg"}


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
