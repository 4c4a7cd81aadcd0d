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

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np

from . import kernels, so3
from .design import POSE_NAMES, Design, check_pose_names

__all__ = ["Status", "Solution", "forward", "inverse", "solve", "ConvergenceError",
           "DEFAULT_STEPS", "DEFAULT_TOL", "POSE_NAMES"]

#: Integration scheme: Butcher's sixth-order RK6 ("rk6") or classical RK4 ("rk4").
#: At equal cost (20 RK6 steps = 140 right-hand sides, 40 RK4 steps = 160) RK6 is 4x more
#: accurate on the prototype's most bent legs (2.5e-5 mm against 1.1e-4 mm); see
#: tests/test_convergence.py.
DEFAULT_SCHEME = "rk6"
#: Steps per leg. Chosen from the convergence study in tests/test_convergence.py: with 20
#: RK6 steps the prototype's IK lengths are within 5e-5 mm of the converged (h -> 0)
#: values over the paper's workspace and the trajectory benchmark (legs 600 mm long and
#: strongly bent); errors fall as h^6.
DEFAULT_STEPS = 20
#: Largest scaled residual accepted (lengths / mean leg length, forces / (EI / l^2),
#: moments / (EI / l), angles in rad). On the prototype: 4e-8 mm, 2e-11 N, 7e-9 N mm.
DEFAULT_TOL = 1e-10
DEFAULT_MAX_ITER = 60



class Status(enum.Enum):
    """Outcome of a solve; the value is a message for people."""

    CONVERGED = "converged"
    MAX_ITER = "not converged: iteration limit reached"
    STALLED = ("not converged: no damped Newton or Levenberg-Marquardt step reduced the "
               "error (no solution nearby, or a fold)")
    SINGULAR = ("not converged: singular Jacobian (a bifurcation or buckled leg, or an "
                "ill-posed problem)")
    NONFINITE = "not converged: the residual became non-finite (the rods blew up)"


_STATUS = {kernels.CONVERGED: Status.CONVERGED, kernels.MAX_ITER: Status.MAX_ITER,
           kernels.STALLED: Status.STALLED, kernels.SINGULAR: Status.SINGULAR,
           kernels.NONFINITE: Status.NONFINITE}


class ConvergenceError(RuntimeError):
    """Raised by ``Solution.check()`` for a solve that did not converge."""

    def __init__(self, solution: "Solution"):
        super().__init__(solution.message)
        self.solution = solution


