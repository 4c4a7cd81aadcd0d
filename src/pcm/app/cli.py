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
import re
import sys

import numpy as np

from .. import __version__
from ..model.design import DesignError, load_design
from .extras import MissingExtra
from ..io import json_text
from ..io.progress import Progress
from ..model.poses import POSE_NAMES
from ..solver.results import ConvergenceError, Solution, SolveOptions
from ..solver.statics import forward, inverse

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


class _Version(argparse.Action):
    """--version: pcm's version, and which compiled kernels it runs (imports the solver
    only when asked)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from ..solver.statics import kernels_in_use
        print(f"pcm {__version__}\nkernels: {kernels_in_use()}")
        parser.exit()


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        # negative numbers in exponent notation (--force 0 0 -1e3) are numbers, not options
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"pcm: error: {_one_line(message)}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


#: Options several commands share: flags and argparse keywords (help texts carry units).
OPTIONS = {
    "lengths": (("--lengths",), dict(nargs="+", type=float, metavar="L", required=True,
                help="leg lengths between base holes and platform, legs 1..n (mm)")),
    "position": (("--position",), dict(nargs=3, type=float, required=True,
                 metavar=("X", "Y", "Z"), help="platform-frame origin, base frame (mm)")),
    "rotation": (("--rotation",), dict(nargs=3, type=float, default=[0.0, 0.0, 0.0],
                 metavar=("RX", "RY", "RZ"), help="rotation vector (degrees), "
                 "R = exp(hat(theta)); default 0")),
    "free": (("--free",), dict(nargs="+", choices=POSE_NAMES, default=[], metavar="COORD",
             help="for designs with n < 6 legs: the 6 - n pose coordinates left free (of "
             "x y z rx ry rz), found by the solve from their given values; default: the "
             "set 'pcm design check' names")),
    "fixed_length": (("--fixed-length",), dict(
        nargs=2, type=float, action="append", dest="fixed_length", metavar=("LEG", "MM"),
        help="for designs with n > 6 legs: prescribe leg LEG's length (mm, legs numbered "
        "from 1); give it n - 6 times, and the other six lengths are found")),
    "poses": (("--poses",), dict(metavar="FILE.csv", help="solve a path: one pose a row, "
              "header x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg (other columns ignored), solved "
              "in order, each from the last good one; one output row per input row")),
    "lengths_file": (("--lengths-file",), dict(metavar="FILE.csv", dest="lengths_file",
                     help="solve a path: one actuation a row, header L1_mm,...,Ln_mm "
                     "(other columns ignored), solved in order, each from the last good "
                     "one; one output row per input row")),
    "design": (("--design",), dict(metavar="FILE", help="design file (TOML); default: the "
               "built-in prototype of the paper")),
    "force": (("--force",), dict(nargs=3, type=float, metavar=("FX", "FY", "FZ"),
              help="force on the platform at its frame origin, base frame (N)")),
    "moment": (("--moment",), dict(nargs=3, type=float, metavar=("MX", "MY", "MZ"),
               help="moment on the platform, base frame (N*mm)")),
    "steps": (("--steps",), dict(type=int, help="integration steps per leg (default 20, "
              "at most 1000)")),
    "scheme": (("--scheme",), dict(choices=("rk6", "rk4"), default="rk6",
               help="integration scheme (default rk6, Butcher's sixth order)")),
    "start": (("--start",), dict(choices=("beam", "straight"), default="beam",
              help="cold start: legs bent as linear beams (default) or straight unloaded "
              "legs (the paper's zero guess)")),
    "json": (("--json",), dict(action="store_true", help="print one JSON object")),
    "out": (("--out",), dict(metavar="FIG.png", help="write a PNG figure to this file")),
    "html": (("--html",), dict(metavar="FILE.html", help="write a self-contained "
             "interactive 3-D view (mm; drag rotates, wheel zooms) to this HTML file")),
    "csv": (("--csv",), dict(metavar="FILE.csv", help="write the table (units in the "
            "column names; see README.md)")),
    "direction": (("--direction",), dict(nargs=3, type=float, required=True,
                  metavar=("FX", "FY", "FZ"), help="force direction (normalised; may be 0 "
                  "0 0 with --moment-direction)")),
    "moment_direction": (("--moment-direction",), dict(
        nargs=3, type=float, dest="moment_direction", metavar=("MX", "MY", "MZ"),
        help="moment added per unit of load (N*mm / N); with --direction 0 0 0 the load "
        "is this moment alone (torsion: --direction 0 0 0 --moment-direction 0 0 50)")),
    "max": (("--max",), dict(type=float, required=True, dest="max_load",
            help="largest load (N)")),
    "load_steps": (("--load-steps",), dict(type=int, default=40, dest="load_steps",
                   help="load steps from 0 to --max (default 40, at most 10000)")),
    "sim_lengths": (("--lengths-file",), dict(metavar="L.csv", dest="lengths_file",
                    help="leg lengths against time: header time_s,L1_mm,...,Ln_mm, times "
                    "increasing (s); linear in between, the last row held")),
    "sim_poses": (("--poses-file",), dict(metavar="P.csv", dest="poses_file",
                  help="platform target against time: header time_s,x_mm,y_mm,z_mm,rx_deg,"
                  "ry_deg,rz_deg; at every time step the lengths are the static inverse "
                  "kinematics of the target there (linear in between, the last row held)")),
}
SOLVE = ["design", "force", "moment", "steps", "scheme", "start", "json"]
LOADING = ["lengths", "direction", "moment_direction", "max", "load_steps", "design", "out",
           "json"]

#: The commands: name, help, description, epilog, options and extra arguments.
COMMANDS = [
    ("fk", "forward kinematics: leg lengths -> platform pose and leg tensions",
     "Forward kinematics: the equilibrium platform pose for given leg lengths (mm) and an "
     "optional platform load. --csv: one row per leg (length, tension, base force and "
     "moment, then the pose); with --lengths-file, one row per actuation (pose, "
     "converged, lengths, tensions, verdicts).",
     "examples:\n  pcm fk --lengths 406 406 426 406 406 426 --force 0 0 -1\n  pcm fk "
     "--design examples/buckling/snap_arch.toml --lengths 100.124922 100.124922 --force 0 "
     "0 -20 --all\n  pcm fk --lengths-file lengths.csv --csv path.csv", ["csv"] + SOLVE,
     [(("--all",), dict(action="store_true", help="search for every equilibrium of these "
       "lengths and load (many starts) and print each with its verdicts and potential "
       "energy (J), lowest energy first"))]),
    ("ik", "inverse kinematics: platform pose -> leg lengths and tensions",
     "Inverse kinematics: the leg lengths (mm) and base wrenches that hold the platform at "
     "a pose. The rotation is a rotation vector in degrees, R = exp(hat(theta)). --csv: "
     "one row per leg; with --poses, one row per pose (pose, converged, lengths, tensions, "
     "verdicts).",
     "examples:\n  pcm ik --position 0 0 400 --rotation 10 0 0\n  pcm ik --poses poses.csv "
     "--csv path.csv\n  pcm ik --design examples/designs/quad.toml --position 5 3 250 "
     "--free x y\n  pcm ik --design examples/designs/octo.toml --position 0 0 300 "
     "--fixed-length 7 300 --fixed-length 8 300",
     ["rotation", "free", "fixed_length", "csv"] + SOLVE, []),
    ("jacobian", "manipulator Jacobian J^b at the FK equilibrium of given lengths",
     "Body-frame manipulator Jacobian J^b (Murray, Li and Sastry: twist = g^-1 g_dot): rows "
     "vx, vy, vz (mm/mm, platform frame) and wx, wy, wz (deg/mm), one column per leg, from "
     "the model's implicit-function sensitivities. --csv: matrix J_body, rows vx_mm .. "
     "wz_deg, columns L1_mm .. Ln_mm.",
     "example: pcm jacobian --lengths 406 406 406 406 406 406", ["lengths", "csv"] + SOLVE, []),
    ("stiffness", "platform output stiffness at the FK equilibrium of given lengths",
     "Output stiffness of the platform, base frame: K3 (N/mm) with dF = K3 dp for a force "
     "at the platform origin, the platform free to rotate (the paper's K); K3_rotation_held "
     "with the rotation held; and the 6x6 K6 with [dF (N); dM (N*mm)] = K6 [dp (mm); dphi "
     "(deg)]. --csv: the three matrices in one table, columns x_mm .. rz_deg.",
     "example: pcm stiffness --lengths 386 386 406 426 426 406", ["lengths", "csv"] + SOLVE,
     []),
    ("workspace", "leg lengths and tensions over a 2-D slice of poses (IK grid)",
     "Inverse kinematics over a grid of poses varying two coordinates (x, y, z in mm; rx, "
     "ry, rz rotation-vector components in degrees), the others at the design's nominal "
     "pose (the prototype: x = y = rx = ry = rz = 0, z = 400 mm). Every point's "
     "convergence and verdicts are reported; --out marks flagged points.",
     "example: pcm workspace --vary x y --range -60 60 -60 60 --out xy.png",
     ["design", "free", "fixed_length", "steps", "out", "csv", "json"],
     [(("--vary",), dict(nargs=2, choices=POSE_NAMES, required=True, metavar=("A", "B"),
                         help="the two pose coordinates to vary")),
      (("--range",), dict(nargs=4, type=float, required=True, dest="ranges",
                          metavar=("A_MIN", "A_MAX", "B_MIN", "B_MAX"),
                          help="ranges of A and B (mm or degrees)")),
      (("--grid",), dict(type=int, default=9, help="points per coordinate (default 9)"))]),
    ("report", "the paper recomputed, or a design report for your own design",
     "Without --design: recompute the paper's Sections IV and V on the built-in prototype "
     "(Table I, Fig. 4, J^b, output stiffness, Fig. 5 workspace slices, Fig. 7 load "
     "sweeps) beside the paper's printed values, with the differences and a discussion, "
     "followed by the prototype's design report. With --design FILE: that design's report "
     "(its parameters, the nominal equilibrium with verdicts, stiffness and the Jacobian's "
     "conditioning, workspace maps, critical loads along -z, +-x, +-y and a torsion about "
     "+z, with their figures); a section the design does not allow says so and why. "
     "Writes DIR/report.md beside PNG figures.",
     "examples:\n  pcm report --out report\n  pcm report --design "
     "examples/designs/quad.toml --out quad-report", ["design"],
     [(("--out",), dict(metavar="DIR", required=True, help="output folder")),
      (("--grid",), dict(type=int, default=9, help="points per coordinate of the design "
                         "report's workspace maps (default 9, at least 2)")),
      (("--load-steps",), dict(type=int, default=24, dest="load_steps",
                               help="load steps of each critical-load sweep of the design "
                               "report (default 24)")),
      (("--jobs",), dict(type=int, help="worker processes that compute the workspace "
                         "slices and maps and the critical loads while the other sections "
                         "run (default: the "
                         "cores, at most 4; 1: none, and a progress bar over each map); "
                         "the report is the same"))]),
    ("load", "quasistatic load sweep at fixed leg lengths, with verdicts per step",
     "Grow a platform force F = lambda * direction (N, base frame, at the platform "
     "origin; optionally a moment lambda * MOMENT_DIRECTION, N*mm per N) from 0 to --max "
     "in --load-steps steps, the leg lengths held; each step is continued from the last "
     "(a step that cannot be is solved cold and marked a jump) and tested for elastic "
     "stability (conjugate points of each leg, platform stiffness eigenvalues); the "
     "critical load is the refined stability boundary. Prints load (N), displacement "
     "(mm), converged, stable and flags per step. With --continuation the path of "
     "equilibria is traced by pseudo-arclength continuation instead, round limit points "
     "(folds) where load stepping stops, and a snap-through's target is found.",
     "examples:\n  pcm load --lengths 406 406 426 406 406 426 --direction 0 0 -1 --max 20 "
     "--load-steps 40 --out sweep.png\n  pcm load --design examples/buckling/snap_arch.toml "
     "--lengths 100.124922 100.124922 --direction 0 0 -1 --max 60 --continuation --out "
     "snap.png", LOADING + ["csv"],
     [(("--continuation",), dict(action="store_true", help="trace the path by "
       "pseudo-arclength continuation (loads may fall after a fold and go down to -MAX)")),
      (("--max-points",), dict(type=int, default=400, dest="max_points", help="with "
       "--continuation: most points on the path (default 400)"))]),
    ("buckle", "critical load along a direction: the smallest load where the equilibrium "
     "stops being stable",
     "Critical load (N) of the platform force along DIRECTION at fixed leg lengths: a load "
     "sweep brackets it, bisection refines it (1e-4 relative); reports whether it is a "
     "bifurcation or a limit point (fold), the buckling mode (platform displacement "
     "direction, mm and deg) and the legs that buckle with their ends held; at a limit "
     "point, the equilibrium the robot snaps to. --out draws the buckling mode over the "
     "robot.", "example: pcm buckle --lengths 406 406 426 406 406 426 --direction 0 0 -1 "
     "--max 40 --out mode.png", LOADING,
     [(("--branch",), dict(metavar="FIG.png", help="at a bifurcation, trace the branch that "
       "leaves it along the buckling mode up to --max and draw it (centroid displacement, "
       "mm, against load, N); JSON key branch"))]),
    ("render", "draw the robot at given lengths (FK) or a given pose (IK) to a PNG or an "
     "interactive HTML page",
     "A 3-D view (mm) of the rods, base and platform plates and leg numbers at the forward "
     "kinematics equilibrium of --lengths (mm) or the inverse kinematics solution at "
     "--position (mm) / --rotation (rotation vector, degrees); rods can be coloured by "
     "axial force (N) or bending moment (N*mm). --out writes a PNG, --html a self-contained "
     "page (no network) that rotates in a browser; give one or both.",
     "examples:\n  pcm render --lengths 386 386 406 426 426 406 --out bend.png --color-by "
     "axial\n  pcm render --position 0 0 400 --rotation 10 0 0 --out tilt.png\n  pcm render "
     "--position 0 0 400 --rotation 10 0 0 --html tilt.html --color-by moment",
     ["rotation", "free", "fixed_length", "out", "html"] + SOLVE,
     [(("--color-by",), dict(choices=("axial", "moment"), dest="color_by",
       help="colour the rods by axial force (N) or bending moment (N*mm)"))]),
]


COMMANDS += [
    ("modes", "natural frequencies and mode shapes about the FK equilibrium of given "
     "lengths",
     "Natural vibrations of the robot linearised about the forward kinematics equilibrium "
     "of --lengths (mm) and the optional platform load: the rods with their inertia "
     "(density_kg_m3), the platform with its mass and inertia_kg_m2. Prints the --count "
     "lowest frequencies (Hz, ascending; a repeated one once per mode) and each mode's "
     "platform motion (mm and deg for a largest displacement of 1 mm). --out draws every "
     "mode's shape; --csv writes one row per mode.",
     "examples:\n  pcm modes --design examples/dynamics/till_dynamics.toml --lengths "
     "504.238 504.238 504.238 504.238 504.238 504.238 --out modes.png\n  pcm modes "
     "--lengths 406 406 406 406 406 406 --count 3 --json",
     ["lengths", "design", "force", "moment", "steps", "out", "csv", "json"],
     [(("--count",), dict(type=int, default=6, help="how many modes (default 6, at most "
                          "24)"))]),
    ("simulate", "simulate the robot moving: leg lengths or a platform target against "
     "time, rods with inertia and damping",
     "Dynamics (Till, Aloi and Rucker, IJRR 2019): Cosserat rods with inertia (rod "
     "density_kg_m3), Kelvin-Voigt damping (viscosity_Pa_s) and air drag "
     "(drag_coefficient), the platform a rigid "
     "body (mass_kg, inertia_kg_m2), BDF-alpha time steps of --dt seconds, each a rod "
     "boundary-value problem solved by shooting. Starts at rest at the static equilibrium "
     "of the first input. Prints a summary; --json gives times_s, position_mm, "
     "rotation_deg, lengths_mm, tensions_N, energy_J and the flags of every frame; --csv "
     "one row per frame; --out plots the platform position and the tensions against "
     "time; --html writes an animation with a time slider. A step that does not converge "
     "stops the run: what was computed is kept and written, exit code 1.",
     "examples:\n  pcm simulate --design examples/dynamics/till_dynamics.toml --poses-file "
     "examples/dynamics/move_x.csv --dt 0.008333333 --out move.png --html move.html\n"
     "  pcm simulate --lengths-file lengths.csv --dt 0.005 --force-file push.csv --json",
     ["design", "out", "html", "csv", "json"],
     [(("--dt",), dict(type=float, required=True, help="time step (s)")),
      (("--duration",), dict(type=float, help="simulated time (s); default: the last time "
                             "of the input file")),
      (("--force-file",), dict(metavar="F.csv", dest="force_file", help="platform load "
       "against time, at the platform origin, base frame: header time_s,fx_N,fy_N,fz_N,"
       "mx_Nmm,my_Nmm,mz_Nmm (linear in between, the last row held); default none")),
      (("--alpha",), dict(type=float, default=-0.2, help="BDF-alpha parameter in [-0.5, "
                          "0]: -0.5 trapezoidal (keeps energy), 0 BDF2 (damps the "
                          "unresolved frequencies); default -0.2")),
      (("--steps",), dict(type=int, help="RK4 steps per rod (even; default: enough for the "
                          "time step, at least 32)"))]),
]

COMMANDS += [
    ("serve", "a live view in the browser: drive the pose or the lengths, watch the robot "
     "answer",
     "Serve a local web page (http://HOST:PORT/) that shows the robot in 3-D and drives "
     "it: drag the target sphere or move the pose sliders (inverse kinematics, 6-leg "
     "designs), move the leg-length sliders (forward kinematics), add a platform force, "
     "or load a CSV of lengths or poses against time and play its simulation. Every move "
     "is answered by a warm-started solve: rods, lengths (mm), tensions (N), verdicts "
     "and the Jacobian's condition number; a target that is unreachable or flagged "
     "(unstable, inadmissible, a distant branch) is shown as such and the robot stays at "
     "its last good state. Each browser tab has its own session. Binds to 127.0.0.1 "
     "unless --host is given; Ctrl-C stops it.",
     "examples:\n  pcm serve\n  pcm serve --design examples/designs/tripod.toml --port 8123"
     "\nthen open the address it prints (http://127.0.0.1:8000/ by default)",
     ["design"],
     [(("--host",), dict(default="127.0.0.1", help="address to listen on (default "
                         "127.0.0.1: this machine only)")),
      (("--port",), dict(type=int, default=8000, help="TCP port (default 8000; 0: any "
                         "free port, printed)"))]),
]

#: Commands that take exactly one of two inputs (their COMMANDS entry lists neither).
EITHER = {"render": ("lengths", "position"), "fk": ("lengths", "lengths_file"),
          "ik": ("position", "poses"), "simulate": ("sim_lengths", "sim_poses")}


def _add(p: argparse.ArgumentParser, names: list, extra: list) -> None:
    for name in names:
        flags, kw = OPTIONS[name]
        p.add_argument(*flags, **kw)
    for flags, kw in extra:
        p.add_argument(*flags, **kw)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command (its --help texts carry the units, an
    example, the verdicts and the exit codes)."""
    parser = _Parser(prog="pcm", description="Statics of parallel continuum manipulators "
                     "(Cosserat-rod legs, shooting). Units: mm, degrees, N, N*mm.")
    parser.add_argument("--version", action=_Version,
                        help="show pcm's version and which compiled kernels it runs")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    raw = argparse.RawDescriptionHelpFormatter
    for name, help_, description, epilog, names, extra in COMMANDS:
        p = sub.add_parser(name, help=help_, description=description, epilog=epilog,
                           formatter_class=raw)
        if name in EITHER:  # one of two inputs
            where = p.add_mutually_exclusive_group(required=True)
            for option in EITHER[name]:
                flags, kw = OPTIONS[option]
                where.add_argument(*flags, **dict(kw, required=False))
        _add(p, names, extra)
    dsg = sub.add_parser(
        "design", help="check a design file (derived quantities, neutral pose) or draw it",
        description="Work on a design file (TOML, see README.md): 'check' validates it and "
        "prints derived quantities and the neutral pose, 'show' draws it.",
        epilog="examples:\n  pcm design check examples/designs/tripod.toml\n"
        "  pcm design show examples/designs/tripod.toml --out tripod.png", formatter_class=raw)
    act = dsg.add_subparsers(dest="action", required=True, parser_class=_Parser,
                             metavar="ACTION")
    chk = act.add_parser(
        "check", help="validate FILE; print derived quantities and the neutral pose",
        description="Load and validate a design file, then print per leg EA and GA (N), EI "
        "and GJ (N*mm^2), the radius of gyration (mm) and slenderness (nominal length / "
        "radius of gyration), the platform mass (kg), weight (N) and gravity (m/s^2); with a "
        "[nominal] section, inverse kinematics at the nominal pose and forward kinematics at "
        "the nominal lengths: lengths (mm), tensions (N), pose (mm, degrees), verdicts. "
        "For designs with n < 6 legs: the sets of 6 - n pose coordinates inverse kinematics "
        "can leave free (the prescribed ones well controlled by the lengths at the nominal "
        "configuration, condition number below 1e4), and the one 'pcm ik' uses by default.",
        epilog="example: pcm design check examples/designs/tripod.toml --json",
        formatter_class=raw)
    shw = act.add_parser(
        "show", help="draw the FK equilibrium of FILE at given lengths to a PNG or an "
        "interactive HTML page",
        description="Forward kinematics at the given leg lengths (mm; default: the "
        "design's [nominal] lengths_mm) and a 3-D view of the rods and plates (mm) written "
        "to a PNG file (--out) and/or a self-contained HTML page that rotates in a browser "
        "(--html).",
        epilog="examples:\n  pcm design show examples/designs/miniature.toml --out mini.png "
        "--lengths 25 25 25.5 25.5 25 25\n"
        "  pcm design show examples/designs/tripod.toml --html tripod.html", formatter_class=raw)
    for p in (chk, shw):
        p.add_argument("file", metavar="FILE", help="design file (TOML; mm, degrees, GPa)")
    _add(chk, ["json"], [])
    _add(shw, ["out", "html", "json"], [(("--lengths",), dict(
        OPTIONS["lengths"][1], required=False,
        help="leg lengths, legs 1..n (mm); default: [nominal] lengths_mm"))])
    _add_verdicts_help(sub)
    # Removed in 0.2.0 (CHANGELOG.md); kept for a release so that scripts get a reason.
    dmn = sub.add_parser("daemon", help="removed in 0.2.0: every command runs in its own "
                         "process (about 0.2 s with the compiled kernels)")
    dmn.add_argument("rest", nargs=argparse.REMAINDER)
    return parser


