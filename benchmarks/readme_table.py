"""The README's performance table, generated from the benchmarks' JSON.

Runs every timing benchmark with ``--json`` (their default --runs 5; or reads
DIR/NAME.json written earlier with ``--from DIR``) and prints the markdown table that
README.md's Performance section shows, medians with their spread.

    python benchmarks/readme_table.py [--from DIR] [--save DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
NAMES = ("trajectory", "fk_cold", "stability", "workspace", "cli", "dynamics", "serve",
         "portable")


def _load(name: str, source: Path | None, save: Path | None) -> dict:
    if source is not None:
        return json.loads((source / f"{name}.json").read_text())
    r = subprocess.run([sys.executable, str(HERE / f"{name}.py"), "--json"], cwd=HERE,
                       capture_output=True, text=True, check=True)
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        (save / f"{name}.json").write_text(r.stdout)
    return json.loads(r.stdout)


def _range(s: dict, fmt: str) -> str:
    return f"{s['min']:{fmt}}–{s['max']:{fmt}}"


def rows(d: dict) -> list[str]:
    """The table's rows from {benchmark name: its JSON}."""
    t, f, s, w, c, y, v, k = (d[n] for n in NAMES)
    cold_jit = "not measured" if c["cold_jit_s"] is None else f"{c['cold_jit_s']:.1f} s"
    build = "not measured" if c["aot_build_s"] is None else f"{c['aot_build_s']:.0f} s"
    return [
        "| benchmark | command | result (median; range over the runs) | target |",
        "|---|---|---|---|",
        f"| trajectory IK (Till et al., ICRA 2015): 200 warm-started IK solves per loop, "
        f"prototype, {t['steps']} RK6 steps | `python benchmarks/trajectory.py` | "
        f"{t['solves_per_second']:,.0f} solves/s ({_range(t['solves_per_second_spread'], ',.0f')}"
        f"); largest length error {t['max_length_error_mm']:.1e} mm against fresh solves "
        f"with 8x the steps | ≥ 13,000 (twice the hand-optimised C++ peer) |",
        f"| cold FK of the 14 Table I configurations | `python benchmarks/fk_cold.py` | "
        f"{f['median_ms']:.2f} ms per solve (run medians "
        f"{_range(f['run_median_ms_spread'], '.2f')} ms; slowest solve {f['max_ms']:.0f} ms)"
        f" | < 20 ms |",
        f"| verdicts of one equilibrium (stability, geometry) | "
        f"`python benchmarks/stability.py` | {s['verdict_ms']:.2f} ms; "
        f"{s['ratio_to_cold_fk']:.2f} of a cold FK, {s['ratio_to_newton']:.2f} of its "
        f"Newton solve alone | ≤ 3 cold FK |",
        f"| 9 x 9 workspace slice | `python benchmarks/workspace.py` | "
        f"{w['slice_s']:.2f} s, every point with its verdicts | |",
        f"| 10,000 random reachable poses | `python benchmarks/workspace.py` | with every "
        f"point's verdicts: {w['poses_per_second_serial']:,.0f} poses/s on one core "
        f"({_range(w['poses_per_second_serial_spread'], ',.0f')}), "
        f"{w['poses_per_second_parallel']:,.0f} on {w['workers']} processes; "
        f"`verdicts=False`: {w['poses_per_second_serial_no_verdicts']:,.0f} on one core "
        f"({_range(w['poses_per_second_serial_no_verdicts_spread'], ',.0f')}), "
        f"{w['poses_per_second_parallel_no_verdicts']:,.0f} on {w['workers']} processes | "
        f"≥ 3,000 per core, ≥ 1.8x that on 2 |",
        f"| `pcm ik` as a fresh process | `python benchmarks/cli.py` | "
        f"{c['warm_s']:.2f} s ({_range(c['warm_s_spread'], '.2f')}; kernels: "
        f"{c['kernels'].split(' (')[0]}); the very first call (empty caches) "
        f"{c['cold_s']:.2f} s, {cold_jit} with the JIT forced (`PCM_KERNELS=jit`); the "
        f"wheel's ahead-of-time build {build} | ≤ 0.4 s; first call ≤ 1 s |",
        f"| dynamics, Till et al.'s scenario ({y['frames']} steps of 1/120 s, "
        f"{y['steps']} RK4 steps per rod) | `python benchmarks/dynamics.py` | real-time "
        f"factor {y['realtime_factor']:.1f} ({_range(y['realtime_factor_spread'], '.1f')}"
        f"); platform within {y['platform_error_mm']:.2g} mm of a 4x finer grid | ≥ 10 |",
        f"| live view: {v['moves']} IK moves to `pcm serve` over its WebSocket (loopback) "
        f"| `python benchmarks/serve.py` | round trip {v['median_roundtrip_ms']:.1f} ms "
        f"({_range(v['median_roundtrip_ms_spread'], '.1f')}), of which the server's "
        f"answer {v['server_solve_ms']:.1f} ms | < 10 ms |",
        f"| the wheel's portable kernels (x86-64-v3) against a build for this CPU, in turns "
        f"| `python benchmarks/portable.py` | trajectory: host / portable "
        f"{k['trajectory_host_over_portable']:.3f} ({k['portable']['trajectory']['median']:,.0f}"
        f" against {k['host']['trajectory']['median']:,.0f} solves/s); cold FK: portable / "
        f"host {k['fk_cold_portable_over_host']:.3f} | ≤ 1.10 |",
    ]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from", dest="source", type=Path, help="read DIR/NAME.json instead")
    p.add_argument("--save", type=Path, help="also write each benchmark's JSON to DIR")
    args = p.parse_args()
    data = {n: _load(n, args.source, args.save) for n in NAMES}
    machine = data["trajectory"]["machine"]
    print(f"<!-- generated by python benchmarks/readme_table.py: Python {machine['python']},"
          f" {machine['cpus']} cores -->")
    print("\n".join(rows(data)))


if __name__ == "__main__":
    main()