@dataclass(frozen=True, eq=False)
class Solution:
    """Result of a forward or inverse kinematics solve (SI units, base frame).

    lengths : (n,) leg lengths (m).
    position : (3,) platform-frame origin (m). rotation : (3, 3) platform orientation,
    mapping platform-frame vectors to the base frame; rotvec : its rotation vector (rad).
    base_force, base_moment : (n, 3) internal force n(0) (N) and moment m(0) (N m) at each
        leg's base; the rod exerts them on its base support.
    tensions : (n,) axial force at each base, n(0) . tangent (N, positive = tension):
        the actuator force.
    tip_force, tip_moment : (n, 3) n(L), m(L): what each leg carries into the platform.
    residuals : largest residual of each block in user units: ``position_mm``,
        ``orientation_deg`` (or tip moment for spherical tips, ``moment_Nmm``),
        ``force_N``, ``moment_Nmm``.
    residual : largest scaled residual (the convergence test is residual <= tol).
    """

    design: Design
    kind: str
    status: Status
    iterations: int
    residual: float
    residuals: dict
    lengths: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    unknowns: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    steps: int
    tol: float
    jacobian_evaluations: int = 0
    scheme: str = DEFAULT_SCHEME
    strategy: str = ""
    _states: dict = field(default_factory=dict, repr=False)

    @property
    def converged(self) -> bool:
        """True when the residual met the tolerance (``status`` is CONVERGED)."""
        return self.status is Status.CONVERGED

    @property
    def rotvec(self) -> np.ndarray:
        """(3,) rotation vector (rad) of ``rotation``: R = exp(hat(rotvec))."""
        return so3.log(self.rotation)

    @property
    def message(self) -> str:
        """One line: how the solve ended, iterations, strategy and residual per block
        (mm, deg, N, N mm); with a hint when it did not converge."""
        r = self.residuals
        how = f" ({self.strategy})" if self.strategy else ""
        text = (f"{self.kind}: {self.status.value} after {self.iterations} iterations{how}; "
                f"largest residuals: position {r['position_mm']:.3g} mm, orientation "
                f"{r['orientation_deg']:.3g} deg, tip moment {r['tip_moment_Nmm']:.3g} N mm, "
                f"platform force {r['force_N']:.3g} N, platform moment "
                f"{r['moment_Nmm']:.3g} N mm (scaled {self.residual:.3g}, tolerance "
                f"{self.tol:.3g})")
        if not self.converged:
            text += (". Hint: start from a nearby converged solution (guess=...), approach "
                     "the target in smaller steps, or check that it is reachable.")
        return text

    def check(self) -> "Solution":
        """Return self if converged, else raise :class:`ConvergenceError` with the residual."""
        if not self.converged:
            raise ConvergenceError(self)
        return self

    @property
    def base_force(self) -> np.ndarray:
        """(n, 3) internal force n(0) at each leg's base (N, base frame)."""
        return self.unknowns[:, 0:3].copy()

    @property
    def base_moment(self) -> np.ndarray:
        """(n, 3) internal moment m(0) at each leg's base (N m, base frame); zero about the
        tangent of a torsion-free base and zero for a spherical one."""
        out = np.zeros((self.design.n_legs, 3))
        for i, leg in enumerate(self.design.legs):
            mu = self.unknowns[i, 3:6].copy()
            if leg.base_joint == "spherical":
                continue
            if leg.base_joint != "clamped":
                mu[2] = 0.0
            out[i] = so3.exp(leg.base_rotation) @ mu
        return out

    @property
    def base_tangents(self) -> np.ndarray:
        """(n, 3) unit tangent of each rod at its base (base frame): the hole's axis, or
        for a spherical base the tilted one."""
        out = np.zeros((self.design.n_legs, 3))
        for i, leg in enumerate(self.design.legs):
            R0 = so3.exp(leg.base_rotation)
            if leg.base_joint == "spherical":
                R0 = R0 @ so3.exp(np.array([self.unknowns[i, 3], self.unknowns[i, 4], 0.0]))
            out[i] = R0[:, 2]
        return out

    @property
    def tensions(self) -> np.ndarray:
        """(n,) axial force at each base, n(0) . tangent (N, positive = tension): the
        actuator force."""
        return np.einsum("ij,ij->i", self.base_force, self.base_tangents)

    @property
    def tip_force(self) -> np.ndarray:
        """(n, 3) internal force n(L) at each leg's tip (N, base frame): what the leg
        carries into the platform."""
        return np.array([s["n"][-1] for s in self.rod_states()])

    @property
    def tip_moment(self) -> np.ndarray:
        """(n, 3) internal moment m(L) at each leg's tip (N m, base frame)."""
        return np.array([s["m"][-1] for s in self.rod_states()])

    def rod_states(self, steps: int | None = None) -> list[dict]:
        """Each leg's state along its arc length, integrated with the solve's RK4 grid
        (or a finer one): a list of dicts with ``s`` (m), ``p`` (k, 3) m, ``R`` (k, 3, 3),
        ``n`` (k, 3) N, ``m`` (k, 3) N m, all in the base frame."""
        steps = self.steps if steps is None else int(steps)
        if steps not in self._states:
            P, F, _ = self.design.packed()
            out = []
            for i in range(self.design.n_legs):
                a = kernels.rod_states(P[i], F[i], float(self.lengths[i]),
                                       self.unknowns[i].copy(), steps,
                                       kernels.SCHEME_NAMES.index(self.scheme))
                out.append({"s": a[:, 0], "p": a[:, 1:4], "R": a[:, 4:13].reshape(-1, 3, 3),
                            "n": a[:, 13:16], "m": a[:, 16:19]})
            self._states[steps] = out
        return self._states[steps]


