"""Quasistatic load sweeps and critical loads (paper Fig. 7).

A load F = lambda * direction (N, base frame, at the platform-frame origin; optionally
with a moment lambda * moment_direction, N m) grows in steps with the leg lengths held.
Each step continues the last converged equilibrium to the new load (the solver's warm
start: no step jumps to another branch, see :func:`pcm.solver.statics.solve`), and every
equilibrium carries its verdicts. Where the branch ends (a fold) the next steps are
solved cold: an answer there is marked as a jump (``jump``: not connected to the branch
followed so far) and the sweep goes on along the branch it landed on.

The critical load is the refined stability boundary of the branch followed from zero
load: bracketed between its last stable step and the next step that is unstable, not
converged or jumped, and refined by bisection with warm solves continued from the last
stable one (never cold re-solves, which can land on another branch). Whether it is a
limit point or a bifurcation is told by a short pseudo-arclength continuation through
it, or, when that does not get through, by the left null vector of the Jacobian there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..model.design import Design
from ..model.limits import check_range
from ..solver.results import ConvergenceError, Solution
from ..solver.statics import forward
from ..solver.verdicts import StabilityReport
from .. import io
from .continuation import (continuation, jump_dict, load_derivative, path_rows, path_table,
                           turns_back, load_directions, write_path_csv)
from .stability import linearise, platform_modes

__all__ = ["LoadSweep", "load_sweep", "CriticalLoad", "critical_load", "StrainLimit",
           "strain_limit", "safe_load", "LOAD_DIRECTIONS", "LOAD_SPAN", "euler_load"]


@dataclass(frozen=True, eq=False)
class LoadSweep:
    """loads (k,) N along the direction; position (k, 3) m; displacement (k, 3) m from
    the unloaded pose; rotvec (k, 3) rad; tensions (k, n) N; converged, stable (k,) bool;
    jump (k,) bool: the step is not connected to the branch followed up to the step
    before (the robot would snap); flags: k tuples of flag names (empty where not
    converged); min_eigenvalue (k,) of the scaled platform stiffness; solutions: the k
    Solutions; moment_direction (3,) N m per N of load, or None. NaN where not
    converged. Its critical load: :func:`critical_load` with ``sweep=``."""

    direction: np.ndarray
    loads: np.ndarray
    position: np.ndarray
    displacement: np.ndarray
    rotvec: np.ndarray
    tensions: np.ndarray
    converged: np.ndarray
    stable: np.ndarray
    jump: np.ndarray
    flags: list
    min_eigenvalue: np.ndarray
    solutions: list
    moment_direction: np.ndarray | None = None

    def rows(self) -> list[dict]:
        """The steps as :func:`pcm.analysis.continuation.path_rows` (user units)."""
        return path_rows(self.loads, self.converged, self.stable, self.position,
                         self.displacement, self.rotvec, self.tensions, self.flags, self.jump)

    def to_dict(self) -> dict:
        """JSON-ready, user units: direction and steps (:meth:`rows`)."""
        return {"direction": io.to_list(self.direction), "steps": self.rows()}

    def to_csv(self, path) -> None:
        """One row per step (see :func:`pcm.analysis.continuation.write_path_csv`).
        Raises OSError."""
        write_path_csv(self.rows(), path)

    @property
    def n_failed(self) -> int:
        """How many steps did not converge."""
        return int(np.count_nonzero(~self.converged))

    @property
    def n_flagged(self) -> int:
        """How many steps are flagged or jumps (converged, but suspect)."""
        return sum(bool(r["flags"] or r["jump"]) for r in self.rows())

    def text(self, title: str = "load sweep", critical: CriticalLoad | None = None) -> str:
        """The steps for people (:func:`pcm.analysis.continuation.path_table`), and with
        ``critical`` (:func:`critical_load` of this sweep) a line on the critical load."""
        text = f"{title} along {np.round(self.direction, 4).tolist()}\n" + path_table(self.rows())
        crit = None if critical is None else critical.to_dict()["critical_load_N"]
        if critical is not None and crit is None:
            text += f"\nstable up to {self.loads[-1]:g} N"
        elif critical is not None:
            text += (f"\ncritical load {crit:.4f} N ({critical.kind}): the stability "
                     f"boundary of the branch followed from zero load")
        return text


def _solve(design, lengths, lam, direction, mdir, guess, fallback=True):
    """FK at load lam (N), continued from ``guess`` (or cold)."""
    M = None if mdir is None else lam * mdir
    return forward(design, lengths, force=lam * direction, moment=M, guess=guess,
                   fallback=fallback)


#: Most load steps of a sweep (a mistyped huge count would run for hours).
MAX_LOAD_STEPS = 10_000

#: Critical loads are searched up to this many times n x 4 pi^2 EI / L^2 (n clamped-
#: clamped Euler columns of the mean EI and reference length).
LOAD_SPAN = 2.0
#: (label, force direction, True for a torsion: the moment direction (0, 0, r) with r the
#: platform radius, the force direction zero).
LOAD_DIRECTIONS = (("-z", (0, 0, -1), False), ("+x", (1, 0, 0), False),
                   ("-x", (-1, 0, 0), False), ("+y", (0, 1, 0), False),
                   ("-y", (0, -1, 0), False), ("torsion about +z", (0, 0, 0), True))


def euler_load(design: Design, lengths) -> float:
    """n x 4 pi^2 EI / L^2 (N): the Euler load of the design's n legs as clamped-clamped
    columns of the mean bending stiffness EI (N m^2) and the mean rod length L (m) at the
    commanded ``lengths`` (m; :meth:`~pcm.model.design.Design.rod_lengths`), the scale
    that LOAD_SPAN multiplies."""
    EI = float(np.mean([leg.rod.EI for leg in design.legs]))
    return design.n_legs * 4 * np.pi ** 2 * EI / float(np.mean(design.rod_lengths(lengths))) ** 2


def load_sweep(design: Design, lengths, direction, max_load: float, steps: int = 20,
               moment_direction=None,
               progress: Callable[[int, int], None] | None = None,
               stop_at_loss: bool = False) -> LoadSweep:
    """Sweep the load magnitude from 0 to max_load (N) in ``steps`` steps, at leg lengths
    (m), along ``direction`` (base frame, through the platform-frame origin; a moment
    ``moment_direction`` N m per N of load may be added). Each step continues the last
    converged one (module doc). progress: called as progress(done, total) after each
    step. stop_at_loss: end the sweep at the first step that is not a stable state on
    the branch followed (unstable, not converged or a jump), so that it holds the steps
    up to that one only (what bracketing a critical load needs: past a fold every step
    would search far for an equilibrium). Raises ConvergenceError if the unloaded
    equilibrium is not found."""
    if not (np.isfinite(max_load) and max_load > 0):
        raise ValueError(f"max_load: must be finite and > 0, got {max_load!r}")
    check_range("steps", steps, 1, MAX_LOAD_STEPS)
    direction, mdir = load_directions(direction, moment_direction)
    lengths = np.asarray(lengths, dtype=float)
    n = design.n_legs
    loads = np.linspace(0.0, max_load, steps + 1)
    k = loads.size
    pos = np.full((k, 3), np.nan)
    rot = np.full((k, 3), np.nan)
    ten = np.full((k, n), np.nan)
    conv = np.zeros(k, dtype=bool)
    stab = np.zeros(k, dtype=bool)
    jump = np.zeros(k, dtype=bool)
    flags: list = [()] * k
    emin = np.full(k, np.nan)
    sols: list = [None] * k
    prev = None
    for i, lam in enumerate(loads):
        s = _solve(design, lengths, lam, direction, mdir, prev)
        if i == 0 and not s.converged:
            raise ConvergenceError(s, f"load sweep: the unloaded equilibrium was not found; "
                                   f"{s.message}")
        sols[i] = s
        conv[i] = s.converged
        if s.converged:
            pos[i], rot[i], ten[i] = s.position, s.rotvec, s.tensions
            stab[i] = bool(s.stable)
            emin[i] = s.stability.platform_eigenvalues.min()
            # a step from the branch followed that lands elsewhere is a jump; the first
            # step is judged against the reference configuration
            jump[i] = prev is not None and s.on_branch is False
            flags[i] = tuple(f.value for f in s.flags)
            prev = s
        if progress is not None:
            progress(i + 1, k)
        if stop_at_loss and not (conv[i] and stab[i] and not jump[i]):
            k = i + 1
            break
    disp = pos[:k] - pos[0]
    return LoadSweep(direction, loads[:k], pos[:k], disp, rot[:k], ten[:k], conv[:k],
                     stab[:k], jump[:k], flags[:k], emin[:k], sols[:k], mdir)


@dataclass(frozen=True, eq=False)
class CriticalLoad:
    """critical_load (N) within tol; kind: "bifurcation" (the path of equilibria goes on
    to larger loads but unstable), "limit point" (the path turns back in the load: a
    fold, where the robot under a growing load snaps), "none" (stable up to max_load) or
    "unstable unloaded" (critical_load 0: the unloaded equilibrium is not stable).
    mode: the lowest eigenvector of the scaled platform stiffness, [dp / l; dphi (rad)]
    with l the mean leg length, unit norm (the platform's buckling motion), or None.
    solution: the last stable equilibrium; report: its stability. jump: at a limit
    point, the stable equilibrium the robot snaps to (found on the path traced round the
    fold), or None. sweep: the load sweep the bracket came from (when critical_load made
    it: up to the first step past the critical load only)."""

    critical_load: float
    kind: str
    mode: np.ndarray | None
    solution: Solution | None
    report: StabilityReport | None
    legs_buckled: list
    jump: Solution | None = None
    sweep: LoadSweep | None = None

    MODE_UNITS = "[dp / mean leg length; dphi (rad)], unit norm, base frame"

    def to_dict(self) -> dict:
        """JSON-ready, user units: critical_load_N (null when stable throughout), kind,
        mode_scaled (MODE_UNITS), legs_buckled (numbered from 1), jump (the snap-through
        target: load_N, position_mm, rotation_deg, tensions_N and its verdicts)."""
        d = self.sweep.direction if self.sweep is not None else np.zeros(3)
        p0 = self.sweep.position[0] if self.sweep is not None else np.zeros(3)
        return {"critical_load_N": (float(self.critical_load)
                                    if np.isfinite(self.critical_load) else None),
                "kind": self.kind,
                "mode_scaled": None if self.mode is None else io.to_list(self.mode),
                "mode_units": self.MODE_UNITS, "legs_buckled": list(self.legs_buckled),
                "jump": jump_dict(self.jump, d, p0)}

    def text(self, title: str = "") -> str:
        """The critical load for people: value and kind, the mode, the legs that
        buckle, the state the robot snaps to."""
        if self.kind == "none":
            return f"{title}stable up to the largest load"
        d = self.to_dict()
        assert self.mode is not None    # critical_load gives a mode to every kind but none
        lines = [f"{title}critical load {self.critical_load:.4f} N ({self.kind})",
                 f"  mode [dx, dy, dz] / leg length, [drx, dry, drz] (rad), unit norm: "
                 f"{np.round(self.mode, 4).tolist()}"]
        if self.legs_buckled:
            lines.append(f"  legs buckling with ends held just past it: {self.legs_buckled}")
        if d["jump"] is not None:
            lines.append(f"  snaps to: position {np.round(d['jump']['position_mm'], 3).tolist()}"
                         f" mm, rotation {np.round(d['jump']['rotation_deg'], 3).tolist()} deg")
        return "\n".join(lines)


def _bracket(sw: LoadSweep):
    """Index of the last step of the branch followed from zero load that is stable, with
    the next one unstable, not converged or jumped; None if all are stable."""
    ok = sw.converged & sw.stable & ~sw.jump
    if ok.all():
        return None
    return int(np.argmin(ok)) - 1


def critical_load(design: Design, lengths, direction, max_load: float, steps: int = 40,
                  tol: float = 1e-4, moment_direction=None,
                  progress: Callable[[int, int], None] | None = None,
                  sweep: LoadSweep | None = None) -> CriticalLoad:
    """Smallest load (N) along ``direction`` (base frame, through the platform-frame
    origin; with ``moment_direction`` N m per N) at which the equilibrium of the leg
    lengths (m), followed from zero load, stops being stable (or stops existing),
    searched up to max_load: a sweep of ``steps`` steps (or ``sweep``, one already made)
    brackets it, bisection with warm solves refines it to ``tol`` relative, and a short
    continuation through it tells a limit point from a bifurcation. progress: called as
    progress(done, total) over the sweep steps and the bisection."""
    check_range("steps", steps, 1, MAX_LOAD_STEPS)
    n_bis = int(np.ceil(np.log2(1.0 / tol))) + 2
    total = (0 if sweep is not None else steps + 1) + n_bis

    def tick(i):
        if progress is not None:
            progress(min(i, total), total)

    sw = sweep if sweep is not None else load_sweep(
        design, lengths, direction, max_load, steps, moment_direction,
        progress=lambda i, k: tick(i), stop_at_loss=True)
    done = 0 if sweep is not None else steps + 1
    direction = sw.direction
    mdir = None if moment_direction is None else np.asarray(moment_direction, float)
    lengths = np.asarray(lengths, dtype=float)
    last = _bracket(sw)
    if last is None:
        tick(total)
        return CriticalLoad(float("inf"), "none", None, None, None, [], sweep=sw)
    if last < 0:
        s0 = sw.solutions[0]
        tick(total)
        return CriticalLoad(0.0, "unstable unloaded", platform_modes(s0)[1][:, 0], s0,
                            s0.stability, [], sweep=sw)
    lo, hi = sw.loads[last], sw.loads[last + 1]
    good = sw.solutions[last]
    while hi - lo > tol * hi:
        done += 1
        tick(done)
        mid = 0.5 * (lo + hi)
        s = _solve(design, lengths, mid, direction, mdir, good, fallback=False)
        if s.converged and s.on_branch and s.stable:
            lo, good = mid, s
        else:
            hi = mid
    beyond = _solve(design, lengths, hi * (1 + 10 * tol), direction, mdir, good,
                    fallback=False)
    kind = _kind(design, lengths, direction, mdir, good, hi)
    jump = None
    if kind == "limit point":
        jump = continuation(design, lengths, direction, 3.0 * hi, moment_direction=mdir,
                            start=good, max_points=150).jump
    # past a bifurcation the path goes on nearby: which legs buckle with their ends held
    # there; past a limit point there is nothing nearby to say it
    legs = []
    if kind == "bifurcation" and beyond.converged and beyond.stability is not None:
        legs = [i + 1 for i, c in enumerate(beyond.stability.conjugate_points) if len(c)]
    mode = platform_modes(good)[1][:, 0]
    tick(total)
    return CriticalLoad(0.5 * (lo + hi), kind, mode, good, good.stability, legs, jump, sw)


def _kind(design, lengths, direction, mdir, good, hi) -> str:
    """"limit point" if the path of equilibria through the last stable state ``good``
    turns back in the load where it loses stability, "bifurcation" if it goes on to
    larger loads. A short continuation decides; if it finds no loss of stability, the
    left null vector psi of the Jacobian at ``good`` does: at a fold the load enters the
    singular direction (psi . dr/dlambda != 0), at a bifurcation it does not."""
    br = continuation(design, lengths, direction, 2.0 * hi, moment_direction=mdir,
                      start=good, ds=0.02, ds_max=0.2, max_points=12)
    bad = np.flatnonzero(~br.stable)
    if bad.size:
        return "limit point" if turns_back(br.loads, int(bad[0])) else "bifurcation"
    lin = linearise(good)
    U = np.linalg.svd(lin.J)[0]
    r_lam = load_derivative(good, direction, mdir)
    return "limit point" if abs(U[:, -1] @ r_lam) > 1e-3 * np.linalg.norm(r_lam) \
        else "bifurcation"


@dataclass(frozen=True, eq=False)
class StrainLimit:
    """The load at which the material's limit is reached along a load sweep's branch.

    load_N: the smallest load (N, along the sweep's direction) at which a leg's largest
    equivalent strain (:mod:`pcm.solver.strain`) reaches its rod's ``yield_strain``,
    within the bisection's tolerance (0: the unloaded state is already beyond it; inf:
    no step of the sweep reaches it, or no rod sets a limit); leg: that leg (from 1, or
    None); strain, yield_strain: its equivalent strain there and its limit
    (dimensionless); solution: the equilibrium found at load_N (None with inf)."""

    load_N: float
    leg: int | None
    strain: float
    yield_strain: float
    solution: Solution | None

    @property
    def reached(self) -> bool:
        """True when the limit is reached along the sweep."""
        return bool(np.isfinite(self.load_N))


def _strain_ratio(s: Solution, limits: np.ndarray) -> tuple[float, int]:
    """(largest equivalent strain / yield strain over the legs that set a limit, the
    leg index) of a converged solution."""
    q = np.where(np.isnan(limits), -np.inf, s.strain.equivalent / np.where(
        np.isnan(limits), 1.0, limits))
    i = int(np.argmax(q))
    return float(q[i]), i


def strain_limit(sweep: LoadSweep, tol: float = 1e-4,
                 critical: CriticalLoad | None = None) -> StrainLimit:
    """Where the legs along a load sweep's branch first reach their rods' yield_strain.

    The branch: the sweep's steps followed from zero load up to the first that is
    unstable, not converged or a jump, that step too when it converged on the branch
    (past a bifurcation the branch goes on, unstable), and ``critical``'s last stable
    state (:func:`critical_load` of this sweep) where given. The first of these whose
    strain reaches the limit brackets it with the one before, and bisection with warm
    solves continued from the lower one refines it to ``tol`` relative. Rods without a
    limit are not tested. A strain limit past the critical load is still returned:
    :func:`safe_load` takes the smaller."""
    s0 = sweep.solutions[0]
    design, lengths = s0.design, s0.lengths
    limits = design.yield_strains
    none = StrainLimit(float("inf"), None, float("nan"), float("nan"), None)
    if np.isnan(limits).all():
        return none
    ok = sweep.converged & sweep.stable & ~sweep.jump
    end = len(ok) if ok.all() else int(np.argmin(ok))
    points = [(float(sweep.loads[j]), sweep.solutions[j]) for j in range(end)]
    if end < len(ok) and sweep.converged[end] and not sweep.jump[end]:
        points.append((float(sweep.loads[end]), sweep.solutions[end]))
    if critical is not None and critical.solution is not None:
        points.append((_load_of(critical.solution, sweep), critical.solution))
    points.sort(key=lambda t: t[0])
    for j, (lam, s) in enumerate(points):
        q, i = _strain_ratio(s, limits)
        if q >= 1.0:
            break
    else:
        return none
    if j == 0:
        return StrainLimit(0.0, i + 1, float(s.strain.equivalent[i]), float(limits[i]), s)
    (lo, good), (hi, top) = points[j - 1], points[j]
    mdir = sweep.moment_direction
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        s = _solve(design, lengths, mid, sweep.direction, mdir, good, fallback=False)
        if s.converged and s.on_branch and _strain_ratio(s, limits)[0] < 1.0:
            lo, good = mid, s
        else:
            hi = mid
            if s.converged:
                top = s
    q, i = _strain_ratio(top, limits)
    return StrainLimit(0.5 * (lo + hi), i + 1, float(top.strain.equivalent[i]),
                       float(limits[i]), top)


def _load_of(s: Solution, sweep: LoadSweep) -> float:
    """The load (N) of a solution along the sweep's direction: its applied force along
    the direction, or for a pure moment its moment along the moment direction."""
    if np.any(sweep.direction):
        return float(np.dot(s.force, sweep.direction))
    m = sweep.moment_direction
    assert m is not None    # a zero force direction is allowed for a pure moment only
    return float(np.dot(s.moment, m) / np.dot(m, m))


def safe_load(critical: CriticalLoad, strain: StrainLimit) -> tuple[float, str]:
    """The largest load of a direction that is both stable and within the material's
    limit (N): the smaller of the critical load and the strain limit, and which binds
    ("stability", "strain"; "none" when neither is reached: inf)."""
    if not strain.reached and critical.kind == "none":
        return float("inf"), "none"
    if strain.load_N < critical.critical_load:
        return float(strain.load_N), "strain"
    return float(critical.critical_load), "stability"

