"""Wall time of `pcm ik --position 0 0 400 --json` as a fresh process: with a warm numba
cache in its own process (median over --runs runs, after one warm-up call), through the
resident process of `pcm daemon start` (pcm.resident; the same median, in a private
folder, stopped afterwards; and how long the start took), and the first call ever, with
an empty cache (NUMBA_CACHE_DIR pointed at a new folder): with the kernels as installed
(`kernels`: the ahead-of-time module when it was built, pcm.kernels.binding), and with
the JIT forced (PCM_KERNELS=jit, compiling them all). Also times the ahead-of-time build
itself (python -m pcm.kernels.aot into a scratch folder: what the install adds). Checks
that every call exited 0 with the expected lengths. --quick times one call of each kind
and skips the JIT's empty-cache call and the build (each about a minute).

    python benchmarks/cli.py [--json] [--runs 5] [--quick]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from _common import median, parse, parser, report, spread, spread_text

ARGS = ["ik", "--position", "0", "0", "400", "--json"]
OWN = [sys.executable, "-m", "pcm.cli", *ARGS]          # never looks for a resident process
LAUNCHER = [sys.executable, "-m", "pcm"]                 # what the console script runs


def run(cmd, env):
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    dt = time.perf_counter() - t
    ok = r.returncode == 0 and abs(json.loads(r.stdout)["lengths_mm"][0] - 405.2824) < 1e-3
    return dt, ok


def timed(cmd, env, runs):
    run(cmd, env)                                          # warm-up
    return [run(cmd, env) for _ in range(runs)]


def kernels() -> str:
    r = subprocess.run([*OWN[:3], "--version"], capture_output=True, text=True, timeout=600)
    return r.stdout.strip().split("\n")[-1].removeprefix("kernels: ")


def aot_build() -> float | None:
    """Seconds of the ahead-of-time build (None if it fails here: no compiler)."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "pcm.kernels.aot", out], capture_output=True,
                           text=True, timeout=1800)
        return time.perf_counter() - t if r.returncode == 0 else None


def main():
    args = parse(parser(__doc__.splitlines()[0]))
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as where, \
            tempfile.TemporaryDirectory() as jit_cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold, ok_cold = run(OWN, env)
        cold_jit, ok_jit = (None, True) if args.quick else \
            run(OWN, dict(env, NUMBA_CACHE_DIR=jit_cache, PCM_KERNELS="jit"))
        build = None if args.quick else aot_build()
        own = timed(OWN, env, args.runs)
        env = dict(env, PCM_RESIDENT_DIR=where)
        t = time.perf_counter()
        started = subprocess.run(LAUNCHER + ["daemon", "start"], env=env, capture_output=True,
                                 text=True, timeout=900)
        start_s = time.perf_counter() - t
        try:
            resident = timed(LAUNCHER + ARGS, env, args.runs)
        finally:
            subprocess.run(LAUNCHER + ["daemon", "stop"], env=env, capture_output=True,
                           timeout=60)
    times = [t for t, _ in own]
    via = [t for t, _ in resident]
    ok = ok_cold and ok_jit and started.returncode == 0 and all(o for _, o in own + resident)
    which = kernels()
    lines = [f"kernels: {which}",
             f"pcm ik as a fresh process, warm cache, s: {spread_text(times, '.2f')}",
             f"the same through the resident process (pcm daemon start, which took "
             f"{start_s:.1f} s), s: {spread_text(via, '.3f')}",
             f"first call with an empty numba cache: {cold:.2f} s",
             "the same with the JIT forced (PCM_KERNELS=jit, compiles the kernels): "
             + ("not run (--quick)" if cold_jit is None else f"{cold_jit:.1f} s"),
             "the ahead-of-time build (what pip install adds): "
             + ("not run (--quick)" if args.quick else
                "failed (no C compiler?)" if build is None else f"{build:.1f} s")]
    report(args, {"kernels": which, "warm_s": median(times), "warm_s_spread": spread(times),
                  "resident_s": median(via), "resident_s_spread": spread(via),
                  "resident_start_s": start_s, "cold_s": cold, "cold_jit_s": cold_jit,
                  "aot_build_s": build}, lines, ok)


if __name__ == "__main__":
    main()
