"""The ``pcm`` command: a thin layer over the library.

The CLI speaks mm, degrees, N and N*mm (the library speaks SI). Exit codes: 0 converged,
1 a solve did not converge (the message gives the residual), 2 bad input (one line on
stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .design import DesignError, load_design
from .statics import POSE_NAMES, Solution, forward, inverse

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Input the CLI refuses; printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"pcm: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", metavar="FILE", help="design file (TOML); default: the "
                   "built-in prototype of the paper")
    p.add_argument("--force", nargs=3, type=float, metavar=("FX", "FY", "FZ"),
                   help="force on the platform at its frame origin, base frame (N)")
    p.add_argument("--moment", nargs=3, type=float, metavar=("MX", "MY", "MZ"),
                   help="moment on the platform, base frame (N*mm)")
    p.add_argument("--steps", type=int, help="RK4 steps per leg (default 40)")
    p.add_argument("--start", choices=("beam", "straight"), default="beam",
                   help="cold start: legs bent as linear beams (default) or straight "
                   "unloaded legs (the paper's zero guess)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of "
                   "a table")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pcm", description="Statics of parallel continuum manipulators "
                     "(Cosserat-rod legs, shooting). Units: mm, degrees, N, N*mm.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fk = sub.add_parser(
        "fk", help="forward kinematics: leg lengths -> platform pose and leg tensions",
        description="Forward kinematics: the equilibrium platform pose for given leg "
        "lengths (mm) and an optional platform load.",
        epilog="example: pcm fk --lengths 406 406 426 406 406 426 --force 0 0 -1",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    fk.add_argument("--lengths", nargs="+", type=float, required=True, metavar="L",
                    help="leg lengths between base holes and platform, legs 1..n (mm)")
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
    for p in (jac, stf):
        p.add_argument("--lengths", nargs="+", type=float, required=True, metavar="L",
                       help="leg lengths, legs 1..n (mm)")
        _common(p)
    return parser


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
    }


def _table(sol: Solution) -> str:
    rows = [f"{sol.design.name}: {sol.message}", "",
            f"platform position (mm):        {_fmt(sol.position * 1e3)}",
            f"platform rotation vector (deg): {_fmt(np.degrees(sol.rotvec))}", "",
            " leg   length (mm)   tension (N)   base force (N)"]
    for i in range(sol.design.n_legs):
        rows.append(f"{i + 1:4d} {sol.lengths[i] * 1e3:13.6f} {sol.tensions[i]:13.6f}   "
                    f"{_fmt(sol.base_force[i])}")
    return "\n".join(rows)


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.6f}" for x in v) + "]"


def _run(args) -> int:
    design = load_design(args.design)
    n = design.n_legs
    force = None if args.force is None else np.array(args.force)
    moment = None if args.moment is None else np.array(args.moment) * 1e-3
    for name, v in (("--force", force), ("--moment", moment)):
        if v is not None and not np.all(np.isfinite(v)):
            raise BadInput(f"{name}: values must be finite, got {v.tolist()}")
    if args.steps is not None and args.steps < 1:
        raise BadInput(f"--steps: must be >= 1, got {args.steps}")
    kw = dict(force=force, moment=moment, steps=args.steps, start=args.start)
    if args.command in ("fk", "jacobian", "stiffness"):
        L = np.array(args.lengths)
        if L.size != n:
            raise BadInput(f"--lengths: the design {design.name!r} has {n} legs, got "
                           f"{L.size} lengths")
        if not np.all(np.isfinite(L)) or np.any(L <= 0):
            raise BadInput(f"--lengths: lengths must be finite and > 0 mm, got {L.tolist()}")
        sol = forward(design, L * 1e-3, **kw)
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
    if args.command == "jacobian":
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
    print(json.dumps(out, indent=2) if args.json else text)
    return EXIT_OK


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
    except (BadInput, DesignError, ValueError) as e:
        print(f"pcm: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # the reader (e.g. `| head`) went away: not an error of ours
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
