"""`pcm sense` on one sample of the prototype, warm: the command run in-process
(`pcm.app.cli.main`, output captured) after one warm-up call, median milliseconds over
--runs repetitions of the set of samples; also the library call (`pcm.sense`) alone and
the batch rate of `pcm.analysis.sensing.sense_rows` (each row continued from the last).
Each sample is a wrench applied by forward kinematics; the check: every one recovered to
1e-6 relative (moments per the 87 mm platform radius).

    python benchmarks/sense.py [--json] [--runs 5] [--quick]
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import time

import numpy as np

import pcm
from pcm.analysis.sensing import sense_rows
from pcm.app.cli import main

from _common import parse, parser, report, spread

LENGTHS_MM = [[406, 406, 426, 406, 406, 426], [396, 416, 406, 386, 420, 406],
              [406, 406, 406, 406, 406, 406], [386, 386, 406, 426, 426, 406]]
WRENCHES = [[0.3, -0.2, -1.0, 5.0, -3.0, 2.0], [-0.5, 0.4, 0.8, -20.0, 10.0, 15.0],
            [0.0, 0.0, -1.0, 0.0, 0.0, 10.0], [0.2, 0.2, -0.5, -5.0, 5.0, 0.0]]  # N, N mm
RP = 87.0


def _error(w, w_true):
    s = np.array([1, 1, 1, 1 / RP, 1 / RP, 1 / RP])
    return float(np.abs((np.asarray(w) - w_true) * s).max() / np.linalg.norm(w_true * s))


def main_():
    args = parse(parser(__doc__.splitlines()[0]))
    robot = pcm.load_design()
    cases = []
    for Lmm, w in zip(LENGTHS_MM, WRENCHES):
        w = np.array(w, float)
        sol = pcm.forward(robot, np.array(Lmm) * 1e-3, force=w[:3], moment=w[3:] * 1e-3).check()
        argv = ["sense", "--lengths", *map(str, Lmm), "--forces",
                *[repr(float(t)) for t in sol.tensions], "--sigma-force", "0.01", "--json"]
        cases.append((argv, w, np.array(Lmm) * 1e-3, sol.tensions))

    def cli(argv):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(argv)
        d = json.loads(buf.getvalue())
        return code, np.r_[d["force_N"], d["moment_Nmm"]]

    for argv, *_ in cases:              # warm-up: kernels loaded, each reference solved
        cli(argv)
    cli_ms, lib_ms, errors, codes = [], [], [], []
    run_medians = []
    for _ in range(args.runs):
        for argv, w, L, T in cases:
            t = time.perf_counter()
            code, got = cli(argv)
            cli_ms.append((time.perf_counter() - t) * 1e3)
            codes.append(code)
            errors.append(_error(got, w))
            t = time.perf_counter()
            s = pcm.sense(robot, L, T, sigma_force=0.01)
            lib_ms.append((time.perf_counter() - t) * 1e3)
            errors.append(_error(np.r_[s.force, s.moment * 1e3], w))
        run_medians.append(float(np.median(cli_ms[-len(cases):])))
    k = 20 if args.quick else 200
    w0 = np.array(WRENCHES[0], float)
    base = pcm.forward(robot, cases[0][2], force=w0[:3], moment=w0[3:] * 1e-3)
    T = base.tensions + np.random.default_rng(1).normal(size=(k, 6)) * 0.01
    t = time.perf_counter()
    rows = sense_rows(robot, np.tile(cases[0][2], (k, 1)), T, sigma_force=0.01)
    rate = k / (time.perf_counter() - t)
    ok = all(c == 0 for c in codes) and max(errors) < 1e-6 and bool(rows.converged.all())
    med, lib = float(np.median(cli_ms)), float(np.median(lib_ms))
    lines = [f"pcm sense, one prototype sample, warm, in-process: median {med:.1f} ms "
             f"over {len(cli_ms)} calls (max {max(cli_ms):.1f} ms); the library call alone "
             f"{lib:.1f} ms",
             f"sense_rows: {rate:.0f} samples/s over {k} noisy samples",
             f"largest recovery error: {max(errors):.1e} relative",
             f"load average during the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus"]
    report(args, {"median_ms": med, "max_ms": max(cli_ms), "library_median_ms": lib,
                  "rows_per_second": rate, "max_relative_error": max(errors),
                  "run_median_ms_spread": spread(run_medians),
                  "load_average": os.getloadavg()[0]}, lines, ok)


if __name__ == "__main__":
    main_()
