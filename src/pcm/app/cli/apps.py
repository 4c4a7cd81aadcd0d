"""``pcm report`` (the paper recomputed, or a design's report) and ``pcm serve`` (the
live view until Ctrl-C)."""

from __future__ import annotations

from ...io.units import reference_from_user as reference
from ...model.design import load_design
from . import done


def report(args) -> int:
    from ..report import build_report
    design = None if args.design is None else load_design(args.design)
    path = build_report(args.out, design, True, args.grid, args.load_steps,
                        "auto" if args.jobs is None else args.jobs,
                        **reference(args.position, args.rotation, args.lengths, design))
    return done(args, {}, f"report: {path}", flagged=path.not_computed)


def serve(args) -> int:
    from .. import serve
    design = load_design(args.design)
    return serve.run(design, **{k: getattr(args, k) for k in serve.RUN_OPTIONS},
                     **reference(args.position, args.rotation, args.lengths, design))
