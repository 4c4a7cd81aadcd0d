"""Pseudo-arclength continuation of equilibria in the load.

The load F = lambda * direction (N, base frame, at the platform-frame origin; optionally
with a moment lambda * moment_direction, N m) is an unknown beside the forward
kinematics unknowns u (every leg's base values and the platform pose), and the path
(u, lambda) is followed by arclength s in the scaled variables (the solver's scaled
unknowns and lambda / fs, fs the force scale): a predictor along the tangent t of the
path, then Newton on

    r(u, lambda) = 0,    t . ((u, lambda / fs) - (u0, lambda0 / fs)) = ds,

whose Jacobian [dr/du, dr/dlambda; t] stays regular at a limit point (a fold in lambda,
where dr/du alone is singular). So the path goes round folds that a load-stepping sweep
cannot pass: at a fold the robot under load control snaps, and the equilibrium it jumps
to is found on the traced path, where it comes back to the fold's load on a stable
segment.

Each point is polished into a :class:`~pcm.solver.statics.Solution` (forward kinematics warm
started from it, which returns at once) and tested with :func:`stability`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import io
from ..model.design import Design
from ..solver.arclength import LoadPath, correct as _correct, load_derivative
from ..solver.arclength import tangent as _tangent
from ..solver.results import ConvergenceError, Solution
from ..model.limits import check_range
from ..solver.statics import forward
from .stability import stability

__all__ = ["Branch", "continuation", "switch_branch", "unit_direction", "load_directions",
           "load_derivative",
           "path_rows", "path_table", "write_path_csv", "jump_dict", "PATH_CSV_HEADER"]


@dataclass(frozen=True, eq=False)
class Branch:
    """A traced path of equilibria, in order along it.

    loads (k,) N along the direction; position (k, 3) m; rotvec (k, 3) rad; tensions
    (k, n) N; stable (k,) bool; min_eigenvalue (k,) of the scaled platform stiffness;
    solutions: the k :class:`Solution` objects. limit_points: loads (N) where the path
    turns back in the load (folds), located by bisection on the arclength to 1e-4 of a
    step; stability_changes: list of (load N, "lost" or
    "regained", index of the first point after the change). jump: for the first fold at
    which a stable path loses stability, the stable equilibrium at the same load further
    along the path (the snap-through target) as a Solution, or None. message: why the
    trace stopped."""

    direction: np.ndarray
    loads: np.ndarray
    position: np.ndarray
    rotvec: np.ndarray
    tensions: np.ndarray
    stable: np.ndarray
    min_eigenvalue: np.ndarray
    solutions: list
    limit_points: list
    stability_changes: list
    jump: Solution | None
    message: str

    @property
    def n_flagged(self) -> int:
        """How many points are flagged (converged, but suspect)."""
        return sum(bool(r["flags"]) for r in self.rows())

    def rows(self) -> list[dict]:
        """The path's points as :func:`path_rows` (displacements from its first point)."""
        k = self.loads.size
        return path_rows(self.loads, np.ones(k, bool), self.stable, self.position,
                         self.position - self.position[0], self.rotvec, self.tensions,
                         [[f.value for f in s.flags] for s in self.solutions],
                         np.zeros(k, bool))

    def to_dict(self) -> dict:
        """JSON-ready, user units: direction, points (:meth:`rows`), limit_points_N,
        stability_changes (load_N, stability), jump (the snap-through target) and
        stopped (why the trace ended)."""
        return {"direction": io.to_list(self.direction), "points": self.rows(),
                "limit_points_N": [float(x) for x in self.limit_points],
                "stability_changes": [{"load_N": float(lam), "stability": what}
                                      for lam, what, _ in self.stability_changes],
                "jump": jump_dict(self.jump, self.direction, self.position[0]),
                "stopped": self.message}

    def to_csv(self, path) -> None:
        """One row per point (see :func:`write_path_csv`). Raises OSError."""
        write_path_csv(self.rows(), path)

    def text(self, title: str = "path of equilibria") -> str:
        """The path for people: its points, limit points, stability changes, the
        snap-through."""
        d = self.to_dict()
        lines = [f"{title} along {np.round(self.direction, 4).tolist()} "
                 f"({self.loads.size} points; {self.message})", path_table(d["points"])]
        lines += [f"limit point (the load turns back) at {lam:.4f} N"
                  for lam in self.limit_points]
        lines += [f"stability {c['stability']} at {c['load_N']:.4f} N"
                  for c in d["stability_changes"]]
        if d["jump"] is not None:
            lines.append(f"snap-through at {d['jump']['load_N']:.4f} N to position "
                         f"{np.round(d['jump']['position_mm'], 3).tolist()} mm")
        return "\n".join(lines)