def _add_verdicts_help(sub) -> None:
    """Append the verdicts and exit codes to every sub-command's --help."""
    for p in sub.choices.values():
        nested = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if nested:
            _add_verdicts_help(nested[0])
        p.epilog = (p.epilog or "") + VERDICTS_HELP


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


#: The version of each command's JSON object, by schema name (its ``schema`` key reads
#: ``pcm.NAME/VERSION``; docs/json.md lists each one's keys and
#: tests/test_json_schema.py pins them). A key removed or renamed, or a value whose
#: meaning or type changes, raises the version; the old key stays for a release
#: (CHANGELOG.md). Added keys keep it.
JSON_SCHEMAS = {"ik": 1, "ik.path": 1, "fk": 1, "fk.path": 1, "fk.all": 1, "jacobian": 1,
                "stiffness": 1, "workspace": 1, "load": 1, "buckle": 1, "render": 1,
                "modes": 1, "simulate": 1, "design.check": 1, "design.show": 1}


def schema_of(args, variant: str | None = None) -> str:
    """The ``schema`` value of this command's JSON (``variant``: ``path`` or ``all``)."""
    name = args.command + (f".{args.action}" if args.command == "design" else "") + \
        (f".{variant}" if variant else "")
    return f"pcm.{name}/{JSON_SCHEMAS[name]}"


