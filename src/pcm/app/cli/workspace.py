"""``pcm workspace``: inverse kinematics over a 2-D slice of poses."""

from __future__ import annotations

from ...analysis import freesets, reference, workspace
from ...io import not_converged, progress, units
from ...model.design import load_design
from . import done, figure


def run(args) -> int:
    design = load_design(args.design)
    design = reference.with_reference(design, pose=True, **units.reference_from_user(
        args.position, args.rotation, args.lengths, design))
    (a0, a1, b0, b1), (va, vb) = args.ranges, args.vary
    ws = workspace.workspace_slice(
        design, (va, vb), units.pose_coordinate_from_user(va, [a0, a1]),
        units.pose_coordinate_from_user(vb, [b0, b1]), args.grid, steps=args.steps,
        free=freesets.ik_free(design, args.free),
        fixed_lengths=units.fixed_lengths_from_mm(args.fixed_length),
        progress=progress.Progress(not args.json, label="workspace: points"))
    return done(args, ws.to_dict(), ws.text(), {"out": figure("figure_workspace", ws),
                                                "csv": ws.to_csv},
                failed=not_converged(ws.converged, "points"), flagged=bool(ws.n_flagged))
