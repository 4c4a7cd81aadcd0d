"""Shared helpers for the benchmarks: argument parsing, medians, output."""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--runs", type=int, default=5, help="repetitions; medians are reported")
    return p


def machine() -> dict:
    import os
    return {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count()}


def report(args, result: dict, lines: list[str], ok: bool) -> None:
    """Print the result as text or JSON; exit 1 if the benchmark's own check failed."""
    result = dict(result, accuracy_ok=bool(ok), machine=machine())
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("\n".join(lines))
        print("accuracy check: " + ("passed" if ok else "FAILED"))
    if not ok:
        sys.exit(1)


median = statistics.median