def _print(args, out: dict, text: str, written: dict, variant: str | None = None) -> None:
    """The command's JSON (its schema first, then the files written) or its text."""
    if args.json:
        print(json_text({"schema": schema_of(args, variant), **out, **written}))
    else:
        print(text + "".join(f"\n{key}: {path}" for key, path in written.items()))


def _lengths_m(lengths, design) -> np.ndarray:
    """--lengths (mm) as metres; one value per leg (the library checks the values)."""
    if len(lengths) != design.n_legs:
        raise BadInput(f"--lengths: the design {design.name!r} has {design.n_legs} legs, "
                       f"got {len(lengths)} lengths")
    _metres_hint("--lengths", lengths, design)
    return np.array(lengths, dtype=float) * 1e-3


def _metres_hint(flag: str, values_mm, design) -> None:
    """A hint on stderr when values given in mm look like metres: all below 1 mm while
    1000 times them is at least a tenth of the design's plate radius (which is over 1 mm)."""
    size_mm = 1e3 * max(np.linalg.norm(design.base_points, axis=1).max(),
                        np.linalg.norm(design.platform_points, axis=1).max())
    big = float(np.max(np.abs(values_mm)))
    if size_mm > 1.0 and 0.0 < big < 1.0 and 1e3 * big >= 0.1 * size_mm:
        shown = " ".join(f"{v * 1e3:g}" for v in values_mm)
        print(f"pcm: hint: {flag} is in mm, and these values look like metres for a design "
              f"of {size_mm:.3g} mm plate radius: did you mean {flag} {shown}?",
              file=sys.stderr)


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
    _metres_hint("--position", args.position, design)
    return inverse(design, np.array(args.position) * 1e-3, np.radians(args.rotation),
                   free=_ik_free(args, design), lengths=_fixed_lengths(args, design), **kw)