PATH_CSV_HEADER = ["load_N", "converged", "stable", "jump", "flags", "x_mm", "y_mm", "z_mm",
                   "dx_mm", "dy_mm", "dz_mm"]


def path_rows(loads, converged, stable, position, displacement, rotvec, tensions, flags,
              jump) -> list[dict]:
    """One dict per load step or path point in user units (mm, degrees, N), with its
    verdicts: stable (None where not converged), flags (names) and jump (not connected to
    the branch followed up to the step before)."""
    return [{"load_N": float(loads[i]), "converged": bool(converged[i]),
             "stable": bool(stable[i]) if converged[i] else None, "flags": list(flags[i]),
             "jump": bool(jump[i]), "position_mm": io.to_list(position[i] * io.MM),
             "displacement_mm": io.to_list(displacement[i] * io.MM),
             "rotation_deg": io.to_list(rotvec[i] * io.DEG),
             "tensions_N": io.to_list(tensions[i])} for i in range(len(loads))]


def path_table(rows: list[dict]) -> str:
    """The rows of :func:`path_rows` for people: load, converged, stable, displacement
    (mm) and the flags (a jump among them)."""
    lines = ["  load (N)  converged  stable   dx (mm)   dy (mm)   dz (mm)  flags"]
    for r in rows:
        marks = r["flags"] + (["jump"] if r["jump"] else [])
        lines.append(f"{r['load_N']:10.4f}  {str(r['converged']):>9}  {str(r['stable']):>6}"
                     + "".join(f"{(v if v is not None else float('nan')):10.4f}"
                               for v in r["displacement_mm"])
                     + f"  {', '.join(marks) or '-'}")
    return "\n".join(lines)


def write_path_csv(rows: list[dict], path) -> None:
    """The rows of :func:`path_rows` as CSV (PATH_CSV_HEADER, then T1_N .. Tn_N; flags
    joined by '+'). Raises OSError."""
    n = len(rows[0]["tensions_N"]) if rows else 0
    io.write_csv(path, PATH_CSV_HEADER + io.tension_columns(n),
                 [[r["load_N"], r["converged"], bool(r["stable"]), r["jump"],
                   "+".join(r["flags"]), *r["position_mm"], *r["displacement_mm"],
                   *r["tensions_N"]] for r in rows])


def jump_dict(jump: Solution | None, direction, p0) -> dict | None:
    """A snap-through target in user units (load N along ``direction``, pose, tensions,
    verdicts), its displacement from p0 (m); None for none."""
    if jump is None:
        return None
    return {"load_N": float(jump.force @ direction),
            "position_mm": io.to_list(jump.position * io.MM),
            "displacement_mm": io.to_list((jump.position - p0) * io.MM),
            "rotation_deg": io.to_list(jump.rotvec * io.DEG),
            "tensions_N": io.to_list(jump.tensions), "stable": jump.stable,
            "admissible": jump.admissible, "flags": [f.value for f in jump.flags]}


def unit_direction(v, name, allow_zero: bool = False) -> np.ndarray:
    """v (3,) normalised; ValueError naming ``name`` unless finite and non-zero (zero is
    returned as zero with ``allow_zero``)."""
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected a finite 3-vector, got {v.tolist()}")
    norm = np.linalg.norm(v)
    if not norm > 0:
        if allow_zero:
            return np.zeros(3)
        raise ValueError(f"{name}: expected a finite non-zero 3-vector, got {v.tolist()}")
    return v / norm


def load_directions(direction, moment_direction=None, name: str = "direction"):
    """(unit force direction (3,), moment per unit load (3,) N m per N, or None) of a
    load path. The force direction may be zero when a non-zero moment direction is
    given: a pure moment (torsion about z: direction 0, moment_direction (0, 0, r))."""
    mdir = None if moment_direction is None else np.asarray(moment_direction, float)
    if mdir is not None and (mdir.shape != (3,) or not np.all(np.isfinite(mdir))):
        raise ValueError(f"moment direction: expected a finite 3-vector, got {mdir.tolist()}")
    pure_moment = mdir is not None and bool(np.any(mdir))
    return unit_direction(direction, name, allow_zero=pure_moment), mdir


