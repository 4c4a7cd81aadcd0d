"""``pcm design check`` (derived quantities, the neutral pose) and ``pcm design show``."""

from __future__ import annotations

from ...io import units
from ...model.design import load_design
from . import done, views


def check(args) -> int:
    from ..designinfo import check, check_text
    info, by_kind = check(load_design(args.file))
    sols = [s for s in by_kind.values() if s is not None]
    return done(args, info, check_text(info), failed=[s.message for s in sols if not s.converged],
                flagged=any(s.flags for s in sols))


def show(args) -> int:
    from ..designinfo import show
    design = load_design(args.file)
    views(args, None, "")
    sol, which = show(design, units.lengths_from_mm(args.lengths, design))
    return done(args, sol.to_dict(), sol.table(), views(args, sol, f"{design.name}: FK at "
                f"the {which} lengths") if sol.converged else None, sol=sol)
