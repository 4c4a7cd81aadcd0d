"""Forward and inverse kinematics (statics) of a parallel continuum manipulator.

Both are one coupled boundary-value problem (paper eqs. 5-9) solved by shooting: guess
each leg's unknown base values, integrate every rod, and drive the tip and platform
residuals to zero with damped Newton on the exact structured Jacobian (kernels.py).

Variables: each leg's base unknowns, plus n + 6 "global" variables
[L_1..L_n, platform position (3), platform rotation (3)], of which exactly n are given:

* forward kinematics: all leg lengths given, the pose is found;
* inverse kinematics: the pose given, the lengths are found (6 legs). With fewer than 6
  legs, 6 - n pose coordinates must be left free (``free=``) and are found too; with more
  than 6, n - 6 leg lengths must be given as well (``lengths=``): the redundancy is then
  resolved by those prescriptions, never by a least-squares guess.

Units are SI: m, rad, N, N m. Frames: base frame (z up) for positions, forces and
moments; rotations are rotation vectors theta with R = exp(hat(theta)) mapping platform to
base frame. Applied F and M act at the platform-frame origin and are fixed in the base
frame (dead loads).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from ..engine import kernels, packing
from ..model import so3
from ..model.design import Design
from ..model.limits import ParameterError, check_steps
from ..model.poses import POSE_NAMES, as_pose, check_pose_names
from .results import (DEFAULT_MAX_ITER, DEFAULT_SCHEME, DEFAULT_STEPS, DEFAULT_TOL,
                      Solution, SolveOptions, State, Status, Strategy, _STATUS)
from .verdicts import Assessment, assess

__all__ = ["forward", "inverse", "solve", "equilibrium", "jacobian", "moved", "rebased",
           "scales", "tension_gradient", "unknown_sizes", "beam_state",
           "beam_lengths", "assessment", "TrackState", "chain", "START_METHODS", "LIMITS"]


#: Largest magnitudes accepted (SI: m, N, N m, rad) and the shortest leg (m). Beyond them
#: the solver's arithmetic over- or underflows; no robot comes near them.
LIMITS = {"length": 1e6, "force": 1e9, "moment": 1e9, "rotation": 1e6}
MIN_LENGTH = 1e-6


def _as_vec(v, n, name, limit=None) -> np.ndarray:
    """v as a float (n,) array; finite, and with |v_i| <= LIMITS[limit] if given."""
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected {n} values, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: values must be finite, got {a.tolist()}")
    if limit is not None and np.abs(a).max(initial=0.0) > LIMITS[limit]:
        raise ValueError(f"{name}: {a.tolist()} is out of range: pcm takes magnitudes up "
                         f"to {LIMITS[limit]:g} (SI units)")
    return a


def _check_lengths(design: Design, L: np.ndarray, name="lengths"):
    """ValueError unless every rod's arc length (the commanded length ``L`` plus the leg's
    length offset, m) is > 0 and within MIN_LENGTH .. LIMITS["length"]."""
    arc = design.rod_lengths(L)
    bad = (arc <= 0) | (arc < MIN_LENGTH) | (arc > LIMITS["length"])
    if np.any(bad):
        i = int(np.argmax(bad))
        what = "must be > 0" if arc[i] <= 0 else (f"is out of range ({MIN_LENGTH:g} to "
                                                   f"{LIMITS['length']:g} m)")
        offset = design.legs[i].length_offset
        if offset:
            raise ValueError(f"{name}: leg {i + 1}'s rod length (commanded length "
                             f"{float(L[i])!r} m + length offset {offset!r} m) {what}, got "
                             f"{float(arc[i])!r} m")
        raise ValueError(f"{name}: leg {i + 1} length {what}, got {float(L[i])!r} m")


def _cold_pose(design: Design, L: np.ndarray):
    """Straight-leg guess for FK: platform level, above the base centroid (L: the
    commanded lengths, m)."""
    b = design.base_points
    r = design.platform_points
    L = design.rod_lengths(L)
    d = np.linalg.norm((b - b.mean(0))[:, :2] - (r - r.mean(0))[:, :2], axis=1)
    h = np.sqrt(np.maximum(L**2 - d**2, (0.5 * L) ** 2))
    pc = b.mean(0) + np.array([0.0, 0.0, h.mean()]) - r.mean(0)
    return pc, np.eye(3)


START_METHODS = ("beam", "straight")


def _start(design: Design, model, L, pose, free, method):
    """Initial leg unknowns, lengths and pose for a cold start.

    In both methods the free pose coordinates are first fitted so that linear
    (Euler-Bernoulli) beams between the end points would have the given lengths (see
    kernels.beam_guess). Then "straight": every leg straight and unloaded, the paper's
    zero guess for the base values (unknown lengths: the straight-line distances);
    "beam": every leg bent as that beam, with its base force and moment and its
    inextensible length. (Straight legs at the straight-line distance are a singular
    start for IK: a length change then alters only axial forces.)
    """
    n = design.n_legs
    P, leg_flags = model.P, model.leg_flags
    L = np.array(L, dtype=float)
    pose = np.array(pose, dtype=float)
    held = design.held_mask
    pose[held] = design.held_pose[held]
    fit = free.copy()
    fit[n:] &= ~held
    kernels.beam_pose(P, leg_flags, L, pose, fit)
    X = np.zeros((n, 6))
    Lb = np.zeros(n)
    kernels.beam_guess(P, leg_flags, pose, X, Lb)
    if method == "straight":
        X[:] = 0.0
        Rp = so3.exp(pose[3:])
        Lb = np.linalg.norm(pose[:3] + design.platform_points @ Rp.T - design.base_points,
                            axis=1) - design.length_offsets
    L[free[:n]] = Lb[free[:n]]
    return X, L, pose


class _Problem:
    """One target of the solver: the design's kernel arrays, which of [L_1..L_n, pc,
    rotation vector] are unknown (``free``), the values ``g`` of the given ones (and a
    seed for the others), the load, the options."""

    def __init__(self, design, free, g, F, M, opts, kind, start, model=None):
        n = design.n_legs
        self.design, self.free, self.g = design, free, g
        self.F, self.M, self.opts, self.kind, self.start = F, M, opts, kind, start
        self.model = packing.pack(design) if model is None else model
        self.P, self.leg_flags = self.model.P, self.model.leg_flags
        self.load = self.model.load(F, M)
        self.load0 = self.model.load()
        self.rot_chart = bool(free[n + 3:].any() and not free[n + 3:].all())
        self.scheme = kernels.SCHEME_NAMES.index(opts["scheme"])

    def with_values(self, g, F, M) -> "_Problem":
        """The same problem at other given values and load."""
        return _Problem(self.design, self.free, g, F, M, self.opts, self.kind, self.start,
                        self.model)


class _Raw:
    """A solver state (kernel arrays) and how the last solve of it ended."""

    def __init__(self, X, L, pc, Rp, rv):
        n = X.shape[0]
        self.X, self.L, self.pc, self.Rp, self.rv = X, L, pc, Rp, rv
        self.code = kernels.MAX_ITER
        self.info = np.zeros(kernels.INFO)
        self.r_all = np.zeros((n, kernels.RW))
        self.bal = np.zeros(6)
        self.steps = 0  # continuation steps taken (follow)
        self.t = 0.0  # how far along a followed path it got
        self.scales = None  # of the last solve (its tolerance refers to them)

    @classmethod
    def of(cls, state: State) -> "_Raw":
        return cls(state._x.copy(), state.lengths.copy(), state.position.copy(),
                   state.R.copy(), state.rotvec.copy())

    def copy(self) -> "_Raw":
        out = _Raw(self.X.copy(), self.L.copy(), self.pc.copy(), self.Rp.copy(),
                   self.rv.copy())
        out.code, out.info, out.scales = self.code, self.info.copy(), self.scales
        out.r_all, out.bal = self.r_all.copy(), self.bal.copy()
        return out

    @property
    def converged(self) -> bool:
        return self.code == kernels.CONVERGED


def _coarse(steps: int) -> int:
    """Steps per leg on which the cold plan follows paths to verify a branch
    (kernels.coarse_steps: the branches are the same, at a sixth of the cost per step)."""
    return int(kernels.coarse_steps(steps))


#: Two states of a branch check are the same equilibrium when their scaled unknowns
#: agree to this (the path's points are solved to kernels.FOLLOW_TOL; distinct
#: equilibria differ by O(0.1 - 1)).
SAME_STATE = 1e-4
#: ... and their base forces (N) to SAME_STATE * fs plus this times tol * EA: a residual
#: of tol on a leg's length fixes its axial force only to about tol * EA, which in a
#: redundantly actuated design (a self-stress) is 1e-4 of the force scale and more (the
#: octo example: 4e-4 at tol 1e-10; distinct equilibria differ by 0.1 fs and more).
SAME_FORCE_SLACK = 100.0


def _newton(pb: _Problem, raw: _Raw, theta_stop: float = np.inf) -> _Raw:
    """One damped Newton solve of ``pb`` from ``raw`` (given values set from pb.g);
    theta_stop: see kernels.newton."""
    n = pb.design.n_legs
    raw = raw.copy()
    g = pb.g
    raw.L[~pb.free[:n]] = g[:n][~pb.free[:n]]
    raw.pc[~pb.free[n:n + 3]] = g[n:n + 3][~pb.free[n:n + 3]]
    if not pb.free[n + 3:].all():
        raw.rv[~pb.free[n + 3:]] = g[n + 3:][~pb.free[n + 3:]]
        if not pb.rot_chart:
            raw.Rp = so3.exp(raw.rv)
    o = pb.opts
    raw.scales = pb.model.scales(raw.L)  # from the start, as every solve's tolerance
    raw.code = int(kernels.newton(
        (pb.P, pb.leg_flags, pb.load, raw.scales, o["steps"], pb.scheme), (pb.free, pb.rot_chart),
        (raw.X, raw.L, raw.pc, raw.Rp, raw.rv), (o["tol"], o["max_iter"], float(theta_stop)),
        (raw.info, raw.r_all, raw.bal)))
    if pb.rot_chart:
        raw.Rp = so3.exp(raw.rv)
    return raw


def _follow(pb: _Problem, raw: _Raw, g0, load0, g1, load1, coarse: bool = False) -> _Raw:
    """Continue the equilibrium ``raw`` (at g0, load0) along the straight path to
    (g1, load1) (kernels.follow); ``converged`` on the returned state means it got
    there, on the branch of ``raw``. coarse: on the grid of :func:`_coarse`, its end
    solved to kernels.FOLLOW_TOL only (a branch check, not an answer)."""
    out = raw.copy()
    o = pb.opts
    out.scales = pb.model.scales(raw.L)
    steps = _coarse(o["steps"]) if coarse else o["steps"]
    tol = max(o["tol"], kernels.FOLLOW_TOL) if coarse else o["tol"]
    code = kernels.follow((pb.P, pb.leg_flags, load0, out.scales, steps, pb.scheme),
                          (pb.free, pb.rot_chart), (out.X, out.L, out.pc, out.Rp, out.rv),
                          (np.asarray(g0, float), np.asarray(g1, float), load0, load1),
                          (tol, o["max_iter"]), (out.info, out.r_all, out.bal))
    out.code = int(code)
    out.steps = raw.steps + int(out.info[kernels.I_ACCEPTED])
    out.t = float(out.info[kernels.I_T])
    if pb.rot_chart:
        out.Rp = so3.exp(out.rv)
    return out


def _start_raw(pb: _Problem, method: str) -> _Raw:
    """A cold start for pb (see :func:`_start`)."""
    n = pb.design.n_legs
    X, L, pose = _start(pb.design, pb.model, pb.g[:n], pb.g[n:], pb.free, method)
    return _Raw(X, L, pose[:3].copy(), so3.exp(pose[3:]), pose[3:].copy())


def _direct(pb: _Problem, method: str) -> _Raw:
    """Newton from a cold start at the target."""
    return _newton(pb, _start_raw(pb, method))


def _home_continuation(pb: _Problem, nsub: int, method: str) -> _Raw:
    """The given values moved from an easy configuration (equal lengths, a level
    platform) to the target in nsub steps, each Newton from the last (a path that may
    jump: used only to find some equilibrium once the branch is known not to reach)."""
    d, n = pb.design, pb.design.n_legs
    g = pb.g
    home = g.copy()
    L = g[:n]
    home[:n] = np.where(pb.free[:n], L, L[~pb.free[:n]].mean() if (~pb.free[:n]).any() else L)
    home[n + 3:] = np.where(pb.free[n + 3:], g[n + 3:], 0.0)
    home[n:n + 2] = np.where(pb.free[n:n + 2], g[n:n + 2],
                             d.base_points[:, :2].mean(0) - d.platform_points[:, :2].mean(0))
    raw = _direct(pb.with_values(home, pb.F, pb.M), method)
    for k in range(1, nsub + 1):
        if not raw.converged:
            break
        raw = _newton(pb.with_values(home + k / nsub * (g - home), pb.F, pb.M), raw)
    return raw


def _reference_values(pb: _Problem) -> np.ndarray:
    """The given values of the reference configuration. Forward kinematics (all lengths
    given): the design's [nominal] lengths, else equal lengths (their mean). Inverse
    kinematics: the design's [nominal] pose, else a level platform centred over the base
    at the target's height. With lengths prescribed beside the pose (more than 6 legs)
    the pose stays the target's and those lengths start from their linear-beam estimate:
    the path moves only the prescriptions, the self-stress they set (a pose path with the
    prescriptions held would change a strut's axial force by EA times the strain)."""
    d, n, g = pb.design, pb.design.n_legs, pb.g
    ref = g.copy()
    given_L = ~pb.free[:n]
    if given_L.all():
        ref[:n] = d.nominal_lengths if d.nominal_lengths is not None else g[:n].mean()
        return ref
    if given_L.any():
        X, Lb = np.zeros((n, 6)), np.zeros(n)
        kernels.beam_guess(pb.P, pb.leg_flags, np.array(g[n:], dtype=float), X, Lb)
        ref[:n][given_L] = Lb[given_L]
        return ref
    if d.nominal_position is not None:
        ref[n:n + 3] = d.nominal_position
        ref[n + 3:] = d.nominal_rotation
    else:
        ref[n:n + 2] = d.base_points[:, :2].mean(0) - d.platform_points[:, :2].mean(0)
        ref[n + 3:] = 0.0
    return ref


def _reference(pb: _Problem):
    """(given values, converged state) of the reference configuration of pb, unloaded
    (gravity stays), on the coarse grid of :func:`_coarse`: the root of the branch a
    cold solve follows. Solved once per design, free set and options, and kept on the
    design; None if it cannot be solved."""
    gref = _reference_values(pb)
    o = dict(pb.opts, steps=_coarse(pb.opts["steps"]))
    key = (pb.free.tobytes(), gref[~pb.free].tobytes(), o["steps"], o["scheme"], o["tol"],
           o["max_iter"], pb.start)
    cache = pb.model.memo.setdefault("references", {})
    if key not in cache:
        rp = _Problem(pb.design, pb.free, gref, np.zeros(3), np.zeros(3), o, pb.kind,
                      pb.start, pb.model)
        found: _Raw | None = None
        for attempt in (lambda: _direct(rp, pb.start), lambda: _direct(rp, _other(pb.start)),
                        lambda: _home_continuation(rp, 4, pb.start)):
            raw = attempt()
            if raw.converged:
                found = raw
                break
        cache[key] = (gref, found)
    return cache[key]


def _other(method: str) -> str:
    return [m for m in START_METHODS if m != method][0]


def _same_state(pb: _Problem, a: _Raw, b: _Raw) -> bool:
    """Whether two converged states are the same equilibrium: unknowns equal to
    SAME_STATE in the scaled units (base forces with SAME_FORCE_SLACK)."""
    sc = a.scales
    leg_flags = pb.leg_flags
    for i, leg in enumerate(pb.design.legs):
        force_slack = SAME_FORCE_SLACK * pb.opts["tol"] * leg.rod.EA
        for j in range(kernels.leg_size(leg_flags[i])):
            u = kernels.unknown_scale(j, leg_flags[i, kernels.layout.FL_BASE], sc)
            slack = force_slack if j < kernels.layout.X_MU else 0.0  # n(0) slots
            if abs(a.X[i, j] - b.X[i, j]) > SAME_STATE * u + slack:
                return False
    rot = np.linalg.norm(so3.log(a.Rp.T @ b.Rp))
    return bool(np.abs(a.L - b.L).max() <= SAME_STATE * sc[0]
                and np.abs(a.pc - b.pc).max() <= SAME_STATE * sc[0] and rot <= SAME_STATE)


def _to_target(pb: _Problem, raw: _Raw, gref) -> _Raw:
    """Follow the (coarse) reference state to the target: first the actuation (given
    lengths or pose) unloaded, then the load, on the coarse grid; then Newton on the
    solve's grid, accepted in the Kantorovich regime (the same branch), else the last
    stretch followed on that grid."""
    out = _follow(pb, raw, gref, pb.load0, pb.g, pb.load0, coarse=True)
    if out.converged and (pb.F.any() or pb.M.any()):
        out = _follow(pb, out, pb.g, pb.load0, pb.g, pb.load, coarse=True)
    if not out.converged:
        return out
    fine = _newton(pb, out, theta_stop=kernels.THETA_MAX)
    if fine.converged:
        fine.steps = out.steps
        return fine
    return _follow(pb, out, pb.g, pb.load, pb.g, pb.load)


def _from_target(pb: _Problem, raw: _Raw, gref) -> _Raw:
    """The same path backwards, on the coarse grid: a target's equilibrium unloaded,
    then moved to gref."""
    out = raw
    if pb.F.any() or pb.M.any():
        out = _follow(pb, out, pb.g, pb.load, pb.g, pb.load0, coarse=True)
    else:
        out = _follow(pb, out, pb.g, pb.load0, pb.g, pb.load0, coarse=True)  # to the grid
    if out.converged:
        out = _follow(pb, out, pb.g, pb.load0, gref, pb.load0, coarse=True)
    return out


class _Branch(TypedDict, total=False):
    """What a cold plan's Strategy records of the reference configuration's branch."""

    reference_failed: bool
    reference_ends: float


def _cold(pb: _Problem) -> tuple[_Raw, bool | None, Strategy]:
    """The cold plan: (state, on the reference's branch?, strategy).

    A direct Newton solve from ``start`` (beam or straight); its answer is on the branch
    when continuation from it back to the reference configuration (load removed, then
    the actuation moved to the reference's) arrives at the reference equilibrium. If not,
    the reference equilibrium is continued to the target (actuation, then load): where
    that gets there, its end is the answer. Only when the branch does not reach the
    target (a fold on the way) is another equilibrium returned, flagged distant: from the
    direct start, the other cold start, or continuation from an easy configuration in 4,
    then 16 steps.
    """
    gref, ref = _reference(pb)
    first = _direct(pb, pb.start)
    branch: _Branch = {"reference_failed": ref is None}
    if ref is not None and first.converged:
        back = _from_target(pb, first, gref)
        if back.converged and _same_state(pb, back, ref):
            return first, True, Strategy(f"{pb.start} start")
    if ref is not None:
        path = _to_target(pb, ref, gref)
        if path.converged:
            return path, True, Strategy(
                "continuation from the reference configuration", steps=path.steps,
                start_elsewhere=pb.start if first.converged else None)
        branch = {"reference_ends": path.t}
    on = None if ref is None else False
    if first.converged:
        return first, on, Strategy(f"{pb.start} start", **branch)
    other = _other(pb.start)
    for attempt, how in ((lambda: _direct(pb, other), Strategy(f"{other} start", **branch)),
                         (lambda: _home_continuation(pb, 4, pb.start),
                          Strategy("continuation from an easy configuration", steps=4,
                                   **branch)),
                         (lambda: _home_continuation(pb, 16, pb.start),
                          Strategy("continuation from an easy configuration", steps=16,
                                   **branch))):
        raw = attempt()
        if raw.converged:
            return raw, on, how
    return first, None, Strategy(f"{pb.start} start", **branch)


def _warm(pb: _Problem, guess: State, fallback: bool) -> tuple[_Raw, bool | None, Strategy]:
    """The warm plan: (state, on the guess's branch?, strategy). A converged Solution of
    the same design is continued along the straight path from its values and load to the
    target's; if that path ends first, the cold plan's answer is returned, not on the
    guess's branch. Any other guess is a start for Newton, judged by the reference as a
    cold result is (and if Newton fails there, the cold plan's answer). With ``fallback``
    False no cold plan is tried."""
    if isinstance(guess, Solution) and guess.converged and guess.design is pb.design:
        g0 = np.concatenate([guess.lengths, guess.position, guess.rotvec])
        load0 = pb.model.load(guess.force, guess.moment)
        path = _follow(pb, _Raw.of(guess), g0, load0, pb.g, pb.load)
        if path.converged:
            return path, True, (Strategy("warm start", steps=path.steps) if path.steps <= 1
                                else Strategy("continuation from the guess",
                                              steps=path.steps))
        if not fallback:
            return path, None, Strategy("continuation from the guess", steps=path.steps,
                                        guess_ends=path.t)
        raw, _, how = _cold(pb)
        return raw, False if raw.converged else None, Strategy(
            "continuation from the guess", steps=path.steps, cold=how, guess_ends=path.t)
    raw = _newton(pb, _Raw.of(guess))
    if not raw.converged:
        if not fallback:
            return raw, None, Strategy("from the given start")
        cold, on, how = _cold(pb)
        return cold, on, Strategy("from the given start", cold=how, given_failed=True)
    gref, ref = _reference(pb)
    if ref is None:
        return raw, None, Strategy("from the given start", unverified=True)
    back = _from_target(pb, raw, gref)
    return raw, bool(back.converged and _same_state(pb, back, ref)), Strategy(
        "from the given start")


def _finish(pb: _Problem, raw: _Raw, on_branch, strategy: Strategy | None,
            verdicts: bool) -> Solution:
    """The Solution of a solver state, with its residuals and (when converged and
    ``verdicts``) its stability and geometry."""
    o = pb.opts
    status = _STATUS[int(raw.code)]
    stab = geom = J = peaks = None
    if status is Status.CONVERGED and verdicts:
        a = assess(pb.model, raw.L, raw.X, raw.pc, raw.Rp, pb.load, raw.scales, o["steps"],
                   pb.scheme)
        stab, geom, J, peaks = a.stability, a.geometry, a.jacobian, a.peaks
    return Solution(design=pb.design, kind=pb.kind, status=status,
                    iterations=int(raw.info[kernels.I_ITER]),
                    residual=float(raw.info[kernels.I_RESIDUAL]),
                    residual_blocks=_residual_blocks(pb.design, pb.leg_flags, raw.r_all, raw.bal,
                                               raw.scales),
                    lengths=raw.L, position=raw.pc, R=raw.Rp, _x=raw.X,
                    force=pb.F, moment=pb.M, steps=o["steps"], tol=o["tol"],
                    jacobian_evaluations=int(raw.info[kernels.I_JACOBIANS]),
                    strategy_record=strategy,
                    scheme=o["scheme"], stability=stab, geometry=geom,
                    on_branch=on_branch if status is Status.CONVERGED else None,
                    _jacobian=J, _peaks=peaks)


def solve(design: Design, lengths, position, rotvec, free_mask, *, force=None, moment=None,
          guess: State | None = None, start: str | None = None, steps: int | None = None,
          scheme: str | None = None, tol: float | None = None, max_iter: int | None = None,
          kind: str = "solve", verdicts: bool = True, fallback: bool | None = None,
          options: SolveOptions | None = None) -> Solution:
    """General coupled solve. ``free_mask`` (n + 6 bools) marks which of
    [L_1..L_n, x, y, z, rx, ry, rz] are unknowns; exactly 6 must be. Given values are
    taken from ``lengths`` (m) and ``position`` (m) / ``rotvec`` (rotation vector, rad);
    the values given for unknowns seed the cold start.

    The branch followed: with ``guess`` a converged Solution of this design, its own
    (the solve continues it along the straight path of the given values and load);
    otherwise the branch of the design's reference configuration (its [nominal] lengths
    or pose, unloaded): see :func:`_cold`. ``Solution.on_branch`` says whether the
    answer is on it, ``Solution.strategy`` how it was found. Continuation steps are
    accepted only when Newton's first step from the last equilibrium contracts by
    kernels.THETA_MAX (a Newton-Kantorovich test: the equilibrium then moves
    continuously along the step), so no step jumps to another branch.

    verdicts : compute stability and geometry (default); False skips them (the
        Solution's ``stable`` and ``admissible`` are then None).
    fallback : when the path from ``guess`` ends before the target, try the cold plan
        (default; its answer is then flagged distant); False returns status
        BRANCH_ENDED instead, the state where the path ended (load sweeps, tracking).
    options : a :class:`~pcm.solver.results.SolveOptions` holding start, steps, scheme,
        tol, max_iter and fallback as one value; a keyword given here as well (not None)
        takes precedence over its field.
    """
    o = (options or SolveOptions()).replaced(start=start, steps=steps, scheme=scheme,
                                             tol=tol, max_iter=max_iter, fallback=fallback)
    start, steps, scheme, tol, max_iter, fallback = (
        o.start, o.steps, o.scheme, o.tol, o.max_iter, o.fallback)
    n = design.n_legs
    free = np.asarray(free_mask, dtype=bool)
    if free.shape != (n + 6,) or free.sum() != 6:
        raise ValueError(f"exactly 6 of the {n + 6} lengths and pose coordinates must be "
                         f"unknown, got {int(free.sum())}")
    if start not in START_METHODS:
        raise ValueError(f"start: expected one of {', '.join(START_METHODS)}, got {start!r}")
    scheme = DEFAULT_SCHEME if scheme is None else scheme
    if scheme not in kernels.SCHEME_NAMES:
        raise ValueError(f"scheme: expected one of {', '.join(kernels.SCHEME_NAMES)}, got "
                         f"{scheme!r}")
    opts = dict(steps=DEFAULT_STEPS if steps is None else int(steps), scheme=scheme,
                tol=DEFAULT_TOL if tol is None else float(tol),
                max_iter=DEFAULT_MAX_ITER if max_iter is None else int(max_iter))
    check_steps(opts["steps"])
    F = np.zeros(3) if force is None else _as_vec(force, 3, "force", "force")
    M = np.zeros(3) if moment is None else _as_vec(moment, 3, "moment", "moment")
    L = np.array(lengths, dtype=float)
    _check_lengths(design, np.where(free[:n], 1.0, L))
    g = np.concatenate([L, np.asarray(position, dtype=float), np.asarray(rotvec, float)])
    held = design.held_mask
    g[n:][held] = design.held_pose[held]
    pb = _Problem(design, free, g, F, M, opts, kind, start)
    if guess is not None:
        if guess.design.n_legs != n:
            raise ValueError("guess: from a design with a different number of legs")
        raw, on, how = _warm(pb, guess, fallback)
    else:
        raw, on, how = _cold(pb)
    return _finish(pb, raw, on, how, verdicts)


def equilibrium(design: Design, state: State, *, free=None, kind: str = "forward kinematics",
                strategy: str | Strategy = "", on_branch: bool | None = None,
                tol: float | None = None,
                verdicts: bool = True) -> Solution:
    """The Solution of an equilibrium the caller found itself (continuation, tracking):
    ``state`` at its lengths and load, polished by Newton (no iterations when it already
    meets the tolerance). free : (n + 6,) bool, the unknowns of [L, pose] (default: the
    pose, as forward kinematics); on_branch : the caller's verdict on the branch (None:
    not verified)."""
    n = design.n_legs
    if free is None:
        free = np.zeros(n + 6, dtype=bool)
        free[n:] = True
    free = np.asarray(free, dtype=bool)
    opts = dict(steps=state.steps, scheme=state.scheme,
                tol=DEFAULT_TOL if tol is None else float(tol), max_iter=DEFAULT_MAX_ITER)
    g = np.concatenate([state.lengths, state.position, state.rotvec])
    pb = _Problem(design, free, g, state.force, state.moment, opts, kind, "beam",
                  state.packed)
    record = (strategy if isinstance(strategy, Strategy) or not strategy
              else Strategy(strategy)) or None
    return _finish(pb, _newton(pb, _Raw.of(state)), on_branch, record, verdicts)


def _residual_blocks(design: Design, leg_flags, r_all, bal, scales) -> dict:
    """Largest residual of each block in user units, from the kernel's scaled residuals."""
    ls, fs, ms = scales
    pos = ori = tipm = 0.0
    for i, leg in enumerate(design.legs):
        k = kernels.leg_size(leg_flags[i])
        pos = max(pos, np.abs(r_all[i, :3]).max() * ls)
        if leg.platform_joint == "clamped":
            ori = max(ori, np.abs(r_all[i, 3:k]).max())
        else:
            tipm = max(tipm, np.abs(r_all[i, 3:k]).max() * ms)
    bad = not np.all(np.isfinite(r_all)) or not np.all(np.isfinite(bal))
    nan = float("nan")
    return {"position_mm": nan if bad else pos * 1e3,
            "orientation_deg": nan if bad else float(np.degrees(ori)),
            "tip_moment_Nmm": nan if bad else tipm * 1e3,
            "force_N": nan if bad else float(np.abs(bal[:3]).max() * fs),
            "moment_Nmm": nan if bad else float(np.abs(bal[3:]).max() * ms * 1e3)}


def forward(design: Design, lengths, *, force=None, moment=None, guess: State | None = None,
            start: str | None = None, steps: int | None = None, scheme: str | None = None,
            tol: float | None = None, max_iter: int | None = None,
            verdicts: bool = True, fallback: bool | None = None,
            options: SolveOptions | None = None) -> Solution:
    """Forward kinematics: the equilibrium pose for given leg lengths and platform load.

    lengths : (n,) leg lengths (m) between base holes and platform, as commanded: each
        rod is its length plus its leg's ``length_offset`` long (zero by default).
    force, moment : applied at the platform-frame origin, base frame (N, N m).
    guess : an earlier Solution to continue from (warm start; the answer is then on its
        branch), or a :class:`State` to start Newton from.
    start : cold start without a guess: "beam" (legs bent as linear beams, pose fitted to
        the lengths; the default) or "straight" (straight unloaded legs and a level
        platform above the base, the paper's zero guess). See :func:`solve` for the
        branch a cold solve follows and its fallbacks.
    steps, scheme : integration steps per leg and scheme (defaults :data:`DEFAULT_STEPS`,
        :data:`DEFAULT_SCHEME`); tol : see :data:`DEFAULT_TOL`; verdicts, fallback,
        options (all of these as one :class:`~pcm.solver.results.SolveOptions`) : see
        :func:`solve`.

    Returns a :class:`Solution`; check ``.converged`` (or call ``.check()``) and its
    verdicts (``.flags`` empty: stable, admissible, on the branch followed).
    """
    n = design.n_legs
    if np.shape(lengths) != (n,):
        raise ParameterError("lengths", f"the design {design.name!r} has {n} legs, got "
                             f"{np.size(lengths)} lengths")
    L = _as_vec(lengths, n, "lengths")
    _check_lengths(design, L)
    pc, Rp = _cold_pose(design, L)  # held coordinates: _start puts them at the guide's
    free = np.zeros(n + 6, dtype=bool)
    free[n:] = True
    return solve(design, L, pc, so3.log(Rp), free, force=force, moment=moment, guess=guess,
                 start=start, steps=steps, scheme=scheme, tol=tol, max_iter=max_iter,
                 kind="forward kinematics", verdicts=verdicts, fallback=fallback,
                 options=options)


def inverse(design: Design, position, rotvec=None, *, force=None, moment=None,
            free=(), lengths=None, guess: State | None = None, start: str | None = None,
            steps: int | None = None, scheme: str | None = None, tol: float | None = None,
            max_iter: int | None = None, verdicts: bool = True,
            fallback: bool | None = None, options: SolveOptions | None = None) -> Solution:
    """Inverse kinematics: leg lengths and base wrenches that hold a given platform pose.

    position : (3,) platform-frame origin (m, base frame); rotvec : rotation vector (rad),
        R = exp(hat(rotvec)), or a 3 x 3 rotation matrix or a scipy Rotation (default:
        none). The pose may also be one (4, 4) homogeneous transform given as
        ``position`` (platform to base, metres: :attr:`Solution.transform`'s form), with
        no rotvec (:func:`pcm.model.poses.as_pose`).
    force, moment : applied at the platform-frame origin, base frame (N, N m).
    free : for designs with fewer than 6 legs, the 6 - n pose coordinates (names from
        ``x, y, z, rx, ry, rz``) that are outputs rather than prescribed; the given values
        of those coordinates serve as the initial guess.
    lengths : for designs with more than 6 legs, a dict {leg number (from 1): length (m)}
        (or (leg, length) pairs) prescribing n - 6 lengths; the others are solved for. Choose them so that the
        remaining six legs form a well-conditioned hexapod (for the paired patterns:
        prescribe both legs of a pair), or nearby poses need wildly different lengths.
    guess : an earlier Solution to continue from, or a State to start from; start : cold
        start; verdicts, fallback, options: see :func:`forward`.

    Returns a :class:`Solution` (its ``lengths`` are the answer, as commanded lengths:
    the rods are longer by their legs' ``length_offset``; ``tensions`` the
    actuator forces); check ``.converged`` (or call ``.check()``). Refused (ValueError)
    for a design whose platform guide holds coordinates (``platform.held``).
    """
    n = design.n_legs
    if design.platform_held:
        raise ValueError(f"inverse kinematics: the design's platform guide holds "
                         f"{', '.join(design.platform_held)} (platform.held), so the pose "
                         f"is not the actuators' to set; use forward kinematics")
    position, rotvec = as_pose(position, rotvec)
    p = _as_vec(position, 3, "position", "length")
    rv = _as_vec(rotvec, 3, "rotvec", "rotation")
    free = check_pose_names(free, "free")
    pairs = list(lengths.items() if isinstance(lengths, dict) else lengths or ())
    if n >= 6 and free:
        raise ParameterError("free", f"the design {design.name!r} has {n} legs, so inverse "
                             f"kinematics prescribes all six pose coordinates; {{param}} is "
                             f"for designs with fewer than 6 legs")
    if len(free) != max(0, 6 - n):
        raise ParameterError("free", f"the {n}-leg design {design.name!r} has {n} actuated "
                             f"lengths: exactly {6 - n} pose coordinates must be left free, "
                             f"got {' '.join(free) or 'none'}")
    if n <= 6 and pairs:
        raise ParameterError("lengths", f"the design {design.name!r} has {n} legs, so "
                             f"inverse kinematics finds every length; {{param}} is for "
                             f"designs with more than 6 legs")
    mask = np.ones(n + 6, dtype=bool)
    mask[n:] = False
    for name in free:
        mask[n + POSE_NAMES.index(name)] = True
    Rd = so3.exp(rv)
    targets = p + design.platform_points @ Rd.T
    L = np.linalg.norm(targets - design.base_points, axis=1)
    for leg, value in pairs:
        if not (isinstance(leg, (int, np.integer)) and 1 <= leg <= n):
            raise ParameterError("lengths", f"legs are numbered 1..{n}, got {leg!r}")
        if not mask[leg - 1]:
            raise ParameterError("lengths", f"leg {leg} given twice")
        v = float(value)
        if not (np.isfinite(v) and v > 0):
            raise ParameterError("lengths", f"leg {leg} length must be finite and > 0, got "
                                 f"{value!r}")
        L[leg - 1] = v
        mask[leg - 1] = False
    if len(pairs) != max(0, n - 6):
        raise ParameterError("lengths", f"the {n}-leg design {design.name!r} is redundantly "
                             f"actuated: give {n - 6} {{param}} (legs numbered 1..{n}; the "
                             f"others are found), got {len(pairs)}")
    return solve(design, L, p, rv, mask, force=force, moment=moment, guess=guess, start=start,
                 steps=steps, scheme=scheme, tol=tol, max_iter=max_iter,
                 kind="inverse kinematics", verdicts=verdicts, fallback=fallback,
                 options=options)


# ----------------------------------------------------------- the boundary for analyses

def jacobian(state: State) -> tuple[np.ndarray | None, np.ndarray]:
    """Residual r (m,) and Jacobian J (m, nx + n + 6) of the coupled problem at a state,
    both scaled by :func:`scales` of its lengths: rows each leg's residuals
    (:func:`unknown_sizes`), then the platform balance (6); columns each leg's
    unknowns (nx in all), the n lengths, the platform position (3) and psi (3), a
    body-frame rotation increment (R <- R exp(hat(psi))). At a converged solution the
    Jacobian computed with its verdicts is returned (r then None)."""
    J = getattr(state, "_jacobian", None)
    if J is not None:
        return None, J
    m = state.packed
    return kernels.jacobian_dense(m.P, m.leg_flags, state.lengths.copy(), state._x.copy(),
                                  state.position.copy(), state.R.copy(),
                                  m.load(state.force, state.moment),
                                  m.scales(state.lengths), state.steps,
                                  kernels.SCHEME_NAMES.index(state.scheme))


def moved(state: State, du, force=None, moment=None) -> State:
    """The state moved by the scaled increment ``du`` over [leg unknowns (nx), platform
    position (3), psi (3)] in the columns' order and scales of :func:`jacobian` (the
    forward kinematics unknowns), with the load replaced by force, moment if given. A
    State, not an equilibrium."""
    d = state.design
    du = np.asarray(du, dtype=float)
    m = state.packed
    nx = m.nx
    X = state._x.copy()
    u = du[:nx] * m.unknown_scales(state.lengths)
    off = 0
    for i, k in enumerate(m.sizes):
        X[i, :k] += u[off:off + k]
        off += k
    ls = m.scales(state.lengths)[0]
    return State(design=d, lengths=state.lengths, _x=X,
                 position=state.position + du[nx:nx + 3] * ls,
                 R=state.R @ so3.exp(du[nx + 3:nx + 6]),
                 force=state.force if force is None else force,
                 moment=state.moment if moment is None else moment,
                 steps=state.steps, scheme=state.scheme)


def rebased(state: State, design: Design, lengths=None) -> State:
    """The state's unknowns, pose and load as a start for another design of the same
    legs and joints (a calibration's perturbed parameters: moduli, holes, diameter), at
    ``lengths`` (m) if given: a State, not an equilibrium; polish it with
    :func:`equilibrium`. ValueError if the designs' unknowns differ in layout."""
    if unknown_sizes(design) != unknown_sizes(state.design):
        raise ValueError("rebased: the designs' legs have different unknowns (joints)")
    return State(design=design, lengths=state.lengths if lengths is None else
                 np.asarray(lengths, dtype=float), _x=state._x, position=state.position,
                 R=state.R, force=state.force, moment=state.moment, steps=state.steps,
                 scheme=state.scheme)


def scales(state: State) -> np.ndarray:
    """(3,) the scales [length m, force N, moment N m] of :func:`jacobian`'s scaled rows
    and columns at this state's lengths (the mean leg length, mean EI over its square,
    and their product)."""
    return state.packed.scales(state.lengths)


def tension_gradient(state: State) -> np.ndarray:
    """(n, nx) d(tensions)/d(leg unknowns): N per unit of each leg unknown in the scaled
    columns of :func:`jacobian` (the tension n(0) . t(0) of a leg depends on its own base
    unknowns alone). Exact: the tangent for the base-force slots and, for a spherical
    base, n(0) . d t / d tilt from the right Jacobian of SO(3)."""
    m = state.packed
    X = np.asarray(state._x, dtype=float)
    us = m.unknown_scales(state.lengths)
    t = m.base_tangents(X)
    G = np.zeros((m.n, m.nx))
    off = 0
    for i, k in enumerate(m.sizes):
        row = np.zeros(k)
        row[kernels.layout.X_N:kernels.layout.X_N + 3] = t[i]
        if m.spherical[i]:
            tilt = np.array([X[i, kernels.layout.X_TILT], X[i, kernels.layout.X_TILT + 1], 0.0])
            Rt, Jr = m.Rb[i] @ so3.exp(tilt), so3.right_jacobian(tilt)
            nb = X[i, kernels.layout.X_N:kernels.layout.X_N + 3]
            for j in range(2):  # d(R exp(tilt) e3) = R exp(tilt) ((Jr e_j) x e3)
                dt = Rt @ np.cross(Jr[:, j], [0.0, 0.0, 1.0])
                row[kernels.layout.X_TILT + j] = nb @ dt
        G[i, off:off + k] = row * us[off:off + k]
        off += k
    return G


def unknown_sizes(design: Design) -> tuple[int, ...]:
    """Number of base unknowns of each leg (equal to its number of residuals): the
    blocks of :func:`jacobian`'s leg rows and columns, legs in order."""
    return packing.pack(design).sizes


def beam_state(design: Design, lengths, position, rotvec, *, force=None, moment=None,
               steps: int = DEFAULT_STEPS, scheme: str = DEFAULT_SCHEME) -> State:
    """A start, not an equilibrium: the legs bent as linear (Euler-Bernoulli) beams to
    reach the platform pose (position m, rotation vector rad; base frame), at the given
    lengths (m) and load (N, N m)."""
    n = design.n_legs
    P, leg_flags, _ = packing.packed(design)
    X = np.zeros((n, kernels.NX))
    kernels.beam_guess(P, leg_flags, np.concatenate([position, rotvec]).astype(float), X,
                       np.zeros(n))
    return State(design=design, lengths=lengths, _x=X, position=position,
                 R=so3.exp(rotvec), force=np.zeros(3) if force is None else force,
                 moment=np.zeros(3) if moment is None else moment, steps=steps,
                 scheme=scheme)


def beam_lengths(design: Design, position, rotvec) -> np.ndarray:
    """(n,) m: the leg lengths that reach the platform pose (position m, rotation vector
    rad; base frame) as unloaded linear (Euler-Bernoulli) beams: the arc lengths of their
    beam shapes less the legs' length offsets (commanded lengths, as every solve takes):
    lengths that set no self-stress to first order, unlike the straight distances where a
    leg's ends are not aligned with its chord."""
    P, leg_flags, _ = packing.packed(design)
    X, L = np.zeros((design.n_legs, kernels.NX)), np.zeros(design.n_legs)
    kernels.beam_guess(P, leg_flags, np.concatenate([np.asarray(position, float),
                                             np.asarray(rotvec, float)]), X, L)
    return L


class TrackState:
    """The compiled state of a trajectory (solver layer; :class:`pcm.Tracker` is the
    user's face): the last kernels.HISTORY solutions, an approximate inverse Jacobian kept
    between calls, and one fast solve per target (:func:`kernels.track_step`). A step
    that the fast path cannot make returns its status; the state is then the last
    solution."""

    def __init__(self, start: Solution, inverse: bool, tol: float, max_iter: int):
        d = start.design
        n = d.n_legs
        self.design, self.start, self.tol, self.max_iter = d, start, tol, max_iter
        self.free = np.zeros(n + 6, dtype=bool)
        if inverse:
            self.free[:n] = True
        else:
            self.free[n:] = True
        m = start.packed
        self.model = (m.P, m.leg_flags, m.load(start.force, start.moment),
                      m.scales(start.lengths), start.steps,
                      kernels.SCHEME_NAMES.index(start.scheme))
        self.L = start.lengths.copy()
        self.X = start._x.copy()
        self.pc = start.position.copy()
        self.R = start.R.copy()
        self.rotvec = np.zeros(3)
        depth = kernels.HISTORY
        self.hist_X = np.zeros((depth, n, kernels.NX))
        self.hist_L = np.zeros((depth, n))
        self.hist_pc = np.zeros((depth, 3))
        self.hist_R = np.zeros((depth, 3, 3))
        self.nhist = np.array([0], dtype=np.int64)
        self.push()
        size = m.nx + 6
        self.H = np.zeros((size, size))  # approximate inverse Jacobian (scaled)
        self.H_state = np.zeros(1, dtype=np.int64)
        self.info = np.zeros(kernels.INFO)
        # the kernel's bundles, built once (their arrays are updated in place), and its
        # call on them, checked once
        args = (self.model, self.free, (self.X, self.L, self.pc, self.R, self.rotvec),
                self.tol, (self.hist_X, self.hist_L, self.hist_pc, self.hist_R, self.nhist),
                (self.H, self.H_state), self.info)
        self._step = kernels.prepared("track_step", *args)

    def push(self) -> None:
        """Make the current state the latest in the history (after a solve of the
        caller's, such as a fallback)."""
        for hist in (self.hist_X, self.hist_L, self.hist_pc, self.hist_R):
            hist[1:] = hist[:-1].copy()
        self.hist_X[0], self.hist_L[0] = self.X, self.L
        self.hist_pc[0], self.hist_R[0] = self.pc, self.R
        self.nhist[0] = min(self.nhist[0] + 1, len(self.hist_X))

    def adopt(self, sol: Solution) -> None:
        """Continue from ``sol`` (a solution of the caller's), as the latest."""
        self.X[:], self.L[:] = sol._x, sol.lengths
        self.pc[:], self.R[:] = sol.position, sol.R
        self.H_state[0] = 0
        self.push()

    def step(self, lengths=None, position=None, rotvec=None) -> Status:
        """One solve at the new given values (lengths m for forward kinematics, or
        position m and rotation vector rad for inverse kinematics)."""
        if lengths is not None:
            self.L[:] = lengths
        if position is not None:
            self.pc[:] = position
            self.rotvec[:] = rotvec  # the kernel sets R = exp(hat(rotvec))
        return _STATUS[self._step()]

    @property
    def jacobian_evaluations(self) -> int:
        """Exact Jacobians of the last step."""
        return int(self.info[kernels.I_JACOBIANS])

    @property
    def quasi_newton_iterations(self) -> int:
        """Quasi-Newton (Broyden) iterations of the last step."""
        return int(self.info[kernels.I_QN])

    def state(self, latest: bool = True) -> State:
        """The current state (``latest`` False: the last solution in the history)."""
        if latest:
            L, X, pc, R = self.L, self.X, self.pc, self.R
        else:
            L, X, pc, R = self.hist_L[0], self.hist_X[0], self.hist_pc[0], self.hist_R[0]
        s = self.start
        return State(design=self.design, lengths=L, _x=X, position=pc, R=R,
                     force=s.force, moment=s.moment, steps=s.steps, scheme=s.scheme)


@dataclass(frozen=True, eq=False)
class Chain:
    """What :func:`chain` found, per point (kernel layout, SI units, base frame): X (N,
    n, NX) leg unknowns, lengths (N, n), position (N, 3), R (N, 3, 3), status (N,)
    kernel status codes, residual (N,) (scaled, in the scales its solve started from),
    iterations (N,); with verdicts, their compiled data (pcm.engine.kernels.sweeps:
    _verdict_data): schur (N, 6, 6), ncp (N, n), base_depth, platform_depth,
    peaks (N, n, NPEAK: curvatures and strains, the kernel layout's PK_ slots), gaps
    (N, n, n), scales (N, 3), valid where converged (point 0 excepted: ``first`` has its
    own)."""

    first: Solution
    X: np.ndarray
    lengths: np.ndarray
    position: np.ndarray
    R: np.ndarray
    status: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    verdicts: dict | None

    @property
    def converged(self) -> np.ndarray:
        return self.status == kernels.CONVERGED

    def state(self, j: int) -> State:
        """Point j as a State (its load and grid those of ``first``)."""
        f = self.first
        return State(design=f.design, lengths=self.lengths[j], _x=self.X[j],
                     position=self.position[j], R=self.R[j], force=f.force,
                     moment=f.moment, steps=f.steps, scheme=f.scheme)


def chain(first: Solution, given: np.ndarray, tol: float = DEFAULT_TOL,
          max_iter: int = DEFAULT_MAX_ITER, verdicts: bool = False) -> Chain:
    """Solve a sequence in compiled code, each point continued from the last converged
    one (kernels.solve_chain: a tangent step and quasi-Newton iterations where they
    stay in the Newton-Kantorovich regime, else follow() coarse-to-fine), from
    ``first``, a converged solution at given[0]. given (N, n + 6): per point [L_1..L_n,
    x, y, z, rx, ry, rz] (m, rad), of which the entries ``first``'s kind prescribes are
    used (lengths for forward, the pose for inverse kinematics). verdicts: also the
    compiled part of every converged point's verdicts (see :class:`Chain`;
    :func:`pcm.solver.verdicts.assess_chain` makes them verdicts)."""
    d = first.design
    n = d.n_legs
    free = np.zeros(n + 6, dtype=bool)
    if first.kind.startswith("inverse"):
        free[:n] = True
    else:
        free[n:] = True
    m = first.packed
    k = given.shape[0]
    oX, oL = np.zeros((k, n, kernels.NX)), np.zeros((k, n))
    opc, oR = np.zeros((k, 3)), np.zeros((k, 3, 3))
    code, res, its = np.zeros(k, dtype=np.int64), np.zeros(k), np.zeros(k, dtype=np.int64)
    steps = first.steps
    model = (m.P, m.leg_flags, m.load(first.force, first.moment), m.scales(first.lengths), steps,
             kernels.SCHEME_NAMES.index(first.scheme))
    kv = k if verdicts else 0
    vout = {"schur": np.full((kv, 6, 6), np.nan), "ncp": np.zeros((kv, n), dtype=np.int64),
            "base_depth": np.zeros((kv, n)), "platform_depth": np.zeros((kv, n)),
            "gaps": np.full((kv, n, n), np.inf),
            "peaks": np.zeros((kv, n, kernels.NPEAK)),
            "scales": np.zeros((kv, 3))}
    kernels.solve_chain(model, free, np.ascontiguousarray(given, float), _coarse(steps),
                        (float(tol), int(max_iter), float(d.bending_stiffness)),
                        (first._x.copy(), first.lengths.copy(), first.position.copy(),
                         first.R.copy()),
                        (oX, oL, opc, oR, code, res, its), bool(verdicts),
                        m.plates, tuple(vout.values()))
    return Chain(first, oX, oL, opc, oR, code, res, its, vout if verdicts else None)


# Design's own forward() and inverse(): the solver layer attaches them (design.py does not
# import the solver, so there is no import cycle).
Design.forward = forward
Design.inverse = inverse


def assessment(state: State) -> Assessment:
    """The verdicts' reports of an equilibrium (:func:`pcm.solver.verdicts.assess`): those the
    Solution was made with, or computed now (a Solution made with ``verdicts=False``, or a
    State the caller knows to be an equilibrium)."""
    if (isinstance(state, Solution) and state.stability is not None
            and state.geometry is not None and state._jacobian is not None):
        return Assessment(state.stability, state.geometry, state._jacobian, state._peaks)
    m = state.packed
    return assess(m, state.lengths, state._x, state.position, state.R,
                  m.load(state.force, state.moment), m.scales(state.lengths), state.steps,
                  kernels.SCHEME_NAMES.index(state.scheme))


def kernels_in_use() -> str:
    """Which compiled code answers the kernels' main entry points, and why (for
    ``pcm --version``): the module compiled ahead of time, or numba's JIT."""
    kind, why = kernels.binding.backend()
    return f"{'ahead-of-time' if kind == 'aot' else 'numba JIT'} ({why})"
