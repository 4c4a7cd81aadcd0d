"""Quasistatic load sweeps and critical loads (paper Fig. 7; issue 4, first part).

A load F = lambda * direction (N, base frame, at the platform-frame origin; optionally
with a moment lambda * moment_direction, N m) grows in steps with the leg lengths held;
each forward kinematics solve is warm-started from the last converged one and every
equilibrium gets the stability test of :mod:`pcm.analysis.stability`. The critical load
is then bracketed between the last stable and the first unstable (or unconverged) step
and refined by bisection.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..design import Design
from ..statics import Solution, forward
from .stability import StabilityReport, platform_modes, stability

__all__ = ["LoadSweep", "load_sweep", "CriticalLoad", "critical_load"]


@dataclass(frozen=True, eq=False)
class LoadSweep:
    """loads (k,) N along the direction; position (k, 3) m; displacement (k, 3) m from
    the unloaded pose; rotvec (k, 3) rad; tensions (k, n) N; converged, stable (k,) bool;
    min_eigenvalue (k,) of the scaled platform stiffness. NaN where not converged."""

    direction: np.ndarray
    loads: np.ndarray
    position: np.ndarray
    displacement: np.ndarray
    rotvec: np.ndarray
    tensions: np.ndarray
    converged: np.ndarray
    stable: np.ndarray
    min_eigenvalue: np.ndarray


def _unit(v, name) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.linalg.norm(v) > 0:
        raise ValueError(f"{name}: expected a finite non-zero 3-vector, got {v.tolist()}")
    return v / np.linalg.norm(v)


def _solve(design, lengths, lam, direction, mdir, guess):
    M = None if mdir is None else lam * mdir
    s = forward(design, lengths, force=lam * direction, moment=M, guess=guess)
    if not s.converged and guess is not None:
        s = forward(design, lengths, force=lam * direction, moment=M)
    return s


def load_sweep(design: Design, lengths, direction, max_load: float, steps: int = 20,
               moment_direction=None,
               progress: Callable[[int, int], None] | None = None) -> LoadSweep:
    """Sweep the load magnitude from 0 to max_load (N) in ``steps`` steps, at leg lengths
    (m), along ``direction`` (base frame, through the platform-frame origin; a moment
    ``moment_direction`` N m per N of load may be added). progress: called as
    progress(done, total) after each step."""
    if not (np.isfinite(max_load) and max_load > 0):
        raise ValueError(f"max_load: must be finite and > 0, got {max_load!r}")
    if steps < 1:
        raise ValueError(f"steps: must be >= 1, got {steps}")
    direction = _unit(direction, "direction")
    mdir = None if moment_direction is None else np.asarray(moment_direction, float)
    lengths = np.asarray(lengths, dtype=float)
    n = design.n_legs
    loads = np.linspace(0.0, max_load, steps + 1)
    k = loads.size
    pos = np.full((k, 3), np.nan)
    rot = np.full((k, 3), np.nan)
    ten = np.full((k, n), np.nan)
    conv = np.zeros(k, dtype=bool)
    stab = np.zeros(k, dtype=bool)
    emin = np.full(k, np.nan)
    prev = None
    for i, lam in enumerate(loads):
        s = _solve(design, lengths, lam, direction, mdir, prev)
        conv[i] = s.converged
        if s.converged:
            r = stability(s)
            pos[i], rot[i], ten[i] = s.position, s.rotvec, s.tensions
            stab[i] = r.stable
            emin[i] = r.platform_eigenvalues.min()
            prev = s
        if progress is not None:
            progress(i + 1, k)
    disp = pos - pos[0] if conv[0] else np.full_like(pos, np.nan)
    return LoadSweep(direction, loads, pos, disp, rot, ten, conv, stab, emin)


@dataclass(frozen=True, eq=False)
class CriticalLoad:
    """critical_load (N) within tol; kind: "bifurcation" (the path of equilibria goes on
    to larger loads but unstable), "limit point" (the path turns back in the load: a
    fold, where the robot under a growing load snaps) or "none" (stable up to max_load);
    told apart by a short pseudo-arclength continuation through the critical point.
    mode: the lowest eigenvector of the scaled platform stiffness, [dp / l; dphi (rad)]
    with l the mean leg length, unit norm (the platform's buckling motion), or None.
    solution: the last stable equilibrium; report: its stability. jump: at a limit
    point, a stable equilibrium just past the critical load reached from the fold (FK
    warm-started there), the state the robot snaps to, or None."""

    critical_load: float
    kind: str
    mode: np.ndarray | None
    solution: Solution | None
    report: StabilityReport | None
    legs_buckled: list
    jump: Solution | None = None


def critical_load(design: Design, lengths, direction, max_load: float, steps: int = 40,
                  tol: float = 1e-4, moment_direction=None,
                  progress: Callable[[int, int], None] | None = None) -> CriticalLoad:
    """Smallest load (N) along ``direction`` (base frame, through the platform-frame
    origin; with ``moment_direction`` N m per N) at which the equilibrium of the leg
    lengths (m) stops being stable (or stops existing), searched up to max_load: a sweep
    of ``steps`` steps brackets it, bisection refines it to ``tol`` relative, and a short
    continuation through it tells a limit point from a bifurcation. progress: called as
    progress(done, total) over the sweep steps and the bisection."""
    n_bis = int(np.ceil(np.log2(1.0 / tol))) + 2
    total = steps + 1 + n_bis

    def tick(i):
        if progress is not None:
            progress(min(i, total), total)

    sw = load_sweep(design, lengths, direction, max_load, steps, moment_direction,
                    progress=lambda i, k: tick(i))
    direction = sw.direction
    mdir = None if moment_direction is None else np.asarray(moment_direction, float)
    lengths = np.asarray(lengths, dtype=float)
    ok = sw.converged & sw.stable
    if ok.all():
        tick(total)
        return CriticalLoad(float("inf"), "none", None, None, None, [])
    first_bad = int(np.argmin(ok))
    if first_bad == 0:
        raise ValueError("the unloaded equilibrium is already unstable or not found")
    lo, hi = sw.loads[first_bad - 1], sw.loads[first_bad]
    good = _solve(design, lengths, lo, direction, mdir, None)
    rep = stability(good)
    done = steps + 1
    while hi - lo > tol * hi:
        done += 1
        tick(done)
        mid = 0.5 * (lo + hi)
        s = _solve(design, lengths, mid, direction, mdir, good)
        r = stability(s) if s.converged else None
        if r is not None and r.stable:
            lo, good, rep = mid, s, r
        else:
            hi = mid
    beyond = _solve(design, lengths, hi * (1 + 10 * tol), direction, mdir, good)
    kind = _kind(design, lengths, direction, mdir, good, hi)
    if kind is None:  # the continuation did not get through: judge by the FK solve
        kind = "bifurcation" if beyond.converged else "limit point"
    rep_beyond = stability(beyond) if beyond.converged else None
    jump = None
    if kind == "limit point":
        if rep_beyond is not None and rep_beyond.stable:
            jump = beyond
        else:  # follow the path round the fold until it is stable again at this load
            from .continuation import continuation
            jump = continuation(design, lengths, direction, 3.0 * hi, moment_direction=mdir,
                                start=good, max_points=150).jump
    # past a bifurcation the path goes on nearby: which legs buckle with their ends held
    # there; past a limit point ``beyond`` is a distant state, which says nothing
    legs = [i + 1 for i, c in enumerate(rep_beyond.conjugate_points if
                                          rep_beyond is not None and kind == "bifurcation"
                                          else []) if c]
    mode = platform_modes(good)[1][:, 0]
    tick(total)
    return CriticalLoad(0.5 * (lo + hi), kind, mode, good, rep, legs, jump)


def _kind(design, lengths, direction, mdir, good, hi):
    """"limit point" if the path of equilibria through the last stable state ``good``
    turns back in the load where it loses stability, "bifurcation" if it goes on to
    larger loads, None if a short continuation finds no loss of stability."""
    from .continuation import continuation, turns_back
    br = continuation(design, lengths, direction, 2.0 * hi, moment_direction=mdir,
                      start=good, ds=0.02, ds_max=0.2, max_points=12)
    bad = np.flatnonzero(~br.stable)
    if bad.size == 0:
        return None
    return "limit point" if turns_back(br.loads, int(bad[0])) else "bifurcation"
