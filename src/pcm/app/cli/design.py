"""``pcm design check`` (derived quantities, the neutral pose) and ``pcm design show``."""

from __future__ import annotations

from ...io import units
from ...model.design import load_design
from . import check_view_outputs, done, outcome, views


def run(args) -> int:
    from .. import designinfo
    design = load_design(args.file)
    if args.action == "check":
        info, sols = designinfo.check(design)
        sols = [s for s in sols.values() if s is not None]
        return done(args, info, designinfo.check_text(info), {},
                    failed=[s.message for s in sols if not s.converged],
                    flagged=any(s.flags for s in sols))
    check_view_outputs(args)
    sol, which = designinfo.show(design, units.lengths_from_mm(args.lengths, design))
    written = views(args, sol, f"{design.name}: FK at the {which} lengths") if sol.converged \
        else {}
    return done(args, sol.to_dict(), sol.table(), written, **outcome(sol))
