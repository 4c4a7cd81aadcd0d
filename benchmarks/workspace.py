"""Workspace maps: a 9 x 9 slice (Fig. 5's x-y slice) and 10,000 random reachable poses.

Random poses: x, y in [-30, 30] mm, z in [370, 450] mm, rx, ry in [-10, 10] deg,
rz in [-20, 20] deg (seed 1), ordered greedily along a nearest-neighbour chain so that
each chunk's points warm-start well, then solved with pcm.sweep serially (one process)
and on all cores, with every point's verdicts (the default) and without them
(``verdicts=False``: what a map that needs no stability or geometry costs). Reports the
slice time and poses per second (medians over --runs runs). Checks its own accuracy: every point
converged, and 20 sampled map points (serial, parallel, without verdicts) equal fresh single
solves within 1e-6 mm.

    python benchmarks/workspace.py [--json] [--runs 5] [--quick] [--poses 10000]
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import time

import numpy as np

import pcm
from pcm.analysis.workspace import workspace_slice

from _common import median, parse, parser, report, spread, spread_text


class _Serial(cf.Executor):
    """Runs each task at once in this process (a one-core baseline for pcm.sweep)."""

    def submit(self, fn, *args, **kwargs):
        f = cf.Future()
        f.set_result(fn(*args, **kwargs))
        return f


def random_poses(N, seed=1):
    rng = np.random.default_rng(seed)
    P = np.c_[rng.uniform(-0.03, 0.03, N), rng.uniform(-0.03, 0.03, N),
              rng.uniform(0.37, 0.45, N), np.radians(rng.uniform(-10, 10, N)),
              np.radians(rng.uniform(-10, 10, N)), np.radians(rng.uniform(-20, 20, N))]
    scale = np.array([0.03, 0.03, 0.04, np.radians(10), np.radians(10), np.radians(20)])
    Q = P / scale
    order = [0]
    left = np.ones(N, dtype=bool)
    left[0] = False
    for _ in range(N - 1):  # greedy nearest-neighbour chain
        d = np.sum((Q - Q[order[-1]]) ** 2, axis=1)
        d[~left] = np.inf
        j = int(np.argmin(d))
        order.append(j)
        left[j] = False
    return P[order]


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--poses", type=int, default=10_000)
    args = parse(p)
    if args.quick:
        args.poses = min(args.poses, 300)
    robot = pcm.load_design()
    robot.inverse([0, 0, 0.4])
    workspace_slice(robot, ("x", "y"), (-0.06, 0.06), (-0.06, 0.06), 3)   # warm-up
    pcm.sweep(robot, poses=random_poses(20, seed=2), executor=_Serial())
    slice_times = []
    for _ in range(args.runs):
        t = time.perf_counter()
        ws = workspace_slice(robot, ("x", "y"), (-0.06, 0.06), (-0.06, 0.06), 9)
        slice_times.append(time.perf_counter() - t)
    poses = random_poses(args.poses)
    rates_s, rates_p, rates_nv, rates_pnv = [], [], [], []
    for _ in range(args.runs):
        t = time.perf_counter()
        serial = pcm.sweep(robot, poses=poses, executor=_Serial(), chunk_size=250)
        rates_s.append(args.poses / (time.perf_counter() - t))
        t = time.perf_counter()
        bare = pcm.sweep(robot, poses=poses, executor=_Serial(), chunk_size=250,
                         verdicts=False)
        rates_nv.append(args.poses / (time.perf_counter() - t))
        t = time.perf_counter()
        par = pcm.sweep(robot, poses=poses, chunk_size=250)
        rates_p.append(args.poses / (time.perf_counter() - t))
        t = time.perf_counter()
        par_bare = pcm.sweep(robot, poses=poses, chunk_size=250, verdicts=False)
        rates_pnv.append(args.poses / (time.perf_counter() - t))
    rng = np.random.default_rng(0)
    err = 0.0
    for i in rng.choice(args.poses, 20, replace=False):
        if serial.converged[i]:
            ref = robot.inverse(poses[i, :3], poses[i, 3:], tol=1e-13)
            err = max(err, *(np.abs(r.lengths[i] - ref.lengths).max() * 1e3
                             for r in (serial, par, bare, par_bare)))
    ok = (ws.n_failed == 0 and serial.n_failed == 0 and par.n_failed == 0
          and bare.n_failed == 0 and par_bare.n_failed == 0 and err < 1e-6)
    res = {"slice_s": median(slice_times), "poses_per_second_serial": median(rates_s),
           "poses_per_second_parallel": median(rates_p), "workers": os.cpu_count(),
           "poses_per_second_serial_no_verdicts": median(rates_nv),
           "poses_per_second_parallel_no_verdicts": median(rates_pnv),
           "poses_per_second_serial_no_verdicts_spread": spread(rates_nv),
           "poses_per_second_parallel_no_verdicts_spread": spread(rates_pnv),
           "poses_per_second_serial_runs": rates_s, "poses_per_second_parallel_runs": rates_p,
           "poses_per_second_serial_spread": spread(rates_s),
           "poses_per_second_parallel_spread": spread(rates_p),
           "failed_serial": serial.n_failed, "failed_parallel": par.n_failed,
           "max_length_error_mm": err}
    lines = [f"9 x 9 x-y slice: median {res['slice_s']:.3f} s ({81 - ws.n_failed}/81 "
             f"converged)",
             f"{args.poses} random poses, serial, poses/s: {spread_text(rates_s)} "
             f"({serial.n_failed} failed)",
             f"{args.poses} random poses, serial without verdicts, poses/s: "
             f"{spread_text(rates_nv)}",
             f"{args.poses} random poses, {os.cpu_count()} processes, poses/s: "
             f"{spread_text(rates_p)} ({par.n_failed} failed)",
             f"{args.poses} random poses, {os.cpu_count()} processes without verdicts, "
             f"poses/s: {spread_text(rates_pnv)}",
             f"largest error of 20 sampled points against fresh solves: {err:.1e} mm"]
    report(args, res, lines, ok)


if __name__ == "__main__":
    main()
