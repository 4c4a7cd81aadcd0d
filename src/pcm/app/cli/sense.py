"""``pcm sense``: the platform wrench and pose from measured leg lengths and forces, one
sample (``--lengths --forces``) or one a row of ``--file`` (pcm.analysis.sensing)."""

from __future__ import annotations

from ...analysis.sensing import sense, sense_rows
from ...io import files, length_columns, not_converged, read_csv, tension_columns, units
from ...io.progress import Progress
from ...model.design import load_design
from ...solver.results import SolveOptions
from . import BadInput, done, output_folders_exist


def run(args) -> int:
    design = load_design(args.design)
    output_folders_exist(args, ("csv",))
    kw = dict(sigma_force=args.sigma_force, sigma_length=units.m_from_mm(args.sigma_length),
              held=units.wrench_components_from_user(args.held),
              options=SolveOptions(start=args.start, steps=args.steps, scheme=args.scheme))
    if args.sense_file:
        if args.forces is not None:
            raise BadInput("--forces goes with --lengths; --file holds the forces (T1_N ..)")
        n = design.n_legs
        rows = files.reading("sense_file", lambda: read_csv(
            args.sense_file, length_columns(n) + tension_columns(n)))
        res = sense_rows(design, units.lengths_from_mm(rows[:, :n], design, "sense_file"),
                         rows[:, n:], progress=Progress(not args.json, label="sense: samples"),
                         **kw)
        failed = not_converged(res.converged, "rows", True, "each row went on from the last good one")
        return done(args, res.to_dict(), res.text(), {"csv": res.to_csv}, "file", failed=failed,
                    flagged=bool(res.n_flagged))
    if args.forces is None:
        raise BadInput("--lengths needs --forces: the measured actuator force of each leg (N)")
    s = sense(design, units.lengths_from_mm(args.lengths, design), args.forces, **kw)
    failed = None if s.converged else s.message
    flagged = [s.message] if s.unobservable else bool(s.flags)
    return done(args, s.to_dict(), s.text(), {"csv": s.to_csv}, failed=failed, flagged=flagged)