#: Most points of a traced path.
MAX_POINTS = 100_000


def continuation(design: Design, lengths, direction, max_load: float, *,
                 moment_direction=None, ds: float = 0.25, ds_max: float = 4.0,
                 max_points: int = 400, start: Solution | None = None,
                 towards: np.ndarray | None = None,
                 progress: Callable[[int, int], None] | None = None) -> Branch:
    """Trace the equilibria of fixed leg lengths (m) as the load grows along
    ``direction`` from 0 (or from ``start``, a converged FK solution of these lengths
    under a load along the direction), round limit points, until the load leaves
    [-max_load, max_load] (N) or ``max_points`` points are traced. ds, ds_max: initial
    and largest step in scaled arclength (adapted: halved on a failed corrector, grown
    after an easy one). towards: a vector in the scaled unknowns (as
    :attr:`BucklingMode.vector`) the path should start along; default: larger loads."""
    if not (np.isfinite(max_load) and max_load > 0):
        raise ValueError(f"max_load: must be finite and > 0, got {max_load!r}")
    check_range("max_points", max_points, 2, MAX_POINTS)
    direction, mdir = load_directions(direction, moment_direction)
    if start is None:
        start = forward(design, lengths, moment=None)
    sol = start.check()
    path = LoadPath(design, lengths, direction, mdir, sol)
    tol = sol.tol
    state = path.state(sol)
    r, A = path.eval(*state)
    t = _tangent(A, None)
    if (t[:-1] @ towards if towards is not None else t[-1]) < 0:
        t = -t  # start along ``towards``, or towards larger loads
    sols, reports = [sol], [stability(sol)]
    states, tangents, hs = [state], [t], [0.0]
    message = f"reached {max_points} points"
    h = ds
    while len(sols) < max_points:
        out = _correct(path, state, t, h, tol)
        if out is None:
            h *= 0.5
            if h < 1e-6:
                message = (f"stopped at load {state[3]:.6g} N: the corrector failed even "
                           f"with a step of {h:.2g}")
                break
            continue
        state, A = out
        s = path.solution(*state)
        if not s.converged:
            message = f"stopped at load {state[3]:.6g} N: {s.message}"
            break
        sols.append(s)
        reports.append(stability(s))
        states.append(state)
        hs.append(h)
        t = _tangent(A, t)
        tangents.append(t)
        h = min(ds_max, h * 1.5)
        if progress is not None:
            progress(len(sols), max_points)
        if abs(state[3]) > max_load:
            message = f"load left [-{max_load:g}, {max_load:g}] N"
            break
    return _branch(path, direction, sols, reports, message, states, tangents, hs)


def switch_branch(design: Design, lengths, direction, near: Solution, max_load: float, *,
                  leg: int | None = None, sign: float = 1.0, moment_direction=None,
                  ds: float = 0.5, max_points: int = 100,
                  progress: Callable[[int, int], None] | None = None) -> Branch:
    """Trace the branch that bifurcates from the path at a critical point.

    near : a converged solution just below the critical load (as
    :attr:`CriticalLoad.solution`); leg : a leg number if a leg buckles with its ends
    held (:attr:`CriticalLoad.legs_buckled`), else the platform mode is used; sign: which
    of the two directions of the mode (a symmetric bifurcation has both).
    The first point is found by the corrector with the arclength constraint along the
    buckling mode phi (scaled, ``sign`` * :func:`buckling_mode`.vector): t = (phi, 0),
    |step| = ds, the load free - at a pitchfork the branch leaves in that direction. From
    there :func:`continuation` goes on, away from the bifurcation."""
    from .stability import buckling_mode
    direction, mdir = load_directions(direction, moment_direction)
    sol = near.check()
    phi = sign * buckling_mode(sol, leg).vector
    path = LoadPath(design, lengths, direction, mdir, sol)
    state = path.state(sol)
    t = np.append(phi, 0.0)
    for h in (ds, 0.5 * ds, 0.25 * ds, 2.0 * ds):
        out = _correct(path, state, t, h, sol.tol)
        if out is not None:
            break
    else:
        raise ConvergenceError(sol, "switch_branch: the corrector did not converge off "
                               "the path (steps of 0.25 to 2 times ds along the mode)")
    first = path.solution(*out[0]).check()
    return continuation(design, lengths, direction, max_load, moment_direction=mdir,
                        start=first, towards=phi, max_points=max_points,
                        progress=progress)


