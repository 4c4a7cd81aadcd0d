"""Actuation-based force sensing (Black, Till and Rucker, IEEE T-RO 2018): the platform's
pose and the external wrench on it from measured leg lengths and actuator forces.

Given n lengths L and n tensions T (n(0) . t(0) at each base, positive in tension, as
:attr:`pcm.Solution.tensions`), the unknowns are the pose (6) and the wrench W = [F; M]
(6; force N and moment N m at the platform-frame origin, base frame, dead loads). The
pose is the forward kinematics of L under W; W solves T(L, W) = T_measured by Newton on
its six components, every evaluation a forward solve warm-started from (continued along
the load path of) the last, so the answer stays on the branch of the first solve. The
Newton matrix A = dT/dW (n x 6) and B = dT/dL (n x n, W held) are exact, from the
implicit-function theorem at the equilibrium (one factorisation of the solver's
Jacobian; :func:`pcm.solver.statics.tension_gradient` for T's own derivative).

Covariance by linearisation at the solution: dW = A_f^+ (dT - B dL) over the solved
components f, so Cov(W) = A_f^+ (S_T + B S_L B^T) A_f^+T with S_T = diag(sigma_force^2)
and S_L = diag(sigma_length^2) (independent Gaussian errors); the pose's covariance
follows from its response to L and W the same way.

Observability: the singular values of A with moments counted per platform radius r_p
(the largest attachment radius): columns [F (N); M / r_p (N)], so every singular value
is N of tension per N of load. Six legs: A is square and every component is found (the
weakest direction the right singular vector of the smallest singular value). Fewer
legs: A has rank at most n; the components touching its null space are unobservable and
reported as such (NaN, never zero), unless held at stated values (``held``), the others
then solved. More legs: least squares (Gauss-Newton); the residual says how consistent
the measurements are.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import io
from ..io.units import WRENCH_COMPONENTS
from ..model import so3
from ..model.design import Design
from ..model.limits import ParameterError
from ..solver.results import ConvergenceError, SolveOptions, Solution
from ..solver.statics import equilibrium, forward, scales as solver_scales, tension_gradient
from .sensitivity import linearise

__all__ = ["Sensing", "SensingRows", "sense", "sense_rows", "WRENCH_NAMES", "wrench_maps"]

#: The wrench components, in the order of every vector and matrix here.
WRENCH_NAMES = WRENCH_COMPONENTS
#: Newton on the wrench stops when its step, in the scaled units [F; M / r_p] over the
#: solver's force scale, is below this (the forward solves' own resolution is 1e-10).
STEP_TOL = 1e-9
MAX_ITER = 30
#: A component is unobservable when its share of A's null space exceeds this.
NULL_TOL = 1e-8


def _moment_radius(design: Design) -> float:
    """r_p (m): the largest platform attachment radius, the moment scale."""
    r = np.linalg.norm(design.platform_points - design.platform_points.mean(0), axis=1)
    return float(max(r.max(), 1e-3))


def wrench_maps(sol: Solution):
    """(A, B, P_W, P_L) at a converged forward kinematics solution (SI): A = dT/dW (n, 6),
    N per [N, N m]; B = dT/dL (n, n), N/m, wrench held; P_W (6, 6) and P_L (6, n) the
    response of the pose [position (m); rotation vector (rad)] to W and to L."""
    lin = linearise(sol)
    n, nx, (ls, fs, ms) = sol.design.n_legs, lin.n_unknowns, lin.scales
    dr_dW = np.zeros((nx + 6, 6))
    dr_dW[nx:nx + 3, 0:3] = -np.eye(3) / fs   # balance rows: (sum n - F) / fs
    dr_dW[nx + 3:, 3:6] = -np.eye(3) / ms     # (sum moments - M) / ms
    held = sol.design.held_mask
    dr_dW[nx:][held] = 0.0                     # a guide's rows hold the pose instead
    # -(dr/dx)^-1 [dr/dW, dr/dL]; numpy's solve, not lin.solve: scipy's lu_solve with
    # many right-hand sides ran 12-15 ms (its threaded OpenBLAS on a busy machine), 8 us here
    dx = -np.linalg.solve(lin.J, np.hstack([dr_dW, lin.J_lengths / ls]))
    dx_dW, dx_dL = dx[:, :6], dx[:, 6:]
    G = tension_gradient(sol)
    Jr_inv = np.linalg.inv(so3.right_jacobian(sol.rotvec))

    def pose(dx):
        return np.vstack([dx[nx:nx + 3] * ls, Jr_inv @ dx[nx + 3:nx + 6]])
    return G @ dx_dW[:nx], G @ dx_dL[:nx], pose(dx_dW), pose(dx_dL)


def _sigma(value, n: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float).ravel()
    if a.size not in (1, n):
        raise ParameterError(name, f"expected one value or one per leg ({n}), got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ParameterError(name, f"must be finite and >= 0, got {a.tolist()}")
    return np.full(n, a[0]) if a.size == 1 else a


def _held(held) -> dict:
    out = {}
    for name, value in dict(held or {}).items():
        key = str(name).upper()
        if key not in WRENCH_NAMES:
            raise ParameterError("held", f"wrench components are {' '.join(WRENCH_NAMES)}, "
                                 f"got {name!r}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not np.isfinite(v):
            raise ParameterError("held", f"{key} must be a finite number, got {value!r}")
        out[WRENCH_NAMES.index(key)] = v
    if len(out) == 6:
        raise ParameterError("held", "all six components held: nothing left to sense")
    return out


def _measured(design: Design, values, name: str, positive: bool) -> np.ndarray:
    n = design.n_legs
    a = np.asarray(values, dtype=float)
    if a.shape != (n,):
        raise ParameterError(name, f"the design {design.name!r} has {n} legs, got "
                             f"{a.size} values")
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, f"values must be finite, got {a.tolist()}")
    if positive and np.any(a <= 0):
        raise ParameterError(name, f"leg lengths must be > 0, got {a.tolist()}")
    return a


@dataclass(frozen=True, eq=False)
class Sensing:
    """What :func:`sense` found (SI inside; ``to_dict`` and ``text`` in N, N mm, mm, deg).

    solution : the forward kinematics equilibrium at the measured lengths under the
        sensed wrench (pose, verdicts); wrench (6,) [F (N); M (N m)] at the platform-frame
        origin, base frame, NaN where unobservable; covariance (6, 6) in N and N m (NaN
        rows and columns where unobservable, zero where held); pose_std (6,) position (m)
        and rotation vector (rad); singular_values (k,) of A in N per N (moments per
        r_p, ``moment_radius`` m), descending; weakest (6,) the unit direction of the
        smallest, [F; M / r_p]; null (6, m) the directions the legs cannot see, same
        units; held : the indices held at stated values; residual (n,) T_model -
        T_measured (N); iterations of Newton on the wrench; converged.
    """

    solution: Solution
    lengths: np.ndarray
    measured: np.ndarray
    wrench: np.ndarray
    covariance: np.ndarray
    pose_std: np.ndarray
    singular_values: np.ndarray
    weakest: np.ndarray
    null: np.ndarray
    held: tuple
    moment_radius: float
    residual: np.ndarray
    iterations: int
    converged: bool
    message: str = ""
    sigma_force: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma_length: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def force(self) -> np.ndarray:
        return self.wrench[:3]

    @property
    def moment(self) -> np.ndarray:
        return self.wrench[3:]

    @property
    def std(self) -> np.ndarray:
        """(6,) standard deviation of each wrench component (N, N m)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def unobservable(self) -> tuple:
        """Names of the components the legs cannot determine (none held there)."""
        return tuple(WRENCH_NAMES[k] for k in range(6) if np.isnan(self.wrench[k]))

    @property
    def flags(self) -> tuple:
        return tuple(f.value for f in self.solution.flags) if self.converged else ()

    def weakest_name(self) -> str:
        """The weakest direction for people: its dominant component ('MZ'), or the
        combination of those over 0.1 ('0.71 FX - 0.71 MY'), moments per r_p."""
        v = self.weakest
        if not np.all(np.isfinite(v)) or not v.any():
            return ""
        k = int(np.argmax(np.abs(v)))
        v = v * np.sign(v[k])
        if v[k] ** 2 >= 0.9:
            return WRENCH_NAMES[k]
        parts = [(abs(x), WRENCH_NAMES[j], x) for j, x in enumerate(v) if abs(x) > 0.1]
        return " ".join(f"{'-' if x < 0 else ('+' if i else '')}{'' if not i else ' '}"
                        f"{abs(x):.2f} {nm}" for i, (_, nm, x) in enumerate(parts))

    def _user(self):
        w = self.wrench * np.r_[1, 1, 1, io.NMM, io.NMM, io.NMM]
        sd = self.std * np.r_[1, 1, 1, io.NMM, io.NMM, io.NMM]
        sd[np.isnan(self.wrench)] = np.nan
        ps = self.pose_std * np.r_[io.MM, io.MM, io.MM, io.DEG, io.DEG, io.DEG]
        return w, sd, ps

    def _pose(self) -> np.ndarray:
        """[x, y, z (mm), rx, ry, rz (deg)], NaN where the unobservable components move it
        (the solution's pose is then that of the minimum-norm wrench)."""
        sol = self.solution
        return np.where(np.isnan(self.pose_std), np.nan, io.pose_user(sol.position, sol.rotvec))

    def to_dict(self) -> dict:
        """JSON-ready, user units: force_N, moment_Nmm (null where unobservable),
        position_mm, rotation_deg (null where the unobservable components move it), std (the same keys, standard deviations), covariance
        (6 x 6: FX FY FZ in N, MX MY MZ in N mm), singular_values (N per N, moments per
        moment_radius_mm), weakest_direction (a name) and weakest_vector, unobservable,
        held, residual_N, iterations, converged, message and the solution's verdicts."""
        w, sd, ps = self._user()
        u = np.r_[1, 1, 1, io.NMM, io.NMM, io.NMM]
        sol = self.solution
        pose = io.to_list(self._pose())
        v = sol.to_dict()
        return {
            "design": sol.design.name, "converged": self.converged, "message": self.message,
            "force_N": io.to_list(w[:3]), "moment_Nmm": io.to_list(w[3:]),
            "position_mm": pose[:3], "rotation_deg": pose[3:],
            "std": {"force_N": io.to_list(sd[:3]), "moment_Nmm": io.to_list(sd[3:]),
                    "position_mm": io.to_list(ps[:3]), "rotation_deg": io.to_list(ps[3:])},
            "covariance": io.to_list(self.covariance * np.outer(u, u)),
            "covariance_order": "FX FY FZ (N), MX MY MZ (N*mm)",
            "singular_values": io.to_list(self.singular_values),
            "moment_radius_mm": io.to_list(self.moment_radius * io.MM),
            "weakest_direction": self.weakest_name(),
            "weakest_vector": io.to_list(self.weakest),
            "unobservable": list(self.unobservable),
            "unobservable_directions": io.to_list(self.null.T),
            "held": [WRENCH_NAMES[k] for k in self.held],
            "lengths_mm": io.to_list(self.lengths * io.MM),
            "measured_tensions_N": io.to_list(self.measured),
            "residual_N": io.to_list(self.residual),
            "iterations": self.iterations,
            **{k: v[k] for k in ("stable", "admissible", "on_branch", "flags",
                                 "clearance_mm", "verdict")},
        }

    def text(self) -> str:
        """For people: the wrench with its standard deviations, the pose, observability."""
        w, sd, ps = self._user()
        sol = self.solution
        pose = self._pose()
        units = ["N"] * 3 + ["N*mm"] * 3
        rows = [f"{sol.design.name}: {self.message}", f"verdict: {sol.verdict}", "",
                " component        value         std"]
        for k, nm in enumerate(WRENCH_NAMES):
            held = " (held)" if k in self.held else ""
            val = "unobservable" if np.isnan(w[k]) else io.fixed(w[k], 6, 12)
            rows.append(f" {nm + ' (' + units[k] + ')':<12} {val:>12} "
                        f"{io.fixed(sd[k], 6, 11)}{held}")
        rows += ["", f"platform position (mm):        {io.vector(pose[:3])}"
                 f"  std {io.vector(ps[:3])}",
                 f"platform rotation vector (deg): {io.vector(pose[3:])}"
                 f"  std {io.vector(ps[3:])}", "",
                 "singular values of dT/dW (N per N, moments per "
                 f"{self.moment_radius * io.MM:.4g} mm): "
                 + " ".join(f"{s:.4g}" for s in self.singular_values),
                 f"weakest direction: {self.weakest_name() or '-'}"]
        if self.unobservable:
            rows.append(f"unobservable with {sol.design.n_legs} legs: "
                        f"{' '.join(self.unobservable)} (hold components at stated values to "
                        f"solve the others)")
        return "\n".join(rows)

    #: The wrench's columns (N, N mm), as the issue that asked for them spells them.
    WRENCH_COLUMNS = ["FX_N", "FY_N", "FZ_N", "MX_Nmm", "MY_Nmm", "MZ_Nmm"]
    CSV_HEADER = (WRENCH_COLUMNS + [f"sd_{c}" for c in WRENCH_COLUMNS]
                  + io.POSE_COLUMNS + [f"sd_{c}" for c in io.POSE_COLUMNS]
                  + ["converged", "stable", "admissible", "on_branch", "flags"])

    def csv_row(self) -> list:
        """This sample's row of CSV_HEADER (user units; NaN where unobservable)."""
        w, sd, ps = self._user()
        sol = self.solution
        return [*w, *sd, *self._pose(), *ps, self.converged,
                sol.stable, sol.admissible, sol.on_branch, " ".join(self.flags)]

    def to_csv(self, path) -> None:
        """One row: CSV_HEADER (FX_N .. MZ_Nmm, sd_ of each, the pose and sd_ of each,
        converged and verdicts). Raises OSError."""
        io.write_csv(path, ["sample"] + self.CSV_HEADER, [[1, *self.csv_row()]])