def _scales(design: Design, lengths: np.ndarray) -> np.ndarray:
    ls = float(np.mean(lengths))
    fs = design.bending_stiffness / ls**2
    return np.array([ls, fs, fs * ls])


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
    bad = (L <= 0) | (L < MIN_LENGTH) | (L > LIMITS["length"])
    if np.any(bad):
        i = int(np.argmax(bad))
        what = "must be > 0" if L[i] <= 0 else (f"is out of range ({MIN_LENGTH:g} to "
                                                 f"{LIMITS['length']:g} m)")
        raise ValueError(f"{name}: leg {i + 1} length {what}, got {float(L[i])!r} m")


def _cold_pose(design: Design, L: np.ndarray):
    """Straight-leg guess for FK: platform level, above the base centroid."""
    b = design.base_points
    r = design.platform_points
    d = np.linalg.norm((b - b.mean(0))[:, :2] - (r - r.mean(0))[:, :2], axis=1)
    h = np.sqrt(np.maximum(L**2 - d**2, (0.5 * L) ** 2))
    pc = b.mean(0) + np.array([0.0, 0.0, h.mean()]) - r.mean(0)
    return pc, np.eye(3)


START_METHODS = ("beam", "straight")


def _start(design: Design, L, pose, free, method):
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
    P, Fl, _ = design.packed()
    L = np.array(L, dtype=float)
    pose = np.array(pose, dtype=float)
    held = design.held_mask
    pose[held] = design.held_pose[held]
    fit = free.copy()
    fit[n:] &= ~held
    kernels.beam_pose(P, Fl, L, pose, fit)
    X = np.zeros((n, 6))
    Lb = np.zeros(n)
    kernels.beam_guess(P, Fl, pose, X, Lb)
    if method == "straight":
        X[:] = 0.0
        Rp = so3.exp(pose[3:])
        Lb = np.linalg.norm(pose[:3] + design.platform_points @ Rp.T - design.base_points,
                            axis=1)
    L[free[:n]] = Lb[free[:n]]
    return X, L, pose


def solve(design: Design, lengths, position, rotation, free_mask, *, force=None, moment=None,
          guess: Solution | None = None, start: str = "beam", steps: int | None = None,
          scheme: str | None = None, tol: float | None = None, max_iter: int | None = None,
          kind: str = "solve") -> Solution:
    """General coupled solve. ``free_mask`` (n + 6 bools) marks which of
    [L_1..L_n, x, y, z, rx, ry, rz] are unknowns; exactly 6 must be. Given values are
    taken from ``lengths`` (m) and ``position`` (m) / ``rotation`` (rotation vector, rad);
    the values given for unknowns seed the cold start.

    With ``guess`` (an earlier Solution) the solve starts there. Otherwise it starts cold
    by ``start`` ("beam" or "straight", see :data:`START_METHODS`) and, if that fails,
    falls back in turn to the other cold start and to continuation: the given values are
    moved from an easy configuration (equal lengths, or a level platform) to the target
    in 4, then 16 steps, each warm-started from the last. ``Solution.strategy`` says
    which one succeeded. A warm-started inverse kinematics result far from the
    beam-theory estimate (:data:`DISTANT`; a looped branch reached from a distant guess)
    is replaced by the cold plan's, when that one is not far too.
    """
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
    if opts["steps"] < 1:
        raise ValueError(f"steps must be >= 1, got {opts['steps']}")
    F = np.zeros(3) if force is None else _as_vec(force, 3, "force", "force")
    M = np.zeros(3) if moment is None else _as_vec(moment, 3, "moment", "moment")
    L = np.array(lengths, dtype=float)
    pose = np.concatenate([np.asarray(position, dtype=float), np.asarray(rotation, float)])
    _check_lengths(design, np.where(free[:n], 1.0, L))
    if guess is not None:
        if guess.design.n_legs != n:
            raise ValueError("guess: from a design with a different number of legs")
        L0 = np.where(free[:n], guess.lengths, L)
        pose0 = np.where(free[n:], np.concatenate([guess.position, guess.rotvec]), pose)
        R0 = guess.rotation if free[n + 3:].all() else None
        warm = _run(design, L0, pose0, R0, guess.unknowns.copy(), free, F, M, opts, kind,
                    "warm start")
        if not (warm.converged and free[:n].any()):
            return warm
        # IK from a guess far from the target can land on a looped branch (legs several
        # times too long); check it against beam theory as a cold result is, and if it is
        # far, take the cold plan's answer when that one is not
        _, Lb, pb = _start(design, L, pose, free, "beam")
        if _near_estimate(design, warm, Lb, pb, free):
            return warm
        cold = _cold_plan(design, L, pose, free, F, M, opts, kind, start)
        if cold.converged and "far from the beam-theory estimate" not in cold.strategy:
            return dataclasses.replace(cold, strategy=cold.strategy + (
                "; the warm start had converged to a distant equilibrium (a looped branch)"))
        return dataclasses.replace(warm, strategy=warm.strategy + (
            "; far from the beam-theory estimate (a looped branch?), and no cold start "
            "found another"))
    return _cold_plan(design, L, pose, free, F, M, opts, kind, start)


