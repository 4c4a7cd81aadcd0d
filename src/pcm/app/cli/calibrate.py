"""``pcm calibrate``: fit a design's parameters to measured poses, or (``--simulate``)
write synthetic measurements of a design, to plan which poses a bench needs."""

from __future__ import annotations

from ...analysis import calibration as cal
from ...io import files as io_files, units
from ...model.design import load_design
from . import BadInput, done, figure, output_folders_exist


def run(args) -> int:
    design = load_design(args.design)
    output_folders_exist(args, ("out", "csv", "plot", "simulate"))
    if args.simulate:
        return _simulate(args, design)
    if not (args.measurements and args.fit):
        raise BadInput("calibrate: give --measurements M.csv and --fit KEY ... (or "
                       "--simulate M.csv to make measurements)")
    cal.check_output(args.out, args.design, args.overwrite)
    meas = cal.read_measurements(args.measurements, design)
    sigma = dict(zip(("sigma_mm", "sigma_deg", "sigma_N"), args.sigma or ()))
    res = cal.calibrate(design, meas, args.fit, loss=args.loss, holdout=args.holdout,
                        seed=args.seed, **sigma)
    out, text = res.to_dict(), res.text()
    if args.out:
        io_files.writing("out", args.out,
                         lambda p: res.write_design(p, args.design, args.overwrite))
        out["calibrated_design"], text = args.out, f"{text}\ncalibrated design: {args.out}"
    if args.plot:
        io_files.writing("plot", args.plot, figure("figure_calibration", res))
        out["figure"], text = args.plot, f"{text}\nfigure: {args.plot}"
    said = [f"calibrate: row {r['row']} not used: {r['reason']}" for r in res.rows_failed]
    said += [f"calibrate: not identifiable: {t}" for t in res.unidentifiable]
    return done(args, out, text, {"csv": res.to_csv}, flagged=said,
                failed=None if res.success else f"calibrate: the fit did not converge "
                                                f"({res.message})")


def _simulate(args, design) -> int:
    noise = dict(zip(("noise_mm", "noise_deg", "noise_N"), args.noise or ()))
    m = cal.simulate_measurements(design, args.poses_count,
                                  length_offsets=units.m_from_mm(args.offsets),
                                  load=args.load_N, seed=args.seed, **noise)
    io_files.writing("simulate", args.simulate, m.to_csv)
    out = {"measurements": args.simulate, "rows": len(m), "legs": design.n_legs}
    return done(args, out, f"{len(m)} simulated measurements of {design.name} written to "
                f"{args.simulate}", variant="simulate")
