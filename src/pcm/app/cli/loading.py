"""``pcm load`` (a load sweep and its critical load, or ``--continuation``'s path) and
``pcm buckle`` (the critical load, its mode, and ``--branch``)."""

from __future__ import annotations

import sys

from ...analysis import continuation as cont, loading, reference
from ...io import not_converged, units
from ...io.progress import Progress
from ...model.design import load_design
from . import done, figure, output_folders_exist


def run(args) -> int:
    design = load_design(args.design)
    output_folders_exist(args, ("out", "csv", "branch"))
    L = reference.reference_lengths(design, **units.reference_from_user(
        args.position, args.rotation, args.lengths, design))
    d, mdir = cont.load_directions(args.direction, units.moment_from_Nmm(args.moment_direction),
                                   "--direction")
    if args.command == "buckle":
        return _buckle(args, design, L, d, mdir)
    title, bar = f"{design.name}: load along {d.round(3).tolist()}", Progress(not args.json)
    res: cont.Branch | loading.LoadSweep
    if args.continuation:
        res = cont.continuation(design, L, d, args.max_load, moment_direction=mdir,
                                max_points=args.max_points,
                                progress=lambda i, k: bar.count(i, k, "load: path points"))
        bar.count(res.loads.size, res.loads.size, "load: path points")
        out, text, failed = res.to_dict(), res.text(f"{design.name}: path of equilibria"), None
        fig = figure("figure_branch", res, title=title)
    else:
        res = loading.load_sweep(design, L, d, args.max_load, args.load_steps, mdir,
                         progress=lambda i, k: bar.count(i, k, "load: steps"))
        c = loading.critical_load(design, L, d, args.max_load, moment_direction=mdir, sweep=res)
        out = dict(res.to_dict(), critical_load_N=c.to_dict()["critical_load_N"],
                   critical_kind=c.kind)
        text = res.text(f"{design.name}: load sweep", critical=c)
        failed = not_converged(res.converged, "load steps")
        fig = figure("figure_sweep", res, out["critical_load_N"], title)
    return done(args, out, text, {"out": fig, "csv": res.to_csv}, failed=failed,
                flagged=bool(res.n_flagged))


def _buckle(args, design, L, d, mdir) -> int:
    c = loading.critical_load(design, L, d, args.max_load, args.load_steps, moment_direction=mdir,
                              progress=Progress(not args.json, label="buckle: steps"))
    out = dict(c.to_dict(), branch=None, max_load_N=args.max_load)
    text, leg, files = c.text(f"{design.name}: "), (c.legs_buckled or [None])[0], {}
    if c.solution is not None:
        from ...analysis.stability import buckling_mode
        files["out"] = figure("figure_mode", buckling_mode(c.solution, leg) if args.out else None,
                              title=f"{design.name}: buckling mode at {c.critical_load:.4g} N "
                                    f"({c.kind})")
    if args.branch and c.kind == "bifurcation":
        assert c.solution is not None, "a bifurcation has its last stable equilibrium"
        br = cont.switch_branch(design, L, d, c.solution, args.max_load, leg=leg,
                                moment_direction=mdir, max_points=60)
        files["branch"] = figure("figure_branch", br, title=f"{design.name}: the branch "
                                 f"leaving the bifurcation at {c.critical_load:.4g} N")
        out["branch"] = br.to_dict()
        text += "\n" + br.text("  bifurcating branch")
    elif args.branch:
        print(f"pcm: --branch: the critical point is a {c.kind}, not a bifurcation; no "
              f"branch drawn", file=sys.stderr)
    return done(args, out, text, files)