def _cold_plan(design, L, pose, free, F, M, opts, kind, start) -> Solution:
    """Cold starts with fallbacks (see :func:`solve`)."""
    n = design.n_legs
    # continuation from an easy configuration: equal given lengths, level platform
    home_L = np.where(free[:n], L, L[~free[:n]].mean() if (~free[:n]).any() else L)
    home_pose = pose.copy()
    home_pose[3:] = np.where(free[n + 3:], pose[3:], 0.0)
    home_pose[:2] = np.where(free[n:n + 2], pose[:2],
                             design.base_points[:, :2].mean(0) - design.platform_points[:, :2].mean(0))
    home = "equal lengths" if not free[:n].all() else "a level platform"

    def direct(method):
        X0, L0, pose0 = _start(design, L, pose, free, method)
        sol = _run(design, L0, pose0, None, X0, free, F, M, opts, kind, f"{method} start")
        return sol, sol.converged and not _near_estimate(design, sol, L0, pose0, free)

    def continuation(nsub, method):
        X0, L0, p0 = _start(design, home_L, home_pose, free, method)
        sol = _run(design, L0, p0, None, X0, free, F, M, opts, kind, "")
        for k in range(1, nsub + 1):
            if not sol.converged:
                break
            a = k / nsub
            Lk = np.where(free[:n], sol.lengths, home_L + a * (L - home_L))
            pk = np.where(free[n:], np.concatenate([sol.position, sol.rotvec]),
                          home_pose + a * (pose - home_pose))
            Rk = sol.rotation if free[n + 3:].all() else None
            sol = _run(design, Lk, pk, Rk, sol.unknowns.copy(), free, F, M, opts, kind,
                       f"continuation in {nsub} steps from {home} ({method} start)")
        return sol, False

    other = [m for m in START_METHODS if m != start][0]
    if start == "beam":
        plan = [lambda: direct("beam"), lambda: direct("straight"),
                lambda: continuation(4, "beam"), lambda: continuation(16, "beam")]
    else:  # the paper's zero guess first, and continuation from it, before beam theory
        plan = [lambda: direct("straight"), lambda: continuation(4, "straight"),
                lambda: continuation(16, "straight"), lambda: direct(other)]
    first = distant = None
    for attempt in plan:
        sol, far = attempt()
        first = first or sol
        if sol.converged and not far:
            if distant is not None:
                sol = dataclasses.replace(sol, strategy=sol.strategy + (
                    "; an earlier cold start had converged to a distant equilibrium, not "
                    "the one connected to this start"))
            return sol
        if far:
            distant = distant or sol
    if distant is not None:
        return dataclasses.replace(distant, strategy=distant.strategy + (
            "; far from the beam-theory estimate (a buckled or looped branch?), and no "
            "other start found another"))
    return first


