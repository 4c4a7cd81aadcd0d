"""Trajectory benchmark (Till, Aloi and Rucker, ICRA 2015): real-time inverse kinematics.

Prototype geometry (E = 207 GPa, nu = 0.305, 1.3 mm wire, 87 mm pattern radius, the
20/100 degree pattern), no gravity or load, platform level. Start at p = [0, 20, 480] mm;
100 IK solves moving y and z by +1 mm each, then 100 back; every solve warm-started from
the one before (pcm.solver.tracking.Tracker); the loop repeats for at least 2 s. Reports solves
per second (median over --runs runs) and checks its own accuracy: the largest leg-length
error against tightly converged references (fresh solves with 8x the steps and
tolerance 1e-13) at the same poses must be at most 1e-4 mm.

With ``--peer BINARY``, each run is preceded by one run of the hand-optimised C++ peer
(Till's ``01_Statics/03_CSG_IK_Speedup/Cpp_5`` of JohnDTill/ContinuumRobotExamples: the
same trajectory, 50,000 solves; it prints "Solution rate: X Hz"), so that both are
measured in turns on the same machine; the peer's median and the ratio of the medians
are reported. Build it from a checkout of that repository with Eigen 3 installed:
``ln -s /usr/include/eigen3 Library/eigen`` and, in the example's folder, ``g++ -O3
-march=native -DNDEBUG -I../../../Library main.cpp -o cpp5``.

    python benchmarks/trajectory.py [--json] [--runs 5] [--quick] [--steps 20] [--tol 1e-7]
                                    [--peer BINARY]
"""

from __future__ import annotations

import re
import subprocess
import time

import numpy as np

import pcm
from pcm.solver.tracking import Tracker

from _common import parse, parser, report, spread, spread_text


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=pcm.solver.statics.DEFAULT_STEPS,
                   help="RK6 steps per leg")
    p.add_argument("--tol", type=float, default=1e-7, help="scaled residual tolerance")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--peer", help="the C++ peer's binary, run before each run (see above)")
    args = parse(p)
    if args.quick:
        args.seconds = 0.2
    robot = pcm.load_design()
    k = np.r_[np.arange(0, 101), np.arange(99, -1, -1)]
    poses = [np.array([0.0, 0.020 + 0.001 * i, 0.480 + 0.001 * i]) for i in k]
    warm = Tracker(robot.inverse(poses[0], steps=args.steps).check(), tol=args.tol)
    for pose in poses:                      # warm-up: compile or load the kernels
        warm.inverse(pose)
    rates = []
    errors = []
    refs = {}
    peer = []
    for run in range(args.runs):
        if args.peer:
            peer.append(_peer_rate(args.peer))
        tr = Tracker(robot.inverse(poses[0], steps=args.steps).check(), tol=args.tol)
        out = []
        count = 0
        t0 = time.perf_counter()
        while True:
            for pose in poses:
                out.append(tr.inverse(pose))
            count += len(poses)
            if time.perf_counter() - t0 >= args.seconds:
                break
        rates.append(count / (time.perf_counter() - t0))
        if run == 0:  # accuracy of every pose of the first loop
            for i, pose in enumerate(poses):
                key = int(k[i])
                if key not in refs:
                    refs[key] = robot.inverse(pose, steps=8 * args.steps, tol=1e-13).check()
                errors.append(np.abs(out[i] - refs[key].lengths).max() * 1e3)
    sps = spread(rates)["median"]
    err = max(errors)
    lines = [f"trajectory IK, prototype, {args.steps} RK6 steps per leg, tol {args.tol:g}",
             f"solves per second: {spread_text(rates)}",
             f"largest leg-length error against tight references: {err:.2e} mm (limit 1e-4)",
             f"Jacobian evaluations per solve (last run): "
             f"{tr.jacobian_evaluations / tr.solves:.3f}; quasi-Newton iterations per solve: "
             f"{tr.quasi_newton_iterations / tr.solves:.2f}"]
    res = {"solves_per_second": sps, "solves_per_second_spread": spread(rates),
           "solves_per_second_runs": rates,
           "max_length_error_mm": err, "steps": args.steps, "tol": args.tol}
    if peer:
        res.update(peer_solves_per_second=spread(peer)["median"],
                   peer_solves_per_second_spread=spread(peer), peer_runs=peer,
                   ratio_to_peer=sps / spread(peer)["median"])
        lines.append(f"C++ peer, in turns with these runs: {spread_text(peer)}; pcm is "
                     f"{res['ratio_to_peer']:.2f}x its median")
    report(args, res, lines, err <= 1e-4)


def _peer_rate(binary: str) -> float:
    """Solves per second the C++ peer prints ("Solution rate: X Hz")."""
    out = subprocess.run([binary], capture_output=True, text=True, check=True,
                         timeout=600).stdout
    found = re.findall(r"Solution rate:\s*([0-9.eE+]+)\s*Hz", out)
    if not found:
        raise SystemExit(f"{binary}: no 'Solution rate: X Hz' line in its output:\n{out}")
    return float(found[-1])


if __name__ == "__main__":
    main()
