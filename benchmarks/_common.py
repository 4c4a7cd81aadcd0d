"""Shared helpers for the benchmarks: argument parsing, warm-up, medians and spreads,
output (text or one JSON object)."""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys

import numpy as np


def parser(description: str) -> argparse.ArgumentParser:
    """The options every benchmark takes: --json, --runs, --quick."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--runs", type=int, default=5, help="repetitions; medians are reported")
    p.add_argument("--quick", action="store_true",
                   help="a short run (one repetition, a small problem) that CI runs so that "
                        "a broken benchmark fails; its figures are not measurements")
    return p


def parse(p: argparse.ArgumentParser):
    """Parse the command line; --quick sets --runs to 1."""
    args = p.parse_args()
    if args.runs < 1:
        p.error(f"--runs: expected at least 1, got {args.runs}")
    if args.quick:
        args.runs = 1
    return args


def machine() -> dict:
    return {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count()}


def spread(values) -> dict:
    """Median, min, max and count of a list of per-run figures."""
    v = [float(x) for x in values]
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "runs": len(v)}


def spread_text(values, fmt: str = ",.0f") -> str:
    s = spread(values)
    return (f"median {s['median']:{fmt}} over {s['runs']} runs (min {s['min']:{fmt}}, "
            f"max {s['max']:{fmt}})")


def _plain(x):
    """JSON for numpy scalars and arrays (a numpy bool is not JSON serialisable)."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def report(args, result: dict, lines: list[str], ok: bool) -> None:
    """Print the result as text or JSON; exit 1 if the benchmark's own check failed."""
    result = dict(result, accuracy_ok=bool(ok), quick=bool(args.quick), machine=machine())
    if args.json:
        print(json.dumps(result, indent=2, default=_plain))
    else:
        print("\n".join(lines))
        print("accuracy check: " + ("passed" if ok else "FAILED"))
    if not ok:
        sys.exit(1)


median = statistics.median
