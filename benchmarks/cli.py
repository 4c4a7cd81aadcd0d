"""Wall time of `pcm ik --position 0 0 400` as a fresh process: with a warm numba cache
(median over --runs runs, after one warm-up call) and the first call ever, with an empty
cache (NUMBA_CACHE_DIR pointed at a new folder). Checks that every call exited 0 with
the expected lengths. --quick times one warm call on the usual cache and skips the
empty-cache call (it compiles for about 30 s).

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

CMD = [sys.executable, "-m", "pcm.cli", "ik", "--position", "0", "0", "400", "--json"]


def run(env):
    t = time.perf_counter()
    r = subprocess.run(CMD, capture_output=True, text=True, env=env, timeout=600)
    dt = time.perf_counter() - t
    ok = r.returncode == 0 and abs(json.loads(r.stdout)["lengths_mm"][0] - 405.2824) < 1e-3
    return dt, ok


def main():
    args = parse(parser(__doc__.splitlines()[0]))
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ) if args.quick else dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold, ok_cold = (None, True) if args.quick else run(env)
        run(env)                                          # warm-up
        warm_runs = [run(env) for _ in range(args.runs)]
    times = [t for t, _ in warm_runs]
    warm = median(times)
    ok = ok_cold and all(o for _, o in warm_runs)
    lines = [f"pcm ik as a fresh process, warm cache, s: {spread_text(times, '.2f')}",
             "first call with an empty cache (compiles the kernels): "
             + ("not run (--quick)" if cold is None else f"{cold:.1f} s")]
    report(args, {"warm_s": warm, "warm_s_spread": spread(times), "cold_s": cold}, lines,
           ok)


if __name__ == "__main__":
    main()
