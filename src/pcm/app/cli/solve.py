"""``pcm fk``, ``ik``, ``jacobian``, ``stiffness``, ``render``: a solve (or a path of them,
``--lengths-file`` / ``--poses``; every equilibrium, ``fk --all``) and what the command
adds to it."""

from __future__ import annotations

from ...analysis.freesets import ik_free
from ...io import POSE_COLUMNS, files, length_columns, not_converged, read_csv, units
from ...io.progress import Progress
from ...model.design import load_design
from ...solver.results import SolveOptions
from ...solver.statics import forward, inverse
from . import BadInput, done, output_folders_exist, views


def run(args) -> int:
    design = load_design(args.design)
    load = dict(force=args.force, moment=units.moment_from_Nmm(args.moment))
    if getattr(args, "poses", None) or getattr(args, "lengths_file", None):
        return _path(args, design, load)
    if args.command == "render":
        views(args, None, "")
    if args.command == "fk" and args.all:
        from ...analysis.equilibria import equilibria, equilibria_text
        if args.start != "beam" or args.scheme != "rk6" or args.csv:
            raise BadInput("--all: takes the default --start and --scheme, and no --csv")
        eqs = equilibria(design, units.lengths_from_mm(args.lengths, design), **load,
                         steps=args.steps)
        return done(args, {"equilibria": [e.to_dict() for e in eqs]},   # 0: one is good
                    equilibria_text(eqs, design.name), {}, "all",
                    flagged=all(e.solution.flags for e in eqs))
    kw = dict(load, steps=args.steps, start=args.start, scheme=args.scheme)
    if getattr(args, "lengths", None) is not None:
        sol = forward(design, units.lengths_from_mm(args.lengths, design), **kw)
    else:
        free, fixed = ik_free(design, args.free), units.fixed_lengths_from_mm(args.fixed_length)
        sol = inverse(design, units.position_from_mm(args.position, design),
                      units.rad_from_deg(args.rotation), free=free, lengths=fixed, **kw)
    out, text, to_csv = sol.to_dict(), sol.table(), sol.to_csv
    if sol.converged and args.command in ("jacobian", "stiffness"):
        from ...analysis import sensitivity
        result = (sensitivity.manipulator_jacobian if args.command == "jacobian"
                  else sensitivity.stiffness)(sol)
        out.update(result.to_dict())
        text, to_csv = text + "\n\n" + result.text(), result.to_csv
    files_ = dict(views(args, sol, f"{design.name}: {sol.kind}", args.color_by)
                  if args.command == "render" else {}, csv=to_csv)
    return done(args, out, text, files_ if sol.converged else {}, sol=sol)


def _path(args, design, load) -> int:
    """fk --lengths-file, ik --poses: a path solved in order (pcm.analysis.sweep.solve_path)."""
    from ...analysis.sweep import solve_path
    output_folders_exist(args, ("csv",))
    opts = SolveOptions(start=args.start, steps=args.steps, scheme=args.scheme)
    bar = Progress(not args.json, label=f"{args.command}: path points")
    if args.command == "ik":
        rows = files.reading("poses", lambda: read_csv(args.poses, POSE_COLUMNS))
        free, fixed = ik_free(design, args.free), units.fixed_lengths_from_mm(args.fixed_length)
        res = solve_path(design, poses=units.poses_from_mm_deg(rows, design), free=free,
                         fixed_lengths=fixed, **load, options=opts, progress=bar)
    else:
        rows = files.reading("lengths_file", lambda: read_csv(
            args.lengths_file, length_columns(design.n_legs)))
        res = solve_path(design, lengths=units.lengths_from_mm(rows, design, "lengths_file"),
                         **load, options=opts, progress=bar)
    failed = not_converged(res.converged, "rows", True, "the path went on from the last good row")
    return done(args, res.to_dict(), res.text(f"{design.name}: {args.command} path"),
                {"csv": res.to_csv}, "path", failed=failed, flagged=bool(res.n_flagged))
