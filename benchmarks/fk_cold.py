"""Cold forward kinematics: the 14 Table I configurations from cold starts (no earlier
solution): median milliseconds per solve over --runs repetitions of all 14. Checks its
own accuracy: every solve converged, and the poses agree with the independent scipy
reference in tests/independent/ within 1e-3 mm.

    python benchmarks/fk_cold.py [--json] [--runs 5] [--quick] [--start beam|straight]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import pcm
from pcm.app.paper import TABLE_I_LENGTHS_MM

from _common import parse, parser, report, spread

REF = Path(__file__).resolve().parents[1] / "tests" / "independent" / "reference_prototype.json"


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--start", choices=("beam", "straight"), default="beam")
    args = parse(p)
    robot = pcm.load_design()
    for L in TABLE_I_LENGTHS_MM:                  # warm-up: compile / load the cache,
        robot.forward(L * 1e-3, start=args.start)  # and each design's reference state
    times = []
    run_medians = []
    sols = []
    for _ in range(args.runs):
        for L in TABLE_I_LENGTHS_MM:
            t = time.perf_counter()
            s = robot.forward(L * 1e-3, start=args.start)
            times.append(time.perf_counter() - t)
            sols.append(s)
        run_medians.append(float(np.median(times[-14:])) * 1e3)
    ok = all(s.converged for s in sols)
    err = float("nan")
    if REF.exists():
        ref = json.loads(REF.read_text())["forward_table1"]
        err = max(np.abs(s.position * 1e3 - np.array(r["position_mm"])).max()
                  for s, r in zip(sols[:14], ref))
        ok = ok and err < 1e-3
    ms = float(np.median(times)) * 1e3
    lines = [f"cold FK of the 14 Table I configurations ({args.start} start)",
             f"median {ms:.2f} ms per solve over {len(times)} solves "
             f"(max {max(times) * 1e3:.2f} ms); medians of the {args.runs} runs "
             f"{min(run_medians):.2f} to {max(run_medians):.2f} ms",
             f"largest position difference from the independent reference: {err:.2e} mm"]
    report(args, {"median_ms": ms, "max_ms": max(times) * 1e3, "start": args.start,
                  "run_median_ms_spread": spread(run_medians),
                  "max_position_error_mm": err}, lines, ok)


if __name__ == "__main__":
    main()