#: A cold-start result whose lengths or position differ from the beam-theory estimate by
#: more than this fraction of the mean leg length is treated as a distant equilibrium (a
#: looped or buckled branch): the solver then looks for the one connected by continuation.
DISTANT = 0.25


def _near_estimate(design: Design, sol: Solution, L0, pose0, free) -> bool:
    n = design.n_legs
    ls = float(np.mean(sol.lengths))
    dL = np.abs(sol.lengths - L0)[free[:n]].max(initial=0.0)
    dp = np.abs(sol.position - pose0[:3])[free[n:n + 3]].max(initial=0.0)
    return max(dL, dp) <= DISTANT * ls


def _run(design, L, pose, Rp, X, free, F, M, opts, kind, strategy) -> Solution:
    """One Newton solve from the given start (Rp overrides the pose's rotation vector)."""
    n = design.n_legs
    L = np.array(L, dtype=float)
    pc = np.array(pose[:3], dtype=float)
    rv = np.array(pose[3:], dtype=float)
    Rp = so3.exp(rv) if Rp is None else np.array(Rp, dtype=float)
    rot_chart = bool(free[n + 3:].any() and not free[n + 3:].all())
    P, Fl, _ = design.packed()
    load = design.load_vector(F, M)
    scales = _scales(design, L)
    info = np.zeros(5)
    r_all = np.zeros((n, 12))
    bal = np.zeros(6)
    code = kernels.newton(P, Fl, L, free, pc, Rp, rv, rot_chart, X, load, scales,
                          opts["steps"], kernels.SCHEME_NAMES.index(opts["scheme"]),
                          opts["tol"], opts["max_iter"], info, r_all, bal)
    Rp = so3.exp(rv) if rot_chart else Rp
    sol = Solution(design=design, kind=kind, status=_STATUS[int(code)],
                   iterations=int(info[0]), residual=float(info[1]), residuals={},
                   lengths=L, position=pc, rotation=Rp, unknowns=X, force=F, moment=M,
                   steps=opts["steps"], tol=opts["tol"], jacobian_evaluations=int(info[3]),
                   strategy=strategy, scheme=opts["scheme"])
    sol.residuals.update(_residual_blocks(sol.design, Fl, r_all, bal, scales))
    return sol


def _residual_blocks(design: Design, Fl, r_all, bal, scales) -> dict:
    """Largest residual of each block in user units, from the kernel's scaled residuals."""
    ls, fs, ms = scales
    pos = ori = tipm = 0.0
    for i, leg in enumerate(design.legs):
        k, _ = kernels.leg_sizes(Fl[i])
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


def forward(design: Design, lengths, *, force=None, moment=None, guess: Solution | None = None,
            start: str = "beam", steps: int | None = None, scheme: str | None = None,
            tol: float | None = None, max_iter: int | None = None) -> Solution:
    """Forward kinematics: the equilibrium pose for given leg lengths and platform load.

    lengths : (n,) leg lengths (m) between base holes and platform.
    force, moment : applied at the platform-frame origin, base frame (N, N m).
    guess : an earlier Solution to start from (warm start).
    start : cold start without a guess: "beam" (legs bent as linear beams, pose fitted to
        the lengths; the default) or "straight" (straight unloaded legs and a level
        platform above the base, the paper's zero guess). See :func:`solve` for fallbacks.
    steps, scheme : integration steps per leg and scheme (defaults :data:`DEFAULT_STEPS`,
        :data:`DEFAULT_SCHEME`); tol : see :data:`DEFAULT_TOL`.

    Returns a :class:`Solution`; check ``.converged`` (or call ``.check()``).
    """
    n = design.n_legs
    L = _as_vec(lengths, n, "lengths")
    _check_lengths(design, L)
    pc, Rp = _cold_pose(design, L)  # held coordinates: _start puts them at the guide's
    free = np.zeros(n + 6, dtype=bool)
    free[n:] = True
    return solve(design, L, pc, so3.log(Rp), free, force=force, moment=moment, guess=guess,
                 start=start, steps=steps, scheme=scheme, tol=tol, max_iter=max_iter,
                 kind="forward kinematics")


