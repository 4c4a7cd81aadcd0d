"""``pcm modes`` (natural vibrations about the FK equilibrium) and ``pcm simulate``
(the robot moving: read the inputs, simulate, write what was asked)."""

from __future__ import annotations

from ...io import LOAD_COLUMNS, POSE_COLUMNS, files, length_columns, read_csv, units
from ...io.progress import Progress
from ...model.design import load_design
from ...model.limits import check_steps
from ...solver.statics import forward
from . import done, figure, later, output_folders_exist


def modes(args) -> int:
    from ...solver.modes import modes
    design = load_design(args.design)
    output_folders_exist(args, ("out", "csv"))
    sol = forward(design, units.lengths_from_mm(args.lengths, design), force=args.force,
                  moment=units.moment_from_Nmm(args.moment), steps=args.steps)
    if not sol.converged:
        return done(args, sol.to_dict(), sol.table(), sol=sol)
    m = modes(sol, count=args.count)
    return done(args, dict(m.to_dict(), equilibrium=sol.to_dict()), m.text(), {
        "out": figure("figure_modes", m), "csv": m.to_csv}, sol=sol)


def simulate(args) -> int:
    from ...solver import dynamics
    design = load_design(args.design)
    output_folders_exist(args, ("out", "html", "csv"))
    check_steps(args.steps, even=True)             # before the files are read

    def table(param, columns, to_si):
        rows = files.reading(param, lambda: read_csv(getattr(args, param), ["time_s"] + columns))
        return dynamics.Table(rows[:, 0], to_si(rows[:, 1:]))

    if args.lengths_file:
        lengths = table("lengths_file", length_columns(design.n_legs),
                        units.m_from_mm)
    else:
        from ...analysis.motion import lengths_for_poses
        lengths = lengths_for_poses(design, table("poses_file", POSE_COLUMNS,
                                                  units.pose_from_mm_deg), args.dt,
                                    args.duration, progress=Progress(
                                        not args.json, label="simulate: IK of the target"))
    sim = dynamics.simulate(design, lengths, args.dt, args.duration, alpha=args.alpha,
                            load=table("force_file", LOAD_COLUMNS, units.load_from_N_Nmm)
                            if args.force_file else None, steps=args.steps,
                            progress=Progress(not args.json, label="simulate: time steps"))
    return done(args, sim.to_dict(), sim.text(), {
        "out": figure("figure_simulation", sim),
        "html": later("html_view", "write_animation", sim), "csv": sim.to_csv,
        "mesh_frames": later("mesh", "export_frames", sim)},
                failed=None if sim.completed else sim.message, flagged=any(sim.flags))
