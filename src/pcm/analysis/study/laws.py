"""Scaling laws and trade-offs over a study's designs.

Scaling: for each metric, a least-squares fit of log(metric) on the logs of every
numeric parameter varied over at least two positive values (one power law
metric = c prod_k x_k^a_k over all designs, failed ones and non-positive values left
out), so that a grid's other parameters do not bias an exponent; the exponents of the
parameters varied over at least three values are reported, each with its 95% interval
(Student's t on the fit's degrees of freedom; None without any) and the fit's residual
(root mean square of the natural-log residuals: 0.01 is a 1% scatter about the law).

Trade-offs: the Pareto set over objectives ("max:NAME" / "min:NAME") among the designs
that have every objective and satisfy every constraint ("NAME>=VALUE", <=, >, <, ==).
"""

from __future__ import annotations

import math
import operator
import re

import numpy as np

__all__ = ["fit_scaling", "parse_objectives", "parse_constraints", "feasible", "pareto"]

_OPS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt,
        "==": operator.eq}


def _usable(rows) -> list:
    return [r for r in rows if r["status"] != "failed"]


def fit_scaling(rows, varied: list, metrics) -> dict:
    """{metric: {key: {"exponent", "ci95": [lo, hi] or None, "residual", "points"}}} over
    ``rows`` (designs: parameters, metrics, status), for the keys of ``varied`` with at
    least three distinct positive values."""
    from scipy import stats
    rows = _usable(rows)
    values = {k: {r["parameters"].get(k) for r in rows} for k in varied}
    regress = [k for k in varied if len(values[k]) >= 2 and all(
        isinstance(v, (int, float)) and v > 0 for v in values[k])]
    report = [k for k in regress if len(values[k]) >= 3]
    out: dict = {}
    for m in metrics:
        pts = [r for r in rows if isinstance(r["metrics"].get(m), (int, float))
               and r["metrics"][m] > 0 and math.isfinite(r["metrics"][m])]
        if not report or not pts:
            continue
        X = np.array([[1.0] + [math.log(r["parameters"][k]) for k in regress] for r in pts])
        y = np.array([math.log(r["metrics"][m]) for r in pts])
        if np.linalg.matrix_rank(X) < X.shape[1]:
            continue
        coef, *_ = np.linalg.lstsq(X, y, rcond=None)
        res = y - X @ coef
        dof = len(y) - X.shape[1]
        rms = float(math.sqrt(np.mean(res ** 2)))
        cov = np.linalg.inv(X.T @ X) * (float(res @ res) / dof) if dof > 0 else None
        t = float(stats.t.ppf(0.975, dof)) if dof > 0 else None
        out[m] = {}
        for k in report:
            i = 1 + regress.index(k)
            a = float(coef[i])
            ci = [a - t * math.sqrt(cov[i, i]), a + t * math.sqrt(cov[i, i])] \
                if cov is not None and t is not None else None
            out[m][k] = {"exponent": a, "ci95": ci, "residual": rms, "points": len(pts)}
    return out


def parse_objectives(items) -> list[tuple[str, str]]:
    """[("max" | "min", metric)] from "max:NAME" strings (ValueError otherwise)."""
    out = []
    for s in items or ():
        sense, _, name = str(s).partition(":")
        if sense not in ("max", "min") or not name:
            raise ValueError(f"objective {s!r}: expected max:METRIC or min:METRIC")
        out.append((sense, name))
    return out


def parse_constraints(items) -> list[tuple[str, str, float]]:
    """[(metric, op, value)] from "NAME>=VALUE" strings (ValueError otherwise)."""
    out = []
    for s in items or ():
        m = re.fullmatch(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*(>=|<=|==|>|<)\s*(\S+)\s*", str(s))
        value: float | None = None
        if m is not None:
            try:
                value = float(m.group(3))
            except ValueError:
                pass
        if m is None or value is None or not math.isfinite(value):
            raise ValueError(f"constraint {s!r}: expected METRIC>=VALUE (or <=, >, <, ==)")
        out.append((m.group(1), m.group(2), value))
    return out


def feasible(row: dict, objectives, constraints) -> bool:
    """Not failed, every objective's metric known, every constraint met."""
    if row["status"] == "failed":
        return False
    mets = row["metrics"]
    if any(mets.get(name) is None for _, name in objectives):
        return False
    return all(mets.get(name) is not None and _OPS[op](mets[name], v)
               for name, op, v in constraints)


def pareto(rows, objectives, constraints=()) -> list[str]:
    """Ids of the feasible designs that no other feasible design dominates (at least as
    good in every objective, better in one), in the rows' order."""
    if not objectives:
        return []
    ok = [r for r in rows if feasible(r, objectives, constraints)]
    sign = np.array([1.0 if s == "max" else -1.0 for s, _ in objectives])
    F = np.array([[r["metrics"][n] for _, n in objectives] for r in ok]).reshape(
        len(ok), len(objectives)) * sign
    keep = []
    for i, r in enumerate(ok):
        dominated = np.any(np.all(F >= F[i], axis=1) & np.any(F > F[i], axis=1))
        if not dominated:
            keep.append(r["id"])
    return keep


_FORCE = ("critical_load_z_N", "critical_load_min_N", "max_tension_N")
_STIFF = ("stiffness_min_translational_N_per_mm", "stiffness_max_translational_N_per_mm")
_ROT = ("stiffness_min_rotational_Nmm_per_rad",)
_FREQ = ("first_frequency_hz", "second_frequency_hz")
_SAME = ("condition_number", "max_bending_strain", "workspace_volume_mm3")
#: The exact exponents physics gives without gravity (and without distributed loads or a
#: tension limit): {key: {metric: exponent}}. Multiplying E and every load by k leaves
#: every equilibrium as it is (force-like metrics and stiffness ~ E, frequencies ~
#: sqrt(E / rho)); multiplying every length by s, the plate's mass by s^3 and its
#: inertia by s^5 at the same E and density makes forces ~ s^2, moments ~ s^3,
#: translational stiffness ~ s, rotational ~ s^3, frequencies ~ 1/s, volumes and masses
#: ~ s^3. With gravity these laws break, and the deviation is the answer.
EXACT_LAWS = {
    "rod.youngs_modulus_GPa": {**{m: 1.0 for m in _FORCE + _STIFF + _ROT},
                               **{m: 0.5 for m in _FREQ},
                               **{m: 0.0 for m in _SAME + ("mass_kg",)}},
    "scale": {**{m: 2.0 for m in _FORCE}, **{m: 1.0 for m in _STIFF},
              **{m: 3.0 for m in _ROT}, **{m: -1.0 for m in _FREQ},
              "condition_number": 0.0, "max_bending_strain": 0.0,
              "workspace_volume_mm3": 3.0, "mass_kg": 3.0},
}


def with_exact_laws(scaling: dict, gravity_free: bool) -> dict:
    """``scaling`` with, where :data:`EXACT_LAWS` has one, the law's ``exact`` exponent
    and the fit's ``deviation`` from it (``exact_holds``: whether the design is free of
    gravity, so that the law is exact)."""
    for m, by_key in scaling.items():
        for k, fit in by_key.items():
            law = EXACT_LAWS.get(k, {}).get(m)
            if law is not None:
                fit.update(exact=law, deviation=fit["exponent"] - law,
                           exact_holds=gravity_free)
    return scaling