def inverse(design: Design, position, rotation=(0.0, 0.0, 0.0), *, force=None, moment=None,
            free=(), lengths=None, guess: Solution | None = None, start: str = "beam",
            steps: int | None = None, scheme: str | None = None, tol: float | None = None,
            max_iter: int | None = None) -> Solution:
    """Inverse kinematics: leg lengths and base wrenches that hold a given platform pose.

    position : (3,) platform-frame origin (m, base frame); rotation : rotation vector (rad),
        R = exp(hat(rotation)).
    force, moment : applied at the platform-frame origin, base frame (N, N m).
    free : for designs with fewer than 6 legs, the 6 - n pose coordinates (names from
        ``x, y, z, rx, ry, rz``) that are outputs rather than prescribed; the given values
        of those coordinates serve as the initial guess.
    lengths : for designs with more than 6 legs, a dict {leg number (from 1): length (m)}
        prescribing n - 6 lengths; the others are solved for. Choose them so that the
        remaining six legs form a well-conditioned hexapod (for the paired patterns:
        prescribe both legs of a pair), or nearby poses need wildly different lengths.
    guess : an earlier Solution to start from (warm start); start : cold start, see
        :func:`forward`.

    Returns a :class:`Solution` (its ``lengths`` are the answer; ``tensions`` the
    actuator forces); check ``.converged`` (or call ``.check()``). Refused (ValueError)
    for a design whose platform guide holds coordinates (``platform.held``).
    """
    n = design.n_legs
    if design.platform_held:
        raise ValueError(f"inverse kinematics: the design's platform guide holds "
                         f"{', '.join(design.platform_held)} (platform.held), so the pose "
                         f"is not the actuators' to set; use forward kinematics")
    p = _as_vec(position, 3, "position", "length")
    rv = _as_vec(rotation, 3, "rotation", "rotation")
    free = check_pose_names(free, "free")
    lengths = {} if lengths is None else dict(lengths)
    need_free = max(0, 6 - n)
    need_lengths = max(0, n - 6)
    if len(free) != need_free:
        raise ValueError(
            f"a {n}-leg design has {n} actuated lengths: inverse kinematics can prescribe "
            f"only {min(n, 6)} of the 6 pose coordinates, so exactly {need_free} must be "
            f"left free (free=...), got {len(free)}")
    if len(lengths) != need_lengths:
        raise ValueError(
            f"a {n}-leg design is redundantly actuated: give {need_lengths} leg lengths "
            f"(lengths={{leg: length}}) to make inverse kinematics unique, got {len(lengths)}")
    mask = np.ones(n + 6, dtype=bool)
    mask[n:] = False
    for name in free:
        mask[n + POSE_NAMES.index(name)] = True
    Rd = so3.exp(rv)
    targets = p + design.platform_points @ Rd.T
    L = np.linalg.norm(targets - design.base_points, axis=1)
    for leg, value in lengths.items():
        if not (isinstance(leg, (int, np.integer)) and 1 <= leg <= n):
            raise ValueError(f"lengths: leg numbers run from 1 to {n}, got {leg!r}")
        v = float(value)
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"lengths: leg {leg} length must be finite and > 0, got {value!r}")
        L[leg - 1] = v
        mask[leg - 1] = False
    return solve(design, L, p, rv, mask, force=force, moment=moment, guess=guess, start=start,
                 steps=steps, scheme=scheme, tol=tol, max_iter=max_iter,
                 kind="inverse kinematics")
