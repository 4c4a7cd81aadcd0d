"""Which designs a study evaluates: a full grid of the values given, or a quasi-random
design of experiments over ranges (scipy.stats.qmc: Sobol' or Latin hypercube)."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np

from .keys import INTEGER_KEYS, KeyRefused, VALID_KEYS, apply, check_key

__all__ = ["parse_vary", "plan", "SAMPLERS"]

SAMPLERS = ("sobol", "lhs")


def parse_vary(items) -> dict:
    """{KEY: [values]} or {KEY: (lo, hi)} from "KEY=V1,V2,..." / "KEY=LO:HI" strings (a
    dict is checked and returned). ValueError naming the valid keys for a bad key, or
    saying what is wrong with the values."""
    if isinstance(items, dict):
        out = {}
        for k, v in items.items():
            out[k] = tuple(float(x) for x in v) if isinstance(v, tuple) else [float(x) for x in v]
    else:
        out = {}
        for s in items or ():
            key, eq, values = str(s).partition("=")
            key = key.strip()
            check_key(key)
            if not eq or not values.strip():
                raise ValueError(f"--vary {s!r}: expected KEY=V1,V2,... or KEY=LO:HI")
            try:
                if ":" in values:
                    lo, hi = (float(x) for x in values.split(":"))
                    out[key] = (lo, hi)
                else:
                    out[key] = [float(x) for x in values.split(",")]
            except ValueError:
                raise ValueError(f"--vary {s!r}: the values must be numbers (KEY=V1,V2,... or "
                                 f"KEY=LO:HI)") from None
    if not out:
        raise ValueError(f"give at least one parameter to vary; valid keys: "
                         f"{', '.join(VALID_KEYS)}")
    for key, v in out.items():
        check_key(key)
        if not all(math.isfinite(x) for x in v):
            raise ValueError(f"{key}: the values must be finite")
        if isinstance(v, tuple) and not (len(v) == 2 and v[0] < v[1]):
            raise ValueError(f"{key}: a range is LO:HI with LO < HI, got {v}")
        if isinstance(v, list) and len(set(v)) != len(v):
            raise ValueError(f"{key}: a value is given twice")
    return out


def plan(base: dict, vary: dict, samples: int | None = None, sampler: str = "sobol",
         seed: int = 0) -> list[dict]:
    """The parameter sets of a study, in a fixed order: the full grid of ``vary``'s lists
    (first key slowest), or ``samples`` points of ``sampler`` over its ranges (integer
    keys rounded). Each key is first tried on ``base`` (ValueError if it cannot apply
    there, e.g. a pattern key on a design that is no pattern)."""
    ranges = [k for k, v in vary.items() if isinstance(v, tuple)]
    if samples is None:
        if ranges:
            raise ValueError(f"{ranges[0]}: a range (LO:HI) needs --samples N; a grid takes "
                             f"values V1,V2,...")
        sets = [dict(zip(vary, combo)) for combo in itertools.product(*vary.values())]
    else:
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler: one of {', '.join(SAMPLERS)}, got {sampler!r}")
        if not isinstance(samples, int) or samples < 1:
            raise ValueError(f"samples: must be a whole number >= 1, got {samples!r}")
        lists = [k for k, v in vary.items() if not isinstance(v, tuple)]
        if lists:
            raise ValueError(f"{lists[0]}: with --samples every parameter is a range LO:HI")
        from scipy.stats import qmc
        d = len(vary)
        eng = qmc.Sobol(d, scramble=True, seed=seed) if sampler == "sobol" \
            else qmc.LatinHypercube(d, seed=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # Sobol' balance wants 2^m points
            u = eng.random(samples)
        lo = np.array([v[0] for v in vary.values()])
        hi = np.array([v[1] for v in vary.values()])
        x = qmc.scale(u, lo, hi)
        sets = []
        for row in x:
            p = {k: (float(round(v)) if k in INTEGER_KEYS else float(v))
                 for k, v in zip(vary, row)}
            sets.append(p)
    for key, v in vary.items():
        for x in v:
            try:
                apply(base, {key: x})
            except KeyRefused as e:
                raise ValueError(f"{key}: {e}") from None
    return sets
