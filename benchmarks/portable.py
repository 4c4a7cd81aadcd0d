"""The portable kernels (what a wheel holds: pcm.engine.kernels.aot's default target, the
x86-64-v3 baseline on x86-64) against a build for this host's CPU (PCM_AOT_CPU=host),
measured in turns: each repetition runs benchmarks/trajectory.py and
benchmarks/fk_cold.py once with each module, alternating, in fresh processes that load
that module in place of the installed one. Reports each side's medians and the ratios
host / portable (solves per second) and portable / host (ms per cold FK): above 1 means
the portable build is slower by that factor.

Builds both modules into a scratch folder first (about 1.5 minutes on 2 cores), or takes
them from --portable and --host (folders holding a built module). Both benchmarks' own
accuracy checks must pass on both modules. --quick builds nothing: both sides are the
installed module (the figures are not measurements; it checks that the script runs).

    python benchmarks/portable.py [--json] [--runs 5] [--quick] [--portable DIR] [--host DIR]
"""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from _common import median, parse, parser, report, spread

HERE = Path(__file__).resolve().parent
#: Loads the module at argv[1] as pcm.engine.kernels._compiled, then runs a benchmark script.
PRELOAD = """import importlib.machinery as m, importlib.util as u, runpy, sys
path, script = sys.argv[1], sys.argv[2]
spec = u.spec_from_loader('pcm.engine.kernels._compiled', m.ExtensionFileLoader(
    'pcm.engine.kernels._compiled', path))
mod = u.module_from_spec(spec); spec.loader.exec_module(mod)
sys.modules['pcm.engine.kernels._compiled'] = mod
from pcm.engine.kernels import binding
assert binding.backend()[0] == 'aot', binding.backend()
sys.argv = [script] + sys.argv[3:]
runpy.run_path(script, run_name='__main__')
"""


def build(kind: str, out: str) -> str:
    env = dict(os.environ, PCM_AOT_CPU=kind)
    subprocess.run([sys.executable, "-m", "pcm.engine.kernels.aot", out], check=True, env=env,
                   capture_output=True, timeout=1800)
    return module_in(out)


def module_in(folder: str) -> str:
    found = glob.glob(os.path.join(folder, "_compiled*"))
    if not found:
        raise SystemExit(f"no pcm.engine.kernels._compiled module in {folder}")
    return found[0]


def run(module: str, script: str, extra: list[str]) -> dict:
    r = subprocess.run([sys.executable, "-c", PRELOAD, module, str(HERE / script), "--json",
                        "--runs", "1", *extra], capture_output=True, text=True, cwd=HERE,
                       timeout=1800, env=dict(os.environ, PCM_KERNELS="aot"))
    if r.returncode not in (0, 1):
        raise SystemExit(f"{script} failed:\n{r.stderr}")
    return json.loads(r.stdout)


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--portable", metavar="DIR", help="a folder holding the portable module")
    p.add_argument("--host", metavar="DIR", help="a folder holding the host module")
    args = parse(p)
    extra = ["--quick"] if args.quick else []
    with tempfile.TemporaryDirectory() as scratch:
        jobs = {}
        if args.quick and not (args.portable or args.host):
            from pcm.engine.kernels import binding
            installed = os.path.dirname(binding._state["module"].__file__) \
                if binding.backend()[0] == "aot" else None
            if installed is None:
                raise SystemExit(f"no compiled module in use: {binding.backend()[1]}")
            args.portable = args.host = installed
        with ThreadPoolExecutor(2) as pool:
            for kind in ("portable", "host"):
                given = getattr(args, kind)
                jobs[kind] = pool.submit(module_in, given) if given else \
                    pool.submit(build, kind, os.path.join(scratch, kind))
        modules = {k: f.result() for k, f in jobs.items()}
        rows = {k: {"trajectory": [], "fk_cold": []} for k in modules}
        ok = True
        for _ in range(args.runs):
            for kind, module in modules.items():
                t = run(module, "trajectory.py", extra)
                f = run(module, "fk_cold.py", extra)
                ok = ok and t["accuracy_ok"] and f["accuracy_ok"]
                rows[kind]["trajectory"].append(t["solves_per_second"])
                rows[kind]["fk_cold"].append(f["median_ms"])
    med = {k: {b: median(v) for b, v in r.items()} for k, r in rows.items()}
    traj_ratio = med["host"]["trajectory"] / med["portable"]["trajectory"]
    fk_ratio = med["portable"]["fk_cold"] / med["host"]["fk_cold"]
    lines = [f"{kind}: trajectory {med[kind]['trajectory']:,.0f} solves/s, cold FK "
             f"{med[kind]['fk_cold']:.2f} ms (medians of {args.runs} runs in turns)"
             for kind in modules]
    lines.append(f"host / portable, trajectory: {traj_ratio:.3f}; portable / host, cold FK: "
                 f"{fk_ratio:.3f} (above 1: the portable build is slower)")
    report(args, {"trajectory_host_over_portable": traj_ratio,
                  "fk_cold_portable_over_host": fk_ratio,
                  "portable": {b: spread(v) for b, v in rows["portable"].items()},
                  "host": {b: spread(v) for b, v in rows["host"].items()}}, lines, ok)


if __name__ == "__main__":
    main()
