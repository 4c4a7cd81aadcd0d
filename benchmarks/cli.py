"""Wall time of `pcm ik --position 0 0 400` as a fresh process: with a warm numba cache
(median over --runs runs) and the first call ever, with an empty cache (NUMBA_CACHE_DIR
pointed at a new folder). Checks that every call exited 0 with the expected lengths.

    python benchmarks/cli.py [--json] [--runs 5]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from _common import median, parser, report

CMD = [sys.executable, "-m", "pcm.cli", "ik", "--position", "0", "0", "400", "--json"]


def run(env):
    t = time.perf_counter()
    r = subprocess.run(CMD, capture_output=True, text=True, env=env, timeout=600)
    dt = time.perf_counter() - t
    ok = r.returncode == 0 and abs(json.loads(r.stdout)["lengths_mm"][0] - 405.2824) < 1e-3
    return dt, ok


def main():
    args = parser(__doc__.splitlines()[0]).parse_args()
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold, ok_cold = run(env)
        warm_runs = [run(env) for _ in range(args.runs)]
    warm = median([t for t, _ in warm_runs])
    ok = ok_cold and all(o for _, o in warm_runs)
    lines = [f"pcm ik as a fresh process, warm cache: median {warm:.2f} s over {args.runs}",
             f"first call with an empty cache (compiles the kernels): {cold:.1f} s"]
    report(args, {"warm_s": warm, "cold_s": cold}, lines, ok)


if __name__ == "__main__":
    main()