def _step(A, r, free, scale):
    """The Newton step of the free components (min-norm least squares in the scaled
    units ``scale``), its null space (6, m) and the map K (6, n) dW = K dT."""
    As = A[:, free] * scale[free]
    U, s, Vt = np.linalg.svd(As, full_matrices=True)
    rank = int(np.sum(s > NULL_TOL * max(s.max(initial=0.0), 1e-300)))
    pinv = (Vt[:rank].T / s[:rank]) @ U[:, :rank].T
    K = np.zeros((6, A.shape[0]))
    K[free] = pinv * scale[free][:, None]
    null = np.zeros((6, Vt.shape[0] - rank))
    null[free] = Vt[rank:].T
    return -K @ r, null, K


def sense(design: Design, lengths, forces, *, sigma_force=0.0, sigma_length=0.0,
          held=None, guess: Solution | None = None, wrench_guess=None,
          options: SolveOptions | None = None, tol: float | None = None,
          max_iter: int = MAX_ITER) -> Sensing:
    """The platform pose and external wrench from measured leg lengths and forces.

    lengths : (n,) m; forces : (n,) actuator forces (N, positive in tension, as
        :attr:`pcm.Solution.tensions`).
    sigma_force : N, sigma_length : m: standard deviations of the measurements, one value
        or one per leg (independent Gaussian errors); the covariance is their
        linearisation at the answer.
    held : {component name (FX .. MZ): value (N or N m)}: components stated, not sensed
        (designs with fewer than six legs: hold 6 - n of them to solve the others).
    guess : a converged Solution to continue from (a previous sample's
        ``Sensing.solution``): the first forward solve is warm-started from it, and its
        load is the wrench's first guess unless ``wrench_guess`` (6,) [N, N m] is given.
    options : the forward solves' :class:`~pcm.SolveOptions`; tol : theirs (default
        pcm.solver.results.DEFAULT_TOL); max_iter : Newton steps on the wrench.

    Returns a :class:`Sensing` (check ``converged``); ConvergenceError when the first
    forward solve fails."""
    n = design.n_legs
    L = _measured(design, lengths, "lengths", True)
    Tm = _measured(design, forces, "forces", False)
    sT, sL = _sigma(sigma_force, n, "sigma_force"), _sigma(sigma_length, n, "sigma_length")
    hold = _held(held)
    free = np.array([k not in hold for k in range(6)])
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ParameterError("max_iter", f"expected an integer >= 1, got {max_iter!r}")
    if wrench_guess is not None:
        W = np.array(wrench_guess, dtype=float)
        if W.shape != (6,) or not np.all(np.isfinite(W)):
            raise ParameterError("wrench_guess", f"expected 6 finite values [N, N m], got "
                                 f"{np.asarray(wrench_guess).tolist()!r}")
    elif guess is not None:
        W = np.r_[guess.force, guess.moment]
    else:
        W = np.zeros(6)
    for k, v in hold.items():
        W[k] = v
    o = (options or SolveOptions()).replaced(tol=tol)
    rp = _moment_radius(design)
    sol = forward(design, L, force=W[:3], moment=W[3:], guess=guess, options=o,
                  verdicts=False).check()
    return _newton(design, L, Tm, sT, sL, hold, free, W, sol, o, rp, max_iter)


