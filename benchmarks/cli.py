"""Wall time of `pcm ik --position 0 0 400 --json` as a fresh process: with a warm cache
(median over --runs runs, after one warm-up call), and the first call ever, with empty
caches (PCM_CACHE_DIR and NUMBA_CACHE_DIR pointed at new folders): with the kernels as
installed (`kernels`: the module compiled ahead of time when it is in use,
pcm.engine.kernels.binding), and with the JIT forced (PCM_KERNELS=jit, compiling them all).
Also times the ahead-of-time build itself (python -m pcm.engine.kernels.aot into a scratch
folder, the portable target: what building a wheel adds). Checks that every call exited
0 with the expected lengths. --quick times one call of each kind and skips the JIT's
empty-cache call and the build (each about a minute).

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
OWN = [sys.executable, "-m", "pcm", *ARGS]              # what the console script runs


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
    r = subprocess.run([sys.executable, "-m", "pcm", "--version"], capture_output=True, text=True, timeout=600)
    return r.stdout.strip().split("\n")[-1].removeprefix("kernels: ")


def aot_build() -> float | None:
    """Seconds of the ahead-of-time build (None if it fails here: no compiler)."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "pcm.engine.kernels.aot", out], capture_output=True,
                           text=True, timeout=1800, env=dict(os.environ, PCM_AOT_CPU="portable"))
        return time.perf_counter() - t if r.returncode == 0 else None


def main():
    args = parse(parser(__doc__.splitlines()[0]))
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as jit_cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PCM_CACHE_DIR=cache)
        env.pop("PCM_KERNELS", None)
        cold, ok_cold = run(OWN, env)
        cold_jit, ok_jit = (None, True) if args.quick else \
            run(OWN, dict(env, NUMBA_CACHE_DIR=jit_cache, PCM_CACHE_DIR=jit_cache,
                          PCM_KERNELS="jit"))
        build = None if args.quick else aot_build()
        own = timed(OWN, env, args.runs)
    times = [t for t, _ in own]
    ok = ok_cold and ok_jit and all(o for _, o in own)
    which = kernels()
    lines = [f"kernels: {which}",
             f"pcm ik as a fresh process, warm cache, s: {spread_text(times, '.2f')}",
             f"first call with empty caches: {cold:.2f} s",
             "the same with the JIT forced (PCM_KERNELS=jit, compiles the kernels): "
             + ("not run (--quick)" if cold_jit is None else f"{cold_jit:.1f} s"),
             "the ahead-of-time build (portable; what building a wheel adds): "
             + ("not run (--quick)" if args.quick else
                "failed (no C compiler?)" if build is None else f"{build:.1f} s")]
    report(args, {"kernels": which, "warm_s": median(times), "warm_s_spread": spread(times),
                  "cold_s": cold, "cold_jit_s": cold_jit, "aot_build_s": build}, lines, ok)


if __name__ == "__main__":
    main()