def _ik_free(args, design) -> tuple[str, ...]:
    """--free, checked against the design (default: designinfo.ik_free); a set that the
    lengths control poorly at the nominal configuration is warned about."""
    n, free = design.n_legs, tuple(args.free)
    if n >= 6:
        if free:
            raise BadInput(f"--free: the design {design.name!r} has {n} legs, so inverse "
                           f"kinematics prescribes all six pose coordinates; --free is for "
                           f"designs with fewer than 6 legs")
        return ()
    from . import designinfo                   # (its analyses import scipy: only here)
    if not free:
        return designinfo.ik_free(design)
    sets = designinfo.free_sets(design)
    valid = "; ".join(" ".join(f["free"]) for f in sets if f["valid"]) or "none found"
    if len(set(free)) != 6 - n:
        raise BadInput(f"--free: the {n}-leg design {design.name!r} leaves exactly {6 - n} "
                       f"pose coordinates free, got {' '.join(free)} (sets the lengths "
                       f"control: {valid})")
    for f in sets:
        if set(f["free"]) == set(free) and not f["valid"]:
            print(f"pcm: warning: --free {' '.join(free)}: the lengths control the other "
                  f"pose coordinates poorly at the nominal configuration (condition number "
                  f"{f['condition']:.2g}); the answer may lie far from the pose asked; sets "
                  f"the lengths control: {valid}", file=sys.stderr)
    return free


