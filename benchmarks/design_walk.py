"""Walk a design argument through the code: which modules ask the Design for what.

Runs ``critical_load`` on the prototype (the buckling analysis of the README: -z, 12
load steps) under a profiler hook and records every call of a pcm function that is
handed the design object itself as an argument, once per call site (the caller's line
and the function called: the walk through the code, not the loop counts), in the order
of first call. Consecutive records in one module are one *stay*; the report counts the stays, the entries into each module,
the *climbs* (a stay in a higher wing than the one before: model < io < engine < solver
< analysis < app) and the *returns* (a stay in a module already left).

    python benchmarks/design_walk.py [--json]

Issue 31 asks that the walk enters ``pcm.engine.packing`` at most 3 times: the design
packed once into the kernels' arrays, which then travel instead of the design.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import pcm
from pcm.analysis.loading import critical_load

WINGS = ["model", "io", "engine", "solver", "analysis", "app"]


def walk(design) -> list[tuple[str, str]]:
    """(module, function) of each call site that hands ``design`` to a pcm function, in
    order of first call."""
    seen: set = set()
    order: list[tuple[str, str]] = []

    def hook(frame, event, arg):
        if event != "call":
            return
        code = frame.f_code
        module = frame.f_globals.get("__name__", "")
        caller = frame.f_back
        site = (caller.f_code, caller.f_lineno, code) if caller is not None else code
        if not module.startswith("pcm") or site in seen:
            return
        names = code.co_varnames[:code.co_argcount + code.co_kwonlyargcount]
        if any(frame.f_locals.get(n) is design for n in names):
            seen.add(site)
            order.append((module, code.co_qualname))

    sys.setprofile(hook)
    try:
        critical_load(design, np.full(design.n_legs, 0.406), [0, 0, -1], 40.0, 12)
    finally:
        sys.setprofile(None)
    return order


def summary(order: list[tuple[str, str]]) -> dict:
    """Stays, entries per module, climbs and returns of a walk."""
    stays: list[str] = []
    for module, _ in order:
        if not stays or stays[-1] != module:
            stays.append(module)

    def wing(m):
        parts = m.split(".")
        return WINGS.index(parts[1]) if len(parts) > 1 and parts[1] in WINGS else -1

    climbs = sum(1 for a, b in zip(stays, stays[1:]) if wing(b) > wing(a))
    returns = sum(1 for i, m in enumerate(stays) if m in stays[:i])
    entries: dict[str, int] = {}
    for m in stays:
        entries[m] = entries.get(m, 0) + 1
    return {"functions": len(order), "stays": len(stays), "rooms": len(entries),
            "climbs": climbs, "returns": returns, "entries": entries,
            "packing_entries": entries.get("pcm.engine.packing", 0),
            "walk": [f"{m}:{f}" for m, f in order]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the whole walk as JSON")
    args = ap.parse_args(argv)
    design = pcm.load_design()
    critical_load(design, np.full(6, 0.406), [0, 0, -1], 40.0, 12)   # compile, warm caches
    s = summary(walk(pcm.load_design()))
    if args.json:
        print(json.dumps(s, indent=1))
        return 0
    print(f"critical_load's design: {s['functions']} call sites, {s['stays']} stays in "
          f"{s['rooms']} modules, {s['climbs']} climbs back up, {s['returns']} returns to "
          f"a module already left; pcm.engine.packing entered {s['packing_entries']} times")
    for m, k in sorted(s["entries"].items(), key=lambda x: -x[1]):
        print(f"  {k:3d}  {m}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