def _bisect_arclength(path, state, t, h, tol, same, rel=1e-4):
    """Bisection on the arclength between ``state`` (s = 0) and the point a step h along
    tangent t, to ``rel`` of the step, for where ``same(point, A)`` (the corrected state
    and its augmented Jacobian) stops holding. Returns the loads (N) of the last point
    where it held and of the first where it did not (None if none was met)."""
    lo, hi = 0.0, h
    lam_lo, lam_hi = state[3], None
    while hi - lo > rel * h:
        mid = 0.5 * (lo + hi)
        out = _correct(path, state, t, mid, tol)
        if out is None:
            break
        if same(*out):
            lo, lam_lo = mid, out[0][3]
        else:
            hi, lam_hi = mid, out[0][3]
    return lam_lo, lam_hi


def _refine_change(path, state, t, h, was_stable, tol):
    """Load (N) where stability changes between ``state`` and the point a step h along
    tangent t."""
    def same(st, A):
        s = path.solution(*st)
        return s.converged and stability(s).stable == was_stable

    lam_lo, lam_hi = _bisect_arclength(path, state, t, h, tol, same)
    return lam_lo if lam_hi is None else 0.5 * (lam_lo + lam_hi)


def _refine_fold(path, state, t, h, tol):
    """Load (N) of the limit point between ``state`` and the point a step h along tangent
    t, where the path's tangent turns back in the load."""
    return _bisect_arclength(path, state, t, h, tol,
                             lambda st, A: _tangent(A, t)[-1] * t[-1] > 0)[0]


def turns_back(loads, i) -> bool:
    """Whether a path's load (N, (k,)) turns back at point i, where it is first
    unstable: falls into it or just after it (a limit point, not a bifurcation)."""
    after = loads[i + 1] if i + 1 < len(loads) else loads[i]
    return bool(loads[i] < loads[i - 1] or after < loads[i])


def _branch(path, direction, sols, reports, message, states, tangents, hs) -> Branch:
    loads = np.array([s.force @ direction for s in sols])
    stable = np.array([r.stable for r in reports])
    folds = [float(_refine_fold(path, states[i - 1], tangents[i - 1], hs[i], sols[0].tol))
             for i in range(1, len(loads)) if tangents[i - 1][-1] * tangents[i][-1] < 0]
    changes = [(float(_refine_change(path, states[i - 1], tangents[i - 1], hs[i],
                                     bool(stable[i - 1]), sols[0].tol)),
                "lost" if stable[i - 1] else "regained", i)
               for i in range(1, len(loads)) if stable[i] != stable[i - 1]]
    jump = _jump(path, loads, stable, sols, changes)
    return Branch(direction, loads, np.array([s.position for s in sols]),
                  np.array([s.rotvec for s in sols]), np.array([s.tensions for s in sols]),
                  stable, np.array([r.platform_eigenvalues.min() for r in reports]), sols,
                  folds, changes, jump, message)


def _jump(path, loads, stable, sols, changes):
    """The snap-through target: after the first loss of stability at a fold (the load
    turns back there), the first stable stretch of the path that comes back to that
    load; the point there is polished by FK at the fold's load. None if the traced path
    never comes back."""
    k = len(loads)
    for lam_f, what, i in changes:
        if what != "lost":
            continue
        if not turns_back(loads, i):
            return None  # a bifurcation: the path itself goes on
        for j in range(i + 1, k - 1):
            if stable[j] and stable[j + 1] and (loads[j] - lam_f) * (loads[j + 1] - lam_f) <= 0:
                near = sols[j] if abs(loads[j] - lam_f) < abs(loads[j + 1] - lam_f) \
                    else sols[j + 1]
                s = path.solution(*path.state(near)[:3], lam_f)
                return s if s.converged and stability(s).stable else None
        return None
    return None