def _fixed_lengths(args, design) -> dict | None:
    """--fixed-length LEG MM, checked against the design: {leg: length (m)}."""
    n, given = design.n_legs, args.fixed_length or []
    if n <= 6:
        if given:
            raise BadInput(f"--fixed-length: the design {design.name!r} has {n} legs, so "
                           f"inverse kinematics finds every length; --fixed-length is for "
                           f"designs with more than 6 legs")
        return None
    out = {}
    for leg, mm in given:
        if leg != int(leg) or not 1 <= leg <= n:
            raise BadInput(f"--fixed-length: legs are numbered 1..{n}, got {leg:g}")
        if int(leg) in out:
            raise BadInput(f"--fixed-length: leg {int(leg)} given twice")
        if not (np.isfinite(mm) and mm > 0):
            raise BadInput(f"--fixed-length: leg {int(leg)} length must be > 0 mm, got {mm:g}")
        out[int(leg)] = mm * 1e-3
    if len(out) != n - 6:
        raise BadInput(f"--fixed-length: the {n}-leg design {design.name!r} is redundantly "
                       f"actuated: give {n - 6} --fixed-length LEG MM (legs numbered 1..{n}; "
                       f"the others are found), got {len(out)}")
    return out


def _path(args, design) -> int:
    """fk --lengths-file, ik --poses: a path solved in order (pcm.analysis.sweep.solve_path)."""
    from ..io import POSE_COLUMNS, read_csv
    from ..analysis.sweep import solve_path
    _check_steps(args.steps)
    _output_folders_exist(args, ("--csv",))
    kw = dict(force=args.force, moment=None if args.moment is None
              else np.array(args.moment) * 1e-3,
              options=SolveOptions(start=args.start, steps=args.steps, scheme=args.scheme),
              progress=Progress(not args.json, label=f"{args.command}: path points"))
    try:
        if args.command == "ik":
            rows = read_csv(args.poses, POSE_COLUMNS)
            _metres_hint("--poses", rows[:, :3].ravel(), design)
            poses = np.c_[rows[:, :3] * 1e-3, np.radians(rows[:, 3:])]
            res = solve_path(design, poses=poses, free=_ik_free(args, design),
                             fixed_lengths=_fixed_lengths(args, design), **kw)
        else:
            rows = read_csv(args.lengths_file, [f"L{i + 1}_mm" for i in range(design.n_legs)])
            _metres_hint("--lengths-file", rows.ravel(), design)
            res = solve_path(design, lengths=rows * 1e-3, **kw)
    except OSError as e:
        flag = "--poses" if args.command == "ik" else "--lengths-file"
        raise BadInput(f"{flag}: cannot read {e.filename} ({e.strerror or e})") from None
    written = _writing("--csv", args.csv, res.to_csv) if args.csv else {}
    _print(args, res.to_dict(), res.text(f"{design.name}: {args.command} path"), written,
           "path")
    if res.n_failed:
        bad = ", ".join(str(i + 1) for i in np.flatnonzero(~res.converged)[:20])
        print(f"pcm: {res.n_failed} of {res.converged.size} rows did not converge (rows "
              f"{bad}{', ...' if res.n_failed > 20 else ''}; marked in the output, the path "
              f"went on from the last good row)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if res.n_flagged else EXIT_OK


def _solution(args, design) -> int:
    """fk, ik, jacobian, stiffness, render: a solve, and what the command adds to it."""
    if getattr(args, "poses", None) or getattr(args, "lengths_file", None):
        return _path(args, design)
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
    if args.command in ("jacobian", "stiffness"):
        from ..analysis import sensitivity
        result = (sensitivity.manipulator_jacobian if args.command == "jacobian"
                  else sensitivity.stiffness)(sol)
        out.update(result.to_dict())
        text += "\n\n" + result.text()
    if args.command == "render":
        written = _views(args, sol, f"{design.name}: {sol.kind}", color_by=args.color_by)
    if getattr(args, "csv", None) is not None:
        written |= _writing("--csv", args.csv, (result or sol).to_csv)
    _print(args, out, text, written)
    return _exit_code(sol)


def _all_equilibria(args, design) -> int:
    """``pcm fk --all``: the equilibria :func:`pcm.analysis.equilibria.equilibria` finds;
    exit 0 when one of them is stable, admissible and on the reference's branch."""
    from ..analysis.equilibria import equilibria, equilibria_text
    if args.start != "beam" or args.scheme != "rk6" or args.csv:
        raise BadInput("--all: takes the default --start and --scheme, and no --csv")
    _check_steps(args.steps)
    eqs = equilibria(design, _lengths_m(args.lengths, design), force=args.force,
                     moment=None if args.moment is None else np.array(args.moment) * 1e-3,
                     steps=args.steps)
    _print(args, {"equilibria": [e.to_dict() for e in eqs]},
           equilibria_text(eqs, design.name), {}, "all")
    return EXIT_OK if any(not e.solution.flags for e in eqs) else EXIT_FLAGGED


def _check_load_steps(args) -> None:
    if not 1 <= args.load_steps <= 10_000:
        raise BadInput(f"--load-steps: expected 1..10000, got {args.load_steps}")


def _report(args) -> int:
    from .report import build_report
    if args.grid < 2:
        raise BadInput(f"--grid: expected at least 2, got {args.grid}")
    _check_load_steps(args)
    if args.jobs is not None and args.jobs < 1:
        raise BadInput(f"--jobs: expected at least 1, got {args.jobs}")
    jobs = "auto" if args.jobs is None else args.jobs
    design = None if args.design is None else load_design(args.design)
    print(f"report: {build_report(args.out, design, True, args.grid, args.load_steps, jobs)}")
    return EXIT_OK


def _loading(args, design) -> int:
    """load (a sweep and its critical load, or --continuation) and buckle."""
    from ..analysis.continuation import continuation, load_directions
    from ..analysis.loading import critical_load, load_sweep
    _output_folders_exist(args, [f for f in ("--out", "--csv", "--branch")
                                 if hasattr(args, f[2:])])
    L = _lengths_m(args.lengths, design)
    _check_load_steps(args)
    d, mdir = load_directions(args.direction, None if args.moment_direction is None
                              else np.array(args.moment_direction) * 1e-3, "--direction")
    title = f"{design.name}: load along {np.round(d, 3).tolist()}"
    written = {}
    if args.command == "buckle":
        return _buckle(args, design, L, d, mdir)
    from . import plot
    if args.continuation:
        if not 2 <= args.max_points <= 100_000:
            raise BadInput(f"--max-points: expected 2..100000, got {args.max_points}")
        bar = Progress(not args.json)
        br = continuation(design, L, d, args.max_load, moment_direction=mdir,
                          max_points=args.max_points,
                          progress=lambda i, k: bar.count(i, k, "load: path points"))
        bar.count(br.loads.size, br.loads.size, "load: path points")
        out, result = br.to_dict(), br
        if args.out:
            written |= _figure("--out", args.out, plot.figure_branch(br, title=title))
        text = br.text(f"{design.name}: path of equilibria")
        flagged, failed = any(p["flags"] for p in out["points"]), False
    else:
        bar = Progress(not args.json)
        sw = load_sweep(design, L, d, args.max_load, args.load_steps, mdir,
                        progress=lambda i, k: bar.count(i, k, "load: steps"))
        c = critical_load(design, L, d, args.max_load, moment_direction=mdir, sweep=sw)
        crit = c.to_dict()["critical_load_N"]
        out, result = dict(sw.to_dict(), critical_load_N=crit, critical_kind=c.kind), sw
        if args.out:
            written |= _figure("--out", args.out, plot.figure_load_sweep(
                sw.loads, sw.displacement * 1e3, sw.converged, stable=sw.stable, jump=sw.jump,
                critical_N=crit, title=title,
                inadmissible=[s.admissible is False for s in sw.solutions]))
        text = sw.text(f"{design.name}: load sweep") + (
            f"\nstable up to {args.max_load:g} N" if crit is None else
            f"\ncritical load {crit:.4f} N ({c.kind}): the stability boundary of the branch "
            f"followed from zero load")
        flagged = any(r["flags"] or r["jump"] for r in out["steps"])
        failed = not sw.converged.all()
    if args.csv:
        written |= _writing("--csv", args.csv, result.to_csv)
    _print(args, out, text, written)
    return EXIT_NOT_CONVERGED if failed else (EXIT_FLAGGED if flagged else EXIT_OK)


def _buckle(args, design, L, d, mdir) -> int:
    from ..analysis.loading import critical_load
    c = critical_load(design, L, d, args.max_load, args.load_steps, moment_direction=mdir,
                      progress=Progress(not args.json, label="buckle: steps"))
    out = dict(c.to_dict(), branch=None, max_load_N=args.max_load)
    text, written = c.text(f"{design.name}: "), {}
    if args.out and c.solution is not None:
        from . import plot
        from ..analysis.stability import buckling_mode
        leg = c.legs_buckled[0] if c.legs_buckled else None
        written |= _figure("--out", args.out, plot.figure_mode(
            buckling_mode(c.solution, leg),
            title=f"{design.name}: buckling mode at {c.critical_load:.4g} N ({c.kind})"))
    if args.branch and c.kind == "bifurcation":
        from . import plot
        from ..analysis.continuation import switch_branch
        br = switch_branch(design, L, d, c.solution, args.max_load,
                           leg=c.legs_buckled[0] if c.legs_buckled else None,
                           moment_direction=mdir, max_points=60)
        written |= _figure("--branch", args.branch, plot.figure_branch(
            br, title=f"{design.name}: the branch leaving the bifurcation at "
                      f"{c.critical_load:.4g} N"))
        out["branch"] = br.to_dict()
        text += "\n" + br.text("  bifurcating branch")
    elif args.branch:
        print(f"pcm: --branch: the critical point is a {c.kind}, not a bifurcation; no "
              f"branch drawn", file=sys.stderr)
    _print(args, out, text, written)
    return EXIT_OK


def _workspace(args, design) -> int:
    from ..analysis.workspace import workspace_slice
    from ..io import POSE_UNITS
    a0, a1, b0, b1 = args.ranges
    if args.grid < 2 or args.grid > 201:
        raise BadInput(f"--grid: expected 2..201 points, got {args.grid}")
    _check_steps(args.steps)
    fa, fb = (POSE_UNITS[v][1] for v in args.vary)
    free = _ik_free(args, design)
    if set(free) & set(args.vary):
        raise BadInput(f"--vary: {' '.join(args.vary)}: inverse kinematics of the "
                       f"{design.n_legs}-leg design leaves {' '.join(free)} free; vary "
                       f"prescribed coordinates (or choose another --free set)")
    ws = workspace_slice(design, tuple(args.vary), (a0 / fa, a1 / fa), (b0 / fb, b1 / fb),
                         args.grid, steps=args.steps, free=free,
                         fixed_lengths=_fixed_lengths(args, design),
                         progress=Progress(not args.json, label="workspace: points"))
    written = {}
    if args.out:
        from . import plot
        written |= _figure("--out", args.out, plot.figure_workspace(ws))
    if args.csv is not None:
        written |= _writing("--csv", args.csv, ws.to_csv)
    _print(args, ws.to_dict(), ws.text(), written)
    if ws.n_failed:
        print(f"pcm: {ws.n_failed} of {ws.converged.size} points did not converge "
              f"(marked in the output)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if ws.n_flagged else EXIT_OK


def _modes(args, design) -> int:
    """``pcm modes``: the FK equilibrium, then its natural vibrations."""
    from ..solver.modes import modes
    if not 1 <= args.count <= 24:
        raise BadInput(f"--count: expected 1..24, got {args.count}")
    _check_steps(args.steps)
    _output_folders_exist(args, ("--out", "--csv"))
    sol = forward(design, _lengths_m(args.lengths, design), force=args.force,
                  moment=None if args.moment is None else np.array(args.moment) * 1e-3,
                  steps=args.steps)
    if not sol.converged:
        _print(args, sol.to_dict(), sol.table(), {})
        print(f"pcm: {sol.message}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    m = modes(sol, count=args.count)
    out = dict(m.to_dict(), equilibrium=sol.to_dict())
    from ..io import POSE_COLUMNS, write_csv
    rows = [[k + 1, f, *p] for k, (f, p) in enumerate(zip(m.frequencies_Hz,
                                                         out["platform_mode_mm_deg"]))]
    text = "\n".join([f"{design.name}: natural modes about the FK equilibrium "
                       f"({sol.verdict})", "  mode  frequency (Hz)   platform motion "
                       "[x y z mm, rx ry rz deg] per mm of largest displacement"]
                      + [f"  {r[0]:4d}  {r[1]:14.5g}   "
                         + " ".join(f"{v:8.4f}" for v in r[2:]) for r in rows])
    written = {}
    if args.out:
        from . import plot
        amp = 0.1 * float(np.mean(sol.lengths))
        fig = plot.figure_vibration_modes([m.displaced(k, amp) for k in range(len(rows))],
                                          m.frequencies_Hz, amp * 1e3)
        written |= _figure("--out", args.out, fig)
    if args.csv:
        head = ["mode", "frequency_Hz"] + [f"d{c}" for c in POSE_COLUMNS]
        written |= _writing("--csv", args.csv, lambda p: write_csv(p, head, rows))
    _print(args, out, text, written)
    return _exit_code(sol)


def _simulate(args, design) -> int:
    """``pcm simulate``: read the inputs, simulate, write what was asked."""
    from ..solver import dynamics
    from ..io import POSE_COLUMNS, read_csv
    _output_folders_exist(args, ("--out", "--html", "--csv"))
    if args.steps is not None and not (2 <= args.steps <= MAX_STEPS and args.steps % 2 == 0):
        raise BadInput(f"--steps: must be even, 2..{MAX_STEPS}, got {args.steps}")
    n = design.n_legs

    def table(flag, path, columns, scale):
        try:
            rows = read_csv(path, ["time_s"] + columns)
        except OSError as e:
            raise BadInput(f"{flag}: cannot read {path} ({e.strerror or e})") from None
        return dynamics.Table(rows[:, 0], rows[:, 1:] * scale)

    progress = Progress(not args.json, label="simulate: time steps")
    if args.lengths_file:
        lengths = table("--lengths-file", args.lengths_file,
                        [f"L{i + 1}_mm" for i in range(n)], 1e-3)
    else:
        from ..analysis.motion import lengths_for_poses
        poses = table("--poses-file", args.poses_file, POSE_COLUMNS,
                      np.r_[np.full(3, 1e-3), np.full(3, np.pi / 180)])
        lengths = lengths_for_poses(design, poses, args.dt, args.duration,
                                    progress=Progress(not args.json,
                                                      label="simulate: IK of the target"))
    load = None
    if args.force_file:
        load = table("--force-file", args.force_file,
                     ["fx_N", "fy_N", "fz_N", "mx_Nmm", "my_Nmm", "mz_Nmm"],
                     np.r_[np.ones(3), np.full(3, 1e-3)])
    sim = dynamics.simulate(design, lengths, args.dt, args.duration, load=load,
                            alpha=args.alpha, steps=args.steps, progress=progress)
    written = {}
    if args.out:
        from . import plot
        written |= _figure("--out", args.out, plot.figure_simulation(sim))
    if args.html:
        from .html_view import write_animation
        written |= _writing("--html", args.html, lambda p: write_animation(sim, p))
    if args.csv:
        written |= _writing("--csv", args.csv, sim.to_csv)
    _print(args, sim.to_dict(), sim.text(), written)
    if not sim.completed:
        print(f"pcm: {sim.message}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_FLAGGED if any(sim.flags) else EXIT_OK


def _serve(args, design) -> int:
    """``pcm serve``: the live view until Ctrl-C."""
    from . import serve
    if not 0 <= args.port <= 65535:
        raise BadInput(f"--port: expected 0..65535, got {args.port}")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"pcm serve: listening on {args.host}: whoever reaches this machine can use "
              f"the page", file=sys.stderr)
    try:
        return serve.run(design, host=args.host, port=args.port)
    except OSError as e:
        raise BadInput(f"--host/--port: cannot listen on {args.host}:{args.port} "
                       f"({e.strerror or e})") from None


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
    if args.command == "daemon":
        raise BadInput("'pcm daemon' was removed in pcm 0.2.0: there is no resident "
                       "process; every command runs in its own process, about 0.2 s with "
                       "the compiled kernels (see CHANGELOG.md)")
    if args.command == "design":
        return _design(args)
    if args.command == "report":
        return _report(args)
    design = load_design(args.design)
    if args.command == "workspace":
        return _workspace(args, design)
    if args.command in ("load", "buckle"):
        return _loading(args, design)
    if args.command == "modes":
        return _modes(args, design)
    if args.command == "simulate":
        return _simulate(args, design)
    if args.command == "serve":
        return _serve(args, design)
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
    except (BadInput, DesignError, ValueError, MissingExtra) as e:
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