def _newton(design, L, Tm, sT, sL, hold, free, W, sol, o, rp, max_iter) -> Sensing:
    fs = float(solver_scales(sol)[1])
    scale = fs * np.r_[1.0, 1.0, 1.0, rp, rp, rp]   # scaled wrench unit per component
    converged, message, it, on_branch = False, "", 0, sol.on_branch
    for it in range(1, max_iter + 1):
        maps = wrench_maps(sol)
        r = sol.tensions - Tm
        dW, null, K = _step(maps[0], r, free, scale)
        size = np.linalg.norm(dW / scale)
        if size <= STEP_TOL * max(1.0, float(np.linalg.norm(W / scale))):
            converged = True
            break
        if it == max_iter:
            message = f"the wrench did not converge in {max_iter} Newton steps"
            break
        t, trial = 1.0, None
        while t >= 1 / 64:   # damped: halve a step whose solve fails or gains residual
            cand = W + t * dW
            trial = forward(design, L, force=cand[:3], moment=cand[3:], guess=sol,
                            options=o, verdicts=False, fallback=False)
            if trial.converged and (np.linalg.norm(trial.tensions - Tm) <= np.linalg.norm(r)
                                    or size <= 1e-6):
                break
            t, trial = t / 2, None
        if trial is None:
            message = f"the wrench's Newton step failed at iteration {it}"
            break
        W, sol = cand, trial
        on_branch = None if on_branch is None else bool(on_branch and trial.on_branch)
    sol = equilibrium(design, sol, strategy=sol.strategy_record, on_branch=on_branch,
                      tol=o.tol)
    A, B, PW, PL = maps
    C = K @ (np.diag(sT ** 2) + B @ np.diag(sL ** 2) @ B.T) @ K.T
    bad = np.abs(null).max(axis=1, initial=0.0) > NULL_TOL if null.size else np.zeros(6, bool)
    bad &= free
    wrench = np.where(bad, np.nan, W)
    C[bad, :] = np.nan
    C[:, bad] = np.nan
    KL = -K @ B
    PT, PLt = PW @ K, PL + PW @ KL
    cov_pose = PT @ np.diag(sT ** 2) @ PT.T + PLt @ np.diag(sL ** 2) @ PLt.T
    pose_std = np.sqrt(np.clip(np.diag(cov_pose), 0.0, None))
    if bad.any():   # pose coordinates that move along the unobservable directions
        along = np.abs(PW @ (null * scale[:, None])).max(axis=1)
        pose_std = np.where(along > NULL_TOL * (np.abs(PW) @ scale), np.nan, pose_std)
    As = A * (scale / fs)[None, :]
    U, s, Vt = np.linalg.svd(As)
    weakest = Vt[len(s) - 1] if len(s) else np.full(6, np.nan)
    weakest = weakest * np.sign(weakest[np.argmax(np.abs(weakest))])
    nullv = null / (scale[:, None] / fs) if null.size else null
    if null.size:
        nullv = nullv / np.linalg.norm(nullv, axis=0)
    if converged:
        message = (f"wrench sensed in {it} Newton steps; residual "
                   f"{np.abs(r).max():.3g} N")
        if bad.any():
            message += (f"; {' '.join(WRENCH_NAMES[k] for k in np.flatnonzero(bad))} "
                        f"unobservable with {design.n_legs} legs")
    return Sensing(solution=sol, lengths=L, measured=Tm, wrench=wrench, covariance=C,
                   pose_std=pose_std, singular_values=s, weakest=weakest, null=nullv,
                   held=tuple(sorted(hold)), moment_radius=rp, residual=r,
                   iterations=it, converged=converged, message=message,
                   sigma_force=sT, sigma_length=sL)


