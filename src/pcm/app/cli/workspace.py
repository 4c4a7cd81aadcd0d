"""``pcm workspace``: inverse kinematics over a 2-D slice of poses."""

from __future__ import annotations

from ...analysis.freesets import ik_free
from ...analysis.workspace import workspace_slice
from ...io import units
from ...io.progress import Progress
from ...model.design import load_design
from . import done, figure, writing


def run(args) -> int:
    design = load_design(args.design)
    a0, a1, b0, b1 = args.ranges
    va, vb = args.vary
    args._aliases = dict(args._aliases, lengths="fixed_length")
    ws = workspace_slice(design, tuple(args.vary), units.pose_coordinate_from_user(va, [a0, a1]),
                         units.pose_coordinate_from_user(vb, [b0, b1]), args.grid,
                         steps=args.steps, free=ik_free(design, args.free),
                         fixed_lengths=units.fixed_lengths_from_mm(args.fixed_length),
                         progress=Progress(not args.json, label="workspace: points"))
    written = {}
    if args.out:
        from .. import plot
        written |= figure("out", args.out, plot.figure_workspace(ws))
    if args.csv is not None:
        written |= writing("csv", args.csv, ws.to_csv)
    failed = (f"{ws.n_failed} of {ws.converged.size} points did not converge (marked in the "
              f"output)") if ws.n_failed else None
    return done(args, ws.to_dict(), ws.text(), written, failed=failed,
                flagged=bool(ws.n_flagged))
