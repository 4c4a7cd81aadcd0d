"""``pcm load`` (a load sweep and its critical load, or ``--continuation``'s path) and
``pcm buckle`` (the critical load, its mode, and ``--branch``)."""

from __future__ import annotations

import sys

from ...analysis import continuation as cont
from ...analysis.loading import critical_load, load_sweep
from ...io import units
from ...io.progress import Progress
from ...model.design import load_design
from . import done, figure, output_folders_exist, writing


def run(args) -> int:
    design = load_design(args.design)
    output_folders_exist(args, ("out", "csv", "branch"))
    L = units.lengths_from_mm(args.lengths, design)
    d, mdir = cont.load_directions(args.direction, units.moment_from_Nmm(args.moment_direction),
                                   "--direction")
    if args.command == "buckle":
        return _buckle(args, design, L, d, mdir)
    from .. import plot
    title, bar = f"{design.name}: load along {d.round(3).tolist()}", Progress(not args.json)
    if args.continuation:
        res = cont.continuation(design, L, d, args.max_load, moment_direction=mdir,
                                max_points=args.max_points,
                                progress=lambda i, k: bar.count(i, k, "load: path points"))
        bar.count(res.loads.size, res.loads.size, "load: path points")
        out, text, failed = res.to_dict(), res.text(f"{design.name}: path of equilibria"), None
        fig = args.out and plot.figure_branch(res, title=title)
    else:
        res = load_sweep(design, L, d, args.max_load, args.load_steps, mdir,
                         progress=lambda i, k: bar.count(i, k, "load: steps"))
        c = critical_load(design, L, d, args.max_load, moment_direction=mdir, sweep=res)
        out = dict(res.to_dict(), critical_load_N=c.to_dict()["critical_load_N"],
                   critical_kind=c.kind)
        text = res.text(f"{design.name}: load sweep", critical=c)
        failed = res.n_failed and (f"{res.n_failed} of {res.converged.size} load steps did not "
                                   f"converge (marked in the output)")
        fig = args.out and plot.figure_sweep(res, out["critical_load_N"], title)
    written = figure("out", args.out, fig) if args.out else {}
    if args.csv:
        written |= writing("csv", args.csv, res.to_csv)
    return done(args, out, text, written, failed=failed or None, flagged=bool(res.n_flagged))


def _buckle(args, design, L, d, mdir) -> int:
    c = critical_load(design, L, d, args.max_load, args.load_steps, moment_direction=mdir,
                      progress=Progress(not args.json, label="buckle: steps"))
    out = dict(c.to_dict(), branch=None, max_load_N=args.max_load)
    text, written = c.text(f"{design.name}: "), {}
    leg = c.legs_buckled[0] if c.legs_buckled else None
    if args.out and c.solution is not None:
        from .. import plot
        from ...analysis.stability import buckling_mode
        written |= figure("out", args.out, plot.figure_mode(
            buckling_mode(c.solution, leg),
            title=f"{design.name}: buckling mode at {c.critical_load:.4g} N ({c.kind})"))
    if args.branch and c.kind == "bifurcation":
        from .. import plot
        br = cont.switch_branch(design, L, d, c.solution, args.max_load, leg=leg,
                                moment_direction=mdir, max_points=60)
        written |= figure("branch", args.branch, plot.figure_branch(
            br, title=f"{design.name}: the branch leaving the bifurcation at "
                      f"{c.critical_load:.4g} N"))
        out["branch"] = br.to_dict()
        text += "\n" + br.text("  bifurcating branch")
    elif args.branch:
        print(f"pcm: --branch: the critical point is a {c.kind}, not a bifurcation; no "
              f"branch drawn", file=sys.stderr)
    return done(args, out, text, written)