@dataclass(frozen=True, eq=False)
class SensingRows:
    """:func:`sense` over many samples (rows), each warm-started from the last good one:
    samples, the Sensing of each row (None where it failed, with its message in
    ``messages``)."""

    design: Design
    samples: list
    messages: list

    @property
    def converged(self) -> np.ndarray:
        return np.array([s is not None and s.converged for s in self.samples])

    @property
    def n_flagged(self) -> int:
        return sum(1 for s in self.samples if s is not None and (s.flags or s.unobservable))

    def to_dict(self) -> dict:
        """{"samples": [one :meth:`Sensing.to_dict` per row (converged false and the
        message where a row failed)]}."""
        return {"samples": [s.to_dict() if s is not None else
                            {"converged": False, "message": m}
                            for s, m in zip(self.samples, self.messages)]}

    def text(self) -> str:
        head = (f"{self.design.name}: {len(self.samples)} samples, "
                f"{int(self.converged.sum())} sensed")
        rows = [head, " sample " + " ".join(f"{c:>12}" for c in Sensing.WRENCH_COLUMNS)]
        for i, s in enumerate(self.samples):
            w = s._user()[0] if s is not None else np.full(6, np.nan)
            rows.append(f" {i + 1:>6} " + " ".join(io.fixed(x, 6, 12) for x in w))
        return "\n".join(rows)

    def to_csv(self, path) -> None:
        """One row per sample: sample (from 1), then :attr:`Sensing.CSV_HEADER` (NaN and
        converged false where a row failed). Raises OSError."""
        k = len(Sensing.CSV_HEADER)
        empty = [float("nan")] * (k - 5) + [False, None, None, None, ""]
        io.write_csv(path, ["sample"] + Sensing.CSV_HEADER,
                     [[i + 1, *(s.csv_row() if s is not None else empty)]
                      for i, s in enumerate(self.samples)])


def sense_rows(design: Design, lengths, forces, *, progress=None, **kw) -> SensingRows:
    """:func:`sense` of each row of lengths (N, n) m and forces (N, n) N, in order, each
    continued from the last good row's solution and wrench; keywords as :func:`sense`.
    progress : a (done, total) callback or True (a bar on stderr)."""
    from ..io.progress import as_callback
    L, T = np.asarray(lengths, dtype=float), np.asarray(forces, dtype=float)
    if L.ndim != 2 or L.shape != T.shape or L.shape[1] != design.n_legs:
        raise ParameterError("lengths", f"expected rows of {design.n_legs} lengths and as many "
                             f"rows of forces, got {L.shape} and {T.shape}")
    bar = as_callback(progress, "sense: samples")
    out: list[Sensing | None] = []
    messages: list[str] = []
    last = None
    for i in range(L.shape[0]):
        s: Sensing | None
        try:
            got = sense(design, L[i], T[i], guess=last, **kw)
        except ConvergenceError as e:
            s, msg = None, str(e)
        else:
            s, msg = got, got.message
            if got.converged:
                last = got.solution
        out.append(s)
        messages.append(msg)
        if bar is not None:
            bar(i + 1, L.shape[0])
    return SensingRows(design, out, messages)
