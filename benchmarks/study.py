"""Design studies: the 3 x 3 x 3 grid on the prototype (rod.diameter_mm 1.0, 1.3, 1.6;
rod.youngs_modulus_GPa 150, 207, 250; height_mm 350, 400, 450; the ten default
metrics), on 1 and on 2 worker processes, then rerun (it evaluates nothing), then killed
halfway (SIGKILL to the study's process group once half the designs are stored) and
rerun. Reports designs per minute for 1 and 2 processes, the rerun's time, and checks
that every run's rows (ids, parameters, metrics, status) are the same.

    python benchmarks/study.py [--json] [--quick]
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pcm

from _common import parse, parser, report

GRID = {"rod.diameter_mm": [1.0, 1.3, 1.6], "rod.youngs_modulus_GPa": [150.0, 207.0, 250.0],
        "height_mm": [350.0, 400.0, 450.0]}
QUICK = {"rod.diameter_mm": [1.2, 1.3]}
#: --quick's metrics: cheap ones (its figures are not measurements).
QUICK_METRICS = ["stiffness_min_translational_N_per_mm", "condition_number", "mass_kg"]


def _rows(r):
    return [(d["id"], d["parameters"], d["metrics"], d["status"]) for d in r.designs]


def _killed_halfway(folder: Path, n: int) -> int:
    """Run the grid as ``pcm study`` in its own process group, SIGKILL the group once
    half the designs are stored; returns the rows the store kept."""
    argv = [sys.executable, "-m", "pcm", "study", "--out", str(folder), "--jobs", "2"]
    for k, v in GRID.items():
        argv += ["--vary", f"{k}={','.join(f'{x:g}' for x in v)}"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    db = folder / "study.sqlite"
    stored = 0
    while proc.poll() is None:
        time.sleep(0.5)
        if db.exists():
            with sqlite3.connect(db) as c:
                stored = c.execute("SELECT COUNT(*) FROM designs").fetchone()[0]
            if stored >= n // 2:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                break
    return stored


def main():
    args = parse(parser(__doc__.splitlines()[0]))
    grid = QUICK if args.quick else GRID
    metrics = QUICK_METRICS if args.quick else None
    n = 1
    for v in grid.values():
        n *= len(v)
    out, lines, ok = {}, [], True
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = {}
        for jobs in (1, 2):
            t = time.perf_counter()
            runs[jobs] = pcm.study(None, grid, metrics, out=tmp / f"jobs{jobs}", jobs=jobs)
            s = time.perf_counter() - t
            out[f"designs_per_minute_{jobs}"] = 60.0 * n / s
            out[f"grid_s_{jobs}"] = s
            lines.append(f"{n} designs on {jobs} process{'es' if jobs > 1 else ''}: {s:.1f} s, "
                         f"{60 * n / s:.1f} designs/min")
        t = time.perf_counter()
        again = pcm.study(None, grid, metrics, out=tmp / "jobs2", jobs=2)
        out["rerun_s"] = time.perf_counter() - t
        lines.append(f"rerun: {out['rerun_s']:.2f} s, {again.evaluated} evaluated, "
                     f"{again.reused} from the store")
        ok &= again.evaluated == 0 and _rows(again) == _rows(runs[2]) == _rows(runs[1])
        if not args.quick:
            kept = _killed_halfway(tmp / "killed", n)
            t = time.perf_counter()
            rest = pcm.study(None, grid, out=tmp / "killed", jobs=2)
            out["after_kill_s"] = time.perf_counter() - t
            out["kept_after_kill"] = kept
            lines.append(f"killed with {kept} of {n} designs stored; the rerun evaluated "
                         f"{rest.evaluated} in {out['after_kill_s']:.1f} s, same rows: "
                         f"{_rows(rest) == _rows(runs[2])}")
            ok &= rest.evaluated == n - kept and _rows(rest) == _rows(runs[2])
        out["failed"] = len(runs[2].failed)
    report(args, out, lines, ok)


if __name__ == "__main__":
    main()
