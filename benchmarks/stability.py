"""Cost of the verdicts (stability and geometry) of one equilibrium against one cold
forward kinematics solve of the prototype, in the same run: the 14 Table I
configurations, median milliseconds per call over --runs repetitions.

    python benchmarks/stability.py [--json] [--runs 5] [--quick]

Reported: ``verdict_ms`` (pcm.solver.verdicts.assess: one integration per leg with its Jacobi
fields, the conjugate-point scan, the platform stiffness eigenvalues, the rods'
distances and plate checks), ``cold_fk_ms`` (pcm.forward without verdicts: the beam
start's Newton solve and the continuation that verifies its branch), ``newton_ms`` (the
beam start's damped Newton solve alone, what a cold solve cost before its branch was
verified) and the ratios ``ratio_to_cold_fk`` = verdict / cold FK and
``ratio_to_newton`` = verdict / Newton. Checks its own accuracy: every solve converged,
every verdict says stable and admissible (Table I is), and the verdict computed here
equals the one the solve attached (same numbers).
"""

from __future__ import annotations

import time

import numpy as np

import pcm
from pcm.engine import kernels, packing
from pcm.solver import statics
from pcm.app.paper import TABLE_I_LENGTHS_MM
from pcm.solver.verdicts import assess

from _common import median, parse, parser, report


def _time(f, runs):
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return out


def main():
    args = parse(parser(__doc__.splitlines()[0]))
    robot = pcm.load_design()
    n = robot.n_legs
    sols = [robot.forward(L * 1e-3) for L in TABLE_I_LENGTHS_MM]  # compile, cache
    ok = all(s.converged and s.stable and s.admissible for s in sols)
    t_fk, t_newton, t_verdict = [], [], []
    free = np.zeros(n + 6, dtype=bool)
    free[n:] = True
    opts = dict(steps=statics.DEFAULT_STEPS, scheme=statics.DEFAULT_SCHEME,
                tol=statics.DEFAULT_TOL, max_iter=statics.DEFAULT_MAX_ITER)
    for L, s in zip(TABLE_I_LENGTHS_MM * 1e-3, sols):
        t_fk += _time(lambda: robot.forward(L, verdicts=False), args.runs)
        g = np.concatenate([L, s.position, s.rotvec])
        pb = statics._Problem(robot, free, g, np.zeros(3), np.zeros(3), opts, "fk", "beam")
        t_newton += _time(lambda: statics._direct(pb, "beam"), args.runs)
        load = packing.load_vector(robot, s.force, s.moment)
        scales = packing.scales(robot, s.lengths)
        scheme = kernels.SCHEME_NAMES.index(s.scheme)

        def verdict():
            return assess(packing.pack(robot), s.lengths, s._x, s.position, s.R, load,
                          scales, s.steps, scheme)

        t_verdict += _time(verdict, args.runs)
        a = verdict()
        ok = ok and bool(np.array_equal(a.stability.platform_eigenvalues,
                                        s.stability.platform_eigenvalues))
        ok = ok and a.geometry.clearance == s.clearance
    v, fk, nw = (median(t) * 1e3 for t in (t_verdict, t_fk, t_newton))
    spreads = {k: (min(t) * 1e3, max(t) * 1e3) for k, t in
               (("verdict", t_verdict), ("cold FK", t_fk), ("Newton", t_newton))}
    lines = [f"verdicts of one equilibrium, 14 Table I configurations x {args.runs} runs",
             f"verdict {v:.3f} ms, cold FK {fk:.3f} ms, beam-start Newton {nw:.3f} ms "
             f"(medians)",
             f"ratio to cold FK {v / fk:.2f}, to the Newton solve alone {v / nw:.2f}",
             "spread (min to max ms): " + "; ".join(f"{k} {a:.3f} to {b:.3f}"
                                                  for k, (a, b) in spreads.items())]
    report(args, {"verdict_ms": v, "cold_fk_ms": fk, "newton_ms": nw,
                  "ratio_to_cold_fk": v / fk, "ratio_to_newton": v / nw,
                  "spread_ms": spreads}, lines, bool(ok))


if __name__ == "__main__":
    main()
